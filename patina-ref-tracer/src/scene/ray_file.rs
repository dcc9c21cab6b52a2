//! Importer for the subset of the Princeton COS 426 `.ray` scene format that the 2003 tracer
//! read.
//!
//! The format is a sequence of commands, each a `#keyword` followed by whitespace-separated
//! arguments (which may span lines); `//` starts a comment to the end of the line. Argument
//! order follows the COS 426 `R3ReadRayFile` parser:
//!
//! | command | arguments |
//! | --- | --- |
//! | `#camera` | `px py pz  dx dy dz  ux uy uz  ha` (position, view direction, up, half-height angle in radians) |
//! | `#background` | `r g b` |
//! | `#ambient` | `r g b` |
//! | `#light_point` | `r g b  px py pz  ca la qa` (colour, position, attenuation constants) |
//! | `#light_dir` | `r g b  dx dy dz` (colour, direction of travel) |
//! | `#material` | `ar ag ab  dr dg db  sr sg sb  er eg eb  ks kt ir  [texid texname]` |
//! | `#vertex` | `px py pz  nx ny nz  ts tt` (position, normal, texture coordinates) |
//! | `#shape_triangle` | `m i0 i1 i2` (material index or -1, vertex indices from 0) |
//! | `#shape_sphere` | `m cx cy cz r` |
//!
//! Mapping onto a [`Scene`]: the camera's vertical field of view is `2 ha`, the resolution is
//! not in the file and defaults to 200x200 (the 2003 maps); `#background` becomes a
//! [`Light::Sky`], `#ambient` a [`Light::Ambient`]; point lights use their colour as intensity
//! with physical inverse-square falloff (the attenuation constants are read and checked but not
//! used); a material becomes a diffuse material with its diffuse colour (the Phong specular,
//! emission and transmission terms have no counterpart in the patina renderer); material `-1`
//! is a grey (0.5) diffuse default. Triangles are grouped into one mesh object per material,
//! spheres are one object each. Every other command (`#shape_box`, `#texture`, `#group_begin`,
//! ...) is an [`Error::Unsupported`] naming its line, as are textured materials.
//!
//! # Patina's extension: layered materials, meshes, aging, render settings
//!
//! Four commands that COS 426 does not have (its parser would reject them, so a file that uses
//! them is a Patina file) make a `.ray` scene the same scene model a TOML file gives. Each takes
//! `key value` pairs in any order, up to the next command:
//!
//! | command | keys |
//! | --- | --- |
//! | `#patina_material` | `substrate NAME` (a metal preset, default `copper`) or `substrate_albedo r g b` (diffuse); `coupling physical \| dorsey_hanrahan \| pharr \| ratio_squared` (default `physical`); `layer PRESET THICKNESS`, repeated from the metal outward, THICKNESS = µm, `aging`, or an EXR thickness map (path relative to the file) |
//! | `#shape_mesh` | `m FILE.obj` (positional, as COS 426's command of that name; Patina reads OBJ): one mesh object of material `m` |
//! | `#aging` | `environment urban \| marine \| rural`, `years 5,20,100`, `program FILE.toml` (a growth-program file, see [`super::program`]), `seed N`, `space texture \| screen`, `map_size W H`, `exposure_rays N`, `max_distance D` (or `inf`), `accessibility true \| false`, `gutter N`: the TOML `[aging]` table, with its rules |
//! | `#patina_render` | `resolution W H`, `spp N`, `max_depth N`, `seed N` |
//!
//! A `#patina_material` takes the next material index, shared with `#material`, so shapes name
//! it like any other material. For example, copper under 0.8 µm of cuprite and 12 µm of
//! brochantite, and a statue aged in city air:
//!
//! ```text
//! #patina_material substrate copper coupling physical  layer cuprite 0.8  layer brochantite 12
//! #patina_material layer cuprite aging  layer brochantite aging
//! #shape_mesh 1 ../../assets/maria.obj
//! #aging environment urban years 5,20,100 seed 1 space texture map_size 512 512
//! #patina_render resolution 400 600 spp 16 max_depth 3
//! ```

use std::path::Path;

use glam::{Vec2, Vec3};

use super::{
    Aging, BakeSpace, CameraSettings, Coupling, Layer, LayeredMaterial, Material, NamedMaterial,
    Object, Scene, Shape, Substrate, Thickness,
};
use crate::error::{number, vector, Error, Location, Result};
use crate::geometry::mesh::MAX_COORDINATE;
use crate::geometry::{Mesh, Sphere};
use crate::render::{Light, RenderSettings};

