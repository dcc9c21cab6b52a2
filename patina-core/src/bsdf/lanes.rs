//! The layered BSDF over [`LANES`] shading points at once, for hosts that batch their hits
//! (wavefront CPU renderers, array APIs): [`LayeredMaterial::at_lanes`], then
//! [`LanesBsdf::eval`], [`LanesBsdf::pdf`] and [`LanesBsdf::sample`], structure of arrays in
//! and out ([`F32s`] per scalar, [`Vec3s`] per direction or RGB value).
//!
//! # Contract
//!
//! One batch is one [`LayeredMaterial`] in linear RGB (`LayeredMaterial<Vec3>`) with a
//! thickness per layer *per lane* and directions and random numbers per lane: a renderer sorts
//! its hits by material (it already knows the material of each hit) and fills the lanes of a
//! batch with hits of one material; a partial batch repeats any valid lane (or passes
//! directions below the horizon, which give 0 and `None` at no risk). Every lane gives what the
//! scalar calls give for its inputs — [`LayeredMaterial::at`] with that lane's thicknesses,
//! then [`LayeredBsdf::eval`], [`LayeredBsdf::pdf`], [`LayeredBsdf::sample`] — **bit for bit**
//! (the same IEEE operations in the same order; `tests/lanes.rs` checks it on random inputs
//! against the scalar path), so a host may mix the two freely and stays deterministic.
//!
//! # How
//!
//! The material is fixed for the batch, so every decision that depends only on it (the
//! coupling, the substrate, the number of layers, each interface's lobe kind and Fresnel form)
//! is taken once per batch instead of once per point. The points differ in which layers are
//! present, hence in their top interface and in which lobes are active: each lobe has a fixed
//! *slot* (its interface, bottom first, and the metal last) holding its weight, roughness and
//! Fresnel blend in every lane, zero where that lane does not have it; slots are visited in the
//! scalar order (top interface first, down the stack, the metal last) and an inactive slot
//! adds nothing, so sums and the lobe choice of `sample` come out exactly as in the scalar
//! BSDF. The Kubelka-Munk layers and the optical presences of `at_lanes` run across the lanes
//! (eight per register where the CPU has AVX2, chosen at run time, four elsewhere); the couplings run per lane through the very code of the scalar
//! [`LayeredMaterial::at`] (module [`super::coupling`]), writing into the slots. `eval`,
//! `pdf` and `sample` evaluate the half vector, the GGX lobes, the Fresnel terms and the sums
//! across the eight lanes (two SSE registers per value on x86-64), and so do `sample`'s GGX
//! and cosine draws; what stays per lane is table lookups (the albedo and escape tables at
//! each lane's cosine), Phong lobes (`powf`) and the lobe choice of `sample`.
//!
//! A thin film on the metal ([`LayeredMaterial::with_thin_film`]) is a per-lane thickness and
//! coherence: lanes without one have coherence 0 (so the layers keep all of `f`), and its term
//! is evaluated across the lanes with the tint looked up lane by lane.
//!
//! Nothing allocates; a [`LanesBsdf`] lives on the stack (a few KiB).

// Lane loops index several arrays by the same lane; an index reads better than zipped iterators.
#![allow(clippy::needless_range_loop)]

use core::f32::consts::FRAC_1_PI;
use glam::{Vec2, Vec3};

use crate::km::Optics;
use crate::lanes::Dir8;
use crate::lanes::OpticsLanes;
use crate::math::{exp_neg_wide, Wide, F4, F8, M8};
#[cfg(target_arch = "x86_64")]
use crate::math::{has_avx2, Avx8};
use crate::optics::film_table::FilmTable;
use crate::spectrum::Spectrum;

use super::albedo::locate;
use super::coupling::dh96::Classical;
use super::coupling::physical::Physical;
#[cfg(doc)]
use super::layered::LayeredBsdf;
use super::layered::{certain, unit, ActiveLobe, AlbedoRef, Escape, Fill};
use super::lobes::{LobeFresnel, Shape};
use super::material::{LayeredMaterial, SubstrateData};
use super::microfacet::{ggx_eval_pdf_lanes, ggx_sample_lanes};
use super::phong::{phong_eval_pdf, phong_sample};
use super::sampling::cosine_hemisphere_lanes;
use super::{BsdfSample, SpecularCoupling, MAX_LAYERS, MAX_LOBES};

