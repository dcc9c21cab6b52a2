//! Kubelka-Munk optics: one layer, and layers composed into a stack.
//!
//! # One layer
//!
//! A layer with absorption `K` and scattering `S` per micrometre, `d` micrometres thick, has the
//! textbook two-flux reflectance and transmittance (Kubelka 1948; docs/reference.md §1)
//!
//! ```text
//! a = (S + K) / S,  b = sqrt(a² - 1)
//! R = sinh(bSd) / (a sinh(bSd) + b cosh(bSd)),   T = b / (a sinh(bSd) + b cosh(bSd))
//! ```
//!
//! That form divides by `S`, is 0/0 at `K = 0`, overflows `sinh`/`cosh` in `f32` for `bSd > 89`
//! and cancels in `a² - 1` when `K << S`. This module evaluates an algebraically identical form
//! that has none of those problems. With `β = sqrt(K (K + 2S))` (= bS), `x = β d` and
//! `m = 1 - e^(-2x)`:
//!
//! ```text
//! q = d · m / (2x)  = m / (2β)            (q -> d as β -> 0; q -> 1/(2β) as d -> inf)
//! c = cosh(x) e^(-x) = 1 - m / 2
//! R = S / (K + S + c / q)
//! T = e^(-x) / ((K + S) q + c)
//! ```
//!
//! obtained by multiplying the numerator and denominator of the textbook form by `e^(-x) / (βd)`.
//! `e^(-x)` and `m` both come from one `expm1`, so small `x` loses no precision, large `x`
//! underflows `T` to zero instead of overflowing, and every input from 0 to 1e30 (finite,
//! non-negative) gives a finite result. The limits hold exactly:
//!
//! | case | R | T |
//! | --- | --- | --- |
//! | d = 0 | 0 | 1 |
//! | d -> inf | R_inf = S / (K + S + β) | 0 |
//! | S = 0 | 0 | e^(-Kd) |
//! | K = 0 | Sd / (1 + Sd) | 1 / (1 + Sd) |
//!
//! # Composition
//!
//! Layer 1 over layer 2 (docs/reference.md §2):
//! `R = R1 + T1² R2 / (1 - R1 R2)`, `T = T1 T2 / (1 - R1 R2)`.
//! **This is not commutative**: the transmittance is symmetric, the reflectance is not
//! ((R 0.5, T 0.3) over (R 0.1, T 0.8) reflects 0.5095; the other order 0.4368). A composite of
//! two different layers also reflects differently from above and from below, so [`Optics`]
//! carries both reflectances (`r` seen from above, `r_below` seen from below). With that third
//! number, [`Optics::over`] is associative: any grouping of a stack gives the same result, and a
//! stack folded bottom-up over its substrate is exact.
//!
//! ```
//! use patina_core::km::{Km, Optics};
//!
//! let cuprite = Km::new(4.4_f32, 0.5).unwrap();
//! let green = Km::new(0.02_f32, 0.41).unwrap();
//! let copper = Optics::opaque(0.6_f32);
//!
//! // Bottom-up: the green mineral on top of cuprite on top of the metal.
//! let stack = green.optics(12.0).over(cuprite.optics(0.8).over(copper));
//! assert!(stack.r > 0.0 && stack.r < 1.0 && stack.t == 0.0);
//! ```

use crate::math::{exp_neg_wide, Wide, F4};
use crate::spectrum::Spectrum;
use core::fmt;

/// Below this `x = βd`, `m / (2x)` is replaced by its series, which avoids 0/0 at `x = 0`.
/// The series `1 - x + 2x²/3` has a relative error below `x³/3` (3e-13 here), far under `f32`
/// precision.
const SERIES_BELOW: f32 = 1e-4;

/// Kubelka-Munk coefficients of a material: absorption `k` and scattering `s`, per micrometre.
///
/// Construct with [`Km::new`] (validated) or [`Km::new_unchecked`] (the fast path, for values
/// already known to be finite and non-negative); read them back with [`Km::k`] and [`Km::s`].
/// Construction also stores what [`Km::optics`] needs that does not depend on the thickness
/// (`β = sqrt(K (K + 2S))` and `K + S`), so that a layer costs no square root per evaluation;
/// the fields are private so that the two cannot disagree.
#[derive(Clone, Copy)]
pub struct Km<S> {
    /// Absorption coefficient K, per µm, per channel.
    k: S,
    /// Scattering coefficient S, per µm, per channel.
    s: S,
    /// `β = sqrt(K) sqrt(K + 2S)` per channel (see [`beta4`]).
    beta: S,
    /// `K + S` per channel.
    k_plus_s: S,
}

