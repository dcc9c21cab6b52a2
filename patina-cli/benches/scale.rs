//! Scale and memory: time and peak memory of the pipeline on a 1M-triangle mesh and on a
//! 4096x4096 map, and render and bake throughput per thread count.
//!
//! `cargo bench -p patina-cli --bench scale` alone runs a small smoke version of every
//! case (seconds, for CI-like checks that the code paths work). The figures come from:
//!
//! ```text
//! PATINA_SCALE=mesh    cargo bench -p patina-cli --bench scale   # 1.3M triangles
//! PATINA_SCALE=map     cargo bench -p patina-cli --bench scale   # 4096x4096 maps
//! PATINA_SCALE=threads cargo bench -p patina-cli --bench scale   # 1 and 2 threads
//! PATINA_SCALE=atlas   cargo bench -p patina-cli --bench scale   # 1.5M-triangle atlas
//! ```
//!
//! - `mesh`: `examples/scenes/statue.toml` with its statue (Maria, 20,662 triangles) split by
//!   midpoint subdivision `PATINA_SCALE_LEVELS` times (default 3: 4^3 x 20,662 = 1,322,368
//!   triangles; every triangle becomes four at its edge midpoints, so the surface and its UV
//!   layout are unchanged), written as an OBJ file and loaded back (the user's path), then BVH
//!   build, texture-space bake (`PATINA_SCALE_MAP` texels
//!   square, default 1024; `PATINA_SCALE_RAYS` rays per texel, default 64), aging to 20
//!   years, and a render (`PATINA_SCALE_RENDER` pixels square, default 512, 16 spp, depth 3).
//! - `map`: the statue scene as it is, maps of `PATINA_SCALE_MAP` texels square (default
//!   4096), through bake (`PATINA_SCALE_RAYS`, default 64), aging to 20 years and export of
//!   the geometry and thickness maps as EXR files (to a temporary folder, removed after).
//! - `threads`: for each count in `PATINA_THREADS` (default `1,2`), the statue's texture-space
//!   bake (1024x1024, 64 rays) and the statue render (512x512, 16 spp, depth 3) on a rayon pool
//!   of that many threads: wall time and rays per second. The maps and the image must be
//!   bit-identical for every thread count (the run fails otherwise).
//! - `atlas`: `assets/spot_nouv.obj` (no UVs, 5,856 triangles) split `PATINA_SCALE_LEVELS`
//!   times (default 4: 1,499,136 triangles), then its UV atlas for `PATINA_SCALE_MAP` texels
//!   square (default 1024).
//!
//! Each stage prints its wall time, the process's CPU time, its resident memory after the
//! stage (`VmRSS`) and the peak so far (`VmHWM`, from `/proc/self/status`; Linux only), and the
//! bytes per texel of the maps it made. For the peak of a whole run `/usr/bin/time -v` on the
//! bench binary gives the same `VmHWM` as "Maximum resident set size".

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use patina_cli::pipeline;
use patina_maps::{GeomMaps, LayerMaps, TILE_SIZE};
use patina_ref_tracer::bake::no_progress;
use patina_ref_tracer::geometry::{AtlasOptions, Mesh};
use patina_ref_tracer::render::RenderSettings;
use patina_ref_tracer::scene::AgedMaps;
use patina_ref_tracer::scene::{BakedGeometry, Scene, Shape};

fn main() {
    let which = std::env::var("PATINA_SCALE").unwrap_or_default();
    let result = match which.as_str() {
        "" => smoke(),
        "mesh" => mesh_case(
            env_or("PATINA_SCALE_LEVELS", 3),
            env_or("PATINA_SCALE_MAP", 1024),
            env_or("PATINA_SCALE_RAYS", 64),
            env_or("PATINA_SCALE_RENDER", 512),
            16,
        ),
        "map" => map_case(
            env_or("PATINA_SCALE_MAP", 4096),
            env_or("PATINA_SCALE_RAYS", 64),
        ),
        "threads" => threads_case(&thread_counts(), 1024, 64, 512, 16),
        "atlas" => atlas_case(
            env_or("PATINA_SCALE_LEVELS", 4),
            env_or("PATINA_SCALE_MAP", 1024),
        ),
        other => Err(format!(
            "PATINA_SCALE={other}: expected mesh, map, threads or atlas"
        )),
    };
    if let Err(e) = result {
        eprintln!("scale: {e}");
        std::process::exit(1);
    }
}

