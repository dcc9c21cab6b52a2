//! The measured data the presets are derived from, read from the files in
//! `patina-core/data/optics/` (each file's header gives its exact source, commit and licence;
//! `data/optics/README.md` lists them).
//!
//! Every function parses its embedded table on each call (a few microseconds): call it once
//! per material, not per shading point.

use super::complex::Complex;
use super::{tsv, Bands, BANDS};

/// A complex index of refraction `n + ik` per band.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nk {
    /// Real part.
    pub n: Bands,
    /// Extinction coefficient (`k ≥ 0` absorbs).
    pub k: Bands,
}

impl Nk {
    /// Reads the `n` and `k` columns of a table in the [`tsv`] format.
    ///
    /// # Errors
    ///
    /// [`tsv::TsvError`] naming the line and column at fault.
    pub fn from_tsv(text: &str) -> Result<Nk, tsv::TsvError> {
        let [n, k] = tsv::read_columns(text, ["n", "k"])?;
        Ok(Nk { n, k })
    }

    /// The Kubelka-Munk absorption `K = 2α` per µm, `α = 4πk/λ` (λ in µm): the factor 2 is
    /// the mean path length of diffuse light per unit depth (Kortüm, *Reflectance
    /// Spectroscopy*, 1969, §IV), the relation docs/reference.md §4 uses.
    #[must_use]
    pub fn km_absorption_per_um(&self) -> Bands {
        let mut out = [0.0; super::BANDS];
        for (i, o) in out.iter_mut().enumerate() {
            let lambda_um = super::wavelength_nm(i) / 1000.0;
            *o = 2.0 * 4.0 * core::f32::consts::PI * self.k[i] / lambda_um;
        }
        out
    }
}

impl Nk {
    /// The same material with a volume fraction `voids` of empty pores, by Bruggeman's
    /// effective-medium rule (Bruggeman, Ann. Phys. 416, 636, 1935; for spherical inclusions):
    /// the permittivity `e` that solves `f (1 - e)/(1 + 2e) + (1 - f)(ε - e)/(ε + 2e) = 0`,
    /// `ε = (n + ik)²`, i.e. the root of `2e² - b e - ε = 0`, `b = (3f - 1) + (2 - 3f) ε`,
    /// with positive real part.
    #[must_use]
    pub fn with_voids(&self, voids: f64) -> Nk {
        let mut out = Nk {
            n: [0.0; BANDS],
            k: [0.0; BANDS],
        };
        for i in 0..BANDS {
            let index = Complex::new(f64::from(self.n[i]), f64::from(self.k[i]));
            let eps = index * index;
            let b = Complex::real(3.0 * voids - 1.0) + eps * (2.0 - 3.0 * voids);
            let e = (b + (b * b + eps * 8.0).sqrt()) * 0.25;
            let mixed = e.sqrt();
            out.n[i] = mixed.re as f32;
            out.k[i] = mixed.im as f32;
        }
        out
    }

    /// Normal-incidence reflectance `((n - 1)² + k²) / ((n + 1)² + k²)` against air, per band.
    #[must_use]
    pub fn normal_reflectance(&self) -> Bands {
        crate::bsdf::fresnel::conductor(1.0, self.n, self.k)
    }
}

fn built_in_nk(text: &str) -> Nk {
    Nk::from_tsv(text).expect("the shipped table is read by the tests")
}

fn built_in_reflectance(text: &str) -> Bands {
    let [r] =
        tsv::read_columns(text, ["reflectance"]).expect("the shipped table is read by the tests");
    r
}

/// Copper, Johnson & Christy, Phys. Rev. B 6, 4370 (1972): evaporated films, room temperature;
/// the copper of most renderers' tables (refractiveindex.info, CC0).
#[must_use]
pub fn copper_johnson_christy() -> Nk {
    built_in_nk(include_str!(
        "../../data/optics/refractiveindexinfo_Cu_JohnsonChristy1972.tsv"
    ))
}

/// Copper, McPeak et al., ACS Photonics 2, 326 (2015): template-stripped evaporated film, the
/// smoothest measured (refractiveindex.info, CC0). Its normal-incidence red reflectance exceeds
/// the sRGB gamut (red channel 1.05), see [`crate::materials::copper`].
#[must_use]
pub fn copper_mcpeak() -> Nk {
    built_in_nk(include_str!(
        "../../data/optics/refractiveindexinfo_Cu_McPeak2015.tsv"
    ))
}

/// Cuprous oxide Cu₂O (the mineral cuprite), Palik's Handbook of Optical Constants of Solids II
/// (1991), chapter by Ribbing & Roos; 380-780 nm from Karlsson et al., Physica Scripta 25, 826
/// (1982), 50 nm nodes. Its `k` below the band gap (0.10 at 650 nm) is that of a film.
#[must_use]
pub fn cuprite_nk() -> Nk {
    built_in_nk(include_str!(
        "../../data/optics/palik_Cu2O_RibbingRoos_HOCII.tsv"
    ))
}

