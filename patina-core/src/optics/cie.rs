//! The CIE 1931 2° standard observer and illuminant D65, and spectra taken to CIE XYZ, CIELAB
//! and linear sRGB.
//!
//! Tables: CIE 015:2018 (Colorimetry, 4th ed.), the 5 nm rows from 380 to 780 nm, as in
//! `patina-core/data/optics/cie1931_2deg_d65.tsv` (a test checks the two agree).
//!
//! A reflectance `R(λ)` under D65 has `X = Σ x̄ D65 R / Σ ȳ D65` (and so on), so that the
//! perfect white has `Y = 1`; linear sRGB is `M · XYZ` with the IEC 61966-2-1 matrix. The
//! matrix was derived for D65's rounded chromaticity, so [`srgb_weights`] rescales each channel
//! by a few parts in 10⁴ to map the tabulated D65 to exactly `(1, 1, 1)`: the renderer's white.
//! Those weights are negative for some wavelengths (the sRGB primaries do not enclose the
//! spectral locus), which is why saturated measured colours can fall outside `[0, 1]`.

use super::{Bands, BANDS};
use glam::Vec3;

/// `x̄, ȳ, z̄` of the CIE 1931 2° observer at the [`BANDS`] wavelengths (CIE 015:2018).
pub const CMF_1931_2DEG: [[f32; 3]; BANDS] = [
    [0.001368, 3.9e-05, 0.006450001],
    [0.002236, 6.4e-05, 0.01054999],
    [0.004243, 0.00012, 0.02005001],
    [0.00765, 0.000217, 0.03621],
    [0.01431, 0.000396, 0.06785001],
    [0.02319, 0.00064, 0.1102],
    [0.04351, 0.00121, 0.2074],
    [0.07763, 0.00218, 0.3713],
    [0.13438, 0.004, 0.6456],
    [0.21477, 0.0073, 1.0390501],
    [0.2839, 0.0116, 1.3856],
    [0.3285, 0.01684, 1.62296],
    [0.34828, 0.023, 1.74706],
    [0.34806, 0.0298, 1.7826],
    [0.3362, 0.038, 1.77211],
    [0.3187, 0.048, 1.7441],
    [0.2908, 0.06, 1.6692],
    [0.2511, 0.0739, 1.5281],
    [0.19536, 0.09098, 1.28764],
    [0.1421, 0.1126, 1.0419],
    [0.09564, 0.13902, 0.8129501],
    [0.05795001, 0.1693, 0.6162],
    [0.03201, 0.20802, 0.46518],
    [0.0147, 0.2586, 0.3533],
    [0.0049, 0.323, 0.272],
    [0.0024, 0.4073, 0.2123],
    [0.0093, 0.503, 0.1582],
    [0.0291, 0.6082, 0.1117],
    [0.06327, 0.71, 0.07824999],
    [0.1096, 0.7932, 0.05725001],
    [0.1655, 0.862, 0.04216],
    [0.2257499, 0.9148501, 0.02984],
    [0.2904, 0.954, 0.0203],
    [0.3597, 0.9803, 0.0134],
    [0.4334499, 0.9949501, 0.008749999],
    [0.5120501, 1.0, 0.005749999],
    [0.5945, 0.995, 0.0039],
    [0.6784, 0.9786, 0.002749999],
    [0.7621, 0.952, 0.0021],
    [0.8425, 0.9154, 0.0018],
    [0.9163, 0.87, 0.001650001],
    [0.9786, 0.8163, 0.0014],
    [1.0263, 0.757, 0.0011],
    [1.0567, 0.6949, 0.001],
    [1.0622, 0.631, 0.0008],
    [1.0456, 0.5668, 0.0006],
    [1.0026, 0.503, 0.00034],
    [0.9384, 0.4412, 0.00024],
    [0.8544499, 0.381, 0.00019],
    [0.7514, 0.321, 0.0001],
    [0.6424, 0.265, 4.999999e-05],
    [0.5419, 0.217, 3e-05],
    [0.4479, 0.175, 2e-05],
    [0.3608, 0.1382, 1e-05],
    [0.2835, 0.107, 0.0],
    [0.2187, 0.0816, 0.0],
    [0.1649, 0.061, 0.0],
    [0.1212, 0.04458, 0.0],
    [0.0874, 0.032, 0.0],
    [0.0636, 0.0232, 0.0],
    [0.04677, 0.017, 0.0],
    [0.0329, 0.01192, 0.0],
    [0.0227, 0.00821, 0.0],
    [0.01584, 0.005723, 0.0],
    [0.01135916, 0.004102, 0.0],
    [0.008110916, 0.002929, 0.0],
    [0.005790346, 0.002091, 0.0],
    [0.004109457, 0.001484, 0.0],
    [0.002899327, 0.001047, 0.0],
    [0.00204919, 0.00074, 0.0],
    [0.001439971, 0.00052, 0.0],
    [0.0009999493, 0.0003611, 0.0],
    [0.0006900786, 0.0002492, 0.0],
    [0.0004760213, 0.0001719, 0.0],
    [0.0003323011, 0.00012, 0.0],
    [0.0002348261, 8.48e-05, 0.0],
    [0.0001661505, 6e-05, 0.0],
    [0.000117413, 4.24e-05, 0.0],
    [8.307527e-05, 3e-05, 0.0],
    [5.870652e-05, 2.12e-05, 0.0],
    [4.150994e-05, 1.499e-05, 0.0],
];

