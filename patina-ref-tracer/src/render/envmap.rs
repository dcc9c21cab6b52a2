//! Environment maps: a latitude-longitude (equirectangular) radiance image around the scene,
//! looked up bilinearly and importance-sampled.
//!
//! The convention is Mitsuba 3's `envmap` emitter with an identity transform, so the same EXR
//! lights a scene the same way in both renderers: for a unit direction `d` from the scene
//! outward (+Y up),
//!
//! ```text
//! u = atan2(d.x, -d.z) / 2π   wrapped to [0, 1)
//! v = acos(d.y) / π           row 0 at the zenith
//! ```
//!
//! Texel `(i, j)` (row, column) holds the radiance at its centre, `((j + ½)/W, (i + ½)/H)`;
//! lookups interpolate bilinearly between centres, wrapping in `u` and clamping in `v`.
//! `rotate_y` turns the map about +Y (right-handed, degrees), as Mitsuba's
//! `to_world = rotate([0, 1, 0], angle)` does.
//!
//! Sampling follows the piecewise-constant 2D distribution of pbrt (Pharr, Jakob & Humphreys,
//! *Physically Based Rendering*, 3rd ed., §13.6.7 and §14.2.4): a marginal distribution over
//! rows and one conditional distribution over the columns of each row, with cell weights
//! proportional to luminance times the cell's solid angle (the `sin θ` of the lat-long
//! parameterisation, integrated exactly over the row). A bright sun of a few texels thus gets
//! almost all the samples it deserves. The density in solid angle is
//! `p(ω) = p(u, v) / (2π² sin θ)`.
//!
//! A cell's weight is the largest luminance among it and its eight neighbours rather than its
//! own: bilinear interpolation spreads every texel over the neighbouring cells, and the density
//! must not vanish where the radiance does not (an isolated bright texel would otherwise be lit
//! half by BSDF sampling alone and be very noisy).
//!
//! Each cumulative table carries a guide (the index-table method of Chen & Asau, 1974): its
//! range cut into equal buckets, one per four cells, and for each bucket the number of entries
//! at or below its start. A draw then searches only the few entries between its bucket's
//! bounds, not the whole table: the same cell, found with a guide small enough to stay in cache
//! (1 byte per cell) and one or two cache lines of the table, instead of a binary search's
//! eleven dependent reads, each a likely cache miss in a 1024x512 map's 8 MiB of tables (that
//! search was a fifth of `copper_statue`'s run time).

use std::path::{Path, PathBuf};

use glam::{Mat3, Vec3};

use crate::error::{Error, Result};

const PI: f32 = core::f32::consts::PI;

/// A lat-long environment map with its sampling distribution.
#[derive(Clone, PartialEq)]
pub struct EnvironmentMap {
    width: usize,
    height: usize,
    /// Radiance per texel, already multiplied by the scale, row-major, row 0 at the zenith.
    texels: Vec<Vec3>,
    scale: f32,
    rotate_y_degrees: f32,
    to_world: Mat3,
    to_local: Mat3,
    /// Cumulative row weights: `marginal[i]` is the weight of rows `< i` (length `height + 1`).
    marginal: Vec<f64>,
    /// Per row, cumulative cell weights with each cell's own weight beside (length
    /// `width + 1` each, row after row; see [`RowEntry`]).
    conditional: Vec<RowEntry>,
    /// The guide of `marginal` (see [`push_guide`]).
    marginal_guide: Vec<u32>,
    /// The guides of the rows of `conditional`, `row_guide_len` entries each, row after row.
    conditional_guide: Vec<u32>,
    /// Entries of each row's guide: its buckets (`width / CELLS_PER_BUCKET`, rounded up) + 2.
    row_guide_len: usize,
    /// Mean luminance over the sphere (solid-angle weighted), of the interpolated texels' cells.
    mean_luminance: f32,
    source: Option<PathBuf>,
}

impl std::fmt::Debug for EnvironmentMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvironmentMap")
            .field("source", &self.source)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("scale", &self.scale)
            .field("rotate_y_degrees", &self.rotate_y_degrees)
            .finish_non_exhaustive()
    }
}

/// A direction drawn from an environment map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentSample {
    /// Unit world direction towards the environment.
    pub direction: Vec3,
    /// Radiance arriving from it.
    pub radiance: Vec3,
    /// Density of the direction, per steradian.
    pub pdf: f32,
}

/// Rec. 709 / sRGB luminance of linear RGB.
#[inline]
fn luminance(c: Vec3) -> f64 {
    f64::from(0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z)
}

