//! The layered patina BSDF: Kubelka-Munk layers with glossy interfaces over a diffuse or
//! metallic substrate, in four specular-coupling models.
//!
//! # Structure
//!
//! A [`LayeredMaterial`] is the validated, reusable description: up to [`MAX_LAYERS`] layers
//! (listed **bottom first**, layer 0 lies on the substrate), each with Kubelka-Munk
//! coefficients and an [`Interface`] on its top surface (a GGX or Phong lobe with a dielectric
//! or Schlick Fresnel term), over a [`Substrate`] (a diffuse albedo, or a conductor with a
//! complex index of refraction and GGX roughness), and a [`SpecularCoupling`]. Building it
//! tabulates the lobes' directional albedos (see `albedo.rs`): 15-40 ms in release, once.
//! [`LayeredMaterial::at`] then instantiates a [`LayeredBsdf`] for one shading point from the
//! layer thicknesses there (µm, bottom first): a few Kubelka-Munk layers and compositions, no
//! allocation, no table building.
//!
//! Everything is in the local shading frame, `+z` the normal. Directions point away from the
//! surface. Only reflection is modelled: if `wo` or `wi` is not strictly above the horizon
//! (`z > 0`), or not finite, `eval` returns 0, `pdf` 0 and `sample` `None`.
//!
//! # Optical presence of a thin layer
//!
//! A film much thinner than a quarter wavelength has no optical interface of its own (its
//! reflections interfere away). Each interface is therefore weighted by the layer's presence
//! `w = 1 - exp(-d / d_q)`, `d_q = λ / (4 n)` with `λ` = 0.55 µm and `n` the layer's index.
//! `w = 0` at `d = 0`, so a zero-thickness layer vanishes exactly, and `w` rounds to 1 in `f32`
//! beyond about 17 `d_q` (0.8 µm for cuprite). The *top* interface is that of the topmost layer
//! with `d > 0`; lower ones are *buried*.
//!
//! # Coupling models (docs/reference.md §3)
//!
//! How the buried specular reflections are attenuated and combined with the diffuse
//! Kubelka-Munk term is the [`SpecularCoupling`]; each model is documented, with its formulas,
//! in its own module of [`coupling`]: [`coupling::dh96`] (Dorsey & Hanrahan 1996, whose fold
//! the two other historical models reuse), [`coupling::pharr`] (Pharr 2001),
//! [`coupling::ratio_squared`] (the 2003 report) and [`coupling::physical`] (energy-conserving,
//! new here).
//!
//! All four models are reciprocal: every term is a product of a reciprocal lobe and factors
//! symmetric in `μo`, `μi`.
//!
//! # Sampling
//!
//! `sample` picks one lobe with probability proportional to an estimate of its albedo at `wo`
//! (tabulated `E` times its weight; channel means), then samples it: GGX visible normals,
//! Phong around the mirror direction, cosine-weighted for the diffuse term. `pdf` is the exact
//! mixture `Σ p_k pdf_k(wi)` with the same probabilities, so it is deterministic and is the
//! density `sample` draws from; `sample` returns `f` and `pdf` as `eval` and `pdf` would.
//!
//! ```
//! use glam::{Vec2, Vec3};
//! use patina_core::bsdf::{LayeredMaterial, SpecularCoupling};
//! use patina_core::materials;
//!
//! let mat = LayeredMaterial::new(
//!     materials::copper().substrate(),
//!     &[materials::cuprite().layer(), materials::brochantite().layer()],
//!     SpecularCoupling::Physical,
//! )
//! .unwrap();
//! let bsdf = mat.at(&[0.8, 12.0]); // µm, bottom first
//! let wo = Vec3::new(0.3, 0.0, 0.95).normalize();
//! if let Some(s) = bsdf.sample(wo, 0.4, Vec2::new(0.2, 0.7)) {
//!     assert!((s.pdf - bsdf.pdf(wo, s.wi)).abs() <= 1e-4 * s.pdf);
//!     assert!(s.weight.max_element() < 1.0);
//! }
//! ```

// `!(x > 0.0)` is deliberate throughout: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod albedo;
mod classic;
pub mod coupling;
pub mod export;
pub mod fresnel;
pub mod lanes;
mod layered;
mod lobes;
mod material;
pub mod microfacet;
pub mod phong;
pub mod sampling;

use core::fmt;
use glam::Vec3;

use crate::km::{Km, KmError};
use crate::spectrum::Spectrum;

pub use classic::{ClassicLobe, ClassicShading};
pub use lanes::{F32s, LanesBsdf, LanesSample, Vec3s, LANES};
pub use layered::LayeredBsdf;
pub use material::LayeredMaterial;

/// The most layers a stack can have.
pub const MAX_LAYERS: usize = 4;
/// Most specular lobes at one shading point: one per interface and the metal.
const MAX_LOBES: usize = MAX_LAYERS + 1;
/// The wavelength (µm) that sets a layer's optical presence (see the module documentation).
pub const PRESENCE_WAVELENGTH_UM: f32 = 0.55;

