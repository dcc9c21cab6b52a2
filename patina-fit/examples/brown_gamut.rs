//! How much of the brown range of photographed tarnish the fit's forward model can reach: a
//! fixed grid of brown colours (sRGB hue 15-45°, saturation 0.3-0.7, value 0.12-0.52, the
//! browns of weathered copper in photographs) fitted with the cuprite + brochantite stack
//! (Physical coupling), once with the colours' gloss included (a photograph under diffuse
//! light) and once excluded (a cross-polarised photograph or a de-lit albedo texture); prints
//! the share flagged out of gamut and the median residual of each.
//!
//! ```text
//! cargo run --release -p patina-fit --example brown_gamut
//! ```

use patina_core::SpecularCoupling;
use patina_fit::fit::FLAG_OUT_OF_GAMUT;
use patina_fit::{fit_colour, ColourTable, FitOptions, ForwardModel, Gloss, Stack};
use patina_maps::Mineral;

/// HSV (hue in degrees) to sRGB-encoded RGB.
fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let c = v * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = if h < 60.0 { (c, x, 0.0) } else { (x, c, 0.0) };
    let m = v - c;
    [r + m, g + m, b + m]
}

fn decode(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for gloss in [Gloss::Included, Gloss::Excluded] {
        println!("gloss {gloss:?}:");
        report(gloss)?;
    }
    Ok(())
}

fn report(gloss: Gloss) -> Result<(), Box<dyn std::error::Error>> {
    let model = ForwardModel::new(
        Stack::new(Mineral::Brochantite, SpecularCoupling::Physical)?.with_gloss(gloss),
    )?;
    let table = ColourTable::build(&model);
    let options = FitOptions::for_top(Mineral::Brochantite);
    let (mut total, mut out, mut residuals) = (0u32, 0u32, Vec::new());
    let mut by_value = [[0u32; 2]; 6];
    for hi in 0..7 {
        for si in 0..5 {
            for (vi, bin) in by_value.iter_mut().enumerate() {
                let encoded = hsv(
                    15.0 + 5.0 * hi as f32,
                    0.3 + 0.1 * si as f32,
                    0.12 + 0.08 * vi as f32,
                );
                let fit = fit_colour(&table, encoded.map(decode), &options)?;
                total += 1;
                let outside = fit.flags & FLAG_OUT_OF_GAMUT != 0;
                out += u32::from(outside);
                bin[0] += 1;
                bin[1] += u32::from(outside);
                residuals.push(fit.residual);
            }
        }
    }
    residuals.sort_by(f32::total_cmp);
    println!(
        "{total} browns: {out} out of gamut ({:.0}%), median residual {:.3} (sRGB-encoded units)",
        100.0 * f64::from(out) / f64::from(total),
        residuals[residuals.len() / 2]
    );
    for (vi, [n, o]) in by_value.iter().enumerate() {
        println!(
            "  value {:.2}: {o} of {n} out of gamut",
            0.12 + 0.08 * vi as f32
        );
    }
    // What the stack does reach: cuprite alone, 0-2 µm, sRGB-encoded.
    for d in [0.0f32, 0.1, 0.2, 0.4, 0.8, 2.0] {
        let c = model.albedo([d, 0.0]).to_array().map(|c| {
            if c <= 0.003_130_8 {
                12.92 * c
            } else {
                1.055 * c.powf(1.0 / 2.4) - 0.055
            }
        });
        println!("  cuprite {d} µm: sRGB {c:.3?}");
    }
    Ok(())
}
