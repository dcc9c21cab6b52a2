//! Texture-space baking of meshes without UVs, through a generated atlas, checked against
//! independent estimates: exposure sampled directly at area-uniform random surface points, the
//! same mesh baked over its own UVs, and a screen-space bake looked up through the atlas.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use patina_maps::GeomMaps;
use patina_ref_tracer::bake::{
    bake_screen_objects, bake_texture, exposure_at, incline, no_progress, texel_counts,
    texel_positions, BakeOptions, TextureLayout,
};
use patina_ref_tracer::geometry::{generate_atlas, AtlasOptions, Mesh, Plane, World, WorldBuilder};
use patina_ref_tracer::Camera;

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(name)
}

/// The statue on a ground plane; returns the world and the statue's object index.
fn statue_world(mesh: Mesh) -> (World, u32) {
    let mut b = WorldBuilder::new();
    let statue = b.add_mesh(mesh);
    b.add_plane(Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
    });
    (b.build(), statue)
}

fn opts() -> BakeOptions {
    BakeOptions {
        exposure_rays: 16,
        max_distance: 2.0,
        seed: 11,
        ..BakeOptions::default()
    }
}

const LAYOUT: TextureLayout = TextureLayout {
    width: 256,
    height: 256,
    gutter: 2,
};

fn maria_without_uvs() -> Mesh {
    let mut m = Mesh::load_obj(&asset("maria.obj")).unwrap();
    m.uvs = None;
    m
}

/// Per texel, the 3-D area it stands for (the area of its triangle over the triangle's UV area
/// in texels), by a rasteriser written for this test: first triangle in index order wins.
fn texel_area_weights(mesh: &Mesh, layout: TextureLayout) -> Vec<f64> {
    let (w, h) = (layout.width, layout.height);
    let uvs = mesh.uvs.as_ref().unwrap();
    let mut weight = vec![0.0f64; w * h];
    let mut taken = vec![false; w * h];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let c = tri.map(|i| {
            let uv = uvs[i as usize];
            (
                f64::from(uv.x) * w as f64,
                (1.0 - f64::from(uv.y)) * h as f64,
            )
        });
        let det = (c[1].0 - c[0].0) * (c[2].1 - c[0].1) - (c[1].1 - c[0].1) * (c[2].0 - c[0].0);
        if det.abs() < 1e-12 {
            continue;
        }
        let [a, b, cc] = mesh.triangle_positions(t);
        let area3 = f64::from(0.5 * (b - a).cross(cc - a).length());
        let per_texel = area3 / (0.5 * det.abs());
        let xs = [c[0].0, c[1].0, c[2].0];
        let ys = [c[0].1, c[1].1, c[2].1];
        let x0 = xs
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize;
        let x1 = (xs.iter().copied().fold(0.0, f64::max).ceil() as usize).min(w);
        let y0 = ys
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as usize;
        let y1 = (ys.iter().copied().fold(0.0, f64::max).ceil() as usize).min(h);
        for y in y0..y1 {
            for x in x0..x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let b1 =
                    ((px - c[0].0) * (c[2].1 - c[0].1) - (py - c[0].1) * (c[2].0 - c[0].0)) / det;
                let b2 =
                    ((c[1].0 - c[0].0) * (py - c[0].1) - (c[1].1 - c[0].1) * (px - c[0].0)) / det;
                let inside = b1 >= -1e-5 && b2 >= -1e-5 && b1 + b2 <= 1.0 + 1e-5;
                if inside && !taken[y * w + x] {
                    taken[y * w + x] = true;
                    weight[y * w + x] = per_texel;
                }
            }
        }
    }
    weight
}

/// Area-weighted means of exposure and incline over the chart texels of a bake.
fn weighted_means(maps: &GeomMaps, mesh: &Mesh, weights: Option<&[f64]>) -> (f64, f64) {
    let positions = texel_positions(mesh, LAYOUT).unwrap();
    let (mut e, mut i, mut wsum) = (0.0, 0.0, 0.0);
    for (k, p) in positions.iter().enumerate() {
        if p.is_none() {
            continue;
        }
        let wgt = weights.map_or(1.0, |w| w[k]);
        let (x, y) = (k % LAYOUT.width, k / LAYOUT.width);
        e += wgt * f64::from(maps.exposure.get(x, y));
        i += wgt * f64::from(maps.incline.get(x, y));
        wsum += wgt;
    }
    (e / wsum, i / wsum)
}

