//! Benchmarks for issue 4, item 7: ST on 1024x1024 (target <= 10 ms), RD factor 3 on
//! 1024x1024 (<= 100 ms), 100 years of urban aging on 1024x1024 (<= 1 s).
//! Run: `cargo bench -p patina-maps --bench maps`.

use divan::Bencher;
use patina_maps::aging::Environment;
use patina_maps::growth::{BallisticDeposition, RandomDeposition, SteadyThickening};
use patina_maps::{GeomMaps, LayerMaps, Map};

const N: usize = 1024;

fn main() {
    divan::main();
}

/// A plate with incline varying across x and exposure down y (all covered).
fn geom() -> GeomMaps {
    let inc = Map::from_fn(N, N, |x, _| x as f32 / (N - 1) as f32 * 2.0 - 1.0);
    let exp = Map::from_fn(N, N, |_, y| 1.0 - y as f32 / (N - 1) as f32 * 0.8);
    GeomMaps::new(inc, exp, Map::new(N, N, true), None).unwrap()
}

#[divan::bench(sample_count = 20)]
fn steady_thickening_1024(b: Bencher) {
    let g = geom();
    let st = SteadyThickening::new(0.1);
    b.with_inputs(|| LayerMaps::new(N, N, 1))
        .bench_local_refs(|lm| st.grow(lm, 0, &g, 1, 7).unwrap());
}

#[divan::bench(sample_count = 10)]
fn random_deposition_factor3_1024(b: Bencher) {
    let g = geom();
    let rd = RandomDeposition::new(3.0, 0.1);
    b.with_inputs(|| LayerMaps::new(N, N, 1))
        .bench_local_refs(|lm| rd.grow(lm, 0, &g, 7).unwrap());
}

#[divan::bench(sample_count = 10)]
fn random_deposition_relaxed_r1_factor3_1024(b: Bencher) {
    let g = geom();
    let rd = RandomDeposition::new(3.0, 0.1).with_relaxation(1);
    b.with_inputs(|| LayerMaps::new(N, N, 1))
        .bench_local_refs(|lm| rd.grow(lm, 0, &g, 7).unwrap());
}

#[divan::bench(sample_count = 10)]
fn ballistic_deposition_factor3_1024(b: Bencher) {
    let g = geom();
    let bd = BallisticDeposition::new(3.0, 0.1);
    b.with_inputs(|| LayerMaps::new(N, N, 1))
        .bench_local_refs(|lm| bd.grow(lm, 0, &g, 7).unwrap());
}

#[divan::bench(sample_count = 5)]
fn urban_aging_100_years_1024(b: Bencher) {
    let g = geom();
    b.bench_local(|| Environment::Urban.age(100.0, &g, 7).unwrap());
}
