//! The specular lobes as the BSDF evaluates them: a shape (GGX or Phong) times a Fresnel term.
//!
//! A buried interface's Fresnel term is a blend `(1 - m) F_exposed + m F_buried` of its
//! reflectance against air and against the layer above it, with `m` the optical presence of
//! that layer (see the module documentation of [`super`]): the blend keeps the lobe continuous
//! as the layer above thins to nothing, and is linear, so the albedo tables blend the same way.

use glam::{Vec2, Vec3};

use super::fresnel::{self, ConductorTerms};
use super::microfacet::{ggx_eval_pdf, ggx_sample};
use super::phong::{phong_eval_pdf, phong_sample};
use crate::math::F8;
use crate::spectrum::Spectrum;

/// A lobe's shape (without Fresnel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Shape {
    /// GGX with roughness α (already clamped to `[ALPHA_MIN, 1]`).
    Ggx(f32),
    /// Normalised modified Phong with this exponent.
    Phong(f32),
}

impl Shape {
    /// Lobe value and sampling density at `wi`; `h` is the unit half vector of `wo` and `wi`.
    #[inline]
    pub(crate) fn eval_pdf(self, wo: Vec3, wi: Vec3, h: Vec3) -> (f32, f32) {
        match self {
            Shape::Ggx(a) => ggx_eval_pdf(wo, wi, h, a),
            Shape::Phong(e) => phong_eval_pdf(wo, wi, e),
        }
    }

    /// A direction drawn from the lobe's sampler (possibly below the horizon).
    #[inline]
    pub(crate) fn sample(self, wo: Vec3, u: Vec2) -> Vec3 {
        match self {
            Shape::Ggx(a) => ggx_sample(wo, a, u),
            Shape::Phong(e) => phong_sample(wo, e, u),
        }
    }
}

/// The Fresnel term of a lobe, possibly blended between two media above it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum LobeFresnel<S> {
    /// Exact dielectric Fresnel with relative indices `exposed` and `buried`.
    Dielectric {
        /// Relative index against air.
        exposed: f32,
        /// Relative index against the layer above.
        buried: f32,
        /// Blend weight of `buried`.
        mix: f32,
    },
    /// Schlick's approximation with these normal-incidence reflectances.
    Schlick {
        /// F0 against air.
        exposed: f32,
        /// F0 against the layer above.
        buried: f32,
        /// Blend weight of `buried`.
        mix: f32,
    },
    /// A conductor, complex index relative to air and to the layer above.
    Conductor {
        /// Constants of the index against air.
        exposed: ConductorTerms<S>,
        /// Constants of the index against the layer above.
        buried: ConductorTerms<S>,
        /// Blend weight of the buried form.
        mix: f32,
    },
}

impl<S: Spectrum> LobeFresnel<S> {
    /// The same Fresnel with blend weight `mix`.
    #[inline]
    pub(crate) fn with_mix(self, m: f32) -> Self {
        match self {
            LobeFresnel::Dielectric {
                exposed, buried, ..
            } => LobeFresnel::Dielectric {
                exposed,
                buried,
                mix: m,
            },
            LobeFresnel::Schlick {
                exposed, buried, ..
            } => LobeFresnel::Schlick {
                exposed,
                buried,
                mix: m,
            },
            LobeFresnel::Conductor {
                exposed, buried, ..
            } => LobeFresnel::Conductor {
                exposed,
                buried,
                mix: m,
            },
        }
    }

    /// The same dielectric or Schlick term as a one-channel Fresnel (conductors give `None`).
    pub(crate) fn to_scalar(self) -> Option<LobeFresnel<f32>> {
        match self {
            LobeFresnel::Dielectric {
                exposed,
                buried,
                mix,
            } => Some(LobeFresnel::Dielectric {
                exposed,
                buried,
                mix,
            }),
            LobeFresnel::Schlick {
                exposed,
                buried,
                mix,
            } => Some(LobeFresnel::Schlick {
                exposed,
                buried,
                mix,
            }),
            LobeFresnel::Conductor { .. } => None,
        }
    }

