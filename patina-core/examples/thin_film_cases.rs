//! Thin-film reflectances for an independent check: prints a TSV of cases (Cu2O-like films on
//! copper-like substrates, and non-absorbing films) with the coherent, incoherent and
//! thickness-averaged reflectance of each, which `tools/optics/check_thin_film.py` compares with
//! the `tmm` package.
//!
//! ```text
//! cargo run -q -p patina-core --example thin_film_cases            # the TSV
//! cargo run --release -p patina-core --example thin_film_cases -- --time   # cost per call
//! cargo run --release -p patina-core --example thin_film_cases -- --accuracy
//! ```
//!
//! `--accuracy` measures `averaged` against a brute-force quadrature of `coherent` (the table
//! in the `thin_film` module doc).

use patina_core::optics::thin_film::{averaged, coherent, incoherent, FilmStack};
use patina_core::optics::Complex;
use std::hint::black_box;
use std::io::{self, BufWriter, Write};
use std::time::Instant;

/// Wavelength (nm) and film index: Cu2O-like at 400, 550 and 650 nm.
const FILMS: [(f64, Complex); 3] = [
    (400.0, Complex::new(2.8, 0.99)),
    (550.0, Complex::new(3.1, 0.19)),
    (650.0, Complex::new(2.9, 0.10)),
];
/// Copper-like substrates (their indices near 450, 600 and 700 nm).
const COPPERS: [Complex; 3] = [
    Complex::new(1.1, 2.6),
    Complex::new(0.25, 3.4),
    Complex::new(0.13, 4.2),
];
const THICKNESSES: [f64; 6] = [0.0, 10.0, 40.0, 80.0, 150.0, 300.0];
const ANGLES_DEG: [f64; 4] = [0.0, 30.0, 60.0, 80.0];
/// The averaged columns use a roughness of this fraction of the thickness.
const SIGMA_PER_THICKNESS: f64 = 0.2;

fn cases() -> Vec<(f64, FilmStack)> {
    let mut out = Vec::new();
    for (lambda, film) in FILMS {
        for sub in COPPERS {
            out.push((lambda, FilmStack::in_air(film, sub)));
        }
    }
    // Non-absorbing: a MgF2-like and a TiO2-like film on glass, and a lossless film on copper.
    out.push((
        550.0,
        FilmStack::in_air(Complex::real(1.38), Complex::real(1.52)),
    ));
    out.push((
        550.0,
        FilmStack::in_air(Complex::real(2.3), Complex::real(1.52)),
    ));
    out.push((
        650.0,
        FilmStack::in_air(Complex::real(2.9), Complex::new(0.13, 4.2)),
    ));
    out
}

fn print_tsv() -> io::Result<()> {
    let mut out = BufWriter::new(io::stdout().lock());
    writeln!(
        out,
        "lambda_nm\td_nm\ttheta_deg\tn0\tfilm_n\tfilm_k\tsub_n\tsub_k\t\
         Rs_coh\tRp_coh\tRs_inc\tRp_inc\tsigma_nm\tRs_avg\tRp_avg"
    )?;
    for (lambda, stack) in cases() {
        for d in THICKNESSES {
            for deg in ANGLES_DEG {
                let c = f64::cos(deg.to_radians());
                let coh = coherent(&stack, d, lambda, c);
                let inc = incoherent(&stack, d, lambda, c);
                let sigma = SIGMA_PER_THICKNESS * d;
                let avg = averaged(&stack, d, sigma, lambda, c);
                writeln!(
                    out,
                    "{lambda}\t{d}\t{deg}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{sigma}\t{}\t{}",
                    stack.ambient,
                    stack.film.re,
                    stack.film.im,
                    stack.substrate.re,
                    stack.substrate.im,
                    coh.s,
                    coh.p,
                    inc.s,
                    inc.p,
                    avg.s,
                    avg.p
                )?;
            }
        }
    }
    out.flush()
}

