//! `patina`: bake geometry maps, age copper and render it, from a scene file.
//!
//! ```text
//! patina bake   SCENE [-o DIR]                  incline/exposure maps (EXR + false-colour PNGs)
//! patina render SCENE [-o FILE.png] [--years Y] one image (aging layers at age Y, else bare)
//! patina age    SCENE [--years 0,5,25,100] [--environment urban] [-o DIR]
//!                                               bake once, age and render every age
//! ```
//!
//! Every command ends with a line of timings; any error prints one message and exits non-zero.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use patina_ref_tracer::bake::Progress;
use patina_ref_tracer::error::{Error, Result};
use patina_ref_tracer::pipeline::{self, AgedMaps};
use patina_ref_tracer::render::sheet::contact_sheet;
use patina_ref_tracer::render::{Film, RenderSettings, RenderStats};
use patina_ref_tracer::scene::{self, BakedGeometry, Scene};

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
    /// Bake incline and exposure maps (the scene's [aging] table says where and how).
    Bake {
        /// Scene file (.toml, or .ray for the COS 426 format).
        scene: PathBuf,
        /// Output folder (default: out/<scene name>).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Render one image.
    Render {
        /// Scene file.
        scene: PathBuf,
        /// Output PNG (an EXR with the same name is written beside it).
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
        /// Samples per pixel (default: the scene's).
        #[arg(long)]
        spp: Option<u32>,
        /// Output folder (default: out/<scene name>).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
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

/// Timings of one stage for the closing line.
struct Stage {
    name: String,
    rays: u64,
    seconds: f64,
}

impl Stage {
    fn line(stages: &[Stage]) -> String {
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

fn bar(len: usize, what: &str) -> ProgressBar {
    let b = ProgressBar::new(len as u64);
    b.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:40}] {pos}/{len} {elapsed_precise}")
            .expect("the template is valid")
            .progress_chars("=> "),
    );
    b.set_prefix(what.to_string());
    b
}

fn default_output(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(stem)
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Bake { scene, output } => {
            let s = Scene::load(&scene)?;
            let out = output.unwrap_or_else(|| default_output(&scene));
            create_dir(&out)?;
            let world = s.build_world();
            let (baked, stage) = bake(&s, &world)?;
            write_geometry(&baked, &s, &out)?;
            println!("maps in {}", out.display());
            println!("{}", Stage::line(&[stage]));
            Ok(())
        }
        Command::Render {
            scene,
            output,
            years,
            spp,
        } => {
            let s = Scene::load(&scene)?;
            let out = output.unwrap_or_else(|| default_output(&scene).with_extension("png"));
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                create_dir(dir)?;
            }
            let world = s.build_world();
            let camera = s.camera.camera()?;
            let mut stages = Vec::new();
            let aged = match years {
                Some(y) => {
                    let (baked, stage) = bake(&s, &world)?;
                    stages.push(stage);
                    pipeline::age(&s, &baked, y)?
                }
                None => AgedMaps::None,
            };
            let materials = pipeline::surface_materials(&s, &camera, &aged)?;
            let settings = settings(&s, spp);
            let (film, stats) = render(&s, &world, &camera, &materials, settings, "render")?;
            stages.push(stage_of("render", &stats));
            write_film(&film, &out)?;
            println!("image: {}", out.display());
            println!("{}", Stage::line(&stages));
            Ok(())
        }
        Command::Age {
            scene,
            years,
            environment,
            spp,
            output,
        } => {
            let mut s = Scene::load(&scene)?;
            let aging = s.aging.as_mut().ok_or_else(|| {
                Error::invalid("aging", format!("{} has no [aging] table", scene.display()))
            })?;
            if let Some(y) = years {
                aging.years = y;
            }
            if let Some(e) = environment {
                aging.environment = match e.as_str() {
                    "urban" => scene::Environment::Urban,
                    "marine" => scene::Environment::Marine,
                    "rural" => scene::Environment::Rural,
                    other => {
                        return Err(Error::invalid(
                            "environment",
                            format!("`{other}` is not one of urban, marine, rural"),
                        ))
                    }
                };
            }
            if let Some(bad) = aging.years.iter().find(|y| !(y.is_finite() && **y >= 0.0)) {
                return Err(Error::invalid(
                    "years",
                    format!("ages must be finite and >= 0, got {bad}"),
                ));
            }
            let years = aging.years.clone();
            let out = output.unwrap_or_else(|| default_output(&scene));
            create_dir(&out)?;
            let world = s.build_world();
            let camera = s.camera.camera()?;
            let (baked, bake_stage) = bake(&s, &world)?;
            write_geometry(&baked, &s, &out)?;
            let settings = settings(&s, spp);
            let mut stages = vec![bake_stage];
            let (mut render_rays, mut render_seconds, mut age_seconds) = (0u64, 0f64, 0f64);
            let mut frames = Vec::new();
            for &y in &years {
                let t = Instant::now();
                let aged = pipeline::age(&s, &baked, y)?;
                age_seconds += t.elapsed().as_secs_f64();
                write_aged(&aged, &out, y)?;
                let materials = pipeline::surface_materials(&s, &camera, &aged)?;
                let (film, stats) = render(
                    &s,
                    &world,
                    &camera,
                    &materials,
                    settings,
                    &format!("{y} years"),
                )?;
                render_rays += stats.rays;
                render_seconds += stats.seconds;
                let path = out.join(format!("age_{}.png", years_label(y)));
                write_film(&film, &path)?;
                frames.push((film.to_srgb8(1.0), format!("{} YEARS", years_label(y))));
            }
            let (w, h) = (camera.width(), camera.height());
            let env = s.aging.as_ref().map_or("", |a| env_name(a.environment));
            let sheet = contact_sheet(
                &frames,
                w,
                h,
                frames.len().min(6) as u32,
                &format!("COPPER AGING, {env}"),
                "3D SCAN BY GEOFFREY MARCHAL (CC BY 4.0)",
            )?;
            let sheet_path = out.join("contact_sheet.png");
            sheet.write_png(&sheet_path)?;
            stages.push(Stage {
                name: "age".into(),
                rays: 0,
                seconds: age_seconds,
            });
            stages.push(Stage {
                name: "render".into(),
                rays: render_rays,
                seconds: render_seconds,
            });
            println!("frames, maps and contact sheet in {}", out.display());
            println!("{}", Stage::line(&stages));
            Ok(())
        }
    }
}

