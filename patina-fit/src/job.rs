//! The whole `patina fit` job: texture in, maps, age and projections out.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use patina_core::SpecularCoupling;
use patina_maps::{Environment, GeomMaps, Mineral};

use crate::age::{self, AgeEstimate, AgeOptions, Projection};
use crate::fit::{self, FitMaps, FitOptions};
use crate::io;
use crate::model::{ForwardModel, Gloss, Stack};
use crate::table::ColourTable;
use crate::FitError;

/// What to fit and where to write it.
#[derive(Clone, Debug)]
pub struct FitJob {
    /// Colour texture (linear EXR or sRGB PNG).
    pub texture: PathBuf,
    /// Optional mask (PNG or EXR; >= 1/2 is fitted).
    pub mask: Option<PathBuf>,
    /// The top layer of the stack.
    pub top: Mineral,
    /// The coupling the colours are modelled with.
    pub coupling: SpecularCoupling,
    /// Whether the texture's colours include the surface's gloss.
    pub gloss: Gloss,
    /// The environment to date with; `None`: the one that explains the colours best.
    pub environment: Option<Environment>,
    /// Optional geometry maps in the texture's space (`patina bake`'s EXR).
    pub geometry: Option<PathBuf>,
    /// Colour noise, sRGB-encoded units.
    pub noise: f32,
    /// Years to project to (positive: later, negative: earlier).
    pub then_age: Vec<f32>,
    /// Output folder.
    pub output: PathBuf,
}

/// What the job produced.
#[derive(Debug)]
pub struct FitReport {
    /// The fit.
    pub fit: FitMaps,
    /// Every environment's age estimate, best first; the first is the one used.
    pub ages: Vec<AgeEstimate>,
    /// The projections, in the order asked.
    pub projections: Vec<Projection>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Seconds: table build, fit, age.
    pub seconds: [f64; 3],
    /// The fit's colour table (for previews).
    pub table: ColourTable,
    /// The texture's mask (fitted texels).
    pub fitted_mask: Vec<bool>,
}

/// Name of a projection's files: `then_+30` or `then_-20`.
#[must_use]
pub fn then_name(delta: f32) -> String {
    let s = format!("{delta:+}");
    format!("then_{}", s.replace('.', "p"))
}

fn model_for(
    top: Mineral,
    coupling: SpecularCoupling,
    gloss: Gloss,
) -> Result<ColourTable, FitError> {
    Ok(ColourTable::build(&ForwardModel::new(
        Stack::new(top, coupling)?.with_gloss(gloss),
    )?))
}

