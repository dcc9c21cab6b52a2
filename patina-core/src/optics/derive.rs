//! RGB parameters derived from measured spectra, for renderers that work in three channels.
//!
//! Two derivations, each integrating per wavelength and fitting the RGB parameters to the
//! integrated result (a per-channel parameter evaluated at one wavelength would miss how the
//! quantity varies across the channel's band):
//!
//! - [`fit_conductor`]: a metal's `(η, k)` per channel such that the conductor Fresnel factor
//!   of those values matches the metal's *spectrally integrated* Fresnel curve `F_c(μ) =
//!   Σ_λ w_c(λ) F(μ; n(λ), k(λ))`: exactly at normal incidence, and as closely as two
//!   parameters allow at other angles (cosine-weighted least squares; [`ConductorFit::max_error`]
//!   reports the worst angle).
//! - [`km_from_reflectance`]: a layer's Kubelka-Munk `K`, `S` per channel from its measured
//!   reflectance of an opaque layer `R∞(λ)` and its absorption `K(λ)` (from `n, k`, see
//!   [`Nk::km_absorption_per_um`]): per wavelength `S(λ) = 2 R∞ K / (1 - R∞)²` (the inversion
//!   of docs/reference.md §1, solved for `S` with `K` given); then per channel `R∞_c` is the
//!   integrated `R∞`, so a thick layer shows exactly the measured colour, and `S_c` is the one
//!   for which a layer of the reference thickness [`KmFit::reference_um`] transmits the
//!   integrated transmittance `T_c = Σ w_c T(λ)`, so the layer hides what is below at the
//!   measured rate. `K_c` follows from `R∞_c` and `S_c`.

use super::cie::{srgb_weights, to_srgb_with};
use super::measured::Nk;
use super::{Bands, BANDS};
use crate::bsdf::fresnel;
use crate::km::{layer_rt, Km};
use core::fmt;
use glam::Vec3;

/// Why a derivation has no RGB answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeriveError {
    /// The integrated quantity lies outside what the RGB model can represent in this channel
    /// (a saturated measured colour outside the sRGB gamut, or a reflectance of 0 or 1).
    OutOfGamut {
        /// What was integrated.
        quantity: &'static str,
        /// Channel: 0 red, 1 green, 2 blue.
        channel: usize,
        /// Its integrated value.
        value: f32,
    },
}

impl fmt::Display for DeriveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DeriveError::OutOfGamut {
                quantity,
                channel,
                value,
            } => write!(
                f,
                "{quantity} integrates to {value} in channel {channel}, outside (0, 1): \
                 the measured colour is outside the sRGB gamut"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DeriveError {}

/// The conductor Fresnel factor at `cos_i`, computed per band and integrated to linear sRGB.
#[must_use]
pub fn conductor_fresnel(nk: &Nk, cos_i: f32) -> Vec3 {
    to_srgb_with(&srgb_weights(), &fresnel::conductor(cos_i, nk.n, nk.k))
}

/// A metal's RGB index fitted to its spectrally integrated Fresnel curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConductorFit {
    /// Real part of the index per channel.
    pub eta: Vec3,
    /// Extinction coefficient per channel.
    pub k: Vec3,
    /// Largest `|F_rgb(μ) - F_c(μ)|` over the fitted angles, any channel.
    pub max_error: f32,
}

/// Cosines at which the Fresnel curves are compared: midpoints of 32 equal steps.
const FIT_COSINES: usize = 32;

/// Fits `(η, k)` per channel to the metal's integrated Fresnel curve (module docs).
///
/// # Errors
///
/// [`DeriveError::OutOfGamut`] if a channel's normal-incidence reflectance is outside (0, 1).
pub fn fit_conductor(nk: &Nk) -> Result<ConductorFit, DeriveError> {
    let weights = srgb_weights();
    let mut target = [Vec3::ZERO; FIT_COSINES];
    for (j, t) in target.iter_mut().enumerate() {
        *t = to_srgb_with(&weights, &fresnel::conductor(fit_cosine(j), nk.n, nk.k));
    }
    let f0 = to_srgb_with(&weights, &fresnel::conductor(1.0, nk.n, nk.k));
    let mut eta = Vec3::ZERO;
    let mut k = Vec3::ZERO;
    let mut max_error = 0.0f32;
    for c in 0..3 {
        let r = f0[c];
        if !(r > 0.0 && r < 1.0) {
            return Err(DeriveError::OutOfGamut {
                quantity: "normal-incidence reflectance",
                channel: c,
                value: r,
            });
        }
        let curve: [f32; FIT_COSINES] = core::array::from_fn(|j| target[j][c]);
        let (n_c, k_c) = fit_channel(f64::from(r), &curve);
        eta[c] = n_c as f32;
        k[c] = k_c as f32;
        for (j, want) in curve.iter().enumerate() {
            let got = fresnel::conductor(fit_cosine(j), eta[c], k[c]);
            max_error = max_error.max((got - want).abs());
        }
    }
    Ok(ConductorFit { eta, k, max_error })
}

fn fit_cosine(j: usize) -> f32 {
    (j as f32 + 0.5) / FIT_COSINES as f32
}

/// `k ≥ 0` for which an index `n + ik` reflects `r` at normal incidence, from
/// `r = ((n - 1)² + k²) / ((n + 1)² + k²)`.
fn k_for(r: f64, n: f64) -> f64 {
    let k2 = (r * (n + 1.0) * (n + 1.0) - (n - 1.0) * (n - 1.0)) / (1.0 - r);
    libm::sqrt(k2.max(0.0))
}

