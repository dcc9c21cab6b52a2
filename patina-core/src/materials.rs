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

use glam::Vec3;

use crate::bsdf::Substrate;
use crate::bsdf::{BsdfError, Fresnel, Interface, Layer, LayeredMaterial, Lobe, SpecularCoupling};
use crate::km::Km;

/// A corrosion product with a layer preset: the names of [`NAMES`] other than `"copper"`.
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
pub const NAMES: [&str; 6] = [
    "copper",
    "cuprite",
    "brochantite",
    "antlerite",
    "atacamite",
    "black_crust",
];

/// Copper metal.
///
/// - `eta = (0.2004, 0.9240, 1.1022)`, `k = (3.9129, 2.4528, 2.1422)`: Palik's copper data
///   integrated to RGB, as tabulated by the Tungsten renderer (docs/reference.md §4); normal-incidence
///   reflectance (0.952, 0.620, 0.511).
/// - `alpha = 0.15`: stand-in for a clean but not mirror-polished statue surface.
#[must_use]
pub fn copper() -> ConductorPreset {
    ConductorPreset {
        name: "copper",
        eta: Vec3::new(0.2004, 0.9240, 1.1022),
        k: Vec3::new(3.9129, 2.4528, 2.1422),
        alpha: 0.15,
    }
}

