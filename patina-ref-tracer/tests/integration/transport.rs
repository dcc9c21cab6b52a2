//! Light transport and baked exposure against closed-form answers.
//!
//! Every case is run with analytic shapes (spheres, infinite planes) and with the same shapes as
//! triangle meshes (flat-shaded icospheres and latitude-longitude spheres, quads), so that the
//! BVH's queries are held to the same physics as the analytic ones; the trough exists only as a
//! mesh (analytic shapes cannot make a finite wall; the infinite wall is its analytic
//! counterpart). Each case is also run in a tilted pose (everything rotated), because meshes
//! aligned with the axes have flat bounding boxes that hide some BVH bugs. The answers come
//! from radiometry, not from the renderer:
//!
//! - a convex Lambertian object of albedo `a` under a constant sky `L` never sees itself, so at
//!   one bounce it shows exactly `a L`;
//! - in a white furnace (albedo 1 everywhere, sky `L`) the radiance is `L` everywhere, for any
//!   geometry, because `L` is the fixed point of the rendering equation with a lossless BRDF;
//! - a Lambertian plane under sky `L` and a sun of irradiance `E` at zenith angle `θ` shows
//!   `a (L + E cos θ / π)`;
//! - a blocker's shadow on a plane has the area of its projection along the light direction;
//! - exposure (cosine-weighted unoccluded fraction of the hemisphere, rays of length
//!   `max_distance`) is 1 on an open plane and has closed forms beside a wall and in a trough.
//!
//! Tolerances: each pixel (or point) is an independent Monte Carlo estimate, so a mean over
//! them has standard error `s / sqrt(n)` from their sample spread `s`; means are required to lie
//! within 4 standard errors plus a stated floor for float rounding or known bias. For cases where
//! the renderer's estimator happens to have zero variance the floor alone applies.

use crate::shapes;

use std::f64::consts::PI;

use glam::{DVec2, Quat, Vec2, Vec3};
use patina_core::bsdf::{LayeredMaterial, SpecularCoupling, Substrate};
use patina_ref_tracer::bake::{
    bake_screen, bake_texture, exposure_at, no_progress, BakeOptions, TextureLayout,
};
use patina_ref_tracer::geometry::{Mesh, Plane, Sphere, World, WorldBuilder};
use patina_ref_tracer::render::{
    self, Film, Light, LightSampling, RenderInput, RenderSettings, SurfaceMaterial,
};
use patina_ref_tracer::Camera;

/// A Lambertian material of grey albedo `a`.
fn diffuse(a: f32) -> SurfaceMaterial {
    let m = LayeredMaterial::new(
        Substrate::Diffuse {
            albedo: Vec3::splat(a),
        },
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    SurfaceMaterial::bare(m)
}

/// What a test scene is made of.
struct TestScene {
    world: World,
    materials: Vec<SurfaceMaterial>,
}

/// Geometry of one object, analytic or mesh.
#[derive(Clone)]
enum Shape {
    Mesh(Mesh),
    Sphere(Sphere),
    Plane(Plane),
}

/// A rigid rotation of a whole test (geometry, camera, lights, query points). Every answer
/// here is rotation invariant; the tilted pose matters because axis-aligned quads and boxes have
/// flat bounding boxes that a ray leaving them never enters, which hid the reported bug (a
/// triangle the any-hit traversal tested and missed counted as a blocker).
#[derive(Clone, Copy, Debug)]
struct Pose {
    name: &'static str,
    q: Quat,
}

fn poses() -> [Pose; 2] {
    [
        Pose {
            name: "axis-aligned",
            q: Quat::IDENTITY,
        },
        Pose {
            name: "tilted",
            q: Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 0.7),
        },
    ]
}

impl Pose {
    fn v(&self, v: Vec3) -> Vec3 {
        self.q * v
    }

    fn shape(&self, s: &Shape) -> Shape {
        match s {
            Shape::Mesh(m) => {
                let mut m = m.clone();
                m.positions.iter_mut().for_each(|p| *p = self.q * *p);
                m.normals
                    .iter_mut()
                    .for_each(|n| *n = (self.q * *n).normalize());
                Shape::Mesh(m)
            }
            Shape::Sphere(s) => Shape::Sphere(Sphere {
                center: self.q * s.center,
                radius: s.radius,
            }),
            Shape::Plane(p) => Shape::Plane(Plane {
                point: self.q * p.point,
                normal: (self.q * p.normal).normalize(),
            }),
        }
    }

    fn camera(&self, from: Vec3, at: Vec3, up: Vec3, vfov: f32, w: u32, h: u32) -> Camera {
        Camera::new(self.v(from), self.v(at), self.v(up), vfov, w, h).unwrap()
    }

