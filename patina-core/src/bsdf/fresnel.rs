//! Fresnel reflectance of smooth interfaces: dielectric (exact, unpolarised), Schlick's
//! approximation, and conductors with a complex index of refraction.
//!
//! All functions take the cosine of the angle of incidence measured from the interface normal,
//! clamp it to `[0, 1]`, and return a reflectance in `[0, 1]`, finite for every finite input.
//!
//! - Dielectric: the Fresnel equations for unpolarised light, `F = (r_s² + r_p²) / 2` with
//!   `r_s = (cos_i - η cos_t) / (cos_i + η cos_t)` and `r_p = (η cos_i - cos_t) / (η cos_i + cos_t)`
//!   (Born & Wolf, *Principles of Optics*, §1.5), `η = n_below / n_above`; total internal
//!   reflection gives 1.
//! - Schlick (1994), "An inexpensive BRDF model for physically-based rendering":
//!   `F = F0 + (1 - F0)(1 - cos)^5`.
//! - Conductor, relative index `η + iκ`: the closed real form of the complex Fresnel equations
//!   (Born & Wolf §14.2; written out, e.g., in S. Lagarde's 2013 "Memo on Fresnel equations"):
//!   with `s² = 1 - cos²`, `t0 = η² - κ² - s²`, `a² + b² = sqrt(t0² + 4η²κ²)`,
//!   `a = sqrt((a² + b² + t0) / 2)`:
//!   `R_s = (a²+b² - 2a cos + cos²) / (a²+b² + 2a cos + cos²)`,
//!   `R_p = R_s (cos² (a²+b²) - 2a cos s² + s⁴) / (cos² (a²+b²) + 2a cos s² + s⁴)`,
//!   `F = (R_s + R_p) / 2`.
//!   At normal incidence this is `((η - 1)² + κ²) / ((η + 1)² + κ²)`.

// `!(x > 0.0)` is deliberate: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::math::{Wide, F4, F8};
use crate::spectrum::Spectrum;

/// Exact unpolarised Fresnel reflectance of a smooth dielectric interface.
///
/// `eta = n_below / n_above` (> 0); light arrives from above at `cos_i`.
#[inline]
#[must_use]
pub fn dielectric(cos_i: f32, eta: f32) -> f32 {
    let c = cos_i.clamp(0.0, 1.0);
    // g = η cos_t = sqrt(η² - 1 + cos²): no cancellation as η -> 1 (then g = cos exactly).
    let g2 = eta * eta - 1.0 + c * c;
    if !(g2 > 0.0) {
        return 1.0; // total internal reflection, or grazing incidence on an index-matched interface
    }
    let g = libm::sqrtf(g2);
    // r_s = (c - g)/(c + g), r_p = (η² c - g)/(η² c + g); (r_s² + r_p²) / 2 over one common
    // denominator: one division instead of two.
    let e2c = eta * eta * c;
    let (a, b) = (c - g, c + g);
    let (p, q) = (e2c - g, e2c + g);
    let (aq, pb, bq) = (a * q, p * b, b * q);
    (0.5 * (aq * aq + pb * pb) / (bq * bq).max(f32::MIN_POSITIVE)).min(1.0)
}

/// Schlick's approximation `F0 + (1 - F0)(1 - cos)^5`.
#[inline]
#[must_use]
pub fn schlick(cos_i: f32, f0: f32) -> f32 {
    let m = 1.0 - cos_i.clamp(0.0, 1.0);
    let m2 = m * m;
    f0 + (1.0 - f0) * (m2 * m2 * m)
}

/// Fresnel reflectance of a conductor with relative complex index `eta + i k`, per channel.
#[inline]
#[must_use]
pub fn conductor<S: Spectrum>(cos_i: f32, eta: S, k: S) -> S {
    conductor_terms(cos_i, ConductorTerms::new(eta, k))
}

/// The per-channel constants of [`conductor`] that do not depend on the angle:
/// `η² - κ²` and `4 η² κ²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConductorTerms<S> {
    /// `η² - κ²` per channel.
    pub n2_minus_k2: S,
    /// `4 η² κ²` per channel.
    pub four_n2k2: S,
}

