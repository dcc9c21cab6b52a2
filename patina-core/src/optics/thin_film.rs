//! Reflectance of one absorbing film on an absorbing substrate: thin-film interference, as in
//! the first weeks of copper tarnish (10-150 nm of Cu₂O on Cu).
//!
//! # Model
//!
//! Three media: a non-absorbing *ambient* of real index `n0` (1 for air) on top, a *film* of
//! complex index `ñ1 = n1 + i k1` and thickness `d`, and a semi-infinite *substrate* `ñ2`.
//! `k >= 0` is absorption: a wave `exp(i(ñ k0 z - ωt))` decays along `+z` (the convention of
//! Heavens and of the `tmm` package; Born & Wolf write `n(1 + iκ)` for the same thing).
//! Light of vacuum wavelength `λ` arrives from the ambient at `cos θ0`; `d` and `λ` are in nm.
//! Every index is the one at the wavelength asked for: dispersion is the caller's table.
//!
//! **Normal wavenumbers.** Snell's law keeps `n0 sin θ0` across every interface, so each
//! medium's *normal index* is `η_j = ñ_j cos θ_j = sqrt(ñ_j² - n0² sin² θ0)`, the same as
//! `ñ_j sqrt(1 - (n0 sin θ0 / ñ_j)²)` without the division. Which square root: for a passive
//! medium `Im ñ² = 2nk >= 0`, so `ñ² - n0² sin² θ0` lies in the closed upper half-plane and its
//! principal root lies in the closed first quadrant: `Im η >= 0` (the wave decays away from
//! the interface) and `Re η >= 0` (it carries power away). That is the forward wave by the
//! criterion of S. J. Byrnes, "Multilayer optical calculations", arXiv:1603.02720, appendix D,
//! which `tmm` applies. A lossless medium under total internal reflection gives a negative
//! real radicand; [`Complex::sqrt`] maps it to `+i sqrt(..)`, the decaying evanescent wave.
//!
//! **Interfaces** (Fresnel amplitude coefficients, Born & Wolf, *Principles of Optics*, §1.5,
//! with complex indices), from medium `i` to medium `f`:
//!
//! ```text
//! r_s = (η_i - η_f) / (η_i + η_f)
//! r_p = (ñ_f² η_i - ñ_i² η_f) / (ñ_f² η_i + ñ_i² η_f)
//! ```
//!
//! `r_p` has `tmm`'s sign (`-r_s` at normal incidence). Only `|r|²` is reported, and the Airy
//! sum below is the same whichever sign convention both interfaces share.
//!
//! **Coherent film** ([`coherent`]): the multiple reflections inside the film add as
//! amplitudes (Airy summation; Born & Wolf §1.6, and for absorbing films O. S. Heavens,
//! *Optical Properties of Thin Solid Films*, Butterworths 1955):
//!
//! ```text
//! r = (r01 + r12 E) / (1 + r01 r12 E),   E = e^{2iβ},   β = 2π d η1 / λ,   R = |r|²
//! ```
//!
//! `|E| = exp(-4π d Im η1 / λ)` is the round trip's amplitude attenuation, `arg E` its phase.
//! The result does not depend on the film's root: `η1 -> -η1` turns `r01` into `1/r01`,
//! `r12` into `1/r12` and `E` into `1/E`, and `r` is unchanged.
//!
//! **Incoherent film** ([`incoherent`]): the reflections add as intensities,
//!
//! ```text
//! R = R01 + T01 T10 R12 P² / (1 - R10 R12 P²),   P = exp(-4π d Im η1 / λ) = |E|
//! ```
//!
//! with `P` the single pass's intensity transmission, `R10 = R01`, and `T01 T10 = |t01 t10|²
//! = |1 - r01²|²` (the Poynting factors `Re η1 / Re η0` of `T01` and its inverse in `T10`
//! cancel, and `t01 t10 = 1 - r01²` is Stokes' relation). This is `tmm`'s `inc_tmm` for three
//! incoherent layers (Byrnes, op. cit.; C. C. Katsidis and D. I. Siapkas, Appl. Opt. 41, 3978,
//! 2002).
//! It is exactly the average of the coherent `R` over the phase of `E` at fixed `|E|`: with
//! `g = -r01 r12` and `A = (1 - r01²) r12`, the Airy sum is `r = r01 + A E / (1 - g E)`, and
//!
//! ```text
//! |r|² = R_inc(|E|) + 2 Re[B E / (1 - g E)],   B = r01* A + g |A|² |E|² / (1 - |g|² |E|²),
//! ```
//!
//! whose second term is the interference: harmonics `B g^(m-1) E^m`, `m = 1, 2, ...` of the
//! round-trip phase, each averaging to zero. Caveat: a real film's phase cannot vary while `|E|`
//! stays put, and for an absorbing film much thinner than a fringe period (below) the average
//! over unrealisable phases is not a reflectance: it can exceed 1 (1.015 for a `1.2 + 0.02i`
//! film on a `0.05 + 5i` metal at 85°, p, `d -> 0`; `tmm` gives the same). A scan over
//! `n1 = 1-4`, `k1 = 0-2`, 0-89.9°, metal and dielectric substrates found `R <= 1` wherever
//! `d >= Λ/4`.
//!
//! **Rough film** ([`averaged`]): the film's thickness varies across the pixel as a Gaussian
//! of mean `μ` and standard deviation `σ`; the mass below `d = 0` is bare substrate (the
//! Gaussian is clamped, not renormalised: where the roughness exceeds the thickness there are
//! holes). The coherent `R` is averaged over that distribution. The `m`-th interference
//! harmonic oscillates with period `Λ/m` in `d`, `Λ = λ / (2 Re η1)` ([`Interfaces::period_nm`]),
//! and the Gaussian damps its average by `exp(-(m ω σ)²/2)`, `ω = 2π/Λ`. So the average goes to
//! the coherent `R(μ)` as `σ -> 0` and to the thickness-averaged incoherent `R` once
//! `σ >~ Λ` (the fundamental is then damped by `exp(-2π²) = 3e-9`). The quadrature:
//!
//! 1. Harmonics with `m ω σ >= 7.43` average to below `exp(-7.43²/2) = 1e-12` (for an
//!    absorbing film times `exp((m ω σ v)²/2)`, `v = Im η1 / Re η1 ≈ k1/n1`: still below 1e-9
//!    for `v <= 1/2`) and are dropped from the integrand exactly: being a geometric series, what is kept is the
//!    closed form `R_inc + 2 Re[B E (1 - (gE)^(m_c - 1)) / (1 - gE)]`, `m_c` the first dropped
//!    harmonic. (`m_c = 1` leaves `R_inc`, no harmonic kept.)
//! 2. What is kept oscillates by at most 7.43 radians per `σ` of thickness, whatever `σ` and
//!    however sharp the film's resonances are. The trapezoid rule in `t = (d - μ)/σ` on
//!    `[-5.5, 5.5]` with 27 nodes (step `h = 0.42`) integrates `e^{iat} e^{-t²/2}` with an
//!    aliasing error `~exp(-(2π/h - a)²/2) < 2e-12` for `a <= 7.43`; the Gaussian beyond
//!    ±5.5 holds 4e-8 of the mass, and the weights are normalised over the nodes.
//!    (Gauss-Hermite on the same integrand: order 27 was off by 4e-5, order 32 by 6e-7, where
//!    this rule is off by 4e-8 (`σ <= 0.2 μ`): its nodes are placed for polynomials, and the
//!    integrand is a trigonometric one.)
//! 3. The clamped mass `Φ(-μ/σ)` is weighted with the exact bare-substrate `R(0)`, not with
//!    the band-limited integrand at `d = 0`.
//!
//! Plain Gauss-Hermite on the coherent `R` does not work: the harmonics' amplitudes fall only
//! as `|g|^m` (`|g| ≈ 0.45` for Cu₂O on copper at 550 nm, normal incidence; near 0.9 for a
//! lossless film at 80°), all of them are in the integrand, and a fixed rule aliases the ones it
//! cannot resolve. At `σ = Λ/2` (`μ >= 5σ`) order 32 was off by up to 2e-2 and order 64 by
//! 5e-2, while the true interference term is down to `exp(-π²/2) = 0.7%` of its amplitude.
//!
//! What step 1 loses is the thinnest part of a rough film's distribution: where the density at
//! `d = 0+` is not negligible, the patches `0 < d < Λ` keep high harmonics that the Gaussian
//! does not damp (they are cut off by the edge, not averaged). Measured against a brute-force
//! 100 000-node quadrature of `coherent` (`thin_film_cases --accuracy`: Cu₂O-like films at 400,
//! 550 and 650 nm on copper, a lossless film on copper, two films on glass; 0-80°, s and p,
//! μ = 5-1200 nm), the worst `|ΔR|`:
//!
//! | `σ/μ`        | 0.05   | 0.1    | 0.2    | 1/3    | 0.5    | 1.0    |
//! |--------------|--------|--------|--------|--------|--------|--------|
//! | worst `|ΔR|` | 6e-9   | 6e-9   | 4e-8   | 1.7e-4 | 1.0e-3 | 1.3e-2 |
//!
//! **Domain.** `cos θ0` is clamped to `[0, 1]`; `cos θ0 = 0` (and NaN) is grazing incidence,
//! which reflects everything (`R = 1`, the limit of every stack, since `r01 -> -1`). A negative
//! or NaN thickness counts as 0. `λ > 0`; `n0 > 0` real; `n >= 0`, `k >= 0` for film and
//! substrate (passive media), not both zero. Nothing panics; outside the domain, or exactly at
//! a lossless film's critical angle (a film of lower index than the ambient), the result may
//! be NaN.
//!
//! **Cost.** [`FilmStack::at`] (two complex square roots, four Fresnel coefficients) is the
//! per-wavelength-and-angle part; [`Interfaces::coherent`] and [`Interfaces::incoherent`] are
//! then one complex exponential (or one real one) and a few complex divisions per thickness;
//! [`Interfaces::averaged`] is 27 thickness evaluations. Measured with
//! `cargo run --release -p patina-core --example thin_film_cases -- --time` (fastest of five
//! runs, on the 2-core development VM while other builds ran: load 3.5): `FilmStack::at`
//! ≈ 120 ns, `Interfaces::coherent` ≈ 55 ns per thickness, so the free [`coherent`] ≈ 170 ns,
//! [`incoherent`] ≈ 140 ns and [`averaged`] ≈ 2.7 µs per wavelength and angle. No allocation.
//!
//! ```
//! use patina_core::optics::thin_film::{coherent, FilmStack};
//! use patina_core::optics::Complex;
//!
//! // Cu2O-like oxide on copper at 550 nm, normal incidence: 25 nm of it is near the first dark
//! // fringe (bare copper reflects 0.92 there).
//! let stack = FilmStack::in_air(Complex::new(3.1, 0.19), Complex::new(0.25, 3.4));
//! let bare = coherent(&stack, 0.0, 550.0, 1.0).unpolarized();
//! let tarnished = coherent(&stack, 25.0, 550.0, 1.0).unpolarized();
//! assert!(bare > 0.9 && tarnished < 0.35);
//! ```