/// One channel: `n` by a scan and golden-section refinement along the curve of indices that
/// reflect `r` at normal incidence (so `F(1)` is exact), minimising the cosine-weighted squared
/// error; that curve ends where `k = 0`, at `n = (1 + √r) / (1 - √r)`.
fn fit_channel(r: f64, curve: &[f32; FIT_COSINES]) -> (f64, f64) {
    let sr = libm::sqrt(r);
    let n_max = (1.0 + sr) / (1.0 - sr);
    let n_min = 1e-3;
    let error = |n: f64| -> f64 {
        let k = k_for(r, n);
        curve
            .iter()
            .enumerate()
            .map(|(j, &want)| {
                let mu = fit_cosine(j);
                let got = fresnel::conductor(mu, n as f32, k as f32);
                let d = f64::from(got - want);
                f64::from(mu) * d * d
            })
            .sum()
    };
    // Scan on a log scale (the useful n of metals spans 0.05-3), then refine the best bracket.
    const SCAN: usize = 200;
    let at = |i: usize| n_min * libm::pow(n_max / n_min, i as f64 / SCAN as f64);
    let best = (0..=SCAN)
        .min_by(|&a, &b| error(at(a)).total_cmp(&error(at(b))))
        .unwrap_or(0);
    let (mut lo, mut hi) = (at(best.saturating_sub(1)), at((best + 1).min(SCAN)));
    const INV_PHI: f64 = 0.618_033_988_749_895;
    for _ in 0..60 {
        let a = hi - INV_PHI * (hi - lo);
        let b = lo + INV_PHI * (hi - lo);
        if error(a) < error(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let n = 0.5 * (lo + hi);
    (n, k_for(r, n))
}

/// A layer's RGB Kubelka-Munk coefficients from spectra, and what they were fitted to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KmFit {
    /// `K` and `S` per µm, per channel.
    pub km: Km<Vec3>,
    /// The integrated `R∞` (the thick layer's colour).
    pub r_inf: Vec3,
    /// The thickness (µm) at which the transmittance was matched: where the layer's
    /// luminance transmittance over black is one half.
    pub reference_um: f32,
    /// The integrated transmittance at `reference_um`, which `km` reproduces.
    pub transmittance: Vec3,
}

/// `K`, `S` per channel from a measured `R∞(λ)` and absorption `K(λ)` per µm (module docs).
///
/// # Errors
///
/// [`DeriveError::OutOfGamut`] if a channel's integrated `R∞` or transmittance is outside
/// (0, 1).
pub fn km_from_reflectance(r_inf: &Bands, absorption: &Bands) -> Result<KmFit, DeriveError> {
    let weights = srgb_weights();
    let scattering = scattering_from_reflectance(r_inf, absorption);
    let transmittance_at =
        |d: f32| -> Bands { core::array::from_fn(|i| layer_rt(absorption[i], scattering[i], d).1) };
    // Luminance weights: the Y row of the CIE observer under D65, normalised.
    let luminance = |t: &Bands| -> f32 {
        let rgb = to_srgb_with(&weights, t);
        0.2126 * rgb.x + 0.7152 * rgb.y + 0.0722 * rgb.z
    };
    // Luminance transmittance falls monotonically with d.
    let reference_um = log_bisect(1e-4, 1e3, |d| luminance(&transmittance_at(d)) > 0.5);
    let transmittance = to_srgb_with(&weights, &transmittance_at(reference_um));
    let r_rgb = to_srgb_with(&weights, r_inf);
    let mut k = Vec3::ZERO;
    let mut s = Vec3::ZERO;
    for c in 0..3 {
        for (quantity, value) in [
            ("R∞", r_rgb[c]),
            ("the reference transmittance", transmittance[c]),
        ] {
            if !(value > 0.0 && value < 1.0) {
                return Err(DeriveError::OutOfGamut {
                    quantity,
                    channel: c,
                    value,
                });
            }
        }
        let ratio = (1.0 - r_rgb[c]) * (1.0 - r_rgb[c]) / (2.0 * r_rgb[c]); // K/S
                                                                            // T(d) of a layer with fixed K/S falls monotonically as S grows.
        s[c] = log_bisect(1e-6, 1e6, |s| {
            layer_rt(ratio * s, s, reference_um).1 > transmittance[c]
        });
        k[c] = ratio * s[c];
    }
    Ok(KmFit {
        km: Km::new_unchecked(k, s),
        r_inf: r_rgb,
        reference_um,
        transmittance,
    })
}

/// The `x` in `[lo, hi]` where `below(x)` turns from true to false, by bisection on `log x`
/// (80 halvings: far below f32's resolution over twelve decades).
fn log_bisect(mut lo: f32, mut hi: f32, below: impl Fn(f32) -> bool) -> f32 {
    for _ in 0..80 {
        let mid = libm::sqrtf(lo * hi);
        if below(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    libm::sqrtf(lo * hi)
}

/// The spectral `S(λ) = 2 R∞ K / (1 - R∞)²` of [`km_from_reflectance`], for spectral hosts.
#[must_use]
pub fn scattering_from_reflectance(r_inf: &Bands, absorption: &Bands) -> Bands {
    let mut s = [0.0; BANDS];
    for i in 0..BANDS {
        let r = r_inf[i];
        s[i] = 2.0 * r * absorption[i] / ((1.0 - r) * (1.0 - r));
    }
    s
}