impl<S: fmt::Debug> fmt::Debug for Km<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Km")
            .field("k", &self.k)
            .field("s", &self.s)
            .finish()
    }
}

/// Equal coefficients (the derived quantities follow from them).
impl<S: PartialEq> PartialEq for Km<S> {
    fn eq(&self, o: &Self) -> bool {
        self.k == o.k && self.s == o.s
    }
}

/// Reflectance and transmittance of a layer or of a stack of layers.
///
/// `r` is the reflectance seen from above, `r_below` the reflectance seen from below, `t` the
/// transmittance (the same in both directions for Kubelka-Munk layers). For a single homogeneous
/// layer `r == r_below`. An opaque substrate has `t = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Optics<S> {
    /// Diffuse reflectance for light arriving from above.
    pub r: S,
    /// Diffuse reflectance for light arriving from below.
    pub r_below: S,
    /// Diffuse transmittance (either direction).
    pub t: S,
}

/// Why a set of Kubelka-Munk inputs was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KmError {
    /// A coefficient was negative, NaN or infinite.
    InvalidCoefficient {
        /// Which input (`"k"`, `"s"`, `"thickness"`, ...).
        field: &'static str,
        /// Which channel.
        channel: usize,
        /// The offending value.
        value: f32,
    },
    /// A reflectance or other input lay outside the range the formula is defined on.
    OutOfRange {
        /// Which input.
        field: &'static str,
        /// Which channel.
        channel: usize,
        /// The offending value.
        value: f32,
        /// The range it must lie in, in words (e.g. `"0 < r_inf <= 1"`).
        expected: &'static str,
    },
}

impl fmt::Display for KmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            KmError::InvalidCoefficient {
                field,
                channel,
                value,
            } => write!(
                f,
                "Kubelka-Munk `{field}` channel {channel} is {value}: must be finite and >= 0"
            ),
            KmError::OutOfRange {
                field,
                channel,
                value,
                expected,
            } => write!(
                f,
                "Kubelka-Munk `{field}` channel {channel} is {value}: expected {expected}"
            ),
        }
    }
}

impl core::error::Error for KmError {}

/// Checks that every channel of `v` is finite and non-negative.
pub(crate) fn check_non_negative<S: Spectrum>(field: &'static str, v: S) -> Result<(), KmError> {
    match v.first_invalid() {
        None => Ok(()),
        Some((channel, value)) => Err(KmError::InvalidCoefficient {
            field,
            channel,
            value,
        }),
    }
}

/// Reflectance and transmittance of one layer in one channel (the stable form above).
///
/// Inputs must be finite and non-negative; the result then satisfies `0 <= r`, `0 <= t`,
/// `r + t <= 1` (up to rounding).
#[inline]
#[must_use]
pub fn layer_rt(k: f32, s: f32, d: f32) -> (f32, f32) {
    let (k4, s4) = (F4::splat(k), F4::splat(s));
    let (r, t) = layer_rt4(k4 + s4, s4, beta4(k4, s4), d);
    (r.lane0(), t.lane0())
}

/// `β = sqrt(K (K + 2S))`, as `sqrt(K) sqrt(K + 2S)`: the product overflows f32 above ~1e19.
#[inline(always)]
fn beta(k: f32, s: f32) -> f32 {
    libm::sqrtf(k) * libm::sqrtf(k + 2.0 * s)
}