// `!(x > 0.0)` is deliberate: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::complex::Complex;
use core::f64::consts::PI;

/// Ambient, film and substrate indices at one wavelength.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilmStack {
    /// Real refractive index of the medium the light comes from (1.0 for air).
    pub ambient: f64,
    /// Complex index `n + ik` of the film (`k >= 0` absorbs).
    pub film: Complex,
    /// Complex index `n + ik` of the semi-infinite substrate.
    pub substrate: Complex,
}

/// A reflectance for s- (TE) and p- (TM) polarised light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polarized {
    /// Reflectance for light polarised perpendicular to the plane of incidence.
    pub s: f64,
    /// Reflectance for light polarised in the plane of incidence.
    pub p: f64,
}

impl Polarized {
    /// The reflectance for unpolarised light, `(s + p) / 2`.
    #[inline]
    #[must_use]
    pub fn unpolarized(self) -> f64 {
        0.5 * (self.s + self.p)
    }
}

/// The thickness-independent part of a [`FilmStack`] at one wavelength and angle: both
/// interfaces' Fresnel coefficients and the film's phase constant. Build once per wavelength
/// and angle with [`FilmStack::at`], then evaluate any number of thicknesses.
#[derive(Clone, Copy, Debug)]
pub struct Interfaces {
    /// `[s, p]`.
    pol: [Pol; 2],
    /// `4π η1 / λ` (nm⁻¹): `E = exp(i kappa d)`.
    kappa: Complex,
    grazing: bool,
}

