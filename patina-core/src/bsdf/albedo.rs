//! Directional-albedo tables of the specular lobes, built once per material.
//!
//! The energy-conserving coupling ([`super::SpecularCoupling::Physical`]) needs, for each
//! interface lobe, its directional albedo `E(μ) = ∫ f(wo, wi) cos θi dωi` as a function of
//! `μ = cos θo` (Kelemen & Szirmay-Kalos 2001, "A microfacet based coupled specular-matte BRDF
//! model with importance sampling", use exactly this function to couple a specular layer with
//! the matte one beneath it), plus bounds on how much of a buried lobe's light gets back out
//! through the top interface. Both are integrals with no closed form for GGX or Phong with
//! Fresnel, so they are tabulated at [`TABLE_N`] values of `μ` (uniform on `[0, 1]`) by
//! deterministic quadrature: the lobe's own importance sampler driven by a `Q x Q` midpoint grid
//! on the unit square, i.e. the estimator `mean(f cos / pdf)` with stratified, fixed samples.
//!
//! Between nodes the tables are interpolated linearly; the cosine-weighted mean
//! `Ē = 2 ∫ E(μ) μ dμ` is integrated exactly for that piecewise-linear function, so that the
//! diffuse normalisation `∫ (1 - E(μi)) cos θi dωi = π (1 - Ē)` holds exactly for the
//! interpolated table the BSDF evaluates.

// `!(x > 0.0)` is deliberate: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::{Vec2, Vec3};

use super::lobes::{LobeFresnel, Shape};
use super::MAX_LAYERS;
use crate::spectrum::Spectrum;

/// Number of tabulated `μ` values.
pub(crate) const TABLE_N: usize = 32;
/// Quadrature grid per table entry (`Q x Q` samples).
const Q: usize = 40;
/// The smallest `μ` integrated (the node at `μ = 0` is evaluated just above grazing).
const MU_MIN: f32 = 1e-3;

/// `E(μ)` at [`TABLE_N`] uniformly spaced `μ` in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Table<T> {
    v: [T; TABLE_N],
}

/// An all-zero table, for lobes and exits that have none.
pub(crate) static ZERO_TABLE: Table<f32> = Table { v: [0.0; TABLE_N] };

impl<T: Spectrum> Table<T> {
    /// The table whose node `i` is `f(i)`.
    pub(crate) fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        Table {
            v: core::array::from_fn(f),
        }
    }

    pub(crate) fn zero() -> Self {
        Table {
            v: [T::zero(); TABLE_N],
        }
    }

    /// Linear interpolation at `mu` (clamped to `[0, 1]`).
    #[inline]
    pub(crate) fn lookup(&self, mu: f32) -> T {
        self.at(locate(mu))
    }

    /// The node index and fraction of `mu` (clamped to `[0, 1]`), for [`Self::at`]: tables
    /// share their nodes, so one [`locate`] serves several lookups at the same `μ`.
    #[inline(always)]
    pub(crate) fn at(&self, (i, f): (usize, f32)) -> T {
        let (a, b) = (self.v[i], self.v[i + 1]);
        a.add(b.sub(a).scale(f))
    }

    /// Node-wise `self - other`.
    pub(crate) fn minus(&self, other: &Table<T>) -> Table<T> {
        Table {
            v: core::array::from_fn(|i| self.v[i].sub(other.v[i])),
        }
    }

    /// `2 ∫₀¹ E(μ) w(μ) μ dμ` of the product of the two piecewise-linear interpolants, exact:
    /// on each segment the integrand is a cubic in `μ`, which Simpson's rule integrates exactly.
    pub(crate) fn cos_mean_weighted(&self, w: &Table<f32>) -> T {
        let h = 1.0 / (TABLE_N - 1) as f32;
        let mut acc = T::zero();
        for i in 0..TABLE_N - 1 {
            let a = i as f32 * h;
            let (ea, eb) = (self.v[i], self.v[i + 1]);
            let (wa, wb) = (w.v[i], w.v[i + 1]);
            let em = ea.add(eb).scale(0.5);
            let wm = 0.5 * (wa + wb);
            let seg = ea
                .scale(wa * a)
                .add(em.scale(4.0 * wm * (a + 0.5 * h)))
                .add(eb.scale(wb * (a + h)));
            acc = acc.add(seg.scale(h / 6.0));
        }
        acc.scale(2.0)
    }

    /// `2 ∫₀¹ E(μ) μ dμ` of the piecewise-linear interpolant.
    pub(crate) fn cos_mean(&self) -> T {
        let h = 1.0 / (TABLE_N - 1) as f32;
        let mut acc = T::zero();
        for i in 0..TABLE_N - 1 {
            let a = i as f32 * h;
            let (ea, eb) = (self.v[i], self.v[i + 1]);
            // ∫_a^{a+h} (Ea + (Eb - Ea) s/h)(a + s) ds
            let seg = ea
                .scale(a * h + 0.5 * h * h)
                .add(eb.sub(ea).scale(0.5 * a * h + h * h / 3.0));
            acc = acc.add(seg);
        }
        acc.scale(2.0)
    }

    /// The node values, `μ = i / (TABLE_N - 1)` (read by [`super::export`]).
    pub(crate) fn values(&self) -> &[T; TABLE_N] {
        &self.v
    }

    /// Channel-wise maximum over the nodes (the maximum of the interpolant).
    pub(crate) fn max(&self) -> T {
        self.v[1..]
            .iter()
            .fold(self.v[0], |m, &x| m.zip_map(x, f32::max))
    }

    /// Channel mean at every node (a scalar table).
    pub(crate) fn channel_mean(&self) -> Table<f32> {
        Table {
            v: core::array::from_fn(|i| self.v[i].mean()),
        }
    }
}

