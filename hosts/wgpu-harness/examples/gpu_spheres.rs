//! One sphere per specular coupling model (copper under cuprite and brochantite whose
//! thickness varies across each sphere), shaded by the WGSL BSDF in a wgpu compute shader and,
//! for comparison, by patina-core on the CPU with the same camera, lights and thickness. Writes
//! the GPU image as a PNG and prints the difference from the CPU reference.
//!
//! ```text
//! cd hosts && cargo run -p patina-wgpu-harness --example gpu_spheres --release -- [out.png] [--bench SECONDS]
//! ```
//!
//! `--bench` also measures throughput: BSDF evaluations per second (`eval`, `pdf` and `sample`
//! each count as one) of a kernel that draws random materials, thicknesses and directions.
//! On Mesa's lavapipe this is a CPU driver, so the figure says nothing about a real GPU.

use patina_wgpu_harness as gpu;

use std::time::Instant;

use glam::Vec3;
use patina_core::bsdf::sampling::basis;
use patina_core::bsdf::{LayeredMaterial, SpecularCoupling};
use patina_core::materials;
use patina_wgsl::{MaterialBuffers, BINDINGS, LIBRARY};

const SIZE: u32 = 128;
const COUPLINGS: [SpecularCoupling; 4] = [
    SpecularCoupling::DorseyHanrahan,
    SpecularCoupling::Pharr,
    SpecularCoupling::RatioSquared,
    SpecularCoupling::Physical,
];
const LIGHT0: (Vec3, f32) = (Vec3::new(-0.5, 0.6, 0.62), 2.5);
const LIGHT1: (Vec3, f32) = (Vec3::new(0.7, -0.2, 0.68), 1.0);

/// Cuprite and brochantite thickness (µm) at a point of the unit disk: a smooth pattern from
/// bare-ish oxide to a full green crust.
fn thickness_at(dx: f32, dy: f32) -> [f32; 4] {
    let green = (0.5 + 0.8 * (6.0 * dx).sin() * (5.0 * dy).cos()).clamp(0.0, 1.0);
    [0.6 + 0.4 * dy, 14.0 * green, 0.0, 0.0]
}

/// The sphere geometry of the `shade` kernel: (sphere, dx, dy) or None for background.
fn pixel_geometry(x: u32, y: u32) -> Option<(usize, f32, f32)> {
    let size = SIZE as f32;
    let sphere = (x / SIZE).min(COUPLINGS.len() as u32 - 1);
    let r = 0.45 * size;
    let dx = (x as f32 + 0.5 - (sphere as f32 + 0.5) * size) / r;
    let dy = -(y as f32 + 0.5 - 0.5 * size) / r;
    (dx * dx + dy * dy < 1.0).then_some((sphere as usize, dx, dy))
}

fn to_local(v: Vec3, t: Vec3, b: Vec3, n: Vec3) -> Vec3 {
    Vec3::new(v.dot(t), v.dot(b), v.dot(n))
}

