//! Labelled contact sheets: frames side by side, each with a caption, and a footer line (for
//! credits), as one sRGB image.
//!
//! Text uses a built-in 5x7 pixel font (uppercase letters, digits and a little punctuation;
//! lowercase is drawn as uppercase), scaled by an integer factor, so no font file or font crate
//! is needed.

use std::path::Path;

use patina_ref_tracer::error::{Error, Result};

use patina_ref_tracer::render::film::write_rgb8_png;

/// Glyphs of the 5x7 font, one string of 7 rows of 5 columns each ('#' = ink).
fn glyph(c: char) -> [&'static str; 7] {
    match c.to_ascii_uppercase() {
        'A' => [
            " ### ", "#   #", "#   #", "#####", "#   #", "#   #", "#   #",
        ],
        'B' => [
            "#### ", "#   #", "#   #", "#### ", "#   #", "#   #", "#### ",
        ],
        'C' => [
            " ### ", "#   #", "#    ", "#    ", "#    ", "#   #", " ### ",
        ],
        'D' => [
            "#### ", "#   #", "#   #", "#   #", "#   #", "#   #", "#### ",
        ],
        'E' => [
            "#####", "#    ", "#    ", "#### ", "#    ", "#    ", "#####",
        ],
        'F' => [
            "#####", "#    ", "#    ", "#### ", "#    ", "#    ", "#    ",
        ],
        'G' => [
            " ### ", "#   #", "#    ", "# ###", "#   #", "#   #", " ####",
        ],
        'H' => [
            "#   #", "#   #", "#   #", "#####", "#   #", "#   #", "#   #",
        ],
        'I' => [
            " ### ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ",
        ],
        'J' => [
            "  ###", "   # ", "   # ", "   # ", "   # ", "#  # ", " ##  ",
        ],
        'K' => [
            "#   #", "#  # ", "# #  ", "##   ", "# #  ", "#  # ", "#   #",
        ],
        'L' => [
            "#    ", "#    ", "#    ", "#    ", "#    ", "#    ", "#####",
        ],
        'M' => [
            "#   #", "## ##", "# # #", "# # #", "#   #", "#   #", "#   #",
        ],
        'N' => [
            "#   #", "#   #", "##  #", "# # #", "#  ##", "#   #", "#   #",
        ],
        'O' => [
            " ### ", "#   #", "#   #", "#   #", "#   #", "#   #", " ### ",
        ],
        'P' => [
            "#### ", "#   #", "#   #", "#### ", "#    ", "#    ", "#    ",
        ],
        'Q' => [
            " ### ", "#   #", "#   #", "#   #", "# # #", "#  # ", " ## #",
        ],
        'R' => [
            "#### ", "#   #", "#   #", "#### ", "# #  ", "#  # ", "#   #",
        ],
        'S' => [
            " ####", "#    ", "#    ", " ### ", "    #", "    #", "#### ",
        ],
        'T' => [
            "#####", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ",
        ],
        'U' => [
            "#   #", "#   #", "#   #", "#   #", "#   #", "#   #", " ### ",
        ],
        'V' => [
            "#   #", "#   #", "#   #", "#   #", "#   #", " # # ", "  #  ",
        ],
        'W' => [
            "#   #", "#   #", "#   #", "# # #", "# # #", "# # #", " # # ",
        ],
        'X' => [
            "#   #", "#   #", " # # ", "  #  ", " # # ", "#   #", "#   #",
        ],
        'Y' => [
            "#   #", "#   #", " # # ", "  #  ", "  #  ", "  #  ", "  #  ",
        ],
        'Z' => [
            "#####", "    #", "   # ", "  #  ", " #   ", "#    ", "#####",
        ],
        '0' => [
            " ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### ",
        ],
        '1' => [
            "  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### ",
        ],
        '2' => [
            " ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####",
        ],
        '3' => [
            "#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### ",
        ],
        '4' => [
            "   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # ",
        ],
        '5' => [
            "#####", "#    ", "#### ", "    #", "    #", "#   #", " ### ",
        ],
        '6' => [
            "  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### ",
        ],
        '7' => [
            "#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   ",
        ],
        '8' => [
            " ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### ",
        ],
        '9' => [
            " ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  ",
        ],
        '.' => [
            "     ", "     ", "     ", "     ", "     ", " ##  ", " ##  ",
        ],
        ',' => [
            "     ", "     ", "     ", "     ", " ##  ", "  #  ", " #   ",
        ],
        ':' => [
            "     ", " ##  ", " ##  ", "     ", " ##  ", " ##  ", "     ",
        ],
        '-' => [
            "     ", "     ", "     ", "#####", "     ", "     ", "     ",
        ],
        '+' => [
            "     ", "  #  ", "  #  ", "#####", "  #  ", "  #  ", "     ",
        ],
        '/' => [
            "    #", "    #", "   # ", "  #  ", " #   ", "#    ", "#    ",
        ],
        '(' => [
            "   # ", "  #  ", " #   ", " #   ", " #   ", "  #  ", "   # ",
        ],
        ')' => [
            " #   ", "  #  ", "   # ", "   # ", "   # ", "  #  ", " #   ",
        ],
        '%' => [
            "##   ", "##  #", "   # ", "  #  ", " #   ", "#  ##", "   ##",
        ],
        '=' => [
            "     ", "     ", "#####", "     ", "#####", "     ", "     ",
        ],
        '\'' => [
            "  #  ", "  #  ", " #   ", "     ", "     ", "     ", "     ",
        ],
        'µ' => [
            "     ", "     ", "#   #", "#   #", "#   #", "#### ", "#    ",
        ],
        ' ' => ["     "; 7],
        _ => [
            "#####", "#   #", "#   #", "#   #", "#   #", "#   #", "#####",
        ],
    }
}