impl EnvironmentMap {
    /// A map from `width x height` row-major texels (row 0 at the zenith), multiplied by
    /// `scale` and turned `rotate_y_degrees` about +Y.
    ///
    /// Small negative texel values, which HDR merging leaves in real photographs (Blender's
    /// bundled HDRIs reach -0.003), are clamped to zero. Errors when the size is zero or does
    /// not match, a texel is not finite, or `scale`/`rotate_y_degrees` is not finite (or `scale`
    /// negative).
    pub fn from_texels(
        width: usize,
        height: usize,
        texels: Vec<Vec3>,
        scale: f32,
        rotate_y_degrees: f32,
    ) -> Result<Self> {
        if width == 0 || height == 0 || texels.len() != width * height {
            return Err(Error::invalid(
                "environment",
                format!("{} texels for a {width}x{height} map", texels.len()),
            ));
        }
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(Error::invalid(
                "scale",
                format!("must be finite and >= 0, got {scale}"),
            ));
        }
        if !rotate_y_degrees.is_finite() {
            return Err(Error::invalid(
                "rotate_y",
                format!("must be finite, got {rotate_y_degrees}"),
            ));
        }
        if let Some((i, t)) = texels.iter().enumerate().find(|(_, t)| !t.is_finite()) {
            return Err(Error::invalid(
                "environment",
                format!(
                    "texel ({}, {}) must be finite, got {t}",
                    i % width,
                    i / width
                ),
            ));
        }
        let texels: Vec<Vec3> = texels
            .into_iter()
            .map(|t| t.max(Vec3::ZERO) * scale)
            .collect();
        let to_world = Mat3::from_rotation_y(rotate_y_degrees.to_radians());

