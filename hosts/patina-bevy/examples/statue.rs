//! Thorvaldsen's Maria aged by Patina, in a Bevy scene: `assets/maria.obj` in copper under
//! cuprite and brochantite (the Physical coupling) with a thickness map that `patina age` wrote,
//! under the city HDRI (sky and image-based light) and the sun of `examples/scenes/statue.toml`
//! with Bevy's shadow maps, seen by that scene's camera and shown through Khronos PBR Neutral,
//! the display transform of Patina's own frames.
//!
//! ```sh
//! cargo run -p patina-bevy --example statue -- --headless statue.png
//! cargo run -p patina-bevy --example statue -- --headless statue.png --thickness out/statue/thickness_statue_5y.exr
//! cargo run -p patina-bevy --example statue -- --headless statue.png --size 720 --width 1280 --time 10
//! cargo run -p patina-bevy --example statue --features window    # interactive
//! ```
//!
//! `--thickness` takes any of `patina age examples/scenes/statue.toml`'s maps (channels
//! `cuprite` and `brochantite`, µm); the default is the 20-year map of
//! `tests/data/` (256², city air). `--environment` takes a latitude-longitude EXR in the
//! reference tracer's convention (default `assets/hdri/city.exr`). `--time N` renders N more
//! frames after the first and prints the mean frame time; `--standard-material` renders the
//! same scene with Bevy's `StandardMaterial` instead, to compare.
//!
//! *3D scan by Geoffrey Marchal (CC BY 4.0); HDRI: see `assets/README.md`.*

use std::path::{Path, PathBuf};

use bevy::camera::{Exposure, Hdr, RenderTarget};
use bevy::core_pipeline::prepass::DepthPrepass;
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::core_pipeline::Skybox;
use bevy::light::{GeneratedEnvironmentMapLight, GlobalAmbientLight};
use bevy::prelude::*;
use bevy::render::render_resource::TextureFormat;
use bevy::render::storage::ShaderBuffer;
use patina_bevy::{PatinaBuffers, PatinaMaterial};
use patina_core::bsdf::SpecularCoupling;
use patina_core::materials::{copper_under, Mineral};
use patina_wgsl::MaterialBuffers;

#[allow(dead_code)]
#[path = "support/headless.rs"]
mod headless;
#[path = "support/obj_mesh.rs"]
mod obj_mesh;
#[allow(dead_code)]
#[path = "support/statue_scene.rs"]
mod statue_scene;
use headless::{headless_app, render_target, render_until};
use statue_scene::{EYE, TARGET, VFOV_DEGREES};

/// Cube face side for the HDRI (a power of two, as Bevy's runtime filtering needs).
const CUBE_FACE: usize = 512;

/// What the scene is made of.
struct Inputs {
    mesh: Mesh,
    thickness: Image,
    environment: Image,
    /// Bevy's `StandardMaterial` in place of Patina's, to compare frame times.
    standard_material: bool,
}

