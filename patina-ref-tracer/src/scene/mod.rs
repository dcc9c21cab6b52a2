//! Scenes: what to render and how to age it.
//!
//! A [`Scene`] holds a camera, lights, named materials, objects (meshes, spheres, planes, each
//! bound to a material), optional aging parameters and render settings. It is read from a TOML
//! file ([`Scene::load`]; schema in [`toml_file`], annotated example in
//! `examples/scenes/statue.toml`) or imported from the COS 426 `.ray` subset the 2003 tracer
//! read ([`ray_file`]). Paths in a scene file resolve relative to that file; meshes are loaded
//! and placed in world space on load, so a `Scene` is self-contained.
//!
//! Material presets (`"copper"`, `"cuprite"`, ...) are kept as names here and validated against
//! `patina_core`'s presets when the materials are bound ([`Scene::material_models`]).
//!
//! From a scene to pixels, top to bottom:
//!
//! 1. [`Scene::load`] reads the file;
//! 2. [`Scene::generate_missing_uvs`] gives meshes that texture-space aging needs UVs for and
//!    that have none a generated atlas;
//! 3. [`Scene::build_world`] builds the BVH and shapes;
//! 4. [`Scene::bake_geometry`] bakes incline and exposure once per geometry;
//! 5. [`Scene::age`] grows the layer thickness maps of one age from them;
//! 6. [`Scene::material_models`] (once) and [`Scene::bind_materials`] (per age) bind every
//!    material to `patina_core` presets and its layers to constants, EXR maps or the aged maps;
//! 7. [`Scene::render_image`] path-traces the image.

mod aging;
mod binding;
pub mod program;
pub mod ray_file;
pub mod toml_file;

pub use aging::{AgedLayers, AgedMaps};

use std::path::{Path, PathBuf};

use glam::Vec3;
use patina_maps::GeomMaps;

use crate::bake::{
    bake_screen_objects, bake_texture_counted, BakeOptions, Progress, TextureLayout,
};
use crate::camera::Camera;
use crate::error::{Error, Location, Result};
use crate::geometry::{Mesh, Plane, Sphere, World, WorldBuilder};
use crate::limits::{check_sample_count, MAX_DEPTH, MAX_RAYS};
use crate::render::{Light, RenderSettings};

/// A complete scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file the scene was read from (paths in it were resolved against its directory).
    pub path: PathBuf,
    /// The camera.
    pub camera: CameraSettings,
    /// Light sources.
    pub lights: Vec<Light>,
    /// Materials, referenced by index from [`Object::material`].
    pub materials: Vec<NamedMaterial>,
    /// Objects, in file order; object `i` is object `i` of [`Scene::build_world`].
    pub objects: Vec<Object>,
    /// Aging parameters, if the scene is to be aged.
    pub aging: Option<Aging>,
    /// Render settings.
    pub render: RenderSettings,
}

/// Camera parameters as written in the scene (see [`Camera`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSettings {
    /// Eye position.
    pub look_from: Vec3,
    /// Point looked at.
    pub look_at: Vec3,
    /// Up hint (default +Y).
    pub up: Vec3,
    /// Vertical field of view, full angle, degrees.
    pub vfov_degrees: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl CameraSettings {
    /// The camera.
    pub fn camera(&self) -> Result<Camera> {
        Camera::new(
            self.look_from,
            self.look_at,
            self.up,
            self.vfov_degrees,
            self.width,
            self.height,
        )
    }
}

/// A material with the name objects use to refer to it.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedMaterial {
    /// The name (the key in the scene file's `[materials]` table).
    pub name: String,
    /// The material.
    pub material: Material,
}

/// A surface material.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// The layered patina material: KM layers over a substrate, with a specular coupling.
    Layered(LayeredMaterial),
    /// A Lambertian diffuser.
    Diffuse {
        /// Albedo per channel, in `[0, 1]`.
        albedo: Vec3,
    },
    /// A bare metal.
    Conductor(ConductorMaterial),
}

/// The layered patina material.
#[derive(Clone, Debug, PartialEq)]
pub struct LayeredMaterial {
    /// What the layers lie on.
    pub substrate: Substrate,
    /// How buried interfaces' highlights are attenuated (docs/reference.md §3).
    pub coupling: Coupling,
    /// Layers from the substrate upward (the first layer lies on the substrate).
    pub layers: Vec<Layer>,
}