fn srgb8(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

fn main() {
    if let Err(e) = run() {
        eprintln!("gpu_spheres: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let mut out_path = String::from("gpu_spheres.png");
    let mut bench: Option<f64> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--bench" {
            let v = args.next().ok_or("--bench needs a duration in seconds")?;
            let s: f64 = v
                .parse()
                .ok()
                .filter(|s: &f64| s.is_finite() && *s > 0.0)
                .ok_or(format!(
                    "--bench: `{v}` is not a positive number of seconds"
                ))?;
            bench = Some(s);
        } else {
            out_path = a;
        }
    }
    let gpu = gpu::gpu("gpu_spheres").ok_or("no Vulkan adapter found")?;
    println!(
        "adapter: {} ({:?}{})",
        gpu.info.name,
        gpu.info.device_type,
        if gpu.info.device_type == wgpu::DeviceType::Cpu {
            ", a CPU driver: timings are not GPU timings"
        } else {
            ""
        }
    );

    let layers = [
        materials::cuprite().layer(),
        materials::brochantite().layer(),
    ];
    let mut mats = Vec::new();
    let mut buffers = MaterialBuffers::new();
    for c in COUPLINGS {
        let m = LayeredMaterial::new(materials::copper().substrate(), &layers, c)
            .map_err(|e| e.to_string())?;
        buffers.push(&m).map_err(|e| e.to_string())?;
        mats.push(m);
    }
    let (w, h) = (SIZE * COUPLINGS.len() as u32, SIZE);
    let mut thick = Vec::with_capacity((w * h * 16) as usize);
    for y in 0..h {
        for x in 0..w {
            let t = pixel_geometry(x, y).map_or([0.0; 4], |(_, dx, dy)| thickness_at(dx, dy));
            for v in t {
                thick.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    let scene = |iterations: u32| {
        let mut s = Vec::new();
        for v in [w, h, COUPLINGS.len() as u32, iterations] {
            s.extend_from_slice(&v.to_le_bytes());
        }
        for (d, e) in [LIGHT0, LIGHT1] {
            let d = d.normalize();
            for v in [d.x, d.y, d.z, e] {
                s.extend_from_slice(&v.to_le_bytes());
            }
        }
        s
    };
    let source = format!(
        "{LIBRARY}\n{BINDINGS}\n{}",
        include_str!("shaders/spheres.wgsl")
    );
    let shade = gpu.pipeline(&source, "shade");
    let image = gpu::f32s(&gpu.run(
        &shade,
        &[
            buffers.table_bytes(),
            buffers.material_bytes(),
            &thick,
            &scene(0),
        ],
        u64::from(w * h) * 16,
        (w.div_ceil(8), h.div_ceil(8)),
    ));

    // The CPU reference: the same pixels through patina-core.
    let (mut max_abs, mut sum_sq, mut sum_ref, mut lit) = (0.0f32, 0.0f64, 0.0f64, 0usize);
    let mut max_rel = 0.0f32;
    for y in 0..h {
        for x in 0..w {
            let Some((sphere, dx, dy)) = pixel_geometry(x, y) else {
                continue;
            };
            let n = Vec3::new(dx, dy, (1.0 - (dx * dx + dy * dy)).sqrt());
            let (t, b) = basis(n);
            let wo = to_local(Vec3::Z, t, b, n);
            let bsdf = mats[sphere].at(&thickness_at(dx, dy));
            let mut c = Vec3::ZERO;
            for (d, e) in [LIGHT0, LIGHT1] {
                let l = to_local(d.normalize(), t, b, n);
                c += bsdf.eval(wo, l) * (l.z.max(0.0) * e);
            }
            let i = ((y * w + x) * 4) as usize;
            let g = Vec3::new(image[i], image[i + 1], image[i + 2]);
            let d = (g - c).abs().max_element();
            max_abs = max_abs.max(d);
            max_rel = max_rel.max(d / c.max_element().max(1e-3));
            sum_sq += f64::from(d) * f64::from(d);
            sum_ref += f64::from(c.max_element());
            lit += 1;
        }
    }
    let rms = (sum_sq / lit as f64).sqrt();
    println!(
        "GPU vs CPU over {lit} sphere pixels: max |difference| {max_abs:.3e}, RMS {rms:.3e}, \
         max relative {max_rel:.3e} (mean radiance {:.3})",
        sum_ref / lit as f64
    );

    // The port is exact up to rounding (about 1e-5 relative, see tests/gpu_matches_cpu.rs);
    // anything near 1e-3 is a bug, not rounding.
    if max_rel.is_nan() || max_rel >= 1e-3 {
        return Err(format!(
            "GPU and CPU images differ by {max_rel:.3e} (relative), more than rounding explains"
        ));
    }

    let mut png = image::RgbImage::new(w, h);
    for (i, p) in png.pixels_mut().enumerate() {
        *p = image::Rgb([
            srgb8(image[4 * i]),
            srgb8(image[4 * i + 1]),
            srgb8(image[4 * i + 2]),
        ]);
    }
    // Atomic write: a temporary file next to the target, then a rename.
    let tmp = format!("{out_path}.tmp.png");
    png.save(&tmp)
        .map_err(|e| format!("{tmp}: cannot write PNG: {e}"))?;
    std::fs::rename(&tmp, &out_path).map_err(|e| format!("{out_path}: cannot rename: {e}"))?;
    println!(
        "wrote {out_path} (spheres left to right: DorseyHanrahan, Pharr, RatioSquared, Physical)"
    );

    if let Some(seconds) = bench {
        let bench = gpu.pipeline(&source, "bench");
        let threads: u32 = 64 * 64;
        let iterations: u32 = 32;
        let per_run = f64::from(threads) * f64::from(iterations) * 3.0;
        // One untimed run compiles and warms the pipeline.
        let run = |it: u32| {
            gpu.run(
                &bench,
                &[
                    buffers.table_bytes(),
                    buffers.material_bytes(),
                    &thick,
                    &scene(it),
                ],
                u64::from(threads) * 16,
                (threads / 64, 1),
            )
        };
        let warm = run(iterations);
        let checksum: f32 = gpu::f32s(&warm).iter().sum();
        let start = Instant::now();
        let mut runs = 0u32;
        while start.elapsed().as_secs_f64() < seconds || runs == 0 {
            run(iterations);
            runs += 1;
        }
        let secs = start.elapsed().as_secs_f64();
        println!(
            "bench: {:.3e} BSDF evaluations/s ({runs} runs of {per_run} eval+pdf+sample calls in \
             {secs:.2} s, checksum {checksum:.4e}) on {} ({:?})",
            per_run * f64::from(runs) / secs,
            gpu.info.name,
            gpu.info.device_type
        );
    }
    Ok(())
}
