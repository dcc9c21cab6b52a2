//! A unidirectional path tracer with next-event estimation and multiple importance sampling.
//!
//! At every surface vertex the integrator
//!
//! 1. looks each delta light (point, directional) up directly and casts a shadow ray;
//! 2. samples the constant sky cosine-weighted about the shading normal and casts a shadow ray,
//!    weighting the result with the power heuristic against the BSDF's own density;
//! 3. samples each environment map by its luminance (see [`super::envmap`]) and casts a shadow
//!    ray, weighted the same way;
//! 4. samples the BSDF for the next direction; if that ray escapes, the sky and the maps it sees
//!    are each weighted with the power heuristic against their own sampling density of steps 2
//!    and 3 (Veach 1997, §9.2), so the strategies together count every light exactly once.
//!
//! The BSDF is used only through `LayeredBsdf`'s public `eval`, `sample` and `pdf`, in the local
//! shading frame (z = shading normal), exactly as a host renderer would call them. Directions that
//! lie on the wrong side of the *geometric* surface are refused, so light does not leak through
//! meshes whose shading normals disagree with their faces.
//!
//! That is [`LightSampling::All`]. With [`LightSampling::One`] steps 1-3 become one: a single
//! light is drawn per vertex (with probability proportional to the irradiance it would deliver
//! unshadowed there) and estimated as above, divided by its probability; the MIS weights of
//! steps 2-4 then use the sky's and maps' densities times their selection probabilities, so the
//! estimate stays unbiased with one shadow ray per vertex instead of one per light.
//!
//! `max_depth` counts scattering events: depth 1 is direct lighting only.
//!
//! Each next-event estimate traces its shadow ray before it evaluates the BSDF: a blocked sample
//! then costs no evaluation. The other order would save the ray only where the BSDF is exactly
//! zero in an unblocked direction above the surface, which for patina-core's lobes (all finite
//! functions: roughness is clamped away from a mirror) is rare. Either order gives the same value.

use glam::{Vec2, Vec3};
use patina_core::bsdf::LayeredBsdf;

use crate::geometry::{Hit, Ray};
use crate::rng::SampleRng;
use crate::sampling::{cosine_hemisphere, orthonormal_basis};

use super::light::{EnvironmentMap, Light, LightSample, LightSampling};
use super::{RenderInput, RenderSettings};

/// An orthonormal shading frame with `n` as its z axis.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    /// The frame around the unit normal `n` (Duff et al. 2017).
    #[inline]
    #[must_use]
    pub fn from_normal(n: Vec3) -> Frame {
        let (t, b) = orthonormal_basis(n);
        Frame { t, b, n }
    }

    /// A world direction in local coordinates.
    #[inline]
    #[must_use]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    /// A local direction in world coordinates.
    #[inline]
    #[must_use]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

/// The power heuristic with exponent 2 for a sample drawn with density `a` against `b`.
#[inline]
#[must_use]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// Density of the sky-sampling strategy (cosine-weighted about `n`) for world direction `w`.
#[inline]
fn sky_pdf(n: Vec3, w: Vec3) -> f32 {
    n.dot(w).max(0.0) * core::f32::consts::FRAC_1_PI
}

/// Selection weight of a light delivering `c` (its luminance, Rec. 709 weights), kept positive
/// for any light that is not black so that such a light can always be drawn.
#[inline]
fn selection_weight(c: Vec3) -> f32 {
    if c.max_element() > 0.0 {
        (0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z).max(f32::MIN_POSITIVE)
    } else {
        0.0
    }
}

/// The lights of a render as the integrator uses them, sorted once per render: the delta lights,
/// the constant sky (all sky and ambient lights summed) and the environment maps, with the
/// vertex-independent selection weights of [`LightSampling::One`].
#[derive(Clone, Debug)]
pub struct LightSet<'a> {
    delta: Vec<&'a Light>,
    sky: Vec3,
    environments: Vec<&'a EnvironmentMap>,
    sampling: LightSampling,
    /// `One`: π times the sky's luminance (its unshadowed irradiance on any surface).
    sky_weight: f32,
    /// `One`: π times each map's mean luminance.
    environment_weights: Vec<f32>,
}

