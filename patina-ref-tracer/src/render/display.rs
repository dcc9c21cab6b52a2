//! The display transform: how linear radiance becomes the 8-bit sRGB of every PNG Patina writes
//! (frames, contact sheets, swatches). EXRs are not touched by it: they keep the linear values.
//!
//! Three steps, per pixel:
//!
//! 1. **exposure**: the linear RGB is multiplied by `exposure` (1 = as rendered);
//! 2. **Khronos PBR Neutral** ([`pbr_neutral`]): colours up to a peak of 0.76 are shown as they
//!    are (less a small black offset), brighter ones are compressed towards 1 with their
//!    channels scaled together and desaturated towards white;
//! 3. **sRGB OETF** (IEC 61966-2-1): display-linear light to the 8-bit code value.
//!
//! # Why PBR Neutral rather than AgX
//!
//! New copper must read as copper. Measured with `cargo run --release -p patina-ref-tracer
//! --example display_copper` (a bare `copper` sphere under the statue scene's sky and sun,
//! CIELAB of each pixel before and after the transform): AgX kept hue (mean 0.6° off) but
//! showed the sphere at 0.54 of its chroma, the "pale pink" of an earlier contact sheet; PBR
//! Neutral kept hue (0.1°) and chroma (1.03). Copper's own colour (its F0) at middle grey keeps
//! 1.19 of its chroma under PBR Neutral and 0.83 under AgX, two stops over 0.99 and 0.40. AgX
//! is still here ([`agx`], Troy Sobotka's filmic view of Blender 4 in Benjamin Wrensch's
//! "minimal AgX" form): it has more headroom (16.5 stops against PBR Neutral's roll-off above
//! 0.76) and lets very bright colours bleach more gradually; four stops over copper's F0 keeps
//! 0.13 of its chroma under AgX and 0.41 under PBR Neutral, 6.6° and 1.1° off in hue. An earlier
//! comparison with Hill's ACES fit (`tools/display_reference.py`) found per-channel curves skew
//! a bright copper's hue three times as far as AgX.
//!
//! AgX, for callers of [`agx`]: the *inset* matrix pulls colours slightly towards the
//! achromatic axis, each channel is encoded as log2 over the 16.5 stops
//! `[-12.47393, 4.026069]` around middle grey, a sigmoid (Wrensch's sixth-order polynomial fit
//! of AgX's default contrast curve) maps it to a display value, the *outset* matrix (the
//! inverse of the inset) undoes the pull, and a 2.2 power turns the display value into
//! display-linear light. Middle grey 0.18 lands on a display value of ½.

use glam::{Mat3, Vec3};

/// AgX's log2 encoding range, stops relative to 1.0 (middle grey 0.18 sits 10/16.5 of the way).
const MIN_EV: f32 = -12.473_93;
const MAX_EV: f32 = 4.026_069;

/// The AgX inset matrix (Wrensch's minimal AgX), row-major.
const INSET: [[f32; 3]; 3] = [
    [0.842_479_06, 0.078_433_6, 0.079_223_745],
    [0.042_328_242, 0.878_468_6, 0.079_166_13],
    [0.042_375_655, 0.078_433_6, 0.879_143],
];

/// The AgX outset matrix (the inverse of the inset), row-major.
const OUTSET: [[f32; 3]; 3] = [
    [1.196_879, -0.098_020_88, -0.099_029_74],
    [-0.052_896_85, 1.151_903_1, -0.098_961_18],
    [-0.052_971_635, -0.098_043_45, 1.151_073_7],
];

fn matrix(rows: [[f32; 3]; 3]) -> Mat3 {
    Mat3::from_cols_array_2d(&rows).transpose()
}

/// Wrensch's sixth-order polynomial fit of AgX's default contrast sigmoid, on `[0, 1]`.
#[inline]
#[must_use]
pub fn agx_contrast(x: f32) -> f32 {
    let x2 = x * x;
    let x4 = x2 * x2;
    15.5 * x4 * x2 - 40.14 * x4 * x + 31.96 * x4 - 6.868 * x2 * x + 0.4298 * x2 + 0.1191 * x
        - 0.00232
}

/// AgX: scene-linear RGB (sRGB primaries) to display-linear RGB in `[0, 1]`.
#[inline]
#[must_use]
pub fn agx(linear: Vec3) -> Vec3 {
    let v = matrix(INSET) * linear.max(Vec3::ZERO);
    let encode = |c: f32| {
        let ev = c.max(1e-10).log2().clamp(MIN_EV, MAX_EV);
        agx_contrast((ev - MIN_EV) / (MAX_EV - MIN_EV))
    };
    let display = matrix(OUTSET) * Vec3::new(encode(v.x), encode(v.y), encode(v.z));
    let eotf = |c: f32| c.clamp(0.0, 1.0).powf(2.2);
    Vec3::new(eotf(display.x), eotf(display.y), eotf(display.z))
}

