//! `patina maps ...`: the 2003 workflow's steps one at a time, on map files.
//!
//! ```text
//! patina maps bake SCENE [-o DIR]                          incline/exposure maps (as `patina bake`)
//! patina maps grow GENERATOR -g GEOM.exr [-i IN.exr] -o OUT.exr [--seed S] [--step N] --layer L --key value ...
//! patina maps op OPERATOR    -g GEOM.exr [-i IN.exr] -o OUT.exr [--seed S] [--step N] --key value ...
//! patina maps convert IN.exr -g GEOM.exr -o STEM [--microns-per-level 0.5]   EXR -> one 24-bit PNG per layer
//! patina maps convert A.png B.png ... -o OUT.exr [--layers a,b] [--geometry-out GEOM.exr]
//! patina maps show FILE.exr -o OUT.png [--channel NAME] [--range LO,HI] [-g GEOM.exr]
//! ```
//!
//! `grow` and `op` take the step's keys as `--key value` (the keys of a program step, see
//! `patina_ref_tracer::scene::program`). A step with `--seed S --step N` draws exactly the random
//! numbers step `N` of a program run with seed `S` draws, so running a program's steps one by one
//! reproduces `patina age` bit for bit.

use std::path::{Path, PathBuf};

use clap::Subcommand;
use patina_maps::io::{
    read_geom_maps_exr, read_layer_maps_exr, write_false_colour_png, write_geom_maps_exr,
    write_layer_maps_exr, IoError, Rgb24Codec,
};
use patina_maps::program::{Grown, Program};
use patina_maps::{GeomMaps, Map, Mineral};
use patina_ref_tracer::error::{Error, Location, Result};
use patina_ref_tracer::scene::program::step_from_args;

/// The `maps` subcommands.
#[derive(Subcommand)]
pub enum MapsCommand {
    /// Bake incline and exposure maps of a scene (the same as `patina bake`).
    Bake {
        /// Scene file (.toml or .ray).
        scene: PathBuf,
        /// Output folder (default: `out/<scene name>`).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Grow one layer with a generator: steady, random_deposition, ballistic.
    #[command(
        after_help = "Options: -g/--geometry GEOM.exr (required), -i/--input LAYERS.exr (default: bare \
                      metal), -o/--output OUT.exr (required), --seed S (0), --step N (0), then the \
                      step's keys, e.g. --layer cuprite --rate 0.05 --steps 100 --scaling incline*exposure"
    )]
    Grow {
        /// Generator name.
        generator: String,
        /// `-g GEOM.exr -i IN.exr -o OUT.exr --seed S --step N` and the step's `--key value`s.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Apply an operator: coat, erode, fill, polish, offset.
    #[command(
        after_help = "Options as for `grow`, then the operator's keys, e.g. --level 10 (polish) or \
                      --layer atacamite --amount 2 (coat)"
    )]
    Op {
        /// Operator name.
        operator: String,
        /// `-g GEOM.exr -i IN.exr -o OUT.exr` and the operator's `--key value`s.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Convert layer maps between EXR (f32) and the 2003 24-bit RGB PNGs.
    Convert {
        /// One layer-map EXR, or one 24-bit PNG per layer (bottom first).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// EXR -> PNG: the stem of the PNGs (`STEM_<layer>.png`); PNG -> EXR: the EXR.
        #[arg(short, long)]
        output: PathBuf,
        /// EXR -> PNG: the geometry maps the PNGs' G and B channels carry.
        #[arg(short, long)]
        geometry: Option<PathBuf>,
        /// PNG -> EXR: also write the incline and exposure the PNGs carry as geometry maps.
        #[arg(long)]
        geometry_out: Option<PathBuf>,
        /// PNG -> EXR: layer names, bottom first (default: the mineral each file name ends with).
        #[arg(long, value_delimiter = ',')]
        layers: Option<Vec<String>>,
        /// Thickness of one red level, µm.
        #[arg(long, default_value_t = 0.5)]
        microns_per_level: f32,
    },
    /// Write a false-colour PNG of one channel (dark = low, bright = high, grey = uncovered).
    Show {
        /// A layer-map or geometry-map EXR.
        input: PathBuf,
        /// The PNG to write.
        #[arg(short, long)]
        output: PathBuf,
        /// A layer name, `total` (layer maps, the default), or incline / exposure / accessibility.
        #[arg(long)]
        channel: Option<String>,
        /// Value range mapped to dark..bright (default: 0..max, incline -1..1, exposure 0..1).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        range: Option<Vec<f32>>,
        /// Geometry maps whose coverage greys out uncovered texels.
        #[arg(short, long)]
        geometry: Option<PathBuf>,
    },
}

