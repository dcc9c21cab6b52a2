//! The energy-conserving coupling ([`SpecularCoupling::Physical`], new here), by construction:
//!
//! ```text
//! f = f_t(wo, wi)                                                       top interface
//!   + x(μo) x(μi) Σ_i T_i² f_i(wo, wi)                                  buried lobes, metal
//!   + y(μo) y(μi) D' / (π N)                                            diffuse
//! x(μ) = 1 - E_t(μ)
//! S(μ) = Σ_i T_i² g_i(μ),   g_i(μ) = ∫ x(μi) f_i(wo, wi) cos θi dωi     buried escape
//! y(μ) = x(μ) (1 - S(μ)),   N = 2 ∫ y(μ) μ dμ
//! ```
//!
//! `E_t(μ)` is the top lobe's directional albedo (tabulated), `Ē_t = 2∫E_t μ dμ`; `g_i` is the
//! part of buried lobe `i`'s albedo that leaves through the top interface (tabulated as
//! `E_i - G_i`, `G_i = ∫ E_t(μi) f_i cos θi dωi`). This generalises the coupling of Kelemen &
//! Szirmay-Kalos 2001 from one specular layer to the top lobe plus the buried ones: of the light
//! arriving at `μo`, `E_t(μo)` is reflected by the top lobe and `x(μo) S(μo)` by the buried
//! lobes (their BSDF terms integrate to exactly that), so `1 - E_t - x S = y(μo)` is what is
//! left for the diffuse term, whose albedo is exactly `y(μo) D'` because `∫ y(μi) cos θi dωi =
//! π N`. `N` is computed in closed form from cosine means of the tables and of their products
//! with `E_t`, exact for the interpolated tables the BSDF evaluates. Inside, the stack is folded
//! bottom-up (docs/reference.md §2) with each buried interface as a partial mirror (`r_i`,
//! `t = 1 - r_i`) and the metal as substrate, as in Weidlich & Wilkie 2007 ("Arbitrarily
//! layered micro-facet surfaces"), who attenuate each buried layer by the round trip through
//! those above. `T_i` is the product of the KM transmittances of the layers above lobe `i` and
//! `1 - r` of the buried interfaces above it. Buried interfaces use Fresnel at their index
//! relative to the layer above (blended with the exposed value by that layer's presence); the
//! metal's complex index is divided by the index of layer 0 the same way.
//!
//! The energy bound. Let `c_i >= g_i(μ)` for every `μ` (a tabulated maximum) and
//! `r_i = max(Ē_i, c_i)`. Specular light reaching the lobes below interface `i` is attenuated
//! by `1 - r_i`; the telescoping `T_{i+1} <= T_i (1 - r_i)` gives `S(μ) <= 1`, so `y >= 0`.
//! The first-order specular reflection inside the stack is `R_s = Σ T_i² Ē_i` (the metal's
//! hemispherical albedo `Ē_m` for the metal), `R_s >= S̄ = 2∫S μ dμ` since `g_i <= E_i`. The
//! fold sees each buried interface as reflecting `Ē_i` from above, and, when the layer below
//! it is the denser one, `1 - (1 - Ē_i) q` from below, `q = (n_rare / n_dense)²`: diffuse light
//! in a dense layer is mostly totally internally reflected (the étendue relation
//! `T_dense = q T_rare`); light that came in through the top lies inside the cone
//! `sin θ < 1/n`, which no lower, rarer interface reflects totally, so from above nothing
//! changes. Its first-order part `R_s^f` (attenuated by `min(√(t_down t_up), 1 - r_i)`, so
//! `R_s^f <= R_s`) is the specular part; the rest, `R_n = min(R - R_s^f, 1 - R_s) >= 0`, is
//! diffuse. Per unit of light inside the top interface: `S̄` leaves as the buried lobes;
//! `R_s - S̄` was sent back down by the top interface; of `R_n`, `1 - k2` escapes and `k2` goes
//! back down (Saunderson 1942, with `k2 = 1 - (1 - Ē_t) / n²`, the reciprocity relation between
//! the external and internal diffuse reflectance of an interface of index `n`). What goes back
//! down, `B = k2 R_n + R_s - S̄`, is diffuse light meeting the stack again: `ρ = (1 - k2) R_n +
//! S̄` of it escapes and `B` goes round again (`ρ + B = R_n + R_s <= 1`). So the diffuse escape
//! is `E_d = (1 - k2) R_n + B ρ / (1 - B)` and `D' = E_d / (1 - S̄)`. As `ρ <= 1 - B`,
//! `E_d <= R_n + R_s - S̄ <= 1 - S̄`, so `D' <= 1`, and the directional albedo is
//! `E_t + x S + y D' <= E_t + x S + y = 1`. With a white substrate and non-absorbing layers
//! `R = 1`, `R_n = 1 - R_s`, `E_d = 1 - S̄`, `D' = 1`: the albedo is exactly 1 up to the
//! accuracy of the tables, whether or not the buried interfaces reflect (a white furnace; 0.999
//! to 1.000 by brute-force quadrature for n = 2.9 under n = 1.3). Without buried lobes `S = 0`,
//! `y = x`, `N = 1 - Ē_t`, and `D'` is Saunderson's `(1 - k2) R / (1 - k2 R)`.
//!
//! Limits, against an exact adding of two smooth clear interfaces over a Lambertian (the
//! tests): near normal incidence the model is within 0.01 (n = 2.9 under 1.3 over albedo 0.5:
//! 0.239 against 0.231). Buried lobes are evaluated at the outside angles, not the refracted
//! ones, so towards grazing they reflect too much (the same stack over black at 80°: 0.52
//! against 0.41). With a denser *clear* layer on top of a rarer one the diffuse escape is
//! underestimated, since Saunderson's `k2` assumes light that is diffuse in the top layer
//! (n = 1.4 under 2.4 over albedo 0.2: 0.255 against 0.286); scattering top layers, like the
//! mineral presets, do make it diffuse there.
//!
//! The model is reciprocal: every term is a product of a reciprocal lobe and factors symmetric
//! in `μo`, `μi`.
//!
//! [`SpecularCoupling::Physical`]: crate::bsdf::SpecularCoupling::Physical

