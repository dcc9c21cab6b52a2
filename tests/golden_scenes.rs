//! Golden images of the example scenes, plus physical checks on the same renders.
//!
//! Every scene under `examples/scenes/` (except the full-size `statue.toml`, which is covered by
//! its aging steps below) is loaded with `Scene::load`, shrunk to a small image (64-96 px, a few
//! samples per pixel, paths of at most 3 bounces) and rendered; the 8-bit sRGB result is compared
//! with `tests/golden/<name>.png` by `common::assert_golden` (run with `PATINA_BLESS=1` to
//! rewrite the goldens after checking the images by eye).
//!
//! Goldens catch *changes*; they cannot say a render is right. So each test also asserts facts
//! that follow from the physics and not from the code's own output, on the linear film:
//! - a cuprite film absorbs (Leygraf et al. 2019: brown-black at 0.8 µm), so a sphere under
//!   0.8 µm of cuprite is darker than bare copper, in every coupling model;
//! - brochantite is green: 12 µm over cuprite (enough to hide it, Leygraf et al. 2019) has
//!   g > r, and more green per red than bare copper or 1 µm of brochantite;
//! - random deposition's interface width is the Poisson value `amount * sqrt(factor)`
//!   (Barabási & Stanley 1995, ch. 4), relaxation (RD_r) and steady thickening are smoother;
//! - aging the statue darkens it first (cuprite) and turns it green later (brochantite);
//! - in screen space, up-facing statue pixels are more exposed to the sky than down-facing ones,
//!   and exactly the pixels that see the statue are baked.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use common::{assert_golden, RENDER_TOLERANCE};
use glam::{Vec2, Vec3};
use patina::patina_core::bsdf::{LayeredMaterial, SpecularCoupling, Substrate};
use patina::patina_core::materials;
use patina::patina_maps::growth::{interface_width, RandomDeposition, SteadyThickening};
use patina::patina_maps::io::FalseColour;
use patina::patina_maps::{GeomMaps, LayerMaps, Map};
use patina::patina_ref_tracer::geometry::{Mesh, Plane, World, WorldBuilder};
use patina::patina_ref_tracer::render::{
    self, Film, LayerThickness, MapSpace, RenderInput, RenderSettings, SurfaceMaterial,
};
use patina::patina_ref_tracer::scene::{AgedMaps, BakedGeometry};
use patina::patina_ref_tracer::{Camera, Scene};

/// Path lengths of every golden render (direct light plus two bounces).
const MAX_DEPTH: u32 = 3;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("examples/scenes")
        .join(name)
}

/// Loads `name` and shrinks it for a golden render: `width x height` pixels, `spp` samples.
fn load_small(name: &str, width: u32, height: u32, spp: u32) -> Scene {
    let path = scene_path(name);
    let mut scene = Scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    scene.camera.width = width;
    scene.camera.height = height;
    scene.render.spp = spp;
    scene.render.max_depth = MAX_DEPTH;
    scene
}

/// Renders `scene` with `aged` layers; no sample may be dropped (a finite, non-negative BSDF).
fn render(scene: &Scene, world: &World, aged: &AgedMaps) -> (Film, Camera) {
    let camera = scene.camera.camera().unwrap();
    let materials = scene.surface_materials(&camera, aged).unwrap();
    let (film, stats) = scene
        .render_image(world, &camera, &materials, scene.render, &|_, _| {})
        .unwrap();
    assert_eq!(stats.dropped_samples, 0, "{}", scene.path.display());
    (film, camera)
}

/// Pixels whose whole footprint sees `object`: all four corner rays (inset by 0.1 px) hit it,
/// so the jittered samples of the render land on it too.
fn interior_pixels(world: &World, camera: &Camera, object: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for y in 0..camera.height() {
        for x in 0..camera.width() {
            let all = [(0.1, 0.1), (0.9, 0.1), (0.1, 0.9), (0.9, 0.9)]
                .iter()
                .all(|&(dx, dy)| {
                    let ray = camera.ray(x as f32 + dx, y as f32 + dy);
                    world
                        .intersect(&ray, f32::INFINITY)
                        .is_some_and(|h| h.object == object)
                });
            if all {
                out.push((x, y));
            }
        }
    }
    out
}

