//! The measured data the presets are derived from, read from the files in
//! `patina-core/data/optics/` (each file's header gives its exact source, commit and licence;
//! `data/optics/README.md` lists them).
//!
//! Every function parses its embedded table on each call (a few microseconds): call it once
//! per material, not per shading point.

use super::{tsv, Bands};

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