/// The substrate of a layered material.
#[derive(Clone, Debug, PartialEq)]
pub enum Substrate {
    /// A conductor preset of `patina_core` (e.g. `"copper"`).
    Preset(String),
    /// A diffuse substrate with this albedo.
    Diffuse(Vec3),
}

/// Specular coupling model (docs/reference.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coupling {
    /// Fresnel top interface, conductor substrate, energy conserving (new in Patina).
    Physical,
    /// Dorsey & Hanrahan 1996: per-interface gloss attenuated by T'².
    DorseyHanrahan,
    /// Pharr 2001 `KMOverGlossy`.
    Pharr,
    /// The 2003 report's "ratio squared" exponent scaling.
    RatioSquared,
}

/// One layer of a layered material.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    /// The `patina_core` preset of the layer's mineral (e.g. `"cuprite"`).
    pub preset: String,
    /// Where its thickness comes from.
    pub thickness: Thickness,
}

/// Where a layer's thickness (µm) comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Thickness {
    /// The same thickness everywhere, µm.
    Constant(f32),
    /// A float EXR thickness map in µm, looked up by texture coordinates (path resolved
    /// relative to the scene file; existence checked on load).
    Map(PathBuf),
    /// Grown by the aging simulation ([`Aging`]).
    Aging,
}

/// A bare-metal material.
#[derive(Clone, Debug, PartialEq)]
pub struct ConductorMaterial {
    /// Complex index of refraction.
    pub ior: ConductorIor,
    /// Roughness (GGX alpha), `>= 0`.
    pub roughness: f32,
}

/// A conductor's complex IOR.
#[derive(Clone, Debug, PartialEq)]
pub enum ConductorIor {
    /// A `patina_core` preset (e.g. `"copper"`).
    Preset(String),
    /// Explicit `eta + i k` per RGB channel.
    Complex {
        /// Real part.
        eta: Vec3,
        /// Imaginary part (extinction).
        k: Vec3,
    },
}

/// A scene object.
#[derive(Clone, Debug)]
pub struct Object {
    /// Name (from the file, or generated as `object<i>`).
    pub name: String,
    /// Geometry, in world space.
    pub shape: Shape,
    /// Index into [`Scene::materials`].
    pub material: usize,
}

/// An object's geometry.
#[derive(Clone, Debug)]
pub enum Shape {
    /// A triangle mesh (already transformed to world space).
    Mesh(Mesh),
    /// A sphere.
    Sphere(Sphere),
    /// An infinite plane.
    Plane(Plane),
}

/// Aging environment (docs/reference.md §5): `patina_maps`' presets, named in scene files as
/// `"urban"`, `"marine"` and `"rural"`.
pub use patina_maps::Environment;

/// Where geometry maps are baked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BakeSpace {
    /// Over each aged mesh's UVs (maps survive camera changes).
    Texture,
    /// Per pixel of the camera's view (the 2003 method).
    Screen,
}

/// Aging parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Aging {
    /// Environment preset grown first at each age, if any.
    pub environment: Option<Environment>,
    /// Growth program run after the preset (or on bare metal without one), if any.
    pub program: Option<patina_maps::Program>,
    /// Ages to produce, years, ascending (`[0]` for a program without an environment: its
    /// result does not depend on the age).
    pub years: Vec<f32>,
    /// Seed of the growth noise and the bake's rays.
    pub seed: u64,
    /// Texture-space map size `(width, height)` (screen space uses the camera resolution).
    pub map_size: (usize, usize),
    /// Bake space.
    pub space: BakeSpace,
    /// Exposure rays per texel/pixel.
    pub exposure_rays: u32,
    /// Exposure ray length; farther counts as open sky.
    pub max_distance: f32,
    /// Also bake accessibility.
    pub accessibility: bool,
    /// Gutter width in texels (texture space).
    pub gutter: u32,
}

impl Aging {
    /// The bake options these parameters imply (up = +Y).
    #[must_use]
    pub fn bake_options(&self) -> BakeOptions {
        BakeOptions {
            exposure_rays: self.exposure_rays,
            max_distance: self.max_distance,
            accessibility: self.accessibility,
            seed: self.seed,
            up: Vec3::Y,
        }
    }
}