/// Mean linear radiance over `pixels`.
fn mean_of(film: &Film, pixels: &[(u32, u32)]) -> Vec3 {
    assert!(!pixels.is_empty());
    let sum: Vec3 = pixels.iter().map(|&(x, y)| film.get(x, y)).sum();
    sum / pixels.len() as f32
}

/// Mean green fraction g / (r + g + b) over `pixels`.
fn green_fraction(film: &Film, pixels: &[(u32, u32)]) -> f32 {
    let sum: f32 = pixels
        .iter()
        .map(|&(x, y)| {
            let c = film.get(x, y);
            c.y / (c.x + c.y + c.z).max(1e-6)
        })
        .sum();
    sum / pixels.len() as f32
}

/// Rec. 709 luminance of linear RGB.
fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

fn object_index(scene: &Scene, name: &str) -> u32 {
    scene
        .objects
        .iter()
        .position(|o| o.name == name)
        .unwrap_or_else(|| panic!("{} has no object {name}", scene.path.display())) as u32
}

// ---------------------------------------------------------------------------------------------
// KM swatches, one file per coupling model.

fn km_swatches(file: &str, golden: &str) {
    let scene = load_small(file, 96, 60, 16);
    let world = scene.build_world();
    let (film, camera) = render(&scene, &world, &AgedMaps::None);
    assert_golden(golden, 96, 60, &film.to_srgb8(1.0), RENDER_TOLERANCE);

    let region = |name: &str| {
        let px = interior_pixels(&world, &camera, object_index(&scene, name));
        // Each sphere spans about 13 px across; a small count means it is occluded or off screen.
        assert!(
            px.len() >= 40,
            "{golden}: only {} pixels of {name}",
            px.len()
        );
        mean_of(&film, &px)
    };
    let copper = region("cuprite_0");
    let cuprite = region("cuprite_0_8");
    let broch_1 = region("brochantite_1");
    let broch_12 = region("brochantite_12");
    let ratio = |c: Vec3| c.y / c.x.max(1e-6);
    eprintln!(
        "{golden}: copper {copper}, cuprite 0.8 {cuprite}, brochantite 1 {broch_1}, 12 {broch_12}"
    );
    assert!(
        luminance(cuprite) < luminance(copper),
        "{golden}: 0.8 µm cuprite {cuprite} is not darker than bare copper {copper}"
    );
    assert!(
        broch_12.y > broch_12.x,
        "{golden}: 12 µm brochantite {broch_12} is not green (g <= r)"
    );
    assert!(
        ratio(broch_12) > ratio(copper) && ratio(broch_12) > ratio(broch_1),
        "{golden}: 12 µm brochantite g/r {} not above bare copper's {} and 1 µm's {}",
        ratio(broch_12),
        ratio(copper),
        ratio(broch_1)
    );
}

#[test]
fn km_swatches_physical() {
    km_swatches("km_swatches.toml", "km_swatches");
}

#[test]
fn km_swatches_dorsey_hanrahan() {
    km_swatches(
        "km_swatches_dorsey_hanrahan.toml",
        "km_swatches_dorsey_hanrahan",
    );
}

#[test]
fn km_swatches_pharr() {
    km_swatches("km_swatches_pharr.toml", "km_swatches_pharr");
}

#[test]
fn km_swatches_ratio_squared() {
    km_swatches(
        "km_swatches_ratio_squared.toml",
        "km_swatches_ratio_squared",
    );
}

// ---------------------------------------------------------------------------------------------
// The COS 426 `.ray` swatch.

