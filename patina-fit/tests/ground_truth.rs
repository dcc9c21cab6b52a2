//! Ground truth made by Patina itself: thickness maps grown by patina-maps' aging, rendered to
//! an albedo texture by the forward model, fitted back. Prints what it measures (run with
//! `--nocapture` to see the table).

use patina_core::SpecularCoupling;
use patina_fit::fit::{FLAG_CUPRITE_UNIDENTIFIABLE, FLAG_TOP_UNIDENTIFIABLE};
use patina_fit::{
    compare_environments, estimate_age, fit_texture, project, AgeOptions, ColourTable, FitMaps,
    FitOptions, ForwardModel, Stack,
};
use patina_maps::aging::{CUPRITE_LAYER, GREEN_LAYER};
use patina_maps::rng::CounterRng;
use patina_maps::{Aged, Environment, GeomMaps, Mineral};

const N: usize = 32;

struct Truth {
    aged: Aged,
    colours: Vec<[f32; 3]>,
}

fn model(top: Mineral, c: SpecularCoupling) -> (ForwardModel, ColourTable) {
    let m = ForwardModel::new(Stack::new(top, c).unwrap()).unwrap();
    let t = ColourTable::build(&m);
    (m, t)
}

/// Ages a plate and renders its colours with the exact model (not the table).
fn truth(env: Environment, years: f32, geom: &GeomMaps, m: &ForwardModel) -> Truth {
    let aged = env.age(years, geom, 11).unwrap();
    let colours = (0..N * N)
        .map(|i| {
            let (x, y) = (i % N, i / N);
            let d = [
                aged.layers.get(CUPRITE_LAYER, x, y),
                aged.layers.get(GREEN_LAYER, x, y),
            ];
            m.albedo(d).to_array()
        })
        .collect();
    Truth { aged, colours }
}

fn open_plate() -> GeomMaps {
    GeomMaps::uniform(N, N, 1.0, 1.0).unwrap()
}

/// Multiplicative Gaussian noise of relative size `sigma` (Box-Muller, deterministic).
fn noisy(c: &[[f32; 3]], sigma: f32, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = CounterRng::new(seed, 3, 0);
    c.iter()
        .map(|p| {
            p.map(|v| {
                let (u1, u2) = (rng.next_f32().max(1e-7), rng.next_f32());
                let g = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
                (v * (1.0 + sigma * g)).max(0.0)
            })
        })
        .collect()
}

/// Share of identifiable texels whose thickness is within `abs + rel d` of the truth, and the
/// median absolute error there, per layer.
fn thickness_agreement(
    fit: &FitMaps,
    t: &Truth,
    abs: [f32; 2],
    rel: f32,
) -> [(f64, f32, usize); 2] {
    [0usize, 1].map(|l| {
        let (flag, layer) = if l == 0 {
            (FLAG_CUPRITE_UNIDENTIFIABLE, CUPRITE_LAYER)
        } else {
            (FLAG_TOP_UNIDENTIFIABLE, GREEN_LAYER)
        };
        let mut errs = Vec::new();
        let mut ok = 0usize;
        for (i, f) in fit.texels.iter().enumerate() {
            if f.flags & flag != 0 {
                continue;
            }
            let want = t.aged.layers.get(layer, i % N, i / N);
            let e = (f.thickness[l] - want).abs();
            if e <= abs[l] + rel * want {
                ok += 1;
            }
            errs.push(e);
        }
        let n = errs.len();
        let med = patina_fit::stats::median(&mut errs).unwrap_or(0.0);
        (if n == 0 { 1.0 } else { ok as f64 / n as f64 }, med, n)
    })
}

#[test]
#[ignore = "slow tier (4 s): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn urban_plate_thickness_and_years_recovered() {
    let (m, t) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let o = FitOptions::for_top(Mineral::Brochantite);
    let g = open_plate();
    println!("urban, open plate {N}x{N}, Physical coupling, no noise");
    println!("years | identifiable cu / top | within tol cu / top | median |err| cu / top µm | object years [1-sigma interval] | texel median (spread)");
    for years in [0.05f32, 0.5, 3.0, 6.0, 9.0, 12.0, 30.0, 60.0] {
        let tr = truth(Environment::Urban, years, &g, &m);
        let fit = fit_texture(&t, &tr.colours, None, N, N, &o).unwrap();
        let agree = thickness_agreement(&fit, &tr, [0.05, 0.5], 0.1);
        let age = estimate_age(Environment::Urban, &t, &fit, None, &AgeOptions::default()).unwrap();
        println!(
            "{years:5} | {:4} / {:4} | {:.3} / {:.3} | {:.4} / {:.3} | {:?} [{:.2}, {:.1}] | {:?} ({:.2})",
            agree[0].2, agree[1].2, agree[0].0, agree[1].0, agree[0].1, agree[1].1,
            age.years, age.interval[0], age.interval[1], age.texel_median, age.spread
        );
        assert!(
            fit.median_residual() < 0.004,
            "{years}: residual {}",
            fit.median_residual()
        );
        for (l, a) in agree.iter().enumerate() {
            assert!(
                a.0 >= 0.95,
                "{years} years, layer {l}: only {:.3} within tolerance",
                a.0
            );
        }
        match age.years {
            Some(y) => assert!(
                (y - years).abs() <= (0.1 * years).max(0.5),
                "{years} years: estimated {y}"
            ),
            None => assert!(
                age.interval[0] <= years * 1.1 && years <= age.interval[1],
                "{years} years: not identifiable and outside the interval {:?}",
                age.interval
            ),
        }
    }
}

