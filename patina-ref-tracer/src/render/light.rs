//! Lights: point lights, directional lights (a sun), a constant sky and environment maps.
//!
//! One [`Light`] type serves the scene files and the renderer. Point and directional lights are
//! delta lights: they can only be reached by next-event estimation, so they need no
//! multiple-importance weights. The sky (a constant radiance over the whole sphere) and an
//! environment map ([`EnvironmentMap`], a lat-long radiance image) are both sampled at each
//! vertex (the sky cosine-weighted about the shading normal, the map by its luminance) and hit
//! by BSDF-sampled rays that escape; each is combined with BSDF sampling by the power heuristic
//! (Veach 1997, §9.2). Both are also what escaping camera rays see.

use std::sync::Arc;

use glam::Vec3;

use crate::error::{Error, Result};

pub use super::envmap::{EnvironmentMap, EnvironmentSample};

/// A light source. Radiometric values are linear RGB.
#[derive(Clone, Debug, PartialEq)]
pub enum Light {
    /// An isotropic point light of radiant `intensity` (W/sr per channel); irradiance falls off
    /// as 1/d².
    Point {
        /// Position.
        position: Vec3,
        /// Radiant intensity.
        intensity: Vec3,
    },
    /// A distant light such as the sun: parallel light travelling along `direction`, delivering
    /// `irradiance` (W/m² per channel) on a surface facing it.
    Directional {
        /// Unit direction the light *travels* (from the light towards the scene), as in scene
        /// files and Mitsuba's `directional` emitter.
        direction: Vec3,
        /// Irradiance on a perpendicular surface.
        irradiance: Vec3,
    },
    /// A constant environment ("sky"): radiance arriving from every direction that escapes the
    /// scene.
    Sky {
        /// Radiance per channel.
        radiance: Vec3,
    },
    /// The `.ray` format's ambient term. Patina reads it physically, as more constant sky
    /// (only produced by the `.ray` importer).
    Ambient {
        /// Ambient radiance per channel.
        radiance: Vec3,
    },
    /// A lat-long environment map around the scene (see [`EnvironmentMap`]).
    Environment(Arc<EnvironmentMap>),
}

/// How next-event estimation picks the lights it samples at each path vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum LightSampling {
    /// Every light at every vertex: one shadow ray per light (the default).
    #[default]
    All,
    /// One light per vertex, as Mitsuba 3's `path` integrator does: one shadow ray, the light
    /// drawn with probability proportional to the irradiance it would deliver unshadowed (the
    /// luminance of a delta light's irradiance times the cosine at the shading normal; π times
    /// the luminance of the sky or of an environment map's mean) and its estimate divided by
    /// that probability. Unbiased like [`LightSampling::All`]: a light that is never drawn at a
    /// vertex contributes nothing there, and the MIS weights of escaped BSDF rays use the
    /// same selection probabilities. Noisier per path, cheaper per path with several lights.
    One,
}

/// What a delta light delivers to a shading point: the unit direction towards it, the distance
/// to it (infinite for directional lights) and the irradiance it delivers on a surface
/// perpendicular to that direction.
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
        let l = Light::Point {
            position,
            intensity,
        };
        l.validate()?;
        Ok(l)
    }

    /// A directional light travelling along `direction` (need not be unit; must not be zero).
    pub fn directional(direction: Vec3, irradiance: Vec3) -> Result<Light> {
        check_finite("light direction", direction)?;
        let direction = direction
            .try_normalize()
            .ok_or_else(|| Error::invalid("light direction", "must not be zero"))?;
        let l = Light::Directional {
            direction,
            irradiance,
        };
        l.validate()?;
        Ok(l)
    }

    /// A constant sky of `radiance`.
    pub fn sky(radiance: Vec3) -> Result<Light> {
        let l = Light::Sky { radiance };
        l.validate()?;
        Ok(l)
    }

    /// Checks the light's values: finite positions, unit non-zero directions, finite
    /// non-negative colours (environment maps are checked when made).
    pub fn validate(&self) -> Result<()> {
        match self {
            Light::Point {
                position,
                intensity,
            } => {
                check_finite("light position", *position)?;
                check_colour("light intensity", *intensity)
            }
            Light::Directional {
                direction,
                irradiance,
            } => {
                check_finite("light direction", *direction)?;
                if (direction.length() - 1.0).abs() > 1e-3 {
                    return Err(Error::invalid(
                        "light direction",
                        format!("must be a unit vector, got {direction}"),
                    ));
                }
                check_colour("light irradiance", *irradiance)
            }
            Light::Sky { radiance } | Light::Ambient { radiance } => {
                check_colour("sky radiance", *radiance)
            }
            Light::Environment(_) => Ok(()),
        }
    }

    /// The constant radiance this light adds to every escaping ray (sky and ambient), else
    /// zero.
    #[inline]
    #[must_use]
    pub fn constant_radiance(&self) -> Vec3 {
        match self {
            Light::Sky { radiance } | Light::Ambient { radiance } => *radiance,
            _ => Vec3::ZERO,
        }
    }

    /// A delta light (point, directional) as seen from point `p`; `None` for the other lights
    /// and when `p` is at the point light itself.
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
                wi: -direction,
                distance: f32::INFINITY,
                irradiance,
            }),
            _ => None,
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
        // Travelling along (0, -3, -4): the light is towards (0, 0.6, 0.8).
        let l = Light::directional(Vec3::new(0.0, -3.0, -4.0), Vec3::ONE).unwrap();
        let s = l.sample(Vec3::new(5.0, 5.0, 5.0)).unwrap();
        assert!((s.wi - Vec3::new(0.0, 0.6, 0.8)).length() < 1e-6);
        assert_eq!(s.distance, f32::INFINITY);
        assert!(Light::directional(Vec3::ZERO, Vec3::ONE).is_err());
        assert!(Light::point(Vec3::ZERO, Vec3::new(1.0, -1.0, 1.0)).is_err());
        assert!(Light::point(Vec3::NAN, Vec3::ONE).is_err());
        assert!(Light::sky(Vec3::new(0.0, f32::INFINITY, 0.0)).is_err());
        assert!(Light::Directional {
            direction: Vec3::splat(2.0),
            irradiance: Vec3::ONE
        }
        .validate()
        .is_err());
        assert!(Light::sky(Vec3::ONE).unwrap().sample(Vec3::ZERO).is_none());
    }
}