        let lum: Vec<f64> = texels.iter().map(|&t| luminance(t)).collect();
        let mut marginal = Vec::with_capacity(height + 1);
        let mut conditional = Vec::with_capacity(height * (width + 1));
        marginal.push(0.0);
        let mut lum_solid_angle = 0.0f64;
        for i in 0..height {
            // Solid angle of the row per unit u: ∫ sin θ dθ over the row.
            let theta0 = std::f64::consts::PI * i as f64 / height as f64;
            let theta1 = std::f64::consts::PI * (i + 1) as f64 / height as f64;
            let row_solid_angle = theta0.cos() - theta1.cos();
            let mut acc = 0.0;
            let row_start = conditional.len();
            for j in 0..width {
                let mut peak = 0.0f64;
                for di in [-1isize, 0, 1] {
                    let ii = (i as isize + di).clamp(0, height as isize - 1) as usize;
                    for dj in [width - 1, 0, 1] {
                        let jj = (j + dj) % width;
                        peak = peak.max(lum[ii * width + jj]);
                    }
                }
                let w = peak * row_solid_angle;
                lum_solid_angle += lum[i * width + j] * row_solid_angle;
                conditional.push(RowEntry {
                    below: acc,
                    weight: w,
                });
                acc += w;
            }
            conditional.push(RowEntry {
                below: acc,
                weight: 0.0,
            });
            debug_assert_eq!(conditional.len() - row_start, width + 1);
            marginal.push(marginal[i] + acc);
        }
        let mut marginal_guide = Vec::new();
        push_guide(
            &marginal,
            height.div_ceil(CELLS_PER_BUCKET),
            &mut marginal_guide,
        );
        let row_buckets = width.div_ceil(CELLS_PER_BUCKET);
        let mut conditional_guide = Vec::with_capacity(height * (row_buckets + 2));
        for row in conditional.chunks_exact(width + 1) {
            push_guide(row, row_buckets, &mut conditional_guide);
        }
        Ok(EnvironmentMap {
            width,
            height,
            texels,
            scale,
            rotate_y_degrees,
            to_world,
            to_local: to_world.transpose(),
            marginal,
            conditional,
            marginal_guide,
            conditional_guide,
            row_guide_len: row_buckets + 2,
            // Each cell spans 2π / width in φ; the sphere is 4π.
            mean_luminance: (lum_solid_angle * (2.0 * std::f64::consts::PI / width as f64)
                / (4.0 * std::f64::consts::PI)) as f32,
            source: None,
        })
    }

    /// Reads a lat-long RGB EXR (row 0 at the zenith), multiplied by `scale` and turned
    /// `rotate_y_degrees` about +Y.
    ///
    /// DWAA/DWAB-compressed files are refused: the `exr` crate (1.74) decodes their colours
    /// wrongly (compared with OpenEXR, through Mitsuba 3, the background of Blender's `city.exr`
    /// came out 39% too bright in blue and 15% too dim in red), so they must be re-saved with a lossless
    /// compression (ZIP, PIZ) first, as `assets/hdri/` was.
    pub fn load_exr(path: &Path, scale: f32, rotate_y_degrees: f32) -> Result<Self> {
        let io = |message: String| Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(message),
        };
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .map_err(|e| io(format!("reading environment EXR: {e}")))?;
        if let Some(h) = meta.headers.iter().find(|h| {
            matches!(
                h.compression,
                exr::compression::Compression::DWAA(_) | exr::compression::Compression::DWAB(_)
            )
        }) {
            return Err(io(format!(
                "{} is not supported for environment maps (its colours decode \
                 wrongly); re-save the file with ZIP or PIZ compression",
                h.compression
            )));
        }
        let image = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| (res.width(), vec![Vec3::ZERO; res.width() * res.height()]),
            |(w, px): &mut (usize, Vec<Vec3>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
            },
        )
        .map_err(|e| io(format!("reading environment EXR: {e}")))?;
        let size = image.layer_data.size;
        let (_, texels) = image.layer_data.channel_data.pixels;
        let mut map =
            Self::from_texels(size.width(), size.height(), texels, scale, rotate_y_degrees)
                .map_err(|e| io(e.to_string()))?;
        map.source = Some(path.to_path_buf());
        Ok(map)
    }

    /// Width in texels.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in texels.
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// The scale the texels were multiplied by.
    #[must_use]
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// The rotation about +Y, degrees.
    #[must_use]
    pub fn rotate_y_degrees(&self) -> f32 {
        self.rotate_y_degrees
    }

    /// The file the map was read from, if any.
    #[must_use]
    pub fn source(&self) -> Option<&Path> {
        self.source.as_deref()
    }

    /// Texel `(column, row)` (after scaling).
    #[must_use]
    pub fn texel(&self, column: usize, row: usize) -> Vec3 {
        self.texels[row * self.width + column]
    }

    /// `(u, v)` of a unit map-space direction.
    #[inline]
    #[must_use]
    pub fn direction_to_uv(d: Vec3) -> (f32, f32) {
        let mut u = d.x.atan2(-d.z) * (0.5 / PI);
        if u < 0.0 {
            u += 1.0;
        }
        if u >= 1.0 {
            u = 0.0;
        }
        (u, d.y.clamp(-1.0, 1.0).acos() / PI)
    }

    /// The unit map-space direction of `(u, v)`.
    #[inline]
    #[must_use]
    pub fn uv_to_direction(u: f32, v: f32) -> Vec3 {
        let (sin_t, cos_t) = (PI * v).sin_cos();
        let (sin_p, cos_p) = (2.0 * PI * u).sin_cos();
        Vec3::new(sin_t * sin_p, cos_t, -sin_t * cos_p)
    }

    /// Radiance arriving from the unit world direction `d` (bilinear between texel centres).
    #[inline]
    #[must_use]
    pub fn eval(&self, d: Vec3) -> Vec3 {
        self.lookup(Self::direction_to_uv(self.to_local * d))
    }

    /// The radiance at map coordinates `(u, v)` (bilinear between texel centres).
    #[inline]
    fn lookup(&self, (u, v): (f32, f32)) -> Vec3 {
        let x = u * self.width as f32 - 0.5;
        let y = (v * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let w = self.width as isize;
        let j0 = (x0 as isize).rem_euclid(w) as usize;
        let j1 = (j0 + 1) % self.width;
        let i0 = y0 as usize;
        let i1 = (i0 + 1).min(self.height - 1);
        let row = |i: usize| {
            self.texels[i * self.width + j0] * (1.0 - fx) + self.texels[i * self.width + j1] * fx
        };
        row(i0) * (1.0 - fy) + row(i1) * fy
    }

    /// The mean luminance (Rec. 709 weights) over the sphere, each texel weighted by the solid
    /// angle of its cell: the radiance a constant sky of the same power would have.
    #[inline]
    #[must_use]
    pub fn mean_luminance(&self) -> f32 {
        self.mean_luminance
    }

    /// The total sampling weight (zero for a black map, which is never sampled).
    fn total(&self) -> f64 {
        self.marginal[self.height]
    }

    /// Density (per steradian) with which [`EnvironmentMap::sample`] draws world direction `d`.
    #[inline]
    #[must_use]
    pub fn pdf(&self, d: Vec3) -> f32 {
        let local = self.to_local * d;
        self.density(local, Self::direction_to_uv(local))
    }

    /// [`EnvironmentMap::pdf`] of the unit map-space direction `local`, whose map coordinates
    /// are `(u, v)` (0 for a black map and at the poles).
    #[inline]
    fn density(&self, local: Vec3, (u, v): (f32, f32)) -> f32 {
        let total = self.total();
        let sin_theta = (1.0 - local.y * local.y).max(0.0).sqrt();
        if total <= 0.0 || sin_theta <= 0.0 {
            return 0.0;
        }
        let j = ((u * self.width as f32) as usize).min(self.width - 1);
        let i = ((v * self.height as f32) as usize).min(self.height - 1);
        let weight = self.conditional[i * (self.width + 1) + j].weight;
        let p_uv = weight / total * (self.width * self.height) as f64;
        (p_uv / (2.0 * std::f64::consts::PI * std::f64::consts::PI * f64::from(sin_theta))) as f32
    }

    /// [`EnvironmentMap::eval`] and [`EnvironmentMap::pdf`] of the unit world direction `d`,
    /// the same values as the two calls, with one `(u, v)` between them.
    #[inline]
    #[must_use]
    pub fn radiance_and_pdf(&self, d: Vec3) -> (Vec3, f32) {
        let local = self.to_local * d;
        let uv = Self::direction_to_uv(local);
        (self.lookup(uv), self.density(local, uv))
    }

    /// Draws a direction for `u` in `[0, 1)²`; `None` for a black map or a degenerate draw.
    #[must_use]
    pub fn sample(&self, u: [f32; 2]) -> Option<EnvironmentSample> {
        self.sampled(self.sample_direction(u)?)
    }

    /// The direction [`EnvironmentMap::sample`] draws for `u`, before its radiance and density
    /// are looked up: a caller that refuses some directions (those below a surface) tests them
    /// first and looks up only the others with [`EnvironmentMap::sampled`], the same result
    /// for fewer memory reads.
    #[must_use]
    pub fn sample_direction(&self, u: [f32; 2]) -> Option<Vec3> {
        let total = self.total();
        if total <= 0.0 {
            return None;
        }
        let (i, dv) = pick(
            &self.marginal,
            &self.marginal_guide,
            f64::from(u[0]) * total,
        )?;
        let row = &self.conditional[i * (self.width + 1)..(i + 1) * (self.width + 1)];
        let n = self.row_guide_len;
        let guide = &self.conditional_guide[i * n..(i + 1) * n];
        let (j, du) = pick(row, guide, f64::from(u[1]) * row[self.width].below)?;
        let uu = ((j as f64 + du) / self.width as f64) as f32;
        let vv = ((i as f64 + dv) / self.height as f64) as f32;
        Some((self.to_world * Self::uv_to_direction(uu, vv)).normalize())
    }

    /// [`EnvironmentMap::sample`]'s result for the unit world `direction` that
    /// [`EnvironmentMap::sample_direction`] drew: its radiance and density, `None` where the
    /// density is not positive and finite.
    #[must_use]
    pub fn sampled(&self, direction: Vec3) -> Option<EnvironmentSample> {
        // `pdf` and `eval` of `direction` with one (u, v) between them: the same bits as
        // calling both, one `atan2` and one `acos` fewer.
        let local = self.to_local * direction;
        let uv = Self::direction_to_uv(local);
        let pdf = self.density(local, uv);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(EnvironmentSample {
            direction,
            radiance: self.lookup(uv),
            pdf,
        })
    }
}

