//! The WGSL BSDF on a real Vulkan device (Mesa's lavapipe in CI) against patina-core on the CPU:
//! `eval`, `pdf` and `sample` on 10⁵ random cases over materials with all four couplings,
//! with and without the cuprite thin film on copper ([`LayeredMaterial::with_thin_film`]).
//!
//! Tolerance. Both sides compute in f32 with the same operations in the same order, so the
//! results differ by rounding alone: fused multiply-adds the GPU compiler may form, and the
//! built-in `sin`/`cos`/`pow`. A few ulp per operation over the ~100 dependent operations of a
//! layered evaluation bound the relative error near 1e-5; the test allows 1e-4. Two things need
//! more, and get it explicitly: where the value is near zero, relative error is meaningless and
//! an absolute floor of 1e-6 of the case's scale applies (f·π and the pdf are O(1) for these
//! materials); and where the function itself is ill-conditioned, a tiny change of the direction
//! (rounding of the half vector of a sharp lobe) changes the value far more than 1e-4. That
//! sensitivity is measured on the CPU, by evaluating at `wi` moved by 1e-6 rad, and added to the
//! tolerance. Sampled directions may differ by the accuracy of `sin`, `cos` and `pow`
//! (the sampler's only built-ins), allowed 2e-4; their value and density are then compared
//! with the CPU's at the GPU's direction.

use patina_wgpu_harness as gpu;

use glam::{Vec2, Vec3};
use patina_core::bsdf::{
    Fresnel, Interface, Layer, LayeredBsdf, LayeredMaterial, Lobe, SpecularCoupling, Substrate,
};
use patina_core::km::Km;
use patina_core::materials;
use patina_wgsl::{MaterialBuffers, BINDINGS, LIBRARY};

const CASES: usize = 100_000;
const REL: f32 = 1e-4;
const FLOOR: f32 = 1e-6;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn f(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// The stacks, each with whether it also gets the cuprite film (copper under cuprite first).
fn stacks() -> Vec<(Substrate<Vec3>, Vec<Layer<Vec3>>, bool)> {
    let cu = materials::copper().substrate();
    let phong = |exponent: f32, f0: f32, km: Km<Vec3>| Layer {
        km,
        interface: Interface {
            lobe: Lobe::Phong { exponent },
            fresnel: Fresnel::Schlick { f0 },
        },
    };
    let ggx_schlick = |alpha: f32, f0: f32, km: Km<Vec3>| Layer {
        km,
        interface: Interface {
            lobe: Lobe::Ggx { alpha },
            fresnel: Fresnel::Schlick { f0 },
        },
    };
    let km = |k: [f32; 3], s: [f32; 3]| Km::new(Vec3::from(k), Vec3::from(s)).unwrap();
    vec![
        (cu, vec![], false),
        (cu, vec![materials::cuprite().layer()], true),
        (
            cu,
            vec![
                materials::cuprite().layer(),
                materials::brochantite().layer(),
            ],
            true,
        ),
        (
            cu,
            vec![
                materials::cuprite().layer(),
                materials::antlerite().layer(),
                materials::black_crust().layer(),
            ],
            true,
        ),
        (
            Substrate::Diffuse {
                albedo: Vec3::new(0.8, 0.6, 0.3),
            },
            vec![materials::atacamite().layer()],
            false,
        ),
        (
            Substrate::Conductor {
                eta: Vec3::new(0.2, 0.9, 1.1),
                k: Vec3::new(3.9, 2.4, 2.1),
                alpha: 0.05,
            },
            vec![
                phong(80.0, 0.05, km([2.0, 4.0, 9.0], [0.5, 0.5, 0.5])),
                ggx_schlick(0.5, 0.08, km([0.05, 0.02, 0.1], [0.3, 0.6, 0.2])),
                materials::brochantite().layer(),
                phong(6.0, 0.04, km([0.0, 0.0, 0.0], [0.2, 0.2, 0.2])),
            ],
            false,
        ),
        (
            Substrate::Diffuse {
                albedo: Vec3::new(1.0, 1.0, 1.0),
            },
            vec![
                ggx_schlick(0.02, 0.04, km([0.0, 0.01, 0.3], [1.0, 1.0, 1.0])),
                phong(400.0, 0.06, km([0.1, 0.1, 0.1], [0.0, 0.0, 0.0])),
            ],
            false,
        ),
    ]
}

/// A bottom-layer thickness for a film material: half the time 0-320 nm, where the film is
/// coherent (below 150 nm), fading (150-300 nm) and gone (from 300 nm), else as drawn.
fn film_thickness(rng: &mut Rng, drawn: f32) -> f32 {
    let u = rng.f();
    if rng.f() < 0.5 {
        0.32 * u
    } else {
        drawn
    }
}

fn thickness(rng: &mut Rng) -> [f32; 4] {
    core::array::from_fn(|_| {
        let u = rng.f();
        match (rng.f() * 8.0) as u32 {
            0 | 1 => 0.0,
            2 => u * 0.05, // partially present interfaces
            3 => u * 1.5,
            4 | 5 => u * 30.0,
            6 => 0.2 + 2.0 * u,
            _ => {
                if u < 0.3 {
                    -1.0
                } else if u < 0.6 {
                    f32::NAN
                } else {
                    100.0 * u
                }
            }
        }
    })
}

fn direction(rng: &mut Rng) -> Vec3 {
    let z = match (rng.f() * 20.0) as u32 {
        0 => -rng.f() * 0.5, // below the horizon
        1 => rng.f() * 1e-3, // grazing
        _ => rng.f().max(1e-6),
    };
    let phi = rng.f() * std::f32::consts::TAU;
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z).normalize()
}

