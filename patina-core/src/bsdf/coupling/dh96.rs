//! Dorsey & Hanrahan 1996 ([`SpecularCoupling::DorseyHanrahan`]), and the fold the two other
//! historical models ([`super::pharr`], [`super::ratio_squared`]) share.
//!
//! Let `T'_i` be the composite Kubelka-Munk transmittance of all layers above buried lobe `i`
//! (interface `i`, or the metal), `f_i` that lobe, `R` the Kubelka-Munk reflectance of the
//! stack:
//!
//! ```text
//! f = f_top + Σ T'_i² f_i + R_d / π
//! ```
//!
//! The buried lobes keep their shapes (Pharr and the 2003 report widen them, with the same
//! weights). `R_d` is the stack's KM reflectance; for a conductor substrate the KM fold uses
//! the metal's hemispherical albedo `Ē_m` and `R_d = R - T'_m² Ē_m`: the first-order path
//! through the metal *is* its glossy lobe, not diffuse light (`R >= T'_m² Ē_m` always holds,
//! so `R_d >= 0`). These three models do not conserve energy (a white substrate under a glossy
//! top reflects `F + 1`); each interface's Fresnel is that of its own material against air, as
//! DH96 treat it.
//!
//! The model is reciprocal: every term is a reciprocal lobe times a constant weight.

use core::f32::consts::FRAC_1_PI;

use crate::km::Optics;
use crate::spectrum::Spectrum;

use crate::bsdf::layered::{ActiveLobe, AlbedoRef, Fill};
use crate::bsdf::lobes::Shape;
use crate::bsdf::material::SubstrateData;
use crate::bsdf::{SpecularCoupling, MAX_LAYERS};

/// A buried lobe's shape under DH96: unchanged (`ratio`, the channel mean of `T'²`, unused).
#[inline]
pub(super) fn buried_shape(shape: Shape, _ratio: f32) -> Shape {
    shape
}

/// The three historical models, for any [`Fill`] (the scalar BSDF or a lane of the lane-wise one).
pub(in crate::bsdf) trait Classical<'a, S: Spectrum>: Fill<'a, S> {
    /// Fills in the lobes and the diffuse term of one of the three historical models, for top
    /// layer `t`, presences `w` and the layers' KM optics.
    #[inline(always)]
    fn classical(&mut self, t: usize, w: &[f32; MAX_LAYERS], optics: &[Optics<S>; MAX_LAYERS]) {
        let mat = self.material();
        let coupling = mat.coupling;
        self.top_lobe(t, w[t]);
        let adjust = |shape: Shape, ratio: f32| -> Shape {
            match coupling {
                SpecularCoupling::Pharr => super::pharr::buried_shape(shape, ratio),
                SpecularCoupling::RatioSquared => super::ratio_squared::buried_shape(shape, ratio),
                _ => buried_shape(shape, ratio),
            }
        };
        let mut above = optics[t];
        for j in (0..t).rev() {
            if w[j] > 0.0 {
                let l = &mat.layers[j];
                let t2 = above.t.mul(above.t);
                let ratio = t2.mean();
                if ratio > 1e-12 {
                    self.push(
                        j,
                        ActiveLobe {
                            shape: adjust(l.shape, ratio),
                            fresnel: &l.fresnel,
                            weight: t2.scale(w[j]),
                            weight_mean: ratio * w[j],
                            coupled: false,
                            albedo: AlbedoRef {
                                exposed: &l.e_exp,
                                buried: &l.e_bur,
                                mix: 0.0,
                            },
                        },
                    );
                }
            }
            above = above.over(optics[j]);
        }
        let (sub_r, first_order) = match &mat.substrate {
            SubstrateData::Diffuse(albedo) => (*albedo, S::zero()),
            SubstrateData::Conductor(m) => {
                let t2 = above.t.mul(above.t);
                let ratio = t2.mean();
                if ratio > 1e-12 {
                    let Shape::Ggx(a) = adjust(Shape::Ggx(m.alpha), ratio) else {
                        unreachable!("adjust keeps the lobe kind")
                    };
                    let lobe = self.metal_lobe(m, t2, 0.0, a, false);
                    self.push(MAX_LAYERS, lobe);
                }
                (m.mean_exp, t2.mul(m.mean_exp))
            }
        };
        let r = Optics::stack(Optics::opaque(sub_r), optics[..=t].iter().copied()).r;
        let albedo = r.sub(first_order).map(|v| v.max(0.0));
        self.set_diffuse(albedo.scale(FRAC_1_PI), albedo);
    }
}

impl<'a, S: Spectrum, F: Fill<'a, S>> Classical<'a, S> for F {}