/// The kernel for four channels at once, from `K + S`, `S` and `β`: straight-line lane-wise
/// code (selects, no branches on values) so that it vectorises, with a single division on its
/// critical path.
///
/// With `w = 1/q = num/den`, `R = S den / D` and `T = e num / D` where
/// `D = (K + S) den + c num`; `num` and `den` are chosen so that `den <= 1` and nothing
/// overflows for inputs up to 1e30: `num = 2β, den = m` normally, and `num = 1/d,
/// den = 1 - x + 2x²/3` (the series of `m / 2x`) when `x` is tiny. When no lane is tiny (the
/// common case; padding lanes repeat a channel, see [`F4::load`]) the series, `1/d` and the
/// selects are skipped: every lane gets the same operations, so the same bits, either way.
#[inline(always)]
fn layer_rt4(k_plus_s: F4, s: F4, beta: F4, d: f32) -> (F4, F4) {
    let x = beta * d;
    let (e, em1) = x.exp_neg(); // e^(-x), e^(-x) - 1
    let m = -em1 * (em1 + 2.0); // 1 - e^(-2x), without cancellation for small x
    let c = F4::splat(1.0) - m * 0.5; // cosh(x) e^(-x)
    let num = beta * 2.0;
    if x.lt_mask(SERIES_BELOW) == 0 {
        let inv = F4::splat(1.0) / (k_plus_s * m + c * num);
        return (s * m * inv, e * num * inv);
    }
    let recip_d = 1.0 / d; // +inf at d = 0
    let series = F4::splat(1.0) - x + x * x * (2.0 / 3.0);
    let num = x.select_lt(SERIES_BELOW, F4::splat(recip_d), num);
    let den = x.select_lt(SERIES_BELOW, series, m);
    let inv = F4::splat(1.0) / (k_plus_s * den + c * num); // 0 when num = inf (d = 0)
    let r = s * den * inv;
    // At num = inf (d = 0 or subnormal) the limit of e num / D is e = 1.
    let t = num.select_lt(f32::INFINITY, e * num * inv, e);
    (r, t)
}

/// [`layer_rt4`] for one channel at `W::WIDTH` thicknesses (shading points) at once: the same
/// operations lane by lane, so each lane has the bits [`Km::optics`] gives its thickness.
#[inline(always)]
fn layer_rt_lanes<W: Wide>(k_plus_s: W, s: W, beta: W, d: W) -> (W, W) {
    let x = beta * d;
    let (e, em1) = exp_neg_wide(x);
    let m = -em1 * (em1 + 2.0);
    let c = W::splat(1.0) - m * 0.5;
    let num = beta * 2.0;
    // Always the selects (the same bits as the short path, see `layer_rt4`): here the lanes
    // are shading points, a quarter of whose layers are absent (d = 0), so a branch on "no
    // lane tiny" would be unpredictable.
    let recip_d = W::splat(1.0) / d; // +inf at d = 0
    let series = W::splat(1.0) - x + x * x * (2.0 / 3.0);
    let num = x.select_lt(SERIES_BELOW, recip_d, num);
    let den = x.select_lt(SERIES_BELOW, series, m);
    let inv = W::splat(1.0) / (k_plus_s * den + c * num);
    let r = s * den * inv;
    let t = num.select_lt(f32::INFINITY, e * num * inv, e);
    (r, t)
}

impl<S: Spectrum> Km<S> {
    /// Channel `c`'s `(R, T)` of layers of this material at `W::WIDTH` thicknesses `d`
    /// (finite, `>= 0`): lane `i` is channel `c` of [`Km::optics`]`(d[i])`, bit for bit.
    #[inline(always)]
    pub(crate) fn channel_rt_lanes<W: Wide>(&self, c: usize, d: W) -> (W, W) {
        layer_rt_lanes(
            W::splat(self.k_plus_s.channel(c)),
            W::splat(self.s.channel(c)),
            W::splat(self.beta.channel(c)),
            d,
        )
    }
}

/// `β = sqrt(K) sqrt(K + 2S)` of four channels (the product overflows f32 above ~1e19).
#[inline(always)]
fn beta4(k: F4, s: F4) -> F4 {
    k.sqrt() * (k + s * 2.0).sqrt()
}

/// `R_inf` of one channel: `S / (K + S + β)`, the cancellation-free form of `a - b`.
///
/// A layer that neither absorbs nor scatters (`K = S = 0`) is taken to reflect nothing.
#[inline]
#[must_use]
pub fn r_inf_scalar(k: f32, s: f32) -> f32 {
    if s > 0.0 {
        s / (k + s + beta(k, s))
    } else {
        0.0
    }
}

impl<S: Spectrum> Km<S> {
    /// Coefficients from `k` and `s` (per µm), rejecting negative, NaN or infinite channels.
    pub fn new(k: S, s: S) -> Result<Self, KmError> {
        check_non_negative("k", k)?;
        check_non_negative("s", s)?;
        Ok(Self::new_unchecked(k, s))
    }

