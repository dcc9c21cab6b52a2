//! Test meshes built in code, shared by the oracle and light-transport tests, plus a small
//! deterministic random number generator that does not depend on the crate under test.
//!
//! All generated meshes are flat shaded (every triangle has its own three vertices, whose
//! normals are the face normal): the renderer refuses directions below the *geometric* surface,
//! so with smooth normals a faceted sphere would not reflect exactly `albedo * sky`, and the
//! closed forms below are for the faceted geometry as it is.
#![allow(dead_code)]

use glam::{DVec3, Vec3};
use patina_ref_tracer::geometry::Mesh;

/// SplitMix64 (Steele, Lea & Flood, OOPSLA 2014): independent of `patina_ref_tracer::rng`.
pub struct TestRng(u64);

impl TestRng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        TestRng(seed ^ 0x5DEE_CE66_D1CE_4E5B)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    /// Uniform on the unit sphere (Marsaglia 1972).
    pub fn unit(&mut self) -> DVec3 {
        loop {
            let (a, b) = (self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let s = a * a + b * b;
            if s < 1.0 && s > 0.0 {
                let r = 2.0 * (1.0 - s).sqrt();
                return DVec3::new(a * r, b * r, 1.0 - 2.0 * s);
            }
        }
    }

    /// An index in `0..n`.
    pub fn index(&mut self, n: usize) -> usize {
        (self.f64() * n as f64) as usize % n
    }
}

/// A flat-shaded mesh from a list of triangles (counter-clockwise = front).
pub fn flat_mesh(triangles: &[[Vec3; 3]]) -> Mesh {
    let mut positions = Vec::with_capacity(3 * triangles.len());
    let mut normals = Vec::with_capacity(3 * triangles.len());
    let mut indices = Vec::with_capacity(triangles.len());
    for (i, [a, b, c]) in triangles.iter().enumerate() {
        let n = (*b - *a).cross(*c - *a).normalize_or(Vec3::Y);
        positions.extend([*a, *b, *c]);
        normals.extend([n, n, n]);
        let k = 3 * i as u32;
        indices.push([k, k + 1, k + 2]);
    }
    Mesh::new(positions, Some(normals), None, indices).expect("generated meshes are valid")
}

/// Triangles of an icosphere: the icosahedron subdivided `levels` times, vertices pushed onto
/// the sphere (20 * 4^levels triangles, outward winding).
pub fn icosphere_triangles(center: Vec3, radius: f32, levels: u32) -> Vec<[Vec3; 3]> {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let v: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let faces: [[usize; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[DVec3; 3]> = faces.iter().map(|f| f.map(|i| v[i])).collect();
    for _ in 0..levels {
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (
                    (a + b).normalize(),
                    (b + c).normalize(),
                    (c + a).normalize(),
                );
                [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
            })
            .collect();
    }
    tris.iter()
        .map(|t| t.map(|p| center + (p * f64::from(radius)).as_vec3()))
        .collect()
}

/// A flat-shaded icosphere (see [`icosphere_triangles`]).
pub fn icosphere(center: Vec3, radius: f32, levels: u32) -> Mesh {
    flat_mesh(&icosphere_triangles(center, radius, levels))
}

/// A flat-shaded latitude-longitude sphere with `slices` segments around +Y and `stacks`
/// bands from pole to pole: `2 * slices * (stacks - 1)` triangles (24 x 12 gives 528).
pub fn uv_sphere(center: Vec3, radius: f32, slices: u32, stacks: u32) -> Mesh {
    let point = |i: u32, j: u32| {
        let theta = std::f64::consts::PI * f64::from(j) / f64::from(stacks);
        let phi = std::f64::consts::TAU * f64::from(i) / f64::from(slices);
        let d = DVec3::new(
            theta.sin() * phi.cos(),
            theta.cos(),
            -theta.sin() * phi.sin(),
        );
        center + (d * f64::from(radius)).as_vec3()
    };
    let mut tris = Vec::new();
    for j in 0..stacks {
        for i in 0..slices {
            let (a, b, c, d) = (
                point(i, j),
                point(i, j + 1),
                point(i + 1, j + 1),
                point(i + 1, j),
            );
            if j != 0 {
                tris.push([a, b, d]);
            }
            if j != stacks - 1 {
                tris.push([b, c, d]);
            }
        }
    }
    flat_mesh(&tris)
}

/// The 12 triangles of the box `[lo, hi]`, outward winding.
pub fn cuboid_triangles(lo: Vec3, hi: Vec3) -> Vec<[Vec3; 3]> {
    let c = |x: bool, y: bool, z: bool| {
        Vec3::new(
            if x { hi.x } else { lo.x },
            if y { hi.y } else { lo.y },
            if z { hi.z } else { lo.z },
        )
    };
    let mut tris = Vec::new();
    // Each face as (origin, a, b) with a x b outward.
    let faces = [
        (c(true, false, false), Vec3::Y, Vec3::Z),  // +X
        (c(false, false, false), Vec3::Z, Vec3::Y), // -X
        (c(false, true, false), Vec3::Z, Vec3::X),  // +Y
        (c(false, false, false), Vec3::X, Vec3::Z), // -Y
        (c(false, false, true), Vec3::X, Vec3::Y),  // +Z
        (c(false, false, false), Vec3::Y, Vec3::X), // -Z
    ];
    let size = hi - lo;
    for (o, a, b) in faces {
        let (a, b) = (a * size, b * size);
        tris.push([o, o + a, o + a + b]);
        tris.push([o, o + a + b, o + b]);
    }
    tris
}

/// A flat-shaded box.
pub fn cuboid(lo: Vec3, hi: Vec3) -> Mesh {
    flat_mesh(&cuboid_triangles(lo, hi))
}

/// The two triangles of the parallelogram `origin + s a + t b`, `s, t` in `[0, 1]` (front
/// side `a x b`).
pub fn quad_triangles(origin: Vec3, a: Vec3, b: Vec3) -> [[Vec3; 3]; 2] {
    [
        [origin, origin + a, origin + a + b],
        [origin, origin + a + b, origin + b],
    ]
}

/// A flat parallelogram mesh (see [`quad_triangles`]).
pub fn quad(origin: Vec3, a: Vec3, b: Vec3) -> Mesh {
    flat_mesh(&quad_triangles(origin, a, b))
}

/// A long thin wavy triangle strip along +X: `segments` quads of `length / segments` by
/// `width`, its centre line on `y = amplitude * sin(x)`, twisting slowly so no two triangles
/// are coplanar.
pub fn strip(length: f32, width: f32, amplitude: f32, segments: u32) -> Mesh {
    let point = |i: u32, side: f32| {
        let x = -0.5 * length + length * i as f32 / segments as f32;
        let twist = 0.3 * x;
        Vec3::new(
            x,
            amplitude * x.sin() + side * 0.5 * width * twist.sin(),
            side * 0.5 * width * twist.cos(),
        )
    };
    let mut tris = Vec::new();
    for i in 0..segments {
        let (a, b, c, d) = (
            point(i, -1.0),
            point(i + 1, -1.0),
            point(i + 1, 1.0),
            point(i, 1.0),
        );
        tris.push([a, b, c]);
        tris.push([a, c, d]);
    }
    flat_mesh(&tris)
}
