//! The math backend shim: four channels at a time, and the few transcendental functions the
//! Kubelka-Munk kernel needs, in a form that stays in SIMD registers.
//!
//! `libm`'s functions are opaque calls (its `sqrtf` is inline assembly on x86), which keeps
//! loops over channels scalar. The kernel instead works on four channels at a time ([`F4`])
//! with straight-line arithmetic: on x86-64 an SSE register (SSE2 is part of the baseline, so
//! no feature detection is needed), elsewhere a `[f32; 4]` that LLVM maps onto NEON or
//! wasm-simd lanes where the target has them. Both backends perform the same IEEE operations
//! in the same order, so they give the same bits. Accuracy is tested against `f64` below.

use crate::spectrum::Spectrum;
use core::ops::{Add, Div, Mul, Neg, Sub};

#[cfg(target_arch = "x86_64")]
use core::arch::x86_64 as sse;

/// Four channels processed together.
///
/// On x86-64 it wraps an SSE register, so that values flow between operations (and between
/// inlined kernels) without round trips through memory: with a `[f32; 4]`, LLVM spilled the
/// lanes to the stack between calls and reloaded them as a vector, which stalls store
/// forwarding.
#[derive(Clone, Copy)]
pub(crate) struct F4(
    #[cfg(target_arch = "x86_64")] sse::__m128,
    #[cfg(not(target_arch = "x86_64"))] [f32; 4],
);

impl core::fmt::Debug for F4 {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        self.to_array().fmt(f)
    }
}

impl PartialEq for F4 {
    fn eq(&self, o: &F4) -> bool {
        self.to_array() == o.to_array()
    }
}

macro_rules! lanewise_op {
    ($trait:ident, $fn:ident, $op:tt, $sse:ident) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $fn(self, o: F4) -> F4 {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: SSE2 is part of the x86-64 baseline.
                unsafe {
                    F4(sse::$sse(self.0, o.0))
                }
                #[cfg(not(target_arch = "x86_64"))]
                F4(core::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
        impl $trait<f32> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $fn(self, o: f32) -> F4 {
                self $op F4::splat(o)
            }
        }
    };
}
lanewise_op!(Add, add, +, _mm_add_ps);
lanewise_op!(Sub, sub, -, _mm_sub_ps);
lanewise_op!(Mul, mul, *, _mm_mul_ps);
lanewise_op!(Div, div, /, _mm_div_ps);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline. Flipping the sign bit is IEEE negation.
        unsafe {
            F4(sse::_mm_xor_ps(self.0, sse::_mm_set1_ps(-0.0)))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(self.0.map(|a| -a))
    }
}

