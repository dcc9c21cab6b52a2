//! glTF 2.0 export for Patina: the layered patina BSDF approximated per texel by the glTF
//! metallic-roughness material with the `KHR_materials_ior` and `KHR_materials_specular`
//! extensions, and a `.glb` writer.
//!
//! Per texel the fit chooses a base colour, metallic, roughness and the dielectric's grey
//! reflectance at normal incidence `f0`. The core model fixes that `f0` at 0.04 (index 1.5) and
//! gives a metal's gloss the base colour, so it cannot show a mineral film's neutral gloss
//! (cuprite's 0.097) over its coloured body; the two extensions can. Each material is written
//! with `ior` the index of its largest `f0` and a grey `specularColorTexture` holding `f0 / f0_max`
//! ([`FittedTextures::ior`], [`FittedTextures::specular_color_png`]).
//!
//! - [`brdf`]: the glTF BRDF (specification Appendix B, with both extensions) that viewers
//!   implement.
//! - [`fit`]: the per-texel fit and its objective (relative RMS radiance difference over a fixed
//!   set of view and light directions).
//! - [`fit_textures`]: fits a whole texture from per-texel thicknesses, in parallel and
//!   deterministically, and encodes `baseColorTexture` / `metallicRoughnessTexture` /
//!   `specularColorTexture` PNGs.
//! - [`glb`]: meshes + materials (+ `KHR_materials_ior` and `KHR_materials_specular`,
//!   optionally `KHR_materials_iridescence`, and `KHR_materials_variants` for several ages) to
//!   `.glb`.
//!
//! # Thin films (`KHR_materials_iridescence`)
//!
//! patina-core gives young cuprite on copper its interference colours
//! ([`LayeredMaterial::with_thin_film`]: the BSDF is `(1 - c) f_layers + c F_metal tint D G /
//! (4 μo μi)`, `c` the film's coherence times `1 - w` of the layers above it). The export
//! offers two ways to carry that film ([`FilmExport`], chosen with [`fit_textures_with`]):
//!
//! - [`FilmExport::Tint`] (the default, [`fit_textures`]): the base is fitted to the BSDF with
//!   its film, so the film's colour is in the base colour. Exact at normal incidence; at 60°
//!   the metal's Schlick Fresnel keeps the normal-incidence hue where the film's own moves
//!   (ΔE\*ab median 6.1, worst 14.1 over 20-250 nm).
//! - [`FilmExport::Iridescence`]: where some covered texel's film is coherent, the material
//!   gets `KHR_materials_iridescence` with `iridescenceFactor` 1 and one linear texture
//!   ([`FittedTextures::iridescence_png`]) that is both the `iridescenceTexture` (red: `c`, from
//!   [`LayeredBsdf::thin_film`](patina_core::bsdf::LayeredBsdf::thin_film)) and the
//!   `iridescenceThicknessTexture` (green: the cuprite's thickness over
//!   [`IRIDESCENCE_THICKNESS_MIN_NM`] = 0 to [`iridescence_thickness_max_nm`] = 300 nm, the
//!   end of the film table, about 1.2 nm per step). `iridescenceIor` is Cu₂O's real index
//!   averaged over the visible with luminance weights ([`FilmTable::film_ior`], 3.07 from
//!   patina-core's measured `n`; the schema only requires at least 1). The base is fitted to
//!   the BSDF with the film's tint set to 1 ([`FilmStripped`]): glTF's film replaces the
//!   metal's Fresnel term in the share `c` and takes the base colour as the metal's `F0`, so
//!   the base must be the bare metal where the film is coherent, and the layers where it has
//!   faded; fitting it to the BSDF with its film would count the film twice. The reported
//!   residual of such texels is the base's against that target, not the film's.
//!
//! How well a viewer's film reproduces patina-core's ([`FilmTable`], `tests/iridescence.rs`,
//! which implements the extension's `iridescent_fresnel` from the specification as an oracle):
//! against the table's linear-sRGB reflectance over 20-250 nm, with copper's own `F0` as the
//! base, ΔE\*ab is median 45.6 and worst 84.8 at normal incidence, median 42.5 and worst 79.8
//! at 60°; the relative RGB difference (largest channel difference over the brightest
//! channel) median 0.64 at both angles, worst 2.5 at normal incidence and 2.0 at 60°. The extension's film is a non-absorbing dielectric of one
//! index over a base treated as a dielectric whose index comes from its `F0`: Cu₂O absorbs
//! in the blue and green (its first green minimum is at 20 nm, the extension's at 40-50 nm),
//! copper under it reflects with a phase near -π/2 rather than the 0 or π the extension
//! allows, and the film's roughness averages the fringes out at a few hundred nm while the
//! extension's keep swinging. Even the extension's default index 1.3 (a weak film that barely
//! changes copper) scores better (median 28.0 / 22.2), and a free per-thickness choice of the
//! exported thickness does not get below a median of about 15 (60°) to 22 (0°) (measured while designing
//! this, not shipped: the best thickness jumps, which texture filtering would smear). So the
//! film's change of hue with angle costs most of its colour accuracy, and the iridescent
//! export is opt-in.
//!
//! This crate knows nothing about scenes or rays: the `patina export` command (in
//! `patina-ref-tracer`) bakes and ages a scene, reads each texel's thicknesses and calls it.
//!
//! ```
//! use glam::Vec3;
//! use patina_core::bsdf::SpecularCoupling;
//! use patina_core::materials::{copper_under, Mineral};
//!
//! let model = copper_under(&[Mineral::Cuprite, Mineral::Brochantite], SpecularCoupling::Physical)
//!     .unwrap();
//! // A 2 x 1 texture: bare copper, and copper under 30 µm of green brochantite.
//! let thickness = [[0.0; 4], [1.0, 30.0, 0.0, 0.0]];
//! let tex = patina_gltf::fit_textures(&model, 2, 1, &thickness, &[true, true]);
//! assert!(tex.materials[0].metallic > tex.materials[1].metallic);
//! // The green film is a dielectric glossier than the core model's 4 % (brochantite's index
//! // is 1.771: 7.7 %).
//! assert!(tex.materials[1].dielectric_f0()[0] > 0.05);
//! assert!(tex.ior() > 1.5);
//! assert!(tex.stats.mean.is_finite());
//! ```
#![warn(missing_docs)]

