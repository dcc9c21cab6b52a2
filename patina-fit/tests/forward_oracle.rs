//! An independent oracle for the forward model's white-sky albedo.
//!
//! `ForwardModel::albedo` integrates `A = (1/π) ∫∫ f cos θo cos θi dωi dωo` with a small fixed
//! quadrature. The oracle here shares none of it: it builds the material itself (patina-core's
//! presets), calls only the BSDF's public `eval`, and integrates with a dense deterministic
//! product rule accumulated in `f64`:
//!
//! - `μo`, `μi`: composite Gauss-Legendre on the 31 panels between the nodes `j/31` of
//!   patina-core's albedo tables. The Physical coupling's exit factors `x(μ)`, `y(μ)` are
//!   interpolated linearly between those nodes, so the integrand has kinks exactly there and
//!   is smooth within each panel, where Gauss-Legendre converges fast;
//! - `φi` (relative to `wo`, which lies at `φ = 0`): the BSDF is isotropic and symmetric in
//!   `φ`, so `[0, π]` counted twice, composite Gauss-Legendre on panels that narrow towards
//!   the mirror azimuth `φ = π`, where the specular lobes peak.
//!
//! `A = 2 ∫₀¹ μo ρ(μo) dμo` with `ρ(μo) = 2 ∫₀¹ μi ∫₀^π f dφ dμi`.

use glam::{DVec3, Vec3};
use patina_core::materials::{self, Mineral};
use patina_core::{LayeredMaterial, SpecularCoupling};
use patina_fit::{ForwardModel, Gloss, Stack};