/// Every case, small: checks that the code paths run (`cargo bench` without variables).
fn smoke() -> Result<(), String> {
    println!("scale: smoke run (set PATINA_SCALE=mesh|map|threads for the figures)");
    mesh_case(1, 128, 4, 64, 1)?;
    map_case(256, 4)?;
    atlas_case(1, 256)?;
    threads_case(&[1, 2], 128, 4, 64, 1)
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    match std::env::var(name) {
        Ok(v) => v.parse().unwrap_or_else(|_| {
            eprintln!("scale: {name}={v:?} is not a valid number");
            std::process::exit(2)
        }),
        Err(_) => default,
    }
}

fn thread_counts() -> Vec<usize> {
    let spec = std::env::var("PATINA_THREADS").unwrap_or_else(|_| "1,2".into());
    spec.split(',')
        .map(|t| match t.trim().parse::<usize>() {
            Ok(n) if n > 0 => n,
            _ => {
                eprintln!("scale: PATINA_THREADS={spec:?}: expected counts like 1,2");
                std::process::exit(2)
            }
        })
        .collect()
}

/// `(VmRSS, VmHWM)` in MiB, if `/proc/self/status` has them.
fn memory_mib() -> Option<(f64, f64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<f64> {
        let line = status.lines().find(|l| l.starts_with(name))?;
        let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib / 1024.0)
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// CPU nanoseconds of each live thread of the process, by thread id (Linux schedstat).
fn threads_cpu_ns() -> Option<Vec<(u64, u64)>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc/self/task").ok()? {
        let path = entry.ok()?.path();
        let tid = path.file_name()?.to_str()?.parse().ok()?;
        let s = std::fs::read_to_string(path.join("schedstat")).ok()?;
        out.push((tid, s.split_whitespace().next()?.parse().ok()?));
    }
    Some(out)
}

/// CPU seconds between two readings, over the threads alive at the end.
fn cpu_between(start: &[(u64, u64)], end: &[(u64, u64)]) -> f64 {
    end.iter()
        .map(|&(tid, ns): &(u64, u64)| {
            let before = start.iter().find(|s| s.0 == tid).map_or(0, |s| s.1);
            ns.saturating_sub(before)
        })
        .sum::<u64>() as f64
        * 1e-9
}

/// Runs one stage and prints its time and memory.
fn stage<R>(name: &str, f: impl FnOnce() -> Result<R, String>) -> Result<R, String> {
    let (c0, t0) = (threads_cpu_ns(), Instant::now());
    let r = f()?;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, threads_cpu_ns()) {
        (Some(a), Some(b)) => format!("{:.2} CPU-s", cpu_between(&a, &b)),
        _ => "CPU time n/a".into(),
    };
    let mem = memory_mib().map_or("memory n/a".into(), |(rss, hwm)| {
        format!("RSS {rss:.0} MiB, peak {hwm:.0} MiB")
    });
    println!("  {name:<28} {wall:>8.2} s wall, {cpu}, {mem}");
    Ok(r)
}

fn statue_scene() -> Result<Scene, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/statue.toml");
    Scene::load(&path).map_err(|e| e.to_string())
}

fn set_maps(scene: &mut Scene, size: usize, rays: u32) {
    if let Some(a) = scene.aging.as_mut() {
        a.map_size = (size, size);
        a.exposure_rays = rays;
    }
}