impl<'a> LightSet<'a> {
    /// `lights` sorted for the integrator, sampled the `sampling` way.
    #[must_use]
    pub fn new(lights: &'a [Light], sampling: LightSampling) -> Self {
        let delta: Vec<&Light> = lights
            .iter()
            .filter(|l| matches!(l, Light::Point { .. } | Light::Directional { .. }))
            .collect();
        // Summed in light order from zero, as every escaping ray used to sum them.
        let sky: Vec3 = lights.iter().map(Light::constant_radiance).sum();
        let environments: Vec<&EnvironmentMap> = lights
            .iter()
            .filter_map(|l| match l {
                Light::Environment(map) => Some(&**map),
                _ => None,
            })
            .collect();
        let sky_weight = core::f32::consts::PI * selection_weight(sky);
        let environment_weights: Vec<f32> = environments
            .iter()
            .map(|e| {
                if e.mean_luminance() > 0.0 {
                    (core::f32::consts::PI * e.mean_luminance()).max(f32::MIN_POSITIVE)
                } else {
                    0.0
                }
            })
            .collect();
        LightSet {
            delta,
            sky,
            environments,
            sampling,
            sky_weight,
            environment_weights,
        }
    }

    /// How the lights are sampled.
    #[must_use]
    pub fn sampling(&self) -> LightSampling {
        self.sampling
    }

    /// The probability with which next-event estimation at a vertex whose selection weights sum
    /// to `total` draws a light of vertex-independent weight `weight`: 1 when every light is
    /// sampled, 0 when nothing could be drawn there.
    #[inline]
    fn select(&self, weight: f32, total: f32) -> f32 {
        match self.sampling {
            LightSampling::All => 1.0,
            LightSampling::One if total > 0.0 => weight / total,
            LightSampling::One => 0.0,
        }
    }
}

/// Radiance along one camera ray, and the number of rays traced for it.
///
/// Builds the [`SurfaceMaterial::uniform_bsdf`]s and the [`LightSet`] for this one ray;
/// [`super::render`] builds them once and calls [`radiance_with`].
///
/// [`SurfaceMaterial::uniform_bsdf`]: super::SurfaceMaterial::uniform_bsdf
pub fn radiance(
    input: &RenderInput<'_>,
    settings: &RenderSettings,
    camera_ray: Ray,
    rng: &mut SampleRng,
) -> (Vec3, u64) {
    let uniform: Vec<_> = input
        .materials
        .iter()
        .map(super::SurfaceMaterial::uniform_bsdf)
        .collect();
    let lights = LightSet::new(input.lights, settings.light_sampling);
    radiance_with(
        input,
        &uniform,
        &lights,
        settings.max_depth,
        camera_ray,
        rng,
    )
}