impl F4 {
    /// The four lanes.
    #[inline(always)]
    pub(crate) fn new(v: [f32; 4]) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            F4(sse::_mm_setr_ps(v[0], v[1], v[2], v[3]))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(v)
    }

    /// The lanes as an array.
    #[inline(always)]
    pub(crate) fn to_array(self) -> [f32; 4] {
        #[cfg(target_arch = "x86_64")]
        {
            let mut out = [0.0f32; 4];
            // SAFETY: SSE2 is part of the x86-64 baseline; the store writes exactly `out`.
            unsafe { sse::_mm_storeu_ps(out.as_mut_ptr(), self.0) };
            out
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.0
    }

    /// Lane 0.
    #[inline(always)]
    pub(crate) fn lane0(self) -> f32 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            sse::_mm_cvtss_f32(self.0)
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.0[0]
    }

    /// The same value in every lane.
    #[inline(always)]
    pub(crate) fn splat(v: f32) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            F4(sse::_mm_set1_ps(v))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4([v; 4])
    }

    /// Lane-wise `if a > v { a } else { v }` (so NaN lanes become `v`).
    #[inline(always)]
    pub(crate) fn max(self, v: f32) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline. MAXPS returns its second operand
        // unless the first is greater: exactly the expression above.
        unsafe {
            F4(sse::_mm_max_ps(self.0, sse::_mm_set1_ps(v)))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(self.0.map(|a| if a > v { a } else { v }))
    }

    /// Lane-wise `if a < v { a } else { v }` (so NaN lanes become `v`).
    #[inline(always)]
    pub(crate) fn min(self, v: f32) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline. MINPS returns its second operand
        // unless the first is smaller: exactly the expression above.
        unsafe {
            F4(sse::_mm_min_ps(self.0, sse::_mm_set1_ps(v)))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(self.0.map(|a| if a < v { a } else { v }))
    }

    /// Channels `base..base + 4` of `v`; past its last channel, the lanes repeat that channel.
    ///
    /// Repeating a channel (rather than padding with zeros) keeps every lane a value the
    /// kernels are valid for, so a lane-wise test over all four lanes is a test over the
    /// channels; and a spectrum that was just stored from a register reloads with one shuffle.
    #[inline(always)]
    pub(crate) fn load<S: Spectrum>(v: &S, base: usize) -> F4 {
        if let Some(c) = v.as_channels() {
            if let Some(four) = c.get(base..base + 4) {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: SSE2 is part of the x86-64 baseline; `four` holds 4 f32s.
                return unsafe { F4(sse::_mm_loadu_ps(four.as_ptr())) };
                #[cfg(not(target_arch = "x86_64"))]
                return F4([four[0], four[1], four[2], four[3]]);
            }
        }
        F4::new(core::array::from_fn(|j| {
            v.channel((base + j).min(S::CHANNELS - 1))
        }))
    }

    /// Writes the lanes back to channels `base..base + 4` of `v` (those that exist).
    #[inline(always)]
    pub(crate) fn store<S: Spectrum>(self, v: &mut S, base: usize) {
        if let Some(c) = v.as_channels_mut() {
            if let Some(four) = c.get_mut(base..base + 4) {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: SSE2 is part of the x86-64 baseline; `four` holds 4 f32s.
                unsafe {
                    sse::_mm_storeu_ps(four.as_mut_ptr(), self.0)
                };
                #[cfg(not(target_arch = "x86_64"))]
                four.copy_from_slice(&self.0);
                return;
            }
        }
        let a = self.to_array();
        for (j, x) in a.iter().enumerate() {
            if base + j < S::CHANNELS {
                *v.channel_mut(base + j) = *x;
            }
        }
    }

    /// `if_true` where `self < limit`, `if_false` elsewhere (NaN lanes take `if_false`).
    #[inline(always)]
    pub(crate) fn select_lt(self, limit: f32, if_true: F4, if_false: F4) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            let m = sse::_mm_cmplt_ps(self.0, sse::_mm_set1_ps(limit));
            F4(sse::_mm_or_ps(
                sse::_mm_and_ps(m, if_true.0),
                sse::_mm_andnot_ps(m, if_false.0),
            ))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(core::array::from_fn(|i| {
            if self.0[i] < limit {
                if_true.0[i]
            } else {
                if_false.0[i]
            }
        }))
    }

    /// Bit `i` set where lane `i` is `< limit` (NaN lanes clear).
    #[inline(always)]
    pub(crate) fn lt_mask(self, limit: f32) -> u32 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline; MOVMSKPS returns a 4-bit mask.
        unsafe {
            sse::_mm_movemask_ps(sse::_mm_cmplt_ps(self.0, sse::_mm_set1_ps(limit))) as u32
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let mut m = 0;
            for (i, a) in self.0.iter().enumerate() {
                if *a < limit {
                    m |= 1 << i;
                }
            }
            m
        }
    }

    /// Lanes that are finite and `> 0` kept, the others (NaN, negative, zero, infinite) set
    /// to `+0.0`; and bit `i` set where lane `i` was kept.
    #[inline(always)]
    pub(crate) fn positive_finite_or_zero(self) -> (F4, u32) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline. Both comparisons are false for NaN.
        unsafe {
            let keep = sse::_mm_and_ps(
                sse::_mm_cmplt_ps(sse::_mm_setzero_ps(), self.0),
                sse::_mm_cmplt_ps(self.0, sse::_mm_set1_ps(f32::INFINITY)),
            );
            (
                F4(sse::_mm_and_ps(keep, self.0)),
                sse::_mm_movemask_ps(keep) as u32,
            )
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let mut m = 0;
            let v = core::array::from_fn(|i| {
                let a = self.0[i];
                if a > 0.0 && a < f32::INFINITY {
                    m |= 1 << i;
                    a
                } else {
                    0.0
                }
            });
            (F4(v), m)
        }
    }

    /// Lane-wise [`f32::clamp`]: `lo` below `lo`, `hi` above `hi`, NaN stays NaN.
    #[inline(always)]
    pub(crate) fn clamp_keep_nan(self, lo: f32, hi: f32) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline. Comparisons with NaN are false, so NaN
        // lanes keep their value, as in `f32::clamp`.
        unsafe {
            let (l, h) = (sse::_mm_set1_ps(lo), sse::_mm_set1_ps(hi));
            let below = sse::_mm_cmplt_ps(self.0, l);
            let x = sse::_mm_or_ps(sse::_mm_and_ps(below, l), sse::_mm_andnot_ps(below, self.0));
            let above = sse::_mm_cmpgt_ps(x, h);
            F4(sse::_mm_or_ps(
                sse::_mm_and_ps(above, h),
                sse::_mm_andnot_ps(above, x),
            ))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(self.0.map(|a| a.clamp(lo, hi)))
    }

    /// Square root of every lane (correctly rounded on both backends).
    #[inline(always)]
    pub(crate) fn sqrt(self) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            F4(sse::_mm_sqrt_ps(self.0))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(self.0.map(libm::sqrtf))
    }

    /// `2^n` for lanes holding integer values `n + 2^23 + 127` (`n` in `[-127, 0]`): the
    /// float's low mantissa bits are `n + 127`, shifted into the exponent field. `n = -127`
    /// gives the bits of `+0.0`.
    #[inline(always)]
    fn pow2_from_biased(self) -> F4 {
        const TWO_POW_23_BITS: u32 = 0x4b00_0000;
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline; the casts reinterpret bits only.
        unsafe {
            let bits = sse::_mm_castps_si128(self.0);
            let e = sse::_mm_sub_epi32(bits, sse::_mm_set1_epi32(TWO_POW_23_BITS as i32));
            F4(sse::_mm_castsi128_ps(sse::_mm_slli_epi32::<23>(e)))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(self
            .0
            .map(|b| f32::from_bits((b.to_bits() - TWO_POW_23_BITS) << 23)))
    }

    /// `(e^(-x), e^(-x) - 1)` in every lane; see [`exp_neg`].
    #[inline(always)]
    pub(crate) fn exp_neg(self) -> (F4, F4) {
        exp_neg_wide(self)
    }
}