/// SplitMix64 in [0, 1), for the test's own area sampling.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Area-weighted means of exposure and incline from `n` uniformly distributed surface points,
/// each estimated with `exposure_at` directly (no UVs involved).
fn direct_means(world: &World, mesh: &Mesh, n: usize) -> (f64, f64) {
    let areas: Vec<f64> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.triangle_positions(t);
            f64::from(0.5 * (b - a).cross(c - a).length())
        })
        .collect();
    let mut cdf = Vec::with_capacity(areas.len());
    let mut acc = 0.0;
    for a in &areas {
        acc += a;
        cdf.push(acc);
    }
    let mut rng = Rng(42);
    let (mut e, mut inc) = (0.0, 0.0);
    for k in 0..n {
        let target = rng.next() * acc;
        let t = cdf.partition_point(|&c| c < target).min(areas.len() - 1);
        let (mut r1, mut r2) = (rng.next() as f32, rng.next() as f32);
        if r1 + r2 > 1.0 {
            (r1, r2) = (1.0 - r1, 1.0 - r2);
        }
        let [i0, i1, i2] = mesh.triangles[t].map(|i| i as usize);
        let w0 = 1.0 - r1 - r2;
        let p = mesh.positions[i0] * w0 + mesh.positions[i1] * r1 + mesh.positions[i2] * r2;
        let ns =
            (mesh.normals[i0] * w0 + mesh.normals[i1] * r1 + mesh.normals[i2] * r2).normalize();
        let [a, b, c] = mesh.triangle_positions(t);
        let mut ng = (b - a).cross(c - a).normalize();
        if ng.dot(ns) < 0.0 {
            ng = -ng;
        }
        e += f64::from(exposure_at(world, p, ng, ns, &opts(), k as u64).exposure);
        inc += f64::from(incline(ns, Vec3::Y));
    }
    (e / n as f64, inc / n as f64)
}

#[test]
fn a_uv_less_statue_bakes_the_same_exposure_as_its_own_uvs_and_direct_sampling() {
    let own = Mesh::load_obj(&asset("maria.obj")).unwrap();
    let atlas = generate_atlas(
        &maria_without_uvs(),
        &AtlasOptions::new(LAYOUT.width, LAYOUT.height, LAYOUT.gutter),
    )
    .unwrap()
    .mesh;

    let (own_world, o) = statue_world(own.clone());
    let own_maps = bake_texture(&own_world, o, LAYOUT, &opts(), &no_progress).unwrap();
    let weights = texel_area_weights(&own, LAYOUT);
    let (own_e, own_i) = weighted_means(&own_maps, &own, Some(&weights));

    let (atlas_world, a) = statue_world(atlas.clone());
    let atlas_maps = bake_texture(&atlas_world, a, LAYOUT, &opts(), &no_progress).unwrap();
    // Even texel density: the plain texel mean is already the area-weighted mean.
    let (atlas_e, atlas_i) = weighted_means(&atlas_maps, &atlas, None);

    let (direct_e, direct_i) = direct_means(&own_world, &own, 3000);
    eprintln!(
        "exposure: own UVs {own_e:.4}, atlas {atlas_e:.4}, direct {direct_e:.4}; \
         incline: own {own_i:.4}, atlas {atlas_i:.4}, direct {direct_i:.4}"
    );
    // Tolerances: the direct estimate averages 3000 points of per-point standard deviation
    // below 0.35 (exposure in [0, 1], 16 stratified rays), a standard error under 0.0065:
    // 0.025 is about 4 sigma. The two bakes average ~20,000 texels each, so their own noise
    // is small; what differs is where texel centres fall (0.015 allows for the discretisation
    // of thin parts at 256²). Incline has no ray noise: only sampling and discretisation.
    assert!(
        (atlas_e - direct_e).abs() < 0.025,
        "{atlas_e} vs {direct_e}"
    );
    assert!((own_e - direct_e).abs() < 0.025, "{own_e} vs {direct_e}");
    assert!((atlas_e - own_e).abs() < 0.015, "{atlas_e} vs {own_e}");
    assert!((atlas_i - direct_i).abs() < 0.02, "{atlas_i} vs {direct_i}");
    assert!((atlas_i - own_i).abs() < 0.01, "{atlas_i} vs {own_i}");
}

