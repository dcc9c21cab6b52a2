//! `patina export`: aged objects as a binary glTF 2.0 file that other tools open.
//!
//! Bakes the scene's texture-space geometry maps once, ages every requested age, and for each
//! aged mesh object fits a glTF metallic-roughness material per texel to the layered BSDF at
//! that texel's thicknesses (`patina_gltf::fit_textures`; the objective is documented in
//! `patina_gltf::fit`), with each texel's dielectric reflectance through `KHR_materials_ior`
//! and `KHR_materials_specular`. Young cuprite's thin film is in the base colour, or with
//! `--thin-film iridescence` ([`export_glb_with`]) written as `KHR_materials_iridescence` over
//! a base fitted to the film-free BSDF (`patina_gltf::FittedTextures::film`). Writes one `.glb` (each age a material variant through
//! `KHR_materials_variants`, the first age the default) and, beside it, the per-texel fit
//! residual of every object and age as an EXR.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::Vec2;
use patina_gltf::glb::{self, GlbIridescence, GlbMaterial, GlbMesh, GlbSpecular};
use patina_gltf::{FilmExport, ResidualStats};

use crate::pipeline::{self, PipelineProgress, StageTiming};
use patina_ref_tracer::error::{Error, Result};
use patina_ref_tracer::limits::check_years;
use patina_ref_tracer::scene::{BakeSpace, BakedGeometry, Scene};

/// The fit residual of one object at one age.
#[derive(Clone, Debug)]
pub struct ObjectFit {
    /// Scene object name.
    pub object: String,
    /// Age in years.
    pub years: f32,
    /// Residual summary.
    pub stats: ResidualStats,
    /// The per-texel residual EXR.
    pub residual_exr: PathBuf,
}

