//! Local-frame helpers and the cosine-weighted hemisphere.
//!
//! The shading frame has the normal on `+z`; `cos θ = w.z`. Directions point away from the
//! surface. [`basis`] is the branch-free orthonormal basis of Duff et al. 2017 ("Building an
//! orthonormal basis, revisited", JCGT 6(1)); [`cosine_hemisphere`] maps the unit square to
//! directions with density `cos θ / π` (Malley's method: uniform on the disk, projected up).

use core::f32::consts::FRAC_1_PI;
use glam::{Vec2, Vec3};

use crate::lanes::Dir8;
use crate::math::F8;

/// The mirror image of `w` about the normal: `(-x, -y, z)`.
#[inline]
#[must_use]
pub fn mirror(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

/// Two unit vectors that complete the unit vector `n` to a right-handed orthonormal basis.
#[inline]
#[must_use]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// `(sin φ, cos φ)` for `φ = 2π u`, to within 2e-7 of the exact values for every `u` with
/// `|u| < 2^20` (tested against `f64`); larger finite `u` still give a unit pair.
///
/// With the angle in turns the range reduction is exact: `u` less its nearest quarter turn
/// leaves `t` in `[-1/8, 1/8]` turn (the subtraction is exact by Sterbenz's lemma), where the
/// Taylor series of `sin 2πt` to `t⁹` and of `cos 2πt` to `t¹⁰` are within 2e-9; the quarter
/// turn then swaps and negates. Straight-line arithmetic, so its lane form
/// (`sincos_turn_lanes`, used by the lane-wise BSDF) gives the same bits eight lanes at a
/// time; `libm::sincosf`, used before, branches and cannot run across lanes.
#[inline]
#[must_use]
pub fn sincos_turn(u: f32) -> (f32, f32) {
    // `u = q/4 + t`: `q` the nearest quarter turn, `t` exact by Sterbenz's lemma; `m` is
    // `q` modulo 4 (in -2..2), exactly.
    let q = (u * 4.0 + ROUND) - ROUND;
    let t = u - q * 0.25;
    let m = q - ((q * 0.25 + ROUND) - ROUND) * 4.0;
    let x = t * t;
    let s = t * (S1 + x * (S3 + x * (S5 + x * (S7 + x * S9))));
    let c = 1.0 + x * (C2 + x * (C4 + x * (C6 + x * (C8 + x * C10))));
    // The quarter turn swaps and negates, without a branch on it (random `u` would make one
    // unpredictable, and `if` between floats compiles to jumps): `k` is the quarter 0..4 (`m`
    // is an integer in -2..=2), odd quarters swap sine and cosine, quarters 2 and 3 negate the
    // sine, 1 and 2 the cosine.
    let k = (m as i32) & 3;
    let swap = 0u32.wrapping_sub((k & 1) as u32);
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let a = f32::from_bits((sb & !swap) | (cb & swap));
    let b = f32::from_bits((cb & !swap) | (sb & swap));
    // -1 where bit 0 of `negative` is set, else 1.
    let sign = |negative: i32| f32::from_bits(1.0f32.to_bits() | ((negative & 1) as u32) << 31);
    let (sin_sign, cos_sign) = (sign(k >> 1), sign(k ^ (k >> 1)));
    (a * sin_sign, b * cos_sign)
}

/// [`sincos_turn`] at eight lanes, bit for bit.
#[inline(always)]
pub(crate) fn sincos_turn_lanes(u: F8) -> (F8, F8) {
    let q = (u * 4.0 + ROUND) - ROUND;
    let t = u - q * 0.25;
    let m = q - ((q * 0.25 + ROUND) - ROUND) * 4.0;
    let x = t * t;
    let s = t * ((((x * S9 + S7) * x + S5) * x + S3) * x + S1);
    let c = ((((x * C10 + C8) * x + C6) * x + C4) * x + C2) * x + 1.0;
    let is = |v: f32| m.eq(F8::splat(v));
    let swap = is(1.0).or(is(-1.0));
    let (minus, plus) = (F8::splat(-1.0), F8::splat(1.0));
    let sin_sign = is(2.0).or(is(-2.0)).or(is(-1.0)).select(minus, plus);
    let cos_sign = is(1.0).or(is(2.0)).or(is(-2.0)).select(minus, plus);
    let (a, b) = (swap.select(c, s), swap.select(s, c));
    (a * sin_sign, b * cos_sign)
}

/// [`cosine_hemisphere`] at eight lanes, bit for bit.
#[inline(always)]
pub(crate) fn cosine_hemisphere_lanes(u: [F8; 2]) -> Dir8 {
    let r2 = u[0].clamp_keep_nan(0.0, 1.0);
    let r = r2.sqrt();
    let (s, c) = sincos_turn_lanes(u[1]);
    Dir8 {
        x: r * c,
        y: r * s,
        z: (F8::splat(1.0) - r2).sqrt(),
    }
}

/// 1.5 * 2^23: adding and subtracting it rounds to the nearest integer (ties to even).
const ROUND: f32 = 12_582_912.0;
/// The Taylor coefficients of `sin 2πt` and `cos 2πt` in `t`: `±(2π)^k / k!`.
const TAU64: f64 = core::f64::consts::TAU;
const S1: f32 = TAU64 as f32;
const S3: f32 = (-TAU64 * TAU64 * TAU64 / 6.0) as f32;
const S5: f32 = (TAU64 * TAU64 * TAU64 * TAU64 * TAU64 / 120.0) as f32;
const S7: f32 = (-TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 / 5040.0) as f32;
const S9: f32 =
    (TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 / 362_880.0) as f32;
const C2: f32 = (-TAU64 * TAU64 / 2.0) as f32;
const C4: f32 = (TAU64 * TAU64 * TAU64 * TAU64 / 24.0) as f32;
const C6: f32 = (-TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 / 720.0) as f32;
const C8: f32 = (TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 / 40_320.0) as f32;
const C10: f32 = (-TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64 * TAU64
    / 3_628_800.0) as f32;

/// A cosine-distributed direction on the upper hemisphere (`z >= 0`) from `u` in `[0, 1)²`.
#[inline]
#[must_use]
pub fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let r2 = u.x.clamp(0.0, 1.0);
    let r = libm::sqrtf(r2);
    let (s, c) = sincos_turn(u.y);
    Vec3::new(r * c, r * s, libm::sqrtf(1.0 - r2))
}

