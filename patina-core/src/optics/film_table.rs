//! A thin film on a metal in RGB: the spectrally integrated reflectance of
//! [`thin_film`](super::thin_film), tabulated over the film's thickness and the angle once per
//! material.
//!
//! The film's colour is interference: which wavelengths add and which cancel moves with the
//! thickness, so an RGB film must be computed per wavelength and integrated afterwards (three
//! wavelengths would give three arbitrary phases). [`FilmTable::new`] evaluates, per band of
//! the visible grid, the film's unpolarised reflectance averaged over a Gaussian spread of
//! thickness `σ = roughness · d` ([`thin_film::Interfaces::averaged`](super::thin_film::Interfaces::averaged)),
//! and integrates it to linear sRGB ([`cie::srgb_weights`](super::cie::srgb_weights)). The
//! spread is the film's roughness: a growing oxide follows a metal that is not flat to a
//! few nm, so the thicker the film, the more its interference averages out, until at a few
//! hundred nm only the incoherent sum of its reflections is left.
//!
//! The table spans 0-300 nm in 5 nm steps and cosines 0-1 in eighths; [`FilmTable::reflectance`]
//! interpolates bilinearly (the first interference orders of Cu₂O, about 90 nm apart in
//! thickness at normal incidence, get 18 nodes each). Building it costs about 45 000
//! averaged-film evaluations, a tenth of a second in a release build: once per material.
//!
//! ```
//! use patina_core::optics::{film_table::FilmTable, measured};
//!
//! let cu2o_on_cu = FilmTable::new(&measured::cuprite_nk(), &measured::copper_johnson_christy(), 0.0);
//! // Bare copper at d = 0: its own Fresnel colour, red above green above blue.
//! let bare = cu2o_on_cu.reflectance(0.0, 1.0);
//! assert!(bare.x > bare.y && bare.y > bare.z);
//! ```

use super::cie::{srgb_weights, CMF_1931_2DEG, D65};
use super::complex::Complex;
use super::measured::Nk;
use super::thin_film::FilmStack;
use super::wavelength_nm;
use glam::Vec3;

/// Thickness nodes: 0, 5, ..., 300 nm.
pub const THICKNESS_NODES: usize = 61;
/// Spacing of the thickness nodes, nm.
pub const THICKNESS_STEP_NM: f32 = 5.0;
/// Cosine nodes: 0, 1/8, ..., 1.
pub const COS_NODES: usize = 9;
/// From this thickness on, [`FilmTable::coherence`] falls from 1 to 0 at the table's end.
pub const FADE_START_NM: f32 = 150.0;

/// The RGB reflectance of one film-on-metal pair over thickness and angle.
#[derive(Clone, Debug, PartialEq)]
pub struct FilmTable {
    /// `rgb[i][j]`: thickness node `i`, cosine node `j`.
    rgb: [[Vec3; COS_NODES]; THICKNESS_NODES],
    /// `rgb` over the bare metal's (`rgb[0]`) at the same angle: the film's tint.
    tint: [[Vec3; COS_NODES]; THICKNESS_NODES],
    roughness: f32,
    /// The film's real index averaged over the visible, weighted by luminance.
    film_ior: f32,
}

