// `!(x > 0.0)` is deliberate: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

//! Read-only access to what [`LayeredMaterial::new`] precomputed, for ports of the BSDF to other
//! languages (the `patina-wgsl` crate packs it into GPU buffers).
//!
//! [`LayeredMaterial::at`] needs, per layer, its Kubelka-Munk coefficients, its lobe, both forms
//! of its Fresnel term (against air and against the layer above), the albedo tables and the
//! scalars derived from them; and the same for a metal substrate. These accessors expose exactly
//! those values, as the CPU implementation uses them, so a port that follows the module
//! documentation of [`super`] reproduces it to rounding.
//!
//! ```
//! use patina_core::bsdf::export::{LobeParams, SubstrateParams, ALBEDO_TABLE_SIZE};
//! use patina_core::bsdf::{LayeredMaterial, SpecularCoupling};
//! use patina_core::materials;
//!
//! let mat = LayeredMaterial::new(
//!     materials::copper().substrate(),
//!     &[materials::cuprite().layer()],
//!     SpecularCoupling::Physical,
//! )
//! .unwrap();
//! let cuprite = mat.layer_params(0).unwrap();
//! assert_eq!(cuprite.lobe, LobeParams::Ggx { alpha: 0.2 });
//! assert_eq!(cuprite.albedo_exposed.len(), ALBEDO_TABLE_SIZE);
//! assert!(matches!(mat.substrate_params(), SubstrateParams::Conductor(_)));
//! ```

use super::fresnel::ConductorTerms;
use super::layered::unit;
use super::lobes::{LobeFresnel, Shape};
use super::material::SubstrateData;
use super::{LayeredBsdf, LayeredMaterial, MAX_LAYERS, MAX_LOBES};
use crate::km::Km;
use crate::optics::film_table::FilmTable;
use crate::spectrum::Spectrum;
use glam::Vec3;

/// Number of entries of every albedo table, at `μ = cos θo = i / (ALBEDO_TABLE_SIZE - 1)`;
/// the BSDF interpolates them linearly (clamping `μ` to `[0, 1]`).
pub const ALBEDO_TABLE_SIZE: usize = super::albedo::TABLE_N;

/// A lobe shape as the BSDF evaluates it (GGX roughness already raised to
/// [`super::microfacet::ALPHA_MIN`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LobeParams {
    /// GGX with this roughness.
    Ggx {
        /// GGX roughness α in `[ALPHA_MIN, 1]`.
        alpha: f32,
    },
    /// Normalised modified Phong with this exponent.
    Phong {
        /// Phong exponent.
        exponent: f32,
    },
}

/// A layer interface's Fresnel term in both forms: against air (`exposed`) and against the layer
/// above (`buried`); the BSDF blends them by the presence of the layer above.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FresnelParams {
    /// Exact dielectric Fresnel; the values are relative indices of refraction (`>= 1`).
    Dielectric {
        /// Against air.
        exposed: f32,
        /// Against the layer above (equal to `exposed` outside the Physical coupling).
        buried: f32,
    },
    /// Schlick's approximation; the values are normal-incidence reflectances.
    Schlick {
        /// Against air.
        exposed: f32,
        /// Against the layer above (equal to `exposed` outside the Physical coupling).
        buried: f32,
    },
}