/// Midpoint subdivision: each triangle becomes four, through its edge midpoints; a midpoint
/// is shared by the two triangles of an edge (keyed by its vertex pair), so the mesh stays
/// indexed and closed where it was. Positions and UVs are interpolated linearly (the shape and
/// the UV layout do not change); normals are the normalised mean of the edge's two.
fn subdivide(m: &Mesh) -> Result<Mesh, String> {
    let mut positions = m.positions.clone();
    let mut normals = m.normals.clone();
    let mut uvs = m.uvs.clone();
    let mut midpoints: HashMap<(u32, u32), u32> = HashMap::with_capacity(m.triangles.len() * 2);
    let mut mid = |a: u32, b: u32| -> u32 {
        *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
            let (i, j) = (a as usize, b as usize);
            positions.push((m.positions[i] + m.positions[j]) * 0.5);
            let n = m.normals[i] + m.normals[j];
            normals.push(if n.length_squared() > 0.0 {
                n.normalize()
            } else {
                m.normals[i]
            });
            if let (Some(out), Some(src)) = (uvs.as_mut(), m.uvs.as_ref()) {
                out.push((src[i] + src[j]) * 0.5);
            }
            (positions.len() - 1) as u32
        })
    };
    let mut triangles = Vec::with_capacity(m.triangles.len() * 4);
    for &[a, b, c] in &m.triangles {
        let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
        triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    Mesh::new(positions, Some(normals), uvs, triangles).map_err(|e| e.to_string())
}

/// Writes `m` as OBJ (positions, UVs, normals; `f v/vt/vn`). Rust prints the shortest
/// decimal that reads back as the same f32, so the file holds the mesh exactly.
fn write_obj(m: &Mesh, path: &Path) -> Result<(), String> {
    use std::io::Write;
    let fail = |e: std::io::Error| format!("{}: {e}", path.display());
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(fail)?);
    for p in &m.positions {
        writeln!(f, "v {} {} {}", p.x, p.y, p.z).map_err(fail)?;
    }
    if let Some(uvs) = &m.uvs {
        for t in uvs {
            writeln!(f, "vt {} {}", t.x, t.y).map_err(fail)?;
        }
    }
    for n in &m.normals {
        writeln!(f, "vn {} {} {}", n.x, n.y, n.z).map_err(fail)?;
    }
    let uv = m.uvs.is_some();
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        if uv {
            writeln!(f, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}").map_err(fail)?;
        } else {
            writeln!(f, "f {a}//{a} {b}//{b} {c}//{c}").map_err(fail)?;
        }
    }
    f.flush().map_err(fail)
}

/// A UV atlas for a large mesh without UVs: Spot (5,856 triangles) split `levels` times, then
/// [`Mesh::with_atlas`] for a `map` x `map` texture.
fn atlas_case(levels: u32, map: usize) -> Result<(), String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/spot_nouv.obj");
    let mut m = Mesh::load_obj(&path).map_err(|e| e.to_string())?;
    println!("atlas: spot subdivided {levels}x, atlas for {map}x{map}");
    for _ in 0..levels {
        m = subdivide(&m)?;
    }
    println!("    {} triangles", m.triangles.len());
    let with = stage("atlas", || {
        m.with_atlas(&AtlasOptions::new(map, map, 4))
            .map_err(|e| e.to_string())
    })?;
    println!(
        "    {} vertices after the seams are split",
        with.positions.len()
    );
    Ok(())
}

/// Bytes per texel of geometry maps (incline, exposure, coverage, accessibility if baked).
fn geom_bytes_per_texel(g: &GeomMaps) -> f64 {
    let texels = (g.width() * g.height()) as f64;
    let bytes = std::mem::size_of_val(g.incline.as_slice())
        + std::mem::size_of_val(g.exposure.as_slice())
        + std::mem::size_of_val(g.coverage.as_slice())
        + g.accessibility
            .as_ref()
            .map_or(0, |a| std::mem::size_of_val(a.as_slice()));
    bytes as f64 / texels
}

/// Bytes of layer maps: allocated tiles plus one tile pointer per tile slot and layer.
fn layer_bytes(l: &LayerMaps) -> usize {
    let slots = l.width().div_ceil(TILE_SIZE) * l.height().div_ceil(TILE_SIZE) * l.layer_count();
    l.tile_bytes() + slots * std::mem::size_of::<Option<Box<[f32; TILE_SIZE * TILE_SIZE]>>>()
}

/// The timed bake and 20 years of aging of `scene`, with the maps' memory reported.
fn bake_and_age(
    scene: &Scene,
    world: &patina_ref_tracer::geometry::World,
) -> Result<(BakedGeometry, AgedMaps), String> {
    let baked = stage("bake (texture space)", || {
        scene
            .bake_geometry(world, &no_progress)
            .map_err(|e| e.to_string())
    })?;
    let aged = stage("age 20 years", || {
        scene.age(&baked, 20.0).map_err(|e| e.to_string())
    })?;
    report_maps(&baked, &aged);
    Ok((baked, aged))
}