/// [`radiance`] with each material's BSDF given where it is the same at every hit (`uniform[i]`
/// for material `i`, from [`super::SurfaceMaterial::uniform_bsdf`]; `None` or missing: built
/// per hit), the lights prepared (`lights`, from `input.lights` and the light sampling) and
/// paths of at most `max_depth` scattering events. Skipping the per-hit build for plain materials changes nothing in
/// the result.
pub fn radiance_with(
    input: &RenderInput<'_>,
    uniform: &[Option<LayeredBsdf<'_, Vec3>>],
    lights: &LightSet<'_>,
    max_depth: u32,
    camera_ray: Ray,
    rng: &mut SampleRng,
) -> (Vec3, u64) {
    let mut l = Vec3::ZERO;
    let mut beta = Vec3::ONE;
    let mut ray = camera_ray;
    let mut rays = 0u64;
    // The previous vertex's shading normal, BSDF density and total light-selection weight, for
    // the MIS weight of escaped rays; `None` for the camera ray, which sees the sky directly.
    let mut previous: Option<(Vec3, f32, f32)> = None;
    let sky = lights.sky;

    for depth in 0..=max_depth {
        rays += 1;
        // The last ray only matters if it escapes to the sky: an any-hit query answers that
        // for less than the closest hit (it stops at the first triangle and builds no hit).
        let hit = if depth == max_depth {
            if input.world.is_occluded(&ray, f32::INFINITY) {
                break;
            }
            None
        } else {
            input.world.intersect(&ray, f32::INFINITY)
        };
        let Some(hit) = hit else {
            let d = ray.direction;
            let w = previous.map_or(1.0, |(n, pdf, total)| {
                power_heuristic(pdf, lights.select(lights.sky_weight, total) * sky_pdf(n, d))
            });
            l += beta * sky * w;
            for (env, &weight) in lights.environments.iter().zip(&lights.environment_weights) {
                let (radiance, env_pdf) = env.radiance_and_pdf(d);
                let w = previous.map_or(1.0, |(n, pdf, total)| {
                    // Next-event estimation draws only directions above the shading surface.
                    let light_pdf = if n.dot(d) > 0.0 {
                        env_pdf * lights.select(weight, total)
                    } else {
                        0.0
                    };
                    power_heuristic(pdf, light_pdf)
                });
                l += beta * radiance * w;
            }
            break;
        };
        let n = hit.facing_shading_normal();
        let ng = hit.facing_geometric_normal();
        let frame = Frame::from_normal(n);
        let wo = frame.to_local(-ray.direction);
        let per_hit;
        let bsdf = match uniform.get(hit.object as usize) {
            Some(Some(b)) => b,
            _ => {
                per_hit = input.materials[hit.object as usize].bsdf_at(&hit);
                &per_hit
            }
        };
        let vertex = Vertex {
            hit: &hit,
            ng,
            frame: &frame,
            wo,
            bsdf,
        };

        let total = match lights.sampling {
            LightSampling::All => {
                let mut delta = Vec3::ZERO;
                for light in &lights.delta {
                    delta += direct_delta_light(input, light, &vertex, &mut rays);
                }
                l += beta * delta;
                if sky.max_element() > 0.0 {
                    let u = rng.next_2d();
                    l += beta * direct_sky(input, sky, u, &vertex, 1.0, &mut rays);
                }
                for env in &lights.environments {
                    let u = rng.next_2d();
                    l += beta * direct_environment(input, env, u, &vertex, 1.0, &mut rays);
                }
                0.0
            }
            LightSampling::One => {
                let u_light = rng.next_f32();
                let (c, total) = direct_one_light(input, lights, u_light, rng, &vertex, &mut rays);
                l += beta * c;
                total
            }
        };

        let u_lobe = rng.next_f32();
        let u = Vec2::from(rng.next_2d());
        let Some(s) = bsdf.sample(wo, u_lobe, u) else {
            break;
        };
        let dir = frame.to_world(s.wi);
        if ng.dot(dir) <= 0.0 || s.pdf.is_nan() || s.pdf <= 0.0 {
            break;
        }
        beta *= s.weight;
        if beta.max_element() <= 0.0 {
            break;
        }
        previous = Some((n, s.pdf, total));
        ray = hit.spawn_ray(dir);
    }
    (l, rays)
}

/// A surface vertex as next-event estimation sees it.
struct Vertex<'h, 'b> {
    hit: &'h Hit,
    /// Geometric normal facing the incoming ray.
    ng: Vec3,
    /// Shading frame (z = the facing shading normal).
    frame: &'h Frame,
    /// Outgoing direction, local.
    wo: Vec3,
    bsdf: &'h LayeredBsdf<'b, Vec3>,
}

/// Selection weight at `v` of the delta light seen as `ls` (0 where it cannot contribute), and
/// the light's direction in `v`'s local frame.
#[inline]
fn delta_weight(ls: &LightSample, v: &Vertex<'_, '_>) -> (f32, Vec3) {
    let wi = v.frame.to_local(ls.wi);
    if v.ng.dot(ls.wi) <= 0.0 || wi.z <= 0.0 {
        return (0.0, wi);
    }
    let w = selection_weight(ls.irradiance);
    (
        if w > 0.0 {
            (w * wi.z).max(f32::MIN_POSITIVE)
        } else {
            0.0
        },
        wi,
    )
}

/// Next-event estimation of one light drawn at vertex `v` ([`LightSampling::One`]) with the
/// draw `u_light` (which light; the sky's and maps' directions are drawn from `rng` only when
/// one of them is picked); also returns the vertex's total selection weight (0: no light can
/// contribute, none drawn).
///
/// One pass over the candidates (delta lights, sky, maps) picks each with probability
/// `weight / total` by reusing `u_light`: candidate `k` replaces the pick so far with
/// probability `w_k / (w_1 + ... + w_k)`, and `u_light` is rescaled to stay uniform.
fn direct_one_light(
    input: &RenderInput<'_>,
    lights: &LightSet<'_>,
    u_light: f32,
    rng: &mut SampleRng,
    v: &Vertex<'_, '_>,
    rays: &mut u64,
) -> (Vec3, f32) {
    let mut r = Pick {
        u: u_light,
        total: 0.0,
        pick: None,
    };
    for light in &lights.delta {
        if let Some(ls) = light.sample(v.hit.position) {
            let (w, wi) = delta_weight(&ls, v);
            r.offer(Candidate::Delta(ls, wi, w), w);
        }
    }
    r.offer(Candidate::Sky, lights.sky_weight);
    for (env, &w) in lights.environments.iter().zip(&lights.environment_weights) {
        r.offer(Candidate::Environment(env, w), w);
    }
    let (total, pick) = (r.total, r.pick);
    let c = match pick {
        _ if total <= 0.0 => Vec3::ZERO,
        Some(Candidate::Delta(ls, wi, w)) => shadowed_delta(input, &ls, wi, v, w / total, rays),
        Some(Candidate::Sky) => {
            let u = rng.next_2d();
            direct_sky(input, lights.sky, u, v, lights.sky_weight / total, rays)
        }
        Some(Candidate::Environment(env, w)) => {
            let u = rng.next_2d();
            direct_environment(input, env, u, v, w / total, rays)
        }
        None => Vec3::ZERO,
    };
    (c, total)
}

/// The largest float below 1.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// The running pick of [`direct_one_light`]'s single pass.
struct Pick<'a> {
    /// The draw, rescaled to stay uniform in `[0, 1)` given the decisions so far.
    u: f32,
    /// Weight of the candidates offered so far.
    total: f32,
    pick: Option<Candidate<'a>>,
}

