//! Classic shading parameters for Whitted-style hosts, such as the 2003 ray tracer, that shade
//! with one diffuse colour and a list of Phong (or GGX) highlights instead of sampling a BSDF.
//!
//! [`LayeredBsdf::classic`] reads them off the same per-point state that `eval` uses, so the
//! two agree: the diffuse colour is the diffuse term's directional albedo at normal incidence,
//! and each highlight's colour is its weight times its Fresnel reflectance at normal incidence
//! (for [`super::SpecularCoupling::Physical`], also times the top interface's transmission
//! `(1 - E_t(1))²`), with the exponent or roughness the coupling model adjusted (Pharr's
//! widening, the 2003 report's ratio squared). Each lobe is reported both as a Phong exponent
//! and as a GGX roughness, converted with Walter et al. 2007's `e = 2/α² - 2`.

use super::lobes::Shape;
use super::microfacet::{alpha_to_phong, phong_to_alpha};
use super::{LayeredBsdf, MAX_LAYERS};
use crate::spectrum::Spectrum;

/// One highlight for a classic shader.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassicLobe<S> {
    /// The attenuated specular colour `Ks'`.
    pub color: S,
    /// Phong exponent (adjusted by the coupling model).
    pub exponent: f32,
    /// GGX roughness (adjusted by the coupling model).
    pub roughness: f32,
}

/// Shading parameters for a Whitted-style host.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassicShading<S> {
    /// The composed diffuse colour (Lambertian albedo).
    pub diffuse: S,
    /// Highlights, top interface first; only the first `count` are meaningful.
    pub lobes: [ClassicLobe<S>; MAX_LAYERS + 1],
    /// Number of highlights.
    pub count: usize,
}

impl<S: Spectrum> LayeredBsdf<'_, S> {
    /// The classic shading parameters at this point (see the `classic` module docs).
    #[must_use]
    pub fn classic(&self) -> ClassicShading<S> {
        let (x1, y1) = self.exits(1.0);
        let mut out = ClassicShading {
            diffuse: self.diffuse_albedo.mul(y1),
            lobes: [ClassicLobe {
                color: S::zero(),
                exponent: 0.0,
                roughness: 1.0,
            }; MAX_LAYERS + 1],
            count: self.lobes().len(),
        };
        for (o, l) in out.lobes.iter_mut().zip(self.lobes()) {
            let c = if l.coupled { x1 * x1 } else { 1.0 };
            o.color = l.weight.mul(l.fresnel.eval_mix(1.0, l.albedo.mix)).scale(c);
            (o.exponent, o.roughness) = match l.shape {
                Shape::Ggx(a) => (alpha_to_phong(a), a),
                Shape::Phong(e) => (e, phong_to_alpha(e)),
            };
        }
        out
    }
}