#[test]
fn a_screen_space_bake_agrees_with_the_atlas_bake_looked_up_at_each_pixel() {
    let atlas = generate_atlas(
        &maria_without_uvs(),
        &AtlasOptions::new(LAYOUT.width, LAYOUT.height, LAYOUT.gutter),
    )
    .unwrap()
    .mesh;
    let (world, statue) = statue_world(atlas);
    let maps = bake_texture(&world, statue, LAYOUT, &opts(), &no_progress).unwrap();
    let camera = Camera::new(
        Vec3::new(1.2, 1.1, 3.2),
        Vec3::new(0.0, 0.9, 0.0),
        Vec3::Y,
        38.0,
        48,
        64,
    )
    .unwrap();
    let screen =
        bake_screen_objects(&world, &camera, Some(&[statue]), &opts(), &no_progress).unwrap();
    let (mut n, mut se, mut te, mut si, mut ti) = (0usize, 0.0, 0.0, 0.0, 0.0);
    let (mut incline_err, mut worst) = (0.0f64, 0.0f32);
    for y in 0..camera.height() as usize {
        for x in 0..camera.width() as usize {
            if !screen.coverage.get(x, y) {
                continue;
            }
            let ray = camera.ray(x as f32 + 0.5, y as f32 + 0.5);
            let hit = world.intersect(&ray, f32::INFINITY).unwrap();
            assert_eq!(hit.object, statue);
            let uv: Vec2 = hit.uv;
            let (tex_e, tex_i) = (
                maps.exposure.sample_uv(uv.x, uv.y),
                maps.incline.sample_uv(uv.x, uv.y),
            );
            n += 1;
            se += f64::from(screen.exposure.get(x, y));
            te += f64::from(tex_e);
            si += f64::from(screen.incline.get(x, y));
            ti += f64::from(tex_i);
            let d = (screen.incline.get(x, y) - tex_i).abs();
            incline_err += f64::from(d);
            worst = worst.max(d);
        }
    }
    assert!(n > 500, "{n} statue pixels");
    let n = n as f64;
    eprintln!(
        "{n} pixels: exposure screen {:.4} texture {:.4}; incline screen {:.4} texture {:.4}; \
         mean |incline difference| {:.4}, worst {worst:.3}",
        se / n,
        te / n,
        si / n,
        ti / n,
        incline_err / n
    );
    // The same surface points seen two ways: means over ~1000 pixels agree within ray noise
    // (per-pixel standard deviation < 0.35 in both: standard error of the difference < 0.016)
    // plus bilinear blur of a 256² map over a 48x64 view.
    assert!((se / n - te / n).abs() < 0.03);
    // Incline is noise-free: a wrong UV mapping would look up unrelated normals (incline spans
    // [-1, 1] on the statue); texel blur alone keeps the mean difference small.
    assert!(incline_err / n < 0.08, "{}", incline_err / n);
    assert!((si / n - ti / n).abs() < 0.03);
}

