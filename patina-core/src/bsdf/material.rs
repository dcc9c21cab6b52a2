//! The validated material: layers (bottom first), substrate and coupling, with every table
//! and thickness-independent scalar its BSDF needs, and the per-point instantiation
//! [`LayeredMaterial::at`].
//!
//! [`LayeredMaterial::new`] checks the description and tabulates each lobe's directional albedo
//! (`albedo.rs`), exposed (against air) and buried (against the layer above; Physical only),
//! with the cosine means and maxima the couplings use, and for the Physical coupling the
//! exit-weighted tables of every buried lobe under every possible top layer. `at` then needs
//! only the thicknesses: each layer's optical presence and Kubelka-Munk optics, handed to the
//! coupling (module `coupling`), which fills in the [`LayeredBsdf`].

use crate::km::{Km, Optics};
use crate::math::F4;
use crate::optics::film_table::FilmTable;
use crate::spectrum::Spectrum;

use super::albedo::{integrate, Table};
use super::coupling::dh96::Classical;
use super::coupling::physical::Physical;
use super::fresnel;
use super::layered::{Fill, FilmPoint, LayeredBsdf};
use super::lobes::{LobeFresnel, Shape};
use super::microfacet::ALPHA_MIN;
use super::phong::PHONG_MAX;
use super::{
    BsdfError, Fresnel, Layer, Lobe, SpecularCoupling, Substrate, MAX_LAYERS,
    PRESENCE_WAVELENGTH_UM,
};

/// Per-layer data precomputed by [`LayeredMaterial::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct LayerData<S> {
    pub(super) km: Km<S>,
    pub(super) shape: Shape,
    /// Fresnel against air; `mix` 0.
    pub(super) fresnel: LobeFresnel<S>,
    /// Index of refraction (from `ior`, or from `f0`).
    pub(super) ior: f32,
    /// Quarter-wave thickness, µm.
    pub(super) d_quarter: f32,
    pub(super) e_exp: Table<f32>,
    pub(super) e_bur: Table<f32>,
    pub(super) mean_exp: f32,
    pub(super) mean_bur: f32,
    pub(super) max_exp: f32,
    pub(super) max_bur: f32,
    /// Internal diffuse reflectance of this interface when it is the top one.
    pub(super) k2: f32,
    /// For a top layer `t` above this one: max over μ of `E - G_t`, exposed and buried.
    pub(super) exit_max: [[f32; 2]; MAX_LAYERS],
    /// For a top layer `t` above this one, per node: `[E_exp, E_bur, X_exp, X_bur]`, with
    /// `X = E - G_t` the exit-weighted albedo (the part of the lobe's reflection that leaves
    /// through the top interface). Interleaved so that `S(μ)` interpolates all four in one SIMD
    /// register.
    pub(super) esc_tab: [Table<[f32; 4]>; MAX_LAYERS],
    /// For a top layer `t`: cosine means of `[E_exp, E_bur, X_exp, X_bur]` (`X = E - G_t`),
    /// plain (`[0]`) and weighted by the top's `E_t` (`[1]`).
    pub(super) esc_mean: [[[f32; 4]; 2]; MAX_LAYERS],
}

/// Substrate data precomputed by [`LayeredMaterial::new`].
// Kept by value: `no_std` without `alloc` has no box, and a material is built once.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum SubstrateData<S> {
    Diffuse(S),
    Conductor(MetalData<S>),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct MetalData<S> {
    pub(super) alpha: f32,
    pub(super) fresnel: LobeFresnel<S>,
    pub(super) e_mean_exp: Table<f32>,
    pub(super) e_mean_bur: Table<f32>,
    pub(super) mean_exp: S,
    /// Spectral albedo tables, exposed and buried (as `LayerData::e_exp`, `e_bur`).
    pub(super) e_exp: Table<S>,
    pub(super) e_bur: Table<S>,
    /// As `LayerData::exit_tab`.
    pub(super) exit_tab: [[Table<S>; 2]; MAX_LAYERS],
    /// As `LayerData::esc_mean`.
    pub(super) esc_mean: [[[S; 4]; 2]; MAX_LAYERS],
}

/// A validated layered material: layers (bottom first), substrate and coupling, with the
/// albedo tables its BSDF needs. Build once per material; instantiate per shading point with
/// [`LayeredMaterial::at`].
#[derive(Clone, Debug, PartialEq)]
pub struct LayeredMaterial<S> {
    pub(super) coupling: SpecularCoupling,
    /// Each layer's quarter-wave thickness `d_q` (1 past the last layer), for one SIMD
    /// evaluation of the presences.
    pub(super) d_quarters: [f32; MAX_LAYERS],
    pub(super) count: usize,
    pub(super) layers: [LayerData<S>; MAX_LAYERS],
    pub(super) substrate: SubstrateData<S>,
    /// The bottom layer's thin-film interference ([`LayeredMaterial::with_thin_film`]).
    pub(super) film: Option<FilmTable>,
}

