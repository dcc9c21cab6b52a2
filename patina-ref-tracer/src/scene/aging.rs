//! A scene's aging: the UV atlases texture-space aging needs, and the layer thickness maps grown
//! for one age from the baked geometry maps ([`Scene::age`]).
//!
//! The walk from a scene file to an aged image is, in order: [`Scene::generate_missing_uvs`],
//! [`Scene::build_world`], [`Scene::bake_geometry`], [`Scene::age`] (once per age),
//! [`Scene::bind_materials`] and [`Scene::render_image`].

use std::sync::Arc;

use patina_maps::program::Grown;
use patina_maps::{GeomMaps, LayerMaps, Mineral};

use super::{BakeSpace, BakedGeometry, Scene, Shape};
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::{generate_atlas, AtlasOptions};
use crate::render::MapSpace;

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
    pub(crate) fn for_object(
        &self,
        object: usize,
        camera: &Camera,
    ) -> Option<(&AgedLayers, MapSpace)> {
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

impl Scene {
    /// The objects [`Scene::generate_missing_uvs`] would give an atlas: aged meshes without
    /// UVs, when the scene ages in texture space.
    #[must_use]
    pub fn objects_needing_uvs(&self) -> Vec<usize> {
        match &self.aging {
            Some(a) if a.space == BakeSpace::Texture => self
                .aged_mesh_objects()
                .into_iter()
                .filter(|&i| matches!(&self.objects[i].shape, Shape::Mesh(m) if m.uvs.is_none()))
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Gives every object of [`Scene::objects_needing_uvs`] a UV atlas packed for the
    /// `[aging]` map size and gutter, and returns those objects. Screen-space aging needs no
    /// UVs and changes nothing. The error names the object and its mesh file when an atlas
    /// cannot be made.
    pub fn generate_missing_uvs(&mut self) -> Result<Vec<usize>> {
        let objects = self.objects_needing_uvs();
        let Some(aging) = &self.aging else {
            return Ok(objects);
        };
        let options = AtlasOptions::new(aging.map_size.0, aging.map_size.1, aging.gutter);
        for &i in &objects {
            let object = &mut self.objects[i];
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
                        location: Location::file(&self.path),
                        message: format!("{what}: {other}"),
                    },
                }
            })?;
            *mesh = atlas.mesh;
        }
        Ok(objects)
    }

    /// Grows the layer maps of age `years` from the baked geometry: the environment preset (if
    /// any) to that age, then the growth program (if any).
    pub fn age(&self, baked: &BakedGeometry, years: f32) -> Result<AgedMaps> {
        let aging = self.aging_table()?;
        let grow = |geom: &GeomMaps| -> Result<AgedLayers> {
            let start = match aging.environment {
                Some(e) => e
                    .age(years, geom, aging.seed)
                    .map_err(|e| Error::invalid("aging", format!("{years} years: {e}")))?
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
}