/// `(e^(-x), e^(-x) - 1)` in every lane of any [`Wide`] type, with the same operations (so
/// the same bits per lane) whatever the width; see [`exp_neg`].
#[inline(always)]
pub(crate) fn exp_neg_wide<W: Wide>(x: W) -> (W, W) {
    // 1.5 * 2^23: adding and subtracting it rounds to the nearest integer without a branch
    // or a float-to-int conversion.
    const ROUND: f32 = 12_582_912.0;
    const LOG2_E: f32 = core::f32::consts::LOG2_E;
    // ln 2 split so that n * LN2_HI is exact for |n| < 2^9 (Cody & Waite 1980).
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 2^23 + 127: n + BIAS keeps n + 127 in its low mantissa bits, for n in [-127, 0].
    const BIAS: f32 = 8_388_735.0;

    let y = (-x).max(-88.0);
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
    let scale = (n + BIAS).pow2_from_biased();
    (scale + scale * p, scale * p + (scale - 1.0))
}

/// A register of `WIDTH` lanes with the operations the lane-wise Kubelka-Munk kernels use,
/// so each kernel is written once for [`F4`] (baseline SSE2, any target) and for [`Avx8`]
/// (AVX2, chosen at run time). Implementations perform the same IEEE operations per lane.
pub(crate) trait Wide:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Add<f32, Output = Self>
    + Sub<f32, Output = Self>
    + Mul<f32, Output = Self>
    + Neg<Output = Self>
{
    /// Lanes per register.
    const WIDTH: usize;
    /// The same value in every lane.
    fn splat(v: f32) -> Self;
    /// Lane-wise `if a > v { a } else { v }`.
    fn max(self, v: f32) -> Self;
    /// Lane-wise `if a < v { a } else { v }`.
    fn min(self, v: f32) -> Self;
    /// `if_true` where `self < limit`, `if_false` elsewhere (NaN lanes take `if_false`).
    fn select_lt(self, limit: f32, if_true: Self, if_false: Self) -> Self;
    /// See [`F4::pow2_from_biased`].
    fn pow2_from_biased(self) -> Self;
    /// Square root of every lane (correctly rounded).
    fn sqrt(self) -> Self;
    /// Lane-wise [`f32::clamp`]: `lo` below `lo`, `hi` above `hi`, NaN stays NaN.
    fn clamp_keep_nan(self, lo: f32, hi: f32) -> Self;
    /// Lanes `WIDTH h .. WIDTH (h + 1)` of `a`.
    fn load_lanes(a: &[f32; 8], h: usize) -> Self;
    /// Writes the register to lanes `WIDTH h .. WIDTH (h + 1)` of `a`.
    fn store_lanes(self, a: &mut [f32; 8], h: usize);
}