    /// A sun in direction `towards` (from the scene to the sun); the light travels the other way.
    fn sun(&self, towards: Vec3, irradiance: Vec3) -> Light {
        Light::directional(-self.v(towards), irradiance).unwrap()
    }
}

fn build(pose: Pose, objects: &[(Shape, f32)]) -> TestScene {
    let mut b = WorldBuilder::new();
    let mut materials = Vec::new();
    for (shape, albedo) in objects {
        match pose.shape(shape) {
            Shape::Mesh(m) => b.add_mesh(m),
            Shape::Sphere(s) => b.add_sphere(s),
            Shape::Plane(p) => b.add_plane(p),
        };
        materials.push(diffuse(*albedo));
    }
    TestScene {
        world: b.build(),
        materials,
    }
}

/// Both ways of picking lights for next-event estimation: every render test runs with each.
const SAMPLINGS: [LightSampling; 2] = [LightSampling::All, LightSampling::One];

/// Renders the scene; no sample may be dropped.
fn render(
    scene: &TestScene,
    camera: &Camera,
    lights: &[Light],
    sky: Vec3,
    max_depth: u32,
    spp: u32,
    light_sampling: LightSampling,
) -> Film {
    let mut lights = lights.to_vec();
    lights.push(Light::sky(sky).unwrap());
    let input = RenderInput {
        world: &scene.world,
        camera,
        lights: &lights,
        materials: &scene.materials,
    };
    let (film, stats) = render::render(
        &input,
        RenderSettings {
            spp,
            max_depth,
            seed: 7,
            light_sampling,
        },
        &|_, _| {},
    )
    .expect("render");
    assert_eq!(stats.dropped_samples, 0);
    film
}

/// Pixels whose whole footprint sees one of `objects` (all four corners, inset 0.1 px), so the
/// jittered samples land on them too.
fn pixels_on(world: &World, camera: &Camera, objects: &[u32]) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for y in 0..camera.height() {
        for x in 0..camera.width() {
            let all = [(0.1, 0.1), (0.9, 0.1), (0.1, 0.9), (0.9, 0.9)]
                .iter()
                .all(|&(dx, dy)| {
                    world
                        .intersect(&camera.ray(x as f32 + dx, y as f32 + dy), f32::INFINITY)
                        .is_some_and(|h| objects.contains(&h.object))
                });
            if all {
                out.push((x, y));
            }
        }
    }
    out
}

/// Mean and standard error of the mean of independent estimates.
fn mean_se(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, (var / n).sqrt())
}

/// Asserts that the per-channel mean over `pixels` is within 4 standard errors plus `floor`
/// (relative to the expected value) of `expected`; returns the means.
fn assert_pixels(
    film: &Film,
    pixels: &[(u32, u32)],
    expected: Vec3,
    floor: f64,
    what: &str,
) -> [f64; 3] {
    assert!(pixels.len() >= 16, "{what}: only {} pixels", pixels.len());
    let mut means = [0.0; 3];
    for c in 0..3 {
        let xs: Vec<f64> = pixels
            .iter()
            .map(|&(x, y)| f64::from(film.get(x, y)[c]))
            .collect();
        let (m, se) = mean_se(&xs);
        let e = f64::from(expected[c]);
        let tol = 4.0 * se + floor * e;
        assert!(
            (m - e).abs() <= tol,
            "{what}, channel {c}: mean {m:.5} over {} px, expected {e:.5} (tolerance {tol:.5}, \
             standard error {se:.5})",
            pixels.len()
        );
        means[c] = m;
    }
    println!(
        "{what}: {means:.4?} expected {expected} over {} px",
        pixels.len()
    );
    means
}

#[test]
fn convex_diffuse_objects_under_a_constant_sky_show_albedo_times_sky_at_one_bounce() {
    // One bounce (direct light only): every point sees the whole sky over its hemisphere, so
    // L_o = a/π ∫ L cos θ dω = a L. Flat-shaded meshes keep this exact for the facets. The
    // reported bug (every unbounded shadow ray of a mesh blocked) gave 0.399 for 0.8 here.
    let sky = Vec3::new(0.6, 0.9, 1.2);
    let a = 0.8;
    let cases: &[(&str, Shape)] = &[
        (
            "analytic sphere",
            Shape::Sphere(Sphere {
                center: Vec3::ZERO,
                radius: 1.0,
            }),
        ),
        (
            "528-triangle sphere",
            Shape::Mesh(shapes::uv_sphere(Vec3::ZERO, 1.0, 24, 12)),
        ),
        (
            "icosphere",
            Shape::Mesh(shapes::icosphere(Vec3::ZERO, 1.0, 2)),
        ),
        (
            "cube",
            Shape::Mesh(shapes::cuboid(Vec3::splat(-0.7), Vec3::splat(0.7))),
        ),
    ];
    for pose in poses() {
        let camera = pose.camera(Vec3::new(0.0, 1.5, 4.0), Vec3::ZERO, Vec3::Y, 40.0, 32, 32);
        for (name, shape) in cases {
            let name = &format!("{name}, {}", pose.name);
            let scene = build(pose, &[(shape.clone(), a)]);
            let on = pixels_on(&scene.world, &camera, &[0]);
            assert!(on.len() > 150, "{name}: {} px on the object", on.len());
            for sampling in SAMPLINGS {
                let name = &format!("{name}, {sampling:?}");
                let film = render(&scene, &camera, &[], sky, 1, 16, sampling);
                // Sky and BSDF sampling coincide for a Lambertian surface, and the sky is the only
                // light to pick, so the renderer's estimator has no variance here; 1e-4 covers
                // float rounding.
                assert_pixels(&film, &on, sky * a, 1e-4, name);
                // The background sees the sky directly.
                assert!((film.get(0, 0) - sky).abs().max_element() < 1e-6, "{name}");
            }
        }
    }
}

