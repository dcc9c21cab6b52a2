//! [`World`]: everything a ray can hit, with closest-hit and occlusion queries.
//!
//! All mesh triangles (already in world space) share one [`TriangleBvh`]; spheres and planes are
//! few and tested one by one beside it. A hit names the object (in the order objects were added,
//! which for scenes is the scene's object order) and the triangle within that object's mesh, and
//! carries interpolated shading normal and UV. Closest-hit ties between a triangle and an analytic
//! shape go to the triangle; the result is deterministic either way.

use glam::{Vec2, Vec3};

use super::bvh::TriangleBvh;
use super::mesh::Mesh;
use super::ray::{Hit, Ray};
use super::shapes::{Plane, Sphere};

/// Collects objects, then builds a [`World`].
#[derive(Debug, Default)]
pub struct WorldBuilder {
    objects: Vec<ObjectGeometry>,
}

#[derive(Clone, Debug)]
enum ObjectGeometry {
    Mesh(Mesh),
    Sphere(Sphere),
    Plane(Plane),
}

/// Everything a ray can hit.
#[derive(Clone, Debug)]
pub struct World {
    bvh: TriangleBvh,
    /// For each BVH input triangle: (object, triangle index within that object's mesh).
    triangle_owner: Vec<(u32, u32)>,
    /// Mesh of each object (`None` for analytic objects).
    meshes: Vec<Option<Mesh>>,
    spheres: Vec<(u32, Sphere)>,
    /// Each plane with its object and its UV tangent frame (computed once, not per hit).
    planes: Vec<(u32, Plane, (Vec3, Vec3))>,
}

impl WorldBuilder {
    /// An empty builder.
    #[must_use]
    pub fn new() -> Self {
        WorldBuilder::default()
    }

    /// Adds a mesh (world space); returns its object index.
    pub fn add_mesh(&mut self, mesh: Mesh) -> u32 {
        self.objects.push(ObjectGeometry::Mesh(mesh));
        (self.objects.len() - 1) as u32
    }

    /// Adds a sphere; returns its object index.
    pub fn add_sphere(&mut self, sphere: Sphere) -> u32 {
        self.objects.push(ObjectGeometry::Sphere(sphere));
        (self.objects.len() - 1) as u32
    }

    /// Adds a plane; returns its object index.
    pub fn add_plane(&mut self, plane: Plane) -> u32 {
        self.objects.push(ObjectGeometry::Plane(plane));
        (self.objects.len() - 1) as u32
    }

    /// Builds the BVH over all mesh triangles.
    #[must_use]
    pub fn build(self) -> World {
        let mut corners = Vec::new();
        let mut triangle_owner = Vec::new();
        let mut meshes = Vec::with_capacity(self.objects.len());
        let mut spheres = Vec::new();
        let mut planes = Vec::new();
        for (object, geometry) in self.objects.into_iter().enumerate() {
            let object = object as u32;
            match geometry {
                ObjectGeometry::Mesh(mesh) => {
                    for t in 0..mesh.triangles.len() {
                        corners.push(mesh.triangle_positions(t));
                        triangle_owner.push((object, t as u32));
                    }
                    meshes.push(Some(mesh));
                }
                ObjectGeometry::Sphere(s) => {
                    spheres.push((object, s));
                    meshes.push(None);
                }
                ObjectGeometry::Plane(p) => {
                    planes.push((object, p, p.tangent_frame()));
                    meshes.push(None);
                }
            }
        }
        World {
            bvh: TriangleBvh::build(&corners),
            triangle_owner,
            meshes,
            spheres,
            planes,
        }
    }
}

impl World {
    /// The mesh of `object`, if that object is a mesh.
    #[must_use]
    pub fn mesh(&self, object: u32) -> Option<&Mesh> {
        self.meshes.get(object as usize).and_then(Option::as_ref)
    }

    /// Number of objects.
    #[must_use]
    pub fn object_count(&self) -> usize {
        self.meshes.len()
    }

    /// Total number of triangles in the BVH.
    #[must_use]
    pub fn triangle_count(&self) -> usize {
        self.bvh.len()
    }

