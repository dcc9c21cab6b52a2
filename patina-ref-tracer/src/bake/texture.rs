//! Texture-space baking over a mesh's UV layout.
//!
//! 1. *Rasterise* every triangle into UV space (texel position `(u W, (1 - v) H)`, texel centres
//!    at `i + 0.5`, as the maps crate defines): a texel whose centre lies inside the triangle
//!    takes that triangle and the centre's barycentrics. Triangles are visited in index order and
//!    the first one to claim a texel keeps it (overlapping UVs are resolved deterministically).
//! 2. *Gutter*: `gutter` rings of empty texels around the charts are claimed, ring by ring, by a
//!    neighbouring claimed texel's triangle, with the texel centre projected to the closest point
//!    of that triangle in UV space. Gutter texels therefore carry the values of the nearest
//!    real surface point, and bilinear lookups near chart borders blend sensible values.
//! 3. *Bake* every claimed texel (charts and gutter) at its surface point, rows in parallel:
//!    incline from the interpolated normal, exposure and accessibility against the whole world.
//!
//! Coverage is `true` on chart and gutter texels: growth should run there too so that thickness
//! maps have gutters as well. Nothing depends on a camera.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{Vec2, Vec3};
use patina_maps::GeomMaps;
use rayon::prelude::*;

use super::{assemble, exposure_at, incline, BakeOptions, Progress};
use crate::error::{Error, Result};
use crate::geometry::world::surface_point;
use crate::geometry::{Mesh, World};

/// Size of the texture and width of the gutter, in texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextureLayout {
    /// Width in texels (> 0).
    pub width: usize,
    /// Height in texels (> 0).
    pub height: usize,
    /// Rings of texels baked around each UV chart (0 = none).
    pub gutter: u32,
}

const EMPTY: u32 = u32::MAX;

/// Which triangle and barycentric point each texel samples.
struct TexelSurface {
    triangle: Vec<u32>,
    barycentric: Vec<Vec2>,
}

/// Bakes maps over the UV layout of the mesh of `object` (occluded by everything in `world`).
pub fn bake_texture(
    world: &World,
    object: u32,
    layout: TextureLayout,
    options: &BakeOptions,
    progress: Progress<'_>,
) -> Result<GeomMaps> {
    options.validate()?;
    let (w, h) = (layout.width, layout.height);
    if w == 0 || h == 0 {
        return Err(Error::invalid(
            "layout",
            format!("texture size must be positive, got {w}x{h}"),
        ));
    }
    if w.checked_mul(h).is_none_or(|n| n > 1 << 28) {
        return Err(Error::invalid(
            "layout",
            format!("texture size {w}x{h} is too large"),
        ));
    }
    let mesh = world
        .mesh(object)
        .ok_or_else(|| Error::invalid("object", format!("object {object} is not a mesh")))?;
    let uvs = mesh.uvs.as_ref().ok_or_else(|| {
        Error::invalid("object", format!("the mesh of object {object} has no UVs"))
    })?;
    let texels = rasterise(mesh, uvs, w, h, layout.gutter);

    let mut incl = vec![0.0f32; w * h];
    let mut expo = vec![0.0f32; w * h];
    let mut access = vec![0.0f32; if options.accessibility { w * h } else { 0 }];
    let cover: Vec<bool> = texels.triangle.iter().map(|&t| t != EMPTY).collect();
    let done = AtomicUsize::new(0);
    let access_rows: Vec<&mut [f32]> = if options.accessibility {
        access.chunks_mut(w).collect()
    } else {
        (0..h).map(|_| <&mut [f32]>::default()).collect()
    };
    incl.par_chunks_mut(w)
        .zip(expo.par_chunks_mut(w))
        .zip(access_rows.into_par_iter())
        .enumerate()
        .for_each(|(y, ((incl_row, expo_row), access_row))| {
            for x in 0..w {
                let i = y * w + x;
                let tri = texels.triangle[i];
                if tri == EMPTY {
                    continue;
                }
                let sp = surface_point(mesh, tri as usize, texels.barycentric[i]);
                let ns = sp.shading_normal;
                // Offset rays to the side the shading normal (the outside) is on.
                let ng = if sp.geometric_normal.dot(ns) < 0.0 {
                    -sp.geometric_normal
                } else {
                    sp.geometric_normal
                };
                let s = exposure_at(world, sp.position, ng, ns, options, i as u64);
                incl_row[x] = incline(ns, options.up);
                expo_row[x] = s.exposure;
                if let Some(a) = access_row.get_mut(x) {
                    *a = s.accessibility;
                }
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, h);
        });
    assemble(
        w,
        h,
        incl,
        expo,
        cover,
        options.accessibility.then_some(access),
    )
}

