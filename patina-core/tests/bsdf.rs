//! Tests of the layered BSDF in the style of Mitsuba 3 (`chi2.py`) and pbrt-v4
//! (`bsdfs_test.cpp`), docs/reference.md §7: a chi-square test of `sample` against `pdf`, the energy
//! and white-furnace tests, consistency of `sample` with `eval`/`pdf`, reciprocity, the
//! zero-thickness limit, degenerate inputs and input validation.
//!
//! Run the longer variants (more outgoing directions) with `cargo test -- --ignored`.

// `!(x > 0.0)` is deliberate: NaN counts as below the horizon.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use glam::{Vec2, Vec3};
use patina_core::bsdf::{
    fresnel, microfacet, Fresnel, Interface, Layer, LayeredBsdf, LayeredMaterial, Lobe,
    SpecularCoupling, Substrate,
};
use patina_core::km::{Km, Optics};
use patina_core::materials::{copper_under, Mineral};
use patina_core::optics::{self, film_table::FilmTable};
use patina_core::{materials, BsdfError};
use patina_testkit::gamma_q;
use std::f64::consts::PI;
use std::sync::OnceLock;

const MODELS: [SpecularCoupling; 4] = [
    SpecularCoupling::DorseyHanrahan,
    SpecularCoupling::Pharr,
    SpecularCoupling::RatioSquared,
    SpecularCoupling::Physical,
];

// ---------------------------------------------------------------------------------------------
// Deterministic randomness: a counter-based hash (SplitMix64 finaliser) of (seed, index).

fn hash(seed: u64, i: u64) -> u64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i)
        .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn u01(seed: u64, i: u64) -> f32 {
    (hash(seed, i) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

// ---------------------------------------------------------------------------------------------
// Materials under test.

fn ggx(alpha: f32, ior: f32) -> Interface {
    Interface {
        lobe: Lobe::Ggx { alpha },
        fresnel: Fresnel::Dielectric { ior },
    }
}

/// Copper / cuprite / brochantite from the presets.
fn preset_stack(c: SpecularCoupling) -> LayeredMaterial<Vec3> {
    LayeredMaterial::new(
        materials::copper().substrate(),
        &[
            materials::cuprite().layer(),
            materials::brochantite().layer(),
        ],
        c,
    )
    .unwrap()
}

/// A 2003-style stack: Phong interfaces (one Schlick), over a coloured diffuse substrate.
fn phong_stack(c: SpecularCoupling) -> LayeredMaterial<Vec3> {
    LayeredMaterial::new(
        Substrate::Diffuse {
            albedo: Vec3::new(0.7, 0.5, 0.3),
        },
        &[
            Layer {
                km: Km::new(Vec3::new(0.5, 0.8, 1.2), Vec3::splat(0.6)).unwrap(),
                interface: Interface {
                    lobe: Lobe::Phong { exponent: 60.0 },
                    fresnel: Fresnel::Schlick { f0: 0.2 },
                },
            },
            Layer {
                km: Km::new(Vec3::new(0.05, 0.02, 0.04), Vec3::splat(0.3)).unwrap(),
                interface: Interface {
                    lobe: Lobe::Phong { exponent: 15.0 },
                    fresnel: Fresnel::Dielectric { ior: 1.6 },
                },
            },
        ],
        c,
    )
    .unwrap()
}

/// White substrate, non-absorbing layers (all of index 1.5, so buried interfaces are
/// index-matched), a GGX top: the white furnace.
fn white_furnace(alpha: f32, layers: usize) -> LayeredMaterial<Vec3> {
    let layer = Layer {
        km: Km::new(Vec3::ZERO, Vec3::new(0.5, 1.0, 2.0)).unwrap(),
        interface: ggx(alpha, 1.5),
    };
    LayeredMaterial::new(
        Substrate::Diffuse { albedo: Vec3::ONE },
        &vec![layer; layers],
        SpecularCoupling::Physical,
    )
    .unwrap()
}

// ---------------------------------------------------------------------------------------------
// Chi-square machinery (after Mitsuba 3's chi2.py: histogram of samples on a (θ, φ) grid against
// the integrated pdf, cells with expected count < 5 pooled, Sidak-corrected significance).

const THETA_BINS: usize = 32;
const PHI_BINS: usize = 64;
const SAMPLES: u64 = 1_000_000;
/// Tests at significance 1%, Sidak-corrected for the number of chi-square tests in the suite.
const SUITE_TESTS: f64 = 48.0;

/// Returns the p-value of the chi-square test of `sample` against `pdf` for `wo`.
fn chi2_p_value(bsdf: &LayeredBsdf<'_, Vec3>, wo: Vec3, seed: u64) -> f64 {
    let cells = THETA_BINS * PHI_BINS;
    let mut observed = vec![0.0f64; cells + 1]; // last: samples that returned None
    let dtheta = std::f32::consts::FRAC_PI_2 / THETA_BINS as f32;
    let dphi = std::f32::consts::TAU / PHI_BINS as f32;
    for i in 0..SAMPLES {
        let (a, b, c) = (u01(seed, 3 * i), u01(seed, 3 * i + 1), u01(seed, 3 * i + 2));
        match bsdf.sample(wo, a, Vec2::new(b, c)) {
            Some(s) => {
                assert!(
                    s.wi.z > 0.0 && s.pdf > 0.0,
                    "sample below horizon or zero pdf: {s:?}"
                );
                let theta = s.wi.z.clamp(-1.0, 1.0).acos();
                let phi = s.wi.y.atan2(s.wi.x).rem_euclid(std::f32::consts::TAU);
                let ti = ((theta / dtheta) as usize).min(THETA_BINS - 1);
                let pi = ((phi / dphi) as usize).min(PHI_BINS - 1);
                observed[ti * PHI_BINS + pi] += 1.0;
            }
            None => observed[cells] += 1.0,
        }
    }
    // Expected counts: the pdf integrated over each cell by an 8x8 midpoint rule in (θ, φ).
    let sub = 8;
    let mut expected = vec![0.0f64; cells + 1];
    let mut total = 0.0;
    for ti in 0..THETA_BINS {
        for pi in 0..PHI_BINS {
            let mut acc = 0.0f64;
            for a in 0..sub {
                let theta = (ti as f32 + (a as f32 + 0.5) / sub as f32) * dtheta;
                for b in 0..sub {
                    let phi = (pi as f32 + (b as f32 + 0.5) / sub as f32) * dphi;
                    let wi = Vec3::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    );
                    acc += bsdf.pdf(wo, wi) as f64 * theta.sin() as f64;
                }
            }
            let e = acc * (dtheta * dphi) as f64 / (sub * sub) as f64 * SAMPLES as f64;
            expected[ti * PHI_BINS + pi] = e;
            total += e;
        }
    }
    assert!(
        total <= SAMPLES as f64 * 1.002,
        "pdf integrates to {} > 1",
        total / SAMPLES as f64
    );
    expected[cells] = (SAMPLES as f64 - total).max(0.0);
    // Pool cells with expected count below 5; any sample where the pdf is zero fails outright.
    let (mut chi2, mut dof) = (0.0f64, 0usize);
    let (mut pool_o, mut pool_e) = (0.0f64, 0.0f64);
    for (cell, (o, e)) in observed.iter().zip(&expected).enumerate() {
        // (The last cell, samples that returned None, legitimately has expected count ~0 when
        // almost no mass falls below the horizon.)
        if *e == 0.0 && *o > 0.0 && cell < cells {
            panic!(
                "{o} samples in cell {cell} (theta bin {}, phi bin {}) where the pdf is zero",
                cell / PHI_BINS,
                cell % PHI_BINS
            );
        }
        if *e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            chi2 += (o - e) * (o - e) / e;
            dof += 1;
        }
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    }
    let dof = dof.saturating_sub(1).max(1);
    gamma_q(dof as f64 / 2.0, chi2 / 2.0)
}

