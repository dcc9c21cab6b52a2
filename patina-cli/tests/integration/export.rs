//! `patina export`: the .glb reads back with an independent reader (the `gltf` crate) with the
//! statue's vertex count, the map size as texture size and one material variant per age; the
//! fit is deterministic for any thread count; bad input fails with one clear message.

use std::path::{Path, PathBuf};
use std::process::Command;

use patina_cli::export::{export_glb, export_glb_with, residual_path};
use patina_gltf::FilmExport;
use patina_ref_tracer::Scene;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("patina-export-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png).unwrap();
    (img.width(), img.height())
}

#[test]
fn cli_export_reads_back_with_the_gltf_crate() {
    let dir = fresh_dir("cli");
    let out = dir.join("statue.glb");
    let run = Command::new(env!("CARGO_BIN_EXE_patina"))
        .arg("export")
        .arg(data("statue_export.toml"))
        .args(["--years", "0,20", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("statue at 20 y: fit residual"), "{stdout}");
    assert!(stdout.contains("p95"), "{stdout}");
    for y in [0.0, 20.0] {
        assert!(residual_path(&out, "statue", y).is_file());
    }

    // The scene's own mesh, as the tracer loads it (OBJ split at UV seams).
    let scene = Scene::load(&data("statue_export.toml")).unwrap();
    let world = scene.build_world();
    let mesh = world.mesh(0).unwrap();

    let bytes = std::fs::read(&out).unwrap();
    let glb = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = glb.blob.as_deref().unwrap();
    let doc = &glb.document;
    assert_eq!(doc.meshes().count(), 1);
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|_| Some(blob));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(positions.len(), mesh.positions.len());
    assert_eq!(reader.read_normals().unwrap().count(), mesh.positions.len());
    let uvs: Vec<[f32; 2]> = reader.read_tex_coords(0).unwrap().into_f32().collect();
    assert_eq!(uvs.len(), mesh.positions.len());
    // glTF's v runs down: the OBJ's (u, v) is (u, 1 - v) in the file.
    let obj_uv = mesh.uvs.as_ref().unwrap()[7];
    assert!((uvs[7][1] - (1.0 - obj_uv.y)).abs() < 1e-6);
    assert_eq!(
        reader.read_indices().unwrap().into_u32().count(),
        mesh.triangles.len() * 3
    );
    let p = mesh.positions[3];
    assert_eq!(positions[3], p.to_array());

    // Two ages: two variants, two materials, each with three textures of the map size.
    let variants: Vec<String> = doc
        .variants()
        .unwrap()
        .map(|v| v.name().to_string())
        .collect();
    assert_eq!(variants, ["0 years", "20 years"]);
    assert_eq!(prim.mappings().count(), 2);
    assert_eq!(doc.materials().count(), 2);
    let mut used: Vec<&str> = doc.extensions_used().collect();
    used.sort_unstable();
    assert_eq!(
        used,
        [
            "KHR_materials_ior",
            "KHR_materials_specular",
            "KHR_materials_variants"
        ]
    );
    for mat in doc.materials() {
        let pbr = mat.pbr_metallic_roughness();
        // The dielectric reflectance: an index of at least 1 (at most 3, the fit's bound
        // F0 <= 0.25) and a specular colour texture; the strength and factor at their defaults.
        let ior = mat.ior().expect("KHR_materials_ior");
        assert!((1.0..=3.0 + 1e-4).contains(&ior), "{ior}");
        let spec = mat.specular().expect("KHR_materials_specular");
        assert_eq!(spec.specular_factor(), 1.0);
        assert_eq!(spec.specular_color_factor(), [1.0; 3]);
        for tex in [
            pbr.base_color_texture().unwrap().texture(),
            pbr.metallic_roughness_texture().unwrap().texture(),
            spec.specular_color_texture().unwrap().texture(),
        ] {
            let gltf::image::Source::View { view, mime_type } = tex.source().source() else {
                panic!("images are embedded");
            };
            assert_eq!(mime_type, "image/png");
            let png = &blob[view.offset()..view.offset() + view.length()];
            assert_eq!(png_size(png), (128, 128));
        }
    }
}

/// The JSON chunk of a `.glb`.
fn json_chunk(glb: &[u8]) -> String {
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    String::from_utf8(glb[20..20 + len].to_vec()).unwrap()
}

