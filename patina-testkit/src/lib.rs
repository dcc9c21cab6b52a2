//! Test support for Patina's crates, kept out of their public APIs: the chi-square
//! distribution's tail, for sampling tests of BSDFs and lights, and a seeded random source with a
//! case runner for property tests.
//!
//! A chi-square goodness-of-fit test of `sample` against `pdf` (docs/reference.md §7, after
//! Mitsuba 3's `chi2.py` and pbrt-v4's `bsdfs_test.cpp`) ends with the probability that a
//! chi-square variable with `dof` degrees of freedom exceeds the observed statistic. That is
//! `Q(dof/2, statistic/2)`, the regularised upper incomplete gamma function, evaluated here by
//! its power series below `x = a + 1` and by Lentz's continued fraction above it (the two
//! classical expansions; e.g. Abramowitz & Stegun 6.5.29 and 6.5.31).
//!
//! ```
//! use patina_testkit::chi2_survival;
//! // The 5% critical value for 10 degrees of freedom is 18.307 (standard tables).
//! assert!((chi2_survival(18.307, 10.0) - 0.05).abs() < 1e-4);
//! ```
//!
//! A property test draws its inputs from [`Rng`] and checks them with [`check`]: the inputs of a
//! failing case are printed with the seed and the case's number, and setting
//! `PATINA_PROPERTY_SEED` runs every property test on another seed.
//!
//! ```
//! use patina_testkit::check;
//! check(7, 100, |rng| (rng.f32_in(0.0..2.0), rng.f32_in(0.0..2.0)), |&(a, b)| {
//!     assert!(a + b < 4.0);
//! });
//! ```

use std::fmt::Debug;
use std::ops::{Range, RangeInclusive};

/// A seeded random source for property tests (SplitMix64: every seed gives a full-period,
/// well-mixed stream), with the input shapes the tests draw.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// The stream of `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// 64 uniform random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`, with 53 random bits.
    pub fn unit_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        assert!(n > 0, "below(0)");
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// Uniform in `range` (not empty).
    pub fn usize_in(&mut self, range: Range<usize>) -> usize {
        range.start + self.below(range.end - range.start)
    }

    /// Uniform in `range` (not empty).
    pub fn u64_in(&mut self, range: Range<u64>) -> u64 {
        assert!(range.start < range.end, "empty range");
        let span = range.end - range.start;
        range.start + ((u128::from(self.next_u64()) * u128::from(span)) >> 64) as u64
    }

    /// Uniform in `range` (not empty).
    pub fn f32_in(&mut self, range: Range<f32>) -> f32 {
        assert!(range.start < range.end, "empty range");
        let (a, b) = (f64::from(range.start), f64::from(range.end));
        let x = (a + (b - a) * self.unit_f64()) as f32;
        // Rounding to f32 can reach the excluded end.
        if x < range.end {
            x
        } else {
            range.start
        }
    }

    /// Uniform in `range`, both ends included.
    pub fn f32_in_inclusive(&mut self, range: RangeInclusive<f32>) -> f32 {
        let (a, b) = (f64::from(*range.start()), f64::from(*range.end()));
        let u = (self.next_u64() >> 11) as f64 * (1.0 / ((1u64 << 53) - 1) as f64);
        ((a + (b - a) * u) as f32).clamp(*range.start(), *range.end())
    }

    /// A uniform random byte.
    pub fn byte(&mut self) -> u8 {
        (self.next_u64() >> 56) as u8
    }

    /// One of `items` (not empty), uniformly.
    pub fn choose<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// `len` values of `item`, with `len` uniform in `lengths`.
    pub fn vec_of<T>(
        &mut self,
        lengths: Range<usize>,
        mut item: impl FnMut(&mut Self) -> T,
    ) -> Vec<T> {
        let n = self.usize_in(lengths);
        (0..n).map(|_| item(self)).collect()
    }

    /// A printable character: half of them ASCII (the formats' own syntax), the rest any Unicode
    /// scalar value that is not a control character (as wide as the regex class `\PC`, which
    /// also leaves out format, private-use and unassigned code points).
    pub fn printable_char(&mut self) -> char {
        if self.next_u64() & 1 == 0 {
            return char::from(b' ' + self.below(95) as u8);
        }
        loop {
            if let Some(c) = char::from_u32(self.below(0x11_0000) as u32) {
                if !c.is_control() {
                    return c;
                }
            }
        }
    }

    /// A string of printable characters ([`Rng::printable_char`]), its length in characters
    /// uniform in `lengths`.
    pub fn printable_string(&mut self, lengths: RangeInclusive<usize>) -> String {
        let n = self.usize_in(*lengths.start()..*lengths.end() + 1);
        (0..n).map(|_| self.printable_char()).collect()
    }
}