#[test]
fn gutter_texels_are_dilated_from_their_charts_and_cost_no_rays() {
    let spot = Mesh::load_obj(&asset("spot_nouv.obj")).unwrap();
    assert!(spot.uvs.is_none(), "the test mesh must have no UVs");
    let layout = TextureLayout {
        width: 128,
        height: 128,
        gutter: 3,
    };
    let atlas = generate_atlas(&spot, &AtlasOptions::new(128, 128, layout.gutter))
        .unwrap()
        .mesh;
    let (world, statue) = statue_world(atlas.clone());
    let maps = bake_texture(&world, statue, layout, &opts(), &no_progress).unwrap();
    let positions = texel_positions(&atlas, layout).unwrap();
    let counts = texel_counts(&atlas, layout).unwrap();
    let (w, h) = (layout.width, layout.height);
    let chart = |x: usize, y: usize| positions[y * w + x].is_some();
    assert_eq!(
        counts.chart,
        positions.iter().filter(|p| p.is_some()).count()
    );
    // Covered = charts + gutter; the gutter is exactly the texels within 3 rings (Chebyshev
    // distance <= 3) of a chart texel, found here by brute force.
    let mut gutter = 0;
    let mut ring1 = 0;
    for y in 0..h {
        for x in 0..w {
            if chart(x, y) {
                assert!(maps.coverage.get(x, y));
                continue;
            }
            let near = |r: isize| {
                (-r..=r).any(|dy| {
                    (-r..=r).any(|dx| {
                        let (nx, ny) = (x as isize + dx, y as isize + dy);
                        (0..w as isize).contains(&nx)
                            && (0..h as isize).contains(&ny)
                            && chart(nx as usize, ny as usize)
                    })
                })
            };
            assert_eq!(maps.coverage.get(x, y), near(3), "texel ({x}, {y})");
            gutter += usize::from(near(3));
            if near(1) {
                // A first-ring texel is a mean of its chart neighbours: within their range.
                ring1 += 1;
                let mut lo = (f32::INFINITY, f32::INFINITY);
                let mut hi = (f32::NEG_INFINITY, f32::NEG_INFINITY);
                for dy in -1..=1isize {
                    for dx in -1..=1isize {
                        let (nx, ny) = (x as isize + dx, y as isize + dy);
                        if (0..w as isize).contains(&nx)
                            && (0..h as isize).contains(&ny)
                            && chart(nx as usize, ny as usize)
                        {
                            let (e, i) = (
                                maps.exposure.get(nx as usize, ny as usize),
                                maps.incline.get(nx as usize, ny as usize),
                            );
                            lo = (lo.0.min(e), lo.1.min(i));
                            hi = (hi.0.max(e), hi.1.max(i));
                        }
                    }
                }
                let (e, i) = (maps.exposure.get(x, y), maps.incline.get(x, y));
                assert!(e >= lo.0 - 1e-6 && e <= hi.0 + 1e-6, "({x}, {y}): {e}");
                assert!(i >= lo.1 - 1e-6 && i <= hi.1 + 1e-6, "({x}, {y}): {i}");
            }
        }
    }
    assert_eq!(gutter, counts.gutter);
    assert!(ring1 > 100, "{ring1} first-ring texels");
    // The bake traces rays for chart texels only.
    assert_eq!(counts.chart + counts.gutter, maps.covered_count());
}

#[test]
fn atlas_bakes_are_identical_for_any_thread_count() {
    let spot = Mesh::load_obj(&asset("spot_nouv.obj")).unwrap();
    let layout = TextureLayout {
        width: 96,
        height: 96,
        gutter: 2,
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let atlas = generate_atlas(&spot, &AtlasOptions::new(96, 96, 2))
                .unwrap()
                .mesh;
            let (world, statue) = statue_world(atlas.clone());
            let maps = bake_texture(&world, statue, layout, &opts(), &no_progress).unwrap();
            (atlas, maps)
        })
    };
    let (a1, m1) = run(1);
    let (a3, m3) = run(3);
    assert_eq!(a1, a3);
    assert!(m1 == m3);
}

#[test]
fn texture_baking_without_uvs_names_the_file() {
    let spot = Mesh::load_obj(&asset("spot_nouv.obj")).unwrap();
    let (world, statue) = statue_world(spot);
    let e = bake_texture(&world, statue, LAYOUT, &opts(), &no_progress).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("spot_nouv.obj") && text.contains("object 0") && text.contains("UVs"),
        "{text}"
    );
}

/// Prints the fraction of texture-space bake rays that go to chart texels, before (when gutter
/// texels were baked too) and now, for the bundled meshes at the statue example's settings.
#[test]
#[ignore = "prints measurements"]
fn print_ray_fractions() {
    for size in [512usize, 1024] {
        let layout = TextureLayout {
            width: size,
            height: size,
            gutter: 4,
        };
        let own = Mesh::load_obj(&asset("maria.obj")).unwrap();
        let options = AtlasOptions::new(size, size, 4);
        let maria_atlas = generate_atlas(&maria_without_uvs(), &options).unwrap().mesh;
        let spot_atlas =
            generate_atlas(&Mesh::load_obj(&asset("spot_nouv.obj")).unwrap(), &options)
                .unwrap()
                .mesh;
        for (name, mesh) in [
            ("maria.obj, own UVs", &own),
            ("maria.obj, UVs stripped, atlas", &maria_atlas),
            ("spot_nouv.obj, atlas", &spot_atlas),
        ] {
            let c = texel_counts(mesh, layout).unwrap();
            println!(
                "{size}² gutter 4, {name}: chart texels {} ({:.1} % of the texture), gutter {}; \
                 rays to chart texels before {:.1} % ({} texels baked), after 100 % ({} baked)",
                c.chart,
                100.0 * c.chart as f64 / c.total as f64,
                c.gutter,
                100.0 * c.chart as f64 / (c.chart + c.gutter) as f64,
                c.chart + c.gutter,
                c.chart
            );
        }
    }
}

