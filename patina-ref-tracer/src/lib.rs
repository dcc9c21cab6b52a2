//! Patina's reference renderer: scenes (TOML, and an importer for the COS 426 `.ray` subset the
//! 2003 tracer read), meshes (OBJ), a BVH, baking of the geometry maps (incline, exposure,
//! accessibility) in screen and texture space, and a path tracer with next-event estimation
//! and MIS over the layered BSDF of `patina_core`.
//!
//! - [`scene::Scene::load`] reads a scene file; the [`scene`] module lists the steps from a
//!   scene to pixels, top to bottom.
//! - [`scene::Scene::build_world`] makes the [`geometry::World`] that answers closest-hit and
//!   occlusion queries.
//! - [`bake::bake_screen`] and [`bake::bake_texture`] produce [`patina_maps::GeomMaps`].
//! - [`render::render`] path-traces a [`render::RenderInput`] into a [`render::Film`].
//! - Random numbers come from [`rng::SampleRng`], keyed by (seed, item, sample), so every result
//!   is bit-identical for any thread count.
//!
//! Modules import downwards only: `error`, `files`, `limits`, `rng` and `sampling` at the
//! bottom, then `geometry`, `camera`, `bake` and `render`, and `scene` at the top. The
//! `patina` command and its age-and-render pipeline are the crate `patina-cli`.
#![warn(missing_docs)]

pub mod bake;
pub mod camera;
pub mod error;
pub mod files;
pub mod geometry;
pub mod limits;
pub mod render;
pub mod rng;
pub mod sampling;
pub mod scene;

pub use camera::Camera;
pub use error::{Error, Location, Result};
pub use scene::Scene;
