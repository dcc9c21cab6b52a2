//! Indexed triangle meshes, loaded from OBJ through `tobj`.
//!
//! OBJ faces may index positions, texture coordinates and normals separately; `tobj`'s
//! `single_index` option splits vertices where those differ, so one index addresses all three
//! (UV seams become duplicated vertices, which is what a texture-space bake needs). Polygons are
//! triangulated as fans. All groups (`o`/`g`) of a file are merged into one mesh.
//!
//! Validation: positions, normals and UVs must be finite, the mesh must have at least one
//! triangle. A file without normals gets smooth area-weighted vertex normals (the sum of the
//! unnormalised face normals around a vertex, Gouraud-style); a file without UVs has
//! `uvs == None`: [`Mesh::with_atlas`] (module [`super::atlas`]) generates a UV atlas for it,
//! which texture-space baking needs. A loaded mesh remembers its file ([`Mesh::source`]) so
//! that later errors can name it.
//!
//! `tobj` reports errors without positions, so the reader is wrapped in one that counts the
//! lines `tobj` has consumed: when it fails, the last consumed line is the offending one.

use std::cell::Cell;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

use glam::{Quat, Vec2, Vec3};

use crate::error::{vector, Error, Location, Result};

/// The largest absolute world-space coordinate a mesh vertex may have (metres in scene files).
///
/// The limit keeps `obvhs`'s BVH build finite. `obvhs` 0.4 turns its binary BVH into the wide
/// BVH8 with the dynamic-programming cost of Ylitie, Karras and Laine (HPG 2017), in `f32`: a
/// node's cost is its box's half area `(dx + dy) dz + dx dy` plus the cheapest combination of
/// its children's costs. When those sums overflow to infinity, no combination compares below
/// the infinite starting cost, the converter keeps its "no split" marker (255) as a child slot
/// and indexes its decision table with it (a debug assertion, or an index out of bounds in
/// `bvh2_to_cwbvh.rs` in release builds). Every node's box lies inside the root's, so every cost
/// is at most `(2N - 1) H`, with `N` triangles and `H` the root's half area, at most `3 (2L)^2`
/// for coordinates within `±L`. With `N < 2^32` (the index type) and `L = 1e12` that is below
/// `2^33 * 1.2e25 ≈ 1e35`, three orders of magnitude under `f32::MAX ≈ 3.4e38`. For scale: the
/// 2 m test quad overflows once scaled by 1e19 (half area 4e38); 1e12 m is about seven times the
/// Earth-Sun distance, far beyond any scene this renderer is for.
pub const MAX_COORDINATE: f32 = 1e12;

/// A triangle mesh with one index per corner for positions, normals and UVs.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<Vec3>,
    /// Texture coordinates (OBJ convention, v up), one per position, if the file had them.
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles as indices into the vertex arrays, counter-clockwise = front.
    pub triangles: Vec<[u32; 3]>,
    /// The file the mesh was loaded from (`None` for meshes built in code), for error messages.
    pub source: Option<PathBuf>,
}

/// A similarity transform applied to a mesh when placing it in a scene:
/// `p' = translate + rotate_y(scale * p)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Uniform scale (> 0).
    pub scale: f32,
    /// Rotation about +Y, degrees (counter-clockwise seen from above).
    pub rotate_y_degrees: f32,
    /// Translation.
    pub translate: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            scale: 1.0,
            rotate_y_degrees: 0.0,
            translate: Vec3::ZERO,
        }
    }
}

/// A `BufRead` that counts the newlines its user has consumed.
struct LineCountingReader<'a, R> {
    inner: R,
    lines: &'a Cell<usize>,
}

impl<R: BufRead> Read for LineCountingReader<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.lines
            .set(self.lines.get() + buf[..n].iter().filter(|&&b| b == b'\n').count());
        Ok(n)
    }
}

impl<R: BufRead> BufRead for LineCountingReader<'_, R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }

    fn consume(&mut self, amt: usize) {
        if let Ok(buf) = self.inner.fill_buf() {
            let amt = amt.min(buf.len());
            let newlines = buf[..amt].iter().filter(|&&b| b == b'\n').count();
            self.lines.set(self.lines.get() + newlines);
        }
        self.inner.consume(amt);
    }
}

