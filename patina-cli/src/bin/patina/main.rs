//! `patina`: bake geometry maps, age copper and render it, from a scene file.
//!
//! ```text
//! patina bake   SCENE [-o DIR]                  incline/exposure maps (EXR + false-colour PNGs)
//! patina render SCENE [-o FILE.png] [--years Y] one image (aging layers at age Y, else bare)
//! patina age    SCENE [--years 0,5,25,100] [--environment urban] [--program FILE] [-o DIR]
//!                                               bake once, age and render every age
//! patina fit    TEXTURE [--top brochantite] [--coupling physical] [--environment auto]
//!               [--mask M] [--geometry G.exr] [--then-age=-20,+30] [-o DIR]
//!                                               thickness maps + age from a colour texture
//! patina maps   bake | grow | op | convert | show   the 2003 steps one at a time, on map files
//! patina export SCENE --years 0,5,20 -o OUT.glb  glTF 2.0 with fitted PBR textures per age
//! ```
//!
//! Every command ends with a line of timings; any error prints one message and exits non-zero.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod maps;

use patina_cli::pipeline::{self, StageTiming};
use patina_cli::progress::StageBars;
use patina_ref_tracer::error::{Error, Result};
use patina_ref_tracer::limits::check_years;
use patina_ref_tracer::render::{RenderSettings, RenderStats};
use patina_ref_tracer::scene::{self, AgedMaps, Scene};

