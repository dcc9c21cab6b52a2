//! A minimal binary glTF 2.0 (`.glb`) writer: triangle meshes with normals and UVs, one
//! metallic-roughness material per (mesh, variant) with PNG textures, optionally its dielectric
//! reflectance through `KHR_materials_ior` and `KHR_materials_specular`, optionally a thin film
//! through `KHR_materials_iridescence`, and `KHR_materials_variants` when there is more than one variant. `extensionsUsed` lists exactly
//! the extensions the file uses.
//!
//! Layout (glTF 2.0 specification, "Binary glTF Layout"): a 12-byte header (`glTF`, version 2,
//! total length), a JSON chunk padded with spaces to 4 bytes, and a BIN chunk padded with
//! zeros. Every buffer view starts on a 4-byte boundary.

use std::io::Write;
use std::path::Path;

use serde_json::{json, Value};

/// One mesh to write, in glTF conventions: metres, +Y up, UV origin at the top left.
#[derive(Clone, Debug)]
pub struct GlbMesh {
    /// Node and mesh name.
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates (glTF convention: v down).
    pub uvs: Vec<[f32; 2]>,
    /// Triangles, counter-clockwise front faces.
    pub triangles: Vec<[u32; 3]>,
    /// One material per variant, in variant order.
    pub materials: Vec<GlbMaterial>,
}

/// A textured metallic-roughness material.
#[derive(Clone, Debug)]
pub struct GlbMaterial {
    /// Material name.
    pub name: String,
    /// `baseColorTexture`: an sRGB-encoded PNG.
    pub base_color_png: Vec<u8>,
    /// `metallicRoughnessTexture`: a linear PNG, roughness in green, metallic in blue.
    pub metallic_roughness_png: Vec<u8>,
    /// The dielectric reflectance, or `None` for the core model's fixed `ior = 1.5`.
    pub specular: Option<GlbSpecular>,
    /// The thin film, or `None` for none (no `KHR_materials_iridescence` on the material).
    pub iridescence: Option<GlbIridescence>,
}

/// A material's thin film as `KHR_materials_iridescence`, `iridescenceFactor` 1: one linear PNG
/// is both the `iridescenceTexture` (red: the film's weight) and the
/// `iridescenceThicknessTexture` (green: the thickness between the minimum and the maximum).
#[derive(Clone, Debug)]
pub struct GlbIridescence {
    /// `iridescenceIor` (at least 1).
    pub ior: f32,
    /// `iridescenceThicknessMinimum`, nm (at least 0).
    pub thickness_min_nm: f32,
    /// `iridescenceThicknessMaximum`, nm (at least 0).
    pub thickness_max_nm: f32,
    /// The linear PNG, weight in red, thickness in green.
    pub texture_png: Vec<u8>,
}

/// A material's dielectric reflectance at normal incidence, `((ior - 1) / (ior + 1))² ×
/// specularColor` (`specularFactor` and `specularColorFactor` left at their default 1).
#[derive(Clone, Debug)]
pub struct GlbSpecular {
    /// `KHR_materials_ior`'s `ior` (at least 1).
    pub ior: f32,
    /// `KHR_materials_specular`'s `specularColorTexture`: an sRGB-encoded PNG.
    pub specular_color_png: Vec<u8>,
}

/// Accumulates the BIN chunk and its buffer views.
struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
}

impl Bin {
    fn push(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
        let mut view = json!({
            "buffer": 0,
            "byteOffset": self.data.len(),
            "byteLength": bytes.len(),
        });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }
}

fn f32_bytes<const N: usize>(v: &[[f32; N]]) -> Vec<u8> {
    v.iter()
        .flat_map(|a| a.iter().flat_map(|x| x.to_le_bytes()))
        .collect()
}

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;