impl Mesh {
    /// Loads an OBJ file (material libraries are ignored).
    pub fn load_obj(path: &Path) -> Result<Mesh> {
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Mesh::parse_obj(&bytes, path)
    }

    /// Parses OBJ text; `path` is used in error messages and kept as [`Mesh::source`].
    pub fn parse_obj(bytes: &[u8], path: &Path) -> Result<Mesh> {
        let options = tobj::LoadOptions {
            single_index: true,
            triangulate: true,
            ignore_points: true,
            ignore_lines: true,
        };
        let lines = Cell::new(0usize);
        let total_lines = bytes.iter().filter(|&&b| b == b'\n').count()
            + usize::from(!bytes.is_empty() && !bytes.ends_with(b"\n"));
        let mut reader = LineCountingReader {
            inner: bytes,
            lines: &lines,
        };
        // Material libraries would be read relative to the working directory; we never use them.
        let result = tobj::load_obj_buf(&mut reader, &options, |_| {
            Err(tobj::LoadError::OpenFileFailed)
        });
        let (models, _materials) = result.map_err(|e| {
            // `tobj` checks face indices when it finishes an object, not on the face's line.
            let found_at_end = matches!(
                e,
                tobj::LoadError::FaceVertexOutOfBounds
                    | tobj::LoadError::FaceTexCoordOutOfBounds
                    | tobj::LoadError::FaceNormalOutOfBounds
                    | tobj::LoadError::FaceColorOutOfBounds
                    | tobj::LoadError::InvalidPolygon
            );
            // Other errors are found while reading a line, which is then fully consumed: its
            // newline counted, unless it is a last line without one.
            let consumed = lines.get();
            let line = if found_at_end {
                None
            } else if consumed < total_lines {
                Some(consumed + usize::from(!bytes.ends_with(b"\n") && consumed + 1 == total_lines))
            } else {
                Some(consumed.max(1))
            };
            let line = line.map(|l| l.clamp(1, total_lines.max(1)));
            let hint = if found_at_end {
                " (in some face; indices are 1-based)"
            } else {
                ""
            };
            Error::Mesh {
                location: Location {
                    path: path.to_path_buf(),
                    line,
                    column: None,
                },
                message: format!("OBJ: {e}{hint}"),
            }
        })?;
        let mut mesh = Mesh::from_tobj(&models, path)?;
        mesh.source = Some(path.to_path_buf());
        Ok(mesh)
    }

    fn from_tobj(models: &[tobj::Model], path: &Path) -> Result<Mesh> {
        let bad = |message: String| Error::Mesh {
            location: Location::file(path),
            message,
        };
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        let mut uvs = Vec::new();
        let mut triangles = Vec::new();
        let mut all_have_normals = true;
        let mut all_have_uvs = true;
        for model in models {
            let m = &model.mesh;
            let n = m.positions.len() / 3;
            if m.indices.is_empty() {
                continue;
            }
            let has_normals = m.normals.len() == 3 * n;
            let has_uvs = m.texcoords.len() == 2 * n;
            all_have_normals &= has_normals;
            all_have_uvs &= has_uvs;
            let base = u32::try_from(positions.len())
                .map_err(|_| bad("more than 2^32 vertices".into()))?;
            for i in 0..n {
                let p = Vec3::new(
                    m.positions[3 * i],
                    m.positions[3 * i + 1],
                    m.positions[3 * i + 2],
                );
                if !p.is_finite() {
                    return Err(bad(format!(
                        "vertex {} of object `{}` is not finite: {p}",
                        i + 1,
                        model.name
                    )));
                }
                positions.push(p);
                if has_normals {
                    normals.push(Vec3::new(
                        m.normals[3 * i],
                        m.normals[3 * i + 1],
                        m.normals[3 * i + 2],
                    ));
                }
                if has_uvs {
                    uvs.push(Vec2::new(m.texcoords[2 * i], m.texcoords[2 * i + 1]));
                }
            }
            for tri in m.indices.chunks_exact(3) {
                if tri.iter().any(|&i| i as usize >= n) {
                    return Err(bad(format!(
                        "a face of object `{}` indexes past the vertex list",
                        model.name
                    )));
                }
                triangles.push([base + tri[0], base + tri[1], base + tri[2]]);
            }
        }
        if triangles.is_empty() {
            return Err(bad("no triangles".into()));
        }
        let normals = if all_have_normals {
            Some(normals)
        } else {
            None
        };
        let uvs = if all_have_uvs { Some(uvs) } else { None };
        Mesh::new(positions, normals, uvs, triangles).map_err(|e| match e {
            Error::InvalidArgument { message, .. } => bad(message),
            other => other,
        })
    }