pub mod brdf;
pub mod fit;
pub mod glb;

use glam::Vec3;
use patina_core::bsdf::{LayeredMaterial, MAX_LAYERS};
use patina_core::optics::film_table::FilmTable;
use rayon::prelude::*;

pub use brdf::GltfMaterial;
pub use fit::{Directions, FilmStripped, Fit, FitTarget, ThicknessGrid};

/// How [`fit_textures_with`] exports the bottom layer's thin film
/// ([`LayeredMaterial::with_thin_film`]); see the
/// [crate documentation](crate#thin-films-khr_materials_iridescence) for what each costs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FilmExport {
    /// The film's colour in the fitted base colour (the base is fitted to the BSDF with its
    /// film): exact at normal incidence, without the film's change of hue with angle. No
    /// extension; [`fit_textures`]'s behaviour.
    #[default]
    Tint,
    /// The film as `KHR_materials_iridescence` ([`FittedTextures::film`]) over a base fitted
    /// to the film-free BSDF: the viewer's film changes hue with angle, but its non-absorbing,
    /// fixed-index film over a dielectric-like base reproduces Cu₂O on copper poorly.
    Iridescence,
}

/// Summary of the per-texel residuals of one fitted texture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResidualStats {
    /// Covered texels fitted.
    pub texels: usize,
    /// Mean relative residual over covered texels.
    pub mean: f32,
    /// 95th percentile (nearest rank).
    pub p95: f32,
    /// Largest residual.
    pub max: f32,
    /// Full fits on the thickness grid.
    pub grid_nodes: usize,
}