/// What the BSDF uses of one layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerParams<S> {
    /// Kubelka-Munk absorption and scattering per µm.
    pub km: Km<S>,
    /// Lobe shape of the layer's top interface.
    pub lobe: LobeParams,
    /// Fresnel term of the interface.
    pub fresnel: FresnelParams,
    /// The layer's index of refraction (from `ior`, or from `f0`).
    pub ior: f32,
    /// Quarter-wave thickness `λ / (4 n)` in µm that sets the optical presence.
    pub d_quarter: f32,
    /// Directional albedo `E(μ)` of the lobe with the exposed Fresnel term.
    pub albedo_exposed: [f32; ALBEDO_TABLE_SIZE],
    /// The same with the buried Fresnel term.
    pub albedo_buried: [f32; ALBEDO_TABLE_SIZE],
    /// Cosine-weighted mean `2 ∫ E μ dμ` of `albedo_exposed`.
    pub mean_exposed: f32,
    /// Cosine-weighted mean of `albedo_buried`.
    pub mean_buried: f32,
    /// Maximum of `albedo_exposed`.
    pub max_exposed: f32,
    /// Maximum of `albedo_buried`.
    pub max_buried: f32,
    /// Internal diffuse reflectance of this interface when it is the top one.
    pub k2: f32,
    /// For each top layer `t` above this one: `[exposed, buried]` maxima over `μ` of the albedo
    /// minus the part the top interface reflects back (Physical coupling; zero elsewhere).
    pub exit_max: [[f32; 2]; MAX_LAYERS],
    /// For each top layer `t` above this one: `[exposed, buried]` tables of that exit-weighted
    /// albedo `X = E - G_t` (the part of the lobe's reflection that leaves through the top
    /// interface; Physical coupling, zero elsewhere and for `t <= i`).
    pub exit_tables: [[[f32; ALBEDO_TABLE_SIZE]; 2]; MAX_LAYERS],
    /// For each top layer `t` above this one: cosine means `2 ∫ v μ dμ` of
    /// `[E_exposed, E_buried, X_exposed, X_buried]`, plain (`[0]`) and with the integrand also
    /// weighted by the top layer's `E_exposed` (`[1]`), exact for the interpolated tables.
    pub escape_means: [[[f32; 4]; 2]; MAX_LAYERS],
}

/// What the BSDF uses of a metal substrate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetalParams<S> {
    /// GGX roughness (already raised to `ALPHA_MIN`).
    pub alpha: f32,
    /// Fresnel constants of the complex index against air.
    pub exposed: ConductorTerms<S>,
    /// Fresnel constants of the complex index against layer 0 (equal to `exposed` outside the
    /// Physical coupling or without layers).
    pub buried: ConductorTerms<S>,
    /// Channel mean of the metal lobe's directional albedo, exposed Fresnel.
    pub albedo_mean_exposed: [f32; ALBEDO_TABLE_SIZE],
    /// Channel mean of the directional albedo, buried Fresnel.
    pub albedo_mean_buried: [f32; ALBEDO_TABLE_SIZE],
    /// Cosine-weighted mean albedo per channel, exposed Fresnel.
    pub mean_exposed: S,
    /// Directional albedo per channel, exposed Fresnel.
    pub albedo_exposed: [S; ALBEDO_TABLE_SIZE],
    /// Directional albedo per channel, buried Fresnel.
    pub albedo_buried: [S; ALBEDO_TABLE_SIZE],
    /// As [`LayerParams::exit_tables`], per channel, for every top layer `t`.
    pub exit_tables: [[[S; ALBEDO_TABLE_SIZE]; 2]; MAX_LAYERS],
    /// As [`LayerParams::escape_means`], per channel, for every top layer `t`.
    pub escape_means: [[[S; 4]; 2]; MAX_LAYERS],
}

/// What the BSDF uses of the substrate.
#[derive(Clone, Copy, Debug, PartialEq)]
// Mirrors the private enum it reads, which is kept by value for the same reason (no_std).
#[allow(clippy::large_enum_variant)]
pub enum SubstrateParams<S> {
    /// A Lambertian substrate with this albedo.
    Diffuse(S),
    /// A conductor.
    Conductor(MetalParams<S>),
}

