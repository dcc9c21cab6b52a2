//! Baking tests with known answers (docs/reference.md §6): a flat open plane has exposure 1 and
//! incline 1; the seam of a 90° inside corner has exposure 1/2; texture-space maps do not depend
//! on the camera; results do not depend on the number of threads.

use std::path::Path;

use glam::{Vec2, Vec3};
use patina_maps::GeomMaps;
use patina_ref_tracer::bake::{
    bake_screen, bake_texture, exposure_at, no_progress, texel_positions, BakeOptions,
    TextureLayout,
};
use patina_ref_tracer::geometry::{Mesh, Plane, WorldBuilder};
use patina_ref_tracer::scene::{BakedGeometry, Scene};
use patina_ref_tracer::Camera;

/// A rectangle spanned by `origin + s * a + t * b` (s, t in [0, 1]), normal `a x b`, with UVs
/// (s, t).
fn rectangle(origin: Vec3, a: Vec3, b: Vec3) -> Mesh {
    let p = vec![origin, origin + a, origin + a + b, origin + b];
    let uv = vec![Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::Y];
    Mesh::new(p, None, Some(uv), vec![[0, 1, 2], [0, 2, 3]]).unwrap()
}

fn options(rays: u32) -> BakeOptions {
    BakeOptions {
        exposure_rays: rays,
        max_distance: 1000.0,
        ..BakeOptions::default()
    }
}

#[test]
fn flat_open_plane_bakes_exposure_one_and_incline_one() {
    // Texture space: a 10 m square facing up (a x b = +Y for a = -Z... choose a = X, b = -Z).
    let mut b = WorldBuilder::new();
    let floor = b.add_mesh(rectangle(
        Vec3::new(-5.0, 0.0, 5.0),
        Vec3::X * 10.0,
        Vec3::Z * -10.0,
    ));
    let world = b.build();
    let layout = TextureLayout {
        width: 32,
        height: 32,
        gutter: 2,
    };
    let maps = bake_texture(&world, floor, layout, &options(32), &no_progress).unwrap();
    assert_eq!(maps.covered_count(), 32 * 32);
    assert!(maps.exposure.as_slice().iter().all(|&e| e == 1.0));
    assert!(maps
        .incline
        .as_slice()
        .iter()
        .all(|&i| (i - 1.0).abs() < 1e-6));

    // Screen space: an analytic ground plane seen from above at an angle.
    let mut b = WorldBuilder::new();
    b.add_plane(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
    });
    let world = b.build();
    let cam = Camera::new(Vec3::new(0.0, 3.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0, 24, 16).unwrap();
    let maps = bake_screen(&world, &cam, &options(16), &no_progress).unwrap();
    assert_eq!(
        maps.covered_count(),
        24 * 16,
        "every pixel looks down at the plane"
    );
    assert!(maps.exposure.as_slice().iter().all(|&e| e == 1.0));
    assert!(maps.incline.as_slice().iter().all(|&i| i == 1.0));
}

/// A floor (y = 0, x in [0, 10]) meeting a wall (x = 0) facing +X: a 90° inside corner.
fn corner() -> (patina_ref_tracer::geometry::World, u32) {
    let mut b = WorldBuilder::new();
    // Floor normal: X x (-Z) = +Y.
    let floor = b.add_mesh(rectangle(
        Vec3::new(0.0, 0.0, 5.0),
        Vec3::X * 10.0,
        Vec3::Z * -10.0,
    ));
    // Wall normal: (-Z) x Y... use a = Y, b = Z: Y x Z = +X.
    b.add_mesh(rectangle(
        Vec3::new(0.0, 0.0, -5.0),
        Vec3::Y * 10.0,
        Vec3::Z * 10.0,
    ));
    (b.build(), floor)
}

