//! Occlusion-ray throughput of the texture-space bake, per CPU-second, on exactly the rays the
//! bake traces: the harness for comparing Patina with Embree 4 (`tools/embree_bake_bench.py`).
//!
//! For each mesh (default: the project's `assets/maria.obj` and `assets/spot_nouv.obj`, which
//! gets a generated atlas), with `--size` x `--size` texels (default 128), `--rays` cosine rays
//! per texel (default 64), rays up to `--max-distance` (default 2 m, as `statue.toml`), gutter 4:
//!
//! 1. records the bake's rays ([`patina_ref_tracer::bake::texture_bake_rays`]: same origins,
//!    directions and order as the bake);
//! 2. traces them on one thread through [`TriangleBvh::is_occluded`] (the BVH the bake's world
//!    builds over the same triangles), timing the calling thread's CPU time: "bare" rays/CPU-s;
//!    The same rays also go through [`TriangleBvh::occluded_batch`] in batches of 64 (one
//!    texel's rays, as the bake passes them): "bare batch" rays/CPU-s; the answers must agree.
//! 3. runs the whole bake ([`bake_texture`]: rasterising, per-texel sampling, rays, dilation) on
//!    a rayon pool of each `--threads` count (default `1`; e.g. `1,2`), timing the process CPU
//!    time and the wall clock: "bake" rays/CPU-s and rays/s. The maps must be bit-identical
//!    for every thread count (the run fails otherwise).
//!
//! With `--out DIR` it also writes, per mesh `NAME`, the input of the Embree side:
//! `DIR/NAME.mesh` (`PATMESH1`, u64 vertex count, u64 triangle count, f32 xyz per vertex, u32
//! triple per triangle), `DIR/NAME.rays` (`PATRAYS1`, u64 count, f32 origin xyz, direction xyz,
//! t_max per ray), `DIR/NAME.occluded` (one byte per ray: 1 if Patina found it occluded) and
//! `DIR/NAME.json` (the timings above). All little-endian.
//!
//! ```text
//! cargo bench -p patina-ref-tracer --bench bake_rays -- --out /tmp/bake_rays --size 512 \
//!     --threads 1,2 assets/maria.obj assets/spot_nouv.obj
//! python3 tools/embree_bake_bench.py /tmp/bake_rays
//! ```
//!
//! Mesh paths are relative to the current directory (`cargo bench` runs benches in the crate's
//! directory, so give absolute paths or `../assets/...`). CPU times come from Linux's
//! `/proc/thread-self/schedstat` and `/proc/self/task/*/schedstat` (nanoseconds on the CPU);
//! elsewhere the wall clock stands in.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use patina_ref_tracer::bake::{
    bake_texture, no_progress, texture_bake_rays, BakeOptions, TextureLayout,
};
use patina_ref_tracer::geometry::{AtlasOptions, Mesh, TriangleBvh, WorldBuilder};

struct Args {
    out: Option<PathBuf>,
    size: usize,
    rays: u32,
    max_distance: f32,
    threads: Vec<usize>,
    repeat: usize,
    meshes: Vec<PathBuf>,
}

const USAGE: &str = "bake_rays [--out DIR] [--size N] [--rays N] [--max-distance M] \
                     [--threads N[,N..]] [--repeat N] [MESH.obj ...]";

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        out: None,
        size: 128,
        rays: 64,
        max_distance: 2.0,
        threads: vec![1],
        repeat: 1,
        meshes: Vec::new(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value"));
        match arg.as_str() {
            // `cargo bench` passes `--bench` to every bench binary.
            "--bench" => {}
            "--out" => a.out = Some(PathBuf::from(value("--out")?)),
            "--size" => a.size = number(&value("--size")?, "--size")?,
            "--rays" => a.rays = number(&value("--rays")?, "--rays")?,
            "--max-distance" => {
                a.max_distance = number(&value("--max-distance")?, "--max-distance")?
            }
            "--repeat" => a.repeat = number::<usize>(&value("--repeat")?, "--repeat")?.max(1),
            "--threads" => {
                a.threads = value("--threads")?
                    .split(',')
                    .map(|t| number(t, "--threads"))
                    .collect::<Result<_, _>>()?;
                if a.threads.contains(&0) {
                    return Err("--threads: counts must be at least 1".into());
                }
            }
            "-h" | "--help" => return Err(USAGE.into()),
            s if s.starts_with('-') => return Err(format!("unknown option {s}; usage: {USAGE}")),
            path => a.meshes.push(PathBuf::from(path)),
        }
    }
    if a.meshes.is_empty() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
        a.meshes = vec![assets.join("maria.obj"), assets.join("spot_nouv.obj")];
    }
    Ok(a)
}