#[test]
fn white_furnace_shows_the_sky_everywhere() {
    // Albedo 1 everywhere under a constant sky L: radiance L everywhere, whatever the geometry
    // (here concave: spheres over a floor, seeing each other). Paths are cut at 24 scattering
    // events, which loses the energy of paths that have not escaped by then. The worst point
    // (on the floor under the big sphere) has at most a fraction (r/h)^2 = (1/1.5)^2 = 0.44 of its
    // cosine-weighted hemisphere blocked, and the sphere's underside sees only floor, so a path
    // survives two bounces with probability <= 0.44: the loss is < 0.44^12 = 6e-5 of L.
    let sky = Vec3::new(0.75, 0.75, 0.75);
    let env_radiance = Vec3::new(0.5, 0.3, 0.2);
    let env = Light::Environment(std::sync::Arc::new(
        render::EnvironmentMap::from_texels(16, 8, vec![env_radiance; 128], 1.0, 0.0).unwrap(),
    ));
    let analytic = vec![
        (
            Shape::Plane(Plane {
                point: Vec3::ZERO,
                normal: Vec3::Y,
            }),
            1.0,
        ),
        (
            Shape::Sphere(Sphere {
                center: Vec3::new(0.0, 1.5, 0.0),
                radius: 1.0,
            }),
            1.0,
        ),
        (
            Shape::Sphere(Sphere {
                center: Vec3::new(1.6, 0.6, 0.8),
                radius: 0.5,
            }),
            1.0,
        ),
    ];
    let mesh = vec![
        (
            Shape::Mesh(shapes::quad(
                Vec3::new(-30.0, 0.0, 30.0),
                Vec3::new(60.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -60.0),
            )),
            1.0,
        ),
        (
            Shape::Mesh(shapes::icosphere(Vec3::new(0.0, 1.5, 0.0), 1.0, 2)),
            1.0,
        ),
        (
            Shape::Mesh(shapes::icosphere(Vec3::new(1.6, 0.6, 0.8), 0.5, 1)),
            1.0,
        ),
    ];
    for pose in poses() {
        let camera = pose.camera(
            Vec3::new(0.0, 2.5, 5.0),
            Vec3::new(0.0, 0.8, 0.0),
            Vec3::Y,
            45.0,
            24,
            24,
        );
        for (name, objects) in [("analytic", &analytic), ("meshes", &mesh)] {
            let scene = build(pose, objects);
            let all: Vec<(u32, u32)> = (0..24).flat_map(|y| (0..24).map(move |x| (x, y))).collect();
            let spheres = pixels_on(&scene.world, &camera, &[1, 2]);
            assert!(
                spheres.len() > 40,
                "{name}: {} px on the spheres",
                spheres.len()
            );
            // The sky alone, and the sky plus a constant environment map (a second light of
            // another radiance, sampled uniformly over the sphere and weighted by MIS with its
            // own density): the furnace then shows their sum.
            for (lights, total) in [(vec![], sky), (vec![env.clone()], sky + env_radiance)] {
                for sampling in SAMPLINGS {
                    let name = &format!(
                        "{name}, {}, {} lights, {sampling:?}",
                        pose.name,
                        lights.len() + 1
                    );
                    let film = render(&scene, &camera, &lights, sky, 24, 64, sampling);
                    assert_pixels(
                        &film,
                        &all,
                        total,
                        1e-3,
                        &format!("furnace, {name}, all pixels"),
                    );
                    assert_pixels(
                        &film,
                        &spheres,
                        total,
                        1e-3,
                        &format!("furnace, {name}, spheres"),
                    );
                }
            }
        }
    }
}

