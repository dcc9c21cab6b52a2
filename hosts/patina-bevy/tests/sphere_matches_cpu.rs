//! A headless Bevy render of a Patina sphere against patina-core, pixel by pixel.
//!
//! The scene: a unit sphere of copper under 0.8 µm of cuprite and 12 µm of brochantite (the
//! Physical coupling), seen by an orthographic camera, lit by one directional light; no shadows,
//! no ambient light, no tonemapping, no dithering, no MSAA, rendered to an `Rgba32Float` image
//! (Bevy renders straight into the target's format when the camera is not HDR, so nothing is
//! quantised). Each pixel of the render must equal `f(wo, wi) · cos θi · E` as patina-core
//! evaluates it at the pixel's analytic sphere normal, within 1% (relative). `E` is the light's
//! illuminance times the camera's exposure, the scale Bevy's own PBR shader applies.
//!
//! Tolerance. patina-wgsl equals patina-core to 1e-4 on the same inputs; what differs here are
//! the inputs. The GPU shades a tessellated sphere (Bevy's icosphere at its finest, 79
//! subdivisions: edges of 0.8°) with interpolated vertex normals at the rasterised point, the
//! CPU the exact sphere at the pixel centre; the two normals differ by a few 1e-5 rad. That
//! moves the sharpest lobe here (copper's GGX, α = 0.15) by far less than 1%, but a value
//! proportional to n·l changes by (normal error) / (n·l) relative, which is unbounded at the
//! terminator. So pixels within n·l < 0.02 of the terminator (1.1°) are not compared, nor those
//! in the outer ring n·v < 0.2, where the facets' silhouette and the grazing view make the
//! comparison one of geometry rather than shading. (With 7 subdivisions, edges of 8°, the
//! interpolated normals are off by about 3e-3 rad and the mean difference is 1%: the test is
//! that sensitive to the normal.) The rest of the sphere is checked too: every
//! pixel is drawn, and beyond the terminator black (no ambient light reaches it).
//!
//! The same sphere in a uniform environment (Bevy's `EnvironmentMapLight` of one colour, no other
//! light) checks the image-based light: a surface in a uniform environment of radiance `L`
//! reflects `L` times its directional albedo at `wo`, which patina-core's own sampler gives
//! here (see [`ENV_BIN_REL`] for the tolerances).
//!
//! Without a Vulkan adapter the test is skipped with a notice, unless `PATINA_REQUIRE_GPU=1`
//! (as CI sets), which makes it fail.

use std::sync::Mutex;

use bevy::camera::{Exposure, RenderTarget, ScalingMode};
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::prelude::*;
use bevy::render::render_resource::TextureFormat;
use bevy::render::storage::ShaderBuffer;
use patina_bevy::{PatinaBuffers, PatinaMaterial};
use patina_core::bsdf::SpecularCoupling;
use patina_core::glam::Vec3 as CoreVec3;
use patina_core::materials::{copper_under, Mineral};
use patina_wgsl::MaterialBuffers;

#[allow(dead_code)]
#[path = "../examples/support/headless.rs"]
mod headless;
use headless::{float_texels, headless_app, render_target, render_until, vulkan_available};

/// Image side in pixels: a multiple of 16, so a row of `Rgba32Float` texels (16 bytes each) is
/// a multiple of the 256-byte row alignment of texture readback and needs no unpadding.
const SIZE: u32 = 128;
/// Half the orthographic view's side, in world units; the sphere's radius is 1.
const HALF_VIEW: f32 = 1.1;
/// Thickness in µm, bottom first: cuprite on the copper, brochantite over it.
const THICKNESS: [f32; 2] = [0.8, 12.0];
/// The light's illuminance (lux) and the camera's EV100: exposure 1 / 1.2, so the values are
/// of order 1.
const ILLUMINANCE: f32 = 3.0;
const EV100: f32 = 0.0;
/// Pixels with n·v below this are not compared, nor those within this of the terminator in
/// n·l (see the module docs).
const MIN_COS_VIEW: f32 = 0.2;
const MIN_COS_LIGHT: f32 = 0.02;
const REL: f32 = 0.01;
/// Frames to wait for the render before giving up.
const MAX_FRAMES: usize = 200;