/// A token with its 1-based line.
#[derive(Clone, Copy)]
struct Token<'a> {
    text: &'a str,
    line: usize,
}

fn tokenize(source: &str) -> Vec<Token<'_>> {
    let mut out = Vec::new();
    for (i, line) in source.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        out.extend(
            code.split_whitespace()
                .map(|text| Token { text, line: i + 1 }),
        );
    }
    out
}

struct Parser<'a> {
    tokens: Vec<Token<'a>>,
    pos: usize,
    path: &'a Path,
}

impl<'a> Parser<'a> {
    fn err(&self, line: usize, field: impl Into<String>, message: impl Into<String>) -> Error {
        Error::parse(Location::line(self.path, line), field, message)
    }

    /// The next argument of `command` (started at `line`), which must not be a new command.
    fn arg(&mut self, command: &str, line: usize, name: &str) -> Result<Token<'a>> {
        match self.tokens.get(self.pos) {
            Some(t) if !t.text.starts_with('#') => {
                self.pos += 1;
                Ok(*t)
            }
            Some(t) => Err(self.err(
                t.line,
                format!("{command} {name}"),
                format!("missing argument `{name}` (found `{}`)", t.text),
            )),
            None => Err(self.err(
                line,
                format!("{command} {name}"),
                format!("missing argument `{name}` at end of file"),
            )),
        }
    }

    fn number(&mut self, command: &str, line: usize, name: &str) -> Result<f32> {
        let t = self.arg(command, line, name)?;
        match t.text.parse::<f32>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.err(
                t.line,
                format!("{command} {name}"),
                format!("expected a finite number, got `{}`", t.text),
            )),
        }
    }

    fn integer(&mut self, command: &str, line: usize, name: &str) -> Result<i64> {
        let t = self.arg(command, line, name)?;
        t.text.parse::<i64>().map_err(|_| {
            self.err(
                t.line,
                format!("{command} {name}"),
                format!("expected an integer, got `{}`", t.text),
            )
        })
    }

    fn vec3(&mut self, command: &str, line: usize, names: [&str; 3]) -> Result<Vec3> {
        Ok(Vec3::new(
            self.number(command, line, names[0])?,
            self.number(command, line, names[1])?,
            self.number(command, line, names[2])?,
        ))
    }

    /// A position: finite, and within [`MAX_COORDINATE`] of the origin (see there for why).
    fn point(&mut self, command: &str, line: usize, names: [&str; 3]) -> Result<Vec3> {
        let p = self.vec3(command, line, names)?;
        check_reach(p.abs().max_element()).map_err(|m| {
            self.err(
                line,
                format!("{command} {}", names.join(" ")),
                format!("{}: {m}", vector(p)),
            )
        })?;
        Ok(p)
    }

    fn color(&mut self, command: &str, line: usize, names: [&str; 3]) -> Result<Vec3> {
        let c = self.vec3(command, line, names)?;
        if c.min_element() < 0.0 {
            return Err(self.err(
                line,
                command,
                format!("colour components must be >= 0, got {c}"),
            ));
        }
        // As in the TOML format: radiance near f32::MAX overflows along a path.
        if c.max_element() > 1e30 {
            return Err(self.err(
                line,
                command,
                format!("colour components must be <= 1e30, got {}", vector(c)),
            ));
        }
        Ok(c)
    }
}

enum RayMaterial {
    Diffuse(Vec3),
    Layered(LayeredMaterial),
}

impl<'a> Parser<'a> {
    /// Whether the next token is an argument (not a new command, not the end).
    fn has_arg(&self) -> bool {
        self.tokens
            .get(self.pos)
            .is_some_and(|t| !t.text.starts_with('#'))
    }

    fn unsigned(&mut self, command: &str, line: usize, name: &str, min: u32) -> Result<u32> {
        let t = self.arg(command, line, name)?;
        match t.text.parse::<u32>() {
            Ok(v) if v >= min => Ok(v),
            _ => Err(self.err(
                t.line,
                format!("{command} {name}"),
                format!(
                    "expected a whole number from {min} to {}, got `{}`",
                    u32::MAX,
                    t.text
                ),
            )),
        }
    }

    fn resolve(&self, relative: &str) -> std::path::PathBuf {
        self.path.parent().unwrap_or(Path::new("")).join(relative)
    }

