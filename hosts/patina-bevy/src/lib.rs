//! # patina-bevy
//!
//! Patina's layered copper-tarnish BSDF in [Bevy](https://bevyengine.org) 0.19: a
//! [`PatinaPlugin`] and a [`PatinaMaterial`] whose fragment shader evaluates
//! [`patina_wgsl`]'s `patina_eval` (the WGSL port of patina-core's layered BSDF, equal to the CPU
//! to 1e-4) for every directional, point and spot light Bevy has clustered for the fragment, and
//! for Bevy's environment map light.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy::render::storage::ShaderBuffer;
//! use patina_bevy::{PatinaBuffers, PatinaMaterial, PatinaPlugin};
//! use patina_core::bsdf::SpecularCoupling;
//! use patina_core::materials::{copper_under, Mineral};
//! use patina_wgsl::MaterialBuffers;
//!
//! fn setup(
//!     mut commands: Commands,
//!     mut meshes: ResMut<Assets<Mesh>>,
//!     mut images: ResMut<Assets<Image>>,
//!     mut shader_buffers: ResMut<Assets<ShaderBuffer>>,
//!     mut materials: ResMut<Assets<PatinaMaterial>>,
//! ) {
//!     let tarnish =
//!         copper_under(&[Mineral::Cuprite, Mineral::Brochantite], SpecularCoupling::Physical)
//!             .unwrap();
//!     let mut packed = MaterialBuffers::new();
//!     let id = packed.push(&tarnish).unwrap();
//!     let buffers = PatinaBuffers::upload(&packed, &mut shader_buffers);
//!     // µm per layer, bottom first, everywhere; patina_bevy::read_thickness_map reads the
//!     // thickness_<object>_<age>y.exr that `patina age` writes.
//!     let thickness = images.add(patina_bevy::uniform_thickness(&[0.8, 12.0]));
//!     commands.spawn((
//!         Mesh3d(meshes.add(Sphere::new(1.0).mesh().ico(6).unwrap())),
//!         MeshMaterial3d(materials.add(buffers.material(id, thickness))),
//!     ));
//! }
//!
//! fn main() {
//!     App::new()
//!         .add_plugins((DefaultPlugins, PatinaPlugin))
//!         .add_systems(Startup, setup)
//!         .run();
//! }
//! ```
//!
//! # Why `Material`, not `ExtendedMaterial<StandardMaterial>`
//!
//! An extended material keeps `StandardMaterial`'s bind group (its uniform block and a dozen
//! texture and sampler slots) and exists to reuse `apply_pbr_lighting`, Bevy's
//! metallic-roughness BRDF with its shadows, ambient and image-based light. Patina replaces that
//! BRDF altogether: none of `StandardMaterial`'s parameters would reach the shader, and the
//! lighting function cannot take a different BSDF. A plain [`Material`] binds only what Patina
//! reads (four bindings), and its fragment shader loops over Bevy's lights itself, through
//! `bevy_pbr`'s view bindings and cluster lookup, like the one in `bevy_pbr` does.
//!
//! # What is evaluated, and what is approximated or left out
//!
//! * Directional, point and spot lights: `patina_eval(wo, wi) · cos θi · E`, with `E` the
//!   light's colour as Bevy premultiplies it (by the illuminance for a directional light, by
//!   intensity / 4π for point and spot lights), point and spot lights with Bevy's inverse-square
//!   falloff windowed at the light's range, spot lights with Bevy's cone attenuation; the sum is
//!   scaled by the camera's exposure, as Bevy's own shader does. The light's `radius` (Bevy's
//!   spherical area light) is ignored: every light is a point or a direction.
//! * Shadows: Bevy's own shadow maps, looked up through `bevy_pbr::shadows`
//!   (`fetch_directional_shadow`, `fetch_point_shadow`, `fetch_spot_shadow`) as Bevy's PBR
//!   shader does: for a light with `shadow_maps_enabled`, on a mesh without
//!   `NotShadowReceiver`, with the light's depth and normal biases (along the interpolated
//!   normal), its cascades and its PCF or soft-shadow filtering. Contact shadows are not
//!   applied. The statue test (`tests/statue_matches_tracer.rs`) checks the result against the
//!   reference tracer's shadow rays: the mean colour of the self-shadowing statue agrees to 1%.
//! * Image-based light: an `EnvironmentMapLight` on the camera (and reflection probes), through
//!   Bevy's prefiltered maps, by Karis's split sum applied to each part of the BSDF on its own:
//!   the Kubelka-Munk body takes the irradiance map times its exact directional albedo at `wo`;
//!   each specular lobe (and a thin film's metal lobe) takes the specular map at the lobe's GGX
//!   roughness (a Phong lobe's equivalent α) times the lobe's RGB directional albedo, which the
//!   shader integrates per fragment with 16 points of the lobe's own sampler. In a uniform
//!   environment that is the BSDF's albedo times the radiance: on lavapipe the mean over the
//!   pixels of one `μo` is within 0.2% of patina-core's albedo, single pixels within 8%
//!   (`tests/sphere_matches_cpu.rs`). Elsewhere it is the split sum's approximation: lighting
//!   and BSDF integrated separately, each lobe's shape stood in for by Bevy's GGX prefilter.
//!   Environment light is not shadowed (Bevy's own materials only darken it with SSAO).
//! * Not yet: `AmbientLight`, irradiance volumes, rect lights, screen-space effects (SSAO,
//!   SSR), fog, and transmission.
//! * Tonemapping: with an `Hdr` camera Bevy's tonemapping pass applies as for any material;
//!   without one the shader tonemaps (and dithers) itself, through `bevy_core_pipeline`'s
//!   `tone_mapping`, as Bevy's own PBR shader does.
//! * The frame: from the interpolated normal alone. Patina's lobes are isotropic, so the frame's
//!   rotation about the normal (and the mesh's tangents) cannot matter.
//!
//! # Inputs
//!
//! * The material records and albedo tables, packed by [`patina_wgsl::MaterialBuffers`] and
//!   uploaded as two storage buffers ([`PatinaBuffers`]); one pair can serve many materials.
//! * Per texel thickness: an `Rgba32Float` texture, component `i` the thickness in µm of layer
//!   `i`, bottom first ([`patina_wgsl::thickness_texel`]; [`thickness_image`],
//!   [`uniform_thickness`], or [`read_thickness_map`] for a map `patina age` wrote), sampled at
//!   the mesh's first UV set, bilinear between texel centres, edges clamped.
//! * Environment: [`read_environment_map`] turns a latitude-longitude HDRI (the reference
//!   tracer's convention) into a cubemap for Bevy's `Skybox` and
//!   `GeneratedEnvironmentMapLight`.
//!
//! # Cost
//!
//! The crate asks for only the Bevy features a headless 3D render needs (see Cargo.toml);
//! the `window` feature adds Bevy's windowing for interactive use.

