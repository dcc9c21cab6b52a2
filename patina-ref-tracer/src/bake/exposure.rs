//! Exposure and accessibility at one surface point.
//!
//! Exposure (docs/reference.md §6) is `(1/pi) ∫ V(x, w) max(0, n·w) dw`, the cosine-weighted
//! fraction of the hemisphere over the shading normal `n` from which a ray escapes to
//! `max_distance`. With directions drawn from `cos θ / pi` ([`crate::sampling`]) the estimate is
//! the fraction of unoccluded rays; a flat open plane gives exactly 1, the seam of a 90° inside
//! corner 1/2. Directions below the *geometric* surface (possible where the shading normal
//! tilts away from the face normal) would enter the surface and count as occluded.
//!
//! Accessibility (Miller, "Efficient algorithms for local and global accessibility shading",
//! SIGGRAPH 1994) is the radius of the largest sphere that touches the surface at `x` (centre
//! `x + r n`) without containing other geometry. A point `x + t w` lies inside that sphere
//! exactly when `t < 2 r (n·w)` (the chord of the sphere through `x` along `w` has length
//! `2 r cos θ`), so every exposure ray that hits at distance `t` bounds the radius by
//! `t / (2 n·w)`; the estimate is the smallest bound over the rays, capped at `max_distance / 2`
//! (beyond which rays cannot see). It converges from above as rays are added: blockers no ray
//! hits are missed.

use glam::Vec3;

use super::BakeOptions;
use crate::geometry::ray::offset_origin;
use crate::geometry::{Ray, World};
use crate::rng::SampleRng;
use crate::sampling::{cosine_hemisphere, orthonormal_basis, StratifiedSquare};

/// The estimates at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExposureSample {
    /// Cosine-weighted unoccluded fraction, in `[0, 1]`.
    pub exposure: f32,
    /// Tangent-sphere radius (scene units) if requested, else 0.
    pub accessibility: f32,
}

/// Exposure (and accessibility if `options.accessibility`) at `position`, with unit geometric
/// normal `ng` and unit shading normal `ns` on the same side. `item` keys the random numbers
/// (the pixel or texel index), so equal inputs give bit-identical results.
#[must_use]
pub fn exposure_at(
    world: &World,
    position: Vec3,
    ng: Vec3,
    ns: Vec3,
    options: &BakeOptions,
    item: u64,
) -> ExposureSample {
    exposure_at_inline(
        world,
        position,
        ng,
        ns,
        options,
        item,
        &mut ExposureScratch::default(),
    )
}

/// Scratch space of [`exposure_at_inline`]: one batch of rays and their answers, kept by the
/// caller so that a row of texels reuses it.
#[derive(Debug)]
pub(crate) struct ExposureScratch {
    rays: [Ray; BATCH],
    cos: [f32; BATCH],
    occluded: [bool; BATCH],
}

impl Default for ExposureScratch {
    fn default() -> Self {
        ExposureScratch {
            rays: [Ray::new(Vec3::ZERO, Vec3::Z); BATCH],
            cos: [0.0; BATCH],
            occluded: [false; BATCH],
        }
    }
}

/// Rays traced per batch: the sampling code and the traversal each run in a tight loop of
/// their own instead of taking turns ray by ray, and occlusion rays go to the BVH in one call.
const BATCH: usize = 64;

/// [`exposure_at`], always inlined: the texture bake's AVX2 texel loop compiles it with the
/// wider instruction set. `scratch` may hold anything.
#[inline(always)]
pub(crate) fn exposure_at_inline(
    world: &World,
    position: Vec3,
    ng: Vec3,
    ns: Vec3,
    options: &BakeOptions,
    item: u64,
    scratch: &mut ExposureScratch,
) -> ExposureSample {
    let n_rays = options.exposure_rays.max(1);
    let max_radius = (options.max_distance * 0.5).min(f32::MAX);
    let mut open = 0u32;
    let mut radius = max_radius;
    let ExposureScratch {
        rays,
        cos,
        occluded,
    } = scratch;
    let mut trace = |rays: &[Ray], cos: &[f32], occluded: &mut [bool]| {
        if options.accessibility {
            for (ray, &cos) in rays.iter().zip(cos) {
                match world.intersect(ray, options.max_distance) {
                    None => open += 1,
                    Some(h) => {
                        radius = radius.min(h.t / (2.0 * cos.max(1e-6)));
                    }
                }
            }
        } else {
            let occluded = &mut occluded[..rays.len()];
            world.occluded_batch(rays, options.max_distance, occluded);
            open += occluded.iter().filter(|&&o| !o).count() as u32;
        }
    };
    let mut len = 0;
    for_each_exposure_ray(position, ng, ns, options, item, |ray, c| {
        rays[len] = ray;
        cos[len] = c;
        len += 1;
        if len == BATCH {
            trace(rays, cos, occluded);
            len = 0;
        }
    });
    trace(&rays[..len], &cos[..len], occluded);
    ExposureSample {
        exposure: open as f32 / n_rays as f32,
        accessibility: if options.accessibility {
            radius.max(0.0)
        } else {
            0.0
        },
    }
}

