//! The presets' colours under diffuse light, held to what the literature says tarnished and
//! patinated copper look like.
//!
//! # What the literature gives
//!
//! - Leygraf, Chang, Herting & Odnevall Wallinder, "The origin and evolution of copper patina
//!   colour", Corrosion Science 157 (2019) 337-346, abstract: naturally exposed copper turns
//!   **brown-black**, "fully attained at thickness 0.8 ± 0.2 µm" of cuprite; the characteristic
//!   **green-blue** needs an outer Cu(II) layer of 12 ± 2 µm "to fully cover the inner cuprite
//!   layer"; no significant influence of the environment on the colour.
//! - FitzGerald, Nairn, Skennerton & Atrens, "Atmospheric corrosion of copper and the colour,
//!   structure and composition of natural patinas on copper", Corrosion Science 48 (2006)
//!   2480-2509, abstract: "thin patinas containing predominantly cuprite were **black**"; thick
//!   ones with little iron green (brochantite outer layer).
//!
//! - USGS Spectral Library 7 (Kokaly et al. 2017): measured reflectance of powdered cuprite
//!   (HS127.3B, CIELAB L* 23, nearly neutral) and malachite (HS254.3B), which the cuprite and
//!   malachite presets are derived from (`patina_core::optics`); the tests below hold the thick
//!   layers to those measured colours.
//!
//! None gives a measured colour of a *film* of known thickness, and none was found elsewhere
//! in the sources searched (conservation-science and
//! corrosion papers on copper roofs and bronzes; refractiveindex.info's Cu₂O entry, Querry 1985,
//! covers only 2.5-56 µm). So the tests hold the presets to those colour *names*, placed in
//! CIELAB by the ISCC-NBS colour-name system: the 267 centroid colours of Kelly & Judd, "Color:
//! Universal Language and Dictionary of Names" (NBS Special Publication 440, 1976), in sRGB as
//! tabulated by A. Jaffer (people.csail.mit.edu/jaffer/Color/Dictionaries, "nbs-iscc").
//!
//! # Tolerance
//!
//! A colour "reads" as the ISCC-NBS name whose centroid is nearest in CIEDE2000; the hue noun of
//! that name (its last word: brown, black, green, gray, ...) must be the one the papers use.
//! Each centroid's nearest neighbour lies 0.5-10 ΔE00 away, median 5.4 (computed below), so
//! this is a tolerance of one named colour region, a few ΔE00 across, not a measurement match;
//! it is the finest the published descriptions support.
//!
//! # How the colour is computed (independently of the library's albedo tables)
//!
//! Uniform white incident radiance over the hemisphere, seen at 8° from the normal (the d/8
//! geometry of integrating-sphere instruments, specular included): the reflectance is
//! `∫ f(wo, wi) cos θi dωi`, a 400 x 400 midpoint quadrature of `eval` on the cosine-weighted
//! square (exact to 1e-4 for a white Lambertian, tested). And 45°:0° (a CIE 15 standard geometry,
//! which keeps the mirror direction out of view): `π f(normal, 45°)`. Linear RGB is linear sRGB
//! (Rec. 709 primaries, D65); to CIE XYZ with the IEC 61966-2-1 matrix, to CIELAB (CIE 15) with
//! the D65 white, and CIEDE2000 after Sharma, Wu & Dalal (Color Res. Appl. 30, 2005), all coded
//! here.

use glam::Vec3;
use patina_core::bsdf::{Fresnel, Layer, LayeredMaterial, Substrate};
use patina_core::km::Km;
use patina_core::materials::{self, copper_under, Mineral};
use patina_core::SpecularCoupling;
use std::f64::consts::PI;

const COUPLINGS: [SpecularCoupling; 4] = [
    SpecularCoupling::DorseyHanrahan,
    SpecularCoupling::Pharr,
    SpecularCoupling::RatioSquared,
    SpecularCoupling::Physical,
];

