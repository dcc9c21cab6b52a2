//! The paper's pipeline, end to end: a [`Scene`] in, renders out.
//!
//! 0. [`generate_missing_uvs`] gives every mesh that texture-space aging needs UVs for and
//!    that has none a generated atlas ([`crate::geometry::atlas`]);
//! 1. [`Scene::bake_geometry`] bakes incline and exposure once per geometry;
//! 2. [`age`] grows the layer thickness maps for one age from those maps;
//! 3. [`surface_materials`] binds every scene material to `patina_core` presets and its layers
//!    to constants, EXR maps or the aged maps;
//! 4. [`render_scene`] path-traces the image.
//!
//! Each step is callable alone; the `patina age` command runs them all.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use patina_core::bsdf::{self, LayeredMaterial, SpecularCoupling};
use patina_core::materials::{self, Preset};
use patina_maps::program::Grown;
use patina_maps::{GeomMaps, LayerMaps, Mineral};

use crate::bake::Progress;
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::{generate_atlas, AtlasOptions, World};
use crate::render::sheet::contact_sheet;
use crate::render::{
    self, Film, LayerThickness, MapSpace, RenderInput, RenderSettings, RenderStats, SurfaceMaterial,
};
use crate::scene::{self, BakeSpace, BakedGeometry, Material, Scene, Shape, Thickness};

/// The thickness maps of one aged surface and the mineral of each layer (bottom first).
#[derive(Clone, Debug)]
pub struct AgedLayers {
    /// Thickness per layer, µm.
    pub maps: Arc<LayerMaps>,
    /// The mineral of each layer.
    pub minerals: Vec<Mineral>,
}

impl AgedLayers {
    fn from_grown(g: Grown) -> Self {
        AgedLayers {
            maps: Arc::new(g.layers),
            minerals: g.minerals,
        }
    }

    /// Index of the layer made of the mineral preset `name`, if grown.
    #[must_use]
    pub fn layer_named(&self, name: &str) -> Option<usize> {
        self.minerals.iter().position(|m| m.name() == name)
    }
}

/// The aged layer maps of one age.
#[derive(Clone, Debug)]
pub enum AgedMaps {
    /// No aging (layers marked `"aging"` get zero thickness).
    None,
    /// Texture-space maps per aged mesh object: `(object index, maps)`.
    Texture(Vec<(usize, AgedLayers)>),
    /// One set of maps for the camera's view.
    Screen(AgedLayers),
}

impl AgedMaps {
    /// The aged maps that apply to `object`, and how to look them up.
    fn for_object(&self, object: usize, camera: &Camera) -> Option<(&AgedLayers, MapSpace)> {
        match self {
            AgedMaps::None => None,
            AgedMaps::Texture(v) => v
                .iter()
                .find(|(o, _)| *o == object)
                .map(|(_, a)| (a, MapSpace::Texture)),
            AgedMaps::Screen(a) => Some((a, MapSpace::Screen(*camera))),
        }
    }
}

/// The scene's environment preset as `patina_maps`'.
#[must_use]
pub fn environment(e: scene::Environment) -> patina_maps::Environment {
    match e {
        scene::Environment::Urban => patina_maps::Environment::Urban,
        scene::Environment::Marine => patina_maps::Environment::Marine,
        scene::Environment::Rural => patina_maps::Environment::Rural,
    }
}

/// The objects [`generate_missing_uvs`] would give an atlas: aged meshes without UVs, when the
/// scene ages in texture space.
#[must_use]
pub fn objects_needing_uvs(scene: &Scene) -> Vec<usize> {
    match &scene.aging {
        Some(a) if a.space == BakeSpace::Texture => scene
            .aged_mesh_objects()
            .into_iter()
            .filter(|&i| matches!(&scene.objects[i].shape, Shape::Mesh(m) if m.uvs.is_none()))
            .collect(),
        _ => Vec::new(),
    }
}