fn assert_chi2(bsdf: &LayeredBsdf<'_, Vec3>, wo: Vec3, seed: u64, what: &str) {
    let alpha = 1.0 - (1.0 - 0.01f64).powf(1.0 / SUITE_TESTS);
    let p = chi2_p_value(bsdf, wo, seed);
    eprintln!("{what}, wo = {wo}: p = {p:.4}");
    assert!(
        p > alpha,
        "{what}, wo = {wo}: chi-square p-value {p:.3e} < {alpha:.3e}"
    );
}

#[test]
fn chi2_statistics_are_correct() {
    // Q(k/2, x/2) is the chi-square survival function: known values.
    assert!((gamma_q(1.0, 1.0) - (-1.0f64).exp()).abs() < 1e-12); // dof 2, x = 2
    assert!((gamma_q(0.5, 3.841_458_820_694_124 / 2.0) - 0.05).abs() < 1e-9); // dof 1, 95%
    assert!((gamma_q(50.0, 124.342_113_404_4 / 2.0) - 0.05).abs() < 1e-6); // dof 100, 95%
}

fn chi2_suite(directions: &[(f32, f32)]) {
    for (m, model) in MODELS.into_iter().enumerate() {
        let preset = preset_stack(model);
        let phong = phong_stack(model);
        for (k, &(theta, phi)) in directions.iter().enumerate() {
            let wo = dir(theta, phi);
            let seed = (m * 100 + k) as u64;
            // Thin enough that every lobe (top, buried, metal, diffuse) carries weight.
            assert_chi2(
                &preset.at(&[0.2, 1.5]),
                wo,
                seed,
                &format!("{model:?} preset stack"),
            );
            assert_chi2(
                &phong.at(&[1.0, 0.5]),
                wo,
                seed + 50,
                &format!("{model:?} Phong stack"),
            );
        }
    }
}

#[test]
fn chi2_sample_matches_pdf() {
    chi2_suite(&[(30.0, 20.0), (72.0, 200.0)]);
}

#[test]
#[ignore = "slow: more outgoing directions"]
fn chi2_sample_matches_pdf_more_directions() {
    chi2_suite(&[
        (0.0, 0.0),
        (10.0, 90.0),
        (45.0, 300.0),
        (60.0, 0.0),
        (85.0, 45.0),
    ]);
}

// ---------------------------------------------------------------------------------------------
// Energy.

/// Directional albedo `∫ f cos θi dωi` by stratified sampling with `n²` samples.
fn albedo(bsdf: &LayeredBsdf<'_, Vec3>, wo: Vec3, n: usize) -> Vec3 {
    let mut acc = [0.0f64; 3];
    let golden = 0.618_033_988_749_895f64;
    for i in 0..n {
        for j in 0..n {
            let idx = (i * n + j) as u64;
            let u = Vec2::new(
                (i as f32 + u01(7, 2 * idx)) / n as f32,
                (j as f32 + u01(7, 2 * idx + 1)) / n as f32,
            );
            let ul = ((idx as f64 * golden) % 1.0) as f32;
            if let Some(s) = bsdf.sample(wo, ul, u) {
                for (a, w) in acc.iter_mut().zip(s.weight.to_array()) {
                    *a += w as f64;
                }
            }
        }
    }
    Vec3::from_array(acc.map(|a| (a / (n * n) as f64) as f32))
}

const ENERGY_DIRS: [(f32, f32); 5] = [
    (0.0, 0.0),
    (30.0, 10.0),
    (60.0, 100.0),
    (80.0, 0.0),
    (88.0, 250.0),
];

#[test]
fn albedo_never_exceeds_one_for_physical() {
    let configs: Vec<(LayeredMaterial<Vec3>, Vec<f32>)> = vec![
        (preset_stack(SpecularCoupling::Physical), vec![0.2, 1.5]),
        (preset_stack(SpecularCoupling::Physical), vec![0.8, 12.0]),
        (preset_stack(SpecularCoupling::Physical), vec![0.02, 0.0]),
        (phong_stack(SpecularCoupling::Physical), vec![1.0, 0.5]),
        (white_furnace(0.05, 1), vec![3.0]),
        (
            // White substrate and clear layers with *different* indices: buried interfaces
            // reflect, the bound must still hold.
            LayeredMaterial::new(
                Substrate::Diffuse { albedo: Vec3::ONE },
                &[
                    Layer {
                        km: Km::new(Vec3::ZERO, Vec3::splat(0.2)).unwrap(),
                        interface: ggx(0.1, 2.9),
                    },
                    Layer {
                        km: Km::new(Vec3::ZERO, Vec3::splat(0.1)).unwrap(),
                        interface: ggx(0.3, 1.3),
                    },
                ],
                SpecularCoupling::Physical,
            )
            .unwrap(),
            vec![1.0, 1.0],
        ),
        (
            // Clear layers over a white rough "metal" (k = 0, eta large: a near-perfect mirror).
            LayeredMaterial::new(
                Substrate::Conductor {
                    eta: Vec3::splat(0.05),
                    k: Vec3::splat(8.0),
                    alpha: 0.2,
                },
                &[Layer {
                    km: Km::new(Vec3::ZERO, Vec3::splat(0.05)).unwrap(),
                    interface: ggx(0.4, 1.5),
                }],
                SpecularCoupling::Physical,
            )
            .unwrap(),
            vec![0.5],
        ),
    ];
    for (ci, (mat, d)) in configs.iter().enumerate() {
        let bsdf = mat.at(d);
        for (theta, phi) in ENERGY_DIRS {
            let a = albedo(&bsdf, dir(theta, phi), 400);
            assert!(
                a.max_element() <= 1.0 + 1e-3,
                "config {ci}, theta {theta}: albedo {a}"
            );
            assert!(a.min_element() >= 0.0);
        }
    }
}

