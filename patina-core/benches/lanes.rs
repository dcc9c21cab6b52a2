//! The lane-wise BSDF (`bsdf::lanes`) against the scalar calls on the same shading points, in
//! the style of `varying.rs`: every call reads its material, thicknesses, directions and random
//! numbers from memory, at different shading points each time.
//!
//! The stream is 128 batches of [`LANES`] (8) shading points, 1024 points in all; each batch
//! belongs to one of `varying.rs`'s eight materials (drawn per batch from a hash), as the hits
//! of a renderer that sorts them by material, and each point has its own thicknesses (a
//! quarter of the layers absent), directions and random numbers. The `scalar_*` benches call
//! the scalar API once per point of the same stream (1024 calls per sample); the `lanes_*`
//! benches call the lane-wise API once per batch (128 calls per sample), so **a `lanes_*`
//! figure divided by 8 is its cost per shading point**, to compare with the `scalar_*` one.
//!
//! ```text
//! cargo bench -p patina-core --bench lanes
//! ```

use divan::black_box;
use glam::{Vec2, Vec3};
use patina_core::bsdf::{LanesBsdf, LayeredBsdf, Vec3s, LANES};
use patina_core::km::Optics;
use patina_core::lanes::OpticsLanes;

#[path = "support/stream.rs"]
mod stream;
use stream::{direction, hash01, km_stacks, layered, thickness};

fn main() {
    divan::main();
}

/// Shading points in the stream.
const POINTS: usize = 1024;
/// Batches in the stream (a power of two: the index wraps with a mask).
const BATCHES: usize = POINTS / LANES;

/// One batch: its material and, per lane, thicknesses (µm, bottom first), directions and
/// random numbers, structure of arrays.
#[derive(Clone, Copy)]
struct Batch {
    material: usize,
    thickness: [[f32; LANES]; 4],
    wo: Vec3s,
    wi: Vec3s,
    lobe_u: [f32; LANES],
    u: [[f32; LANES]; 2],
}

impl Batch {
    fn thickness(&self, l: usize) -> [f32; 4] {
        core::array::from_fn(|i| self.thickness[i][l])
    }
}

/// The stream, for materials of `layers[m]` layers each.
fn batches(layers: &[usize]) -> Vec<Batch> {
    (0..BATCHES)
        .map(|b| {
            let material = (hash01(b, 90) * layers.len() as f32) as usize;
            let mut batch = Batch {
                material,
                thickness: [[0.0; LANES]; 4],
                wo: Vec3s::ZERO,
                wi: Vec3s::ZERO,
                lobe_u: [0.0; LANES],
                u: [[0.0; LANES]; 2],
            };
            for l in 0..LANES {
                let i = b * LANES + l;
                for (k, d) in batch.thickness.iter_mut().enumerate() {
                    d[l] = thickness(i, k, layers[material]);
                }
                batch.wo.set(l, direction(hash01(i, 1), hash01(i, 2)));
                batch.wi.set(l, direction(hash01(i, 3), hash01(i, 4)));
                batch.lobe_u[l] = hash01(i, 5);
                batch.u[0][l] = hash01(i, 6);
                batch.u[1][l] = hash01(i, 7);
            }
            batch
        })
        .collect()
}

/// The KM fold of three layers over a substrate, one point per call.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn scalar_km_stack3(b: divan::Bencher) {
    let (stacks, substrates) = km_stacks();
    let bs = batches(&[3; 8]);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        let batch = &black_box(&bs)[i / LANES];
        let d = batch.thickness(i % LANES);
        let layers = &black_box(&stacks)[batch.material];
        Optics::stack(
            black_box(&substrates)[batch.material],
            [
                layers[0].optics(d[0]),
                layers[1].optics(d[1]),
                layers[2].optics(d[2]),
            ],
        )
    });
}