#[test]
fn diffuse_plane_under_sky_and_sun_matches_lambert() {
    // L_o = a/π (∫ L cos θ dω + E cos θ_sun) = a (L + E cos θ_sun / π); a sun below the horizon
    // adds nothing. Depth 3: an open plane sees nothing but sky, so bounces must add nothing.
    let a = 0.7;
    let sky = Vec3::new(0.5, 0.7, 0.9);
    let e = Vec3::new(3.0, 2.0, 1.0);
    let grounds = [
        (
            "analytic plane",
            Shape::Plane(Plane {
                point: Vec3::ZERO,
                normal: Vec3::Y,
            }),
        ),
        (
            "quad mesh",
            Shape::Mesh(shapes::quad(
                Vec3::new(-100.0, 0.0, 100.0),
                Vec3::new(200.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -200.0),
            )),
        ),
    ];
    for pose in poses() {
        let camera = pose.camera(Vec3::new(0.0, 2.0, 0.0), Vec3::ZERO, Vec3::Z, 30.0, 16, 16);
        for (name, ground) in &grounds {
            let name = &format!("{name}, {}", pose.name);
            let scene = build(pose, &[(ground.clone(), a)]);
            let all: Vec<(u32, u32)> = (0..16).flat_map(|y| (0..16).map(move |x| (x, y))).collect();
            for theta_deg in [0.0f64, 60.0, 100.0] {
                let theta = theta_deg.to_radians();
                let towards_sun = Vec3::new(
                    theta.sin() as f32,
                    theta.cos() as f32,
                    0.3 * theta.sin() as f32,
                );
                let cos = f64::from(towards_sun.normalize().y).max(0.0);
                let sun = pose.sun(towards_sun, e);
                let expected = (sky + e * (cos / PI) as f32) * a;
                for sampling in SAMPLINGS {
                    // Every light at every vertex: a zero-variance estimator on an open plane,
                    // 1e-4 covers float rounding. One light per vertex: each sample sees the sun
                    // or the sky, about as likely, so a sample's sun term is 0 or twice its mean;
                    // 64 spp bring the standard error of the mean over the image to ~0.5%.
                    let spp = if sampling == LightSampling::One {
                        64
                    } else {
                        4
                    };
                    let film = render(
                        &scene,
                        &camera,
                        std::slice::from_ref(&sun),
                        sky,
                        3,
                        spp,
                        sampling,
                    );
                    assert_pixels(
                        &film,
                        &all,
                        expected,
                        1e-4,
                        &format!("{name}, sun at {theta_deg}°, {sampling:?}"),
                    );
                }
            }
        }
    }
}

