//! Thickness maps, growth generators, thickness operators and aging schedules for copper
//! patina (DESIGN.md, `patina_maps`).
//!
//! - [`Map`]: a dense row-major grid with bilinear and UV sampling.
//! - [`GeomMaps`]: per-texel incline, exposure, coverage (and accessibility).
//! - [`LayerMaps`]: sparse, tiled thickness maps (µm), one per layer, bottom first.
//! - [`Mineral`]: the material-preset name of each layer.
//!
//! The algorithms are `no_std` + `alloc`; file IO needs the `std` feature.
#![no_std]
#![warn(missing_docs)]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod aging;
pub mod geom;
pub mod growth;
#[cfg(feature = "std")]
pub mod io;
pub mod layers;
pub mod map;
pub mod mineral;
pub mod operators;
pub mod rng;

pub use aging::{Aged, AgingParams, Environment};
pub use geom::GeomMaps;
#[cfg(feature = "std")]
pub use io::{IoError, IoErrorKind};
pub use layers::{LayerMaps, TILE_SIZE};
pub use map::{Map, MapError};
pub use mineral::Mineral;
