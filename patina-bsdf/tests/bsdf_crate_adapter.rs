//! Tests of `patina_bsdf`, the `bsdf::BSDF` adapter, through the trait only, in the
//! `bsdf` crate's conventions (f64, both hemispheres, cosine multiplied in by the host, pdf per
//! solid angle, `rdf` in `[0, 1)³`).
//!
//! - Chi-square: directions from `sample_incoming` against `sample_incoming_pdf` integrated
//!   over the cells of a (θ, φ) grid on the whole sphere, absorbed samples against the missing
//!   mass `1 - ∫ pdf` (the idea of the crate's `test_integrate_inverse_pdf` and of the chi-square
//!   tests of pbrt and Mitsuba; code written here).
//! - Energy: `E[bsdf |cos θi| / pdf] <= 1`, and equal to 1 in a white furnace, and to the
//!   normal-incidence Fresnel reflectance of bare copper.
//! - The same image from a host that calls Patina through the adapter and one that calls
//!   `LayeredBsdf` directly.
//!
//! Run: `cargo test -p patina-bsdf --test bsdf_crate_adapter -- --nocapture`
//! (prints the p-values, albedos and image differences).

use patina_testkit::gamma_q;
use std::f64::consts::PI;

use bsdf::lambert::Lambert;
use bsdf::{RgbD, RgbF, Vec3d, BSDF};
use patina_bsdf::{PatinaBsdf, ABSORBED_PDF};
use patina_core::bsdf::{
    Fresnel, Interface, Layer, LayeredBsdf, LayeredMaterial, Lobe, SpecularCoupling, Substrate,
};
use patina_core::glam::{Vec2, Vec3};
use patina_core::km::Km;
use patina_core::materials;

// ---------------------------------------------------------------------------------------------
// Shared helpers

/// A counter-based uniform in `[0, 1)` with 53 random bits, keyed by (seed, stream, index, dim).
fn uniform(seed: u64, stream: u64, index: u64, dim: u64) -> f64 {
    let mut z = seed
        ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03)
        ^ dim.wrapping_mul(0xA24B_AED4_963E_E407);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

fn rdf(seed: u64, stream: u64, index: u64) -> Vec3d {
    Vec3d::new(
        uniform(seed, stream, index, 0),
        uniform(seed, stream, index, 1),
        uniform(seed, stream, index, 2),
    )
}

/// Copper under cuprite (bottom) and brochantite, energy-conserving coupling.
fn patina_material() -> LayeredMaterial<Vec3> {
    LayeredMaterial::new(
        materials::copper().substrate(),
        &[
            materials::cuprite().layer(),
            materials::brochantite().layer(),
        ],
        SpecularCoupling::Physical,
    )
    .expect("presets are valid")
}

/// A direction at polar angle `theta_deg` from +z (negative z below), azimuth `phi`.
fn direction(theta: f64, phi: f64) -> Vec3d {
    let (s, c) = theta.sin_cos();
    Vec3d::new(s * phi.cos(), s * phi.sin(), c)
}

// ---------------------------------------------------------------------------------------------
// Chi-square

#[test]
fn chi_square_survival_matches_tables() {
    // Critical values from standard chi-square tables.
    for (chi2, dof, p) in [
        (3.841_459, 1.0, 0.05),
        (6.634_897, 1.0, 0.01),
        (18.307_038, 10.0, 0.05),
        (124.342_113, 100.0, 0.05),
        (1_106.969_2, 1000.0, 0.01),
    ] {
        let q = gamma_q(dof / 2.0, chi2 / 2.0);
        assert!(
            (q - p).abs() < 1e-5 * p.max(0.01) * 10.0,
            "Q({dof}, {chi2}) = {q}, table {p}"
        );
    }
}

const THETA_BINS: usize = 64;
const PHI_BINS: usize = 128;
/// Simpson intervals per cell and axis (even).
const SUB: usize = 4;
const CHI2_SAMPLES: u64 = 1_000_000;

