//! # patina-core
//!
//! Kubelka-Munk (KM) optics for rendering copper tarnish and patina, after Dorsey & Hanrahan,
//! "Modeling and rendering of metallic patinas" (SIGGRAPH 1996).
//!
//! `no_std`, no allocation. The math is generic over [`Spectrum`]: `f32` (one channel),
//! [`glam::Vec3`] (linear RGB) and `[f32; N]` (N spectral bands).
//!
//! - [`km`]: one layer's reflectance and transmittance ([`km::Km::optics`]) and the
//!   (associative, non-commutative) composition of layers ([`km::Optics::over`]).
//! - [`lanes`]: structure-of-arrays values over [`lanes::LANES`] shading points and the KM
//!   optics over them; [`bsdf::lanes`] is the layered BSDF over lanes.
//! - [`saunderson`]: the correction for the top air/layer interface.
//! - [`bsdf`]: the layered BSDF (`eval` / `sample` / `pdf`) with four specular-coupling models.
//! - [`materials`]: copper and corrosion-product presets, every number with its source.
//! - [`optics`]: measured spectra (n,k, reflectance), their integration to linear sRGB, and
//!   thin-film interference of an oxide film on copper.
//!
//! The usual material in one call, and a BSDF at one shading point:
//!
//! ```
//! use patina_core::glam::Vec3;
//! use patina_core::materials::{copper_under, Mineral};
//! use patina_core::SpecularCoupling;
//!
//! let material = copper_under(&[Mineral::Cuprite, Mineral::Brochantite], SpecularCoupling::Physical)?;
//! let bsdf = material.at(&[0.8, 12.0]); // µm per layer, bottom first
//! let wo = Vec3::new(0.3, 0.0, 0.95);
//! let f = bsdf.eval(wo, Vec3::new(-0.3, 0.0, 0.95)); // no cosine factor
//! assert!(f.max_element() > 0.0);
//! # Ok::<(), patina_core::BsdfError>(())
//! ```
//!
//! ```
//! use glam::Vec3;
//! use patina_core::km::{Km, Optics};
//!
//! // 0.8 µm of cuprite-like oxide over a metal that reflects (0.95, 0.64, 0.54) diffusely.
//! let oxide = Km::new(Vec3::new(4.4, 8.9, 34.0), Vec3::splat(0.5)).unwrap();
//! let tarnished = oxide.optics(0.8).over(Optics::opaque(Vec3::new(0.95, 0.64, 0.54)));
//! assert!(tarnished.r.max_element() < 0.1); // brown-black
//! ```
#![no_std]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

pub mod bsdf;
pub mod km;
pub mod lanes;
pub mod materials;
mod math;
pub mod optics;
pub mod saunderson;
pub mod spectrum;

/// The glam that patina-core's vector types come from (glam 0.34): hosts on another glam
/// version name `patina_core::glam::Vec3` (or pass `[f32; 3]` where a colour is asked for,
/// e.g. [`bsdf::Substrate::diffuse`]).
pub use glam;

pub use bsdf::{BsdfError, BsdfSample, LayeredBsdf, LayeredMaterial, SpecularCoupling, MAX_LAYERS};
pub use km::{Km, KmError, Optics};
pub use spectrum::Spectrum;