fn param(
    layer: Option<usize>,
    field: &'static str,
    channel: usize,
    value: f32,
    ok: bool,
    expected: &'static str,
) -> Result<(), BsdfError> {
    if ok {
        Ok(())
    } else {
        Err(BsdfError::Parameter {
            layer,
            field,
            channel,
            value,
            expected,
        })
    }
}

fn check_lobe(layer: Option<usize>, lobe: Lobe) -> Result<Shape, BsdfError> {
    match lobe {
        Lobe::Ggx { alpha } => {
            param(
                layer,
                "alpha",
                0,
                alpha,
                (0.0..=1.0).contains(&alpha),
                "0 <= alpha <= 1",
            )?;
            Ok(Shape::Ggx(alpha.max(ALPHA_MIN)))
        }
        Lobe::Phong { exponent } => {
            param(
                layer,
                "exponent",
                0,
                exponent,
                (0.0..=PHONG_MAX).contains(&exponent),
                "0 <= exponent <= 1e6",
            )?;
            Ok(Shape::Phong(exponent))
        }
    }
}

/// The optical presence `w = 1 - exp(-d / d_q)` of every layer (module docs of `bsdf`), all
/// four in one SIMD evaluation of [`F4::exp_neg`]: its `e^(-x) - 1` is within 3e-7 of the
/// exact value, relative (tested against `f64` in `math.rs` and below), where `libm::expm1f`
/// per layer cost four calls. `d = 0` gives exactly 0.
#[inline]
fn presence(d: &[f32; MAX_LAYERS], d_quarter: &[f32; MAX_LAYERS]) -> [f32; MAX_LAYERS] {
    let (_, em1) = (F4::new(*d) / F4::new(*d_quarter)).exp_neg();
    (-em1).to_array()
}

/// Relative index of a buried interface, folded to `>= 1` (see the module docs).
fn relative(n_below: f32, n_above: f32) -> f32 {
    let r = n_below / n_above;
    if r < 1.0 {
        1.0 / r
    } else {
        r
    }
}