/// An entry of a cumulative table: the weight of the cells before it.
trait Cumulative {
    /// The weight of the cells before this entry.
    fn below(&self) -> f64;
}

impl Cumulative for f64 {
    #[inline(always)]
    fn below(&self) -> f64 {
        *self
    }
}

/// An entry of a row's cumulative table with the weight of cell `j` beside entry `j`, so that
/// a draw's density, read right after its search, finds the weight in the cache line the
/// search has just read (a separate weight table cost one more cache miss per draw).
#[derive(Clone, Copy, Debug, PartialEq)]
struct RowEntry {
    /// The weight of the row's cells before this one.
    below: f64,
    /// This cell's weight (0 for the entry after the row's last cell).
    weight: f64,
}

impl Cumulative for RowEntry {
    #[inline(always)]
    fn below(&self) -> f64 {
        self.below
    }
}

/// Cells of a cumulative table per bucket of its guide: four make a 1024x512 map's guides
/// 0.5 MiB (they stay in cache) while a bucket's entries span about one 64-byte cache line of
/// the row tables (16 bytes per entry).
const CELLS_PER_BUCKET: usize = 4;

/// Appends the guide of the cumulative table `cdf` (non-decreasing from 0) over `buckets`
/// (`>= 1`) equal buckets to `out`: with `step = cdf[last] / buckets`, entry `b` for `b` in
/// `0..=buckets` counts the entries `<= b * step`, and a last entry, `cdf.len()`, closes the
/// open bucket above `buckets * step`. A draw `x` in bucket `b` (`b * step <= x <
/// (b + 1) * step`) has between entry `b` and entry `b + 1` entries `<= x`.
fn push_guide<T: Cumulative>(cdf: &[T], buckets: usize, out: &mut Vec<u32>) {
    let step = cdf[cdf.len() - 1].below() / buckets as f64;
    let mut count = 0;
    for b in 0..=buckets {
        let start = b as f64 * step;
        while count < cdf.len() && cdf[count].below() <= start {
            count += 1;
        }
        out.push(count as u32);
    }
    out.push(cdf.len() as u32);
}