    /// Bytes of memory the triangle BVH holds (nodes, triangles, index map).
    #[must_use]
    pub fn bvh_memory_bytes(&self) -> usize {
        self.bvh.memory_bytes()
    }

    /// The closest hit with `0 < t <= t_max`.
    #[inline]
    #[must_use]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        // The analytic shapes are tested first: they cost a few instructions each, and the
        // nearest one bounds the BVH query, whose box test then rejects rays that meet the
        // ground before they reach the mesh, and whose traversal skips nodes behind that hit.
        let mut best_t = t_max;
        let mut best: Option<Candidate> = None;
        for &(object, s) in &self.spheres {
            if let Some(t) = s.intersect(ray, 0.0, best_t) {
                if t < best_t {
                    best_t = t;
                    best = Some(Candidate::Sphere(object, s));
                }
            }
        }
        for (i, &(_, p, _)) in self.planes.iter().enumerate() {
            if let Some(t) = p.intersect(ray, 0.0, best_t) {
                if t < best_t {
                    best_t = t;
                    best = Some(Candidate::Plane(i));
                }
            }
        }
        // Ties go to the triangle: the BVH keeps hits with t < its bound, so an analytic hit
        // at `best_t` bounds it by the next float up.
        let bound = if best.is_some() {
            next_float_up(best_t)
        } else {
            t_max
        };
        if let Some(h) = self.bvh.intersect(ray, bound) {
            best_t = h.t;
            best = Some(Candidate::Triangle(h.triangle));
        }
        best.map(|c| self.finish_hit(ray, best_t, c))
    }

    /// Whether anything is hit with `0 < t <= t_max` (shadow and exposure rays).
    #[inline]
    #[must_use]
    pub fn is_occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.spheres
            .iter()
            .any(|(_, s)| s.intersect(ray, 0.0, t_max).is_some())
            || self
                .planes
                .iter()
                .any(|(_, p, _)| p.intersect(ray, 0.0, t_max).is_some())
            || self.bvh.is_occluded(ray, t_max)
    }

    /// [`World::is_occluded`] for each of `rays` up to `t_max`, into `occluded` (one entry per
    /// ray; its contents on entry are ignored): the same answers as one call per ray, with the
    /// triangle queries in one batch ([`TriangleBvh::occluded_batch`]).
    ///
    /// # Panics
    /// If `occluded` and `rays` differ in length.
    pub fn occluded_batch(&self, rays: &[Ray], t_max: f32, occluded: &mut [bool]) {
        assert_eq!(rays.len(), occluded.len(), "one flag per ray");
        if self.spheres.is_empty() && self.planes.is_empty() {
            occluded.fill(false);
        } else {
            for (ray, flag) in rays.iter().zip(occluded.iter_mut()) {
                *flag = self
                    .spheres
                    .iter()
                    .any(|(_, s)| s.intersect(ray, 0.0, t_max).is_some())
                    || self
                        .planes
                        .iter()
                        .any(|(_, p, _)| p.intersect(ray, 0.0, t_max).is_some());
            }
        }
        self.bvh.occluded_batch(rays, t_max, occluded);
    }

    /// The surface point of triangle `triangle` of mesh `object` at barycentric `(b1, b2)`:
    /// position, unit geometric normal, unit shading normal and UV (zero if the mesh has none).
    #[must_use]
    pub fn surface_point(&self, object: u32, triangle: u32, b: Vec2) -> Option<SurfacePoint> {
        let mesh = self.mesh(object)?;
        Some(surface_point(mesh, triangle as usize, b))
    }

    fn finish_hit(&self, ray: &Ray, t: f32, c: Candidate) -> Hit {
        let position = ray.at(t);
        let (object, primitive, geometric_normal, shading_normal, uv, barycentric) = match c {
            Candidate::Triangle(index) => {
                let (object, tri) = self.triangle_owner[index as usize];
                let mesh = self.meshes[object as usize]
                    .as_ref()
                    .expect("triangle owners are meshes");
                let b = barycentric(mesh.triangle_positions(tri as usize), ray);
                let sp = surface_point(mesh, tri as usize, b);
                (
                    object,
                    tri,
                    sp.geometric_normal,
                    sp.shading_normal,
                    sp.uv,
                    b,
                )
            }
            Candidate::Sphere(object, s) => {
                let (n, uv) = s.normal_and_uv(position);
                (object, 0, n, n, uv, Vec2::ZERO)
            }
            Candidate::Plane(i) => {
                let (object, p, frame) = self.planes[i];
                let uv = p.uv_in_frame(position, frame);
                (object, 0, p.normal, p.normal, uv, Vec2::ZERO)
            }
        };
        Hit {
            t,
            position,
            geometric_normal,
            shading_normal,
            uv,
            object,
            primitive,
            barycentric,
            front_face: geometric_normal.dot(ray.direction) < 0.0,
        }
    }
}