#[test]
fn swatch_ray() {
    // swatch.ray describes km_swatches.toml's scene with Patina's `.ray` extension
    // (#patina_material, #patina_render): both import to the same scene model, so they render
    // the same image. The only geometric difference is the ground: an infinite plane in TOML,
    // a 200 m square of two triangles in `.ray` (the camera sees under 10 m of it), so hit
    // points differ by float rounding and paths diverge rarely.
    let ray = load_small("swatch.ray", 96, 60, 16);
    let toml = load_small("km_swatches.toml", 96, 60, 16);
    assert_eq!(ray.objects.len(), 9, "ground mesh + 8 spheres");
    assert_eq!((ray.render.seed, toml.render.seed), (11, 11));
    let full = Scene::load(&scene_path("swatch.ray")).unwrap();
    assert_eq!(
        (full.camera.width, full.camera.height, full.render.spp),
        (800, 500, 64)
    );
    assert!((full.camera.vfov_degrees - 30.0).abs() < 1e-4);
    let (ray_world, toml_world) = (ray.build_world(), toml.build_world());
    let (a, camera) = render(&ray, &ray_world, &AgedMaps::None);
    let (b, _) = render(&toml, &toml_world, &AgedMaps::None);
    let n = a.pixels().len() as f32;
    let mut worst = 0.0f32;
    let mut sum = 0.0f32;
    let mut off = 0usize;
    for (p, q) in a.pixels().iter().zip(b.pixels()) {
        let d = (*p - *q).abs().max_element() / q.max_element().max(0.05);
        worst = worst.max(d);
        sum += d;
        if d > 0.02 {
            off += 1;
        }
    }
    eprintln!("swatch.ray vs km_swatches.toml: mean relative difference {}, worst {worst}, {off} pixels above 2%", sum / n);
    // Tolerances: mean relative difference below 0.5%, at most 1% of the pixels above 2%.
    assert!(sum / n < 0.005, "mean relative difference {}", sum / n);
    assert!(
        (off as f32) < 0.01 * n,
        "{off} of {n} pixels differ by more than 2%"
    );
    // The swatches themselves (whole-footprint pixels of each sphere) agree within 0.5%.
    for (i, name) in [
        "cuprite_0",
        "cuprite_0_1",
        "cuprite_0_3",
        "cuprite_0_8",
        "cuprite_2",
        "brochantite_1",
        "brochantite_4",
        "brochantite_12",
    ]
    .into_iter()
    .enumerate()
    {
        let px = interior_pixels(&ray_world, &camera, 1 + i as u32);
        assert!(px.len() >= 40, "{name}: only {} pixels", px.len());
        let (ma, mb) = (mean_of(&a, &px), mean_of(&b, &px));
        let rel = (ma - mb).abs().max_element() / mb.max_element();
        assert!(rel < 0.005, "{name}: .ray {ma} vs TOML {mb}");
        // And they are the layered material, not a diffuse stand-in: 12 µm brochantite is green.
        if name == "brochantite_12" {
            assert!(ma.y > ma.x, "{name}: {ma}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The statue, aged in texture space: 0, 5 and 50 years.

#[test]
fn statue_aging_steps() {
    let mut scene = load_small("statue.toml", 72, 96, 16);
    let aging = scene.aging.as_mut().unwrap();
    aging.map_size = (128, 128);
    aging.exposure_rays = 16;
    let world = scene.build_world();
    let baked = scene.bake_geometry(&world, &|_, _| {}).unwrap();
    let statue = object_index(&scene, "statue");
    let camera = scene.camera.camera().unwrap();
    let pixels = interior_pixels(&world, &camera, statue);
    assert!(pixels.len() > 500, "statue covers {} pixels", pixels.len());

    let mut stats = Vec::new();
    for years in [0.0f32, 5.0, 50.0] {
        let aged = scene.age(&baked, years).unwrap();
        let (film, _) = render(&scene, &world, &aged);
        let name = format!("statue_{years}y");
        assert_golden(&name, 72, 96, &film.to_srgb8(1.0), RENDER_TOLERANCE);
        let mean = mean_of(&film, &pixels);
        let green = green_fraction(&film, &pixels);
        eprintln!("{name}: mean {mean}, green fraction {green}");
        stats.push((years, luminance(mean), green));
    }
    let (_, lum0, green0) = stats[0];
    let (_, lum5, _) = stats[1];
    let (_, _, green50) = stats[2];
    // 5 years of urban air: 0.8 sqrt(5) = 1.8 µm of cuprite, no green yet (onset at 5 years).
    assert!(
        lum5 < lum0,
        "5 years ({lum5}) not darker than bare copper ({lum0})"
    );
    // 50 years: up to 56 µm of brochantite on open, up-facing areas.
    assert!(
        green50 > green0 + 0.03,
        "green fraction {green0} at 0 years, {green50} at 50"
    );
}

// ---------------------------------------------------------------------------------------------
// The statue with screen-space maps: the geometry maps in false colour, and one render.

/// `maps` side by side in false colour (`lo..hi` -> dark..bright), uncovered pixels mid grey.
fn false_colour_strip(maps: &[(&Map<f32>, f32, f32)], coverage: Option<&Map<bool>>) -> Vec<u8> {
    let (w, h) = maps[0].0.size();
    let mut rgb = Vec::with_capacity(maps.len() * w * h * 3);
    for y in 0..h {
        for (map, lo, hi) in maps {
            for x in 0..w {
                let covered = coverage.is_none_or(|c| c.get(x, y));
                let c = if covered {
                    FalseColour::srgb((map.get(x, y) - lo) / (hi - lo))
                } else {
                    [0.5; 3]
                };
                rgb.extend(c.map(|v| (v * 255.0).round() as u8));
            }
        }
    }
    rgb
}

#[test]
fn statue_screen_maps() {
    let (w, h) = (72u32, 96u32);
    let mut scene = load_small("statue_maps.toml", w, h, 16);
    scene.aging.as_mut().unwrap().exposure_rays = 16;
    let world = scene.build_world();
    let baked = scene.bake_geometry(&world, &|_, _| {}).unwrap();
    let BakedGeometry::Screen(geom) = &baked else {
        panic!("statue_maps.toml must bake in screen space");
    };
    assert_eq!(geom.incline.size(), (w as usize, h as usize));
    let strip = false_colour_strip(
        &[(&geom.incline, -1.0, 1.0), (&geom.exposure, 0.0, 1.0)],
        Some(&geom.coverage),
    );
    assert_golden("statue_maps_geometry", 2 * w, h, &strip, RENDER_TOLERANCE);

    // Coverage is the statue as seen through pixel centres.
    let camera = scene.camera.camera().unwrap();
    let statue = object_index(&scene, "statue");
    let mut mismatched = 0;
    for y in 0..h {
        for x in 0..w {
            let sees = world
                .intersect(&camera.pixel_ray(x, y), f32::INFINITY)
                .is_some_and(|hit| hit.object == statue);
            mismatched += usize::from(sees != geom.coverage.get(x as usize, y as usize));
        }
    }
    assert_eq!(mismatched, 0, "coverage differs from the statue's pixels");

    // Exposure is the cosine-weighted fraction of rays escaping to 2 m. Near the ground, half of
    // a vertical surface's hemisphere is ground closer than that; at the head (1.7-1.9 m up)
    // only rays steeper than ~58° below the horizon reach the ground within 2 m. So the top band
    // of the statue's pixels is more exposed than the bottom band.
    let rows: Vec<usize> = (0..h as usize)
        .filter(|&y| (0..w as usize).any(|x| geom.coverage.get(x, y)))
        .collect();
    let (top, bottom) = (rows[0], rows[rows.len() - 1]);
    let band = (bottom - top) * 15 / 100;
    let band_exposure = |y0: usize, y1: usize| {
        let (mut sum, mut n) = (0.0f64, 0u32);
        for y in y0..=y1 {
            for x in 0..w as usize {
                if geom.coverage.get(x, y) {
                    sum += f64::from(geom.exposure.get(x, y));
                    n += 1;
                }
            }
        }
        assert!(n >= 20, "rows {y0}..={y1}: {n} pixels");
        sum / f64::from(n)
    };
    let (head, foot) = (
        band_exposure(top, top + band),
        band_exposure(bottom - band, bottom),
    );
    eprintln!("statue_maps: exposure of the top band {head:.3}, bottom band {foot:.3}");
    assert!(
        head > foot + 0.1,
        "exposure of the top band {head}, bottom band {foot}"
    );

    let aged = scene.age(&baked, 20.0).unwrap();
    let (film, _) = render(&scene, &world, &aged);
    assert_golden(
        "statue_maps_20y",
        w,
        h,
        &film.to_srgb8(1.0),
        RENDER_TOLERANCE,
    );
}

// ---------------------------------------------------------------------------------------------
// Growth models on a plate: steady thickening vs random deposition vs RD with relaxation.

const PLATE: usize = 32;
/// Mean brochantite thickness of every model, µm: between the 1 and 4 µm swatches, where the
/// colour changes quickly with thickness, so texture shows.
const MEAN_GREEN: f32 = 2.0;
/// RD particles per texel (1 µm each, so the mean is `MEAN_GREEN`).
const RD_FACTOR: f32 = 2.0;

/// The three brochantite maps, all with mean 2 µm: ST (10 steps of 0.2 µm), RD and RD_r
/// (2 particles of 1 µm per texel; relaxation radius 2).
fn growth_maps() -> [(&'static str, Map<f32>); 3] {
    let plate = GeomMaps::uniform(PLATE, PLATE, 1.0, 1.0).unwrap();
    let grow = |f: &dyn Fn(&mut LayerMaps)| {
        let mut lm = LayerMaps::new(PLATE, PLATE, 1);
        f(&mut lm);
        lm.layer_map(0)
    };
    let st = grow(&|lm| {
        SteadyThickening::new(MEAN_GREEN / 10.0)
            .grow(lm, 0, &plate, 10, 5)
            .unwrap()
    });
    let rd = grow(&|lm| {
        RandomDeposition::new(RD_FACTOR, MEAN_GREEN / RD_FACTOR)
            .grow(lm, 0, &plate, 5)
            .map(|_| ())
            .unwrap()
    });
    let rdr = grow(&|lm| {
        RandomDeposition::new(RD_FACTOR, MEAN_GREEN / RD_FACTOR)
            .with_relaxation(2)
            .grow(lm, 0, &plate, 5)
            .map(|_| ())
            .unwrap()
    });
    [("ST", st), ("RD", rd), ("RD_r", rdr)]
}

/// A unit square in the y = 0 plane centred at `(cx, 0, 0)`, facing up, UVs over [0, 1]²
/// (v up, towards -z, so texel row 0 is the far edge).
fn plate_mesh(cx: f32) -> Mesh {
    let p = |x: f32, z: f32| Vec3::new(cx + x, 0.0, z);
    Mesh::new(
        vec![p(-0.5, 0.5), p(0.5, 0.5), p(0.5, -0.5), p(-0.5, -0.5)],
        None,
        Some(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ]),
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .unwrap()
}

/// RMS difference of the green channel between horizontally adjacent pixels of `pixels`: a
/// high-pass measure of texture that ignores smooth shading gradients across a plate.
fn green_texture(film: &Film, pixels: &[(u32, u32)]) -> f32 {
    let set: std::collections::HashSet<(u32, u32)> = pixels.iter().copied().collect();
    let (mut sum, mut n) = (0.0f64, 0u32);
    for &(x, y) in pixels {
        if set.contains(&(x + 1, y)) {
            let d = f64::from(film.get(x + 1, y).y - film.get(x, y).y);
            sum += d * d;
            n += 1;
        }
    }
    assert!(n >= 100, "{n} pixel pairs");
    (sum / f64::from(n)).sqrt() as f32
}

#[test]
fn growth_models_on_a_plate() {
    let maps = growth_maps();
    let width = |m: &Map<f32>| interface_width(m.as_slice().iter().copied());
    for (name, m) in &maps {
        eprintln!("{name}: mean {:.3} µm, W {:.3} µm", m.mean(), width(m));
        // Every model deposits the same mean (ST: zero-mean control noise, +-20% per step).
        assert!(
            (m.mean() - f64::from(MEAN_GREEN)).abs() < 0.05 * f64::from(MEAN_GREEN),
            "{name}: mean {}",
            m.mean()
        );
    }
    let (w_st, w_rd, w_rdr) = (width(&maps[0].1), width(&maps[1].1), width(&maps[2].1));
    // RD: Poisson counts with mean 2 of 1 µm particles, W = 1 µm x sqrt(2); over 1024 texels
    // the estimate's relative standard error is about 2.5%, so 10% is 4 standard errors.
    let poisson = f64::from(MEAN_GREEN / RD_FACTOR) * f64::from(RD_FACTOR).sqrt();
    assert!(
        (w_rd - poisson).abs() < 0.1 * poisson,
        "RD width {w_rd}, Poisson {poisson}"
    );
    assert!(w_rdr < 0.5 * w_rd, "RD_r width {w_rdr} vs RD {w_rd}");
    assert!(w_st < 0.5 * w_rdr, "ST width {w_st} vs RD_r {w_rdr}");

    let strip = false_colour_strip(
        &[
            (&maps[0].1, 0.0, 2.0 * MEAN_GREEN),
            (&maps[1].1, 0.0, 2.0 * MEAN_GREEN),
            (&maps[2].1, 0.0, 2.0 * MEAN_GREEN),
        ],
        None,
    );
    assert_golden(
        "growth_maps_false_colour",
        3 * PLATE as u32,
        PLATE as u32,
        &strip,
        RENDER_TOLERANCE,
    );

    // The three maps as brochantite over 0.8 µm of cuprite over copper: three plates side by
    // side (ST, RD, RD_r from left to right) on a grey floor, seen from straight above under
    // sky and sun.
    let mut b = WorldBuilder::new();
    for i in 0..3 {
        b.add_mesh(plate_mesh(1.1 * (i as f32 - 1.0)));
    }
    b.add_plane(Plane {
        point: Vec3::new(0.0, -0.01, 0.0),
        normal: Vec3::Y,
    });
    let world = b.build();
    let model = LayeredMaterial::new(
        materials::copper().substrate(),
        &[
            materials::cuprite().layer(),
            materials::brochantite().layer(),
        ],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let mut surfaces: Vec<SurfaceMaterial> = maps
        .iter()
        .map(|(_, m)| {
            let mut lm = LayerMaps::new(PLATE, PLATE, 1);
            lm.set_layer(0, m).unwrap();
            SurfaceMaterial::new(
                model.clone(),
                &[LayerThickness::Constant(0.8), LayerThickness::Map(0)],
                Some((Arc::new(lm), MapSpace::Texture)),
            )
            .unwrap()
        })
        .collect();
    let floor = LayeredMaterial::new(
        Substrate::Diffuse {
            albedo: Vec3::splat(0.45),
        },
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    surfaces.push(SurfaceMaterial::bare(floor));
    let (w, h) = (96u32, 36u32);
    let camera = Camera::new(
        Vec3::new(0.0, 3.4, 0.0),
        Vec3::ZERO,
        Vec3::NEG_Z,
        21.0,
        w,
        h,
    )
    .unwrap();
    let sun = render::Light::directional(Vec3::new(0.4, -1.0, -0.5), Vec3::new(3.0, 2.85, 2.6));
    let sky = render::Light::sky(Vec3::new(0.36, 0.4, 0.48));
    let lights = [sun.unwrap(), sky.unwrap()];
    let input = RenderInput {
        world: &world,
        camera: &camera,
        lights: &lights,
        materials: &surfaces,
    };
    let settings = RenderSettings {
        spp: 32,
        max_depth: MAX_DEPTH,
        seed: 3,
        light_sampling: render::LightSampling::All,
    };
    let (film, stats) = render::render(&input, settings, &|_, _| {}).unwrap();
    assert_eq!(stats.dropped_samples, 0);
    assert_golden("growth_plates", w, h, &film.to_srgb8(1.0), RENDER_TOLERANCE);

    // The rendered texture follows the thickness texture: RD's plate is grainier than RD_r's and
    // ST's. (RD_r against ST is below the Monte Carlo noise of a render this small.)
    let texture: Vec<f32> = (0..3)
        .map(|i| green_texture(&film, &interior_pixels(&world, &camera, i)))
        .collect();
    eprintln!(
        "rendered green texture ST {}, RD {}, RD_r {}",
        texture[0], texture[1], texture[2]
    );
    assert!(
        texture[1] > 1.5 * texture[2] && texture[1] > 1.5 * texture[0],
        "rendered green texture ST {}, RD {}, RD_r {}",
        texture[0],
        texture[1],
        texture[2]
    );
}