impl FilmTable {
    /// Tabulates a film of index `film` on the substrate `substrate` under air, with a
    /// thickness spread `σ = roughness · d` (0: a perfectly uniform film).
    #[must_use]
    pub fn new(film: &Nk, substrate: &Nk, roughness: f64) -> FilmTable {
        let weights = srgb_weights();
        let mut sums = [[[0.0f64; 3]; COS_NODES]; THICKNESS_NODES];

        for (band, weight) in weights.iter().enumerate() {
            let stack = FilmStack::in_air(
                Complex::new(f64::from(film.n[band]), f64::from(film.k[band])),
                Complex::new(f64::from(substrate.n[band]), f64::from(substrate.k[band])),
            );
            let w = weight.map(f64::from);
            for j in 0..COS_NODES {
                let interfaces = stack.at(f64::from(wavelength_nm(band)), cos_node(j));
                for (i, row) in sums.iter_mut().enumerate() {
                    let d = f64::from(thickness_node(i));
                    let r = interfaces.averaged(d, roughness * d).unpolarized();
                    for c in 0..3 {
                        row[j][c] += w[c] * r;
                    }
                }
            }
        }
        let mut tint = [[Vec3::ONE; COS_NODES]; THICKNESS_NODES];
        // Node 0 stays exactly 1: without a film the metal is itself.
        for i in 1..THICKNESS_NODES {
            for j in 0..COS_NODES {
                tint[i][j] = Vec3::from_array(core::array::from_fn(|c| {
                    let bare = sums[0][j][c];
                    if bare > 1e-6 {
                        (sums[i][j][c] / bare) as f32
                    } else {
                        1.0
                    }
                }));
            }
        }
        // The luminance weights ȳ(λ) D65(λ): the index where the eye sees the film's colours.
        let (mut n_sum, mut w_sum) = (0.0f64, 0.0f64);
        for (band, (cmf, e)) in CMF_1931_2DEG.iter().zip(D65).enumerate() {
            let w = f64::from(cmf[1]) * f64::from(e);
            n_sum += w * f64::from(film.n[band]);
            w_sum += w;
        }
        FilmTable {
            rgb: sums.map(|row| row.map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))),
            tint,
            roughness: roughness as f32,
            film_ior: (n_sum / w_sum) as f32,
        }
    }

    /// The thickest film tabulated, nm.
    #[inline]
    #[must_use]
    pub fn max_thickness_nm() -> f32 {
        thickness_node(THICKNESS_NODES - 1)
    }

    /// The spread of thickness relative to the mean the table was built with.
    #[inline]
    #[must_use]
    pub fn roughness(&self) -> f32 {
        self.roughness
    }

    /// The film's real index of refraction averaged over the visible, weighted by luminance
    /// (`Σ ȳ(λ) D65(λ) n(λ) / Σ ȳ(λ) D65(λ)` over the table's bands): the one index a model with
    /// a non-dispersive, non-absorbing film (glTF's `KHR_materials_iridescence`) is given to
    /// stand for this film (about 2.9 for Cu₂O).
    #[inline]
    #[must_use]
    pub fn film_ior(&self) -> f32 {
        self.film_ior
    }

    /// The tabulated value at thickness node `i` and cosine node `j` (see the module docs).
    #[inline]
    #[must_use]
    pub fn node(&self, i: usize, j: usize) -> Vec3 {
        self.rgb[i][j]
    }

    /// Linear-sRGB reflectance of the film at `thickness_nm` for light at `cos_theta` from the
    /// normal, interpolated bilinearly; thicknesses are clamped to
    /// `[0, `[`FilmTable::max_thickness_nm`]`]` and cosines to `[0, 1]` (NaN counts as 0).
    #[inline]
    #[must_use]
    pub fn reflectance(&self, thickness_nm: f32, cos_theta: f32) -> Vec3 {
        bilinear(&self.rgb, thickness_nm, cos_theta)
    }

    /// The film's tint: its reflectance over the bare metal's at the same angle, per channel
    /// (1 at zero thickness; constant beyond the table). A renderer multiplies its metal's
    /// Fresnel factor by it to show the film on the metal.
    #[inline]
    #[must_use]
    pub fn tint(&self, thickness_nm: f32, cos_theta: f32) -> Vec3 {
        if thickness_nm.is_nan() || thickness_nm <= 0.0 {
            return Vec3::ONE;
        }
        bilinear(&self.tint, thickness_nm, cos_theta)
    }

    /// How much of a film of this thickness is still a coherent film rather than a
    /// Kubelka-Munk layer: 1 up to [`FADE_START_NM`], 0 from [`FilmTable::max_thickness_nm`]
    /// on, a smoothstep between. By then the film's roughness has averaged its interference
    /// out (the table's colours stop oscillating), so what is handed over is a film whose
    /// reflections add as intensities, as the layer model's do.
    #[inline]
    #[must_use]
    pub fn coherence(thickness_nm: f32) -> f32 {
        let t = ((thickness_nm - FADE_START_NM) / (FilmTable::max_thickness_nm() - FADE_START_NM))
            .clamp(0.0, 1.0);
        if t.is_nan() {
            return 1.0;
        }
        1.0 - t * t * (3.0 - 2.0 * t)
    }
}