#[test]
fn albedo_of_preset_stacks_at_most_one_for_every_model() {
    // The classical models do not conserve energy in general (see the next test), but with the
    // presets' absorbing layers they stay below 1.
    for model in MODELS {
        let mat = preset_stack(model);
        for d in [[0.2, 1.5], [0.8, 12.0], [0.05, 0.0]] {
            let bsdf = mat.at(&d);
            for (theta, phi) in ENERGY_DIRS {
                let a = albedo(&bsdf, dir(theta, phi), 250);
                assert!(
                    a.max_element() <= 1.0 + 1e-3,
                    "{model:?} {d:?} theta {theta}: {a}"
                );
            }
        }
    }
}

#[test]
fn classical_models_overshoot_where_physical_does_not() {
    // A white diffuse substrate under a clear glossy layer: DH96 adds the Fresnel highlight to a
    // diffuse albedo of 1.
    let layer = Layer {
        km: Km::new(Vec3::ZERO, Vec3::ONE).unwrap(),
        interface: ggx(0.2, 1.5),
    };
    let sub = Substrate::Diffuse { albedo: Vec3::ONE };
    let dh = LayeredMaterial::new(sub, &[layer], SpecularCoupling::DorseyHanrahan).unwrap();
    let a = albedo(&dh.at(&[2.0]), dir(70.0, 0.0), 200);
    assert!(a.min_element() > 1.05, "DH96 albedo {a}");
}

#[test]
fn white_furnace_is_one_for_physical() {
    for (alpha, layers, d) in [
        (0.05f32, 1usize, vec![2.0f32]),
        (0.3, 1, vec![0.5]),
        (0.8, 1, vec![10.0]),
        (0.3, 3, vec![1.0, 0.3, 4.0]),
        (0.3, 3, vec![1.0, 0.0, 0.0]), // upper layers absent: layer 0 is the top
    ] {
        let mat = white_furnace(alpha, layers);
        let bsdf = mat.at(&d);
        for (theta, phi) in ENERGY_DIRS {
            let a = albedo(&bsdf, dir(theta, phi), 300);
            for c in 0..3 {
                assert!(
                    (a[c] - 1.0).abs() < 0.01,
                    "alpha {alpha}, {d:?}, theta {theta}: albedo {a}"
                );
            }
        }
    }
}

/// Directional albedo `∫ f cos θi dωi` by a plain midpoint rule in (cos θi, φi) on `eval` alone,
/// in f64: independent of the sampler, the pdf and the lobe-selection probabilities.
fn albedo_by_quadrature(bsdf: &LayeredBsdf<'_, Vec3>, wo: Vec3, n_mu: usize) -> [f64; 3] {
    let n_phi = 2 * n_mu;
    let mut acc = [0.0f64; 3];
    for i in 0..n_mu {
        let mu = (i as f64 + 0.5) / n_mu as f64;
        let st = (1.0 - mu * mu).sqrt();
        for j in 0..n_phi {
            let ph = (j as f64 + 0.5) / n_phi as f64 * std::f64::consts::TAU;
            let wi = Vec3::new((st * ph.cos()) as f32, (st * ph.sin()) as f32, mu as f32);
            for (a, f) in acc.iter_mut().zip(bsdf.eval(wo, wi).to_array()) {
                *a += f as f64 * mu;
            }
        }
    }
    acc.map(|a| a * std::f64::consts::TAU / (n_mu * n_phi) as f64)
}

#[test]
fn white_furnace_is_one_when_buried_interfaces_reflect() {
    // Nothing absorbs: a white substrate under clear layers of different indices. Energy
    // conservation then demands an albedo of exactly 1 at every angle, however much the buried
    // interfaces reflect (a 1-D adding of two Fresnel interfaces over a white Lambertian gives
    // R + T = 1 direction by direction). Before the buried lobes' escape entered the diffuse
    // term, n = 2.9 under n = 1.3 gave 0.777 at normal incidence.
    let clear = |s: f32, alpha: f32, ior: f32| Layer {
        km: Km::new(Vec3::ZERO, Vec3::splat(s)).unwrap(),
        interface: ggx(alpha, ior),
    };
    let white = Substrate::Diffuse { albedo: Vec3::ONE };
    let stacks = [
        (
            vec![clear(0.2, 0.1, 2.9), clear(0.1, 0.3, 1.3)],
            vec![1.0, 1.0],
        ),
        (
            vec![clear(0.2, 0.3, 2.9), clear(0.1, 0.3, 1.3)],
            vec![1.0, 1.0],
        ),
        // A low index under a high one, three layers, the middle one thin (partly present).
        (
            vec![
                clear(0.5, 0.2, 1.4),
                clear(0.0, 0.25, 2.4),
                clear(1.0, 0.3, 1.6),
            ],
            vec![2.0, 0.05, 1.0],
        ),
        // The top layer itself thin: its interface only partly present.
        (
            vec![clear(0.2, 0.2, 2.9), clear(0.1, 0.3, 1.5)],
            vec![1.0, 0.04],
        ),
    ];
    for (si, (layers, d)) in stacks.iter().enumerate() {
        let mat = LayeredMaterial::new(white, layers, SpecularCoupling::Physical).unwrap();
        let bsdf = mat.at(d);
        for (theta, phi) in ENERGY_DIRS {
            let a = albedo_by_quadrature(&bsdf, dir(theta, phi), 500);
            for c in a {
                assert!(
                    (c - 1.0).abs() < 4e-3,
                    "stack {si}, theta {theta}: albedo {a:?}"
                );
            }
        }
    }
}