    /// `#patina_material key value ...`.
    fn patina_material(&mut self, cmd: &str, line: usize) -> Result<LayeredMaterial> {
        let mut substrate = None;
        let mut coupling = None;
        let mut layers = Vec::new();
        while self.has_arg() {
            let key = self.arg(cmd, line, "key")?;
            let field = format!("{cmd} {}", key.text);
            match key.text {
                "substrate" | "substrate_albedo" if substrate.is_some() => {
                    return Err(self.err(key.line, field, "the substrate is given twice"))
                }
                "substrate" => {
                    let t = self.arg(cmd, line, "substrate")?;
                    substrate = Some(Substrate::Preset(t.text.to_owned()));
                }
                "substrate_albedo" => {
                    let a = self.color(cmd, key.line, ["r", "g", "b"])?;
                    if a.max_element() > 1.0 {
                        return Err(self.err(
                            key.line,
                            field,
                            format!("an albedo must lie in [0, 1], got {a}"),
                        ));
                    }
                    substrate = Some(Substrate::Diffuse(a));
                }
                "coupling" => {
                    let t = self.arg(cmd, line, "coupling")?;
                    coupling = Some(match t.text {
                        "physical" => Coupling::Physical,
                        "dorsey_hanrahan" => Coupling::DorseyHanrahan,
                        "pharr" => Coupling::Pharr,
                        "ratio_squared" => Coupling::RatioSquared,
                        other => {
                            return Err(self.err(
                                t.line,
                                field,
                                format!(
                                    "unknown coupling `{other}` (physical, dorsey_hanrahan, \
                                     pharr, ratio_squared)"
                                ),
                            ))
                        }
                    });
                }
                "layer" => {
                    let preset = self.arg(cmd, line, "layer preset")?;
                    let t = self.arg(cmd, line, "layer thickness")?;
                    let thickness = if t.text == "aging" {
                        Thickness::Aging
                    } else if let Ok(d) = t.text.parse::<f32>() {
                        if !(d.is_finite() && d >= 0.0) {
                            return Err(self.err(
                                t.line,
                                field,
                                format!("a thickness must be a finite number of µm >= 0, got {d}"),
                            ));
                        }
                        Thickness::Constant(d)
                    } else {
                        let resolved = self.resolve(t.text);
                        if !resolved.is_file() {
                            return Err(self.err(
                                t.line,
                                field,
                                format!(
                                    "`{}` is not a thickness (µm), `aging`, or an existing map \
                                     file ({} not found)",
                                    t.text,
                                    resolved.display()
                                ),
                            ));
                        }
                        Thickness::Map(resolved)
                    };
                    layers.push(Layer {
                        preset: preset.text.to_owned(),
                        thickness,
                    });
                }
                other => {
                    return Err(self.err(
                        key.line,
                        field,
                        format!(
                            "unknown key `{other}` (substrate, substrate_albedo, coupling, layer)"
                        ),
                    ))
                }
            }
        }
        Ok(LayeredMaterial {
            substrate: substrate.unwrap_or_else(|| Substrate::Preset("copper".to_owned())),
            coupling: coupling.unwrap_or(Coupling::Physical),
            layers,
        })
    }

