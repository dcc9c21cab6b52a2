//! Fit thickness maps and an age to a colour texture of weathered copper, then show it 20 years
//! earlier and 30 years later.
//!
//! ```text
//! cargo run --release -p patina-cli --example fit_texture [TEXTURE.png|.exr]
//! ```
//!
//! Without an argument it paints its own texture first (`out/fit_texture/painted_copper.png`):
//! a procedural painting of weathered copper made from value noise and rain streaks in colours
//! typical of photographs of old copper roofs and statues (bright metal, brown and dark oxide,
//! blue-green crust washed down in streaks). It is not made with Patina's model, so the fit meets
//! colours it has never produced. Writes `out/fit_texture/side_by_side.png`: target | fit |
//! residual | 20 years earlier | 30 years later, and the fit's maps beside it.

use std::path::PathBuf;

use patina_cli::sheet::Canvas;
use patina_core::SpecularCoupling;
use patina_fit::{FitJob, FitReport};
use patina_maps::io::FalseColour;
use patina_maps::rng::hash4;
use patina_maps::Mineral;

const SIZE: usize = 256;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from("out/fit_texture");
    std::fs::create_dir_all(&out)?;
    let texture = match std::env::args().nth(1) {
        Some(p) => PathBuf::from(p),
        None => {
            let p = out.join("painted_copper.png");
            paint(&p)?;
            p
        }
    };
    let job = FitJob {
        texture: texture.clone(),
        mask: None,
        top: Mineral::Brochantite,
        coupling: SpecularCoupling::Physical,
        gloss: patina_fit::Gloss::Included,
        environment: None,
        geometry: None,
        noise: 0.01,
        then_age: vec![-20.0, 30.0],
        output: out.clone(),
    };
    let report = patina_fit::job::run(&job)?;
    println!("{}", report.summary(&texture));
    let sheet = out.join("side_by_side.png");
    side_by_side(&report, &texture, &sheet)?;
    println!("side by side: {}", sheet.display());
    Ok(())
}

/// Value noise in [0, 1] at (x, y) with cells of `cell` texels; smooth (cubic) interpolation.
fn value_noise(x: f32, y: f32, cell: f32, seed: u64) -> f32 {
    let (fx, fy) = (x / cell, y / cell);
    let (ix, iy) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - ix, fy - iy);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let h = |i: f32, j: f32| {
        let bits = hash4(seed, 17, (i as i64) as u64, (j as i64) as u64);
        (bits >> 40) as f32 / (1u64 << 24) as f32
    };
    let a = h(ix, iy) + (h(ix + 1.0, iy) - h(ix, iy)) * s(tx);
    let b = h(ix, iy + 1.0) + (h(ix + 1.0, iy + 1.0) - h(ix, iy + 1.0)) * s(tx);
    a + (b - a) * s(ty)
}

/// Four octaves of value noise, in [0, 1].
fn fbm(x: f32, y: f32, cell: f32, seed: u64) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut c = cell;
    let mut norm = 0.0;
    for o in 0..4 {
        sum += amp * value_noise(x, y, c, seed + o);
        norm += amp;
        amp *= 0.5;
        c *= 0.5;
    }
    sum / norm
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * t)
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Paints the weathered-copper texture (sRGB PNG).
fn paint(path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    // sRGB colours, picked as typical of photographs of weathered copper.
    let bright = [0.78, 0.47, 0.31]; // cleaned or rubbed metal
    let brown = [0.46, 0.26, 0.16]; // young oxide
    let dark = [0.20, 0.13, 0.10]; // old oxide, sheltered
    let verdigris = [0.40, 0.64, 0.54]; // blue-green crust
    let pale = [0.58, 0.74, 0.66]; // thick, chalky crust
    let mut bytes = Vec::with_capacity(SIZE * SIZE * 3);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let (xf, yf) = (x as f32, y as f32);
            let base = fbm(xf, yf, 64.0, 1);
            let mut c = mix(brown, dark, smoothstep(0.35, 0.7, base));
            // Rubbed, bright metal where a fine noise peaks in the lower third.
            let rub = fbm(xf, yf, 24.0, 9) * smoothstep(150.0, 230.0, yf);
            c = mix(c, bright, smoothstep(0.62, 0.75, rub));
            // Green crust: patches near the top, and streaks washed down by rain (noise
            // stretched vertically, stronger where the crust above is thick).
            let patch = fbm(xf, yf, 48.0, 4) * (1.2 - yf / SIZE as f32);
            let streak = value_noise(xf, yf * 0.06, 6.0, 5) * fbm(xf, yf, 96.0, 6);
            let green = smoothstep(0.35, 0.6, patch).max(smoothstep(0.3, 0.5, streak));
            let crust = mix(
                verdigris,
                pale,
                smoothstep(0.55, 0.85, fbm(xf, yf, 16.0, 7)),
            );
            c = mix(c, crust, green);
            // Grain: a little per-texel variation, as in a photograph.
            let grain = value_noise(xf, yf, 1.5, 8) - 0.5;
            for v in &mut c {
                *v = (*v * (1.0 + 0.08 * grain)).clamp(0.0, 1.0);
            }
            bytes.extend(c.map(|v| (v * 255.0 + 0.5) as u8));
        }
    }
    image::save_buffer(
        path,
        &bytes,
        SIZE as u32,
        SIZE as u32,
        image::ColorType::Rgb8,
    )?;
    Ok(())
}