#[test]
fn one_light_per_vertex_adds_up_every_light() {
    // A Lambertian plane (albedo a) under a sky L, a constant environment map L_env, three suns
    // (one below the horizon) and a point light of intensity I at height h:
    //   L_o(x) = a (L + L_env + Σ E_i max(0, cos θ_i) / π + I cos θ_p(x) / (π d(x)²)).
    // Drawing one light per vertex, each path sees one of them divided by the probability of
    // drawing it there (the sun below the horizon never, being unable to contribute); the
    // relative residuals of the pixels against the closed form at their centres then average to
    // zero within their standard error plus a floor of 2e-4 for the pixel footprint: the lamp's
    // irradiance E ∝ h / d³ has |E''/E| <= 3/h² = 1/3 m⁻², so averaging it over a pixel of side
    // Δ ≈ 0.06 m moves it by at most Δ²/24 · 1/3 ≈ 5e-5 per axis, 1e-4 for both. Every light at every vertex must agree, and one light
    // per vertex must trace at most one shadow ray per path here (depth 1: camera ray, shadow ray,
    // the escaping BSDF ray).
    let a = 0.6f32;
    let sky = Vec3::new(0.3, 0.4, 0.5);
    let env_radiance = Vec3::new(0.2, 0.15, 0.1);
    let env = Light::Environment(std::sync::Arc::new(
        render::EnvironmentMap::from_texels(16, 8, vec![env_radiance; 128], 1.0, 0.0).unwrap(),
    ));
    let suns = [
        (Vec3::new(0.3, 1.0, 0.2), Vec3::new(2.0, 1.8, 1.5)),
        (Vec3::new(-1.0, 0.4, 0.5), Vec3::new(0.5, 1.0, 2.0)),
        (Vec3::new(0.2, -0.3, 1.0), Vec3::new(5.0, 5.0, 5.0)),
    ];
    let (lamp, intensity) = (Vec3::new(0.7, 3.0, -0.4), Vec3::new(9.0, 6.0, 4.0));
    let grounds = [
        (
            "analytic plane",
            Shape::Plane(Plane {
                point: Vec3::ZERO,
                normal: Vec3::Y,
            }),
        ),
        (
            "quad mesh",
            Shape::Mesh(shapes::quad(
                Vec3::new(-100.0, 0.0, 100.0),
                Vec3::new(200.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -200.0),
            )),
        ),
    ];
    let n_px = 24u32;
    for pose in poses() {
        let camera = pose.camera(
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::ZERO,
            Vec3::Z,
            40.0,
            n_px,
            n_px,
        );
        let mut lights: Vec<Light> = suns.iter().map(|&(t, e)| pose.sun(t, e)).collect();
        lights.push(Light::point(pose.v(lamp), intensity).unwrap());
        lights.push(env.clone());
        lights.push(Light::sky(sky).unwrap());
        // The closed form at a point of the plane (in the unrotated frame).
        let closed_form = |x: Vec3| -> Vec3 {
            let mut e_sum = Vec3::ZERO;
            for &(t, e) in &suns {
                e_sum += e * t.normalize().y.max(0.0);
            }
            let d = lamp - x;
            e_sum += intensity * (d.y / d.length()) / d.length_squared();
            (sky + env_radiance + e_sum / std::f32::consts::PI) * a
        };
        for (name, ground) in &grounds {
            let scene = build(pose, &[(ground.clone(), a)]);
            let centres: Vec<Vec3> = (0..n_px * n_px)
                .map(|i| {
                    let ray = camera.pixel_ray(i % n_px, i / n_px);
                    let hit = scene.world.intersect(&ray, f32::INFINITY).expect("plane");
                    pose.q.inverse() * hit.position
                })
                .collect();
            for sampling in SAMPLINGS {
                let name = &format!("{name}, {}, {sampling:?}", pose.name);
                let input = RenderInput {
                    world: &scene.world,
                    camera: &camera,
                    lights: &lights,
                    materials: &scene.materials,
                };
                // One light per vertex has the larger variance: 128 spp put its standard error
                // near 0.2%.
                let spp = if sampling == LightSampling::One {
                    128
                } else {
                    16
                };
                let (film, stats) = render::render(
                    &input,
                    RenderSettings {
                        spp,
                        max_depth: 1,
                        seed: 5,
                        light_sampling: sampling,
                    },
                    &|_, _| {},
                )
                .unwrap();
                assert_eq!(stats.dropped_samples, 0);
                let paths = u64::from(n_px * n_px * spp);
                if sampling == LightSampling::One {
                    assert!(stats.rays <= 3 * paths, "{name}: {} rays", stats.rays);
                } else {
                    // Shadow rays to two suns, the lamp and the sky (and to the map when its draw
                    // lies above the plane), besides the camera ray and the escaping one.
                    assert!(stats.rays > 5 * paths, "{name}: {} rays", stats.rays);
                }
                for c in 0..3 {
                    let residuals: Vec<f64> = centres
                        .iter()
                        .enumerate()
                        .map(|(i, &x)| {
                            let (px, py) = (i as u32 % n_px, i as u32 / n_px);
                            let expected = closed_form(x)[c];
                            f64::from((film.get(px, py)[c] - expected) / expected)
                        })
                        .collect();
                    let (m, se) = mean_se(&residuals);
                    println!("{name}, channel {c}: mean relative residual {m:.5} (se {se:.5})");
                    assert!(
                        m.abs() <= 4.0 * se + 2e-4,
                        "{name}, channel {c}: mean relative residual {m:.5}, standard error \
                         {se:.5}"
                    );
                }
            }
        }
    }
}

/// Area of the convex hull of 2D points (Andrew's monotone chain, shoelace formula).
fn convex_hull_area(mut p: Vec<DVec2>) -> f64 {
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    let n = hull.len();
    (0..n)
        .map(|i| hull[i].perp_dot(hull[(i + 1) % n]))
        .sum::<f64>()
        * 0.5
}