/// A table over the nodes, interpolated bilinearly at `(thickness_nm, cos_theta)`.
#[inline]
fn bilinear(
    table: &[[Vec3; COS_NODES]; THICKNESS_NODES],
    thickness_nm: f32,
    cos_theta: f32,
) -> Vec3 {
    let (i, ti) = locate(thickness_nm / THICKNESS_STEP_NM, THICKNESS_NODES);
    let (j, tj) = locate(cos_theta * (COS_NODES - 1) as f32, COS_NODES);
    let row = |i: usize| table[i][j].lerp(table[i][j + 1], tj);
    row(i).lerp(row(i + 1), ti)
}

/// The cell `k` (`k + 1 < n`) holding the continuous index `x`, and the position in it.
#[inline]
fn locate(x: f32, n: usize) -> (usize, f32) {
    let x = if x.is_nan() {
        0.0
    } else {
        x.clamp(0.0, (n - 1) as f32)
    };
    let k = (x as usize).min(n - 2);
    (k, x - k as f32)
}

fn thickness_node(i: usize) -> f32 {
    THICKNESS_STEP_NM * i as f32
}

fn cos_node(j: usize) -> f64 {
    j as f64 / (COS_NODES - 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optics::{derive, measured};

    fn table(roughness: f64) -> FilmTable {
        FilmTable::new(
            &measured::cuprite_nk(),
            &measured::copper_johnson_christy(),
            roughness,
        )
    }

    #[test]
    fn no_film_is_the_bare_metal() {
        // At d = 0 the stack is copper against air: the spectrally integrated conductor
        // Fresnel factor, computed by the crate's f32 Fresnel code instead of the f64 Airy sum.
        let t = table(0.2);
        let cu = measured::copper_johnson_christy();
        for j in 1..COS_NODES {
            let want = derive::conductor_fresnel(&cu, cos_node(j) as f32);
            let got = t.node(0, j);
            assert!(
                (got - want).abs().max_element() < 1e-4,
                "{j}: {got} vs {want}"
            );
        }
        // Grazing light is reflected whole.
        assert!((t.node(0, 0) - Vec3::ONE).abs().max_element() < 1e-5);
    }

    #[test]
    fn interference_colours_cycle_with_thickness() {
        // A Cu₂O film on copper goes through the interference sequence: within the first
        // 150 nm its normal-incidence colour (CIELAB-like hue of linear sRGB) must visit both
        // the reds-oranges of copper and the blues-violets copper never shows, and its
        // brightness must fall well below bare copper's at a destructive thickness.
        let t = table(0.0);
        let bare = t.reflectance(0.0, 1.0);
        let mut bluest = f32::INFINITY;
        let mut darkest = f32::INFINITY;
        for d in (0..=150).step_by(5) {
            let c = t.reflectance(d as f32, 1.0);
            bluest = bluest.min(c.x - c.z);
            darkest = darkest.min(c.y);
        }
        assert!(bare.x - bare.z > 0.3, "{bare}");
        assert!(bluest < 0.0, "never bluer than red: {bluest}");
        assert!(darkest < 0.5 * bare.y, "{darkest} vs {}", bare.y);
    }

    #[test]
    fn roughness_averages_the_interference_out() {
        // With a spread of thickness the thick film's colour stops oscillating: between 250
        // and 300 nm a uniform film still swings, a rough one (σ = 0.5 d) barely moves.
        let swing = |t: &FilmTable| {
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for d in (250..=300).step_by(5) {
                let g = t.reflectance(d as f32, 1.0).y;
                lo = lo.min(g);
                hi = hi.max(g);
            }
            hi - lo
        };
        let (uniform, rough) = (swing(&table(0.0)), swing(&table(0.5)));
        assert!(rough < 0.25 * uniform, "{rough} vs {uniform}");
    }

    #[test]
    fn reflectances_are_physical_and_interpolation_hits_the_nodes() {
        let t = table(0.2);
        for i in 0..THICKNESS_NODES {
            for j in 0..COS_NODES {
                let c = t.node(i, j);
                // Linear sRGB of a reflectance in [0, 1] can leave [0, 1] by the weights'
                // negative lobes, by a few thousandths for these colours.
                assert!(
                    c.min_element() > -0.01 && c.max_element() < 1.01,
                    "{i} {j}: {c}"
                );
            }
        }
        let c = t.reflectance(35.0, 0.625);
        assert_eq!(c, t.node(7, 5));
        assert_eq!(
            t.reflectance(1e9, 2.0),
            t.node(THICKNESS_NODES - 1, COS_NODES - 1)
        );
        assert_eq!(t.reflectance(f32::NAN, f32::NAN), t.node(0, 0));
    }
}
