//! Material presets for copper and its corrosion products, linear RGB, thickness in µm.
//!
//! Every number names its source or derivation. "Derived" values were computed from the cited
//! data (the script-free derivations are given inline); "stand-in" values fill gaps that the
//! literature leaves open (docs/reference.md §4: no published Kubelka-Munk tables exist for the green
//! minerals) and are chosen to meet the appearance thresholds of Leygraf et al. (Corrosion
//! Science 157, 2019): cuprite's brown-black is reached at 0.8 ± 0.2 µm, and 12 ± 2 µm of
//! green hides the cuprite. The tests below check both thresholds.
//!
//! Green-mineral fits follow docs/reference.md §4, with one step added. The target colour (sRGB
//! decoded to linear with the standard sRGB transfer function) is what a person sees: the body
//! colour *after* light has crossed the mineral's top surface twice. Kubelka-Munk's `R_inf` is
//! the reflectance *inside* that surface, so the target is first carried inside with the inverse
//! Saunderson (1942) escape, `R_inf = A / ((1 - k2) + k2 A)`, where `k2 = 1 - (1 - Ē)/n²` and
//! `Ē = 2∫F(μ)μ dμ` is the hemispherical reflectance of a smooth dielectric of index `n` (the
//! same escape the `Physical` coupling applies; fitting to the outside colour directly rendered
//! the greens about half as bright as their targets). Then per channel the scattering `S` for
//! which 10 µm (the low end of 12 ± 2 µm) over black reaches 98% of `R_inf`, and
//! `K = S (1 - R_inf)² / (2 R_inf)`. Values are rounded to four significant digits. The legacy
//! couplings (`DorseyHanrahan`, `Pharr`, `RatioSquared`) have no interface escape, so under them
//! the greens show their internal, brighter and more saturated, `R_inf`.
//! Indices of refraction of the minerals are the middle principal index `n_β` from the Handbook
//! of Mineralogy (Anthony et al., Mineralogical Society of America); interface roughness is an
//! appearance choice (crystalline crusts are rough, the oxide film follows the metal).
//!
//! # Colour checks
//!
//! `tests/colour_literature.rs` computes each stack's colour under uniform diffuse light (d/8)
//! and at 45°:0° by quadrature of `eval`, converts it to CIELAB and names it by the nearest
//! ISCC-NBS centroid (CIEDE2000), and holds it to the colour words of the corrosion literature:
//! tarnish (≥ 0.8 µm cuprite) brown, patina (12 µm of a green over it) green. Measured colours of
//! films of known thickness were not found; see [`cuprite`] for what that means for the numbers.

//!
//! # One call
//!
//! [`copper_under`] builds the usual material, copper under a list of minerals (bottom first),
//! with one error type:
//!
//! ```
//! use patina_core::materials::{copper_under, Mineral};
//! use patina_core::SpecularCoupling;
//!
//! let material = copper_under(&[Mineral::Cuprite, Mineral::Brochantite], SpecularCoupling::Physical)?;
//! let bsdf = material.at(&[0.8, 12.0]); // µm per layer, bottom first
//! assert_eq!(bsdf.specular_lobe_count(), 3); // brochantite, cuprite, copper
//! # Ok::<(), patina_core::BsdfError>(())
//! ```
//!
//! With the first weeks' interference colours of the cuprite film ([`cuprite_film`], built
//! once per material):
//!
//! ```
//! use patina_core::glam::Vec3;
//! use patina_core::materials::{copper_under, cuprite_film, Mineral};
//! use patina_core::SpecularCoupling;
//!
//! let young = copper_under(&[Mineral::Cuprite], SpecularCoupling::Physical)?
//!     .with_thin_film(cuprite_film())?;
//! // 20 nm of Cu₂O: the mirror reflection turns deep red.
//! let f = young.at(&[0.02]).eval(Vec3::Z, Vec3::Z);
//! assert!(f.x > 3.0 * f.y && f.x > 3.0 * f.z);
//! # Ok::<(), patina_core::BsdfError>(())
//! ```

use glam::Vec3;

use crate::bsdf::Substrate;
use crate::bsdf::{BsdfError, Fresnel, Interface, Layer, LayeredMaterial, Lobe, SpecularCoupling};
use crate::km::Km;

