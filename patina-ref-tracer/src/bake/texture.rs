//! Texture-space baking over a mesh's UV layout.
//!
//! 1. *Rasterise* every triangle into UV space (texel position `(u W, (1 - v) H)`, texel centres
//!    at `i + 0.5`, as the maps crate defines): a texel whose centre lies inside the triangle
//!    takes that triangle and the centre's barycentrics. Triangles are visited in index order and
//!    the first one to claim a texel keeps it (overlapping UVs are resolved deterministically).
//! 2. *Bake* every chart texel at its surface point, rows in parallel: incline from the
//!    interpolated normal, exposure and accessibility against the whole world. Only chart
//!    texels cost rays.
//! 3. *Dilate* into the gutter: `gutter` rings of empty texels around the charts, ring by ring,
//!    each texel taking the mean of its already-filled 8-neighbours. Bilinear lookups near a
//!    chart border then blend the chart's own values instead of empty texels. (Until 2026 the
//!    gutter texels were baked with rays at the nearest chart point: 32-67 % of all bake rays
//!    on typical layouts went to texels that only ever feed a bilinear tap.)
//!
//! Coverage is `true` on chart and gutter texels: growth runs there too, so thickness maps have
//! gutters as well. Nothing depends on a camera. A mesh without UVs is refused with an error
//! that names its file; [`crate::geometry::Mesh::with_atlas`] gives it UVs first (the pipeline
//! does this for texture-space aging).

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{Vec2, Vec3};
use patina_maps::GeomMaps;
use rayon::prelude::*;

use super::exposure::{exposure_at_inline, ExposureScratch};
use super::{assemble, incline, BakeOptions, Progress};
use crate::error::{try_filled_vec, Error, Result};
use crate::geometry::world::surface_point;
use crate::geometry::{Mesh, Ray, World};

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

/// Which triangle and barycentric point each chart texel samples, and the gutter rings.
struct TexelSurface {
    /// Triangle per texel (`EMPTY` outside the charts, gutter included).
    triangle: Vec<u32>,
    barycentric: Vec<Vec2>,
    /// Texel indices of gutter ring 1, 2, ... (row-major within a ring).
    rings: Vec<Vec<usize>>,
}

impl TexelSurface {
    fn chart_texels(&self) -> usize {
        self.triangle.iter().filter(|&&t| t != EMPTY).count()
    }

    fn gutter_texels(&self) -> usize {
        self.rings.iter().map(Vec::len).sum()
    }
}

/// How many texels of a layout are baked (inside a chart) and how many are gutter (dilated).
/// Every baked texel costs [`BakeOptions::exposure_rays`] rays; gutter texels cost none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TexelCounts {
    /// Texels whose centre lies in a UV triangle.
    pub chart: usize,
    /// Texels filled by dilation.
    pub gutter: usize,
    /// All texels of the layout.
    pub total: usize,
}

/// Bakes maps over the UV layout of the mesh of `object` (occluded by everything in `world`).
pub fn bake_texture(
    world: &World,
    object: u32,
    layout: TextureLayout,
    options: &BakeOptions,
    progress: Progress<'_>,
) -> Result<GeomMaps> {
    bake_texture_counted(world, object, layout, options, progress).map(|(maps, _)| maps)
}