    /// Builds a mesh from arrays, validating them. Missing normals are computed (smooth,
    /// area-weighted); given normals are normalised, and zero ones replaced by computed ones.
    pub fn new(
        positions: Vec<Vec3>,
        normals: Option<Vec<Vec3>>,
        uvs: Option<Vec<Vec2>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Mesh> {
        let n = positions.len();
        if triangles.is_empty() {
            return Err(Error::invalid("triangles", "no triangles"));
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(
                "positions",
                format!("vertex {i} is not finite: {}", positions[i]),
            ));
        }
        if let Some((t, tri)) = triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
        {
            return Err(Error::invalid(
                "triangles",
                format!("triangle {t} {tri:?} indexes past {n} vertices"),
            ));
        }
        if let Some(uv) = &uvs {
            if uv.len() != n {
                return Err(Error::invalid(
                    "uvs",
                    format!("{} UVs for {n} vertices", uv.len()),
                ));
            }
            if let Some(i) = uv.iter().position(|t| !t.is_finite()) {
                return Err(Error::invalid(
                    "uvs",
                    format!("UV {i} is not finite: {}", uv[i]),
                ));
            }
        }
        let smooth = smooth_normals(&positions, &triangles);
        let normals = match normals {
            Some(given) => {
                if given.len() != n {
                    return Err(Error::invalid(
                        "normals",
                        format!("{} normals for {n} vertices", given.len()),
                    ));
                }
                if let Some(i) = given.iter().position(|v| !v.is_finite()) {
                    return Err(Error::invalid(
                        "normals",
                        format!("normal {i} is not finite: {}", given[i]),
                    ));
                }
                given
                    .iter()
                    .zip(&smooth)
                    .map(|(g, s)| g.try_normalize().unwrap_or(*s))
                    .collect()
            }
            None => smooth,
        };
        Ok(Mesh {
            positions,
            normals,
            uvs,
            triangles,
            source: None,
        })
    }

    /// The mesh transformed by `t` (normals rotated; uniform scale keeps them unit).
    #[must_use]
    pub fn transformed(mut self, t: &Transform) -> Mesh {
        let q = Quat::from_rotation_y(t.rotate_y_degrees.to_radians());
        for p in &mut self.positions {
            *p = t.translate + q * (*p * t.scale);
        }
        for n in &mut self.normals {
            *n = (q * *n).normalize_or(*n);
        }
        self
    }

    /// The mesh transformed by `t`, checked: errors (with the offending vertex or value) if the
    /// transform is not finite, if a placed vertex lies beyond [`MAX_COORDINATE`] of the origin
    /// (the BVH build would overflow), or if no triangle keeps a non-zero area (a scale so small
    /// the mesh collapses, which no ray could hit).
    pub fn try_transformed(self, t: &Transform) -> Result<Mesh> {
        if !(t.scale.is_finite() && t.scale > 0.0) {
            return Err(Error::invalid(
                "scale",
                format!(
                    "must be a finite number > 0, got {}",
                    crate::error::number(t.scale)
                ),
            ));
        }
        if !(t.rotate_y_degrees.is_finite() && t.translate.is_finite()) {
            return Err(Error::invalid(
                "transform",
                format!(
                    "rotate_y and translate must be finite, got {} and {}",
                    t.rotate_y_degrees, t.translate
                ),
            ));
        }
        let placed = self.transformed(t);
        placed.check_world_extent()?;
        Ok(placed)
    }

