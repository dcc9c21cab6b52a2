//! The thin-film export (`KHR_materials_iridescence`) against independent computations:
//!
//! - an oracle of the extension's own Fresnel term, written here from the specification's
//!   "Iridescence Fresnel" section (two Schlick interfaces, the first-order optical path
//!   difference, the base phases per interface, the Fourier-space spectral integration with the
//!   Gaussian fit of the colour matching functions, XYZ to Rec. 709), which measures how well a
//!   glTF viewer's film reproduces patina-core's [`FilmTable`];
//! - patina-core's own film weight ([`FilmTable::coherence`]) and film-free material
//!   ([`LayeredMaterial::without_thin_film`]) for what the export writes.

use glam::Vec3;
use patina_core::bsdf::{LayeredMaterial, SpecularCoupling, MAX_LAYERS};
use patina_core::materials::{self, copper_under, cuprite_film, Mineral};
use patina_core::optics::cie;
use patina_core::optics::film_table::FilmTable;
use patina_gltf::glb::{glb_bytes, GlbIridescence, GlbMaterial, GlbMesh, GlbSpecular};
use patina_gltf::{fit_textures, FilmExport};

fn fit_iridescent(
    model: &LayeredMaterial<Vec3>,
    width: usize,
    height: usize,
    thickness: &[[f32; MAX_LAYERS]],
    coverage: &[bool],
) -> patina_gltf::FittedTextures {
    patina_gltf::fit_textures_with(
        model,
        width,
        height,
        thickness,
        coverage,
        FilmExport::Iridescence,
    )
}

use std::f64::consts::PI;

/// Schlick's approximation of a Fresnel reflectance with normal-incidence value `f0`.
fn schlick(f0: f64, cos: f64) -> f64 {
    f0 + (1.0 - f0) * (1.0 - cos).powi(5)
}

/// Normal-incidence reflectance of the interface from index `incident` into `transmitted`.
fn ior_to_f0(transmitted: f64, incident: f64) -> f64 {
    ((transmitted - incident) / (transmitted + incident)).powi(2)
}

/// The extension's spectral sensitivity: the Fourier transform of the colour matching
/// functions, fitted by Gaussians (one per X, Y, Z and a second lobe for X), at optical path
/// difference `opd` nm with a phase `shift` per channel, as linear Rec. 709.
fn sensitivity(opd: f64, shift: [f64; 3]) -> [f64; 3] {
    let phase = 2.0 * PI * opd * 1e-9;
    let val = [5.4856e-13, 4.4201e-13, 5.2481e-13];
    let pos = [1.6810e6, 1.7953e6, 2.2084e6];
    let var = [4.3278e9, 9.3046e9, 6.6121e9];
    let mut xyz = [0.0f64; 3];
    for c in 0..3 {
        xyz[c] = val[c]
            * (2.0 * PI * var[c]).sqrt()
            * (pos[c] * phase + shift[c]).cos()
            * (-phase * phase * var[c]).exp();
    }
    xyz[0] += 9.7470e-14
        * (2.0 * PI * 4.5282e9).sqrt()
        * (2.2399e6 * phase + shift[0]).cos()
        * (-4.5282e9 * phase * phase).exp();
    let xyz = xyz.map(|v| v / 1.0685e-7);
    // The specification's column-major XYZ_TO_REC709, written out row by row.
    let m = [
        [3.2404542, -1.5371385, -0.4985314],
        [-0.9692660, 1.8760108, 0.0415560],
        [0.0556434, -0.2040259, 1.0572252],
    ];
    m.map(|row| row[0] * xyz[0] + row[1] * xyz[1] + row[2] * xyz[2])
}

