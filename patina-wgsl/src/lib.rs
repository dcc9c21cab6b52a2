//! # patina-wgsl
//!
//! The layered patina BSDF of [`patina_core`] for GPU renderers: the Kubelka-Munk layer and its
//! composition, [`LayeredMaterial::at`] and the layered BSDF's `eval`, `pdf` and `sample` for
//! all four [`SpecularCoupling`]s, with the bottom layer's thin film where the material has one
//! ([`LayeredMaterial::with_thin_film`]), in RGB, as WGSL source a host includes (or imports as
//! naga_oil modules, [`MODULES`]); and [`MaterialBuffers`],
//! which packs [`LayeredMaterial`]s into the bytes the shader reads.
//!
//! # Including the WGSL
//!
//! [`LIBRARY`] is the whole library (no bindings, no entry points). It calls one function the
//! host defines, `fn patina_table(i: u32) -> f32`, which reads entry `i` of the albedo table
//! buffer. [`BINDINGS`] is a ready-made one (a `storage, read` buffer of `f32` at
//! `@group(0) @binding(0)`); a host that wants other binding numbers writes those four lines
//! itself. The host then declares its material buffer (`array<PatinaMaterial>`, storage or
//! uniform) and calls, per shading point:
//!
//! ```wgsl
//! let bsdf = patina_at(materials[id], thickness);   // thickness: vec4<f32>, µm, bottom first
//! let f = patina_eval(bsdf, wo, wi);                // local frame, +z the normal
//! let p = patina_pdf(bsdf, wo, wi);
//! let s = patina_sample(bsdf, wo, u_lobe, u2);      // s.ok, s.wi, s.f, s.pdf, s.weight
//! ```
//!
//! The per-texel thickness is a `vec4<f32>`: component `i` is the thickness in µm of layer `i`,
//! bottom first (an `Rgba32Float` texture or a storage buffer of `vec4<f32>`; [`thickness_texel`]
//! builds one from a slice). Unused components are ignored; NaN, negative or infinite values count
//! as 0, as on the CPU.
//!
//! # Memory layout
//!
//! `PatinaMaterial` is [`MATERIAL_SIZE`] = 560 bytes (array stride 560), valid in the storage and
//! the uniform address space; the offsets of every field are written next to it in
//! [`TYPES`] (`wgsl/types.wgsl`), following WGSL's layout rules (scalars align 4; `vec3<f32>`
//! is 12 bytes aligned to 16, `vec4<f32>` 16 aligned 16; structs align 16 and round their size
//! up to it; each `vec3` is followed by a 4-byte scalar so there is no hidden padding). The
//! albedo tables are a separate `array<f32>`, [`TABLES_PER_MATERIAL`] = 1888 entries per
//! material (32 nodes per table: per layer its albedo tables, the exit-weighted tables under
//! every layer above it and their cosine means; for a metal, channel-mean and RGB tables,
//! exit-weighted RGB tables and their means; offsets in [`TYPES`]), whose start index the
//! material carries in `table_base`.
//!
//! A material with a thin film ([`LayeredMaterial::with_thin_film`]) has [`FILM_TABLE_SIZE`] =
//! 1647 more entries right after those: its film's RGB tint at 61 thicknesses (0, 5, ...,
//! 300 nm) × 9 cosines (0, 1/8, ..., 1), node `(i, j)` channel `c` at `film_base + 27 i + 3 j +
//! c`. Two fields that were padding say so, so the material stays 560 bytes and no other field
//! moves: `film_base` (`u32` at byte 28 of `PatinaMaterial`, the tint table's start index) and
//! `metal.film` (`u32` at byte 508, i.e. 28 of `PatinaMetal`: 1 with a film, else 0). A
//! material without a film adds nothing to the table buffer, and its two fields are 0.
//!
//! # naga_oil and Bevy
//!
//! Each WGSL file is also a naga_oil module: it starts with `#define_import_path patina::<name>`
//! and `#import`s what it uses from the others ([`MODULES`], in dependency order, has each
//! source with its import path). A naga_oil host (Bevy's shader composer) registers them with
//! `Composer::add_composable_module` and writes `#import patina::bsdf::{patina_at,
//! patina_eval}` in its shader; `patina::bindings` is the default table binding, and a host
//! with its own registers a module of that path defining `patina_table` instead. naga and wgpu
//! do not know the directives, so the plain-WGSL constants ([`LIBRARY`], [`TYPES`], ...) are
//! the same files with the directive lines blanked (kept as empty lines, so line numbers in
//! naga's messages are the files'), done at compile time by a `const fn`. No struct member
//! ends in a digit: naga's WGSL writer, which naga_oil runs on imported modules, renames such
//! members (`k2` to `k2_`), and importers would not find them.
//!
//! ```
//! use patina_core::bsdf::SpecularCoupling;
//! use patina_core::materials::{copper_under, Mineral};
//! use patina_wgsl::{MaterialBuffers, LIBRARY, BINDINGS};
//!
//! let mat = copper_under(&[Mineral::Cuprite, Mineral::Brochantite], SpecularCoupling::Physical)
//!     .unwrap();
//! let mut buffers = MaterialBuffers::new();
//! let id = buffers.push(&mat).unwrap(); // index into array<PatinaMaterial>
//! assert_eq!(id, 0);
//! assert_eq!(buffers.material_bytes().len(), patina_wgsl::MATERIAL_SIZE);
//! assert_eq!(buffers.table_bytes().len(), 4 * patina_wgsl::TABLES_PER_MATERIAL);
//! // Shader source: the library, the default table binding, then the host's own code.
//! let source = format!("{LIBRARY}\n{BINDINGS}\n// host code here");
//! assert!(source.contains("fn patina_eval("));
//! assert!(!LIBRARY.lines().any(|l| l.starts_with("#import")));
//! // naga_oil hosts: the same code as modules.
//! assert_eq!(patina_wgsl::MODULES[4].import_path, "patina::bsdf");
//! assert!(patina_wgsl::MODULES[4].source.contains("#import patina::bindings::patina_table"));
//! ```
//!
//! # Accuracy
//!
//! The port follows patina-core operation by operation (the same Kubelka-Munk kernel, including
//! its exponential; the same order of sums), so GPU results differ from the CPU's only by
//! rounding: a test compares 10⁵ random `eval`, `pdf` and `sample` calls on a Vulkan device
//! (Mesa's lavapipe in CI) with a relative tolerance of 1e-4, widened only where the f32
//! reference itself is ill-conditioned (the peak of a GGX lobe with α = 0.02); the largest
//! relative difference of the well-conditioned values is 4.5e-5 (5e-6 where a thin film is
//! present). The remaining differences come
//! from fused multiply-adds the GPU compiler may form, and from the built-in `sin`, `cos` and
//! `pow`, whose accuracy WGSL leaves to the implementation. Two deliberate departures, both below f32 resolution of the result: layer
//! thicknesses below 1e-30 µm count as 0, and `pow(0, y)` in the Phong sampler is taken as its
//! limit 0.