/// Where `mu` (clamped to `[0, 1]`) falls between the nodes: segment index and fraction.
#[inline(always)]
pub(crate) fn locate(mu: f32) -> (usize, f32) {
    let x = mu.clamp(0.0, 1.0) * (TABLE_N - 1) as f32;
    // Through `i32`: `x` is in `[0, 31]` (or NaN, which both casts send to 0), where the
    // conversion is the same and a plain `cvttss2si`, without the unsigned fix-ups.
    let i = (x as i32 as usize).min(TABLE_N - 2);
    (i, x - i as f32)
}

/// `μ` of node `i`.
#[inline]
fn node_mu(i: usize) -> f32 {
    (i as f32 / (TABLE_N - 1) as f32).max(MU_MIN)
}

/// The albedo table of lobe `shape` with Fresnel `fresnel`, and, for each weighting table `w_t`
/// in `weights`, the table of `∫ w_t(cos θi) f(wo, wi) cos θi dωi`.
pub(crate) fn integrate<S: Spectrum>(
    shape: Shape,
    fresnel: &LobeFresnel<S>,
    weights: &[&Table<f32>],
) -> (Table<S>, [Table<S>; MAX_LAYERS]) {
    let mut e = Table::<S>::zero();
    let mut g = [Table::<S>::zero(); MAX_LAYERS];
    let n = weights.len().min(MAX_LAYERS);
    let inv = 1.0 / (Q * Q) as f32;
    for k in 0..TABLE_N {
        let mu = node_mu(k);
        let wo = Vec3::new(libm::sqrtf(1.0 - mu * mu), 0.0, mu);
        let mut sum = S::zero();
        let mut gsum = [S::zero(); MAX_LAYERS];
        for a in 0..Q {
            for b in 0..Q {
                let u = Vec2::new((a as f32 + 0.5) / Q as f32, (b as f32 + 0.5) / Q as f32);
                let wi = shape.sample(wo, u);
                if !(wi.z > 0.0) {
                    continue;
                }
                let h = (wo + wi).normalize();
                let (f, pdf) = shape.eval_pdf(wo, wi, h);
                if !(pdf > 0.0) {
                    continue;
                }
                let fr = fresnel.eval(wo.dot(h));
                let w = fr.scale(f * wi.z / pdf);
                sum = sum.add(w);
                for (t, table) in weights.iter().take(n).enumerate() {
                    gsum[t] = gsum[t].add(w.scale(table.lookup(wi.z)));
                }
            }
        }
        e.v[k] = sum.scale(inv);
        for t in 0..n {
            g[t].v[k] = gsum[t].scale(inv);
        }
    }
    (e, g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cos_mean_is_exact_for_linear_functions() {
        // E(μ) = μ: 2 ∫ μ² dμ = 2/3. E = 1: 1.
        let t = Table::<f32> {
            v: core::array::from_fn(|i| i as f32 / (TABLE_N - 1) as f32),
        };
        assert!((t.cos_mean() - 2.0 / 3.0).abs() < 1e-6);
        let one = Table::<f32> { v: [1.0; TABLE_N] };
        assert!((one.cos_mean() - 1.0).abs() < 1e-6);
        assert!((t.lookup(0.25) - 0.25).abs() < 1e-6 && t.lookup(7.0) == 1.0);
    }

    #[test]
    fn weighted_cos_mean_is_exact_for_the_interpolants() {
        // E(μ) = μ, w(μ) = 1 - μ: 2 ∫ μ² (1 - μ) dμ = 2 (1/3 - 1/4) = 1/6, exactly, since both
        // are linear. E = μ, w = μ: 2 ∫ μ³ = 1/2.
        let lin = Table::<f32> {
            v: core::array::from_fn(|i| i as f32 / (TABLE_N - 1) as f32),
        };
        let rev = Table::<f32> {
            v: core::array::from_fn(|i| 1.0 - i as f32 / (TABLE_N - 1) as f32),
        };
        assert!((lin.cos_mean_weighted(&rev) - 1.0 / 6.0).abs() < 1e-6);
        assert!((lin.cos_mean_weighted(&lin) - 0.5).abs() < 1e-6);
        // A kinked pair: compare with a fine midpoint rule over the interpolants.
        let kink = Table::<f32> {
            v: core::array::from_fn(|i| ((i * 7) % 5) as f32 / 4.0),
        };
        let n = 200_000;
        let brute: f64 = (0..n)
            .map(|k| {
                let mu = (k as f32 + 0.5) / n as f32;
                (kink.lookup(mu) * rev.lookup(mu) * 2.0 * mu) as f64
            })
            .sum::<f64>()
            / n as f64;
        assert!((kink.cos_mean_weighted(&rev) as f64 - brute).abs() < 1e-5);
        assert!((kink.minus(&kink).max()).abs() == 0.0);
    }

    #[test]
    fn white_smooth_lobe_albedo_matches_independent_quadrature() {
        // A GGX lobe with F = 1: albedo = ∫ D G2 / (4 cos θo) dω over the hemisphere, here by a
        // plain (θ, φ) midpoint rule, independent of the sampler the table uses.
        let alpha = 0.3;
        let shape = Shape::Ggx(alpha);
        let (e, _) = integrate::<f32>(
            shape,
            &LobeFresnel::Schlick {
                exposed: 1.0,
                buried: 1.0,
                mix: 0.0,
            },
            &[],
        );
        for k in [4usize, 16, 31] {
            let mu = node_mu(k);
            let wo = Vec3::new(libm::sqrtf(1.0 - mu * mu), 0.0, mu);
            let (nt, np) = (800, 400);
            let mut sum = 0.0f64;
            for i in 0..nt {
                let th = (i as f32 + 0.5) / nt as f32 * core::f32::consts::FRAC_PI_2;
                for j in 0..np {
                    let ph = (j as f32 + 0.5) / np as f32 * core::f32::consts::TAU;
                    let wi = Vec3::new(
                        libm::sinf(th) * libm::cosf(ph),
                        libm::sinf(th) * libm::sinf(ph),
                        libm::cosf(th),
                    );
                    let h = (wo + wi).normalize();
                    let (f, _) = shape.eval_pdf(wo, wi, h);
                    sum += (f * wi.z * libm::sinf(th)) as f64;
                }
            }
            let want = sum
                * (core::f64::consts::FRAC_PI_2 / nt as f64)
                * (core::f64::consts::TAU / np as f64);
            assert!(
                (e.v[k] as f64 - want).abs() < 1e-3,
                "mu {mu}: table {} vs {want}",
                e.v[k]
            );
        }
    }
}