fn scene_with_uvless_quad() -> patina_ref_tracer::scene::Scene {
    use patina_ref_tracer::scene::{Scene, Shape};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/scene.toml");
    let mut scene = Scene::load(&path).unwrap();
    let spot = Mesh::load_obj(&asset("spot_nouv.obj")).unwrap();
    assert_eq!(scene.objects[0].name, "quad");
    scene.objects[0].shape = Shape::Mesh(spot);
    scene.aging.as_mut().unwrap().map_size = (128, 128);
    scene
}

#[test]
fn the_pipeline_gives_aged_meshes_without_uvs_an_atlas_in_texture_space_only() {
    use patina_ref_tracer::scene::{BakeSpace, BakedGeometry, Shape};
    let uvs_of = |s: &patina_ref_tracer::scene::Scene| match &s.objects[0].shape {
        Shape::Mesh(m) => m.uvs.is_some(),
        _ => panic!("object 0 is a mesh"),
    };
    // Screen space needs no UVs: nothing changes.
    let mut screen = scene_with_uvless_quad();
    screen.aging.as_mut().unwrap().space = BakeSpace::Screen;
    assert!(screen.generate_missing_uvs().unwrap().is_empty());
    assert!(!uvs_of(&screen));

    // Texture space without the atlas: a clear error naming the mesh file.
    let mut scene = scene_with_uvless_quad();
    let world = scene.build_world();
    let e = scene.bake_geometry(&world, &no_progress).unwrap_err();
    assert!(e.to_string().contains("spot_nouv.obj"), "{e}");

    // With it: object 0 gets UVs, bakes, and the bake's ray count is chart texels only.
    assert_eq!(scene.generate_missing_uvs().unwrap(), vec![0]);
    assert!(uvs_of(&scene));
    let world = scene.build_world();
    let (baked, traced_points) = scene.bake_geometry_counted(&world, &no_progress).unwrap();
    let BakedGeometry::Texture(maps) = baked else {
        panic!("texture space expected")
    };
    let layout = TextureLayout {
        width: 128,
        height: 128,
        gutter: 2,
    };
    let counts = texel_counts(world.mesh(0).unwrap(), layout).unwrap();
    assert_eq!(maps[0].1.covered_count(), counts.chart + counts.gutter);
    assert_eq!(traced_points, counts.chart as u64);
    // Aging and binding work on the generated UVs.
    let aged = scene.age(&BakedGeometry::Texture(maps), 1.0).unwrap();
    let camera = scene.camera.camera().unwrap();
    assert!(scene.surface_materials(&camera, &aged).is_ok());
}

#[test]
fn uvs_that_cannot_be_made_are_errors_naming_the_object_and_file() {
    use patina_ref_tracer::scene::{Material, Thickness};
    // A texture far too small for the charts.
    let mut scene = scene_with_uvless_quad();
    scene.aging.as_mut().unwrap().map_size = (8, 8);
    let e = scene.generate_missing_uvs().unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("`quad`") && text.contains("spot_nouv.obj") && text.contains("map size"),
        "{text}"
    );
    // A painted EXR thickness map cannot be looked up on a mesh without UVs (an atlas made now
    // would not match the map's layout).
    let mut scene = scene_with_uvless_quad();
    let Material::Layered(l) = &mut scene.materials[scene.objects[0].material].material else {
        panic!("the quad's material is layered")
    };
    l.layers[0].thickness = Thickness::Map(PathBuf::from("painted.exr"));
    let camera = scene.camera.camera().unwrap();
    let e = scene
        .surface_materials(&camera, &patina_ref_tracer::scene::AgedMaps::None)
        .unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("layers[0].thickness_map")
            && text.contains("`quad`")
            && text.contains("spot_nouv.obj")
            && text.contains("painted.exr"),
        "{text}"
    );
}