fn io_error(e: IoError) -> Error {
    let full = e.to_string();
    let prefix = format!("{}: ", e.path.display());
    let message = full.strip_prefix(&prefix).unwrap_or(&full).to_string();
    Error::parse(Location::file(&e.path), "", message)
}

fn usage(message: impl Into<String>) -> Error {
    Error::invalid("maps", message)
}

/// The minerals of a layer file's channel names.
fn minerals_of(path: &Path, names: &[String]) -> Result<Vec<Mineral>> {
    names
        .iter()
        .map(|n| {
            Mineral::from_name(n).ok_or_else(|| {
                Error::parse(
                    Location::file(path),
                    "",
                    format!(
                        "layer `{n}` is not a mineral preset name (cuprite, brochantite, antlerite, \
                         atacamite, black_crust)"
                    ),
                )
            })
        })
        .collect()
}

fn read_grown(path: &Path) -> Result<Grown> {
    let (layers, names) = read_layer_maps_exr(path).map_err(io_error)?;
    let minerals = minerals_of(path, &names)?;
    Grown::new(layers, minerals).map_err(|e| Error::parse(Location::file(path), "", e.to_string()))
}

fn write_grown(path: &Path, grown: &Grown) -> Result<()> {
    write_layer_maps_exr(path, &grown.layers, &grown.names()).map_err(io_error)
}

/// `grow`/`op`: split off the file options, parse the rest as the step, run it, write.
fn run_step(kind: &str, name: &str, args: &[String]) -> Result<()> {
    let (mut geometry, mut input, mut output) = (None, None, None);
    let (mut seed, mut step_index) = (0u64, 0usize);
    let mut rest = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .cloned()
                .ok_or_else(|| usage(format!("{a} needs a value")))
        };
        match a.as_str() {
            "-g" | "--geometry" => geometry = Some(PathBuf::from(value()?)),
            "-i" | "--input" => input = Some(PathBuf::from(value()?)),
            "-o" | "--output" => output = Some(PathBuf::from(value()?)),
            "--seed" => {
                let v = value()?;
                seed = v
                    .parse()
                    .map_err(|_| usage(format!("--seed must be a whole number >= 0, got `{v}`")))?;
            }
            "--step" => {
                let v = value()?;
                step_index = v
                    .parse()
                    .map_err(|_| usage(format!("--step must be a whole number >= 0, got `{v}`")))?;
            }
            _ => rest.push(a.clone()),
        }
    }
    let geometry = geometry.ok_or_else(|| usage("missing -g/--geometry GEOM.exr"))?;
    let output = output.ok_or_else(|| usage("missing -o/--output OUT.exr"))?;
    let step = step_from_args(kind, name, &rest)?;
    let geom = read_geom_maps_exr(&geometry).map_err(io_error)?;
    let start = match &input {
        Some(p) => read_grown(p)?,
        None => Grown::bare(geom.width(), geom.height()),
    };
    if (start.layers.width(), start.layers.height()) != (geom.width(), geom.height()) {
        return Err(usage(format!(
            "{} is {}x{} but the geometry maps {} are {}x{}",
            input
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string()),
            start.layers.width(),
            start.layers.height(),
            geometry.display(),
            geom.width(),
            geom.height()
        )));
    }
    let mut grown = start;
    step.apply(&mut grown, &geom, Program::step_seed(seed, step_index))
        .map_err(|e| usage(format!("{kind} {name}: {e}")))?;
    write_grown(&output, &grown)?;
    let totals = grown.layers.totals();
    let covered = geom.covered_count().max(1) as f64;
    let mean: f64 = totals
        .as_slice()
        .iter()
        .zip(geom.coverage.as_slice())
        .filter(|(_, &c)| c)
        .map(|(&t, _)| f64::from(t))
        .sum::<f64>()
        / covered;
    println!(
        "{}: layers {} ({}x{}), mean total {mean:.3} µm over covered texels",
        output.display(),
        grown.names().join(", "),
        geom.width(),
        geom.height()
    );
    Ok(())
}