impl<S: Spectrum> LayeredMaterial<S> {
    /// Validates the description and tabulates the lobes' albedos.
    ///
    /// `layers` are listed bottom first. Errors name the layer (or substrate), the field, the
    /// channel and the value.
    pub fn new(
        substrate: Substrate<S>,
        layers: &[Layer<S>],
        coupling: SpecularCoupling,
    ) -> Result<Self, BsdfError> {
        if layers.len() > MAX_LAYERS {
            return Err(BsdfError::TooManyLayers {
                count: layers.len(),
            });
        }
        let count = layers.len();
        let physical = coupling == SpecularCoupling::Physical;
        let mut shapes = [Shape::Ggx(1.0); MAX_LAYERS];
        let mut iors = [1.0f32; MAX_LAYERS];
        let mut exposed = [LobeFresnel::Schlick {
            exposed: 0.0,
            buried: 0.0,
            mix: 0.0,
        }; MAX_LAYERS];
        for (i, l) in layers.iter().enumerate() {
            Km::new(l.km.k(), l.km.s()).map_err(|error| BsdfError::Km { layer: i, error })?;
            shapes[i] = check_lobe(Some(i), l.interface.lobe)?;
            let (ior, fr) = match l.interface.fresnel {
                Fresnel::Dielectric { ior } => {
                    param(
                        Some(i),
                        "ior",
                        0,
                        ior,
                        (1.0..=100.0).contains(&ior),
                        "1 <= ior <= 100",
                    )?;
                    (
                        ior,
                        LobeFresnel::Dielectric {
                            exposed: ior,
                            buried: ior,
                            mix: 0.0,
                        },
                    )
                }
                Fresnel::Schlick { f0 } => {
                    param(
                        Some(i),
                        "f0",
                        0,
                        f0,
                        (0.0..1.0).contains(&f0),
                        "0 <= f0 < 1",
                    )?;
                    (
                        fresnel::f0_to_ior(f0),
                        LobeFresnel::Schlick {
                            exposed: f0,
                            buried: f0,
                            mix: 0.0,
                        },
                    )
                }
            };
            iors[i] = ior;
            exposed[i] = fr;
        }
        // Buried forms: relative to the layer above (Physical only; the classical models keep
        // each interface against air).
        let mut buried = exposed;
        if physical {
            for i in 0..count.saturating_sub(1) {
                let rel = relative(iors[i], iors[i + 1]);
                buried[i] = match exposed[i] {
                    LobeFresnel::Dielectric { exposed, .. } => LobeFresnel::Dielectric {
                        exposed,
                        buried: rel,
                        mix: 0.0,
                    },
                    LobeFresnel::Schlick { exposed, .. } => LobeFresnel::Schlick {
                        exposed,
                        buried: fresnel::ior_to_f0(rel),
                        mix: 0.0,
                    },
                    c => c,
                };
            }
        }
        let substrate_checked = match substrate {
            Substrate::Diffuse { albedo } => {
                for c in 0..S::CHANNELS {
                    let v = albedo.channel(c);
                    param(
                        None,
                        "albedo",
                        c,
                        v,
                        (0.0..=1.0).contains(&v),
                        "0 <= albedo <= 1",
                    )?;
                }
                None
            }
            Substrate::Conductor { eta, k, alpha } => {
                for c in 0..S::CHANNELS {
                    let (n, kk) = (eta.channel(c), k.channel(c));
                    param(
                        None,
                        "eta",
                        c,
                        n,
                        n.is_finite() && n > 0.0 && n <= 100.0,
                        "0 < eta <= 100",
                    )?;
                    param(
                        None,
                        "k",
                        c,
                        kk,
                        kk.is_finite() && (0.0..=100.0).contains(&kk),
                        "0 <= k <= 100",
                    )?;
                }
                let Shape::Ggx(a) = check_lobe(None, Lobe::Ggx { alpha })? else {
                    unreachable!("check_lobe returns the shape it is given")
                };
                Some((eta, k, a))
            }
        };

        // Albedo tables, top layer first so that every layer's exposed table exists before the
        // layers below it need it as an exit weight.
        let mut data: [LayerData<S>; MAX_LAYERS] = core::array::from_fn(|i| LayerData {
            km: Km::new_unchecked(S::zero(), S::zero()),
            shape: shapes[i],
            fresnel: exposed[i],
            ior: iors[i],
            d_quarter: PRESENCE_WAVELENGTH_UM / (4.0 * iors[i]),
            e_exp: Table::zero(),
            e_bur: Table::zero(),
            mean_exp: 0.0,
            mean_bur: 0.0,
            max_exp: 0.0,
            max_bur: 0.0,
            k2: 0.0,
            exit_max: [[0.0; 2]; MAX_LAYERS],
            esc_tab: [Table::zero(); MAX_LAYERS],
            esc_mean: [[[0.0; 4]; 2]; MAX_LAYERS],
        });
        for j in (0..count).rev() {
            data[j].km = layers[j].km;
            let above: [&Table<f32>; MAX_LAYERS] =
                core::array::from_fn(|t| &data[t.max(j + 1).min(count - 1)].e_exp);
            let weights = if physical {
                &above[j + 1..count]
            } else {
                &above[..0]
            };
            let scalar = |f: LobeFresnel<S>| {
                f.to_scalar()
                    .expect("layer interfaces are dielectric or Schlick")
            };
            let (e_exp, g_exp) = integrate(shapes[j], &scalar(exposed[j]), weights);
            let (e_bur, g_bur) = if physical && j + 1 < count {
                integrate(shapes[j], &scalar(buried[j].with_mix(1.0)), weights)
            } else {
                (e_exp, g_exp)
            };
            let mut exit_max = [[0.0f32; 2]; MAX_LAYERS];
            let mut esc_tab = [Table::zero(); MAX_LAYERS];
            let mut esc_mean = [[[0.0f32; 4]; 2]; MAX_LAYERS];
            for t in j + 1..count {
                let g = t - (j + 1);
                let (xe, xb) = (e_exp.minus(&g_exp[g]), e_bur.minus(&g_bur[g]));
                exit_max[t] = [xe.max(), xb.max()];
                let tabs = [&e_exp, &e_bur, &xe, &xb];
                let top = &data[t].e_exp;
                esc_mean[t] = [
                    tabs.map(|x| x.cos_mean()),
                    tabs.map(|x| x.cos_mean_weighted(top)),
                ];
                esc_tab[t] = Table::from_fn(|i| tabs.map(|x| x.values()[i]));
            }
            let d = &mut data[j];
            // `buried[j]` carries both forms (it equals `exposed[j]` where nothing is buried).
            d.fresnel = buried[j];
            d.e_exp = e_exp;
            d.e_bur = e_bur;
            d.mean_exp = e_exp.cos_mean();
            d.mean_bur = e_bur.cos_mean();
            d.max_exp = e_exp.max();
            d.max_bur = e_bur.max();
            d.k2 = (1.0 - (1.0 - d.mean_exp) / (d.ior * d.ior)).clamp(0.0, 0.999);
            d.exit_max = exit_max;
            d.esc_tab = esc_tab;
            d.esc_mean = esc_mean;
        }

        let substrate = match substrate_checked {
            None => match substrate {
                Substrate::Diffuse { albedo } => SubstrateData::Diffuse(albedo),
                Substrate::Conductor { .. } => unreachable!("conductors were checked above"),
            },
            Some((eta, k, alpha)) => {
                let n0 = if physical && count > 0 { iors[0] } else { 1.0 };
                let fr = LobeFresnel::Conductor {
                    exposed: fresnel::ConductorTerms::new(eta, k),
                    buried: fresnel::ConductorTerms::new(eta.scale(1.0 / n0), k.scale(1.0 / n0)),
                    mix: 0.0,
                };
                let shape = Shape::Ggx(alpha);
                let above: [&Table<f32>; MAX_LAYERS] =
                    core::array::from_fn(|t| &data[t.min(count.max(1) - 1)].e_exp);
                let weights = if physical {
                    &above[..count]
                } else {
                    &above[..0]
                };
                let (e_exp, g_exp) = integrate(shape, &fr, weights);
                let (e_bur, g_bur) = if physical && count > 0 {
                    integrate(shape, &fr.with_mix(1.0), weights)
                } else {
                    (e_exp, g_exp)
                };
                let mut exit_tab = [[Table::zero(); 2]; MAX_LAYERS];
                let mut esc_mean = [[[S::zero(); 4]; 2]; MAX_LAYERS];
                for t in 0..count {
                    let (xe, xb) = (e_exp.minus(&g_exp[t]), e_bur.minus(&g_bur[t]));
                    let tabs = [&e_exp, &e_bur, &xe, &xb];
                    let top = &data[t].e_exp;
                    esc_mean[t] = [
                        tabs.map(|x| x.cos_mean()),
                        tabs.map(|x| x.cos_mean_weighted(top)),
                    ];
                    exit_tab[t] = [xe, xb];
                }
                SubstrateData::Conductor(MetalData {
                    alpha,
                    fresnel: fr,
                    e_mean_exp: e_exp.channel_mean(),
                    e_mean_bur: e_bur.channel_mean(),
                    mean_exp: e_exp.cos_mean(),
                    e_exp,
                    e_bur,
                    exit_tab,
                    esc_mean,
                })
            }
        };
        Ok(LayeredMaterial {
            coupling,
            d_quarters: core::array::from_fn(|i| if i < count { data[i].d_quarter } else { 1.0 }),
            count,
            layers: data,
            substrate,
            film: None,
        })
    }