impl Wide for F4 {
    const WIDTH: usize = 4;
    #[inline(always)]
    fn splat(v: f32) -> F4 {
        F4::splat(v)
    }
    #[inline(always)]
    fn max(self, v: f32) -> F4 {
        F4::max(self, v)
    }
    #[inline(always)]
    fn min(self, v: f32) -> F4 {
        F4::min(self, v)
    }
    #[inline(always)]
    fn select_lt(self, limit: f32, if_true: F4, if_false: F4) -> F4 {
        F4::select_lt(self, limit, if_true, if_false)
    }
    #[inline(always)]
    fn pow2_from_biased(self) -> F4 {
        F4::pow2_from_biased(self)
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        F4::sqrt(self)
    }
    #[inline(always)]
    fn clamp_keep_nan(self, lo: f32, hi: f32) -> F4 {
        F4::clamp_keep_nan(self, lo, hi)
    }
    #[inline(always)]
    fn load_lanes(a: &[f32; 8], h: usize) -> F4 {
        F4::new([a[4 * h], a[4 * h + 1], a[4 * h + 2], a[4 * h + 3]])
    }
    #[inline(always)]
    fn store_lanes(self, a: &mut [f32; 8], h: usize) {
        a[4 * h..4 * h + 4].copy_from_slice(&self.to_array());
    }
}

/// Eight lanes in one AVX register.
///
/// Only for code compiled with AVX2 enabled (`#[target_feature(enable = "avx2")]`) and run
/// after [`has_avx2`] said yes: its operations are AVX and AVX2 instructions, and nothing
/// here checks the CPU again.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct Avx8(sse::__m256);