fn quantisation(codec: &Rgb24Codec) -> String {
    let s = codec.microns_per_level;
    format!(
        "24-bit RGB: R = thickness in steps of {s} µm (0-{} µm, rounded: error <= {} µm; thicker is \
         an error, not clipped), G = incline in steps of 2/255 (error <= 1/255), B = exposure in \
         steps of 1/255 (error <= 1/510); coverage is not stored (decoding marks every texel covered)",
        255.0 * s,
        0.5 * s
    )
}

fn convert(
    inputs: &[PathBuf],
    output: &Path,
    geometry: Option<&Path>,
    geometry_out: Option<&Path>,
    layers: Option<&[String]>,
    microns_per_level: f32,
) -> Result<()> {
    let codec = Rgb24Codec { microns_per_level };
    if !(microns_per_level.is_finite() && microns_per_level > 0.0) {
        return Err(usage(format!(
            "--microns-per-level must be finite and > 0, got {microns_per_level}"
        )));
    }
    let is = |p: &Path, ext: &str| p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext));
    if inputs.len() == 1 && is(&inputs[0], "exr") {
        let geometry = geometry.ok_or_else(|| {
            usage("EXR -> 24-bit PNG needs -g GEOM.exr (the PNGs carry incline and exposure)")
        })?;
        let grown = read_grown(&inputs[0])?;
        let geom = read_geom_maps_exr(geometry).map_err(io_error)?;
        let stem = output.with_extension("");
        let mut written = Vec::new();
        for (l, name) in grown.names().iter().enumerate() {
            let mut file = stem.clone().into_os_string();
            file.push(format!("_{name}.png"));
            let file = PathBuf::from(file);
            codec
                .write_png(&file, &grown.layers.layer_map(l), &geom)
                .map_err(io_error)?;
            written.push(file.display().to_string());
        }
        println!("wrote {}", written.join(", "));
        println!("{}", quantisation(&codec));
        return Ok(());
    }
    if let Some(p) = inputs.iter().find(|p| !is(p, "png")) {
        return Err(usage(format!(
            "convert takes one .exr, or one .png per layer; got {}",
            p.display()
        )));
    }
    let names: Vec<Mineral> = match layers {
        Some(names) => {
            if names.len() != inputs.len() {
                return Err(usage(format!(
                    "--layers names {} layers for {} files",
                    names.len(),
                    inputs.len()
                )));
            }
            minerals_of(Path::new("--layers"), names)?
        }
        None => inputs
            .iter()
            .map(|p| {
                let stem = p.file_stem().unwrap_or_default().to_string_lossy();
                Mineral::ALL
                    .into_iter()
                    .filter(|m| stem.ends_with(m.name()))
                    .max_by_key(|m| m.name().len())
                    .ok_or_else(|| {
                        usage(format!(
                            "{}: the file name does not end with a mineral name; give --layers",
                            p.display()
                        ))
                    })
            })
            .collect::<Result<_>>()?,
    };
    let (stack, geom) = codec.read_png_layers(inputs).map_err(io_error)?;
    let grown = Grown::new(stack, names).map_err(|e| usage(e.to_string()))?;
    write_grown(output, &grown)?;
    if let Some(g) = geometry_out {
        write_geom_maps_exr(g, &geom).map_err(io_error)?;
    }
    println!(
        "wrote {} (layers {})",
        output.display(),
        grown.names().join(", ")
    );
    println!("{}", quantisation(&codec));
    Ok(())
}