/// How many entries of the cumulative table `cdf` are `<= x`, that is
/// `cdf.partition_point(|&c| c <= x)`, searched only between the bounds that `guide` (from
/// [`push_guide`]) gives for the bucket of `x`.
#[inline]
fn count_at_or_below<T: Cumulative>(cdf: &[T], guide: &[u32], x: f64) -> usize {
    let buckets = guide.len() - 2;
    let step = cdf[cdf.len() - 1].below() / buckets as f64;
    if !(step > 0.0 && x >= 0.0) {
        // An empty table (or a draw outside it): the guide has nothing to narrow.
        return cdf.partition_point(|c| c.below() <= x);
    }
    let mut b = ((x / step) as usize).min(buckets);
    // `x / step` may round across a bucket boundary: step to the bucket that holds `x` by the
    // guide's own bounds, `b * step`.
    while b > 0 && x < b as f64 * step {
        b -= 1;
    }
    while b < buckets && x >= (b + 1) as f64 * step {
        b += 1;
    }
    let (lo, hi) = (guide[b] as usize, guide[b + 1] as usize);
    lo + cdf[lo..hi].partition_point(|c| c.below() <= x)
}

/// The cell of cumulative weights `cdf` (starting at 0, with its `guide`) that contains `x`,
/// and where in it (`[0, 1)`); `None` if that cell is empty.
#[inline]
fn pick<T: Cumulative>(cdf: &[T], guide: &[u32], x: f64) -> Option<(usize, f64)> {
    let cells = cdf.len() - 1;
    let k = count_at_or_below(cdf, guide, x).clamp(1, cells) - 1;
    let (start, end) = (cdf[k].below(), cdf[k + 1].below());
    let width = end - start;
    if width <= 0.0 {
        return None;
    }
    Some((k, ((x - start) / width).clamp(0.0, 1.0 - f64::EPSILON)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SampleRng;

    fn one_bright_texel(width: usize, height: usize, at: (usize, usize), value: Vec3) -> Vec<Vec3> {
        let mut t = vec![Vec3::ZERO; width * height];
        t[at.1 * width + at.0] = value;
        t
    }

    /// The guided search finds exactly the cell the plain binary search finds (so samples are
    /// the same bits as without the guide), on tables with empty cells, flat runs, one cell
    /// holding nearly everything, an all-empty table, and draws on the buckets' very bounds.
    #[test]
    fn guided_search_is_the_binary_search() {
        let mut rng = SampleRng::new(11, 0, 0);
        let mut tables: Vec<Vec<f64>> = Vec::new();
        for n in [1usize, 2, 3, 7, 64, 1025] {
            for kind in 0..4 {
                let weights: Vec<f64> = (0..n)
                    .map(|i| {
                        let r = f64::from(rng.next_f32());
                        match kind {
                            0 => r,
                            1 if r < 0.6 => 0.0,
                            2 if i == n / 3 => 1e9,
                            3 => 0.0,
                            _ => r * 1e-3,
                        }
                    })
                    .collect();
                let mut cdf = vec![0.0];
                for w in weights {
                    cdf.push(cdf[cdf.len() - 1] + w);
                }
                tables.push(cdf);
            }
        }
        for (cdf, buckets) in tables.iter().flat_map(|t| {
            let n = t.len() - 1;
            [1, n.div_ceil(CELLS_PER_BUCKET), n, 3 * n].map(|b| (t, b))
        }) {
            let mut guide = Vec::new();
            push_guide(cdf, buckets, &mut guide);
            assert_eq!(guide.len(), buckets + 2);
            let total = cdf[cdf.len() - 1];
            let n = buckets;
            let mut draws: Vec<f64> = (0..2000)
                .map(|_| f64::from(rng.next_f32()) * total)
                .collect();
            // The neighbouring doubles of a non-negative `x` (0 has none below).
            let ulps = |x: f64| {
                let down = if x > 0.0 {
                    f64::from_bits(x.to_bits() - 1)
                } else {
                    x
                };
                [down, x, f64::from_bits(x.to_bits() + 1)]
            };
            for b in 0..=n {
                draws.extend(ulps(b as f64 * (total / n as f64)));
            }
            draws.extend(cdf.iter().copied());
            draws.extend(ulps(total));
            draws.extend([-1.0, f64::NAN]);
            for x in draws {
                assert_eq!(
                    count_at_or_below(cdf, &guide, x),
                    cdf.partition_point(|&c| c <= x),
                    "x = {x} in a table of {} cells, {n} buckets, total {total}",
                    cdf.len() - 1
                );
            }
        }
    }

    #[test]
    fn mean_luminance_weights_texels_by_solid_angle() {
        // A constant map: its luminance. Only the top row lit (a cap of polar angle π/h):
        // lum * (1 - cos(π/h)) * 2π / 4π.
        let c = Vec3::new(0.5, 1.0, 2.0);
        let lum = 0.2126 * 0.5 + 0.7152 + 0.0722 * 2.0;
        let flat = EnvironmentMap::from_texels(8, 4, vec![c; 32], 1.0, 0.0).unwrap();
        assert!((flat.mean_luminance() - lum).abs() < 1e-5 * lum);
        let mut texels = vec![Vec3::ZERO; 32];
        texels[..8].fill(c);
        let cap = EnvironmentMap::from_texels(8, 4, texels, 1.0, 0.0).unwrap();
        let expected = lum * (1.0 - (core::f32::consts::PI / 4.0).cos()) * 0.5;
        assert!((cap.mean_luminance() - expected).abs() < 1e-5 * expected);
    }

    #[test]
    fn convention_matches_mitsuba() {
        // u = atan2(x, -z)/2π, v = acos(y)/π: -Z is u = 0, +X is u = 1/4, +Z is u = 1/2,
        // -X is u = 3/4; the zenith is v = 0 and the horizon v = 1/2.
        let cases = [
            (Vec3::NEG_Z, 0.0, 0.5),
            (Vec3::X, 0.25, 0.5),
            (Vec3::Z, 0.5, 0.5),
            (Vec3::NEG_X, 0.75, 0.5),
            (Vec3::Y, 0.0, 0.0),
        ];
        for (d, u, v) in cases {
            let (uu, vv) = EnvironmentMap::direction_to_uv(d);
            // At the zenith u is undefined; only v is checked there.
            assert!((vv - v).abs() < 1e-6, "{d}: {uu} {vv}");
            if d != Vec3::Y {
                assert!((uu - u).abs() < 1e-6, "{d}: {uu} {vv}");
                assert!((EnvironmentMap::uv_to_direction(u, v) - d).length() < 1e-6);
            }
        }
    }

    #[test]
    fn bilinear_lookup_hits_texel_centres_and_wraps() {
        let (w, h) = (8, 4);
        let texels: Vec<Vec3> = (0..w * h).map(|k| Vec3::splat(k as f32)).collect();
        let map = EnvironmentMap::from_texels(w, h, texels, 2.0, 0.0).unwrap();
        // Centre of texel (column 3, row 1).
        let d = EnvironmentMap::uv_to_direction(3.5 / 8.0, 1.5 / 4.0);
        assert!((map.eval(d).x - 2.0 * 11.0).abs() < 1e-3);
        // Halfway between the last and first column of row 2: the mean of texels 23 and 16.
        let d = EnvironmentMap::uv_to_direction(0.0, 2.5 / 4.0);
        assert!((map.eval(d).x - 2.0 * 19.5).abs() < 1e-3, "{}", map.eval(d));
    }

    #[test]
    fn rotation_turns_the_map_about_y() {
        let (w, h) = (64, 32);
        let texels: Vec<Vec3> = (0..w * h)
            .map(|k| Vec3::new((k % w) as f32, (k / w) as f32, 1.0))
            .collect();
        let plain = EnvironmentMap::from_texels(w, h, texels.clone(), 1.0, 0.0).unwrap();
        let turned = EnvironmentMap::from_texels(w, h, texels, 1.0, 90.0).unwrap();
        let r = Mat3::from_rotation_y(90f32.to_radians());
        // A right-handed quarter turn about +Y takes -Z (u = 0) to -X.
        assert!((r * Vec3::NEG_Z - Vec3::NEG_X).length() < 1e-6);
        for d in [
            Vec3::new(0.3, 0.4, -0.866).normalize(),
            Vec3::new(-0.7, -0.2, 0.1).normalize(),
            Vec3::new(0.05, 0.9, 0.3).normalize(),
        ] {
            assert!((turned.eval(r * d) - plain.eval(d)).length() < 1e-3);
            assert!((turned.pdf(r * d) - plain.pdf(d)).abs() < 1e-4 * plain.pdf(d).max(1.0));
        }
        // Sampling the turned map gives the turned directions of the plain one.
        let a = plain.sample([0.3, 0.7]).unwrap();
        let b = turned.sample([0.3, 0.7]).unwrap();
        assert!((r * a.direction - b.direction).length() < 1e-5);
    }

    /// ∫ f dω over the sphere by the midpoint rule in (θ, φ).
    fn integrate(f: impl Fn(Vec3) -> f64, n_theta: usize, n_phi: usize) -> f64 {
        let mut sum = 0.0;
        let (dt, dp) = (
            std::f64::consts::PI / n_theta as f64,
            2.0 * std::f64::consts::PI / n_phi as f64,
        );
        for i in 0..n_theta {
            let theta = (i as f64 + 0.5) * dt;
            for j in 0..n_phi {
                let phi = (j as f64 + 0.5) * dp;
                let d = Vec3::new(
                    (theta.sin() * phi.cos()) as f32,
                    theta.cos() as f32,
                    (theta.sin() * phi.sin()) as f32,
                );
                sum += f(d) * theta.sin() * dt * dp;
            }
        }
        sum
    }

    fn test_map() -> EnvironmentMap {
        // A dim gradient sky with a bright 'sun' texel, like an outdoor HDRI at low resolution.
        let (w, h) = (32, 16);
        let mut texels: Vec<Vec3> = (0..w * h)
            .map(|k| {
                let row = (k / w) as f32;
                Vec3::new(0.2, 0.3, 0.5) * (1.0 - row / h as f32) + Vec3::splat(0.02)
            })
            .collect();
        texels[4 * w + 9] = Vec3::splat(500.0);
        EnvironmentMap::from_texels(w, h, texels, 1.0, 30.0).unwrap()
    }

    #[test]
    fn pdf_integrates_to_one() {
        let map = test_map();
        let total = integrate(|d| f64::from(map.pdf(d)), 512, 1024);
        assert!((total - 1.0).abs() < 2e-3, "∫ pdf = {total}");
        let black = EnvironmentMap::from_texels(4, 2, vec![Vec3::ZERO; 8], 1.0, 0.0).unwrap();
        assert!(black.sample([0.5, 0.5]).is_none());
        assert_eq!(black.pdf(Vec3::Y), 0.0);
    }

    /// The shared-`(u, v)` forms give what the separate calls give, bit for bit: the poles, a
    /// turned map and a black one included.
    #[test]
    fn radiance_and_pdf_is_eval_and_pdf() {
        let black = EnvironmentMap::from_texels(4, 2, vec![Vec3::ZERO; 8], 1.0, 0.0).unwrap();
        let mut rng = SampleRng::new(5, 0, 0);
        for map in [test_map(), black] {
            let mut dirs = vec![Vec3::Y, -Vec3::Y, Vec3::X, -Vec3::Z];
            for _ in 0..5000 {
                let [a, b] = rng.next_2d();
                dirs.push(EnvironmentMap::uv_to_direction(a, b));
            }
            for d in dirs {
                let (radiance, pdf) = map.radiance_and_pdf(d);
                assert_eq!(
                    radiance.to_array().map(f32::to_bits),
                    map.eval(d).to_array().map(f32::to_bits),
                    "{d}"
                );
                assert_eq!(pdf.to_bits(), map.pdf(d).to_bits(), "{d}");
            }
            for _ in 0..5000 {
                if let Some(s) = map.sample(rng.next_2d()) {
                    assert_eq!(s.pdf.to_bits(), map.pdf(s.direction).to_bits());
                    assert_eq!(s.radiance, map.eval(s.direction));
                }
            }
        }
    }

    #[test]
    fn sampling_matches_the_pdf_chi_square() {
        // Pearson's chi-square of the sample histogram over (cos θ, φ) bins against the
        // integral of the pdf over each bin (after Mitsuba 3's chi2 test); the bins' expected
        // counts come from quadrature of `pdf`, an independent path from `sample`.
        let map = test_map();
        let (nt, np) = (16usize, 32usize);
        let n = 200_000u64;
        let mut observed = vec![0f64; nt * np];
        let bin = |d: Vec3| {
            let ct = ((1.0 - d.y) * 0.5 * nt as f32).clamp(0.0, nt as f32 - 1.0) as usize;
            let phi = d.z.atan2(d.x).rem_euclid(2.0 * PI);
            let p = ((phi / (2.0 * PI)) * np as f32).min(np as f32 - 1.0) as usize;
            ct * np + p
        };
        let mut rng = SampleRng::new(5, 0, 0);
        for _ in 0..n {
            let s = map.sample(rng.next_2d()).unwrap();
            assert!((s.direction.length() - 1.0).abs() < 1e-4);
            assert!((s.pdf - map.pdf(s.direction)).abs() <= 1e-5 * s.pdf);
            observed[bin(s.direction)] += 1.0;
        }
        let mut expected = vec![0f64; nt * np];
        // Quadrature fine enough to resolve the 32x16 cells inside every bin.
        let (qt, qp) = (nt * 40, np * 40);
        for i in 0..qt {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / qt as f64;
            for j in 0..qp {
                let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / qp as f64;
                let s = (1.0 - z * z).sqrt();
                let d = Vec3::new((s * phi.cos()) as f32, z as f32, (s * phi.sin()) as f32);
                let area = 2.0 / qt as f64 * 2.0 * std::f64::consts::PI / qp as f64;
                expected[bin(d)] += f64::from(map.pdf(d)) * area * n as f64;
            }
        }
        // Pool bins expected to hold fewer than 5 samples (the usual rule).
        let (mut chi2, mut dof, mut pool_o, mut pool_e) = (0.0, 0.0, 0.0, 0.0);
        for (o, e) in observed.iter().zip(&expected) {
            if *e < 5.0 {
                pool_o += o;
                pool_e += e;
            } else {
                chi2 += (o - e) * (o - e) / e;
                dof += 1.0;
            }
        }
        if pool_e >= 5.0 {
            chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
            dof += 1.0;
        }
        let p = patina_testkit::chi2_survival(chi2, dof - 1.0);
        assert!(p > 0.01, "chi2 {chi2} over {dof} bins: p = {p}");
    }

    #[test]
    fn the_sun_gets_its_share_of_samples() {
        // Half the map's luminance-weighted solid angle sits in a 3x3 neighbourhood of the sun
        // texel, so far more than the 9/512 uniform share of samples must land there.
        let map = test_map();
        let sun = Mat3::from_rotation_y(30f32.to_radians())
            * EnvironmentMap::uv_to_direction(9.5 / 32.0, 4.5 / 16.0);
        let mut rng = SampleRng::new(1, 0, 0);
        let near = (0..10_000)
            .filter(|_| {
                let s = map.sample(rng.next_2d()).unwrap();
                s.direction.dot(sun) > (2.5 * PI / 16.0).cos()
            })
            .count();
        assert!(near > 9_000, "{near} of 10000 samples near the sun");
    }

    #[test]
    fn bad_maps_are_refused() {
        assert!(EnvironmentMap::from_texels(2, 2, vec![Vec3::ONE; 3], 1.0, 0.0).is_err());
        let mut t = vec![Vec3::ONE; 4];
        t[2] = Vec3::new(1.0, f32::NAN, 1.0);
        let e = EnvironmentMap::from_texels(2, 2, t, 1.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("texel (0, 1)"), "{e}");
        assert!(EnvironmentMap::from_texels(2, 2, vec![Vec3::ONE; 4], -1.0, 0.0).is_err());
        let negative =
            EnvironmentMap::from_texels(1, 1, vec![Vec3::new(-0.01, 1.0, 2.0)], 1.0, 0.0);
        assert_eq!(negative.unwrap().texel(0, 0), Vec3::new(0.0, 1.0, 2.0));
        assert!(EnvironmentMap::from_texels(2, 2, vec![Vec3::ONE; 4], 1.0, f32::INFINITY).is_err());
        let e = EnvironmentMap::load_exr(Path::new("/nonexistent/sky.exr"), 1.0, 0.0).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/sky.exr"), "{e}");
    }

    #[test]
    fn the_bundled_hdris_load_and_dwa_files_are_refused() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/hdri");
        for name in ["city", "sunset", "forest", "courtyard"] {
            let map = EnvironmentMap::load_exr(&dir.join(format!("{name}.exr")), 1.0, 0.0).unwrap();
            assert_eq!((map.width(), map.height()), (1024, 512), "{name}");
        }
        // Blender ships `city.exr` DWAB-compressed. A DWA file made here: the bundled PIZ map
        // with its header's compression byte set to DWAA (8 in the OpenEXR file layout; PIZ and
        // DWAA both store 32 scan lines per chunk, so the offset table still fits).
        let mut bytes = std::fs::read(dir.join("city.exr")).unwrap();
        let key = b"compression\0compression\0\x01\0\0\0";
        let at = bytes
            .windows(key.len())
            .position(|w| w == key)
            .expect("a compression attribute")
            + key.len();
        assert_eq!(bytes[at], 4, "the bundled map is PIZ-compressed");
        bytes[at] = 8;
        let dwa = std::env::temp_dir().join(format!("patina-dwa-{}.exr", std::process::id()));
        std::fs::write(&dwa, &bytes).unwrap();
        let e = EnvironmentMap::load_exr(&dwa, 1.0, 0.0).unwrap_err();
        std::fs::remove_file(&dwa).ok();
        assert!(
            e.to_string().contains("dwaa compression is not supported"),
            "{e}"
        );
    }

    #[test]
    fn one_bright_texel_integrates_to_its_closed_form() {
        // A bilinear 'tent' of one texel integrates, against cos θ about +Y, to
        // L Δφ · ½ Δθ sin 2θc · sinc²(Δθ) (the Fourier transform of a tent is sinc²).
        let (w, h) = (64, 32);
        let (col, row) = (20, 9);
        let l = 1000.0;
        let map = EnvironmentMap::from_texels(
            w,
            h,
            one_bright_texel(w, h, (col, row), Vec3::splat(l)),
            1.0,
            0.0,
        )
        .unwrap();
        let e = integrate(
            |d| f64::from(map.eval(d).x) * f64::from(d.y.max(0.0)),
            2048,
            4096,
        );
        let expected = closed_form_irradiance(w, h, row, f64::from(l));
        assert!((e / expected - 1.0).abs() < 2e-3, "{e} vs {expected}");
    }

    /// Irradiance on an upward-facing surface from one bright texel of radiance `l` in row `row`
    /// of a `w x h` map, bilinearly interpolated.
    fn closed_form_irradiance(w: usize, h: usize, row: usize, l: f64) -> f64 {
        let dtheta = std::f64::consts::PI / h as f64;
        let dphi = 2.0 * std::f64::consts::PI / w as f64;
        let theta_c = (row as f64 + 0.5) * dtheta;
        let sinc = |x: f64| x.sin() / x;
        l * dphi * 0.5 * dtheta * (2.0 * theta_c).sin() * sinc(dtheta).powi(2)
    }
}