#[derive(Clone, Copy, Debug)]
struct Pol {
    r01: Complex,
    r12: Complex,
}

/// Harmonics damped by the thickness distribution to below `exp(-KEPT_PHASE² / 2) = 1e-12`
/// are dropped: `KEPT_PHASE = sqrt(2 ln 1e12)`.
const KEPT_PHASE: f64 = 7.4338;
/// Trapezoid nodes over `t = (d - μ)/σ in [-HALF_WIDTH, HALF_WIDTH]`.
const NODES: usize = 27;
const HALF_WIDTH: f64 = 5.5;
/// Beyond this many harmonics the first dropped one is `(gE)^m ~ 0` anyway, and the count
/// must fit a `u32` exponent.
const MAX_HARMONIC: f64 = 1.0e6;

impl FilmStack {
    /// A film on a substrate under air (`ambient = 1`).
    #[inline]
    #[must_use]
    pub const fn in_air(film: Complex, substrate: Complex) -> FilmStack {
        FilmStack {
            ambient: 1.0,
            film,
            substrate,
        }
    }

    /// The stack's interfaces at vacuum wavelength `wavelength_nm`, for light arriving from the
    /// ambient at `cos_theta` (clamped to `[0, 1]`) from the normal.
    #[must_use]
    pub fn at(&self, wavelength_nm: f64, cos_theta: f64) -> Interfaces {
        let c0 = cos_theta.clamp(0.0, 1.0);
        if !(c0 > 0.0) {
            let dummy = Pol {
                r01: -Complex::ONE,
                r12: Complex::ZERO,
            };
            return Interfaces {
                pol: [dummy; 2],
                kappa: Complex::ZERO,
                grazing: true,
            };
        }
        let n0 = self.ambient;
        // n0² sin² θ0, with 1 - c² factored so that it does not cancel near normal incidence.
        let s2 = n0 * n0 * (1.0 - c0) * (1.0 + c0);
        let (n1_2, n2_2) = (self.film * self.film, self.substrate * self.substrate);
        let eta0 = Complex::real(n0 * c0);
        let eta1 = (n1_2 - Complex::real(s2)).sqrt();
        let eta2 = (n2_2 - Complex::real(s2)).sqrt();
        let n0_2 = Complex::real(n0 * n0);
        let s = Pol {
            r01: (eta0 - eta1) / (eta0 + eta1),
            r12: (eta1 - eta2) / (eta1 + eta2),
        };
        let p = Pol {
            r01: (n1_2 * eta0 - n0_2 * eta1) / (n1_2 * eta0 + n0_2 * eta1),
            r12: (n2_2 * eta1 - n1_2 * eta2) / (n2_2 * eta1 + n1_2 * eta2),
        };
        Interfaces {
            pol: [s, p],
            kappa: eta1.scale(4.0 * PI / wavelength_nm),
            grazing: false,
        }
    }
}

impl Interfaces {
    /// The thickness period of the film's interference fringes, `λ / (2 Re η1)` in nm
    /// (`λ / (2 n1 cos θ1)` for a weakly absorbing film); infinite where the wave in the film
    /// is evanescent, or at grazing incidence.
    #[inline]
    #[must_use]
    pub fn period_nm(&self) -> f64 {
        if self.kappa.re > 0.0 {
            2.0 * PI / self.kappa.re
        } else {
            f64::INFINITY
        }
    }