#[test]
fn noise_and_wrong_coupling_degrade_gracefully() {
    let (m, t) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let (_, t_dh) = model(Mineral::Brochantite, SpecularCoupling::DorseyHanrahan);
    let g = open_plate();
    println!("urban 8 years (dated by the green), open plate {N}x{N}: noise and coupling");
    println!("case | median residual | within tol cu / top (identifiable) | median |err| top µm | object years [interval]");
    let tr = truth(Environment::Urban, 8.0, &g, &m);
    let mut rows = Vec::new();
    for (name, colours, table, noise) in [
        ("exact, Physical", tr.colours.clone(), &t, 0.0f32),
        ("1% noise", noisy(&tr.colours, 0.01, 1), &t, 0.01),
        ("2% noise", noisy(&tr.colours, 0.02, 2), &t, 0.02),
        ("5% noise", noisy(&tr.colours, 0.05, 3), &t, 0.05),
        ("fit with DH96", tr.colours.clone(), &t_dh, 0.0),
    ] {
        // Relative noise r on linear albedo is about 0.25 r in sRGB-encoded units at mid-tones
        // (d encode / d ln x = 0.44 x^(1/2.4)); the default 0.01 covers up to 4%.
        let noise = (0.25 * noise).max(0.01);
        let o = FitOptions {
            noise,
            ..FitOptions::for_top(Mineral::Brochantite)
        };
        let fit = fit_texture(table, &colours, None, N, N, &o).unwrap();
        let agree = thickness_agreement(&fit, &tr, [0.05, 0.5], 0.1);
        let ao = AgeOptions {
            noise,
            ..AgeOptions::default()
        };
        let age = estimate_age(Environment::Urban, table, &fit, None, &ao).unwrap();
        println!(
            "{name:16} | {:.4} | {:.3} ({}) / {:.3} ({}) | {:.3} | {:?} [{:.2}, {:.2}]",
            fit.median_residual(),
            agree[0].0,
            agree[0].2,
            agree[1].0,
            agree[1].2,
            agree[1].1,
            age.years,
            age.interval[0],
            age.interval[1]
        );
        rows.push((fit.median_residual(), agree, age));
    }
    // Noise: the years stay within 10% up to 2%, within 25% at 5% (the green still dates it).
    for (k, tol) in [(1usize, 0.1f32), (2, 0.1), (3, 0.25)] {
        let y = rows[k].2.years.expect("noisy plate still dated");
        assert!((y - 8.0).abs() <= tol * 8.0, "case {k}: {y} years");
        // The one-sigma interval widens with the noise but still holds the truth within 2 sigma.
        let half = 0.5 * (rows[k].2.interval[1] - rows[k].2.interval[0]);
        assert!(
            (y - 8.0).abs() <= 2.0 * half + 0.5,
            "case {k}: {y} +- {half}"
        );
    }
    // 1% noise: the green thickness still within tolerance on most identifiable texels.
    assert!(rows[1].1[1].0 >= 0.8, "1% noise: {:?}", rows[1].1);
    // The residual grows with the noise.
    assert!(rows[1].0 < rows[2].0 && rows[2].0 < rows[3].0);
    // Wrong coupling: a worse fit than the right one, and a biased thickness.
    assert!(
        rows[4].0 > 2.0 * rows[0].0,
        "DH96 residual {} vs {}",
        rows[4].0,
        rows[0].0
    );
}

#[test]
fn out_of_gamut_texture_gives_flags_not_nonsense() {
    let (_, t) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let o = FitOptions::for_top(Mineral::Brochantite);
    let colours = vec![
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 0.5],
        [1.0, 0.0, 1.0],
        [0.9, 0.9, 0.9],
    ];
    let fit = fit_texture(&t, &colours, None, 4, 1, &o).unwrap();
    for f in &fit.texels {
        println!("out of gamut: {f:?}");
        assert!(f
            .thickness
            .iter()
            .chain(&f.sigma)
            .all(|v| v.is_finite() && *v >= 0.0));
        assert!(
            f.residual.is_finite() && f.residual > o.gamut_threshold,
            "{f:?}"
        );
        assert!(f.flags & patina_fit::fit::FLAG_OUT_OF_GAMUT != 0);
    }
    let age = estimate_age(Environment::Urban, &t, &fit, None, &AgeOptions::default()).unwrap();
    assert!(age.residual.is_finite() && age.best_years.is_finite());
}

