//! The paper's pipeline, end to end: a [`Scene`] in, renders out.
//!
//! 1. [`Scene::bake_geometry`] bakes incline and exposure once per geometry;
//! 2. [`age`] grows the layer thickness maps for one age from those maps;
//! 3. [`surface_materials`] binds every scene material to `patina_core` presets and its layers
//!    to constants, EXR maps or the aged maps;
//! 4. [`render_scene`] path-traces the image.
//!
//! Each step is callable alone; the `patina age` command runs them all.

use std::path::Path;
use std::sync::Arc;

use glam::Vec3;
use patina_core::bsdf::{self, LayeredMaterial, SpecularCoupling};
use patina_core::materials::{self, Preset};
use patina_maps::{Aged, LayerMaps, Mineral};

use crate::bake::Progress;
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::World;
use crate::render::{
    self, Film, LayerThickness, MapSpace, RenderInput, RenderSettings, RenderStats, SurfaceMaterial,
};
use crate::scene::{self, BakedGeometry, Material, Scene, Thickness};

/// The thickness maps of one aged surface and the mineral of each layer (bottom first).
#[derive(Clone, Debug)]
pub struct AgedLayers {
    /// Thickness per layer, µm.
    pub maps: Arc<LayerMaps>,
    /// The mineral of each layer.
    pub minerals: &'static [Mineral],
}

impl AgedLayers {
    fn from_aged(a: Aged) -> Self {
        AgedLayers {
            maps: Arc::new(a.layers),
            minerals: a.minerals,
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

/// Grows the layer maps of age `years` from the baked geometry.
pub fn age(scene: &Scene, baked: &BakedGeometry, years: f32) -> Result<AgedMaps> {
    let aging = scene
        .aging
        .as_ref()
        .ok_or_else(|| Error::invalid("aging", "the scene has no [aging] table"))?;
    let env = environment(aging.environment);
    let grow = |geom| {
        env.age(years, geom, aging.seed)
            .map(AgedLayers::from_aged)
            .map_err(|e| Error::invalid("aging", format!("{} years: {e}", years)))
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

/// The scene's lights in the renderer's form, and the total sky radiance.
///
/// The `.ray` format's ambient term becomes part of the constant sky: the physically based
/// reading of "light arriving from everywhere".
pub fn render_lights(scene: &Scene) -> Result<(Vec<render::Light>, Vec3)> {
    let mut lights = Vec::new();
    let mut sky = Vec3::ZERO;
    for l in &scene.lights {
        match *l {
            scene::Light::Point {
                position,
                intensity,
            } => lights.push(render::Light::point(position, intensity)?),
            scene::Light::Directional {
                direction,
                irradiance,
            } => lights.push(render::Light::directional(-direction, irradiance)?),
            scene::Light::Sky { radiance } | scene::Light::Ambient { radiance } => sky += radiance,
        }
    }
    Ok((lights, sky))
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
pub fn surface_materials(
    scene: &Scene,
    camera: &Camera,
    aged: &AgedMaps,
) -> Result<Vec<SurfaceMaterial>> {
    let mut out = Vec::with_capacity(scene.objects.len());
    // EXR thickness maps are read once even when several objects share them.
    let mut loaded: Vec<(std::path::PathBuf, Arc<LayerMaps>, Vec<String>)> = Vec::new();
    for (index, object) in scene.objects.iter().enumerate() {
        let named = scene.material_of(index).ok_or_else(|| {
            Error::invalid(
                "material",
                format!("object {} has no material", object.name),
            )
        })?;
        let fail = |field: &str, message: String| {
            Error::parse(
                Location::file(&scene.path),
                format!("materials.{}.{field}", named.name),
                message,
            )
        };
        let material = match &named.material {
            Material::Diffuse { albedo } => SurfaceMaterial::bare(
                LayeredMaterial::new(
                    bsdf::Substrate::Diffuse { albedo: *albedo },
                    &[],
                    SpecularCoupling::Physical,
                )
                .map_err(|e| fail("albedo", e.to_string()))?,
            ),
            Material::Conductor(c) => {
                let (eta, k) = match &c.ior {
                    scene::ConductorIor::Complex { eta, k } => (*eta, *k),
                    scene::ConductorIor::Preset(name) => {
                        let p = conductor_preset(name).map_err(|m| fail("preset", m))?;
                        (p.eta, p.k)
                    }
                };
                SurfaceMaterial::bare(
                    LayeredMaterial::new(
                        bsdf::Substrate::Conductor {
                            eta,
                            k,
                            alpha: c.roughness,
                        },
                        &[],
                        SpecularCoupling::Physical,
                    )
                    .map_err(|e| fail("conductor", e.to_string()))?,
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
                let mut sources = Vec::with_capacity(l.layers.len());
                let mut maps: Option<(Arc<LayerMaps>, MapSpace)> = None;
                let aged_here = aged.for_object(index, camera);
                for (i, layer) in l.layers.iter().enumerate() {
                    let preset = match materials::by_name(&layer.preset) {
                        Some(Preset::Layer(p)) => p,
                        Some(Preset::Conductor(_)) => {
                            return Err(fail(
                                &format!("layers[{i}].preset"),
                                format!("`{}` is a metal, not a layer mineral", layer.preset),
                            ))
                        }
                        None => {
                            return Err(fail(
                                &format!("layers[{i}].preset"),
                                format!(
                                    "unknown preset `{}` (known: {})",
                                    layer.preset,
                                    materials::NAMES.join(", ")
                                ),
                            ))
                        }
                    };
                    layers.push(preset.layer());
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
                            bind_maps(&mut maps, &file_maps, MapSpace::Texture, &|f, m| {
                                fail(f, m)
                            })?;
                            LayerThickness::Map(layer_index)
                        }
                    };
                    sources.push(source);
                }
                let model = LayeredMaterial::new(substrate, &layers, coupling(l.coupling))
                    .map_err(|e| fail("layers", e.to_string()))?;
                SurfaceMaterial::new(model, &sources, maps)?
            }
        };
        out.push(material);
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
    let (lights, sky) = render_lights(scene)?;
    let input = RenderInput {
        world,
        camera,
        lights: &lights,
        sky,
        materials,
        max_depth: scene.render.max_depth,
    };
    render::render(&input, settings, progress)
}