    /// `E = exp(i kappa d)`: the round trip's amplitude factor.
    #[inline]
    fn round_trip(&self, thickness_nm: f64) -> Complex {
        (Complex::I * self.kappa.scale(thickness_nm.max(0.0))).exp()
    }

    /// Coherent reflectance of a film `thickness_nm` thick (the Airy sum; see the module doc).
    #[inline]
    #[must_use]
    pub fn coherent(&self, thickness_nm: f64) -> Polarized {
        if self.grazing {
            return Polarized { s: 1.0, p: 1.0 };
        }
        let e = self.round_trip(thickness_nm);
        let [s, p] = self
            .pol
            .map(|q| ((q.r01 + q.r12 * e) / (Complex::ONE + q.r01 * q.r12 * e)).norm_sqr());
        Polarized { s, p }
    }

    /// Incoherent reflectance of a film `thickness_nm` thick: the multiple reflections added
    /// as intensities, with the film's single-pass attenuation (see the module doc).
    #[inline]
    #[must_use]
    pub fn incoherent(&self, thickness_nm: f64) -> Polarized {
        if self.grazing {
            return Polarized { s: 1.0, p: 1.0 };
        }
        let rho2 = libm::exp(-2.0 * self.kappa.im * thickness_nm.max(0.0));
        let [s, p] = self.pol.map(|q| Harmonics::new(q).incoherent(rho2).0);
        Polarized { s, p }
    }

    /// Coherent reflectance averaged over a Gaussian distribution of thickness, mean
    /// `mean_nm`, standard deviation `sigma_nm`, clamped at zero (see the module doc for the
    /// model, the quadrature and its accuracy). `sigma_nm <= 0` (or NaN) is [`Self::coherent`].
    #[must_use]
    pub fn averaged(&self, mean_nm: f64, sigma_nm: f64) -> Polarized {
        let mean = mean_nm.max(0.0);
        if self.grazing || !(sigma_nm > 0.0) {
            return self.coherent(mean);
        }
        let sigma = sigma_nm;
        let h = [Harmonics::new(self.pol[0]), Harmonics::new(self.pol[1])];
        // First dropped harmonic m_c; `None` keeps all of them.
        let first_dropped = {
            let m = libm::ceil(KEPT_PHASE / (self.kappa.re * sigma)).max(1.0);
            (m <= MAX_HARMONIC).then_some(m as u32)
        };
        // (gE)^(m_c - 1) = g^(m_c - 1) E^(m_c - 1): the first factor once, the second per node.
        let g_pow = first_dropped.map(|m| [h[0].g.powu(m - 1), h[1].g.powu(m - 1)]);
        let kept = |d: f64| -> [f64; 2] {
            let e = self.round_trip(d);
            let rho2 = e.norm_sqr();
            let tail = match (first_dropped, g_pow) {
                (Some(m), Some(gp)) => {
                    // A few multiplications are cheaper than exp and sincos.
                    let e_pow = if m <= 17 {
                        e.powu(m - 1)
                    } else {
                        self.round_trip(d * f64::from(m - 1))
                    };
                    [gp[0] * e_pow, gp[1] * e_pow]
                }
                _ => [Complex::ZERO; 2],
            };
            [h[0].kept(e, rho2, tail[0]), h[1].kept(e, rho2, tail[1])]
        };

        let step = 2.0 * HALF_WIDTH / (NODES - 1) as f64;
        let (mut sum, mut weights) = ([0.0; 2], 0.0);
        for j in 0..NODES {
            let t = -HALF_WIDTH + step * j as f64;
            let w = libm::exp(-0.5 * t * t);
            let r = kept(mean + sigma * t);
            sum[0] += w * r[0];
            sum[1] += w * r[1];
            weights += w;
        }
        // The clamped mass is bare substrate: exact R(0) there, not the band-limited kept(0),
        // which the nodes at d <= 0 used.
        let bare_mass = 0.5 * libm::erfc(mean / (sigma * core::f64::consts::SQRT_2));
        let bare = self.coherent(0.0);
        let kept0 = kept(0.0);
        Polarized {
            s: sum[0] / weights + bare_mass * (bare.s - kept0[0]),
            p: sum[1] / weights + bare_mass * (bare.p - kept0[1]),
        }
    }
}

/// One polarisation's Airy sum as a series in the round-trip factor `E`: `r = r01 + A E / (1
/// - g E)`, `g = -r01 r12`, `A = (1 - r01²) r12`.
#[derive(Clone, Copy)]
struct Harmonics {
    r01_sq: f64,
    g: Complex,
    g_sq: f64,
    a_sq: f64,
    r01c_a: Complex,
}

impl Harmonics {
    #[inline]
    fn new(q: Pol) -> Harmonics {
        let g = -(q.r01 * q.r12);
        let a = (Complex::ONE - q.r01 * q.r01) * q.r12;
        Harmonics {
            r01_sq: q.r01.norm_sqr(),
            g,
            g_sq: g.norm_sqr(),
            a_sq: a.norm_sqr(),
            r01c_a: q.r01.conj() * a,
        }
    }

