//! The aging as a moving picture: frames of equal size as a looping animated GIF.

use std::path::Path;

use patina_ref_tracer::error::{Error, Result};
use patina_ref_tracer::files::{write_atomically, write_error};

/// Writes an animated GIF of equally sized 8-bit RGB frames, atomically; each frame shows for
/// `delay_ms` milliseconds and the last for `hold_ms`, and the animation loops.
///
/// GIF holds 256 colours per frame: the `image` crate quantises each frame with NeuQuant
/// (Dekker 1994), which keeps smooth gradients better than a fixed palette.
pub fn write_rgb8_gif(
    path: &Path,
    width: u32,
    height: u32,
    frames: &[Vec<u8>],
    delay_ms: u32,
    hold_ms: u32,
) -> Result<()> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, Frame, RgbaImage};
    if frames.is_empty() {
        return Err(Error::invalid("animation", "needs at least one frame"));
    }
    let mut rgba = Vec::with_capacity(frames.len());
    for (i, rgb) in frames.iter().enumerate() {
        if rgb.len() != width as usize * height as usize * 3 {
            return Err(Error::invalid(
                "animation",
                format!(
                    "frame {i}: {} bytes for a {width}x{height} RGB image",
                    rgb.len()
                ),
            ));
        }
        let px: Vec<u8> = rgb
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect();
        let image = RgbaImage::from_raw(width, height, px)
            .ok_or_else(|| Error::invalid("animation", format!("frame {i}: bad size")))?;
        let delay = if i + 1 == frames.len() {
            hold_ms
        } else {
            delay_ms
        };
        rgba.push(Frame::from_parts(
            image,
            0,
            0,
            Delay::from_numer_denom_ms(delay, 1),
        ));
    }
    write_atomically(path, |tmp| {
        let file = std::fs::File::create(tmp)
            .map_err(|e| write_error(path, format!("creating GIF: {e}")))?;
        let mut encoder = GifEncoder::new_with_speed(std::io::BufWriter::new(file), 10);
        encoder
            .set_repeat(Repeat::Infinite)
            .and_then(|()| encoder.encode_frames(rgba))
            .map_err(|e| write_error(path, format!("writing GIF: {e}")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn animated_gif_round_trips_its_frames() {
        use image::AnimationDecoder;
        let dir = std::env::temp_dir().join(format!("patina-gif-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Three flat frames of distinct colours: a palette reproduces flat colours exactly.
        let colours = [[200u8, 120, 80], [60, 60, 60], [70, 170, 140]];
        let frames: Vec<Vec<u8>> = colours.iter().map(|c| c.repeat(4 * 3)).collect();
        let path = dir.join("a.gif");
        write_rgb8_gif(&path, 4, 3, &frames, 200, 900).unwrap();
        let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
        let decoded = image::codecs::gif::GifDecoder::new(file)
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap();
        assert_eq!(decoded.len(), 3);
        for (f, c) in decoded.iter().zip(colours) {
            let px = f.buffer().get_pixel(2, 1).0;
            assert!((0..3).all(|k| px[k].abs_diff(c[k]) <= 2), "{px:?} vs {c:?}");
        }
        let (num, den) = decoded[2].delay().numer_denom_ms();
        assert_eq!(num / den, 900);
        assert!(write_rgb8_gif(&path, 4, 3, &[vec![0; 5]], 100, 100).is_err());
        assert!(write_rgb8_gif(&path, 4, 3, &[], 100, 100).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
