//! Baking geometry maps ([`patina_maps::GeomMaps`]): incline, exposure, coverage and
//! (optionally) accessibility, once per geometry.
//!
//! Two spaces:
//! - [`bake_screen`]: one camera ray through each pixel centre, as the 2003 report did; the maps
//!   line up with a render from that camera only.
//! - [`bake_texture`]: one sample at each texel centre of a mesh's UV layout, so the maps belong
//!   to the surface and survive any change of camera. UV charts are padded by a gutter of
//!   texels dilated from the charts (not baked: they cost no rays) so that bilinear lookups
//!   across chart borders do not pull in empty texels.
//!
//! Both run rows in parallel with rayon. Every random number is keyed by
//! (seed, pixel/texel index, draw), so the result is bit-identical for any number of threads.
//! Progress is reported after each finished row through a `Fn(done, total)` callback.

pub mod exposure;
pub mod incline;
pub mod screen;
pub mod texture;

use glam::Vec3;
use patina_maps::{GeomMaps, Map};

use crate::error::{Error, Result};

pub use exposure::{exposure_at, for_each_exposure_ray, ExposureSample};
pub use incline::incline;
pub use screen::{bake_screen, bake_screen_objects};
pub use texture::{
    bake_texture, bake_texture_counted, texel_counts, texel_positions, texture_bake_rays,
    TexelCounts, TextureBakeRays, TextureLayout,
};

/// Baked rows (row-major, `w * h` each) as validated [`GeomMaps`].
pub(crate) fn assemble(
    w: usize,
    h: usize,
    incline: Vec<f32>,
    exposure: Vec<f32>,
    coverage: Vec<bool>,
    accessibility: Option<Vec<f32>>,
) -> Result<GeomMaps> {
    let map_err = |e: patina_maps::MapError| Error::invalid("maps", e.to_string());
    let accessibility = match accessibility {
        Some(a) => Some(Map::from_vec(w, h, a).map_err(map_err)?),
        None => None,
    };
    GeomMaps::new(
        Map::from_vec(w, h, incline).map_err(map_err)?,
        Map::from_vec(w, h, exposure).map_err(map_err)?,
        Map::from_vec(w, h, coverage).map_err(map_err)?,
        accessibility,
    )
    .map_err(map_err)
}

/// Progress callback: `(rows done, rows total)`; called from worker threads.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// A progress callback that ignores its arguments.
pub fn no_progress(_done: usize, _total: usize) {}

/// What to bake and how.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeOptions {
    /// Exposure rays per pixel/texel (> 0), cosine-weighted and stratified.
    pub exposure_rays: u32,
    /// Rays that travel this far unobstructed count as open sky (> 0; may be infinite).
    pub max_distance: f32,
    /// Also estimate Miller's accessibility (costs closest-hit instead of any-hit rays).
    pub accessibility: bool,
    /// Seed of the random numbers.
    pub seed: u64,
    /// The up vector of the incline factor (unit; docs/reference.md §6 uses +Y).
    pub up: Vec3,
}

impl Default for BakeOptions {
    /// 64 rays, unlimited distance, no accessibility, seed 0, +Y up.
    fn default() -> Self {
        BakeOptions {
            exposure_rays: 64,
            max_distance: f32::INFINITY,
            accessibility: false,
            seed: 0,
            up: Vec3::Y,
        }
    }
}

impl BakeOptions {
    /// Checks the options; the error names the offending field and value.
    pub fn validate(&self) -> Result<()> {
        if self.exposure_rays == 0 {
            return Err(Error::invalid("exposure_rays", "must be at least 1, got 0"));
        }
        if self.max_distance.is_nan() || self.max_distance <= 0.0 {
            return Err(Error::invalid(
                "max_distance",
                format!("must be > 0, got {}", self.max_distance),
            ));
        }
        if !self.up.is_finite() || (self.up.length() - 1.0).abs() > 1e-3 {
            return Err(Error::invalid(
                "up",
                format!("must be a unit vector, got {}", self.up),
            ));
        }
        Ok(())
    }
}
