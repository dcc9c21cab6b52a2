//! The normalised modified Phong lobe around the mirror direction.
//!
//! `f(wo, wi) = (e + 2) / (2π) · max(0, r·wi)^e`, `r` the mirror image of `wo`
//! (Lafortune & Willems 1994, "Using the modified Phong reflectance model for physically based
//! rendering"): reciprocal (the angle between `wi` and the mirror of `wo` equals the angle
//! between `wo` and the mirror of `wi`) and energy-conserving (its albedo is at most 1, reached
//! at normal incidence). Sampling draws `cos α = u^(1/(e+1))` around `r`, density
//! `(e + 1) / (2π) · cos^e α`; directions that fall below the horizon are rejected by the
//! caller, so that density integrates to less than one over the upper hemisphere.
//!
//! The exponent is capped at [`PHONG_MAX`] so that values stay finite in `f32`.

// `!(x > 0.0)` is deliberate: NaN must take the rejecting branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use core::f32::consts::FRAC_1_PI;
use glam::{Vec2, Vec3};

use super::sampling::{basis, mirror, sincos_turn};

/// The largest Phong exponent accepted.
pub const PHONG_MAX: f32 = 1e6;

/// The lobe value (without Fresnel) and the density of [`phong_sample`].
#[inline]
#[must_use]
pub fn phong_eval_pdf(wo: Vec3, wi: Vec3, exponent: f32) -> (f32, f32) {
    let c = mirror(wo).dot(wi);
    if !(c > 0.0) {
        return (0.0, 0.0);
    }
    let p = libm::powf(c.min(1.0), exponent);
    let k = 0.5 * FRAC_1_PI * p;
    ((exponent + 2.0) * k, (exponent + 1.0) * k)
}

/// A direction around the mirror of `wo`; may lie below the horizon.
#[inline]
#[must_use]
pub fn phong_sample(wo: Vec3, exponent: f32, u: Vec2) -> Vec3 {
    let r = mirror(wo);
    let cos_a = libm::powf(u.x.clamp(0.0, 1.0), 1.0 / (exponent + 1.0));
    let sin_a = libm::sqrtf((1.0 - cos_a * cos_a).max(0.0));
    let (s, c) = sincos_turn(u.y);
    let (t, b) = basis(r);
    (t * (sin_a * c) + b * (sin_a * s) + r * cos_a).normalize_or(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    #[test]
    fn density_integrates_to_one_around_the_mirror_direction() {
        // At normal incidence the whole lobe is above the horizon: ∫ pdf = 1, and the albedo
        // ∫ f cos θ equals 1 for the (e + 2) normalisation (Lafortune & Willems 1994).
        for e in [1.0f32, 10.0, 100.0] {
            let n = 2000;
            let (mut mass, mut albedo) = (0.0f64, 0.0f64);
            for i in 0..n {
                for j in 0..64 {
                    let c = (i as f32 + 0.5) / n as f32;
                    let phi = (j as f32 + 0.5) / 64.0 * 2.0 * PI;
                    let s = libm::sqrtf(1.0 - c * c);
                    let wi = Vec3::new(s * libm::cosf(phi), s * libm::sinf(phi), c);
                    let (f, p) = phong_eval_pdf(Vec3::Z, wi, e);
                    mass += p as f64;
                    albedo += (f * c) as f64;
                }
            }
            let dw = 2.0 * PI as f64 / (n * 64) as f64;
            assert!((mass * dw - 1.0).abs() < 2e-3, "e {e}: {}", mass * dw);
            assert!((albedo * dw - 1.0).abs() < 2e-3, "e {e}: {}", albedo * dw);
        }
    }

    #[test]
    fn samples_concentrate_around_the_mirror() {
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let e = 50.0;
        let mut mean_cos = 0.0;
        let n = 100;
        for i in 0..n {
            for j in 0..n {
                let u = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                let wi = phong_sample(wo, e, u);
                assert!((wi.length() - 1.0).abs() < 1e-5);
                mean_cos += mirror(wo).dot(wi) / (n * n) as f32;
            }
        }
        // E[cos α] under (e + 1) cos^e α is (e + 1) / (e + 2).
        assert!((mean_cos - 51.0 / 52.0).abs() < 1e-3, "{mean_cos}");
    }
}
