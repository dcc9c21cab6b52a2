//! The BSDF at one shading point: the active specular lobes with their weights, the diffuse
//! term, and for the Physical coupling the top interface's transmission `x(μ)` and the buried
//! lobes' escape `S(μ)`; `eval`, `pdf` and `sample` over them.
//!
//! `sample` picks one lobe with probability proportional to an estimate of its albedo at `wo`
//! (`selection`), `pdf` is the exact mixture with the same probabilities (see "Sampling" in
//! the [module documentation](super)); `evaluate` shares the half vector, the exit factors and
//! each lobe's shape between the value and the density.

use core::f32::consts::FRAC_1_PI;
use core::fmt;
use core::mem::MaybeUninit;
use glam::{Vec2, Vec3};

use crate::math::F4;
use crate::spectrum::Spectrum;

use super::albedo::{locate, Table, ZERO_TABLE};
use super::lobes::{LobeFresnel, Shape};
use super::material::{LayeredMaterial, MetalData, SubstrateData};
use super::sampling;
use super::{BsdfSample, MAX_LAYERS, MAX_LOBES};
use crate::optics::film_table::FilmTable;

/// Where a lobe's albedo estimate comes from: two tables blended by `mix`.
#[derive(Clone, Copy, Debug)]
pub(super) struct AlbedoRef<'a> {
    pub(super) exposed: &'a Table<f32>,
    pub(super) buried: &'a Table<f32>,
    pub(super) mix: f32,
}

impl AlbedoRef<'_> {
    #[inline(always)]
    pub(super) fn at(&self, loc: (usize, f32)) -> f32 {
        if self.mix <= 0.0 {
            self.exposed.at(loc)
        } else if self.mix >= 1.0 {
            self.buried.at(loc)
        } else {
            let a = self.exposed.at(loc);
            a + self.mix * (self.buried.at(loc) - a)
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub(super) struct ActiveLobe<'a, S> {
    pub(super) shape: Shape,
    /// The material's Fresnel term (both forms), blended by `albedo.mix`.
    pub(super) fresnel: &'a LobeFresnel<S>,
    pub(super) weight: S,
    pub(super) weight_mean: f32,
    /// Multiplied by the top interface's transmission factors `x(μo) x(μi)` (Physical).
    pub(super) coupled: bool,
    pub(super) albedo: AlbedoRef<'a>,
}

/// The tables of a buried lobe's exit-weighted albedo `g(μ)` (scalar for dielectric
/// interfaces, interleaved per node; spectral for the metal): `[E_exp, E_bur, X_exp, X_bur]`.
#[derive(Clone, Copy, Debug)]
pub(super) enum EscapeTables<'a, S> {
    Scalar(&'a Table<[f32; 4]>),
    Spectral([&'a Table<S>; 4]),
}

/// A buried lobe's contribution `weight g(μ)` to `S(μ)`, the buried reflection that leaves
/// through the top interface; `g = Σ coef_k table_k(μ)` (Physical).
#[derive(Clone, Copy, Debug)]
pub(super) struct Escape<'a, S> {
    pub(super) weight: S,
    pub(super) coef: [f32; 4],
    pub(super) tables: EscapeTables<'a, S>,
}

/// The BSDF at one shading point. See the [module documentation](super).
///
/// The lobe and escape arrays are filled from the front by `push` and
/// `push_escape` and read only up to their counts, so the rest is left uninitialised:
/// `at()` builds one of these per shading point, and filling ~600 bytes of placeholders cost
/// it ~80 instructions.
pub struct LayeredBsdf<'a, S> {
    pub(super) material: &'a LayeredMaterial<S>,
    /// Initialised below `count`.
    lobes: [MaybeUninit<ActiveLobe<'a, S>>; MAX_LOBES],
    count: usize,
    /// The buried lobes' exit-weighted albedos, for `y(μ)` (Physical).
    /// At most one per buried interface and the metal: never the top interface.
    /// Initialised below `escape_count`.
    escapes: [MaybeUninit<Escape<'a, S>>; MAX_LAYERS],
    escape_count: usize,
    /// Diffuse coefficient: `f_d = y(μo) y(μi) diffuse`.
    pub(super) diffuse: S,
    /// The diffuse term's albedo at `wo` is `y(μo) diffuse_albedo`.
    pub(super) diffuse_albedo: S,
    /// Presence of the top interface in `x(μ) = 1 - exit_w E_t(μ)`; 0 outside Physical.
    pub(super) exit_w: f32,
    /// The top interface's albedo table `E_t`.
    pub(super) exit_table: &'a Table<f32>,
    /// The bottom layer as a thin film on the metal, where it is one.
    pub(super) film: Option<FilmPoint<'a, S>>,
}

/// A thin film on the metal at one shading point ([`LayeredMaterial::with_thin_film`]): the
/// BSDF is `(1 - c) f_layers + c F_metal tint D G / (4 μo μi)`, `c` the film's coherence.
#[derive(Clone, Copy, Debug)]
pub(super) struct FilmPoint<'a, S> {
    pub(super) table: &'a FilmTable,
    pub(super) nm: f32,
    pub(super) coherence: f32,
    /// The metal's lobe shape and its Fresnel term against air.
    pub(super) shape: Shape,
    pub(super) fresnel: &'a LobeFresnel<S>,
}

impl<S: Spectrum> Clone for LayeredBsdf<'_, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S: Spectrum> Copy for LayeredBsdf<'_, S> {}

impl<S: Spectrum> fmt::Debug for LayeredBsdf<'_, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LayeredBsdf")
            .field("material", &self.material)
            .field("lobes", &self.lobes())
            .field("escapes", &self.escapes())
            .field("diffuse", &self.diffuse)
            .field("diffuse_albedo", &self.diffuse_albedo)
            .field("exit_w", &self.exit_w)
            .field("exit_table", &self.exit_table)
            .field("film_nm", &self.film.map(|p| p.nm))
            .finish()
    }
}

