//! The aged statue in Bevy against the reference tracer: mean linear colour per age within 3%.
//!
//! The scene is `tests/data/statue_sun.toml`: `assets/maria.obj` in copper under cuprite and
//! brochantite (the Physical coupling), the reference camera (eye [1.6, 1.35, 4.2], target
//! [0, 0.92, 0], vertical field of view 30°, 240 × 320), lit by the sun of
//! `examples/scenes/statue.toml` alone (direction [-0.5, -0.7, -0.5], irradiance
//! [3.2, 3.0, 2.7] W/m²): no sky, no ground, direct light only. `tests/data` holds what the
//! `patina` CLI made of it (`make_statue_reference.sh` regenerates it): the texture-space
//! thickness maps of 1, 5 and 20 years of urban aging, the tracer's render at each age (64 spp;
//! the sun is a delta light, so the only noise is the pixels' antialiasing), and a coverage mask.
//!
//! Bevy renders the same mesh with a [`PatinaMaterial`] per age (that age's map as its
//! thickness texture), the same camera and a `DirectionalLight` of the sun's irradiance per
//! channel, with shadow maps (the statue shadows itself: the arm, the folds, the far side of
//! the head), no ambient light, no tonemapping, into an `Rgba32Float` target, at an exposure of
//! 1 (EV100 = -log2 1.2), so that a pixel is radiance in the tracer's units.
//!
//! The comparison is the mean linear RGB over the pixels the statue covers in both images:
//! drawn in Bevy's (alpha 1) and wholly covered in the tracer's (the mask; edge pixels are
//! antialiased there and not in Bevy, so they are left out). Each channel's mean must agree to
//! [`REL`] = 3%. The per-pixel images differ more than the means (Bevy's shadow map has a
//! filtered, biased edge, the tracer's shadow rays a sharp one), so per-pixel differences are
//! only reported.
//!
//! That the test can fail: each age's Bevy mean must also differ from the *other* ages'
//! tracer means by more than [`REL`] in some channel (asserted), so a render with the wrong
//! map would not pass. By hand: with the light 5% brighter (`LIGHT_SCALE = 1.05`) the test
//! fails, every age's means then +5.7% to +6.0% off.
//!
//! Measured (lavapipe): Bevy's means are +0.65% (1 y), +0.67% (5 y) and +0.95% (20 y) above the
//! tracer's, the same in R, G and B; 13456 pixels compared (all of the tracer's wholly covered
//! ones; Bevy draws 13781, the tracer covers 731 more in part). Per pixel the images differ by
//! 3-7.5% of the mean (mean absolute difference), mostly along shadow edges. Of the mean
//! difference, shadow-map disagreement (pixels black in one image and lit in the other: about
//! 270 lit only in Bevy, 210 only in the tracer) accounts for +0.04% to +0.1%; the rest is in
//! pixels lit in both, a uniform scale of about +0.6% not yet explained (Bevy's scale is right:
//! sphere_matches_cpu.rs agrees with patina-core to 1e-4 on average).
//!
//! Without a Vulkan adapter the test is skipped with a notice, unless `PATINA_REQUIRE_GPU=1`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use bevy::camera::{Exposure, RenderTarget};
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::light::{DirectionalLightShadowMap, GlobalAmbientLight};
use bevy::prelude::*;
use bevy::render::render_resource::TextureFormat;
use bevy::render::storage::ShaderBuffer;
use patina_bevy::{PatinaBuffers, PatinaMaterial};
use patina_core::bsdf::SpecularCoupling;
use patina_core::materials::{copper_under, Mineral};
use patina_wgsl::MaterialBuffers;

#[allow(dead_code)]
#[path = "../examples/support/headless.rs"]
mod headless;
use headless::{float_texels, headless_app, render_target, render_until, vulkan_available};
#[allow(dead_code)]
#[path = "../examples/support/statue_scene.rs"]
mod statue_scene;
use statue_scene::{EYE, TARGET, VFOV_DEGREES};

/// The frame, as statue_sun.toml's `resolution`. A row of `Rgba32Float` texels (16 bytes
/// each) is then 3840 bytes, a multiple of readback's 256-byte row alignment.
const WIDTH: u32 = 240;
const HEIGHT: u32 = 320;
/// A factor on the sun, 1 but to check by hand that the test fails (see the module docs).
const LIGHT_SCALE: f32 = 1.0;
/// Ages in years, as the data files name them.
const AGES: [u32; 3] = [1, 5, 20];
/// Relative tolerance on each channel's mean.
const REL: f64 = 0.03;
/// A pixel counts as the tracer's statue when the mask says it covers at least this much of it.
const FULL_COVERAGE: f32 = 0.999;
const MAX_FRAMES: usize = 300;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