impl<'a> Pick<'a> {
    /// Offers candidate `c` of weight `w`: it replaces the pick with probability
    /// `w / (total + w)`.
    #[inline]
    fn offer(&mut self, c: Candidate<'a>, w: f32) {
        if w > 0.0 {
            self.total += w;
            let p = w / self.total;
            // Rescaled draws stay below 1 despite rounding (and so never divide 0 by 0).
            if self.u < p {
                self.pick = Some(c);
                self.u = (self.u / p).min(ONE_MINUS_EPSILON);
            } else {
                self.u = ((self.u - p) / (1.0 - p)).min(ONE_MINUS_EPSILON);
            }
        }
    }
}

/// A light [`direct_one_light`] can pick, with what its estimate needs.
#[derive(Clone, Copy)]
enum Candidate<'a> {
    /// A delta light as seen from the vertex, its local direction and its weight.
    Delta(LightSample, Vec3, f32),
    Sky,
    /// A map and its weight.
    Environment(&'a EnvironmentMap, f32),
}

/// Next-event estimation of the point or directional `light` at `v` (every light sampled).
#[inline]
fn direct_delta_light(
    input: &RenderInput<'_>,
    light: &Light,
    v: &Vertex<'_, '_>,
    rays: &mut u64,
) -> Vec3 {
    let Some(ls) = light.sample(v.hit.position) else {
        return Vec3::ZERO;
    };
    if v.ng.dot(ls.wi) <= 0.0 || ls.irradiance.max_element() <= 0.0 {
        return Vec3::ZERO;
    }
    let wi = v.frame.to_local(ls.wi);
    if wi.z <= 0.0 {
        return Vec3::ZERO;
    }
    shadowed_delta(input, &ls, wi, v, 1.0, rays)
}

