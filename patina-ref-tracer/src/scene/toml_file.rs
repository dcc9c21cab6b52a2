//! The TOML scene format (annotated example: `examples/scenes/statue.toml`).
//!
//! ```toml
//! [camera]                    # look_from, look_at, up (default [0,1,0]), vfov (degrees, vertical)
//! look_from = [0, 1, 4]
//! look_at = [0, 0.9, 0]
//! vfov = 30
//! resolution = [400, 600]     # width, height
//!
//! [[lights]]                  # type = "point" {position, intensity} | "directional"
//! type = "sky"                #   {direction (travel), irradiance} | "sky" {radiance}
//! radiance = [0.6, 0.7, 0.9]  #   | "environment" {image = lat-long EXR, scale (default 1),
//!                             #     rotate_y (degrees about +Y, default 0)}
//!
//! [materials.bronze]          # type = "layered" | "diffuse" {albedo} | "conductor"
//! type = "layered"            #   {preset | eta + k, roughness}
//! substrate = "copper"        # a preset name, or a diffuse albedo [r, g, b]
//! coupling = "physical"       # "physical" | "dorsey_hanrahan" | "pharr" | "ratio_squared"
//! layers = [{ preset = "cuprite", thickness = "aging" }]   # thickness = µm | "aging",
//!                                                          # or thickness_map = "x.exr"
//! [[objects]]                 # exactly one of mesh = "x.obj" | sphere = {center, radius}
//! mesh = "statue.obj"         #   | plane = {point, normal}; meshes may have
//! material = "bronze"         #   scale, rotate_y (degrees), translate
//!
//! [aging]                     # environment = "urban" | "marine" | "rural"; years ascending;
//! environment = "urban"       # seed, map_size, space = "texture" | "screen", exposure_rays,
//! years = [5, 20, 100]        # max_distance, accessibility, gutter (all optional)
//! program = [{ op = "polish", level = 10 }]  # growth steps after the preset (or instead of
//!                                            # it, then without `years`); see [`super::program`]
//!
//! [render]                    # spp, max_depth, seed, light_sampling = "all" | "one"
//! spp = 64                    # (all optional)
//! ```
//!
//! Every table rejects unknown keys. Values are checked while parsing (finite numbers,
//! non-negative colours, non-zero directions, positive sizes), so `toml` reports them with
//! their position; errors found afterwards (unknown material names, missing files, conflicting
//! keys) carry the position of the value or table concerned. Either way the error names the file,
//! line and column, and the field as `table.key` (with `[index]` for arrays of tables).
//!
//! Limits, checked on load so that a typo cannot exhaust memory, start a job of days or
//! overflow `f32` (see the constants for why each is where it is): `resolution` and `map_size`
//! up to [`MAX_PIXELS`](crate::limits::MAX_PIXELS); `spp` and `exposure_rays` up to
//! [`MAX_SAMPLES`](crate::limits::MAX_SAMPLES); `max_depth` up to [`MAX_DEPTH`](crate::limits::MAX_DEPTH); the
//! estimated work of the render and of the bake up to [`MAX_RAYS`](crate::limits::MAX_RAYS) rays;
//! placed meshes, spheres, planes, the camera and point lights within [`MAX_COORDINATE`] of the
//! origin; colours and radiometric values up to 1e30; ages up to `patina_maps::aging::MAX_YEARS`.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;
use toml::Spanned;

use super::{
    Aging, BakeSpace, CameraSettings, ConductorIor, ConductorMaterial, Coupling, Environment,
    Layer, LayeredMaterial, Material, NamedMaterial, Object, Scene, Shape, Substrate, Thickness,
};
use crate::error::{number, vector, Error, Location, Result};
use crate::geometry::mesh::MAX_COORDINATE;
use crate::geometry::{Mesh, Plane, Sphere, Transform};
use crate::limits::{check_image_size, check_years};
use crate::render::{Light, RenderSettings};

// ---------------------------------------------------------------------------------------------
// Validated value types: checking inside `Deserialize` lets `toml` attach the value's position.

/// Three finite numbers.
#[derive(Clone, Copy, Debug)]
struct Finite3(Vec3);

/// Three finite numbers `>= 0` (colours, radiometric quantities).
#[derive(Clone, Copy, Debug)]
struct Color(Vec3);

/// Three finite numbers in `[0, 1]` (albedos).
#[derive(Clone, Copy, Debug)]
struct Albedo(Vec3);

/// A finite non-zero vector, normalised.
#[derive(Clone, Copy, Debug)]
struct Direction(Vec3);

/// A finite number `> 0`.
#[derive(Clone, Copy, Debug)]
struct Positive(f32);

/// A number `> 0`, possibly `inf`.
#[derive(Clone, Copy, Debug)]
struct PositiveOrInf(f32);

/// A finite number `>= 0`.
#[derive(Clone, Copy, Debug)]
struct NonNegative(f32);

/// A finite number.
#[derive(Clone, Copy, Debug)]
struct Finite(f32);

/// A field of view in degrees, in `(0, 180)`.
#[derive(Clone, Copy, Debug)]
struct FieldOfView(f32);

impl<'de> Deserialize<'de> for FieldOfView {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let x = f32::deserialize(d)?;
        if x > 0.0 && x < 180.0 {
            Ok(FieldOfView(x))
        } else {
            Err(de::Error::custom(format!(
                "the vertical field of view must be in (0, 180) degrees, got {x}"
            )))
        }
    }
}

/// An integer `>= 1`.
#[derive(Clone, Copy, Debug)]
struct PositiveU32(u32);