/// Khronos PBR Neutral (Khronos Group, "PBR Neutral tone mapping", 2024): scene-linear RGB to
/// display-linear RGB in `[0, 1]`, made to show base colours as they are. Below a peak of
/// 0.76 a colour passes unchanged but for a small offset that lifts nothing and darkens near-
/// black (`x - 6.25 x²` of the smallest channel `x`, at most 0.04); above it the peak is
/// compressed towards 1 (`1 - d² / (peak + d - 0.76)`, `d = 0.24`) with the channels scaled
/// together, so hue is kept, and the colour desaturates towards white by
/// `1 - 1 / (0.15 (peak - new peak) + 1)`. The constants are the specification's.
#[inline]
#[must_use]
pub fn pbr_neutral(linear: Vec3) -> Vec3 {
    const START_COMPRESSION: f32 = 0.8 - 0.04;
    const DESATURATION: f32 = 0.15;
    let c = linear.max(Vec3::ZERO);
    let x = c.min_element();
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    let c = c - Vec3::splat(offset);
    let peak = c.max_element();
    if peak < START_COMPRESSION {
        return c;
    }
    let d = 1.0 - START_COMPRESSION;
    let new_peak = 1.0 - d * d / (peak + d - START_COMPRESSION);
    let c = c * (new_peak / peak);
    let g = 1.0 - 1.0 / (DESATURATION * (peak - new_peak) + 1.0);
    c.lerp(Vec3::splat(new_peak), g)
}