    /// The same material with the interference colours of its bottom layer as a thin film
    /// on the metal: `film` is that pair's table ([`FilmTable::new`], e.g. Cu₂O on copper).
    ///
    /// Where the bottom layer is thinner than [`FilmTable::max_thickness_nm`], the BSDF is
    /// `(1 - c) f + c F_metal tint D G / (4 μo μi)`: `f` the layered BSDF, `c` the film's
    /// [`FilmTable::coherence`] (1 up to 150 nm, 0 from 300 nm) times `1 - w` of every layer
    /// above it (`w` its optical presence, module docs of [`crate::bsdf`]: a sub-nanometre
    /// crust leaves the film as it is, a quarter-wave one hides it), and the second term the metal's own microfacet lobe with its Fresnel
    /// factor tinted by the film ([`FilmTable::tint`], at `wo · h`). The tint depends only on
    /// the thickness and on `wo · h = wi · h`, so the BSDF stays reciprocal; `pdf` and
    /// `sample`'s directions are unchanged (the metal's lobe is among the sampled ones, and
    /// every lobe covers the hemisphere) and `sample` returns the same value as `eval`. At zero
    /// thickness, and from the end of the table on, the material is exactly the one without a
    /// film; as the film thickens its roughness averages the interference out before `c`
    /// hands it to the layers.
    ///
    /// # Errors
    ///
    /// [`BsdfError::Parameter`] (field `thin_film`) unless the material has a layer, a
    /// conductor substrate and three channels (RGB: the table is linear sRGB; spectral hosts
    /// compute the film per band with [`crate::optics::thin_film`]).
    pub fn with_thin_film(mut self, film: FilmTable) -> Result<Self, BsdfError> {
        let conductor = matches!(self.substrate, SubstrateData::Conductor(_));
        param(
            Some(0),
            "thin_film",
            0,
            S::CHANNELS as f32,
            self.count > 0 && conductor && S::CHANNELS == 3,
            "a layer over a conductor, in three (RGB) channels",
        )?;
        self.film = Some(film);
        Ok(self)
    }

