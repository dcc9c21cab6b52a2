//! Measured optics: spectra on a fixed visible grid, the tables they come from, and their
//! integration to the linear-sRGB channels a renderer sees.
//!
//! The renderer's colours are linear sRGB (Rec. 709 primaries, D65 white = `(1, 1, 1)`). A
//! reflectance spectrum `R(λ)` is seen as `c = Σ_λ w_c(λ) R(λ)` per channel, where `w_c` are
//! the CIE 1931 2° colour-matching functions under D65 taken to sRGB ([`cie`]). Quantities that
//! are not linear in the spectrum (the Fresnel factor of a metal, a film's reflectance) are
//! computed per wavelength first and integrated afterwards, never evaluated at three
//! wavelengths.
//!
//! - [`tsv`]: reads a tab-separated spectral table (the files in `patina-core/data/optics/`, or
//!   a user's), resampled onto [`BANDS`] 5 nm bands from 380 to 780 nm.
//! - [`cie`]: the CIE observer and D65, spectra to CIE XYZ and to linear sRGB.
//! - [`complex`]: the minimal `f64` complex number of indices of refraction.
//! - [`film_table`]: the film of [`thin_film`] on a metal in RGB, tabulated over thickness and
//!   angle once per material.
//! - [`thin_film`]: reflectance of an absorbing film on a conductor (the interference colours
//!   of a young oxide on copper): coherent, incoherent and averaged over a rough thickness.
//! - [`measured`]: the measured data the presets are derived from (copper, Cu₂O and CuO n,k;
//!   USGS reflectance spectra of cuprite and malachite), each with its source.
//! - [`derive`](mod@derive): RGB parameters from spectra: a conductor's `(η, k)` per channel fitted to its
//!   spectrally integrated Fresnel curve, and a layer's Kubelka-Munk `K`, `S` from a measured
//!   `R∞` and the absorption of its `n, k`.
//!
//! ```
//! use patina_core::optics::{cie, measured};
//!
//! // Powdered cuprite (USGS HS127.3B, 74-250 µm): near-black, CIELAB L* ≈ 23 under D65.
//! let lab = cie::lab(cie::xyz(&measured::cuprite_usgs_hs127_3b()));
//! assert!((lab[0] - 23.2).abs() < 0.5);
//! ```

pub mod cie;
pub mod complex;
pub mod derive;
pub mod film_table;
pub mod measured;
pub mod thin_film;
pub mod tsv;

pub use complex::Complex;

/// Number of spectral bands: 380 to 780 nm in steps of [`STEP_NM`].
pub const BANDS: usize = 81;

/// Wavelength of the first band, nm.
pub const FIRST_NM: f32 = 380.0;

/// Band spacing, nm (CIE 015:2018 recommends 5 nm or finer for colorimetric sums).
pub const STEP_NM: f32 = 5.0;

/// A quantity sampled at the [`BANDS`] wavelengths; also a [`crate::Spectrum`], so the
/// library's per-channel math (Fresnel, Kubelka-Munk) runs on it directly.
pub type Bands = [f32; BANDS];

/// The wavelength of band `i`, nm.
#[inline]
#[must_use]
pub fn wavelength_nm(i: usize) -> f32 {
    FIRST_NM + STEP_NM * i as f32
}