#![warn(missing_docs)]

use core::fmt;

use patina_core::bsdf::export::{FresnelParams, LobeParams, SubstrateParams, ALBEDO_TABLE_SIZE};
use patina_core::bsdf::{LayeredMaterial, SpecularCoupling, MAX_LAYERS};
use patina_core::optics::film_table::{self, FilmTable};
use patina_core::spectrum::Spectrum;

/// Walks `src`, blanking naga_oil directive lines: a line whose first non-blank character is
/// `#`, through the `}` that closes a multi-line `#import` list. Line breaks always stay, so
/// line numbers in naga's messages are the files' own. Writes the kept bytes to `out` when
/// `write`, and returns how many there are. WGSL has no other use for `#`.
const fn strip_directives(src: &[u8], out: &mut [u8], write: bool) -> usize {
    let mut n = 0;
    let mut i = 0;
    let mut line_start = true;
    let mut in_directive = false;
    let mut depth = 0usize;
    while i < src.len() {
        let b = src[i];
        if line_start && !in_directive {
            let mut j = i;
            while j < src.len() && (src[j] == b' ' || src[j] == b'\t') {
                j += 1;
            }
            in_directive = j < src.len() && src[j] == b'#';
        }
        line_start = b == b'\n';
        if in_directive {
            match b {
                b'{' => depth += 1,
                b'}' => depth = depth.saturating_sub(1),
                b'\n' if depth == 0 => in_directive = false,
                _ => {}
            }
        }
        if !in_directive || b == b'\n' {
            if write {
                out[n] = b;
            }
            n += 1;
        }
        i += 1;
    }
    n
}

/// [`strip_directives`] into an array of exactly the kept length.
const fn stripped<const N: usize>(src: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let n = strip_directives(src.as_bytes(), &mut out, true);
    assert!(n == N);
    out
}

/// A WGSL source without its naga_oil directives, as a `&'static str` computed at compile
/// time (no build script, no allocation): what plain naga and wgpu accept.
macro_rules! plain_wgsl {
    ($src:expr) => {{
        const SRC: &str = $src;
        const N: usize = strip_directives(SRC.as_bytes(), &mut [], false);
        const BYTES: [u8; N] = stripped::<N>(SRC);
        match core::str::from_utf8(&BYTES) {
            Ok(s) => s,
            Err(_) => panic!("blanking ASCII lines keeps UTF-8 valid"),
        }
    }};
}

/// The WGSL files, with their naga_oil directives (`#define_import_path`, `#import`).
const TYPES_SRC: &str = include_str!("../wgsl/types.wgsl");
const KM_SRC: &str = include_str!("../wgsl/km.wgsl");
const LOBES_SRC: &str = include_str!("../wgsl/lobes.wgsl");
const BSDF_SRC: &str = include_str!("../wgsl/bsdf.wgsl");
const BINDINGS_SRC: &str = include_str!("../wgsl/bindings.wgsl");