/// Direction toward the light (world; the camera looks down -z from +z): off the view axis, so
/// the highlight, the body colour and the terminator are all on the visible disc.
fn to_light() -> Vec3 {
    Vec3::new(0.45, 0.5, 0.75).normalize()
}

/// The scene's one light.
#[derive(Clone, Copy)]
enum Light {
    /// A directional light along [`to_light`], of [`ILLUMINANCE`] lux.
    Directional,
    /// A point light at [`POINT_AT`] of [`POINT_LUMENS`], its range far beyond the sphere.
    Point,
    /// Bevy's environment map light of one colour, [`ENV_COLOUR`] at [`ENV_INTENSITY`], on the
    /// camera: the same radiance from every direction.
    Environment,
}

/// The uniform environment's colour (linear) and intensity (cd/m²).
const ENV_COLOUR: [f32; 3] = [0.9, 1.0, 0.8];
const ENV_INTENSITY: f32 = 2.0;
/// The environment test's tolerances, relative. The shader integrates each lobe's albedo with
/// 16 points of the lobe's own sampler (see shaders/patina.wgsl); patina-core's albedo here
/// comes from 2¹⁶ points of the whole BSDF's sampler (equal to a 3000 × 3000 grid quadrature of
/// `eval` to 1e-5). A few points have a bias, which shows in the mean over all pixels of one
/// μo (one tenth of [0, 1]): measured 0.2% at most, uncentred points read 8% high. Single
/// pixels differ by up to 8%, as the point set turns with the sampler's frame.
const ENV_BIN_REL: f32 = 0.01;
const ENV_PIXEL_REL: f32 = 0.1;
const ENV_MEAN_REL: f32 = 0.015;

/// The point light: position, power (lm) and range (m). Close enough that direction and
/// distance vary over the sphere; Bevy's range window, `(1 - (d/range)⁴)²`, is 1 - 2e-6 here.
const POINT_AT: Vec3 = Vec3::new(1.2, 1.4, 2.0);
const POINT_LUMENS: f32 = 60.0;
const POINT_RANGE: f32 = 100.0;

impl Light {
    /// Unit direction toward the light from `p`, and the irradiance there on a surface facing
    /// it, per unit exposure: the illuminance, or Bevy's convention for a point light (the
    /// power over 4π steradians, inverse square, windowed at the range).
    fn at(self, p: Vec3) -> (Vec3, f32) {
        match self {
            Light::Directional => (to_light(), ILLUMINANCE),
            Light::Environment => unreachable!("the environment is compared as an albedo"),
            Light::Point => {
                let d = POINT_AT - p;
                let d2 = d.length_squared();
                let window = (1.0 - (d2 / (POINT_RANGE * POINT_RANGE)).powi(2)).clamp(0.0, 1.0);
                let intensity = POINT_LUMENS / (4.0 * std::f32::consts::PI);
                (d.normalize(), intensity * window * window / d2)
            }
        }
    }
}