/// Runs the job: reads, fits, dates, projects and writes (see [`crate::io`] for the files).
pub fn run(job: &FitJob) -> Result<FitReport, FitError> {
    if job.top == Mineral::Cuprite {
        return Err(FitError::input(
            "--top",
            "the top layer must be a green mineral or black_crust",
        ));
    }
    let tex = io::read_texture(&job.texture)?;
    let mut mask = tex
        .mask
        .clone()
        .unwrap_or_else(|| vec![true; tex.colours.len()]);
    if let Some(m) = &job.mask {
        let file = io::read_mask(m, tex.width, tex.height)?;
        for (a, b) in mask.iter_mut().zip(file) {
            *a &= b;
        }
    }
    let geometry: Option<GeomMaps> = match &job.geometry {
        Some(p) => Some(patina_maps::io::read_geom_maps_exr(p)?),
        None => None,
    };
    std::fs::create_dir_all(&job.output).map_err(|e| {
        FitError::Io(patina_maps::IoError {
            path: job.output.clone(),
            kind: patina_maps::IoErrorKind::Os(e),
        })
    })?;

    let t0 = Instant::now();
    let table = model_for(job.top, job.coupling, job.gloss)?;
    let t_table = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let options = FitOptions {
        noise: job.noise,
        ..FitOptions::for_top(job.top)
    };
    let fit = fit::fit_texture(
        &table,
        &tex.colours,
        Some(&mask),
        tex.width,
        tex.height,
        &options,
    )?;
    let t_fit = t1.elapsed().as_secs_f64();

    let t2 = Instant::now();
    let ao = AgeOptions {
        noise: job.noise,
        ..AgeOptions::default()
    };
    // Tables for the other environments' green minerals (black crust serves all of them).
    let mut extra = Vec::new();
    if job.top != Mineral::BlackCrust {
        let wanted: Vec<Mineral> = match job.environment {
            Some(e) => vec![e.params().green],
            None => Environment::ALL.iter().map(|e| e.params().green).collect(),
        };
        for m in wanted {
            if m != job.top && !extra.iter().any(|t: &ColourTable| t.stack().top == m) {
                extra.push(model_for(m, job.coupling, job.gloss)?);
            }
        }
    }
    let mut tables: Vec<&ColourTable> = vec![&table];
    tables.extend(extra.iter());
    let ages = match job.environment {
        Some(env) => {
            let want = if job.top == Mineral::BlackCrust {
                Mineral::BlackCrust
            } else {
                env.params().green
            };
            let t = tables
                .iter()
                .find(|t| t.stack().top == want)
                .expect("the table for the environment was built above");
            let mut v = vec![age::estimate_age(env, t, &fit, geometry.as_ref(), &ao)?];
            // The others, for comparison.
            let all = age::compare_environments(&fit, &tables, geometry.as_ref(), &ao).ok();
            if let Some(all) = all {
                v.extend(all.into_iter().filter(|a| a.environment != env));
            }
            v
        }
        None => age::compare_environments(&fit, &tables, geometry.as_ref(), &ao)?,
    };
    let t_age = t2.elapsed().as_secs_f64();

    let mut files = Vec::new();
    let out = |name: &str| job.output.join(name);
    io::write_fit_thickness(out("thickness.exr"), &fit)?;
    files.push(out("thickness.exr"));
    io::write_diagnostics_exr(out("fit.exr"), &fit, ages.first())?;
    files.push(out("fit.exr"));
    let preview: Vec<Option<[f32; 3]>> = fit
        .texels
        .iter()
        .zip(&mask)
        .map(|(t, &m)| m.then(|| t.fitted.map(crate::table::decode)))
        .collect();
    io::write_preview_png(out("fit.png"), fit.width, fit.height, &preview)?;
    files.push(out("fit.png"));
    let residual = patina_maps::Map::from_vec(
        fit.width,
        fit.height,
        fit.texels.iter().map(|t| t.residual).collect(),
    )
    .map_err(|e| FitError::input("residual", e.to_string()))?;
    let covered = patina_maps::Map::from_vec(fit.width, fit.height, mask.clone())
        .map_err(|e| FitError::input("mask", e.to_string()))?;
    patina_maps::io::write_false_colour_png(
        out("residual.png"),
        &residual,
        0.0,
        options.gamut_threshold,
        Some(&covered),
    )?;
    files.push(out("residual.png"));

    let mut projections = Vec::new();
    for &delta in &job.then_age {
        let env_table = tables
            .iter()
            .find(|t| t.stack().top == job.top)
            .expect("the fit's table");
        let p = age::project(&fit, &ages[0], env_table, geometry.as_ref(), delta)?;
        let name = then_name(delta);
        let exr = out(&format!("{name}.exr"));
        io::write_projection_thickness(&exr, &fit, &p)?;
        files.push(exr);
        let flags = out(&format!("{name}_flags.exr"));
        io::write_projection_flags(&flags, &fit, &p)?;
        files.push(flags);
        let png = out(&format!("{name}.png"));
        let px: Vec<Option<[f32; 3]>> = p
            .colour
            .iter()
            .zip(&mask)
            .map(|(c, &m)| m.then_some(*c))
            .collect();
        io::write_preview_png(&png, fit.width, fit.height, &px)?;
        files.push(png);
        projections.push(p);
    }
    Ok(FitReport {
        fit,
        ages,
        projections,
        files,
        seconds: [t_table, t_fit, t_age],
        table,
        fitted_mask: mask,
    })
}

