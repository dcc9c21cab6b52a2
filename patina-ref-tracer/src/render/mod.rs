//! Rendering: a path tracer over a [`World`], parallel over image tiles.
//!
//! [`render`] traces `spp` paths per pixel with [`integrator::radiance`] and averages them into a
//! [`Film`]. Every random number of a sample is keyed by (seed, pixel, sample index), and each
//! pixel is computed by exactly one task, so the image is bit-identical for any number of
//! threads. Tiles of 16x16 pixels keep the rayon tasks large enough to be cheap and small enough
//! to balance.

pub mod display;
pub mod envmap;
pub mod film;
pub mod integrator;
pub mod light;
pub mod material;

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use glam::Vec3;
use patina_core::bsdf::LayeredBsdf;
use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::{try_filled_vec, Error, Result};
use crate::geometry::World;
use crate::rng::SampleRng;

pub use envmap::EnvironmentMap;
pub use film::Film;
pub use light::{Light, LightSampling};
pub use material::{LayerThickness, MapSpace, SurfaceMaterial};

/// Side of the square tiles the image is split into.
const TILE: u32 = 16;

/// Everything a render reads.
#[derive(Clone, Copy)]
pub struct RenderInput<'a> {
    /// The geometry.
    pub world: &'a World,
    /// The camera.
    pub camera: &'a Camera,
    /// The lights: point, directional, constant sky and environment maps.
    pub lights: &'a [Light],
    /// One material per world object, in object order.
    pub materials: &'a [SurfaceMaterial],
}

/// How a render samples: paths per pixel, their length, the seed and the light selection
/// (a scene file's `[render]` table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RenderSettings {
    /// Paths per pixel.
    pub spp: u32,
    /// Maximum number of scattering events per path (1 = direct light only).
    pub max_depth: u32,
    /// Seed of every random number.
    pub seed: u64,
    /// How next-event estimation picks the lights it samples at each vertex
    /// (`light_sampling = "all" | "one"`).
    pub light_sampling: LightSampling,
}

impl Default for RenderSettings {
    /// 16 spp, depth 8, seed 0, every light at every vertex.
    fn default() -> Self {
        RenderSettings {
            spp: 16,
            max_depth: 8,
            seed: 0,
            light_sampling: LightSampling::All,
        }
    }
}

/// What a render did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderStats {
    /// Rays traced (camera, bounce and shadow rays).
    pub rays: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Samples whose radiance was not finite and was dropped (0 for a correct BSDF).
    pub dropped_samples: u64,
}

impl RenderStats {
    /// Millions of rays per second.
    #[must_use]
    pub fn mrays_per_second(&self) -> f64 {
        self.rays as f64 / self.seconds.max(1e-9) / 1e6
    }
}

/// Renders the image; `progress(done, total)` is called as tiles finish (from worker threads).
pub fn render(
    input: &RenderInput<'_>,
    settings: RenderSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Film, RenderStats)> {
    if input.materials.len() != input.world.object_count() {
        return Err(Error::invalid(
            "materials",
            format!(
                "{} materials for {} objects",
                input.materials.len(),
                input.world.object_count()
            ),
        ));
    }
    if settings.spp == 0 {
        return Err(Error::invalid("spp", "must be at least 1"));
    }
    for light in input.lights {
        light.validate()?;
    }
    let start = Instant::now();
    let (w, h) = (input.camera.width(), input.camera.height());
    // Allocated first, and fallibly: the size comes from the scene file.
    let mut pixels = try_filled_vec(w as usize * h as usize, Vec3::ZERO, "film")?;
    let tiles_x = w.div_ceil(TILE);
    let tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty)))
        .collect();
    // Materials without maps have one BSDF everywhere: built here once, not at every hit.
    let uniform: Vec<_> = input
        .materials
        .iter()
        .map(SurfaceMaterial::uniform_bsdf)
        .collect();
    let lights = integrator::LightSet::new(input.lights, settings.light_sampling);
    let done = AtomicUsize::new(0);
    let rays = AtomicU64::new(0);
    let dropped = AtomicU64::new(0);
    let rendered: Vec<Vec<(u32, u32, Vec3)>> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let mut out = Vec::with_capacity((TILE * TILE) as usize);
            let (mut tile_rays, mut tile_dropped) = (0u64, 0u64);
            for y in ty * TILE..((ty + 1) * TILE).min(h) {
                for x in tx * TILE..((tx + 1) * TILE).min(w) {
                    let (c, r, d) = render_pixel(input, &uniform, &lights, settings, x, y);
                    tile_rays += r;
                    tile_dropped += d;
                    out.push((x, y, c));
                }
            }
            rays.fetch_add(tile_rays, Ordering::Relaxed);
            dropped.fetch_add(tile_dropped, Ordering::Relaxed);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, tiles.len());
            out
        })
        .collect();
    for (x, y, c) in rendered.into_iter().flatten() {
        pixels[y as usize * w as usize + x as usize] = c;
    }
    let stats = RenderStats {
        rays: rays.into_inner(),
        seconds: start.elapsed().as_secs_f64(),
        dropped_samples: dropped.into_inner(),
    };
    Ok((Film::from_pixels(w, h, pixels)?, stats))
}