impl<S: Spectrum> LayeredMaterial<S> {
    /// The precomputed data of layer `i` (bottom first), or `None` past the last layer.
    #[must_use]
    pub fn layer_params(&self, i: usize) -> Option<LayerParams<S>> {
        if i >= self.count {
            return None;
        }
        let l = &self.layers[i];
        let lobe = match l.shape {
            Shape::Ggx(alpha) => LobeParams::Ggx { alpha },
            Shape::Phong(exponent) => LobeParams::Phong { exponent },
        };
        let fresnel = match l.fresnel {
            LobeFresnel::Dielectric {
                exposed, buried, ..
            } => FresnelParams::Dielectric { exposed, buried },
            LobeFresnel::Schlick {
                exposed, buried, ..
            } => FresnelParams::Schlick { exposed, buried },
            LobeFresnel::Conductor { .. } => unreachable!("layer interfaces are never conductors"),
        };
        Some(LayerParams {
            km: l.km,
            lobe,
            fresnel,
            ior: l.ior,
            d_quarter: l.d_quarter,
            albedo_exposed: *l.e_exp.values(),
            albedo_buried: *l.e_bur.values(),
            mean_exposed: l.mean_exp,
            mean_buried: l.mean_bur,
            max_exposed: l.max_exp,
            max_buried: l.max_bur,
            k2: l.k2,
            exit_max: l.exit_max,
            exit_tables: l
                .esc_tab
                .map(|t| [2, 3].map(|k| t.values().map(|node| node[k]))),
            escape_means: l.esc_mean,
        })
    }

    /// The bottom layer's thin-film table, if [`LayeredMaterial::with_thin_film`] gave it one:
    /// a port tabulates its [`FilmTable::tint`] at the table's nodes.
    #[must_use]
    pub fn thin_film(&self) -> Option<&FilmTable> {
        self.film.as_ref()
    }

    /// The precomputed data of the substrate.
    #[must_use]
    pub fn substrate_params(&self) -> SubstrateParams<S> {
        match &self.substrate {
            SubstrateData::Diffuse(albedo) => SubstrateParams::Diffuse(*albedo),
            SubstrateData::Conductor(m) => {
                let LobeFresnel::Conductor {
                    exposed, buried, ..
                } = m.fresnel
                else {
                    unreachable!("a metal substrate's Fresnel is a conductor's")
                };
                SubstrateParams::Conductor(MetalParams {
                    alpha: m.alpha,
                    exposed,
                    buried,
                    albedo_mean_exposed: *m.e_mean_exp.values(),
                    albedo_mean_buried: *m.e_mean_bur.values(),
                    mean_exposed: m.mean_exp,
                    albedo_exposed: *m.e_exp.values(),
                    albedo_buried: *m.e_bur.values(),
                    exit_tables: m.exit_tab.map(|pair| pair.map(|t| *t.values())),
                    escape_means: m.esc_mean,
                })
            }
        }
    }
}