/// Expected probability of each (θ, φ) cell: `∫ sample_incoming_pdf sin θ dθ dφ` by composite
/// Simpson quadrature. θ = π/2 is a cell edge, and the pdf jumps there (to 0 on the side away
/// from ωo), so the horizon row is evaluated twice, as the limits from above and from below.
fn cell_probabilities(b: &dyn BSDF, wo: Vec3d) -> Vec<f64> {
    let (nt, np) = (THETA_BINS * SUB + 1, PHI_BINS * SUB + 1);
    let horizon = THETA_BINS / 2 * SUB;
    let (dt, dp) = (
        PI / (THETA_BINS * SUB) as f64,
        2.0 * PI / (PHI_BINS * SUB) as f64,
    );
    let row = |theta: f64| -> Vec<f64> {
        let s = theta.sin();
        (0..np)
            .map(|j| {
                let pdf = b.sample_incoming_pdf(wo, direction(theta, j as f64 * dp));
                assert!(pdf >= 0.0 && pdf.is_finite(), "pdf {pdf} at θ {theta}");
                pdf * s
            })
            .collect()
    };
    // `grid[i]` is row i seen from the cells above it (θ smaller); `below` is the horizon row
    // seen from the cells below it.
    let grid: Vec<Vec<f64>> = (0..nt)
        .map(|i| {
            if i == horizon {
                row(PI / 2.0 - 1e-9)
            } else {
                row(i as f64 * dt)
            }
        })
        .collect();
    let below = row(PI / 2.0 + 1e-9);
    let w = |k: usize| -> f64 {
        if k == 0 || k == SUB {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        }
    };
    let mut cells = vec![0.0; THETA_BINS * PHI_BINS];
    for a in 0..THETA_BINS {
        for c in 0..PHI_BINS {
            let mut acc = 0.0;
            for ii in 0..=SUB {
                let i = a * SUB + ii;
                let r = if i == horizon && ii == 0 {
                    &below
                } else {
                    &grid[i]
                };
                for jj in 0..=SUB {
                    acc += w(ii) * w(jj) * r[c * SUB + jj];
                }
            }
            cells[a * PHI_BINS + c] = acc * dt * dp / 9.0;
        }
    }
    cells
}

fn cell_of(w: Vec3d) -> usize {
    let theta = w.z.clamp(-1.0, 1.0).acos();
    let mut phi = w.y.atan2(w.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let a = ((theta / PI * THETA_BINS as f64) as usize).min(THETA_BINS - 1);
    let c = ((phi / (2.0 * PI) * PHI_BINS as f64) as usize).min(PHI_BINS - 1);
    a * PHI_BINS + c
}

/// Pearson's statistic over the cells plus the absorbed bin, pooling bins expected to hold
/// fewer than 5 samples. Returns (chi2, degrees of freedom, p-value, absorbed fraction,
/// expected absorbed fraction).
fn chi_square(b: &dyn BSDF, wo: Vec3d, seed: u64) -> (f64, usize, f64, f64, f64) {
    let probs = cell_probabilities(b, wo);
    let mut observed = vec![0u64; probs.len()];
    let mut absorbed = 0u64;
    for n in 0..CHI2_SAMPLES {
        let r = b.sample_incoming(wo, rdf(seed, 0, n));
        assert!(r.pdf > 0.0 && r.pdf.is_finite(), "pdf {}", r.pdf);
        assert!(r.bsdf.min_element() >= 0.0 && r.bsdf.is_finite());
        assert!(r.omega_i.is_normalized());
        if patina_bsdf::is_absorbed(&r) {
            // Absorbed: the adapter's documented response.
            assert_eq!(r.pdf, ABSORBED_PDF);
            assert_eq!(r.omega_i, Vec3d::new(0.0, 0.0, wo.z.signum()));
            absorbed += 1;
            continue;
        }
        // The sample's value and density are those of `evaluate` and `sample_incoming_pdf`.
        let pdf = b.sample_incoming_pdf(wo, r.omega_i);
        assert!((pdf - r.pdf).abs() <= 1e-5 * pdf, "{pdf} vs {}", r.pdf);
        let f = b.evaluate(wo, r.omega_i);
        assert!((f - r.bsdf).abs().max_element() <= 1e-5 * f.max_element());
        observed[cell_of(r.omega_i)] += 1;
    }
    let n = CHI2_SAMPLES as f64;
    let total: f64 = probs.iter().sum();
    assert!(
        total <= 1.0 + 1e-3,
        "sample_incoming_pdf integrates to {total} > 1"
    );
    let p_absorbed = (1.0 - total).max(0.0);
    let mut bins: Vec<(f64, f64)> = probs
        .iter()
        .zip(&observed)
        .map(|(&p, &o)| (p * n, o as f64))
        .collect();
    bins.push((p_absorbed * n, absorbed as f64));
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut pool_e, mut pool_o) = (0.0, 0.0);
    let mut smallest: Option<usize> = None;
    for (k, &(e, o)) in bins.iter().enumerate() {
        if e < 5.0 {
            pool_e += e;
            pool_o += o;
        } else if smallest.is_none_or(|s| e < bins[s].0) {
            smallest = Some(k);
        }
    }
    if pool_e > 0.0 && pool_e < 5.0 {
        // Too little to stand alone: merge with the smallest regular bin.
        let s = smallest.expect("some bin expects >= 5 samples");
        bins[s].0 += pool_e;
        bins[s].1 += pool_o;
        pool_e = 0.0;
        pool_o = 0.0;
    } else if pool_e == 0.0 {
        assert_eq!(pool_o, 0.0, "samples where the pdf integrates to 0");
    }
    for &(e, o) in &bins {
        if e >= 5.0 {
            chi2 += (o - e) * (o - e) / e;
            dof += 1;
        }
    }
    if pool_e >= 5.0 {
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    }
    let dof = dof - 1;
    let p = gamma_q(dof as f64 / 2.0, chi2 / 2.0);
    (chi2, dof, p, absorbed as f64 / n, p_absorbed)
}