/// [`bake_texture`], also returning how many texels it baked and dilated (the bake traced
/// `chart * exposure_rays` rays), without rasterising the layout a second time as
/// [`texel_counts`] would.
pub fn bake_texture_counted(
    world: &World,
    object: u32,
    layout: TextureLayout,
    options: &BakeOptions,
    progress: Progress<'_>,
) -> Result<(GeomMaps, TexelCounts)> {
    let (mesh, texels) = prepare(world, object, layout, options)?;
    let counts = TexelCounts {
        chart: texels.chart_texels(),
        gutter: texels.gutter_texels(),
        total: layout.width * layout.height,
    };
    let (w, h) = (layout.width, layout.height);
    // Map sizes come from the user: running out of memory is an error, not an abort.
    let mut incl = try_filled_vec(w * h, 0.0f32, "texture bake: inclination map")?;
    let mut expo = try_filled_vec(w * h, 0.0f32, "texture bake: exposure map")?;
    let access_len = if options.accessibility { w * h } else { 0 };
    let mut access = try_filled_vec(access_len, 0.0f32, "texture bake: accessibility map")?;
    let mut cover = chart_mask(&texels.triangle)?;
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
            let row = Row {
                world,
                mesh,
                options,
                triangle: &texels.triangle[y * w..(y + 1) * w],
                barycentric: &texels.barycentric[y * w..(y + 1) * w],
                first: y * w,
            };
            row.bake(incl_row, expo_row, access_row);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, h);
        });
    let mut channels: Vec<&mut [f32]> = vec![&mut incl, &mut expo];
    if options.accessibility {
        channels.push(&mut access);
    }
    dilate(&mut channels, &mut cover, &texels.rings, w, h);
    let maps = assemble(
        w,
        h,
        incl,
        expo,
        cover,
        options.accessibility.then_some(access),
    )?;
    Ok((maps, counts))
}

/// One row of texels to bake.
struct Row<'a> {
    world: &'a World,
    mesh: &'a Mesh,
    options: &'a BakeOptions,
    triangle: &'a [u32],
    barycentric: &'a [Vec2],
    /// Row-major index of the row's first texel (keys the random numbers).
    first: usize,
}

impl Row<'_> {
    /// Bakes the row's chart texels into the row slices (`access` empty without accessibility).
    fn bake(&self, incl: &mut [f32], expo: &mut [f32], access: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU has the features (checked just above).
                return unsafe { self.bake_avx2(incl, expo, access) };
            }
        }
        self.bake_generic(incl, expo, access);
    }

    #[inline(always)]
    fn bake_generic(&self, incl: &mut [f32], expo: &mut [f32], access: &mut [f32]) {
        let mut batch = ExposureScratch::default();
        for (x, (&tri, &b)) in self.triangle.iter().zip(self.barycentric).enumerate() {
            if tri == EMPTY {
                continue;
            }
            let (position, ng, ns) = chart_point(self.mesh, tri, b);
            let item = (self.first + x) as u64;
            let s =
                exposure_at_inline(self.world, position, ng, ns, self.options, item, &mut batch);
            incl[x] = incline(ns, self.options.up);
            expo[x] = s.exposure;
            if let Some(a) = access.get_mut(x) {
                *a = s.accessibility;
            }
        }
    }

    /// The same loop compiled for AVX2 (the workspace targets baseline x86-64). The occlusion
    /// traversal already has an AVX2 copy; compiling the texel loop the same way lets that
    /// copy inline into it, drops the per-ray feature check and turns the sampling code's
    /// `fract` (a library call without SSE4.1) into one instruction. Results are bit-identical:
    /// Rust never fuses a multiply and an add into an FMA on its own, and every operation
    /// here is IEEE-exact or the same libm call.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,sse4.1,sse4.2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn bake_avx2(&self, incl: &mut [f32], expo: &mut [f32], access: &mut [f32]) {
        self.bake_generic(incl, expo, access);
    }
}

/// Checks the arguments of a texture-space bake and rasterises the mesh's UV layout.
fn prepare<'w>(
    world: &'w World,
    object: u32,
    layout: TextureLayout,
    options: &BakeOptions,
) -> Result<(&'w Mesh, TexelSurface)> {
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
    let uvs = mesh.uvs.as_ref().ok_or_else(|| missing_uvs(mesh, object))?;
    Ok((mesh, rasterise(mesh, uvs, w, h, layout.gutter)?))
}

/// Where a chart texel samples the surface: position, geometric normal and shading normal,
/// the geometric one flipped to the side the shading normal (the outside) is on, so that rays
/// are offset outwards.
#[inline]
fn chart_point(mesh: &Mesh, tri: u32, b: Vec2) -> (Vec3, Vec3, Vec3) {
    let sp = surface_point(mesh, tri as usize, b);
    let ns = sp.shading_normal;
    let ng = if sp.geometric_normal.dot(ns) < 0.0 {
        -sp.geometric_normal
    } else {
        sp.geometric_normal
    };
    (sp.position, ng, ns)
}