/// Cuprite, Cu₂O: the brown-red to brown-black first layer, next to the metal, as it grows in
/// the weather: a porous, polycrystalline film, not a polished crystal.
///
/// Dense Cu₂O has `n + ik = (3.549 + 0.113i, 2.952 + 0.195i, 2.737 + 0.600i)` at 650/550/450 nm
/// (Palik's data integrated to RGB, as tabulated by the Tungsten renderer). A smooth interface of
/// that index reflects a quarter of all light, the same at every wavelength: under diffuse light
/// 0.8 µm of it over copper came out a neutral grey, `(0.235, 0.233, 0.232)` linear (CIELAB
/// L* 55, a* 0, b* 0), where every description of naturally tarnished copper says brown-black
/// (Leygraf et al., Corrosion Science 157, 2019) or black (FitzGerald et al., Corrosion Science 48,
/// 2006). Cross-sections of atmospheric patinas show a layered structure "with numerous voids
/// throughout" (Franey & Davis, Corrosion Science 27, 1987) and fragmented cuprite and brochantite
/// layers (Chang et al., Materials 10, 2017), so the film is modelled as Cu₂O with voids, mixed
/// by Bruggeman's effective-medium rule, `f (1 - ε) / (1 + 2ε) + (1 - f) (ε_Cu₂O - ε) / (ε_Cu₂O +
/// 2ε) = 0`, with void fraction `f = 0.5`. **`f` is calibrated, not measured**: none of those
/// papers gives a porosity; 0.5 is the value at which the film's colour under diffuse light
/// reads brown (see `tests/colour_literature.rs`), and both the index and the absorption below
/// follow from it, so there is one free number, not two.
///
/// - Effective index: `n + ik = (2.175 + 0.0512i, 1.905 + 0.0880i, 1.808 + 0.2706i)`; the
///   interface uses the green value, `n = 1.905` (F0 = 0.097, against 0.244 for dense Cu₂O).
/// - `K = (1.98, 4.02, 15.1)` per µm: `K ≈ 2α`, `α = 4πk/λ` of the effective medium at
///   650/550/450 nm = (0.990, 2.01, 7.56) per µm (docs/reference.md §4 derives the dense
///   values, `K = (4.4, 8.9, 34)`, the same way).
/// - `S = 2` per µm: stand-in (S comes from grains and voids and is not fixed by the index; 0.5
///   was used for a compact oxide). It is the smallest round value for which already 0.6 µm
///   over copper, the low end of Leygraf's 0.8 ± 0.2 µm for the full brown-black, is within
///   about 5% of `R_inf` (5.0% in red; 0.8 µm: 1.2%); smaller S would be darker (S = 1.5:
///   45°:0° L* 34 instead of 36) but leave copper showing through at 0.6 µm (9% in red).
/// - GGX `alpha = 0.2`: stand-in; the thin film follows the metal's own roughness.
///
/// A caveat on the red channel: ellipsometric absorption of cuprite at the red end of the
/// spectrum is "inconsistent with the observed transparency of the crystals" (Roberts & Rastall,
/// Mineralogical Magazine 42, 1978, who ascribe it to a thin CuO surface film), and averaging `k`
/// over the red band, across Cu₂O's absorption edge near 600 nm, overstates the band's absorption
/// too; no visible-range Cu₂O table could be retrieved to redo the integration, so `K` keeps the
/// Tungsten values' ratio and the film may be less red than real tarnish.
///
/// Measured colours (CIELAB or reflectance spectra) of tarnish films of known thickness were not
/// found in the literature searched; the colour tests therefore hold the presets to the colour
/// *names* those papers use, placed in CIELAB by the ISCC-NBS colour-name centroids.
#[must_use]
pub fn cuprite() -> LayerPreset {
    LayerPreset {
        name: "cuprite",
        km: Km::new_unchecked(Vec3::new(1.98, 4.02, 15.1), Vec3::splat(2.0)),
        interface: Interface {
            lobe: Lobe::Ggx { alpha: 0.2 },
            fresnel: Fresnel::Dielectric { ior: 1.905 },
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
        // Already at 0.6 µm, the low end of 0.8 ± 0.2 µm (what fixes the preset's S).
        let r06 = cuprite.optics(0.6).over(cu).r;
        for c in 0..3 {
            assert!((r06[c] / r_inf[c] - 1.0).abs() < 0.055, "0.6 µm {c}: {r06}");
            assert!(
                (r08[c] / r_inf[c] - 1.0).abs() < 0.05,
                "channel {c}: {} vs {}",
                r08[c],
                r_inf[c]
            );
        }
        // A tenth of a micrometre is visibly less dark: the copper still shows through.
        let r01 = cuprite.optics(0.1).over(cu).r;
        assert!(r01.x > 2.0 * r08.x && r01.y > 1.5 * r08.y, "{r01} vs {r08}");
        // ... and what leaves through the top surface (Saunderson's escape, k2 from the f64
        // Fresnel equations) is dark and warm: red above green above blue.
        let Fresnel::Dielectric { ior } = super::cuprite().interface.fresnel else {
            panic!("cuprite: dielectric interface expected");
        };
        let n = f64::from(ior);
        let k2 = 1.0 - (1.0 - hemispherical_fresnel(n)) / (n * n);
        let seen = r08.to_array().map(|r| {
            let r = f64::from(r);
            (1.0 - k2) * r / (1.0 - k2 * r)
        });
        // (How dark, and which colour name it reads as, is tests/colour_literature.rs's part.)
        assert!(
            seen[0] < 0.1 && seen[0] > 1.5 * seen[1] && seen[1] > 1.5 * seen[2],
            "{seen:?}"
        );
    }

    /// Bruggeman's effective permittivity of a two-phase mix: void fraction `f` in a host of
    /// permittivity `eps` (complex, as `(re, im)`), the root of
    /// `f (1 - e) / (1 + 2e) + (1 - f) (eps - e) / (eps + 2e) = 0` with positive real part.
    fn bruggeman(eps: (f64, f64), f: f64) -> (f64, f64) {
        // 2e² - b e - eps = 0, b = (3f - 1) + (2 - 3f) eps.
        let b = (
            3.0 * f - 1.0 + (2.0 - 3.0 * f) * eps.0,
            (2.0 - 3.0 * f) * eps.1,
        );
        let disc = (
            b.0 * b.0 - b.1 * b.1 + 8.0 * eps.0,
            2.0 * b.0 * b.1 + 8.0 * eps.1,
        );
        let sq = csqrt(disc);
        ((b.0 + sq.0) / 4.0, (b.1 + sq.1) / 4.0)
    }

    fn csqrt(z: (f64, f64)) -> (f64, f64) {
        let m = (z.0 * z.0 + z.1 * z.1).sqrt();
        let re = ((m + z.0) / 2.0).sqrt();
        let im = ((m - z.0) / 2.0).sqrt().copysign(z.1);
        (re, im)
    }

    #[test]
    fn cuprite_is_dense_cu2o_with_half_voids_by_bruggeman() {
        // Dense Cu₂O (Palik via Tungsten) at 650/550/450 nm, mixed with 50% voids.
        let dense = [(3.549, 0.113), (2.952, 0.195), (2.737, 0.600)];
        let lambda = [0.65, 0.55, 0.45];
        let p = cuprite();
        for c in 0..3 {
            let (n, k) = dense[c];
            let e = bruggeman((n * n - k * k, 2.0 * n * k), 0.5);
            let (n_eff, k_eff) = csqrt(e);
            // K = 2α = 2 · 4πk/λ for diffuse flux, to the preset's rounding.
            let want_k = 2.0 * 4.0 * core::f64::consts::PI * k_eff / lambda[c];
            let got = f64::from(p.km.k()[c]);
            assert!(
                (got / want_k - 1.0).abs() < 5e-3,
                "K {c}: {got} vs {want_k}"
            );
            if c == 1 {
                let Fresnel::Dielectric { ior } = p.interface.fresnel else {
                    panic!("dielectric expected");
                };
                assert!((f64::from(ior) - n_eff).abs() < 1e-3, "{ior} vs {n_eff}");
            }
        }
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
                // 0.003 is about one 8-bit sRGB step), over the porous cuprite's brown.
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
        for (p, srgb) in [
            (brochantite(), [0.18, 0.50, 0.42]),
            (antlerite(), [0.20, 0.45, 0.30]),
            (atacamite(), [0.15, 0.52, 0.45]),
        ] {
            let r_inf = p.km.r_inf();
            let Fresnel::Dielectric { ior } = p.interface.fresnel else {
                panic!("{}: dielectric interface expected", p.name);
            };
            let n = f64::from(ior);
            let k2 = 1.0 - (1.0 - hemispherical_fresnel(n)) / (n * n);
            for c in 0..3 {
                let want = f64::from(srgb_to_linear(srgb[c]));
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
        // docs/reference.md §4: engine tables give F0 = (0.955, 0.637, 0.538); Palik-derived 0.952/0.620/0.511.
        let c = copper();
        let f0 = fresnel::conductor(1.0, c.eta, c.k);
        assert!((f0 - Vec3::new(0.952, 0.620, 0.511)).abs().max_element() < 2e-3);
        assert!((f0 - Vec3::new(0.955, 0.637, 0.538)).abs().max_element() < 0.03);
    }

    #[test]
    fn mineral_interfaces_have_the_reference_reflectance() {
        // docs/reference.md §3: F0 about 0.07-0.10 for the basic copper salts, 0.24-0.31 for dense
        // cuprite; the porous film's effective index (see `cuprite`) brings it to the salts' range.
        let f0 = |p: LayerPreset| match p.interface.fresnel {
            Fresnel::Dielectric { ior } => fresnel::ior_to_f0(ior),
            Fresnel::Schlick { f0 } => f0,
        };
        assert!((0.09..=0.10).contains(&f0(cuprite())), "{}", f0(cuprite()));
        for p in [brochantite(), antlerite(), atacamite()] {
            assert!((0.07..=0.10).contains(&f0(p)), "{}: {}", p.name, f0(p));
        }
    }
}