/// Constants and the material layout (`PatinaMaterial`, `PatinaLayer`, `PatinaMetal`).
pub const TYPES: &str = plain_wgsl!(TYPES_SRC);
/// Kubelka-Munk layer optics and composition (`patina_layer_optics`, `patina_over`); needs
/// [`TYPES`].
pub const KM: &str = plain_wgsl!(KM_SRC);
/// Fresnel terms, GGX and Phong lobes, samplers; needs [`TYPES`].
pub const LOBES: &str = plain_wgsl!(LOBES_SRC);
/// The layered BSDF (`patina_at`, `patina_eval`, `patina_pdf`, `patina_sample`); needs
/// [`TYPES`], [`KM`], [`LOBES`] and a `patina_table` function.
pub const BSDF: &str = plain_wgsl!(BSDF_SRC);
/// A default `patina_table`: a storage buffer of `f32` at `@group(0) @binding(0)`.
pub const BINDINGS: &str = plain_wgsl!(BINDINGS_SRC);
/// [`TYPES`], [`KM`], [`LOBES`] and [`BSDF`] in one string: everything but the bindings.
pub const LIBRARY: &str = plain_wgsl!(concat!(
    include_str!("../wgsl/types.wgsl"),
    "\n",
    include_str!("../wgsl/km.wgsl"),
    "\n",
    include_str!("../wgsl/lobes.wgsl"),
    "\n",
    include_str!("../wgsl/bsdf.wgsl"),
));

/// One WGSL file as a module for naga_oil's `Composer` (and so for Bevy): its source keeps
/// the `#define_import_path` and `#import` directives that the plain-WGSL constants blank out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WgslModule {
    /// The module's `#define_import_path`, e.g. `patina::bsdf`.
    pub import_path: &'static str,
    /// The file's name in this crate, for naga_oil's `file_path` (error messages).
    pub file_path: &'static str,
    /// The WGSL source with its naga_oil directives.
    pub source: &'static str,
}

/// The library as naga_oil modules, in dependency order (a `Composer` needs every import of
/// a module added before the module): `patina::types`, `patina::km`, `patina::lobes`,
/// `patina::bindings` (the default `patina_table`, as [`BINDINGS`]) and `patina::bsdf`. A host
/// that reads the tables through other bindings registers its own `patina::bindings` module
/// defining `fn patina_table(i: u32) -> f32` instead of this one.
pub const MODULES: [WgslModule; 5] = [
    WgslModule {
        import_path: "patina::types",
        file_path: "patina-wgsl/wgsl/types.wgsl",
        source: TYPES_SRC,
    },
    WgslModule {
        import_path: "patina::km",
        file_path: "patina-wgsl/wgsl/km.wgsl",
        source: KM_SRC,
    },
    WgslModule {
        import_path: "patina::lobes",
        file_path: "patina-wgsl/wgsl/lobes.wgsl",
        source: LOBES_SRC,
    },
    WgslModule {
        import_path: "patina::bindings",
        file_path: "patina-wgsl/wgsl/bindings.wgsl",
        source: BINDINGS_SRC,
    },
    WgslModule {
        import_path: "patina::bsdf",
        file_path: "patina-wgsl/wgsl/bsdf.wgsl",
        source: BSDF_SRC,
    },
];

/// Size in bytes of one `PatinaMaterial` (and its array stride).
pub const MATERIAL_SIZE: usize = 560;
/// `f32` entries of the albedo table buffer per material.
pub const TABLES_PER_MATERIAL: usize = 1888;
/// `f32` entries a thin film ([`LayeredMaterial::with_thin_film`]) adds to its material's
/// tables: the film's RGB tint at [`FILM_THICKNESS_NODES`] × [`FILM_COS_NODES`] nodes.
pub const FILM_TABLE_SIZE: usize = 3 * FILM_THICKNESS_NODES * FILM_COS_NODES;
/// Thickness nodes of the film table (0, 5, ..., 300 nm), as patina-core's.
pub const FILM_THICKNESS_NODES: usize = film_table::THICKNESS_NODES;
/// Cosine nodes of the film table (0, 1/8, ..., 1), as patina-core's.
pub const FILM_COS_NODES: usize = film_table::COS_NODES;

// Byte offsets in `wgsl/types.wgsl`.
const LAYERS_OFFSET: usize = 32;
const LAYER_SIZE: usize = 112;
const METAL_OFFSET: usize = 480;
// `film_base` in PatinaMaterial and `film` in PatinaMetal (padding before the film).
const FILM_BASE_OFFSET: usize = 28;
const METAL_FILM_OFFSET: usize = METAL_OFFSET + 28;
// Table-buffer offsets (f32 entries from `table_base`); see `PATINA_TABLES_PER_MATERIAL` in
// `wgsl/types.wgsl`.
const METAL_TABLES: usize = 256;
const LAYER_EXIT_TABLES: usize = 320;
const LAYER_ESCAPE_MEANS: usize = 704;
const METAL_RGB_TABLES: usize = 832;
const METAL_EXIT_TABLES: usize = 1024;
const METAL_ESCAPE_MEANS: usize = 1792;