use core::f32::consts::PI;

use crate::km::{over_wide, Optics, WideOptics};
use crate::math::F4;
use crate::spectrum::Spectrum;

use crate::bsdf::layered::{ActiveLobe, AlbedoRef, Escape, EscapeTables, Fill};
use crate::bsdf::material::SubstrateData;
use crate::bsdf::MAX_LAYERS;

/// A buried interface as the Kubelka-Munk fold sees it, for diffuse light.
#[derive(Clone, Copy, Debug)]
struct FoldInterface {
    r: f32,
    r_below: f32,
    /// `sqrt(t_down t_up)`: the fold only ever uses the product.
    t: f32,
}

/// A buried interface of reflectance `r`, presence `w`, between a layer of index `n_below`
/// and one of `n_above` (present by `wa`; air where absent), for diffuse light. When the lower
/// layer is the denser one, diffuse light in it (from the substrate or from scattering) meets
/// the interface from below at every angle and is mostly totally internally reflected: the
/// étendue relation `T_dense = T_rare q`, `q = (n_rare / n_dense)²` (as in Saunderson's `k2`),
/// gives it reflectance `1 - (1 - r) q`. When the upper layer is the denser one nothing
/// changes: light that came in through the top lies inside the cone `sin θ < 1 / n_above`,
/// narrower than the critical cone `n_below / n_above`, so it does not reflect totally.
#[inline(always)]
fn diffuse_interface(r: f32, w: f32, n_below: f32, n_above: f32, wa: f32) -> FoldInterface {
    // (r from below, t up); from above it is always (r, 1 - r).
    let below = |n_above: f32| -> [f32; 2] {
        if n_below > n_above {
            let ratio = n_above / n_below;
            let q = 1.0 - w * (1.0 - ratio * ratio);
            [1.0 - (1.0 - r) * q, (1.0 - r) * q]
        } else {
            [r, 1.0 - r]
        }
    };
    let (e, b) = (below(1.0), below(n_above));
    let [r_below, t_up] = [e[0] + wa * (b[0] - e[0]), e[1] + wa * (b[1] - e[1])];
    FoldInterface {
        r,
        r_below,
        t: libm::sqrtf((1.0 - r) * t_up),
    }
}