pub use crate::lanes::{F32s, Vec3s, LANES};

/// What [`LanesBsdf::sample`] draws in every lane: where `valid[l]`, lane `l` holds the
/// [`BsdfSample`] that [`LayeredBsdf::sample`] returns; elsewhere (it returns `None`) zeros.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LanesSample {
    /// Whether the lane drew a direction.
    pub valid: [bool; LANES],
    /// The sampled incident directions (unit length where valid).
    pub wi: Vec3s,
    /// `eval(wo, wi)`.
    pub f: Vec3s,
    /// `pdf(wo, wi)` (solid angle), `> 0` where valid.
    pub pdf: F32s,
    /// `f cos θi / pdf`, the Monte Carlo weight.
    pub weight: Vec3s,
}

impl LanesSample {
    /// Lane `l` as the scalar API returns it.
    #[inline]
    #[must_use]
    pub fn lane(&self, l: usize) -> Option<BsdfSample<Vec3>> {
        self.valid[l].then(|| BsdfSample {
            wi: self.wi.get(l),
            f: self.f.get(l),
            pdf: self.pdf[l],
            weight: self.weight.get(l),
        })
    }
}

/// A lobe slot: one interface (or the metal) in every lane; `weight_mean` 0 where inactive.
#[derive(Clone, Copy, Debug)]
struct Slot {
    weight_mean: F32s,
    weight: Vec3s,
    /// GGX roughness or Phong exponent (the kind is the material's).
    param: F32s,
    /// The Fresnel and albedo blend towards the buried form.
    mix: F32s,
    coupled: [bool; LANES],
}

/// A buried lobe's escape (Physical) in every lane.
#[derive(Clone, Copy, Debug)]
struct EscapeSlot {
    active: [bool; LANES],
    weight: Vec3s,
    coef: [[f32; 4]; LANES],
}

const EMPTY_SLOT: Slot = Slot {
    weight_mean: [0.0; LANES],
    weight: Vec3s::ZERO,
    param: [0.0; LANES],
    mix: [0.0; LANES],
    coupled: [false; LANES],
};

const EMPTY_ESCAPE: EscapeSlot = EscapeSlot {
    active: [false; LANES],
    weight: Vec3s::ZERO,
    coef: [[0.0; 4]; LANES],
};

/// The lane-wise BSDF proper.
#[derive(Clone, Copy, Debug)]
struct Points<'a> {
    material: &'a LayeredMaterial<Vec3>,
    /// Slot `j < MAX_LAYERS` is interface `j`, slot `MAX_LAYERS` the metal.
    slots: [Slot; MAX_LOBES],
    escapes: [EscapeSlot; MAX_LOBES],
    /// The slots in scalar order (top interface first, the metal last), `order_len` of them.
    order: [usize; MAX_LOBES],
    order_len: usize,
    /// Bit `k`: slot `k` is active in some lane.
    used: u32,
    /// Escapes per lane.
    escape_count: [u8; LANES],
    /// The top layer per lane (read where `exit_w > 0` or there are escapes).
    top: [usize; LANES],
    exit_w: F32s,
    diffuse: Vec3s,
    diffuse_albedo: Vec3s,
    /// The thin film on the metal per lane (`LayeredBsdf`'s `film`): its thickness (nm) and
    /// coherence, 0 where the lane has none.
    film_nm: F32s,
    film_coherence: F32s,
    /// Whether some lane has a film.
    film: bool,
}

/// The BSDF at [`LANES`] shading points of one material. See the [module documentation](self).
#[derive(Clone, Copy, Debug)]
pub struct LanesBsdf<'a> {
    points: Points<'a>,
}

/// One lane of [`Points`] as the couplings' [`Fill`].
struct LaneFill<'b, 'a> {
    p: &'b mut Points<'a>,
    l: usize,
}

