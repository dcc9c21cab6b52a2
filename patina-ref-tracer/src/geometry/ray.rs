//! Rays and hit records.
//!
//! A [`Ray`] is `origin + t * direction` for `t` in `(0, t_max]`; directions need not be unit
//! length for intersection, but every ray this crate creates has a unit direction so that `t` is
//! a distance. A [`Hit`] carries what shading and baking need: the point, the geometric normal
//! (from the triangle's winding or the analytic shape, *not* flipped towards the ray), the
//! interpolated shading normal, texture coordinates, and which object and primitive was hit.

use glam::{Vec2, Vec3};

/// A ray `origin + t * direction`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (unit length for every ray this crate creates).
    pub direction: Vec3,
}

impl Ray {
    /// A ray from `origin` along `direction`.
    #[inline]
    #[must_use]
    pub const fn new(origin: Vec3, direction: Vec3) -> Self {
        Ray { origin, direction }
    }

    /// The point at parameter `t`.
    #[inline]
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.direction * t
    }
}

/// Where a ray hit a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (a distance for unit directions).
    pub t: f32,
    /// The hit point.
    pub position: Vec3,
    /// Unit geometric normal: the outward side of the triangle (counter-clockwise winding) or of
    /// the analytic shape. Not flipped towards the ray; see [`Hit::front_face`].
    pub geometric_normal: Vec3,
    /// Unit shading normal: interpolated vertex normals (meshes) or the geometric normal
    /// (analytic shapes). Not flipped towards the ray.
    pub shading_normal: Vec3,
    /// Texture coordinates, OBJ convention (v up). Spheres: longitude/latitude in `[0,1]`;
    /// planes: coordinates along the plane's tangent axes in scene units.
    pub uv: Vec2,
    /// Index of the object (scene object or [`crate::geometry::WorldBuilder`] order).
    pub object: u32,
    /// The primitive within the object: the triangle index in the object's mesh (0 for
    /// analytic shapes).
    pub primitive: u32,
    /// Barycentric coordinates `(b1, b2)` of the hit in the triangle (weights of vertices 1 and
    /// 2; vertex 0 has `1 - b1 - b2`). Zero for analytic shapes.
    pub barycentric: Vec2,
    /// `true` when the ray arrived from the side the geometric normal points to.
    pub front_face: bool,
}

impl Hit {
    /// The geometric normal flipped to face against the incoming ray (towards its origin).
    #[inline]
    #[must_use]
    pub fn facing_geometric_normal(&self) -> Vec3 {
        if self.front_face {
            self.geometric_normal
        } else {
            -self.geometric_normal
        }
    }

    /// The shading normal flipped with the geometric normal, so that it lies on the side the
    /// ray came from.
    #[inline]
    #[must_use]
    pub fn facing_shading_normal(&self) -> Vec3 {
        if self.front_face {
            self.shading_normal
        } else {
            -self.shading_normal
        }
    }

    /// A ray leaving the surface along `direction`, its origin nudged off the surface to the
    /// side `direction` points to, so that it does not re-hit the surface it starts on.
    #[inline]
    #[must_use]
    pub fn spawn_ray(&self, direction: Vec3) -> Ray {
        Ray::new(
            offset_origin(self.position, self.geometric_normal, direction),
            direction,
        )
    }
}

/// `p` moved off the surface with normal `n` to the side of `direction`.
///
/// The offset scales with the magnitude of `p` because f32 rounding error of an intersection
/// point does (about 2^-23 of the largest coordinate, times a safety factor).
#[inline]
#[must_use]
pub fn offset_origin(p: Vec3, n: Vec3, direction: Vec3) -> Vec3 {
    let eps = 5e-5 * (1.0 + p.abs().max_element());
    if n.dot(direction) >= 0.0 {
        p + n * eps
    } else {
        p - n * eps
    }
}