/// Density of [`cosine_hemisphere`] with respect to solid angle: `max(cos θ, 0) / π`.
#[inline]
#[must_use]
pub fn cosine_hemisphere_pdf(w: Vec3) -> f32 {
    w.z.max(0.0) * FRAC_1_PI
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn basis_is_orthonormal_everywhere() {
        let dirs = [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.3, -0.4, 0.866).normalize(),
            Vec3::new(1e-4, 1e-4, -1.0).normalize(),
            Vec3::new(-0.7, 0.7, 1e-7).normalize(),
        ];
        for n in dirs {
            let (t, b) = basis(n);
            for (x, y) in [(t, b), (t, n), (b, n)] {
                assert!(x.dot(y).abs() < 1e-6, "{n}: {x} . {y}");
            }
            for v in [t, b] {
                assert!((v.length() - 1.0).abs() < 1e-6);
            }
            assert!((t.cross(b) - n).length() < 1e-5, "right-handed at {n}");
        }
    }

    #[test]
    fn sincos_turn_matches_f64_and_its_lanes() {
        let mut worst = 0.0f64;
        let n = 1u32 << 20;
        let mut lanes = [0.0f32; 8];
        for i in 0..n {
            let u = i as f32 / n as f32;
            let (s, c) = sincos_turn(u);
            let phi = core::f64::consts::TAU * u as f64;
            worst = worst
                .max((s as f64 - phi.sin()).abs())
                .max((c as f64 - phi.cos()).abs());
            lanes[i as usize % 8] = u;
            if i % 8 == 7 {
                let (ls, lc) = sincos_turn_lanes(F8::load(&lanes));
                let (ls, lc) = (ls.to_array(), lc.to_array());
                for (l, &v) in lanes.iter().enumerate() {
                    let (s, c) = sincos_turn(v);
                    assert_eq!(
                        (ls[l].to_bits(), lc[l].to_bits()),
                        (s.to_bits(), c.to_bits())
                    );
                }
            }
        }
        std::eprintln!("sincos_turn: worst error {worst:e} over {n} turns");
        assert!(worst < 2e-7, "worst error {worst}");
        // The quarter turns are exact, and the ends of [0, 1) close the circle.
        assert_eq!(sincos_turn(0.0), (0.0, 1.0));
        assert_eq!(sincos_turn(0.25), (1.0, 0.0));
        assert_eq!(sincos_turn(0.5), (-0.0, -1.0));
        assert_eq!(sincos_turn(0.75), (-1.0, -0.0));
        let (s, c) = sincos_turn(1.0 - f32::EPSILON / 2.0);
        assert!(s < 0.0 && s > -1e-6 && c == 1.0);
        assert!(sincos_turn(f32::NAN).0.is_nan());
        for whole in [-3.0f32, 7.0, 1000.0, 524_288.0] {
            for k in 0..64 {
                let u = whole + k as f32 / 64.0 + 0.003;
                let (s, c) = sincos_turn(u);
                let phi = core::f64::consts::TAU * u as f64;
                assert!((s as f64 - phi.sin()).abs() < 2e-7, "{u}");
                assert!((c as f64 - phi.cos()).abs() < 2e-7, "{u}");
            }
        }
        let (s, c) = sincos_turn(-1e30);
        assert!(((s * s + c * c) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn cosine_hemisphere_is_unit_and_upper() {
        for i in 0..32 {
            for j in 0..32 {
                let u = Vec2::new(i as f32 / 31.0, j as f32 / 32.0);
                let w = cosine_hemisphere(u);
                assert!((w.length() - 1.0).abs() < 1e-6 && w.z >= 0.0);
            }
        }
        // The mean of cos θ under density cos θ / π is 2/3.
        let n = 200;
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                let u = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                sum += cosine_hemisphere(u).z as f64;
            }
        }
        assert!((sum / (n * n) as f64 - 2.0 / 3.0).abs() < 1e-4);
    }
}