/// The mean radiance of pixel `(x, y)`, the rays it took, and how many samples were dropped.
///
/// Never inlined: it is called once per pixel, and as a symbol of its own it is the render's
/// entry point for instruction-count profilers (`callgrind --toggle-collect`).
#[inline(never)]
fn render_pixel(
    input: &RenderInput<'_>,
    uniform: &[Option<LayeredBsdf<'_, Vec3>>],
    lights: &integrator::LightSet<'_>,
    settings: RenderSettings,
    x: u32,
    y: u32,
) -> (Vec3, u64, u64) {
    let pixel = u64::from(y) * u64::from(input.camera.width()) + u64::from(x);
    let mut sum = Vec3::ZERO;
    let (mut rays, mut dropped) = (0u64, 0u64);
    for s in 0..settings.spp {
        let mut rng = SampleRng::new(settings.seed, pixel, u64::from(s));
        let [jx, jy] = rng.next_2d();
        let ray = input.camera.ray(x as f32 + jx, y as f32 + jy);
        let (l, r) =
            integrator::radiance_with(input, uniform, lights, settings.max_depth, ray, &mut rng);
        rays += r;
        if l.is_finite() && l.min_element() >= 0.0 {
            sum += l;
        } else {
            dropped += 1;
        }
    }
    (sum / settings.spp as f32, rays, dropped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Sphere, WorldBuilder};
    use patina_core::bsdf::{LayeredMaterial, SpecularCoupling, Substrate};

    fn sphere_scene(albedo: f32) -> (World, Camera, Vec<SurfaceMaterial>) {
        let mut b = WorldBuilder::new();
        b.add_sphere(Sphere {
            center: Vec3::ZERO,
            radius: 1.0,
        });
        let world = b.build();
        let camera =
            Camera::new(Vec3::new(0.0, 0.0, 4.0), Vec3::ZERO, Vec3::Y, 30.0, 24, 24).unwrap();
        let white = LayeredMaterial::new(
            Substrate::Diffuse {
                albedo: Vec3::splat(albedo),
            },
            &[],
            SpecularCoupling::Physical,
        )
        .unwrap();
        (world, camera, vec![SurfaceMaterial::bare(white)])
    }

    /// A convex Lambertian object under a constant sky L never sees itself, so every point
    /// reflects exactly albedo * L in every direction: the analytic answer for each pixel. A
    /// constant-valued environment map is the same light, sampled differently.
    #[test]
    fn diffuse_sphere_under_constant_sky_renders_albedo_times_sky() {
        let sky = Vec3::new(0.8, 1.0, 1.2);
        let env = EnvironmentMap::from_texels(16, 8, vec![sky * 0.5; 128], 2.0, 37.0).unwrap();
        let skies = [
            ("sky", Light::sky(sky).unwrap()),
            ("environment", Light::Environment(std::sync::Arc::new(env))),
        ];
        for (name, light) in skies {
            for albedo in [1.0, 0.5] {
                let (world, camera, materials) = sphere_scene(albedo);
                let lights = [light.clone()];
                let input = RenderInput {
                    world: &world,
                    camera: &camera,
                    lights: &lights,
                    materials: &materials,
                };
                let (film, stats) = render(
                    &input,
                    RenderSettings {
                        spp: 64,
                        max_depth: 3,
                        seed: 3,
                        light_sampling: LightSampling::All,
                    },
                    &|_, _| {},
                )
                .unwrap();
                assert_eq!(stats.dropped_samples, 0);
                // The central 6x6 pixels lie on the sphere (it spans ~14 px of the 24 px image).
                let mut sum = Vec3::ZERO;
                for y in 9..15 {
                    for x in 9..15 {
                        sum += film.get(x, y);
                    }
                }
                let mean = sum / 36.0;
                let expected = sky * albedo;
                // MIS between light and BSDF sampling; 36 px x 64 spp: 1% is ~4 standard
                // errors.
                assert!(
                    (mean - expected).abs().max_element() < 0.01 * expected.max_element(),
                    "{name}, albedo {albedo}: {mean} vs {expected}"
                );
                // The background sees the sky directly.
                assert!(
                    (film.get(0, 0) - sky).abs().max_element() < 1e-5,
                    "{name}: {}",
                    film.get(0, 0)
                );
            }
        }
    }

    /// A floor lit by a map that is black but for one texel, against the same floor under a
    /// directional light from that texel's centre carrying its irradiance (closed form of the
    /// bilinear tent: see `envmap`'s tests).
    #[test]
    fn one_bright_texel_lights_like_a_directional_light() {
        let (w, h, col, row) = (64usize, 32usize, 20usize, 9usize);
        let l = 1000.0f32;
        let mut texels = vec![Vec3::ZERO; w * h];
        texels[row * w + col] = Vec3::new(l, 0.8 * l, 0.6 * l);
        let map = EnvironmentMap::from_texels(w, h, texels, 1.0, 0.0).unwrap();
        let towards = EnvironmentMap::uv_to_direction(
            (col as f32 + 0.5) / w as f32,
            (row as f32 + 0.5) / h as f32,
        );
        let e_floor = envmap_closed_form(w, h, row, f64::from(l)) as f32;
        let sun =
            Light::directional(-towards, Vec3::new(1.0, 0.8, 0.6) * (e_floor / towards.y)).unwrap();
        let mut b = WorldBuilder::new();
        b.add_plane(crate::geometry::Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
        });
        let world = b.build();
        let camera =
            Camera::new(Vec3::new(0.0, 2.0, 0.0), Vec3::ZERO, Vec3::Z, 20.0, 8, 8).unwrap();
        let m = LayeredMaterial::new(
            Substrate::Diffuse {
                albedo: Vec3::splat(0.6),
            },
            &[],
            SpecularCoupling::Physical,
        )
        .unwrap();
        let materials = vec![SurfaceMaterial::bare(m)];
        let mean = |lights: &[Light], spp| {
            let input = RenderInput {
                world: &world,
                camera: &camera,
                lights,
                materials: &materials,
            };
            render(
                &input,
                RenderSettings {
                    spp,
                    max_depth: 1,
                    seed: 4,
                    light_sampling: LightSampling::All,
                },
                &|_, _| {},
            )
            .unwrap()
            .0
            .mean()
        };
        let reference = mean(&[sun], 1);
        let expected = Vec3::new(1.0, 0.8, 0.6) * (0.6 / core::f32::consts::PI * e_floor);
        assert!((reference - expected).abs().max_element() < 1e-4 * expected.x);
        // The estimate's relative standard deviation is ~1.7 per sample (a tent over the 3x3
        // cells the sampler draws from): 64 px x 1024 spp put 2% at about three standard errors.
        let lit = mean(&[Light::Environment(std::sync::Arc::new(map))], 1024);
        assert!(
            (lit - reference).abs().max_element() < 0.02 * reference.x,
            "{lit} vs {reference}"
        );
    }

    fn envmap_closed_form(w: usize, h: usize, row: usize, l: f64) -> f64 {
        let dtheta = std::f64::consts::PI / h as f64;
        let dphi = 2.0 * std::f64::consts::PI / w as f64;
        let theta_c = (row as f64 + 0.5) * dtheta;
        let sinc = |x: f64| x.sin() / x;
        l * dphi * 0.5 * dtheta * (2.0 * theta_c).sin() * sinc(dtheta).powi(2)
    }

    #[test]
    fn images_are_identical_for_any_thread_count() {
        let (world, camera, materials) = sphere_scene(0.7);
        let lights = [
            Light::directional(Vec3::new(-1.0, -1.0, -1.0), Vec3::ONE).unwrap(),
            Light::sky(Vec3::splat(0.3)).unwrap(),
        ];
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let mut films = Vec::new();
        for light_sampling in [LightSampling::All, LightSampling::One] {
            let input = RenderInput {
                world: &world,
                camera: &camera,
                lights: &lights,
                materials: &materials,
            };
            let settings = RenderSettings {
                spp: 4,
                max_depth: 3,
                seed: 9,
                light_sampling,
            };
            let a = one.install(|| render(&input, settings, &|_, _| {}).unwrap().0);
            let b = three.install(|| render(&input, settings, &|_, _| {}).unwrap().0);
            assert_eq!(a, b, "{light_sampling:?}");
            films.push(a);
        }
        // The two estimators draw different samples.
        assert_ne!(films[0], films[1]);
    }

    #[test]
    fn a_lit_diffuse_point_matches_lambert() {
        // A sun straight above a white-ish floor: L = albedo/pi * E * cos(0).
        let mut b = WorldBuilder::new();
        b.add_plane(crate::geometry::Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
        });
        let world = b.build();
        let camera =
            Camera::new(Vec3::new(0.0, 2.0, 0.0), Vec3::ZERO, Vec3::Z, 20.0, 8, 8).unwrap();
        let m = LayeredMaterial::new(
            Substrate::Diffuse {
                albedo: Vec3::splat(0.6),
            },
            &[],
            SpecularCoupling::Physical,
        )
        .unwrap();
        let materials = vec![SurfaceMaterial::bare(m)];
        let lights = [Light::directional(-Vec3::Y, Vec3::splat(2.0)).unwrap()];
        let input = RenderInput {
            world: &world,
            camera: &camera,
            lights: &lights,
            materials: &materials,
        };
        let (film, _) = render(
            &input,
            RenderSettings {
                spp: 1,
                max_depth: 1,
                seed: 0,
                light_sampling: LightSampling::All,
            },
            &|_, _| {},
        )
        .unwrap();
        let expected = 0.6 / core::f32::consts::PI * 2.0;
        for p in film.pixels() {
            assert!((p.x - expected).abs() < 1e-4, "{p} vs {expected}");
        }
    }
}