    /// The same material without its thin film: the BSDF the layers alone give, which is
    /// what the film term of [`LayeredMaterial::with_thin_film`] is mixed with. Exporters that
    /// model the film separately fit their base material to it, so that the film is not
    /// counted twice. A material without a film is returned unchanged.
    #[must_use]
    pub fn without_thin_film(mut self) -> Self {
        self.film = None;
        self
    }

    /// Whether [`LayeredMaterial::with_thin_film`] gave the bottom layer a film.
    #[inline]
    #[must_use]
    pub fn has_thin_film(&self) -> bool {
        self.film.is_some()
    }

    /// Number of layers.
    #[inline]
    #[must_use]
    pub fn layer_count(&self) -> usize {
        self.count
    }

    /// The coupling model.
    #[inline]
    #[must_use]
    pub fn coupling(&self) -> SpecularCoupling {
        self.coupling
    }

    /// The BSDF at one shading point, from each layer's thickness in µm, **bottom first**.
    ///
    /// Cheap (a few KM layers, no allocation, no tables). Missing entries count as 0, extra
    /// entries are ignored, and NaN, negative or infinite thicknesses are treated as 0
    /// (map data may contain them; the renderer should not crash on it).
    #[must_use]
    pub fn at(&self, thickness: &[f32]) -> LayeredBsdf<'_, S> {
        // All four thicknesses in one register: entries past the layers (or missing) are 0,
        // and so are NaN, negative and infinite ones; bit `i` of `present` is `d[i] > 0`.
        let raw: [f32; MAX_LAYERS] = core::array::from_fn(|i| {
            if i < self.count {
                thickness.get(i).copied().unwrap_or(0.0)
            } else {
                0.0
            }
        });
        let (d, present) = F4::new(raw).positive_finite_or_zero();
        let d = d.to_array();
        // The topmost layer with `d > 0`.
        let top = (present != 0).then(|| (u32::BITS - 1 - present.leading_zeros()) as usize);
        let mut bsdf = LayeredBsdf::empty(self);
        match top {
            None => bsdf.bare_substrate(),
            Some(t) => {
                let w = presence(&d, &self.d_quarters);
                let mut optics = [Optics::<S>::clear(); MAX_LAYERS];
                for i in 0..=t {
                    let l = &self.layers[i];
                    optics[i] = l.km.optics(d[i]);
                }
                if self.coupling == SpecularCoupling::Physical {
                    bsdf.physical(t, &w, &optics);
                } else {
                    bsdf.classical(t, &w, &optics);
                }
                if let (Some(table), SubstrateData::Conductor(m)) = (&self.film, &self.substrate) {
                    let nm = d[0] * 1000.0;
                    // Layers above the film hide it as they become optically present: a
                    // sub-nanometre crust changes nothing, a quarter-wave one takes over.
                    let above: f32 = w[1..=t].iter().map(|w| 1.0 - w).product();
                    let coherence = FilmTable::coherence(nm) * above;
                    if nm > 0.0 && nm < FilmTable::max_thickness_nm() && coherence > 0.0 {
                        bsdf.film = Some(FilmPoint {
                            table,
                            nm,
                            coherence,
                            shape: Shape::Ggx(m.alpha),
                            fresnel: &m.fresnel,
                        });
                    }
                }
            }
        }
        bsdf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presence_matches_f64_and_vanishes_at_zero() {
        let dq = [0.0466, 0.0859, 0.1, 0.1375];
        let mut d = 0.0f32;
        while d < 60.0 {
            let w = presence(&[d, 0.5 * d, 0.0, 3.0 * d], &dq);
            for (k, dk) in [d, 0.5 * d, 0.0, 3.0 * d].into_iter().enumerate() {
                let exact = -(-(dk as f64) / dq[k] as f64).exp_m1();
                assert!(
                    ((w[k] as f64) - exact).abs() <= 3e-7 * exact + 1e-30,
                    "d {dk} d_q {}: {} vs {exact}",
                    dq[k],
                    w[k]
                );
            }
            assert_eq!(w[2], 0.0);
            d = if d < 1e-3 { d + 1e-5 } else { d * 1.01 };
        }
    }
}
