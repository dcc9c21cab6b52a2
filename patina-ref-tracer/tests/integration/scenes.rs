//! Scene loading: the `.ray` importer reads every supported command; the example scene loads;
//! malformed files are errors that say where.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use patina_ref_tracer::render::Light;
use patina_ref_tracer::scene::{Material, Shape, Thickness};
use patina_ref_tracer::{Error, Scene};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-5
}

#[test]
fn ray_importer_reads_every_supported_command() {
    let s = Scene::load(&data("all_commands.ray")).unwrap();
    // #camera 0 1 6  0 0 -1  0 1 0  0.4: vfov = 2 * 0.4 rad.
    assert!(close(s.camera.look_from, Vec3::new(0.0, 1.0, 6.0)));
    assert!(close(s.camera.look_at, Vec3::new(0.0, 1.0, 5.0)));
    assert!(close(s.camera.up, Vec3::Y));
    assert!((s.camera.vfov_degrees - 0.8f32.to_degrees()).abs() < 1e-4);
    assert_eq!((s.camera.width, s.camera.height), (200, 200));
    // Lights in file order, then background (sky) and ambient.
    assert_eq!(s.lights.len(), 4);
    assert_eq!(
        s.lights[0],
        Light::Point {
            position: Vec3::new(1.0, 4.0, 2.0),
            intensity: Vec3::new(10.0, 9.0, 8.0)
        }
    );
    let Light::Directional {
        direction,
        irradiance,
    } = s.lights[1]
    else {
        panic!("{:?}", s.lights[1])
    };
    assert!(close(direction, Vec3::new(0.0, -1.0, -1.0).normalize()));
    assert!(close(irradiance, Vec3::new(0.9, 0.8, 0.7)));
    assert_eq!(
        s.lights[2],
        Light::Sky {
            radiance: Vec3::new(0.2, 0.3, 0.4)
        }
    );
    assert_eq!(
        s.lights[3],
        Light::Ambient {
            radiance: Vec3::new(0.05, 0.06, 0.07)
        }
    );
    // Materials: the default, then the two #material diffuse colours.
    assert_eq!(s.materials.len(), 3);
    assert_eq!(
        s.materials[1].material,
        Material::Diffuse {
            albedo: Vec3::new(0.7, 0.5, 0.3)
        }
    );
    assert_eq!(
        s.materials[2].material,
        Material::Diffuse {
            albedo: Vec3::new(0.25, 0.5, 0.75)
        }
    );
    // Objects: triangles of material -1, of material 0, then the sphere (material 1).
    assert_eq!(s.objects.len(), 3);
    let Shape::Mesh(default_tris) = &s.objects[0].shape else {
        panic!("mesh")
    };
    assert_eq!(s.objects[0].material, 0);
    assert_eq!(default_tris.triangles.len(), 1);
    let Shape::Mesh(m0) = &s.objects[1].shape else {
        panic!("mesh")
    };
    assert_eq!(s.objects[1].material, 1);
    assert_eq!(m0.triangles.len(), 2);
    assert_eq!(m0.positions.len(), 4);
    // Given normals are kept; vertex 2 = (1, 0, 1) had a zero normal and gets the computed
    // one: both faces (0 2 1) and (0 3 2) are counter-clockwise seen from +Y, so +Y.
    assert!(m0.normals.iter().all(|n| close(*n, Vec3::Y)));
    assert!(m0.positions.contains(&Vec3::new(1.0, 0.0, 1.0)));
    let uvs = m0.uvs.as_ref().unwrap();
    assert!(uvs.contains(&Vec2::new(1.0, 1.0)));
    let Shape::Sphere(sphere) = s.objects[2].shape else {
        panic!("sphere")
    };
    assert_eq!(s.objects[2].material, 2);
    assert!(close(sphere.center, Vec3::Y) && sphere.radius == 0.5);
    // The world answers queries: straight down onto the sphere from above.
    let world = s.build_world();
    let hit = world
        .intersect(
            &patina_ref_tracer::geometry::Ray::new(Vec3::new(0.0, 3.0, 0.0), -Vec3::Y),
            f32::INFINITY,
        )
        .unwrap();
    assert_eq!(hit.object, 2);
    assert!((hit.t - 1.5).abs() < 1e-5);
}

