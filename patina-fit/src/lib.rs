//! # patina-fit
//!
//! Reading the past from a copper surface's colours: per texel, the thicknesses of a
//! two-layer stack (cuprite next to the metal, then a green mineral or black crust) whose
//! colour under diffuse light reproduces an albedo texture; then the years of an
//! environment's growth laws that explain those thicknesses, and the surface moved forwards or
//! backwards in time. Dorsey & Hanrahan ("Modeling and rendering of metallic patinas",
//! SIGGRAPH 1996) motivate patina simulation by prediction; this is that prediction, run from
//! an object as it is.
//!
//! - [`model`]: the exact forward model, thicknesses to the hemispherical-diffuse albedo of
//!   patina-core's layered BSDF (copper, cuprite, top layer, any coupling).
//! - [`table`]: the model tabulated once over a thickness grid, bicubic, with a start lookup.
//! - [`fit`]: the per-texel fit (start lookup + Levenberg-Marquardt), residuals,
//!   uncertainties and identifiability flags; parallel and deterministic.
//! - [`age`]: years per texel and per object for each environment, and forwards/backwards
//!   projection by the growth laws.
//! - [`io`]: colour textures in (linear EXR, sRGB PNG), thickness maps Patina's renderer reads
//!   (`thickness_map`), diagnostics and previews out.
//!
//! ```
//! use patina_core::SpecularCoupling;
//! use patina_fit::{fit_colour, ColourTable, FitOptions, ForwardModel, Stack};
//! use patina_maps::Mineral;
//!
//! let stack = Stack::new(Mineral::Brochantite, SpecularCoupling::Physical)?;
//! let model = ForwardModel::new(stack)?;
//! let table = ColourTable::build(&model);
//! // The colour of 0.4 µm of cuprite under 3 µm of brochantite, fitted back.
//! let target = model.albedo([0.4, 3.0]).to_array();
//! let fit = fit_colour(&table, target, &FitOptions::for_top(Mineral::Brochantite))?;
//! assert!((fit.thickness[1] - 3.0).abs() < 0.3);
//! assert!(fit.residual < 0.01);
//! # Ok::<(), patina_fit::FitError>(())
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberate throughout: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod age;
pub mod fit;
pub mod io;
pub mod job;
pub mod model;
pub mod stats;
pub mod table;
#[cfg(test)]
mod testing;

use std::fmt;

pub use age::{
    compare_environments, estimate_age, project, AgeEstimate, AgeOptions, Projection, TexelAge,
};
pub use fit::{fit_colour, fit_texture, FitMaps, FitOptions, TexelFit};
pub use job::{FitJob, FitReport};
pub use model::{ForwardModel, Gloss, Stack};
pub use table::{Axis, ColourTable};

/// Why a fit could not be made.
#[derive(Debug)]
pub enum FitError {
    /// A file could not be read or written.
    Io(patina_maps::IoError),
    /// An input or option was invalid: what, and why.
    Input {
        /// The input or option concerned.
        what: String,
        /// What was wrong, with the value.
        message: String,
    },
    /// The material description was rejected by patina-core.
    Model(patina_core::BsdfError),
}

impl FitError {
    pub(crate) fn input(what: impl Into<String>, message: impl Into<String>) -> Self {
        FitError::Input {
            what: what.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for FitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FitError::Io(e) => write!(f, "{e}"),
            FitError::Input { what, message } => write!(f, "{what}: {message}"),
            FitError::Model(e) => write!(f, "material: {e}"),
        }
    }
}

impl std::error::Error for FitError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FitError::Io(e) => Some(e),
            FitError::Model(e) => Some(e),
            FitError::Input { .. } => None,
        }
    }
}

impl From<patina_maps::IoError> for FitError {
    fn from(e: patina_maps::IoError) -> Self {
        FitError::Io(e)
    }
}