/// Why a material could not be packed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PackError {
    /// The material is not RGB: the WGSL port works on three channels.
    Channels {
        /// The material's channel count.
        channels: usize,
    },
    /// The table buffer would outgrow the `u32` index `table_base`.
    TooManyMaterials,
}

impl fmt::Display for PackError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PackError::Channels { channels } => write!(
                f,
                "material has {channels} channels; the WGSL BSDF is RGB (3 channels)"
            ),
            PackError::TooManyMaterials => {
                write!(f, "too many materials: table index exceeds u32")
            }
        }
    }
}

impl std::error::Error for PackError {}

/// The WGSL constant for a coupling model (`PATINA_COUPLING_*`).
#[must_use]
pub fn coupling_id(c: SpecularCoupling) -> u32 {
    match c {
        SpecularCoupling::DorseyHanrahan => 0,
        SpecularCoupling::Pharr => 1,
        SpecularCoupling::RatioSquared => 2,
        SpecularCoupling::Physical => 3,
    }
}

/// A per-texel thickness value for `patina_at`: the first four entries of
/// `thickness_bottom_first` (µm), zero-padded.
#[must_use]
pub fn thickness_texel(thickness_bottom_first: &[f32]) -> [f32; 4] {
    core::array::from_fn(|i| thickness_bottom_first.get(i).copied().unwrap_or(0.0))
}

/// The film's tint at every node of its grid, node `(i, j)` channel `c` at `27 i + 3 j + c`
/// (the layout `patina_film_tint` reads).
///
/// [`FilmTable::tint`] at a node is that node's value exactly: its bilinear interpolation
/// is `a (1 - s) + b s`, which gives `a` at `s = 0` and `b` at `s = 1`, and at a node both
/// positions are 0 or 1 (a unit test checks this against lookups between the nodes).
fn film_tint_nodes(film: &FilmTable) -> Vec<f32> {
    let mut out = Vec::with_capacity(FILM_TABLE_SIZE);
    for i in 0..FILM_THICKNESS_NODES {
        let nm = film_table::THICKNESS_STEP_NM * i as f32;
        for j in 0..FILM_COS_NODES {
            let cos = j as f32 / (FILM_COS_NODES - 1) as f32;
            out.extend_from_slice(&film.tint(nm, cos).to_array());
        }
    }
    out
}

/// The two buffers the shader reads: `array<PatinaMaterial>` and the albedo tables
/// (`array<f32>`), little-endian bytes ready for upload.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialBuffers {
    materials: Vec<u8>,
    tables: Vec<u8>,
}

struct Writer<'a>(&'a mut [u8]);

impl Writer<'_> {
    fn f32(&mut self, at: usize, v: f32) {
        self.0[at..at + 4].copy_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, at: usize, v: u32) {
        self.0[at..at + 4].copy_from_slice(&v.to_le_bytes());
    }
    fn rgb<S: Spectrum>(&mut self, at: usize, v: &S) {
        for c in 0..3 {
            self.f32(at + 4 * c, v.channel(c));
        }
    }
}