impl<'a> Fill<'a, Vec3> for LaneFill<'_, 'a> {
    #[inline(always)]
    fn material(&self) -> &'a LayeredMaterial<Vec3> {
        self.p.material
    }

    #[inline(always)]
    fn push(&mut self, slot: usize, lobe: ActiveLobe<'a, Vec3>) {
        if lobe.weight_mean > 0.0 {
            let (s, l) = (&mut self.p.slots[slot], self.l);
            s.weight_mean[l] = lobe.weight_mean;
            s.weight.set(l, lobe.weight);
            s.param[l] = match lobe.shape {
                Shape::Ggx(a) => a,
                Shape::Phong(e) => e,
            };
            s.mix[l] = lobe.albedo.mix;
            s.coupled[l] = lobe.coupled;
            self.p.used |= 1 << slot;
        }
    }

    #[inline(always)]
    fn push_escape(&mut self, slot: usize, e: Escape<'a, Vec3>) {
        if e.weight.mean() > 0.0 {
            let (s, l) = (&mut self.p.escapes[slot], self.l);
            s.active[l] = true;
            s.weight.set(l, e.weight);
            s.coef[l] = e.coef;
            self.p.escape_count[l] += 1;
        }
    }

    #[inline(always)]
    fn set_exit(&mut self, t: usize, w: f32) {
        self.p.exit_w[self.l] = w;
        self.p.top[self.l] = t;
    }

    #[inline(always)]
    fn set_diffuse(&mut self, diffuse: Vec3, albedo: Vec3) {
        self.p.diffuse.set(self.l, diffuse);
        self.p.diffuse_albedo.set(self.l, albedo);
    }
}

impl LayeredMaterial<Vec3> {
    /// The BSDF at [`LANES`] shading points: `thickness[i][l]` is layer `i`'s thickness (µm,
    /// **bottom first**) at lane `l`. Lane `l` is [`LayeredMaterial::at`] of
    /// `[thickness[0][l], thickness[1][l], ..]`, with the same rules (entries past the layers
    /// ignored; NaN, negative and infinite thicknesses taken as 0). See [`super::lanes`].
    #[must_use]
    pub fn at_lanes(&self, thickness: &[F32s; MAX_LAYERS]) -> LanesBsdf<'_> {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: this CPU runs AVX2 code.
            let points = unsafe { self.points_avx2(thickness) };
            return LanesBsdf { points };
        }
        LanesBsdf {
            points: self.points_with::<F4>(thickness),
        }
    }

    /// [`Self::points_with`] compiled for AVX2: the Kubelka-Munk layers and the presences
    /// eight lanes per register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn points_avx2(&self, thickness: &[F32s; MAX_LAYERS]) -> Points<'_> {
        self.points_with::<Avx8>(thickness)
    }

    /// The lane-wise BSDF of this material, `W::WIDTH` lanes per register.
    #[inline(always)]
    fn points_with<W: Wide>(&self, thickness: &[F32s; MAX_LAYERS]) -> Points<'_> {
        let count = self.count;
        // Thicknesses as `at` sanitises them, and bit `i` of `present[l]` is `d > 0`.
        let mut d = [[0.0f32; LANES]; MAX_LAYERS];
        let mut present = [0u32; LANES];
        for i in 0..count {
            for l in 0..LANES {
                let a = thickness[i][l];
                let keep = 0.0 < a && a < f32::INFINITY;
                d[i][l] = if keep { a } else { 0.0 };
                present[l] |= u32::from(keep) << i;
            }
        }
        // Presences `w = -(e^(-d/d_q) - 1)` and the layers' optics, across the lanes (the
        // operations of `presence` and `Km::optics`, lane by lane).
        let mut w = [[0.0f32; LANES]; MAX_LAYERS];
        let mut layer_optics = [OpticsLanes::default(); MAX_LAYERS];
        for i in 0..MAX_LAYERS {
            for h in 0..LANES / W::WIDTH {
                let di = W::load_lanes(&d[i], h);
                let (_, em1) = exp_neg_wide(di / W::splat(self.d_quarters[i]));
                (-em1).store_lanes(&mut w[i], h);
            }
            if i < count {
                layer_optics[i] = self.layers[i].km.optics_lanes_with::<W>(&d[i]);
            }
        }
        let mut p = Points {
            material: self,
            slots: [EMPTY_SLOT; MAX_LOBES],
            escapes: [EMPTY_ESCAPE; MAX_LOBES],
            order: [0; MAX_LOBES],
            order_len: 0,
            used: 0,
            escape_count: [0; LANES],
            top: [0; LANES],
            exit_w: [0.0; LANES],
            diffuse: Vec3s::ZERO,
            diffuse_albedo: Vec3s::ZERO,
            film_nm: [0.0; LANES],
            film_coherence: [0.0; LANES],
            film: false,
        };
        for j in (0..count).rev() {
            p.order[p.order_len] = j;
            p.order_len += 1;
        }
        if matches!(self.substrate, SubstrateData::Conductor(_)) {
            p.order[p.order_len] = MAX_LAYERS;
            p.order_len += 1;
        }
        let physical = self.coupling == SpecularCoupling::Physical;
        for l in 0..LANES {
            let mut fill = LaneFill { p: &mut p, l };
            if present[l] == 0 {
                fill.bare_substrate();
                continue;
            }
            let t = (u32::BITS - 1 - present[l].leading_zeros()) as usize;
            let wl: [f32; MAX_LAYERS] = core::array::from_fn(|i| w[i][l]);
            let mut optics = [Optics::<Vec3>::clear(); MAX_LAYERS];
            for (o, lo) in optics.iter_mut().zip(&layer_optics).take(t + 1) {
                *o = lo.get(l);
            }
            if physical {
                fill.physical(t, &wl, &optics);
            } else {
                fill.classical(t, &wl, &optics);
            }
            // The film as `at` sets it (the same operations).
            if let (Some(_), SubstrateData::Conductor(_)) = (&self.film, &self.substrate) {
                let nm = d[0][l] * 1000.0;
                let above: f32 = wl[1..=t].iter().map(|w| 1.0 - w).product();
                let coherence = FilmTable::coherence(nm) * above;
                if nm > 0.0 && nm < FilmTable::max_thickness_nm() && coherence > 0.0 {
                    p.film_nm[l] = nm;
                    p.film_coherence[l] = coherence;
                    p.film = true;
                }
            }
        }
        p
    }
}

