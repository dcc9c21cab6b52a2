//! Counter-based random numbers keyed by (seed, item, sample index).
//!
//! Results must be bit-identical for any thread count, so no generator state is ever shared
//! between work items: every random number is a pure function of the scene seed, the item (a
//! pixel or texel index) and the sample index, plus a per-draw counter. The mixing function is
//! the 64-bit finaliser of SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number
//! generators", OOPSLA 2014), applied to the XOR-combined, separately mixed keys so that
//! neighbouring keys give unrelated streams.

/// SplitMix64's finaliser, shared with `patina-maps` so the workspace has one mixer.
pub use patina_maps::rng::mix64;

/// A 64-bit hash of three keys; order matters (`hash3(a, b, c) != hash3(b, a, c)` in general).
#[inline]
#[must_use]
pub const fn hash3(a: u64, b: u64, c: u64) -> u64 {
    // Distinct odd constants keep (a, b, c) and its permutations apart.
    mix64(mix64(mix64(a ^ 0x9e37_79b9_7f4a_7c15) ^ b.wrapping_mul(0xd1b5_4a32_d192_ed03)) ^ c)
}

/// The random stream of one (seed, item, sample): a key plus a draw counter.
///
/// Cheap to create (no allocation, 16 bytes); create one per sample in the hot loop.
#[derive(Clone, Copy, Debug)]
pub struct SampleRng {
    key: u64,
    counter: u64,
}

impl SampleRng {
    /// The stream for `sample` of `item` (pixel or texel index) under `seed`.
    #[inline]
    #[must_use]
    pub const fn new(seed: u64, item: u64, sample: u64) -> Self {
        SampleRng {
            key: hash3(seed, item, sample),
            counter: 0,
        }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let v = mix64(self.key ^ mix64(self.counter.wrapping_add(0x632b_e59b_d9b4_e019)));
        self.counter = self.counter.wrapping_add(1);
        v
    }

    /// A uniform float in `[0, 1)` (24 random bits, so never exactly 1).
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Two uniform floats in `[0, 1)`.
    #[inline]
    pub fn next_2d(&mut self) -> [f32; 2] {
        let v = self.next_u64();
        [
            (v >> 40) as f32 * (1.0 / (1u64 << 24) as f32),
            ((v >> 16) & 0xff_ffff) as f32 * (1.0 / (1u64 << 24) as f32),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_key_same_stream_and_keys_are_separated() {
        let mut a = SampleRng::new(1, 2, 3);
        let mut b = SampleRng::new(1, 2, 3);
        for _ in 0..10 {
            assert_eq!(a.next_u64(), b.next_u64());
        }
        let first = |s, i, n| SampleRng::new(s, i, n).next_u64();
        assert_ne!(first(1, 2, 3), first(1, 3, 2));
        assert_ne!(first(1, 2, 3), first(2, 2, 3));
        assert_ne!(first(0, 0, 0), first(0, 0, 1));
    }

    #[test]
    fn floats_are_uniform_in_unit_interval() {
        // Mean 1/2 and variance 1/12 of U(0,1); 1e5 draws give standard errors of ~1e-3.
        let n = 100_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        let mut bins = [0u32; 10];
        for i in 0..n {
            let x = SampleRng::new(7, i, 0).next_f32();
            assert!((0.0..1.0).contains(&x));
            sum += f64::from(x);
            sum2 += f64::from(x) * f64::from(x);
            bins[(x * 10.0) as usize] += 1;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 0.005, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.003, "variance {var}");
        // Each decile holds 10% +- 5 sigma (sigma = sqrt(n p (1-p)) ~ 95).
        for b in bins {
            assert!((f64::from(b) - 10_000.0).abs() < 500.0, "bins {bins:?}");
        }
    }
}