/// What [`export_glb`] wrote.
#[derive(Clone, Debug)]
pub struct ExportReport {
    /// The `.glb`.
    pub glb: PathBuf,
    /// One entry per (object, age).
    pub fits: Vec<ObjectFit>,
    /// Timings of the bake, age and fit stages.
    pub stages: Vec<StageTiming>,
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

/// The residual EXR of `object` at `years` beside `glb`: `<stem>_residual_<object>_<Y>y.exr`.
#[must_use]
pub fn residual_path(glb: &Path, object: &str, years: f32) -> PathBuf {
    let stem = glb
        .file_stem()
        .map_or_else(|| "export".into(), |s| s.to_string_lossy().into_owned());
    glb.with_file_name(format!(
        "{stem}_residual_{object}_{}y.exr",
        pipeline::years_label(years)
    ))
}

/// Exports the scene's aged mesh objects at every age in `years` to `out` (a `.glb`), thin
/// films in the base colour ([`FilmExport::Tint`]; [`export_glb_with`] chooses).
///
/// # Errors
/// As [`export_glb_with`].
pub fn export_glb(
    scene: &Scene,
    years: &[f32],
    out: &Path,
    progress: PipelineProgress<'_>,
) -> Result<ExportReport> {
    export_glb_with(scene, years, out, FilmExport::Tint, progress)
}

/// [`export_glb`] with a choice of how young cuprite's thin film is exported
/// (`patina export --thin-film`): [`FilmExport::Iridescence`] writes `KHR_materials_iridescence`
/// on the materials of ages at which some texel's film is coherent.
///
/// Errors (one message each) when the scene has no `[aging]` table, ages in screen space, has
/// no aged mesh objects, an aged mesh has no texture coordinates, or an age is negative or not
/// finite; and on any IO failure. The file is written atomically.
pub fn export_glb_with(
    scene: &Scene,
    years: &[f32],
    out: &Path,
    film_export: FilmExport,
    progress: PipelineProgress<'_>,
) -> Result<ExportReport> {
    let aging = scene.aging_table()?;
    if aging.space != BakeSpace::Texture {
        return Err(Error::invalid(
            "aging.space",
            format!(
                "{}: export needs texture-space maps (space = \"texture\"), the scene ages in \
                 screen space",
                scene.path.display()
            ),
        ));
    }
    if years.is_empty() {
        return Err(Error::invalid("years", "no ages given".to_string()));
    }
    check_years(years).map_err(|m| Error::invalid("years", m))?;
    let objects = scene.aged_mesh_objects();
    if objects.is_empty() {
        return Err(Error::invalid(
            "objects",
            format!(
                "{} has no mesh object with an aging layer to export",
                scene.path.display()
            ),
        ));
    }
    let world = scene.build_world();
    for &o in &objects {
        let has_uvs = world.mesh(o as u32).is_some_and(|m| m.uvs.is_some());
        if !has_uvs {
            return Err(Error::invalid(
                "mesh",
                format!(
                    "{}: object `{}` has no texture coordinates (no `vt` in its OBJ); export \
                     needs a UV layout (Scene::generate_missing_uvs makes one)",
                    scene.path.display(),
                    scene.objects[o].name
                ),
            ));
        }
    }
    let camera = scene.camera.camera()?;
    let (baked, bake_stage) = pipeline::bake_timed(scene, &world, &|d, t| progress("bake", d, t))?;
    let BakedGeometry::Texture(geoms) = &baked else {
        return Err(Error::invalid(
            "aging.space",
            "texture-space bake expected".to_string(),
        ));
    };
    let models = scene.material_models()?;
    let mut meshes: Vec<GlbMesh> = objects
        .iter()
        .map(|&o| {
            let mesh = world.mesh(o as u32).expect("checked above");
            let uvs = mesh.uvs.as_ref().expect("checked above");
            GlbMesh {
                name: scene.objects[o].name.clone(),
                positions: mesh.positions.iter().map(|p| p.to_array()).collect(),
                normals: mesh.normals.iter().map(|n| n.to_array()).collect(),
                // OBJ's v points up, glTF's down.
                uvs: uvs.iter().map(|t| [t.x, 1.0 - t.y]).collect(),
                triangles: mesh.triangles.clone(),
                materials: Vec::new(),
            }
        })
        .collect();
    let (mut age_seconds, mut fit_seconds) = (0.0f64, 0.0f64);
    let mut fits = Vec::new();
    let mut variants = Vec::new();
    for &y in years {
        let t = Instant::now();
        let aged = scene.age(&baked, y)?;
        let materials = scene.bind_materials(&models, &camera, &aged)?;
        age_seconds += t.elapsed().as_secs_f64();
        let label = pipeline::years_label(y);
        variants.push(format!(
            "{label} {}",
            if y == 1.0 { "year" } else { "years" }
        ));
        let t = Instant::now();
        for (mesh, &o) in meshes.iter_mut().zip(&objects) {
            let geom = geoms
                .iter()
                .find(|(i, _)| *i == o)
                .map(|(_, g)| g)
                .ok_or_else(|| Error::invalid("bake", format!("object {o} was not baked")))?;
            let (w, h) = (geom.width(), geom.height());
            let surface = &materials[o];
            let mut thickness = Vec::with_capacity(w * h);
            for ty in 0..h {
                for tx in 0..w {
                    // Texel centres: the maps' own sample positions (sample_uv's convention).
                    let uv = Vec2::new(
                        (tx as f32 + 0.5) / w as f32,
                        1.0 - (ty as f32 + 0.5) / h as f32,
                    );
                    thickness.push(surface.thickness_at_uv(uv).unwrap_or_default());
                }
            }
            progress(&format!("fit {label}y"), 0, 1);
            let fitted = patina_gltf::fit_textures_with(
                surface.model(),
                w,
                h,
                &thickness,
                geom.coverage.as_slice(),
                film_export,
            );
            progress(&format!("fit {label}y"), 1, 1);
            let exr = residual_path(out, &mesh.name, y);
            fitted
                .write_residual_exr(&exr)
                .map_err(|e| io_error(&exr, e))?;
            mesh.materials.push(GlbMaterial {
                name: format!("{}_{label}y", mesh.name),
                base_color_png: fitted.base_color_png().map_err(|e| io_error(out, e))?,
                metallic_roughness_png: fitted
                    .metallic_roughness_png()
                    .map_err(|e| io_error(out, e))?,
                specular: Some(GlbSpecular {
                    ior: fitted.ior(),
                    specular_color_png: fitted
                        .specular_color_png()
                        .map_err(|e| io_error(out, e))?,
                }),
                iridescence: match (&fitted.film, fitted.iridescence_png()) {
                    (Some(film), Some(png)) => Some(GlbIridescence {
                        ior: film.ior,
                        thickness_min_nm: patina_gltf::IRIDESCENCE_THICKNESS_MIN_NM,
                        thickness_max_nm: patina_gltf::iridescence_thickness_max_nm(),
                        texture_png: png.map_err(|e| io_error(out, e))?,
                    }),
                    _ => None,
                },
            });
            fits.push(ObjectFit {
                object: mesh.name.clone(),
                years: y,
                stats: fitted.stats,
                residual_exr: exr,
            });
        }
        fit_seconds += t.elapsed().as_secs_f64();
    }
    let bytes = glb::glb_bytes(&meshes, &variants).map_err(|e| io_error(out, e))?;
    glb::write_atomic(out, &bytes).map_err(|e| io_error(out, e))?;
    Ok(ExportReport {
        glb: out.to_path_buf(),
        fits,
        stages: vec![
            bake_stage,
            StageTiming {
                name: "age".into(),
                rays: 0,
                seconds: age_seconds,
            },
            StageTiming {
                name: "fit".into(),
                rays: 0,
                seconds: fit_seconds,
            },
        ],
    })
}
