//! The tracer's integration tests, in one test binary: each file directly under `tests/` would
//! be a crate of its own, compiled and linked against the tracer and its dependencies once more.
//! `cargo test -p patina-ref-tracer --test integration world_oracle` runs one module's tests.

mod atlas_bake;
mod bake;
mod parsers_fuzz;
mod scenes;
mod shapes;
mod transport;
mod world_oracle;