#[cfg(target_arch = "x86_64")]
macro_rules! avx_op {
    ($trait:ident, $fn:ident, $op:tt, $avx:ident) => {
        impl $trait for Avx8 {
            type Output = Avx8;
            #[inline(always)]
            fn $fn(self, o: Avx8) -> Avx8 {
                // SAFETY: `Avx8` only exists in code that runs on AVX2 CPUs (see the type).
                unsafe { Avx8(sse::$avx(self.0, o.0)) }
            }
        }
        impl $trait<f32> for Avx8 {
            type Output = Avx8;
            #[inline(always)]
            fn $fn(self, o: f32) -> Avx8 {
                self $op <Avx8 as Wide>::splat(o)
            }
        }
    };
}
#[cfg(target_arch = "x86_64")]
avx_op!(Add, add, +, _mm256_add_ps);
#[cfg(target_arch = "x86_64")]
avx_op!(Sub, sub, -, _mm256_sub_ps);
#[cfg(target_arch = "x86_64")]
avx_op!(Mul, mul, *, _mm256_mul_ps);
#[cfg(target_arch = "x86_64")]
avx_op!(Div, div, /, _mm256_div_ps);

#[cfg(target_arch = "x86_64")]
impl Neg for Avx8 {
    type Output = Avx8;
    #[inline(always)]
    fn neg(self) -> Avx8 {
        // SAFETY: as for every `Avx8` operation. Flipping the sign bit is IEEE negation.
        unsafe { Avx8(sse::_mm256_xor_ps(self.0, sse::_mm256_set1_ps(-0.0))) }
    }
}