#[test]
fn environments_are_told_apart_by_the_green_mineral_and_geometry_maps_date_partial_exposure() {
    let (m_b, t_b) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let (m_a, t_a) = model(Mineral::Atacamite, SpecularCoupling::Physical);
    let g = open_plate();
    let ao = AgeOptions::default();
    // A marine plate (atacamite) at 9 years, fitted with the atacamite stack.
    let tr = truth(Environment::Marine, 9.0, &g, &m_a);
    let fit = fit_texture(
        &t_a,
        &tr.colours,
        None,
        N,
        N,
        &FitOptions::for_top(Mineral::Atacamite),
    )
    .unwrap();
    let ranked = compare_environments(&fit, &[&t_b, &t_a], None, &ao).unwrap();
    println!();
    for r in &ranked {
        println!(
            "marine 9 y truth -> {:6}: residual {:.4} (per-texel {:.4}), years {:?} [{:.1}, {:.1}]",
            r.environment.name(),
            r.residual,
            r.texel_residual,
            r.years,
            r.interval[0],
            r.interval[1]
        );
    }
    assert_eq!(ranked[0].environment, Environment::Marine);
    assert!(ranked[1].texel_residual > 3.0 * ranked[0].texel_residual.max(1e-3));
    let y = ranked[0].years.unwrap();
    assert!((y - 9.0).abs() <= 0.9, "marine {y}");

    // An urban plate whose favourability falls from 1 (left) to 0.6 (right): with the geometry
    // maps the age is recovered; without them (f = 1 assumed) it is underestimated.
    let inc = patina_maps::Map::from_fn(N, N, |x, _| 1.0 - 0.8 * x as f32 / (N - 1) as f32);
    let geom = GeomMaps::new(
        inc,
        patina_maps::Map::new(N, N, 1.0),
        patina_maps::Map::new(N, N, true),
        None,
    )
    .unwrap();
    let tr = truth(Environment::Urban, 12.0, &geom, &m_b);
    let fit = fit_texture(
        &t_b,
        &tr.colours,
        None,
        N,
        N,
        &FitOptions::for_top(Mineral::Brochantite),
    )
    .unwrap();
    let with = estimate_age(Environment::Urban, &t_b, &fit, Some(&geom), &ao).unwrap();
    let without = estimate_age(Environment::Urban, &t_b, &fit, None, &ao).unwrap();
    println!(
        "urban 12 y, favourability 1..0.6: with geometry {:?} [{:.1}, {:.1}], without {:?} [{:.1}, {:.1}]",
        with.years, with.interval[0], with.interval[1], without.years, without.interval[0], without.interval[1]
    );
    let y = with.years.expect("dated with geometry");
    assert!((y - 12.0).abs() <= 1.2, "with geometry {y}");
    assert!(
        without.best_years < y,
        "without geometry {:?}",
        without.best_years
    );
}