/// CIE standard illuminant D65, relative spectral power (100 at 560 nm), at the [`BANDS`]
/// wavelengths (CIE 015:2018; ISO 11664-2).
pub const D65: Bands = [
    49.9755, 52.3118, 54.6482, 68.7015, 82.7549, 87.1204, 91.486, 92.4589, 93.4318, 90.057,
    86.6823, 95.7736, 104.865, 110.936, 117.008, 117.41, 117.812, 116.336, 114.861, 115.392,
    115.923, 112.367, 108.811, 109.082, 109.354, 108.578, 107.802, 106.296, 104.79, 106.239,
    107.689, 106.047, 104.405, 104.225, 104.046, 102.023, 100.0, 98.1671, 96.3342, 96.0611, 95.788,
    92.2368, 88.6856, 89.3459, 90.0062, 89.8026, 89.5991, 88.6489, 87.6987, 85.4936, 83.2886,
    83.4939, 83.6992, 81.863, 80.0268, 80.1207, 80.2146, 81.2462, 82.2778, 80.281, 78.2842,
    74.0027, 69.7213, 70.6652, 71.6091, 72.979, 74.349, 67.9765, 61.604, 65.7448, 69.8856, 72.4863,
    75.087, 69.3398, 63.5927, 55.0054, 46.4182, 56.6118, 66.8054, 65.0941, 63.3828,
];

/// CIE XYZ to linear sRGB (IEC 61966-2-1:1999).
pub const XYZ_TO_SRGB: [[f32; 3]; 3] = [
    [3.2406, -1.5372, -0.4986],
    [-0.9689, 1.8758, 0.0415],
    [0.0557, -0.2040, 1.0570],
];

/// The D65 white point in XYZ (`Y = 1`), from the tables above.
#[must_use]
pub fn white_xyz() -> [f64; 3] {
    xyz(&[1.0; BANDS])
}

/// CIE XYZ of a reflectance spectrum under D65, `Y = 1` for the perfect white.
#[must_use]
pub fn xyz(reflectance: &Bands) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    let mut norm = 0.0f64;
    for i in 0..BANDS {
        let e = f64::from(D65[i]);
        for (c, s) in sum.iter_mut().enumerate() {
            *s += f64::from(CMF_1931_2DEG[i][c]) * e * f64::from(reflectance[i]);
        }
        norm += f64::from(CMF_1931_2DEG[i][1]) * e;
    }
    sum.map(|s| s / norm)
}