impl<S: Spectrum> LayeredBsdf<'_, S> {
    /// The lobe [`LayeredBsdf::sample`] picks for `wo` and `u_lobe`: `Some(k)` with
    /// `k < specular_lobe_count()` for specular lobe `k` (top interface first), `Some(MAX_LAYERS + 1)`
    /// for the diffuse term, `None` where `sample` returns `None` before choosing (invalid `wo`,
    /// black BSDF). Lets a port check that it makes the same choices.
    #[must_use]
    pub fn lobe_choice(&self, wo: Vec3, u_lobe: f32) -> Option<usize> {
        let wo = unit(wo)?;
        let (p, total) = self.selection(wo, self.exits(wo.z));
        if !(total > 0.0) {
            return None;
        }
        let target = u_lobe.clamp(0.0, 1.0) * total;
        let mut acc = 0.0;
        for (k, v) in p[..self.lobes().len()].iter().enumerate() {
            acc += v;
            if target < acc {
                return Some(k);
            }
        }
        Some(MAX_LOBES)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::sampling::cosine_hemisphere;
    use crate::bsdf::{Layer, SpecularCoupling, Substrate};
    use crate::materials;
    use glam::Vec2;

    #[test]
    fn lobe_choice_is_the_lobe_sample_draws_from() {
        // Over a diffuse substrate the last bin is the cosine lobe: wherever lobe_choice says
        // "diffuse", sample must return exactly the cosine-weighted direction for u, and
        // elsewhere (a glossy lobe around the mirror direction) almost never.
        let layers: [Layer<Vec3>; 1] = [materials::atacamite().layer()];
        for coupling in [SpecularCoupling::DorseyHanrahan, SpecularCoupling::Physical] {
            let mat = LayeredMaterial::new(
                Substrate::Diffuse {
                    albedo: Vec3::splat(0.7),
                },
                &layers,
                coupling,
            )
            .unwrap();
            let bsdf = mat.at(&[5.0]);
            let wo = Vec3::new(0.4, 0.1, 0.9).normalize();
            let u = Vec2::new(0.3, 0.6);
            let (mut diffuse, mut specular) = (0, 0);
            for i in 0..1000 {
                let ul = (i as f32 + 0.5) / 1000.0;
                let s = bsdf.sample(wo, ul, u).unwrap();
                let cos_wi = cosine_hemisphere(u);
                match bsdf.lobe_choice(wo, ul) {
                    Some(k) if k == MAX_LOBES => {
                        assert_eq!(s.wi, cos_wi);
                        diffuse += 1;
                    }
                    Some(0) => {
                        assert!((s.wi - cos_wi).length() > 1e-3);
                        specular += 1;
                    }
                    other => panic!("one specular lobe expected, got {other:?}"),
                }
            }
            assert!(diffuse > 0 && specular > 0, "{diffuse} {specular}");
            // Choices are monotone in u_lobe: specular bins first, diffuse last.
            assert_eq!(bsdf.lobe_choice(wo, 0.0), Some(0));
            assert_eq!(bsdf.lobe_choice(wo, 1.0), Some(MAX_LOBES));
            assert_eq!(bsdf.lobe_choice(Vec3::new(0.0, 0.6, -0.8), 0.5), None);
        }
    }

    #[test]
    fn params_mirror_the_description() {
        let mat = LayeredMaterial::new(
            materials::copper().substrate(),
            &[materials::cuprite().layer()],
            SpecularCoupling::DorseyHanrahan,
        )
        .unwrap();
        let l = mat.layer_params(0).unwrap();
        assert_eq!(
            l.fresnel,
            FresnelParams::Dielectric {
                exposed: 1.965,
                buried: 1.965
            }
        );
        assert!((l.d_quarter - 0.55 / (4.0 * 1.965)).abs() < 1e-7);
        assert!(mat.layer_params(1).is_none());
        let SubstrateParams::Conductor(m) = mat.substrate_params() else {
            panic!("copper is a conductor")
        };
        assert_eq!(m.alpha, 0.15);
        // Outside Physical nothing is buried: both Fresnel forms are the metal against air.
        assert_eq!(m.exposed, m.buried);
    }

    #[test]
    fn escape_data_is_consistent_with_the_albedo_tables() {
        let mat = LayeredMaterial::new(
            materials::copper().substrate(),
            &[
                materials::cuprite().layer(),
                materials::brochantite().layer(),
            ],
            SpecularCoupling::Physical,
        )
        .unwrap();
        let l = mat.layer_params(0).unwrap();
        // The plain cosine mean of E_exposed is the layer's mean albedo; X = E - G <= E, and
        // the E_t-weighted means never exceed the plain ones (0 <= E_t <= 1).
        assert!((l.escape_means[1][0][0] - l.mean_exposed).abs() < 1e-6);
        assert!((l.escape_means[1][0][1] - l.mean_buried).abs() < 1e-6);
        for k in 0..4 {
            assert!(l.escape_means[1][1][k] <= l.escape_means[1][0][k] + 1e-6);
        }
        for (x, e) in l.exit_tables[1][0].iter().zip(&l.albedo_exposed) {
            assert!(*x <= *e + 1e-6 && *x >= 0.0, "{x} {e}");
        }
        // Nothing lies above the top layer.
        assert!(l.exit_tables[0].iter().flatten().all(|v| *v == 0.0));
        let SubstrateParams::Conductor(m) = mat.substrate_params() else {
            panic!("copper is a conductor")
        };
        for (i, e) in m.albedo_exposed.iter().enumerate() {
            assert!((e.element_sum() / 3.0 - m.albedo_mean_exposed[i]).abs() < 1e-6);
        }
        assert!(
            (m.escape_means[0][0][0] - m.mean_exposed)
                .abs()
                .max_element()
                < 1e-6
        );
    }
}
