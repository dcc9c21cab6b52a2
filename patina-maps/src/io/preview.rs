//! PNG previews a person can look at: false-colour maps and sRGB images from linear RGB.

use super::rgb24::image_error;
use super::{write_atomically, IoError};
use crate::{Map, MapError};
use std::path::Path;
use std::vec::Vec;

/// A false-colour ramp from dark purple through red and orange to pale yellow (sRGB stops at
/// 0, 1/4, 1/2, 3/4, 1), monotone in lightness so that thicker reads as brighter. The stops
/// are this crate's own.
#[derive(Clone, Copy, Debug, Default)]
pub struct FalseColour;

impl FalseColour {
    const STOPS: [[f32; 3]; 5] = [
        [0.05, 0.03, 0.18],
        [0.33, 0.07, 0.45],
        [0.75, 0.22, 0.32],
        [0.97, 0.58, 0.10],
        [0.99, 0.98, 0.70],
    ];

    /// sRGB-encoded colour (components in `[0, 1]`) of `t` in `[0, 1]` (clamped; NaN -> 0).
    #[must_use]
    // max/min rather than clamp: clamp keeps NaN, max(0.0) turns it into 0.
    #[allow(clippy::manual_clamp)]
    pub fn srgb(t: f32) -> [f32; 3] {
        let t = t.max(0.0).min(1.0) * 4.0;
        let i = (t as usize).min(3);
        let f = t - i as f32;
        let (a, b) = (Self::STOPS[i], Self::STOPS[i + 1]);
        [
            a[0] + (b[0] - a[0]) * f,
            a[1] + (b[1] - a[1]) * f,
            a[2] + (b[2] - a[2]) * f,
        ]
    }
}

#[allow(clippy::manual_clamp)] // NaN -> 0, as in `FalseColour::srgb`
fn to_u8(v: f32) -> u8 {
    (v.max(0.0).min(1.0) * 255.0).round() as u8
}

/// sRGB encoding of a linear value (IEC 61966-2-1).
#[allow(clippy::manual_clamp)] // NaN -> 0
fn linear_to_srgb(c: f32) -> f32 {
    let c = c.max(0.0).min(1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

fn save_rgb8(path: &Path, w: usize, h: usize, bytes: &[u8]) -> Result<(), IoError> {
    if w == 0 || h == 0 {
        return Err(IoError::format(path, "cannot write an empty image"));
    }
    write_atomically(path, |tmp| {
        image::save_buffer_with_format(
            tmp,
            bytes,
            w as u32,
            h as u32,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| image_error(path, e))
    })
}

/// Writes `map` as a false-colour PNG, `min` -> dark, `max` -> bright; texels where
/// `coverage` is false are drawn mid grey. `min < max`, both finite.
pub fn write_false_colour_png(
    path: impl AsRef<Path>,
    map: &Map<f32>,
    min: f32,
    max: f32,
    coverage: Option<&Map<bool>>,
) -> Result<(), IoError> {
    let path = path.as_ref();
    if !(min.is_finite() && max.is_finite() && min < max) {
        return Err(IoError::invalid(
            path,
            MapError::BadParameter {
                name: "false-colour range",
                value: f64::from(max - min),
                requirement: "finite with min < max",
            },
        ));
    }
    if let Some(c) = coverage {
        c.check_size("coverage (vs map)", map.width(), map.height())
            .map_err(|e| IoError::invalid(path, e))?;
    }
    let mut bytes = Vec::with_capacity(map.as_slice().len() * 3);
    for (i, &v) in map.as_slice().iter().enumerate() {
        let covered = coverage.is_none_or(|c| c.as_slice()[i]);
        let rgb = if covered {
            FalseColour::srgb((v - min) / (max - min))
        } else {
            [0.5, 0.5, 0.5]
        };
        bytes.extend(rgb.iter().map(|&c| to_u8(c)));
    }
    save_rgb8(path, map.width(), map.height(), &bytes)
}

/// Writes linear RGB pixels (row-major, `width * height` of them) as an sRGB-encoded PNG.
pub fn write_srgb_png(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    linear_rgb: &[[f32; 3]],
) -> Result<(), IoError> {
    let path = path.as_ref();
    if linear_rgb.len() != width * height {
        return Err(IoError::invalid(
            path,
            MapError::LengthMismatch {
                what: "linear RGB pixels",
                expected: width * height,
                found: linear_rgb.len(),
            },
        ));
    }
    let bytes: Vec<u8> = linear_rgb
        .iter()
        .flat_map(|p| p.map(|c| to_u8(linear_to_srgb(c))))
        .collect();
    save_rgb8(path, width, height, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_dir;

    #[test]
    fn ramp_is_monotone_in_luma() {
        let luma = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        let mut last = -1.0;
        for i in 0..=100 {
            let l = luma(FalseColour::srgb(i as f32 / 100.0));
            assert!(l > last, "not monotone at {i}");
            last = l;
        }
        assert_eq!(FalseColour::srgb(f32::NAN), FalseColour::srgb(0.0));
    }

    #[test]
    fn srgb_encoding_known_values() {
        assert_eq!(to_u8(linear_to_srgb(0.0)), 0);
        assert_eq!(to_u8(linear_to_srgb(1.0)), 255);
        // Linear 0.214 is sRGB ~0.5 (IEC 61966-2-1).
        assert!((linear_to_srgb(0.214) - 0.5).abs() < 0.002);
    }

    #[test]
    fn writes_readable_pngs_and_rejects_bad_ranges() {
        let d = test_dir::fresh("preview");
        let m = Map::from_fn(8, 4, |x, _| x as f32);
        let p = d.join("f.png");
        write_false_colour_png(&p, &m, 0.0, 7.0, None).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (8, 4));
        assert_eq!(img.get_pixel(7, 0).0, FalseColour::srgb(1.0).map(to_u8));
        assert!(write_false_colour_png(&p, &m, 1.0, 1.0, None).is_err());
        let px = [[0.214f32, 0.0, 1.0]; 2];
        write_srgb_png(d.join("s.png"), 2, 1, &px).unwrap();
        assert!(write_srgb_png(d.join("s.png"), 3, 1, &px).is_err());
    }
}