/// CIELAB (CIE 015:2018) of an XYZ colour, relative to the D65 white of [`white_xyz`].
#[must_use]
pub fn lab(xyz: [f64; 3]) -> [f64; 3] {
    let white = white_xyz();
    let f = |t: f64| {
        const E: f64 = 216.0 / 24389.0;
        const K: f64 = 24389.0 / 27.0;
        if t > E {
            libm::cbrt(t)
        } else {
            (K * t + 16.0) / 116.0
        }
    };
    let [fx, fy, fz] = [0, 1, 2].map(|c| f(xyz[c] / white[c]));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// Per band, the weight of that band in each linear-sRGB channel: `rgb_c = Σ w[i][c] R[i]`,
/// with `Σ_i w[i][c] = 1` exactly (D65 is white).
#[must_use]
pub fn srgb_weights() -> [[f32; 3]; BANDS] {
    let mut w = [[0.0f64; 3]; BANDS];
    let mut total = [0.0f64; 3];
    for i in 0..BANDS {
        let e = f64::from(D65[i]);
        for (c, row) in XYZ_TO_SRGB.iter().enumerate() {
            let v: f64 = (0..3)
                .map(|j| f64::from(row[j]) * f64::from(CMF_1931_2DEG[i][j]))
                .sum::<f64>()
                * e;
            w[i][c] = v;
            total[c] += v;
        }
    }
    w.map(|band| [0, 1, 2].map(|c| (band[c] / total[c]) as f32))
}

/// Linear sRGB of a reflectance spectrum under D65 (the renderer's colour of it).
#[must_use]
pub fn to_srgb(reflectance: &Bands) -> Vec3 {
    to_srgb_with(&srgb_weights(), reflectance)
}

/// [`to_srgb`] with the weights computed once, for loops over many spectra.
#[inline]
#[must_use]
pub fn to_srgb_with(weights: &[[f32; 3]; BANDS], reflectance: &Bands) -> Vec3 {
    let mut sum = [0.0f64; 3];
    for (w, r) in weights.iter().zip(reflectance) {
        for c in 0..3 {
            sum[c] += f64::from(w[c]) * f64::from(*r);
        }
    }
    Vec3::new(sum[0] as f32, sum[1] as f32, sum[2] as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optics::tsv;

    #[test]
    fn the_constants_are_the_shipped_table() {
        let text = include_str!("../../data/optics/cie1931_2deg_d65.tsv");
        let [x, y, z, d65] = tsv::read_columns(text, ["x_bar", "y_bar", "z_bar", "d65"]).unwrap();
        for i in 0..BANDS {
            assert_eq!([x[i], y[i], z[i]], CMF_1931_2DEG[i], "band {i}");
            assert_eq!(d65[i], D65[i], "band {i}");
        }
    }

    #[test]
    fn hand_checked_table_values() {
        // CIE 015:2018 Table: ȳ(555) = 1.0 (the peak), x̄(600) = 1.0622, D65(560) = 100.
        assert_eq!(CMF_1931_2DEG[35][1], 1.0);
        assert_eq!(CMF_1931_2DEG[44][0], 1.0622);
        assert_eq!(D65[36], 100.0);
    }

    #[test]
    fn d65_white_point_is_the_published_one() {
        // CIE 015:2018 gives D65's 2° white as (95.04, 100, 108.88) from the 5 nm tables.
        let [x, y, z] = white_xyz();
        assert!((x - 0.9504).abs() < 2e-4, "{x}");
        assert_eq!(y, 1.0);
        assert!((z - 1.0888).abs() < 2e-4, "{z}");
        // And the sRGB matrix takes it to white within the matrix's rounding.
        for row in XYZ_TO_SRGB {
            let c = f64::from(row[0]) * x + f64::from(row[1]) * y + f64::from(row[2]) * z;
            assert!((c - 1.0).abs() < 1e-3, "{c}");
        }
    }

    #[test]
    fn white_is_one_and_lab_of_white_is_100() {
        let rgb = to_srgb(&[1.0; BANDS]);
        assert!((rgb - Vec3::ONE).abs().max_element() < 1e-6, "{rgb}");
        let l = lab(white_xyz());
        assert!((l[0] - 100.0).abs() < 1e-9 && l[1].abs() < 1e-9 && l[2].abs() < 1e-9);
        // A flat 18% grey: L* = 116 · 0.18^(1/3) - 16 = 49.50, neutral.
        let grey = lab(xyz(&[0.18; BANDS]));
        assert!((grey[0] - 49.496).abs() < 1e-2 && grey[1].abs() < 1e-6);
    }

    #[test]
    fn a_monochromatic_green_is_out_of_gamut_in_red() {
        // 520 nm lies outside the sRGB triangle: its red is negative.
        let mut r = [0.0; BANDS];
        r[28] = 1.0;
        let rgb = to_srgb(&r);
        assert!(rgb.x < 0.0 && rgb.y > 0.0, "{rgb}");
    }
}
