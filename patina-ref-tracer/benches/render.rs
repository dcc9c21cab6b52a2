//! The render benchmark of issue 5: `examples/scenes/statue.toml` (Maria, 20,662 triangles, on
//! a ground plane under sky + sun), 512x512, 16 spp, depth 3, copper aged 20 years urban in
//! texture space (maps baked once, outside the timing). Target <= 1.2 s.
//!
//! `cargo bench -p patina-ref-tracer --bench render`
//!
//! With `PATINA_PROFILE_RENDER=1` the binary instead renders the same scene once, small
//! (128x128, 4 spp, depth 3, maps 128x128 baked with 4 rays per texel), without divan: a fixed
//! workload for instruction-count profilers such as `valgrind --tool=callgrind`, whose counts,
//! unlike wall-clock times, do not depend on what else the machine is doing.
//! `PATINA_PROFILE_RENDER=copper` renders that workload with the statue as the plain rough copper
//! conductor of `tools/mitsuba_render_bench.py` (GGX alpha 0.2, no maps): the materials Mitsuba 3
//! is timed with, so the profile shows where Patina's time goes on the peer comparison's work.
//! A value containing `one` (`PATINA_PROFILE_RENDER=copper,one`, `=1,one`) renders with one light
//! per vertex ([`LightSampling::One`], Mitsuba's estimator) instead of every light.
//!
//! `statue_copper_512_16spp_depth3` times the plain copper at the benchmark's size with each
//! [`LightSampling`]: the render stage of the Mitsuba 3 comparison.
//!
//! `environment_sample` and `environment_radiance_and_pdf` time one draw from the city HDRI
//! (1024x512, `assets/hdri/city.exr`, the map of `copper_statue`) and one lookup of an escaped
//! ray's radiance and density, with the random numbers and directions of each call read from a
//! stream of 4096, as a render asks for them: at this size the map's tables do not fit in
//! cache, and these calls are bound by memory reads.

use std::path::Path;

use divan::Bencher;
use glam::Vec3;
use patina_ref_tracer::bake::no_progress;
use patina_ref_tracer::render::{EnvironmentMap, LightSampling, RenderSettings, SurfaceMaterial};
use patina_ref_tracer::rng::SampleRng;
use patina_ref_tracer::scene::{ConductorIor, ConductorMaterial, Material, Scene};

fn main() {
    if let Some(mode) = std::env::var_os("PATINA_PROFILE_RENDER") {
        let mode = mode.to_string_lossy();
        let sampling = if mode.contains("one") {
            LightSampling::One
        } else {
            LightSampling::All
        };
        profile_render(mode.contains("copper"), sampling);
        return;
    }
    divan::main();
}

/// The statue scene prepared for rendering at `size`, with maps of `map_size` texels baked with
/// `exposure_rays` rays each.
struct Prepared {
    scene: Scene,
    world: patina_ref_tracer::geometry::World,
    camera: patina_ref_tracer::camera::Camera,
    materials: Vec<patina_ref_tracer::render::SurfaceMaterial>,
}

fn prepare(size: u32, map_size: usize, exposure_rays: u32) -> Prepared {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/statue.toml");
    let mut scene = Scene::load(&path).expect("statue scene");
    scene.camera.width = size;
    scene.camera.height = size;
    scene.render.max_depth = 3;
    if let Some(a) = scene.aging.as_mut() {
        a.map_size = (map_size, map_size);
        a.exposure_rays = exposure_rays;
    }
    let world = scene.build_world();
    let camera = scene.camera.camera().expect("camera");
    let baked = scene.bake_geometry(&world, &no_progress).expect("bake");
    let aged = scene.age(&baked, 20.0).expect("age");
    let materials = scene.surface_materials(&camera, &aged).expect("materials");
    Prepared {
        scene,
        world,
        camera,
        materials,
    }
}

