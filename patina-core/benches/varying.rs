//! The layered BSDF as a renderer calls it: every call reads its material, thicknesses,
//! directions and random numbers from memory, at a different shading point each time.
//!
//! A stream of 1024 shading points over eight materials is drawn once from a hash. The
//! materials are the four couplings of copper / cuprite / brochantite, a 4-layer stack, copper
//! under cuprite alone, copper under cuprite and atacamite, and brochantite on a white diffuser.
//! The `young_*` benches time copper under 0-300 nm of cuprite without and with its thin film.
//! A quarter of the layers at a point are absent (thickness 0), as on a half-aged surface. So
//! nothing is a compile-time constant, the materials' tables are loads, and the branches see a
//! renderer's variety.
//!
//! Each timed sample is 1024 calls, once over the whole stream, so a sample's mean is the
//! stream's mean and the median over samples is stable.
//!
//! `bsdf.rs` and `km.rs` time one fixed material at fixed thicknesses, which lets the compiler
//! keep the material in registers. Compare a kernel's figure here with its figure there to see
//! what that costs.
//!
//! ```text
//! cargo bench -p patina-core --bench varying
//! ```

use divan::black_box;
use glam::{Vec2, Vec3};
use patina_core::bsdf::{LayeredBsdf, LayeredMaterial, SpecularCoupling, Substrate};
use patina_core::km::Optics;
use patina_core::materials;

#[path = "support/stream.rs"]
mod stream;
use stream::{direction, hash01, km_stacks, layered, thickness};

fn main() {
    divan::main();
}

/// Shading points in the stream (a power of two: the index wraps with a mask). The benches'
/// `sample_size` is this number.
const POINTS: usize = 1024;

/// One shading point: which material, its layer thicknesses (µm, bottom first), the directions
/// in the local frame and the sample's random numbers.
#[derive(Clone, Copy)]
struct Point {
    material: usize,
    thickness: [f32; 4],
    wo: Vec3,
    wi: Vec3,
    lobe_u: f32,
    u: Vec2,
}

/// The stream, for materials of `layers[m]` layers each.
fn points(layers: &[usize]) -> Vec<Point> {
    (0..POINTS)
        .map(|i| {
            let material = (hash01(i, 0) * layers.len() as f32) as usize;
            let thickness = core::array::from_fn(|l| thickness(i, l, layers[material]));
            Point {
                material,
                thickness,
                wo: direction(hash01(i, 1), hash01(i, 2)),
                wi: direction(hash01(i, 3), hash01(i, 4)),
                lobe_u: hash01(i, 5),
                u: Vec2::new(hash01(i, 6), hash01(i, 7)),
            }
        })
        .collect()
}

/// Bare copper at four roughnesses (GGX alpha 0.05 to 0.6), no layers.
fn bare_copper() -> Vec<LayeredMaterial<Vec3>> {
    let copper = materials::copper();
    [0.05, 0.15, 0.3, 0.6]
        .into_iter()
        .map(|alpha| {
            let substrate = Substrate::Conductor {
                eta: copper.eta,
                k: copper.k,
                alpha,
            };
            LayeredMaterial::new(substrate, &[], SpecularCoupling::Physical).unwrap()
        })
        .collect()
}

/// One BSDF per point of the stream, as a renderer holds the BSDF of the hit it is shading.
fn bsdfs<'a>(
    materials: &'a [LayeredMaterial<Vec3>],
    points: &[Point],
) -> Vec<LayeredBsdf<'a, Vec3>> {
    points
        .iter()
        .map(|p| materials[p.material].at(&p.thickness))
        .collect()
}

/// The KM fold of three layers over a substrate, with the layers' K and S, the substrate and
/// the thicknesses of each call read from memory (eight stacks, 1024 thickness triples).
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn km_stack3_rgb(b: divan::Bencher) {
    let (stacks, substrates) = km_stacks();
    let pts = points(&[3; 8]);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        let p = &black_box(&pts)[i];
        let (layers, d) = (&black_box(&stacks)[p.material], p.thickness);
        Optics::stack(
            black_box(&substrates)[p.material],
            [
                layers[0].optics(d[0]),
                layers[1].optics(d[1]),
                layers[2].optics(d[2]),
            ],
        )
    });
}

/// `at()`: the BSDF of a shading point from its material and thicknesses.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn at(b: divan::Bencher) {
    let (materials, layers) = layered();
    let pts = points(&layers);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        let p = &black_box(&pts)[i];
        // The whole BSDF goes to black_box, so no part of `at()`'s work can be dropped.
        black_box(black_box(&materials)[p.material].at(&p.thickness))
    });
}