#[test]
fn a_blocker_casts_the_shadow_area_its_projection_predicts() {
    // A sun at 30° from the zenith (in the x-y plane) over a ground plane y = 0; blockers high
    // above; a camera *below* the blockers looking straight down at the shadow, so it does not
    // see them. For a pinhole looking perpendicularly at a plane, raster position maps linearly
    // to the plane, so every pixel covers the same ground area A_px and the jittered samples
    // are uniform over it: sum(pixel) / lit radiance * A_px estimates the lit area without bias.
    // Shadow areas (projection of the blocker along the light onto the ground):
    // - sphere of radius R: an ellipse of semi-axes R and R / cos θ, area π R² / cos θ;
    // - icosphere: the convex hull of its vertices projected along the light (computed here);
    // - flat square of area A with unit normal n: A |n·l| / |N·l| (N = ground normal).
    let theta = 30f64.to_radians();
    let l = Vec3::new(theta.sin() as f32, theta.cos() as f32, 0.0);
    let (a, e) = (0.5f32, std::f32::consts::PI);
    let lit = f64::from(a * e) * theta.cos() / PI;
    let height = 10.0f32;
    // Where the centre of a blocker at (0, height, 0) casts its shadow.
    let cx = -(f64::from(height) * theta.tan()) as f32;
    let (cam_h, half) = (5.0f32, 1.6f32);
    let n_px = 64u32;
    let vfov = 2.0 * (half / cam_h).atan().to_degrees();
    let px_area = f64::from(2.0 * half / n_px as f32).powi(2);
    let centre = Vec3::new(0.0, height, 0.0);
    let r = 1.0f32;
    let project = |p: Vec3| {
        // Along -l down to y = 0.
        let s = p.y / l.y;
        let q = p - l * s;
        DVec2::new(f64::from(q.x), f64::from(q.z))
    };
    let ico = shapes::icosphere(centre, r, 3);
    let ico_area = convex_hull_area(ico.positions.iter().map(|&p| project(p)).collect());
    let tilt = 40f32.to_radians();
    let (u, v) = (Vec3::X * 2.0, Vec3::new(0.0, -tilt.sin(), tilt.cos()) * 2.0);
    let square = shapes::quad(centre - (u + v) * 0.5, u, v);
    let square_normal = u.cross(v).normalize();
    let square_area = 4.0 * f64::from(square_normal.dot(l).abs()) / f64::from(l.y);
    let blockers: Vec<(&str, Shape, f64)> = vec![
        (
            "analytic sphere",
            Shape::Sphere(Sphere {
                center: centre,
                radius: r,
            }),
            PI * f64::from(r * r) / theta.cos(),
        ),
        ("icosphere", Shape::Mesh(ico), ico_area),
        ("tilted square", Shape::Mesh(square), square_area),
    ];
    // The polyhedron is inscribed in the sphere: its shadow is a little smaller.
    assert!(ico_area < PI / theta.cos() && ico_area > 0.98 * PI / theta.cos());
    for pose in poses() {
        let camera = pose.camera(
            Vec3::new(cx, cam_h, 0.0),
            Vec3::new(cx, 0.0, 0.0),
            Vec3::Z,
            vfov,
            n_px,
            n_px,
        );
        for (blocker_name, blocker, expected) in &blockers {
            let blocker_name = &format!("{blocker_name}, {}", pose.name);
            let expected = *expected;
            for ground_name in ["analytic plane", "quad mesh"] {
                let ground = if ground_name == "analytic plane" {
                    Shape::Plane(Plane {
                        point: Vec3::ZERO,
                        normal: Vec3::Y,
                    })
                } else {
                    Shape::Mesh(shapes::quad(
                        Vec3::new(cx - 50.0, 0.0, 50.0),
                        Vec3::new(100.0, 0.0, 0.0),
                        Vec3::new(0.0, 0.0, -100.0),
                    ))
                };
                let scene = build(pose, &[(ground, a), (blocker.clone(), a)]);
                let spp = 32;
                let film = render(
                    &scene,
                    &camera,
                    &[pose.sun(l, Vec3::splat(e))],
                    Vec3::ZERO,
                    1,
                    spp,
                    LightSampling::All,
                );
                // Lit fraction of each pixel, and its binomial variance given that fraction.
                let (mut lit_px, mut var) = (0.0, 0.0);
                for p in film.pixels() {
                    let f = f64::from(p.x) / lit;
                    assert!((-1e-4..=1.0 + 1e-4).contains(&f), "pixel value {p}");
                    lit_px += f;
                    var += f * (1.0 - f) / f64::from(spp);
                }
                let shadow = (f64::from(n_px * n_px) - lit_px) * px_area;
                let se = var.sqrt() * px_area;
                let tol = 4.0 * se + 1e-3 * expected;
                println!(
                "{blocker_name} over {ground_name}: shadow {shadow:.4}, expected {expected:.4} \
                 (standard error {se:.4})"
            );
                assert!(
                    (shadow - expected).abs() <= tol,
                    "{blocker_name} over {ground_name}: shadow area {shadow:.4}, expected \
                 {expected:.4} (tolerance {tol:.4})"
                );
            }
        }
    }
}

/// Exposure options: `rays` per point, rays of length `max_distance`.
fn exposure_options(rays: u32, max_distance: f32) -> BakeOptions {
    BakeOptions {
        exposure_rays: rays,
        max_distance,
        seed: 11,
        ..BakeOptions::default()
    }
}

/// Mean exposure at `p` (normal +Y, both in `pose`) over `items` independent estimates of
/// `rays` rays each, and the binomial standard error of that mean for true value `f`
/// (stratified sampling can only do better).
fn mean_exposure(
    world: &World,
    pose: Pose,
    p: Vec3,
    options: &BakeOptions,
    items: u64,
    f: f64,
) -> (f64, f64) {
    let (p, n) = (pose.v(p), pose.v(Vec3::Y).normalize());
    let sum: f64 = (0..items)
        .map(|i| f64::from(exposure_at(world, p, n, n, options, i).exposure))
        .sum();
    let n = items as f64 * f64::from(options.exposure_rays);
    (sum / items as f64, (f * (1.0 - f) / n).sqrt())
}