/// Fitted per-texel materials of one texture.
#[derive(Clone, Debug)]
pub struct FittedTextures {
    /// Texture width.
    pub width: usize,
    /// Texture height.
    pub height: usize,
    /// One material per texel, row-major, row 0 at the top (glTF `v = 0`). Uncovered texels
    /// hold the mean of the covered ones, so filtering across chart borders stays plausible.
    pub materials: Vec<GltfMaterial>,
    /// Relative residual per texel (0 where uncovered).
    pub residual: Vec<f32>,
    /// The summary.
    pub stats: ResidualStats,
    /// The bottom layer's thin film as `KHR_materials_iridescence`, when the model has one
    /// ([`LayeredMaterial::with_thin_film`]) and it is coherent at some covered texel; `None`
    /// otherwise (and then every field above is what it was before the film was exported).
    pub film: Option<FilmTexture>,
}

/// The thin film of a fitted texture, for `KHR_materials_iridescence` (see the
/// [crate documentation](crate#thin-films-khr_materials_iridescence)).
#[derive(Clone, Debug, PartialEq)]
pub struct FilmTexture {
    /// `iridescenceIor`: the film's luminance-weighted mean real index ([`FilmTable::film_ior`]).
    pub ior: f32,
    /// Per texel (as [`FittedTextures::materials`]) `(coherence, thickness_nm)`: the film's
    /// weight in the BSDF ([`LayeredBsdf::thin_film`](patina_core::bsdf::LayeredBsdf::thin_film), 0 where it is absent, incoherent or
    /// uncovered) and its thickness in nm (0 where the weight is 0).
    pub texels: Vec<[f32; 2]>,
}

/// `iridescenceThicknessMinimum`, nm: the thickness texture's 0 is no film.
pub const IRIDESCENCE_THICKNESS_MIN_NM: f32 = 0.0;

/// `iridescenceThicknessMaximum`, nm: the thickness texture's 1, the end of patina-core's film
/// table ([`FilmTable::max_thickness_nm`], where its coherence has fallen to 0), so that every
/// coherent film fits the 8-bit texture at about 1.2 nm per step.
#[must_use]
pub fn iridescence_thickness_max_nm() -> f32 {
    FilmTable::max_thickness_nm()
}

/// Fits every covered texel: `thickness[i]` holds texel `i`'s layer thicknesses (µm, bottom
/// first, as `model.at` takes them), `coverage[i]` whether it is on the surface. Both are
/// `width * height` long, row-major, row 0 at the top.
///
/// Builds a [`ThicknessGrid`] up to the largest thickness per layer, then fits each distinct
/// thickness combination among the covered texels from it ([`ThicknessGrid::fit`]) once, in
/// parallel; bit-identical for any thread count, and to fitting every texel on its own.
///
/// The bottom layer's thin film, if any, stays in the base colour ([`FilmExport::Tint`]; see
/// [`fit_textures_with`] for the alternative).
///
/// # Panics
/// When `thickness` or `coverage` is not `width * height` long (a caller bug, not user input).
#[must_use]
pub fn fit_textures(
    model: &LayeredMaterial<Vec3>,
    width: usize,
    height: usize,
    thickness: &[[f32; MAX_LAYERS]],
    coverage: &[bool],
) -> FittedTextures {
    fit_textures_with(model, width, height, thickness, coverage, FilmExport::Tint)
}

