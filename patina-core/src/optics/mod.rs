//! Measured optics: wave optics fed by measured optical constants `n + ik`.
//!
//! - [`complex`]: the minimal `f64` complex number these need.

pub mod complex;

pub use complex::Complex;