    /// `(R_inc, |A|² |E|² / (1 - |g|² |E|²))` for `rho2 = |E|²`.
    #[inline]
    fn incoherent(&self, rho2: f64) -> (f64, f64) {
        let den = 1.0 - self.g_sq * rho2;
        if !(den > 0.0) {
            // R01 = R12 = 1 and no attenuation: nothing gets through either interface.
            return (1.0, 0.0);
        }
        let x = self.a_sq * rho2 / den;
        (self.r01_sq + x, x)
    }

    /// `R_inc + 2 Re[B E (1 - tail) / (1 - g E)]`: the harmonics below the first dropped one,
    /// `tail = (gE)^(m_c - 1)` (zero keeps all: the coherent `R`).
    #[inline]
    fn kept(&self, e: Complex, rho2: f64, tail: Complex) -> f64 {
        let (r_inc, x) = self.incoherent(rho2);
        let b = self.r01c_a + self.g.scale(x);
        let interference = b * e * (Complex::ONE - tail) / (Complex::ONE - self.g * e);
        r_inc + 2.0 * interference.re
    }
}

/// Coherent reflectance of `stack` with a film `thickness_nm` thick, at vacuum wavelength
/// `wavelength_nm`, light arriving at `cos_theta` in the ambient.
#[inline]
#[must_use]
pub fn coherent(
    stack: &FilmStack,
    thickness_nm: f64,
    wavelength_nm: f64,
    cos_theta: f64,
) -> Polarized {
    stack.at(wavelength_nm, cos_theta).coherent(thickness_nm)
}

/// Incoherent reflectance (intensities added, phases random) of `stack` with a film
/// `thickness_nm` thick; arguments as [`coherent`].
#[inline]
#[must_use]
pub fn incoherent(
    stack: &FilmStack,
    thickness_nm: f64,
    wavelength_nm: f64,
    cos_theta: f64,
) -> Polarized {
    stack.at(wavelength_nm, cos_theta).incoherent(thickness_nm)
}