/// Calls `cast(ray, cos)` for every exposure ray [`exposure_at`] traces at a point (same
/// arguments), in the same order, with `cos` the cosine between the ray and `ns`. Each ray is
/// traced up to [`BakeOptions::max_distance`]. Directions below the geometric surface are drawn
/// but not passed on: they count as occluded without a ray, so a point may see fewer than
/// [`BakeOptions::exposure_rays`] calls.
///
/// This is what [`crate::bake::texture_bake_rays`] records, so that another ray tracer can be
/// timed on exactly the rays a bake casts.
#[inline(always)]
pub fn for_each_exposure_ray(
    position: Vec3,
    ng: Vec3,
    ns: Vec3,
    options: &BakeOptions,
    item: u64,
    mut cast: impl FnMut(Ray, f32),
) {
    let n_rays = options.exposure_rays.max(1);
    let mut rng = SampleRng::new(options.seed, item, 0);
    let square = StratifiedSquare::new(n_rays, &mut rng);
    let (t, b) = orthonormal_basis(ns);
    let origin = offset_origin(position, ng, ng);
    for i in 0..n_rays {
        let local = cosine_hemisphere(square.point(i, &mut rng));
        let d = t * local.x + b * local.y + ns * local.z;
        if d.dot(ng) <= 0.0 {
            continue;
        }
        cast(Ray::new(origin, d), local.z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Plane, Sphere, WorldBuilder};

    fn opts(rays: u32) -> BakeOptions {
        BakeOptions {
            exposure_rays: rays,
            max_distance: 100.0,
            accessibility: true,
            ..BakeOptions::default()
        }
    }

    #[test]
    fn open_plane_is_fully_exposed() {
        let mut b = WorldBuilder::new();
        b.add_plane(Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
        });
        let w = b.build();
        let s = exposure_at(&w, Vec3::new(1.0, 0.0, 2.0), Vec3::Y, Vec3::Y, &opts(64), 0);
        assert_eq!(s.exposure, 1.0);
        assert_eq!(s.accessibility, 50.0);
    }

    #[test]
    fn point_under_a_sphere_matches_the_solid_angle_formula() {
        // A sphere of radius R centred at height H above the point subtends a cone of half
        // angle a with sin a = R/H, straight up. Its cosine-weighted share of the hemisphere is
        // sin² a, so exposure = 1 - (R/H)².
        let (r, h) = (1.0f32, 2.0f32);
        let mut b = WorldBuilder::new();
        b.add_sphere(Sphere {
            center: Vec3::new(0.0, h, 0.0),
            radius: r,
        });
        let w = b.build();
        let mut sum = 0.0;
        let points = 64;
        for item in 0..points {
            sum += exposure_at(&w, Vec3::ZERO, Vec3::Y, Vec3::Y, &opts(256), item).exposure;
        }
        let mean = sum / points as f32;
        let expected = 1.0 - (r / h).powi(2);
        assert!((mean - expected).abs() < 0.01, "{mean} vs {expected}");
        // Accessibility: the largest tangent sphere under the blocker has radius r' with
        // r' + r = h - r', i.e. r' = (h - r) / 2 = 0.5; the ray estimate is an upper bound that
        // is close with 256 rays.
        let a = exposure_at(&w, Vec3::ZERO, Vec3::Y, Vec3::Y, &opts(256), 0).accessibility;
        assert!((0.5..0.56).contains(&a), "{a}");
    }
}
