//! Watch a copper statue age: the whole pipeline of Dorsey & Hanrahan (1996), end to end.
//!
//! ```sh
//! cargo run --release --example copper_statue
//! ```
//!
//! With no arguments this loads `examples/scenes/statue.toml` (Thorvaldsen's *Maria*, 3D scan
//! by Geoffrey Marchal, CC BY 4.0), bakes the statue's texture-space incline and exposure maps
//! once, ages the copper in urban air through new, 2 days, 7 days (the interference colours of
//! the first Cu₂O film: brassy yellow, then magenta), 1, 5, 20 and 100 years, renders every age
//! at 512x512 and writes the frames, the thickness maps (EXR) and a labelled contact sheet under
//! `out/copper_statue/`.
//!
//! Copper is a mirror-like metal, so the statue stands in a photographed world to reflect: each
//! environment is lit by the fitting HDRI of `assets/hdri/` (HDRI by Greg Zaal, HDRI Haven,
//! CC0): urban air by `city.exr`, marine air by the `sunset.exr` seafront, rural air by the
//! `forest.exr` path. `--hdri FILE` picks another lat-long EXR.
//!
//! Options (all optional):
//!
//! ```text
//! --resolution N      square image size in pixels            (512)
//! --spp N             samples per pixel                      (8)
//! --ages A,B,...      ages in years                          (0,0.005,0.02,1,5,20,100)
//! --environment E     urban | marine | rural                 (urban)
//! --program FILE      a growth program (`program = [...]`, optional `environment`),
//!                     run after the environment at each age; see patina-ref-tracer's
//!                     scene::program for the step syntax
//! --mesh FILE.obj     another Y-up mesh, scaled to the statue's height (without UVs
//!                     it gets a generated atlas, written as atlas_statue.obj)
//! --hdri FILE.exr     another lat-long environment map      (by environment)
//! --frames N          N ages from 0 to the oldest of --ages, closer together early, for
//!                     the animation `aging.gif` (always written, one frame per age)
//! --map-size N        texture-space map size in texels       (512)
//! --out DIR           output folder                          (out/copper_statue)
//! ```

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use patina::patina_ref_tracer::geometry::{Mesh, Transform};
use patina::patina_ref_tracer::render::{EnvironmentMap, Light};
use patina::patina_ref_tracer::scene::program::load_program_file;
use patina::patina_ref_tracer::scene::{
    Coupling, Environment, Layer, LayeredMaterial, Material, Scene, Shape, Substrate, Thickness,
};
use patina_cli::pipeline::{self, StageTiming};
use patina_cli::progress::StageBars;

/// Everything the command line can change.
struct Options {
    resolution: u32,
    spp: u32,
    ages: Vec<f32>,
    environment: Environment,
    mesh: Option<PathBuf>,
    hdri: Option<PathBuf>,
    frames: Option<u32>,
    map_size: usize,
    out: PathBuf,
    program: Option<PathBuf>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            resolution: 512,
            spp: 8,
            // 0.005 and 0.02 years are 2 and 7 days: 57 and 113 nm of cuprite in urban air
            // (0.8 µm/yr^½, patina_maps::aging), two colours of its interference sequence. The
            // copper industry's account agrees on the pace: "within a few days of exposure ...
            // the surface begins to oxidise, changing its colour to chestnut brown" (Copper
            // Alliance, copper.fyi, "How do copper and copper alloy surfaces evolve in outdoor
            // conditions").
            ages: vec![0.0, 0.005, 0.02, 1.0, 5.0, 20.0, 100.0],
            environment: Environment::Urban,
            mesh: None,
            hdri: None,
            frames: None,
            map_size: 512,
            out: PathBuf::from("out/copper_statue"),
            program: None,
        }
    }
}

/// What `--help` prints.
const USAGE: &str = "usage: copper_statue [--resolution N] [--spp N] [--ages A,B,..] \
                     [--environment urban|marine|rural] [--mesh FILE.obj] [--hdri FILE.exr] \
                     [--frames N] [--map-size N] [--out DIR] [--program FILE]";

