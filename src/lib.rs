//! # Patina
//!
//! Simulates and renders copper tarnish and green patina with Kubelka-Munk layered materials,
//! after Dorsey & Hanrahan, "Modeling and rendering of metallic patinas" (SIGGRAPH 1996).
//!
//! This facade re-exports the workspace's three crates:
//!
//! - [`patina_core`]: `no_std` Kubelka-Munk optics and the layered BSDF (`eval`/`sample`/`pdf`).
//! - [`patina_maps`]: thickness maps, growth generators, operators, aging by environment, map files.
//! - [`patina_ref_tracer`]: the reference renderer (scenes, meshes, BVH, baking, path tracer).
//!
//! The `patina` command and its age-and-render pipeline are the crate `patina-cli`.
//!
//! With the `bsdf-crate` feature, also `bsdf_crate`: the crate `patina-bsdf`, the layered BSDF
//! behind the `bsdf` crate's trait (hosts that want only that depend on `patina-bsdf`).
//!
//! ```
//! use patina::patina_core::km::{Km, Optics};
//! let oxide = Km::new(4.4_f32, 0.5).unwrap();
//! let r = oxide.optics(0.8).over(Optics::opaque(0.6)).r;
//! assert!(r < 0.1);
//! ```
#![warn(missing_docs)]

pub use patina_core;
pub use patina_maps;
pub use patina_ref_tracer;

/// The `bsdf` crate adapter: the crate [`patina_bsdf`] (also usable on its own, for hosts that
/// want nothing but `patina-core` and the adapter).
#[cfg(feature = "bsdf-crate")]
pub use patina_bsdf as bsdf_crate;

/// The README's Rust snippets, compiled and run as doc tests (they include the `bsdf` crate
/// route, hence the feature).
#[cfg(all(doctest, feature = "bsdf-crate"))]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