fn report_maps(baked: &BakedGeometry, aged: &AgedMaps) {
    if let BakedGeometry::Texture(v) = baked {
        for (_, g) in v {
            let covered = g.covered_count();
            println!(
                "    geometry maps {}x{}: {:.1} bytes/texel ({:.1}% of texels covered)",
                g.width(),
                g.height(),
                geom_bytes_per_texel(g),
                100.0 * covered as f64 / (g.width() * g.height()) as f64
            );
        }
    }
    if let AgedMaps::Texture(v) = aged {
        for (_, a) in v {
            let l = &a.maps;
            let texels = (l.width() * l.height()) as f64;
            let tiles: Vec<usize> = (0..l.layer_count()).map(|i| l.allocated_tiles(i)).collect();
            let slots = l.width().div_ceil(TILE_SIZE) * l.height().div_ceil(TILE_SIZE);
            println!(
                "    layer maps {}x{}, {} layers: {:.2} bytes/texel ({:.2} per layer; dense f32 \
                 would be 4 per layer); allocated tiles per layer {tiles:?} of {slots}",
                l.width(),
                l.height(),
                l.layer_count(),
                layer_bytes(l) as f64 / texels,
                layer_bytes(l) as f64 / texels / l.layer_count().max(1) as f64,
            );
        }
    }
}

