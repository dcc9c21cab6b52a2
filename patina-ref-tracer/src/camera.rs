//! A pinhole camera.
//!
//! Defined by `look_from`, `look_at`, an `up` hint and the *vertical* field of view (full
//! angle, degrees), with an image of `width x height` pixels. Raster position `(x, y)` is
//! continuous, `x` to the right and `y` down (row 0 is the top, as in the maps); pixel `(i, j)`
//! has its centre at `(i + 0.5, j + 0.5)`. The image plane at distance 1 spans
//! `±tan(vfov/2)` vertically and `±aspect·tan(vfov/2)` horizontally.

use glam::Vec3;

use crate::error::{Error, Result};
use crate::geometry::Ray;

/// A pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    origin: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    tan_half_vfov: f32,
    width: u32,
    height: u32,
}

impl Camera {
    /// A camera at `look_from` looking at `look_at`; `vfov_degrees` in `(0, 180)`.
    ///
    /// Errors if the view direction is zero or parallel to `up`, or any input is out of range.
    pub fn new(
        look_from: Vec3,
        look_at: Vec3,
        up: Vec3,
        vfov_degrees: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        if !(look_from.is_finite() && look_at.is_finite() && up.is_finite()) {
            return Err(Error::invalid(
                "camera",
                "look_from, look_at and up must be finite",
            ));
        }
        if !(vfov_degrees > 0.0 && vfov_degrees < 180.0) {
            return Err(Error::invalid(
                "vfov",
                format!("must be in (0, 180) degrees, got {vfov_degrees}"),
            ));
        }
        if let Err(m) = crate::limits::check_image_size(width.into(), height.into(), "pixels") {
            return Err(Error::invalid("resolution", m));
        }
        let forward = (look_at - look_from)
            .try_normalize()
            .ok_or_else(|| Error::invalid("look_at", "equals look_from"))?;
        let right = forward.cross(up).try_normalize().ok_or_else(|| {
            Error::invalid(
                "up",
                format!("{up} is zero or parallel to the view direction"),
            )
        })?;
        let true_up = right.cross(forward);
        Ok(Camera {
            origin: look_from,
            forward,
            right,
            up: true_up,
            tan_half_vfov: (vfov_degrees.to_radians() * 0.5).tan(),
            width,
            height,
        })
    }

    /// Image width in pixels.
    #[inline]
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    #[inline]
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The camera position.
    #[inline]
    #[must_use]
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// The unit view direction.
    #[inline]
    #[must_use]
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// The primary ray through continuous raster position `(x, y)` (unit direction).
    #[inline]
    #[must_use]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * x / self.width as f32 - 1.0) * aspect * self.tan_half_vfov;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.tan_half_vfov;
        let d = (self.forward + self.right * sx + self.up * sy).normalize();
        Ray::new(self.origin, d)
    }

    /// The ray through the centre of pixel `(i, j)`.
    #[inline]
    #[must_use]
    pub fn pixel_ray(&self, i: u32, j: u32) -> Ray {
        self.ray(i as f32 + 0.5, j as f32 + 0.5)
    }

    /// The raster position of a world point, if it is in front of the camera.
    #[must_use]
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let d = p - self.origin;
        let z = d.dot(self.forward);
        if z <= 0.0 {
            return None;
        }
        let aspect = self.width as f32 / self.height as f32;
        let sx = d.dot(self.right) / z / (aspect * self.tan_half_vfov);
        let sy = d.dot(self.up) / z / self.tan_half_vfov;
        Some((
            (sx + 1.0) * 0.5 * self.width as f32,
            (1.0 - sy) * 0.5 * self.height as f32,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_at_target_and_edges_span_the_fov() {
        let c = Camera::new(
            Vec3::new(0.0, 1.0, 5.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::Y,
            90.0,
            200,
            100,
        )
        .unwrap();
        let centre = c.ray(100.0, 50.0);
        assert!((centre.direction - -Vec3::Z).length() < 1e-6);
        // Top edge at 45° up (vfov 90), right edge at atan(2) (aspect 2).
        let top = c.ray(100.0, 0.0).direction;
        assert!(
            (top.y - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5,
            "{top}"
        );
        let right = c.ray(200.0, 50.0).direction;
        assert!((right.x / -right.z - 2.0).abs() < 1e-5, "{right}");
        // Projection inverts ray generation.
        let p = c.ray(37.25, 81.5).at(3.0);
        let (x, y) = c.project(p).unwrap();
        assert!((x - 37.25).abs() < 1e-3 && (y - 81.5).abs() < 1e-3);
    }

    #[test]
    fn degenerate_cameras_are_errors() {
        assert!(Camera::new(Vec3::ZERO, Vec3::ZERO, Vec3::Y, 40.0, 10, 10).is_err());
        assert!(Camera::new(Vec3::ZERO, Vec3::Y, Vec3::Y, 40.0, 10, 10).is_err());
        assert!(Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 180.0, 10, 10).is_err());
        assert!(Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 0, 10).is_err());
    }
}