impl MaterialBuffers {
    /// Empty buffers.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends `mat`; returns its index in `array<PatinaMaterial>`.
    pub fn push<S: Spectrum>(&mut self, mat: &LayeredMaterial<S>) -> Result<u32, PackError> {
        if S::CHANNELS != 3 {
            return Err(PackError::Channels {
                channels: S::CHANNELS,
            });
        }
        let index = self.materials.len() / MATERIAL_SIZE;
        let table_base = self.tables.len() / 4;
        let film = mat.thin_film();
        let film_entries = if film.is_some() { FILM_TABLE_SIZE } else { 0 };
        let table_base_u32 = u32::try_from(table_base + TABLES_PER_MATERIAL + film_entries)
            .map(|_| table_base as u32)
            .map_err(|_| PackError::TooManyMaterials)?;
        let index_u32 = u32::try_from(index).map_err(|_| PackError::TooManyMaterials)?;
        let mut bytes = [0u8; MATERIAL_SIZE];
        let mut tables = [0.0f32; TABLES_PER_MATERIAL];
        let mut w = Writer(&mut bytes);
        w.u32(0, coupling_id(mat.coupling()));
        w.u32(4, mat.layer_count() as u32);
        w.u32(12, table_base_u32);
        for j in 0..MAX_LAYERS {
            let Some(l) = mat.layer_params(j) else {
                break;
            };
            let o = LAYERS_OFFSET + j * LAYER_SIZE;
            w.rgb(o, &l.km.k());
            w.f32(o + 12, l.d_quarter);
            w.rgb(o + 16, &l.km.s());
            let (kind, param) = match l.lobe {
                LobeParams::Ggx { alpha } => (0, alpha),
                LobeParams::Phong { exponent } => (1, exponent),
            };
            w.f32(o + 28, param);
            w.u32(o + 32, kind);
            let (fkind, exposed, buried) = match l.fresnel {
                FresnelParams::Dielectric { exposed, buried } => (0, exposed, buried),
                FresnelParams::Schlick { exposed, buried } => (1, exposed, buried),
            };
            w.u32(o + 36, fkind);
            w.f32(o + 40, exposed);
            w.f32(o + 44, buried);
            w.f32(o + 48, l.mean_exposed);
            w.f32(o + 52, l.mean_buried);
            w.f32(o + 56, l.max_exposed);
            w.f32(o + 60, l.max_buried);
            w.f32(o + 64, l.k2);
            w.f32(o + 68, l.ior);
            for (t, [e, b]) in l.exit_max.iter().enumerate() {
                w.f32(o + 80 + 8 * t, *e);
                w.f32(o + 84 + 8 * t, *b);
            }
            let tb = 2 * ALBEDO_TABLE_SIZE * j;
            tables[tb..tb + ALBEDO_TABLE_SIZE].copy_from_slice(&l.albedo_exposed);
            tables[tb + ALBEDO_TABLE_SIZE..tb + 2 * ALBEDO_TABLE_SIZE]
                .copy_from_slice(&l.albedo_buried);
            // Exit tables exist for top layers t > j only: pair (j, t) at t (t - 1) / 2 + j.
            for t in j + 1..MAX_LAYERS {
                let at = LAYER_EXIT_TABLES + 2 * ALBEDO_TABLE_SIZE * (t * (t - 1) / 2 + j);
                for (k, tab) in l.exit_tables[t].iter().enumerate() {
                    let b = at + ALBEDO_TABLE_SIZE * k;
                    tables[b..b + ALBEDO_TABLE_SIZE].copy_from_slice(tab);
                }
            }
            for (t, means) in l.escape_means.iter().enumerate() {
                for (k, v) in means.iter().flatten().enumerate() {
                    tables[LAYER_ESCAPE_MEANS + 32 * j + 8 * t + k] = *v;
                }
            }
        }
        match mat.substrate_params() {
            SubstrateParams::Diffuse(albedo) => {
                w.u32(8, 0);
                w.rgb(16, &albedo);
            }
            SubstrateParams::Conductor(m) => {
                w.u32(8, 1);
                let o = METAL_OFFSET;
                w.rgb(o, &m.exposed.n2_minus_k2);
                w.f32(o + 12, m.alpha);
                w.rgb(o + 16, &m.exposed.four_n2k2);
                w.rgb(o + 32, &m.buried.n2_minus_k2);
                w.rgb(o + 48, &m.buried.four_n2k2);
                w.rgb(o + 64, &m.mean_exposed);
                // Spectral tables: node i, channel c at 3 i + c.
                let mut rgb_table = |at: usize, tab: &[S; ALBEDO_TABLE_SIZE]| {
                    for (i, v) in tab.iter().enumerate() {
                        for c in 0..3 {
                            tables[at + 3 * i + c] = v.channel(c);
                        }
                    }
                };
                rgb_table(METAL_RGB_TABLES, &m.albedo_exposed);
                rgb_table(METAL_RGB_TABLES + 3 * ALBEDO_TABLE_SIZE, &m.albedo_buried);
                for (t, pair) in m.exit_tables.iter().enumerate() {
                    for (k, tab) in pair.iter().enumerate() {
                        rgb_table(
                            METAL_EXIT_TABLES
                                + 6 * ALBEDO_TABLE_SIZE * t
                                + 3 * ALBEDO_TABLE_SIZE * k,
                            tab,
                        );
                    }
                }
                for (t, means) in m.escape_means.iter().enumerate() {
                    for (k, v) in means.iter().flatten().enumerate() {
                        for c in 0..3 {
                            tables[METAL_ESCAPE_MEANS + 24 * t + 3 * k + c] = v.channel(c);
                        }
                    }
                }
                tables[METAL_TABLES..METAL_TABLES + ALBEDO_TABLE_SIZE]
                    .copy_from_slice(&m.albedo_mean_exposed);
                tables[METAL_TABLES + ALBEDO_TABLE_SIZE..METAL_TABLES + 2 * ALBEDO_TABLE_SIZE]
                    .copy_from_slice(&m.albedo_mean_buried);
            }
        }
        if film.is_some() {
            // Right after the material's other tables; materials without a film add nothing.
            w.u32(METAL_FILM_OFFSET, 1);
            w.u32(
                FILM_BASE_OFFSET,
                table_base_u32 + TABLES_PER_MATERIAL as u32,
            );
        }
        self.materials.extend_from_slice(&bytes);
        self.tables
            .extend(tables.iter().flat_map(|v| v.to_le_bytes()));
        if let Some(film) = film {
            self.tables
                .extend(film_tint_nodes(film).iter().flat_map(|v| v.to_le_bytes()));
        }
        Ok(index_u32)
    }