/// Gauss-Legendre nodes and weights on `[-1, 1]` (Newton on the three-term recurrence).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let k = k as f64;
                    (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
                }
                if n == 1 {
                    (p0, p1) = (1.0, x);
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// Composite Gauss-Legendre, `n` nodes on each panel between consecutive `breaks`.
fn composite(breaks: &[f64], n: usize) -> Vec<(f64, f64)> {
    let g = gauss_legendre(n);
    breaks
        .windows(2)
        .flat_map(|w| {
            let (a, b) = (w[0], w[1]);
            g.iter()
                .map(move |&(x, wt)| (a + (b - a) * (x + 1.0) / 2.0, wt * (b - a) / 2.0))
        })
        .collect()
}

/// Resolution of the oracle: Gauss-Legendre nodes per panel in `μo`, `μi` and `φ`.
#[derive(Clone, Copy, Debug)]
struct Res {
    mu_o: usize,
    mu_i: usize,
    phi: usize,
}

/// The reference resolution: 93 x 186 x 84 nodes, 1.45 million evaluations per albedo. Doubling
/// every count changes the albedos checked by 3e-8 (relative) at most.
const FINE: Res = Res {
    mu_o: 3,
    mu_i: 6,
    phi: 6,
};

/// Every count doubled, to show `FINE` converged.
const DOUBLE: Res = Res {
    mu_o: 6,
    mu_i: 12,
    phi: 12,
};

/// The cheap resolution of the default test: 62 x 93 x 42 nodes, 242 000 evaluations; within
/// 1e-5 of `DOUBLE` (4e-7 measured; checked by the slow test).
const CHEAP: Res = Res {
    mu_o: 2,
    mu_i: 3,
    phi: 3,
};

/// The table nodes `j/31` (patina-core's albedo tables have 32 nodes uniform in `μ`).
fn mu_breaks() -> Vec<f64> {
    (0..=31).map(|j| j as f64 / 31.0).collect()
}

/// Panels in `φ` on `[0, π]`, narrowing towards the mirror azimuth `π`.
fn phi_breaks() -> Vec<f64> {
    let pi = std::f64::consts::PI;
    [
        pi, 2.6, 2.2, 1.8, 1.4, 1.0, 0.7, 0.5, 0.35, 0.25, 0.16, 0.1, 0.05, 0.02, 0.0,
    ]
    .iter()
    .map(|d| pi - d)
    .collect()
}

struct Oracle {
    mu_o: Vec<(f64, f64)>,
    mu_i: Vec<(f64, f64)>,
    phi: Vec<(f64, f64)>,
}

impl Oracle {
    fn new(r: Res) -> Self {
        Oracle {
            mu_o: composite(&mu_breaks(), r.mu_o),
            mu_i: composite(&mu_breaks(), r.mu_i),
            phi: composite(&phi_breaks(), r.phi),
        }
    }

    /// Directional albedo `ρ(μo) = ∫ f cos θi dωi`.
    fn rho(&self, m: &LayeredMaterial<Vec3>, d: [f32; 2], mu_o: f64) -> DVec3 {
        let bsdf = m.at(&d);
        let wo = Vec3::new((1.0 - mu_o * mu_o).sqrt() as f32, 0.0, mu_o as f32);
        // The azimuths' sines and cosines, once.
        let phis: Vec<(f64, f64, f64)> = self
            .phi
            .iter()
            .map(|&(p, w)| (p.cos(), p.sin(), w))
            .collect();
        let mut acc = DVec3::ZERO;
        for &(mu_i, wm) in &self.mu_i {
            let s = (1.0 - mu_i * mu_i).sqrt();
            let mut ring = DVec3::ZERO;
            for &(c, sn, wp) in &phis {
                let wi = Vec3::new((s * c) as f32, (s * sn) as f32, mu_i as f32);
                ring += bsdf.eval(wo, wi).as_dvec3() * wp;
            }
            acc += ring * (2.0 * mu_i * wm);
        }
        acc
    }

    /// White-sky albedo, gloss included: `A = 2 ∫ μo ρ(μo) dμo`.
    fn albedo(&self, m: &LayeredMaterial<Vec3>, d: [f32; 2]) -> DVec3 {
        self.mu_o
            .iter()
            .map(|&(mu, w)| self.rho(m, d, mu) * (2.0 * mu * w))
            .sum()
    }

    /// The body alone: `2 ∫ μo diffuse_albedo(μo) dμo`.
    fn body(&self, m: &LayeredMaterial<Vec3>, d: [f32; 2]) -> DVec3 {
        let bsdf = m.at(&d);
        self.mu_o
            .iter()
            .map(|&(mu, w)| {
                let wo = Vec3::new((1.0 - mu * mu).sqrt() as f32, 0.0, mu as f32);
                bsdf.diffuse_albedo(wo).as_dvec3() * (2.0 * mu * w)
            })
            .sum()
    }
}

const COUPLINGS: [SpecularCoupling; 4] = [
    SpecularCoupling::Physical,
    SpecularCoupling::DorseyHanrahan,
    SpecularCoupling::Pharr,
    SpecularCoupling::RatioSquared,
];

const TOPS: [Mineral; 2] = [Mineral::Brochantite, Mineral::BlackCrust];

fn material(top: Mineral, c: SpecularCoupling) -> LayeredMaterial<Vec3> {
    materials::copper_under(&[Mineral::Cuprite, top], c).unwrap()
}

fn model(top: Mineral, c: SpecularCoupling, gloss: Gloss) -> ForwardModel {
    ForwardModel::new(Stack::new(top, c).unwrap().with_gloss(gloss)).unwrap()
}

/// Relative error per channel of the model against the oracle's value `o`; channels where the
/// oracle is ~0 (bare metal's body) are left out as `None`.
fn rel(q: Vec3, o: DVec3) -> [Option<f64>; 3] {
    core::array::from_fn(|k| (o[k] > 1e-4).then(|| (f64::from(q[k]) - o[k]) / o[k]))
}

/// Mean and worst relative error, per channel, of `gloss`'s model over a grid of thicknesses.
struct Bias {
    mean: DVec3,
    worst: DVec3,
}

fn bias(
    oracle: &Oracle,
    top: Mineral,
    c: SpecularCoupling,
    gloss: Gloss,
    cuprite: &[f32],
    tops: &[f32],
) -> Bias {
    let (m, model) = (material(top, c), model(top, c, gloss));
    let (mut sum, mut worst, mut n) = (DVec3::ZERO, DVec3::ZERO, [0usize; 3]);
    for &d0 in cuprite {
        for &d1 in tops {
            let d = [d0, d1];
            let o = match gloss {
                Gloss::Included => oracle.albedo(&m, d),
                Gloss::Excluded => oracle.body(&m, d),
            };
            for (k, r) in rel(model.albedo(d), o).into_iter().enumerate() {
                if let Some(r) = r {
                    sum[k] += r;
                    n[k] += 1;
                    if r.abs() > worst[k].abs() {
                        worst[k] = r;
                    }
                }
            }
        }
    }
    let mean = DVec3::from_array(core::array::from_fn(|k| sum[k] / n[k].max(1) as f64));
    Bias { mean, worst }
}

#[test]
fn gauss_legendre_integrates_polynomials_exactly() {
    // n nodes integrate x^k exactly for k <= 2n - 1: ∫₀¹ x^k dx = 1/(k+1).
    for n in [1, 3, 6, 12] {
        let q = composite(&[0.0, 1.0], n);
        for k in 0..2 * n {
            let s: f64 = q.iter().map(|(x, w)| x.powi(k as i32) * w).sum();
            assert!(
                (s - 1.0 / (k as f64 + 1.0)).abs() < 1e-13,
                "n {n} k {k}: {s}"
            );
        }
    }
}

#[test]
fn oracle_conserves_energy_for_a_white_lambertian() {
    // A check of the oracle's measure with a BSDF whose albedo is known exactly: a white
    // Lambertian substrate, no layer, has A = 1.
    let m = LayeredMaterial::new(
        patina_core::bsdf::Substrate::Diffuse { albedo: Vec3::ONE },
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let a = Oracle::new(CHEAP).albedo(&m, [0.0, 0.0]);
    assert!((a - DVec3::ONE).abs().max_element() < 1e-6, "{a}"); // f32 evaluation
}

/// The default tier: a few stacks and thicknesses (bare metal, thin and thick cuprite, a green
/// and a black top) at the oracle's cheap resolution.
#[test]
fn forward_model_matches_the_oracle() {
    let oracle = Oracle::new(CHEAP);
    for (top, c, d) in [
        (Mineral::Brochantite, SpecularCoupling::Physical, [0.0, 0.0]),
        (Mineral::Brochantite, SpecularCoupling::Physical, [0.8, 0.0]),
        (
            Mineral::Brochantite,
            SpecularCoupling::DorseyHanrahan,
            [0.3, 4.0],
        ),
        (Mineral::BlackCrust, SpecularCoupling::Pharr, [0.1, 1.0]),
        (Mineral::BlackCrust, SpecularCoupling::Physical, [2.0, 40.0]),
    ] {
        let q = model(top, c, Gloss::Included).albedo(d);
        let o = oracle.albedo(&material(top, c), d);
        for r in rel(q, o).into_iter().flatten() {
            // The midpoint rule in μo² and unshifted van der Corput points read up to 1.5% off
            // here (-1.3% and +1.5% at bare copper and 0.8 µm of cuprite).
            assert!(
                r.abs() <= 5e-3,
                "{} {c:?} {d:?}: model {q} vs oracle {o}",
                top.name()
            );
        }
    }
}

/// The grid, all four couplings, both tops, with and without the gloss: the mean error
/// per channel within 0.1%, the worst within 0.5%; and the oracle's own convergence.
#[test]
#[ignore = "slow tier (35 s): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn forward_model_bias_on_the_grid_is_within_tolerance() {
    let (cheap, fine, double) = (Oracle::new(CHEAP), Oracle::new(FINE), Oracle::new(DOUBLE));
    for top in TOPS {
        let m = material(top, SpecularCoupling::Physical);
        for d in [[0.0, 0.0], [0.1, 1.0]] {
            let (a, b, c) = (
                cheap.albedo(&m, d),
                fine.albedo(&m, d),
                double.albedo(&m, d),
            );
            assert!(
                ((b - c) / c).abs().max_element() < 1e-6,
                "{d:?}: {b} vs {c}"
            );
            assert!(
                ((a - c) / c).abs().max_element() < 1e-5,
                "{d:?}: {a} vs {c}"
            );
            println!(
                "{d:?}: cheap {:.1e}, fine {:.1e}",
                ((a - c) / c).abs().max_element(),
                ((b - c) / c).abs().max_element()
            );
        }
    }
    let cuprite = [0.0f32, 0.05, 0.1, 0.3, 0.8, 2.0];
    let tops = [0.0f32, 1.0, 4.0, 12.0, 40.0];
    let (mut sum, mut worst, mut n) = (DVec3::ZERO, 0.0f64, 0.0);
    for gloss in [Gloss::Included, Gloss::Excluded] {
        for top in TOPS {
            for c in COUPLINGS {
                let b = bias(&cheap, top, c, gloss, &cuprite, &tops);
                sum += b.mean;
                n += 1.0;
                worst = worst.max(b.worst.abs().max_element());
            }
        }
    }
    let mean = sum / n;
    assert!(mean.abs().max_element() <= 1e-3, "mean {mean}");
    assert!(worst <= 5e-3, "worst {worst}");
}

/// Prints the model's bias on the grid, per stack and channel.
/// `cargo test --release -p patina-fit --test forward_oracle -- --ignored --nocapture print_`
#[test]
#[ignore = "measurement printer: run it in release with --nocapture"]
fn print_forward_model_bias() {
    let oracle = Oracle::new(FINE);
    let cuprite = [0.0f32, 0.05, 0.1, 0.3, 0.8, 2.0];
    let tops = [0.0f32, 1.0, 4.0, 12.0, 40.0];
    let pct = |v: DVec3| {
        format!(
            "({:+.3}, {:+.3}, {:+.3})",
            100.0 * v.x,
            100.0 * v.y,
            100.0 * v.z
        )
    };
    for gloss in [Gloss::Included, Gloss::Excluded] {
        for top in TOPS {
            for c in COUPLINGS {
                let b = bias(&oracle, top, c, gloss, &cuprite, &tops);
                println!(
                    "{gloss:?} {:<11} {c:<14?} n {:4}  mean % {}  worst % {}",
                    top.name(),
                    model(top, c, gloss).quadrature_size(),
                    pct(b.mean),
                    pct(b.worst)
                );
            }
        }
    }
}
