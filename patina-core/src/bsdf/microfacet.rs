//! The isotropic GGX (Trowbridge-Reitz) microfacet reflection lobe, with visible-normal sampling.
//!
//! - Distribution (Walter et al. 2007, "Microfacet models for refraction through rough
//!   surfaces"): `D(h) = α² / (π (cos²θ_h (α² - 1) + 1)²)`.
//! - Masking-shadowing: the height-correlated Smith form `G2 = 1 / (1 + Λ(wo) + Λ(wi))`
//!   (Heitz 2014, "Understanding the masking-shadowing function"), with
//!   `Λ(w) = (A(w)/cos θ - 1) / 2`, `A(w) = sqrt(cos²θ + α² sin²θ)`. Then the BRDF
//!   `F D G2 / (4 cos θo cos θi)` simplifies to `F D / (2 (A(wo) cos θi + A(wi) cos θo))`,
//!   which has no division by a vanishing cosine.
//! - Sampling: visible normals by the spherical-cap construction of Dupuy & Benyoub 2023
//!   ("Sampling visible GGX normals with spherical caps"), then mirror reflection. The density
//!   of the reflected direction is `G1(wo) D(h) / (4 cos θo) = D(h) / (2 (cos θo + A(wo)))`.
//!
//! Roughness below [`ALPHA_MIN`] is raised to it: the lobe stays a finite function (a true mirror
//! is a delta, which `eval`/`pdf` cannot represent).

use core::f32::consts::FRAC_1_PI;
use glam::{Vec2, Vec3};

use super::sampling::{sincos_turn, sincos_turn_lanes};
use crate::lanes::Dir8;
use crate::math::F8;

/// The smallest GGX roughness used; smaller values (including 0) are raised to it.
pub const ALPHA_MIN: f32 = 1e-3;

/// `D(h)` for `cos θ_h = cos_h`.
#[inline]
#[must_use]
pub fn ggx_d(cos_h: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let c2 = cos_h * cos_h;
    let t = c2 * (a2 - 1.0) + 1.0;
    a2 * FRAC_1_PI / (t * t).max(f32::MIN_POSITIVE)
}

/// `A(w) = sqrt(cos²θ + α² sin²θ)` (so that `Λ(w) = (A / cos θ - 1) / 2`).
#[inline]
#[must_use]
pub fn ggx_a(cos: f32, alpha: f32) -> f32 {
    let c2 = cos * cos;
    libm::sqrtf(c2 + alpha * alpha * (1.0 - c2).max(0.0))
}

/// Smith masking of one direction, `G1 = 2 cos θ / (cos θ + A)`.
#[inline]
#[must_use]
pub fn ggx_g1(cos: f32, alpha: f32) -> f32 {
    2.0 * cos / (cos + ggx_a(cos, alpha)).max(f32::MIN_POSITIVE)
}

/// The GGX BRDF without Fresnel, `D G2 / (4 cos θo cos θi)`, and the density of
/// [`ggx_sample`], for `wo`, `wi` in the upper hemisphere and `h` their unit half vector.
#[inline]
#[must_use]
pub fn ggx_eval_pdf(wo: Vec3, wi: Vec3, h: Vec3, alpha: f32) -> (f32, f32) {
    // D = α² / (π t²); both results share it, each with one division.
    let a2 = alpha * alpha;
    let c2 = h.z * h.z;
    let t = c2 * (a2 - 1.0) + 1.0;
    let k = 0.5 * a2 * FRAC_1_PI;
    let t2 = t * t;
    let ao = ggx_a(wo.z, alpha);
    let ai = ggx_a(wi.z, alpha);
    let f = k / (t2 * (ao * wi.z + ai * wo.z)).max(f32::MIN_POSITIVE);
    let pdf = k / (t2 * (wo.z + ao)).max(f32::MIN_POSITIVE);
    (f, pdf)
}

/// [`ggx_eval_pdf`] at eight lanes from the cosines it reads (`wo.z`, `wi.z`, `h.z`): lane `l`
/// is bit for bit the scalar result for lane `l`'s inputs.
#[inline(always)]
pub(crate) fn ggx_eval_pdf_lanes(wo_z: F8, wi_z: F8, h_z: F8, alpha: F8) -> (F8, F8) {
    let a2 = alpha * alpha;
    let t = h_z * h_z * (a2 - 1.0) + 1.0;
    let k = a2 * 0.5 * FRAC_1_PI;
    let t2 = t * t;
    let a_of = |cos: F8| {
        let c2 = cos * cos;
        (c2 + a2 * (F8::splat(1.0) - c2).max(0.0)).sqrt()
    };
    let (ao, ai) = (a_of(wo_z), a_of(wi_z));
    let f = k / (t2 * (ao * wi_z + ai * wo_z)).max(f32::MIN_POSITIVE);
    let pdf = k / (t2 * (wo_z + ao)).max(f32::MIN_POSITIVE);
    (f, pdf)
}

/// Samples a visible normal for `wo` (upper hemisphere) and reflects `wo` about it.
/// The result may lie below the horizon (the caller rejects it).
#[inline]
#[must_use]
pub fn ggx_sample(wo: Vec3, alpha: f32, u: Vec2) -> Vec3 {
    let v = Vec3::new(wo.x * alpha, wo.y * alpha, wo.z).normalize_or(Vec3::Z);
    let (s, c) = sincos_turn(u.x);
    let z = (1.0 - u.y) * (1.0 + v.z) - v.z;
    let sin_t = libm::sqrtf((1.0 - z * z).clamp(0.0, 1.0));
    let hs = Vec3::new(sin_t * c, sin_t * s, z) + v;
    let h = Vec3::new(hs.x * alpha, hs.y * alpha, hs.z.max(0.0)).normalize_or(Vec3::Z);
    2.0 * wo.dot(h) * h - wo
}