// SAFETY (every block below): `Avx8` only exists in code that runs on AVX2 CPUs. The
// comparisons are the ordered, non-signalling `<` and `>` of the SSE forms, so NaN lanes
// behave as in `F4`; MAXPS and MINPS return their second operand unless the first is
// greater (smaller), as `F4::max` and `F4::min` do.
#[cfg(target_arch = "x86_64")]
impl Wide for Avx8 {
    const WIDTH: usize = 8;
    #[inline(always)]
    fn splat(v: f32) -> Avx8 {
        unsafe { Avx8(sse::_mm256_set1_ps(v)) }
    }
    #[inline(always)]
    fn max(self, v: f32) -> Avx8 {
        unsafe { Avx8(sse::_mm256_max_ps(self.0, sse::_mm256_set1_ps(v))) }
    }
    #[inline(always)]
    fn min(self, v: f32) -> Avx8 {
        unsafe { Avx8(sse::_mm256_min_ps(self.0, sse::_mm256_set1_ps(v))) }
    }
    #[inline(always)]
    fn select_lt(self, limit: f32, if_true: Avx8, if_false: Avx8) -> Avx8 {
        unsafe {
            let m = sse::_mm256_cmp_ps::<{ sse::_CMP_LT_OQ }>(self.0, sse::_mm256_set1_ps(limit));
            Avx8(sse::_mm256_blendv_ps(if_false.0, if_true.0, m))
        }
    }
    #[inline(always)]
    fn pow2_from_biased(self) -> Avx8 {
        const TWO_POW_23_BITS: i32 = 0x4b00_0000;
        unsafe {
            let bits = sse::_mm256_castps_si256(self.0);
            let e = sse::_mm256_sub_epi32(bits, sse::_mm256_set1_epi32(TWO_POW_23_BITS));
            Avx8(sse::_mm256_castsi256_ps(sse::_mm256_slli_epi32::<23>(e)))
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Avx8 {
        unsafe { Avx8(sse::_mm256_sqrt_ps(self.0)) }
    }
    #[inline(always)]
    fn clamp_keep_nan(self, lo: f32, hi: f32) -> Avx8 {
        unsafe {
            let (l, h) = (sse::_mm256_set1_ps(lo), sse::_mm256_set1_ps(hi));
            let below = sse::_mm256_cmp_ps::<{ sse::_CMP_LT_OQ }>(self.0, l);
            let x = sse::_mm256_blendv_ps(self.0, l, below);
            let above = sse::_mm256_cmp_ps::<{ sse::_CMP_GT_OQ }>(x, h);
            Avx8(sse::_mm256_blendv_ps(x, h, above))
        }
    }
    #[inline(always)]
    fn load_lanes(a: &[f32; 8], _h: usize) -> Avx8 {
        unsafe { Avx8(sse::_mm256_loadu_ps(a.as_ptr())) }
    }
    #[inline(always)]
    fn store_lanes(self, a: &mut [f32; 8], _h: usize) {
        unsafe { sse::_mm256_storeu_ps(a.as_mut_ptr(), self.0) }
    }
}

/// Whether this CPU runs AVX2 code: the instructions (CPUID leaves 1 and 7) and the operating
/// system's support for the AVX registers (XCR0), as the Intel SDM (vol. 1, 14.3) prescribes;
/// asked once. `core` only, so `no_std` hosts get the wide kernels too.
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn has_avx2() -> bool {
    use core::sync::atomic::{AtomicU8, Ordering};
    // 0 not asked yet, 1 no, 2 yes.
    static STATE: AtomicU8 = AtomicU8::new(0);
    match STATE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let yes = detect_avx2();
            STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
            yes
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[cold]
fn detect_avx2() -> bool {
    #[target_feature(enable = "xsave")]
    fn xcr0() -> u64 {
        // SAFETY: only called after CPUID reported OSXSAVE, so XGETBV is enabled.
        unsafe { sse::_xgetbv(0) }
    }
    let leaf1 = sse::__cpuid(1);
    // OSXSAVE (ECX bit 27) and AVX (bit 28).
    if leaf1.ecx & (0b11 << 27) != 0b11 << 27 {
        return false;
    }
    // SAFETY: OSXSAVE is set, so the CPU has XSAVE (the feature `xcr0` is compiled with).
    let os_saves_avx = unsafe { xcr0() } & 0b110 == 0b110;
    // The maximum leaf must reach 7; then AVX2 is leaf 7 EBX bit 5.
    os_saves_avx && sse::__cpuid(0).eax >= 7 && sse::__cpuid_count(7, 0).ebx & (1 << 5) != 0
}

/// A lane mask of [`F4`]: all bits set in a lane where a comparison held, none elsewhere.
#[derive(Clone, Copy, Debug)]
pub(crate) struct M4(F4);

macro_rules! compare {
    ($name:ident, $op:tt, $sse:ident) => {
        #[doc = concat!("Lane-wise `self ", stringify!($op), " o` (false where either is NaN).")]
        #[inline(always)]
        pub(crate) fn $name(self, o: F4) -> M4 {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: SSE2 is part of the x86-64 baseline.
            unsafe {
                M4(F4(sse::$sse(self.0, o.0)))
            }
            #[cfg(not(target_arch = "x86_64"))]
            M4(F4(core::array::from_fn(|i| {
                f32::from_bits(if self.0[i] $op o.0[i] { u32::MAX } else { 0 })
            })))
        }
    };
}

impl F4 {
    compare!(gt, >, _mm_cmpgt_ps);
    compare!(ge, >=, _mm_cmpge_ps);
    compare!(lt, <, _mm_cmplt_ps);
    compare!(le, <=, _mm_cmple_ps);
    compare!(eq, ==, _mm_cmpeq_ps);
}

impl M4 {
    /// Lane-wise and.
    #[inline(always)]
    pub(crate) fn and(self, o: M4) -> M4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            M4(F4(sse::_mm_and_ps(self.0 .0, o.0 .0)))
        }
        #[cfg(not(target_arch = "x86_64"))]
        M4(F4(core::array::from_fn(|i| {
            f32::from_bits(self.0 .0[i].to_bits() & o.0 .0[i].to_bits())
        })))
    }

    /// Lane-wise or.
    #[inline(always)]
    pub(crate) fn or(self, o: M4) -> M4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            M4(F4(sse::_mm_or_ps(self.0 .0, o.0 .0)))
        }
        #[cfg(not(target_arch = "x86_64"))]
        M4(F4(core::array::from_fn(|i| {
            f32::from_bits(self.0 .0[i].to_bits() | o.0 .0[i].to_bits())
        })))
    }

    /// `if_true` in the lanes of the mask, `if_false` in the others.
    #[inline(always)]
    pub(crate) fn select(self, if_true: F4, if_false: F4) -> F4 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            let m = self.0 .0;
            F4(sse::_mm_or_ps(
                sse::_mm_and_ps(m, if_true.0),
                sse::_mm_andnot_ps(m, if_false.0),
            ))
        }
        #[cfg(not(target_arch = "x86_64"))]
        F4(core::array::from_fn(|i| {
            if self.0 .0[i].to_bits() != 0 {
                if_true.0[i]
            } else {
                if_false.0[i]
            }
        }))
    }

    /// Bit `i` set where lane `i` is in the mask.
    #[inline(always)]
    pub(crate) fn bits(self) -> u32 {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of the x86-64 baseline; MOVMSKPS returns a 4-bit mask.
        unsafe {
            sse::_mm_movemask_ps(self.0 .0) as u32
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let mut m = 0;
            for (i, a) in self.0 .0.iter().enumerate() {
                if a.to_bits() != 0 {
                    m |= 1 << i;
                }
            }
            m
        }
    }

    /// The mask of the lanes whose bit `i` is set in `bits`.
    #[inline(always)]
    pub(crate) fn from_bits(bits: u32) -> M4 {
        let lane = |i: u32| f32::from_bits(if bits & (1 << i) != 0 { u32::MAX } else { 0 });
        M4(F4::new([lane(0), lane(1), lane(2), lane(3)]))
    }
}

