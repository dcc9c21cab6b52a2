//! A scene's materials bound for rendering: every material's `patina_core` model, and each
//! object's layers bound to their thickness sources (constants, EXR maps, aged maps).
//!
//! Material presets (`"copper"`, `"cuprite"`, ...) are kept as names in the scene and checked
//! here against `patina_core`'s presets; the errors name the material and field.

use std::path::Path;
use std::sync::Arc;

use glam::Vec3;
use patina_core::bsdf::{self, LayeredMaterial, SpecularCoupling};
use patina_core::materials::{self, Preset};
use patina_maps::LayerMaps;

use super::{AgedMaps, Coupling, Material, Scene, Shape, Thickness};
use crate::bake::Progress;
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::World;
use crate::render::{
    self, Film, LayerThickness, MapSpace, RenderInput, RenderSettings, RenderStats, SurfaceMaterial,
};

impl From<Coupling> for SpecularCoupling {
    /// The `patina_core` coupling of the scene file's name for it.
    fn from(c: Coupling) -> Self {
        match c {
            Coupling::Physical => SpecularCoupling::Physical,
            Coupling::DorseyHanrahan => SpecularCoupling::DorseyHanrahan,
            Coupling::Pharr => SpecularCoupling::Pharr,
            Coupling::RatioSquared => SpecularCoupling::RatioSquared,
        }
    }
}

impl Scene {
    /// The `patina_core` model of every scene material, in `self.materials` order: presets looked
    /// up and validated, albedo tables built (the costly, age-independent part of binding).
    ///
    /// Copper under cuprite also gets the young film's interference colours
    /// ([`materials::cuprite_film`], [`LayeredMaterial::with_thin_film`]), tabulated once for
    /// all such materials.
    pub fn material_models(&self) -> Result<Vec<LayeredMaterial<Vec3>>> {
        let mut film: Option<patina_core::optics::film_table::FilmTable> = None;
        self.materials
            .iter()
            .map(|named| {
                let fail = |field: &str, message: String| {
                    material_error(self, &named.name, field, message)
                };
                let (substrate, layers, coupling_model, field) = match &named.material {
                    Material::Diffuse { albedo } => (
                        bsdf::Substrate::Diffuse { albedo: *albedo },
                        Vec::new(),
                        SpecularCoupling::Physical,
                        "albedo",
                    ),
                    Material::Conductor(c) => {
                        let (eta, k) = match &c.ior {
                            super::ConductorIor::Complex { eta, k } => (*eta, *k),
                            super::ConductorIor::Preset(name) => {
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
                            super::Substrate::Diffuse(albedo) => {
                                bsdf::Substrate::Diffuse { albedo: *albedo }
                            }
                            super::Substrate::Preset(name) => conductor_preset(name)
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
                                        format!(
                                            "`{}` is a metal, not a layer mineral",
                                            layer.preset
                                        ),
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
                        let copper =
                            matches!(&l.substrate, super::Substrate::Preset(n) if n == "copper");
                        let cuprite_first = l.layers.first().is_some_and(|x| x.preset == "cuprite");
                        let material = LayeredMaterial::new(substrate, &layers, l.coupling.into())
                            .map_err(|e| fail("layers", e.to_string()))?;
                        if !(copper && cuprite_first) {
                            return Ok(material);
                        }
                        let table = film.get_or_insert_with(materials::cuprite_film).clone();
                        return material
                            .with_thin_film(table)
                            .map_err(|e| fail("layers", e.to_string()));
                    }
                };
                LayeredMaterial::new(substrate, &layers, coupling_model)
                    .map_err(|e| fail(field, e.to_string()))
            })
            .collect()
    }

    /// Binds each object's material model (from [`Scene::material_models`]) to its thickness
    /// sources: constants, EXR maps, or the aged maps of `aged`.
    pub fn bind_materials(
        &self,
        models: &[LayeredMaterial<Vec3>],
        camera: &Camera,
        aged: &AgedMaps,
    ) -> Result<Vec<SurfaceMaterial>> {
        let mut out = Vec::with_capacity(self.objects.len());
        // EXR thickness maps are read once even when several objects share them.
        let mut loaded: Vec<(std::path::PathBuf, Arc<LayerMaps>, Vec<String>)> = Vec::new();
        for (index, object) in self.objects.iter().enumerate() {
            let (named, model) = self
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
                |field: &str, message: String| material_error(self, &named.name, field, message);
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

    /// One [`SurfaceMaterial`] per scene object, bound to presets, constants, EXR maps and `aged`.
    ///
    /// Shorthand for [`Scene::bind_materials`] over fresh [`Scene::material_models`]; when
    /// rendering several ages, build the models once and bind them per age.
    pub fn surface_materials(
        &self,
        camera: &Camera,
        aged: &AgedMaps,
    ) -> Result<Vec<SurfaceMaterial>> {
        self.bind_materials(&self.material_models()?, camera, aged)
    }

    /// Renders the scene's lights on `world` with the given materials (from
    /// [`Scene::bind_materials`]); `settings` is usually the scene's own `[render]` table
    /// ([`Scene::render`](Scene#structfield.render)), perhaps with another `spp`.
    pub fn render_image(
        &self,
        world: &World,
        camera: &Camera,
        materials: &[SurfaceMaterial],
        settings: RenderSettings,
        progress: Progress<'_>,
    ) -> Result<(Film, RenderStats)> {
        let input = RenderInput {
            world,
            camera,
            lights: &self.lights,
            materials,
        };
        render::render(&input, settings, progress)
    }
}

/// An error in material `name` of the scene, at `field`.
fn material_error(scene: &Scene, name: &str, field: &str, message: String) -> Error {
    Error::parse(
        Location::file(&scene.path),
        format!("materials.{name}.{field}"),
        message,
    )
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