/// Nanoseconds per call of `f` over a sweep of thicknesses and angles: the fastest of five
/// runs, the others being slowed by whatever else shares the machine.
fn time(name: &str, f: impl Fn(&FilmStack, f64, f64) -> f64) {
    let stack = FilmStack::in_air(Complex::new(3.1, 0.19), Complex::new(0.25, 3.4));
    let n = 100_000;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        let mut acc = 0.0;
        for i in 0..n {
            let d = (i % 300) as f64;
            let c = 0.2 + 0.8 * ((i % 97) as f64 / 97.0);
            acc += f(black_box(&stack), black_box(d), black_box(c));
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e9 / n as f64);
        black_box(acc);
    }
    println!("{name:<22}{best:8.0} ns per call");
}

/// The worst `|ΔR|` of `averaged` against a 100 000-node midpoint rule over ±8σ of
/// `coherent`, per ratio `σ/μ`, over films, angles, polarisations and mean thicknesses.
fn accuracy() {
    let stacks = [
        (400.0, FilmStack::in_air(FILMS[0].1, COPPERS[0])),
        (550.0, FilmStack::in_air(FILMS[1].1, COPPERS[1])),
        (650.0, FilmStack::in_air(FILMS[2].1, COPPERS[2])),
        (650.0, FilmStack::in_air(Complex::real(2.9), COPPERS[2])),
        (
            550.0,
            FilmStack::in_air(Complex::real(1.5), Complex::real(2.0)),
        ),
        (
            550.0,
            FilmStack::in_air(Complex::real(1.38), Complex::real(1.52)),
        ),
    ];
    let means = [5.0, 10.0, 20.0, 40.0, 80.0, 150.0, 300.0, 600.0, 1200.0];
    println!("sigma/mean\tworst |dR|\tat (lambda, film, deg, mean)");
    for ratio in [0.05, 0.1, 0.2, 1.0 / 3.0, 0.5, 1.0] {
        let mut worst = (0.0f64, String::new());
        for (lambda, stack) in stacks {
            for deg in ANGLES_DEG {
                let at = stack.at(lambda, f64::cos(deg.to_radians()));
                for mean in means {
                    let sigma = ratio * mean;
                    const N: usize = 100_000;
                    let (mut s, mut p, mut w_sum) = (0.0, 0.0, 0.0);
                    for j in 0..N {
                        let t = -8.0 + 16.0 * (j as f64 + 0.5) / N as f64;
                        let w = f64::exp(-0.5 * t * t);
                        let r = at.coherent((mean + sigma * t).max(0.0));
                        (s, p, w_sum) = (s + w * r.s, p + w * r.p, w_sum + w);
                    }
                    let got = at.averaged(mean, sigma);
                    let diff = (got.s - s / w_sum).abs().max((got.p - p / w_sum).abs());
                    if diff > worst.0 {
                        let film = stack.film;
                        worst = (diff, format!("{lambda} nm, {film:?}, {deg}°, {mean} nm"));
                    }
                }
            }
        }
        println!("{ratio:.3}\t{:.1e}\t{}", worst.0, worst.1);
    }
}

fn main() {
    if std::env::args().any(|a| a == "--accuracy") {
        accuracy();
    } else if std::env::args().any(|a| a == "--time") {
        time("coherent", |s, d, c| coherent(s, d, 550.0, c).unpolarized());
        time("incoherent", |s, d, c| {
            incoherent(s, d, 550.0, c).unpolarized()
        });
        time("averaged", |s, d, c| {
            averaged(s, d, 0.2 * d, 550.0, c).unpolarized()
        });
        time("FilmStack::at", |s, _, c| s.at(550.0, c).period_nm());
        let at = FilmStack::in_air(Complex::new(3.1, 0.19), Complex::new(0.25, 3.4)).at(550.0, 0.8);
        time("Interfaces::coherent", |_, d, _| at.coherent(d).s);
    } else if let Err(e) = print_tsv() {
        // A closed pipe (`| head`) is not an error.
        if e.kind() != io::ErrorKind::BrokenPipe {
            eprintln!("thin_film_cases: {e}");
            std::process::exit(1);
        }
    }
}