    /// `#aging key value ...`, with the TOML `[aging]` table's defaults and rules.
    fn aging(&mut self, cmd: &str, line: usize) -> Result<Aging> {
        let mut environment = None;
        let mut years: Option<Vec<f32>> = None;
        let mut program = None;
        let mut a = Aging {
            environment: None,
            program: None,
            years: Vec::new(),
            seed: 0,
            map_size: (512, 512),
            space: BakeSpace::Texture,
            exposure_rays: 64,
            max_distance: f32::INFINITY,
            accessibility: false,
            gutter: 4,
        };
        while self.has_arg() {
            let key = self.arg(cmd, line, "key")?;
            let field = format!("{cmd} {}", key.text);
            match key.text {
                "environment" => {
                    let t = self.arg(cmd, line, "environment")?;
                    environment =
                        Some(super::program::environment_named(t.text).ok_or_else(|| {
                            self.err(
                                t.line,
                                field.clone(),
                                format!("`{}` is not one of urban, marine, rural", t.text),
                            )
                        })?);
                }
                "years" => {
                    let t = self.arg(cmd, line, "years")?;
                    let v: Option<Vec<f32>> = t
                        .text
                        .split(',')
                        .map(|y| y.parse::<f32>().ok().filter(|y| y.is_finite() && *y >= 0.0))
                        .collect();
                    let v = v.ok_or_else(|| {
                        self.err(
                            t.line,
                            field.clone(),
                            format!("expected ages >= 0 like 5,20,100, got `{}`", t.text),
                        )
                    })?;
                    if v.windows(2).any(|w| w[1] <= w[0]) {
                        return Err(self.err(
                            t.line,
                            field,
                            format!("ages must be strictly ascending, got {v:?}"),
                        ));
                    }
                    years = Some(v);
                }
                "program" => {
                    let t = self.arg(cmd, line, "program")?;
                    let (env, p) = super::program::load_program_file(&self.resolve(t.text))
                        .map_err(|e| match e {
                            Error::Io { path, source } => self.err(
                                t.line,
                                field.clone(),
                                format!("cannot read {}: {source}", path.display()),
                            ),
                            other => other,
                        })?;
                    if env.is_some() && environment.is_none() {
                        environment = env;
                    }
                    program = Some(p);
                }
                "seed" => {
                    let t = self.arg(cmd, line, "seed")?;
                    a.seed = t.text.parse::<u64>().map_err(|_| {
                        self.err(
                            t.line,
                            field.clone(),
                            format!("expected a whole number >= 0, got `{}`", t.text),
                        )
                    })?;
                }
                "space" => {
                    let t = self.arg(cmd, line, "space")?;
                    a.space = match t.text {
                        "texture" => BakeSpace::Texture,
                        "screen" => BakeSpace::Screen,
                        other => {
                            return Err(self.err(
                                t.line,
                                field,
                                format!("`{other}` is not texture or screen"),
                            ))
                        }
                    };
                }
                "map_size" => {
                    let w = self.unsigned(cmd, line, "map_size width", 1)?;
                    let h = self.unsigned(cmd, line, "map_size height", 1)?;
                    a.map_size = (w as usize, h as usize);
                }
                "exposure_rays" => {
                    a.exposure_rays = self.unsigned(cmd, line, "exposure_rays", 1)?
                }
                "gutter" => a.gutter = self.unsigned(cmd, line, "gutter", 0)?,
                "max_distance" => {
                    let t = self.arg(cmd, line, "max_distance")?;
                    a.max_distance = match t.text.parse::<f32>() {
                        Ok(d) if d > 0.0 && !d.is_nan() => d,
                        _ => {
                            return Err(self.err(
                                t.line,
                                field,
                                format!("expected a number > 0 (or inf), got `{}`", t.text),
                            ))
                        }
                    };
                }
                "accessibility" => {
                    let t = self.arg(cmd, line, "accessibility")?;
                    a.accessibility = match t.text {
                        "true" => true,
                        "false" => false,
                        other => {
                            return Err(self.err(
                                t.line,
                                field,
                                format!("expected true or false, got `{other}`"),
                            ))
                        }
                    };
                }
                other => {
                    return Err(self.err(
                        key.line,
                        field,
                        format!(
                            "unknown key `{other}` (environment, years, program, seed, space, \
                             map_size, exposure_rays, max_distance, accessibility, gutter)"
                        ),
                    ))
                }
            }
        }
        a.years = match (years, environment, &program) {
            (Some(_), None, _) => {
                return Err(self.err(
                    line,
                    format!("{cmd} years"),
                    "ages need an `environment`: a program alone does not depend on age",
                ))
            }
            (Some(y), Some(_), _) if !y.is_empty() => y,
            (Some(_), Some(_), _) => {
                return Err(self.err(line, format!("{cmd} years"), "needs at least one age"))
            }
            (None, Some(_), _) => {
                return Err(self.err(
                    line,
                    cmd,
                    "missing `years` (ages to grow the environment preset to)",
                ))
            }
            (None, None, Some(_)) => vec![0.0],
            (None, None, None) => {
                return Err(self.err(
                    line,
                    cmd,
                    "needs an `environment` preset, a `program` file, or both",
                ))
            }
        };
        a.environment = environment;
        a.program = program;
        Ok(a)
    }

    /// `#patina_render key value ...`.
    fn render_settings(
        &mut self,
        cmd: &str,
        line: usize,
        camera: &mut (u32, u32),
        r: &mut RenderSettings,
    ) -> Result<()> {
        while self.has_arg() {
            let key = self.arg(cmd, line, "key")?;
            match key.text {
                "resolution" => {
                    camera.0 = self.unsigned(cmd, line, "resolution width", 1)?;
                    camera.1 = self.unsigned(cmd, line, "resolution height", 1)?;
                }
                "spp" => r.spp = self.unsigned(cmd, line, "spp", 1)?,
                "max_depth" => r.max_depth = self.unsigned(cmd, line, "max_depth", 0)?,
                "seed" => {
                    let t = self.arg(cmd, line, "seed")?;
                    r.seed = t.text.parse::<u64>().map_err(|_| {
                        self.err(
                            t.line,
                            format!("{cmd} seed"),
                            format!("expected a whole number >= 0, got `{}`", t.text),
                        )
                    })?;
                }
                other => {
                    return Err(self.err(
                        key.line,
                        format!("{cmd} {other}"),
                        format!("unknown key `{other}` (resolution, spp, max_depth, seed)"),
                    ))
                }
            }
        }
        Ok(())
    }
}