/// Runs `property` on `cases` inputs drawn by `input` from the stream of `seed` (or of
/// `PATINA_PROPERTY_SEED`, when that is set). A case fails by panicking, as `assert!` does; its
/// input, the seed and the case's number are then printed after the assertion's message.
pub fn check<T: Debug>(
    seed: u64,
    cases: usize,
    mut input: impl FnMut(&mut Rng) -> T,
    mut property: impl FnMut(&T),
) {
    /// Prints the failing case while the panic unwinds through it.
    struct Report<'a, T: Debug> {
        seed: u64,
        case: usize,
        cases: usize,
        input: &'a T,
    }
    impl<T: Debug> Drop for Report<'_, T> {
        fn drop(&mut self) {
            if std::thread::panicking() {
                eprintln!(
                    "property failed on case {} of {} (seed {}; PATINA_PROPERTY_SEED={} reruns it) for input {:?}",
                    self.case + 1,
                    self.cases,
                    self.seed,
                    self.seed,
                    self.input
                );
            }
        }
    }
    let seed = match std::env::var("PATINA_PROPERTY_SEED") {
        Ok(text) => text
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("PATINA_PROPERTY_SEED={text:?} is not a u64")),
        Err(_) => seed,
    };
    let mut rng = Rng::new(seed);
    for case in 0..cases {
        let value = input(&mut rng);
        let report = Report {
            seed,
            case,
            cases,
            input: &value,
        };
        property(report.input);
        drop(report);
    }
}

/// `P(X > statistic)` for `X` chi-square distributed with `dof > 0` degrees of freedom.
#[must_use]
pub fn chi2_survival(statistic: f64, dof: f64) -> f64 {
    gamma_q(0.5 * dof, 0.5 * statistic)
}

/// The regularised upper incomplete gamma function `Q(a, x)` for `a > 0`, `x >= 0`.
#[must_use]
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    // e^-x x^a / Γ(a), in logs so that large a and x do not overflow.
    let prefactor = libm::exp(-x + a * libm::log(x) - libm::lgamma(a));
    if x < a + 1.0 {
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..100_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * prefactor
    } else {
        // Lentz's method; `TINY` stands in for zero denominators.
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-15 {
                break;
            }
        }
        prefactor * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_chi_square_tables() {
        // (statistic, dof, upper-tail probability) from standard chi-square tables.
        for (x, dof, p) in [
            (3.841, 1.0, 0.05),
            (6.635, 1.0, 0.01),
            (18.307, 10.0, 0.05),
            (23.209, 10.0, 0.01),
            (124.342, 100.0, 0.05),
            (135.807, 100.0, 0.01),
            (1_106.969, 1_000.0, 0.01),
        ] {
            let q = chi2_survival(x, dof);
            assert!(
                (q - p).abs() < 2e-4 * (1.0 + 10.0 * p),
                "chi2 {x} dof {dof}: {q} vs {p}"
            );
        }
    }

    #[test]
    fn closed_forms() {
        // dof = 2: Q(1, x/2) = e^(-x/2) exactly.
        for x in [0.1, 1.0, 5.0, 40.0] {
            assert!((chi2_survival(x, 2.0) - libm::exp(-x / 2.0)).abs() < 1e-12);
        }
        assert_eq!(gamma_q(3.0, 0.0), 1.0);
    }

    #[test]
    fn rng_draws_stay_in_their_ranges_and_cover_them() {
        let mut rng = Rng::new(1);
        let (mut lo, mut hi) = (f32::MAX, f32::MIN);
        let mut seen = [false; 10];
        for _ in 0..10_000 {
            let x = rng.f32_in(-2.0..3.0);
            assert!((-2.0..3.0).contains(&x));
            (lo, hi) = (lo.min(x), hi.max(x));
            let y = rng.f32_in_inclusive(0.0..=1.0);
            assert!((0.0..=1.0).contains(&y));
            seen[rng.below(10)] = true;
            assert!((5..9).contains(&rng.u64_in(5..9)));
            let c = rng.printable_char();
            assert!(!c.is_control());
        }
        assert!(lo < -1.99 && hi > 2.99, "{lo} {hi}");
        assert!(seen.iter().all(|&s| s));
        let s = rng.printable_string(0..=200);
        assert!(s.chars().count() <= 200);
        let v = rng.vec_of(1..6, Rng::byte);
        assert!((1..6).contains(&v.len()));
    }

    #[test]
    fn check_runs_every_case_and_streams_repeat() {
        let mut n = 0;
        check(3, 50, |rng| rng.next_u64(), |_| n += 1);
        assert_eq!(n, 50);
        let (mut a, mut b) = (Rng::new(9), Rng::new(9));
        assert!((0..100).all(|_| a.next_u64() == b.next_u64()));
    }
}
