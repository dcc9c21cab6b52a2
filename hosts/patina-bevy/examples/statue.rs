//! Thorvaldsen's Maria in tarnished copper, in a Bevy scene: `assets/maria.obj` with a Patina
//! thickness map (cuprite everywhere, brochantite where the surface faces the sky, as the 2003
//! report found it growing), lit by a sun and a warm point light.
//!
//! ```sh
//! cargo run -p patina-bevy --example statue -- --headless statue.png [--size 512] [--width W]
//! cargo run -p patina-bevy --example statue --release -- --headless statue.png --size 720 --width 1280 --time 20
//! cargo run -p patina-bevy --example statue --features window    # interactive
//! ```
//!
//! *3D scan by Geoffrey Marchal (CC BY 4.0).*

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use bevy::app::PluginsState;
use bevy::asset::RenderAssetUsages;
use bevy::camera::{Hdr, RenderTarget};
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy::render::gpu_readback::{Readback, ReadbackComplete};
use bevy::render::render_resource::{TextureFormat, TextureUsages};
use bevy::render::storage::ShaderBuffer;
use bevy::window::ExitCondition;
use patina_bevy::{PatinaBuffers, PatinaMaterial, PatinaPlugin};
use patina_core::bsdf::SpecularCoupling;
use patina_core::materials::{copper_under, Mineral};
use patina_wgsl::MaterialBuffers;

/// Thickness map side, texels.
const MAP_SIZE: usize = 512;
/// µm: the cuprite film under everything, and the brochantite crust on up-facing flats.
const CUPRITE: f32 = 0.8;
const BROCHANTITE: f32 = 12.0;

struct Obj {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u32>,
}

/// The subset of OBJ that `assets/maria.obj` uses: `v`, `vt`, `vn` and triangles `f a/b/c`
/// (its README documents the format). Corners with the same position, UV and normal become one
/// vertex.
fn load_obj(path: &std::path::Path) -> Obj {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let (mut v, mut vt, mut vn) = (Vec::new(), Vec::new(), Vec::new());
    let mut obj = Obj {
        positions: Vec::new(),
        normals: Vec::new(),
        uvs: Vec::new(),
        indices: Vec::new(),
    };
    let mut corners: HashMap<[usize; 3], u32> = HashMap::new();
    let floats = |rest: std::str::SplitWhitespace<'_>| -> Vec<f32> {
        rest.map(|t| t.parse().expect("a number")).collect()
    };
    for line in text.lines() {
        let mut tokens = line.split_whitespace();
        match tokens.next() {
            Some("v") => v.push(floats(tokens)),
            Some("vt") => vt.push(floats(tokens)),
            Some("vn") => vn.push(floats(tokens)),
            Some("f") => {
                for corner in tokens {
                    let idx: Vec<usize> = corner
                        .split('/')
                        .map(|i| i.parse::<usize>().expect("an index") - 1)
                        .collect();
                    let key = [idx[0], idx[1], idx[2]];
                    let next = obj.positions.len() as u32;
                    let id = *corners.entry(key).or_insert_with(|| {
                        let (p, t, n) = (&v[key[0]], &vt[key[1]], &vn[key[2]]);
                        obj.positions.push([p[0], p[1], p[2]]);
                        // OBJ's v runs up the image, Bevy's (like wgpu's) down.
                        obj.uvs.push([t[0], 1.0 - t[1]]);
                        obj.normals.push([n[0], n[1], n[2]]);
                        next
                    });
                    obj.indices.push(id);
                }
            }
            _ => {}
        }
    }
    obj
}

/// The thickness map: each triangle rasterised in UV space, the brochantite growing with the
/// incline `sign(n·up) (1 - |n × up|)` of the interpolated normal (1 on up-facing flats, 0 on
/// verticals), the cuprite uniform. Texels no triangle covers take their covered neighbours'
/// mean (a few rings of it), so bilinear lookups at chart edges do not reach bare copper.
fn thickness_map(obj: &Obj) -> Vec<[f32; 4]> {
    let n = MAP_SIZE;
    let mut map = vec![[0.0f32; 4]; n * n];
    let mut covered = vec![false; n * n];
    for tri in obj.indices.chunks_exact(3) {
        let tri = [tri[0], tri[1], tri[2]];
        let uv = tri.map(|i| Vec2::from(obj.uvs[i as usize]) * n as f32);
        let nrm = tri.map(|i| Vec3::from(obj.normals[i as usize]));
        let lo = uv[0].min(uv[1]).min(uv[2]).floor().max(Vec2::ZERO);
        let hi = uv[0]
            .max(uv[1])
            .max(uv[2])
            .ceil()
            .min(Vec2::splat(n as f32 - 1.0));
        let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in lo.y as usize..=hi.y as usize {
            for x in lo.x as usize..=hi.x as usize {
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let w1 = (p - uv[0]).perp_dot(uv[2] - uv[0]) / area;
                let w2 = (uv[1] - uv[0]).perp_dot(p - uv[0]) / area;
                let w0 = 1.0 - w1 - w2;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let normal = (nrm[0] * w0 + nrm[1] * w1 + nrm[2] * w2).normalize_or_zero();
                let ny: f32 = normal.y;
                let incline = ny.signum() * (1.0 - (1.0 - ny * ny).max(0.0).sqrt());
                let crust = BROCHANTITE * ((incline - 0.05) / 0.5).clamp(0.0, 1.0);
                map[y * n + x] = patina_wgsl::thickness_texel(&[CUPRITE, crust]);
                covered[y * n + x] = true;
            }
        }
    }
    for _ in 0..4 {
        let before = covered.clone();
        for y in 0..n {
            for x in 0..n {
                if before[y * n + x] {
                    continue;
                }
                let (mut sum, mut count) = (Vec4::ZERO, 0.0);
                for (dx, dy) in [(-1i32, 0i32), (1, 0), (0, -1), (0, 1)] {
                    let (nx, ny) = (x as i32 + dx, y as i32 + dy);
                    if (0..n as i32).contains(&nx) && (0..n as i32).contains(&ny) {
                        let j = ny as usize * n + nx as usize;
                        if before[j] {
                            sum += Vec4::from(map[j]);
                            count += 1.0;
                        }
                    }
                }
                if count > 0.0 {
                    map[y * n + x] = (sum / count).to_array();
                    covered[y * n + x] = true;
                }
            }
        }
    }
    map
}

