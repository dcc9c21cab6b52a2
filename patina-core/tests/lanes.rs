//! The lane-wise BSDF (`bsdf::lanes`) against the scalar path it must reproduce: on random
//! thicknesses (a quarter absent, some NaN, negative, infinite or sub-nanometre), random
//! directions (some below the horizon, some not unit length) and random numbers, for every
//! coupling, 0-4 layers, GGX and Phong interfaces with dielectric and Schlick Fresnel, metal
//! and diffuse substrates, and a thin-film material (most of its lanes under 320 nm), every
//! lane of `at_lanes` + `eval` / `pdf` / `sample` must equal `at` + the scalar call **bit for
//! bit**: the lane-wise code runs the same IEEE operations in the same order, so any
//! difference, even of one ulp, is a bug (a reordered sum, a missed branch). The largest
//! differences seen are printed (`--nocapture`) and are 0.

use glam::Vec3;
use patina_core::bsdf::{
    Fresnel, Interface, Layer, LayeredMaterial, Lobe, SpecularCoupling, Substrate, Vec3s, LANES,
};
use patina_core::km::Km;
use patina_core::materials;
use patina_testkit::Rng;

const MODELS: [SpecularCoupling; 4] = [
    SpecularCoupling::DorseyHanrahan,
    SpecularCoupling::Pharr,
    SpecularCoupling::RatioSquared,
    SpecularCoupling::Physical,
];

fn custom_layers() -> [Layer<Vec3>; 2] {
    [
        Layer {
            km: Km::new(Vec3::new(0.3, 0.8, 2.0), Vec3::splat(0.7)).unwrap(),
            interface: Interface {
                lobe: Lobe::Phong { exponent: 60.0 },
                fresnel: Fresnel::Schlick { f0: 0.06 },
            },
        },
        Layer {
            km: Km::new(Vec3::new(0.05, 0.02, 0.4), Vec3::new(1.5, 0.9, 0.3)).unwrap(),
            interface: Interface {
                lobe: Lobe::Ggx { alpha: 0.25 },
                fresnel: Fresnel::Dielectric { ior: 1.9 },
            },
        },
    ]
}