#[test]
fn seam_of_an_inside_corner_bakes_exposure_one_half() {
    let (world, floor) = corner();
    // Points on the floor 1 mm from the seam: the wall hides exactly the half of the
    // cosine-weighted hemisphere with x < 0 (up to O(1 mm / 10 m) for the wall's finite size).
    let opts = options(64);
    let n = 400;
    let mut sum = 0.0;
    for i in 0..n {
        let z = -4.0 + 8.0 * (i as f32 + 0.5) / n as f32;
        let s = exposure_at(&world, Vec3::new(1e-3, 0.0, z), Vec3::Y, Vec3::Y, &opts, i);
        // 64 stratified rays: each estimate is within a few rays of 32/64.
        assert!((s.exposure - 0.5).abs() <= 0.1, "point {i}: {}", s.exposure);
        sum += s.exposure;
    }
    let mean = sum / n as f32;
    // Independent sampling would give a standard error of 0.5 / sqrt(400 * 64) = 0.003.
    assert!(
        (mean - 0.5).abs() < 0.01,
        "mean exposure at the seam {mean}"
    );

    // The texture-space bake of the floor shows the same: the texel column at the seam is near
    // 1/2, and exposure rises towards the open side.
    let layout = TextureLayout {
        width: 64,
        height: 16,
        gutter: 0,
    };
    let maps = bake_texture(&world, floor, layout, &opts, &no_progress).unwrap();
    let column = |x: usize| (0..16).map(|y| maps.exposure.get(x, y)).sum::<f32>() / 16.0;
    // Texel 0's centre is 10 m * 0.5/64 = 7.8 cm from the wall, which is 10 m tall: the wall
    // still hides almost half the hemisphere there.
    assert!((column(0) - 0.5).abs() < 0.03, "seam column {}", column(0));
    assert!(column(0) < column(8) && column(8) < column(63));
    // Far from the wall (9.9 m) with a 10 m wall: exposure = 1 - (cosine-weighted share of a
    // wall of angular height atan(10/9.9)); just check it is well above the seam value.
    assert!(column(63) > 0.8, "{}", column(63));
}

#[test]
fn accessibility_in_a_corner_is_bounded_by_the_wall_distance() {
    // A tangent sphere on the floor at distance d from the wall touches the wall when its
    // radius reaches d. The ray estimate is an upper bound that comes close.
    let (world, _) = corner();
    let opts = BakeOptions {
        accessibility: true,
        exposure_rays: 256,
        max_distance: 100.0,
        ..BakeOptions::default()
    };
    let d = 0.5;
    let s = exposure_at(&world, Vec3::new(d, 0.0, 0.0), Vec3::Y, Vec3::Y, &opts, 3);
    assert!(
        s.accessibility >= d * 0.999 && s.accessibility < d * 1.15,
        "{}",
        s.accessibility
    );
}

fn scene_with_camera(look_from: Vec3) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/scene.toml");
    let mut scene = Scene::load(&path).unwrap();
    scene.camera.look_from = look_from;
    scene
}

fn texture_maps(scene: &Scene) -> Vec<(usize, GeomMaps)> {
    let world = scene.build_world();
    match scene.bake_geometry(&world, &no_progress).unwrap() {
        BakedGeometry::Texture(maps) => maps,
        BakedGeometry::Screen(_) => panic!("the test scene bakes in texture space"),
    }
}

#[test]
fn texture_space_maps_do_not_depend_on_the_camera() {
    let a = scene_with_camera(Vec3::new(0.0, 2.0, 5.0));
    let b = scene_with_camera(Vec3::new(-4.0, 0.5, -3.0));
    assert_ne!(a.camera, b.camera);
    let (ma, mb) = (texture_maps(&a), texture_maps(&b));
    assert_eq!(ma.len(), 1);
    assert_eq!(ma[0].0, mb[0].0);
    assert!(ma[0].1 == mb[0].1, "maps differ between cameras");
    // The maps are not trivial: the quad under the sphere is partly shadowed.
    let e = &ma[0].1.exposure;
    let min = e.as_slice().iter().cloned().fold(1.0f32, f32::min);
    assert!(min < 0.9, "minimum exposure {min}");
}

#[test]
fn bakes_are_identical_for_any_thread_count() {
    let scene = scene_with_camera(Vec3::new(0.0, 2.0, 5.0));
    let world = scene.build_world();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let tex = scene.bake_geometry(&world, &no_progress).unwrap();
            let screen = bake_screen(
                &world,
                &scene.camera.camera().unwrap(),
                &options(16),
                &no_progress,
            )
            .unwrap();
            (tex, screen)
        })
    };
    let (t1, s1) = run(1);
    let (t3, s3) = run(3);
    let (BakedGeometry::Texture(t1), BakedGeometry::Texture(t3)) = (t1, t3) else {
        panic!("texture space expected")
    };
    assert!(t1[0].1 == t3[0].1);
    assert!(s1 == s3);
}

#[test]
fn progress_reports_every_row() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let mut b = WorldBuilder::new();
    b.add_plane(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
    });
    let world = b.build();
    let cam = Camera::new(Vec3::new(0.0, 3.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0, 8, 5).unwrap();
    let calls = AtomicUsize::new(0);
    let max_done = AtomicUsize::new(0);
    let progress = |done: usize, total: usize| {
        assert_eq!(total, 5);
        calls.fetch_add(1, Ordering::Relaxed);
        max_done.fetch_max(done, Ordering::Relaxed);
    };
    bake_screen(&world, &cam, &options(4), &progress).unwrap();
    assert_eq!(calls.load(Ordering::Relaxed), 5);
    assert_eq!(max_done.load(Ordering::Relaxed), 5);
}