#![warn(missing_docs)]

use bevy::asset::{uuid_handle, RenderAssetUsages};
use bevy::pbr::{Material, MaterialPlugin};
use bevy::prelude::*;
use bevy::render::render_resource::{AsBindGroup, Extent3d, TextureDimension, TextureFormat};
use bevy::render::storage::ShaderBuffer;
use bevy::shader::{Shader, ShaderRef};
use patina_wgsl::MaterialBuffers;

mod maps;
pub use maps::{
    cube_texel_direction, cubemap_from_lat_long, lat_long_uv, read_environment_map,
    read_thickness_map, MapError,
};

/// This crate's part of the fragment shader: bindings, the light loops, the entry point.
pub const FRAGMENT_WGSL: &str = include_str!("../shaders/patina.wgsl");

/// The handle under which [`PatinaPlugin`] registers the composed fragment shader
/// ([`fragment_shader_source`]).
pub const FRAGMENT_SHADER: Handle<Shader> = uuid_handle!("5f0f2d5e-4a1c-4b8e-9d37-7c2a61b0e3f4");

/// The complete fragment shader source: [`FRAGMENT_WGSL`] followed by
/// [`patina_wgsl::LIBRARY`].
///
/// One string rather than naga_oil modules: patina-wgsl's WGSL is written to be concatenated
/// (its items are prefixed `patina_`), and a single module keeps its one host hook,
/// `patina_table`, a plain function in the same scope. The crate's file comes first because
/// naga_oil wants its `#import` lines before any code.
#[must_use]
pub fn fragment_shader_source() -> String {
    format!("{FRAGMENT_WGSL}\n{}", patina_wgsl::LIBRARY)
}

/// Registers the composed fragment shader and the [`MaterialPlugin`] for [`PatinaMaterial`].
///
/// Add it after Bevy's `DefaultPlugins` (it needs the render plugins' `Assets<Shader>`).
pub struct PatinaPlugin;