/// Parses `.ray` text; `path` is used in error messages.
pub fn parse(source: &str, path: &Path) -> Result<Scene> {
    let mut p = Parser {
        tokens: tokenize(source),
        pos: 0,
        path,
    };
    let mut camera: Option<CameraSettings> = None;
    let mut lights = Vec::new();
    let mut background: Option<Vec3> = None;
    let mut ambient: Option<Vec3> = None;
    let mut materials: Vec<RayMaterial> = Vec::new();
    // Vertex: position, normal, uv.
    let mut vertices: Vec<(Vec3, Vec3, Vec2)> = Vec::new();
    // Triangles per material slot (slot 0 = default material -1, slot m+1 = material m).
    let mut triangles: Vec<Vec<[usize; 3]>> = Vec::new();
    let mut spheres: Vec<(i64, Sphere)> = Vec::new();
    // `#shape_mesh` objects: (material index, mesh).
    let mut meshes: Vec<(i64, Mesh)> = Vec::new();
    let mut aging: Option<Aging> = None;
    let mut render = RenderSettings::default();
    let mut resolution: Option<(u32, u32)> = None;

    while let Some(&tok) = p.tokens.get(p.pos) {
        p.pos += 1;
        let (cmd, line) = (tok.text, tok.line);
        if !cmd.starts_with('#') {
            return Err(p.err(
                line,
                "",
                format!("expected a command (`#...`), got `{cmd}`"),
            ));
        }
        match cmd {
            "#camera" => {
                let from = p.point(cmd, line, ["px", "py", "pz"])?;
                let dir = p.vec3(cmd, line, ["dx", "dy", "dz"])?;
                let up = p.vec3(cmd, line, ["ux", "uy", "uz"])?;
                let ha = p.number(cmd, line, "ha")?;
                let settings = CameraSettings {
                    look_from: from,
                    look_at: from + dir,
                    up,
                    vfov_degrees: (2.0 * ha).to_degrees(),
                    width: 200,
                    height: 200,
                };
                if let Err(e) = settings.camera() {
                    return Err(p.err(line, cmd, e.to_string()));
                }
                // As in COS 426, the first camera wins.
                camera.get_or_insert(settings);
            }
            "#background" => {
                let c = p.color(cmd, line, ["r", "g", "b"])?;
                background.get_or_insert(c);
            }
            "#ambient" => {
                let c = p.color(cmd, line, ["r", "g", "b"])?;
                ambient.get_or_insert(c);
            }
            "#light_point" => {
                let intensity = p.color(cmd, line, ["r", "g", "b"])?;
                let position = p.point(cmd, line, ["px", "py", "pz"])?;
                for name in ["ca", "la", "qa"] {
                    let a = p.number(cmd, line, name)?;
                    if a < 0.0 {
                        return Err(p.err(
                            line,
                            format!("{cmd} {name}"),
                            format!("attenuation must be >= 0, got {a}"),
                        ));
                    }
                }
                lights.push(Light::Point {
                    position,
                    intensity,
                });
            }
            "#light_dir" => {
                let irradiance = p.color(cmd, line, ["r", "g", "b"])?;
                let d = p.vec3(cmd, line, ["dx", "dy", "dz"])?;
                let direction = d.try_normalize().ok_or_else(|| {
                    p.err(
                        line,
                        format!("{cmd} direction"),
                        format!("direction must be non-zero, got {d}"),
                    )
                })?;
                lights.push(Light::Directional {
                    direction,
                    irradiance,
                });
            }
            "#material" => {
                let _ambient = p.color(cmd, line, ["ar", "ag", "ab"])?;
                let diffuse = p.color(cmd, line, ["dr", "dg", "db"])?;
                let _specular = p.color(cmd, line, ["sr", "sg", "sb"])?;
                let _emission = p.color(cmd, line, ["er", "eg", "eb"])?;
                for name in ["ks", "kt", "ir"] {
                    p.number(cmd, line, name)?;
                }
                // Optional texture id and name (the 2003 files may omit them).
                if p.tokens
                    .get(p.pos)
                    .is_some_and(|t| !t.text.starts_with('#'))
                {
                    let texid = p.integer(cmd, line, "texid")?;
                    if p.tokens
                        .get(p.pos)
                        .is_some_and(|t| !t.text.starts_with('#'))
                    {
                        p.pos += 1;
                    }
                    if texid >= 0 {
                        return Err(Error::Unsupported {
                            location: Location::line(path, line),
                            what: format!("textured #material (texid {texid})"),
                        });
                    }
                }
                if diffuse.max_element() > 1.0 {
                    return Err(p.err(
                        line,
                        format!("{cmd} diffuse"),
                        format!("a diffuse colour must lie in [0, 1], got {diffuse}"),
                    ));
                }
                materials.push(RayMaterial::Diffuse(diffuse));
            }
            "#patina_material" => {
                let m = p.patina_material(cmd, line)?;
                materials.push(RayMaterial::Layered(m));
            }
            "#shape_mesh" => {
                let m = p.integer(cmd, line, "m")?;
                material_slot(&p, m, materials.len(), line, cmd)?;
                let file = p.arg(cmd, line, "file")?;
                let resolved = p.resolve(file.text);
                let mesh = Mesh::load_obj(&resolved).map_err(|e| match e {
                    Error::Io { source, .. } => p.err(
                        file.line,
                        format!("{cmd} file"),
                        format!("cannot read {}: {source}", resolved.display()),
                    ),
                    other => other,
                })?;
                meshes.push((m, mesh));
            }
            "#aging" => {
                if aging.is_some() {
                    return Err(p.err(line, cmd, "the file has a second #aging"));
                }
                aging = Some(p.aging(cmd, line)?);
            }
            "#patina_render" => {
                let mut size = resolution.unwrap_or((200, 200));
                p.render_settings(cmd, line, &mut size, &mut render)?;
                resolution = Some(size);
            }
            "#vertex" => {
                let pos = p.point(cmd, line, ["px", "py", "pz"])?;
                let n = p.vec3(cmd, line, ["nx", "ny", "nz"])?;
                let ts = p.number(cmd, line, "ts")?;
                let tt = p.number(cmd, line, "tt")?;
                vertices.push((pos, n, Vec2::new(ts, tt)));
            }
            "#shape_triangle" => {
                let m = p.integer(cmd, line, "m")?;
                let slot = material_slot(&p, m, materials.len(), line, cmd)?;
                let mut idx = [0usize; 3];
                for (k, name) in ["i0", "i1", "i2"].into_iter().enumerate() {
                    let i = p.integer(cmd, line, name)?;
                    idx[k] = usize::try_from(i)
                        .ok()
                        .filter(|&i| i < vertices.len())
                        .ok_or_else(|| {
                            p.err(
                                line,
                                format!("{cmd} {name}"),
                                format!(
                                    "vertex index {i} out of range ({} vertices defined so far)",
                                    vertices.len()
                                ),
                            )
                        })?;
                }
                if triangles.len() <= slot {
                    triangles.resize(slot + 1, Vec::new());
                }
                triangles[slot].push(idx);
            }
            "#shape_sphere" => {
                let m = p.integer(cmd, line, "m")?;
                material_slot(&p, m, materials.len(), line, cmd)?;
                let center = p.point(cmd, line, ["cx", "cy", "cz"])?;
                let radius = p.number(cmd, line, "r")?;
                if radius <= 0.0 {
                    return Err(p.err(
                        line,
                        format!("{cmd} r"),
                        format!("radius must be > 0, got {radius}"),
                    ));
                }
                if let Err(m) = check_reach(center.abs().max_element() + radius) {
                    return Err(p.err(
                        line,
                        format!("{cmd} r"),
                        format!(
                            "a sphere of radius {} at {} {m}",
                            number(radius),
                            vector(center)
                        ),
                    ));
                }
                spheres.push((m, Sphere { center, radius }));
            }
            other => {
                return Err(Error::Unsupported {
                    location: Location::line(path, line),
                    what: format!(
                    "command `{other}` (supported: #camera, #background, #ambient, #light_point, \
                         #light_dir, #material, #vertex, #shape_triangle, #shape_sphere; Patina's \
                         #patina_material, #shape_mesh, #aging, #patina_render)"
                ),
                })
            }
        }
    }

    let mut camera = camera
        .ok_or_else(|| Error::parse(Location::file(path), "#camera", "the file has no #camera"))?;
    if let Some((w, h)) = resolution {
        camera.width = w;
        camera.height = h;
    }
    if let Some(radiance) = background {
        lights.push(Light::Sky { radiance });
    }
    if let Some(radiance) = ambient {
        lights.push(Light::Ambient { radiance });
    }
    let mut scene_materials = vec![NamedMaterial {
        name: "default".to_owned(),
        material: Material::Diffuse {
            albedo: Vec3::splat(0.5),
        },
    }];
    scene_materials.extend(
        materials
            .into_iter()
            .enumerate()
            .map(|(i, m)| NamedMaterial {
                name: format!("material{i}"),
                material: match m {
                    RayMaterial::Diffuse(albedo) => Material::Diffuse { albedo },
                    RayMaterial::Layered(l) => Material::Layered(l),
                },
            }),
    );

    let mut objects = Vec::new();
    for (slot, tris) in triangles.iter().enumerate() {
        if tris.is_empty() {
            continue;
        }
        // Each mesh gets its own compact vertex array.
        let mut remap = vec![u32::MAX; vertices.len()];
        let (mut pos, mut nor, mut uv, mut out) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for t in tris {
            let mut tri = [0u32; 3];
            for (k, &v) in t.iter().enumerate() {
                if remap[v] == u32::MAX {
                    remap[v] = pos.len() as u32;
                    pos.push(vertices[v].0);
                    nor.push(vertices[v].1);
                    uv.push(vertices[v].2);
                }
                tri[k] = remap[v];
            }
            out.push(tri);
        }
        let mesh = Mesh::new(pos, Some(nor), Some(uv), out).map_err(|e| Error::Mesh {
            location: Location::file(path),
            message: e.to_string(),
        })?;
        objects.push(Object {
            name: if slot == 0 {
                "triangles".to_owned()
            } else {
                format!("triangles_material{}", slot - 1)
            },
            shape: Shape::Mesh(mesh),
            material: slot,
        });
    }
    for (i, (m, mesh)) in meshes.into_iter().enumerate() {
        objects.push(Object {
            name: format!("mesh{i}"),
            shape: Shape::Mesh(mesh),
            material: (m + 1) as usize,
        });
    }
    for (i, (m, s)) in spheres.into_iter().enumerate() {
        objects.push(Object {
            name: format!("sphere{i}"),
            shape: Shape::Sphere(s),
            material: (m + 1) as usize,
        });
    }

    Ok(Scene {
        path: path.to_path_buf(),
        camera,
        lights,
        materials: scene_materials,
        objects,
        aging,
        render,
    })
}