/// The weights of `[E_exp, E_bur, X_exp, X_bur]` in a buried lobe's `g(μ)`: its Fresnel blends
/// exposed and buried forms by `wa`, and the top transmission `x = 1 - wt E_t` makes
/// `∫ x f cos = E - wt G = (1 - wt) E + wt X`.
#[inline]
fn escape_coef(wa: f32, wt: f32) -> [f32; 4] {
    [
        (1.0 - wa) * (1.0 - wt),
        wa * (1.0 - wt),
        (1.0 - wa) * wt,
        wa * wt,
    ]
}

#[inline]
fn bilinear<T: Spectrum>(a: T, b: T, c: T, d: T, wa: f32, wt: f32) -> T {
    a.scale((1.0 - wa) * (1.0 - wt))
        .add(b.scale(wa * (1.0 - wt)))
        .add(c.scale((1.0 - wa) * wt))
        .add(d.scale(wa * wt))
}

/// The Physical model, for any [`Fill`] (the scalar BSDF or a lane of the lane-wise one).
pub(in crate::bsdf) trait Physical<'a, S: Spectrum>: Fill<'a, S> {
    /// Fills in the lobes, escapes and diffuse term of the Physical model, for top layer `t`,
    /// presences `w` and the layers' KM optics.
    #[inline(always)]
    fn physical(&mut self, t: usize, w: &[f32; MAX_LAYERS], optics: &[Optics<S>; MAX_LAYERS]) {
        let mat = self.material();
        let wt = w[t];
        self.top_lobe(t, wt);
        self.set_exit(t, wt);
        let top = &mat.layers[t];
        let e_bar = wt * top.mean_exp;
        let k2 = wt * top.k2;

        // Round-trip survivor, one way, of specular light (`p`) and of diffuse light (`p_f`).
        let mut p = optics[t].t;
        let mut p_f = p;
        // First-order reflection of the buried interfaces and the metal: specular, and as the
        // fold sees it.
        let mut r_spec = S::zero();
        let mut r_spec_f = S::zero();
        let mut elem = [None; MAX_LAYERS];
        // Cosine means of S(μ) = Σ W g(μ), plain and times x(μ).
        let mut s_mean = S::zero();
        let mut s_mean_x = S::zero();
        for j in (0..t).rev() {
            let (wa, wj) = (w[j + 1], w[j]);
            if wj > 0.0 {
                let l = &mat.layers[j];
                let [c_e, c_b] = l.exit_max[t];
                let c = wj * bilinear(l.max_exp, l.max_bur, c_e, c_b, wa, wt).max(0.0);
                // The hemispherical albedo; `r >= c` bounds what reaches the lobes below.
                let e_hemi = (wj * ((1.0 - wa) * l.mean_exp + wa * l.mean_bur)).min(1.0);
                let r = e_hemi.max(c).min(1.0);
                let p2 = p.mul(p);
                let weight = p2.scale(wj);
                self.push(
                    j,
                    ActiveLobe {
                        shape: l.shape,
                        fresnel: &l.fresnel,
                        weight,
                        weight_mean: p2.mean() * wj,
                        coupled: true,
                        albedo: AlbedoRef {
                            exposed: &l.e_exp,
                            buried: &l.e_bur,
                            mix: wa,
                        },
                    },
                );
                let coef = escape_coef(wa, wt);
                let [m, mx] = l.esc_mean[t];
                let dot = |v: [f32; 4]| v.iter().zip(coef).map(|(a, b)| a * b).sum::<f32>();
                let (g, gx) = (dot(m), dot(m) - wt * dot(mx));
                s_mean = s_mean.add(weight.scale(g));
                s_mean_x = s_mean_x.add(weight.scale(gx));
                self.push_escape(
                    j,
                    Escape {
                        weight,
                        coef,
                        tables: EscapeTables::Scalar(&l.esc_tab[t]),
                    },
                );
                r_spec = r_spec.add(p2.scale(e_hemi));
                p = p.scale(1.0 - r);
                let e = diffuse_interface(e_hemi, wj, l.ior, mat.layers[j + 1].ior, wa);
                r_spec_f = r_spec_f.add(p_f.mul(p_f).scale(e_hemi));
                // Never above `p`, so that `R_s^f <= R_s` (the white furnace stays exact).
                p_f = p_f.scale(e.t.min(1.0 - r));
                elem[j] = Some(e);
            }
            p = p.mul(optics[j].t);
            p_f = p_f.mul(optics[j].t);
        }
        let sub_r = match &mat.substrate {
            SubstrateData::Diffuse(albedo) => *albedo,
            SubstrateData::Conductor(m) => {
                let wa = w[0];
                let p2 = p.mul(p);
                let lobe = self.metal_lobe(m, p2, wa, m.alpha, true);
                self.push(MAX_LAYERS, lobe);
                let coef = escape_coef(wa, wt);
                let [mm, mx] = m.esc_mean[t];
                let dot = |v: [S; 4]| {
                    v.iter()
                        .zip(coef)
                        .fold(S::zero(), |acc, (a, b)| acc.add(a.scale(b)))
                };
                let (g, gx) = (dot(mm), dot(mm).sub(dot(mx).scale(wt)));
                // The metal's hemispherical albedo, for diffuse light inside: `>= g`.
                let e_m = mm[0].scale(1.0 - wa).add(mm[1].scale(wa));
                s_mean = s_mean.add(p2.mul(g));
                s_mean_x = s_mean_x.add(p2.mul(gx));
                let [xe, xb] = &m.exit_tab[t];
                self.push_escape(
                    MAX_LAYERS,
                    Escape {
                        weight: p2,
                        coef,
                        tables: EscapeTables::Spectral([&m.e_exp, &m.e_bur, xe, xb]),
                    },
                );
                r_spec = r_spec.add(p2.mul(e_m));
                r_spec_f = r_spec_f.add(p_f.mul(p_f).mul(e_m));
                e_m
            }
        };
        // The fold, four channels at a time with the composite in registers (the operations of
        // `Optics::over`, layer by layer).
        let substrate = Optics::opaque(sub_r);
        let mut big_r = sub_r;
        let mut base = 0;
        while base < S::CHANNELS {
            let mut acc = WideOptics::load(&substrate, base);
            for i in 0..=t {
                acc = over_wide(WideOptics::load(&optics[i], base), acc);
                if let (true, Some(e)) = (i < t, elem[i]) {
                    let e = WideOptics {
                        r: F4::splat(e.r),
                        r_below: F4::splat(e.r_below),
                        t: F4::splat(e.t),
                    };
                    acc = over_wide(e, acc);
                }
            }
            acc.r.store(&mut big_r, base);
            base += 4;
        }
        // Light inside the top interface, per unit that entered (module docs, "The energy
        // bound"): S̄ leaves as the buried lobes; the rest of the buried specular reflection,
        // `r_spec - S̄`, was sent back down by the top interface; `r_n` is the stack's
        // non-specular reflection, of which `1 - k2` escapes and `k2` goes back down. What
        // goes back down, `b`, returns as for any diffuse light: `rho` escapes and `b` again.
        let one = S::splat(1.0);
        // The fold's first-order terms are the specular ones; the rest of R is diffuse. The
        // cap keeps `ρ + B = R_n + R_s <= 1`.
        let r_n = big_r
            .sub(r_spec_f)
            .zip_map(one.sub(r_spec), |v, cap| v.min(cap).max(0.0));
        let b = r_n.scale(k2).add(r_spec.sub(s_mean).map(|v| v.max(0.0)));
        let rho = r_n.scale(1.0 - k2).add(s_mean);
        let e_d = r_n
            .scale(1.0 - k2)
            .add(b.mul(rho).div(one.sub(b).map(|v| v.max(1e-6))));
        // D': the diffuse return per unit of light that no buried lobe reflected out.
        let d = e_d
            .div(one.sub(s_mean).map(|v| v.max(1e-6)))
            .map(|v| v.clamp(0.0, 1.0));
        // ∫ y(μ) cos θ dω / π with y = x (1 - S): exact for the interpolated tables.
        let norm = S::splat(1.0 - e_bar).sub(s_mean_x);
        self.set_diffuse(
            d.zip_map(norm, |d, n| if n > 1e-6 { d / (PI * n) } else { 0.0 }),
            d,
        );
    }
}

impl<'a, S: Spectrum, F: Fill<'a, S>> Physical<'a, S> for F {}