/// Renders the scene and returns the image, `SIZE × SIZE` RGBA f32 texels, rows top first.
fn render(light: Light) -> Vec<[f32; 4]> {
    // One Bevy app (and one renderer on the device) at a time: the tests run in parallel.
    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut app = headless_app(true);
    let world = app.world_mut();
    let tarnish = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let mut packed = MaterialBuffers::new();
    let id = packed.push(&tarnish).unwrap();
    let buffers = PatinaBuffers::upload(&packed, &mut world.resource_mut::<Assets<ShaderBuffer>>());
    let thickness = world
        .resource_mut::<Assets<Image>>()
        .add(patina_bevy::uniform_thickness(&THICKNESS));
    let target = render_target(world, SIZE, SIZE, TextureFormat::Rgba32Float);
    let material = world
        .resource_mut::<Assets<PatinaMaterial>>()
        .add(buffers.material(id, thickness));
    let sphere = world
        .resource_mut::<Assets<Mesh>>()
        .add(Sphere::new(1.0).mesh().ico(79).unwrap());

    world.spawn((Mesh3d(sphere), MeshMaterial3d(material)));
    match light {
        Light::Directional => {
            world.spawn((
                DirectionalLight {
                    illuminance: ILLUMINANCE,
                    shadow_maps_enabled: false,
                    ..default()
                },
                Transform::from_translation(to_light()).looking_at(Vec3::ZERO, Vec3::Y),
            ));
        }
        Light::Point => {
            world.spawn((
                PointLight {
                    intensity: POINT_LUMENS,
                    range: POINT_RANGE,
                    radius: 0.0,
                    shadow_maps_enabled: false,
                    ..default()
                },
                Transform::from_translation(POINT_AT),
            ));
        }
        // A component of the camera (below).
        Light::Environment => {}
    }
    let environment = matches!(light, Light::Environment).then(|| {
        let [r, g, b] = ENV_COLOUR;
        let mut images = world.resource_mut::<Assets<Image>>();
        EnvironmentMapLight {
            intensity: ENV_INTENSITY,
            ..EnvironmentMapLight::solid_color(&mut images, Color::linear_rgb(r, g, b))
        }
    });
    let mut camera = world.spawn((
        Camera3d::default(),
        Camera {
            // Alpha 0 marks the background.
            clear_color: ClearColorConfig::Custom(Color::NONE),
            ..default()
        },
        RenderTarget::Image(target.clone().into()),
        Projection::Orthographic(OrthographicProjection {
            scaling_mode: ScalingMode::Fixed {
                width: 2.0 * HALF_VIEW,
                height: 2.0 * HALF_VIEW,
            },
            ..OrthographicProjection::default_3d()
        }),
        Transform::from_xyz(0.0, 0.0, 5.0).looking_at(Vec3::ZERO, Vec3::Y),
        Msaa::Off,
        Tonemapping::None,
        DebandDither::Disabled,
        Exposure { ev100: EV100 },
    ));
    if let Some(environment) = environment {
        camera.insert(environment);
    }

    // The target is read back every frame. The first frames can be empty (the pipeline, bind
    // groups and meshes become ready over a few frames); the render is done when two
    // consecutive readbacks agree and show the sphere.
    let done = |frames: &[Vec<u8>]| match frames {
        [.., a, b] => a == b && float_texels(b, SIZE, SIZE).iter().any(|t| t[3] > 0.0),
        _ => false,
    };
    let bytes = render_until(&mut app, target, MAX_FRAMES, done)
        .unwrap_or_else(|| panic!("no stable render of the sphere after {MAX_FRAMES} frames"));
    float_texels(&bytes, SIZE, SIZE)
}

/// World x and y of pixel `(x, y)`'s centre (row 0 at the top).
fn pixel_centre(x: u32, y: u32) -> (f32, f32) {
    let px = ((x as f32 + 0.5) / SIZE as f32 * 2.0 - 1.0) * HALF_VIEW;
    let py = (1.0 - (y as f32 + 0.5) / SIZE as f32 * 2.0) * HALF_VIEW;
    (px, py)
}

/// Distance of pixel `(x, y)`'s centre from the sphere's centre, across the view.
fn centre_distance(x: u32, y: u32) -> f32 {
    let (px, py) = pixel_centre(x, y);
    px.hypot(py)
}

/// The unit normal of the sphere under pixel `(x, y)`'s centre, if the centre is on it.
fn sphere_normal(x: u32, y: u32) -> Option<Vec3> {
    let (px, py) = pixel_centre(x, y);
    let z2 = 1.0 - px * px - py * py;
    (z2 > 0.0).then(|| Vec3::new(px, py, z2.sqrt()))
}

/// `w` in an orthonormal frame around `n` (+z the normal). Any frame will do: the BSDF is
/// isotropic.
fn local(n: Vec3, w: Vec3) -> CoreVec3 {
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    CoreVec3::new(w.dot(t), w.dot(b), w.dot(n))
}

#[test]
fn directional_light_matches_patina_core() {
    compare("directional_light_matches_patina_core", Light::Directional);
}

#[test]
fn point_light_matches_patina_core() {
    compare("point_light_matches_patina_core", Light::Point);
}

/// Radical inverse in base `b` of `i`, in [0, 1).
fn radical_inverse(mut i: u32, b: u32) -> f32 {
    let (mut inv, mut f) = (0.0f64, 1.0 / f64::from(b));
    while i > 0 {
        inv += f64::from(i % b) * f;
        i /= b;
        f /= f64::from(b);
    }
    inv as f32
}

