//! The `patina` application: the age-and-render pipeline, glTF export, contact sheets,
//! animations and progress bars, above the libraries that do the work.
//!
//! - [`pipeline::age_and_render`] runs `patina age`: bake once, then per age grow the
//!   thickness maps, render, and write frames, maps, a contact sheet and a GIF.
//! - `export::export_glb` runs `patina export`: glTF 2.0 with metallic-roughness textures
//!   fitted per texel, one material variant per age.
//! - `gltf_render` renders the exported glTF material beside the layered BSDF it was fitted
//!   to, for the checks that compare them.
//! - [`sheet`] draws labelled contact sheets, [`animation`] writes the looping GIF, and
//!   [`progress::StageBars`] draws one terminal progress bar per stage.
//!
//! The scene, geometry, bake and renderer are `patina_ref_tracer`'s; the maps and growth are
//! `patina_maps`'; the command line itself is the `patina` binary of this crate.
//!
//! The feature `command` (on by default) builds the binary, `export` and `gltf_render`; without
//! it the crate needs neither clap nor the glTF and fit crates.
#![warn(missing_docs)]

pub mod animation;
#[cfg(feature = "command")]
pub mod export;
#[cfg(feature = "command")]
pub mod gltf_render;
pub mod pipeline;
pub mod progress;
pub mod sheet;
