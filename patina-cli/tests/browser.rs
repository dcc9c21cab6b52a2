//! A real browser shows the exported statue as Patina renders it: `patina export` at several
//! ages, each file loaded by three.js in headless Chromium (`tools/gltf/browser.mjs`), and the
//! screenshot's mean linear colour over the statue compared with Patina's one-bounce render of
//! the layered BSDF under the same camera and directional light.
//!
//! Needs node, the npm packages of `tools/gltf` (`npm install` there) and `/usr/bin/chromium`
//! (or `$CHROMIUM`), so it is ignored by default; `.ci/run` runs it with `--ignored`.
//! `PATINA_BROWSER_SHEET=path.png` also writes the side-by-side picture used in the README.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use patina_cli::export::{export_glb, export_glb_with};
use patina_cli::gltf_render::{render_direct, Shading};
use patina_gltf::FilmExport;
use patina_ref_tracer::Scene;

/// The statue's mean colour in the browser within 12 % (of the brightest channel) of Patina's.
/// What may differ: three.js's direct diffuse is `c (1 - metallic) / π` without the glTF
/// spec's `(1 - F)` (a few percent brighter on the green), no self-shadowing without shadow
/// maps, and 8-bit sRGB output.
const MEAN_TOLERANCE: f32 = 0.12;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn linear(v: u8) -> f32 {
    patina_gltf::srgb8_to_linear(v)
}

#[test]
#[ignore = "needs node, tools/gltf/node_modules and chromium; run by .ci/run"]
fn three_js_in_chromium_matches_patina() {
    let scene_path = root().join("patina-cli/tests/data/statue_browser.toml");
    let scene = Scene::load(&scene_path).unwrap();
    let dir = std::env::temp_dir().join(format!("patina-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cam = &scene.camera;
    let patina_lights = match scene.lights.as_slice() {
        [patina_ref_tracer::render::Light::Directional {
            direction,
            irradiance,
        }] => (*direction, *irradiance),
        _ => panic!("the browser scene has exactly one directional light"),
    };
    let view = format!(
        "{{\"width\": {}, \"height\": {}, \"look_from\": {:?}, \"look_at\": {:?}, \"vfov\": {}, \
         \"sun_direction\": {:?}, \"sun_irradiance\": {:?}}}",
        cam.width,
        cam.height,
        cam.look_from.to_array(),
        cam.look_at.to_array(),
        cam.vfov_degrees,
        patina_lights.0.to_array(),
        patina_lights.1.to_array()
    );
    let view_path = dir.join("view.json");
    std::fs::write(&view_path, view).unwrap();

    let world = scene.build_world();
    let camera = cam.camera().unwrap();
    let lights = scene.lights.clone();
    let baked = scene.bake_geometry(&world, &|_, _| {}).unwrap();
    let models = scene.material_models().unwrap();
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let mut sheet = image::RgbImage::new((2 * w) as u32, (3 * h) as u32);
    // The three checked ages, then a week-old statue (a coherent cuprite film everywhere)
    // exported both ways, whose differences are reported, not checked: three.js's film is
    // KHR_materials_iridescence's, which the patina-gltf docs measure far from Patina's.
    let cases = [
        (0.0f32, FilmExport::Tint),
        (20.0, FilmExport::Tint),
        (100.0, FilmExport::Tint),
        (0.02, FilmExport::Tint),
        (0.02, FilmExport::Iridescence),
    ];
    for (row, (years, film)) in cases.into_iter().enumerate() {
        let checked = row < 3;
        let glb = dir.join(format!("statue_{years}_{film:?}.glb"));
        if film == FilmExport::Tint {
            export_glb(&scene, &[years], &glb, &|_, _, _| {}).unwrap();
        } else {
            export_glb_with(&scene, &[years], &glb, film, &|_, _, _| {}).unwrap();
        }
        let shot = dir.join(format!("shot_{years}.png"));
        let run = Command::new("node")
            .arg(root().join("tools/gltf/browser.mjs"))
            .args([&glb, &view_path, &shot])
            .output()
            .expect("node runs");
        assert!(
            run.status.success(),
            "{}\n{}",
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
        let img = image::open(&shot).unwrap().to_rgb8();
        assert_eq!((img.width() as usize, img.height() as usize), (w, h));

        let aged = scene.age(&baked, years).unwrap();
        let surfaces = scene.bind_materials(&models, &camera, &aged).unwrap();
        let reference =
            render_direct(&world, &camera, &lights, Shading::Layered(&surfaces), 0, 1).unwrap();
        let (mut sp, mut sb, mut n) = (Vec3::ZERO, Vec3::ZERO, 0usize);
        for (i, (l, object)) in reference.iter().enumerate() {
            let px = img.get_pixel((i % w) as u32, (i / w) as u32).0;
            if *object == Some(0) {
                sp += *l;
                sb += Vec3::new(linear(px[0]), linear(px[1]), linear(px[2]));
                n += 1;
            }
            if checked {
                let p = l.to_array().map(patina_gltf::srgb8);
                sheet.put_pixel((i % w) as u32, (row * h + i / w) as u32, image::Rgb(p));
                sheet.put_pixel((w + i % w) as u32, (row * h + i / w) as u32, image::Rgb(px));
            }
        }
        assert!(n > 5000, "{n} statue pixels");
        let (sp, sb) = (sp / n as f32, sb / n as f32);
        let rel = (sb - sp).abs() / sp.max_element();
        println!(
            "{years} years ({film:?}): statue mean linear colour Patina {sp:?}, three.js \
             {sb:?}, difference / brightest channel {rel:?}"
        );
        if checked {
            assert!(rel.max_element() < MEAN_TOLERANCE, "{years} y: {rel:?}");
        }
    }
    if let Ok(path) = std::env::var("PATINA_BROWSER_SHEET") {
        sheet.save(&path).unwrap();
    }
}