/// Baked geometry maps for a scene.
#[derive(Clone, Debug)]
pub enum BakedGeometry {
    /// One set of maps for the camera's view.
    Screen(GeomMaps),
    /// One set per aged mesh object: `(object index, maps)`.
    Texture(Vec<(usize, GeomMaps)>),
}

impl Scene {
    /// Loads a scene: `.ray` files through the COS 426 importer, anything else as TOML.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let is_ray = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ray"));
        if is_ray {
            ray_file::parse(&text, path)
        } else {
            toml_file::parse(&text, path)
        }
    }

    /// The world (BVH and analytic shapes); object `i` of the world is `self.objects[i]`.
    #[must_use]
    pub fn build_world(&self) -> World {
        let mut b = WorldBuilder::new();
        for o in &self.objects {
            match &o.shape {
                Shape::Mesh(m) => b.add_mesh(m.clone()),
                Shape::Sphere(s) => b.add_sphere(*s),
                Shape::Plane(p) => b.add_plane(*p),
            };
        }
        b.build()
    }

    /// The material of object `object`.
    #[must_use]
    pub fn material_of(&self, object: usize) -> Option<&NamedMaterial> {
        self.objects
            .get(object)
            .and_then(|o| self.materials.get(o.material))
    }

    /// Indices of the mesh objects whose material has a layer grown by aging.
    #[must_use]
    pub fn aged_mesh_objects(&self) -> Vec<usize> {
        (0..self.objects.len())
            .filter(|&i| {
                matches!(self.objects[i].shape, Shape::Mesh(_))
                    && matches!(
                        self.material_of(i).map(|m| &m.material),
                        Some(Material::Layered(l)) if l.layers.iter().any(|l| l.thickness == Thickness::Aging)
                    )
            })
            .collect()
    }

    /// The `[aging]` table, or an error naming the scene file that has none.
    pub fn aging_table(&self) -> Result<&Aging> {
        self.aging.as_ref().ok_or_else(|| {
            Error::invalid(
                "aging",
                format!("{} has no [aging] table", self.path.display()),
            )
        })
    }

    /// The most path segments (camera and bounce rays) a render with `spp` samples per pixel
    /// traces: pixels x spp x (max_depth + 1), saturating.
    #[must_use]
    pub fn render_path_segments(&self, spp: u32) -> u64 {
        u64::from(self.camera.width)
            .saturating_mul(u64::from(self.camera.height))
            .saturating_mul(u64::from(spp))
            .saturating_mul(u64::from(self.render.max_depth) + 1)
    }

    /// Errors ([`Error::InvalidArgument`] naming `spp`, with the numbers) if a render with
    /// `spp` samples per pixel may trace more than [`MAX_RAYS`] path segments, or `spp` is out of
    /// range (or naming `max_depth` if that is beyond [`MAX_DEPTH`]).
    pub fn check_render_work(&self, spp: u32) -> Result<()> {
        check_sample_count(spp).map_err(|m| Error::invalid("spp", m))?;
        if self.render.max_depth > MAX_DEPTH {
            return Err(Error::invalid(
                "max_depth",
                format!(
                    "{} is more than the limit of {MAX_DEPTH} bounces",
                    self.render.max_depth
                ),
            ));
        }
        let rays = self.render_path_segments(spp);
        if rays > MAX_RAYS {
            return Err(Error::invalid(
                "spp",
                format!(
                    "{spp} spp x {} x {} pixels x {} segments per path (max_depth + 1) = {rays:.3e} \
                     path segments, more than the limit of {MAX_RAYS:.3e} (2^36) per render; lower \
                     spp, max_depth or the resolution",
                    self.camera.width,
                    self.camera.height,
                    u64::from(self.render.max_depth) + 1,
                    rays = rays as f64,
                    MAX_RAYS = MAX_RAYS as f64
                ),
            ));
        }
        Ok(())
    }

    /// The number of texels (texture space, summed over the aged meshes) or pixels (screen
    /// space) the `[aging]` table's bake covers, `0` without one.
    #[must_use]
    pub fn bake_texels(&self) -> u64 {
        let Some(aging) = &self.aging else { return 0 };
        match aging.space {
            BakeSpace::Screen => u64::from(self.camera.width) * u64::from(self.camera.height),
            BakeSpace::Texture => (aging.map_size.0 as u64)
                .saturating_mul(aging.map_size.1 as u64)
                .saturating_mul(self.aged_mesh_objects().len() as u64),
        }
    }

    /// Errors ([`Error::InvalidArgument`] naming `exposure_rays`, with the numbers) if the bake
    /// is estimated to trace more than [`MAX_RAYS`] rays, or `exposure_rays` is out of range.
    pub fn check_bake_work(&self) -> Result<()> {
        let Some(aging) = &self.aging else {
            return Ok(());
        };
        check_sample_count(aging.exposure_rays).map_err(|m| Error::invalid("exposure_rays", m))?;
        let texels = self.bake_texels();
        let rays = texels.saturating_mul(u64::from(aging.exposure_rays));
        if rays > MAX_RAYS {
            return Err(Error::invalid(
                "exposure_rays",
                format!(
                    "{} rays x {texels} texels = {:.3e} rays, more than the limit of {:.3e} \
                     (2^36) per bake; lower exposure_rays or map_size",
                    aging.exposure_rays, rays as f64, MAX_RAYS as f64
                ),
            ));
        }
        Ok(())
    }

    /// Errors if `patina bake` would write nothing: a texture-space bake with no mesh object
    /// whose material has a layer with `thickness = "aging"`.
    pub fn check_bake_targets(&self) -> Result<()> {
        let aging = self.aging.as_ref().ok_or_else(|| {
            Error::parse(
                Location::file(&self.path),
                "aging",
                "the scene has no [aging] table, so there is nothing to bake",
            )
        })?;
        if aging.space == BakeSpace::Texture && self.aged_mesh_objects().is_empty() {
            return Err(Error::parse(
                Location::file(&self.path),
                "aging.space",
                if self.objects.is_empty() {
                    "nothing to bake: the scene has no objects".to_string()
                } else {
                    format!(
                        "nothing to bake: a texture-space bake needs a mesh object whose \
                         material has a layer with thickness = \"aging\", and none of the {} \
                         objects has one",
                        self.objects.len()
                    )
                },
            ));
        }
        Ok(())
    }

    /// Bakes the geometry maps the `[aging]` table asks for: screen space for the camera
    /// (covering the pixels that see an aged mesh object), or texture space for every aged mesh
    /// object. Without aged objects, screen space covers everything the camera sees.
    pub fn bake_geometry(&self, world: &World, progress: Progress<'_>) -> Result<BakedGeometry> {
        self.bake_geometry_counted(world, progress).map(|(g, _)| g)
    }

    /// [`Self::bake_geometry`], also returning the number of points it traced exposure rays
    /// from: the covered pixels in screen space, the chart texels in texture space (gutter
    /// texels are dilated and cost no rays).
    pub fn bake_geometry_counted(
        &self,
        world: &World,
        progress: Progress<'_>,
    ) -> Result<(BakedGeometry, u64)> {
        let aging = self.aging_table()?;
        let options = aging.bake_options();
        match aging.space {
            BakeSpace::Screen => {
                let aged: Vec<u32> = self.aged_mesh_objects().iter().map(|&i| i as u32).collect();
                let only = (!aged.is_empty()).then_some(aged.as_slice());
                let maps =
                    bake_screen_objects(world, &self.camera.camera()?, only, &options, progress)?;
                let covered = maps.coverage.as_slice().iter().filter(|&&c| c).count();
                Ok((BakedGeometry::Screen(maps), covered as u64))
            }
            BakeSpace::Texture => {
                let layout = TextureLayout {
                    width: aging.map_size.0,
                    height: aging.map_size.1,
                    gutter: aging.gutter,
                };
                let (mut maps, mut chart) = (Vec::new(), 0u64);
                for i in self.aged_mesh_objects() {
                    let (m, counts) =
                        bake_texture_counted(world, i as u32, layout, &options, progress)?;
                    maps.push((i, m));
                    chart += counts.chart as u64;
                }
                Ok((BakedGeometry::Texture(maps), chart))
            }
        }
    }
}