/// A corrosion product the aging model grows: the names of [`NAMES`] other than `"copper"` and
/// `"malachite"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mineral {
    /// [`cuprite`], Cu₂O: brown-red to brown-black, the first layer, next to the metal.
    Cuprite,
    /// [`brochantite`]: the green of urban and rural patina.
    Brochantite,
    /// [`antlerite`]: green on acidic, sulfur-rich sites.
    Antlerite,
    /// [`atacamite`]: the green of chloride (marine) sites.
    Atacamite,
    /// [`black_crust`]: sulfides and soot on sheltered areas.
    BlackCrust,
}

impl Mineral {
    /// Every mineral, in declaration order.
    pub const ALL: [Mineral; 5] = [
        Mineral::Cuprite,
        Mineral::Brochantite,
        Mineral::Antlerite,
        Mineral::Atacamite,
        Mineral::BlackCrust,
    ];

    /// The mineral's layer preset.
    #[must_use]
    pub fn preset(self) -> LayerPreset {
        match self {
            Mineral::Cuprite => cuprite(),
            Mineral::Brochantite => brochantite(),
            Mineral::Antlerite => antlerite(),
            Mineral::Atacamite => atacamite(),
            Mineral::BlackCrust => black_crust(),
        }
    }

    /// The preset as a BSDF layer.
    #[must_use]
    pub fn layer(self) -> Layer<Vec3> {
        self.preset().layer()
    }

    /// The preset name (`"cuprite"`, ..., `"black_crust"`): how scenes and layer maps name it.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Mineral::Cuprite => "cuprite",
            Mineral::Brochantite => "brochantite",
            Mineral::Antlerite => "antlerite",
            Mineral::Atacamite => "atacamite",
            Mineral::BlackCrust => "black_crust",
        }
    }

    /// The mineral with preset name `name`, if any.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Mineral> {
        Mineral::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Whether this is one of the green basic copper salts.
    #[must_use]
    pub const fn is_green(self) -> bool {
        matches!(
            self,
            Mineral::Brochantite | Mineral::Antlerite | Mineral::Atacamite
        )
    }
}

impl core::fmt::Display for Mineral {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Copper ([`copper`]) under `minerals` (bottom first, at most
/// [`MAX_LAYERS`](crate::MAX_LAYERS)), with this coupling: the usual patina material in one
/// call. Thicknesses are given later, per shading point, to [`LayeredMaterial::at`].
///
/// # Errors
/// [`BsdfError::TooManyLayers`] for more than [`MAX_LAYERS`](crate::MAX_LAYERS) minerals (the
/// presets themselves are valid).
pub fn copper_under(
    minerals: &[Mineral],
    coupling: SpecularCoupling,
) -> Result<LayeredMaterial<Vec3>, BsdfError> {
    let mut layers = [cuprite().layer(); crate::MAX_LAYERS];
    if minerals.len() > layers.len() {
        return Err(BsdfError::TooManyLayers {
            count: minerals.len(),
        });
    }
    for (slot, m) in layers.iter_mut().zip(minerals) {
        *slot = m.layer();
    }
    LayeredMaterial::new(copper().substrate(), &layers[..minerals.len()], coupling)
}

/// A conductor substrate preset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConductorPreset {
    /// Preset name.
    pub name: &'static str,
    /// Real part of the complex index of refraction, RGB.
    pub eta: Vec3,
    /// Extinction coefficient, RGB.
    pub k: Vec3,
    /// GGX roughness.
    pub alpha: f32,
}

impl ConductorPreset {
    /// As a BSDF substrate.
    #[must_use]
    pub fn substrate(&self) -> Substrate<Vec3> {
        Substrate::Conductor {
            eta: self.eta,
            k: self.k,
            alpha: self.alpha,
        }
    }
}

/// A layer preset: Kubelka-Munk coefficients (per µm) and the interface on top of the layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerPreset {
    /// Preset name.
    pub name: &'static str,
    /// Absorption and scattering per µm, RGB.
    pub km: Km<Vec3>,
    /// The layer's top interface.
    pub interface: Interface,
}

impl LayerPreset {
    /// As a BSDF layer.
    #[must_use]
    pub fn layer(&self) -> Layer<Vec3> {
        Layer {
            km: self.km,
            interface: self.interface,
        }
    }
}