/// Where the couplings write a shading point's lobes, escapes, exit and diffuse term: the
/// scalar [`LayeredBsdf`], or one lane of the lane-wise BSDF (`lanes.rs`). `slot` names the
/// lobe's interface (`0..MAX_LAYERS`, bottom first) or the metal (`MAX_LAYERS`); lobes and
/// escapes arrive top interface first, then down the stack, the metal last.
pub(super) trait Fill<'a, S: Spectrum> {
    /// The material being instantiated.
    fn material(&self) -> &'a LayeredMaterial<S>;
    /// Adds a lobe (dropped unless `weight_mean > 0`).
    fn push(&mut self, slot: usize, lobe: ActiveLobe<'a, S>);
    /// Adds a buried lobe's escape (dropped unless its weight's mean is `> 0`).
    fn push_escape(&mut self, slot: usize, e: Escape<'a, S>);
    /// The top interface is layer `t`, present by `w` (Physical).
    fn set_exit(&mut self, t: usize, w: f32);
    /// The diffuse coefficient and the diffuse term's albedo factor.
    fn set_diffuse(&mut self, diffuse: S, albedo: S);

    /// The metal's lobe with this weight, Fresnel blend, roughness and coupling.
    fn metal_lobe(
        &self,
        m: &'a MetalData<S>,
        weight: S,
        mix: f32,
        alpha: f32,
        coupled: bool,
    ) -> ActiveLobe<'a, S> {
        ActiveLobe {
            shape: Shape::Ggx(alpha),
            fresnel: &m.fresnel,
            weight,
            weight_mean: weight.mean(),
            coupled,
            albedo: AlbedoRef {
                exposed: &m.e_mean_exp,
                buried: &m.e_mean_bur,
                mix,
            },
        }
    }

    /// No layer present: the substrate alone, identical for every coupling model.
    fn bare_substrate(&mut self) {
        let mat = self.material();
        match &mat.substrate {
            SubstrateData::Diffuse(albedo) => {
                self.set_diffuse(albedo.scale(FRAC_1_PI), *albedo);
            }
            SubstrateData::Conductor(m) => {
                let lobe = self.metal_lobe(m, S::splat(1.0), 0.0, m.alpha, false);
                self.push(MAX_LAYERS, lobe);
            }
        }
    }

    /// The top interface's lobe, layer `t` present by `wt`.
    fn top_lobe(&mut self, t: usize, wt: f32) {
        let mat = self.material();
        let l = &mat.layers[t];
        self.push(
            t,
            ActiveLobe {
                shape: l.shape,
                fresnel: &l.fresnel,
                weight: S::splat(wt),
                weight_mean: wt,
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

impl<'a, S: Spectrum> Fill<'a, S> for LayeredBsdf<'a, S> {
    #[inline(always)]
    fn material(&self) -> &'a LayeredMaterial<S> {
        self.material
    }

    fn push(&mut self, _slot: usize, lobe: ActiveLobe<'a, S>) {
        if lobe.weight_mean > 0.0 && self.count < MAX_LOBES {
            self.lobes[self.count] = MaybeUninit::new(lobe);
            self.count += 1;
        }
    }

    fn push_escape(&mut self, _slot: usize, e: Escape<'a, S>) {
        if e.weight.mean() > 0.0 && self.escape_count < MAX_LAYERS {
            self.escapes[self.escape_count] = MaybeUninit::new(e);
            self.escape_count += 1;
        }
    }

    #[inline(always)]
    fn set_exit(&mut self, t: usize, w: f32) {
        self.exit_w = w;
        self.exit_table = &self.material.layers[t].e_exp;
    }

    #[inline(always)]
    fn set_diffuse(&mut self, diffuse: S, albedo: S) {
        self.diffuse = diffuse;
        self.diffuse_albedo = albedo;
    }
}

impl<'a, S: Spectrum> LayeredBsdf<'a, S> {
    /// A BSDF of `material` with no lobes, no escapes and no diffuse term, for `at()` to fill.
    #[inline(always)]
    pub(super) fn empty(material: &'a LayeredMaterial<S>) -> Self {
        LayeredBsdf {
            material,
            lobes: [MaybeUninit::uninit(); MAX_LOBES],
            count: 0,
            escapes: [MaybeUninit::uninit(); MAX_LAYERS],
            escape_count: 0,
            diffuse: S::zero(),
            diffuse_albedo: S::zero(),
            exit_w: 0.0,
            exit_table: &ZERO_TABLE,
            film: None,
        }
    }

    /// The bottom layer's thin film at this point, where the material has one
    /// ([`LayeredMaterial::with_thin_film`]) and it is still coherent: `(thickness_nm,
    /// coherence)`, the BSDF being `(1 - coherence) f_layers + coherence F_metal tint D G /
    /// (4 μo μi)`. `coherence` is [`FilmTable::coherence`] of the thickness times `1 - w` of
    /// every layer above (their optical presence), in `(0, 1]`; `None` where there is no film,
    /// it is 0 or at least [`FilmTable::max_thickness_nm`] thick, or hidden. Exporters that
    /// model the film themselves (glTF's `KHR_materials_iridescence`) read its weight here
    /// rather than recomputing it.
    #[inline]
    #[must_use]
    pub fn thin_film(&self) -> Option<(f32, f32)> {
        self.film.map(|p| (p.nm, p.coherence))
    }

    /// The active lobes (top interface first).
    #[inline(always)]
    pub(super) fn lobes(&self) -> &[ActiveLobe<'a, S>] {
        let n = self.count.min(MAX_LOBES);
        // SAFETY: `push` is the only writer; it initialises entry `count` before incrementing
        // `count`, so entries `..count` are initialised. `MaybeUninit<T>` has the layout of `T`.
        unsafe { core::slice::from_raw_parts(self.lobes.as_ptr().cast(), n) }
    }

    /// The escapes (Physical), in the order of their lobes.
    #[inline(always)]
    pub(super) fn escapes(&self) -> &[Escape<'a, S>] {
        let n = self.escape_count.min(MAX_LAYERS);
        // SAFETY: as in `lobes`, with `push_escape` the only writer.
        unsafe { core::slice::from_raw_parts(self.escapes.as_ptr().cast(), n) }
    }

    /// `x(μ) = 1 - w E_t(μ)`: the top interface's transmission factor (1 outside Physical).
    #[inline]
    pub(super) fn exit(&self, loc: (usize, f32)) -> f32 {
        if self.exit_w > 0.0 {
            1.0 - self.exit_w * self.exit_table.at(loc)
        } else {
            1.0
        }
    }

    /// `x(μ)` and `y(μ) = x(μ) (1 - S(μ))`: the share of light entering at `μ` that is neither
    /// reflected by the top lobe nor by a buried lobe, and so feeds the diffuse term (both 1
    /// outside Physical; `y = x` without buried lobes).
    #[inline(always)]
    pub(super) fn exits(&self, mu: f32) -> (f32, S) {
        if !(self.exit_w > 0.0) && self.escape_count == 0 {
            return (1.0, S::splat(1.0)); // outside Physical: no table to look up
        }
        // Every table shares its nodes: one `locate` for all lookups at this `μ`.
        let loc = locate(mu);
        let x = self.exit(loc);
        if self.escape_count == 0 {
            return (x, S::splat(x));
        }
        let mut s = S::zero();
        for e in self.escapes() {
            let g = match e.tables {
                EscapeTables::Scalar(t) => {
                    // All four tables in one register; summed in table order, as four scalar
                    // lookups would be (a zero coefficient adds an exact zero).
                    let (i, f) = loc;
                    let (a, b) = (F4::new(t.values()[i]), F4::new(t.values()[i + 1]));
                    let [v0, v1, v2, v3] = ((a + (b - a) * f) * F4::new(e.coef)).to_array();
                    S::splat(((v0 + v1) + v2) + v3)
                }
                EscapeTables::Spectral(t) => {
                    // Four channels per register, the tables one after the other.
                    let (i, f) = loc;
                    let mut g = S::zero();
                    let mut base = 0;
                    while base < S::CHANNELS {
                        let mut acc = F4::splat(0.0);
                        for (c, t) in e.coef.iter().zip(t) {
                            if *c != 0.0 {
                                let a = F4::load(&t.values()[i], base);
                                let b = F4::load(&t.values()[i + 1], base);
                                acc = acc + (a + (b - a) * f) * *c;
                            }
                        }
                        acc.store(&mut g, base);
                        base += 4;
                    }
                    g
                }
            };
            s = s.add(e.weight.mul(g));
        }
        (x, s.map(|v| x * (1.0 - v).max(0.0)))
    }

    /// Lobe-selection probabilities at `wo` (specular lobes, then diffuse), unnormalised, and
    /// their sum.
    #[inline(always)]
    pub(super) fn selection(&self, wo: Vec3, (xo, yo): (f32, S)) -> ([f32; MAX_LOBES + 1], f32) {
        let mut p = [0.0f32; MAX_LOBES + 1];
        let vd = yo.mul(self.diffuse_albedo).mean();
        if let [l] = self.lobes() {
            if certain(vd, l.weight_mean, l.coupled, xo) {
                p[0] = 1.0;
                return (p, 1.0);
            }
        }
        let loc = locate(wo.z);
        let mut total = 0.0;
        for (k, l) in self.lobes().iter().enumerate() {
            let e = l.albedo.at(loc);
            // A small floor keeps every active lobe sampleable even where its table is ~0.
            let v = l.weight_mean * (e.max(0.0) + 1e-4) * if l.coupled { xo } else { 1.0 };
            p[k] = v;
            total += v;
        }
        p[MAX_LOBES] = vd;
        (p, total + vd)
    }

    /// The value and/or density at `wi`, sharing the work; `probs` from [`Self::selection`].
    #[inline(always)]
    fn evaluate<const F: bool, const P: bool>(
        &self,
        wo: Vec3,
        wi: Vec3,
        (xo, yo): (f32, S),
        probs: &([f32; MAX_LOBES + 1], f32),
    ) -> (S, f32) {
        let h = (wo + wi).normalize_or(Vec3::Z);
        let cos_d = wo.dot(h);
        // A thin film hands the layers over only the share it is not coherent.
        let (film, keep) = match self.film {
            Some(p) if F => (Some(p), 1.0 - p.coherence),
            _ => (None, 1.0),
        };
        let (xi, yi) = if F && keep > 0.0 {
            self.exits(wi.z)
        } else {
            (1.0, S::splat(1.0))
        };
        let mut f = S::zero();
        let mut pdf = 0.0f32;
        // A fully coherent film leaves the layers nothing: `eval` skips them.
        let lobes = if !P && keep == 0.0 {
            &[][..]
        } else {
            self.lobes()
        };
        for (k, l) in lobes.iter().enumerate() {
            let (v, pk) = l.shape.eval_pdf(wo, wi, h);
            if F {
                let c = if l.coupled { xo * xi } else { 1.0 };
                f = f.add(
                    l.weight
                        .mul(l.fresnel.eval_mix(cos_d, l.albedo.mix))
                        .scale(v * c * keep),
                );
            }
            if P {
                pdf += probs.0[k] * pk;
            }
        }
        if F && keep > 0.0 {
            f = f.add(self.diffuse.mul(yo).mul(yi).scale(keep));
        }
        if F {
            if let Some(p) = film {
                let (v, _) = p.shape.eval_pdf(wo, wi, h);
                let tint = from_rgb::<S>(p.table.tint(p.nm, cos_d));
                f = f.add(
                    p.fresnel
                        .eval_mix(cos_d, 0.0)
                        .mul(tint)
                        .scale(v * p.coherence),
                );
            }
        }
        if P {
            pdf += probs.0[MAX_LOBES] * wi.z * FRAC_1_PI;
            pdf /= probs.1;
        }
        (f, pdf)
    }

    /// The BSDF value `f(wo, wi)` (no cosine factor). 0 unless both directions are strictly
    /// above the horizon and finite.
    ///
    /// Directions need not be unit length: `eval`, [`Self::pdf`] and [`Self::sample`]
    /// normalise them first, so scaling either by any `k > 0` changes nothing (up to rounding).
    #[inline]
    #[must_use]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> S {
        let (Some(wo), Some(wi)) = (unit(wo), unit(wi)) else {
            return S::zero();
        };
        // A fully coherent film needs none of the layers' factors.
        let xo = if self.film.is_some_and(|p| p.coherence >= 1.0) {
            (1.0, S::splat(1.0))
        } else {
            self.exits(wo.z)
        };
        self.evaluate::<true, false>(wo, wi, xo, &([0.0; MAX_LOBES + 1], 1.0))
            .0
    }

    /// The density (per solid angle) with which [`Self::sample`] draws `wi` given `wo`.
    /// 0 unless both directions are strictly above the horizon and finite.
    #[inline]
    #[must_use]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (Some(wo), Some(wi)) = (unit(wo), unit(wi)) else {
            return 0.0;
        };
        let xo = self.exits(wo.z);
        let probs = self.selection(wo, xo);
        if !(probs.1 > 0.0) {
            return 0.0;
        }
        self.evaluate::<false, true>(wo, wi, xo, &probs).1
    }

    /// Draws `wi` for `wo`: `u_lobe` in `[0, 1)` picks the lobe, `u` in `[0, 1)²` the direction.
    ///
    /// `None` when `wo` is not strictly above the horizon (or not finite), when the BSDF is
    /// black, or when the drawn direction falls below the horizon (that probability mass is
    /// simply missing from `pdf`). `wo` need not be unit length; the returned `wi` always is.
    #[inline]
    #[must_use]
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: Vec2) -> Option<BsdfSample<S>> {
        let wo = unit(wo)?;
        let xo = self.exits(wo.z);
        let probs = self.selection(wo, xo);
        if !(probs.1 > 0.0) {
            return None;
        }
        let target = u_lobe.clamp(0.0, 1.0) * probs.1;
        // The first lobe whose bin's upper end lies above the target, diffuse if none: found
        // with selects rather than an early exit, whose branch the lobe choice would make
        // unpredictable (the same running sums, so the same choice).
        let mut ends = [0.0f32; MAX_LOBES];
        let mut acc = 0.0;
        for (e, p) in ends.iter_mut().zip(&probs.0[..self.count]) {
            acc += *p;
            *e = acc;
        }
        let mut chosen = MAX_LOBES; // diffuse unless a specular lobe's bin holds the target
        for k in (0..self.count).rev() {
            chosen = if target < ends[k] { k } else { chosen };
        }
        let wi = if chosen < MAX_LOBES {
            self.lobes()[chosen].shape.sample(wo, u)
        } else {
            sampling::cosine_hemisphere(u)
        };
        // Samplers are unit only up to rounding; normalised, `f` and `pdf` are exactly what
        // `eval` and `pdf` give for the returned `wi`.
        let wi = unit(wi)?;
        let (f, pdf) = self.evaluate::<true, true>(wo, wi, xo, &probs);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(BsdfSample {
            wi,
            f,
            pdf,
            weight: f.scale(wi.z / pdf),
        })
    }

    /// The directional albedo at `wo` of the diffuse term alone: the light that entered the
    /// layers and came back out scattered, without any specular lobe (the gloss that a
    /// cross-polarised photograph, or an instrument's gloss trap, removes). Exactly the part
    /// of `∫ eval(wo, wi) cos θi dωi` that the diffuse term contributes; 0 unless `wo` is
    /// strictly above the horizon and finite.
    #[inline]
    #[must_use]
    pub fn diffuse_albedo(&self, wo: Vec3) -> S {
        let Some(wo) = unit(wo) else {
            return S::zero();
        };
        let keep = self.film.map_or(1.0, |p| 1.0 - p.coherence);
        if !(keep > 0.0) {
            return S::zero();
        }
        let (_, yo) = self.exits(wo.z);
        yo.mul(self.diffuse_albedo).scale(keep)
    }

    /// The number of active specular lobes at this point (top interface first).
    #[inline]
    #[must_use]
    pub fn specular_lobe_count(&self) -> usize {
        self.count
    }
}