/// Gives every object of [`objects_needing_uvs`] a UV atlas packed for the `[aging]` map size
/// and gutter, and returns those objects. Screen-space aging needs no UVs and changes nothing.
/// The error names the object and its mesh file when an atlas cannot be made.
pub fn generate_missing_uvs(scene: &mut Scene) -> Result<Vec<usize>> {
    let objects = objects_needing_uvs(scene);
    let Some(aging) = &scene.aging else {
        return Ok(objects);
    };
    let options = AtlasOptions::new(aging.map_size.0, aging.map_size.1, aging.gutter);
    for &i in &objects {
        let object = &mut scene.objects[i];
        let Shape::Mesh(mesh) = &mut object.shape else {
            continue;
        };
        let atlas = generate_atlas(mesh, &options).map_err(|e| {
            let what = format!("object `{}` (object {i})", object.name);
            match e {
                Error::Mesh { location, message } => Error::Mesh {
                    location,
                    message: format!("{what}: {message}"),
                },
                other => Error::Mesh {
                    location: Location::file(&scene.path),
                    message: format!("{what}: {other}"),
                },
            }
        })?;
        *mesh = atlas.mesh;
    }
    Ok(objects)
}

/// Writes the meshes of `objects` (those [`generate_missing_uvs`] gave an atlas) as
/// `atlas_<object name>.obj` under `out`, so that the texture-space maps written beside them
/// can be used with the UVs they were baked for.
pub fn write_atlas_meshes(scene: &Scene, objects: &[usize], out: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for &i in objects {
        if let Some(Shape::Mesh(mesh)) = scene.objects.get(i).map(|o| &o.shape) {
            let path = out.join(format!("atlas_{}.obj", scene.objects[i].name));
            mesh.write_obj(&path)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// Grows the layer maps of age `years` from the baked geometry: the environment preset (if
/// any) to that age, then the growth program (if any).
pub fn age(scene: &Scene, baked: &BakedGeometry, years: f32) -> Result<AgedMaps> {
    let aging = scene
        .aging
        .as_ref()
        .ok_or_else(|| Error::invalid("aging", "the scene has no [aging] table"))?;
    let grow = |geom: &GeomMaps| -> Result<AgedLayers> {
        let start = match aging.environment {
            Some(e) => environment(e)
                .age(years, geom, aging.seed)
                .map_err(|e| Error::invalid("aging", format!("{} years: {e}", years)))?
                .into(),
            None => Grown::bare(geom.width(), geom.height()),
        };
        let grown = match &aging.program {
            Some(p) => p
                .run(start, geom, aging.seed)
                .map_err(|e| Error::invalid("aging", e.to_string()))?,
            None => start,
        };
        Ok(AgedLayers::from_grown(grown))
    };
    Ok(match baked {
        BakedGeometry::Screen(geom) => AgedMaps::Screen(grow(geom)?),
        BakedGeometry::Texture(per_object) => AgedMaps::Texture(
            per_object
                .iter()
                .map(|(o, geom)| Ok((*o, grow(geom)?)))
                .collect::<Result<_>>()?,
        ),
    })
}

/// The renderer's coupling enum from the scene's.
#[must_use]
pub fn coupling(c: scene::Coupling) -> SpecularCoupling {
    match c {
        scene::Coupling::Physical => SpecularCoupling::Physical,
        scene::Coupling::DorseyHanrahan => SpecularCoupling::DorseyHanrahan,
        scene::Coupling::Pharr => SpecularCoupling::Pharr,
        scene::Coupling::RatioSquared => SpecularCoupling::RatioSquared,
    }
}

/// One [`SurfaceMaterial`] per scene object, bound to presets, constants, EXR maps and `aged`.
///
/// Shorthand for [`bind_materials`] over fresh [`material_models`]; when rendering several ages,
/// build the models once and bind them per age.
pub fn surface_materials(
    scene: &Scene,
    camera: &Camera,
    aged: &AgedMaps,
) -> Result<Vec<SurfaceMaterial>> {
    bind_materials(scene, &material_models(scene)?, camera, aged)
}

/// An error in material `name` of the scene, at `field`.
fn material_error(scene: &Scene, name: &str, field: &str, message: String) -> Error {
    Error::parse(
        Location::file(&scene.path),
        format!("materials.{name}.{field}"),
        message,
    )
}

/// The `patina_core` model of every scene material, in `scene.materials` order: presets looked
/// up and validated, albedo tables built (the costly, age-independent part of binding).
pub fn material_models(scene: &Scene) -> Result<Vec<LayeredMaterial<Vec3>>> {
    scene
        .materials
        .iter()
        .map(|named| {
            let fail =
                |field: &str, message: String| material_error(scene, &named.name, field, message);
            let (substrate, layers, coupling_model, field) = match &named.material {
                Material::Diffuse { albedo } => (
                    bsdf::Substrate::Diffuse { albedo: *albedo },
                    Vec::new(),
                    SpecularCoupling::Physical,
                    "albedo",
                ),
                Material::Conductor(c) => {
                    let (eta, k) = match &c.ior {
                        scene::ConductorIor::Complex { eta, k } => (*eta, *k),
                        scene::ConductorIor::Preset(name) => {
                            let p = conductor_preset(name).map_err(|m| fail("preset", m))?;
                            (p.eta, p.k)
                        }
                    };
                    let substrate = bsdf::Substrate::Conductor {
                        eta,
                        k,
                        alpha: c.roughness,
                    };
                    (
                        substrate,
                        Vec::new(),
                        SpecularCoupling::Physical,
                        "conductor",
                    )
                }
                Material::Layered(l) => {
                    let substrate = match &l.substrate {
                        scene::Substrate::Diffuse(albedo) => {
                            bsdf::Substrate::Diffuse { albedo: *albedo }
                        }
                        scene::Substrate::Preset(name) => conductor_preset(name)
                            .map_err(|m| fail("substrate", m))?
                            .substrate(),
                    };
                    let mut layers = Vec::with_capacity(l.layers.len());
                    for (i, layer) in l.layers.iter().enumerate() {
                        let field = format!("layers[{i}].preset");
                        match materials::by_name(&layer.preset) {
                            Some(Preset::Layer(p)) => layers.push(p.layer()),
                            Some(Preset::Conductor(_)) => {
                                return Err(fail(
                                    &field,
                                    format!("`{}` is a metal, not a layer mineral", layer.preset),
                                ))
                            }
                            None => {
                                return Err(fail(
                                    &field,
                                    format!(
                                        "unknown preset `{}` (known: {})",
                                        layer.preset,
                                        materials::NAMES.join(", ")
                                    ),
                                ))
                            }
                        }
                    }
                    (substrate, layers, coupling(l.coupling), "layers")
                }
            };
            LayeredMaterial::new(substrate, &layers, coupling_model)
                .map_err(|e| fail(field, e.to_string()))
        })
        .collect()
}

/// Binds each object's material model (from [`material_models`]) to its thickness sources:
/// constants, EXR maps, or the aged maps of `aged`.
pub fn bind_materials(
    scene: &Scene,
    models: &[LayeredMaterial<Vec3>],
    camera: &Camera,
    aged: &AgedMaps,
) -> Result<Vec<SurfaceMaterial>> {
    let mut out = Vec::with_capacity(scene.objects.len());
    // EXR thickness maps are read once even when several objects share them.
    let mut loaded: Vec<(std::path::PathBuf, Arc<LayerMaps>, Vec<String>)> = Vec::new();
    for (index, object) in scene.objects.iter().enumerate() {
        let (named, model) = scene
            .materials
            .get(object.material)
            .zip(models.get(object.material))
            .ok_or_else(|| {
                Error::invalid(
                    "material",
                    format!("object {} has no material", object.name),
                )
            })?;
        let fail =
            |field: &str, message: String| material_error(scene, &named.name, field, message);
        let Material::Layered(l) = &named.material else {
            out.push(SurfaceMaterial::bare(model.clone()));
            continue;
        };
        let mut sources = Vec::with_capacity(l.layers.len());
        let mut maps: Option<(Arc<LayerMaps>, MapSpace)> = None;
        let aged_here = aged.for_object(index, camera);
        for (i, layer) in l.layers.iter().enumerate() {
            let source = match &layer.thickness {
                Thickness::Constant(d) => LayerThickness::Constant(*d),
                Thickness::Aging => match aged_here {
                    None => LayerThickness::Constant(0.0),
                    Some((a, space)) => {
                        let mineral = a.layer_named(&layer.preset);
                        bind_maps(&mut maps, &a.maps, space, &|f, m| fail(f, m))?;
                        // A mineral the environment does not grow stays at zero.
                        mineral.map_or(LayerThickness::Constant(0.0), LayerThickness::Map)
                    }
                },
                Thickness::Map(path) => {
                    if let Shape::Mesh(m) = &object.shape {
                        if m.uvs.is_none() {
                            let file = m
                                .source
                                .as_ref()
                                .map_or_else(String::new, |p| format!(" ({})", p.display()));
                            return Err(fail(
                                &format!("layers[{i}].thickness_map"),
                                format!(
                                    "{} is looked up by UVs, but the mesh of object `{}`{file} \
                                     has none (a generated atlas could not match a map made \
                                     for another layout)",
                                    path.display(),
                                    object.name
                                ),
                            ));
                        }
                    }
                    let (file_maps, names) = load_map(&mut loaded, path)?;
                    let layer_index = match names.iter().position(|n| *n == layer.preset) {
                        Some(j) => j,
                        None if file_maps.layer_count() == 1 => 0,
                        None => {
                            return Err(fail(
                                &format!("layers[{i}].thickness_map"),
                                format!(
                                    "{} has layers {names:?} and none is `{}`",
                                    path.display(),
                                    layer.preset
                                ),
                            ))
                        }
                    };
                    bind_maps(&mut maps, &file_maps, MapSpace::Texture, &|f, m| fail(f, m))?;
                    LayerThickness::Map(layer_index)
                }
            };
            sources.push(source);
        }
        out.push(SurfaceMaterial::new(model.clone(), &sources, maps)?);
    }
    Ok(out)
}

/// Records that a material reads `layers`; one material may read only one set of maps.
fn bind_maps(
    slot: &mut Option<(Arc<LayerMaps>, MapSpace)>,
    layers: &Arc<LayerMaps>,
    space: MapSpace,
    fail: &dyn Fn(&str, String) -> Error,
) -> Result<()> {
    match slot {
        None => {
            *slot = Some((layers.clone(), space));
            Ok(())
        }
        Some((existing, _)) if Arc::ptr_eq(existing, layers) => Ok(()),
        Some(_) => Err(fail(
            "layers",
            "all mapped layers of one material must come from the same maps (one EXR file, or \
             the aging maps)"
                .to_string(),
        )),
    }
}

fn load_map(
    cache: &mut Vec<(std::path::PathBuf, Arc<LayerMaps>, Vec<String>)>,
    path: &Path,
) -> Result<(Arc<LayerMaps>, Vec<String>)> {
    if let Some((_, m, n)) = cache.iter().find(|(p, _, _)| p == path) {
        return Ok((m.clone(), n.clone()));
    }
    let (maps, names) = patina_maps::io::read_layer_maps_exr(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })?;
    let maps = Arc::new(maps);
    cache.push((path.to_path_buf(), maps.clone(), names.clone()));
    Ok((maps, names))
}

fn conductor_preset(name: &str) -> std::result::Result<materials::ConductorPreset, String> {
    match materials::by_name(name) {
        Some(Preset::Conductor(c)) => Ok(c),
        Some(Preset::Layer(_)) => Err(format!("`{name}` is a layer mineral, not a metal")),
        None => Err(format!(
            "unknown preset `{name}` (known: {})",
            materials::NAMES.join(", ")
        )),
    }
}

/// Renders the scene with the given materials (from [`surface_materials`]).
pub fn render_scene(
    scene: &Scene,
    world: &World,
    camera: &Camera,
    materials: &[SurfaceMaterial],
    settings: RenderSettings,
    progress: Progress<'_>,
) -> Result<(Film, RenderStats)> {
    let input = RenderInput {
        world,
        camera,
        lights: &scene.lights,
        materials,
        max_depth: scene.render.max_depth,
        light_sampling: scene.render.light_sampling,
    };
    render::render(&input, settings, progress)
}

/// Wall-clock time and rays of one pipeline stage.
#[derive(Clone, Debug, PartialEq)]
pub struct StageTiming {
    /// Stage name (`bake`, `age`, `render`).
    pub name: String,
    /// Rays traced (0 for stages that trace none).
    pub rays: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

impl StageTiming {
    /// One line: `bake: N rays, S s, M Mrays/s; ...`.
    #[must_use]
    pub fn summary(stages: &[StageTiming]) -> String {
        stages
            .iter()
            .map(|s| {
                format!(
                    "{}: {} rays, {:.2} s, {:.1} Mrays/s",
                    s.name,
                    s.rays,
                    s.seconds,
                    s.rays as f64 / s.seconds.max(1e-9) / 1e6
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    }
}

/// What [`age_and_render`] wrote and how long it took.
#[derive(Clone, Debug)]
pub struct AgingReport {
    /// One PNG per age (an EXR beside each).
    pub frames: Vec<PathBuf>,
    /// The labelled contact sheet.
    pub contact_sheet: PathBuf,
    /// The frames as a looping animated GIF, oldest last (`aging.gif`).
    pub animation: PathBuf,
    /// Timings of the bake, aging and render stages.
    pub stages: Vec<StageTiming>,
}

/// Progress of a long pipeline: `(stage label, done, total)`, called from worker threads.
pub type PipelineProgress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

/// Bakes once, then ages and renders every age of the scene's `[aging]` table, writing under
/// `out`: the geometry maps (EXR and false-colour PNGs), per age the thickness maps (EXR) and
/// the frame (PNG + EXR), and a labelled contact sheet crediting `credit`.
pub fn age_and_render(
    scene: &Scene,
    out: &Path,
    credit: &str,
    progress: PipelineProgress<'_>,
) -> Result<AgingReport> {
    let aging = scene.aging.as_ref().ok_or_else(|| {
        Error::invalid(
            "aging",
            format!("{} has no [aging] table", scene.path.display()),
        )
    })?;
    if let Some(bad) = aging.years.iter().find(|y| !(y.is_finite() && **y >= 0.0)) {
        return Err(Error::invalid(
            "years",
            format!("ages must be finite and >= 0, got {bad}"),
        ));
    }
    std::fs::create_dir_all(out).map_err(|source| Error::CreateDir {
        path: out.to_path_buf(),
        source,
    })?;
    let with_uvs;
    let scene = if objects_needing_uvs(scene).is_empty() {
        scene
    } else {
        let mut s = scene.clone();
        let objects = generate_missing_uvs(&mut s)?;
        write_atlas_meshes(&s, &objects, out)?;
        with_uvs = s;
        &with_uvs
    };
    let world = scene.build_world();
    let camera = scene.camera.camera()?;
    let (baked, bake_stage) = bake_timed(scene, &world, &|d, t| progress("bake", d, t))?;
    write_geometry(&baked, scene, out)?;
    let settings = RenderSettings {
        spp: scene.render.spp,
        seed: scene.render.seed,
    };
    // Material models do not depend on the age: build them (and their albedo tables) once.
    let models = material_models(scene)?;
    let (mut render_rays, mut render_seconds, mut age_seconds) = (0u64, 0f64, 0f64);
    let mut frames = Vec::new();
    let mut thumbnails = Vec::new();
    for &y in &aging.years {
        let t = Instant::now();
        let aged = age(scene, &baked, y)?;
        age_seconds += t.elapsed().as_secs_f64();
        // A scene with only a growth program has one state, not an age: its files say so.
        let tag = match aging.environment {
            Some(_) => format!("{}y", years_label(y)),
            None => "program".to_string(),
        };
        write_aged(&aged, out, &tag)?;
        let materials = bind_materials(scene, &models, &camera, &aged)?;
        let unit = if y == 1.0 { "year" } else { "years" };
        let label = if aging.environment.is_some() {
            format!("{} {unit}", years_label(y))
        } else {
            "program".to_string()
        };
        let (film, stats) = render_scene(scene, &world, &camera, &materials, settings, &|d, t| {
            progress(&label, d, t)
        })?;
        render_rays += stats.rays;
        render_seconds += stats.seconds;
        let path = match aging.environment {
            Some(_) => out.join(format!("age_{}.png", years_label(y))),
            None => out.join("program.png"),
        };
        film.write_png(&path, 1.0)?;
        film.write_exr(&path.with_extension("exr"))?;
        frames.push(path);
        thumbnails.push((film.to_srgb8(1.0), label.to_uppercase()));
    }
    let title = match (aging.environment, &aging.program) {
        (Some(e), None) => format!("COPPER AGING, {} AIR", env_label(e)),
        (Some(e), Some(_)) => format!("COPPER AGING, {} AIR + PROGRAM", env_label(e)),
        (None, _) => "COPPER, GROWTH PROGRAM".to_string(),
    };
    let sheet = contact_sheet(
        &thumbnails,
        camera.width(),
        camera.height(),
        thumbnails.len().min(6) as u32,
        &title,
        credit,
    )?;
    let contact_sheet = out.join("contact_sheet.png");
    sheet.write_png(&contact_sheet)?;
    // The aging as a moving picture: about three seconds whatever the frame count, the final
    // age held for a second and a half before the loop starts again.
    let animation = out.join("aging.gif");
    let frames_rgb: Vec<Vec<u8>> = thumbnails.iter().map(|(rgb, _)| rgb.clone()).collect();
    let delay = (3000 / frames_rgb.len().max(1) as u32).clamp(60, 800);
    render::film::write_rgb8_gif(
        &animation,
        camera.width(),
        camera.height(),
        &frames_rgb,
        delay,
        1500,
    )?;
    Ok(AgingReport {
        frames,
        contact_sheet,
        animation,
        stages: vec![
            bake_stage,
            StageTiming {
                name: "age".into(),
                rays: 0,
                seconds: age_seconds,
            },
            StageTiming {
                name: "render".into(),
                rays: render_rays,
                seconds: render_seconds,
            },
        ],
    })
}

fn env_label(e: scene::Environment) -> &'static str {
    match e {
        scene::Environment::Urban => "URBAN",
        scene::Environment::Marine => "MARINE",
        scene::Environment::Rural => "RURAL",
    }
}

/// [`Scene::bake_geometry`] with its timing; the ray count is exposure rays per baked point
/// (covered pixels in screen space; chart texels in texture space, whose gutters cost none).
pub fn bake_timed(
    scene: &Scene,
    world: &World,
    progress: Progress<'_>,
) -> Result<(BakedGeometry, StageTiming)> {
    let start = Instant::now();
    let (baked, points) = scene.bake_geometry_counted(world, progress)?;
    let rays_per_point = u64::from(scene.aging.as_ref().map_or(0, |a| a.exposure_rays));
    Ok((
        baked,
        StageTiming {
            name: "bake".into(),
            rays: points * rays_per_point,
            seconds: start.elapsed().as_secs_f64(),
        },
    ))
}

/// `5` for 5.0, `2.5` for 2.5.
#[must_use]
pub fn years_label(y: f32) -> String {
    if y.fract() == 0.0 {
        format!("{y:.0}")
    } else {
        format!("{y}")
    }
}

fn maps_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

/// Writes baked geometry maps under `out` (EXR plus false-colour incline/exposure PNGs).
pub fn write_geometry(baked: &BakedGeometry, scene: &Scene, out: &Path) -> Result<()> {
    let write = |g: &GeomMaps, stem: String| -> Result<()> {
        let exr = out.join(format!("{stem}.exr"));
        patina_maps::io::write_geom_maps_exr(&exr, g).map_err(|e| maps_error(&exr, e))?;
        for (name, map, lo, hi) in [
            ("incline", &g.incline, -1.0, 1.0),
            ("exposure", &g.exposure, 0.0, 1.0),
        ] {
            let png = out.join(format!("{stem}_{name}.png"));
            patina_maps::io::write_false_colour_png(&png, map, lo, hi, Some(&g.coverage))
                .map_err(|e| maps_error(&png, e))?;
        }
        Ok(())
    };
    match baked {
        BakedGeometry::Screen(g) => write(g, "geometry_screen".into()),
        BakedGeometry::Texture(v) => {
            for (o, g) in v {
                write(g, format!("geometry_{}", scene.objects[*o].name))?;
            }
            Ok(())
        }
    }
}

/// Writes the thickness maps of one state under `out` (one EXR per aged surface), named
/// `thickness_<surface>_<tag>.exr`; `tag` is `"20y"` for an age, `"program"` for a scene grown only
/// by its growth program.
pub fn write_aged(aged: &AgedMaps, out: &Path, tag: &str) -> Result<()> {
    let write = |a: &AgedLayers, stem: String| -> Result<()> {
        let exr = out.join(format!("{stem}.exr"));
        let names: Vec<&str> = a.minerals.iter().map(|m| m.name()).collect();
        patina_maps::io::write_layer_maps_exr(&exr, &a.maps, &names)
            .map_err(|e| maps_error(&exr, e))
    };
    match aged {
        AgedMaps::None => Ok(()),
        AgedMaps::Screen(a) => write(a, format!("thickness_screen_{tag}")),
        AgedMaps::Texture(v) => {
            for (o, a) in v {
                write(a, format!("thickness_object{o}_{tag}"))?;
            }
            Ok(())
        }
    }
}