    /// Coefficients without validation: the fast path for values already known to be finite
    /// and non-negative. Other values give meaningless (possibly NaN) optics.
    ///
    /// Computes `β` and `K + S` for [`Self::optics`] (two square roots per four channels), so
    /// it is not a `const fn`: build a material's coefficients once, not per evaluation.
    #[inline]
    #[must_use]
    pub fn new_unchecked(k: S, s: S) -> Self {
        let mut beta = k;
        let mut k_plus_s = k;
        let mut base = 0;
        while base < S::CHANNELS {
            let (k4, s4) = (F4::load(&k, base), F4::load(&s, base));
            beta4(k4, s4).store(&mut beta, base);
            (k4 + s4).store(&mut k_plus_s, base);
            base += 4;
        }
        Km {
            k,
            s,
            beta,
            k_plus_s,
        }
    }

    /// Absorption coefficient K, per µm, per channel.
    #[inline]
    #[must_use]
    pub fn k(&self) -> S {
        self.k
    }

    /// Scattering coefficient S, per µm, per channel.
    #[inline]
    #[must_use]
    pub fn s(&self) -> S {
        self.s
    }

    /// Optics of one layer of this material, `d` micrometres thick (`d` finite, `>= 0`).
    #[inline]
    #[must_use]
    pub fn optics(&self, d: f32) -> Optics<S> {
        let mut r = self.k;
        let mut t = self.k;
        // Four channels at a time; the padding lanes of the last group repeat its last
        // channel, and their results are not stored.
        let mut base = 0;
        while base < S::CHANNELS {
            let (r4, t4) = layer_rt4(
                F4::load(&self.k_plus_s, base),
                F4::load(&self.s, base),
                F4::load(&self.beta, base),
                d,
            );
            r4.store(&mut r, base);
            t4.store(&mut t, base);
            base += 4;
        }
        Optics { r, r_below: r, t }
    }

    /// Reflectance of an infinitely thick layer, `R_inf = 1 + K/S - sqrt((K/S)² + 2K/S)`.
    #[inline]
    #[must_use]
    pub fn r_inf(&self) -> S {
        self.k.zip_map(self.s, r_inf_scalar)
    }

    /// The coefficients whose infinitely thick layer reflects `r_inf`, with scattering `s`.
    ///
    /// Inverts `K/S = (1 - R_inf)² / (2 R_inf)`. Needs `0 < r_inf <= 1` and `s` finite, `>= 0`.
    ///
    /// ```
    /// use patina_core::km::Km;
    /// let km = Km::from_r_inf(0.3_f32, 0.5).unwrap();
    /// assert!((km.r_inf() - 0.3).abs() < 1e-6);
    /// ```
    pub fn from_r_inf(r_inf: S, s: S) -> Result<Self, KmError> {
        check_non_negative("s", s)?;
        for i in 0..S::CHANNELS {
            let v = r_inf.channel(i);
            if !(v > 0.0 && v <= 1.0) {
                return Err(KmError::OutOfRange {
                    field: "r_inf",
                    channel: i,
                    value: v,
                    expected: "0 < r_inf <= 1",
                });
            }
        }
        let k = r_inf.zip_map(s, |r, s| s * (1.0 - r) * (1.0 - r) / (2.0 * r));
        Ok(Self::new_unchecked(k, s))
    }