/// Coherent reflectance averaged over a Gaussian thickness distribution (mean
/// `mean_thickness_nm`, standard deviation `sigma_nm`, clamped at zero); other arguments as
/// [`coherent`]. Tends to [`coherent`] as `sigma_nm -> 0` and to [`incoherent`] (averaged over
/// the thickness) once `sigma_nm` exceeds the fringe period [`Interfaces::period_nm`].
#[inline]
#[must_use]
pub fn averaged(
    stack: &FilmStack,
    mean_thickness_nm: f64,
    sigma_nm: f64,
    wavelength_nm: f64,
    cos_theta: f64,
) -> Polarized {
    stack
        .at(wavelength_nm, cos_theta)
        .averaged(mean_thickness_nm, sigma_nm)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::format;

    const CU2O_550: Complex = Complex::new(3.1, 0.19);
    const CU2O_650: Complex = Complex::new(2.9, 0.10);
    const CU2O_400: Complex = Complex::new(2.8, 0.99);
    const CU_600: Complex = Complex::new(0.25, 3.4);
    const CU_450: Complex = Complex::new(1.1, 2.6);
    const CU_700: Complex = Complex::new(0.13, 4.2);

    fn cos_deg(deg: f64) -> f64 {
        libm::cos(deg.to_radians())
    }

    /// `(R_s, R_p)` of a bare interface from a medium of real index `n0` onto `n + ik`, by the
    /// closed real form of the complex Fresnel equations (Born & Wolf §14.2; as written out in
    /// S. Lagarde, "Memo on Fresnel equations", 2013), which uses no complex arithmetic.
    fn fresnel_closed(n0: f64, cos_i: f64, n: f64, k: f64) -> (f64, f64) {
        let (eta, kappa) = (n / n0, k / n0);
        let c = cos_i;
        let (c2, s2) = (c * c, 1.0 - c * c);
        let t0 = eta * eta - kappa * kappa - s2;
        let a2b2 = (t0 * t0 + 4.0 * eta * eta * kappa * kappa).sqrt();
        let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
        let rs = (a2b2 - 2.0 * a * c + c2) / (a2b2 + 2.0 * a * c + c2);
        let rp = rs * (c2 * a2b2 - 2.0 * a * c * s2 + s2 * s2)
            / (c2 * a2b2 + 2.0 * a * c * s2 + s2 * s2);
        (rs, rp)
    }

    /// The clamped-Gaussian average of `f` by a dense midpoint rule over ±8σ.
    fn brute_average(f: impl Fn(f64) -> Polarized, mean: f64, sigma: f64) -> Polarized {
        const N: usize = 40_000;
        let (mut s, mut p, mut w_sum) = (0.0, 0.0, 0.0);
        for j in 0..N {
            let t = -8.0 + 16.0 * (j as f64 + 0.5) / N as f64;
            let w = libm::exp(-0.5 * t * t);
            let r = f((mean + sigma * t).max(0.0));
            s += w * r.s;
            p += w * r.p;
            w_sum += w;
        }
        Polarized {
            s: s / w_sum,
            p: p / w_sum,
        }
    }

    #[track_caller]
    fn assert_close(got: Polarized, want: Polarized, tol: f64, what: &str) {
        assert!(
            (got.s - want.s).abs() <= tol && (got.p - want.p).abs() <= tol,
            "{what}: got {got:?}, want {want:?} (tolerance {tol:e})"
        );
    }

    #[test]
    fn zero_thickness_is_the_bare_substrate() {
        for sub in [CU_600, CU_450, CU_700, Complex::new(1.52, 0.0)] {
            for film in [CU2O_550, CU2O_400, Complex::new(1.38, 0.0)] {
                for ambient in [1.0, 1.33] {
                    let stack = FilmStack {
                        ambient,
                        film,
                        substrate: sub,
                    };
                    for deg in [0.0, 30.0, 60.0, 80.0, 89.0] {
                        let c = cos_deg(deg);
                        let (s, p) = fresnel_closed(ambient, c, sub.re, sub.im);
                        let got = coherent(&stack, 0.0, 550.0, c);
                        assert_close(got, Polarized { s, p }, 1e-12, "d = 0");
                    }
                }
            }
        }
    }

    #[test]
    fn quarter_and_half_wave_films_match_their_closed_forms() {
        // Lossless film n1 on lossless substrate ns at normal incidence.
        for (n0, n1, ns) in [(1.0, 2.0, 1.5), (1.0, 1.38, 1.52), (1.33, 2.3, 1.0)] {
            let stack = FilmStack {
                ambient: n0,
                film: Complex::real(n1),
                substrate: Complex::real(ns),
            };
            let lambda = 550.0;
            let quarter = ((n0 * ns - n1 * n1) / (n0 * ns + n1 * n1)).powi(2);
            let r = coherent(&stack, lambda / (4.0 * n1), lambda, 1.0);
            assert_close(
                r,
                Polarized {
                    s: quarter,
                    p: quarter,
                },
                1e-12,
                "quarter wave",
            );
            let bare = ((n0 - ns) / (n0 + ns)).powi(2);
            for waves in [1.0, 2.0, 7.0] {
                let r = coherent(&stack, waves * lambda / (2.0 * n1), lambda, 1.0);
                assert_close(r, Polarized { s: bare, p: bare }, 1e-12, "half wave");
            }
        }
    }

    #[test]
    fn reflectance_lies_in_the_unit_interval() {
        let films = [1.0, 1.5, 2.2, 3.1, 4.0];
        let ks = [0.0, 0.1, 0.5, 1.0, 2.0];
        let subs = [
            CU_600,
            CU_450,
            CU_700,
            Complex::real(1.5),
            Complex::new(0.05, 5.0),
        ];
        for n in films {
            for k in ks {
                for sub in subs {
                    let stack = FilmStack::in_air(Complex::new(n, k), sub);
                    for deg in [0.0, 20.0, 45.0, 70.0, 85.0, 89.9] {
                        let at = stack.at(500.0, cos_deg(deg));
                        for i in 0..=100 {
                            let d = 5.0 * i as f64;
                            let r = at.coherent(d);
                            for v in [r.s, r.p] {
                                assert!(
                                    (0.0..=1.0 + 1e-12).contains(&v),
                                    "{n}+{k}i {deg}° {d} nm: {r:?}"
                                );
                            }
                            // The incoherent sum is a reflectance only for films at least a
                            // quarter fringe thick (module doc).
                            if d >= 0.25 * at.period_nm() {
                                let r = at.incoherent(d);
                                for v in [r.s, r.p] {
                                    assert!(
                                        (0.0..=1.0 + 1e-12).contains(&v),
                                        "inc {n}+{k}i {deg}° {d} nm: {r:?}"
                                    );
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_thick_absorbing_film_reflects_like_its_top_interface() {
        for (film, sub, lambda) in [(CU2O_550, CU_600, 550.0), (CU2O_400, CU_450, 400.0)] {
            let stack = FilmStack::in_air(film, sub);
            for deg in [0.0, 45.0, 80.0] {
                let c = cos_deg(deg);
                let (s, p) = fresnel_closed(1.0, c, film.re, film.im);
                let top = Polarized { s, p };
                assert_close(coherent(&stack, 1.0e5, lambda, c), top, 1e-12, "coherent");
                assert_close(
                    incoherent(&stack, 1.0e5, lambda, c),
                    top,
                    1e-12,
                    "incoherent",
                );
            }
        }
    }

    #[test]
    fn s_equals_p_at_normal_incidence() {
        for (film, sub) in [(CU2O_550, CU_600), (CU2O_400, CU_450), (CU2O_650, CU_700)] {
            let stack = FilmStack::in_air(film, sub);
            for d in [0.0, 10.0, 40.0, 80.0, 150.0, 300.0] {
                for r in [
                    coherent(&stack, d, 550.0, 1.0),
                    incoherent(&stack, d, 550.0, 1.0),
                ] {
                    assert!((r.s - r.p).abs() < 1e-14, "{d} nm: {r:?}");
                }
            }
        }
    }

    /// A lossless gap of lower index between two equal media, beyond the critical angle: the
    /// wave in the gap is evanescent, and the tunnelled fraction has the closed form
    /// `T = 1 / (1 + ((Y0² + Y1²) / (2 Y0 Y1))² sinh²(k0 α d))`, `α = sqrt(n0² sin² θ0 - n1²)`,
    /// with admittances `Y0 = n0 cos θ0`, `Y1 = α` (s) and `Y0 = n0 / cos θ0`, `Y1 = n1² / α`
    /// (p). The gap's radicand `n1² - n0² sin² θ0` lies on the square root's cut.
    #[test]
    fn frustrated_total_internal_reflection_tunnels_as_its_closed_form() {
        let (n0, n1, lambda) = (1.5, 1.0, 550.0);
        let stack = FilmStack {
            ambient: n0,
            film: Complex::real(n1),
            substrate: Complex::real(n0),
        };
        let c = cos_deg(60.0);
        let sin2 = 1.0 - c * c;
        let alpha = (n0 * n0 * sin2 - n1 * n1).sqrt();
        let k0 = 2.0 * PI / lambda;
        for d in [0.0, 20.0, 50.0, 200.0, 1000.0] {
            let t = |y0: f64, y1: f64| {
                let f = (y0 * y0 + y1 * y1) / (2.0 * y0 * y1);
                1.0 / (1.0 + f * f * libm::sinh(k0 * alpha * d).powi(2))
            };
            let want = Polarized {
                s: 1.0 - t(n0 * c, alpha),
                p: 1.0 - t(n0 / c, n1 * n1 / alpha),
            };
            assert_close(coherent(&stack, d, lambda, c), want, 1e-12, "FTIR");
        }
    }

    /// Every medium's normal index is the forward root (`Re, Im >= 0`), and the coherent sum
    /// would not notice the film's other root (module doc), unlike the attenuation `|E|`.
    #[test]
    fn the_roots_are_the_forward_waves_and_the_films_root_cancels() {
        for film in [
            CU2O_550,
            CU2O_400,
            Complex::real(2.9),
            Complex::real(1.0),
            Complex::new(0.2, 3.0),
        ] {
            for sub in [CU_600, Complex::real(1.5)] {
                let stack = FilmStack {
                    ambient: 1.2,
                    film,
                    substrate: sub,
                };
                for deg in [0.0, 30.0, 60.0, 85.0] {
                    let c = cos_deg(deg);
                    let at = stack.at(500.0, c);
                    assert!(
                        at.kappa.re >= 0.0 && at.kappa.im >= 0.0,
                        "{film:?} {deg}°: {:?}",
                        at.kappa
                    );
                    // The Airy sum with the film's other root, -η1, written out for s.
                    let s2 = 1.44 * (1.0 - c * c);
                    let eta0 = Complex::real(1.2 * c);
                    let eta1 = -(film * film - Complex::real(s2)).sqrt();
                    let eta2 = (sub * sub - Complex::real(s2)).sqrt();
                    let (r01, r12) = ((eta0 - eta1) / (eta0 + eta1), (eta1 - eta2) / (eta1 + eta2));
                    let d = 57.0;
                    let e = (Complex::I * eta1.scale(4.0 * PI * d / 500.0)).exp();
                    let r = ((r01 + r12 * e) / (Complex::ONE + r01 * r12 * e)).norm_sqr();
                    assert!(
                        (r - at.coherent(d).s).abs() < 1e-12,
                        "{film:?} {deg}°: {r} vs {:?}",
                        at.coherent(d)
                    );
                }
            }
        }
    }

    #[test]
    fn incoherent_lossless_film_is_the_intensity_sum_and_the_phase_average() {
        let (n1, ns) = (2.0, 1.5);
        let stack = FilmStack::in_air(Complex::real(n1), Complex::real(ns));
        for deg in [0.0, 40.0, 75.0] {
            let c = cos_deg(deg);
            let at = stack.at(600.0, c);
            // Closed form: R01 + (1 - R01)² R12 / (1 - R01 R12) per polarisation, the
            // interfaces' R from the closed Fresnel form (the film's cos θ1 from Snell).
            let (r01s, r01p) = fresnel_closed(1.0, c, n1, 0.0);
            let c1 = (1.0 - (1.0 - c * c) / (n1 * n1)).sqrt();
            let (r12s, r12p) = fresnel_closed(n1, c1, ns, 0.0);
            let sum = |r01: f64, r12: f64| r01 + (1.0 - r01).powi(2) * r12 / (1.0 - r01 * r12);
            let want = Polarized {
                s: sum(r01s, r12s),
                p: sum(r01p, r12p),
            };
            for d in [0.0, 33.0, 1000.0] {
                assert_close(at.incoherent(d), want, 1e-12, "intensity sum");
            }
            // The coherent R averaged uniformly over one fringe period.
            let period = at.period_nm();
            let n = 4096;
            let (mut s, mut p) = (0.0, 0.0);
            for j in 0..n {
                let r = at.coherent(100.0 + period * j as f64 / n as f64);
                s += r.s / n as f64;
                p += r.p / n as f64;
            }
            assert_close(Polarized { s, p }, want, 1e-12, "phase average");
        }
    }

    #[test]
    fn grazing_and_out_of_range_inputs_are_tamed() {
        let stack = FilmStack::in_air(CU2O_550, CU_600);
        let one = Polarized { s: 1.0, p: 1.0 };
        for c in [0.0, -0.5, f64::NAN] {
            assert_eq!(coherent(&stack, 40.0, 550.0, c), one);
            assert_eq!(incoherent(&stack, 40.0, 550.0, c), one);
            assert_eq!(averaged(&stack, 40.0, 8.0, 550.0, c), one);
        }
        // Approaching grazing incidence continuously.
        let r = coherent(&stack, 40.0, 550.0, 1e-9);
        assert!(r.s > 1.0 - 1e-7 && r.p > 1.0 - 1e-7, "{r:?}");
        assert_eq!(
            coherent(&stack, 40.0, 550.0, 1.5),
            coherent(&stack, 40.0, 550.0, 1.0)
        );
        let bare = coherent(&stack, 0.0, 550.0, 0.7);
        assert_eq!(coherent(&stack, -3.0, 550.0, 0.7), bare);
        assert_eq!(coherent(&stack, f64::NAN, 550.0, 0.7), bare);
        // A film index equal to the ambient's is no film.
        let air = FilmStack::in_air(Complex::ONE, CU_600);
        assert_close(
            coherent(&air, 77.0, 550.0, 0.3),
            coherent(&air, 0.0, 550.0, 0.3),
            1e-12,
            "air film",
        );
    }

    #[test]
    fn averaged_tends_to_coherent_as_sigma_vanishes() {
        for (film, sub) in [
            (CU2O_550, CU_600),
            (CU2O_400, CU_450),
            (Complex::real(2.9), CU_700),
        ] {
            let stack = FilmStack::in_air(film, sub);
            for deg in [0.0, 60.0, 80.0] {
                let at = stack.at(550.0, cos_deg(deg));
                for mean in [0.0, 10.0, 40.0, 150.0] {
                    assert_eq!(at.averaged(mean, 0.0), at.coherent(mean));
                    // At μ = 0 the clamp makes the mean thickness σ/sqrt(2π), not 0.
                    let tol = if mean == 0.0 { 1e-5 } else { 1e-9 };
                    assert_close(
                        at.averaged(mean, 1e-4),
                        at.coherent(mean),
                        tol,
                        "tiny sigma",
                    );
                }
            }
        }
    }

    /// Against a dense brute-force quadrature of `coherent`, where the module doc promises
    /// better than 1e-7 (`σ <= 0.2 μ`), including the sharp fringes of a lossless film at 80°,
    /// and its stated 1.2e-3 at `σ = μ/2`.
    #[test]
    fn averaged_matches_brute_force_quadrature() {
        let cases = [
            (CU2O_550, CU_600, 550.0),
            (CU2O_400, CU_450, 400.0),
            (CU2O_650, CU_700, 650.0),
            (Complex::real(2.9), CU_700, 650.0),
        ];
        let mut worst_half = 0.0f64;
        for (film, sub, lambda) in cases {
            let stack = FilmStack::in_air(film, sub);
            for deg in [0.0, 60.0, 80.0] {
                let at = stack.at(lambda, cos_deg(deg));
                for mean in [20.0, 80.0, 150.0, 600.0] {
                    for ratio in [0.05, 0.1, 0.2] {
                        let sigma = ratio * mean;
                        let want = brute_average(|d| at.coherent(d), mean, sigma);
                        let what = format!("{film:?} {deg}° μ = {mean} σ = {sigma}");
                        assert_close(at.averaged(mean, sigma), want, 1e-7, &what);
                    }
                    let want = brute_average(|d| at.coherent(d), mean, 0.5 * mean);
                    let got = at.averaged(mean, 0.5 * mean);
                    worst_half = worst_half
                        .max((got.s - want.s).abs())
                        .max((got.p - want.p).abs());
                }
            }
        }
        assert!(worst_half < 1.2e-3, "σ = μ/2: worst {worst_half:e}");
    }

    #[test]
    fn averaged_tends_to_incoherent_when_sigma_exceeds_the_period() {
        // Lossless film: the incoherent R does not depend on thickness.
        let glass = FilmStack::in_air(Complex::real(1.46), Complex::real(1.52));
        for deg in [0.0, 50.0] {
            let at = glass.at(550.0, cos_deg(deg));
            let sigma = 2.0 * at.period_nm();
            assert_close(
                at.averaged(20.0 * sigma, sigma),
                at.incoherent(0.0),
                1e-9,
                "glass",
            );
        }
        // Absorbing film: the incoherent R averaged over the same distribution, the clamped
        // mass (d <= 0) being bare substrate; and the truth, the coherent R's brute average.
        let stack = FilmStack::in_air(CU2O_650, CU_700);
        for deg in [0.0, 60.0] {
            let at = stack.at(650.0, cos_deg(deg));
            for (mean, periods) in [(600.0, 1.2), (2000.0, 3.0), (300.0, 1.5)] {
                let sigma = periods * at.period_nm();
                let got = at.averaged(mean, sigma);
                let truth = brute_average(|d| at.coherent(d), mean, sigma);
                let limit = brute_average(
                    |d| {
                        if d > 0.0 {
                            at.incoherent(d)
                        } else {
                            at.coherent(0.0)
                        }
                    },
                    mean,
                    sigma,
                );
                let what = format!("{deg}° μ = {mean} σ = {sigma}");
                if mean / sigma >= 3.0 {
                    // 1e-6: at μ/σ = 4.3 (600 nm, 60°) the thinnest patches still show, 2e-7.
                    assert_close(got, limit, 1e-6, &what);
                    assert_close(got, truth, 1e-6, &what);
                } else {
                    // μ = 300 nm at σ = 1.5 Λ ≈ 170 nm: the thinnest patches' high harmonics
                    // (module doc: 1e-3 at σ = μ/2).
                    assert_close(got, truth, 2e-3, &what);
                }
            }
            // And interference is really gone: far from the coherent value at the mean.
            let sigma = 1.5 * at.period_nm();
            let (a, c) = (at.averaged(2000.0, sigma), at.coherent(2000.0));
            assert!((a.s - c.s).abs() > 1e-3, "{a:?} vs {c:?}");
        }
    }
}