    /// The Fresnel reflectance at `cos` (the cosine between `wo` and the half vector).
    #[inline(always)]
    pub(crate) fn eval(&self, cos: f32) -> S {
        let mix = match *self {
            LobeFresnel::Dielectric { mix, .. }
            | LobeFresnel::Schlick { mix, .. }
            | LobeFresnel::Conductor { mix, .. } => mix,
        };
        self.eval_mix(cos, mix)
    }

    /// [`Self::eval`] with blend weight `mix` in place of the stored one: lets a shading point
    /// refer to the material's Fresnel term instead of copying it.
    #[inline(always)]
    pub(crate) fn eval_mix(&self, cos: f32, mix: f32) -> S {
        #[inline(always)]
        fn blend(m: f32, a: impl Fn() -> f32, b: impl Fn() -> f32) -> f32 {
            if m <= 0.0 {
                a()
            } else if m >= 1.0 {
                b()
            } else {
                (1.0 - m) * a() + m * b()
            }
        }
        match *self {
            LobeFresnel::Dielectric {
                exposed, buried, ..
            } => S::splat(blend(
                mix,
                || fresnel::dielectric(cos, exposed),
                || fresnel::dielectric(cos, buried),
            )),
            LobeFresnel::Schlick {
                exposed, buried, ..
            } => S::splat(blend(
                mix,
                || fresnel::schlick(cos, exposed),
                || fresnel::schlick(cos, buried),
            )),
            LobeFresnel::Conductor {
                exposed, buried, ..
            } => {
                if mix <= 0.0 {
                    fresnel::conductor_terms(cos, exposed)
                } else if mix >= 1.0 {
                    fresnel::conductor_terms(cos, buried)
                } else {
                    fresnel::conductor_terms(cos, exposed)
                        .scale(1.0 - mix)
                        .add(fresnel::conductor_terms(cos, buried).scale(mix))
                }
            }
        }
    }
}

impl LobeFresnel<Vec3> {
    /// [`Self::eval_mix`] at eight lanes, each with its own cosine and blend weight, as RGB
    /// channels: lane `l` of channel `c` is bit for bit `self.eval_mix(cos[l], mix[l])[c]`.
    /// The exposed and buried forms are evaluated only where some lane needs them.
    #[inline(always)]
    pub(crate) fn eval_mix_lanes(&self, cos: F8, mix: F8) -> [F8; 3] {
        /// `form(false)` where `mix <= 0`, `form(true)` where `mix >= 1`, their blend between.
        #[inline(always)]
        fn blended(mix: F8, form: impl Fn(bool) -> [F8; 3]) -> [F8; 3] {
            let (exposed_only, buried_only) = (mix.le(F8::splat(0.0)), mix.ge(F8::splat(1.0)));
            if exposed_only.bits() == 0xff {
                return form(false);
            }
            if buried_only.bits() == 0xff {
                return form(true);
            }
            let (a, b) = (form(false), form(true));
            let one_minus = F8::splat(1.0) - mix;
            core::array::from_fn(|c| {
                let mixed = a[c] * one_minus + b[c] * mix;
                exposed_only.select(a[c], buried_only.select(b[c], mixed))
            })
        }
        match *self {
            LobeFresnel::Dielectric {
                exposed, buried, ..
            } => blended(mix, |b| {
                [fresnel::dielectric_lanes(cos, if b { buried } else { exposed }); 3]
            }),
            LobeFresnel::Schlick {
                exposed, buried, ..
            } => blended(mix, |b| {
                [fresnel::schlick_lanes(cos, if b { buried } else { exposed }); 3]
            }),
            LobeFresnel::Conductor {
                exposed, buried, ..
            } => blended(mix, |b| {
                let t = if b { buried } else { exposed };
                core::array::from_fn(|c| {
                    fresnel::conductor_channel_lanes(cos, t.n2_minus_k2[c], t.four_n2k2[c])
                })
            }),
        }
    }
}