/// The shadow ray and estimate of a delta light seen as `ls` from `v` (direction `wi` in the
/// local frame, above both surfaces), drawn with probability `select` (1: every light sampled).
#[inline]
fn shadowed_delta(
    input: &RenderInput<'_>,
    ls: &LightSample,
    wi: Vec3,
    v: &Vertex<'_, '_>,
    select: f32,
    rays: &mut u64,
) -> Vec3 {
    *rays += 1;
    let shadow = v.hit.spawn_ray(ls.wi);
    let t_max = if ls.distance.is_finite() {
        ls.distance * (1.0 - 1e-4)
    } else {
        f32::INFINITY
    };
    if input.world.is_occluded(&shadow, t_max) {
        return Vec3::ZERO;
    }
    let f = v.bsdf.eval(v.wo, wi);
    if f.max_element() > 0.0 {
        if select == 1.0 {
            f * wi.z * ls.irradiance
        } else {
            f * wi.z * (ls.irradiance / select)
        }
    } else {
        Vec3::ZERO
    }
}

/// Next-event estimation of the constant sky at `v` with the draw `u`, MIS-weighted against
/// BSDF sampling; the sky is drawn with probability `select` (1 when every light is sampled).
#[inline]
fn direct_sky(
    input: &RenderInput<'_>,
    sky: Vec3,
    u: [f32; 2],
    v: &Vertex<'_, '_>,
    select: f32,
    rays: &mut u64,
) -> Vec3 {
    let wi = cosine_hemisphere(u);
    let light_pdf = wi.z * core::f32::consts::FRAC_1_PI * select;
    let dir = v.frame.to_world(wi);
    if light_pdf <= 0.0 || v.ng.dot(dir) <= 0.0 {
        return Vec3::ZERO;
    }
    *rays += 1;
    if input
        .world
        .is_occluded(&v.hit.spawn_ray(dir), f32::INFINITY)
    {
        return Vec3::ZERO;
    }
    let f = v.bsdf.eval(v.wo, wi);
    if f.max_element() <= 0.0 {
        return Vec3::ZERO;
    }
    let w = power_heuristic(light_pdf, v.bsdf.pdf(v.wo, wi));
    f * sky * (wi.z * w / light_pdf)
}

/// Next-event estimation of environment map `env` at `v` with the draw `u`, MIS-weighted
/// against BSDF sampling; the map is drawn with probability `select` (1 when every light is
/// sampled).
#[inline]
fn direct_environment(
    input: &RenderInput<'_>,
    env: &EnvironmentMap,
    u: [f32; 2],
    v: &Vertex<'_, '_>,
    select: f32,
    rays: &mut u64,
) -> Vec3 {
    let Some(direction) = env.sample_direction(u) else {
        return Vec3::ZERO;
    };
    // Below the surface (about half the draws) the sample contributes nothing: refused before
    // its radiance and density are read from the map.
    let wi = v.frame.to_local(direction);
    if wi.z <= 0.0 || v.ng.dot(direction) <= 0.0 {
        return Vec3::ZERO;
    }
    let Some(s) = env.sampled(direction) else {
        return Vec3::ZERO;
    };
    let light_pdf = s.pdf * select;
    if s.radiance.max_element() <= 0.0 || light_pdf <= 0.0 {
        return Vec3::ZERO;
    }
    *rays += 1;
    if input
        .world
        .is_occluded(&v.hit.spawn_ray(s.direction), f32::INFINITY)
    {
        return Vec3::ZERO;
    }
    let f = v.bsdf.eval(v.wo, wi);
    if f.max_element() <= 0.0 {
        return Vec3::ZERO;
    }
    let w = power_heuristic(light_pdf, v.bsdf.pdf(v.wo, wi));
    f * s.radiance * (wi.z * w / light_pdf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trips_and_is_orthonormal() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(0.3, -0.5, 0.81).normalize(),
            Vec3::X,
        ] {
            let f = Frame::from_normal(n);
            let v = Vec3::new(0.2, -0.7, 0.4);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
            assert!((f.to_local(n) - Vec3::Z).length() < 1e-5);
        }
    }

    #[test]
    fn power_heuristic_weights_sum_to_one() {
        for (a, b) in [(1.0, 1.0), (0.2, 3.0), (5.0, 0.0)] {
            let s = power_heuristic(a, b) + power_heuristic(b, a);
            assert!((s - 1.0).abs() < 1e-6);
        }
        assert_eq!(power_heuristic(0.0, 0.0), 0.0);
    }
}