/// [`fit_textures`] with a choice of how to export the thin film.
///
/// With [`FilmExport::Iridescence`], when `model` has a thin film that is coherent at some
/// covered texel, the film is returned
/// as [`FittedTextures::film`] and every texel's material is fitted to the film-free BSDF
/// ([`LayeredMaterial::without_thin_film`]), so that the viewer's iridescence is not added to a
/// base colour that already holds the film's tint (see the
/// [crate documentation](crate#thin-films-khr_materials_iridescence)). Otherwise the fit is the
/// one of `model` as it is, bit for bit [`fit_textures`]'s.
///
/// # Panics
/// When `thickness` or `coverage` is not `width * height` long (a caller bug, not user input).
#[must_use]
pub fn fit_textures_with(
    model: &LayeredMaterial<Vec3>,
    width: usize,
    height: usize,
    thickness: &[[f32; MAX_LAYERS]],
    coverage: &[bool],
    film_export: FilmExport,
) -> FittedTextures {
    assert_eq!(thickness.len(), width * height, "thickness length");
    assert_eq!(coverage.len(), width * height, "coverage length");
    // The film's weight and thickness per covered texel, from patina-core's own BSDF (the same
    // coherence, and the same hiding by the layers above, as the renderer's).
    let film_texels: Vec<[f32; 2]> =
        if film_export == FilmExport::Iridescence && model.has_thin_film() {
            thickness
                .par_iter()
                .zip(coverage.par_iter())
                .with_min_len(4096)
                .map(|(d, &c)| {
                    c.then(|| model.at(d).thin_film())
                        .flatten()
                        .map_or([0.0, 0.0], |(nm, w)| [w, nm])
                })
                .collect()
        } else {
            Vec::new()
        };
    let film = model
        .thin_film()
        .filter(|_| film_texels.iter().any(|t| t[0] > 0.0))
        .map(|table| FilmTexture {
            ior: table.film_ior(),
            texels: film_texels,
        });
    // With the film exported on its own, the base is fitted to the BSDF with the film's tint
    // taken out (FilmStripped's documentation says why).
    let free = film.as_ref().map(|_| model.clone().without_thin_film());
    let stripped = free.as_ref().map(|free| FilmStripped { model, free });
    let target: &dyn FitTarget = match &stripped {
        Some(s) => s,
        None => model,
    };
    let dirs = Directions::standard();
    let mut max_d = [0.0f32; MAX_LAYERS];
    for (d, _) in thickness.iter().zip(coverage).filter(|(_, &c)| c) {
        for l in 0..MAX_LAYERS {
            if d[l].is_finite() {
                max_d[l] = max_d[l].max(d[l]);
            }
        }
    }
    let grid = ThicknessGrid::build(&dirs, target, &max_d[..model.layer_count()]);
    let layers = model.layer_count().min(MAX_LAYERS);
    // A fit is a function of the texel's thicknesses alone, and textures repeat them (every
    // texel of new copper, sheltered texels without green): fit each distinct combination
    // once, then look it up. The same bits as fitting every texel.
    let key = |d: &[f32; MAX_LAYERS]| {
        let mut k = [0u32; MAX_LAYERS];
        for (k, d) in k.iter_mut().zip(&d[..layers]) {
            *k = d.to_bits();
        }
        k
    };
    let mut distinct: Vec<[u32; MAX_LAYERS]> = thickness
        .iter()
        .zip(coverage)
        .filter(|(_, &c)| c)
        .map(|(d, _)| key(d))
        .collect();
    distinct.par_sort_unstable();
    distinct.dedup();
    let distinct_fits: Vec<Fit> = distinct
        .par_iter()
        .with_min_len(64)
        .map(|k| grid.fit(&dirs, target, &k.map(f32::from_bits)[..layers]))
        .collect();
    let fits: Vec<Option<Fit>> = thickness
        .par_iter()
        .zip(coverage.par_iter())
        .with_min_len(4096)
        .map(|(d, &c)| {
            c.then(|| {
                let i = distinct
                    .binary_search(&key(d))
                    .expect("every covered texel's key is in the list");
                distinct_fits[i]
            })
        })
        .collect();
    // The fill for uncovered texels: mean of the covered ones, summed in texel order.
    let (mut sum, mut n) = ([0.0f64; 6], 0usize);
    for f in fits.iter().flatten() {
        let m = &f.material;
        for (s, v) in sum.iter_mut().zip([
            m.base_color[0],
            m.base_color[1],
            m.base_color[2],
            m.metallic,
            m.roughness,
            m.dielectric_f0()[0],
        ]) {
            *s += f64::from(v);
        }
        n += 1;
    }
    let mean = |k: usize| {
        if n > 0 {
            (sum[k] / n as f64) as f32
        } else {
            0.5
        }
    };
    let fill =
        GltfMaterial::with_dielectric_f0([mean(0), mean(1), mean(2)], mean(3), mean(4), mean(5));
    let materials = fits
        .iter()
        .map(|f| f.map_or(fill, |f| f.material))
        .collect();
    let residual: Vec<f32> = fits.iter().map(|f| f.map_or(0.0, |f| f.residual)).collect();
    let mut covered: Vec<f32> = fits.iter().flatten().map(|f| f.residual).collect();
    covered.sort_by(f32::total_cmp);
    let stats = ResidualStats {
        texels: covered.len(),
        mean: if covered.is_empty() {
            0.0
        } else {
            covered.iter().map(|&r| f64::from(r)).sum::<f64>() as f32 / covered.len() as f32
        },
        p95: percentile(&covered, 0.95),
        max: covered.last().copied().unwrap_or(0.0),
        grid_nodes: grid.node_count(),
    };
    FittedTextures {
        width,
        height,
        materials,
        residual,
        stats,
        film,
    }
}