/// [`ggx_sample`] at eight lanes (each its own `wo`, roughness and random numbers), bit for
/// bit.
#[inline(always)]
pub(crate) fn ggx_sample_lanes(wo: Dir8, alpha: F8, u: [F8; 2]) -> Dir8 {
    let v = Dir8 {
        x: wo.x * alpha,
        y: wo.y * alpha,
        z: wo.z,
    }
    .normalize_or_z();
    let (s, c) = sincos_turn_lanes(u[0]);
    let z = (F8::splat(1.0) - u[1]) * (v.z + 1.0) - v.z;
    let sin_t = (F8::splat(1.0) - z * z).clamp_keep_nan(0.0, 1.0).sqrt();
    let hs = Dir8 {
        x: sin_t * c,
        y: sin_t * s,
        z,
    } + v;
    let h = Dir8 {
        x: hs.x * alpha,
        y: hs.y * alpha,
        z: hs.z.max(0.0),
    }
    .normalize_or_z();
    h.scale(wo.dot(h) * 2.0) - wo
}

/// The Phong exponent with the same peak as GGX roughness `alpha`, `2/α² - 2`
/// (Walter et al. 2007, §5.2).
#[inline]
#[must_use]
pub fn alpha_to_phong(alpha: f32) -> f32 {
    let a = alpha.max(ALPHA_MIN);
    (2.0 / (a * a) - 2.0).max(0.0)
}

/// The GGX roughness with the same peak as Phong exponent `e`, `sqrt(2 / (e + 2))`.
#[inline]
#[must_use]
pub fn phong_to_alpha(exponent: f32) -> f32 {
    libm::sqrtf(2.0 / (exponent.max(0.0) + 2.0)).clamp(ALPHA_MIN, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    #[test]
    fn distribution_projects_to_one() {
        // ∫ D(h) cos θ_h dω = 1 (Walter et al. 2007, eq. 4), by midpoint quadrature in cos θ_h.
        for alpha in [0.05f32, 0.2, 0.5, 1.0] {
            let n = 200_000;
            let mut sum = 0.0f64;
            for i in 0..n {
                let c = (i as f64 + 0.5) / n as f64;
                sum += ggx_d(c as f32, alpha) as f64 * c * 2.0 * PI as f64 / n as f64;
            }
            assert!((sum - 1.0).abs() < 2e-3, "alpha {alpha}: {sum}");
        }
    }

    #[test]
    fn sampled_directions_have_consistent_density() {
        // The density integrated over the upper hemisphere must equal the fraction of samples
        // that land there (the rest fall below the horizon and are rejected).
        for alpha in [0.1f32, 0.4, 0.9] {
            let wo = Vec3::new(0.5, 0.1, 0.86).normalize();
            let n = 600;
            let mut mass = 0.0f64;
            for i in 0..n {
                for j in 0..n {
                    let c = (i as f32 + 0.5) / n as f32;
                    let phi = (j as f32 + 0.5) / n as f32 * 2.0 * PI;
                    let s = libm::sqrtf(1.0 - c * c);
                    let wi = Vec3::new(s * libm::cosf(phi), s * libm::sinf(phi), c);
                    let h = (wo + wi).normalize();
                    mass += ggx_eval_pdf(wo, wi, h, alpha).1 as f64;
                }
            }
            mass *= 2.0 * PI as f64 / (n * n) as f64;
            // The mass below the horizon is what sampling loses (41% at alpha 0.9 for this wo,
            // by an independent f64 quadrature of the same density).
            assert!(mass <= 1.0 + 2e-3 && mass > 0.5, "alpha {alpha}: {mass}");
            let mut above = 0usize;
            let m = 300;
            for i in 0..m {
                for j in 0..m {
                    let u = Vec2::new((i as f32 + 0.5) / m as f32, (j as f32 + 0.5) / m as f32);
                    if ggx_sample(wo, alpha, u).z > 0.0 {
                        above += 1;
                    }
                }
            }
            let frac = above as f64 / (m * m) as f64;
            assert!(
                (frac - mass).abs() < 5e-3,
                "alpha {alpha}: sampled {frac} vs pdf mass {mass}"
            );
        }
    }

    #[test]
    fn phong_alpha_mapping_round_trips() {
        for a in [0.01f32, 0.1, 0.3, 0.7, 1.0] {
            assert!((phong_to_alpha(alpha_to_phong(a)) - a).abs() < 1e-4 * (1.0 + 1.0 / a));
        }
    }

    #[test]
    fn degenerate_inputs_stay_finite() {
        let wo = Vec3::new(1.0, 0.0, 0.0);
        for u in [Vec2::ZERO, Vec2::ONE, Vec2::new(0.5, 1.0)] {
            assert!(ggx_sample(wo, ALPHA_MIN, u).is_finite());
            assert!(ggx_sample(Vec3::Z, 1.0, u).is_finite());
        }
        let (f, p) = ggx_eval_pdf(wo, wo, wo, ALPHA_MIN);
        assert!(f.is_finite() && p.is_finite());
    }
}