    /// The coefficients of a layer `d` micrometres thick that reflects `r_white` over a white
    /// (R = 1) background and `r_black` over a black one.
    ///
    /// The two-background inversion of Curtis et al. 1997 ("Computer-generated watercolor",
    /// §5.1), which is for unit thickness, divided by `d`. Needs `0 < r_black < r_white < 1` and
    /// `d > 0`.
    pub fn from_white_black(r_white: S, r_black: S, d: f32) -> Result<Self, KmError> {
        if !(d.is_finite() && d > 0.0) {
            return Err(KmError::OutOfRange {
                field: "thickness",
                channel: 0,
                value: d,
                expected: "0 < d < inf",
            });
        }
        let mut k = r_white;
        let mut s = r_white;
        for i in 0..S::CHANNELS {
            let (rw, rb) = (r_white.channel(i), r_black.channel(i));
            if !(rb > 0.0 && rb < 1.0) {
                return Err(KmError::OutOfRange {
                    field: "r_black",
                    channel: i,
                    value: rb,
                    expected: "0 < r_black < r_white < 1",
                });
            }
            if !(rw > rb && rw < 1.0) {
                return Err(KmError::OutOfRange {
                    field: "r_white",
                    channel: i,
                    value: rw,
                    expected: "0 < r_black < r_white < 1",
                });
            }
            let a = 0.5 * (rw + (rb - rw + 1.0) / rb);
            let b = libm::sqrtf((a - 1.0) * (a + 1.0));
            let z = (b * b - (a - rw) * (a - 1.0)) / (b * (1.0 - rw));
            // arccoth z = atanh(1/z) = ½ ln((z + 1) / (z - 1)), here in its log1p form.
            let arccoth = 0.5 * libm::log1pf(2.0 / (z - 1.0));
            let s_unit = arccoth / b;
            *s.channel_mut(i) = s_unit / d;
            *k.channel_mut(i) = s_unit * (a - 1.0) / d;
        }
        Ok(Self::new_unchecked(k, s))
    }
}

impl<S: Spectrum> Optics<S> {
    /// A layer that is not there: reflects nothing, transmits everything. The identity of
    /// [`Optics::over`].
    #[inline]
    #[must_use]
    pub fn clear() -> Self {
        Optics {
            r: S::zero(),
            r_below: S::zero(),
            t: S::splat(1.0),
        }
    }

    /// An opaque substrate with diffuse reflectance `r` (no transmission).
    #[inline]
    #[must_use]
    pub fn opaque(r: S) -> Self {
        Optics {
            r,
            r_below: r,
            t: S::zero(),
        }
    }

    /// `self` laid on top of `below` (docs/reference.md §2, with the from-below reflectance that makes
    /// the operation associative). Not commutative.
    #[inline]
    #[must_use]
    pub fn over(self, below: Optics<S>) -> Optics<S> {
        let mut out = self;
        let mut base = 0;
        while base < S::CHANNELS {
            over_wide(
                WideOptics::load(&self, base),
                WideOptics::load(&below, base),
            )
            .store(&mut out, base);
            base += 4;
        }
        out
    }

    /// Folds layers listed **bottom first** onto `substrate`: the exact order of composition.
    ///
    /// ```
    /// use patina_core::km::{Km, Optics};
    /// let a = Km::new(1.0_f32, 1.0).unwrap().optics(1.0);
    /// let b = Km::new(0.1_f32, 2.0).unwrap().optics(0.5);
    /// let sub = Optics::opaque(0.9_f32);
    /// assert_eq!(Optics::stack(sub, [a, b]), b.over(a.over(sub)));
    /// ```
    #[inline]
    #[must_use]
    pub fn stack(substrate: Optics<S>, bottom_first: impl IntoIterator<Item = Optics<S>>) -> Self {
        if S::CHANNELS <= 4 {
            // One register per quantity (RGB): the running composite stays in registers
            // instead of going back to `S` between layers; the same operations as `over`.
            let mut acc = WideOptics::load(&substrate, 0);
            for layer in bottom_first {
                acc = over_wide(WideOptics::load(&layer, 0), acc);
            }
            let mut out = substrate;
            acc.store(&mut out, 0);
            out
        } else {
            bottom_first
                .into_iter()
                .fold(substrate, |below, layer| layer.over(below))
        }
    }
}

/// Four channels of an [`Optics`] (`W = F4`), or one channel at `W::WIDTH` shading points.
#[derive(Clone, Copy)]
pub(crate) struct WideOptics<W = F4> {
    pub(crate) r: W,
    pub(crate) r_below: W,
    pub(crate) t: W,
}

impl WideOptics<F4> {
    #[inline(always)]
    pub(crate) fn load<S: Spectrum>(o: &Optics<S>, base: usize) -> Self {
        WideOptics {
            r: F4::load(&o.r, base),
            r_below: F4::load(&o.r_below, base),
            t: F4::load(&o.t, base),
        }
    }

    #[inline(always)]
    fn store<S: Spectrum>(self, o: &mut Optics<S>, base: usize) {
        self.r.store(&mut o.r, base);
        self.r_below.store(&mut o.r_below, base);
        self.t.store(&mut o.t, base);
    }
}