#[test]
#[ignore = "slow tier (4 s; patina-core's chi-square covers the sampler): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn sampling_matches_pdf_chi_square() {
    let mat = patina_material();
    // (label, thickness bottom first, θo in degrees; > 90 means ωo below the surface)
    let cases: [(&str, [f32; 2], f64); 5] = [
        ("bare copper", [0.0, 0.0], 30.0),
        ("tarnished", [0.8, 0.0], 60.0),
        ("thin green", [0.8, 3.0], 80.0),
        ("patina", [0.8, 12.0], 10.0),
        ("patina, wo below", [0.8, 12.0], 135.0),
    ];
    // Šidák-corrected 1% significance over the cases.
    let alpha = 1.0 - (1.0 - 0.01f64).powf(1.0 / cases.len() as f64);
    let mut failures = Vec::new();
    for (k, (label, d, theta)) in cases.iter().enumerate() {
        let adapter = PatinaBsdf::new(mat.clone(), d).unwrap();
        let point = adapter.point();
        let wo = direction(theta.to_radians(), 0.7);
        let (chi2, dof, p, absorbed, expected_absorbed) = chi_square(&point, wo, 17 + k as u64);
        println!(
            "chi-square {label:>17} d={d:?} θo={theta}°: chi2 {chi2:.1}, dof {dof}, p = {p:.4}; \
             absorbed {absorbed:.5} (expected {expected_absorbed:.5})"
        );
        if p.is_nan() || p <= alpha {
            failures.push(format!("{label}: p = {p}"));
        }
    }
    assert!(failures.is_empty(), "p <= {alpha}: {failures:?}");
}

// ---------------------------------------------------------------------------------------------
// Energy

/// `E[bsdf |cos θi| / pdf]` per channel (the host multiplies the cosine in) and its standard
/// error (luminance-free: the largest channel's).
fn albedo(b: &dyn BSDF, wo: Vec3d, n: u64, seed: u64) -> (RgbD, f64) {
    let (mut sum, mut sum2) = (RgbD::ZERO, RgbD::ZERO);
    for k in 0..n {
        let r = b.sample_incoming(wo, rdf(seed, 1, k));
        let c = r.bsdf * r.omega_i.z.abs() / r.pdf;
        assert!(c.is_finite() && c.min_element() >= 0.0, "{c} at {wo}");
        sum += c;
        sum2 += c * c;
    }
    let nf = n as f64;
    let mean = sum / nf;
    let var = (sum2 / nf - mean * mean).max_element().max(0.0);
    (mean, (var / (nf - 1.0)).sqrt())
}