#[test]
fn forwards_and_backwards_match_aging_to_that_age() {
    let (m, t) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let g = open_plate();
    let o = FitOptions::for_top(Mineral::Brochantite);
    let ao = AgeOptions::default();
    let tr = truth(Environment::Urban, 9.0, &g, &m);
    let fit = fit_texture(&t, &tr.colours, None, N, N, &o).unwrap();
    let age = estimate_age(Environment::Urban, &t, &fit, None, &ao).unwrap();
    let mean = |v: &[f32]| v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
    for delta in [3.0f32, 30.0, -2.0, -6.0, -20.0] {
        let p = project(&fit, &age, &t, None, delta).unwrap();
        let target = 9.0 + delta;
        let green: Vec<f32> = p.thickness.iter().map(|d| d[1]).collect();
        let cu: Vec<f32> = p.thickness.iter().map(|d| d[0]).collect();
        if target < 0.0 {
            println!(
                "{delta:+}: before exposure on {:.3} of texels",
                p.fraction_flagged(&fit, patina_fit::age::FLAG_BEFORE_EXPOSURE)
            );
            assert_eq!(
                p.fraction_flagged(&fit, patina_fit::age::FLAG_BEFORE_EXPOSURE),
                1.0
            );
            continue;
        }
        let want = Environment::Urban.age(target, &g, 11).unwrap();
        let wg = want.layers.layer_map(GREEN_LAYER).mean();
        let wc = want.layers.layer_map(CUPRITE_LAYER).mean();
        // Colour of the projection against the colour Patina's own aging gives at that age.
        let mut cd: Vec<f32> = (0..N * N)
            .map(|i| {
                let d = [
                    want.layers.get(0, i % N, i / N),
                    want.layers.get(2, i % N, i / N),
                ];
                let a = t.encoded(d);
                let b = t.encoded(p.thickness[i]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .collect();
        let cdm = patina_fit::stats::median(&mut cd).unwrap();
        println!(
            "{delta:+}: mean green {:.2} µm (aging to {target}: {wg:.2}), cuprite {:.3} ({wc:.3}), median colour difference {cdm:.4}, not invertible on {:.3}",
            mean(&green),
            mean(&cu),
            p.fraction_flagged(&fit, patina_fit::age::FLAG_NOT_INVERTIBLE)
        );
        // Within 10% + 0.3 µm (green) and 10% + 0.05 µm (cuprite, from the law where the colour
        // does not identify it) of what aging grows.
        assert!(
            (mean(&green) - wg).abs() <= 0.1 * wg + 0.3,
            "{delta}: green {} vs {wg}",
            mean(&green)
        );
        assert!(
            (mean(&cu) - wc).abs() <= 0.1 * wc + 0.05,
            "{delta}: cuprite {} vs {wc}",
            mean(&cu)
        );
        assert!(cdm < 0.01, "{delta}: colour difference {cdm}");
    }
}

#[test]
fn the_job_writes_maps_the_renderer_reads() {
    let (m, t) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let dir = std::env::temp_dir().join(format!("patina-fit-job-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let g = GeomMaps::uniform(N, N, 1.0, 1.0).unwrap();
    let tr = truth(Environment::Urban, 8.0, &g, &m);
    let px: Vec<Option<[f32; 3]>> = tr.colours.iter().map(|&c| Some(c)).collect();
    let tex = dir.join("plate.png");
    patina_fit::io::write_preview_png(&tex, N, N, &px).unwrap();
    let job = patina_fit::FitJob {
        texture: tex.clone(),
        mask: None,
        top: Mineral::Brochantite,
        coupling: SpecularCoupling::Physical,
        gloss: patina_fit::Gloss::Included,
        environment: Some(Environment::Urban),
        geometry: None,
        noise: 0.01,
        then_age: vec![-3.0, 10.0],
        output: dir.join("out"),
    };
    let r = patina_fit::job::run(&job).unwrap();
    println!("{}", r.summary(&tex));
    // The 8-bit PNG still dates the plate.
    assert_eq!(r.ages[0].environment, Environment::Urban);
    let y = r.ages[0].years.expect("dated");
    assert!((y - 8.0).abs() <= 0.8, "{y}");
    for f in [
        "thickness.exr",
        "fit.exr",
        "fit.png",
        "residual.png",
        "then_-3.exr",
        "then_+10.png",
    ] {
        assert!(dir.join("out").join(f).is_file(), "{f} missing");
    }
    let (maps, names) =
        patina_maps::io::read_layer_maps_exr(dir.join("out/thickness.exr")).unwrap();
    assert_eq!(names, ["cuprite", "brochantite"]);
    assert_eq!((maps.width(), maps.height()), (N, N));
    let _ = t;
}

#[test]
fn bit_identical_for_any_thread_count() {
    let (m, t) = model(Mineral::Brochantite, SpecularCoupling::Physical);
    let inc = patina_maps::Map::from_fn(N, N, |x, _| 1.0 - x as f32 / (N - 1) as f32);
    let geom = GeomMaps::new(
        inc,
        patina_maps::Map::new(N, N, 1.0),
        patina_maps::Map::new(N, N, true),
        None,
    )
    .unwrap();
    let tr = truth(Environment::Urban, 10.0, &geom, &m);
    let colours = noisy(&tr.colours, 0.02, 9);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let o = FitOptions::for_top(Mineral::Brochantite);
                let fit = fit_texture(&t, &colours, None, N, N, &o).unwrap();
                let age = estimate_age(
                    Environment::Urban,
                    &t,
                    &fit,
                    Some(&geom),
                    &AgeOptions::default(),
                )
                .unwrap();
                let p = project(&fit, &age, &t, Some(&geom), 15.0).unwrap();
                let mut bits: Vec<u32> = fit
                    .texels
                    .iter()
                    .flat_map(|f| [f.thickness[0], f.thickness[1], f.residual, f.sigma[1]])
                    .map(f32::to_bits)
                    .collect();
                bits.extend(age.texels.iter().map(|a| a.years.to_bits()));
                bits.push(age.best_years.to_bits());
                bits.extend(p.thickness.iter().flat_map(|d| d.map(f32::to_bits)));
                bits
            })
    };
    let one = run(1);
    assert!(
        one == run(2) && one == run(3),
        "results depend on the thread count"
    );
}