/// Eight lanes as two [`F4`]: one value per shading point of a batch of eight (the lane-wise
/// BSDF's width), with the IEEE operations of the scalar code, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct F8(pub(crate) [F4; 2]);

/// A lane mask of [`F8`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct M8([M4; 2]);

macro_rules! lanewise_op8 {
    ($trait:ident, $fn:ident, $op:tt) => {
        impl $trait for F8 {
            type Output = F8;
            #[inline(always)]
            fn $fn(self, o: F8) -> F8 {
                F8([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
        impl $trait<f32> for F8 {
            type Output = F8;
            #[inline(always)]
            fn $fn(self, o: f32) -> F8 {
                let o = F4::splat(o);
                F8([self.0[0] $op o, self.0[1] $op o])
            }
        }
    };
}
lanewise_op8!(Add, add, +);
lanewise_op8!(Sub, sub, -);
lanewise_op8!(Mul, mul, *);
lanewise_op8!(Div, div, /);

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        F8([-self.0[0], -self.0[1]])
    }
}

macro_rules! compare8 {
    ($($name:ident),*) => {
        $(
            #[doc = concat!("[`F4::", stringify!($name), "`] over eight lanes.")]
            #[inline(always)]
            pub(crate) fn $name(self, o: F8) -> M8 {
                M8([self.0[0].$name(o.0[0]), self.0[1].$name(o.0[1])])
            }
        )*
    };
}

impl F8 {
    /// The eight lanes of `a`.
    #[inline(always)]
    pub(crate) fn load(a: &[f32; 8]) -> F8 {
        F8([
            F4::new([a[0], a[1], a[2], a[3]]),
            F4::new([a[4], a[5], a[6], a[7]]),
        ])
    }

    /// The lanes as an array.
    #[inline(always)]
    pub(crate) fn to_array(self) -> [f32; 8] {
        let (a, b) = (self.0[0].to_array(), self.0[1].to_array());
        [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
    }

    /// The same value in every lane.
    #[inline(always)]
    pub(crate) fn splat(v: f32) -> F8 {
        F8([F4::splat(v); 2])
    }

    /// [`F4::max`] over eight lanes.
    #[inline(always)]
    pub(crate) fn max(self, v: f32) -> F8 {
        F8([self.0[0].max(v), self.0[1].max(v)])
    }

    /// [`F4::min`] over eight lanes.
    #[inline(always)]
    pub(crate) fn min(self, v: f32) -> F8 {
        F8([self.0[0].min(v), self.0[1].min(v)])
    }

    /// [`F4::clamp_keep_nan`] over eight lanes.
    #[inline(always)]
    pub(crate) fn clamp_keep_nan(self, lo: f32, hi: f32) -> F8 {
        F8([
            self.0[0].clamp_keep_nan(lo, hi),
            self.0[1].clamp_keep_nan(lo, hi),
        ])
    }

    /// [`F4::sqrt`] over eight lanes.
    #[inline(always)]
    pub(crate) fn sqrt(self) -> F8 {
        F8([self.0[0].sqrt(), self.0[1].sqrt()])
    }

    compare8!(gt, ge, lt, le, eq);
}

impl Wide for F8 {
    const WIDTH: usize = 8;
    #[inline(always)]
    fn splat(v: f32) -> F8 {
        F8::splat(v)
    }
    #[inline(always)]
    fn max(self, v: f32) -> F8 {
        F8::max(self, v)
    }
    #[inline(always)]
    fn min(self, v: f32) -> F8 {
        F8::min(self, v)
    }
    #[inline(always)]
    fn select_lt(self, limit: f32, if_true: F8, if_false: F8) -> F8 {
        F8([
            self.0[0].select_lt(limit, if_true.0[0], if_false.0[0]),
            self.0[1].select_lt(limit, if_true.0[1], if_false.0[1]),
        ])
    }
    #[inline(always)]
    fn pow2_from_biased(self) -> F8 {
        F8([self.0[0].pow2_from_biased(), self.0[1].pow2_from_biased()])
    }
    #[inline(always)]
    fn sqrt(self) -> F8 {
        F8::sqrt(self)
    }
    #[inline(always)]
    fn clamp_keep_nan(self, lo: f32, hi: f32) -> F8 {
        F8::clamp_keep_nan(self, lo, hi)
    }
    #[inline(always)]
    fn load_lanes(a: &[f32; 8], _h: usize) -> F8 {
        F8::load(a)
    }
    #[inline(always)]
    fn store_lanes(self, a: &mut [f32; 8], _h: usize) {
        *a = self.to_array();
    }
}

impl M8 {
    /// Lane `i` set where `b[i]`.
    #[inline(always)]
    pub(crate) fn from_bools(b: &[bool; 8]) -> M8 {
        let mut bits = 0u32;
        for (i, &x) in b.iter().enumerate() {
            bits |= u32::from(x) << i;
        }
        M8([M4::from_bits(bits & 0xf), M4::from_bits(bits >> 4)])
    }

    /// Lane-wise and.
    #[inline(always)]
    pub(crate) fn and(self, o: M8) -> M8 {
        M8([self.0[0].and(o.0[0]), self.0[1].and(o.0[1])])
    }

    /// Lane-wise or.
    #[inline(always)]
    pub(crate) fn or(self, o: M8) -> M8 {
        M8([self.0[0].or(o.0[0]), self.0[1].or(o.0[1])])
    }

    /// `if_true` in the lanes of the mask, `if_false` in the others.
    #[inline(always)]
    pub(crate) fn select(self, if_true: F8, if_false: F8) -> F8 {
        F8([
            self.0[0].select(if_true.0[0], if_false.0[0]),
            self.0[1].select(if_true.0[1], if_false.0[1]),
        ])
    }

    /// Bit `i` set where lane `i` is in the mask.
    #[inline(always)]
    pub(crate) fn bits(self) -> u32 {
        self.0[0].bits() | self.0[1].bits() << 4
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
    (e.lane0(), em1.lane0())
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
        assert_eq!(
            F4::new([0.0, 1.0, 4.0, 2.25]).sqrt(),
            F4::new([0.0, 1.0, 2.0, 1.5])
        );
        let v = [2.0f32, 3.0, 1e30, 1e-40];
        for (s, x) in F4::new(v).sqrt().to_array().iter().zip(v) {
            assert_eq!(*s, libm::sqrtf(x));
        }
    }
}