/// ISCC-NBS centroid colours (sRGB, 8 bit) and names, Kelly & Judd 1976 via Jaffer's table.
const ISCC_NBS: [(u32, &str); 267] = [
    (0xffb5ba, "vivid pink"),
    (0xea9399, "strong pink"),
    (0xe4717a, "deep pink"),
    (0xf9ccca, "light pink"),
    (0xdea5a4, "moderate pink"),
    (0xc08081, "dark pink"),
    (0xead8d7, "pale pink"),
    (0xc4aead, "grayish pink"),
    (0xeae3e1, "pinkish white"),
    (0xc1b6b3, "pinkish gray"),
    (0xbe0032, "vivid red"),
    (0xbc3f4a, "strong red"),
    (0x841b2d, "deep red"),
    (0x5c0923, "very deep red"),
    (0xab4e52, "moderate red"),
    (0x722f37, "dark red"),
    (0x3f1728, "very dark red"),
    (0xad8884, "light grayish red"),
    (0x905d5d, "grayish red"),
    (0x543d3f, "dark grayish red"),
    (0x2e1d21, "blackish red"),
    (0x8f817f, "reddish gray"),
    (0x5c504f, "dark reddish gray"),
    (0x282022, "reddish black"),
    (0xffb7a5, "vivid yellowish pink"),
    (0xf99379, "strong yellowish pink"),
    (0xe66721, "deep yellowish pink"),
    (0xf4c2c2, "light yellowish pink"),
    (0xd9a6a9, "moderate yellowish pink"),
    (0xc48379, "dark yellowish pink"),
    (0xecd5c5, "pale yellowish pink"),
    (0xc7ada3, "grayish yellowish pink"),
    (0xc2ac99, "brownish pink"),
    (0xe25822, "vivid reddish orange"),
    (0xd9603b, "strong reddish orange"),
    (0xaa381e, "deep reddish orange"),
    (0xcb6d51, "moderate reddish orange"),
    (0x9e4732, "dark reddish orange"),
    (0xb4745e, "grayish reddish orange"),
    (0x882d17, "strong reddish brown"),
    (0x56070c, "deep reddish brown"),
    (0xa87c6d, "light reddish brown"),
    (0x79443b, "moderate reddish brown"),
    (0x3e1d1e, "dark reddish brown"),
    (0x977f73, "light grayish reddish brown"),
    (0x674c47, "grayish reddish brown"),
    (0x43302e, "dark grayish reddish brown"),
    (0xf38400, "vivid orange"),
    (0xfd943f, "brilliant orange"),
    (0xed872d, "strong orange"),
    (0xbe6516, "deep orange"),
    (0xfab57f, "light orange"),
    (0xd99058, "moderate orange"),
    (0xae6938, "brownish orange"),
    (0x80461b, "strong brown"),
    (0x593319, "deep brown"),
    (0xa67b5b, "light brown"),
    (0x6f4e37, "moderate brown"),
    (0x422518, "dark brown"),
    (0x958070, "light grayish brown"),
    (0x635147, "grayish brown"),
    (0x3e322c, "dark grayish brown"),
    (0x8e8279, "light brownish gray"),
    (0x5b504f, "brownish gray"),
    (0x28201c, "brownish black"),
    (0xf6a600, "vivid orange yellow"),
    (0xffc14f, "brilliant orange yellow"),
    (0xeaa221, "strong orange yellow"),
    (0xc98500, "deep orange yellow"),
    (0xfbc97f, "light orange yellow"),
    (0xe3a857, "moderate orange yellow"),
    (0xbe8a3d, "dark orange yellow"),
    (0xfad6a5, "pale orange yellow"),
    (0x996515, "strong yellowish brown"),
    (0x654522, "deep yellowish brown"),
    (0xc19a6b, "light yellowish brown"),
    (0x826644, "moderate yellowish brown"),
    (0x4b3621, "dark yellowish brown"),
    (0xae9b82, "light grayish yellowish brown"),
    (0x7e6d5a, "grayish yellowish brown"),
    (0x483c32, "dark grayish yellowish brown"),
    (0xf3c300, "vivid yellow"),
    (0xfada5e, "brilliant yellow"),
    (0xd4af37, "strong yellow"),
    (0xaf8d13, "deep yellow"),
    (0xf8de7e, "light yellow"),
    (0xc9ae5d, "moderate yellow"),
    (0xab9144, "dark yellow"),
    (0xf3e5ab, "pale yellow"),
    (0xc2b280, "grayish yellow"),
    (0xa18f60, "dark grayish yellow"),
    (0xf0ead6, "yellowish white"),
    (0xbfb8a5, "yellowish gray"),
    (0x967117, "light olive brown"),
    (0x6c541e, "moderate olive brown"),
    (0x3b3121, "dark olive brown"),
    (0xdcd300, "vivid greenish yellow"),
    (0xe9e450, "brilliant greenish yellow"),
    (0xbeb72e, "strong greenish yellow"),
    (0x9b9400, "deep greenish yellow"),
    (0xeae679, "light greenish yellow"),
    (0xb9b459, "moderate greenish yellow"),
    (0x98943e, "dark greenish yellow"),
    (0xebe8a4, "pale greenish yellow"),
    (0xb9b57d, "grayish greenish yellow"),
    (0x867e36, "light olive"),
    (0x665d1e, "moderate olive"),
    (0x403d21, "dark olive"),
    (0x8c8767, "light grayish olive"),
    (0x5b5842, "grayish olive"),
    (0x363527, "dark grayish olive"),
    (0x8a8776, "light olive gray"),
    (0x57554c, "olive gray"),
    (0x25241d, "olive black"),
    (0x8db600, "vivid yellow green"),
    (0xbdda57, "brilliant yellow green"),
    (0x7e9f2e, "strong yellow green"),
    (0x467129, "deep yellow green"),
    (0xc9dc89, "light yellow green"),
    (0x8a9a5b, "moderate yellow green"),
    (0xdadfb7, "pale yellow green"),
    (0x8f9779, "grayish yellow green"),
    (0x404f00, "strong olive green"),
    (0x232f00, "deep olive green"),
    (0x4a5d23, "moderate olive green"),
    (0x2b3d26, "dark olive green"),
    (0x515744, "grayish olive green"),
    (0x31362b, "dark grayish olive green"),
    (0x27a64c, "vivid yellowish green"),
    (0x83d37d, "brilliant yellowish green"),
    (0x44944a, "strong yellowish green"),
    (0x00622d, "deep yellowish green"),
    (0x003118, "very deep yellowish green"),
    (0xb6e5af, "very light yellowish green"),
    (0x93c592, "light yellowish green"),
    (0x679267, "moderate yellowish green"),
    (0x355e3b, "dark yellowish green"),
    (0x173620, "very dark yellowish green"),
    (0x008856, "vivid green"),
    (0x3eb489, "brilliant green"),
    (0x007959, "strong green"),
    (0x00543d, "deep green"),
    (0x8ed1b2, "very light green"),
    (0x6aab8e, "light green"),
    (0x3b7861, "moderate green"),
    (0x1b4d3e, "dark green"),
    (0x1c352d, "very dark green"),
    (0xc7e6d7, "very pale green"),
    (0x8da399, "pale green"),
    (0x5e716a, "grayish green"),
    (0x3a4b47, "dark grayish green"),
    (0x1a2421, "blackish green"),
    (0xdfede8, "greenish white"),
    (0xb2beb5, "light greenish gray"),
    (0x7d8984, "greenish gray"),
    (0x4e5755, "dark greenish gray"),
    (0x1e2321, "greenish black"),
    (0x008882, "vivid bluish green"),
    (0x00a693, "brilliant bluish green"),
    (0x007a74, "strong bluish green"),
    (0x00443f, "deep bluish green"),
    (0x96ded1, "very light bluish green"),
    (0x66ada4, "light bluish green"),
    (0x317873, "moderate bluish green"),
    (0x004b49, "dark bluish green"),
    (0x002a29, "very dark bluish green"),
    (0x0085a1, "vivid greenish blue"),
    (0x239eba, "brilliant greenish blue"),
    (0x007791, "strong greenish blue"),
    (0x2e8495, "deep greenish blue"),
    (0x9cd1dc, "very light greenish blue"),
    (0x66aabc, "light greenish blue"),
    (0x367588, "moderate greenish blue"),
    (0x004958, "dark greenish blue"),
    (0x002e3b, "very dark greenish blue"),
    (0x00a1c2, "vivid blue"),
    (0x4997d0, "brilliant blue"),
    (0x0067a5, "strong blue"),
    (0x00416a, "deep blue"),
    (0xa1caf1, "very light blue"),
    (0x70a3cc, "light blue"),
    (0x436b95, "moderate blue"),
    (0x00304e, "dark blue"),
    (0xbcd4e6, "very pale blue"),
    (0x91a3b0, "pale blue"),
    (0x536878, "grayish blue"),
    (0x36454f, "dark grayish blue"),
    (0x202830, "blackish blue"),
    (0xe9e9ed, "bluish white"),
    (0xb4bcc0, "light bluish gray"),
    (0x81878b, "bluish gray"),
    (0x51585e, "dark bluish gray"),
    (0x202428, "bluish black"),
    (0x30267a, "vivid purplish blue"),
    (0x6c79b8, "brilliant purplish blue"),
    (0x545aa7, "strong purplish blue"),
    (0x272458, "deep purplish blue"),
    (0xb3bce2, "very light purplish blue"),
    (0x8791bf, "light purplish blue"),
    (0x4e5180, "moderate purplish blue"),
    (0x252440, "dark purplish blue"),
    (0xc0c8e1, "very pale purplish blue"),
    (0x8c92ac, "pale purplish blue"),
    (0x4c516d, "grayish purplish blue"),
    (0x9065ca, "vivid violet"),
    (0x7e73b8, "brilliant violet"),
    (0x604e97, "strong violet"),
    (0x32174d, "deep violet"),
    (0xdcd0ff, "very light violet"),
    (0x8c82b6, "light violet"),
    (0x604e81, "moderate violet"),
    (0x2f2140, "dark violet"),
    (0xc4c3dd, "very pale violet"),
    (0x9690ab, "pale violet"),
    (0x554c69, "grayish violet"),
    (0x9a4eae, "vivid purple"),
    (0xd399e6, "brilliant purple"),
    (0x875692, "strong purple"),
    (0x602f6b, "deep purple"),
    (0x401a4c, "very deep purple"),
    (0xd5badb, "very light purple"),
    (0xb695c0, "light purple"),
    (0x86608e, "moderate purple"),
    (0x563c5c, "dark purple"),
    (0x301934, "very dark purple"),
    (0xd6cadd, "very pale purple"),
    (0xaa98a9, "pale purple"),
    (0x796878, "grayish purple"),
    (0x50404d, "dark grayish purple"),
    (0x291e29, "blackish purple"),
    (0xe8e3e5, "purplish white"),
    (0xbfb9bd, "light purplish gray"),
    (0x8b8589, "purplish gray"),
    (0x5d555b, "dark purplish gray"),
    (0x242124, "purplish black"),
    (0x870074, "vivid reddish purple"),
    (0x9e4f88, "strong reddish purple"),
    (0x702963, "deep reddish purple"),
    (0x54194e, "very deep reddish purple"),
    (0xb784a7, "light reddish purple"),
    (0x915c83, "moderate reddish purple"),
    (0x5d3954, "dark reddish purple"),
    (0x341731, "very dark reddish purple"),
    (0xaa8a9e, "pale reddish purple"),
    (0x836479, "grayish reddish purple"),
    (0xffc8d6, "brilliant purplish pink"),
    (0xe68fac, "strong purplish pink"),
    (0xde6fa1, "deep purplish pink"),
    (0xefbbcc, "light purplish pink"),
    (0xd597ae, "moderate purplish pink"),
    (0xc17e91, "dark purplish pink"),
    (0xe8ccd7, "pale purplish pink"),
    (0xc3a6b1, "grayish purplish pink"),
    (0xce4676, "vivid purplish red"),
    (0xb3446c, "strong purplish red"),
    (0x78184a, "deep purplish red"),
    (0x54133b, "very deep purplish red"),
    (0xa8516e, "moderate purplish red"),
    (0x673147, "dark purplish red"),
    (0x38152c, "very dark purplish red"),
    (0xaf868e, "light grayish purplish red"),
    (0x915f6d, "grayish purplish red"),
    (0xf2f3f4, "white"),
    (0xb9b8b5, "light gray"),
    (0x848482, "medium gray"),
    (0x555555, "dark gray"),
    (0x222222, "black"),
];