/// A direction drawn by [`LayeredBsdf::sample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample<S> {
    /// The sampled incident direction (local frame, upper hemisphere, unit length).
    pub wi: Vec3,
    /// `eval(wo, wi)`.
    pub f: S,
    /// `pdf(wo, wi)`, with respect to solid angle; always `> 0`.
    pub pdf: f32,
    /// `f |cos θi| / pdf`, the Monte Carlo weight.
    pub weight: S,
}

/// How buried specular reflections are attenuated and combined with the diffuse KM term
/// (docs/reference.md §3; formulas in the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SpecularCoupling {
    /// Dorsey & Hanrahan 1996: each buried highlight times the squared transmittance above it.
    DorseyHanrahan,
    /// Pharr 2001: as DH96, and buried lobes widened by `Ks / Ks'`.
    Pharr,
    /// The 2003 report: as DH96, and Phong exponents scaled by `(Ks'/Ks)²`.
    RatioSquared,
    /// Energy-conserving Fresnel coupling; directional albedo never exceeds 1.
    Physical,
}

/// The shape of an interface's specular lobe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lobe {
    /// GGX microfacets with roughness `alpha` in `[0, 1]` (values below 1e-3 act as 1e-3).
    Ggx {
        /// GGX roughness α.
        alpha: f32,
    },
    /// Normalised modified Phong with `exponent` in `[0, 1e6]`.
    Phong {
        /// Phong exponent.
        exponent: f32,
    },
}

/// The Fresnel term of an interface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fresnel {
    /// Exact dielectric Fresnel; `ior` >= 1 is the layer's index of refraction (air above).
    Dielectric {
        /// Index of refraction of the layer.
        ior: f32,
    },
    /// Schlick's approximation from the normal-incidence reflectance `f0` in `[0, 1)`.
    Schlick {
        /// Reflectance at normal incidence.
        f0: f32,
    },
}

/// The glossy interface on top of a layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interface {
    /// Lobe shape.
    pub lobe: Lobe,
    /// Fresnel term.
    pub fresnel: Fresnel,
}

/// One layer of a stack: its Kubelka-Munk coefficients (per µm) and its top interface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer<S> {
    /// Absorption and scattering per µm.
    pub km: Km<S>,
    /// The interface on top of the layer.
    pub interface: Interface,
}

/// What the layers lie on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Substrate<S> {
    /// A Lambertian reflector with this albedo (each channel in `[0, 1]`).
    Diffuse {
        /// Diffuse albedo.
        albedo: S,
    },
    /// A conductor: complex index `eta + i k` against air, GGX roughness `alpha` in `[0, 1]`.
    Conductor {
        /// Real part of the index, per channel (> 0).
        eta: S,
        /// Extinction coefficient, per channel (>= 0).
        k: S,
        /// GGX roughness.
        alpha: f32,
    },
}

impl<S: Spectrum> Substrate<S> {
    /// A Lambertian substrate. Takes anything convertible into the spectrum type, so an RGB
    /// albedo can be a plain `[f32; 3]` (whatever glam version the caller uses):
    /// `Substrate::<glam::Vec3>::diffuse([1.0, 1.0, 1.0])`.
    #[must_use]
    pub fn diffuse(albedo: impl Into<S>) -> Self {
        Substrate::Diffuse {
            albedo: albedo.into(),
        }
    }

    /// A conductor substrate from its complex index `eta + i k` (each convertible into the
    /// spectrum type, e.g. `[f32; 3]`) and GGX roughness.
    #[must_use]
    pub fn conductor(eta: impl Into<S>, k: impl Into<S>, alpha: f32) -> Self {
        Substrate::Conductor {
            eta: eta.into(),
            k: k.into(),
            alpha,
        }
    }
}

/// Why a material description was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BsdfError {
    /// More layers than [`MAX_LAYERS`].
    TooManyLayers {
        /// Layers given.
        count: usize,
    },
    /// A layer's Kubelka-Munk coefficients were invalid.
    Km {
        /// Layer index, bottom first.
        layer: usize,
        /// What was wrong.
        error: KmError,
    },
    /// A parameter was NaN, infinite or out of range.
    Parameter {
        /// Layer index (bottom first), or `None` for the substrate.
        layer: Option<usize>,
        /// Which field (`"alpha"`, `"exponent"`, `"ior"`, `"f0"`, `"albedo"`, `"eta"`, `"k"`).
        field: &'static str,
        /// Which channel (0 for scalars).
        channel: usize,
        /// The offending value.
        value: f32,
        /// The accepted range, in words.
        expected: &'static str,
    },
}

impl fmt::Display for BsdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BsdfError::TooManyLayers { count } => {
                write!(
                    f,
                    "{count} layers given; at most {MAX_LAYERS} are supported"
                )
            }
            BsdfError::Km { layer, error } => write!(f, "layer {layer}: {error}"),
            BsdfError::Parameter {
                layer,
                field,
                channel,
                value,
                expected,
            } => {
                match layer {
                    Some(l) => write!(f, "layer {l}")?,
                    None => write!(f, "substrate")?,
                }
                write!(
                    f,
                    ": `{field}` channel {channel} is {value}; expected {expected}"
                )
            }
        }
    }
}

impl core::error::Error for BsdfError {}