impl Plugin for PatinaPlugin {
    fn build(&self, app: &mut App) {
        let shader = Shader::from_wgsl(fragment_shader_source(), "patina_bevy/patina.wgsl");
        app.world_mut()
            .get_resource_mut::<Assets<Shader>>()
            .expect("PatinaPlugin needs Assets<Shader>: add it after DefaultPlugins")
            .insert(&FRAGMENT_SHADER, shader)
            .expect("a UUID handle is always valid");
        app.add_plugins(MaterialPlugin::<PatinaMaterial>::default());
    }
}

/// A Patina surface: one material of a [`PatinaBuffers`] pair, and a thickness map.
///
/// Build one with [`PatinaBuffers::material`]. The fields are the bind group (binding numbers
/// in `shaders/patina.wgsl`).
#[derive(Asset, TypePath, AsBindGroup, Clone, Debug)]
pub struct PatinaMaterial {
    /// Index of the material in the `array<PatinaMaterial>` buffer (the value
    /// [`MaterialBuffers::push`] returned).
    #[uniform(0)]
    pub material: u32,
    /// The thickness map: `Rgba32Float`, µm per layer, bottom first ([`thickness_image`]).
    #[texture(1, sample_type = "float", filterable = false, visibility(fragment))]
    pub thickness: Handle<Image>,
    /// The material records ([`MaterialBuffers::material_bytes`]).
    #[storage(2, read_only, visibility(fragment))]
    pub materials: Handle<ShaderBuffer>,
    /// The albedo tables ([`MaterialBuffers::table_bytes`]).
    #[storage(3, read_only, visibility(fragment))]
    pub tables: Handle<ShaderBuffer>,
}

impl Material for PatinaMaterial {
    fn fragment_shader() -> ShaderRef {
        FRAGMENT_SHADER.into()
    }
}

/// The two storage buffers of a [`MaterialBuffers`], as Bevy assets.
#[derive(Clone, Debug)]
pub struct PatinaBuffers {
    /// `array<PatinaMaterial>`.
    pub materials: Handle<ShaderBuffer>,
    /// The albedo tables, `array<f32>`.
    pub tables: Handle<ShaderBuffer>,
}

impl PatinaBuffers {
    /// Uploads `packed` (the GPU copy only: the CPU bytes are dropped once on the GPU).
    ///
    /// An empty `packed` uploads one zeroed record and table block, since a storage binding
    /// cannot be empty; no [`PatinaMaterial`] can name it, having no index from
    /// [`MaterialBuffers::push`].
    pub fn upload(packed: &MaterialBuffers, assets: &mut Assets<ShaderBuffer>) -> Self {
        let mut upload = |bytes: &[u8], empty_size: usize| {
            let zeros;
            let data = if bytes.is_empty() {
                zeros = vec![0u8; empty_size];
                &zeros[..]
            } else {
                bytes
            };
            assets.add(ShaderBuffer::new(data, RenderAssetUsages::RENDER_WORLD))
        };
        Self {
            materials: upload(packed.material_bytes(), patina_wgsl::MATERIAL_SIZE),
            tables: upload(packed.table_bytes(), 4 * patina_wgsl::TABLES_PER_MATERIAL),
        }
    }

    /// The material at `index` of these buffers, with `thickness` as its thickness map.
    #[must_use]
    pub fn material(&self, index: u32, thickness: Handle<Image>) -> PatinaMaterial {
        PatinaMaterial {
            material: index,
            thickness,
            materials: self.materials.clone(),
            tables: self.tables.clone(),
        }
    }
}

/// A `width × height` thickness map, rows top first (`texels[y * width + x]`), each texel as
/// [`patina_wgsl::thickness_texel`] builds it.
///
/// # Panics
/// If `texels.len() != width * height`, or either size is 0.
#[must_use]
pub fn thickness_image(width: u32, height: u32, texels: &[[f32; 4]]) -> Image {
    assert!(width > 0 && height > 0, "a thickness map needs texels");
    assert_eq!(
        texels.len(),
        width as usize * height as usize,
        "thickness map of {width} × {height} texels"
    );
    let bytes = texels
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    Image::new(
        Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        bytes,
        TextureFormat::Rgba32Float,
        RenderAssetUsages::RENDER_WORLD,
    )
}

/// A 1 × 1 thickness map: the same thicknesses (µm, bottom first) everywhere.
#[must_use]
pub fn uniform_thickness(thickness_bottom_first: &[f32]) -> Image {
    thickness_image(
        1,
        1,
        &[patina_wgsl::thickness_texel(thickness_bottom_first)],
    )
}