/// The directional albedo `∫ f cos θi dωi` at `μo` of `bsdf`, by 2¹⁶ points of its own
/// sampler (Halton in 2 and 3 for the direction, stratified for the lobe choice).
fn directional_albedo(bsdf: &patina_core::LayeredBsdf<CoreVec3>, mu: f32) -> [f32; 3] {
    const N: u32 = 1 << 16;
    let wo = CoreVec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    let mut acc = [0.0f64; 3];
    for i in 0..N {
        let u_lobe = (i as f32 + 0.5) / N as f32;
        let u = patina_core::glam::Vec2::new(radical_inverse(i, 2), radical_inverse(i, 3));
        if let Some(s) = bsdf.sample(wo, u_lobe, u) {
            for (c, a) in acc.iter_mut().enumerate() {
                *a += f64::from(s.weight[c]);
            }
        }
    }
    acc.map(|a| (a / f64::from(N)) as f32)
}

#[test]
fn uniform_environment_matches_patina_core_albedo() {
    let what = "uniform_environment_matches_patina_core_albedo";
    if !vulkan_available(what) {
        return;
    }
    let image = render(Light::Environment);
    let tarnish = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let bsdf = tarnish.at(&THICKNESS);
    let scale = ENV_INTENSITY * Exposure { ev100: EV100 }.exposure();
    // In a uniform environment of radiance L a surface reflects L times its directional
    // albedo, which depends on μo = n·v alone (the BSDF is isotropic and the thickness uniform):
    // tabulated at 65 μo and interpolated linearly.
    const NODES: usize = 65;
    let table: Vec<[f32; 3]> = (0..NODES)
        .map(|k| directional_albedo(&bsdf, k as f32 / (NODES - 1) as f32))
        .collect();
    let albedo = |mu: f32| -> [f32; 3] {
        let x = mu.clamp(0.0, 1.0) * (NODES - 1) as f32;
        let k = (x as usize).min(NODES - 2);
        let f = x - k as f32;
        core::array::from_fn(|c| table[k][c] + (table[k + 1][c] - table[k][c]) * f)
    };
    let (mut compared, mut sum) = (0usize, 0.0f64);
    let mut bins = [[0.0f64; 7]; 10];
    let mut worst = (0.0f32, (0u32, 0u32), [0.0f32; 3], [0.0f32; 3]);
    for (i, got) in image.iter().enumerate() {
        let (x, y) = (i as u32 % SIZE, i as u32 / SIZE);
        let Some(n) = sphere_normal(x, y) else {
            continue;
        };
        if n.z < MIN_COS_VIEW {
            continue;
        }
        assert_eq!(got[3], 1.0, "pixel ({x}, {y}) on the sphere is not drawn");
        let a = albedo(n.z);
        let want: [f32; 3] = core::array::from_fn(|c| a[c] * ENV_COLOUR[c] * scale);
        for c in 0..3 {
            let rel = (got[c] - want[c]).abs() / want[c];
            sum += f64::from(rel);
            if rel > worst.0 {
                worst = (rel, (x, y), [got[0], got[1], got[2]], want);
            }
        }
        compared += 1;
        let bin = &mut bins[((n.z * 10.0) as usize).min(9)];
        for c in 0..3 {
            bin[c] += f64::from(got[c] / want[c]);
        }
        bin[3] += 1.0;
    }
    let mut worst_bin = 0.0f64;
    for (k, b) in bins.iter().enumerate().filter(|(_, b)| b[3] > 0.0) {
        let ratio = [b[0] / b[3], b[1] / b[3], b[2] / b[3]];
        println!(
            "  μo in [{:.1}, {:.1}): Bevy / patina-core {:.4} {:.4} {:.4} over {} pixels",
            k as f32 / 10.0,
            (k + 1) as f32 / 10.0,
            ratio[0],
            ratio[1],
            ratio[2],
            b[3]
        );
        worst_bin = ratio.iter().fold(worst_bin, |w, r| w.max((r - 1.0).abs()));
    }
    let mean = sum / (3 * compared).max(1) as f64;
    let (rel, (x, y), got, want) = worst;
    println!(
        "{what}: {compared} pixels compared (n·v ≥ {MIN_COS_VIEW}): mean relative difference \
         {mean:.2e}, worst {rel:.2e} at ({x}, {y}): Bevy {got:?}, patina-core {want:?}"
    );
    let pixel = 2.0 * HALF_VIEW / SIZE as f32;
    let disc = std::f32::consts::PI / (pixel * pixel);
    assert!(
        compared as f32 > 0.8 * disc,
        "only {compared} of a disc of {disc:.0} compared"
    );
    assert!(
        worst_bin <= f64::from(ENV_BIN_REL),
        "over the pixels of one μo Bevy's environment light differs from patina-core's albedo \
         by {worst_bin:.2e} on average"
    );
    assert!(
        rel <= ENV_PIXEL_REL && mean <= f64::from(ENV_MEAN_REL),
        "Bevy's environment light differs from patina-core's albedo by {rel:.2e} at pixel \
         ({x}, {y}): Bevy {got:?}, patina-core {want:?}; mean {mean:.2e}"
    );
}