/// Parses the command line; `Ok(None)` means `--help` was asked for.
fn parse_options(args: impl IntoIterator<Item = String>) -> Result<Option<Options>, String> {
    let mut o = Options::default();
    let mut args = args.into_iter();
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or(format!("{flag} needs a value"));
        let number = |v: String, what: &str| {
            v.parse::<u32>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or(format!("{what} must be a positive whole number, got `{v}`"))
        };
        match flag.as_str() {
            "--resolution" => o.resolution = number(value()?, "--resolution")?,
            "--spp" => o.spp = number(value()?, "--spp")?,
            "--map-size" => o.map_size = number(value()?, "--map-size")? as usize,
            "--ages" => {
                o.ages = value()?
                    .split(',')
                    .map(|a| {
                        a.trim()
                            .parse::<f32>()
                            .ok()
                            .filter(|y| y.is_finite() && *y >= 0.0)
                            .ok_or(format!("--ages: `{a}` is not an age in years"))
                    })
                    .collect::<Result<_, _>>()?;
            }
            "--environment" => {
                o.environment = match value()?.as_str() {
                    "urban" => Environment::Urban,
                    "marine" => Environment::Marine,
                    "rural" => Environment::Rural,
                    other => {
                        return Err(format!(
                            "--environment: `{other}` is not urban, marine or rural"
                        ))
                    }
                }
            }
            "--mesh" => o.mesh = Some(PathBuf::from(value()?)),
            "--hdri" => o.hdri = Some(PathBuf::from(value()?)),
            "--frames" => o.frames = Some(number(value()?, "--frames")?),
            "--out" => o.out = PathBuf::from(value()?),
            "--program" => o.program = Some(PathBuf::from(value()?)),
            "--help" | "-h" => return Ok(None),
            other => return Err(format!("unknown option `{other}` (try --help)")),
        }
    }
    if let Some(n) = o.frames {
        o.ages = frame_ages(n, o.ages.iter().copied().fold(0.0, f32::max));
    }
    Ok(Some(o))
}

/// `n` ages from 0 to `oldest`, spaced quadratically: copper changes fastest in its first years
/// (the cuprite film), so early frames lie closer together.
fn frame_ages(n: u32, oldest: f32) -> Vec<f32> {
    if n == 1 {
        return vec![oldest];
    }
    let mut ages: Vec<f32> = (0..n)
        .map(|i| {
            let t = i as f32 / (n - 1) as f32;
            // Rounded to a tenth of a year so that the frame labels stay short.
            (oldest * t * t * 10.0).round() / 10.0
        })
        .collect();
    ages.dedup();
    ages
}

/// The statue scene with the options applied.
fn build_scene(o: &Options) -> Result<Scene, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/statue.toml");
    let mut scene = Scene::load(&path).map_err(|e| e.to_string())?;
    scene.camera.width = o.resolution;
    scene.camera.height = o.resolution;
    // A square frame: pull back so that the 1.9 m figure and its plinth fit.
    scene.camera.look_from = glam::Vec3::new(1.9, 1.45, 4.6);
    scene.camera.look_at = glam::Vec3::new(0.0, 0.9, 0.0);
    scene.camera.vfov_degrees = 28.0;
    scene.render.spp = o.spp;
    scene.render.max_depth = 3;
    let aging = scene
        .aging
        .as_mut()
        .ok_or("the statue scene lost its [aging] table")?;
    aging.years = o.ages.clone();
    aging.environment = Some(o.environment);
    aging.map_size = (o.map_size, o.map_size);
    aging.exposure_rays = 32;
    if let Some(file) = &o.program {
        let (env, program) = load_program_file(file).map_err(|e| e.to_string())?;
        if env.is_some() {
            aging.environment = env;
        }
        aging.program = Some(program);
    }

    // The world the copper reflects: the environment's HDRI replaces the scene's sky and sun.
    let hdri = o.hdri.clone().unwrap_or_else(|| {
        let name = match o.environment {
            Environment::Urban => "city.exr",
            Environment::Marine => "sunset.exr",
            Environment::Rural => "forest.exr",
        };
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assets/hdri")
            .join(name)
    });
    let map = EnvironmentMap::load_exr(&hdri, 1.0, 0.0).map_err(|e| format!("--hdri: {e}"))?;
    scene.lights = vec![Light::Environment(Arc::new(map))];

    // Bind the statue's layers to the mineral sequence the environment and the program grow,
    // bottom first.
    let start = aging.environment.map_or(&[][..], |e| e.layer_minerals());
    let minerals: Vec<&str> = match &aging.program {
        Some(p) => p.minerals_after(start).iter().map(|m| m.name()).collect(),
        None => start.iter().map(|m| m.name()).collect(),
    };
    let statue = scene
        .objects
        .iter()
        .position(|obj| obj.name == "statue")
        .ok_or("the statue scene has no object named `statue`")?;
    let material = scene.objects[statue].material;
    scene.materials[material].material = Material::Layered(LayeredMaterial {
        substrate: Substrate::Preset("copper".into()),
        coupling: Coupling::Physical,
        layers: minerals
            .iter()
            .map(|m| Layer {
                preset: (*m).to_string(),
                thickness: Thickness::Aging,
            })
            .collect(),
    });

    if let Some(mesh_path) = &o.mesh {
        let mesh = Mesh::load_obj(mesh_path).map_err(|e| e.to_string())?;
        let (lo, hi) = mesh.bounds();
        let height = (hi.y - lo.y).max(1e-6);
        let scale = 1.88 / height;
        let centre = (lo + hi) * 0.5;
        let placed = mesh.transformed(&Transform {
            scale,
            rotate_y_degrees: 0.0,
            translate: glam::Vec3::new(-centre.x * scale, -lo.y * scale, -centre.z * scale),
        });
        scene.objects[statue].shape = Shape::Mesh(placed);
    }
    Ok(scene)
}

