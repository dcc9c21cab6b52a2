//! Bake and ray-throughput benchmarks (filled in below as the API lands).
fn main() {
    divan::main();
}