/// Nearest-rank percentile of sorted values (0 for none).
fn percentile(sorted: &[f32], p: f64) -> f32 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Linear `[0, 1]` to 8-bit sRGB (IEC 61966-2-1).
#[must_use]
pub fn srgb8(linear: f32) -> u8 {
    let x = linear.clamp(0.0, 1.0);
    let s = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// 8-bit sRGB to linear (the inverse of [`srgb8`] up to quantisation).
#[must_use]
pub fn srgb8_to_linear(v: u8) -> f32 {
    let s = f32::from(v) / 255.0;
    if s <= 0.040_45 {
        s / 12.92
    } else {
        ((s + 0.055) / 1.055).powf(2.4)
    }
}

fn png(width: usize, height: usize, rgb: Vec<u8>) -> Result<Vec<u8>, String> {
    let img = image::RgbImage::from_raw(width as u32, height as u32, rgb)
        .ok_or_else(|| format!("{width}x{height} texture: wrong buffer size"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| format!("PNG encoding: {e}"))?;
    Ok(out.into_inner())
}

impl FittedTextures {
    /// `baseColorTexture`: sRGB-encoded PNG.
    pub fn base_color_png(&self) -> Result<Vec<u8>, String> {
        let rgb = self
            .materials
            .iter()
            .flat_map(|m| m.base_color.map(srgb8))
            .collect();
        png(self.width, self.height, rgb)
    }

    /// `metallicRoughnessTexture`: linear PNG, roughness in green, metallic in blue (red 0).
    pub fn metallic_roughness_png(&self) -> Result<Vec<u8>, String> {
        let q = |x: f32| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        let rgb = self
            .materials
            .iter()
            .flat_map(|m| [0, q(m.roughness), q(m.metallic)])
            .collect();
        png(self.width, self.height, rgb)
    }

    /// The largest dielectric `f0` of the texture's texels: the material's `KHR_materials_ior`
    /// index is the one whose `((ior - 1) / (ior + 1))²` it is, so the specular colour
    /// texture ([`FittedTextures::specular_color_png`]) only scales down, within `[0, 1]`.
    #[must_use]
    pub fn f0_max(&self) -> f32 {
        self.materials
            .iter()
            .map(|m| m.dielectric_f0()[0])
            .fold(0.0, f32::max)
    }

    /// `KHR_materials_ior`'s `ior` for this texture: `(1 + √f0_max) / (1 - √f0_max)` (1 when
    /// every texel's dielectric reflects nothing).
    #[must_use]
    pub fn ior(&self) -> f32 {
        let q = self.f0_max().sqrt();
        (1.0 + q) / (1.0 - q)
    }

    /// `KHR_materials_specular`'s `specularColorTexture`: an sRGB-encoded grey PNG, each texel's `f0` over
    /// [`FittedTextures::f0_max`], so that `((ior - 1) / (ior + 1))² × specularColor` is the
    /// texel's `f0` (with `specularFactor` and `specularColorFactor` at their defaults of 1).
    pub fn specular_color_png(&self) -> Result<Vec<u8>, String> {
        let top = self.f0_max();
        let rgb = self
            .materials
            .iter()
            .flat_map(|m| {
                let v = if top > 0.0 {
                    m.dielectric_f0()[0] / top
                } else {
                    0.0
                };
                [srgb8(v); 3]
            })
            .collect();
        png(self.width, self.height, rgb)
    }

    /// The `KHR_materials_iridescence` texture, a linear PNG (`None` without a film): red the
    /// film's weight (`iridescenceTexture`, with `iridescenceFactor` 1), green its thickness
    /// between [`IRIDESCENCE_THICKNESS_MIN_NM`] and [`iridescence_thickness_max_nm`]
    /// (`iridescenceThicknessTexture`), blue 0.
    pub fn iridescence_png(&self) -> Option<Result<Vec<u8>, String>> {
        let film = self.film.as_ref()?;
        let q = |x: f32| (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        let span = iridescence_thickness_max_nm() - IRIDESCENCE_THICKNESS_MIN_NM;
        let rgb = film
            .texels
            .iter()
            .flat_map(|&[w, nm]| [q(w), q((nm - IRIDESCENCE_THICKNESS_MIN_NM) / span), 0])
            .collect();
        Some(png(self.width, self.height, rgb))
    }

    /// The per-texel relative residual as a one-channel (`residual`) float EXR, written
    /// atomically.
    pub fn write_residual_exr(&self, path: &std::path::Path) -> Result<(), String> {
        let mut maps = patina_maps::LayerMaps::new(self.width, self.height, 1);
        for y in 0..self.height {
            for x in 0..self.width {
                maps.set(0, x, y, self.residual[y * self.width + x]);
            }
        }
        let name = path
            .file_name()
            .ok_or_else(|| format!("{}: no file name", path.display()))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".{}.tmp.exr", std::process::id()));
        let tmp = path.with_file_name(tmp_name);
        patina_maps::io::write_layer_maps_exr(&tmp, &maps, &["residual"])
            .map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            format!("{}: {e}", path.display())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Texels that share thicknesses are fitted once: the result must be exactly what fitting
    /// each covered texel on its own gives, uncovered texels excepted.
    #[test]
    fn fitting_distinct_thicknesses_once_gives_every_texels_own_fit() {
        let model = crate::fit::tests::statue_model();
        let (w, h) = (7, 5);
        // Few distinct values, repeated, with zeros and a negative zero among them.
        let values = [[0.0, 0.0], [0.4, 0.0], [0.4, 6.0], [-0.0, 0.0], [1.1, 25.0]];
        let thickness: Vec<[f32; MAX_LAYERS]> = (0..w * h)
            .map(|i| {
                let mut d = [0.0; MAX_LAYERS];
                d[..2].copy_from_slice(&values[(i * 3) % values.len()]);
                d
            })
            .collect();
        let coverage: Vec<bool> = (0..w * h).map(|i| i % 4 != 1).collect();
        let fitted = fit_textures(&model, w, h, &thickness, &coverage);
        let grid = ThicknessGrid::build(&Directions::standard(), &model, &[1.1, 25.0]);
        let dirs = Directions::standard();
        for i in (0..w * h).filter(|&i| coverage[i]) {
            let own = grid.fit(&dirs, &model, &thickness[i][..2]);
            assert_eq!(fitted.materials[i], own.material, "texel {i}");
            assert_eq!(
                fitted.residual[i].to_bits(),
                own.residual.to_bits(),
                "texel {i}"
            );
        }
        assert_eq!(fitted.stats.texels, coverage.iter().filter(|&&c| c).count());
    }
}
