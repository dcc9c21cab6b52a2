//! The math backend shim: the few transcendental functions the Kubelka-Munk kernel needs, in a
//! form the compiler can vectorise.
//!
//! `libm`'s functions are opaque calls (its `sqrtf` is inline assembly on x86), which keeps
//! loops over channels scalar. The kernel instead works on four channels at a time
//! (`[f32; 4]`) with straight-line arithmetic that LLVM maps onto SSE/NEON/wasm-simd lanes.
//! Accuracy is tested against `f64` below.

use crate::spectrum::Spectrum;
use core::ops::{Add, Div, Mul, Neg, Sub};

/// Four channels processed together: element-wise loops over a `[f32; 4]`, which LLVM turns
/// into single SIMD instructions once inlined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct F4(pub [f32; 4]);

macro_rules! lanewise_op {
    ($trait:ident, $fn:ident, $op:tt) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $fn(self, o: F4) -> F4 {
                F4(core::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
        impl $trait<f32> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $fn(self, o: f32) -> F4 {
                F4(core::array::from_fn(|i| self.0[i] $op o))
            }
        }
    };
}
lanewise_op!(Add, add, +);
lanewise_op!(Sub, sub, -);
lanewise_op!(Mul, mul, *);
lanewise_op!(Div, div, /);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        F4(self.0.map(|a| -a))
    }
}

impl F4 {
    /// The same value in every lane.
    #[inline(always)]
    pub(crate) fn splat(v: f32) -> F4 {
        F4([v; 4])
    }

    /// Lane-wise maximum with a scalar.
    #[inline(always)]
    pub(crate) fn max(self, v: f32) -> F4 {
        F4(self.0.map(|a| if a > v { a } else { v }))
    }

    /// Lane-wise minimum with a scalar.
    #[inline(always)]
    pub(crate) fn min(self, v: f32) -> F4 {
        F4(self.0.map(|a| if a < v { a } else { v }))
    }

    /// Channels `base..base + 4` of `v`, zero-padded past its last channel.
    #[inline(always)]
    pub(crate) fn load<S: Spectrum>(v: &S, base: usize) -> F4 {
        F4(core::array::from_fn(|j| {
            if base + j < S::CHANNELS {
                v.channel(base + j)
            } else {
                0.0
            }
        }))
    }

    /// Writes the lanes back to channels `base..base + 4` of `v` (those that exist).
    #[inline(always)]
    pub(crate) fn store<S: Spectrum>(self, v: &mut S, base: usize) {
        for j in 0..4 {
            if base + j < S::CHANNELS {
                *v.channel_mut(base + j) = self.0[j];
            }
        }
    }

    /// `if_true` where `self < limit`, `if_false` elsewhere.
    #[inline(always)]
    pub(crate) fn select_lt(self, limit: f32, if_true: F4, if_false: F4) -> F4 {
        F4(core::array::from_fn(|i| {
            if self.0[i] < limit {
                if_true.0[i]
            } else {
                if_false.0[i]
            }
        }))
    }