/// An EXR's first layer: its size and its channels by name, rows top first.
fn read_exr(path: &Path) -> (usize, usize, HashMap<String, Vec<f32>>) {
    let image = exr::prelude::read_first_flat_layer_from_file(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let layer = image.layer_data;
    let channels = layer
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    (layer.size.width(), layer.size.height(), channels)
}

/// An RGB image of the tracer's, `WIDTH × HEIGHT` texels.
fn read_rgb(path: &Path) -> Vec<[f32; 3]> {
    let (w, h, c) = read_exr(path);
    assert_eq!(
        (w, h),
        (WIDTH as usize, HEIGHT as usize),
        "{}",
        path.display()
    );
    (0..w * h)
        .map(|i| [c["R"][i], c["G"][i], c["B"][i]])
        .collect()
}

/// The thickness map of `age`: the CLI's channels by layer name, as the material's layers
/// (cuprite, then brochantite; the map's black_crust channel has no layer here).
fn thickness_map(age: u32) -> Image {
    let path = data().join(format!("thickness_statue_{age}y.exr"));
    patina_bevy::read_thickness_map(&path, &["cuprite", "brochantite"])
        .unwrap_or_else(|e| panic!("{e}"))
}

#[path = "../examples/support/obj_mesh.rs"]
mod obj_mesh;

/// `assets/maria.obj` as a Bevy mesh (v flipped: the CLI's maps have row 0 at v = 1).
fn statue_mesh() -> Mesh {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/maria.obj");
    obj_mesh::load_obj(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Renders the statue with `thickness` and returns `WIDTH × HEIGHT` RGBA texels, rows top first.
fn render(mesh: Mesh, thickness: Image) -> Vec<[f32; 4]> {
    let mut app = headless_app(true);
    let world = app.world_mut();
    // No ambient light (Patina's shader adds none anyway; this keeps the scene honest).
    world.insert_resource(GlobalAmbientLight::NONE);
    // A finer shadow map than the default 2048²: one cascade over the statue's 1.9 m.
    world.insert_resource(DirectionalLightShadowMap { size: 4096 });
    let tarnish = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let mut packed = MaterialBuffers::new();
    let id = packed.push(&tarnish).unwrap();
    let buffers = PatinaBuffers::upload(&packed, &mut world.resource_mut::<Assets<ShaderBuffer>>());
    let thickness = world.resource_mut::<Assets<Image>>().add(thickness);
    let target = render_target(world, WIDTH, HEIGHT, TextureFormat::Rgba32Float);
    let material = world
        .resource_mut::<Assets<PatinaMaterial>>()
        .add(buffers.material(id, thickness));
    let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
    world.spawn((Mesh3d(mesh), MeshMaterial3d(material)));

    statue_scene::spawn_sun(world, LIGHT_SCALE);
    world.spawn((
        Camera3d::default(),
        Camera {
            clear_color: ClearColorConfig::Custom(Color::NONE),
            ..default()
        },
        RenderTarget::Image(target.clone().into()),
        Projection::Perspective(PerspectiveProjection {
            fov: VFOV_DEGREES.to_radians(),
            aspect_ratio: WIDTH as f32 / HEIGHT as f32,
            ..default()
        }),
        Transform::from_translation(EYE).looking_at(TARGET, Vec3::Y),
        Msaa::Off,
        Tonemapping::None,
        DebandDither::Disabled,
        Exposure {
            ev100: -1.2f32.log2(),
        },
    ));

    // Done when two consecutive readbacks agree and the statue is drawn and lit (the shadow
    // map and the material are in).
    let done = |frames: &[Vec<u8>]| match frames {
        [.., a, b] => {
            a == b
                && float_texels(b, WIDTH, HEIGHT)
                    .iter()
                    .any(|t| t[3] > 0.0 && t[0] > 0.0)
        }
        _ => false,
    };
    let bytes = render_until(&mut app, target, MAX_FRAMES, done)
        .unwrap_or_else(|| panic!("no stable render of the statue after {MAX_FRAMES} frames"));
    float_texels(&bytes, WIDTH, HEIGHT)
}

#[test]
fn aged_statue_matches_reference_tracer() {
    let what = "aged_statue_matches_reference_tracer";
    if !vulkan_available(what) {
        return;
    }
    let exposure = f64::from(
        Exposure {
            ev100: -1.2f32.log2(),
        }
        .exposure(),
    );
    // The tracer's statue: wholly covered pixels.
    let mask = read_rgb(&data().join("mask.exr"));
    let traced: Vec<bool> = mask.iter().map(|m| 1.0 - m[1] >= FULL_COVERAGE).collect();
    let partial = mask
        .iter()
        .filter(|m| m[1] < 1.0 && 1.0 - m[1] < FULL_COVERAGE)
        .count();

    let mean = |image: &[[f32; 3]], on: &[bool], scale: f64| -> [f64; 3] {
        let mut sum = [0.0f64; 3];
        let mut n = 0usize;
        for (p, _) in image.iter().zip(on).filter(|(_, &on)| on) {
            for c in 0..3 {
                sum[c] += f64::from(p[c]);
            }
            n += 1;
        }
        sum.map(|s| s / n as f64 / scale)
    };

    let mesh = statue_mesh();
    let mut results = Vec::new();
    for age in AGES {
        let reference = read_rgb(&data().join(format!("ref_{age}y.exr")));
        let bevy_rgba = render(mesh.clone(), thickness_map(age));
        let drawn: Vec<bool> = bevy_rgba.iter().map(|t| t[3] == 1.0).collect();
        let both: Vec<bool> = drawn.iter().zip(&traced).map(|(a, b)| *a && *b).collect();
        let (n_drawn, n_traced, n_both) = (
            drawn.iter().filter(|&&b| b).count(),
            traced.iter().filter(|&&b| b).count(),
            both.iter().filter(|&&b| b).count(),
        );
        let bevy_rgb: Vec<[f32; 3]> = bevy_rgba.iter().map(|t| [t[0], t[1], t[2]]).collect();
        let got = mean(&bevy_rgb, &both, exposure);
        let want = mean(&reference, &both, 1.0);
        let rel: [f64; 3] = core::array::from_fn(|c| got[c] / want[c] - 1.0);
        // Per pixel, for the record: the mean absolute difference relative to the mean.
        let mut abs = 0.0f64;
        for (i, _) in both.iter().enumerate().filter(|(_, &b)| b) {
            for c in 0..3 {
                abs += (f64::from(bevy_rgb[i][c]) / exposure - f64::from(reference[i][c])).abs();
            }
        }
        let per_pixel = abs / (3 * n_both) as f64 / (want.iter().sum::<f64>() / 3.0);
        // Where the difference comes from: pixels the tracer has black (in shadow, or facing
        // away) that Bevy lights, the reverse, and the pixels lit in both.
        let dark = |p: [f32; 3]| p == [0.0; 3];
        let (mut only_bevy, mut only_tracer, mut lit) = ((0usize, 0.0f64), (0usize, 0.0f64), 0.0);
        for i in (0..both.len()).filter(|&i| both[i]) {
            let d: f64 = (0..3)
                .map(|c| f64::from(bevy_rgb[i][c]) / exposure - f64::from(reference[i][c]))
                .sum::<f64>()
                / 3.0;
            match (dark(bevy_rgb[i]), dark(reference[i])) {
                (false, true) => only_bevy = (only_bevy.0 + 1, only_bevy.1 + d),
                (true, false) => only_tracer = (only_tracer.0 + 1, only_tracer.1 + d),
                _ => lit += d,
            }
        }
        let of_mean = |d: f64| 100.0 * d / n_both as f64 / (want.iter().sum::<f64>() / 3.0);
        println!(
            "{age:>2} y: of the mean difference, {:+.2}% from {} pixels lit only in Bevy, {:+.2}% \
             from {} lit only in the tracer, {:+.2}% from the rest",
            of_mean(only_bevy.1),
            only_bevy.0,
            of_mean(only_tracer.1),
            only_tracer.0,
            of_mean(lit),
        );
        println!(
            "{age:>2} y: Bevy {got:.4?}, tracer {want:.4?}, relative difference \
             [{:+.2}%, {:+.2}%, {:+.2}%]; pixels: Bevy {n_drawn}, tracer {n_traced} (+{partial} \
             partly covered, left out), both {n_both} ({:.1}% of the tracer's); mean |per-pixel \
             difference| {:.1}% of the mean",
            100.0 * rel[0],
            100.0 * rel[1],
            100.0 * rel[2],
            100.0 * n_both as f64 / n_traced as f64,
            100.0 * per_pixel,
        );
        assert!(
            n_both as f64 > 0.98 * n_traced as f64,
            "{age} y: the images' statues overlap in only {n_both} of the tracer's {n_traced} \
             pixels: the camera or the mesh differ"
        );
        results.push((age, got, want, rel));
    }
    for &(age, _, _, rel) in &results {
        assert!(
            rel.iter().all(|r| r.abs() <= REL),
            "{age} y: Bevy's mean colour differs from the tracer's by {rel:.4?} (relative), \
             more than {REL}"
        );
    }
    // The control: each age's render is told apart from the other ages' references.
    for &(age, got, _, _) in &results {
        for &(other, _, want, _) in results.iter().filter(|r| r.0 != age) {
            let apart = (0..3).any(|c| (got[c] / want[c] - 1.0).abs() > REL);
            assert!(
                apart,
                "{age} y's render is within {REL} of the {other} y reference too: the test \
                 cannot tell the ages apart"
            );
        }
    }
}
