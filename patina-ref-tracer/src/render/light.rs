//! Lights: point lights, directional lights (a sun) and a constant sky.
//!
//! Point and directional lights are delta lights: they can only be reached by next-event
//! estimation, so they need no multiple-importance weights. The sky is a constant radiance over
//! the whole sphere of directions; it is both sampled at each vertex (cosine-weighted about the
//! shading normal) and hit by BSDF-sampled rays that escape, and the two are combined with the
//! power heuristic (Veach 1997, §9.2).

use glam::Vec3;

use crate::error::{Error, Result};

/// A light that is not the sky.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// An isotropic point light of radiant `intensity` (W/sr per channel).
    Point {
        /// Position.
        position: Vec3,
        /// Radiant intensity.
        intensity: Vec3,
    },
    /// Parallel light arriving *from* `direction` (unit, pointing towards the light), delivering
    /// `irradiance` (W/m² per channel) on a surface facing it.
    Directional {
        /// Unit vector pointing towards the light.
        direction: Vec3,
        /// Irradiance on a perpendicular surface.
        irradiance: Vec3,
    },
}

/// What a light delivers to a shading point: the unit direction towards it, the distance to it
/// (infinite for directional lights) and the incident radiance-times-solid-angle (irradiance on
/// a perpendicular surface) it contributes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// Unit direction from the shading point towards the light.
    pub wi: Vec3,
    /// Distance to the light (`f32::INFINITY` for directional lights).
    pub distance: f32,
    /// Irradiance at the point on a surface perpendicular to `wi`.
    pub irradiance: Vec3,
}

impl Light {
    /// A point light; errors on non-finite position or negative/non-finite intensity.
    pub fn point(position: Vec3, intensity: Vec3) -> Result<Light> {
        check_finite("light position", position)?;
        check_colour("light intensity", intensity)?;
        Ok(Light::Point {
            position,
            intensity,
        })
    }

    /// A directional light arriving from `direction` (need not be unit; must not be zero).
    pub fn directional(direction: Vec3, irradiance: Vec3) -> Result<Light> {
        check_finite("light direction", direction)?;
        check_colour("light irradiance", irradiance)?;
        let direction = direction
            .try_normalize()
            .ok_or_else(|| Error::invalid("light direction", "must not be zero"))?;
        Ok(Light::Directional {
            direction,
            irradiance,
        })
    }

    /// The light as seen from point `p`. `None` when `p` is at the point light itself.
    #[inline]
    #[must_use]
    pub fn sample(&self, p: Vec3) -> Option<LightSample> {
        match *self {
            Light::Point {
                position,
                intensity,
            } => {
                let d = position - p;
                let dist2 = d.length_squared();
                if dist2 <= 0.0 {
                    return None;
                }
                let distance = dist2.sqrt();
                Some(LightSample {
                    wi: d / distance,
                    distance,
                    irradiance: intensity / dist2,
                })
            }
            Light::Directional {
                direction,
                irradiance,
            } => Some(LightSample {
                wi: direction,
                distance: f32::INFINITY,
                irradiance,
            }),
        }
    }
}

/// Checks that a vector is finite.
pub(crate) fn check_finite(name: &'static str, v: Vec3) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(name, format!("must be finite, got {v}")))
    }
}

/// Checks that a colour is finite and non-negative.
pub(crate) fn check_colour(name: &'static str, c: Vec3) -> Result<()> {
    if c.is_finite() && c.min_element() >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("must be finite and >= 0, got {c}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_light_falls_off_with_inverse_square() {
        let l = Light::point(Vec3::new(0.0, 2.0, 0.0), Vec3::splat(8.0)).unwrap();
        let s = l.sample(Vec3::ZERO).unwrap();
        assert_eq!(s.wi, Vec3::Y);
        assert_eq!(s.distance, 2.0);
        assert_eq!(s.irradiance, Vec3::splat(2.0));
        assert!(l.sample(Vec3::new(0.0, 2.0, 0.0)).is_none());
    }

    #[test]
    fn directional_light_is_normalised_and_validated() {
        let l = Light::directional(Vec3::new(0.0, 3.0, 4.0), Vec3::ONE).unwrap();
        let s = l.sample(Vec3::new(5.0, 5.0, 5.0)).unwrap();
        assert!((s.wi - Vec3::new(0.0, 0.6, 0.8)).length() < 1e-6);
        assert_eq!(s.distance, f32::INFINITY);
        assert!(Light::directional(Vec3::ZERO, Vec3::ONE).is_err());
        assert!(Light::point(Vec3::ZERO, Vec3::new(1.0, -1.0, 1.0)).is_err());
        assert!(Light::point(Vec3::NAN, Vec3::ONE).is_err());
    }
}