impl<S: Spectrum> ConductorTerms<S> {
    /// The constants for the complex index `eta + i k`.
    #[inline]
    #[must_use]
    pub fn new(eta: S, k: S) -> Self {
        ConductorTerms {
            n2_minus_k2: eta.zip_map(k, |n, k| n * n - k * k),
            four_n2k2: eta.zip_map(k, |n, k| 4.0 * n * n * k * k),
        }
    }
}

/// [`conductor`] from precomputed constants. `(R_s + R_p) / 2` is folded into
/// `R_s t3 / (t3 + t4)`, so each channel costs two square roots and one division.
#[inline]
#[must_use]
pub fn conductor_terms<S: Spectrum>(cos_i: f32, terms: ConductorTerms<S>) -> S {
    // Four channels per step (one SSE register for RGB): the square roots and the division run
    // once for all channels, with the same operations as the one-channel form, so the same bits.
    let c = F4::splat(cos_i.clamp(0.0, 1.0));
    let mut out = terms.n2_minus_k2;
    let mut base = 0;
    while base < S::CHANNELS {
        let a_ = F4::load(&terms.n2_minus_k2, base);
        let b_ = F4::load(&terms.four_n2k2, base);
        conductor_wide(c, a_, b_).store(&mut out, base);
        base += 4;
    }
    out
}

/// The closed form of [`conductor_terms`] in every lane of a register, for a clamped cosine
/// `c` and the index terms `η² - κ²`, `4 η² κ²` (channels or shading points as lanes).
#[inline(always)]
fn conductor_wide<W: Wide>(c: W, n2_minus_k2: W, four_n2k2: W) -> W {
    let c2 = c * c;
    let s2 = W::splat(1.0) - c2;
    let s4 = s2 * s2;
    let two_c = c * 2.0;
    let t0 = n2_minus_k2 - s2;
    let a2b2 = (t0 * t0 + four_n2k2).sqrt();
    let a = ((a2b2 + t0) * 0.5).max(0.0).sqrt();
    let t1 = a2b2 + c2;
    let t2 = a * two_c;
    let t3 = a2b2 * c2 + s4;
    let t4 = t2 * s2;
    let f = (t1 - t2) * t3 / ((t1 + t2) * (t3 + t4)).max(f32::MIN_POSITIVE);
    f.clamp_keep_nan(0.0, 1.0)
}

/// [`dielectric`] at eight cosines, lane `l` bit for bit `dielectric(cos_i[l], eta)`.
#[inline(always)]
pub(crate) fn dielectric_lanes(cos_i: F8, eta: f32) -> F8 {
    let c = cos_i.clamp_keep_nan(0.0, 1.0);
    let g2 = c * c + (eta * eta - 1.0);
    let g = g2.sqrt();
    let e2c = c * (eta * eta);
    let (a, b) = (c - g, c + g);
    let (p, q) = (e2c - g, e2c + g);
    let (aq, pb, bq) = (a * q, p * b, b * q);
    let r = ((aq * aq + pb * pb) * 0.5 / (bq * bq).max(f32::MIN_POSITIVE)).min(1.0);
    // `!(g2 > 0)`: total internal reflection (and NaN) reflect everything, as in `dielectric`.
    g2.gt(F8::splat(0.0)).select(r, F8::splat(1.0))
}

/// [`schlick`] at eight cosines, lane `l` bit for bit `schlick(cos_i[l], f0)`.
#[inline(always)]
pub(crate) fn schlick_lanes(cos_i: F8, f0: f32) -> F8 {
    let m = F8::splat(1.0) - cos_i.clamp_keep_nan(0.0, 1.0);
    let m2 = m * m;
    F8::splat(f0) + m2 * m2 * m * (1.0 - f0)
}

/// One channel of [`conductor_terms`] at eight cosines: lane `l` is bit for bit channel `c`
/// of `conductor_terms(cos_i[l], terms)` when `n2_minus_k2`, `four_n2k2` are that channel's.
#[inline(always)]
pub(crate) fn conductor_channel_lanes(cos_i: F8, n2_minus_k2: f32, four_n2k2: f32) -> F8 {
    conductor_wide(
        cos_i.clamp_keep_nan(0.0, 1.0),
        F8::splat(n2_minus_k2),
        F8::splat(four_n2k2),
    )
}

