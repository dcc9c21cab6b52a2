//! What the display transform does to new copper: a bare copper sphere (the `copper` preset)
//! under the statue scene's sky and sun, rendered linear, and its colours compared in CIELAB
//! before and after each candidate transform (AgX, Khronos PBR Neutral), pixel by pixel over
//! the sphere and for the sphere's mean colour.
//!
//! ```text
//! cargo run --release -p patina-ref-tracer --example display_copper
//! ```

use glam::Vec3;
use patina_ref_tracer::render::display;
use patina_ref_tracer::scene::AgedMaps;
use patina_ref_tracer::Scene;

const SCENE: &str = r#"
[camera]
look_from = [0.0, 0.0, 3.2]
look_at = [0.0, 0.0, 0.0]
vfov = 40.0
resolution = [160, 160]

[[lights]]
type = "sky"
radiance = [0.45, 0.6, 0.85]

[[lights]]
type = "directional"
direction = [-0.5, -0.7, -0.5]
irradiance = [3.2, 3.0, 2.7]

[materials.copper]
type = "conductor"
preset = "copper"
roughness = 0.15

[[objects]]
name = "sphere"
sphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }
material = "copper"

[render]
spp = 64
max_depth = 4
seed = 1
"#;

/// CIELAB (D65) of linear sRGB (IEC 61966-2-1 matrix), as (L*, C*, h°).
fn lch(rgb: Vec3) -> [f64; 3] {
    let [r, g, b] = rgb.to_array().map(f64::from);
    let x = 0.4124 * r + 0.3576 * g + 0.1805 * b;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = 0.0193 * r + 0.1192 * g + 0.9505 * b;
    let f = |t: f64| {
        if t > 216.0 / 24389.0 {
            t.cbrt()
        } else {
            (24389.0 / 27.0 * t + 16.0) / 116.0
        }
    };
    let (fx, fy, fz) = (f(x / 0.9505), f(y), f(z / 1.089));
    let (l, a, bb) = (116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz));
    [l, a.hypot(bb), bb.atan2(a).to_degrees().rem_euclid(360.0)]
}

/// A display transform: scene-linear to display-linear RGB.
type Transform = fn(Vec3) -> Vec3;

fn hue_difference(a: f64, b: f64) -> f64 {
    (a - b + 540.0).rem_euclid(360.0) - 180.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join(format!("patina-display-copper-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("sphere.toml");
    std::fs::write(&path, SCENE)?;
    let scene = Scene::load(&path)?;
    let world = scene.build_world();
    let camera = scene.camera.camera()?;
    let materials = scene.surface_materials(&camera, &AgedMaps::None)?;
    let (film, _) = scene.render_image(&world, &camera, &materials, scene.render, &|_, _| {})?;
    std::fs::remove_dir_all(&dir)?;

    let mut pixels = Vec::new();
    for y in 0..camera.height() {
        for x in 0..camera.width() {
            let ray = camera.ray(x as f32 + 0.5, y as f32 + 0.5);
            if world.intersect(&ray, f32::INFINITY).is_some() {
                pixels.push(film.get(x, y));
            }
        }
    }
    let mean = pixels.iter().copied().sum::<Vec3>() / pixels.len() as f32;
    let l = lch(mean);
    println!(
        "bare copper sphere, {} pixels; mean linear colour {mean:.3}: L* {:.1}, C* {:.1}, h {:.1}°",
        pixels.len(),
        l[0],
        l[1],
        l[2]
    );
    println!("transform       mean colour (L*, C*, h)   pixels: mean |Δh|  mean C*/C*lin  hue kept within 5° ");
    let transforms: [(&str, Transform); 2] =
        [("AgX", display::agx), ("PBR Neutral", display::pbr_neutral)];
    for (name, transform) in transforms {
        let shown: Vec<Vec3> = pixels.iter().map(|&p| transform(p)).collect();
        let mean_shown = shown.iter().copied().sum::<Vec3>() / shown.len() as f32;
        let m = lch(mean_shown);
        let (mut dh, mut ratio, mut kept, mut counted) = (0.0, 0.0, 0, 0);
        for (p, s) in pixels.iter().zip(&shown) {
            let (a, b) = (lch(*p), lch(*s));
            if a[1] < 2.0 {
                continue; // hue is undefined for near-greys
            }
            let d = hue_difference(b[2], a[2]).abs();
            dh += d;
            ratio += b[1] / a[1];
            kept += usize::from(d < 5.0);
            counted += 1;
        }
        let n = f64::from(counted.max(1));
        println!(
            "{name:<14}  ({:5.1}, {:5.1}, {:5.1}°)     {:6.2}°      {:6.3}        {:5.1}%",
            m[0],
            m[1],
            m[2],
            dh / n,
            ratio / n,
            100.0 * kept as f64 / n
        );
    }
    // Copper's own colour (its normal-incidence reflectance under white light) from two stops
    // under to four stops over middle grey: the highlights of a mirror are the sun and sky
    // reflected, far above the diffuse range.
    let c = patina_core::materials::copper();
    let f0 = patina_core::bsdf::fresnel::conductor(1.0, c.eta, c.k);
    let base = f0 / (0.2126 * f0.x + 0.7152 * f0.y + 0.0722 * f0.z) * 0.18;
    println!("\ncopper F0 {f0:.3} at middle grey and beyond: (Δh, C*/C*lin) per transform");
    println!("stops   linear (L*, C*, h)      AgX                 PBR Neutral");
    for stops in [-2i32, 0, 2, 4] {
        let lin = base * 2f32.powi(stops);
        let a = lch(lin);
        let row: Vec<String> = transforms
            .iter()
            .map(|(_, t)| {
                let b = lch(t(lin));
                format!(
                    "({:+5.1}°, {:4.2})",
                    hue_difference(b[2], a[2]),
                    b[1] / a[1]
                )
            })
            .collect();
        println!(
            "{stops:+3}     ({:5.1}, {:4.1}, {:4.1}°)   {}   {}",
            a[0], a[1], a[2], row[0], row[1]
        );
    }
    Ok(())
}