/// [`Optics::over`] of the lanes of `top` and `below`.
#[inline(always)]
pub(crate) fn over_wide<W: Wide>(top: WideOptics<W>, below: WideOptics<W>) -> WideOptics<W> {
    let (r1, rb1, t1) = (top.r, top.r_below, top.t);
    let (r2, rb2, t2) = (below.r, below.r_below, below.t);
    // The geometric series of inter-reflections between the two; r1·r2 -> 1 only for
    // loss-free layers at rounding limits, where the clamp keeps the result finite.
    let inv = W::splat(1.0) / (W::splat(1.0) - rb1 * r2).max(f32::MIN_POSITIVE);
    WideOptics {
        r: (r1 + t1 * t1 * r2 * inv).min(1.0),
        r_below: (rb2 + t2 * t2 * rb1 * inv).min(1.0),
        t: (t1 * t2 * inv).min(1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use patina_testkit::{check, Rng};
    extern crate std;
    use std::string::ToString;

    /// The textbook form in f64 (docs/reference.md §1), independent of the code under test.
    /// Valid while bSd < ~700, where f64 sinh overflows; callers keep inside that.
    fn textbook(k: f64, s: f64, d: f64) -> (f64, f64) {
        if s == 0.0 {
            return (0.0, (-k * d).exp());
        }
        if k == 0.0 {
            return (s * d / (1.0 + s * d), 1.0 / (1.0 + s * d));
        }
        let a = (s + k) / s;
        let b = (a * a - 1.0).sqrt();
        let (sh, ch) = ((b * s * d).sinh(), (b * s * d).cosh());
        let den = a * sh + b * ch;
        (sh / den, b / den)
    }

    fn close(a: f32, b: f64, tol: f64) -> bool {
        ((a as f64) - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn known_value_k_s_d_one() {
        // docs/reference.md §1: K = S = d = 1 gives R = 0.2601467, T = 0.1645887.
        let (r, t) = layer_rt(1.0, 1.0, 1.0);
        assert!((r - 0.260_146_7).abs() < 2e-7, "r = {r}");
        assert!((t - 0.164_588_7).abs() < 2e-7, "t = {t}");
    }

    #[test]
    fn limit_zero_thickness() {
        for (k, s) in [
            (0.0, 0.0),
            (1.0, 1.0),
            (34.0, 0.1),
            (0.0, 5.0),
            (1e30, 1e30),
        ] {
            assert_eq!(layer_rt(k, s, 0.0), (0.0, 1.0), "k={k} s={s}");
        }
    }

    #[test]
    fn limit_infinite_thickness() {
        for (k, s) in [
            (1.0, 1.0),
            (4.4, 0.5),
            (0.02, 0.41),
            (1e-6, 1.0),
            (1e30, 1.0),
        ] {
            let (r, t) = layer_rt(k, s, 1e30);
            let km = Km::new(k, s).unwrap();
            let (k64, s64) = (k as f64, s as f64);
            let r_inf_64 = 1.0 + k64 / s64 - ((k64 / s64).powi(2) + 2.0 * k64 / s64).sqrt();
            assert!(close(r, r_inf_64, 1e-6), "k={k} s={s}: r={r} vs {r_inf_64}");
            assert!(close(km.r_inf(), r_inf_64, 1e-6));
            assert_eq!(t, 0.0);
        }
    }

    #[test]
    fn limit_pure_absorber() {
        for (k, d) in [(1.0, 1.0), (4.4, 0.8), (34.0, 2.0), (0.001, 3.0)] {
            let (r, t) = layer_rt(k, 0.0, d);
            assert_eq!(r, 0.0);
            assert!(
                close(t, (-(k as f64) * d as f64).exp(), 1e-6),
                "k={k} d={d}"
            );
        }
    }

    #[test]
    fn limit_no_absorption() {
        for (s, d) in [(1.0, 1.0), (0.41, 12.0), (100.0, 3.0), (1e-3, 0.5)] {
            let (r, t) = layer_rt(0.0, s, d);
            let sd = s as f64 * d as f64;
            assert!(close(r, sd / (1.0 + sd), 1e-6));
            assert!(close(t, 1.0 / (1.0 + sd), 1e-6));
        }
    }

    #[test]
    fn no_overflow_where_textbook_sinh_overflows() {
        // bSd = 200: sinh/cosh overflow f32 (they would near 89); T underflows gracefully.
        let (r, t) = layer_rt(1.0, 1.0, 200.0 / 3f32.sqrt());
        assert!(close(r, 2.0 - 3f64.sqrt(), 1e-6));
        assert!(t.is_finite() && (0.0..1e-30).contains(&t), "t = {t}");
        // Pharr's clamp at 10 would floor T near 3e-5; the exact value at bSd = 20 is ~1e-9.
        let (_, t20) = layer_rt(1.0, 1.0, 20.0 / 3f32.sqrt());
        let (_, t20_64) = textbook(1.0, 1.0, 20.0 / 3f64.sqrt());
        assert!(close(t20, t20_64, 1e-5), "{t20} vs {t20_64}");
        assert!(t20 < 1e-8);
    }

    #[test]
    fn thickness_d_equals_two_halves_composed() {
        for (k, s, d) in [
            (1.0, 1.0, 1.0),
            (4.4, 0.5, 0.8),
            (0.02, 0.41, 12.0),
            (0.0, 2.0, 3.0),
        ] {
            let km = Km::new(k, s).unwrap();
            let whole = km.optics(d);
            let half = km.optics(d / 2.0);
            let halves = half.over(half);
            assert!((whole.r - halves.r).abs() < 1e-6, "{whole:?} vs {halves:?}");
            assert!((whole.t - halves.t).abs() < 1e-6);
            assert!((whole.r_below - halves.r_below).abs() < 1e-6);
        }
    }

    #[test]
    fn composition_is_not_commutative() {
        // docs/reference.md §2's counterexample.
        let a = Optics {
            r: 0.5_f32,
            r_below: 0.5,
            t: 0.3,
        };
        let b = Optics {
            r: 0.1_f32,
            r_below: 0.1,
            t: 0.8,
        };
        assert!((a.over(b).r - 0.5095).abs() < 1e-4);
        assert!((b.over(a).r - 0.4368).abs() < 1e-4);
        assert_eq!(a.over(b).t, b.over(a).t);
    }

    #[test]
    fn checked_constructor_rejects_bad_coefficients() {
        assert!(matches!(
            Km::new(-1.0_f32, 1.0),
            Err(KmError::InvalidCoefficient { field: "k", .. })
        ));
        assert!(matches!(
            Km::new(Vec3::ONE, Vec3::new(1.0, f32::NAN, 1.0)),
            Err(KmError::InvalidCoefficient {
                field: "s",
                channel: 1,
                ..
            })
        ));
        assert!(Km::new([1.0_f32; 4], [f32::INFINITY; 4]).is_err());
        assert!(Km::from_r_inf(0.0_f32, 1.0).is_err());
        assert!(Km::from_r_inf(1.5_f32, 1.0).is_err());
        assert!(Km::from_white_black(0.3_f32, 0.4, 1.0).is_err());
        assert!(Km::from_white_black(0.5_f32, 0.2, 0.0).is_err());
        let msg = Km::new(-1.0_f32, 1.0).unwrap_err().to_string();
        assert!(msg.contains("`k`") && msg.contains("-1"), "{msg}");
    }

    #[test]
    fn r_inf_inversion_round_trips() {
        for r in [0.01_f32, 0.1, 0.3, 0.6, 0.95, 1.0] {
            let km = Km::from_r_inf(r, 0.7).unwrap();
            assert!((km.r_inf() - r).abs() < 2e-6, "{r} -> {}", km.r_inf());
        }
    }

    #[test]
    fn white_black_inversion_round_trips() {
        for (k, s, d) in [
            (1.0_f32, 1.0, 1.0),
            (0.3, 2.0, 0.5),
            (4.4, 0.5, 0.8),
            (0.1, 0.4, 3.0),
        ] {
            let o = Km::new(k, s).unwrap().optics(d);
            let over_white = o.over(Optics::opaque(1.0)).r;
            let over_black = o.r;
            let back = Km::from_white_black(over_white, over_black, d).unwrap();
            assert!(
                (back.k() - k).abs() < 2e-3 * (1.0 + k),
                "k {k} -> {}",
                back.k()
            );
            assert!(
                (back.s() - s).abs() < 2e-3 * (1.0 + s),
                "s {s} -> {}",
                back.s()
            );
        }
    }

    /// A random layer's optics: K, S in 0..10, thickness in 0..5.
    fn random_optics(rng: &mut Rng) -> Optics<f32> {
        let (k, s, d) = (
            rng.f32_in(0.0..10.0),
            rng.f32_in(0.0..10.0),
            rng.f32_in(0.0..5.0),
        );
        Km::new_unchecked(k, s).optics(d)
    }

    /// Magnitudes across the whole f32 range the API promises (0 to 1e30), log-uniform: zero,
    /// 10^(-40..30) or 0..4, each a third of the time.
    fn magnitude(rng: &mut Rng) -> f32 {
        match rng.below(3) {
            0 => 0.0,
            1 => 10f32.powf(rng.f32_in(-40.0..30.0)),
            _ => rng.f32_in(0.0..4.0),
        }
    }

    /// Each property below runs on 4000 random cases.
    const CASES: usize = 4000;

    #[test]
    fn single_layer_is_bounded_and_finite() {
        let input = |rng: &mut Rng| (magnitude(rng), magnitude(rng), magnitude(rng));
        check(0x4b4d_0001, CASES, input, |&(k, s, d)| {
            let (r, t) = layer_rt(k, s, d);
            assert!(
                r.is_finite() && t.is_finite(),
                "k={} s={} d={} -> {} {}",
                k,
                s,
                d,
                r,
                t
            );
            assert!(r >= 0.0 && t >= 0.0);
            assert!(r + t <= 1.0 + 1e-6, "r+t = {}", r + t);
        });
    }

    #[test]
    fn single_layer_matches_f64_textbook() {
        let input = |rng: &mut Rng| {
            (
                rng.f32_in(0.0..40.0),
                rng.f32_in(0.0..40.0),
                rng.f32_in(0.0..5.0),
            )
        };
        check(0x4b4d_0002, CASES, input, |&(k, s, d)| {
            let (r, t) = layer_rt(k, s, d);
            let (r64, t64) = textbook(k as f64, s as f64, d as f64);
            // f32 evaluation against f64: 2e-6 absolute, or 1e-4 relative for tiny T
            // (T spans many decades as it underflows).
            assert!((r as f64 - r64).abs() < 2e-6, "r {} vs {}", r, r64);
            assert!(
                (t as f64 - t64).abs() < 2e-6 + 1e-4 * t64,
                "t {} vs {}",
                t,
                t64
            );
        });
    }

    #[test]
    fn composition_is_associative() {
        let input = |rng: &mut Rng| (random_optics(rng), random_optics(rng), random_optics(rng));
        check(0x4b4d_0003, CASES, input, |&(a, b, c)| {
            let left = a.over(b).over(c);
            let right = a.over(b.over(c));
            assert!((left.r - right.r).abs() < 1e-5);
            assert!((left.r_below - right.r_below).abs() < 1e-5);
            assert!((left.t - right.t).abs() < 1e-5);
        });
    }

    #[test]
    fn composition_is_bounded() {
        let input = |rng: &mut Rng| {
            (
                random_optics(rng),
                random_optics(rng),
                rng.f32_in_inclusive(0.0..=1.0),
            )
        };
        check(0x4b4d_0004, CASES, input, |&(a, b, sub)| {
            let o = a.over(b.over(Optics::opaque(sub)));
            assert!(o.r >= 0.0 && o.r <= 1.0 && o.t == 0.0);
            let free = a.over(b);
            assert!(free.r + free.t <= 1.0 + 1e-5);
            assert!(free.r_below + free.t <= 1.0 + 1e-5);
        });
    }

    #[test]
    fn spectral_channels_are_independent() {
        let input = |rng: &mut Rng| {
            (
                rng.f32_in(0.0..10.0),
                rng.f32_in(0.0..10.0),
                rng.f32_in(0.0..5.0),
            )
        };
        check(0x4b4d_0005, CASES, input, |&(k, s, d)| {
            let one = Km::new_unchecked(k, s).optics(d);
            let rgb = Km::new_unchecked(Vec3::splat(k), Vec3::splat(s)).optics(d);
            let bands = Km::new_unchecked([k; 16], [s; 16]).optics(d);
            assert_eq!(rgb.r, Vec3::splat(one.r));
            assert_eq!(bands.t, [one.t; 16]);
        });
    }
}