/// A distance from the origin along an axis against [`MAX_COORDINATE`].
fn check_reach(reach: f32) -> std::result::Result<(), String> {
    if reach <= MAX_COORDINATE {
        Ok(())
    } else {
        Err(format!(
            "lies beyond the {MAX_COORDINATE:e} limit on world coordinates"
        ))
    }
}

/// The scene material slot of `.ray` material index `m` (-1 = default).
fn material_slot(p: &Parser<'_>, m: i64, defined: usize, line: usize, cmd: &str) -> Result<usize> {
    if m == -1 {
        return Ok(0);
    }
    match usize::try_from(m) {
        Ok(i) if i < defined => Ok(i + 1),
        _ => Err(p.err(
            line,
            format!("{cmd} m"),
            format!(
                "material {m} is not defined ({defined} #material commands so far; -1 = default)"
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unsupported_commands_name_their_line() {
        let text = "#camera 0 0 5  0 0 -1  0 1 0  0.5\n\n#shape_box -1 0 0 0 1 1 1\n";
        let e = parse(text, Path::new("s.ray")).unwrap_err();
        assert!(matches!(e, Error::Unsupported { .. }), "{e}");
        assert_eq!(e.location().unwrap().line, Some(3));
        assert!(e.to_string().contains("#shape_box"), "{e}");
    }

    #[test]
    fn missing_and_bad_arguments_are_errors() {
        let e = parse(
            "#camera 0 0 5 0 0 -1 0 1 0\n#background 1 1 1",
            Path::new("s.ray"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("ha"), "{e}");
        assert_eq!(e.location().unwrap().line, Some(2));
        let e = parse("#camera 0 0 5 0 0 -1 0 1 zero 0.5", Path::new("s.ray")).unwrap_err();
        assert!(
            e.to_string().contains("zero") && e.to_string().contains("uz"),
            "{e}"
        );
        let e = parse(
            "#camera 0 0 5 0 0 -1 0 1 0 0.5\n#vertex 0 0 0 0 0 1 0 0\n#shape_triangle -1 0 0 7",
            Path::new("s.ray"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("out of range"), "{e}");
        assert_eq!(e.location().unwrap().line, Some(3));
    }

    fn data(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(name)
    }

    #[test]
    fn patina_extension_imports_to_the_scene_model() {
        let dir = std::env::temp_dir().join(format!("patina-ray-ext-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("p.toml"),
            "program = [{ op = \"coat\", layer = \"cuprite\", amount = 1 }]\n",
        )
        .unwrap();
        let obj = data("quad.obj");
        let text = format!(
            "#camera 0 1 5  0 0 -1  0 1 0  0.4\n\
             #material 0 0 0  0.5 0.5 0.5  0 0 0  0 0 0  0 0 1\n\
             #patina_material substrate copper coupling pharr layer cuprite 0.8\n\
               layer brochantite aging\n\
             #patina_material substrate_albedo 0.2 0.3 0.4 layer atacamite 2.5\n\
             #shape_mesh 1 {}\n\
             #shape_sphere 2 0 1 0 0.5\n\
             #aging environment marine years 1,10 seed 3 space screen map_size 64 32\n\
               exposure_rays 8 max_distance inf accessibility true gutter 1 program p.toml\n\
             #patina_render resolution 80 60 spp 4 max_depth 2 seed 9\n",
            obj.display()
        );
        let s = parse(&text, &dir.join("s.ray")).unwrap();
        assert_eq!((s.camera.width, s.camera.height), (80, 60));
        assert_eq!((s.render.spp, s.render.max_depth, s.render.seed), (4, 2, 9));
        let Material::Layered(l) = &s.materials[2].material else {
            panic!("{:?}", s.materials[2])
        };
        assert_eq!(l.substrate, Substrate::Preset("copper".into()));
        assert_eq!(l.coupling, Coupling::Pharr);
        assert_eq!(l.layers.len(), 2);
        assert_eq!(l.layers[0].thickness, Thickness::Constant(0.8));
        assert_eq!(l.layers[1].thickness, Thickness::Aging);
        let Material::Layered(l) = &s.materials[3].material else {
            panic!("layered")
        };
        assert_eq!(l.substrate, Substrate::Diffuse(Vec3::new(0.2, 0.3, 0.4)));
        assert_eq!(l.coupling, Coupling::Physical);
        // The mesh object binds material 1 (slot 2), the sphere material 2 (slot 3).
        assert_eq!(s.objects.len(), 2);
        assert!(matches!(s.objects[0].shape, Shape::Mesh(_)));
        assert_eq!((s.objects[0].material, s.objects[1].material), (2, 3));
        assert_eq!(s.aged_mesh_objects(), vec![0]);
        let a = s.aging.unwrap();
        assert_eq!(a.environment, Some(super::super::Environment::Marine));
        assert_eq!(a.years, [1.0, 10.0]);
        assert_eq!(
            (a.seed, a.map_size, a.space),
            (3, (64, 32), BakeSpace::Screen)
        );
        assert_eq!((a.exposure_rays, a.accessibility, a.gutter), (8, true, 1));
        assert!(a.max_distance.is_infinite());
        assert_eq!(a.program.unwrap().steps().len(), 1);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn patina_extension_errors_name_line_and_key() {
        let cam = "#camera 0 1 5  0 0 -1  0 1 0  0.4\n";
        for (body, line, words) in [
            ("#patina_material layer cuprite -1\n", 2, "-1"),
            ("#patina_material layer cuprite thick.exr\n", 2, "thick.exr"),
            ("#patina_material coupling glossy\n", 2, "glossy"),
            ("#patina_material\n  shine 3\n", 3, "unknown key `shine`"),
            ("#patina_material substrate_albedo 0.2 1.5 0\n", 2, "[0, 1]"),
            (
                "#patina_material layer cuprite\n#shape_sphere 0 0 0 0 1\n",
                3,
                "layer thickness",
            ),
            ("#aging years 1,5\n", 2, "environment"),
            ("#aging environment urban\n", 2, "missing `years`"),
            ("#aging environment urban years 5,1\n", 2, "ascending"),
            ("#aging environment moon years 5\n", 2, "moon"),
            (
                "#aging environment urban years 5 program none.toml\n",
                2,
                "none.toml",
            ),
            ("#aging\n", 2, "environment"),
            ("#patina_render spp 0\n", 2, "spp"),
            ("#patina_render resolution 10\n", 2, "resolution height"),
            ("#shape_mesh -1 missing.obj\n", 2, "missing.obj"),
        ] {
            let e = parse(&format!("{cam}{body}"), Path::new("x.ray")).unwrap_err();
            assert_eq!(e.location().unwrap().line, Some(line), "{body}: {e}");
            assert!(e.to_string().contains(words), "{body}: {e}");
        }
    }
}