#[derive(Clone, Copy)]
enum Candidate {
    Triangle(u32),
    Sphere(u32, Sphere),
    /// Index into [`World::planes`].
    Plane(usize),
}

/// The smallest float above `t` (for finite `t >= 0`; `t` itself for infinity).
#[inline]
fn next_float_up(t: f32) -> f32 {
    if t.is_finite() {
        f32::from_bits(t.to_bits() + 1)
    } else {
        t
    }
}

/// A point on a mesh with its frame and texture coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Position.
    pub position: Vec3,
    /// Unit geometric (face) normal, counter-clockwise winding = outward.
    pub geometric_normal: Vec3,
    /// Unit interpolated vertex normal.
    pub shading_normal: Vec3,
    /// Interpolated UV (zero when the mesh has no UVs).
    pub uv: Vec2,
}

/// Barycentrics `(b1, b2)` of the ray's intersection with the triangle's plane (Möller-Trumbore).
fn barycentric([a, b, c]: [Vec3; 3], ray: &Ray) -> Vec2 {
    let e1 = b - a;
    let e2 = c - a;
    let p = ray.direction.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return Vec2::ZERO;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let b1 = s.dot(p) * inv;
    let q = s.cross(e1);
    let b2 = ray.direction.dot(q) * inv;
    // Clamp rounding excursions so interpolation stays inside the triangle.
    let b1 = b1.clamp(0.0, 1.0);
    let b2 = b2.clamp(0.0, 1.0 - b1);
    Vec2::new(b1, b2)
}