fn three<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<[f32; 3], D::Error> {
    let v = <Vec<f32>>::deserialize(d)?;
    let n = v.len();
    <[f32; 3]>::try_from(v)
        .map_err(|_| de::Error::custom(format!("expected 3 numbers [x, y, z], got {n}")))
}

impl<'de> Deserialize<'de> for Finite3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let a = three(d)?;
        if a.iter().all(|x| x.is_finite()) {
            Ok(Finite3(Vec3::from(a)))
        } else {
            Err(de::Error::custom(format!(
                "expected finite numbers, got {a:?}"
            )))
        }
    }
}

/// The largest colour or radiometric value: radiance is multiplied and summed along paths in
/// `f32`, and values near `f32::MAX` (3.4e38) overflow to infinity (dropped samples) where
/// 1e30 still leaves eight orders of magnitude of headroom.
const MAX_COLOR: f32 = 1e30;

impl<'de> Deserialize<'de> for Color {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let a = three(d)?;
        if a.iter().all(|x| (0.0..=MAX_COLOR).contains(x)) {
            Ok(Color(Vec3::from(a)))
        } else {
            Err(de::Error::custom(format!(
                "expected finite numbers from 0 to {MAX_COLOR:e}, got {a:?}"
            )))
        }
    }
}

impl<'de> Deserialize<'de> for Albedo {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let a = three(d)?;
        if a.iter().all(|x| (0.0..=1.0).contains(x)) {
            Ok(Albedo(Vec3::from(a)))
        } else {
            Err(de::Error::custom(format!(
                "an albedo must lie in [0, 1], got {a:?}"
            )))
        }
    }
}

impl<'de> Deserialize<'de> for Direction {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let a = three(d)?;
        let v = Vec3::from(a);
        match v.is_finite().then(|| v.try_normalize()).flatten() {
            Some(n) => Ok(Direction(n)),
            None => Err(de::Error::custom(format!(
                "expected a finite non-zero direction, got {a:?}"
            ))),
        }
    }
}

impl<'de> Deserialize<'de> for Positive {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let x = f32::deserialize(d)?;
        if x.is_finite() && x > 0.0 {
            Ok(Positive(x))
        } else {
            Err(de::Error::custom(format!(
                "expected a finite number > 0, got {x}"
            )))
        }
    }
}

impl<'de> Deserialize<'de> for PositiveOrInf {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let x = f32::deserialize(d)?;
        if x > 0.0 {
            Ok(PositiveOrInf(x))
        } else {
            Err(de::Error::custom(format!(
                "expected a number > 0 (or inf), got {x}"
            )))
        }
    }
}

impl<'de> Deserialize<'de> for NonNegative {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let x = f32::deserialize(d)?;
        if x.is_finite() && x >= 0.0 {
            Ok(NonNegative(x))
        } else {
            Err(de::Error::custom(format!(
                "expected a finite number >= 0, got {x}"
            )))
        }
    }
}

impl<'de> Deserialize<'de> for Finite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let x = f32::deserialize(d)?;
        if x.is_finite() {
            Ok(Finite(x))
        } else {
            Err(de::Error::custom(format!(
                "expected a finite number, got {x}"
            )))
        }
    }
}

impl<'de> Deserialize<'de> for PositiveU32 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let x = i64::deserialize(d)?;
        match u32::try_from(x) {
            Ok(v) if v >= 1 => Ok(PositiveU32(v)),
            _ => Err(de::Error::custom(format!(
                "expected an integer from 1 to {}, got {x}",
                u32::MAX
            ))),
        }
    }
}

/// `substrate = "copper"` (preset) or `substrate = [r, g, b]` (diffuse albedo).
#[derive(Clone, Debug)]
struct SubstrateValue(Substrate);

impl<'de> Deserialize<'de> for SubstrateValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SubstrateValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a preset name (e.g. \"copper\") or a diffuse albedo [r, g, b]")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> std::result::Result<Self::Value, E> {
                if s.is_empty() {
                    return Err(E::custom("the substrate preset name is empty"));
                }
                Ok(SubstrateValue(Substrate::Preset(s.to_owned())))
            }
            fn visit_seq<A: de::SeqAccess<'de>>(
                self,
                seq: A,
            ) -> std::result::Result<Self::Value, A::Error> {
                let a = Albedo::deserialize(de::value::SeqAccessDeserializer::new(seq))?;
                Ok(SubstrateValue(Substrate::Diffuse(a.0)))
            }
        }
        d.deserialize_any(V)
    }
}

/// `thickness = 0.5` (µm) or `thickness = "aging"`.
#[derive(Clone, Debug)]
struct ThicknessValue(Thickness);

impl<'de> Deserialize<'de> for ThicknessValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = ThicknessValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a thickness in µm (>= 0) or \"aging\"")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> std::result::Result<Self::Value, E> {
                if s == "aging" {
                    Ok(ThicknessValue(Thickness::Aging))
                } else {
                    Err(E::custom(format!(
                        "expected a thickness in µm or \"aging\", got \"{s}\""
                    )))
                }
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> std::result::Result<Self::Value, E> {
                if x.is_finite() && x >= 0.0 && x <= f64::from(f32::MAX) {
                    Ok(ThicknessValue(Thickness::Constant(x as f32)))
                } else {
                    Err(E::custom(format!(
                        "a thickness must be a finite number of µm >= 0, got {x}"
                    )))
                }
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> std::result::Result<Self::Value, E> {
                self.visit_f64(x as f64)
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> std::result::Result<Self::Value, E> {
                self.visit_f64(x as f64)
            }
        }
        d.deserialize_any(V)
    }
}