/// An RGB value in a three-channel spectrum (`with_thin_film` admits only those).
#[inline(always)]
fn from_rgb<S: Spectrum>(v: Vec3) -> S {
    let mut s = S::splat(1.0);
    for c in 0..S::CHANNELS.min(3) {
        *s.channel_mut(c) = v[c];
    }
    s
}

/// Strictly above the horizon and finite.
#[inline(always)]
pub(super) fn valid(w: Vec3) -> bool {
    w.z > 0.0 && w.is_finite()
}

/// Whether the only lobe (selection weight `weight_mean` times its albedo, times `xo` where
/// `coupled`) is drawn for certain: there is no diffuse weight `vd` to draw instead, and the
/// lobe's own weight is positive. Then [`LayeredBsdf::sample`] needs no albedo lookup to choose,
/// and the density is the lobe's exactly (`p pdf / p` would round); a bare metal is the case.
#[inline(always)]
pub(super) fn certain(vd: f32, weight_mean: f32, coupled: bool, xo: f32) -> bool {
    vd == 0.0 && weight_mean > 0.0 && (!coupled || xo > 0.0)
}

/// `w` normalised, if it is strictly above the horizon and finite. Unit vectors (the common
/// case) pass through unchanged; others are first divided by their largest component, so that
/// neither tiny nor huge finite vectors underflow or overflow.
#[inline(always)]
pub(super) fn unit(w: Vec3) -> Option<Vec3> {
    if !valid(w) {
        return None;
    }
    let l2 = w.length_squared();
    if (l2 - 1.0).abs() <= 4.0 * f32::EPSILON {
        return Some(w);
    }
    let v = w / w.abs().max_element();
    let u = v.normalize();
    (u.z > 0.0).then_some(u)
}
