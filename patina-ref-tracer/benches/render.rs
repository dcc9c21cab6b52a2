//! The render benchmark of issue 5: `examples/scenes/statue.toml` (Maria, 20,662 triangles, on
//! a ground plane under sky + sun), 512x512, 16 spp, depth 3, copper aged 20 years urban in
//! texture space (maps baked once, outside the timing). Target <= 1.2 s.
//!
//! `cargo bench -p patina-ref-tracer --bench render`

use std::path::Path;

use divan::Bencher;
use patina_ref_tracer::bake::no_progress;
use patina_ref_tracer::pipeline;
use patina_ref_tracer::render::RenderSettings;
use patina_ref_tracer::scene::Scene;

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn statue_512_16spp_depth3(b: Bencher) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/statue.toml");
    let mut scene = Scene::load(&path).expect("statue scene");
    scene.camera.width = 512;
    scene.camera.height = 512;
    scene.render.max_depth = 3;
    if let Some(a) = scene.aging.as_mut() {
        a.map_size = (512, 512);
        a.exposure_rays = 32;
    }
    let world = scene.build_world();
    let camera = scene.camera.camera().expect("camera");
    let baked = scene.bake_geometry(&world, &no_progress).expect("bake");
    let aged = pipeline::age(&scene, &baked, 20.0).expect("age");
    let materials = pipeline::surface_materials(&scene, &camera, &aged).expect("materials");
    let settings = RenderSettings { spp: 16, seed: 1 };
    b.bench(|| {
        let (film, stats) =
            pipeline::render_scene(&scene, &world, &camera, &materials, settings, &no_progress)
                .expect("render");
        eprintln!("{:.1} Mrays/s", stats.mrays_per_second());
        film
    });
}