impl<'a> Points<'a> {
    /// The slots in scalar order that some lane uses.
    #[inline(always)]
    fn used_slots(&self) -> impl Iterator<Item = usize> + '_ {
        self.order[..self.order_len]
            .iter()
            .copied()
            .filter(|&k| self.used & (1 << k) != 0)
    }

    /// Slot `k`'s lobe shape at lane `l`.
    #[inline(always)]
    fn shape(&self, k: usize, l: usize) -> Shape {
        let p = self.slots[k].param[l];
        if k < MAX_LAYERS {
            match self.material.layers[k].shape {
                Shape::Ggx(_) => Shape::Ggx(p),
                Shape::Phong(_) => Shape::Phong(p),
            }
        } else {
            Shape::Ggx(p)
        }
    }

    /// Slot `k`'s Fresnel term and albedo tables.
    #[inline(always)]
    fn fresnel(&self, k: usize) -> &'a LobeFresnel<Vec3> {
        if k < MAX_LAYERS {
            &self.material.layers[k].fresnel
        } else {
            match &self.material.substrate {
                SubstrateData::Conductor(m) => &m.fresnel,
                SubstrateData::Diffuse(_) => unreachable!("the metal slot needs a conductor"),
            }
        }
    }

    #[inline(always)]
    fn albedo(&self, k: usize, mix: f32) -> AlbedoRef<'a> {
        if k < MAX_LAYERS {
            let l = &self.material.layers[k];
            AlbedoRef {
                exposed: &l.e_exp,
                buried: &l.e_bur,
                mix,
            }
        } else {
            match &self.material.substrate {
                SubstrateData::Conductor(m) => AlbedoRef {
                    exposed: &m.e_mean_exp,
                    buried: &m.e_mean_bur,
                    mix,
                },
                SubstrateData::Diffuse(_) => unreachable!("the metal slot needs a conductor"),
            }
        }
    }

    /// `(x(μ), y(μ))` at lane `l`, as [`LayeredBsdf`]'s `exits`.
    #[inline(always)]
    fn exits(&self, l: usize, mu: f32) -> (f32, Vec3) {
        let exit_w = self.exit_w[l];
        let n_esc = self.escape_count[l];
        if !(exit_w > 0.0) && n_esc == 0 {
            return (1.0, Vec3::splat(1.0));
        }
        let loc = locate(mu);
        let x = if exit_w > 0.0 {
            1.0 - exit_w * self.material.layers[self.top[l]].e_exp.at(loc)
        } else {
            1.0
        };
        if n_esc == 0 {
            return (x, Vec3::splat(x));
        }
        let t = self.top[l];
        let (i, f) = loc;
        let mut s = <Vec3 as Spectrum>::zero();
        for k in self.order[..self.order_len].iter().copied() {
            let e = &self.escapes[k];
            if !e.active[l] {
                continue;
            }
            let coef = e.coef[l];
            let g = if k < MAX_LAYERS {
                let tab = self.material.layers[k].esc_tab[t].values();
                let (a, b) = (F4::new(tab[i]), F4::new(tab[i + 1]));
                let [v0, v1, v2, v3] = ((a + (b - a) * f) * F4::new(coef)).to_array();
                Vec3::splat(((v0 + v1) + v2) + v3)
            } else {
                let SubstrateData::Conductor(m) = &self.material.substrate else {
                    unreachable!("the metal slot needs a conductor")
                };
                let [xe, xb] = &m.exit_tab[t];
                let tabs = [&m.e_exp, &m.e_bur, xe, xb];
                let mut acc = F4::splat(0.0);
                for (c, t) in coef.iter().zip(tabs) {
                    if *c != 0.0 {
                        let a = F4::load(&t.values()[i], 0);
                        let b = F4::load(&t.values()[i + 1], 0);
                        acc = acc + (a + (b - a) * f) * *c;
                    }
                }
                let mut g = Vec3::ZERO;
                acc.store(&mut g, 0);
                g
            };
            s = Spectrum::add(s, Spectrum::mul(e.weight.get(l), g));
        }
        (x, Spectrum::map(s, |v| x * (1.0 - v).max(0.0)))
    }

    /// Lobe-selection weights at lane `l` by slot (diffuse last), and their sum.
    #[inline(always)]
    fn selection(&self, l: usize, wo: Vec3, (xo, yo): (f32, Vec3)) -> ([f32; MAX_LOBES + 1], f32) {
        let mut p = [0.0f32; MAX_LOBES + 1];
        let vd = Spectrum::mul(yo, self.diffuse_albedo.get(l)).mean();
        // The scalar BSDF's one-lobe case: the lane's only slot with a weight.
        let mut active = self
            .used_slots()
            .filter(|&k| self.slots[k].weight_mean[l] > 0.0);
        if let (Some(k), None) = (active.next(), active.next()) {
            let s = &self.slots[k];
            if certain(vd, s.weight_mean[l], s.coupled[l], xo) {
                p[k] = 1.0;
                return (p, 1.0);
            }
        }
        let loc = locate(wo.z);
        let mut total = 0.0;
        for k in self.used_slots() {
            let s = &self.slots[k];
            let wm = s.weight_mean[l];
            if wm > 0.0 {
                let e = self.albedo(k, s.mix[l]).at(loc);
                let v = wm * (e.max(0.0) + 1e-4) * if s.coupled[l] { xo } else { 1.0 };
                p[k] = v;
                total += v;
            }
        }
        p[MAX_LOBES] = vd;
        (p, total + vd)
    }

    /// Value and/or density at every lane, as [`LayeredBsdf`]'s `evaluate`, for
    /// unit `wo`, `wi` in the upper hemisphere (lanes that are not are the caller's to mask).
    /// The arithmetic runs across the lanes; only the lobes of a Phong interface are evaluated
    /// lane by lane (`powf` has no lane form).
    #[inline(always)]
    fn evaluate<const F: bool, const P: bool>(
        &self,
        wo: &Vec3s,
        wi: &Vec3s,
        (xo, yo): &(F32s, Vec3s),
        probs: &Selection,
    ) -> (Vec3s, F32s) {
        let (wo8, wi8) = (Dir8::load(wo), Dir8::load(wi));
        // `(wo + wi).normalize_or(Vec3::Z)` (glam: `self * (1 / length)` if that factor is
        // finite and positive), and `wo · h`, in glam's order of operations.
        let h = (wo8 + wi8).normalize_or_z();
        let cos_d = wo8.dot(h);
        // A thin film hands the layers over only the share `keep` it is not coherent (1 in
        // lanes without one; the film does not enter the density).
        let coherence = F8::load(&self.film_coherence);
        let keep = F8::splat(1.0) - coherence;
        let (mut xi, mut yi) = ([1.0f32; LANES], Vec3s::splat(Vec3::ONE));
        if F {
            for l in 0..LANES {
                if 1.0 - self.film_coherence[l] > 0.0 {
                    let (x, y) = self.exits(l, wi.z[l]);
                    xi[l] = x;
                    yi.set(l, y);
                }
            }
        }
        let coupling = F8::load(xo) * F8::load(&xi);
        let mut f = [F8::splat(0.0); 3];
        let mut pdf = F8::splat(0.0);
        for k in self.used_slots() {
            let s = &self.slots[k];
            let active = F8::load(&s.weight_mean).gt(F8::splat(0.0));
            let param = F8::load(&s.param);
            let (v, pk) = if k == MAX_LAYERS || self.is_ggx(k) {
                ggx_eval_pdf_lanes(wo8.z, wi8.z, h.z, param)
            } else {
                let mut v = [0.0f32; LANES];
                let mut pk = [0.0f32; LANES];
                for l in 0..LANES {
                    (v[l], pk[l]) = phong_eval_pdf(wo.get(l), wi.get(l), s.param[l]);
                }
                (F8::load(&v), F8::load(&pk))
            };
            if F {
                let c = M8::from_bools(&s.coupled).select(coupling, F8::splat(1.0));
                let fr = self.fresnel(k).eval_mix_lanes(cos_d, F8::load(&s.mix));
                let vck = v * c * keep;
                for (ch, f) in f.iter_mut().enumerate() {
                    let w = F8::load(s.weight.channel(ch));
                    *f = active.select(*f + w * fr[ch] * vck, *f);
                }
            }
            if P {
                pdf = active.select(pdf + F8::load(&probs.p[k]) * pk, pdf);
            }
        }
        let mut out = Vec3s::ZERO;
        if F {
            let kept = keep.gt(F8::splat(0.0));
            for (ch, f) in f.iter_mut().enumerate() {
                let d = F8::load(self.diffuse.channel(ch))
                    * F8::load(yo.channel(ch))
                    * F8::load(yi.channel(ch))
                    * keep;
                *f = kept.select(*f + d, *f);
            }
            if self.film {
                self.add_film(&wo8, &wi8, &h, cos_d, coherence, &mut f);
            }
            for (ch, f) in f.iter().enumerate() {
                *out.channel_mut(ch) = f.to_array();
            }
        }
        if P {
            let diffuse = F8::load(&probs.p[MAX_LOBES]) * wi8.z * FRAC_1_PI;
            pdf = (pdf + diffuse) / F8::load(&probs.total);
        }
        (out, pdf.to_array())
    }

    /// The thin film's term `c F_metal tint D G / (4 μo μi)` added to `f` in the lanes that
    /// have a film, as [`LayeredBsdf`]'s `evaluate` adds it (the tint looked up per lane).
    #[inline(always)]
    fn add_film(&self, wo: &Dir8, wi: &Dir8, h: &Dir8, cos_d: F8, coherence: F8, f: &mut [F8; 3]) {
        let (Some(table), SubstrateData::Conductor(m)) =
            (&self.material.film, &self.material.substrate)
        else {
            return;
        };
        let has = coherence.gt(F8::splat(0.0));
        let (v, _) = ggx_eval_pdf_lanes(wo.z, wi.z, h.z, F8::splat(m.alpha));
        let cos = cos_d.to_array();
        let tint = Vec3s::from_fn(|l| {
            if self.film_coherence[l] > 0.0 {
                table.tint(self.film_nm[l], cos[l])
            } else {
                Vec3::ONE
            }
        });
        let fr = m.fresnel.eval_mix_lanes(cos_d, F8::splat(0.0));
        let vc = v * coherence;
        for (ch, f) in f.iter_mut().enumerate() {
            let term = fr[ch] * F8::load(tint.channel(ch)) * vc;
            *f = has.select(*f + term, *f);
        }
    }

    /// Whether interface `k`'s lobe is GGX (else Phong).
    #[inline(always)]
    fn is_ggx(&self, k: usize) -> bool {
        matches!(self.material.layers[k].shape, Shape::Ggx(_))
    }

    /// `x(μo), y(μo)` of every lane.
    #[inline(always)]
    fn exits_out(&self, wo: &Vec3s) -> (F32s, Vec3s) {
        let mut out = ([1.0f32; LANES], Vec3s::ZERO);
        for l in 0..LANES {
            let (x, y) = self.exits(l, wo.z[l]);
            out.0[l] = x;
            out.1.set(l, y);
        }
        out
    }

    /// The lobe-selection weights of every lane.
    #[inline(always)]
    fn selections(&self, wo: &Vec3s, exits: &(F32s, Vec3s)) -> Selection {
        let mut out = Selection {
            p: [[0.0; LANES]; MAX_LOBES + 1],
            total: [0.0; LANES],
        };
        for l in 0..LANES {
            let (p, total) = self.selection(l, wo.get(l), (exits.0[l], exits.1.get(l)));
            for (o, p) in out.p.iter_mut().zip(p) {
                o[l] = p;
            }
            out.total[l] = total;
        }
        out
    }

    #[inline(always)]
    fn eval(&self, wo: &Vec3s, wi: &Vec3s) -> Vec3s {
        let (valid, wo, wi) = unit_pairs(wo, wi);
        let mut xo = self.exits_out(&wo);
        // A fully coherent film needs none of the layers' factors (as in `LayeredBsdf::eval`).
        for l in 0..LANES {
            if self.film_coherence[l] >= 1.0 {
                xo.0[l] = 1.0;
                xo.1.set(l, Vec3::ONE);
            }
        }
        let no_selection = Selection {
            p: [[0.0; LANES]; MAX_LOBES + 1],
            total: [1.0; LANES],
        };
        let (mut f, _) = self.evaluate::<true, false>(&wo, &wi, &xo, &no_selection);
        for l in (0..LANES).filter(|&l| !valid[l]) {
            f.set(l, Vec3::ZERO);
        }
        f
    }

    #[inline(always)]
    fn pdf(&self, wo: &Vec3s, wi: &Vec3s) -> F32s {
        let (valid, wo, wi) = unit_pairs(wo, wi);
        let xo = self.exits_out(&wo);
        let probs = self.selections(&wo, &xo);
        let (_, mut pdf) = self.evaluate::<false, true>(&wo, &wi, &xo, &probs);
        for l in 0..LANES {
            if !(valid[l] && probs.total[l] > 0.0) {
                pdf[l] = 0.0;
            }
        }
        pdf
    }

    #[inline(always)]
    fn sample(&self, wo: &Vec3s, u_lobe: &F32s, u: &[F32s; 2]) -> LanesSample {
        let mut valid = [false; LANES];
        let (mut wo_unit, mut wi) = (Vec3s::splat(Vec3::Z), Vec3s::splat(Vec3::Z));
        for l in 0..LANES {
            if let Some(w) = unit(wo.get(l)) {
                wo_unit.set(l, w);
                valid[l] = true;
            }
        }
        let xo = self.exits_out(&wo_unit);
        let mut probs = self.selections(&wo_unit, &xo);
        let mut draw = [Draw::Cosine; LANES];
        let mut alpha = [1.0f32; LANES];
        for l in 0..LANES {
            if !(valid[l] && probs.total[l] > 0.0) {
                valid[l] = false;
                continue;
            }
            let target = u_lobe[l].clamp(0.0, 1.0) * probs.total[l];
            // The scalar running sums with the inactive slots' exact zeros in between: the
            // same sums, so the same choice (a zero-width bin never holds the target).
            let mut acc = 0.0f32;
            let mut chosen = MAX_LOBES;
            for k in self.used_slots() {
                if self.slots[k].weight_mean[l] > 0.0 {
                    acc += probs.p[k][l];
                    if chosen == MAX_LOBES && target < acc {
                        chosen = k;
                    }
                }
            }
            draw[l] = if chosen == MAX_LOBES {
                Draw::Cosine
            } else {
                match self.shape(chosen, l) {
                    Shape::Ggx(a) => {
                        alpha[l] = a;
                        Draw::Ggx
                    }
                    Shape::Phong(e) => {
                        let uv = Vec2::new(u[0][l], u[1][l]);
                        wi.set(l, phong_sample(wo_unit.get(l), e, uv));
                        Draw::Phong
                    }
                }
            };
        }
        // Both samplers across the lanes (each lane keeps the one it chose); Phong's `powf`
        // has no lane form and was drawn above. A sampler no lane chose is skipped.
        let u8 = [F8::load(&u[0]), F8::load(&u[1])];
        let chose = |d: fn(&Draw) -> bool| draw.iter().zip(&valid).any(|(k, &v)| v && d(k));
        let ggx = if chose(|d| matches!(d, Draw::Ggx)) {
            ggx_sample_lanes(Dir8::load(&wo_unit), F8::load(&alpha), u8).to_vec3s()
        } else {
            Vec3s::ZERO
        };
        let cosine = if chose(|d| matches!(d, Draw::Cosine)) {
            cosine_hemisphere_lanes(u8).to_vec3s()
        } else {
            Vec3s::ZERO
        };
        for l in 0..LANES {
            if !valid[l] {
                continue;
            }
            let w = match draw[l] {
                Draw::Ggx => ggx.get(l),
                Draw::Cosine => cosine.get(l),
                Draw::Phong => wi.get(l),
            };
            match unit(w) {
                Some(w) => wi.set(l, w),
                None => valid[l] = false,
            }
        }
        // Lanes that drew nothing are evaluated at a harmless direction and masked below.
        for l in (0..LANES).filter(|&l| !valid[l]) {
            wo_unit.set(l, Vec3::Z);
            wi.set(l, Vec3::Z);
            probs.total[l] = 1.0;
        }
        let (f, pdf) = self.evaluate::<true, true>(&wo_unit, &wi, &xo, &probs);
        let mut out = LanesSample::default();
        for l in 0..LANES {
            let p = pdf[l];
            if valid[l] && p > 0.0 && p.is_finite() {
                let (wi, f) = (wi.get(l), f.get(l));
                out.valid[l] = true;
                out.wi.set(l, wi);
                out.f.set(l, f);
                out.pdf[l] = p;
                out.weight.set(l, Spectrum::scale(f, wi.z / p));
            }
        }
        out
    }
}

