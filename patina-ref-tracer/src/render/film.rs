//! The film: a linear-RGB image the integrator fills, and its PNG (sRGB) and EXR (linear)
//! files, both written atomically.
//!
//! PNGs are what people look at, so they go through the display transform of
//! [`super::display`]: an exposure scale, Khronos PBR Neutral and the sRGB OETF
//! (IEC 61966-2-1). EXRs keep the linear radiance in 32-bit floats, unclamped and untouched by
//! the display transform, with channels `R`, `G`, `B`.

use std::path::Path;

use glam::Vec3;

use crate::error::{Error, Result};
use crate::files::{write_atomically, write_error};

/// A `width x height` linear-RGB image, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    width: u32,
    height: u32,
    pixels: Vec<Vec3>,
}

impl Film {
    /// A black film.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Film {
            width,
            height,
            pixels: vec![Vec3::ZERO; width as usize * height as usize],
        }
    }

    /// A film from row-major pixels; errors if the count is not `width * height`.
    pub fn from_pixels(width: u32, height: u32, pixels: Vec<Vec3>) -> Result<Self> {
        if pixels.len() != width as usize * height as usize {
            return Err(Error::invalid(
                "film",
                format!("{} pixels for a {width}x{height} image", pixels.len()),
            ));
        }
        Ok(Film {
            width,
            height,
            pixels,
        })
    }

    /// Width in pixels.
    #[inline]
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[inline]
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Pixel `(x, y)`.
    #[inline]
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// All pixels, row-major.
    #[inline]
    #[must_use]
    pub fn pixels(&self) -> &[Vec3] {
        &self.pixels
    }

    /// The mean of all pixels.
    #[must_use]
    pub fn mean(&self) -> Vec3 {
        let sum: glam::DVec3 = self.pixels.iter().map(|p| p.as_dvec3()).sum();
        (sum / self.pixels.len().max(1) as f64).as_vec3()
    }

    /// 8-bit sRGB bytes through the display transform ([`super::display::display_srgb8`]:
    /// `exposure`, PBR Neutral, sRGB OETF).
    #[must_use]
    pub fn to_srgb8(&self, exposure: f32) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| super::display::display_srgb8(*p, exposure))
            .collect()
    }

    /// Writes an sRGB PNG through the display transform (see [`Film::to_srgb8`]) atomically.
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<()> {
        let bytes = self.to_srgb8(exposure);
        write_rgb8_png(path, self.width, self.height, &bytes)
    }

    /// Writes a linear 32-bit float EXR with channels R, G, B, atomically.
    pub fn write_exr(&self, path: &Path) -> Result<()> {
        use exr::prelude::*;
        let (w, h) = (self.width as usize, self.height as usize);
        let pixels = &self.pixels;
        // RLE in 64x64 tiles, as the `exr` crate's default, but with the tiles in increasing
        // order: its default order is whichever compression thread finishes first, so the same
        // image gave different bytes from run to run.
        let encoding = Encoding {
            line_order: LineOrder::Increasing,
            ..Encoding::FAST_LOSSLESS
        };
        write_atomically(path, |tmp| {
            let image = Image::from_encoded_channels(
                (w, h),
                encoding,
                SpecificChannels::rgb(|pos: Vec2<usize>| {
                    let p = pixels[pos.y() * w + pos.x()];
                    (p.x, p.y, p.z)
                }),
            );
            image
                .write()
                .to_file(tmp)
                .map_err(|e| write_error(path, format!("writing EXR: {e}")))
        })
    }
}

/// Display-linear `[0, 1]` -> sRGB-encoded byte (the IEC 61966-2-1 transfer function, no tone
/// curve: values above 1 clip), NaN -> 0.
#[inline]
#[must_use]
pub fn encode_srgb8(linear: f32) -> u8 {
    (super::display::srgb_oetf(linear) * 255.0 + 0.5) as u8
}

/// Writes 8-bit RGB bytes as a PNG, atomically.
pub fn write_rgb8_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    if rgb.len() != width as usize * height as usize * 3 {
        return Err(Error::invalid(
            "image",
            format!("{} bytes for a {width}x{height} RGB image", rgb.len()),
        ));
    }
    write_atomically(path, |tmp| {
        image::save_buffer_with_format(
            tmp,
            rgb,
            width,
            height,
            image::ColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| write_error(path, format!("writing PNG: {e}")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_encoding_matches_the_standard() {
        // IEC 61966-2-1 reference points: 0 -> 0, 1 -> 255, 0.5 linear -> 0.7354 -> 188,
        // 0.0031308 (the knee) -> 0.04045 -> 10.
        assert_eq!(encode_srgb8(0.0), 0);
        assert_eq!(encode_srgb8(1.0), 255);
        assert_eq!(encode_srgb8(0.5), 188);
        assert_eq!(encode_srgb8(0.003_130_8), 10);
        assert_eq!(encode_srgb8(f32::NAN), 0);
        assert_eq!(encode_srgb8(7.0), 255);
    }

    #[test]
    fn png_and_exr_round_trip() {
        let dir = std::env::temp_dir().join(format!("patina-film-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let film = Film::from_pixels(
            2,
            1,
            vec![Vec3::new(0.25, 0.5, 1.0), Vec3::new(2.0, 0.0, 0.125)],
        )
        .unwrap();
        let png = dir.join("a.png");
        film.write_png(&png, 1.0).unwrap();
        let back = image::open(&png).unwrap().to_rgb8();
        assert_eq!(back.as_raw().as_slice(), film.to_srgb8(1.0).as_slice());

        let exr_path = dir.join("a.exr");
        film.write_exr(&exr_path).unwrap();
        // The EXR keeps the linear values: no display transform, no clamp.
        let img = exr::prelude::read_first_rgba_layer_from_file(
            &exr_path,
            |res, _| vec![[0.0f32; 3]; res.width() * res.height()],
            |px: &mut Vec<[f32; 3]>, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * 2 + pos.x()] = [r, g, b];
            },
        )
        .unwrap();
        assert_eq!(img.layer_data.channel_data.pixels[1], [2.0, 0.0, 0.125]);
        // No temporary files left behind.
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn the_same_film_writes_the_same_exr_bytes() {
        let dir = std::env::temp_dir().join(format!("patina-film-bytes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Big enough for many tiles, so that compression runs on several threads.
        let (w, h) = (300u32, 200u32);
        let pixels = (0..w * h)
            .map(|i| Vec3::new((i % 97) as f32, (i % 13) as f32 * 0.1, (i / w) as f32))
            .collect();
        let film = Film::from_pixels(w, h, pixels).unwrap();
        let bytes: Vec<Vec<u8>> = (0..3)
            .map(|k| {
                let path = dir.join(format!("f{k}.exr"));
                film.write_exr(&path).unwrap();
                std::fs::read(&path).unwrap()
            })
            .collect();
        assert!(bytes.windows(2).all(|b| b[0] == b[1]));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn wrong_pixel_count_is_an_error() {
        assert!(Film::from_pixels(2, 2, vec![Vec3::ZERO; 3]).is_err());
    }
}