/// The exposure rays a texture-space bake casts, in its order (see [`texture_bake_rays`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TextureBakeRays {
    /// Every ray, texel after texel (row-major over the chart texels), each to be traced up
    /// to [`BakeOptions::max_distance`].
    pub rays: Vec<Ray>,
    /// The row-major index of each chart texel, in bake order.
    pub texels: Vec<u32>,
    /// Where each texel's rays start in `rays` (one more entry than `texels`: the last is
    /// `rays.len()`). A texel may have fewer than [`BakeOptions::exposure_rays`] rays: those
    /// drawn below the geometric surface count as occluded and are not traced.
    pub first_ray: Vec<usize>,
}

/// The occlusion rays [`bake_texture`] traces for these arguments (without accessibility, whose
/// closest-hit rays are the same ones), in the order one thread traces them: texel after texel
/// in row-major order, each texel's rays in [`super::for_each_exposure_ray`] order. For timing
/// other ray tracers on exactly the bake's rays (`tools/embree_bake_bench.py`).
///
/// Errors as [`bake_texture`] does.
pub fn texture_bake_rays(
    world: &World,
    object: u32,
    layout: TextureLayout,
    options: &BakeOptions,
) -> Result<TextureBakeRays> {
    let (mesh, texels) = prepare(world, object, layout, options)?;
    let mut out = TextureBakeRays::default();
    for (i, (&tri, &b)) in texels.triangle.iter().zip(&texels.barycentric).enumerate() {
        if tri == EMPTY {
            continue;
        }
        let (position, ng, ns) = chart_point(mesh, tri, b);
        out.texels.push(i as u32);
        out.first_ray.push(out.rays.len());
        super::for_each_exposure_ray(position, ng, ns, options, i as u64, |ray, _| {
            out.rays.push(ray);
        });
    }
    out.first_ray.push(out.rays.len());
    Ok(out)
}

/// The error for texture-space work on a mesh without UVs, naming its file when known.
fn missing_uvs(mesh: &Mesh, object: u32) -> Error {
    let message = format!(
        "object {object} has no UVs, which texture-space baking needs: give it an atlas with \
         Mesh::with_atlas (the pipeline does this for aged meshes) or bake in screen space"
    );
    match &mesh.source {
        Some(path) => Error::Mesh {
            location: crate::error::Location::file(path),
            message,
        },
        None => Error::invalid("object", message),
    }
}

/// 8-neighbour offsets, edge neighbours first.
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