    /// Checks that a world-space mesh can go into the BVH: every vertex within
    /// [`MAX_COORDINATE`] of the origin on each axis, and at least one triangle of non-zero area.
    pub fn check_world_extent(&self) -> Result<()> {
        if let Some((i, p)) = self
            .positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite() || p.abs().max_element() > MAX_COORDINATE)
        {
            return Err(Error::invalid(
                "positions",
                format!(
                    "vertex {} is at {}, beyond the {MAX_COORDINATE:e} m limit on world \
                     coordinates",
                    i + 1,
                    vector(*p)
                ),
            ));
        }
        let has_area = (0..self.triangles.len()).any(|i| {
            let [a, b, c] = self.triangle_positions(i);
            (b - a).cross(c - a).length_squared() > 0.0
        });
        if !has_area {
            return Err(Error::invalid(
                "triangles",
                "every triangle has zero area (the mesh is degenerate or scaled to nothing)",
            ));
        }
        Ok(())
    }

    /// The three corner positions of triangle `i`.
    #[inline]
    #[must_use]
    pub fn triangle_positions(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[i];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// Writes the mesh as OBJ (`v`, `vt` when it has UVs, `vn`, `f v/vt/vn`, 1-based),
    /// atomically ([`crate::files::write_atomically`]).
    pub fn write_obj(&self, path: &Path) -> Result<()> {
        use std::fmt::Write as _;
        let mut text = String::new();
        let _ = writeln!(text, "# written by patina");
        for p in &self.positions {
            let _ = writeln!(text, "v {} {} {}", p.x, p.y, p.z);
        }
        if let Some(uvs) = &self.uvs {
            for t in uvs {
                let _ = writeln!(text, "vt {} {}", t.x, t.y);
            }
        }
        for n in &self.normals {
            let _ = writeln!(text, "vn {} {} {}", n.x, n.y, n.z);
        }
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| i + 1);
            let _ = if self.uvs.is_some() {
                writeln!(text, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")
            } else {
                writeln!(text, "f {a}//{a} {b}//{b} {c}//{c}")
            };
        }
        crate::files::write_atomically(path, |tmp| {
            std::fs::write(tmp, &text).map_err(|source| Error::Write {
                path: path.to_path_buf(),
                source,
            })
        })
    }

    /// Axis-aligned bounds `(min, max)`.
    #[must_use]
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
    }
}

