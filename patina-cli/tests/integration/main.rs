//! patina-cli's integration tests but the browser comparison, in one test binary: each file
//! directly under `tests/` would be a crate of its own, compiled and linked once more.
//! `cargo test -p patina-cli --test integration export` runs one module's tests.

mod bad_inputs;
mod cli;
mod export;