/// The directional albedo by deterministic quadrature of `evaluate · |cos θi|` over ωo's
/// hemisphere (no sampling): midpoint rule in (cos θ, φ), with `dω = d(cos θ) dφ`.
fn albedo_quadrature(b: &dyn BSDF, wo: Vec3d, n_mu: usize, n_phi: usize) -> RgbD {
    let side = if wo.z < 0.0 { -1.0 } else { 1.0 };
    let mut sum = RgbD::ZERO;
    for i in 0..n_mu {
        let mu = (i as f64 + 0.5) / n_mu as f64;
        let s = (1.0 - mu * mu).sqrt();
        for j in 0..n_phi {
            let phi = 2.0 * PI * (j as f64 + 0.5) / n_phi as f64;
            let wi = Vec3d::new(s * phi.cos(), s * phi.sin(), side * mu);
            sum += b.evaluate(wo, wi) * mu;
        }
    }
    sum * (2.0 * PI / (n_mu * n_phi) as f64)
}

#[test]
fn energy_is_at_most_one_with_the_cosine_multiplied_in() {
    let mat = patina_material();
    let mut max_albedo = 0.0f64;
    let mut worst = String::new();
    let mut seed = 100;
    for cuprite in [0.0f32, 0.1, 0.8, 3.0] {
        for green in [0.0f32, 1.0, 12.0, 40.0] {
            let adapter = PatinaBsdf::new(mat.clone(), &[cuprite, green]).unwrap();
            let point = adapter.point();
            for theta in [0.0f64, 30.0, 60.0, 80.0, 89.0] {
                for side in [1.0, -1.0] {
                    seed += 1;
                    let mut wo = direction(theta.to_radians(), 1.1);
                    wo.z *= side;
                    let (a, se) = albedo(&point, wo, 20_000, seed);
                    let bound = 1.0 + 4.0 * se + 2e-3;
                    assert!(
                        a.max_element() <= bound,
                        "albedo {a} > {bound} for d = [{cuprite}, {green}] at {wo}"
                    );
                    if a.max_element() > max_albedo {
                        max_albedo = a.max_element();
                        worst = format!("d = [{cuprite}, {green}], θo = {theta}°, side {side}");
                    }
                }
            }
        }
    }
    println!("largest directional albedo (sampled, host cosine): {max_albedo:.4} ({worst})");
}

#[test]
fn white_furnace_reflects_everything() {
    // A white Lambertian substrate under a clear, scattering layer with a glossy dielectric
    // top: nothing absorbs, so the energy-conserving coupling reflects all light (module docs
    // of `patina_core::bsdf`), up to the accuracy of its albedo table.
    let layer = Layer {
        km: Km::new(Vec3::ZERO, Vec3::splat(1.0)).unwrap(),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.3 },
            fresnel: Fresnel::Dielectric { ior: 1.5 },
        },
    };
    let mat = LayeredMaterial::new(
        Substrate::Diffuse { albedo: Vec3::ONE },
        &[layer],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let adapter = PatinaBsdf::new(mat, &[2.0]).unwrap();
    for (k, theta) in [0.0f64, 45.0, 75.0, 120.0].into_iter().enumerate() {
        let wo = direction(theta.to_radians(), 0.3);
        let (a, se) = albedo(&adapter, wo, 50_000, 500 + k as u64);
        let q = albedo_quadrature(&adapter, wo, 400, 200);
        println!("white furnace θo = {theta}°: sampled {a:.4} ± {se:.4}, quadrature {q:.4}");
        for c in [a.x, a.y, a.z, q.x, q.y, q.z] {
            assert!(
                (c - 1.0).abs() < 0.005 + 4.0 * se,
                "furnace albedo {c} at θo = {theta}°"
            );
        }
    }
}