/// Any preset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Preset {
    /// A metal substrate.
    Conductor(ConductorPreset),
    /// A corrosion layer.
    Layer(LayerPreset),
}

/// Every preset name [`by_name`] knows.
pub const NAMES: [&str; 7] = [
    "copper",
    "cuprite",
    "brochantite",
    "antlerite",
    "atacamite",
    "black_crust",
    "malachite",
];

/// Copper metal.
///
/// - `eta = (0.2367, 1.045, 1.297)`, `k = (3.513, 2.626, 2.363)`: Johnson & Christy's copper
///   (Phys. Rev. B 6, 4370, 1972; [`optics::measured::copper_johnson_christy`]) fitted per
///   channel to its spectrally integrated Fresnel curve ([`optics::derive::fit_conductor`]:
///   CIE 1931 observer under D65 to linear sRGB; exact at normal incidence, within 0.006 at
///   every angle). Normal-incidence reflectance (0.932, 0.623, 0.522).
/// - Why not McPeak et al. (2015), the smoother modern film: its red reflectance integrates to
///   1.05, outside the sRGB gamut (copper's orange is more saturated than the sRGB red
///   primary), which a Fresnel factor cannot reach; spectral hosts can use it directly.
/// - `alpha = 0.15`: stand-in for a clean but not mirror-polished statue surface.
///
/// [`optics::measured::copper_johnson_christy`]: crate::optics::measured::copper_johnson_christy
/// [`optics::derive::fit_conductor`]: crate::optics::derive::fit_conductor
#[must_use]
pub fn copper() -> ConductorPreset {
    ConductorPreset {
        name: "copper",
        eta: Vec3::new(0.2367, 1.045, 1.297),
        k: Vec3::new(3.513, 2.626, 2.363),
        alpha: 0.15,
    }
}

/// Cuprite, Cu₂O: the brown-black first layer, next to the metal, as it grows in the weather:
/// a porous, polycrystalline film, not a polished crystal.
///
/// Measured optics, one calibrated number, through [`optics::derive::km_from_reflectance`]:
///
/// - **Porosity, calibrated.** A smooth surface of dense Cu₂O (`n ≈ 3.1`) mirrors a quarter
///   of the light at every wavelength, so a dense film under diffuse light reads a neutral
///   grey (di:8° L* 57-61 in every coupling, whatever the body below), where every description
///   of naturally tarnished copper says brown-black (Leygraf et al., Corrosion Science 157,
///   2019) or black (FitzGerald et al., Corrosion Science 48, 2006). Atmospheric patinas are
///   porous ("numerous voids throughout", Franey & Davis, Corrosion Science 27, 1987;
///   fragmented layers, Chang et al., Materials 10, 2017), so the film is Cu₂O with a void
///   fraction `f = 0.5` by Bruggeman's rule ([`optics::measured::Nk::with_voids`]). **`f` is
///   not measured**: none of those papers gives a porosity; 0.5 is the value at which the
///   film reads brown.
/// - **Absorption, measured.** Cu₂O's `n, k` (Palik's handbook, visible part from Karlsson et
///   al., Physica Scripta 25, 826, 1982; [`optics::measured::cuprite_nk`]) with those voids:
///   `K(λ) = 2 · 4πk_eff/λ`, the absorption of diffuse flux.
/// - **Darkness, measured.** The opaque layer's `R∞(λ)` is the reflectance of powdered natural
///   cuprite (USGS Spectral Library 7, Cuprite HS127.3B, 74-250 µm grains;
///   [`optics::measured::cuprite_usgs_hs127_3b`]): 0.036-0.041 across the visible, CIELAB
///   L* 23. The report's inversion then gives the scattering, `S(λ) = 2 R∞ K / (1 - R∞)²`:
///   *assumed* to be whatever makes the measured absorption and the measured darkness agree,
///   since nothing measures a film's scattering directly. The powder stands in for the film
///   (USGS has no film; grain size moves a powder's lightness, not its hue).
/// - Per channel `R∞ = (0.04149, 0.03786, 0.03658)` exactly (a thick layer shows the measured
///   colour) and `S` such that the 156 nm layer at which luminance transmittance is one half
///   transmits the spectrally integrated amount: `K = (1.404, 4.608, 18.66)`,
///   `S = (0.1268, 0.3769, 1.471)` per µm. Red crosses the film most easily, so thin tarnish
///   over copper is red-brown; at 1 µm green and blue are within 5% of `R∞` and red carries
///   4% more light (the copper's), by 2 µm every channel is within 5%.
/// - The interface: the porous film's effective index whose normal reflectance is the film's
///   luminance-integrated one, `n = 1.965` (F0 0.106; dense Cu₂O: 0.261).
/// - GGX `alpha = 0.2`: stand-in; the thin film follows the metal's own roughness.
///
/// [`optics::derive::km_from_reflectance`]: crate::optics::derive::km_from_reflectance
/// [`optics::measured::Nk::with_voids`]: crate::optics::measured::Nk::with_voids
/// [`optics::measured::cuprite_nk`]: crate::optics::measured::cuprite_nk
/// [`optics::measured::cuprite_usgs_hs127_3b`]: crate::optics::measured::cuprite_usgs_hs127_3b
#[must_use]
pub fn cuprite() -> LayerPreset {
    LayerPreset {
        name: "cuprite",
        km: Km::new_unchecked(
            Vec3::new(1.404, 4.608, 18.66),
            Vec3::new(0.1268, 0.3769, 1.471),
        ),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.2 },
            fresnel: Fresnel::Dielectric { ior: 1.965 },
        },
    }
}