    /// Number of materials packed.
    #[must_use]
    pub fn len(&self) -> usize {
        self.materials.len() / MATERIAL_SIZE
    }

    /// True when nothing has been packed.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }

    /// The `array<PatinaMaterial>` buffer.
    #[must_use]
    pub fn material_bytes(&self) -> &[u8] {
        &self.materials
    }

    /// The albedo table buffer (`array<f32>`).
    #[must_use]
    pub fn table_bytes(&self) -> &[u8] {
        &self.tables
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use patina_core::bsdf::export::LayerParams;
    use patina_core::bsdf::{Fresnel, Interface, Layer, Lobe, Substrate};
    use patina_core::km::Km;
    use patina_core::materials;

    fn f32_at(b: &[u8], at: usize) -> f32 {
        f32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }
    fn u32_at(b: &[u8], at: usize) -> u32 {
        u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }

    #[test]
    fn packs_fields_at_their_documented_offsets() {
        let layers = [
            materials::cuprite().layer(),
            materials::brochantite().layer(),
        ];
        let mut buf = MaterialBuffers::new();
        let a = LayeredMaterial::new(
            Substrate::Diffuse {
                albedo: glam::Vec3::new(0.25, 0.5, 0.75),
            },
            &layers[..1],
            SpecularCoupling::Pharr,
        )
        .unwrap();
        let b = LayeredMaterial::new(
            materials::copper().substrate(),
            &layers,
            SpecularCoupling::Physical,
        )
        .unwrap();
        assert_eq!((buf.push(&a).unwrap(), buf.push(&b).unwrap()), (0, 1));
        assert_eq!(buf.len(), 2);
        let m = buf.material_bytes();
        // Material a: Pharr, one layer, diffuse, tables at 0, albedo (0.25, 0.5, 0.75).
        assert_eq!(
            [u32_at(m, 0), u32_at(m, 4), u32_at(m, 8), u32_at(m, 12)],
            [1, 1, 0, 0]
        );
        assert_eq!(
            [f32_at(m, 16), f32_at(m, 20), f32_at(m, 24)],
            [0.25, 0.5, 0.75]
        );
        // Material b: Physical, two layers, conductor, tables after a's.
        let mb = &m[MATERIAL_SIZE..];
        assert_eq!(
            [u32_at(mb, 0), u32_at(mb, 4), u32_at(mb, 8), u32_at(mb, 12)],
            [3, 2, 1, TABLES_PER_MATERIAL as u32]
        );
        // Cuprite (layer 0 of b): K and S from the preset, GGX 0.2, dielectric n = 1.965 (the
        // porous film's effective index) buried under brochantite (n = 1.771): relative 1.965 / 1.771.
        let cu = materials::cuprite().layer();
        let o = LAYERS_OFFSET;
        assert_eq!(f32_at(mb, o), cu.km.k().x);
        assert_eq!(f32_at(mb, o + 16 + 8), cu.km.s().z);
        assert_eq!((f32_at(mb, o + 28), u32_at(mb, o + 32)), (0.2, 0));
        assert_eq!((u32_at(mb, o + 36), f32_at(mb, o + 40)), (0, 1.965));
        assert!((f32_at(mb, o + 44) - 1.965 / 1.771).abs() < 1e-6);
        assert!((f32_at(mb, o + 12) - 0.55 / (4.0 * 1.965)).abs() < 1e-7);
        // Copper's complex index against air: η² - κ² for the red channel.
        let c = materials::copper();
        let want = c.eta.x * c.eta.x - c.k.x * c.k.x;
        assert!((f32_at(mb, METAL_OFFSET) - want).abs() < 1e-5 * want.abs());
        assert_eq!(f32_at(mb, METAL_OFFSET + 12), 0.15);
        // Tables: b's layer-1 exposed table, and a's tables, where the layout says.
        let t = buf.table_bytes();
        let LayerParams { albedo_exposed, .. } = b.layer_params(1).unwrap();
        let base = 4 * (TABLES_PER_MATERIAL + 2 * ALBEDO_TABLE_SIZE);
        for (i, v) in albedo_exposed.iter().enumerate() {
            assert_eq!(f32_at(t, base + 4 * i), *v);
        }
        // The index at 68, and b's Physical escape data where types.wgsl says.
        assert_eq!(f32_at(mb, o + 68), 1.965);
        let tb = 4 * TABLES_PER_MATERIAL;
        let at = |i: usize| f32_at(t, tb + 4 * i);
        let cu_p = b.layer_params(0).unwrap();
        for i in 0..ALBEDO_TABLE_SIZE {
            // Cuprite under top layer 1 (pair 0): X = E - G, so never above E.
            let (xe, xb) = (at(LAYER_EXIT_TABLES + i), at(LAYER_EXIT_TABLES + 32 + i));
            assert_eq!(
                (xe, xb),
                (cu_p.exit_tables[1][0][i], cu_p.exit_tables[1][1][i])
            );
            assert!(xe <= cu_p.albedo_exposed[i] + 1e-6 && xb <= cu_p.albedo_buried[i] + 1e-6);
        }
        for k in 0..8 {
            let v = cu_p.escape_means[1][k / 4][k % 4];
            assert_eq!(at(LAYER_ESCAPE_MEANS + 8 + k), v);
        }
        let SubstrateParams::Conductor(metal) = b.substrate_params() else {
            panic!("copper is a conductor")
        };
        for i in 0..ALBEDO_TABLE_SIZE {
            // The RGB tables' channel mean is the channel-mean table.
            let rgb: [f32; 3] = core::array::from_fn(|c| at(METAL_RGB_TABLES + 3 * i + c));
            let mean = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
            assert!((mean - metal.albedo_mean_exposed[i]).abs() < 1e-6);
            let b_rgb = at(METAL_RGB_TABLES + 96 + 3 * i + 2);
            assert_eq!(b_rgb, metal.albedo_buried[i].z);
            // Under top layer 1, buried form, green channel.
            let x = at(METAL_EXIT_TABLES + 192 + 96 + 3 * i + 1);
            assert_eq!(x, metal.exit_tables[1][1][i].y);
        }
        for k in 0..8 {
            let v = metal.escape_means[1][k / 4][k % 4];
            assert_eq!(at(METAL_ESCAPE_MEANS + 24 + 3 * k), v.x);
        }
        // A smooth dielectric's albedo at normal incidence is about its F0 (0.106 for 1.965).
        assert!(
            (f32_at(t, 4 * 31) - 0.106).abs() < 0.03,
            "{}",
            f32_at(t, 4 * 31)
        );
    }

    /// The tint as `patina_film_tint` reads it from the packed table (bsdf.wgsl), operation
    /// by operation: an independent reading of the packed bytes.
    fn packed_tint(t: &[u8], base: usize, nm: f32, cos: f32) -> [f32; 3] {
        if nm.is_nan() || nm <= 0.0 {
            return [1.0; 3];
        }
        let locate = |x: f32, n: usize| {
            let v = if x.is_nan() {
                0.0
            } else {
                x.clamp(0.0, (n - 1) as f32)
            };
            let k = (v as usize).min(n - 2);
            (k, v - k as f32)
        };
        let (i, fi) = locate(nm / 5.0, FILM_THICKNESS_NODES);
        let (j, fj) = locate(cos * 8.0, FILM_COS_NODES);
        let node = |i: usize, j: usize, c: usize| f32_at(t, 4 * (base + 27 * i + 3 * j + c));
        let lerp = |a: f32, b: f32, s: f32| a * (1.0 - s) + b * s;
        core::array::from_fn(|c| {
            let r0 = lerp(node(i, j, c), node(i, j + 1, c), fj);
            let r1 = lerp(node(i + 1, j, c), node(i + 1, j + 1, c), fj);
            lerp(r0, r1, fi)
        })
    }

    #[test]
    fn a_thin_film_appends_its_tint_table_and_nothing_else_does() {
        let plain =
            materials::copper_under(&[materials::Mineral::Cuprite], SpecularCoupling::Physical)
                .unwrap();
        let film = plain
            .clone()
            .with_thin_film(materials::cuprite_film())
            .unwrap();
        let mut buf = MaterialBuffers::new();
        assert_eq!(
            (
                buf.push(&plain).unwrap(),
                buf.push(&film).unwrap(),
                buf.push(&plain).unwrap()
            ),
            (0, 1, 2)
        );
        let m = buf.material_bytes();
        let t = buf.table_bytes();
        assert_eq!(t.len(), 4 * (3 * TABLES_PER_MATERIAL + FILM_TABLE_SIZE));
        assert_eq!(FILM_TABLE_SIZE, 1647);
        // Without a film: flag and base 0, and the next material's tables follow directly.
        assert_eq!(
            (u32_at(m, METAL_FILM_OFFSET), u32_at(m, FILM_BASE_OFFSET)),
            (0, 0)
        );
        let mf = &m[MATERIAL_SIZE..];
        let film_base = 2 * TABLES_PER_MATERIAL;
        assert_eq!(u32_at(mf, 12) as usize, TABLES_PER_MATERIAL);
        assert_eq!(
            (
                u32_at(mf, METAL_FILM_OFFSET),
                u32_at(mf, FILM_BASE_OFFSET) as usize
            ),
            (1, film_base)
        );
        let m2 = &m[2 * MATERIAL_SIZE..];
        assert_eq!(u32_at(m2, 12) as usize, film_base + FILM_TABLE_SIZE);
        assert_eq!(u32_at(m2, METAL_FILM_OFFSET), 0);
        // Apart from the film fields the film material packs as the plain one.
        let mut a = m[..MATERIAL_SIZE].to_vec();
        let mut b = mf[..MATERIAL_SIZE].to_vec();
        for o in [12, FILM_BASE_OFFSET, METAL_FILM_OFFSET] {
            a[o..o + 4].fill(0);
            b[o..o + 4].fill(0);
        }
        assert_eq!(a, b);
        // The packed tint, read as the shader reads it, is FilmTable::tint to the bit: at the
        // nodes, between them, at the clamps and at NaN.
        let table = film.thin_film().unwrap();
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut points: Vec<(f32, f32)> = (0..2000)
            .map(|_| (320.0 * next() - 10.0, 1.2 * next() - 0.1))
            .collect();
        for i in 0..FILM_THICKNESS_NODES {
            for j in 0..FILM_COS_NODES {
                points.push((5.0 * i as f32, j as f32 / 8.0));
            }
        }
        points.extend([
            (0.0, 0.5),
            (1e9, 2.0),
            (f32::NAN, 0.3),
            (120.0, f32::NAN),
            (300.0, 1.0),
        ]);
        for (nm, cos) in points {
            let want = table.tint(nm, cos).to_array();
            let got = packed_tint(t, film_base, nm, cos);
            assert_eq!(
                got.map(f32::to_bits),
                want.map(f32::to_bits),
                "nm {nm} cos {cos}"
            );
        }
        // The film's colours reach the table: at 100 nm Cu₂O's tint is far from 1.
        let tint = packed_tint(t, film_base, 100.0, 1.0);
        assert!(tint.iter().any(|v| (v - 1.0).abs() > 0.1), "{tint:?}");
    }

    #[test]
    fn the_wgsl_film_constants_are_patina_cores() {
        // bsdf.wgsl's lookup and coherence read these; patina-core's film_table defines them.
        let want = [
            (
                "PATINA_FILM_THICKNESS_NODES: u32",
                format!("{FILM_THICKNESS_NODES}u"),
            ),
            ("PATINA_FILM_COS_NODES: u32", format!("{FILM_COS_NODES}u")),
            ("PATINA_FILM_TABLE_SIZE: u32", format!("{FILM_TABLE_SIZE}u")),
            (
                "PATINA_FILM_STEP_NM: f32",
                format!("{:?}", film_table::THICKNESS_STEP_NM),
            ),
            (
                "PATINA_FILM_FADE_START_NM: f32",
                format!("{:?}", film_table::FADE_START_NM),
            ),
            (
                "PATINA_FILM_MAX_NM: f32",
                format!("{:?}", FilmTable::max_thickness_nm()),
            ),
        ];
        for (decl, value) in want {
            let line = format!("const {decl} = {value};");
            assert!(TYPES.lines().any(|l| l == line), "types.wgsl lacks {line}");
        }
    }

    #[test]
    fn plain_wgsl_has_no_directives_and_keeps_every_line() {
        for (plain, module) in [TYPES, KM, LOBES, BINDINGS, BSDF].into_iter().zip(MODULES) {
            assert!(
                !plain.lines().any(|l| l.trim_start().starts_with('#')),
                "{}",
                module.import_path
            );
            assert!(module
                .source
                .contains(&format!("#define_import_path {}\n", module.import_path)));
            assert_eq!(plain.lines().count(), module.source.lines().count());
            // Every other line is the file's own.
            for (p, s) in plain.lines().zip(module.source.lines()) {
                if !s.trim_start().starts_with('#') && p != s {
                    // Inside a multi-line #import list: blanked too.
                    assert!(p.is_empty(), "{}: {s:?} became {p:?}", module.import_path);
                }
            }
        }
        assert_eq!(
            LIBRARY,
            [TYPES, KM, LOBES, BSDF].join("\n"),
            "LIBRARY is the parts in order"
        );
        // Multi-line import lists are blanked through their closing brace.
        let mut out = [0u8; 64];
        let src = b"a\n#import x::{\n  y,\n}\n  #define_import_path q\nb\n";
        let n = strip_directives(src, &mut out, true);
        assert_eq!(&out[..n], b"a\n\n\n\n\nb\n");
    }

    #[test]
    fn non_rgb_materials_are_rejected() {
        let layer = Layer {
            km: Km::new(0.5f32, 1.0).unwrap(),
            interface: Interface {
                lobe: Lobe::Phong { exponent: 20.0 },
                fresnel: Fresnel::Schlick { f0: 0.04 },
            },
        };
        let m = LayeredMaterial::new(
            Substrate::Diffuse { albedo: 0.5f32 },
            &[layer],
            SpecularCoupling::DorseyHanrahan,
        )
        .unwrap();
        let err = MaterialBuffers::new().push(&m).unwrap_err();
        assert_eq!(err, PackError::Channels { channels: 1 });
        assert!(err.to_string().contains("1 channels"));
    }

    #[test]
    fn thickness_texels_pad_and_truncate() {
        assert_eq!(thickness_texel(&[0.8, 12.0]), [0.8, 12.0, 0.0, 0.0]);
        assert_eq!(
            thickness_texel(&[1.0, 2.0, 3.0, 4.0, 5.0]),
            [1.0, 2.0, 3.0, 4.0]
        );
    }
}