/// Unpolarised Fresnel reflectance from index `n1` into `n2` at incidence cosine `ci`, and the
/// refracted cosine (f64, Born & Wolf; 1 and 0 under total internal reflection).
fn fresnel_f64(ci: f64, n1: f64, n2: f64) -> (f64, f64) {
    let s2 = (n1 / n2).powi(2) * (1.0 - ci * ci);
    if s2 >= 1.0 {
        return (1.0, 0.0);
    }
    let ct = (1.0 - s2).sqrt();
    let rs = (n1 * ci - n2 * ct) / (n1 * ci + n2 * ct);
    let rp = (n2 * ci - n1 * ct) / (n2 * ci + n1 * ct);
    (0.5 * (rs * rs + rp * rp), ct)
}

/// Directional albedo of air | clear n1 | clear n2 | Lambertian `a` with smooth interfaces, by
/// adding (f64): per direction, the two interfaces' reflectances and transmittances with their
/// inter-reflections and refraction (Snell); below them the Lambertian makes the light diffuse,
/// and the stack's hemispherical reflectance and transmittance from below close the series.
fn two_smooth_interfaces_over_lambertian(mu: f64, n1: f64, n2: f64, a: f64) -> f64 {
    // From air: interface a (air/n1), then b (n1/n2), inter-reflected.
    let (fa, c1) = fresnel_f64(mu, 1.0, n1);
    let (fb, _) = fresnel_f64(c1, n1, n2);
    let den = 1.0 - fa * fb;
    let r_spec = fa + (1.0 - fa).powi(2) * fb / den;
    let t_down = (1.0 - fa) * (1.0 - fb) / den;
    // From below, diffuse: cosine-weighted means over the hemisphere in n2.
    let steps = 20_000;
    let (mut r_up, mut t_up) = (0.0, 0.0);
    for i in 0..steps {
        let m = (i as f64 + 0.5) / steps as f64;
        let (fb, c1) = fresnel_f64(m, n2, n1);
        let (r, t) = if fb >= 1.0 {
            (1.0, 0.0)
        } else {
            let (fa, _) = fresnel_f64(c1, n1, 1.0);
            let den = 1.0 - fa * fb;
            (
                fb + (1.0 - fb).powi(2) * fa / den,
                (1.0 - fa) * (1.0 - fb) / den,
            )
        };
        r_up += r * 2.0 * m / steps as f64;
        t_up += t * 2.0 * m / steps as f64;
    }
    r_spec + t_down * a * t_up / (1.0 - a * r_up)
}