/// Area-weighted vertex normals; a vertex of only degenerate faces gets +Y.
fn smooth_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut acc = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        // The cross product's length is twice the area: area weighting for free.
        let n = (b - a).cross(c - a);
        for &i in t {
            acc[i as usize] += n;
        }
    }
    acc.into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUAD: &str = "\
v 0 0 0
v 1 0 0
v 1 0 -1
v 0 0 -1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
f 1/1 2/2 3/3 4/4
";

    #[test]
    fn a_quad_becomes_two_triangles_with_upward_smooth_normals() {
        let m = Mesh::parse_obj(QUAD.as_bytes(), Path::new("quad.obj")).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.positions.len(), 4);
        // Counter-clockwise seen from +Y: the normal is +Y.
        for n in &m.normals {
            assert!((*n - Vec3::Y).length() < 1e-6, "{n}");
        }
        let uvs = m.uvs.as_ref().unwrap();
        assert_eq!(uvs.len(), 4);
    }

    #[test]
    fn bad_numbers_report_their_line() {
        let text = "v 0 0 0\nv 1 0 0\nv 1 zero 0\nf 1 2 3\n";
        let e = Mesh::parse_obj(text.as_bytes(), Path::new("bad.obj")).unwrap_err();
        let loc = e.location().unwrap();
        assert_eq!(loc.line, Some(3), "{e}");
        assert!(e.to_string().contains("bad.obj:3"), "{e}");
    }

    #[test]
    fn empty_and_non_finite_meshes_are_errors() {
        assert!(Mesh::parse_obj(b"", Path::new("e.obj")).is_err());
        assert!(Mesh::parse_obj(b"v 0 0 0\n", Path::new("e.obj")).is_err());
        let nan = "v 0 0 0\nv 1 0 0\nv nan 0 1\nf 1 2 3\n";
        assert!(Mesh::parse_obj(nan.as_bytes(), Path::new("n.obj")).is_err());
        let oob = "v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 9\n";
        assert!(Mesh::parse_obj(oob.as_bytes(), Path::new("o.obj")).is_err());
    }

    #[test]
    fn written_obj_reads_back_with_the_same_attributes() {
        let m = Mesh::parse_obj(QUAD.as_bytes(), Path::new("quad.obj")).unwrap();
        let dir = std::env::temp_dir().join(format!("patina-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("quad_out.obj");
        m.write_obj(&path).unwrap();
        let back = Mesh::load_obj(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back.source.as_deref(), Some(path.as_path()));
        assert_eq!(back.triangles, m.triangles);
        assert_eq!(back.positions, m.positions);
        assert_eq!(back.normals, m.normals);
        assert_eq!(back.uvs, m.uvs);
    }

    #[test]
    fn placements_beyond_the_coordinate_limit_or_collapsed_are_errors() {
        let quad = || Mesh::parse_obj(QUAD.as_bytes(), Path::new("quad.obj")).unwrap();
        let scaled = |s: f32| Transform {
            scale: s,
            ..Transform::default()
        };
        // The quad's corners are 1 m from the origin: scale = limit is the largest allowed.
        assert!(quad().try_transformed(&scaled(MAX_COORDINATE)).is_ok());
        for s in [1e13, 1e20, 1e30, f32::MAX] {
            let e = quad().try_transformed(&scaled(s)).unwrap_err();
            assert!(e.to_string().contains("beyond"), "{s}: {e}");
        }
        let far = Transform {
            translate: Vec3::new(0.0, 2e12, 0.0),
            ..Transform::default()
        };
        assert!(quad().try_transformed(&far).is_err());
        // 1e-30 squares to 1e-60, which underflows f32: every triangle collapses to zero area.
        let e = quad().try_transformed(&scaled(1e-30)).unwrap_err();
        assert!(e.to_string().contains("zero area"), "{e}");
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(quad().try_transformed(&scaled(bad)).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_bvh_over_geometry_at_the_coordinate_limit_builds_and_is_hit() {
        // Two quads scaled and placed so that together they span the whole allowed range in x
        // and z (-1e12 to 1e12). The build must not overflow, and a ray straight down onto one
        // quad must hit it at the height difference.
        let quad = Mesh::parse_obj(QUAD.as_bytes(), Path::new("quad.obj")).unwrap();
        let half = MAX_COORDINATE * 0.5;
        let place = |c: f32| Transform {
            scale: half,
            rotate_y_degrees: 0.0,
            translate: Vec3::new(c, c, c),
        };
        let a = quad.clone().try_transformed(&place(half)).unwrap();
        let b = quad.try_transformed(&place(-half)).unwrap();
        let tris: Vec<[Vec3; 3]> = [&a, &b]
            .iter()
            .flat_map(|m| (0..m.triangles.len()).map(|i| m.triangle_positions(i)))
            .collect();
        let bvh = crate::geometry::TriangleBvh::build(&tris);
        assert_eq!(bvh.len(), 4);
        // Quad `a` covers x, z in [0, 1e12] at y = half: shoot down at it from y = 1e12 (away
        // from its diagonal, so the hit is inside one triangle).
        let ray = crate::geometry::Ray {
            origin: Vec3::new(half * 1.5, MAX_COORDINATE, half * 0.3),
            direction: -Vec3::Y,
        };
        let hit = bvh.intersect(&ray, f32::INFINITY).expect("the quad is hit");
        assert!((hit.t - half).abs() <= half * 1e-6, "t = {}", hit.t);
    }

    #[test]
    fn transform_scales_rotates_then_translates() {
        let m = Mesh::parse_obj(QUAD.as_bytes(), Path::new("quad.obj")).unwrap();
        let t = Transform {
            scale: 2.0,
            rotate_y_degrees: 90.0,
            translate: Vec3::new(0.0, 1.0, 0.0),
        };
        let m = m.transformed(&t);
        // (1, 0, 0) * 2 -> rotated 90° about Y -> (0, 0, -2), then up 1.
        assert!(
            (m.positions[1] - Vec3::new(0.0, 1.0, -2.0)).length() < 1e-5,
            "{}",
            m.positions[1]
        );
        assert!((m.normals[0] - Vec3::Y).length() < 1e-6);
    }
}
