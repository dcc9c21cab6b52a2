//! Measured optics: wave optics fed by measured optical constants `n + ik`.
//!
//! - [`thin_film`]: reflectance of an absorbing film on a conductor (the interference colours
//!   of a young oxide on copper): coherent, incoherent and averaged over a rough thickness.
//! - [`complex`]: the minimal `f64` complex number these need.

pub mod complex;
pub mod thin_film;

pub use complex::Complex;
