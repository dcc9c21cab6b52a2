//! Patina facade.
pub use patina_core as core;