#[test]
fn the_example_statue_scene_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/statue.toml");
    let s = Scene::load(&path).unwrap();
    assert_eq!(s.objects.len(), 2);
    let Shape::Mesh(m) = &s.objects[0].shape else {
        panic!("the statue is a mesh")
    };
    assert_eq!(m.triangles.len(), 20_662);
    assert!(m.uvs.is_some());
    let (lo, hi) = m.bounds();
    assert!((hi.y - lo.y - 1.88).abs() < 0.05, "height {}", hi.y - lo.y);
    assert_eq!(s.aged_mesh_objects(), vec![0]);
    let Material::Layered(l) = &s.material_of(0).unwrap().material else {
        panic!("layered")
    };
    assert!(l.layers.iter().all(|l| l.thickness == Thickness::Aging));
    assert!(s.lights.iter().any(|l| matches!(l, Light::Sky { .. })));
    assert!(s
        .lights
        .iter()
        .any(|l| matches!(l, Light::Directional { .. })));
    assert!(s.camera.camera().is_ok());
}

#[test]
fn missing_scene_file_is_an_io_error() {
    let e = Scene::load(Path::new("/nonexistent/scene.toml")).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/scene.toml"));
}

#[test]
fn malformed_obj_in_a_scene_reports_the_obj_line() {
    let dir = std::env::temp_dir().join(format!("patina-tracer-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 x\nf 1 2 3\n").unwrap();
    let scene = std::fs::read_to_string(data("scene.toml"))
        .unwrap()
        .replace("quad.obj", "bad.obj");
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    let e = Scene::load(&dir.join("scene.toml")).unwrap_err();
    let loc = e.location().unwrap();
    assert!(loc.path.ends_with("bad.obj"), "{e}");
    assert_eq!(loc.line, Some(3), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_workflow_ray_scene_renders_the_edited_maps() {
    // examples/scenes/statue_workflow.ray reads ../../out/workflow/edited.exr (written by the
    // README's `patina maps` steps) and ../../assets/maria.obj. Lay out the same relative paths
    // in a temporary tree, with a uniform stack of 0.8 µm cuprite under 12 µm of brochantite:
    // 12 µm hides the cuprite (Leygraf et al. 2019), so the statue must render green.
    let root = std::env::temp_dir().join(format!("patina-workflow-ray-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let scenes = root.join("examples/scenes");
    std::fs::create_dir_all(&scenes).unwrap();
    std::fs::create_dir_all(root.join("out/workflow")).unwrap();
    std::fs::create_dir_all(root.join("assets")).unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    std::fs::copy(
        repo.join("examples/scenes/statue_workflow.ray"),
        scenes.join("statue_workflow.ray"),
    )
    .unwrap();
    std::fs::copy(repo.join("assets/maria.obj"), root.join("assets/maria.obj")).unwrap();
    let mut maps = patina_maps::LayerMaps::new(16, 16, 2);
    for y in 0..16 {
        for x in 0..16 {
            maps.set(0, x, y, 0.8);
            maps.set(1, x, y, 12.0);
        }
    }
    patina_maps::io::write_layer_maps_exr(
        root.join("out/workflow/edited.exr"),
        &maps,
        &["cuprite", "brochantite"],
    )
    .unwrap();

    let mut s = Scene::load(&scenes.join("statue_workflow.ray")).unwrap();
    assert_eq!((s.camera.width, s.camera.height), (480, 640));
    let Material::Layered(l) = &s.materials[2].material else {
        panic!("{:?}", s.materials[2])
    };
    assert!(matches!(l.layers[1].thickness, Thickness::Map(_)));
    s.camera.width = 24;
    s.camera.height = 32;
    let world = s.build_world();
    let camera = s.camera.camera().unwrap();
    let materials = s
        .surface_materials(&camera, &patina_ref_tracer::scene::AgedMaps::None)
        .unwrap();
    let settings = patina_ref_tracer::render::RenderSettings {
        spp: 4,
        seed: 1,
        ..s.render
    };
    let (film, _) = s
        .render_image(&world, &camera, &materials, settings, &|_, _| {})
        .unwrap();
    // Pixels whose centre ray hits the statue (object 1: the ground mesh is object 0).
    let mut sum = Vec3::ZERO;
    let mut n = 0;
    for y in 0..32 {
        for x in 0..24 {
            let ray = camera.ray(x as f32 + 0.5, y as f32 + 0.5);
            if world
                .intersect(&ray, f32::INFINITY)
                .is_some_and(|h| h.object == 1)
            {
                sum += film.get(x, y);
                n += 1;
            }
        }
    }
    assert!(n > 20, "the statue covers {n} pixels");
    let mean = sum / n as f32;
    assert!(mean.y > mean.x && mean.y > mean.z, "statue colour {mean}");
    std::fs::remove_dir_all(&root).ok();
}