/// The extension's `iridescent_fresnel(outsideIor, iridescenceIor, baseF0, thickness,
/// cosTheta1)`.
fn iridescent_fresnel(
    outside: f64,
    film: f64,
    base_f0: [f64; 3],
    thickness_nm: f64,
    cos1: f64,
) -> [f64; 3] {
    // Air to film.
    let r12 = schlick(ior_to_f0(film, outside), cos1);
    let t121 = 1.0 - r12;
    // Refraction into the film (Snell), total internal reflection reflects everything.
    let cos2_sq = 1.0 - (outside / film).powi(2) * (1.0 - cos1 * cos1);
    if cos2_sq < 0.0 {
        return [1.0; 3];
    }
    let cos2 = cos2_sq.sqrt();
    // Film to base: the base's index from its F0 as if it were a dielectric under air.
    let base_ior = base_f0.map(|f| {
        let s = (f + 0.0001).sqrt();
        (1.0 + s) / (1.0 - s)
    });
    let r23 = base_ior.map(|n| schlick(ior_to_f0(n, film), cos2));
    let opd = 2.0 * film * thickness_nm * cos2;
    // Phase π on reflection off a lower index, 0 off a higher one.
    let phi12 = if film < outside { PI } else { 0.0 };
    let phi21 = PI - phi12;
    let phi = base_ior.map(|n| phi21 + if n < film { PI } else { 0.0 });
    let mut out = [0.0f64; 3];
    for c in 0..3 {
        let r123 = (r12 * r23[c]).clamp(1e-5, 0.9999);
        let amp = r123.sqrt();
        let rs = t121 * t121 * r23[c] / (1.0 - r123);
        let mut i = r12 + rs;
        let mut cm = rs - t121;
        for m in 1..=2 {
            cm *= amp;
            let mf = f64::from(m);
            let s = sensitivity(mf * opd, [mf * phi[0], mf * phi[1], mf * phi[2]]);
            i += cm * 2.0 * s[c];
        }
        out[c] = i.max(0.0);
    }
    out
}