/// UV corners of triangle `t` in continuous texel coordinates.
#[inline]
fn texel_corners(mesh: &Mesh, uvs: &[Vec2], t: usize, w: usize, h: usize) -> [Vec2; 3] {
    mesh.triangles[t].map(|i| {
        let uv = uvs[i as usize];
        Vec2::new(uv.x * w as f32, (1.0 - uv.y) * h as f32)
    })
}

/// Barycentrics `(b1, b2)` of `p` in the 2-D triangle `[a, b, c]`, or `None` if degenerate.
#[inline]
fn barycentric_2d(p: Vec2, [a, b, c]: [Vec2; 3]) -> Option<Vec2> {
    let e1 = b - a;
    let e2 = c - a;
    let det = e1.perp_dot(e2);
    if det.abs() < 1e-12 {
        return None;
    }
    let d = p - a;
    Some(Vec2::new(d.perp_dot(e2) / det, e1.perp_dot(d) / det))
}

/// The barycentrics of the point of triangle `tri` closest to `p` (all in 2-D).
fn closest_barycentric(p: Vec2, tri: [Vec2; 3]) -> Vec2 {
    if let Some(b) = barycentric_2d(p, tri) {
        if b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 {
            return b;
        }
    }
    // Outside (or degenerate): the closest point lies on an edge.
    let [a, b, c] = tri;
    let mut best = (f32::INFINITY, Vec2::ZERO);
    for (p0, p1, bary0, bary1) in [
        (a, b, Vec2::ZERO, Vec2::new(1.0, 0.0)),
        (b, c, Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)),
        (c, a, Vec2::new(0.0, 1.0), Vec2::ZERO),
    ] {
        let e = p1 - p0;
        let len2 = e.length_squared();
        let s = if len2 > 0.0 {
            ((p - p0).dot(e) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = p0 + e * s;
        let d2 = (p - q).length_squared();
        if d2 < best.0 {
            best = (d2, bary0.lerp(bary1, s));
        }
    }
    best.1
}

fn rasterise(mesh: &Mesh, uvs: &[Vec2], w: usize, h: usize, gutter: u32) -> TexelSurface {
    let mut triangle = vec![EMPTY; w * h];
    let mut barycentric = vec![Vec2::ZERO; w * h];
    // Inside test tolerance: a centre exactly on a shared edge belongs to the first triangle.
    let eps = -1e-5f32;
    for t in 0..mesh.triangles.len() {
        let corners = texel_corners(mesh, uvs, t, w, h);
        let lo = corners[0].min(corners[1]).min(corners[2]);
        let hi = corners[0].max(corners[1]).max(corners[2]);
        // Texel centres i + 0.5 inside [lo, hi]: i from ceil(lo - 0.5) to floor(hi - 0.5).
        let x0 = (lo.x - 0.5).ceil().max(0.0);
        let y0 = (lo.y - 0.5).ceil().max(0.0);
        let x1 = (hi.x - 0.5).floor().min(w as f32 - 1.0);
        let y1 = (hi.y - 0.5).floor().min(h as f32 - 1.0);
        if !(x0 <= x1 && y0 <= y1) {
            continue;
        }
        for y in y0 as usize..=y1 as usize {
            for x in x0 as usize..=x1 as usize {
                let i = y * w + x;
                if triangle[i] != EMPTY {
                    continue;
                }
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                if let Some(b) = barycentric_2d(p, corners) {
                    if b.x >= eps && b.y >= eps && 1.0 - b.x - b.y >= eps {
                        triangle[i] = t as u32;
                        let b1 = b.x.clamp(0.0, 1.0);
                        barycentric[i] = Vec2::new(b1, b.y.clamp(0.0, 1.0 - b1));
                    }
                }
            }
        }
    }
    // Gutter rings: each ring reads only the previous state, so the order of visiting texels
    // within a ring does not matter.
    const NEIGHBOURS: [(isize, isize); 8] = [
        (-1, 0),
        (1, 0),
        (0, -1),
        (0, 1),
        (-1, -1),
        (1, -1),
        (-1, 1),
        (1, 1),
    ];
    for _ in 0..gutter {
        let mut claims = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if triangle[y * w + x] != EMPTY {
                    continue;
                }
                let neighbour = NEIGHBOURS.iter().find_map(|&(dx, dy)| {
                    let nx = x.checked_add_signed(dx).filter(|&v| v < w)?;
                    let ny = y.checked_add_signed(dy).filter(|&v| v < h)?;
                    let t = triangle[ny * w + nx];
                    (t != EMPTY).then_some(t)
                });
                if let Some(t) = neighbour {
                    let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let b = closest_barycentric(p, texel_corners(mesh, uvs, t as usize, w, h));
                    claims.push((y * w + x, t, b));
                }
            }
        }
        if claims.is_empty() {
            break;
        }
        for (i, t, b) in claims {
            triangle[i] = t;
            barycentric[i] = b;
        }
    }
    TexelSurface {
        triangle,
        barycentric,
    }
}