#[derive(Parser)]
#[command(
    name = "patina",
    version,
    about = "Age copper with Kubelka-Munk patina and render it"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bake incline and exposure maps (the scene's `[aging]` table says where and how).
    Bake {
        /// Scene file (.toml, or .ray for the COS 426 format).
        scene: PathBuf,
        /// Output folder (default: `out/<scene name>`).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Render one image.
    Render {
        /// Scene file.
        scene: PathBuf,
        /// Output image, FILE.png or FILE.exr (the other format is written beside it, with the
        /// same name).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Age layers marked "aging" to this many years first (default: bare metal).
        #[arg(long)]
        years: Option<f32>,
        /// Samples per pixel (default: the scene's).
        #[arg(long)]
        spp: Option<u32>,
    },
    /// Bake once, then age and render every age; writes frames, maps and a contact sheet.
    Age {
        /// Scene file.
        scene: PathBuf,
        /// Ages in years, comma-separated (default: the scene's).
        #[arg(long, value_delimiter = ',')]
        years: Option<Vec<f32>>,
        /// Environment: urban, marine or rural (default: the scene's).
        #[arg(long)]
        environment: Option<String>,
        /// Growth program file (`program = [...]`, optional `environment`); replaces the
        /// scene's program (and its environment, if the file names one).
        #[arg(long)]
        program: Option<PathBuf>,
        /// Samples per pixel (default: the scene's).
        #[arg(long)]
        spp: Option<u32>,
        /// Output folder (default: `out/<scene name>`).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Fit per-texel cuprite and top-layer thickness to a colour texture, date it, and
    /// optionally age it forwards or backwards.
    Fit(FitArgs),
    /// Map files one step at a time: bake, grow, op, convert (EXR <-> 24-bit RGB), show.
    Maps {
        #[command(subcommand)]
        command: maps::MapsCommand,
    },
    /// Export the aged objects as binary glTF 2.0 with metallic-roughness textures fitted per
    /// texel (one material variant per age), plus the fit residual per texel as EXRs.
    Export {
        /// Scene file (texture-space aging, meshes with UVs).
        scene: PathBuf,
        /// Ages in years, comma-separated (default: the scene's).
        #[arg(long, value_delimiter = ',')]
        years: Option<Vec<f32>>,
        /// Output .glb (default: `out/<scene name>.glb`).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Young cuprite's interference colours: `tint` in the base colour (exact at normal
        /// incidence, no change of hue with angle), or `iridescence` as
        /// KHR_materials_iridescence (hue changes with angle; colours far less accurate,
        /// see the README).
        #[arg(long, default_value = "tint", value_parser = ["tint", "iridescence"])]
        thin_film: String,
    },
}

/// Arguments of `patina fit`.
#[derive(clap::Args)]
struct FitArgs {
    /// Colour texture in texture space: a linear EXR (R, G, B) or an sRGB PNG.
    texture: PathBuf,
    /// Top layer: brochantite, antlerite, atacamite or black_crust.
    #[arg(long, default_value = "brochantite")]
    top: String,
    /// Coupling: physical, dorsey_hanrahan, pharr or ratio_squared.
    #[arg(long, default_value = "physical")]
    coupling: String,
    /// What the texture's colours hold of the surface's gloss: `included` (a photograph under
    /// diffuse light) or `excluded` (a cross-polarised photograph, a de-lit or painted albedo).
    #[arg(long, default_value = "included")]
    gloss: String,
    /// Environment to date with: urban, marine, rural, or auto (the best explanation).
    #[arg(long, default_value = "auto")]
    environment: String,
    /// Mask (PNG or EXR, same size): texels below 1/2 are not fitted.
    #[arg(long)]
    mask: Option<PathBuf>,
    /// Geometry maps in the texture's space (the EXR `patina bake` writes) for per-texel
    /// favourability; without them an open, up-facing surface is assumed.
    #[arg(long)]
    geometry: Option<PathBuf>,
    /// Colour noise per channel, in sRGB units (0.01 = 2.55 of 255).
    #[arg(long, default_value_t = 0.01)]
    noise: f32,
    /// Years to age the fitted surface by, comma-separated; negative = earlier
    /// (e.g. `--then-age=-20,+30`).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    then_age: Vec<String>,
    /// Output folder (default: `out/fit_<texture name>`).
    #[arg(short, long)]
    output: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("patina: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(stem)
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::CreateDir {
        path: dir.to_path_buf(),
        source,
    })
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Maps {
            command: maps::MapsCommand::Bake { scene, output },
        } => run(Command::Bake { scene, output }),
        Command::Maps { command } => maps::run(command),
        Command::Bake { scene, output } => {
            let mut s = Scene::load(&scene)?;
            // Refuse before creating anything if the bake would write no maps.
            s.check_bake_targets()?;
            let out = output.unwrap_or_else(|| default_output(&scene));
            create_dir(&out)?;
            // Meshes without UVs get an atlas; it is written beside the maps baked over it.
            let atlased = s.generate_missing_uvs()?;
            pipeline::write_atlas_meshes(&s, &atlased, &out)?;
            let world = s.build_world();
            let bars = StageBars::new();
            let (baked, stage) =
                pipeline::bake_timed(&s, &world, &|d, t| bars.update("bake", d, t))?;
            pipeline::write_geometry(&baked, &s, &out)?;
            println!("maps in {}", out.display());
            println!("{}", StageTiming::summary(&[stage]));
            Ok(())
        }
        Command::Render {
            scene,
            output,
            years,
            spp,
        } => {
            let mut s = Scene::load(&scene)?;
            if let Some(n) = spp {
                s.check_render_work(n).map_err(as_flag("--spp"))?;
            }
            let spp = spp.unwrap_or(s.render.spp);
            if let Some(y) = years {
                check_years(&[y]).map_err(|m| Error::invalid("--years", m))?;
            }
            if years.is_some() {
                s.generate_missing_uvs()?;
            }
            let out = output.unwrap_or_else(|| default_output(&scene).with_extension("png"));
            let (png, exr) = image_paths(&out)?;
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                create_dir(dir)?;
            }
            let world = s.build_world();
            let camera = s.camera.camera()?;
            let bars = StageBars::new();
            let mut stages = Vec::new();
            let aged = match years {
                Some(y) => {
                    let (baked, stage) =
                        pipeline::bake_timed(&s, &world, &|d, t| bars.update("bake", d, t))?;
                    stages.push(stage);
                    s.age(&baked, y)?
                }
                None => AgedMaps::None,
            };
            let materials = s.surface_materials(&camera, &aged)?;
            let settings = RenderSettings { spp, ..s.render };
            let (film, stats) =
                s.render_image(&world, &camera, &materials, settings, &|d, t| {
                    bars.update("render", d, t)
                })?;
            warn_dropped(&stats);
            stages.push(StageTiming {
                name: "render".into(),
                rays: stats.rays,
                seconds: stats.seconds,
            });
            film.write_png(&png, 1.0)?;
            film.write_exr(&exr)?;
            println!("image: {} (linear: {})", png.display(), exr.display());
            println!("{}", StageTiming::summary(&stages));
            Ok(())
        }
        Command::Age {
            scene,
            years,
            environment,
            program,
            spp,
            output,
        } => {
            let mut s = Scene::load(&scene)?;
            let aging = s.aging.as_mut().ok_or_else(|| {
                Error::invalid("aging", format!("{} has no [aging] table", scene.display()))
            })?;
            if let Some(file) = program {
                let (env, p) = scene::program::load_program_file(&file)?;
                aging.program = Some(p);
                if env.is_some() {
                    aging.environment = env;
                }
            }
            if let Some(y) = years {
                check_years(&y).map_err(|m| Error::invalid("--years", m))?;
                aging.years = y;
            }
            if let Some(e) = environment {
                aging.environment = Some(match e.as_str() {
                    "urban" => scene::Environment::Urban,
                    "marine" => scene::Environment::Marine,
                    "rural" => scene::Environment::Rural,
                    other => {
                        return Err(Error::invalid(
                            "environment",
                            format!("`{other}` is not one of urban, marine, rural"),
                        ))
                    }
                });
            }
            if aging.environment.is_none() && aging.years != [0.0] {
                return Err(Error::invalid(
                    "years",
                    "ages need an environment (the scene's, --environment, or the program \
                     file's): a growth program alone does not depend on age",
                ));
            }
            if let Some(spp) = spp {
                s.check_render_work(spp).map_err(as_flag("--spp"))?;
                s.render.spp = spp;
            }
            let out = output.unwrap_or_else(|| default_output(&scene));
            let bars = StageBars::new();
            let report = pipeline::age_and_render(&s, &out, CREDIT, &|label, d, t| {
                bars.update(label, d, t)
            })?;
            println!(
                "{} frames, thickness maps and {} in {}",
                report.frames.len(),
                report.contact_sheet.display(),
                out.display()
            );
            println!("animation: {}", report.animation.display());
            println!("{}", StageTiming::summary(&report.stages));
            Ok(())
        }
        Command::Export {
            scene,
            years,
            output,
            thin_film,
        } => {
            let film = if thin_film == "iridescence" {
                patina_gltf::FilmExport::Iridescence
            } else {
                patina_gltf::FilmExport::Tint
            };
            let mut s = Scene::load(&scene)?;
            // Scanned meshes rarely have UVs: give them an atlas, as `age` does.
            s.generate_missing_uvs()?;
            let years = match years {
                Some(y) => y,
                None => s
                    .aging
                    .as_ref()
                    .map(|a| a.years.clone())
                    .unwrap_or_default(),
            };
            let out = output.unwrap_or_else(|| default_output(&scene).with_extension("glb"));
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                create_dir(dir)?;
            }
            let bars = StageBars::new();
            let report =
                patina_cli::export::export_glb_with(&s, &years, &out, film, &|l, d, t| {
                    bars.update(l, d, t)
                })?;
            for f in &report.fits {
                println!(
                    "{} at {} y: fit residual (relative RMS radiance) mean {:.4}, p95 {:.4}, \
                     max {:.4} over {} texels ({} grid fits); per texel: {}",
                    f.object,
                    pipeline::years_label(f.years),
                    f.stats.mean,
                    f.stats.p95,
                    f.stats.max,
                    f.stats.texels,
                    f.stats.grid_nodes,
                    f.residual_exr.display()
                );
            }
            println!("glTF: {}", report.glb.display());
            println!("{}", StageTiming::summary(&report.stages));
            Ok(())
        }
        Command::Fit(args) => fit_command(args),
    }
}