fn number<T: std::str::FromStr>(s: &str, name: &str) -> Result<T, String> {
    s.parse()
        .map_err(|_| format!("{name}: {s:?} is not a valid number"))
}

/// Nanoseconds the calling thread has run on a CPU (Linux), or `None`.
fn thread_cpu_ns() -> Option<u64> {
    schedstat_ns(Path::new("/proc/thread-self/schedstat"))
}

/// Nanoseconds each live thread of this process has run on a CPU, by thread id (Linux).
fn threads_cpu_ns() -> Option<Vec<(u64, u64)>> {
    let mut out = Vec::new();
    for entry in fs::read_dir("/proc/self/task").ok()? {
        let path = entry.ok()?.path();
        let tid = path.file_name()?.to_str()?.parse().ok()?;
        out.push((tid, schedstat_ns(&path.join("schedstat"))?));
    }
    Some(out)
}

/// CPU nanoseconds the process's threads spent between two [`threads_cpu_ns`] readings: the
/// growth of each thread alive at the end (threads that ended in between are not counted, so
/// keep a stage's threads alive across it).
fn cpu_between(start: &[(u64, u64)], end: &[(u64, u64)]) -> u64 {
    end.iter()
        .map(|&(tid, ns)| {
            let before = start.iter().find(|s| s.0 == tid).map_or(0, |s| s.1);
            ns.saturating_sub(before)
        })
        .sum()
}

fn schedstat_ns(path: &Path) -> Option<u64> {
    fs::read_to_string(path)
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// `f`'s result, the CPU seconds all of the process's threads spent in it, and its wall time.
fn timed<R>(f: impl FnOnce() -> R) -> (R, f64, f64) {
    let (c0, w0) = (threads_cpu_ns(), Instant::now());
    let r = f();
    let wall = w0.elapsed().as_secs_f64();
    let cpu_s = match (c0, threads_cpu_ns()) {
        (Some(a), Some(b)) => cpu_between(&a, &b) as f64 * 1e-9,
        _ => wall,
    };
    (r, cpu_s, wall)
}

/// `f`'s result, the CPU seconds the calling thread spent in it, and its wall time.
fn timed_here<R>(f: impl FnOnce() -> R) -> (R, f64, f64) {
    let (c0, w0) = (thread_cpu_ns(), Instant::now());
    let r = f();
    let wall = w0.elapsed().as_secs_f64();
    let cpu_s = match (c0, thread_cpu_ns()) {
        (Some(a), Some(b)) => b.saturating_sub(a) as f64 * 1e-9,
        _ => wall,
    };
    (r, cpu_s, wall)
}

/// FNV-1a over the bits of the incline and exposure maps and the coverage: equal hashes across
/// builds show that a change to the bake left its results bit for bit as they were.
fn maps_hash(m: &patina_maps::GeomMaps) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: u32| {
        for b in x.to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
        }
    };
    for (&i, (&e, &c)) in m
        .incline
        .as_slice()
        .iter()
        .zip(m.exposure.as_slice().iter().zip(m.coverage.as_slice()))
    {
        eat(i.to_bits());
        eat(e.to_bits());
        eat(u32::from(c));
    }
    h
}

