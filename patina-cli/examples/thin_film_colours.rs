//! The interference colours of a young tarnish: Cu₂O (Palik's `n, k`) on copper (Johnson &
//! Christy's), 0 to 300 nm, as `patina_core::optics::film_table` computes them (per-band Airy
//! reflectance integrated to linear sRGB), shown through the library's display transform.
//! Rows: a uniform film seen along the normal and at 60°, and a rough one (thickness spread
//! σ = 0.2 d) along the normal, whose colours fade as it thickens.
//!
//! ```text
//! cargo run --release -p patina-cli --example thin_film_colours -- docs/thin_film_colours.png
//! ```

use std::path::PathBuf;

use patina_cli::sheet::Canvas;
use patina_core::optics::film_table::FilmTable;
use patina_core::optics::measured;
use patina_ref_tracer::render::display::display_srgb8;

const WIDTH: u32 = 900;
const ROW: u32 = 70;
const LEFT: u32 = 240;
const TOP: u32 = 40;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/thin_film_colours.png"), PathBuf::from);
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let (cu2o, cu) = (measured::cuprite_nk(), measured::copper_johnson_christy());
    let uniform = FilmTable::new(&cu2o, &cu, 0.0);
    let rough = FilmTable::new(&cu2o, &cu, 0.2);
    let rows = [
        ("uniform, 0 deg", &uniform, 1.0f32),
        ("uniform, 60 deg", &uniform, 0.5),
        ("rough, 0 deg", &rough, 1.0),
    ];
    let height = TOP + ROW * rows.len() as u32 + 60;
    let mut canvas = Canvas::new(WIDTH, height, [24, 24, 24]);
    canvas.text(
        12,
        12,
        "CU2O ON COPPER: FILM THICKNESS 0-300 NM",
        2,
        [230, 230, 230],
    );
    let strip = WIDTH - LEFT - 20;
    for (r, (label, table, cos)) in rows.iter().enumerate() {
        let y0 = TOP + ROW * r as u32;
        canvas.text(12, i64::from(y0 + ROW / 2 - 6), label, 2, [230, 230, 230]);
        for x in 0..strip {
            let d = FilmTable::max_thickness_nm() * x as f32 / (strip - 1) as f32;
            let c = display_srgb8(table.reflectance(d, *cos), 1.0);
            for y in y0 + 6..y0 + ROW - 6 {
                canvas.put(i64::from(LEFT + x), i64::from(y), c);
            }
        }
    }
    let axis = TOP + ROW * rows.len() as u32 + 8;
    for nm in (0..=300).step_by(50) {
        let x = LEFT + (strip - 1) * nm / 300;
        for y in axis..axis + 8 {
            canvas.put(i64::from(x), i64::from(y), [230, 230, 230]);
        }
        let label = format!("{nm}");
        let w = Canvas::text_width(&label, 2);
        canvas.text(
            i64::from(x) - i64::from(w / 2),
            i64::from(axis + 14),
            &label,
            2,
            [230, 230, 230],
        );
    }
    canvas.write_png(&out)?;
    println!("{}", out.display());
    Ok(())
}