/// A map to show, its natural value range if it has one, and the coverage it carries.
type Shown = (Map<f32>, Option<(f32, f32)>, Option<Map<bool>>);

fn show(
    input: &Path,
    output: &Path,
    channel: Option<&str>,
    range: Option<&[f32]>,
    geometry: Option<&Path>,
) -> Result<()> {
    let coverage = match geometry {
        Some(g) => Some(read_geom_maps_exr(g).map_err(io_error)?.coverage),
        None => None,
    };
    // A geometry file if it has the geometry channels, else layer maps.
    let (map, default_range, own_coverage): Shown = match read_geom_maps_exr(input) {
        Ok(geom) => {
            let GeomMaps {
                incline,
                exposure,
                coverage,
                accessibility,
            } = geom;
            match channel.unwrap_or("exposure") {
                "incline" => (incline, Some((-1.0, 1.0)), Some(coverage)),
                "exposure" => (exposure, Some((0.0, 1.0)), Some(coverage)),
                "accessibility" => match accessibility {
                    Some(a) => (a, None, Some(coverage)),
                    None => return Err(usage(format!("{} has no accessibility", input.display()))),
                },
                other => {
                    return Err(usage(format!(
                        "{} is a geometry file; --channel `{other}` is not incline, exposure or \
                             accessibility",
                        input.display()
                    )))
                }
            }
        }
        Err(_) => {
            let grown = read_grown(input)?;
            let map = match channel.unwrap_or("total") {
                "total" => grown.layers.totals(),
                name => {
                    let l = Mineral::from_name(name)
                        .and_then(|m| grown.layer_of(m))
                        .ok_or_else(|| {
                            usage(format!(
                                "{} has layers {} and `total`; no `{name}`",
                                input.display(),
                                grown.names().join(", ")
                            ))
                        })?;
                    grown.layers.layer_map(l)
                }
            };
            (map, None, None)
        }
    };
    let coverage = coverage.or(own_coverage);
    let (lo, hi) = match range {
        Some([lo, hi]) if lo.is_finite() && hi.is_finite() && lo < hi => (*lo, *hi),
        Some(r) => {
            return Err(usage(format!(
                "--range needs LO,HI with LO < HI, got {r:?}"
            )))
        }
        None => default_range.unwrap_or_else(|| {
            let max = map.as_slice().iter().copied().fold(0.0f32, f32::max);
            (0.0, if max > 0.0 { max } else { 1.0 })
        }),
    };
    write_false_colour_png(output, &map, lo, hi, coverage.as_ref()).map_err(io_error)?;
    println!(
        "{}: {}x{}, dark purple = {lo}, pale yellow = {hi}{}",
        output.display(),
        map.width(),
        map.height(),
        if coverage.is_some() {
            ", grey = uncovered"
        } else {
            ""
        }
    );
    Ok(())
}

/// Runs a `maps` subcommand other than `bake` (which `main` forwards to `patina bake`).
pub fn run(command: MapsCommand) -> Result<()> {
    match command {
        MapsCommand::Bake { .. } => Err(usage("internal: bake is run by `main`")),
        MapsCommand::Grow { generator, args } => run_step("grow", &generator, &args),
        MapsCommand::Op { operator, args } => run_step("op", &operator, &args),
        MapsCommand::Convert {
            inputs,
            output,
            geometry,
            geometry_out,
            layers,
            microns_per_level,
        } => convert(
            &inputs,
            &output,
            geometry.as_deref(),
            geometry_out.as_deref(),
            layers.as_deref(),
            microns_per_level,
        ),
        MapsCommand::Show {
            input,
            output,
            channel,
            range,
            geometry,
        } => show(
            &input,
            &output,
            channel.as_deref(),
            range.as_deref(),
            geometry.as_deref(),
        ),
    }
}