fn fit_command(args: FitArgs) -> Result<()> {
    let FitArgs {
        texture,
        top,
        coupling,
        gloss,
        environment,
        mask,
        geometry,
        noise,
        then_age,
        output,
    } = args;
    let gloss = patina_fit::Gloss::from_name(&gloss).ok_or_else(|| {
        Error::invalid(
            "--gloss",
            format!("`{gloss}` is not one of included, excluded"),
        )
    })?;
    let (top, coupling, environment) = (top.as_str(), coupling.as_str(), environment.as_str());
    use patina_core::SpecularCoupling;
    let top = match patina_maps::Mineral::from_name(top) {
        Some(m) if m != patina_maps::Mineral::Cuprite => m,
        _ => {
            return Err(Error::invalid(
                "--top",
                format!("`{top}` is not one of brochantite, antlerite, atacamite, black_crust"),
            ))
        }
    };
    let coupling = match coupling {
        "physical" => SpecularCoupling::Physical,
        "dorsey_hanrahan" => SpecularCoupling::DorseyHanrahan,
        "pharr" => SpecularCoupling::Pharr,
        "ratio_squared" => SpecularCoupling::RatioSquared,
        other => {
            return Err(Error::invalid(
                "--coupling",
                format!("`{other}` is not one of physical, dorsey_hanrahan, pharr, ratio_squared"),
            ))
        }
    };
    let environment = match environment {
        "auto" => None,
        e => Some(patina_maps::Environment::from_name(e).ok_or_else(|| {
            Error::invalid(
                "--environment",
                format!("`{e}` is not one of urban, marine, rural, auto"),
            )
        })?),
    };
    if !(noise.is_finite() && noise > 0.0) {
        return Err(Error::invalid(
            "--noise",
            format!("must be finite and > 0, got {noise}"),
        ));
    }
    let mut deltas = Vec::new();
    for t in &then_age {
        match t.trim().parse::<f32>() {
            Ok(v) if v.is_finite() => deltas.push(v),
            _ => {
                return Err(Error::invalid(
                    "--then-age",
                    format!("`{t}` is not a number of years (e.g. +30 or -20)"),
                ))
            }
        }
    }
    let output = output.unwrap_or_else(|| {
        let stem = texture
            .file_stem()
            .map_or_else(|| "texture".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("out").join(format!("fit_{stem}"))
    });
    let job = patina_fit::FitJob {
        texture: texture.clone(),
        mask,
        top,
        coupling,
        gloss,
        environment,
        geometry,
        noise,
        then_age: deltas,
        output: output.clone(),
    };
    let report = patina_fit::job::run(&job).map_err(|e| Error::invalid("fit", e.to_string()))?;
    println!("{}", report.summary(&texture));
    println!("maps and previews in {}", output.display());
    Ok(())
}

/// Renames an argument error after the command-line flag that supplied the value.
fn as_flag(flag: &'static str) -> impl Fn(Error) -> Error {
    move |e| match e {
        Error::InvalidArgument { message, .. } => Error::invalid(flag, message),
        other => other,
    }
}

/// The PNG and EXR that `render -o out` writes: `out` names either (`.png` or `.exr`, any
/// case) and the other gets the same name with its own extension; a name without an extension
/// gets both added. Anything else is refused rather than written in the wrong format.
fn image_paths(out: &Path) -> Result<(PathBuf, PathBuf)> {
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("png") => Ok((out.to_path_buf(), out.with_extension("exr"))),
        Some("exr") => Ok((out.with_extension("png"), out.to_path_buf())),
        None => Ok((out.with_extension("png"), out.with_extension("exr"))),
        Some(other) => Err(Error::invalid(
            "-o",
            format!(
                "{}: `.{other}` is not an image format patina writes (use .png or .exr)",
                out.display()
            ),
        )),
    }
}

/// The credit every image of the bundled statues must carry.
const CREDIT: &str = "3D SCAN BY GEOFFREY MARCHAL (CC BY 4.0)";

fn warn_dropped(stats: &RenderStats) {
    if stats.dropped_samples > 0 {
        eprintln!(
            "patina: warning: {} samples had non-finite radiance and were dropped",
            stats.dropped_samples
        );
    }
}