fn put_f32(b: &mut Vec<u8>, v: f32) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_vec3(b: &mut Vec<u8>, v: Vec3) {
    put_f32(b, v.x);
    put_f32(b, v.y);
    put_f32(b, v.z);
}

struct Case {
    material: usize,
    thickness: [f32; 4],
    wo: Vec3,
    wi: Vec3,
    u_lobe: f32,
    u: Vec2,
}

/// The largest channel difference of f between wi and wi rotated by ~1e-6 rad in two directions.
fn eval_sensitivity(b: &LayeredBsdf<'_, Vec3>, wo: Vec3, wi: Vec3) -> (f32, f32) {
    let f0 = b.eval(wo, wi);
    let p0 = b.pdf(wo, wi);
    let (t, s) = patina_core::bsdf::sampling::basis(wi);
    let mut df = 0.0f32;
    let mut dp = 0.0f32;
    for d in [t, s, -t, -s] {
        let w = (wi + d * 1e-6).normalize();
        let w2 = (wo + d * 1e-6).normalize();
        df = df.max((b.eval(wo, w) - f0).abs().max_element());
        df = df.max((b.eval(w2, wi) - f0).abs().max_element());
        dp = dp.max((b.pdf(wo, w) - p0).abs());
        dp = dp.max((b.pdf(w2, wi) - p0).abs());
    }
    (df, dp)
}

/// The sharpest lobes of a material: the smallest GGX roughness and the largest Phong exponent
/// (the Pharr and RatioSquared widenings only make lobes wider).
#[derive(Clone, Copy)]
struct Sharpness {
    alpha_min: f32,
    exponent_max: f32,
}

impl Sharpness {
    fn of(sub: &Substrate<Vec3>, layers: &[Layer<Vec3>]) -> Self {
        let mut s = Sharpness {
            alpha_min: 1.0,
            exponent_max: 0.0,
        };
        if let Substrate::Conductor { alpha, .. } = sub {
            s.alpha_min = alpha.max(1e-3);
        }
        for l in layers {
            match l.interface.lobe {
                Lobe::Ggx { alpha } => s.alpha_min = s.alpha_min.min(alpha.max(1e-3)),
                Lobe::Phong { exponent } => s.exponent_max = s.exponent_max.max(exponent),
            }
        }
        s
    }