/// Normal-incidence reflectance of a dielectric, `((η - 1) / (η + 1))²`.
#[inline]
#[must_use]
pub fn ior_to_f0(eta: f32) -> f32 {
    let r = (eta - 1.0) / (eta + 1.0);
    r * r
}

/// The index `η >= 1` whose normal-incidence reflectance is `f0` (`0 <= f0 < 1`).
#[inline]
#[must_use]
pub fn f0_to_ior(f0: f32) -> f32 {
    let r = libm::sqrtf(f0.clamp(0.0, 0.999_999));
    (1.0 + r) / (1.0 - r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Complex arithmetic in f64, written independently of the closed form above: the
    /// s- and p- amplitude coefficients from Snell's law with complex cos_t.
    fn conductor_f64(cos_i: f64, n: f64, k: f64) -> f64 {
        #[derive(Clone, Copy)]
        struct C(f64, f64);
        let mul = |a: C, b: C| C(a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        let div = |a: C, b: C| {
            let d = b.0 * b.0 + b.1 * b.1;
            C((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
        };
        let sqrt = |a: C| {
            let r = (a.0 * a.0 + a.1 * a.1).sqrt();
            let re = ((r + a.0) / 2.0).sqrt();
            let im = ((r - a.0) / 2.0).sqrt().copysign(a.1);
            C(re, im)
        };
        let eta = C(n, k);
        let sin2_i = 1.0 - cos_i * cos_i;
        let eta2 = mul(eta, eta);
        let sin2_t = div(C(sin2_i, 0.0), eta2);
        let cos_t = sqrt(C(1.0 - sin2_t.0, -sin2_t.1));
        let ci = C(cos_i, 0.0);
        let e_ct = mul(eta, cos_t);
        let rs = div(C(ci.0 - e_ct.0, -e_ct.1), C(ci.0 + e_ct.0, e_ct.1));
        let e_ci = mul(eta, ci);
        let rp = div(
            C(e_ci.0 - cos_t.0, e_ci.1 - cos_t.1),
            C(e_ci.0 + cos_t.0, e_ci.1 + cos_t.1),
        );
        let n2 = |a: C| a.0 * a.0 + a.1 * a.1;
        0.5 * (n2(rs) + n2(rp))
    }

    /// The one-channel form the vectorised [`conductor_terms`] must reproduce bit for bit.
    fn conductor_terms_scalar(cos_i: f32, a_: f32, b_: f32) -> f32 {
        let c = cos_i.clamp(0.0, 1.0);
        let (c2, two_c) = (c * c, 2.0 * c);
        let s2 = 1.0 - c2;
        let s4 = s2 * s2;
        let t0 = a_ - s2;
        let a2b2 = libm::sqrtf(t0 * t0 + b_);
        let a = libm::sqrtf((0.5 * (a2b2 + t0)).max(0.0));
        let t1 = a2b2 + c2;
        let t2 = a * two_c;
        let t3 = a2b2 * c2 + s4;
        let t4 = t2 * s2;
        let f = (t1 - t2) * t3 / ((t1 + t2) * (t3 + t4)).max(f32::MIN_POSITIVE);
        f.clamp(0.0, 1.0)
    }

    #[test]
    fn vectorised_conductor_is_the_one_channel_form_per_channel() {
        for i in 0..=200 {
            let cos = i as f32 / 200.0;
            for (eta, k) in [
                (Vec3::new(0.27, 0.68, 1.22), Vec3::new(3.61, 2.63, 2.29)),
                (Vec3::new(1.5, 0.05, 3.0), Vec3::new(0.0, 4.0, 0.1)),
            ] {
                let t = ConductorTerms::new(eta, k);
                let v = conductor_terms(cos, t);
                let w = conductor_terms(cos, ConductorTerms::new([eta.x; 5], [k.x; 5]));
                for c in 0..3 {
                    let want = conductor_terms_scalar(cos, t.n2_minus_k2[c], t.four_n2k2[c]);
                    assert_eq!(v[c].to_bits(), want.to_bits(), "cos {cos} channel {c}");
                }
                assert!(w.iter().all(|x| x.to_bits() == v.x.to_bits()));
            }
        }
    }

    #[test]
    fn lane_forms_are_the_scalar_forms_bit_for_bit() {
        let mut cos = [0.0f32; 8];
        let specials = [f32::NAN, -0.5, 0.0, 1e-30, 1.0, 1.5, f32::INFINITY, -0.0];
        let terms = ConductorTerms::new(Vec3::new(0.27, 0.68, 1.22), Vec3::new(3.61, 2.63, 2.29));
        for round in 0..40 {
            for (l, c) in cos.iter_mut().enumerate() {
                *c = if round == 0 {
                    specials[l]
                } else {
                    ((round * 8 + l) as f32 * 0.618_034).fract()
                };
            }
            let c8 = F8::load(&cos);
            for eta in [1.0f32, 1.0 / 1.5, 1.33, 2.95] {
                let d = dielectric_lanes(c8, eta).to_array();
                let s = schlick_lanes(c8, eta * 0.1).to_array();
                for l in 0..8 {
                    assert_eq!(d[l].to_bits(), dielectric(cos[l], eta).to_bits(), "{cos:?}");
                    assert_eq!(s[l].to_bits(), schlick(cos[l], eta * 0.1).to_bits());
                }
            }
            for ch in 0..3 {
                let v = conductor_channel_lanes(c8, terms.n2_minus_k2[ch], terms.four_n2k2[ch]);
                for (l, v) in v.to_array().iter().enumerate() {
                    let want = conductor_terms(cos[l], terms)[ch];
                    assert_eq!(v.to_bits(), want.to_bits(), "cos {} channel {ch}", cos[l]);
                }
            }
        }
    }

    #[test]
    fn copper_normal_incidence_matches_reference() {
        // docs/reference.md §4: eta = (0.2004, 0.9240, 1.1022), k = (3.9129, 2.4528, 2.1422)
        // -> F0 = (0.952, 0.620, 0.511).
        let f0 = conductor(
            1.0,
            Vec3::new(0.2004, 0.9240, 1.1022),
            Vec3::new(3.9129, 2.4528, 2.1422),
        );
        for (got, want) in f0.to_array().iter().zip([0.952, 0.620, 0.511]) {
            assert!((got - want).abs() < 1.5e-3, "{f0:?}");
        }
    }

    #[test]
    fn conductor_matches_complex_arithmetic() {
        for (n, k) in [
            (0.2004, 3.9129),
            (1.1022, 2.1422),
            (2.95, 0.195),
            (0.07, 1.3),
            (1.0, 0.0),
        ] {
            // cos = 0 on an index-matched interface is 0/0 in the reference; start just above.
            for i in 0..=50 {
                let c = (i as f32 / 50.0).max(1e-3);
                let got = conductor(c, n, k);
                let want = conductor_f64(c as f64, n as f64, k as f64);
                assert!(
                    (got as f64 - want).abs() < 2e-5,
                    "n={n} k={k} cos={c}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn dielectric_is_conductor_with_zero_k() {
        for eta in [1.0, 1.33, 1.5, 1.77, 2.95] {
            for i in 0..=40 {
                let c = (i as f32 / 40.0).max(1e-3);
                let d = dielectric(c, eta);
                let want = conductor_f64(c as f64, eta as f64, 0.0);
                assert!(
                    (d as f64 - want).abs() < 2e-6,
                    "eta={eta} cos={c}: {d} vs {want}"
                );
            }
        }
    }

    #[test]
    fn dielectric_limits() {
        assert!((dielectric(1.0, 1.5) - 0.04).abs() < 1e-7);
        assert_eq!(dielectric(0.0, 1.5), 1.0);
        assert!(
            dielectric(0.7, 1.0) < 1e-6,
            "index-matched interface reflects nothing"
        );
        // Total internal reflection beyond the critical angle going from n = 1.5 into air.
        assert_eq!(dielectric(0.5, 1.0 / 1.5), 1.0);
        assert!((ior_to_f0(f0_to_ior(0.244)) - 0.244).abs() < 1e-6);
    }

    #[test]
    fn schlick_limits() {
        assert_eq!(schlick(1.0, 0.05), 0.05);
        assert_eq!(schlick(0.0, 0.05), 1.0);
        assert!(schlick(-3.0, 0.05).is_finite() && schlick(7.0, 0.05) == 0.05);
    }
}