#[test]
#[ignore = "slow tier (10 s): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn thin_film_iridescence_is_written_only_where_the_film_is_coherent() {
    let scene = Scene::load(&data("statue_export.toml")).unwrap();
    let dir = fresh_dir("film");
    let export = |years: &[f32], film: FilmExport, name: &str| {
        let out = dir.join(name);
        export_glb_with(&scene, years, &out, film, &|_, _, _| {}).unwrap();
        std::fs::read(&out).unwrap()
    };
    // A week: a few nm of cuprite, a coherent film on every texel; 20 years: none is left.
    let film = export(&[0.02, 20.0], FilmExport::Iridescence, "film.glb");
    let json = json_chunk(&film);
    assert_eq!(
        json.matches("\"KHR_materials_iridescence\":{").count(),
        1,
        "{json}"
    );
    assert!(json.contains("\"extensionsUsed\":[\"KHR_materials_ior\",\"KHR_materials_specular\",\"KHR_materials_iridescence\",\"KHR_materials_variants\"]"), "{json}");
    // Read back by an independent reader that does not know the extension (it must ignore it).
    let glb = gltf::Gltf::from_slice(&film).unwrap();
    assert_eq!(glb.document.materials().count(), 2);

    // Without a coherent film the option changes nothing, byte for byte, and by default the
    // film stays in the base colour with no extension.
    let old = export(&[20.0], FilmExport::Iridescence, "old_film.glb");
    let old_default = export(&[20.0], FilmExport::Tint, "old_default.glb");
    assert!(
        old == old_default,
        "the 20-year export differs with the option"
    );
    assert!(!json_chunk(&old).contains("iridescence"));
    let young_default = export(&[0.02], FilmExport::Tint, "young_default.glb");
    assert!(!json_chunk(&young_default).contains("iridescence"));
}

#[test]
#[ignore = "slow tier (3 s): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn export_is_identical_for_any_thread_count() {
    let scene = Scene::load(&data("statue_export.toml")).unwrap();
    let dir = fresh_dir("threads");
    let run = |threads: usize| {
        let out = dir.join(format!("t{threads}.glb"));
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| export_glb(&scene, &[20.0], &out, &|_, _, _| {}))
            .unwrap();
        std::fs::read(&out).unwrap()
    };
    let (a, b) = (run(1), run(3));
    assert!(a == b, "exports differ between 1 and 3 threads");
}