/// CIELAB of a linear-sRGB reflectance (D65 white at `rgb = 1`), through the inverse of
/// patina-core's XYZ to sRGB matrix.
fn lab_of_rgb(rgb: [f64; 3]) -> [f64; 3] {
    let m = cie::XYZ_TO_SRGB.map(|r| r.map(f64::from));
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let cof = |r: usize, c: usize| {
        let (r0, r1) = ((r + 1) % 3, (r + 2) % 3);
        let (c0, c1) = ((c + 1) % 3, (c + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    // inverse[i][j] = cofactor(j, i) / det.
    let xyz: [f64; 3] =
        core::array::from_fn(|i| (0..3).map(|j| cof(j, i) / det * rgb[j]).sum::<f64>());
    cie::lab(xyz)
}

fn delta_e(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (la, lb) = (lab_of_rgb(a), lab_of_rgb(b));
    (0..3).map(|c| (la[c] - lb[c]).powi(2)).sum::<f64>().sqrt()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn oracle_sensitivity_is_white_at_zero_path_difference() {
    // The Gaussian fit is normalised so that at zero path difference, unshifted, X = Y = Z = 1
    // (equal-energy white): checks the transcription of the constants.
    let rgb = sensitivity(0.0, [0.0; 3]);
    let m = cie::XYZ_TO_SRGB.map(|r| r.map(f64::from));
    for c in 0..3 {
        let want: f64 = m[c].iter().sum();
        assert!((rgb[c] - want).abs() < 0.01 * want.abs(), "{c}: {rgb:?}");
    }
    // Far from zero the fringes average out: the sensitivity vanishes.
    assert!(sensitivity(20_000.0, [0.0; 3])
        .iter()
        .all(|v| v.abs() < 1e-6));
}

#[test]
fn oracle_without_film_contrast_is_the_base() {
    // A film of the outside's own index has no first interface (R12 = 0 at normal incidence,
    // T121 = 1): what is left is the base's reflectance R23 = F0 (its index recovered from
    // F0 and put against the same index), whatever the thickness.
    for d in [0.0, 40.0, 180.0] {
        let f = iridescent_fresnel(1.0, 1.0, [0.9, 0.6, 0.5], d, 1.0);
        for (got, want) in f.iter().zip([0.9, 0.6, 0.5]) {
            // The spec clamps R12 R23 to at least 1e-5 and guards F0 with 1e-4: a few
            // thousandths.
            assert!((got - want).abs() < 5e-3, "{d}: {f:?}");
        }
    }
}

/// The glTF film against patina-core's over 20-250 nm at normal incidence and at 60°:
/// returns (per angle) the worst and median ΔE*ab and relative RGB difference.
fn film_accuracy(table: &FilmTable, film_ior: f64) -> [[f64; 4]; 2] {
    // The base a viewer puts under the film is the metal's own F0 (bare copper in the table).
    let base = table.reflectance(0.0, 1.0).as_dvec3().to_array();
    let mut out = [[0.0; 4]; 2];
    for (k, cos) in [1.0f32, 0.5].into_iter().enumerate() {
        let (mut de, mut rel) = (Vec::new(), Vec::new());
        for nm in 20..=250 {
            let want = table.reflectance(nm as f32, cos).as_dvec3().to_array();
            let got = iridescent_fresnel(1.0, film_ior, base, f64::from(nm), f64::from(cos));
            de.push(delta_e(got, want));
            let top = want.iter().copied().fold(0.0, f64::max);
            rel.push((0..3).map(|c| (got[c] - want[c]).abs()).fold(0.0, f64::max) / top);
        }
        let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
        out[k] = [worst(&de), median(&mut de), worst(&rel), median(&mut rel)];
    }
    out
}

#[test]
fn gltf_iridescence_against_the_cpu_film() {
    let table = cuprite_film();
    let ior = f64::from(table.film_ior());
    let acc = film_accuracy(&table, ior);
    for (k, angle) in ["0°", "60°"].into_iter().enumerate() {
        let [de_max, de_med, rel_max, rel_med] = acc[k];
        println!(
            "glTF iridescence (ior {ior:.3}) vs FilmTable, 20-250 nm at {angle}: ΔE*ab worst \
             {de_max:.1} median {de_med:.1}; relative RGB difference worst {rel_max:.3} median \
             {rel_med:.3}"
        );
    }
    let default = film_accuracy(&table, 1.3);
    println!(
        "with the default iridescenceIor 1.3 instead: ΔE*ab median {:.1} (0°), {:.1} (60°)",
        default[0][1], default[1][1]
    );
    // The alternative, the film's normal-incidence colour as a metal's base colour (what
    // FilmExport::Tint fits), seen through the glTF metal's Schlick Fresnel at the angle.
    let mut tint = [Vec::new(), Vec::new()];
    for nm in 20..=250 {
        let f0 = table.reflectance(nm as f32, 1.0).as_dvec3().to_array();
        for (k, cos) in [1.0f32, 0.5].into_iter().enumerate() {
            let want = table.reflectance(nm as f32, cos).as_dvec3().to_array();
            tint[k].push(delta_e(f0.map(|f| schlick(f, f64::from(cos))), want));
        }
    }
    let tint_60_worst = tint[1].iter().copied().fold(0.0, f64::max);
    let tint_60 = median(&mut tint[1]);
    println!(
        "base-colour tint instead: ΔE*ab 0 at 0°; at 60° worst {tint_60_worst:.1} median \
         {tint_60:.1}"
    );
    // Regression bounds a little above what was measured (README and crate docs give the
    // numbers): a change of the export's parameters or of either model shows here. The
    // finding they pin down is that the extension's film is no match for this one.
    for (k, a) in acc.iter().enumerate() {
        assert!(a[1] < 50.0 && a[0] < 90.0, "{k}: {a:?}");
        assert!(a[1] > tint_60, "{k}: {a:?} vs tint {tint_60}");
    }
}

#[test]
fn the_default_export_keeps_the_film_in_the_base_colour() {
    // fit_textures (FilmExport::Tint): no film output, and the base fitted to the BSDF with
    // its film, so it differs from the film-free fit where the film is coherent.
    let model = young_copper();
    let d = texels(&[0.02, 0.5]);
    let tint = fit_textures(&model, 2, 1, &d, &[true, true]);
    assert!(tint.film.is_none() && tint.iridescence_png().is_none());
    let free = fit_textures(&model.clone().without_thin_film(), 2, 1, &d, &[true, true]);
    let (a, b) = (tint.materials[0].base_color, free.materials[0].base_color);
    // 20 nm of Cu₂O is deep red: green and blue fall.
    assert!(a[1] < 0.5 * b[1], "{a:?} vs {b:?}");
}

/// Copper under one cuprite layer with its thin film: a film texel's weight is the film's
/// coherence alone.
fn young_copper() -> LayeredMaterial<Vec3> {
    copper_under(&[Mineral::Cuprite], SpecularCoupling::Physical)
        .unwrap()
        .with_thin_film(cuprite_film())
        .unwrap()
}

fn texels(um: &[f32]) -> Vec<[f32; MAX_LAYERS]> {
    um.iter()
        .map(|&d| {
            let mut t = [0.0; MAX_LAYERS];
            t[0] = d;
            t
        })
        .collect()
}

#[test]
fn film_texels_carry_the_coherence_and_thickness_and_a_film_free_base() {
    let model = young_copper();
    let um = [0.0, 0.02, 0.08, 0.14, 0.2, 0.29, 0.4, 1.0];
    let thickness = texels(&um);
    let coverage = [true; 8];
    let tex = fit_iridescent(&model, 4, 2, &thickness, &coverage);
    let film = tex.film.as_ref().expect("coherent film texels");
    for (i, &d) in um.iter().enumerate() {
        let nm = d * 1000.0;
        let want = if nm > 0.0 && nm < FilmTable::max_thickness_nm() {
            FilmTable::coherence(nm)
        } else {
            0.0
        };
        let [w, t] = film.texels[i];
        assert!((w - want).abs() < 1e-6, "{nm} nm: weight {w} vs {want}");
        if want > 0.0 {
            assert!((t - nm).abs() < 1e-3, "{nm} nm: thickness {t}");
        } else {
            assert_eq!(t, 0.0);
        }
    }
    assert_eq!(film.ior, cuprite_film().film_ior());
    // Cu₂O's index over the visible (measured::cuprite_nk), weighted where the eye sees.
    assert!((2.8..3.2).contains(&film.ior), "{}", film.ior);

    // Where the film is fully coherent (up to 150 nm) the base is the metal under it: copper's
    // own colour, the conductor Fresnel reflectance at normal incidence from the complex index
    // (at 20 nm the film turns copper deep red, and the layers alone would darken its blue).
    let cu = materials::copper();
    for i in [1, 2, 3] {
        let base = tex.materials[i].base_color;
        for c in 0..3 {
            let (n, k) = (cu.eta[c], cu.k[c]);
            let f0 = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
            assert!((base[c] - f0).abs() < 0.05, "{i} {c}: {base:?} vs {f0}");
        }
    }
    // Past the film the base is the plain fit of the material.
    let plain = fit_textures(&model, 4, 2, &thickness, &coverage);
    for i in [6, 7] {
        let (a, b) = (tex.materials[i], plain.materials[i]);
        for c in 0..3 {
            assert!(
                (a.base_color[c] - b.base_color[c]).abs() < 0.02,
                "{i}: {a:?} vs {b:?}"
            );
        }
    }

    // The texture: weight in red, thickness over 0-300 nm in green, linear 8-bit.
    let png = tex.iridescence_png().unwrap().unwrap();
    let img = image::load_from_memory(&png).unwrap().to_rgb8();
    for (i, [w, t]) in film.texels.iter().enumerate() {
        let p = img.get_pixel((i % 4) as u32, (i / 4) as u32).0;
        assert_eq!(p[0], (w * 255.0 + 0.5) as u8, "{i}");
        assert_eq!(p[1], (t / 300.0 * 255.0 + 0.5) as u8, "{i}");
        assert_eq!(p[2], 0);
    }
}

#[test]
fn layers_above_hide_the_film() {
    // A crust over the cuprite takes over as it becomes optically present: the film's weight
    // falls below its coherence, and a thick crust leaves none (no extension at all).
    let model = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Physical,
    )
    .unwrap()
    .with_thin_film(cuprite_film())
    .unwrap();
    let mut thin = [[0.0; MAX_LAYERS]; 2];
    thin[0][0] = 0.05;
    thin[1][0] = 0.05;
    thin[1][1] = 0.01;
    let tex = fit_iridescent(&model, 2, 1, &thin, &[true, true]);
    let film = tex.film.unwrap();
    assert!((film.texels[0][0] - FilmTable::coherence(50.0)).abs() < 1e-6);
    assert!(film.texels[1][0] > 0.0 && film.texels[1][0] < film.texels[0][0]);

    let mut thick = thin;
    thick[0][1] = 40.0;
    thick[1][1] = 40.0;
    assert!(fit_iridescent(&model, 2, 1, &thick, &[true, true])
        .film
        .is_none());
}

fn json_of(glb: &[u8]) -> serde_json::Value {
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&glb[20..20 + len]).unwrap()
}

fn quad(materials: Vec<GlbMaterial>) -> GlbMesh {
    GlbMesh {
        name: "quad".into(),
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        normals: vec![[0.0, 0.0, 1.0]; 3],
        uvs: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        triangles: vec![[0, 1, 2]],
        materials,
    }
}

fn glb_material(tex: &patina_gltf::FittedTextures, name: &str) -> GlbMaterial {
    GlbMaterial {
        name: name.into(),
        base_color_png: tex.base_color_png().unwrap(),
        metallic_roughness_png: tex.metallic_roughness_png().unwrap(),
        specular: Some(GlbSpecular {
            ior: tex.ior(),
            specular_color_png: tex.specular_color_png().unwrap(),
        }),
        iridescence: tex.film.as_ref().map(|f| GlbIridescence {
            ior: f.ior,
            thickness_min_nm: patina_gltf::IRIDESCENCE_THICKNESS_MIN_NM,
            thickness_max_nm: patina_gltf::iridescence_thickness_max_nm(),
            texture_png: tex.iridescence_png().unwrap().unwrap(),
        }),
    }
}

#[test]
fn the_extension_is_written_and_listed_only_where_used() {
    let model = young_copper();
    let young = fit_iridescent(&model, 2, 1, &texels(&[0.03, 0.12]), &[true, true]);
    // The same material aged past the film: no texel is coherent.
    let old_d = texels(&[0.5, 2.0]);
    let old = fit_iridescent(&model, 2, 1, &old_d, &[true, true]);
    assert!(young.film.is_some() && old.film.is_none());
    // Without a coherent texel the fit is that of the material as it is, which there is the
    // film-free BSDF: the base is unchanged by the film export.
    let free = fit_iridescent(
        &model.clone().without_thin_film(),
        2,
        1,
        &old_d,
        &[true, true],
    );
    assert_eq!(old.materials, free.materials);

    let variants = ["young".to_string(), "old".to_string()];
    let both = glb_bytes(
        &[quad(vec![
            glb_material(&young, "y"),
            glb_material(&old, "o"),
        ])],
        &variants,
    )
    .unwrap();
    let doc = json_of(&both);
    let used: Vec<&str> = doc["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(used.contains(&"KHR_materials_iridescence"), "{used:?}");
    assert!(doc.get("extensionsRequired").is_none());
    let ext = &doc["materials"][0]["extensions"];
    assert!(ext["KHR_materials_ior"].is_object() && ext["KHR_materials_specular"].is_object());
    let irid = &ext["KHR_materials_iridescence"];
    assert_eq!(irid["iridescenceFactor"], 1.0);
    assert!(
        (irid["iridescenceIor"].as_f64().unwrap() - f64::from(young.film.as_ref().unwrap().ior))
            .abs()
            < 1e-6
    );
    assert_eq!(irid["iridescenceThicknessMinimum"], 0.0);
    assert_eq!(irid["iridescenceThicknessMaximum"], 300.0);
    assert_eq!(
        irid["iridescenceTexture"],
        irid["iridescenceThicknessTexture"]
    );
    assert!(doc["materials"][1]["extensions"]
        .get("KHR_materials_iridescence")
        .is_none());

    // A file of film-free materials only: no trace of the extension (patina-cli's tests check
    // that such an export is the one from before the film export).
    let plain = glb_bytes(&[quad(vec![glb_material(&old, "o")])], &variants[1..]).unwrap();
    let doc = json_of(&plain);
    let text = doc.to_string();
    assert!(!text.contains("iridescence"), "{text}");
    assert_eq!(
        doc["extensionsUsed"],
        serde_json::json!(["KHR_materials_ior", "KHR_materials_specular"])
    );
}

#[test]
fn bad_film_parameters_are_errors() {
    let model = young_copper();
    let young = fit_iridescent(&model, 2, 1, &texels(&[0.03, 0.12]), &[true, true]);
    for (ior, lo) in [(0.9, 0.0), (f32::NAN, 0.0), (2.9, -1.0)] {
        let mut m = glb_material(&young, "y");
        let f = m.iridescence.as_mut().unwrap();
        f.ior = ior;
        f.thickness_min_nm = lo;
        assert!(
            glb_bytes(&[quad(vec![m])], &["a".into()]).is_err(),
            "{ior} {lo}"
        );
    }
}