    /// The relative rounding error of the f32 reference itself at half vector `h`: GGX's
    /// `t = cos²θh (α² - 1) + 1` is a difference of O(1) numbers, so each of its two roundings
    /// (2^-24 each) is an error of 2^-24 / t relative to `t`, doubled in `t²` (t >= α², reached at
    /// the peak); Phong's `c^e` turns the rounding of `c` into e 2^-24. Twice that, for the GPU.
    fn conditioning(&self, wo: Vec3, wi: Vec3) -> f32 {
        const EPS: f32 = 1.0 / 16_777_216.0;
        let h = (wo + wi).normalize_or(Vec3::Z);
        let c2 = h.z * h.z;
        let a2 = self.alpha_min * self.alpha_min;
        let t = (1.0 - c2 * (1.0 - a2)).max(a2);
        2.0 * (4.0 * EPS / t + self.exponent_max * EPS)
    }
}

fn close(gpu: f32, cpu: f32, extra: f32, cond: f32) -> bool {
    (gpu - cpu).abs() <= (REL + cond) * cpu.abs() + FLOOR + 4.0 * extra
}

#[test]
fn wgsl_bsdf_matches_patina_core_on_a_vulkan_device() {
    let Some(gpu) = gpu::gpu("wgsl_bsdf_matches_patina_core_on_a_vulkan_device") else {
        return;
    };
    eprintln!(
        "adapter: {} ({:?}, {:?})",
        gpu.info.name, gpu.info.device_type, gpu.info.backend
    );
    let couplings = [
        SpecularCoupling::DorseyHanrahan,
        SpecularCoupling::Pharr,
        SpecularCoupling::RatioSquared,
        SpecularCoupling::Physical,
    ];
    let mut mats = Vec::new();
    let mut sharp = Vec::new();
    let mut buffers = MaterialBuffers::new();
    let film = materials::cuprite_film();
    for (sub, layers, with_film) in stacks() {
        for c in couplings {
            let m = LayeredMaterial::new(sub, &layers, c).unwrap();
            let variants = if with_film {
                vec![m.clone(), m.with_thin_film(film.clone()).unwrap()]
            } else {
                vec![m]
            };
            for m in variants {
                buffers.push(&m).unwrap();
                mats.push(m);
                sharp.push(Sharpness::of(&sub, &layers));
            }
        }
    }
    let mut rng = Rng(0x5eed_0f9a_714a);
    let cases: Vec<Case> = (0..CASES)
        .map(|i| {
            let wo = direction(&mut rng);
            // Half the wi near the mirror direction, where the lobes are, half anywhere.
            let wi = if i % 2 == 0 {
                direction(&mut rng)
            } else {
                let r = Vec3::new(-wo.x, -wo.y, wo.z);
                let d = direction(&mut rng) * (0.3 * rng.f() * rng.f());
                (r + d).normalize()
            };
            // A quarter of the cases pass non-unit directions (lengths 1e-3 to 1e3): eval, pdf
            // and sample normalise them, on both sides.
            let (wo, wi) = if i % 4 == 3 {
                let k = |rng: &mut Rng| 10f32.powf(6.0 * rng.f() - 3.0);
                (wo * k(&mut rng), wi * k(&mut rng))
            } else {
                (wo, wi)
            };
            let material = i % mats.len();
            let mut thickness = thickness(&mut rng);
            if mats[material].has_thin_film() {
                thickness[0] = film_thickness(&mut rng, thickness[0]);
            }
            Case {
                material,
                thickness,
                wo,
                wi,
                u_lobe: rng.f(),
                u: Vec2::new(rng.f(), rng.f()),
            }
        })
        .collect();
    let mut bytes = Vec::with_capacity(CASES * 64);
    for c in &cases {
        for t in c.thickness {
            put_f32(&mut bytes, t);
        }
        put_vec3(&mut bytes, c.wo);
        bytes.extend_from_slice(&(c.material as u32).to_le_bytes());
        put_vec3(&mut bytes, c.wi);
        put_f32(&mut bytes, c.u_lobe);
        put_f32(&mut bytes, c.u.x);
        put_f32(&mut bytes, c.u.y);
        put_f32(&mut bytes, 0.0);
        put_f32(&mut bytes, 0.0);
    }
    let source = format!(
        "{LIBRARY}\n{BINDINGS}\n{}",
        include_str!("shaders/compare.wgsl")
    );
    let pipeline = gpu.pipeline(&source, "main");
    const OUT: usize = 80;
    let out = gpu.run(
        &pipeline,
        &[buffers.table_bytes(), buffers.material_bytes(), &bytes],
        (CASES * OUT) as u64,
        ((CASES as u32).div_ceil(64), 1),
    );
    let out = gpu::f32s(&out);
    let u = |x: f32| x.to_bits();

    let mut failures = Vec::new();
    // Worst relative errors, [0] where no film is seen (no film, or a bottom layer outside
    // 0-300 nm), [1] where the film's term is in the BSDF.
    let (mut worst_f, mut worst_p) = ([0.0f32; 2], [0.0f32; 2]);
    // Film cases by the bottom layer's regime: coherent (< 150 nm), fading (150-300 nm), gone.
    let mut film_regimes = [0usize; 3];
    let (mut near_edge, mut horizon, mut nonzero, mut samples) = (0, 0, 0, 0);
    for (i, c) in cases.iter().enumerate() {
        let o = &out[i * OUT / 4..(i + 1) * OUT / 4];
        let b = mats[c.material].at(&c.thickness);
        let d0 = c.thickness[0];
        let has_film = mats[c.material].has_thin_film() && d0.is_finite() && d0 > 0.0;
        let film = usize::from(has_film && d0 < 0.3);
        if has_film {
            film_regimes[usize::from(d0 >= 0.15) + usize::from(d0 >= 0.3)] += 1;
        }
        let mut fail = |what: String| {
            if failures.len() < 20 {
                failures.push(format!(
                    "case {i} (material {}, d {:?}, wo {}, wi {}, u_lobe {}, u {}): {what}",
                    c.material, c.thickness, c.wo, c.wi, c.u_lobe, c.u
                ))
            } else {
                failures.push(String::new());
            }
        };
        if u(o[17]) as usize != b.specular_lobe_count() {
            fail(format!(
                "lobe count {} vs {}",
                u(o[17]),
                b.specular_lobe_count()
            ));
        }
        // eval and pdf
        let (f_cpu, p_cpu) = (b.eval(c.wo, c.wi), b.pdf(c.wo, c.wi));
        let f_gpu = Vec3::new(o[0], o[1], o[2]);
        let p_gpu = o[3];
        let (sf, sp) = if f_cpu.max_element() > 0.0 {
            eval_sensitivity(&b, c.wo.normalize(), c.wi.normalize())
        } else {
            (0.0, 0.0)
        };
        if f_cpu.max_element() > 0.0 {
            nonzero += 1;
        }
        // The unit directions, for the CPU-side error model (the BSDF calls get the raw ones).
        let (wo_n, wi_n) = (c.wo.normalize_or(Vec3::Z), c.wi.normalize_or(Vec3::Z));
        let cond = sharp[c.material].conditioning(wo_n, wi_n);
        for ch in 0..3 {
            if !close(f_gpu[ch], f_cpu[ch], sf, cond) {
                fail(format!("eval {f_gpu} vs {f_cpu} (sensitivity {sf})"));
                break;
            }
            if sf < REL * f_cpu[ch].abs() && cond < REL {
                worst_f[film] =
                    worst_f[film].max((f_gpu[ch] - f_cpu[ch]).abs() / f_cpu[ch].abs().max(1e-3));
            }
        }
        if !close(p_gpu, p_cpu, sp, cond) {
            fail(format!("pdf {p_gpu} vs {p_cpu} (sensitivity {sp})"));
        }
        if sp < REL * p_cpu && cond < REL {
            worst_p[film] = worst_p[film].max((p_gpu - p_cpu).abs() / p_cpu.max(1e-3));
        }
        // sample
        let cpu_s = b.sample(c.wo, c.u_lobe, c.u);
        let cpu_lobe = b.lobe_choice(c.wo, c.u_lobe);
        let margin = o[16];
        let gpu_lobe = u(o[15]) as usize;
        let gpu_ok = u(o[11]) == 1;
        let gpu_wi = Vec3::new(o[4], o[5], o[6]);
        if margin < 1e-5 {
            near_edge += 1; // rounding may legitimately pick the neighbouring lobe
            continue;
        }
        if let Some(l) = cpu_lobe {
            if l != gpu_lobe {
                fail(format!("lobe {gpu_lobe} vs {l} (margin {margin})"));
                continue;
            }
        }
        match cpu_s {
            Some(s) => {
                if !gpu_ok {
                    if s.wi.z < 1e-4 {
                        horizon += 1;
                    } else {
                        fail(format!("GPU sample None, CPU {:?}", s));
                    }
                    continue;
                }
                samples += 1;
                if (gpu_wi.length() - 1.0).abs() > 1e-6 {
                    fail(format!("sampled wi {gpu_wi} is not unit"));
                    continue;
                }
                if (gpu_wi - s.wi).length() > 2e-4 {
                    fail(format!("sampled wi {gpu_wi} vs {}", s.wi));
                    continue;
                }
                let sf_gpu = Vec3::new(o[8], o[9], o[10]);
                let f_at = b.eval(c.wo, gpu_wi);
                let p_at = b.pdf(c.wo, gpu_wi);
                let (sf, sp) = eval_sensitivity(&b, wo_n, gpu_wi);
                let cond = sharp[c.material].conditioning(wo_n, gpu_wi);
                for ch in 0..3 {
                    if !close(sf_gpu[ch], f_at[ch], sf, cond) {
                        fail(format!("sample f {sf_gpu} vs {f_at} (sensitivity {sf})"));
                        break;
                    }
                }
                if !close(o[7], p_at, sp, cond) {
                    fail(format!("sample pdf {} vs {p_at} (sensitivity {sp})", o[7]));
                }
                // The Monte Carlo weight is f cos θi / pdf of the GPU's own f and pdf.
                let weight = Vec3::new(o[12], o[13], o[14]);
                let want = sf_gpu * (gpu_wi.z / o[7]);
                if (weight - want).abs().max_element() > 1e-5 * want.max_element() + 1e-7 {
                    fail(format!("sample weight {weight} vs f cos / pdf {want}"));
                }
            }
            None => {
                if gpu_ok {
                    if gpu_wi.z < 1e-4 {
                        horizon += 1;
                    } else {
                        fail(format!("CPU sample None, GPU wi {gpu_wi} pdf {}", o[7]));
                    }
                }
            }
        }
    }
    eprintln!(
        "{CASES} cases (film cases coherent, fading, gone: {film_regimes:?}): {nonzero} non-zero evals, \
         {samples} samples compared; worst relative error of well-conditioned values: without \
         film eval {:.2e}, pdf {:.2e}; with film eval {:.2e}, pdf {:.2e}; {near_edge} lobe \
         choices within 1e-5 of a bin edge and {horizon} samples at the horizon not compared",
        worst_f[0], worst_p[0], worst_f[1], worst_p[1]
    );
    assert!(
        film_regimes.iter().all(|n| *n > CASES / 50),
        "too few film cases: {film_regimes:?}"
    );
    assert!(samples > CASES / 2, "too few samples compared: {samples}");
    assert!(near_edge + horizon < CASES / 1000, "too many exclusions");
    let n = failures.len();
    let shown: Vec<_> = failures.into_iter().filter(|s| !s.is_empty()).collect();
    assert!(n == 0, "{n} mismatches, first ones:\n{}", shown.join("\n"));
}