// ---------------------------------------------------------------------------------------------
// The file's tables.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: Spanned<CameraFile>,
    #[serde(default)]
    lights: Vec<Spanned<LightFile>>,
    #[serde(default)]
    materials: BTreeMap<String, Spanned<MaterialFile>>,
    #[serde(default)]
    objects: Vec<Spanned<ObjectFile>>,
    aging: Option<Spanned<AgingFile>>,
    render: Option<RenderFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    look_from: Finite3,
    look_at: Finite3,
    up: Option<Direction>,
    vfov: FieldOfView,
    resolution: [PositiveU32; 2],
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum LightFile {
    Point {
        position: Finite3,
        intensity: Color,
    },
    Directional {
        direction: Direction,
        irradiance: Color,
    },
    Sky {
        radiance: Color,
    },
    Environment {
        image: String,
        scale: Option<NonNegative>,
        rotate_y: Option<Finite>,
    },
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum MaterialFile {
    Layered {
        substrate: SubstrateValue,
        coupling: CouplingFile,
        #[serde(default)]
        layers: Vec<LayerFile>,
    },
    Diffuse {
        albedo: Albedo,
    },
    Conductor {
        preset: Option<String>,
        eta: Option<Color>,
        k: Option<Color>,
        roughness: NonNegative,
    },
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum CouplingFile {
    Physical,
    DorseyHanrahan,
    Pharr,
    RatioSquared,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerFile {
    preset: String,
    thickness: Option<ThicknessValue>,
    thickness_map: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: Option<String>,
    material: Spanned<String>,
    mesh: Option<Spanned<String>>,
    sphere: Option<SphereFile>,
    plane: Option<PlaneFile>,
    scale: Option<Positive>,
    rotate_y: Option<Finite>,
    translate: Option<Finite3>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereFile {
    center: Finite3,
    radius: Positive,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneFile {
    point: Finite3,
    normal: Direction,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum EnvironmentFile {
    Urban,
    Marine,
    Rural,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum SpaceFile {
    Texture,
    Screen,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AgingFile {
    environment: Option<EnvironmentFile>,
    years: Option<Spanned<Vec<NonNegative>>>,
    program: Option<Vec<super::program::StepTable>>,
    seed: Option<u64>,
    map_size: Option<[PositiveU32; 2]>,
    space: Option<SpaceFile>,
    exposure_rays: Option<PositiveU32>,
    max_distance: Option<PositiveOrInf>,
    accessibility: Option<bool>,
    gutter: Option<u32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RenderFile {
    spp: Option<PositiveU32>,
    max_depth: Option<u32>,
    seed: Option<u64>,
    light_sampling: Option<LightSamplingFile>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum LightSamplingFile {
    All,
    One,
}

// ---------------------------------------------------------------------------------------------
// Locating errors.

/// The dotted key path of the value at byte `offset`: the last table header before it
/// (`[[array]]` headers get their index), plus the key on the offset's line if there is one.
fn field_at(source: &str, offset: usize) -> String {
    let offset = offset.min(source.len());
    let mut table = String::new();
    let mut array_counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut line_start = 0;
    for line in source.split_inclusive('\n') {
        let line_end = line_start + line.len();
        let trimmed = line.trim();
        if let Some(name) = trimmed
            .strip_prefix("[[")
            .and_then(|r| r.split("]]").next())
        {
            let name = name.trim().to_owned();
            let n = array_counts.entry(name.clone()).or_insert(0);
            table = format!("{name}[{n}]");
            *n += 1;
        } else if let Some(name) = trimmed.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_owned();
        }
        if offset < line_end || line_end == source.len() {
            let key = line
                .split_once('=')
                .map(|(k, _)| k.trim().to_owned())
                .filter(|k| !k.is_empty() && !k.starts_with('[') && !k.starts_with('#'));
            return match key {
                Some(k) if table.is_empty() => k,
                Some(k) => format!("{table}.{k}"),
                None => table,
            };
        }
        line_start = line_end;
    }
    table
}

struct Ctx<'a> {
    path: &'a Path,
    source: &'a str,
}

impl Ctx<'_> {
    fn error_at(
        &self,
        span: Range<usize>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Error {
        Error::parse(
            Location::at_offset(self.path, self.source, span.start),
            field,
            message,
        )
    }

    /// The 1-based line of the first occurrence of `needle` (a quoted string value).
    fn line_of(&self, needle: &str) -> Option<usize> {
        let quoted = [format!("\"{needle}\""), format!("'{needle}'")];
        quoted
            .iter()
            .filter_map(|q| self.source.find(q.as_str()))
            .min()
            .map(|off| crate::error::line_col(self.source, off).0)
    }

    /// The location of `key = ...` in table `table` (`"camera"`, `"objects[1]"`, counting
    /// `[[array]]` headers as [`field_at`] does); else of the table's header; else the file.
    fn key_location(&self, table: &str, key: &str) -> Location {
        let mut current = String::new();
        let mut header: Option<usize> = None;
        let mut array_counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut offset = 0;
        for line in self.source.split_inclusive('\n') {
            let trimmed = line.trim();
            if let Some(name) = trimmed
                .strip_prefix("[[")
                .and_then(|r| r.split("]]").next())
            {
                let name = name.trim().to_owned();
                let n = array_counts.entry(name.clone()).or_insert(0);
                current = format!("{name}[{n}]");
                *n += 1;
                if current == table {
                    header = Some(offset);
                }
            } else if let Some(name) = trimmed.strip_prefix('[').and_then(|r| r.split(']').next()) {
                current = name.trim().to_owned();
                if current == table {
                    header = Some(offset);
                }
            } else if current == table {
                let start = line.len() - line.trim_start().len();
                let is_key = line[start..]
                    .strip_prefix(key)
                    .is_some_and(|rest| rest.trim_start().starts_with('='));
                if is_key {
                    return Location::at_offset(self.path, self.source, offset + start);
                }
            }
            offset += line.len();
        }
        match header {
            Some(h) => Location::at_offset(self.path, self.source, h),
            None => Location::file(self.path),
        }
    }

    /// An error at `key` of `table` (see [`Ctx::key_location`]), naming `table.key`.
    fn key_error(&self, table: &str, key: &str, message: impl Into<String>) -> Error {
        Error::parse(
            self.key_location(table, key),
            format!("{table}.{key}"),
            message,
        )
    }

    fn resolve(&self, relative: &str) -> PathBuf {
        let base = self.path.parent().unwrap_or(Path::new(""));
        base.join(relative)
    }
}

/// Parses TOML scene text; `path` locates errors and is the base of relative paths.
pub fn parse(source: &str, path: &Path) -> Result<Scene> {
    let ctx = Ctx { path, source };
    let file: SceneFile = toml::from_str(source).map_err(|e| {
        let location = match e.span() {
            Some(span) => Location::at_offset(path, source, span.start),
            None => Location::file(path),
        };
        let field = e
            .span()
            .map(|s| field_at(source, s.start))
            .unwrap_or_default();
        // `toml` puts what it expected on a second line; errors are one line each.
        let message: Vec<&str> = e
            .message()
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        Error::parse(location, field, message.join("; "))
    })?;

    let camera_span = file.camera.span();
    let c = file.camera.into_inner();
    let camera = CameraSettings {
        look_from: c.look_from.0,
        look_at: c.look_at.0,
        up: c.up.map_or(Vec3::Y, |d| d.0),
        vfov_degrees: c.vfov.0,
        width: c.resolution[0].0,
        height: c.resolution[1].0,
    };
    if let Err(m) = check_image_size(camera.width.into(), camera.height.into(), "pixels") {
        return Err(ctx.key_error("camera", "resolution", m));
    }
    for (key, p) in [("look_from", camera.look_from), ("look_at", camera.look_at)] {
        if let Err(m) = check_world_point(p) {
            return Err(ctx.key_error("camera", key, m));
        }
    }
    if let Err(e) = camera.camera() {
        return Err(ctx.error_at(camera_span, "camera", e.to_string()));
    }

    let mut lights = Vec::with_capacity(file.lights.len());
    for (i, spanned) in file.lights.into_iter().enumerate() {
        let span = spanned.span();
        lights.push(match spanned.into_inner() {
            LightFile::Point {
                position,
                intensity,
            } => Light::Point {
                position: position.0,
                intensity: intensity.0,
            },
            LightFile::Directional {
                direction,
                irradiance,
            } => Light::Directional {
                direction: direction.0,
                irradiance: irradiance.0,
            },
            LightFile::Sky { radiance } => Light::Sky {
                radiance: radiance.0,
            },
            LightFile::Environment {
                image,
                scale,
                rotate_y,
            } => {
                let resolved = ctx.resolve(&image);
                let map = crate::render::EnvironmentMap::load_exr(
                    &resolved,
                    scale.map_or(1.0, |s| s.0),
                    rotate_y.map_or(0.0, |r| r.0),
                )
                .map_err(|e| {
                    let message = match e {
                        Error::Io { source, .. } => {
                            format!("cannot read {}: {source}", resolved.display())
                        }
                        other => other.to_string(),
                    };
                    ctx.error_at(span.clone(), format!("lights[{i}].image"), message)
                })?;
                Light::Environment(std::sync::Arc::new(map))
            }
        });
    }

    let mut materials = Vec::new();
    for (name, spanned) in file.materials {
        let span = spanned.span();
        let field = format!("materials.{name}");
        let material = match spanned.into_inner() {
            MaterialFile::Diffuse { albedo } => Material::Diffuse { albedo: albedo.0 },
            MaterialFile::Conductor {
                preset,
                eta,
                k,
                roughness,
            } => {
                let ior = match (preset, eta, k) {
                    (Some(p), None, None) => ConductorIor::Preset(p),
                    (None, Some(eta), Some(k)) => ConductorIor::Complex { eta: eta.0, k: k.0 },
                    _ => {
                        return Err(ctx.error_at(
                            span,
                            field,
                            "a conductor needs either `preset` or both `eta` and `k`",
                        ))
                    }
                };
                Material::Conductor(ConductorMaterial {
                    ior,
                    roughness: roughness.0,
                })
            }
            MaterialFile::Layered {
                substrate,
                coupling,
                layers,
            } => {
                let mut out = Vec::with_capacity(layers.len());
                for (i, layer) in layers.into_iter().enumerate() {
                    let lfield = format!("{field}.layers[{i}]");
                    if layer.preset.is_empty() {
                        return Err(ctx.error_at(span.clone(), lfield, "`preset` is empty"));
                    }
                    let thickness = match (layer.thickness, layer.thickness_map) {
                        (Some(t), None) => t.0,
                        (None, Some(map)) => {
                            let resolved = ctx.resolve(&map);
                            if !resolved.is_file() {
                                let location = match ctx.line_of(&map) {
                                    Some(line) => Location::line(path, line),
                                    None => Location::at_offset(path, source, span.start),
                                };
                                return Err(Error::parse(
                                    location,
                                    format!("{lfield}.thickness_map"),
                                    format!("file not found: {}", resolved.display()),
                                ));
                            }
                            Thickness::Map(resolved)
                        }
                        (Some(_), Some(_)) => {
                            return Err(ctx.error_at(
                                span.clone(),
                                lfield,
                                "give `thickness` or `thickness_map`, not both",
                            ))
                        }
                        (None, None) => {
                            return Err(ctx.error_at(
                                span.clone(),
                                lfield,
                                "missing `thickness` (µm or \"aging\") or `thickness_map`",
                            ))
                        }
                    };
                    out.push(Layer {
                        preset: layer.preset,
                        thickness,
                    });
                }
                Material::Layered(LayeredMaterial {
                    substrate: substrate.0,
                    coupling: match coupling {
                        CouplingFile::Physical => Coupling::Physical,
                        CouplingFile::DorseyHanrahan => Coupling::DorseyHanrahan,
                        CouplingFile::Pharr => Coupling::Pharr,
                        CouplingFile::RatioSquared => Coupling::RatioSquared,
                    },
                    layers: out,
                })
            }
        };
        materials.push(NamedMaterial { name, material });
    }

    let mut objects = Vec::with_capacity(file.objects.len());
    let mut mesh_cache: Vec<(PathBuf, Mesh)> = Vec::new();
    for (i, spanned) in file.objects.into_iter().enumerate() {
        let span = spanned.span();
        let o = spanned.into_inner();
        let field = format!("objects[{i}]");
        let material = materials
            .iter()
            .position(|m| m.name == *o.material.get_ref())
            .ok_or_else(|| {
                let known: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
                ctx.error_at(
                    o.material.span(),
                    format!("{field}.material"),
                    format!(
                        "no material named \"{}\" (defined: {})",
                        o.material.get_ref(),
                        if known.is_empty() {
                            "none".to_string()
                        } else {
                            known.join(", ")
                        }
                    ),
                )
            })?;
        let has_transform = o.scale.is_some() || o.rotate_y.is_some() || o.translate.is_some();
        let shape = match (o.mesh, o.sphere, o.plane) {
            (Some(mesh), None, None) => {
                let resolved = ctx.resolve(mesh.get_ref());
                let loaded = match mesh_cache.iter().find(|(p, _)| *p == resolved) {
                    Some((_, m)) => m.clone(),
                    None => {
                        let m = Mesh::load_obj(&resolved).map_err(|e| match e {
                            Error::Io { source, .. } => ctx.error_at(
                                mesh.span(),
                                format!("{field}.mesh"),
                                format!("cannot read {}: {source}", resolved.display()),
                            ),
                            other => other,
                        })?;
                        mesh_cache.push((resolved.clone(), m.clone()));
                        m
                    }
                };
                let t = Transform {
                    scale: o.scale.map_or(1.0, |s| s.0),
                    rotate_y_degrees: o.rotate_y.map_or(0.0, |r| r.0),
                    translate: o.translate.map_or(Vec3::ZERO, |t| t.0),
                };
                let placed = loaded.try_transformed(&t).map_err(|e| {
                    // Blame the key that moved the mesh out of range: the scale if there is
                    // one, else the translation, else the OBJ's own coordinates.
                    let message = invalid_message(e);
                    let key = if o.scale.is_some() {
                        "scale"
                    } else if o.translate.is_some() {
                        "translate"
                    } else {
                        "mesh"
                    };
                    ctx.key_error(
                        &field,
                        key,
                        format!(
                            "the placed mesh {} is unusable: {message} (scale = {}, translate = \
                             {})",
                            resolved.display(),
                            number(t.scale),
                            vector(t.translate)
                        ),
                    )
                })?;
                Shape::Mesh(placed)
            }
            (None, Some(s), None) if !has_transform => {
                let reach = s.center.0.abs().max_element() + s.radius.0;
                if let Err(m) = check_world_point(Vec3::splat(reach)) {
                    return Err(ctx.key_error(
                        &field,
                        "sphere",
                        format!(
                            "center {} and radius {}: {m}",
                            vector(s.center.0),
                            number(s.radius.0)
                        ),
                    ));
                }
                Shape::Sphere(Sphere {
                    center: s.center.0,
                    radius: s.radius.0,
                })
            }
            (None, None, Some(p)) if !has_transform => {
                if let Err(m) = check_world_point(p.point.0) {
                    return Err(ctx.key_error(&field, "plane", format!("point: {m}")));
                }
                Shape::Plane(Plane {
                    point: p.point.0,
                    normal: p.normal.0,
                })
            }
            (None, Some(_), None) | (None, None, Some(_)) => {
                return Err(ctx.error_at(
                    span,
                    field,
                    "`scale`, `rotate_y` and `translate` apply to meshes only",
                ))
            }
            _ => {
                return Err(ctx.error_at(
                    span,
                    field,
                    "an object needs exactly one of `mesh`, `sphere` or `plane`",
                ))
            }
        };
        let name = o.name.unwrap_or_else(|| format!("object{i}"));
        if let Err(m) = check_object_name(&name) {
            return Err(ctx.key_error(&field, "name", m));
        }
        if let Some(j) = objects.iter().position(|other: &Object| other.name == name) {
            return Err(ctx.key_error(
                &field,
                "name",
                format!(
                    "`{name}` is already the name of objects[{j}]; object names must be unique, \
                     since the maps written for an object are named after it"
                ),
            ));
        }
        objects.push(Object {
            name,
            shape,
            material,
        });
    }

    let aging = match file.aging {
        None => None,
        Some(spanned) => {
            let aging_span = spanned.span();
            let a = spanned.into_inner();
            let program = a
                .program
                .map(|steps| super::program::parse_steps(steps, "aging.program", path, source))
                .transpose()?;
            let environment = a.environment.map(|e| match e {
                EnvironmentFile::Urban => Environment::Urban,
                EnvironmentFile::Marine => Environment::Marine,
                EnvironmentFile::Rural => Environment::Rural,
            });
            let years = match (a.years, environment) {
                (Some(y), _) => {
                    let years_span = y.span();
                    let years: Vec<f32> = y.into_inner().into_iter().map(|y| y.0).collect();
                    if years.is_empty() {
                        return Err(ctx.error_at(
                            years_span,
                            "aging.years",
                            "needs at least one age",
                        ));
                    }
                    if years.windows(2).any(|w| w[1] <= w[0]) {
                        return Err(ctx.error_at(
                            years_span,
                            "aging.years",
                            format!("ages must be strictly ascending, got {years:?}"),
                        ));
                    }
                    if environment.is_none() {
                        return Err(ctx.error_at(
                            years_span,
                            "aging.years",
                            "ages need an `environment`: a program alone does not depend on age",
                        ));
                    }
                    years
                }
                (None, Some(_)) => {
                    return Err(ctx.error_at(
                        aging_span,
                        "aging",
                        "missing `years` (ages to grow the environment preset to)",
                    ))
                }
                (None, None) if program.is_some() => vec![0.0],
                (None, None) => {
                    return Err(ctx.error_at(
                        aging_span,
                        "aging",
                        "needs an `environment` preset, a `program` of growth steps, or both",
                    ))
                }
            };
            let map_size = a
                .map_size
                .map_or((512, 512), |[w, h]| (w.0 as usize, h.0 as usize));
            Some(Aging {
                environment,
                program,
                years,
                seed: a.seed.unwrap_or(0),
                map_size,
                space: match a.space.unwrap_or(SpaceFile::Texture) {
                    SpaceFile::Texture => BakeSpace::Texture,
                    SpaceFile::Screen => BakeSpace::Screen,
                },
                exposure_rays: a.exposure_rays.map_or(64, |n| n.0),
                max_distance: a.max_distance.map_or(f32::INFINITY, |d| d.0),
                accessibility: a.accessibility.unwrap_or(false),
                gutter: a.gutter.unwrap_or(4),
            })
        }
    };

    let render = file.render.map_or_else(RenderSettings::default, |r| {
        let d = RenderSettings::default();
        RenderSettings {
            spp: r.spp.map_or(d.spp, |s| s.0),
            max_depth: r.max_depth.unwrap_or(d.max_depth),
            seed: r.seed.unwrap_or(d.seed),
            light_sampling: match r.light_sampling {
                None => d.light_sampling,
                Some(LightSamplingFile::All) => crate::render::LightSampling::All,
                Some(LightSamplingFile::One) => crate::render::LightSampling::One,
            },
        }
    });

    let scene = Scene {
        path: path.to_path_buf(),
        camera,
        lights,
        materials,
        objects,
        aging,
        render,
    };
    check_limits(&ctx, &scene)?;
    Ok(scene)
}

/// The message of an [`Error::InvalidArgument`] (the others' display).
fn invalid_message(e: Error) -> String {
    match e {
        Error::InvalidArgument { message, .. } => message,
        other => other.to_string(),
    }
}

/// An object name against what output file names can hold: the geometry and thickness maps of
/// an object are written as `geometry_<name>.exr` and `thickness_<name>_<age>.exr`.
fn check_object_name(name: &str) -> std::result::Result<(), String> {
    if name.is_empty() || name == "." || name == ".." {
        Err(format!(
            "`{name}` cannot be used in a file name, and the maps written for an object are \
             named after it"
        ))
    } else if let Some(c) = name
        .chars()
        .find(|c| matches!(c, '/' | '\\') || c.is_control())
    {
        Err(format!(
            "`{}` holds {c:?}, which cannot be used in a file name (the maps written for an \
             object are named after it)",
            name.escape_debug()
        ))
    } else {
        Ok(())
    }
}

/// A world-space point against [`MAX_COORDINATE`] (see there for why).
fn check_world_point(p: Vec3) -> std::result::Result<(), String> {
    if p.abs().max_element() <= MAX_COORDINATE {
        Ok(())
    } else {
        Err(format!(
            "{} lies beyond the {MAX_COORDINATE:e} m limit on world coordinates",
            vector(p)
        ))
    }
}

/// Checks what only the whole scene determines (sizes and the work a render or bake implies),
/// locating each error at the key to change.
fn check_limits(ctx: &Ctx<'_>, scene: &Scene) -> Result<()> {
    for (i, light) in scene.lights.iter().enumerate() {
        if let Light::Point { position, .. } = light {
            if let Err(m) = check_world_point(*position) {
                return Err(ctx.key_error(&format!("lights[{i}]"), "position", m));
            }
        }
    }
    if let Err(e) = scene.check_render_work(scene.render.spp) {
        let key = match &e {
            Error::InvalidArgument { name, .. } => *name,
            _ => "spp",
        };
        return Err(ctx.key_error("render", key, invalid_message(e)));
    }
    if let Some(aging) = &scene.aging {
        if let Err(m) = check_years(&aging.years) {
            return Err(ctx.key_error("aging", "years", m));
        }
        let (w, h) = aging.map_size;
        if let Err(m) = check_image_size(w as u64, h as u64, "texels") {
            return Err(ctx.key_error("aging", "map_size", m));
        }
        if let Err(e) = scene.check_bake_work() {
            return Err(ctx.key_error("aging", "exposure_rays", invalid_message(e)));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[camera]
look_from = [0, 1, 5]
look_at = [0, 1, 0]
vfov = 40
resolution = [64, 48]

[[lights]]
type = "sky"
radiance = [0.5, 0.6, 0.8]

[[lights]]
type = "directional"
direction = [0, -2, 0]
irradiance = [3, 3, 3]

[materials.ground]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[materials.metal]
type = "conductor"
preset = "copper"
roughness = 0.2

[materials.patina]
type = "layered"
substrate = "copper"
coupling = "dorsey_hanrahan"
layers = [ { preset = "cuprite", thickness = 0.8 }, { preset = "brochantite", thickness = "aging" } ]

[[objects]]
plane = { point = [0, 0, 0], normal = [0, 1, 0] }
material = "ground"

[[objects]]
name = "ball"
sphere = { center = [0, 1, 0], radius = 1 }
material = "patina"

[aging]
environment = "marine"
years = [1, 10]
space = "screen"

[render]
spp = 4
"#;

    #[test]
    fn minimal_scene_parses_into_the_right_values() {
        let s = parse(MINIMAL, Path::new("/tmp/scene.toml")).unwrap();
        assert_eq!((s.camera.width, s.camera.height), (64, 48));
        assert_eq!(s.camera.up, Vec3::Y);
        assert_eq!(s.lights.len(), 2);
        assert_eq!(
            s.lights[1],
            Light::Directional {
                direction: -Vec3::Y,
                irradiance: Vec3::splat(3.0)
            }
        );
        // BTreeMap order: ground, metal, patina.
        let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["ground", "metal", "patina"]);
        let Material::Layered(l) = &s.materials[2].material else {
            panic!("layered")
        };
        assert_eq!(l.coupling, Coupling::DorseyHanrahan);
        assert_eq!(l.layers[0].thickness, Thickness::Constant(0.8));
        assert_eq!(l.layers[1].thickness, Thickness::Aging);
        assert_eq!(s.objects[1].name, "ball");
        assert_eq!(s.material_of(1).unwrap().name, "patina");
        let aging = s.aging.unwrap();
        assert_eq!(aging.environment, Some(Environment::Marine));
        assert_eq!(aging.space, BakeSpace::Screen);
        assert_eq!(aging.exposure_rays, 64);
        assert_eq!(s.render.spp, 4);
        assert_eq!(s.render.max_depth, 8);
        assert_eq!(s.render.light_sampling, crate::render::LightSampling::All);
        let one = MINIMAL.replace("spp = 4", "spp = 4\nlight_sampling = \"one\"");
        let one = parse(&one, Path::new("one.toml")).unwrap();
        assert_eq!(one.render.light_sampling, crate::render::LightSampling::One);
        let bad = MINIMAL.replace("spp = 4", "spp = 4\nlight_sampling = \"some\"");
        assert!(parse(&bad, Path::new("bad.toml")).is_err());
    }

    fn err(text: &str) -> Error {
        parse(text, Path::new("bad.toml")).unwrap_err()
    }

    #[test]
    fn object_names_must_be_unique_and_fit_in_a_file_name() {
        // The unnamed plane is `object0`; a second object may not take that name.
        let taken = MINIMAL.replace("name = \"ball\"", "name = \"object0\"");
        let e = err(&taken).to_string();
        let line = MINIMAL
            .lines()
            .position(|l| l == "name = \"ball\"")
            .unwrap()
            + 1;
        assert!(e.starts_with(&format!("bad.toml:{line}:")), "{e}");
        assert!(
            e.contains("`objects[1].name`") && e.contains("objects[0]") && e.contains("unique"),
            "{e}"
        );
        // TOML escapes: `\\` is a backslash, `\t` a tab.
        for bad in ["", "..", "left/arm", r"a\\b", r"tab\there"] {
            let text = MINIMAL.replace("name = \"ball\"", &format!("name = \"{bad}\""));
            let e = err(&text).to_string();
            assert!(
                e.contains("`objects[1].name`") && e.contains("file name"),
                "{bad}: {e}"
            );
        }
        let fine = MINIMAL.replace("name = \"ball\"", "name = \"Ball (left) #2\"");
        assert_eq!(
            parse(&fine, Path::new("ok.toml")).unwrap().objects[1].name,
            "Ball (left) #2"
        );
    }

    #[test]
    fn bad_values_name_file_line_and_field() {
        let bad = MINIMAL.replace("vfov = 40", "vfov = -40");
        let e = err(&bad);
        let line = bad.lines().position(|l| l.starts_with("vfov")).unwrap() + 1;
        assert_eq!(e.location().unwrap().line, Some(line), "{e}");
        assert!(e.to_string().contains("camera.vfov"), "{e}");
        assert!(e.to_string().contains("-40"), "{e}");

        let unknown = MINIMAL.replace("spp = 4", "spp = 4\nsamples = 3");
        let e = err(&unknown);
        assert!(e.to_string().contains("samples"), "{e}");
        let line = unknown
            .lines()
            .position(|l| l.starts_with("samples"))
            .unwrap()
            + 1;
        assert_eq!(e.location().unwrap().line, Some(line), "{e}");

        let e = err(&MINIMAL.replace("material = \"ground\"", "material = \"grund\""));
        assert!(e.to_string().contains("objects[0].material"), "{e}");
        assert!(e.to_string().contains("grund"), "{e}");

        let e = err(&MINIMAL.replace("albedo = [0.5, 0.5, 0.5]", "albedo = [0.5, 1.5, 0.5]"));
        assert!(e.to_string().contains("[0, 1]"), "{e}");
        assert!(e.location().unwrap().line.is_some(), "{e}");

        let e = err(&MINIMAL.replace("years = [1, 10]", "years = [10, 1]"));
        assert!(e.to_string().contains("aging.years"), "{e}");

        let e = err(&MINIMAL.replace("coupling = \"dorsey_hanrahan\"", "coupling = \"dh\""));
        assert!(e.to_string().contains("dh"), "{e}");
        assert!(e.location().unwrap().line.is_some(), "{e}");

        let e = err(&MINIMAL.replace("direction = [0, -2, 0]", "direction = [0, 0, 0]"));
        assert!(e.to_string().contains("direction"), "{e}");

        // Unknown keys inside tagged tables (lights, materials) are errors with a line too.
        for (from, to, key) in [
            (
                "radiance = [0.5, 0.6, 0.8]",
                "radiance = [0.5, 0.6, 0.8]\ncolour = 1",
                "colour",
            ),
            ("roughness = 0.2", "roughness = 0.2\nshine = 3", "shine"),
        ] {
            let e = err(&MINIMAL.replace(from, to));
            assert!(e.to_string().contains(key), "{e}");
            assert!(e.location().unwrap().line.is_some(), "{e}");
        }
        let e = err(&MINIMAL.replace("type = \"sky\"", "type = \"area\""));
        assert!(e.to_string().contains("area"), "{e}");
    }

    #[test]
    fn missing_files_are_errors_with_line_and_field() {
        let text = MINIMAL.replace(
            "sphere = { center = [0, 1, 0], radius = 1 }",
            "mesh = \"nowhere/statue.obj\"",
        );
        let e = err(&text);
        let line = text.lines().position(|l| l.contains("nowhere")).unwrap() + 1;
        assert_eq!(e.location().unwrap().line, Some(line), "{e}");
        assert!(e.to_string().contains("objects[1].mesh"), "{e}");
        assert!(e.to_string().contains("statue.obj"), "{e}");

        let text = MINIMAL.replace("thickness = 0.8", "thickness_map = \"maps/none.exr\"");
        let e = err(&text);
        let line = text.lines().position(|l| l.contains("none.exr")).unwrap() + 1;
        assert_eq!(e.location().unwrap().line, Some(line), "{e}");
        assert!(e.to_string().contains("layers[0].thickness_map"), "{e}");
    }

    #[test]
    fn environment_lights_load_their_map() {
        let dir = std::env::temp_dir().join(format!("patina-envlight-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let film =
            crate::render::Film::from_pixels(4, 2, (0..8).map(|k| Vec3::splat(k as f32)).collect())
                .unwrap();
        film.write_exr(&dir.join("sky.exr")).unwrap();
        let with = |light: &str| {
            MINIMAL.replace(
                "type = \"sky\"\nradiance = [0.5, 0.6, 0.8]",
                &format!("type = \"environment\"\n{light}"),
            )
        };
        let path = dir.join("scene.toml");
        let s = parse(
            &with("image = \"sky.exr\"\nscale = 2\nrotate_y = 45"),
            &path,
        )
        .unwrap();
        let Light::Environment(map) = &s.lights[0] else {
            panic!("{:?}", s.lights[0])
        };
        assert_eq!((map.width(), map.height()), (4, 2));
        assert_eq!((map.scale(), map.rotate_y_degrees()), (2.0, 45.0));
        assert_eq!(map.texel(3, 1), Vec3::splat(14.0));
        let s = parse(&with("image = \"sky.exr\""), &path).unwrap();
        let Light::Environment(map) = &s.lights[0] else {
            panic!("{:?}", s.lights[0])
        };
        assert_eq!((map.scale(), map.rotate_y_degrees()), (1.0, 0.0));

        let text = with("image = \"missing.exr\"");
        let e = parse(&text, &path).unwrap_err();
        assert!(e.to_string().contains("lights[0].image"), "{e}");
        assert!(e.to_string().contains("missing.exr"), "{e}");
        assert!(e.location().unwrap().line.is_some(), "{e}");
        let e = parse(&with("image = \"sky.exr\"\nscale = -1"), &path).unwrap_err();
        assert!(
            e.to_string().contains("lights[0]") && e.to_string().contains("-1"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn aging_programs_with_and_without_an_environment() {
        let with = MINIMAL.replace(
            "space = \"screen\"",
            "space = \"screen\"\nprogram = [{ op = \"polish\", level = 10 }]",
        );
        let a = parse(&with, Path::new("s.toml")).unwrap().aging.unwrap();
        assert_eq!(a.environment, Some(Environment::Marine));
        assert_eq!(a.years, [1.0, 10.0]);
        assert_eq!(a.program.unwrap().steps().len(), 1);

        let alone = MINIMAL.replace(
            "environment = \"marine\"\nyears = [1, 10]",
            "program = [\n  { layer = \"cuprite\", grow = \"steady\", rate = 0.05, steps = 100, scaling = \"incline*shelter\" },\n]",
        );
        let a = parse(&alone, Path::new("s.toml")).unwrap().aging.unwrap();
        assert_eq!(a.environment, None);
        assert_eq!(a.years, [0.0]);

        // Errors: a bad step names its line and key; ages without an environment; neither.
        let bad = alone.replace("rate = 0.05", "rate = -1");
        let e = err(&bad);
        let line = bad.lines().position(|l| l.contains("rate = -1")).unwrap() + 1;
        assert_eq!(e.location().unwrap().line, Some(line), "{e}");
        assert!(e.to_string().contains("aging.program[0].rate"), "{e}");
        let e = err(&alone.replace("program = [", "years = [3]\nprogram = ["));
        assert!(
            e.to_string().contains("aging.years") && e.to_string().contains("environment"),
            "{e}"
        );
        let e = err(&MINIMAL.replace("environment = \"marine\"\nyears = [1, 10]", ""));
        assert!(e.to_string().contains("program"), "{e}");
        let e = err(&MINIMAL.replace("years = [1, 10]", ""));
        assert!(e.to_string().contains("missing `years`"), "{e}");
    }

    #[test]
    fn field_path_counts_array_tables() {
        let s = "[camera]\nx = 1\n[[objects]]\na = 1\n[[objects]]\nb = 2\n";
        assert_eq!(field_at(s, s.find("x =").unwrap()), "camera.x");
        assert_eq!(field_at(s, s.find("b =").unwrap() + 4), "objects[1].b");
    }
}