#[test]
fn physical_matches_adding_of_smooth_clear_interfaces_near_normal() {
    // Nearly smooth interfaces (GGX 0.02), clear non-scattering layers, a grey Lambertian: the
    // adding reference above is exact physics for smooth interfaces. Near normal incidence the
    // Physical model agrees; towards grazing it reflects too much, because buried lobes are
    // evaluated at the outside angles instead of the refracted ones (module docs). Before the
    // diffuse fold knew total internal reflection in a dense buried layer, n = 2.9 under 1.3
    // over a = 0.5 gave 0.43 against 0.23 at normal incidence.
    let clear = |alpha: f32, ior: f32| Layer {
        km: Km::new(Vec3::ZERO, Vec3::ZERO).unwrap(),
        interface: ggx(alpha, ior),
    };
    // With the denser layer on top, only the specular part is checked (black substrate): the
    // diffuse escape there is underestimated (module docs).
    for (n_below, n_above, albedos) in [
        (2.9f32, 1.3f32, &[0.0f32, 0.2, 0.5][..]),
        (1.77, 1.3, &[0.0, 0.5][..]),
        (1.4, 2.4, &[0.0][..]),
    ] {
        for &a in albedos {
            let mat = LayeredMaterial::new(
                Substrate::Diffuse {
                    albedo: Vec3::splat(a),
                },
                &[clear(0.02, n_below), clear(0.02, n_above)],
                SpecularCoupling::Physical,
            )
            .unwrap();
            let bsdf = mat.at(&[1.0, 1.0]);
            for theta in [0.0f32, 30.0] {
                let want = two_smooth_interfaces_over_lambertian(
                    f64::from(theta.to_radians().cos()),
                    f64::from(n_above),
                    f64::from(n_below),
                    f64::from(a),
                );
                let got = f64::from(albedo(&bsdf, dir(theta, 0.0), 300).x);
                println!(
                    "n {n_below} under {n_above}, a {a}, theta {theta}: {got:.4} vs {want:.4}"
                );
                assert!(
                    (got - want).abs() < 0.015,
                    "n {n_below} under {n_above}, a {a}, theta {theta}: {got} vs {want}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Consistency, reciprocity.

/// Cu₂O on copper's interference table, built once for every test that needs it.
fn cu2o_film() -> &'static FilmTable {
    static TABLE: OnceLock<FilmTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        FilmTable::new(
            &optics::measured::cuprite_nk(),
            &optics::measured::copper_johnson_christy(),
            0.1,
        )
    })
}

/// Copper under cuprite, with and without the cuprite's thin-film interference.
fn film_pair(c: SpecularCoupling) -> (LayeredMaterial<Vec3>, LayeredMaterial<Vec3>) {
    let plain = copper_under(&[Mineral::Cuprite], c).unwrap();
    let film = plain.clone().with_thin_film(cu2o_film().clone()).unwrap();
    (plain, film)
}

fn all_bsdfs() -> Vec<(String, LayeredMaterial<Vec3>, Vec<f32>)> {
    let mut v = Vec::new();
    for model in MODELS {
        for d in [0.02f32, 0.25] {
            v.push((
                format!("{model:?} thin film {d} µm"),
                film_pair(model).1,
                vec![d],
            ));
        }
        v.push((
            format!("{model:?} preset thin"),
            preset_stack(model),
            vec![0.2, 1.5],
        ));
        v.push((
            format!("{model:?} preset thick"),
            preset_stack(model),
            vec![0.8, 12.0],
        ));
        v.push((
            format!("{model:?} phong"),
            phong_stack(model),
            vec![1.0, 0.5],
        ));
    }
    v
}

#[test]
fn sample_returns_eval_and_pdf() {
    for (name, mat, d) in all_bsdfs() {
        let bsdf = mat.at(&d);
        let mut n = 0;
        for i in 0..4000u64 {
            let wo = dir(89.0 * u01(1, 4 * i), 360.0 * u01(1, 4 * i + 1));
            let Some(s) = bsdf.sample(
                wo,
                u01(2, i),
                Vec2::new(u01(1, 4 * i + 2), u01(1, 4 * i + 3)),
            ) else {
                continue;
            };
            n += 1;
            let f = bsdf.eval(wo, s.wi);
            let p = bsdf.pdf(wo, s.wi);
            assert!(
                (s.f - f).abs().max_element() <= 1e-5 * (1.0 + f.max_element()),
                "{name}: {s:?} vs {f}"
            );
            assert!((s.pdf - p).abs() <= 1e-5 * p, "{name}: {} vs {p}", s.pdf);
            let w = f * s.wi.z / p;
            assert!((s.weight - w).abs().max_element() <= 1e-5 * (1.0 + w.max_element()));
            assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0);
            assert!((s.wi.length() - 1.0).abs() < 1e-5);
        }
        assert!(n > 3000, "{name}: only {n} samples");
    }
}

#[test]
fn directions_need_not_be_unit_length() {
    // The contract: eval, pdf and sample normalise their inputs; sampled wi is unit length.
    for (name, mat, d) in all_bsdfs() {
        let bsdf = mat.at(&d);
        for i in 0..300u64 {
            let wo = dir(85.0 * u01(5, 3 * i), 360.0 * u01(5, 3 * i + 1));
            let (ul, u) = (u01(6, i), Vec2::new(u01(7, i), u01(8, i)));
            let Some(s) = bsdf.sample(wo, ul, u) else {
                continue;
            };
            for k in [1e-30f32, 1e-3, 0.5, 3.0, 1e30] {
                let t = bsdf
                    .sample(wo * k, ul, u)
                    .expect("same sample for a scaled wo");
                assert!((t.wi.length() - 1.0).abs() < 1e-5, "{name}: |wi| {}", t.wi);
                assert!(
                    (t.wi - s.wi).length() < 1e-4,
                    "{name} k {k}: {t:?} vs {s:?}"
                );
                assert!((t.pdf - s.pdf).abs() <= 1e-3 * s.pdf, "{name} k {k}");
                let (f, fs) = (bsdf.eval(wo * k, s.wi * (2.0 / k)), bsdf.eval(wo, s.wi));
                assert!(
                    (f - fs).abs().max_element() <= 1e-3 * (1e-3 + fs.max_element()),
                    "{name} k {k}: {f} vs {fs}"
                );
                let p = bsdf.pdf(wo * k, s.wi * k);
                assert!((p - s.pdf).abs() <= 1e-3 * s.pdf, "{name} k {k}: {p}");
            }
        }
    }
}

#[test]
fn every_model_is_reciprocal() {
    for (name, mat, d) in all_bsdfs() {
        let bsdf = mat.at(&d);
        for i in 0..2000u64 {
            let a = dir(89.5 * u01(3, 4 * i), 360.0 * u01(3, 4 * i + 1));
            let b = dir(89.5 * u01(3, 4 * i + 2), 360.0 * u01(3, 4 * i + 3));
            let (fab, fba) = (bsdf.eval(a, b), bsdf.eval(b, a));
            let scale = 1e-4 * (1e-3 + fab.max_element());
            assert!(
                (fab - fba).abs().max_element() <= scale,
                "{name}: f({a}, {b}) = {fab}, reversed {fba}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Thin-film interference.

#[test]
fn thin_film_changes_the_value_only() {
    // The film multiplies the specular value by its interference factor: `sample` draws the
    // same directions with the same pdf; at zero thickness and from the table's end on the
    // BSDF is bit for bit the one without a film.
    for model in MODELS {
        let (plain, film) = film_pair(model);
        for d in [0.0f32, 0.03, 0.12, 0.31, 2.0] {
            let (a, b) = (plain.at(&[d]), film.at(&[d]));
            let mut differs = false;
            for i in 0..500u64 {
                let wo = dir(85.0 * u01(21, 4 * i), 360.0 * u01(21, 4 * i + 1));
                let (ul, u) = (
                    u01(22, i),
                    Vec2::new(u01(21, 4 * i + 2), u01(21, 4 * i + 3)),
                );
                let (sa, sb) = (a.sample(wo, ul, u), b.sample(wo, ul, u));
                let (Some(sa), Some(sb)) = (sa, sb) else {
                    assert!(sa.is_none() && sb.is_none(), "{model:?} {d}");
                    continue;
                };
                assert_eq!((sa.wi, sa.pdf), (sb.wi, sb.pdf), "{model:?} {d} µm");
                assert_eq!(a.pdf(wo, sa.wi), b.pdf(wo, sa.wi));
                differs |= sa.f != sb.f;
                if d == 0.0 || d >= 0.3 {
                    assert_eq!(sa.f, sb.f, "{model:?} {d} µm");
                }
            }
            assert_eq!(differs, d > 0.0 && d < 0.3, "{model:?} {d} µm");
        }
    }
}

#[test]
fn thin_film_colours_the_mirror_reflection_by_its_interference() {
    // Seen along the normal, the mirror reflection of a thin film on copper is the metal's
    // times the film's tint: the ratio of eval at the mirror direction with the film to eval of
    // the bare metal is the table's film reflectance over its bare-metal reflectance (up to
    // bilinear interpolation between nodes, exact here on a node). And those colours are the
    // interference sequence: at 20 nm the deep red of the first tarnish (green and blue
    // cancelled), at 130 nm a blue-green (red cancelled); the table's uniform-film colours
    // are checked against tmm by `tools/optics/check_optics.py`.
    let (plain, film) = film_pair(SpecularCoupling::Physical);
    let bare = plain.at(&[0.0]).eval(Vec3::Z, Vec3::Z);
    let table = cu2o_film();
    for (d_nm, check) in [
        (
            20.0f32,
            (|c: Vec3| c.x > 3.0 * c.y && c.x > 3.0 * c.z) as fn(Vec3) -> bool,
        ),
        (130.0, |c: Vec3| c.x < 0.85 * c.y && c.x < 0.85 * c.z),
    ] {
        let want = table.reflectance(d_nm, 1.0) / table.reflectance(0.0, 1.0);
        let got = film.at(&[d_nm / 1000.0]).eval(Vec3::Z, Vec3::Z) / bare;
        assert!(
            (got - want).abs().max_element() < 1e-3,
            "{d_nm} nm: {got} vs {want}"
        );
        let colour = table.reflectance(d_nm, 1.0);
        assert!(check(colour), "{d_nm} nm: {colour}");
    }
}

#[test]
fn thin_film_albedo_at_most_one_for_physical() {
    let (_, film) = film_pair(SpecularCoupling::Physical);
    for d in [0.005f32, 0.02, 0.05, 0.08, 0.12, 0.2, 0.28] {
        let bsdf = film.at(&[d]);
        for (theta, phi) in ENERGY_DIRS {
            let a = albedo(&bsdf, dir(theta, phi), 48);
            assert!(a.max_element() <= 1.0 + 5e-3, "{d} µm at {theta}°: {a}");
        }
    }
}

#[test]
fn thin_film_needs_an_rgb_layer_over_a_metal() {
    let table = cu2o_film().clone();
    let bare = LayeredMaterial::new(
        materials::copper().substrate(),
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    assert!(matches!(
        bare.with_thin_film(table.clone()),
        Err(BsdfError::Parameter {
            field: "thin_film",
            ..
        })
    ));
    let white = LayeredMaterial::new(
        Substrate::Diffuse { albedo: Vec3::ONE },
        &[materials::cuprite().layer()],
        SpecularCoupling::Physical,
    )
    .unwrap();
    assert!(white.with_thin_film(table).is_err());
}

// ---------------------------------------------------------------------------------------------
// Zero thickness, degenerate inputs.

#[test]
fn zero_thickness_is_exactly_the_substrate() {
    let copper = materials::copper();
    let bare_metal =
        LayeredMaterial::new(copper.substrate(), &[], SpecularCoupling::Physical).unwrap();
    let grey = Substrate::Diffuse {
        albedo: Vec3::new(0.6, 0.4, 0.2),
    };
    let bare_grey = LayeredMaterial::new(grey, &[], SpecularCoupling::Physical).unwrap();
    for model in MODELS {
        let layers = [
            materials::cuprite().layer(),
            materials::brochantite().layer(),
            materials::black_crust().layer(),
        ];
        let metal = LayeredMaterial::new(copper.substrate(), &layers, model).unwrap();
        let diffuse = LayeredMaterial::new(grey, &layers, model).unwrap();
        for (mat, bare) in [(&metal, &bare_metal), (&diffuse, &bare_grey)] {
            let (z, b) = (mat.at(&[0.0, 0.0, 0.0]), bare.at(&[]));
            for i in 0..500u64 {
                let wo = dir(89.0 * u01(5, 4 * i), 360.0 * u01(5, 4 * i + 1));
                let wi = dir(89.0 * u01(5, 4 * i + 2), 360.0 * u01(5, 4 * i + 3));
                assert_eq!(z.eval(wo, wi), b.eval(wo, wi), "{model:?}");
                assert_eq!(z.pdf(wo, wi), b.pdf(wo, wi), "{model:?}");
                let u = Vec2::new(u01(6, 2 * i), u01(6, 2 * i + 1));
                assert_eq!(
                    z.sample(wo, u01(8, i), u),
                    b.sample(wo, u01(8, i), u),
                    "{model:?}"
                );
            }
        }
    }
    // And the bare substrates are what they should be: Lambert, and Cook-Torrance GGX with the
    // conductor Fresnel (written out here independently, in f64).
    let b = bare_grey.at(&[]);
    assert_eq!(
        b.eval(dir(10.0, 0.0), dir(50.0, 90.0)),
        Vec3::new(0.6, 0.4, 0.2) / std::f32::consts::PI
    );
    let m = bare_metal.at(&[]);
    let alpha = copper.alpha as f64;
    for (wo, wi) in [
        (dir(20.0, 0.0), dir(40.0, 180.0)),
        (dir(60.0, 30.0), dir(10.0, 250.0)),
        (dir(80.0, 0.0), dir(80.0, 180.0)),
    ] {
        let (o, i) = (wo.to_array().map(f64::from), wi.to_array().map(f64::from));
        let sum = [o[0] + i[0], o[1] + i[1], o[2] + i[2]];
        let len = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
        let h = sum.map(|x| x / len);
        let a2 = alpha * alpha;
        let d = a2 / (PI * (h[2] * h[2] * (a2 - 1.0) + 1.0).powi(2));
        let lambda = |c: f64| (((1.0 + a2 * (1.0 - c * c) / (c * c)).sqrt()) - 1.0) / 2.0;
        let g = 1.0 / (1.0 + lambda(o[2]) + lambda(i[2]));
        let cos_d = o[0] * h[0] + o[1] * h[1] + o[2] * h[2];
        let f = fresnel::conductor(cos_d as f32, copper.eta, copper.k);
        let got = m.eval(wo, wi);
        for c in 0..3 {
            let want = f[c] as f64 * d * g / (4.0 * o[2] * i[2]);
            assert!(
                (got[c] as f64 - want).abs() < 1e-4 * want,
                "{got} vs {want}"
            );
        }
        // The density is the visible-normal one, G1(wo) D(h) / (4 cos θo) (Heitz 2018), and,
        // one lobe being drawn for certain, exactly that lobe's (no selection weight p in
        // `p pdf / p` to round).
        let want = d / (1.0 + lambda(o[2])) / (4.0 * o[2]);
        let pdf = m.pdf(wo, wi);
        assert!((pdf as f64 - want).abs() < 1e-5 * want, "{pdf} vs {want}");
    }
    for i in 0..2000u64 {
        let wo = dir(89.0 * u01(9, 4 * i), 360.0 * u01(9, 4 * i + 1));
        let wi = dir(89.0 * u01(9, 4 * i + 2), 360.0 * u01(9, 4 * i + 3));
        let lobe = microfacet::ggx_eval_pdf(wo, wi, (wo + wi).normalize(), copper.alpha).1;
        let pdf = m.pdf(wo, wi);
        assert_eq!(pdf.to_bits(), lobe.to_bits(), "{pdf} vs the lobe's {lobe}");
    }
}

#[test]
fn bad_thickness_counts_as_zero() {
    let mat = preset_stack(SpecularCoupling::Physical);
    let (wo, wi) = (dir(30.0, 0.0), dir(40.0, 170.0));
    let zero = mat.at(&[0.0, 0.0]).eval(wo, wi);
    for d in [
        [f32::NAN, -1.0],
        [f32::NEG_INFINITY, f32::INFINITY],
        [-0.0, f32::NAN],
    ] {
        assert_eq!(mat.at(&d).eval(wo, wi), zero, "{d:?}");
    }
    assert_eq!(mat.at(&[]).eval(wo, wi), zero);
    assert_eq!(
        mat.at(&[0.8]).eval(wo, wi),
        mat.at(&[0.8, 0.0, 5.0, 7.0]).eval(wo, wi)
    );
}

#[test]
fn degenerate_directions_give_defined_results() {
    let weird = [
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(0.6, 0.0, -0.8),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 1e-7).normalize(),
        Vec3::new(0.0, 1.0, 1e-30),
        Vec3::ZERO,
        Vec3::new(f32::NAN, 0.0, 1.0),
        Vec3::new(0.0, 0.0, f32::INFINITY),
        Vec3::Z,
    ];
    for (name, mat, d) in all_bsdfs() {
        for thick in [
            d.clone(),
            vec![0.0, 0.0],
            vec![1e-9, 1e-9],
            vec![1e30, 1e30],
        ] {
            let bsdf = mat.at(&thick);
            for &wo in &weird {
                for &wi in &weird {
                    let f = bsdf.eval(wo, wi);
                    let p = bsdf.pdf(wo, wi);
                    assert!(
                        f.is_finite() && f.min_element() >= 0.0 && p.is_finite() && p >= 0.0,
                        "{name} {wo} {wi}: {f} {p}"
                    );
                    if !(wo.z > 0.0) || !(wi.z > 0.0) {
                        assert_eq!((f, p), (Vec3::ZERO, 0.0));
                    }
                }
                for u in [
                    Vec2::ZERO,
                    Vec2::ONE,
                    Vec2::new(0.0, 1.0),
                    Vec2::new(1.0, 0.0),
                    Vec2::splat(0.5),
                ] {
                    for ul in [0.0, 0.5, 1.0, -3.0, 7.0, f32::NAN] {
                        if let Some(s) = bsdf.sample(wo, ul, u) {
                            assert!(
                                wo.z > 0.0 && s.wi.z > 0.0 && s.pdf > 0.0 && s.weight.is_finite(),
                                "{name}: {s:?}"
                            );
                        }
                    }
                }
                if !(wo.z > 0.0) {
                    assert!(bsdf.sample(wo, 0.5, Vec2::splat(0.5)).is_none());
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Validation, the classic helper, other spectra.

#[test]
fn invalid_descriptions_are_rejected_with_the_field() {
    let ok = materials::cuprite().layer();
    let cu = materials::copper().substrate();
    let err = |sub, layers: &[Layer<Vec3>]| {
        LayeredMaterial::new(sub, layers, SpecularCoupling::Physical).unwrap_err()
    };
    let mut bad = ok;
    bad.interface.lobe = Lobe::Ggx { alpha: f32::NAN };
    assert!(matches!(
        err(cu, &[ok, bad]),
        BsdfError::Parameter {
            layer: Some(1),
            field: "alpha",
            ..
        }
    ));
    bad = ok;
    bad.interface.fresnel = Fresnel::Dielectric { ior: 0.9 };
    assert!(matches!(
        err(cu, &[bad]),
        BsdfError::Parameter {
            layer: Some(0),
            field: "ior",
            ..
        }
    ));
    bad = ok;
    bad.interface.fresnel = Fresnel::Schlick { f0: 1.0 };
    assert!(matches!(
        err(cu, &[bad]),
        BsdfError::Parameter { field: "f0", .. }
    ));
    bad = ok;
    bad.interface.lobe = Lobe::Phong { exponent: -1.0 };
    assert!(matches!(
        err(cu, &[bad]),
        BsdfError::Parameter {
            field: "exponent",
            ..
        }
    ));
    bad = ok;
    bad.km = Km::new_unchecked(Vec3::new(1.0, -2.0, 0.0), Vec3::ONE);
    assert!(matches!(
        err(cu, &[ok, ok, bad]),
        BsdfError::Km { layer: 2, .. }
    ));
    assert!(matches!(
        err(cu, &[ok; 5]),
        BsdfError::TooManyLayers { count: 5 }
    ));
    let e = err(
        Substrate::Conductor {
            eta: Vec3::new(0.2, f32::NAN, 1.0),
            k: Vec3::ONE,
            alpha: 0.1,
        },
        &[],
    );
    assert!(
        matches!(
            e,
            BsdfError::Parameter {
                layer: None,
                field: "eta",
                channel: 1,
                ..
            }
        ),
        "{e:?}"
    );
    let e = err(
        Substrate::Diffuse {
            albedo: Vec3::new(0.5, 0.5, 1.5),
        },
        &[],
    );
    assert!(matches!(
        e,
        BsdfError::Parameter {
            layer: None,
            field: "albedo",
            channel: 2,
            ..
        }
    ));
    assert!(e.to_string().contains("albedo") && e.to_string().contains("1.5"));
}

#[test]
fn classic_shading_follows_the_coupling_models() {
    // Two thick-enough layers (presence 1) over a diffuse substrate, GGX interfaces.
    let (k0, s0, k1, s1) = (0.5f32, 0.6f32, 0.1f32, 0.4f32);
    let layers = [
        Layer {
            km: Km::new(Vec3::splat(k0), Vec3::splat(s0)).unwrap(),
            interface: ggx(0.2, 1.5),
        },
        Layer {
            km: Km::new(Vec3::splat(k1), Vec3::splat(s1)).unwrap(),
            interface: ggx(0.1, 1.7),
        },
    ];
    let sub = Substrate::Diffuse {
        albedo: Vec3::splat(0.8),
    };
    let d = [2.0f32, 1.5];
    // Independent KM: the textbook sinh/cosh form in f64.
    let km = |k: f64, s: f64, d: f64| {
        let a = (s + k) / s;
        let b = (a * a - 1.0).sqrt();
        let (sh, ch) = ((b * s * d).sinh(), (b * s * d).cosh());
        (sh / (a * sh + b * ch), b / (a * sh + b * ch))
    };
    let (r0, t0) = km(k0 as f64, s0 as f64, 2.0);
    let (r1, t1) = km(k1 as f64, s1 as f64, 1.5);
    let r01 = r0 + t0 * t0 * 0.8 / (1.0 - r0 * 0.8);
    let r_stack = r1 + t1 * t1 * r01 / (1.0 - r1 * r01);
    let f0_top = fresnel::ior_to_f0(1.7) as f64;
    let f0_buried = fresnel::ior_to_f0(1.5) as f64;
    for model in [
        SpecularCoupling::DorseyHanrahan,
        SpecularCoupling::Pharr,
        SpecularCoupling::RatioSquared,
    ] {
        let mat = LayeredMaterial::new(sub, &layers, model).unwrap();
        let c = mat.at(&d).classic();
        assert_eq!(c.count, 2);
        assert!(
            (c.diffuse.x as f64 - r_stack).abs() < 1e-5,
            "{model:?}: {} vs {r_stack}",
            c.diffuse.x
        );
        assert!((c.lobes[0].color.x as f64 - f0_top).abs() < 1e-6);
        assert!((c.lobes[0].roughness - 0.1).abs() < 1e-6);
        let ratio = t1 * t1;
        assert!((c.lobes[1].color.x as f64 - ratio * f0_buried).abs() < 1e-5);
        let want_alpha = match model {
            SpecularCoupling::DorseyHanrahan => 0.2,
            SpecularCoupling::Pharr => (0.2 / ratio).min(1.0),
            _ => (2.0 / ((2.0 / 0.04 - 2.0) * ratio * ratio + 2.0)).sqrt(),
        };
        assert!(
            (c.lobes[1].roughness as f64 - want_alpha).abs() < 1e-4 * want_alpha,
            "{model:?}: {} vs {want_alpha}",
            c.lobes[1].roughness
        );
    }
    // Physical: the buried highlight is weaker than DH96's (the top interface takes its share).
    let dh = LayeredMaterial::new(sub, &layers, SpecularCoupling::DorseyHanrahan).unwrap();
    let ph = LayeredMaterial::new(sub, &layers, SpecularCoupling::Physical).unwrap();
    let (cd, cp) = (dh.at(&d).classic(), ph.at(&d).classic());
    assert!(cp.lobes[1].color.x < cd.lobes[1].color.x && cp.diffuse.x < cd.diffuse.x);
}

#[test]
fn spectra_agree_across_representations() {
    // The same grey material as f32, Vec3 and [f32; 8] gives the same values.
    let lay = |s: f32| (Km::new_unchecked(0.4, s), ggx(0.3, 1.6));
    let (km, itf) = lay(0.7);
    let m1 = LayeredMaterial::<f32>::new(
        Substrate::Conductor {
            eta: 0.9,
            k: 2.5,
            alpha: 0.2,
        },
        &[Layer { km, interface: itf }],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let m3 = LayeredMaterial::<Vec3>::new(
        Substrate::Conductor {
            eta: Vec3::splat(0.9),
            k: Vec3::splat(2.5),
            alpha: 0.2,
        },
        &[Layer {
            km: Km::new_unchecked(Vec3::splat(0.4), Vec3::splat(0.7)),
            interface: itf,
        }],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let m8 = LayeredMaterial::<[f32; 8]>::new(
        Substrate::Conductor {
            eta: [0.9; 8],
            k: [2.5; 8],
            alpha: 0.2,
        },
        &[Layer {
            km: Km::new_unchecked([0.4; 8], [0.7; 8]),
            interface: itf,
        }],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let (b1, b3, b8) = (m1.at(&[0.7]), m3.at(&[0.7]), m8.at(&[0.7]));
    for i in 0..200u64 {
        let wo = dir(85.0 * u01(9, 2 * i), 0.0);
        let wi = dir(85.0 * u01(9, 2 * i + 1), 140.0);
        let f = b1.eval(wo, wi);
        assert!((b3.eval(wo, wi) - Vec3::splat(f)).abs().max_element() <= 1e-6 * (1.0 + f));
        assert!(b8
            .eval(wo, wi)
            .iter()
            .all(|v| (v - f).abs() <= 1e-6 * (1.0 + f)));
        assert!((b1.pdf(wo, wi) - b3.pdf(wo, wi)).abs() <= 1e-6 * b1.pdf(wo, wi));
    }
    let _ = Optics::<f32>::clear();
}

#[test]
fn colours_can_be_plain_arrays() {
    // Hosts on another glam version pass [f32; 3] (their own Vec3's to_array()).
    assert_eq!(
        Substrate::<Vec3>::diffuse([1.0, 0.5, 0.25]),
        Substrate::Diffuse {
            albedo: Vec3::new(1.0, 0.5, 0.25)
        }
    );
    let c = materials::copper();
    assert_eq!(
        Substrate::<Vec3>::conductor(c.eta.to_array(), c.k.to_array(), c.alpha),
        c.substrate()
    );
    assert_eq!(
        Substrate::<f32>::diffuse(0.5),
        Substrate::Diffuse { albedo: 0.5 }
    );
    // The re-exported glam is the one the BSDF's types use.
    let v: patina_core::glam::Vec3 = Vec3::ONE;
    assert_eq!(v, Vec3::ONE);
}

#[test]
fn diffuse_albedo_is_the_body_share_of_the_albedo() {
    // A white Lambertian with no layer is nothing but its diffuse term: all of its albedo
    // (1, closed form) is the body's.
    let white: LayeredMaterial<Vec3> = LayeredMaterial::new(
        Substrate::diffuse(Vec3::ONE),
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let bsdf = white.at(&[]);
    for (theta, phi) in ENERGY_DIRS {
        let a = bsdf.diffuse_albedo(dir(theta, phi));
        assert!(
            (a - Vec3::ONE).abs().max_element() < 1e-5,
            "theta {theta}: {a}"
        );
    }
    // An opaque layer that absorbs and does not scatter has no body at all: what it reflects
    // is its surface's gloss.
    let mut black = Mineral::Cuprite.layer();
    black.km = Km::new(Vec3::splat(1e4), Vec3::ZERO).unwrap();
    let mat = LayeredMaterial::new(
        materials::copper().substrate(),
        &[black],
        SpecularCoupling::Physical,
    )
    .unwrap();
    assert_eq!(mat.at(&[2.0]).diffuse_albedo(dir(30.0, 0.0)), Vec3::ZERO);
    // Bare metal has no body either.
    let copper = copper_under(&[Mineral::Cuprite], SpecularCoupling::Physical).unwrap();
    assert_eq!(copper.at(&[0.0]).diffuse_albedo(dir(30.0, 0.0)), Vec3::ZERO);
    // Everywhere else it is a part of the whole albedo (eval by quadrature), never more, and
    // below the horizon nothing.
    for c in MODELS {
        let mat = preset_stack(c);
        for d in [[0.8f32, 0.0, 0.0], [1.0, 0.2, 5.0], [0.3, 0.0, 40.0]] {
            let bsdf = mat.at(&d);
            for theta in [0.0f32, 40.0, 75.0] {
                let wo = dir(theta, 0.0);
                let body = bsdf.diffuse_albedo(wo);
                let all = albedo_by_quadrature(&bsdf, wo, 96);
                for ch in 0..3 {
                    assert!(
                        body[ch] >= 0.0 && f64::from(body[ch]) <= all[ch] * 1.01 + 1e-4,
                        "{c:?} {d:?} theta {theta}: body {body} > albedo {all:?}"
                    );
                }
            }
        }
        assert_eq!(
            mat.at(&[1.0]).diffuse_albedo(Vec3::new(0.0, 1.0, -0.1)),
            Vec3::ZERO
        );
    }
}