/// Times `kernel` on the BSDF of each point of the stream in turn, the BSDFs built beforehand
/// (as a renderer has the BSDF of its hit from `at()`).
fn bench_kernel<R>(
    b: divan::Bencher,
    materials: &[LayeredMaterial<Vec3>],
    layers: &[usize],
    kernel: impl Fn(&LayeredBsdf<'_, Vec3>, &Point) -> R,
) {
    let pts = points(layers);
    let bsdfs = bsdfs(materials, &pts);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        kernel(&black_box(&bsdfs)[i], &black_box(&pts)[i])
    });
}

/// `eval` of the point's BSDF.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn eval(b: divan::Bencher) {
    let (materials, layers) = layered();
    bench_kernel(b, &materials, &layers, |bsdf, p| bsdf.eval(p.wo, p.wi));
}

/// `pdf` of the point's BSDF.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn pdf(b: divan::Bencher) {
    let (materials, layers) = layered();
    bench_kernel(b, &materials, &layers, |bsdf, p| bsdf.pdf(p.wo, p.wi));
}

/// `sample` of the point's BSDF.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn sample(b: divan::Bencher) {
    let (materials, layers) = layered();
    bench_kernel(b, &materials, &layers, |bsdf, p| {
        bsdf.sample(p.wo, p.lobe_u, p.u)
    });
}

/// What a path tracer pays per hit for the BSDF with next-event estimation and MIS: `at()`,
/// then `eval` and `pdf` towards the light, then `sample` for the next bounce.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn at_eval_pdf_sample(b: divan::Bencher) {
    let (materials, layers) = layered();
    let pts = points(&layers);
    let mut i = 0usize;
    b.bench_local(|| {
        i = (i + 1) & (POINTS - 1);
        let p = &black_box(&pts)[i];
        let bsdf = black_box(&materials)[p.material].at(&p.thickness);
        let f = bsdf.eval(p.wo, p.wi);
        let pdf = bsdf.pdf(p.wo, p.wi);
        let s = bsdf.sample(p.wo, p.lobe_u, p.u);
        (f, pdf, s)
    });
}

/// `eval` of bare copper at a roughness drawn per point.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn bare_copper_eval(b: divan::Bencher) {
    bench_kernel(b, &bare_copper(), &[0; 4], |bsdf, p| bsdf.eval(p.wo, p.wi));
}

/// `sample` of bare copper at a roughness drawn per point.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn bare_copper_sample(b: divan::Bencher) {
    bench_kernel(b, &bare_copper(), &[0; 4], |bsdf, p| {
        bsdf.sample(p.wo, p.lobe_u, p.u)
    });
}

/// Copper under a young cuprite film (0-300 nm drawn per point, every coupling), without
/// and with the film's interference colours ([`LayeredMaterial::with_thin_film`]): what the
/// film costs where it is active.
fn young_film(with_film: bool) -> (Vec<LayeredMaterial<Vec3>>, Vec<Point>) {
    let table = materials::cuprite_film();
    let materials: Vec<_> = [
        SpecularCoupling::DorseyHanrahan,
        SpecularCoupling::Pharr,
        SpecularCoupling::RatioSquared,
        SpecularCoupling::Physical,
    ]
    .into_iter()
    .map(|c| {
        let m = materials::copper_under(&[materials::Mineral::Cuprite], c).unwrap();
        if with_film {
            m.with_thin_film(table.clone()).unwrap()
        } else {
            m
        }
    })
    .collect();
    let mut pts = points(&[1; 4]);
    for (i, p) in pts.iter_mut().enumerate() {
        p.thickness[0] = 0.3 * hash01(i, 80);
    }
    (materials, pts)
}

fn bench_young_film(b: divan::Bencher, with_film: bool, eval: bool) {
    let (materials, pts) = young_film(with_film);
    let bsdfs = bsdfs(&materials, &pts);
    let mut i = 0usize;
    if eval {
        b.bench_local(|| {
            i = (i + 1) & (POINTS - 1);
            let p = &black_box(&pts)[i];
            black_box(&bsdfs)[i].eval(p.wo, p.wi)
        });
    } else {
        b.bench_local(|| {
            i = (i + 1) & (POINTS - 1);
            let p = &black_box(&pts)[i];
            black_box(black_box(&materials)[p.material].at(&p.thickness))
        });
    }
}

/// `at()` of copper under 0-300 nm of cuprite, no film.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn young_at(b: divan::Bencher) {
    bench_young_film(b, false, false);
}

/// `at()` of the same points with the film's interference.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn young_at_film(b: divan::Bencher) {
    bench_young_film(b, true, false);
}

/// `eval` of copper under 0-300 nm of cuprite, no film.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn young_eval(b: divan::Bencher) {
    bench_young_film(b, false, true);
}

/// `eval` of the same points with the film's interference.
#[divan::bench(sample_size = 1024, sample_count = 200)]
fn young_eval_film(b: divan::Bencher) {
    bench_young_film(b, true, true);
}