#[test]
fn sampled_albedo_agrees_with_quadrature_and_fresnel() {
    // The sampled estimate (bsdf cos / pdf) must agree with a quadrature of evaluate · cos,
    // which does not use the sampler at all: a cosine put in the wrong place, a mismatched
    // pdf or mismatched sides would separate them.
    let mat = patina_material();
    for (k, (d, theta)) in [
        ([0.8f32, 12.0f32], 20.0f64),
        ([0.8, 3.0], 60.0),
        ([0.3, 0.0], 40.0),
        ([0.8, 12.0], 150.0),
    ]
    .into_iter()
    .enumerate()
    {
        let adapter = PatinaBsdf::new(mat.clone(), &d).unwrap();
        let point = adapter.point();
        let wo = direction(theta.to_radians(), 2.0);
        let (a, se) = albedo(&point, wo, 50_000, 700 + k as u64);
        let q = albedo_quadrature(&point, wo, 800, 400);
        println!("d = {d:?}, θo = {theta}°: sampled {a:.4} ± {se:.4}, quadrature {q:.4}");
        let diff = (a - q).abs().max_element();
        assert!(diff < 5.0 * se + 2e-3, "sampled {a} vs quadrature {q}");
    }

    // Bare copper at normal incidence: the albedo of a narrow GGX lobe is the metal's
    // normal-incidence reflectance F0 = ((n - 1)² + k²) / ((n + 1)² + k²), less a few percent
    // for masking-shadowing (single scattering), never more.
    let cu = materials::copper();
    let adapter = PatinaBsdf::new(mat, &[]).unwrap();
    let (a, se) = albedo(&adapter, Vec3d::Z, 50_000, 800);
    let f0 = |n: f32, k: f32| {
        let (n, k) = (f64::from(n), f64::from(k));
        ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k)
    };
    let f0 = RgbD::new(
        f0(cu.eta.x, cu.k.x),
        f0(cu.eta.y, cu.k.y),
        f0(cu.eta.z, cu.k.z),
    );
    println!("bare copper at normal incidence: albedo {a:.4} ± {se:.4}, F0 {f0:.4}");
    for (c, f) in [(a.x, f0.x), (a.y, f0.y), (a.z, f0.z)] {
        assert!(c <= f + 4.0 * se && c >= 0.95 * f, "albedo {c} vs F0 {f}");
    }
}

// ---------------------------------------------------------------------------------------------
// The same image through the adapter and directly

/// A host renderer in the `bsdf` crate's style (f64, local frames, cosine and pdf handled by
/// the host), with next-event estimation to a sun and MIS against BSDF sampling.
mod host {
    use super::*;

    pub const WIDTH: usize = 48;
    pub const HEIGHT: usize = 36;
    pub const SPP: u64 = 6;
    pub const DEPTH: usize = 4;

    pub struct Sphere {
        pub center: Vec3d,
        pub radius: f64,
    }

    /// How a host evaluates one surface: everything in the local frame, f64.
    pub trait Surface {
        /// (ωi, weight = f |cos| / pdf, pdf), or `None` when the path ends.
        fn sample(&self, wo: Vec3d, r: Vec3d) -> Option<(Vec3d, RgbD, f64)>;
        /// (f without cosine, pdf of `sample`).
        fn eval_pdf(&self, wo: Vec3d, wi: Vec3d) -> (RgbD, f64);
    }