/// Builds the scene into `world`; `target` is the camera's image, if headless.
fn setup(world: &mut World, target: Option<Handle<Image>>) {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let obj = load_obj(&assets.join("maria.obj"));
    let map = thickness_map(&obj);
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::RENDER_WORLD,
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, obj.positions);
    mesh.insert_attribute(Mesh::ATTRIBUTE_NORMAL, obj.normals);
    mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, obj.uvs);
    mesh.insert_indices(Indices::U32(obj.indices));

    let tarnish = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .expect("two presets are a valid stack");
    let mut packed = MaterialBuffers::new();
    let id = packed.push(&tarnish).expect("an RGB material");
    let buffers = PatinaBuffers::upload(&packed, &mut world.resource_mut::<Assets<ShaderBuffer>>());
    let thickness = world
        .resource_mut::<Assets<Image>>()
        .add(patina_bevy::thickness_image(
            MAP_SIZE as u32,
            MAP_SIZE as u32,
            &map,
        ));
    let material = world
        .resource_mut::<Assets<PatinaMaterial>>()
        .add(buffers.material(id, thickness));
    let mesh = world.resource_mut::<Assets<Mesh>>().add(mesh);
    world.spawn((Mesh3d(mesh), MeshMaterial3d(material)));

    // A low sun from the front left and a warm fill light behind the camera's right.
    world.spawn((
        DirectionalLight {
            illuminance: 8000.0,
            ..default()
        },
        Transform::from_xyz(-2.0, 3.0, 3.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    world.spawn((
        PointLight {
            intensity: 400_000.0,
            color: Color::srgb(1.0, 0.85, 0.7),
            range: 20.0,
            ..default()
        },
        Transform::from_xyz(2.5, 1.5, 2.5),
    ));
    let mut camera = world.spawn((
        Camera3d::default(),
        // Tonemapping as a pass over the HDR image; the ACES fit needs no lookup-table textures
        // (Bevy's default, TonyMcMapface, needs the `tonemapping_luts` feature).
        Hdr,
        Tonemapping::AcesFitted,
        Transform::from_xyz(0.0, 1.2, 2.5).looking_at(Vec3::new(0.0, 0.95, 0.0), Vec3::Y),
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
    match flag("--headless") {
        Some(out) => headless(&PathBuf::from(out), width, height, timed_frames),
        None => interactive(),
    }
}

#[cfg(feature = "window")]
fn interactive() {
    App::new()
        .add_plugins((DefaultPlugins, PatinaPlugin))
        .add_systems(Startup, |world: &mut World| setup(world, None))
        .run();
}

#[cfg(not(feature = "window"))]
fn interactive() {
    eprintln!("built without a window: pass --headless OUT.png, or build with --features window");
    std::process::exit(2);
}

/// Renders one frame to `out` (PNG, sRGB) without a window, `width` (rounded up to a multiple
/// of 64) × `height` texels; with `timed_frames`, then renders that many more and prints the
/// mean time per frame.
fn headless(out: &std::path::Path, width: u32, height: u32, timed_frames: Option<u32>) {
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins.set(WindowPlugin {
            primary_window: None,
            exit_condition: ExitCondition::DontExit,
            close_when_requested: false,
            ..default()
        }),
        PatinaPlugin,
    ));
    while app.plugins_state() == PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();

    // Width a multiple of 64: rows of 4-byte texels then need no padding in the readback.
    let width = width.div_ceil(64) * 64;
    let mut image = Image::new_target_texture(width, height, TextureFormat::Rgba8UnormSrgb, None);
    image.texture_descriptor.usage |= TextureUsages::COPY_SRC;
    let target = app.world_mut().resource_mut::<Assets<Image>>().add(image);
    setup(app.world_mut(), Some(target.clone()));

    let frames: Arc<Mutex<Vec<Vec<u8>>>> = Arc::default();
    let sink = frames.clone();
    app.world_mut()
        .spawn(Readback::texture(target))
        .observe(move |ev: On<ReadbackComplete>| sink.lock().unwrap().push(ev.data.clone()));
    // Done when two consecutive frames agree and the statue is in them: the centre texel (its
    // torso) is no longer the clear colour of the corner. Until the pipeline and the buffers
    // are ready, frames show the background alone.
    let centre = 4 * (height / 2 * width + width / 2) as usize;
    let mut stable = None;
    for _ in 0..300 {
        app.update();
        let frames = frames.lock().unwrap();
        if let [.., a, b] = &frames[..] {
            if a == b && b[centre..centre + 4] != b[..4] {
                stable = Some(b.clone());
                break;
            }
        }
    }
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