/// Cupric oxide CuO (the mineral tenorite), polycrystalline; same handbook chapter.
#[must_use]
pub fn tenorite_nk() -> Nk {
    built_in_nk(include_str!(
        "../../data/optics/palik_CuO_RibbingRoos_HOCII.tsv"
    ))
}

/// Reflectance of powdered natural cuprite, 74-250 µm grains (77 vol% cuprite; Butte,
/// Montana): USGS Spectral Library 7 record 3385, Cuprite HS127.3B, Beckman spectrometer
/// (Kokaly et al. 2017, public domain). Near-black and nearly neutral: CIELAB L* 23.
#[must_use]
pub fn cuprite_usgs_hs127_3b() -> Bands {
    built_in_reflectance(include_str!(
        "../../data/optics/usgs_splib07a_Cuprite_HS127.3B_BECKb_AREF.tsv"
    ))
}

/// Reflectance of powdered natural malachite, 74-250 µm grains (Bisbee, Arizona): USGS
/// Spectral Library 7 record 6701, Malachite HS254.3B, Beckman spectrometer (public domain).
#[must_use]
pub fn malachite_usgs_hs254_3b() -> Bands {
    built_in_reflectance(include_str!(
        "../../data/optics/usgs_splib07a_Malachite_HS254.3B_BECKb_AREF.tsv"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected values interpolated by hand from the rows either side (quoted).

    #[test]
    fn copper_johnson_christy_at_550_nm() {
        // Rows 548.6 nm (1.02, 2.577) and 582.1 nm (0.70, 2.704); 550 nm is band 34.
        let cu = copper_johnson_christy();
        let t = 1.4 / 33.5;
        assert!((cu.n[34] - (1.02 - 0.32 * t)).abs() < 1e-5, "{}", cu.n[34]);
        assert!(
            (cu.k[34] - (2.577 + 0.127 * t)).abs() < 1e-5,
            "{}",
            cu.k[34]
        );
    }

    #[test]
    fn copper_mcpeak_at_650_nm_is_the_row() {
        let cu = copper_mcpeak();
        assert!((cu.n[54] - 0.104_232_5).abs() < 1e-6);
        assert!((cu.k[54] - 3.775_694).abs() < 1e-5);
    }

    #[test]
    fn cuprite_nk_between_nodes_and_its_absorption() {
        // 525 nm (band 29) halfway between 500 nm (3.12, 0.35) and 550 nm (3.10, 0.19).
        let c = cuprite_nk();
        assert!((c.n[29] - 3.11).abs() < 1e-5);
        assert!((c.k[29] - 0.27).abs() < 1e-5);
        // K = 2 · 4π · 0.27 / 0.525 µm = 12.925 per µm.
        assert!((c.km_absorption_per_um()[29] - 12.925).abs() < 1e-2);
        let t = tenorite_nk();
        assert!(t.k.iter().all(|&k| k > 0.0));
    }

    #[test]
    fn bruggeman_limits_and_a_hand_checked_mix() {
        let c = cuprite_nk();
        // No voids: the material itself; all voids: vacuum.
        let same = c.with_voids(0.0);
        let vacuum = c.with_voids(1.0);
        for i in 0..BANDS {
            assert!((same.n[i] - c.n[i]).abs() < 1e-5 && (same.k[i] - c.k[i]).abs() < 1e-5);
            assert!((vacuum.n[i] - 1.0).abs() < 1e-6 && vacuum.k[i].abs() < 1e-6);
        }
        // A non-absorbing host of ε = 4 with half voids: 2e² - 2.5 e - 4 = 0 (b = 0.5 + 0.5 · 4),
        // e = (2.5 + sqrt(6.25 + 32)) / 4 = 2.171165, n = 1.473487; and it solves Bruggeman's
        // balance: 0.5 (1 - e)/(1 + 2e) = -0.5 (4 - e)/(4 + 2e) = -0.10962.
        let host = Nk {
            n: [2.0; BANDS],
            k: [0.0; BANDS],
        };
        let mixed = host.with_voids(0.5);
        assert!(
            (mixed.n[0] - 1.473_487).abs() < 1e-5 && mixed.k[0] == 0.0,
            "{}",
            mixed.n[0]
        );
    }

    #[test]
    fn usgs_spectra_at_600_nm() {
        // Rows 599.3 and 601.1 nm; 600 nm is band 44, 0.7/1.8 of the way.
        let t = 0.7_f64 / 1.8;
        let cu2o = cuprite_usgs_hs127_3b();
        let want = 0.039_554_179_f64 + t * (0.039_379_537 - 0.039_554_179);
        assert!((f64::from(cu2o[44]) - want).abs() < 1e-8, "{}", cu2o[44]);
        let mal = malachite_usgs_hs254_3b();
        let want = 0.189_716_35_f64 + t * (0.187_786_91 - 0.189_716_35);
        assert!((f64::from(mal[44]) - want).abs() < 1e-7, "{}", mal[44]);
    }
}