#[test]
fn open_plane_bakes_exposure_one_with_unbounded_rays() {
    // Nothing above an open plane: every exposure ray escapes, at any distance. The default
    // max_distance is infinite, which is what the statue pipeline uses and what the reported bug
    // broke for meshes (exposure 0 everywhere).
    let options = BakeOptions::default();
    assert!(options.max_distance.is_infinite());
    let size = 40.0;
    let p = vec![
        Vec3::new(-size, 0.0, size),
        Vec3::new(size, 0.0, size),
        Vec3::new(size, 0.0, -size),
        Vec3::new(-size, 0.0, -size),
    ];
    let uv = vec![Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::Y];
    let quad = Mesh::new(p, None, Some(uv), vec![[0, 1, 2], [0, 2, 3]]).unwrap();
    for pose in poses() {
        let camera = pose.camera(Vec3::new(0.0, 3.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0, 24, 16);
        for (name, shape) in [
            (
                "analytic plane",
                Shape::Plane(Plane {
                    point: Vec3::ZERO,
                    normal: Vec3::Y,
                }),
            ),
            ("quad mesh", Shape::Mesh(quad.clone())),
        ] {
            let name = &format!("{name}, {}", pose.name);
            let scene = build(pose, &[(shape, 1.0)]);
            let maps = bake_screen(&scene.world, &camera, &options, &no_progress).unwrap();
            assert_eq!(maps.covered_count(), 24 * 16, "{name}");
            let wrong = maps
                .exposure
                .as_slice()
                .iter()
                .filter(|&&e| e != 1.0)
                .count();
            assert_eq!(
                wrong,
                0,
                "{name}: {wrong} pixels with exposure != 1, e.g. {:?}",
                maps.exposure.as_slice().iter().find(|&&e| e != 1.0)
            );
        }
        let scene = build(pose, &[(Shape::Mesh(quad.clone()), 1.0)]);
        let layout = TextureLayout {
            width: 16,
            height: 16,
            gutter: 1,
        };
        let maps = bake_texture(&scene.world, 0, layout, &options, &no_progress).unwrap();
        assert_eq!(maps.covered_count(), 16 * 16);
        assert!(
            maps.exposure.as_slice().iter().all(|&e| e == 1.0),
            "texture bake, {}",
            pose.name
        );
    }
}

/// Closed form of the exposure at distance `x` from an infinite wall, rays of length `d`.
///
/// Cosine-weighted directions are uniform points (u, v) of the unit disk lifted to the
/// hemisphere (Malley's method), u along the floor towards the wall. A direction going towards
/// the wall (u < 0) meets the infinite wall at distance x / |u|, so it is blocked exactly when
/// |u| >= x / d. The open share is the half disk away from the wall plus the strip
/// -x/d < u < 0 of the half towards it: with s = min(x / d, 1), the strip has area
/// s sqrt(1 - s²) + asin s, and exposure = 1/2 + (s sqrt(1 - s²) + asin s) / π.
/// (d infinite: 1/2, the known value at an inside corner; x >= d: 1.)
fn wall_exposure(x: f64, d: f64) -> f64 {
    let s = (x / d).min(1.0);
    0.5 + (s * (1.0 - s * s).sqrt() + s.asin()) / PI
}

#[test]
fn exposure_beside_a_wall_matches_the_closed_form() {
    let analytic = vec![
        (
            Shape::Plane(Plane {
                point: Vec3::ZERO,
                normal: Vec3::Y,
            }),
            1.0,
        ),
        (
            Shape::Plane(Plane {
                point: Vec3::ZERO,
                normal: Vec3::X,
            }),
            1.0,
        ),
    ];
    // Meshes: 1 km squares, far larger than any ray that can hit them (rays of length 4).
    let k = 500.0;
    let mesh = vec![
        (
            Shape::Mesh(shapes::quad(
                Vec3::new(0.0, 0.0, k),
                Vec3::new(k, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -2.0 * k),
            )),
            1.0,
        ),
        (
            Shape::Mesh(shapes::quad(
                Vec3::new(0.0, 0.0, -k),
                Vec3::new(0.0, k, 0.0),
                Vec3::new(0.0, 0.0, 2.0 * k),
            )),
            1.0,
        ),
    ];
    let d = 4.0;
    for pose in poses() {
        for (name, objects, wall_size) in [
            ("analytic planes", &analytic, f64::INFINITY),
            ("quad meshes", &mesh, f64::from(k) - 0.3),
        ] {
            let name = &format!("{name}, {}", pose.name);
            let scene = build(pose, objects);
            let distances = [d, f64::INFINITY];
            for &dist in &distances {
                let options = exposure_options(256, dist as f32);
                for x in [0.25, 1.0, 2.0, 3.5, 5.0] {
                    let f = wall_exposure(x, dist);
                    let (m, se) = mean_exposure(
                        &scene.world,
                        pose,
                        Vec3::new(x as f32, 0.0, 0.3),
                        &options,
                        48,
                        f,
                    );
                    // The ray origin is nudged 5e-5 off the floor: 1e-4 covers it and rounding.
                    // A finite wall (meshes) lets escape the rays that would meet the infinite one
                    // beyond its edge: those reach x = 0 more than `wall_size` away, so |u| <
                    // x / wall_size, a cosine-weighted share below 2 x / (π wall_size), and only
                    // when the rays are long enough.
                    let leak = if dist * 1.0 > wall_size {
                        2.0 * x / (PI * wall_size)
                    } else {
                        0.0
                    };
                    let tol = 4.0 * se + 1e-4 + leak;
                    println!(
                        "{name}, max_distance {dist}, x = {x}: exposure {m:.4}, closed form {f:.4}"
                    );
                    assert!(
                    (m - f).abs() <= tol,
                    "{name}, max_distance {dist}, x = {x}: exposure {m:.4}, closed form {f:.4} \
                     (tolerance {tol:.4})"
                );
                }
            }
        }
    }
}

/// Closed form of the exposure at `x` across the floor of an infinitely long trough of width
/// `w` with walls of height `h`, unbounded rays.
///
/// In the cross-section, a direction's projected angle φ from the normal (tan φ = u / z for a
/// disk point (u, v) lifted to z = sqrt(1 - u² - v²)) satisfies u = sin φ sqrt(1 - v²); for
/// fixed v, u is uniform on the chord, so the cosine-weighted share of directions with
/// φ in [φ1, φ2] is (sin φ2 - sin φ1) / 2, independent of v: the 2D view factor of a strip
/// (Nusselt; Hottel's crossed strings give the same for finite strips). A ray escapes exactly
/// when its projection passes between the wall tops, at sin φ1 = -x / sqrt(x² + h²) and
/// sin φ2 = (w - x) / sqrt((w - x)² + h²).
fn trough_exposure(x: f64, w: f64, h: f64) -> f64 {
    0.5 * (x / (x * x + h * h).sqrt() + (w - x) / ((w - x).powi(2) + h * h).sqrt())
}

#[test]
fn exposure_on_the_floor_of_a_long_trough_matches_the_view_factor() {
    // Floor x in [0, 1], walls 0.5 high at x = 0 and x = 1, 4 km long, in 40 m segments so that
    // triangle coordinates stay small. Bias of the finite length: a ray outside the opening
    // hits a wall within z-distance w |v| / |u|, so it escapes through an end only if
    // |u| < w / 2000; the cosine-weighted share of those directions is below 2 (w / 2000) / π
    // = 3.2e-4 (they can only raise the estimate).
    let (w, h, half_len, seg) = (1.0f32, 0.5f32, 2000.0f32, 40.0f32);
    let mut tris = Vec::new();
    let mut z = -half_len;
    while z < half_len {
        let dz = Vec3::new(0.0, 0.0, seg);
        let o = Vec3::new(0.0, 0.0, z);
        tris.extend(shapes::quad_triangles(o, dz, Vec3::X * w)); // floor, normal +Y
        tris.extend(shapes::quad_triangles(o, Vec3::Y * h, dz)); // wall x = 0, normal +X
        tris.extend(shapes::quad_triangles(o + Vec3::X * w, dz, Vec3::Y * h)); // x = w, -X
        z += seg;
    }
    let trough = [(Shape::Mesh(shapes::flat_mesh(&tris)), 1.0)];
    let options = exposure_options(256, f32::INFINITY);
    for pose in poses() {
        let scene = build(pose, &trough);
        for x in [0.05f64, 0.25, 0.5, 0.8] {
            let f = trough_exposure(x, f64::from(w), f64::from(h));
            let (m, se) = mean_exposure(
                &scene.world,
                pose,
                Vec3::new(x as f32, 0.0, 0.7),
                &options,
                64,
                f,
            );
            let tol = 4.0 * se + 3.2e-4 + 1e-4;
            println!(
                "trough, {}, x = {x}: exposure {m:.4}, view factor {f:.4}",
                pose.name
            );
            assert!(
                (m - f).abs() <= tol,
                "trough, {}, x = {x}: exposure {m:.4}, view factor {f:.4} (tolerance {tol:.4})",
                pose.name
            );
        }
    }
}