    /// Any `bsdf::BSDF`: the `bsdf` crate's route.
    pub struct ViaTrait<'a>(pub &'a dyn BSDF);

    impl Surface for ViaTrait<'_> {
        fn sample(&self, wo: Vec3d, r: Vec3d) -> Option<(Vec3d, RgbD, f64)> {
            let s = self.0.sample_incoming(wo, r);
            if s.bsdf == RgbD::ZERO {
                return None;
            }
            Some((s.omega_i, s.bsdf * s.omega_i.z.abs() / s.pdf, s.pdf))
        }
        fn eval_pdf(&self, wo: Vec3d, wi: Vec3d) -> (RgbD, f64) {
            (self.0.evaluate(wo, wi), self.0.sample_incoming_pdf(wo, wi))
        }
    }

    /// Patina's own API, called by the host with its own conversions: f32 directions, the
    /// normal face-forwarded towards the viewer, `weight` as returned.
    pub struct Direct<'a>(pub LayeredBsdf<'a, Vec3>);

    fn down(w: Vec3d, flip: bool) -> Vec3 {
        let z = if flip { -w.z } else { w.z };
        Vec3::new(w.x as f32, w.y as f32, z as f32)
    }
    fn up(w: Vec3, flip: bool) -> Vec3d {
        let z = f64::from(w.z);
        Vec3d::new(f64::from(w.x), f64::from(w.y), if flip { -z } else { z })
    }
    fn rgb(c: Vec3) -> RgbD {
        RgbD::new(f64::from(c.x), f64::from(c.y), f64::from(c.z))
    }

    impl Surface for Direct<'_> {
        fn sample(&self, wo: Vec3d, r: Vec3d) -> Option<(Vec3d, RgbD, f64)> {
            let flip = wo.z < 0.0;
            let s = self.0.sample(
                down(wo, flip),
                r.x as f32,
                Vec2::new(r.y as f32, r.z as f32),
            )?;
            Some((up(s.wi, flip), rgb(s.weight), f64::from(s.pdf)))
        }
        fn eval_pdf(&self, wo: Vec3d, wi: Vec3d) -> (RgbD, f64) {
            let flip = wo.z < 0.0;
            let (wo, wi) = (down(wo, flip), down(wi, flip));
            (rgb(self.0.eval(wo, wi)), f64::from(self.0.pdf(wo, wi)))
        }
    }

    pub struct Sun {
        pub dir: Vec3d,
        pub cos_max: f64,
        pub radiance: RgbD,
    }

    impl Sun {
        fn pdf(&self) -> f64 {
            1.0 / (2.0 * PI * (1.0 - self.cos_max))
        }
        fn sample(&self, u: f64, v: f64) -> Vec3d {
            let cos = 1.0 - u * (1.0 - self.cos_max);
            let sin = (1.0 - cos * cos).max(0.0).sqrt();
            let (t, b) = basis(self.dir);
            let phi = 2.0 * PI * v;
            (t * (sin * phi.cos()) + b * (sin * phi.sin()) + self.dir * cos).normalize()
        }
    }

    pub fn sky(w: Vec3d) -> RgbD {
        let a = 0.5 * (w.y + 1.0);
        RgbD::new(0.9, 0.9, 0.9) * (1.0 - a) + RgbD::new(0.4, 0.6, 1.0) * a
    }

    /// An orthonormal tangent basis completing `n` (any will do for isotropic BSDFs).
    pub fn basis(n: Vec3d) -> (Vec3d, Vec3d) {
        let helper = if n.x.abs() > 0.9 { Vec3d::Y } else { Vec3d::X };
        let t = helper.cross(n).normalize();
        (t, n.cross(t))
    }

    fn hit(spheres: &[Sphere], o: Vec3d, d: Vec3d) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (k, s) in spheres.iter().enumerate() {
            let oc = o - s.center;
            let half_b = oc.dot(d);
            let c = oc.length_squared() - s.radius * s.radius;
            let disc = half_b * half_b - c;
            if disc < 0.0 {
                continue;
            }
            let sq = disc.sqrt();
            for t in [-half_b - sq, -half_b + sq] {
                if t > 1e-6 * (1.0 + s.radius) && best.is_none_or(|(_, bt)| t < bt) {
                    best = Some((k, t));
                    break;
                }
            }
        }
        best
    }

    fn power(a: f64, b: f64) -> f64 {
        let (a2, b2) = (a * a, b * b);
        if a2 + b2 > 0.0 {
            a2 / (a2 + b2)
        } else {
            0.0
        }
    }

    /// Renders `WIDTH x HEIGHT` linear RGB, `surface(k)` giving sphere `k`'s material.
    pub fn render<'m>(
        spheres: &[Sphere],
        surface: &dyn Fn(usize) -> Box<dyn Surface + 'm>,
        sun: &Sun,
        seed: u64,
    ) -> Vec<RgbD> {
        let eye = Vec3d::new(0.0, 1.0, 5.0);
        let target = Vec3d::new(0.0, 0.6, 0.0);
        let forward = (target - eye).normalize();
        let right = forward.cross(Vec3d::Y).normalize();
        let upv = right.cross(forward);
        let tan_half = (20.0f64).to_radians().tan();
        let aspect = WIDTH as f64 / HEIGHT as f64;
        let mut image = vec![RgbD::ZERO; WIDTH * HEIGHT];
        for y in 0..HEIGHT {
            for x in 0..WIDTH {
                let pixel = (y * WIDTH + x) as u64;
                let mut sum = RgbD::ZERO;
                for s in 0..SPP {
                    // 24-bit uniforms: exact in f32, so both routes see the same numbers.
                    let u = |dim: u64| -> f64 {
                        (uniform(seed, pixel, s, dim) * (1u64 << 24) as f64).floor()
                            / (1u64 << 24) as f64
                    };
                    let sx = (2.0 * (x as f64 + u(0)) / WIDTH as f64 - 1.0) * tan_half * aspect;
                    let sy = (1.0 - 2.0 * (y as f64 + u(1)) / HEIGHT as f64) * tan_half;
                    let mut d = (forward + right * sx + upv * sy).normalize();
                    let mut o = eye;
                    let mut throughput = RgbD::ONE;
                    let mut last_pdf: Option<f64> = None; // None: camera ray
                    let mut radiance = RgbD::ZERO;
                    for depth in 0..DEPTH {
                        let dim = 2 + 6 * depth as u64;
                        let Some((k, t)) = hit(spheres, o, d) else {
                            let mut l = sky(d);
                            if d.dot(sun.dir) >= sun.cos_max {
                                let w = last_pdf.map_or(1.0, |p| power(p, sun.pdf()));
                                l += sun.radiance * w;
                            }
                            radiance += throughput * l;
                            break;
                        };
                        let p = o + d * t;
                        let n = (p - spheres[k].center) / spheres[k].radius;
                        let (tb, bb) = basis(n);
                        let to_local = |w: Vec3d| Vec3d::new(w.dot(tb), w.dot(bb), w.dot(n));
                        let to_world = |w: Vec3d| tb * w.x + bb * w.y + n * w.z;
                        let m = surface(k);
                        let wo = to_local(-d).normalize();
                        // Next-event estimation towards the sun.
                        let wl = sun.sample(u(dim), u(dim + 1));
                        if hit(spheres, p, wl).is_none() {
                            let wi = to_local(wl).normalize();
                            let (f, pdf) = m.eval_pdf(wo, wi);
                            if f != RgbD::ZERO {
                                let w = power(sun.pdf(), pdf);
                                radiance +=
                                    throughput * f * (wi.z.abs() * w / sun.pdf()) * sun.radiance;
                            }
                        }
                        let r = Vec3d::new(u(dim + 2), u(dim + 3), u(dim + 4));
                        let Some((wi, weight, pdf)) = m.sample(wo, r) else {
                            break;
                        };
                        throughput *= weight;
                        last_pdf = Some(pdf);
                        o = p;
                        d = to_world(wi).normalize();
                    }
                    sum += radiance;
                }
                image[y * WIDTH + x] = sum / SPP as f64;
            }
        }
        image
    }
}