/// How the summary states an environment's age: dated, bounded below (saturated colours),
/// unconstrained, or an open interval.
fn age_phrase(a: &AgeEstimate, max_years: f32) -> String {
    // Below this the lower end prints as 0.0: the interval then starts at the exposure.
    const FROM_EXPOSURE: f32 = 0.05;
    match a.years {
        Some(y) => format!(
            "{y:.1} years (1-sigma {:.1}-{:.1}; texel spread {:.1})",
            a.interval[0], a.interval[1], a.spread
        ),
        None if a.interval[1] >= max_years && a.interval[0] < FROM_EXPOSURE => {
            format!("not dated: no age in 0-{max_years:.0} years is preferred")
        }
        None if a.interval[1] >= max_years => format!(
            "not dated: at least {:.1} years (the colours have saturated)",
            a.interval[0]
        ),
        None => format!("not dated: {:.1}-{:.1} years", a.interval[0], a.interval[1]),
    }
}

impl FitReport {
    /// A human-readable summary: fit quality, the environments' ages, the projections.
    #[must_use]
    pub fn summary(&self, texture: &Path) -> String {
        let f = &self.fit;
        let mut s = String::new();
        let n = f.fitted().count();
        let _ = writeln!(
            s,
            "{}: {}x{} texels, {n} fitted with cuprite + {}",
            texture.display(),
            f.width,
            f.height,
            f.names[1]
        );
        let _ = writeln!(
            s,
            "  median residual {:.4} (sRGB units); out of gamut {:.1}%; cuprite identifiable {:.1}%, {} identifiable {:.1}%",
            f.median_residual(),
            100.0 * (1.0 - f.fraction_without(fit::FLAG_OUT_OF_GAMUT)),
            100.0 * f.fraction_without(fit::FLAG_CUPRITE_UNIDENTIFIABLE),
            f.names[1],
            100.0 * f.fraction_without(fit::FLAG_TOP_UNIDENTIFIABLE),
        );
        let _ = writeln!(s, "  environment  residual (object / per texel)  age");
        for (k, a) in self.ages.iter().enumerate() {
            let years = age_phrase(a, AgeOptions::default().max_years);
            let _ = writeln!(
                s,
                "  {}{:8} {:.4} / {:.4}   {years}",
                if k == 0 { "* " } else { "  " },
                a.environment.name(),
                a.residual,
                a.texel_residual,
            );
        }
        for p in &self.projections {
            let _ = writeln!(
                s,
                "  {:+} years from {:.1}{}: before exposure {:.1}%, not invertible {:.1}%",
                p.delta_years,
                p.from_years,
                if p.dated {
                    ""
                } else {
                    " (youngest age the colours allow)"
                },
                100.0 * p.fraction_flagged(f, age::FLAG_BEFORE_EXPOSURE),
                100.0 * p.fraction_flagged(f, age::FLAG_NOT_INVERTIBLE),
            );
        }
        let _ = write!(
            s,
            "  table {:.2} s, fit {:.2} s, age {:.2} s",
            self.seconds[0], self.seconds[1], self.seconds[2]
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate(years: Option<f32>, interval: [f32; 2]) -> AgeEstimate {
        AgeEstimate {
            environment: Environment::Urban,
            years,
            best_years: interval[0],
            interval,
            spread: 0.5,
            texel_median: None,
            std_error: 0.0,
            trimmed_mean: 0.0,
            counts: [0, 0],
            residual: 0.2,
            texel_residual: 0.0,
            texels: Vec::new(),
        }
    }

    #[test]
    fn an_unconstrained_age_is_not_called_saturated() {
        let max = 300.0;
        assert!(age_phrase(&estimate(Some(8.0), [7.5, 8.6]), max).starts_with("8.0 years"));
        let saturated = age_phrase(&estimate(None, [13.2, max]), max);
        assert!(saturated.contains("at least 13.2 years"), "{saturated}");
        // From the exposure to the oldest age considered: the colours say nothing of the age.
        let open = age_phrase(&estimate(None, [0.0, max]), max);
        assert!(
            open.contains("no age in 0-300 years") && !open.contains("at least"),
            "{open}"
        );
        assert_eq!(
            age_phrase(&estimate(None, [2.0, 40.0]), max),
            "not dated: 2.0-40.0 years"
        );
    }
}