/// A float as JSON (Python's `json` reads `Infinity`).
fn json_number(x: f32) -> String {
    if x.is_infinite() {
        "Infinity".into()
    } else {
        x.to_string()
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = BufWriter::new(fs::File::create(&tmp)?);
        f.write_all(bytes)?;
        f.flush()?;
    }
    fs::rename(&tmp, path)
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("bake_rays: {e}");
            std::process::exit(2);
        }
    };
    if let Some(dir) = &args.out {
        if let Err(e) = fs::create_dir_all(dir) {
            eprintln!("bake_rays: cannot create {}: {e}", dir.display());
            std::process::exit(1);
        }
    }
    for path in &args.meshes {
        if let Err(e) = run_mesh(&args, path) {
            eprintln!("bake_rays: {}: {e}", path.display());
            std::process::exit(1);
        }
    }
}

fn run_mesh(args: &Args, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let gutter = 4;
    let mesh =
        Mesh::load_obj(path)?.with_atlas(&AtlasOptions::new(args.size, args.size, gutter))?;
    let name = path
        .file_stem()
        .map_or("mesh".into(), |s| s.to_string_lossy().into_owned());
    let mut builder = WorldBuilder::new();
    let object = builder.add_mesh(mesh.clone());
    let world = builder.build();
    let layout = TextureLayout {
        width: args.size,
        height: args.size,
        gutter,
    };
    let options = BakeOptions {
        exposure_rays: args.rays,
        max_distance: args.max_distance,
        seed: 1,
        ..BakeOptions::default()
    };
    let recorded = texture_bake_rays(&world, object, layout, &options)?;
    let rays = &recorded.rays;
    let corners: Vec<_> = (0..mesh.triangles.len())
        .map(|t| mesh.triangle_positions(t))
        .collect();
    let bvh = TriangleBvh::build(&corners);

    // Bare queries on one thread (this one), best of `repeat`.
    let mut occluded = Vec::new();
    let (mut bare_cpu, mut bare_wall) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..args.repeat {
        let (flags, cpu, wall) = timed_here(|| {
            rays.iter()
                .map(|r| u8::from(bvh.is_occluded(r, options.max_distance)))
                .collect::<Vec<u8>>()
        });
        bare_cpu = bare_cpu.min(cpu);
        bare_wall = bare_wall.min(wall);
        occluded = flags;
    }
    // The same rays in batches of 64 (one texel's rays, as the bake passes them) through
    // `TriangleBvh::occluded_batch`: the same answers, without the per-call set-up.
    let (mut batch_cpu, mut batch_flags) = (f64::INFINITY, vec![false; rays.len()]);
    for _ in 0..args.repeat {
        batch_flags.fill(false);
        let ((), cpu, _) = timed_here(|| {
            for (chunk, flags) in rays.chunks(64).zip(batch_flags.chunks_mut(64)) {
                bvh.occluded_batch(chunk, options.max_distance, flags);
            }
        });
        batch_cpu = batch_cpu.min(cpu);
    }
    if batch_flags
        .iter()
        .zip(&occluded)
        .any(|(&b, &o)| u8::from(b) != o)
    {
        return Err("the batch query disagrees with the per-ray query".into());
    }
    let n_occluded = occluded.iter().filter(|&&o| o == 1).count();
    println!(
        "{name}: {} triangles, {}x{} texels, {} chart texels, {} rays ({:.1}% occluded)",
        mesh.triangles.len(),
        args.size,
        args.size,
        recorded.texels.len(),
        rays.len(),
        100.0 * n_occluded as f64 / rays.len().max(1) as f64
    );
    println!(
        "  bare TriangleBvh::is_occluded, 1 thread: {:.3} CPU-s, {:.2} M rays/CPU-s ({:.2} M rays/s wall)",
        bare_cpu,
        rays.len() as f64 / bare_cpu * 1e-6,
        rays.len() as f64 / bare_wall * 1e-6
    );
    println!(
        "  bare TriangleBvh::occluded_batch (64 rays per call), 1 thread: {:.3} CPU-s, {:.2} M rays/CPU-s",
        batch_cpu,
        rays.len() as f64 / batch_cpu * 1e-6
    );

    // The whole bake on each thread count; the maps must not depend on it.
    let mut bakes = Vec::new();
    let mut reference = None;
    for &threads in &args.threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        // Start the workers before timing (their CPU time counts from here).
        pool.install(|| {});
        let (mut cpu_best, mut wall_best) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..args.repeat {
            let (maps, cpu, wall) = timed(|| {
                pool.install(|| bake_texture(&world, object, layout, &options, &no_progress))
            });
            let maps = maps?;
            cpu_best = cpu_best.min(cpu);
            wall_best = wall_best.min(wall);
            match &reference {
                None => reference = Some(maps),
                Some(r) => {
                    if *r != maps {
                        return Err(format!("the bake on {threads} threads differs").into());
                    }
                }
            }
        }
        println!(
            "  bake_texture, {threads} thread(s): {:.3} CPU-s, {:.2} M rays/CPU-s, {:.3} s wall, \
             {:.2} M rays/s; maps hash {:016x}",
            cpu_best,
            rays.len() as f64 / cpu_best * 1e-6,
            wall_best,
            rays.len() as f64 / wall_best * 1e-6,
            reference.as_ref().map_or(0, maps_hash)
        );
        bakes.push(format!(
            "{{\"threads\": {threads}, \"cpu_s\": {cpu_best}, \"wall_s\": {wall_best}}}"
        ));
    }

    if let Some(dir) = &args.out {
        let mut m = Vec::with_capacity(24 + mesh.positions.len() * 12 + mesh.triangles.len() * 12);
        m.extend_from_slice(b"PATMESH1");
        m.extend_from_slice(&(mesh.positions.len() as u64).to_le_bytes());
        m.extend_from_slice(&(mesh.triangles.len() as u64).to_le_bytes());
        for p in &mesh.positions {
            for c in p.to_array() {
                m.extend_from_slice(&c.to_le_bytes());
            }
        }
        for t in &mesh.triangles {
            for i in t {
                m.extend_from_slice(&i.to_le_bytes());
            }
        }
        write_atomic(&dir.join(format!("{name}.mesh")), &m)?;
        let mut r = Vec::with_capacity(16 + rays.len() * 28);
        r.extend_from_slice(b"PATRAYS1");
        r.extend_from_slice(&(rays.len() as u64).to_le_bytes());
        for ray in rays {
            for c in ray
                .origin
                .to_array()
                .into_iter()
                .chain(ray.direction.to_array())
                .chain([options.max_distance])
            {
                r.extend_from_slice(&c.to_le_bytes());
            }
        }
        write_atomic(&dir.join(format!("{name}.rays")), &r)?;
        write_atomic(&dir.join(format!("{name}.occluded")), &occluded)?;
        let json = format!(
            "{{\"mesh\": \"{}\", \"triangles\": {}, \"size\": {}, \"rays_per_texel\": {}, \
             \"max_distance\": {}, \"chart_texels\": {}, \"rays\": {}, \"occluded\": {}, \
             \"bare_cpu_s\": {bare_cpu}, \"bare_wall_s\": {bare_wall}, \
             \"bare_batch_cpu_s\": {batch_cpu}, \"bakes\": [{}]}}\n",
            path.display()
                .to_string()
                .replace('\\', "/")
                .replace('"', "'"),
            mesh.triangles.len(),
            args.size,
            args.rays,
            json_number(args.max_distance),
            recorded.texels.len(),
            rays.len(),
            n_occluded,
            bakes.join(", ")
        );
        write_atomic(&dir.join(format!("{name}.json")), json.as_bytes())?;
        println!(
            "  wrote {}/{name}.{{mesh,rays,occluded,json}}",
            dir.display()
        );
    }
    Ok(())
}
