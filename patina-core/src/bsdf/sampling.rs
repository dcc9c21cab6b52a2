//! Local-frame helpers and the cosine-weighted hemisphere.
//!
//! The shading frame has the normal on `+z`; `cos θ = w.z`. Directions point away from the
//! surface. [`basis`] is the branch-free orthonormal basis of Duff et al. 2017 ("Building an
//! orthonormal basis, revisited", JCGT 6(1)); [`cosine_hemisphere`] maps the unit square to
//! directions with density `cos θ / π` (Malley's method: uniform on the disk, projected up).

use core::f32::consts::{FRAC_1_PI, TAU};
use glam::{Vec2, Vec3};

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

/// `(sin φ, cos φ)` for `φ = 2π u`.
#[inline]
#[must_use]
pub fn sincos_turn(u: f32) -> (f32, f32) {
    libm::sincosf(TAU * u)
}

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