/// The sampler a lane of [`LanesBsdf::sample`] chose.
#[derive(Clone, Copy)]
enum Draw {
    Ggx,
    Phong,
    Cosine,
}

/// Lobe-selection weights of every lane by slot (diffuse last), and their sums.
struct Selection {
    p: [F32s; MAX_LOBES + 1],
    total: F32s,
}

/// `unit(wo)` and `unit(wi)` of every lane, and whether both exist; lanes where they do not
/// hold `+z`.
#[inline(always)]
fn unit_pairs(wo: &Vec3s, wi: &Vec3s) -> ([bool; LANES], Vec3s, Vec3s) {
    let mut valid = [false; LANES];
    let (mut a, mut b) = (Vec3s::splat(Vec3::Z), Vec3s::splat(Vec3::Z));
    for l in 0..LANES {
        if let (Some(o), Some(i)) = (unit(wo.get(l)), unit(wi.get(l))) {
            a.set(l, o);
            b.set(l, i);
            valid[l] = true;
        }
    }
    (valid, a, b)
}

impl LanesBsdf<'_> {
    /// `f(wo, wi)` per lane (no cosine factor), as [`LayeredBsdf::eval`].
    #[inline]
    #[must_use]
    pub fn eval(&self, wo: &Vec3s, wi: &Vec3s) -> Vec3s {
        self.points.eval(wo, wi)
    }

    /// The density of [`Self::sample`] per lane, as [`LayeredBsdf::pdf`].
    #[inline]
    #[must_use]
    pub fn pdf(&self, wo: &Vec3s, wi: &Vec3s) -> F32s {
        self.points.pdf(wo, wi)
    }

    /// Draws `wi` per lane, as [`LayeredBsdf::sample`]: `u_lobe` picks the lobe, `u[0]`,
    /// `u[1]` the direction.
    #[inline]
    #[must_use]
    pub fn sample(&self, wo: &Vec3s, u_lobe: &F32s, u: &[F32s; 2]) -> LanesSample {
        self.points.sample(wo, u_lobe, u)
    }
}