type Lab = [f64; 3];

fn srgb_decode(v: f64) -> f64 {
    // IEC 61966-2-1.
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// CIELAB (D65) of a linear sRGB colour.
fn lab(rgb: [f64; 3]) -> Lab {
    let [r, g, b] = rgb;
    // IEC 61966-2-1 (linear sRGB to CIE XYZ, D65).
    let x = 0.4124 * r + 0.3576 * g + 0.1805 * b;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = 0.0193 * r + 0.1192 * g + 0.9505 * b;
    // CIE 15: D65 white, the cube root with its linear toe.
    let d = 6.0_f64 / 29.0;
    let f = |t: f64| {
        if t > d * d * d {
            t.cbrt()
        } else {
            t / (3.0 * d * d) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(x / 0.95047), f(y), f(z / 1.08883));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIEDE2000 colour difference (k_L = k_C = k_H = 1), Sharma, Wu & Dalal 2005.
fn ciede2000(p: Lab, q: Lab) -> f64 {
    let deg = PI / 180.0;
    let c1 = p[1].hypot(p[2]);
    let c2 = q[1].hypot(q[2]);
    let cm = (c1 + c2) / 2.0;
    let g = 0.5 * (1.0 - (cm.powi(7) / (cm.powi(7) + 25f64.powi(7))).sqrt());
    let a1 = (1.0 + g) * p[1];
    let a2 = (1.0 + g) * q[1];
    let c1p = a1.hypot(p[2]);
    let c2p = a2.hypot(q[2]);
    let hue = |b: f64, a: f64| {
        if a == 0.0 && b == 0.0 {
            0.0
        } else {
            b.atan2(a).to_degrees().rem_euclid(360.0)
        }
    };
    let h1 = hue(p[2], a1);
    let h2 = hue(q[2], a2);
    let dl = q[0] - p[0];
    let dc = c2p - c1p;
    let dh = if c1p * c2p == 0.0 {
        0.0
    } else if (h2 - h1).abs() <= 180.0 {
        h2 - h1
    } else if h2 - h1 > 180.0 {
        h2 - h1 - 360.0
    } else {
        h2 - h1 + 360.0
    };
    let dhh = 2.0 * (c1p * c2p).sqrt() * (dh * deg / 2.0).sin();
    let lm = (p[0] + q[0]) / 2.0;
    let cmp = (c1p + c2p) / 2.0;
    let hm = if c1p * c2p == 0.0 {
        h1 + h2
    } else if (h1 - h2).abs() <= 180.0 {
        (h1 + h2) / 2.0
    } else if h1 + h2 < 360.0 {
        (h1 + h2 + 360.0) / 2.0
    } else {
        (h1 + h2 - 360.0) / 2.0
    };
    let t = 1.0 - 0.17 * ((hm - 30.0) * deg).cos()
        + 0.24 * (2.0 * hm * deg).cos()
        + 0.32 * ((3.0 * hm + 6.0) * deg).cos()
        - 0.20 * ((4.0 * hm - 63.0) * deg).cos();
    let dtheta = 30.0 * (-((hm - 275.0) / 25.0).powi(2)).exp();
    let rc = 2.0 * (cmp.powi(7) / (cmp.powi(7) + 25f64.powi(7))).sqrt();
    let sl = 1.0 + 0.015 * (lm - 50.0).powi(2) / (20.0 + (lm - 50.0).powi(2)).sqrt();
    let sc = 1.0 + 0.045 * cmp;
    let sh = 1.0 + 0.015 * cmp * t;
    let rt = -(2.0 * dtheta * deg).sin() * rc;
    ((dl / sl).powi(2) + (dc / sc).powi(2) + (dhh / sh).powi(2) + rt * (dc / sc) * (dhh / sh))
        .sqrt()
}

fn centroid_lab(hex: u32) -> Lab {
    let ch = |s: u32| srgb_decode(f64::from((hex >> s) & 0xff) / 255.0);
    lab([ch(16), ch(8), ch(0)])
}

/// The ISCC-NBS name nearest to `c` (CIEDE2000) and its distance.
fn iscc_name(c: Lab) -> (&'static str, f64) {
    ISCC_NBS
        .iter()
        .map(|&(hex, name)| (name, ciede2000(c, centroid_lab(hex))))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
}

fn hue_noun(name: &str) -> &str {
    name.rsplit(' ').next().unwrap()
}

/// Reflectance under uniform white light seen at `theta_o` from the normal:
/// `∫ f cos θi dωi = π · mean f` over a cosine-distributed midpoint grid.
fn diffuse_light_reflectance(bsdf: &patina_core::LayeredBsdf<'_, Vec3>, theta_o: f64) -> [f64; 3] {
    let n = 400;
    let wo = Vec3::new(theta_o.sin() as f32, 0.0, theta_o.cos() as f32);
    let mut acc = [0.0f64; 3];
    for i in 0..n {
        let u1 = (i as f64 + 0.5) / n as f64;
        let r = u1.sqrt();
        let z = (1.0 - u1).sqrt();
        for j in 0..n {
            let phi = 2.0 * PI * (j as f64 + 0.5) / n as f64;
            let wi = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
            let f = bsdf.eval(wo, wi);
            for c in 0..3 {
                acc[c] += f64::from(f[c]);
            }
        }
    }
    acc.map(|a| a * PI / (n * n) as f64)
}

/// 45°:0° reflectance factor, `π f(normal, 45°)` (a perfect white diffuser gives 1).
fn reflectance_45_0(bsdf: &patina_core::LayeredBsdf<'_, Vec3>) -> [f64; 3] {
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let f = bsdf.eval(Vec3::Z, Vec3::new(s, 0.0, s));
    [0, 1, 2].map(|c| PI * f64::from(f[c]))
}

/// Both geometries, as (geometry, linear RGB, CIELAB, ISCC-NBS name, ΔE00 to its centroid).
fn seen(
    mat: &LayeredMaterial<Vec3>,
    d: &[f32],
) -> Vec<(&'static str, [f64; 3], Lab, &'static str, f64)> {
    let bsdf = mat.at(d);
    [
        ("d/8", diffuse_light_reflectance(&bsdf, 8f64.to_radians())),
        ("45/0", reflectance_45_0(&bsdf)),
    ]
    .into_iter()
    .map(|(g, rgb)| {
        let l = lab(rgb);
        let (name, de) = iscc_name(l);
        (g, rgb, l, name, de)
    })
    .collect()
}

#[test]
fn ciede2000_reproduces_the_published_test_pair() {
    // Sharma, Wu & Dalal 2005, Table 1, pair 1.
    let de = ciede2000([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485]);
    assert!((de - 2.0425).abs() < 1e-4, "{de}");
    assert!(ciede2000([40.0, 10.0, 20.0], [40.0, 10.0, 20.0]).abs() < 1e-12);
}

#[test]
fn colour_conversion_and_names_agree_with_the_dictionary() {
    // The D65 white is L* 100, a* = b* = 0; every centroid names itself.
    let w = lab([1.0, 1.0, 1.0]);
    assert!(
        (w[0] - 100.0).abs() < 0.01 && w[1].abs() < 0.02 && w[2].abs() < 0.02,
        "{w:?}"
    );
    for &(hex, name) in &ISCC_NBS {
        let (nearest, de) = iscc_name(centroid_lab(hex));
        assert!(nearest == name || de < 1.0, "{name}: {nearest} at {de}");
    }
}

#[test]
fn iscc_nbs_regions_are_a_few_delta_e00_across() {
    // The tolerance statement in the module docs: nearest-neighbour distances between centroids.
    let labs: Vec<Lab> = ISCC_NBS.iter().map(|&(hex, _)| centroid_lab(hex)).collect();
    let mut nearest: Vec<f64> = labs
        .iter()
        .enumerate()
        .map(|(i, a)| {
            labs.iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, b)| ciede2000(*a, *b))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    nearest.sort_by(f64::total_cmp);
    let median = nearest[nearest.len() / 2];
    eprintln!(
        "ISCC-NBS nearest-neighbour ΔE00: min {:.2}, median {median:.2}, max {:.2}",
        nearest[0],
        nearest[nearest.len() - 1]
    );
    assert!(
        (5.0..6.0).contains(&median) && nearest[nearest.len() - 1] < 11.0,
        "{median}"
    );
}

#[test]
fn quadrature_is_exact_for_a_white_lambertian() {
    let mat = LayeredMaterial::new(
        Substrate::diffuse(Vec3::ONE),
        &[],
        SpecularCoupling::Physical,
    )
    .unwrap();
    let r = diffuse_light_reflectance(&mat.at(&[]), 8f64.to_radians());
    for c in r {
        assert!((c - 1.0).abs() < 1e-4, "{r:?}");
    }
    let r = reflectance_45_0(&mat.at(&[]));
    assert!(r.iter().all(|c| (c - 1.0).abs() < 1e-5), "{r:?}");
}

/// The same stack with its top layer's body made black (absorbing, not scattering): what is
/// left is the top surface's mirror reflection, the "specular component" of CIE 15's de:8°
/// geometry, which an instrument's gloss trap removes.
fn mirror_only(mat_layers: &[Layer<Vec3>], coupling: SpecularCoupling) -> LayeredMaterial<Vec3> {
    let mut layers = mat_layers.to_vec();
    let top = layers.last_mut().expect("a layer");
    top.km = Km::new(Vec3::splat(1e4), Vec3::ZERO).unwrap();
    LayeredMaterial::new(materials::copper().substrate(), &layers, coupling).unwrap()
}

/// CIE 15's de:8° (diffuse light, specular component excluded) and 45°:0° with the top
/// surface's mirror lobe subtracted, as (geometry, linear RGB, CIELAB, ISCC-NBS name, ΔE00).
fn seen_specular_excluded(
    layers: &[Layer<Vec3>],
    coupling: SpecularCoupling,
    d: &[f32],
) -> Vec<(&'static str, [f64; 3], Lab, &'static str, f64)> {
    let mat = LayeredMaterial::new(materials::copper().substrate(), layers, coupling).unwrap();
    let mirror = mirror_only(layers, coupling);
    let (all, gloss) = (mat.at(d), mirror.at(d));
    let theta = 8f64.to_radians();
    let minus = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|c| a[c] - b[c]);
    [
        (
            "de:8",
            minus(
                diffuse_light_reflectance(&all, theta),
                diffuse_light_reflectance(&gloss, theta),
            ),
        ),
        (
            "45/0",
            minus(reflectance_45_0(&all), reflectance_45_0(&gloss)),
        ),
    ]
    .into_iter()
    .map(|(g, rgb)| {
        let l = lab(rgb);
        let (name, de) = iscc_name(l);
        (g, rgb, l, name, de)
    })
    .collect()
}

#[test]
fn tarnish_reads_brown_black_without_its_gloss() {
    // Leygraf et al. 2019: brown-black, fully attained at 0.8 ± 0.2 µm of cuprite;
    // FitzGerald et al. 2006: thin, mostly-cuprite patinas are black. The measured powder
    // (USGS HS127.3B) is L* 23 with a* ≈ b* ≈ 1. Specular component excluded (the film is
    // glossy, see `glossy_cuprite_mirrors_a_quarter_of_diffuse_light`), in every coupling:
    // L* ≤ 35 and the hue between red and yellow (0° < h < 90°), the criterion of the colour
    // words; and an ISCC-NBS name whose hue noun is brown, black or red: the dark warm colours
    // of these films fall between the "dark reddish brown" and "blackish red" centroids
    // (Physical at 1 µm, 45°:0°, reads "blackish red", L* 9, h 24°; DorseyHanrahan under
    // diffuse light "dark red", because DH adds the copper's own gloss below the film weighted
    // by the film's transmittance, and copper's red gets through where Cu₂O absorbs least).
    for coupling in COUPLINGS {
        for d in [0.8f32, 1.0] {
            let layers = [Mineral::Cuprite.layer()];
            for (geometry, rgb, l, name, de) in seen_specular_excluded(&layers, coupling, &[d]) {
                eprintln!(
                    "{coupling:?} cuprite {d} µm {geometry}: rgb {rgb:.4?} Lab {l:.1?} '{name}' ({de:.1})"
                );
                let h = l[2].atan2(l[1]).to_degrees();
                assert!(
                    l[0] <= 35.0 && h > 0.0 && h < 90.0,
                    "{coupling:?} {d} µm {geometry}: Lab {l:.1?}, hue {h:.0}°"
                );
                assert!(
                    matches!(hue_noun(name), "brown" | "black" | "red"),
                    "{coupling:?} {d} µm {geometry}: reads '{name}' (Lab {l:.1?})"
                );
            }
        }
    }
}

/// Fresnel reflectance of a smooth dielectric of index `n` at `theta` (f64, independent of the
/// crate's Fresnel code).
fn fresnel_dielectric(n: f64, theta: f64) -> f64 {
    let c = theta.cos();
    let ct = (1.0 - (1.0 - c * c) / (n * n)).sqrt();
    let rs = (c - n * ct) / (c + n * ct);
    let rp = (n * c - ct) / (n * c + ct);
    0.5 * (rs * rs + rp * rp)
}

#[test]
fn the_film_s_gloss_sets_a_floor_under_diffuse_light() {
    // Under uniform diffuse light with the specular component included (di:8°), a glossy film
    // can be no darker than its surface's mirror reflection, whatever lies below: that part
    // alone is the smooth-dielectric Fresnel factor at 8° less what the GGX lobe (α = 0.2)
    // loses to shadowing (a few percent). For the porous film (n = 1.965, F0 0.106) that is
    // L* ≈ 39 on its own: "brown-black under diffuse light" holds with the gloss excluded (the
    // test above), not with it.
    let Fresnel::Dielectric { ior } = materials::cuprite().interface.fresnel else {
        panic!("cuprite: dielectric interface expected");
    };
    let fresnel_8 = fresnel_dielectric(f64::from(ior), 8f64.to_radians());
    for coupling in COUPLINGS {
        let mirror = mirror_only(&[Mineral::Cuprite.layer()], coupling);
        let r = diffuse_light_reflectance(&mirror.at(&[0.8]), 8f64.to_radians());
        for v in r {
            assert!(
                v <= fresnel_8 && v > 0.9 * fresnel_8,
                "{coupling:?}: {r:?} vs {fresnel_8}"
            );
        }
        let mat = copper_under(&[Mineral::Cuprite], coupling).unwrap();
        let all = seen(&mat, &[0.8]);
        let floor = lab([0.9 * fresnel_8; 3])[0];
        eprintln!(
            "{coupling:?} cuprite 0.8 µm di:8 (gloss included): Lab {:.1?} '{}', gloss alone L* ≥ {floor:.1}",
            all[0].2, all[0].3
        );
        assert!(all[0].2[0] > floor, "{coupling:?}: {:?}", all[0].2);
    }
}

#[test]
fn dense_cuprite_would_read_grey() {
    // Why the preset's film is porous: the same film without voids (dense Cu₂O's absorption,
    // the measured R∞, and the dense index whose F0 is the luminance-integrated 0.261) mirrors
    // a quarter of diffuse light and reads a neutral grey with the gloss included, L* > 55,
    // where the literature says brown-black.
    use patina_core::optics::{cie, derive, measured};
    let dense = measured::cuprite_nk();
    let fit = derive::km_from_reflectance(
        &measured::cuprite_usgs_hs127_3b(),
        &dense.km_absorption_per_um(),
    )
    .unwrap();
    let f0 = cie::xyz(&dense.normal_reflectance())[1];
    let ior = (1.0 + f0.sqrt()) / (1.0 - f0.sqrt());
    let mut layer = materials::cuprite().layer();
    layer.km = fit.km;
    layer.interface.fresnel = patina_core::bsdf::Fresnel::Dielectric { ior: ior as f32 };
    for coupling in COUPLINGS {
        let mat =
            LayeredMaterial::new(materials::copper().substrate(), &[layer], coupling).unwrap();
        let (_, rgb, l, name, _) = seen(&mat, &[0.8])[0];
        eprintln!("dense {coupling:?}: n {ior:.3} di:8 {rgb:.3?} Lab {l:.1?} '{name}'");
        assert!(
            l[0] > 55.0 && hue_noun(name) == "gray",
            "{coupling:?}: {l:?} {name}"
        );
    }
}

#[test]
fn malachite_reproduces_its_measured_colour() {
    // The thick layer's body colour (de:8°, Physical coupling: the escape the preset was fitted
    // through) against the USGS spectrum's colour, computed here from the spectrum with the CIE
    // tables; tools/optics/check_optics.py checks that integration against colour-science.
    let spectrum = patina_core::optics::measured::malachite_usgs_hs254_3b();
    let want = patina_core::optics::cie::lab(patina_core::optics::cie::xyz(&spectrum));
    let layers = [Mineral::Cuprite.layer(), materials::malachite().layer()];
    for (geometry, rgb, l, name, _) in
        seen_specular_excluded(&layers, SpecularCoupling::Physical, &[0.8, 100.0])
    {
        let de = ciede2000(l, want);
        eprintln!("malachite 100 µm {geometry}: rgb {rgb:.4?} Lab {l:.1?} '{name}', ΔE00 {de:.2} to the USGS spectrum {want:.1?}");
        if geometry == "de:8" {
            assert!(de <= 2.0, "ΔE00 {de}: {l:?} vs {want:?}");
        }
        // A dull green (the coarse powder reads "greenish gray" in ISCC-NBS): a green hue angle.
        let h = l[2].atan2(l[1]).to_degrees();
        assert!(h > 120.0 && h < 180.0, "{geometry}: hue {h:.0}°");
    }
}

#[test]
fn legacy_couplings_show_the_inner_colour() {
    // Without the top-surface escape the seen diffuse colour is the film's inner Kubelka-Munk
    // reflectance, brighter than through the surface: still warm, and lighter than the
    // Physical coupling's.
    let layers = [Mineral::Cuprite.layer()];
    let physical = seen_specular_excluded(&layers, SpecularCoupling::Physical, &[0.8]);
    for coupling in &COUPLINGS[..3] {
        for (k, (geometry, rgb, l, name, de)) in seen_specular_excluded(&layers, *coupling, &[0.8])
            .into_iter()
            .enumerate()
        {
            eprintln!("{coupling:?} cuprite 0.8 µm {geometry}: rgb {rgb:.4?} Lab {l:.1?} '{name}' ({de:.1})");
            assert!(l[1] > 0.0 && l[2] > 0.0, "{coupling:?}: {l:?}");
            assert!(l[0] > physical[k].2[0], "{coupling:?} {geometry}: {l:?}");
        }
    }
}

#[test]
fn patina_reads_green_under_diffuse_light() {
    // Leygraf et al. 2019: 12 ± 2 µm of the outer layer gives the characteristic green-blue
    // (the environment does not change it significantly). ISCC-NBS hue noun green ("bluish
    // green" and "green" both qualify), over 0.8 µm of cuprite, in both geometries, every
    // coupling; and bluish rather than yellowish for brochantite and atacamite (b* below the
    // magnitude of a*, hue angle above 135°).
    for coupling in COUPLINGS {
        for green in [Mineral::Brochantite, Mineral::Antlerite, Mineral::Atacamite] {
            let mat = copper_under(&[Mineral::Cuprite, green], coupling).unwrap();
            for (geometry, rgb, l, name, de) in seen(&mat, &[0.8, 12.0]) {
                eprintln!(
                    "{coupling:?} {green} 12 µm {geometry}: rgb {rgb:.3?} Lab {l:.1?} '{name}' ({de:.1})"
                );
                assert_eq!(
                    hue_noun(name),
                    "green",
                    "{coupling:?} {green} {geometry}: reads '{name}' (Lab {l:.1?})"
                );
                if green != Mineral::Antlerite {
                    let h = l[2].atan2(l[1]).to_degrees().rem_euclid(360.0);
                    assert!(
                        h > 135.0 && h < 225.0,
                        "{coupling:?} {green} {geometry}: hue {h:.0}"
                    );
                }
            }
        }
    }
}