#[test]
fn same_image_through_the_adapter_and_directly() {
    use host::*;
    let spheres = [
        Sphere {
            center: Vec3d::new(0.0, -1000.0, 0.0),
            radius: 1000.0,
        },
        Sphere {
            center: Vec3d::new(-0.75, 0.6, 0.0),
            radius: 0.6,
        },
        Sphere {
            center: Vec3d::new(0.75, 0.6, 0.0),
            radius: 0.6,
        },
    ];
    let ground = Lambert {
        kd: RgbF::new(0.5, 0.45, 0.4),
    };
    let mat = patina_material();
    let tarnished = PatinaBsdf::new(mat.clone(), &[0.8, 0.0]).unwrap();
    let patina = PatinaBsdf::new(mat.clone(), &[0.8, 12.0]).unwrap();
    let sun = Sun {
        dir: Vec3d::new(0.4, 0.8, 0.45).normalize(),
        cos_max: 3.0f64.to_radians().cos(),
        radiance: RgbD::splat(200.0),
    };
    let through_adapter = |k: usize| -> Box<dyn Surface + '_> {
        match k {
            0 => Box::new(ViaTrait(&ground)),
            1 => Box::new(ViaTrait(&tarnished)),
            _ => Box::new(ViaTrait(&patina)),
        }
    };
    let direct = |k: usize| -> Box<dyn Surface + '_> {
        match k {
            0 => Box::new(ViaTrait(&ground)),
            1 => Box::new(Direct(mat.at(&[0.8, 0.0]))),
            _ => Box::new(Direct(mat.at(&[0.8, 12.0]))),
        }
    };
    let a = render(&spheres, &through_adapter, &sun, 2024);
    let b = render(&spheres, &direct, &sun, 2024);
    let (mut max_abs, mut max_rel, mut mean) = (0.0f64, 0.0f64, 0.0f64);
    for (pa, pb) in a.iter().zip(&b) {
        assert!(pa.is_finite() && pb.is_finite());
        let d = (*pa - *pb).abs().max_element();
        max_abs = max_abs.max(d);
        max_rel = max_rel.max(d / pa.max_element().max(pb.max_element()).max(1e-3));
        mean += (pa.x + pa.y + pa.z) / 3.0;
    }
    mean /= a.len() as f64;
    // A different seed changes the image: the comparison is not vacuous.
    let c = render(&spheres, &through_adapter, &sun, 7);
    let seed_diff = a
        .iter()
        .zip(&c)
        .map(|(p, q)| (*p - *q).abs().max_element())
        .fold(0.0, f64::max);
    println!(
        "image {}x{} @ {} spp: mean {mean:.4}; adapter vs direct max |diff| {max_abs:.3e}, \
         max relative {max_rel:.3e}; another seed differs by up to {seed_diff:.3}",
        WIDTH, HEIGHT, SPP
    );
    assert!(mean > 0.05, "the scene is lit");
    assert!(seed_diff > 1e-2);
    assert!(
        max_rel < 1e-5,
        "adapter and direct differ by {max_rel} (relative)"
    );
}