/// Fills the gutter `rings` of every channel: each texel of a ring takes the mean of its
/// neighbours that are covered before that ring (chart texels or earlier rings), and becomes
/// covered. A ring only reads earlier rings, so the order within a ring does not matter.
fn dilate(
    channels: &mut [&mut [f32]],
    cover: &mut [bool],
    rings: &[Vec<usize>],
    w: usize,
    h: usize,
) {
    assert!(channels.len() <= 3, "dilate takes at most three channels");
    for ring in rings {
        let mut values: Vec<f32> = Vec::with_capacity(ring.len() * channels.len());
        for &i in ring {
            let (x, y) = (i % w, i / w);
            // At most three channels (incline, exposure, accessibility): a stack array, not a
            // heap allocation per gutter texel.
            let mut sum_all = [0.0f64; 3];
            let sum = &mut sum_all[..channels.len()];
            let mut n = 0u32;
            for &(dx, dy) in &NEIGHBOURS {
                let (Some(nx), Some(ny)) = (x.checked_add_signed(dx), y.checked_add_signed(dy))
                else {
                    continue;
                };
                if nx >= w || ny >= h || !cover[ny * w + nx] {
                    continue;
                }
                for (s, c) in sum.iter_mut().zip(channels.iter()) {
                    *s += f64::from(c[ny * w + nx]);
                }
                n += 1;
            }
            // Ring texels have a covered neighbour by construction.
            let n = f64::from(n.max(1));
            values.extend(sum.iter().map(|s| (s / n) as f32));
        }
        let n_channels = channels.len();
        for (k, &i) in ring.iter().enumerate() {
            for (c, channel) in channels.iter_mut().enumerate() {
                channel[i] = values[k * n_channels + c];
            }
            cover[i] = true;
        }
    }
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

/// Which texels lie in a chart (have a triangle), allocated fallibly.
fn chart_mask(triangle: &[u32]) -> Result<Vec<bool>> {
    let mut mask = try_filled_vec(triangle.len(), false, "texture bake: chart mask")?;
    for (m, &t) in mask.iter_mut().zip(triangle) {
        *m = t != EMPTY;
    }
    Ok(mask)
}

fn rasterise(mesh: &Mesh, uvs: &[Vec2], w: usize, h: usize, gutter: u32) -> Result<TexelSurface> {
    let mut triangle = try_filled_vec(w * h, EMPTY, "texture bake: texel triangles")?;
    let mut barycentric = try_filled_vec(w * h, Vec2::ZERO, "texture bake: texel barycentrics")?;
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
    // Gutter rings: empty texels 8-adjacent to the charts or to the previous ring. The first
    // ring needs a pass over the whole texture; every later one lies next to the ring before
    // it, so it is gathered from that ring's neighbours (a texel next to an older ring or the
    // chart is in an older ring already) and sorted into row-major order.
    let mut filled = chart_mask(&triangle)?;
    let neighbours = |i: usize| {
        let (x, y) = (i % w, i / w);
        NEIGHBOURS.iter().filter_map(move |&(dx, dy)| {
            match (x.checked_add_signed(dx), y.checked_add_signed(dy)) {
                (Some(nx), Some(ny)) if nx < w && ny < h => Some(ny * w + nx),
                _ => None,
            }
        })
    };
    let mut rings: Vec<Vec<usize>> = Vec::new();
    for _ in 0..gutter {
        let ring: Vec<usize> = match rings.last() {
            None => {
                // Separably: a texel's row neighbourhood, then three rows of those. For an
                // empty texel the 3x3 block holds a filled texel exactly when one of its 8
                // neighbours is filled.
                let row_any: Vec<bool> = (0..w * h)
                    .map(|i| {
                        let x = i % w;
                        filled[i] || (x > 0 && filled[i - 1]) || (x + 1 < w && filled[i + 1])
                    })
                    .collect();
                (0..w * h)
                    .filter(|&i| {
                        !filled[i]
                            && (row_any[i]
                                || (i >= w && row_any[i - w])
                                || (i + w < w * h && row_any[i + w]))
                    })
                    .collect()
            }
            Some(previous) => {
                let mut ring = Vec::new();
                for &i in previous {
                    for j in neighbours(i) {
                        if !filled[j] {
                            // Marked at once so that it is listed once.
                            filled[j] = true;
                            ring.push(j);
                        }
                    }
                }
                ring.sort_unstable();
                ring
            }
        };
        if ring.is_empty() {
            break;
        }
        for &i in &ring {
            filled[i] = true;
        }
        rings.push(ring);
    }
    Ok(TexelSurface {
        triangle,
        barycentric,
        rings,
    })
}

/// The surface position each texel of `layout` samples (row-major; `None` where the texel is
/// not in a UV chart: gutter texels are dilated, not sampled), exactly as [`bake_texture`]
/// places its samples. `None` overall if the mesh has no UVs, the layout is empty or its
/// buffers cannot be allocated.
#[must_use]
pub fn texel_positions(mesh: &Mesh, layout: TextureLayout) -> Option<Vec<Option<Vec3>>> {
    let uvs = mesh.uvs.as_ref()?;
    if layout.width == 0 || layout.height == 0 {
        return None;
    }
    let s = rasterise(mesh, uvs, layout.width, layout.height, layout.gutter).ok()?;
    Some(
        s.triangle
            .iter()
            .zip(&s.barycentric)
            .map(|(&t, &b)| (t != EMPTY).then(|| surface_point(mesh, t as usize, b).position))
            .collect(),
    )
}

/// How many texels of `layout` [`bake_texture`] bakes and dilates for `mesh` (`None` if the
/// mesh has no UVs, the layout is empty or its buffers cannot be allocated). The bake traces `chart * exposure_rays` rays.
#[must_use]
pub fn texel_counts(mesh: &Mesh, layout: TextureLayout) -> Option<TexelCounts> {
    let uvs = mesh.uvs.as_ref()?;
    if layout.width == 0 || layout.height == 0 {
        return None;
    }
    let s = rasterise(mesh, uvs, layout.width, layout.height, layout.gutter).ok()?;
    Some(TexelCounts {
        chart: s.chart_texels(),
        gutter: s.gutter_texels(),
        total: layout.width * layout.height,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let s = rasterise(&m, &uvs, 8, 8, 0).unwrap();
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
        for i in 0..64 {
            if s.triangle[i] != EMPTY {
                let b = s.barycentric[i];
                assert!(b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6);
            }
        }
        // One gutter ring: the empty texels 8-adjacent to the chart, and only those.
        let g = rasterise(&m, &uvs, 8, 8, 1).unwrap();
        assert_eq!(g.rings.len(), 1);
        let chart: Vec<bool> = (0..64).map(|i| g.triangle[i] != EMPTY).collect();
        let ring: Vec<usize> = (0..64)
            .filter(|&i| {
                let (x, y) = ((i % 8) as isize, (i / 8) as isize);
                !chart[i]
                    && (-1..=1).any(|dy| {
                        (-1..=1).any(|dx| {
                            let (nx, ny) = (x + dx, y + dy);
                            (0..8).contains(&nx)
                                && (0..8).contains(&ny)
                                && chart[(ny * 8 + nx) as usize]
                        })
                    })
            })
            .collect();
        assert!(!ring.is_empty());
        assert_eq!(g.rings[0], ring);
    }

    #[test]
    fn every_gutter_ring_is_the_empty_texels_next_to_the_older_ones() {
        // Two small charts (a triangle and a sliver) on a 24x20 texture, six rings: each ring
        // must be, in row-major order, exactly the empty texels 8-adjacent to a texel of the
        // charts or of an older ring (the definition, checked by a full scan per ring).
        let m = Mesh::new(
            vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::Z,
                Vec3::Y,
                Vec3::ONE,
                Vec3::NEG_X,
            ],
            None,
            Some(vec![
                Vec2::new(0.2, 0.3),
                Vec2::new(0.45, 0.35),
                Vec2::new(0.3, 0.6),
                Vec2::new(0.7, 0.8),
                Vec2::new(0.9, 0.82),
                Vec2::new(0.72, 0.9),
            ]),
            vec![[0, 1, 2], [3, 4, 5]],
        )
        .unwrap();
        let uvs = m.uvs.clone().unwrap();
        let (w, h) = (24, 20);
        let s = rasterise(&m, &uvs, w, h, 6).unwrap();
        assert_eq!(s.rings.len(), 6);
        let mut filled: Vec<bool> = s.triangle.iter().map(|&t| t != EMPTY).collect();
        assert!(filled.iter().any(|&f| f));
        for ring in &s.rings {
            let expected: Vec<usize> = (0..w * h)
                .filter(|&i| {
                    let (x, y) = ((i % w) as isize, (i / w) as isize);
                    !filled[i]
                        && (-1..=1).any(|dy| {
                            (-1..=1).any(|dx| {
                                let (nx, ny) = (x + dx, y + dy);
                                (0..w as isize).contains(&nx)
                                    && (0..h as isize).contains(&ny)
                                    && filled[ny as usize * w + nx as usize]
                            })
                        })
                })
                .collect();
            assert_eq!(ring, &expected);
            for &i in ring {
                filled[i] = true;
            }
        }
    }

    #[test]
    fn dilation_fills_rings_with_the_mean_of_earlier_neighbours() {
        // A 5x1 strip: texel 0 = 1, texel 1 = 3 baked; two rings fill texels 2 and 3; texel 4
        // stays empty.
        let (w, h) = (5, 1);
        let mut a = vec![1.0, 3.0, 0.0, 0.0, 0.0];
        let mut b = vec![-2.0, -2.0, 0.0, 0.0, 0.0];
        let mut cover = vec![true, true, false, false, false];
        let rings = vec![vec![2], vec![3]];
        dilate(&mut [&mut a, &mut b], &mut cover, &rings, w, h);
        // Texel 2 sees only texel 1 (texel 3 is not yet filled): 3; texel 3 sees texel 2.
        assert_eq!(a, vec![1.0, 3.0, 3.0, 3.0, 0.0]);
        assert_eq!(b, vec![-2.0, -2.0, -2.0, -2.0, 0.0]);
        assert_eq!(cover, vec![true, true, true, true, false]);
        // A corner texel between two filled edge neighbours and a diagonal one takes their mean.
        let (w, h) = (2, 2);
        let mut a = vec![1.0, 2.0, 4.0, 0.0];
        let mut cover = vec![true, true, true, false];
        dilate(&mut [&mut a], &mut cover, &[vec![3]], w, h);
        assert!((a[3] - 7.0 / 3.0).abs() < 1e-6, "{}", a[3]);
    }

    #[test]
    fn recorded_bake_rays_reproduce_the_baked_exposure() {
        // Two facing squares (a slot): texels of the lower one see the upper one, so some rays
        // are occluded and some are not. Counting the open rays of each texel's recorded list
        // must give the bake's exposure exactly (the same float division), which it can only
        // if the recorded rays are the traced ones.
        let square = |y: f32, flip: bool| {
            let p = vec![
                Vec3::new(0.0, y, 0.0),
                Vec3::new(1.0, y, 0.0),
                Vec3::new(1.0, y, 1.0),
                Vec3::new(0.0, y, 1.0),
            ];
            let uv = vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(0.0, 1.0),
            ];
            let t = if flip {
                vec![[0, 1, 2], [0, 2, 3]]
            } else {
                vec![[0, 2, 1], [0, 3, 2]]
            };
            Mesh::new(p, None, Some(uv), t).unwrap()
        };
        let mut b = crate::geometry::WorldBuilder::new();
        let floor = b.add_mesh(square(0.0, false));
        b.add_mesh(square(0.3, true));
        let world = b.build();
        let layout = TextureLayout {
            width: 12,
            height: 12,
            gutter: 1,
        };
        let options = BakeOptions {
            exposure_rays: 16,
            max_distance: 5.0,
            seed: 3,
            ..BakeOptions::default()
        };
        let maps =
            bake_texture(&world, floor, layout, &options, &super::super::no_progress).unwrap();
        let rec = texture_bake_rays(&world, floor, layout, &options).unwrap();
        let counts = texel_counts(world.mesh(floor).unwrap(), layout).unwrap();
        assert_eq!(rec.texels.len(), counts.chart);
        assert_eq!(rec.first_ray.len(), rec.texels.len() + 1);
        assert_eq!(*rec.first_ray.last().unwrap(), rec.rays.len());
        let (mut open_total, mut rays_total) = (0, 0);
        for (k, &texel) in rec.texels.iter().enumerate() {
            let rays = &rec.rays[rec.first_ray[k]..rec.first_ray[k + 1]];
            assert!(rays.len() <= 16);
            let open = rays
                .iter()
                .filter(|r| !world.is_occluded(r, options.max_distance))
                .count();
            open_total += open;
            rays_total += rays.len();
            let expected = open as f32 / 16.0;
            let got = maps.exposure.as_slice()[texel as usize];
            assert_eq!(got.to_bits(), expected.to_bits(), "texel {texel}");
        }
        // The slot blocks a real share of the rays, but not all.
        assert!(
            open_total > 0 && open_total < rays_total,
            "{open_total} / {rays_total}"
        );
    }
}