/// The same fold, one batch of eight points per call.
#[divan::bench(sample_size = 128, sample_count = 200)]
fn lanes_km_stack3(b: divan::Bencher) {
    let (stacks, substrates) = km_stacks();
    let bs = batches(&[3; 8]);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (BATCHES - 1);
        let batch = &black_box(&bs)[i];
        let (layers, d) = (&black_box(&stacks)[batch.material], &batch.thickness);
        OpticsLanes::stack(
            OpticsLanes::opaque(Vec3s::splat(black_box(&substrates)[batch.material].r)),
            [
                layers[0].optics_lanes(&d[0]),
                layers[1].optics_lanes(&d[1]),
                layers[2].optics_lanes(&d[2]),
            ],
        )
    });
}

/// `at()`, one point per call.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn scalar_at(b: divan::Bencher) {
    let (materials, layers) = layered();
    let bs = batches(&layers);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        let batch = &black_box(&bs)[i / LANES];
        black_box(black_box(&materials)[batch.material].at(&batch.thickness(i % LANES)))
    });
}

/// `at_lanes()`, one batch per call.
#[divan::bench(sample_size = 128, sample_count = 200)]
fn lanes_at(b: divan::Bencher) {
    let (materials, layers) = layered();
    let bs = batches(&layers);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (BATCHES - 1);
        let batch = &black_box(&bs)[i];
        black_box(black_box(&materials)[batch.material].at_lanes(&batch.thickness))
    });
}

/// Times `kernel` on each point's scalar BSDF (built beforehand), one point per call.
fn bench_scalar<R>(b: divan::Bencher, kernel: impl Fn(&LayeredBsdf<'_, Vec3>, &Batch, usize) -> R) {
    let (materials, layers) = layered();
    let bs = batches(&layers);
    let bsdfs: Vec<_> = (0..POINTS)
        .map(|i| {
            let batch = &bs[i / LANES];
            materials[batch.material].at(&batch.thickness(i % LANES))
        })
        .collect();
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        kernel(&black_box(&bsdfs)[i], &black_box(&bs)[i / LANES], i % LANES)
    });
}

/// Times `kernel` on each batch's lane-wise BSDF (built beforehand), one batch per call.
fn bench_lanes<R>(b: divan::Bencher, kernel: impl Fn(&LanesBsdf<'_>, &Batch) -> R) {
    let (materials, layers) = layered();
    let bs = batches(&layers);
    let bsdfs: Vec<_> = bs
        .iter()
        .map(|batch| materials[batch.material].at_lanes(&batch.thickness))
        .collect();
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (BATCHES - 1);
        kernel(&black_box(&bsdfs)[i], &black_box(&bs)[i])
    });
}

/// `eval`, one point per call.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn scalar_eval(b: divan::Bencher) {
    bench_scalar(b, |bsdf, p, l| bsdf.eval(p.wo.get(l), p.wi.get(l)));
}

/// `eval`, one batch per call.
#[divan::bench(sample_size = 128, sample_count = 200)]
fn lanes_eval(b: divan::Bencher) {
    bench_lanes(b, |bsdf, p| bsdf.eval(&p.wo, &p.wi));
}

/// `pdf`, one point per call.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn scalar_pdf(b: divan::Bencher) {
    bench_scalar(b, |bsdf, p, l| bsdf.pdf(p.wo.get(l), p.wi.get(l)));
}

/// `pdf`, one batch per call.
#[divan::bench(sample_size = 128, sample_count = 200)]
fn lanes_pdf(b: divan::Bencher) {
    bench_lanes(b, |bsdf, p| bsdf.pdf(&p.wo, &p.wi));
}

/// `sample`, one point per call.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn scalar_sample(b: divan::Bencher) {
    bench_scalar(b, |bsdf, p, l| {
        bsdf.sample(p.wo.get(l), p.lobe_u[l], Vec2::new(p.u[0][l], p.u[1][l]))
    });
}

/// `sample`, one batch per call.
#[divan::bench(sample_size = 128, sample_count = 200)]
fn lanes_sample(b: divan::Bencher) {
    bench_lanes(b, |bsdf, p| bsdf.sample(&p.wo, &p.lobe_u, &p.u));
}