fn compare(what: &str, light: Light) {
    if !vulkan_available(what) {
        return;
    }
    let image = render(light);

    let tarnish = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let bsdf = tarnish.at(&THICKNESS);
    let exposure = Exposure { ev100: EV100 }.exposure();

    let (mut compared, mut dark, mut sum) = (0usize, 0usize, 0.0f64);
    let mut worst = (0.0f32, (0u32, 0u32), [0.0f32; 3], [0.0f32; 3]);
    let pixel = 2.0 * HALF_VIEW / SIZE as f32;
    for (i, got) in image.iter().enumerate() {
        let (x, y) = (i as u32 % SIZE, i as u32 / SIZE);
        let Some(n) = sphere_normal(x, y) else {
            // Off the sphere: background, but for the pixel ring where a facet may still cover.
            let r = centre_distance(x, y);
            assert!(
                r < 1.0 + 2.0 * pixel || got[3] == 0.0,
                "pixel ({x}, {y}), {r:.3} from the centre, is drawn: {got:?}"
            );
            continue;
        };
        if n.z < MIN_COS_VIEW {
            continue;
        }
        assert_eq!(got[3], 1.0, "pixel ({x}, {y}) on the sphere is not drawn");
        // On the unit sphere the point is its normal.
        let (l, irradiance) = light.at(n);
        let cos_light = n.dot(l);
        if cos_light < -MIN_COS_LIGHT {
            // The far side of the terminator: no light reaches it (no ambient, no IBL).
            assert_eq!(
                &got[..3],
                &[0.0; 3],
                "pixel ({x}, {y}) faces away from the light"
            );
            dark += 1;
            continue;
        }
        if cos_light < MIN_COS_LIGHT {
            continue;
        }
        let e = irradiance * exposure;
        let want = (bsdf.eval(local(n, Vec3::Z), local(n, l)) * cos_light * e).to_array();
        for c in 0..3 {
            let rel = (got[c] - want[c]).abs() / want[c];
            sum += f64::from(rel);
            if rel > worst.0 {
                worst = (rel, (x, y), [got[0], got[1], got[2]], want);
            }
        }
        compared += 1;
    }
    let mean = sum / (3 * compared) as f64;
    let (rel, (x, y), got, want) = worst;
    println!(
        "{what}: {compared} lit pixels compared (n·v ≥ {MIN_COS_VIEW}, n·l ≥ {MIN_COS_LIGHT}), {dark} \
         unlit ones black: mean relative difference {mean:.2e}, worst {rel:.2e} at ({x}, {y}): \
         Bevy {got:?}, patina-core {want:?}"
    );
    // The comparison itself: the lit part of the disc is a good third of the image's sphere.
    let disc = std::f32::consts::PI / (pixel * pixel);
    assert!(
        compared as f32 > 0.3 * disc && dark as f32 > 0.1 * disc,
        "only {compared} lit and {dark} unlit pixels compared, of a disc of {disc:.0}"
    );
    assert!(
        rel <= REL,
        "Bevy's render differs from patina-core by {rel:.2e} (relative) at pixel ({x}, {y}): \
         Bevy {got:?}, patina-core {want:?}; mean {mean:.2e} over {compared} pixels"
    );
}
