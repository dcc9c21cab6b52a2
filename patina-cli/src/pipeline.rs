//! The `patina age` pipeline: a [`Scene`] in, frames, maps, a contact sheet and an animation
//! out.
//!
//! [`age_and_render`] walks the scene's own steps top to bottom (see the `scene` module of
//! `patina_ref_tracer`): atlases for meshes without UVs, the world, the bake, then per age the
//! thickness maps, the bound materials and the render; this module adds the files each step
//! leaves (named after the scene's objects) and the timings.

use std::path::{Path, PathBuf};
use std::time::Instant;

use patina_maps::GeomMaps;
use patina_ref_tracer::bake::Progress;
use patina_ref_tracer::error::{Error, Result};
use patina_ref_tracer::files::{write_atomically, write_error};
use patina_ref_tracer::geometry::World;
use patina_ref_tracer::limits::check_years;
use patina_ref_tracer::scene::{AgedLayers, AgedMaps, BakedGeometry, Environment, Scene, Shape};

use crate::animation::write_rgb8_gif;
use crate::sheet::contact_sheet;

/// Progress of a long pipeline: `(stage label, done, total)`, called from worker threads.
pub type PipelineProgress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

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

/// Bakes once, then ages and renders every age of the scene's `[aging]` table, writing under
/// `out`: the geometry maps (EXR and false-colour PNGs), per age the thickness maps (EXR) and
/// the frame (PNG + EXR), and a labelled contact sheet crediting `credit`.
pub fn age_and_render(
    scene: &Scene,
    out: &Path,
    credit: &str,
    progress: PipelineProgress<'_>,
) -> Result<AgingReport> {
    let aging = scene.aging_table()?;
    check_years(&aging.years).map_err(|m| Error::invalid("years", m))?;
    std::fs::create_dir_all(out).map_err(|source| Error::CreateDir {
        path: out.to_path_buf(),
        source,
    })?;
    let with_uvs;
    let scene = if scene.objects_needing_uvs().is_empty() {
        scene
    } else {
        let mut s = scene.clone();
        let objects = s.generate_missing_uvs()?;
        write_atlas_meshes(&s, &objects, out)?;
        with_uvs = s;
        &with_uvs
    };
    let world = scene.build_world();
    let camera = scene.camera.camera()?;
    let (baked, bake_stage) = bake_timed(scene, &world, &|d, t| progress("bake", d, t))?;
    write_geometry(&baked, scene, out)?;
    // Material models do not depend on the age: build them (and their albedo tables) once.
    let models = scene.material_models()?;
    let (mut render_rays, mut render_seconds, mut age_seconds) = (0u64, 0f64, 0f64);
    let mut frames = Vec::new();
    let mut thumbnails = Vec::new();
    for &y in &aging.years {
        let t = Instant::now();
        let aged = scene.age(&baked, y)?;
        age_seconds += t.elapsed().as_secs_f64();
        // A scene with only a growth program has one state, not an age: its files say so.
        let tag = match aging.environment {
            Some(_) => format!("{}y", years_label(y)),
            None => "program".to_string(),
        };
        write_aged(&aged, scene, out, &tag)?;
        let materials = scene.bind_materials(&models, &camera, &aged)?;
        let label = if aging.environment.is_some() {
            age_label(y)
        } else {
            "program".to_string()
        };
        let (film, stats) =
            scene.render_image(&world, &camera, &materials, scene.render, &|d, t| {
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
    // At most eight frames a row, the rows as even as the count allows (7 in one row, 9 as 5 + 4).
    let n = thumbnails.len().max(1);
    let columns = n.div_ceil(n.div_ceil(8)) as u32;
    let sheet = contact_sheet(
        &thumbnails,
        camera.width(),
        camera.height(),
        columns,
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
    write_rgb8_gif(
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

/// Writes the meshes of `objects` (those [`Scene::generate_missing_uvs`] gave an atlas) as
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

/// Writes the thickness maps of one state under `out` (one EXR per aged surface), named after
/// the surface as the geometry maps are: `thickness_<object name>_<tag>.exr` in texture space,
/// `thickness_screen_<tag>.exr` in screen space; `tag` is `"20y"` for an age, `"program"` for a
/// scene grown only by its growth program.
///
/// Releases before 0.2 named texture-space maps after the object's index
/// (`thickness_object<i>_<tag>.exr`). That name is still written, as a hard link to the same
/// file (a copy where the file system has no hard links), so scripts that read it keep working.
pub fn write_aged(aged: &AgedMaps, scene: &Scene, out: &Path, tag: &str) -> Result<()> {
    let write = |a: &AgedLayers, stem: String| -> Result<PathBuf> {
        let exr = out.join(format!("{stem}.exr"));
        let names: Vec<&str> = a.minerals.iter().map(|m| m.name()).collect();
        patina_maps::io::write_layer_maps_exr(&exr, &a.maps, &names)
            .map_err(|e| maps_error(&exr, e))?;
        Ok(exr)
    };
    match aged {
        AgedMaps::None => Ok(()),
        AgedMaps::Screen(a) => write(a, format!("thickness_screen_{tag}")).map(drop),
        AgedMaps::Texture(v) => {
            for (o, a) in v {
                let exr = write(a, format!("thickness_{}_{tag}", scene.objects[*o].name))?;
                let legacy = out.join(format!("thickness_object{o}_{tag}.exr"));
                if legacy != exr {
                    link_legacy_name(&exr, &legacy)?;
                }
            }
            Ok(())
        }
    }
}

/// Makes `legacy` name the same file as `file`: a hard link (a copy where hard links fail),
/// written atomically, so that an old file under that name is replaced whole.
fn link_legacy_name(file: &Path, legacy: &Path) -> Result<()> {
    write_atomically(legacy, |tmp| {
        std::fs::hard_link(file, tmp)
            .or_else(|_| std::fs::copy(file, tmp).map(drop))
            .map_err(|e| write_error(legacy, format!("linking to {}: {e}", file.display())))
    })
}

/// An age as a person says it: days below a month, months below a year, then years
/// (`"1 day"`, `"11 days"`, `"3 months"`, `"1 year"`, `"2.5 years"`).
#[must_use]
pub fn age_label(y: f32) -> String {
    let plural = |n: f32, one: &str, many: &str| {
        if n == 1.0 {
            format!("1 {one}")
        } else {
            format!("{} {many}", years_label(n))
        }
    };
    if y > 0.0 && y < 1.0 / 12.0 {
        plural((y * 365.25).round().max(1.0), "day", "days")
    } else if y > 0.0 && y < 1.0 {
        plural((y * 12.0).round().max(1.0), "month", "months")
    } else {
        plural(y, "year", "years")
    }
}

/// An age in years as file names and tags write it: `5` for 5.0, `2.5` for 2.5.
#[must_use]
pub fn years_label(y: f32) -> String {
    if y.fract() == 0.0 {
        format!("{y:.0}")
    } else {
        format!("{y}")
    }
}

fn env_label(e: Environment) -> &'static str {
    match e {
        Environment::Urban => "URBAN",
        Environment::Marine => "MARINE",
        Environment::Rural => "RURAL",
    }
}

fn maps_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ages_read_as_people_say_them() {
        assert_eq!(age_label(0.0), "0 years");
        assert_eq!(age_label(1.0 / 365.25), "1 day");
        assert_eq!(age_label(0.03), "11 days");
        assert_eq!(age_label(0.25), "3 months");
        assert_eq!(age_label(1.0), "1 year");
        assert_eq!(age_label(2.5), "2.5 years");
        assert_eq!(age_label(100.0), "100 years");
    }
}