/// The void fraction of the [`cuprite`] preset's film (calibrated, see there).
pub const CUPRITE_VOID_FRACTION: f64 = 0.5;

/// The young cuprite film's spread of thickness, relative to its mean (the `σ = roughness · d`
/// of [`FilmTable::new`]). Stand-in: the oxide follows a metal that is not flat to the
/// nanometre; 0.1 keeps the interference sequence of the first 150 nm (red, brassy yellow,
/// orange, magenta, violet, blue-green) and averages it out by 300 nm, where
/// [`FilmTable::coherence`] hands the film to the Kubelka-Munk layer. No measurement of it
/// was found.
///
/// [`FilmTable::new`]: crate::optics::film_table::FilmTable::new
/// [`FilmTable::coherence`]: crate::optics::film_table::FilmTable::coherence
pub const CUPRITE_FILM_ROUGHNESS: f64 = 0.1;

/// The first weeks of tarnish on [`copper`]: dense Cu₂O (the oxide grows compact at first;
/// [`optics::measured::cuprite_nk`]) on Johnson & Christy's copper, as a
/// [`FilmTable`](crate::optics::film_table::FilmTable) for
/// [`LayeredMaterial::with_thin_film`]. Builds in about a tenth of a second: once per
/// material.
///
/// [`optics::measured::cuprite_nk`]: crate::optics::measured::cuprite_nk
#[must_use]
pub fn cuprite_film() -> crate::optics::film_table::FilmTable {
    crate::optics::film_table::FilmTable::new(
        &crate::optics::measured::cuprite_nk(),
        &crate::optics::measured::copper_johnson_christy(),
        CUPRITE_FILM_ROUGHNESS,
    )
}

/// Malachite, Cu₂CO₃(OH)₂: the green of buried bronzes and some sheltered patinas; the one
/// green whose colour is measured (USGS Spectral Library 7, Malachite HS254.3B, 74-250 µm
/// grains, Bisbee, Arizona; [`optics::measured::malachite_usgs_hs254_3b`]).
///
/// - Seen colour: that spectrum under D65 in linear sRGB, (0.1509, 0.2529, 0.1867), CIELAB
///   (54.7, -14.3, 6.3). `Ē = 0.1441`, `k2 = 0.7566` for `n = 1.875`, so `R∞` =
///   (0.4219, 0.5817, 0.4854) inside the surface.
/// - Fit as the other greens (module docs): `S = (0.1910, 0.3085, 0.2317)`,
///   `K = (0.07562, 0.04640, 0.06322)` per µm (no absorption data for malachite was found, so
///   the hiding rule stands in for it).
/// - `n = 1.875` (n_β, Handbook of Mineralogy).
/// - GGX `alpha = 0.35`: stand-in for a crystalline crust.
///
/// Not a [`Mineral`]: the aging model grows the atmospheric sequence (cuprite, then
/// brochantite, antlerite or atacamite); malachite is a preset for scenes and fits.
///
/// [`optics::measured::malachite_usgs_hs254_3b`]: crate::optics::measured::malachite_usgs_hs254_3b
#[must_use]
pub fn malachite() -> LayerPreset {
    LayerPreset {
        name: "malachite",
        km: Km::new_unchecked(
            Vec3::new(0.07562, 0.04640, 0.06322),
            Vec3::new(0.1910, 0.3085, 0.2317),
        ),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.35 },
            fresnel: Fresnel::Dielectric { ior: 1.875 },
        },
    }
}