/// A named stack: substrate and layers, bottom first.
type Stack = (&'static str, Substrate<Vec3>, Vec<Layer<Vec3>>);

/// Every material under test, with its name.
fn materials_under_test() -> Vec<(String, LayeredMaterial<Vec3>)> {
    let copper = materials::copper().substrate();
    let (cu, br) = (
        materials::cuprite().layer(),
        materials::brochantite().layer(),
    );
    let [phong, ggx] = custom_layers();
    let mut out = Vec::new();
    for c in MODELS {
        let stacks: [Stack; 4] = [
            ("copper/cuprite/brochantite", copper, vec![cu, br]),
            (
                "copper/4 layers",
                copper,
                vec![
                    cu,
                    materials::antlerite().layer(),
                    br,
                    materials::black_crust().layer(),
                ],
            ),
            (
                "diffuse/phong/ggx/brochantite",
                Substrate::diffuse([0.9, 0.7, 0.4]),
                vec![phong, ggx, br],
            ),
            ("copper/ggx/phong", copper, vec![ggx, phong]),
        ];
        for (name, sub, layers) in stacks {
            let m = LayeredMaterial::new(sub, &layers, c).unwrap();
            out.push((format!("{name} {c:?}"), m));
        }
    }
    out.push((
        "bare copper".into(),
        LayeredMaterial::new(copper, &[], SpecularCoupling::Physical).unwrap(),
    ));
    let film = materials::copper_under(&[materials::Mineral::Cuprite], SpecularCoupling::Physical)
        .unwrap()
        .with_thin_film(materials::cuprite_film())
        .unwrap();
    out.push(("copper/cuprite thin film".into(), film));
    out
}

fn thickness(rng: &mut Rng, layer: usize) -> f32 {
    let u = rng.f32_in(0.0..1.0);
    match () {
        _ if u < 0.25 => 0.0,
        _ if u < 0.27 => f32::NAN,
        _ if u < 0.29 => -1.0,
        _ if u < 0.30 => f32::INFINITY,
        _ if u < 0.36 => rng.f32_in(0.0..1e-4),
        _ if u < 0.45 => rng.f32_in(0.0..0.3),
        _ => rng.f32_in(0.0..if layer == 0 { 2.0 } else { 40.0 }),
    }
}

fn direction(rng: &mut Rng) -> Vec3 {
    let z = if rng.f32_in(0.0..1.0) < 0.05 {
        rng.f32_in(-1.0..0.02)
    } else {
        rng.f32_in(0.0..1.0)
    };
    let phi = rng.f32_in(0.0..core::f32::consts::TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    let w = Vec3::new(s * phi.cos(), s * phi.sin(), z);
    if rng.f32_in(0.0..1.0) < 0.1 {
        w * rng.f32_in(0.01..30.0)
    } else {
        w
    }
}

/// Largest absolute and relative differences seen, and the count of values compared.
#[derive(Default)]
struct Diff {
    abs: f32,
    rel: f32,
    n: usize,
}

impl Diff {
    fn see(&mut self, what: &str, case: &str, got: f32, want: f32) {
        self.n += 1;
        if got.to_bits() == want.to_bits() {
            return;
        }
        let abs = (got - want).abs();
        self.abs = self.abs.max(abs);
        self.rel = self.rel.max(abs / want.abs().max(f32::MIN_POSITIVE));
        panic!("{case}: {what} lanes {got:e} vs scalar {want:e}");
    }

    fn see3(&mut self, what: &str, case: &str, got: Vec3, want: Vec3) {
        for c in 0..3 {
            self.see(what, case, got[c], want[c]);
        }
    }
}

#[test]
fn lanes_equal_the_scalar_path_bit_for_bit() {
    let mats = materials_under_test();
    let mut rng = Rng::new(0x1a2e5);
    let mut diff = Diff::default();
    let mut samples = 0usize;
    let batches = 40;
    for (name, m) in &mats {
        for batch in 0..batches {
            // A thin film is active below 300 nm of its layer: most lanes there.
            let film = m.has_thin_film();
            let th: [[f32; LANES]; 4] = core::array::from_fn(|i| {
                core::array::from_fn(|_| {
                    if film && i == 0 && rng.f32_in(0.0..1.0) < 0.7 {
                        rng.f32_in(0.0..0.32)
                    } else {
                        thickness(&mut rng, i)
                    }
                })
            });
            let wo = Vec3s::from_fn(|_| direction(&mut rng));
            let wi = Vec3s::from_fn(|_| direction(&mut rng));
            let u_lobe: [f32; LANES] = core::array::from_fn(|_| rng.f32_in(0.0..1.0));
            let u: [[f32; LANES]; 2] =
                core::array::from_fn(|_| core::array::from_fn(|_| rng.f32_in(0.0..1.0)));
            let lanes = m.at_lanes(&th);
            let f = lanes.eval(&wo, &wi);
            let pdf = lanes.pdf(&wo, &wi);
            let s = lanes.sample(&wo, &u_lobe, &u);
            for l in 0..LANES {
                let d: [f32; 4] = core::array::from_fn(|i| th[i][l]);
                let case = format!("{name}, batch {batch} lane {l}, d {d:?}");
                let scalar = m.at(&d);
                let (o, i) = (wo.get(l), wi.get(l));
                diff.see3("eval", &case, f.get(l), scalar.eval(o, i));
                diff.see("pdf", &case, pdf[l], scalar.pdf(o, i));
                let want = scalar.sample(o, u_lobe[l], glam::Vec2::new(u[0][l], u[1][l]));
                let got = s.lane(l);
                assert_eq!(got.is_some(), want.is_some(), "{case}: sample validity");
                if let (Some(g), Some(w)) = (got, want) {
                    samples += 1;
                    diff.see3("sample wi", &case, g.wi, w.wi);
                    diff.see3("sample f", &case, g.f, w.f);
                    diff.see("sample pdf", &case, g.pdf, w.pdf);
                    diff.see3("sample weight", &case, g.weight, w.weight);
                } else {
                    assert_eq!(s.pdf[l], 0.0);
                }
            }
        }
    }
    println!(
        "{} materials x {batches} batches x {LANES} lanes: {} values compared ({samples} \
         samples drawn), max abs diff {:e}, max rel diff {:e}",
        mats.len(),
        diff.n,
        diff.abs,
        diff.rel
    );
    assert!(samples > mats.len() * batches * LANES / 2);
}

#[test]
#[allow(clippy::needless_range_loop)] // `l` indexes lanes of several arrays at once
fn km_lanes_equal_the_scalar_optics_bit_for_bit() {
    use patina_core::km::Optics;
    use patina_core::lanes::OpticsLanes;
    let mut rng = Rng::new(0x6b6d);
    let bits = |o: Optics<Vec3>| [o.r, o.r_below, o.t].map(|v| v.to_array().map(f32::to_bits));
    for _ in 0..300 {
        let kms: [Km<Vec3>; 3] = core::array::from_fn(|_| {
            let k = Vec3::new(
                rng.f32_in(0.0..40.0),
                rng.f32_in(0.0..1.0),
                if rng.f32_in(0.0..1.0) < 0.2 {
                    0.0
                } else {
                    rng.f32_in(0.0..5.0)
                },
            );
            Km::new(k, Vec3::splat(rng.f32_in(0.0..2.0))).unwrap()
        });
        let d: [[f32; LANES]; 3] = core::array::from_fn(|i| {
            core::array::from_fn(|_| {
                let t = thickness(&mut rng, i);
                if t.is_finite() && t > 0.0 {
                    t
                } else {
                    0.0
                }
            })
        });
        let sub = Vec3s::from_fn(|_| Vec3::splat(rng.f32_in(0.0..1.0)));
        let layers: [OpticsLanes; 3] = core::array::from_fn(|i| kms[i].optics_lanes(&d[i]));
        let stack = OpticsLanes::stack(OpticsLanes::opaque(sub), layers);
        let over = layers[2].over(layers[1].over(layers[0].over(OpticsLanes::opaque(sub))));
        for l in 0..LANES {
            let scalar: [Optics<Vec3>; 3] = core::array::from_fn(|i| kms[i].optics(d[i][l]));
            for i in 0..3 {
                assert_eq!(
                    bits(layers[i].get(l)),
                    bits(scalar[i]),
                    "layer {i} lane {l}"
                );
            }
            let want = Optics::stack(Optics::opaque(sub.get(l)), scalar);
            assert_eq!(bits(stack.get(l)), bits(want), "stack lane {l}");
            let want = scalar[2].over(scalar[1].over(scalar[0].over(Optics::opaque(sub.get(l)))));
            assert_eq!(bits(over.get(l)), bits(want), "over lane {l}");
        }
    }
}