#[test]
fn bad_input_is_one_clear_error() {
    let dir = fresh_dir("errors");
    // A mesh without texture coordinates.
    std::fs::write(
        dir.join("flat.obj"),
        "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nf 1 3 2\nf 1 4 3\n",
    )
    .unwrap();
    let scene_text = std::fs::read_to_string(data("statue_export.toml"))
        .unwrap()
        .replace("../../../assets/maria.obj", "flat.obj");
    std::fs::write(dir.join("flat.toml"), &scene_text).unwrap();
    let scene = Scene::load(&dir.join("flat.toml")).unwrap();
    let e = export_glb(&scene, &[5.0], &dir.join("x.glb"), &|_, _, _| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no texture coordinates") && e.contains("statue"),
        "{e}"
    );
    // The command gives such a mesh an atlas first, as `patina age` does, and exports it.
    let run = Command::new(env!("CARGO_BIN_EXE_patina"))
        .arg("export")
        .arg(dir.join("flat.toml"))
        .args(["--years", "5", "-o"])
        .arg(dir.join("flat.glb"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let glb = gltf::Gltf::from_slice(&std::fs::read(dir.join("flat.glb")).unwrap()).unwrap();
    let prim = glb
        .document
        .meshes()
        .next()
        .unwrap()
        .primitives()
        .next()
        .unwrap();
    assert!(prim.get(&gltf::Semantic::TexCoords(0)).is_some());

    // Screen-space aging has no texture-space maps to export.
    std::fs::write(
        dir.join("screen.toml"),
        std::fs::read_to_string(data("statue_export.toml"))
            .unwrap()
            .replace(
                "../../../assets/maria.obj",
                &data("../../../assets/maria.obj").display().to_string(),
            )
            .replace("space = \"texture\"", "space = \"screen\""),
    )
    .unwrap();
    let scene = Scene::load(&dir.join("screen.toml")).unwrap();
    let e = export_glb(&scene, &[5.0], &dir.join("x.glb"), &|_, _, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("texture-space"), "{e}");

    let scene = Scene::load(&data("statue_export.toml")).unwrap();
    let e = export_glb(&scene, &[-1.0], &dir.join("x.glb"), &|_, _, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("-1"), "{e}");
    assert!(!dir.join("x.glb").exists());
}

/// The materials of an exported file as the tracer's glTF textures, one per variant.
fn textures_of(glb_path: &Path) -> Vec<patina_cli::gltf_render::GltfTexture> {
    let bytes = std::fs::read(glb_path).unwrap();
    let glb = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = glb.blob.as_deref().unwrap();
    let png = |tex: gltf::Texture<'_>| {
        let gltf::image::Source::View { view, .. } = tex.source().source() else {
            panic!("images are embedded");
        };
        blob[view.offset()..view.offset() + view.length()].to_vec()
    };
    glb.document
        .materials()
        .map(|m| {
            let pbr = m.pbr_metallic_roughness();
            let tex = patina_cli::gltf_render::GltfTexture::from_pngs(
                &png(pbr.base_color_texture().unwrap().texture()),
                &png(pbr.metallic_roughness_texture().unwrap().texture()),
            )
            .unwrap();
            // The extensions as a viewer reads them: absent ones take the spec's defaults.
            let ior = m.ior().unwrap_or(1.5);
            match m.specular() {
                Some(s) => {
                    assert!(s.specular_texture().is_none());
                    let colour = s.specular_color_texture().map(|t| png(t.texture()));
                    tex.with_specular(
                        ior,
                        s.specular_factor(),
                        s.specular_color_factor(),
                        colour.as_deref(),
                    )
                }
                None => tex.with_specular(ior, 1.0, [1.0; 3], None),
            }
            .unwrap()
        })
        .collect()
}

/// Tolerances the exported material must meet against the layered BSDF, rendered by the
/// tracer under the scene's sun and sky (one bounce, same rays for both): the statue's mean
/// colour per channel within 5 % of its brightest channel (a dark channel, such as the red of
/// green patina, would otherwise turn a small absolute error into a large relative one), and the per-pixel relative error |ΔL| / |L| within 10 % at
/// the median and 20 % at the 90th percentile (sun highlights, where one glTF lobe stands in
/// for the stack's several, make up the tail).
const MEAN_TOLERANCE: f32 = 0.05;
const PIXEL_MEDIAN_TOLERANCE: f32 = 0.10;
const PIXEL_P90_TOLERANCE: f32 = 0.20;

#[test]
#[ignore = "slow tier (5 s): .ci/run runs it, `cargo test --workspace -- --ignored`"]
fn exported_material_renders_like_the_layered_bsdf() {
    use patina_cli::gltf_render::{render_direct, Shading};

    let scene = Scene::load(&data("statue_export.toml")).unwrap();
    let dir = fresh_dir("render");
    let out = dir.join("statue.glb");
    let ages = [5.0, 20.0, 100.0];
    export_glb(&scene, &ages, &out, &|_, _, _| {}).unwrap();
    let textures = textures_of(&out);
    assert_eq!(textures.len(), ages.len());

    let world = scene.build_world();
    let camera = scene.camera.camera().unwrap();
    let lights = scene.lights.clone();
    let baked = scene.bake_geometry(&world, &|_, _| {}).unwrap();
    let models = scene.material_models().unwrap();
    for (&y, tex) in ages.iter().zip(textures) {
        let aged = scene.age(&baked, y).unwrap();
        let surfaces = scene.bind_materials(&models, &camera, &aged).unwrap();
        let gltf = [(0usize, tex)];
        let a =
            render_direct(&world, &camera, &lights, Shading::Layered(&surfaces), 16, 3).unwrap();
        let b = render_direct(
            &world,
            &camera,
            &lights,
            Shading::Gltf(&surfaces, &gltf),
            16,
            3,
        )
        .unwrap();
        let mut per_pixel = Vec::new();
        let (mut sa, mut sb, mut d2, mut a2, mut n) =
            (glam::Vec3::ZERO, glam::Vec3::ZERO, 0.0, 0.0, 0);
        for ((la, oa), (lb, ob)) in a.iter().zip(&b) {
            assert_eq!(oa, ob);
            if *oa == Some(0) {
                sa += *la;
                sb += *lb;
                d2 += (*la - *lb).length_squared();
                per_pixel.push((*la - *lb).length() / la.length().max(1e-6));
                a2 += la.length_squared();
                n += 1;
            }
        }
        assert!(n > 1000, "{n} statue pixels");
        per_pixel.sort_by(f32::total_cmp);
        let median = per_pixel[per_pixel.len() / 2];
        let p90 = per_pixel[per_pixel.len() * 9 / 10];
        let rel = (sb - sa).abs() / sa.max_element();
        let rms = (d2 / a2).sqrt();
        println!(
            "{y} years: statue mean layered {:?}, glTF {:?}, relative difference {rel:?}; \
             per-pixel relative error median {median:.4}, p90 {p90:.4}, RMS {rms:.4}",
            sa / n as f32,
            sb / n as f32
        );
        assert!(
            rel.max_element() < MEAN_TOLERANCE,
            "{y} y: mean differs by {rel:?}"
        );
        assert!(
            median < PIXEL_MEDIAN_TOLERANCE,
            "{y} y: per-pixel median {median}"
        );
        assert!(p90 < PIXEL_P90_TOLERANCE, "{y} y: per-pixel p90 {p90}");
    }
}