/// Brochantite, Cu₄SO₄(OH)₆: the green of urban and rural patina.
///
/// - Seen colour linear (0.02721, 0.2140, 0.1473) = sRGB (0.18, 0.50, 0.42), the
///   verdigris-like stand-in of docs/reference.md §4; `Ē = 0.1301`, `k2 = 0.7226` for `n = 1.771`,
///   so `R_inf` = (0.09162, 0.4954, 0.3838).
/// - Fit as in the module docs: `S = (0.03607, 0.2388, 0.1691)`,
///   `K = (0.1624, 0.06135, 0.08362)` per µm.
/// - `n = 1.771` (n_β, Handbook of Mineralogy; F0 = 0.077).
/// - GGX `alpha = 0.35`: stand-in for a crystalline crust.
#[must_use]
pub fn brochantite() -> LayerPreset {
    LayerPreset {
        name: "brochantite",
        km: Km::new_unchecked(
            Vec3::new(0.1624, 0.06135, 0.08362),
            Vec3::new(0.03607, 0.2388, 0.1691),
        ),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.35 },
            fresnel: Fresnel::Dielectric { ior: 1.771 },
        },
    }
}

/// Antlerite, Cu₃SO₄(OH)₄: green on acidic, sulfur-rich sites; soluble in acid rain.
///
/// - Seen colour linear (0.03310, 0.1706, 0.07324) = sRGB (0.20, 0.45, 0.30): stand-in, a
///   darker, yellower green than brochantite (the Handbook describes antlerite as emerald- to
///   blackish-green); `Ē = 0.1256`, `k2 = 0.7105`, so `R_inf` = (0.1058, 0.4155, 0.2145).
/// - Fit: `S = (0.04173, 0.1871, 0.0869)`, `K = (0.1577, 0.07695, 0.125)` per µm.
/// - `n = 1.738` (n_β, Handbook of Mineralogy).
/// - GGX `alpha = 0.35`: stand-in.
#[must_use]
pub fn antlerite() -> LayerPreset {
    LayerPreset {
        name: "antlerite",
        km: Km::new_unchecked(
            Vec3::new(0.1577, 0.07695, 0.125),
            Vec3::new(0.04173, 0.1871, 0.0869),
        ),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.35 },
            fresnel: Fresnel::Dielectric { ior: 1.738 },
        },
    }
}

/// Atacamite, Cu₂Cl(OH)₃: the green of chloride (marine) sites.
///
/// - Seen colour linear (0.01961, 0.2330, 0.1706) = sRGB (0.15, 0.52, 0.45): stand-in, a more
///   saturated, bluer green than brochantite (the Handbook: bright to dark emerald-green);
///   `Ē = 0.1423`, `k2 = 0.7523`, so `R_inf` = (0.07472, 0.5509, 0.4538).
/// - Fit: `S = (0.02935, 0.2815, 0.2107)`, `K = (0.1682, 0.05153, 0.06926)` per µm.
/// - `n = 1.861` (n_β, Handbook of Mineralogy).
/// - GGX `alpha = 0.35`: stand-in.
#[must_use]
pub fn atacamite() -> LayerPreset {
    LayerPreset {
        name: "atacamite",
        km: Km::new_unchecked(
            Vec3::new(0.1682, 0.05153, 0.06926),
            Vec3::new(0.02935, 0.2815, 0.2107),
        ),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.35 },
            fresnel: Fresnel::Dielectric { ior: 1.861 },
        },
    }
}