#[test]
fn invalid_bake_arguments_are_errors() {
    let mut b = WorldBuilder::new();
    let sphere = b.add_sphere(patina_ref_tracer::geometry::Sphere {
        center: Vec3::ZERO,
        radius: 1.0,
    });
    let world = b.build();
    let layout = TextureLayout {
        width: 8,
        height: 8,
        gutter: 0,
    };
    assert!(bake_texture(&world, sphere, layout, &options(4), &no_progress).is_err());
    assert!(bake_texture(&world, 7, layout, &options(4), &no_progress).is_err());
    let zero = BakeOptions {
        exposure_rays: 0,
        ..options(1)
    };
    let cam = Camera::new(Vec3::Z, Vec3::ZERO, Vec3::Y, 40.0, 4, 4).unwrap();
    assert!(bake_screen(&world, &cam, &zero, &no_progress).is_err());
    let nan = BakeOptions {
        max_distance: f32::NAN,
        ..options(1)
    };
    assert!(bake_screen(&world, &cam, &nan, &no_progress).is_err());
}

#[test]
fn statue_on_the_ground_down_facing_texels_are_less_exposed() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/maria.obj");
    let mut b = WorldBuilder::new();
    let mesh = Mesh::load_obj(&path).unwrap();
    let statue = b.add_mesh(mesh.clone());
    b.add_plane(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
    });
    let world = b.build();
    let layout = TextureLayout {
        width: 64,
        height: 64,
        gutter: 1,
    };
    let opts = BakeOptions {
        exposure_rays: 16,
        max_distance: 2.0,
        seed: 3,
        ..BakeOptions::default()
    };
    let maps = bake_texture(&world, statue, layout, &opts, &no_progress).unwrap();
    let positions = texel_positions(&mesh, layout).unwrap();
    let covered = maps.covered_count();
    assert!(covered > 64 * 64 / 4, "covered {covered}");
    // Physical expectation, not a recorded value: surfaces facing up see the sky, surfaces
    // tilted down see the statue and the ground. The underside of the base (y = 0, in contact
    // with the ground, actually a hair below it) is left out.
    let (mut up, mut n_up, mut down, mut n_down) = (0.0f32, 0, 0.0f32, 0);
    for y in 0..64 {
        for x in 0..64 {
            // Chart texels are sampled; gutter texels are covered but dilated, not sampled.
            let Some(p) = positions[y * 64 + x] else {
                continue;
            };
            assert!(maps.coverage.get(x, y));
            if p.y < 0.01 {
                continue;
            }
            let (i, e) = (maps.incline.get(x, y), maps.exposure.get(x, y));
            assert!((-1.0..=1.0).contains(&i) && (0.0..=1.0).contains(&e));
            if i > 0.7 {
                up += e;
                n_up += 1;
            } else if i < -0.2 {
                down += e;
                n_down += 1;
            }
        }
    }
    assert!(n_up > 10 && n_down > 10, "{n_up} up, {n_down} down");
    let (up, down) = (up / n_up as f32, down / n_down as f32);
    assert!(up > down + 0.15, "up {up}, down {down}");
}

#[test]
fn screen_space_scene_bake_covers_only_the_aged_object() {
    let mut scene = scene_with_camera(Vec3::new(0.0, 3.0, 3.0));
    scene.aging.as_mut().unwrap().space = patina_ref_tracer::scene::BakeSpace::Screen;
    let world = scene.build_world();
    let BakedGeometry::Screen(maps) = scene.bake_geometry(&world, &no_progress).unwrap() else {
        panic!("screen space expected")
    };
    // Compare with what each pixel's primary ray hits: object 0 is the aged quad.
    let cam = scene.camera.camera().unwrap();
    let (mut quad, mut other) = (0, 0);
    for y in 0..cam.height() {
        for x in 0..cam.width() {
            let hit = world.intersect(&cam.pixel_ray(x, y), f32::INFINITY);
            let on_quad = hit.is_some_and(|h| h.object == 0);
            assert_eq!(
                maps.coverage.get(x as usize, y as usize),
                on_quad,
                "pixel {x},{y}"
            );
            if on_quad {
                quad += 1;
            } else if hit.is_some() {
                other += 1;
            }
        }
    }
    assert!(
        quad > 0 && other > 0,
        "{quad} quad pixels, {other} sphere pixels"
    );
}