fn mesh_case(levels: u32, map: usize, rays: u32, size: u32, spp: u32) -> Result<(), String> {
    let mut scene = statue_scene()?;
    set_maps(&mut scene, map, rays);
    scene.camera.width = size;
    scene.camera.height = size;
    scene.render.max_depth = 3;
    let statue = scene
        .objects
        .iter()
        .position(|o| matches!(o.shape, Shape::Mesh(_)))
        .ok_or("the statue scene has no mesh")?;
    println!(
        "mesh: statue subdivided {levels}x, maps {map}x{map} with {rays} rays, render \
         {size}x{size} {spp} spp depth 3"
    );
    stage("subdivide", || {
        let Shape::Mesh(m) = &mut scene.objects[statue].shape else {
            unreachable!()
        };
        for _ in 0..levels {
            *m = subdivide(m)?;
        }
        println!(
            "    {} triangles, {} vertices",
            m.triangles.len(),
            m.positions.len()
        );
        Ok(())
    })?;
    // The user's path: the mesh as an OBJ file, loaded by the tracer.
    let dir = std::env::temp_dir().join(format!("patina_scale_obj_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let obj = dir.join("subdivided.obj");
    let Shape::Mesh(m) = &scene.objects[statue].shape else {
        unreachable!()
    };
    write_obj(m, &obj)?;
    let size = std::fs::metadata(&obj).map_or(0, |m| m.len());
    let loaded = stage("load OBJ", || {
        Mesh::load_obj(&obj).map_err(|e| e.to_string())
    });
    let _ = std::fs::remove_dir_all(&dir);
    let loaded = loaded?;
    println!("    {:.0} MiB of OBJ text", size as f64 / (1 << 20) as f64);
    // `tobj` numbers vertices in order of first use, so compare triangle corners.
    let same = loaded.triangles.len() == m.triangles.len()
        && (0..m.triangles.len()).all(|t| loaded.triangle_positions(t) == m.triangle_positions(t));
    if !same {
        return Err("the OBJ round trip changed the mesh".into());
    }
    scene.objects[statue].shape = Shape::Mesh(loaded);
    let world = stage("BVH build", || Ok(scene.build_world()))?;
    println!(
        "    BVH: {} MiB, {:.1} bytes/triangle",
        world.bvh_memory_bytes() >> 20,
        world.bvh_memory_bytes() as f64 / world.triangle_count().max(1) as f64
    );
    let (_, aged) = bake_and_age(&scene, &world)?;
    let camera = scene.camera.camera().map_err(|e| e.to_string())?;
    stage("render", || {
        let materials = scene
            .surface_materials(&camera, &aged)
            .map_err(|e| e.to_string())?;
        let (_, stats) = scene
            .render_image(
                &world,
                &camera,
                &materials,
                RenderSettings {
                    spp,
                    seed: 1,
                    ..scene.render
                },
                &no_progress,
            )
            .map_err(|e| e.to_string())?;
        println!("    {} rays", stats.rays);
        Ok(())
    })
}

fn map_case(map: usize, rays: u32) -> Result<(), String> {
    let mut scene = statue_scene()?;
    set_maps(&mut scene, map, rays);
    println!("map: statue maps {map}x{map} with {rays} rays per texel");
    let world = stage("BVH build", || Ok(scene.build_world()))?;
    let (baked, aged) = bake_and_age(&scene, &world)?;
    let dir = std::env::temp_dir().join(format!("patina_scale_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let written = stage("export EXR maps", || {
        pipeline::write_geometry(&baked, &scene, &dir).map_err(|e| e.to_string())?;
        pipeline::write_aged(&aged, &scene, &dir, "20y").map_err(|e| e.to_string())?;
        // Each file once: the thickness maps' legacy names are hard links to the same data.
        let mut files = HashMap::new();
        for e in std::fs::read_dir(&dir).map_err(|e| e.to_string())? {
            let m = e.map_err(|e| e.to_string())?.metadata();
            if let Ok(m) = m {
                use std::os::unix::fs::MetadataExt;
                files.insert(m.ino(), m.len());
            }
        }
        Ok(files.values().sum::<u64>())
    });
    let _ = std::fs::remove_dir_all(&dir);
    println!("    {:.1} MiB written", written? as f64 / (1 << 20) as f64);
    Ok(())
}

fn threads_case(
    counts: &[usize],
    map: usize,
    rays: u32,
    size: u32,
    spp: u32,
) -> Result<(), String> {
    let mut scene = statue_scene()?;
    set_maps(&mut scene, map, rays);
    scene.camera.width = size;
    scene.camera.height = size;
    scene.render.max_depth = 3;
    println!(
        "threads: statue bake {map}x{map} {rays} rays, render {size}x{size} {spp} spp depth 3"
    );
    let world = scene.build_world();
    let camera = scene.camera.camera().map_err(|e| e.to_string())?;
    let mut first: Option<(BakedGeometry, Vec<Vec3>)> = None;
    for &n in counts {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| e.to_string())?;
        pool.install(|| {});
        let t0 = Instant::now();
        let (baked, stage_timing) = pool
            .install(|| pipeline::bake_timed(&scene, &world, &no_progress))
            .map_err(|e| e.to_string())?;
        let bake_s = t0.elapsed().as_secs_f64();
        let aged = scene.age(&baked, 20.0).map_err(|e| e.to_string())?;
        let materials = scene
            .surface_materials(&camera, &aged)
            .map_err(|e| e.to_string())?;
        let t1 = Instant::now();
        let (film, stats) = pool
            .install(|| {
                scene.render_image(
                    &world,
                    &camera,
                    &materials,
                    RenderSettings {
                        spp,
                        seed: 1,
                        ..scene.render
                    },
                    &no_progress,
                )
            })
            .map_err(|e| e.to_string())?;
        let render_s = t1.elapsed().as_secs_f64();
        println!(
            "  {n} thread(s): bake {bake_s:.2} s ({:.2} M rays/s), render {render_s:.2} s \
             ({:.2} M rays/s)",
            stage_timing.rays as f64 / bake_s * 1e-6,
            stats.rays as f64 / render_s * 1e-6
        );
        let pixels = film.pixels().to_vec();
        match &first {
            None => first = Some((baked, pixels)),
            Some((b, p)) => {
                if !same_geometry(b, &baked)
                    || p.iter().zip(&pixels).any(|(a, b)| {
                        a.to_array().map(f32::to_bits) != b.to_array().map(f32::to_bits)
                    })
                {
                    return Err(format!(
                        "{n} threads: maps or image differ from the first run"
                    ));
                }
            }
        }
    }
    Ok(())
}

fn same_geometry(a: &BakedGeometry, b: &BakedGeometry) -> bool {
    match (a, b) {
        (BakedGeometry::Texture(x), BakedGeometry::Texture(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|((o, g), (p, h))| o == p && g == h)
        }
        (BakedGeometry::Screen(g), BakedGeometry::Screen(h)) => g == h,
        _ => false,
    }
}