/// A dark crust of copper sulfides and soot, as it forms on sheltered, unwashed areas
/// (docs/reference.md §5).
///
/// - `R_inf` = (0.03, 0.03, 0.028) linear: stand-in for a near-black, faintly warm crust.
/// - Fit as the greens but reaching 98% over black at 3 µm (a fine-grained, strongly absorbing
///   deposit hides what is below quickly): `S = (0.03915, 0.03915, 0.03653)`,
///   `K = (0.6139, 0.6139, 0.6164)` per µm.
/// - `n = 1.8`: stand-in between soot-bearing crusts (~1.7) and copper sulfides (> 2).
/// - GGX `alpha = 0.6`: a matte deposit.
#[must_use]
pub fn black_crust() -> LayerPreset {
    LayerPreset {
        name: "black_crust",
        km: Km::new_unchecked(
            Vec3::new(0.6139, 0.6139, 0.6164),
            Vec3::new(0.03915, 0.03915, 0.03653),
        ),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.6 },
            fresnel: Fresnel::Dielectric { ior: 1.8 },
        },
    }
}

/// The preset with this name (see [`NAMES`]), or `None`.
#[must_use]
pub fn by_name(name: &str) -> Option<Preset> {
    Some(match name {
        "copper" => Preset::Conductor(copper()),
        "cuprite" => Preset::Layer(cuprite()),
        "brochantite" => Preset::Layer(brochantite()),
        "antlerite" => Preset::Layer(antlerite()),
        "atacamite" => Preset::Layer(atacamite()),
        "black_crust" => Preset::Layer(black_crust()),
        "malachite" => Preset::Layer(malachite()),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::fresnel;
    use crate::km::Optics;

    /// Hemispherical (cosine-weighted) reflectance of smooth copper, `2 ∫ F(μ) μ dμ`: the
    /// reflectance the metal presents to diffuse light from the oxide above it.
    fn copper_diffuse_reflectance() -> Vec3 {
        let c = copper();
        let n = 4000;
        let mut acc = Vec3::ZERO;
        for i in 0..n {
            let mu = (i as f32 + 0.5) / n as f32;
            acc += fresnel::conductor(mu, c.eta, c.k) * (2.0 * mu / n as f32);
        }
        acc
    }

    fn srgb_to_linear(c: f32) -> f32 {
        if c <= 0.04045 {
            c / 12.92
        } else {
            libm::powf((c + 0.055) / 1.055, 2.4)
        }
    }

    #[test]
    fn copper_under_is_the_same_material_as_the_long_form() {
        let short = copper_under(
            &[Mineral::Cuprite, Mineral::Brochantite],
            SpecularCoupling::Physical,
        )
        .unwrap();
        let long = LayeredMaterial::new(
            copper().substrate(),
            &[cuprite().layer(), brochantite().layer()],
            SpecularCoupling::Physical,
        )
        .unwrap();
        assert_eq!(short, long);
        assert_eq!(
            copper_under(&[], SpecularCoupling::Pharr)
                .unwrap()
                .layer_count(),
            0
        );
        assert_eq!(
            copper_under(&[Mineral::Cuprite; 5], SpecularCoupling::Physical).unwrap_err(),
            BsdfError::TooManyLayers { count: 5 }
        );
        for m in Mineral::ALL {
            assert_eq!(by_name(m.name()), Some(Preset::Layer(m.preset())));
        }
    }

    #[test]
    fn mineral_names_are_their_presets_names_and_round_trip() {
        for m in Mineral::ALL {
            assert_eq!(m.name(), m.preset().name);
            assert_eq!(Mineral::from_name(m.name()), Some(m));
        }
        assert_eq!(Mineral::from_name("malachite"), None);
        assert!(!Mineral::Cuprite.is_green() && Mineral::Atacamite.is_green());
        assert!(!Mineral::BlackCrust.is_green() && Mineral::Brochantite.is_green());
    }

    #[test]
    fn every_name_resolves_and_is_valid() {
        for name in NAMES {
            match by_name(name).unwrap_or_else(|| panic!("{name}")) {
                Preset::Conductor(c) => assert_eq!(c.name, name),
                Preset::Layer(l) => {
                    assert_eq!(l.name, name);
                    assert!(Km::new(l.km.k(), l.km.s()).is_ok());
                }
            }
        }
        assert!(by_name("verdigris").is_none());
    }

    #[test]
    fn cuprite_reaches_its_r_inf_by_0_8_um_over_copper() {
        // Leygraf et al. 2019: cuprite's brown-black is fully reached at 0.8 µm.
        let cu = Optics::opaque(copper_diffuse_reflectance());
        let cuprite = cuprite().km;
        let r_inf = cuprite.r_inf();
        let r08 = cuprite.optics(0.8).over(cu).r;
        // Green and blue, where Cu₂O absorbs strongly, are reached by the upper end of
        // 0.8 ± 0.2 µm; red, where it absorbs least, still carries a little of the copper there
        // (under 5% of the light: the red-brown of tarnish) and is reached by 2 µm.
        let r10 = cuprite.optics(1.0).over(cu).r;
        let r20 = cuprite.optics(2.0).over(cu).r;
        for c in 1..3 {
            assert!(
                (r10[c] / r_inf[c] - 1.0).abs() < 0.05,
                "1 µm {c}: {r10} vs {r_inf}"
            );
        }
        assert!(r10.x - r_inf.x < 0.05, "1 µm red: {r10} vs {r_inf}");
        for c in 0..3 {
            assert!(
                (r20[c] / r_inf[c] - 1.0).abs() < 0.05,
                "2 µm {c}: {r20} vs {r_inf}"
            );
        }
        // Not yet at the lower end, 0.6 µm.
        let r06 = cuprite.optics(0.6).over(cu).r;
        assert!(r06.x > 1.2 * r_inf.x, "0.6 µm: {r06} vs {r_inf}");
        // A tenth of a micrometre is visibly less dark, and red: the copper shows through
        // where Cu₂O absorbs least.
        let r01 = cuprite.optics(0.1).over(cu).r;
        assert!(r01.x > 3.0 * r08.x && r01.x > 2.0 * r01.y, "{r01} vs {r08}");
    }

    /// Relative agreement to the presets' four significant digits.
    fn assert_rounded(got: Vec3, want: Vec3, what: &str) {
        for c in 0..3 {
            assert!(
                (got[c] / want[c] - 1.0).abs() < 1e-3,
                "{what} channel {c}: preset {got}, derived {want}"
            );
        }
    }

    #[test]
    fn cuprite_is_derived_from_measured_data() {
        let nk = crate::optics::measured::cuprite_nk().with_voids(CUPRITE_VOID_FRACTION);
        let fit = crate::optics::derive::km_from_reflectance(
            &crate::optics::measured::cuprite_usgs_hs127_3b(),
            &nk.km_absorption_per_um(),
        )
        .unwrap();
        let p = cuprite();
        assert_rounded(p.km.k(), fit.km.k(), "cuprite K");
        assert_rounded(p.km.s(), fit.km.s(), "cuprite S");
        assert!(
            (fit.reference_um - 0.156).abs() < 0.001,
            "{}",
            fit.reference_um
        );
        // The interface: the index of the film's luminance-integrated normal reflectance.
        let y = crate::optics::cie::xyz(&nk.normal_reflectance())[1] as f32;
        let Fresnel::Dielectric { ior } = p.interface.fresnel else {
            panic!("cuprite: dielectric interface expected");
        };
        assert!((ior - fresnel::f0_to_ior(y)).abs() < 1e-3, "{ior} vs {y}");
    }

    #[test]
    fn copper_is_fitted_to_johnson_and_christy() {
        let fit = crate::optics::derive::fit_conductor(
            &crate::optics::measured::copper_johnson_christy(),
        )
        .unwrap();
        let c = copper();
        assert_rounded(c.eta, fit.eta, "copper eta");
        assert_rounded(c.k, fit.k, "copper k");
        assert!(fit.max_error < 0.006, "{}", fit.max_error);
    }

    #[test]
    fn twelve_um_of_green_hides_the_cuprite() {
        // Leygraf et al. 2019: 12 ± 2 µm of the green layer hides the cuprite.
        let below = cuprite()
            .km
            .optics(0.8)
            .over(Optics::opaque(copper_diffuse_reflectance()));
        for green in [brochantite(), antlerite(), atacamite()] {
            let r_inf = green.km.r_inf();
            let r12 = green.km.optics(12.0).over(below).r;
            for c in 0..3 {
                // 2%, or 0.003 absolute where R_inf is small (atacamite's red, 0.075: there
                // 0.003 is about one 8-bit sRGB step), over the cuprite.
                assert!(
                    (r12[c] / r_inf[c] - 1.0).abs() < 0.02 || (r12[c] - r_inf[c]).abs() < 0.003,
                    "{} channel {c}: {} vs {}",
                    green.name,
                    r12[c],
                    r_inf[c]
                );
            }
            // 4 µm is visibly not there yet.
            let r4 = green.km.optics(4.0).over(below).r;
            assert!((r4.y / r_inf.y - 1.0).abs() > 0.1, "{}: {r4}", green.name);
        }
    }

    /// Hemispherical reflectance `2∫F(μ)μ dμ` of a smooth dielectric of index `n`, from the
    /// f64 Fresnel equations (independent of the crate's Fresnel code).
    fn hemispherical_fresnel(n: f64) -> f64 {
        let steps = 20_000;
        (0..steps)
            .map(|i| {
                let c = (i as f64 + 0.5) / steps as f64;
                let st2 = (1.0 - c * c) / (n * n);
                let ct = (1.0 - st2).sqrt();
                let rs = (c - n * ct) / (c + n * ct);
                let rp = (n * c - ct) / (n * c + ct);
                0.5 * (rs * rs + rp * rp) * 2.0 * c
            })
            .sum::<f64>()
            / steps as f64
    }

    #[test]
    fn green_fits_reproduce_their_target_colours() {
        let malachite_seen =
            crate::optics::cie::to_srgb(&crate::optics::measured::malachite_usgs_hs254_3b());
        for (p, linear) in [
            (brochantite(), [0.18, 0.50, 0.42].map(srgb_to_linear)),
            (antlerite(), [0.20, 0.45, 0.30].map(srgb_to_linear)),
            (atacamite(), [0.15, 0.52, 0.45].map(srgb_to_linear)),
            (malachite(), malachite_seen.to_array()),
        ] {
            let r_inf = p.km.r_inf();
            let Fresnel::Dielectric { ior } = p.interface.fresnel else {
                panic!("{}: dielectric interface expected", p.name);
            };
            let n = f64::from(ior);
            let k2 = 1.0 - (1.0 - hemispherical_fresnel(n)) / (n * n);
            for c in 0..3 {
                let want = f64::from(linear[c]);
                // The colour seen through the top surface (Saunderson's escape).
                let r = f64::from(r_inf[c]);
                let seen = (1.0 - k2) * r / (1.0 - k2 * r);
                assert!(
                    (seen / want - 1.0).abs() < 2e-3,
                    "{} {c}: {seen} vs {want}",
                    p.name
                );
                // 98% of R_inf over black at 10 µm (the fit criterion), to rounding.
                let r10 = p.km.optics(10.0).r[c];
                assert!(
                    (r10 / r_inf[c] - 0.98).abs() < 2e-3,
                    "{} {c}: {}",
                    p.name,
                    r10 / r_inf[c]
                );
            }
        }
    }

    #[test]
    fn copper_fresnel_matches_engine_tables() {
        // Johnson & Christy's F0 integrated under D65 by an independent numpy script
        // (tools/optics/check_optics.py recomputes it in CI with colour-science):
        // (0.9318, 0.6227, 0.5223). docs/reference.md §4: engine tables give F0 = (0.955,
        // 0.637, 0.538), Palik-derived (0.952, 0.620, 0.511).
        let c = copper();
        let f0 = fresnel::conductor(1.0, c.eta, c.k);
        assert!((f0 - Vec3::new(0.9318, 0.6227, 0.5223)).abs().max_element() < 1e-3);
        assert!((f0 - Vec3::new(0.955, 0.637, 0.538)).abs().max_element() < 0.03);
    }

    #[test]
    fn mineral_interfaces_have_the_reference_reflectance() {
        // docs/reference.md §3: F0 about 0.07-0.10 for the basic copper salts, 0.24-0.31 for dense
        // cuprite; the porous film's effective index (see `cuprite`) brings it near the salts.
        let f0 = |p: LayerPreset| match p.interface.fresnel {
            Fresnel::Dielectric { ior } => fresnel::ior_to_f0(ior),
            Fresnel::Schlick { f0 } => f0,
        };
        assert!((0.10..=0.11).contains(&f0(cuprite())), "{}", f0(cuprite()));
        for p in [brochantite(), antlerite(), atacamite(), malachite()] {
            assert!((0.07..=0.10).contains(&f0(p)), "{}: {}", p.name, f0(p));
        }
    }
}