fn main() -> ExitCode {
    let options = match parse_options(std::env::args().skip(1)) {
        Ok(Some(o)) => o,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("copper_statue: {e}");
            return ExitCode::FAILURE;
        }
    };
    let start = Instant::now();
    let scene = match build_scene(&options) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("copper_statue: {e}");
            return ExitCode::FAILURE;
        }
    };
    let env = scene
        .aging
        .as_ref()
        .and_then(|a| a.environment)
        .unwrap_or(Environment::Urban);
    eprintln!(
        "aging a copper statue in {} air: {:?} years, {}x{} px, {} spp",
        env.name(),
        options.ages,
        options.resolution,
        options.resolution,
        options.spp
    );
    let bars = StageBars::new();
    let report =
        pipeline::age_and_render(&scene, &options.out, &credit(&options), &|label, d, t| {
            bars.update(label, d, t)
        });
    match report {
        Ok(r) => {
            println!("contact sheet: {}", r.contact_sheet.display());
            println!("animation: {}", r.animation.display());
            println!(
                "frames, EXR thickness and geometry maps: {}/",
                options.out.display()
            );
            println!("{}", StageTiming::summary(&r.stages));
            println!("total {:.1} s", start.elapsed().as_secs_f64());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("copper_statue: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The contact sheet's credit line: the bundled statue's and HDRI's, only when they are used
/// (a `--mesh` or `--hdri` of the user's own carries its own terms).
fn credit(o: &Options) -> String {
    let mut parts = Vec::new();
    if o.mesh.is_none() {
        parts.push("3D SCAN BY GEOFFREY MARCHAL (CC BY 4.0)");
    }
    if o.hdri.is_none() {
        parts.push("HDRI BY GREG ZAAL (HDRI HAVEN, CC0)");
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| (*s).to_string()).collect()
    }

    #[test]
    fn credits_name_only_the_bundled_assets_in_use() {
        let default = Options::default();
        assert!(credit(&default).contains("MARCHAL") && credit(&default).contains("ZAAL"));
        let own_mesh = Options {
            mesh: Some(PathBuf::from("cow.obj")),
            ..Options::default()
        };
        assert!(!credit(&own_mesh).contains("MARCHAL") && credit(&own_mesh).contains("ZAAL"));
        let own_both = Options {
            hdri: Some(PathBuf::from("sky.exr")),
            ..own_mesh
        };
        assert_eq!(credit(&own_both), "");
    }

    #[test]
    fn help_is_not_an_error() {
        for flag in ["--help", "-h"] {
            assert!(matches!(parse_options(args(&[flag])), Ok(None)), "{flag}");
            // Even after other options.
            assert!(matches!(
                parse_options(args(&["--spp", "2", flag])),
                Ok(None)
            ));
        }
        assert!(USAGE.contains("--resolution") && USAGE.contains("--out"));
    }

    #[test]
    fn options_parse_and_bad_ones_are_errors() {
        let o = parse_options(args(&["--spp", "3", "--ages", "0,2.5"]))
            .unwrap()
            .unwrap();
        assert_eq!((o.spp, o.ages), (3, vec![0.0, 2.5]));
        for bad in [
            &["--spp", "0"][..],
            &["--bogus"],
            &["--spp"],
            &["--ages", "x"],
        ] {
            assert!(parse_options(args(bad)).is_err(), "{bad:?}");
        }
    }
}