    /// Square root of every lane.
    #[inline(always)]
    pub(crate) fn sqrt(self) -> F4 {
        #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
        {
            use core::arch::x86_64::{_mm_loadu_ps, _mm_sqrt_ps, _mm_storeu_ps};
            let mut out = [0.0f32; 4];
            // SAFETY: SSE is enabled for this target (the cfg above); the loads and stores
            // touch exactly the four f32s of the two arrays.
            unsafe { _mm_storeu_ps(out.as_mut_ptr(), _mm_sqrt_ps(_mm_loadu_ps(self.0.as_ptr()))) };
            F4(out)
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
        {
            F4(self.0.map(libm::sqrtf))
        }
    }

    /// `(e^(-x), e^(-x) - 1)` in every lane; see [`exp_neg`].
    #[inline(always)]
    pub(crate) fn exp_neg(self) -> (F4, F4) {
        // 1.5 * 2^23: adding and subtracting it rounds to the nearest integer without a branch
        // or a float-to-int conversion.
        const ROUND: f32 = 12_582_912.0;
        const LOG2_E: f32 = core::f32::consts::LOG2_E;
        // ln 2 split so that n * LN2_HI is exact for |n| < 2^9 (Cody & Waite 1980).
        const LN2_HI: f32 = 0.693_145_75;
        const LN2_LO: f32 = 1.428_606_8e-6;
        // 2^23 + 127: n + BIAS keeps n + 127 in its low mantissa bits, for n in [-127, 0].
        const BIAS: f32 = 8_388_735.0;
        const TWO_POW_23_BITS: u32 = 0x4b00_0000;

        let y = (-self).max(-88.0);
        let n = (y * LOG2_E + ROUND) - ROUND; // integer-valued, in [-127, 0]
        let r = (y - n * LN2_HI) - n * LN2_LO;
        // Estrin's scheme: the same polynomial as Horner's, in half the dependent steps.
        let r2 = r * r;
        let r4 = r2 * r2;
        let q01 = r * (1.0 / 6.0) + 0.5;
        let q23 = r * (1.0 / 120.0) + 1.0 / 24.0;
        let q45 = r * (1.0 / 5040.0) + 1.0 / 720.0;
        let poly = q01 + r2 * q23 + r4 * q45;
        let p = r + r2 * poly; // expm1(r), degree 7
                               // 2^n from its bit pattern; n = -127 gives the bits of +0.0, flushing the tail to zero.
        let biased = n + BIAS;
        let scale = F4(core::array::from_fn(|i| {
            f32::from_bits((biased.0[i].to_bits() - TWO_POW_23_BITS) << 23)
        }));
        (scale + scale * p, scale * p + (scale - 1.0))
    }
}

/// `e^(-x)` and `e^(-x) - 1` for `x >= 0` (including `+inf`), both to a few ulp.
///
/// Both come from one Cody-Waite range reduction, `-x = n ln2 + r` with `|r| <= ln2 / 2`, and a
/// degree-7 Taylor polynomial for `expm1(r)` (truncation error `r^8/8! < 6e-9`). Then
/// `e^(-x) = 2^n (1 + expm1(r))` and `e^(-x) - 1 = 2^n expm1(r) + (2^n - 1)`, neither of which
/// cancels. Below `e^-87.7` the result flushes to exactly 0 (and -1).
#[cfg(test)]
pub(crate) fn exp_neg(x: f32) -> (f32, f32) {
    let (e, em1) = F4::splat(x).exp_neg();
    (e.0[0], em1.0[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_neg_matches_f64_across_the_range() {
        let mut x = 0.0f32;
        while x < 87.0 {
            let (e, em1) = exp_neg(x);
            let e64 = (-(x as f64)).exp();
            let em1_64 = (-(x as f64)).exp_m1();
            assert!(
                ((e as f64) - e64).abs() <= 3e-7 * e64,
                "e^-{x}: {e} vs {e64}"
            );
            assert!(
                ((em1 as f64) - em1_64).abs() <= 3e-7 * em1_64.abs(),
                "expm1(-{x}): {em1} vs {em1_64}"
            );
            x = if x < 1e-3 { x + 1e-6 } else { x * 1.001 + 1e-4 };
        }
    }

    #[test]
    fn exp_neg_at_the_ends() {
        assert_eq!(exp_neg(0.0), (1.0, 0.0));
        assert_eq!(exp_neg(88.0), (0.0, -1.0));
        assert_eq!(exp_neg(1e30), (0.0, -1.0));
        assert_eq!(exp_neg(f32::INFINITY), (0.0, -1.0));
        let (e, em1) = exp_neg(1e-30);
        assert_eq!(e, 1.0);
        assert!((em1 + 1e-30).abs() < 1e-36);
    }

    #[test]
    fn sqrt_is_exact() {
        assert_eq!(F4([0.0, 1.0, 4.0, 2.25]).sqrt(), F4([0.0, 1.0, 2.0, 1.5]));
        let v = [2.0f32, 3.0, 1e30, 1e-40];
        for (s, x) in F4(v).sqrt().0.iter().zip(v) {
            assert_eq!(*s, libm::sqrtf(x));
        }
    }
}