// ---------------------------------------------------------------------------------------------
// Absorbed samples in a host that checks nothing

#[test]
fn absorbed_sample_ends_the_path_in_a_host_that_checks_nothing() {
    // The loop of the `bsdf` crate's `examples/pathtracer.rs`, reduced to what matters here: no
    // check of the sample; the path ends when a ray leaves the scene (or, after 5 bounces, by
    // Russian roulette on `bsdf |cos| / pdf`). Scene: one sphere of a black Patina material, so
    // every sample is absorbed. The dead path must leave at the first bounce, with a finite,
    // zero throughput.
    let black = LayeredMaterial::new(
        Substrate::diffuse([0.0, 0.0, 0.0]),
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let material = PatinaBsdf::new(black, &[]).unwrap();
    let hit_sphere = |o: Vec3d, d: Vec3d| -> Option<f64> {
        // Unit sphere at the origin, nearest t > 1e-6.
        let b = o.dot(d);
        let disc = b * b - (o.length_squared() - 1.0);
        if disc < 0.0 {
            return None;
        }
        let s = disc.sqrt();
        [-b - s, -b + s].into_iter().find(|&t| t > 1e-6)
    };
    for k in 0..64u64 {
        let mut origin = Vec3d::new(0.3 * (k as f64 / 64.0 - 0.5), 0.2, 5.0);
        let mut dir = (Vec3d::new(0.0, 0.0, 0.0) - origin).normalize();
        let mut factor = RgbD::ONE;
        let mut bounces = 0;
        while let Some(t) = hit_sphere(origin, dir) {
            bounces += 1;
            assert!(bounces <= 1, "the dead path hit the sphere again");
            let pos = origin + dir * t;
            let n = pos.normalize();
            let helper = if n.x.abs() > 0.9 { Vec3d::Y } else { Vec3d::X };
            let tx = helper.cross(n).normalize();
            let ty = n.cross(tx);
            let omega_o = Vec3d::new(-dir.dot(tx), -dir.dot(ty), -dir.dot(n));
            let s = material.sample_incoming(omega_o, rdf(5, k, bounces));
            assert!(patina_bsdf::is_absorbed(&s));
            factor *= s.bsdf * s.omega_i.z.abs() / s.pdf;
            origin = pos;
            dir = (tx * s.omega_i.x + ty * s.omega_i.y + n * s.omega_i.z).normalize();
        }
        assert_eq!(bounces, 1);
        assert_eq!(factor, RgbD::ZERO, "zero and finite, not NaN");
    }
}