/// The `.glb` bytes for `meshes` with `variants` (one material per variant per mesh; names
/// shown by viewers that switch variants). Errors when a mesh is empty, its attribute arrays
/// differ in length, an index is out of range, or a mesh's material count is not the variant
/// count, or an `ior` or `iridescenceIor` is below 1 or not finite, or a film thickness bound is
/// negative or not finite.
pub fn glb_bytes(meshes: &[GlbMesh], variants: &[String]) -> Result<Vec<u8>, String> {
    if variants.is_empty() {
        return Err("at least one variant (age) is needed".into());
    }
    let mut bin = Bin {
        data: Vec::new(),
        views: Vec::new(),
    };
    let (mut accessors, mut materials, mut textures, mut images) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut gl_meshes, mut nodes) = (Vec::new(), Vec::new());
    let mut uses_specular = false;
    let mut uses_iridescence = false;
    for (mi, m) in meshes.iter().enumerate() {
        let n = m.positions.len();
        if n == 0 || m.triangles.is_empty() {
            return Err(format!("mesh `{}` is empty", m.name));
        }
        if m.normals.len() != n || m.uvs.len() != n {
            return Err(format!(
                "mesh `{}`: {n} positions, {} normals, {} uvs",
                m.name,
                m.normals.len(),
                m.uvs.len()
            ));
        }
        if let Some(t) = m
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= n))
        {
            return Err(format!(
                "mesh `{}`: triangle {t:?} indexes past {n}",
                m.name
            ));
        }
        if m.materials.len() != variants.len() {
            return Err(format!(
                "mesh `{}` has {} materials for {} variants",
                m.name,
                m.materials.len(),
                variants.len()
            ));
        }
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &m.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let pos_view = bin.push(&f32_bytes(&m.positions), Some(ARRAY_BUFFER));
        let nrm_view = bin.push(&f32_bytes(&m.normals), Some(ARRAY_BUFFER));
        let uv_view = bin.push(&f32_bytes(&m.uvs), Some(ARRAY_BUFFER));
        let idx: Vec<u8> = m
            .triangles
            .iter()
            .flat_map(|t| t.iter().flat_map(|i| i.to_le_bytes()))
            .collect();
        let idx_view = bin.push(&idx, Some(ELEMENT_ARRAY_BUFFER));
        let base = accessors.len();
        accessors.push(
            json!({"bufferView": pos_view, "componentType": FLOAT, "count": n,
            "type": "VEC3", "min": lo, "max": hi}),
        );
        accessors.push(
            json!({"bufferView": nrm_view, "componentType": FLOAT, "count": n,
            "type": "VEC3"}),
        );
        accessors.push(
            json!({"bufferView": uv_view, "componentType": FLOAT, "count": n,
            "type": "VEC2"}),
        );
        accessors.push(
            json!({"bufferView": idx_view, "componentType": UNSIGNED_INT,
            "count": m.triangles.len() * 3, "type": "SCALAR"}),
        );
        let mut mappings = Vec::new();
        let first_material = materials.len();
        for (vi, mat) in m.materials.iter().enumerate() {
            let mut tex = |png: &[u8]| {
                let view = bin.push(png, None);
                images.push(json!({"bufferView": view, "mimeType": "image/png"}));
                textures.push(json!({"sampler": 0, "source": images.len() - 1}));
                textures.len() - 1
            };
            let base_tex = tex(&mat.base_color_png);
            let mr_tex = tex(&mat.metallic_roughness_png);
            let specular = match &mat.specular {
                Some(s) if !(s.ior.is_finite() && s.ior >= 1.0) => {
                    return Err(format!(
                        "material `{}`: ior {} (KHR_materials_ior needs >= 1)",
                        mat.name, s.ior
                    ));
                }
                Some(s) => Some((s.ior, tex(&s.specular_color_png))),
                None => None,
            };
            let iridescence = match &mat.iridescence {
                Some(f)
                    if !(f.ior.is_finite()
                        && f.ior >= 1.0
                        && [f.thickness_min_nm, f.thickness_max_nm]
                            .iter()
                            .all(|t| t.is_finite() && *t >= 0.0)) =>
                {
                    return Err(format!(
                        "material `{}`: iridescenceIor {} (needs >= 1), thickness {}-{} nm \
                         (needs >= 0)",
                        mat.name, f.ior, f.thickness_min_nm, f.thickness_max_nm
                    ));
                }
                Some(f) => Some((f, tex(&f.texture_png))),
                None => None,
            };
            materials.push(json!({
                "name": mat.name,
                "pbrMetallicRoughness": {
                    "baseColorTexture": {"index": base_tex},
                    "metallicRoughnessTexture": {"index": mr_tex},
                    "metallicFactor": 1.0,
                    "roughnessFactor": 1.0
                }
            }));
            if let Some((ior, spec_tex)) = specular {
                uses_specular = true;
                let last = materials.len() - 1;
                materials[last]["extensions"] = json!({
                    "KHR_materials_ior": {"ior": ior},
                    "KHR_materials_specular": {"specularColorTexture": {"index": spec_tex}}
                });
            }
            if let Some((f, film_tex)) = iridescence {
                uses_iridescence = true;
                let last = materials.len() - 1;
                let ext = json!({
                    "iridescenceFactor": 1.0,
                    "iridescenceTexture": {"index": film_tex},
                    "iridescenceIor": f.ior,
                    "iridescenceThicknessMinimum": f.thickness_min_nm,
                    "iridescenceThicknessMaximum": f.thickness_max_nm,
                    "iridescenceThicknessTexture": {"index": film_tex}
                });
                let extensions = &mut materials[last]["extensions"];
                if extensions.is_null() {
                    *extensions = json!({});
                }
                extensions["KHR_materials_iridescence"] = ext;
            }
            mappings.push(json!({"material": materials.len() - 1, "variants": [vi]}));
        }
        let mut primitive = json!({
            "attributes": {"POSITION": base, "NORMAL": base + 1, "TEXCOORD_0": base + 2},
            "indices": base + 3,
            "material": first_material,
            "mode": 4
        });
        if variants.len() > 1 {
            primitive["extensions"] = json!({"KHR_materials_variants": {"mappings": mappings}});
        }
        gl_meshes.push(json!({"name": m.name, "primitives": [primitive]}));
        nodes.push(json!({"name": m.name, "mesh": mi}));
    }
    while bin.data.len() % 4 != 0 {
        bin.data.push(0);
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("patina-gltf ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": (0..meshes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": gl_meshes,
        "materials": materials,
        "textures": textures,
        "images": images,
        // Linear filtering with mipmaps (viewers build them), repeat wrap: the glTF defaults
        // made explicit.
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
        "accessors": accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.data.len()}],
    });
    let mut used = Vec::new();
    if uses_specular {
        used.extend(["KHR_materials_ior", "KHR_materials_specular"]);
    }
    if uses_iridescence {
        used.push("KHR_materials_iridescence");
    }
    if variants.len() > 1 {
        used.push("KHR_materials_variants");
    }
    if !used.is_empty() {
        doc["extensionsUsed"] = json!(used);
    }
    if variants.len() > 1 {
        doc["extensions"] = json!({"KHR_materials_variants": {
            "variants": variants.iter().map(|v| json!({"name": v})).collect::<Vec<_>>()
        }});
    }
    let mut text = serde_json::to_vec(&doc).map_err(|e| e.to_string())?;
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    let total = 12 + 8 + text.len() + 8 + bin.data.len();
    let total =
        u32::try_from(total).map_err(|_| format!("{total} bytes exceed the 4 GiB glb limit"))?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    out.extend_from_slice(&(bin.data.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin.data);
    Ok(out)
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename, so readers
/// never see half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("the output path has no file name"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