fn env_name(e: scene::Environment) -> &'static str {
    match e {
        scene::Environment::Urban => "URBAN",
        scene::Environment::Marine => "MARINE",
        scene::Environment::Rural => "RURAL",
    }
}

/// `5` for 5.0, `2.5` for 2.5.
fn years_label(y: f32) -> String {
    if y.fract() == 0.0 {
        format!("{y:.0}")
    } else {
        format!("{y}")
    }
}

fn settings(s: &Scene, spp: Option<u32>) -> RenderSettings {
    RenderSettings {
        spp: spp.unwrap_or(s.render.spp),
        seed: s.render.seed,
    }
}

fn stage_of(name: &str, stats: &RenderStats) -> Stage {
    Stage {
        name: name.into(),
        rays: stats.rays,
        seconds: stats.seconds,
    }
}

fn bake(s: &Scene, world: &patina_ref_tracer::geometry::World) -> Result<(BakedGeometry, Stage)> {
    let start = Instant::now();
    let b = bar(0, "bake");
    let progress = |done: usize, total: usize| {
        b.set_length(total as u64);
        b.set_position(done as u64);
    };
    let progress: Progress<'_> = &progress;
    let baked = s.bake_geometry(world, progress)?;
    b.finish_and_clear();
    let rays_per_point = u64::from(s.aging.as_ref().map_or(0, |a| a.exposure_rays));
    let covered: u64 = match &baked {
        BakedGeometry::Screen(g) => count_covered(g),
        BakedGeometry::Texture(v) => v.iter().map(|(_, g)| count_covered(g)).sum(),
    };
    Ok((
        baked,
        Stage {
            name: "bake".into(),
            rays: covered * rays_per_point,
            seconds: start.elapsed().as_secs_f64(),
        },
    ))
}

fn count_covered(g: &patina_maps::GeomMaps) -> u64 {
    g.coverage.as_slice().iter().filter(|&&c| c).count() as u64
}

fn render(
    s: &Scene,
    world: &patina_ref_tracer::geometry::World,
    camera: &patina_ref_tracer::Camera,
    materials: &[patina_ref_tracer::render::SurfaceMaterial],
    settings: RenderSettings,
    label: &str,
) -> Result<(Film, RenderStats)> {
    let b = bar(0, label);
    let progress = |done: usize, total: usize| {
        b.set_length(total as u64);
        b.set_position(done as u64);
    };
    let r = pipeline::render_scene(s, world, camera, materials, settings, &progress);
    b.finish_and_clear();
    let (film, stats) = r?;
    if stats.dropped_samples > 0 {
        eprintln!(
            "patina: warning: {} samples had non-finite radiance and were dropped",
            stats.dropped_samples
        );
    }
    Ok((film, stats))
}

fn write_film(film: &Film, png: &Path) -> Result<()> {
    film.write_png(png, 1.0)?;
    film.write_exr(&png.with_extension("exr"))
}

fn maps_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn write_geometry(baked: &BakedGeometry, s: &Scene, out: &Path) -> Result<()> {
    let write = |g: &patina_maps::GeomMaps, stem: String| -> Result<()> {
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
                write(g, format!("geometry_{}", s.objects[*o].name))?;
            }
            Ok(())
        }
    }
}

fn write_aged(aged: &AgedMaps, out: &Path, years: f32) -> Result<()> {
    let write = |a: &pipeline::AgedLayers, stem: String| -> Result<()> {
        let exr = out.join(format!("{stem}.exr"));
        let names: Vec<&str> = a.minerals.iter().map(|m| m.name()).collect();
        patina_maps::io::write_layer_maps_exr(&exr, &a.maps, &names)
            .map_err(|e| maps_error(&exr, e))
    };
    let label = years_label(years);
    match aged {
        AgedMaps::None => Ok(()),
        AgedMaps::Screen(a) => write(a, format!("thickness_screen_{label}y")),
        AgedMaps::Texture(v) => {
            for (o, a) in v {
                write(a, format!("thickness_object{o}_{label}y"))?;
            }
            Ok(())
        }
    }
}