fn manifest_path(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// Reads the mesh, the thickness map and the HDRI; errors name the file.
fn read_inputs(thickness: Option<&str>, environment: Option<&str>) -> Result<Inputs, String> {
    let mesh = obj_mesh::load_obj(&manifest_path("../../assets/maria.obj"))?;
    let thickness_path = thickness.map_or_else(
        || manifest_path("tests/data/thickness_statue_20y.exr"),
        PathBuf::from,
    );
    let thickness = patina_bevy::read_thickness_map(&thickness_path, &["cuprite", "brochantite"])
        .map_err(|e| e.to_string())?;
    let environment_path = environment.map_or_else(
        || manifest_path("../../assets/hdri/city.exr"),
        PathBuf::from,
    );
    let environment = patina_bevy::read_environment_map(&environment_path, CUBE_FACE)
        .map_err(|e| e.to_string())?;
    Ok(Inputs {
        mesh,
        thickness,
        environment,
        standard_material: false,
    })
}

/// Builds the scene into `world`; `target` is the camera's image, if headless.
fn setup(world: &mut World, inputs: Inputs, target: Option<Handle<Image>>) {
    let tarnish = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .expect("two presets are a valid stack");
    let mut packed = MaterialBuffers::new();
    let id = packed.push(&tarnish).expect("an RGB material");
    let buffers = PatinaBuffers::upload(&packed, &mut world.resource_mut::<Assets<ShaderBuffer>>());
    let mut images = world.resource_mut::<Assets<Image>>();
    let thickness = images.add(inputs.thickness);
    let environment = images.add(inputs.environment);
    let mesh = world.resource_mut::<Assets<Mesh>>().add(inputs.mesh);
    if inputs.standard_material {
        // A green, slightly metallic stand-in of about the 20-year statue's colour: the same
        // lights, shadows and environment through Bevy's own BRDF.
        let material = world
            .resource_mut::<Assets<StandardMaterial>>()
            .add(StandardMaterial {
                base_color: Color::linear_rgb(0.05, 0.25, 0.17),
                metallic: 0.2,
                perceptual_roughness: 0.45,
                ..default()
            });
        world.spawn((Mesh3d(mesh), MeshMaterial3d(material)));
    } else {
        let material = world
            .resource_mut::<Assets<PatinaMaterial>>()
            .add(buffers.material(id, thickness));
        world.spawn((Mesh3d(mesh), MeshMaterial3d(material)));
    }
    // All of the ambient light comes from the environment map.
    world.insert_resource(GlobalAmbientLight::NONE);

    statue_scene::spawn_sun(world, 1.0);
    let mut camera = world.spawn((
        Camera3d::default(),
        Hdr,
        Tonemapping::KhronosPbrNeutral,
        // Depth first, so that the main pass shades each pixel once, not every fragment of
        // the statue's folds that passes the depth test as it is drawn.
        DepthPrepass,
        Projection::Perspective(PerspectiveProjection {
            fov: VFOV_DEGREES.to_radians(),
            ..default()
        }),
        Transform::from_translation(EYE).looking_at(TARGET, Vec3::Y),
        Exposure {
            ev100: -1.2f32.log2(),
        },
        Skybox {
            image: Some(environment.clone()),
            brightness: 1.0,
            ..default()
        },
        GeneratedEnvironmentMapLight {
            environment_map: environment,
            intensity: 1.0,
            ..default()
        },
    ));
    if let Some(target) = target {
        camera.insert(RenderTarget::Image(target.into()));
    }
}

/// Prints `message` as the example's one line of error and exits with status 2.
fn usage_error(message: &str) -> ! {
    eprintln!("statue: error: {message}");
    std::process::exit(2);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter().position(|a| a == name).map(|i| {
            args.get(i + 1)
                .cloned()
                .unwrap_or_else(|| usage_error(&format!("{name} needs a value")))
        })
    };
    let count = |name: &str, default: u32, max: u32| -> u32 {
        flag(name).map_or(default, |s| match s.parse::<u32>() {
            Ok(n) if (1..=max).contains(&n) => n,
            _ => usage_error(&format!(
                "{name} `{s}`: expected a whole number in 1..={max}"
            )),
        })
    };
    let height = count("--size", 512, 8192);
    let width = count("--width", height, 8192);
    let timed_frames = flag("--time").map(|_| count("--time", 1, 10_000));
    let out = flag("--headless");
    if out.is_none() && !cfg!(feature = "window") {
        usage_error(
            "built without a window: pass --headless OUT.png, or build with --features window",
        );
    }
    let mut inputs = read_inputs(
        flag("--thickness").as_deref(),
        flag("--environment").as_deref(),
    )
    .unwrap_or_else(|e| usage_error(&e));
    inputs.standard_material = args.iter().any(|a| a == "--standard-material");
    match out {
        Some(out) => headless(&PathBuf::from(out), inputs, width, height, timed_frames),
        None => interactive(inputs),
    }
}

#[cfg(feature = "window")]
fn interactive(inputs: Inputs) {
    let mut inputs = Some(inputs);
    App::new()
        .add_plugins((DefaultPlugins, patina_bevy::PatinaPlugin))
        .add_systems(Startup, move |world: &mut World| {
            if let Some(inputs) = inputs.take() {
                setup(world, inputs, None);
            }
        })
        .run();
}

#[cfg(not(feature = "window"))]
fn interactive(_: Inputs) {
    unreachable!("checked in main");
}

/// Renders one frame to `out` (PNG, sRGB) without a window, `width` (rounded up to a multiple
/// of 64) × `height` texels; with `timed_frames`, then renders that many more and prints the
/// mean time per frame.
fn headless(out: &Path, inputs: Inputs, width: u32, height: u32, timed_frames: Option<u32>) {
    let mut app = headless_app(false);

    // Width a multiple of 64: rows of 4-byte texels then need no padding in the readback.
    let width = width.div_ceil(64) * 64;
    let target = render_target(
        app.world_mut(),
        width,
        height,
        TextureFormat::Rgba8UnormSrgb,
    );
    setup(app.world_mut(), inputs, Some(target.clone()));

    // Done when the last few frames agree: the meshes, images and buffers reach the GPU and
    // the environment map is filtered over the first frames.
    const SAME_FRAMES: usize = 4;
    let done = |frames: &[Vec<u8>]| {
        frames.len() > 8 && {
            let last = &frames[frames.len() - SAME_FRAMES..];
            last.iter().all(|f| *f == last[0])
        }
    };
    let stable = render_until(&mut app, target, 300, done);
    let Some(texels) = stable else {
        usage_error("no stable frame after 300 updates (is a Vulkan driver installed?)")
    };
    let png = image::RgbaImage::from_raw(width, height, texels)
        .expect("readback of width × height RGBA texels");
    // Written beside the target and renamed, so an old image is never left half overwritten.
    let partial = out.with_extension("partial.png");
    if let Err(e) = png
        .save(&partial)
        .and_then(|()| Ok(std::fs::rename(&partial, out)?))
    {
        usage_error(&format!("cannot write {}: {e}", out.display()));
    }
    println!("wrote {} ({width}x{height})", out.display());

    if let Some(n) = timed_frames {
        // Each update renders and reads back one frame on this thread (no pipelined
        // rendering), so the wall time per update is the frame time, readback included.
        let start = std::time::Instant::now();
        for _ in 0..n {
            app.update();
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / f64::from(n);
        println!(
            "{n} frames at {width}x{height}: {ms:.1} ms per frame ({:.1} fps)",
            1e3 / ms
        );
    }
}