/// The surface position each texel of `layout` samples (row-major; `None` where the texel is
/// neither in a UV chart nor in the gutter), exactly as [`bake_texture`] places its samples.
/// `None` overall if the mesh has no UVs or the layout is empty.
#[must_use]
pub fn texel_positions(mesh: &Mesh, layout: TextureLayout) -> Option<Vec<Option<Vec3>>> {
    let uvs = mesh.uvs.as_ref()?;
    if layout.width == 0 || layout.height == 0 {
        return None;
    }
    let s = rasterise(mesh, uvs, layout.width, layout.height, layout.gutter);
    Some(
        s.triangle
            .iter()
            .zip(&s.barycentric)
            .map(|(&t, &b)| (t != EMPTY).then(|| surface_point(mesh, t as usize, b).position))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_is_inside_or_on_an_edge() {
        let tri = [Vec2::ZERO, Vec2::new(4.0, 0.0), Vec2::new(0.0, 4.0)];
        assert_eq!(
            closest_barycentric(Vec2::new(1.0, 1.0), tri),
            Vec2::new(0.25, 0.25)
        );
        // Below the bottom edge: projects onto it.
        let b = closest_barycentric(Vec2::new(2.0, -3.0), tri);
        assert!((b - Vec2::new(0.5, 0.0)).length() < 1e-6, "{b}");
        // Beyond the hypotenuse: onto its midpoint.
        let b = closest_barycentric(Vec2::new(3.0, 3.0), tri);
        assert!((b - Vec2::new(0.5, 0.5)).length() < 1e-6, "{b}");
    }

    #[test]
    fn rasterisation_covers_exactly_the_chart_plus_the_gutter() {
        // One triangle covering the lower-left half of UV space [0, 0.5]^2 region:
        // uv (0,0), (0.5,0), (0,0.5) on an 8x8 texture -> texel corners (0,8), (4,8), (0,4).
        let m = Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Z],
            None,
            Some(vec![Vec2::ZERO, Vec2::new(0.5, 0.0), Vec2::new(0.0, 0.5)]),
            vec![[0, 1, 2]],
        )
        .unwrap();
        let uvs = m.uvs.clone().unwrap();
        let s = rasterise(&m, &uvs, 8, 8, 0);
        let covered: Vec<(usize, usize)> = (0..64)
            .filter(|&i| s.triangle[i] != EMPTY)
            .map(|i| (i % 8, i / 8))
            .collect();
        // Centres (x+0.5, y+0.5) with x >= 0, y <= 8 and (x+0.5) + (8 - (y+0.5)) <= 4.
        let expected: Vec<(usize, usize)> = (0..64)
            .map(|i| (i % 8, i / 8))
            .filter(|&(x, y)| (x as f32 + 0.5) + (8.0 - (y as f32 + 0.5)) <= 4.0)
            .collect();
        assert_eq!(covered, expected);
        let g = rasterise(&m, &uvs, 8, 8, 1);
        let n_chart = expected.len();
        let n_gutter = (0..64).filter(|&i| g.triangle[i] != EMPTY).count() - n_chart;
        assert!(n_gutter > 0);
        // Gutter texels sample points of the triangle (barycentrics inside it).
        for i in 0..64 {
            if g.triangle[i] != EMPTY {
                let b = g.barycentric[i];
                assert!(b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6);
            }
        }
    }
}