/// The statue as `tools/mitsuba_render_bench.py`'s plain rough copper (its `ETA`, `K`, `ALPHA`),
/// every material bare: no maps, so no bake.
fn plain_copper(mut p: Prepared) -> Prepared {
    for named in &mut p.scene.materials {
        if matches!(named.material, Material::Layered(_)) {
            named.material = Material::Conductor(ConductorMaterial {
                ior: ConductorIor::Complex {
                    eta: Vec3::new(0.2004, 0.9240, 1.1022),
                    k: Vec3::new(3.9129, 2.4528, 2.1422),
                },
                roughness: 0.2,
            });
        }
    }
    let models = p.scene.material_models().expect("materials");
    p.materials = p
        .scene
        .objects
        .iter()
        .map(|object| SurfaceMaterial::bare(models[object.material].clone()))
        .collect();
    p
}

/// One small render for profilers (see the module docs); `copper`: the plain-copper materials.
fn profile_render(copper: bool, sampling: LightSampling) {
    let mut p = prepare(128, 128, 4);
    if copper {
        p = plain_copper(p);
    }
    p.scene.render.light_sampling = sampling;
    let settings = RenderSettings {
        spp: 4,
        seed: 1,
        ..p.scene.render
    };
    let (film, stats) = p
        .scene
        .render_image(&p.world, &p.camera, &p.materials, settings, &no_progress)
        .expect("render");
    // FNV-1a over the pixels' bits: equal hashes, bit-identical images.
    let hash = film
        .pixels()
        .iter()
        .flat_map(|p| p.to_array())
        .fold(0xcbf2_9ce4_8422_2325u64, |h, v| {
            (h ^ u64::from(v.to_bits())).wrapping_mul(0x0100_0000_01b3)
        });
    eprintln!(
        "{} rays, mean {}, image hash {hash:016x}",
        stats.rays,
        film.mean()
    );
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn statue_512_16spp_depth3(b: Bencher) {
    let Prepared {
        scene,
        world,
        camera,
        materials,
    } = prepare(512, 512, 32);
    let settings = RenderSettings {
        spp: 16,
        seed: 1,
        ..scene.render
    };
    b.bench(|| {
        let (film, stats) = scene
            .render_image(&world, &camera, &materials, settings, &no_progress)
            .expect("render");
        eprintln!("{:.1} Mrays/s", stats.mrays_per_second());
        film
    });
}

#[divan::bench(args = [LightSampling::All, LightSampling::One], sample_count = 3, sample_size = 1)]
fn statue_copper_512_16spp_depth3(b: Bencher, sampling: LightSampling) {
    let mut p = plain_copper(prepare(512, 512, 32));
    p.scene.render.light_sampling = sampling;
    let settings = RenderSettings {
        spp: 16,
        seed: 1,
        ..p.scene.render
    };
    b.bench(|| {
        let (film, stats) = p
            .scene
            .render_image(&p.world, &p.camera, &p.materials, settings, &no_progress)
            .expect("render");
        eprintln!("{:.1} Mrays/s", stats.mrays_per_second());
        film
    });
}

/// The city HDRI of `copper_statue`, and 4096 uniform pairs in `[0, 1)²`.
fn city_and_draws() -> (EnvironmentMap, Vec<[f32; 2]>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/hdri/city.exr");
    let map = EnvironmentMap::load_exr(&path, 1.0, 0.0).expect("city.exr");
    let mut rng = SampleRng::new(3, 0, 0);
    (map, (0..4096).map(|_| rng.next_2d()).collect())
}

/// One importance-sampled direction from the city HDRI per call.
#[divan::bench(sample_size = 4096, sample_count = 100)]
fn environment_sample(b: Bencher) {
    let (map, draws) = city_and_draws();
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & 4095;
        map.sample(divan::black_box(&draws)[i])
    });
}

/// The radiance and density of the city HDRI in one direction per call (an escaped ray).
#[divan::bench(sample_size = 4096, sample_count = 100)]
fn environment_radiance_and_pdf(b: Bencher) {
    let (map, draws) = city_and_draws();
    let dirs: Vec<Vec3> = draws
        .iter()
        .map(|&[u, v]| EnvironmentMap::uv_to_direction(u, v))
        .collect();
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & 4095;
        map.radiance_and_pdf(divan::black_box(&dirs)[i])
    });
}