/// The sRGB opto-electronic transfer function (IEC 61966-2-1): display-linear `[0, 1]` to the
/// encoded value in `[0, 1]`; out-of-range values are clamped, NaN becomes 0.
#[inline]
#[must_use]
pub fn srgb_oetf(linear: f32) -> f32 {
    let c = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// An encoded value in `[0, 1]` to its nearest 8-bit code.
#[inline]
fn to_u8(encoded: f32) -> u8 {
    (encoded * 255.0 + 0.5) as u8
}

/// The full display transform of one pixel: exposure, PBR Neutral, sRGB OETF, 8 bits.
/// Non-finite channels display as black.
#[inline]
#[must_use]
pub fn display_srgb8(linear: Vec3, exposure: f32) -> [u8; 3] {
    let clean = |c: f32| if c.is_finite() { c } else { 0.0 };
    let v = Vec3::new(clean(linear.x), clean(linear.y), clean(linear.z)) * exposure;
    pbr_neutral(v).to_array().map(|c| to_u8(srgb_oetf(c)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pbr_neutral_keeps_base_colours_and_compresses_highlights() {
        // Below the compression threshold a colour whose smallest channel is at least 0.08
        // passes shifted by 0.04 in every channel (the specification's offset).
        let c = Vec3::new(0.5, 0.3, 0.2);
        assert!(
            (pbr_neutral(c) - (c - Vec3::splat(0.04)))
                .abs()
                .max_element()
                < 1e-7
        );
        // Black stays black; a small channel x loses x - 6.25x².
        assert_eq!(pbr_neutral(Vec3::ZERO), Vec3::ZERO);
        let dim = pbr_neutral(Vec3::new(0.04, 0.04, 0.04)).x;
        assert!((dim - 6.25 * 0.04 * 0.04).abs() < 1e-7, "{dim}");
        // A peak of 10 lands at 1 - 0.0576 / (10 - 0.52) = 0.99392, and the colour is mixed
        // towards white by 1 - 1 / (0.15 (peak' - new) + 1) with peak' = 9.96.
        let bright = pbr_neutral(Vec3::new(10.0, 5.0, 2.0));
        let peak = 10.0 - 0.04;
        let new_peak = 1.0 - 0.0576 / (peak + 0.24 - 0.76);
        assert!((bright.x - new_peak).abs() < 1e-5, "{bright}");
        let g = 1.0 - 1.0 / (0.15 * (peak - new_peak) + 1.0);
        let want_g = (5.0 - 0.04) / peak * new_peak * (1.0 - g) + new_peak * g;
        assert!((bright.y - want_g).abs() < 1e-5, "{bright} vs {want_g}");
    }

    #[test]
    fn srgb_oetf_known_points() {
        // IEC 61966-2-1: the linear segment ends at 0.0031308 -> 0.04045; 0.5 -> 0.735357;
        // 0.214041 -> 0.5 (the well-known 'half-way' code); 0.18 -> 0.461356.
        let cases = [
            (0.0, 0.0),
            (0.003_130_8, 0.040_45),
            (0.18, 0.461_356),
            (0.214_041, 0.5),
            (0.5, 0.735_357),
            (1.0, 1.0),
        ];
        for (l, e) in cases {
            assert!(
                (srgb_oetf(l) - e).abs() < 2e-5,
                "{l}: {} vs {e}",
                srgb_oetf(l)
            );
        }
        assert_eq!(srgb_oetf(f32::NAN), 0.0);
        assert!((srgb_oetf(7.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn outset_is_the_inverse_of_inset() {
        let p = matrix(OUTSET) * matrix(INSET);
        assert!(p.abs_diff_eq(Mat3::IDENTITY, 1e-5), "{p}");
    }

    #[test]
    fn middle_grey_maps_to_half_display_value() {
        // AgX's design point: 0.18 sits 10 of the 16.5 stops up the log range, and the default
        // contrast curve there is ~0.5.
        let x = (0.18f32.log2() - MIN_EV) / (MAX_EV - MIN_EV);
        assert!((x - 10.0 / 16.5).abs() < 1e-5);
        assert!((agx_contrast(x) - 0.5).abs() < 0.005, "{}", agx_contrast(x));
    }

    #[test]
    fn agx_matches_an_independent_computation() {
        // Values from tools/display_reference.py (the published constants in f64 Python).
        let cases = [
            (
                Vec3::splat(0.18),
                Vec3::new(0.214_467, 0.214_533, 0.214_537),
            ),
            (Vec3::ONE, Vec3::new(0.589_977, 0.590_207, 0.590_221)),
            (
                Vec3::new(0.9, 0.5, 0.2),
                Vec3::new(0.584_987, 0.432_125, 0.253_896),
            ),
            (
                Vec3::new(0.108, 0.285, 0.222),
                Vec3::new(0.146_44, 0.304_082, 0.253_665),
            ),
            // Red exceeds 1 before display and is clamped.
            (
                Vec3::new(20.0, 9.0, 4.0),
                Vec3::new(1.0, 0.950_517, 0.880_38),
            ),
        ];
        for (input, want) in cases {
            let got = agx(input);
            assert!(
                (got - want).abs().max_element() < 2e-4,
                "{input}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn the_display_transform_is_pbr_neutral_then_srgb() {
        // Hand-computed from the PBR Neutral specification and IEC 61966-2-1: 0.18 - 0.04 =
        // 0.14, encoded 1.055 · 0.14^(1/2.4) - 0.055 = 0.410, code 105; (0.9, 0.5, 0.2) has
        // peak 0.86 after the offset, compressed to 0.8304 and mixed 1.4% towards it.
        assert_eq!(display_srgb8(Vec3::splat(0.18), 1.0), [105; 3]);
        assert_eq!(
            display_srgb8(Vec3::new(0.9, 0.5, 0.2), 1.0),
            [235, 178, 111]
        );
        assert_eq!(display_srgb8(Vec3::ZERO, 1.0), [0; 3]);
        assert_eq!(display_srgb8(Vec3::new(f32::NAN, 0.0, 0.0), 1.0), [0; 3]);
    }

    #[test]
    fn pbr_neutral_is_monotone_and_keeps_copper_s_chroma_better_than_agx() {
        let mut last = 0.0;
        for i in 0..400 {
            let l = 2f32.powf(-13.0 + i as f32 * 0.045);
            let y = pbr_neutral(Vec3::splat(l)).x;
            assert!(y >= last - 1e-6, "not monotone at {l}");
            last = y;
        }
        // Copper's F0 colour (0.932, 0.623, 0.522) at middle grey and two stops over: the
        // ratio of display chroma to linear chroma, in CIELAB-like opponent terms (a, b from
        // the cube roots of X/Xn, Y, Z/Zn), is near 1 under PBR Neutral, well below under AgX.
        let chroma = |c: Vec3| {
            let x = (0.4124 * c.x + 0.3576 * c.y + 0.1805 * c.z) / 0.9505;
            let y = 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
            let z = (0.0193 * c.x + 0.1192 * c.y + 0.9505 * c.z) / 1.089;
            let (fx, fy, fz) = (x.cbrt(), y.cbrt(), z.cbrt());
            (500.0 * (fx - fy)).hypot(200.0 * (fy - fz))
        };
        let f0 = Vec3::new(0.932, 0.623, 0.522);
        let grey = f0 * (0.18 / (0.2126 * f0.x + 0.7152 * f0.y + 0.0722 * f0.z));
        for stops in [0, 2] {
            let lin = grey * 2f32.powi(stops);
            let neutral = chroma(pbr_neutral(lin)) / chroma(lin);
            let filmic = chroma(agx(lin)) / chroma(lin);
            assert!((0.9..1.25).contains(&neutral), "{stops}: {neutral}");
            assert!(filmic < 0.85, "{stops}: {filmic}");
        }
    }

    #[test]
    fn exposure_scales_before_the_curve_and_the_curve_is_monotone() {
        assert_eq!(
            display_srgb8(Vec3::splat(0.09), 2.0),
            display_srgb8(Vec3::splat(0.18), 1.0)
        );
        let mut last = 0.0;
        for i in 0..400 {
            let l = 2f32.powf(-13.0 + i as f32 * 0.045);
            let y = agx(Vec3::splat(l)).x;
            assert!(y >= last - 1e-6, "not monotone at {l}");
            last = y;
        }
        // Highlights roll off to white instead of clipping at 1.0 of linear.
        assert!(agx(Vec3::splat(1.0)).x < 0.7 && agx(Vec3::splat(16.0)).x > 0.95);
    }
}