fn to_u8(srgb: f32) -> u8 {
    (srgb.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

fn encode_u8(linear: [f32; 3]) -> [u8; 3] {
    linear.map(|v| to_u8(patina_fit::table::encode(v)))
}

/// target | fit | residual | 20 years earlier | 30 years later, with captions.
fn side_by_side(
    report: &FitReport,
    texture: &std::path::Path,
    path: &std::path::Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let f = &report.fit;
    let (w, h) = (f.width, f.height);
    let tex = patina_fit::io::read_texture(texture)?;
    let grey = [128u8; 3];
    let panel = |px: &dyn Fn(usize) -> [u8; 3]| -> Vec<u8> {
        (0..w * h)
            .flat_map(|i| if report.fitted_mask[i] { px(i) } else { grey })
            .collect()
    };
    let gamut = patina_fit::FitOptions::for_top(Mineral::Brochantite).gamut_threshold;
    let panels: Vec<(String, Vec<u8>)> = vec![
        ("TARGET".into(), panel(&|i| encode_u8(tex.colours[i]))),
        ("FIT".into(), panel(&|i| f.texels[i].fitted.map(to_u8))),
        (
            format!("RESIDUAL 0-{gamut}"),
            panel(&|i| FalseColour::srgb(f.texels[i].residual / gamut).map(to_u8)),
        ),
        (
            "20 YEARS EARLIER".into(),
            panel(&|i| encode_u8(report.projections[0].colour[i])),
        ),
        (
            "30 YEARS LATER".into(),
            panel(&|i| encode_u8(report.projections[1].colour[i])),
        ),
    ];
    let (pad, caption) = (8u32, 24u32);
    let scale = 2u32;
    let width = panels.len() as u32 * (w as u32 + pad) + pad;
    let height = caption + h as u32 + pad + 2 * caption;
    let mut canvas = Canvas::new(width, height, [24, 24, 24]);
    for (k, (label, rgb)) in panels.iter().enumerate() {
        let x = (pad + k as u32 * (w as u32 + pad)) as i64;
        canvas.text(x, 6, label, scale, [230, 230, 230]);
        canvas.blit(x, caption as i64, w as u32, h as u32, rgb)?;
    }
    let best = &report.ages[0];
    let age = match best.years {
        Some(y) => format!("{} AIR AT {:.0} YEARS", best.environment.name(), y),
        None => format!(
            "{} AIR, AT LEAST {:.0} YEARS",
            best.environment.name(),
            best.interval[0]
        ),
    };
    let footer = format!(
        "CUPRITE + {} FIT, BEST EXPLAINED BY {age}",
        report.fit.names[1].to_uppercase()
    );
    canvas.text(
        pad as i64,
        (caption + h as u32 + pad + 4) as i64,
        &footer,
        scale,
        [200, 200, 200],
    );
    canvas.write_png(path)?;
    Ok(())
}