/// Interpolates mesh attributes at barycentric `(b1, b2)` of triangle `t`.
pub(crate) fn surface_point(mesh: &Mesh, t: usize, b: Vec2) -> SurfacePoint {
    let [i0, i1, i2] = mesh.triangles[t].map(|i| i as usize);
    let w0 = 1.0 - b.x - b.y;
    let [p0, p1, p2] = [mesh.positions[i0], mesh.positions[i1], mesh.positions[i2]];
    let position = p0 * w0 + p1 * b.x + p2 * b.y;
    let ns = mesh.normals[i0] * w0 + mesh.normals[i1] * b.x + mesh.normals[i2] * b.y;
    let ng = (p1 - p0).cross(p2 - p0).try_normalize();
    let shading_normal = ns.try_normalize().or(ng).unwrap_or(Vec3::Y);
    let geometric_normal = ng.unwrap_or(shading_normal);
    let uv = mesh
        .uvs
        .as_ref()
        .map_or(Vec2::ZERO, |uv| uv[i0] * w0 + uv[i1] * b.x + uv[i2] * b.y);
    SurfacePoint {
        position,
        geometric_normal,
        shading_normal,
        uv,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_mesh() -> Mesh {
        // Unit square in y = 0 facing +Y, UVs = (x, -z) so that v grows with -z.
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.0, 0.0, -1.0),
        ];
        let uv = p.iter().map(|q| Vec2::new(q.x, -q.z)).collect();
        Mesh::new(p, None, Some(uv), vec![[0, 1, 2], [0, 2, 3]]).unwrap()
    }

    /// A triangle exactly in a plane is hit at exactly the plane's distance: the tie goes to the
    /// triangle (the plane bounds the BVH query by the next float above its hit), whichever
    /// object was added first; just beside the triangle the plane is hit.
    #[test]
    fn ties_between_a_triangle_and_a_plane_go_to_the_triangle() {
        for plane_first in [true, false] {
            let mut b = WorldBuilder::new();
            let ground = Plane {
                point: Vec3::ZERO,
                normal: Vec3::Y,
            };
            let (quad, plane) = if plane_first {
                let plane = b.add_plane(ground);
                (b.add_mesh(quad_mesh()), plane)
            } else {
                let quad = b.add_mesh(quad_mesh());
                (quad, b.add_plane(ground))
            };
            let w = b.build();
            for (x, z) in [(0.25, -0.75), (0.9, -0.1), (0.6, -0.3)] {
                let r = Ray::new(Vec3::new(x, 1.7, z), -Vec3::Y);
                let via_plane = ground.intersect(&r, 0.0, f32::INFINITY).unwrap();
                let h = w.intersect(&r, f32::INFINITY).unwrap();
                assert_eq!(h.t, via_plane, "the triangle lies in the plane");
                assert_eq!(h.object, quad, "({x}, {z}), plane first: {plane_first}");
            }
            let beside = Ray::new(Vec3::new(1.5, 1.7, -0.5), -Vec3::Y);
            assert_eq!(w.intersect(&beside, f32::INFINITY).unwrap().object, plane);
        }
    }

    #[test]
    fn hit_reports_object_primitive_uv_and_normals() {
        let mut b = WorldBuilder::new();
        let sphere = b.add_sphere(Sphere {
            center: Vec3::new(5.0, 0.0, 0.0),
            radius: 1.0,
        });
        let quad = b.add_mesh(quad_mesh());
        let ground = b.add_plane(Plane {
            point: Vec3::new(0.0, -1.0, 0.0),
            normal: Vec3::Y,
        });
        let w = b.build();
        assert_eq!((sphere, quad, ground), (0, 1, 2));
        let r = Ray::new(Vec3::new(0.25, 1.0, -0.75), -Vec3::Y);
        let h = w.intersect(&r, f32::INFINITY).unwrap();
        assert_eq!(h.object, quad);
        assert_eq!(
            h.primitive, 1,
            "the point (0.25, -0.75) lies in triangle [0, 2, 3]"
        );
        assert!((h.t - 1.0).abs() < 1e-6);
        assert!((h.uv - Vec2::new(0.25, 0.75)).length() < 1e-5, "{}", h.uv);
        assert!((h.geometric_normal - Vec3::Y).length() < 1e-6 && h.front_face);
        // Beside the quad the ray reaches the ground plane.
        let r2 = Ray::new(Vec3::new(2.0, 1.0, 0.5), -Vec3::Y);
        let h2 = w.intersect(&r2, f32::INFINITY).unwrap();
        assert_eq!(h2.object, ground);
        assert!((h2.t - 2.0).abs() < 1e-6);
        // From below the quad is a back face.
        let r3 = Ray::new(Vec3::new(0.5, -0.5, -0.25), Vec3::Y);
        let h3 = w.intersect(&r3, f32::INFINITY).unwrap();
        assert_eq!(h3.object, quad);
        assert!(!h3.front_face);
        assert!((h3.facing_geometric_normal() + Vec3::Y).length() < 1e-6);
        // Occlusion respects t_max and sees every kind of object.
        assert!(w.is_occluded(&r, 1.5));
        assert!(!w.is_occluded(&Ray::new(Vec3::new(3.0, 0.0, 0.0), Vec3::Y), 100.0));
        assert!(w.is_occluded(&Ray::new(Vec3::new(3.0, 0.0, 0.0), Vec3::X), 100.0));
        let s = w
            .intersect(&Ray::new(Vec3::new(3.0, 0.0, 0.0), Vec3::X), 100.0)
            .unwrap();
        assert_eq!(s.object, sphere);
        assert!((s.t - 1.0).abs() < 1e-5);
    }
}