/// An 8-bit sRGB canvas.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Canvas {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `background`.
    #[must_use]
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Self {
        Canvas {
            width,
            height,
            rgb: background
                .iter()
                .copied()
                .cycle()
                .take(width as usize * height as usize * 3)
                .collect(),
        }
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The RGB bytes, row-major.
    #[must_use]
    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }

    /// Sets one pixel (ignored outside the canvas).
    #[inline]
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.width && (y as u32) < self.height {
            let i = (y as usize * self.width as usize + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Copies a `w x h` RGB image with its top-left corner at `(x, y)`.
    pub fn blit(&mut self, x: i64, y: i64, w: u32, h: u32, rgb: &[u8]) -> Result<()> {
        if rgb.len() != w as usize * h as usize * 3 {
            return Err(Error::invalid(
                "image",
                format!("{} bytes for a {w}x{h} RGB image", rgb.len()),
            ));
        }
        for j in 0..h as usize {
            for i in 0..w as usize {
                let k = (j * w as usize + i) * 3;
                self.put(x + i as i64, y + j as i64, [rgb[k], rgb[k + 1], rgb[k + 2]]);
            }
        }
        Ok(())
    }

    /// Draws `text` with its top-left corner at `(x, y)`, each font pixel `scale` pixels wide.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: u32, colour: [u8; 3]) {
        let s = i64::from(scale.max(1));
        for (n, c) in text.chars().enumerate() {
            let ox = x + n as i64 * 6 * s;
            for (row, bits) in glyph(c).iter().enumerate() {
                for (col, b) in bits.bytes().enumerate() {
                    if b == b'#' {
                        for dy in 0..s {
                            for dx in 0..s {
                                self.put(ox + col as i64 * s + dx, y + row as i64 * s + dy, colour);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Width in pixels of `text` drawn at `scale`.
    #[must_use]
    pub fn text_width(text: &str, scale: u32) -> u32 {
        (text.chars().count() as u32 * 6).saturating_sub(1) * scale.max(1)
    }

    /// Writes the canvas as a PNG, atomically.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        write_rgb8_png(path, self.width, self.height, &self.rgb)
    }
}

/// Lays out equally sized frames in a grid with a caption under each and a footer.
///
/// `frames` are `(rgb bytes, caption)`, all `cell_w x cell_h`.
pub fn contact_sheet(
    frames: &[(Vec<u8>, String)],
    cell_w: u32,
    cell_h: u32,
    columns: u32,
    title: &str,
    footer: &str,
) -> Result<Canvas> {
    if frames.is_empty() || columns == 0 {
        return Err(Error::invalid(
            "contact sheet",
            "needs at least one frame and column",
        ));
    }
    let scale = (cell_w / 128).clamp(1, 3);
    let line = 7 * scale + 6 * scale;
    let pad = 4 * scale;
    let columns = columns.min(frames.len() as u32);
    let rows = (frames.len() as u32).div_ceil(columns);
    let width = columns * (cell_w + pad) + pad;
    let height = line + rows * (cell_h + line + pad) + pad + line;
    let mut canvas = Canvas::new(width, height, [24, 24, 24]);
    let ink = [235, 235, 235];
    canvas.text(i64::from(pad), i64::from(pad), title, scale, ink);
    for (n, (rgb, caption)) in frames.iter().enumerate() {
        let (c, r) = (n as u32 % columns, n as u32 / columns);
        let x = pad + c * (cell_w + pad);
        let y = line + pad + r * (cell_h + line + pad);
        canvas.blit(i64::from(x), i64::from(y), cell_w, cell_h, rgb)?;
        let tw = Canvas::text_width(caption, scale);
        let tx = i64::from(x) + (i64::from(cell_w) - i64::from(tw)) / 2;
        canvas.text(tx, i64::from(y + cell_h + 3 * scale), caption, scale, ink);
    }
    canvas.text(
        i64::from(pad),
        i64::from(height - line),
        footer,
        scale.saturating_sub(1).max(1),
        [170, 170, 170],
    );
    Ok(canvas)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_glyph_is_five_by_seven() {
        for c in (' '..='~').chain(['µ']) {
            for row in glyph(c) {
                assert_eq!(row.len(), 5, "{c:?}");
            }
        }
        // Distinct glyphs for the characters captions use.
        let chars: Vec<char> = "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789".chars().collect();
        for (i, a) in chars.iter().enumerate() {
            for b in &chars[i + 1..] {
                assert_ne!(glyph(*a), glyph(*b), "{a} and {b} look alike");
            }
        }
    }

    #[test]
    fn text_draws_ink_where_the_glyph_has_it() {
        let mut c = Canvas::new(12, 7, [0, 0, 0]);
        c.text(0, 0, "L1", 1, [255, 255, 255]);
        let px = |x: usize, y: usize| c.rgb()[(y * 12 + x) * 3];
        assert_eq!(px(0, 0), 255); // L's stem
        assert_eq!(px(4, 0), 0);
        assert_eq!(px(4, 6), 255); // L's foot
        assert_eq!(px(8, 0), 255); // 1's top, second glyph at x = 6
    }

    #[test]
    fn sheet_places_frames_and_rejects_bad_sizes() {
        let red = [200u8, 0, 0].repeat(4 * 4);
        let frames = vec![(red.clone(), "0 Y".to_string()), (red, "5 Y".to_string())];
        let sheet = contact_sheet(&frames, 4, 4, 2, "T", "CREDIT").unwrap();
        assert!(sheet.rgb().chunks(3).any(|p| p == [200, 0, 0]));
        let bad = vec![(vec![0u8; 5], "x".to_string())];
        assert!(contact_sheet(&bad, 4, 4, 1, "", "").is_err());
    }
}
