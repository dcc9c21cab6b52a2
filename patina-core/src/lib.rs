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
//! - [`saunderson`]: the correction for the top air/layer interface.
//! - [`bsdf`]: the layered BSDF (`eval` / `sample` / `pdf`) with four specular-coupling models.
//! - [`materials`]: copper and corrosion-product presets, every number with its source.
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
pub mod materials;
mod math;
pub mod saunderson;
pub mod spectrum;
pub mod stats;

pub use bsdf::{BsdfError, BsdfSample, LayeredBsdf, LayeredMaterial, SpecularCoupling, MAX_LAYERS};
pub use km::{Km, KmError, Optics};
pub use spectrum::Spectrum;
