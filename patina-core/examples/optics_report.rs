//! Prints the colours `patina_core::optics` computes from the shipped measurements, one
//! quantity per line (`name<TAB>v1<TAB>v2<TAB>v3`), for `tools/optics/check_optics.py` to
//! recompute with an independent CIE integration (colour-science).
//!
//! ```text
//! cargo run -p patina-core --example optics_report
//! ```

use patina_core::bsdf::fresnel;
use patina_core::materials;
use patina_core::optics::film_table::FilmTable;
use patina_core::optics::{cie, measured};

fn line(name: &str, v: [f64; 3]) {
    println!("{name}\t{:.6}\t{:.6}\t{:.6}", v[0], v[1], v[2]);
}

fn main() {
    let srgb = |v: patina_core::glam::Vec3| v.to_array().map(f64::from);
    let jc = measured::copper_johnson_christy();
    let f0 = fresnel::conductor(1.0, jc.n, jc.k);
    line("copper_jc_f0_srgb", srgb(cie::to_srgb(&f0)));
    let c = materials::copper();
    line(
        "copper_preset_f0_srgb",
        srgb(fresnel::conductor(1.0, c.eta, c.k)),
    );
    for (name, r) in [
        ("cuprite_usgs", measured::cuprite_usgs_hs127_3b()),
        ("malachite_usgs", measured::malachite_usgs_hs254_3b()),
    ] {
        line(&format!("{name}_srgb"), srgb(cie::to_srgb(&r)));
        line(&format!("{name}_lab"), cie::lab(cie::xyz(&r)));
    }
    // Cu₂O (Palik) on copper (Johnson & Christy), a uniform film: thickness node i (5 nm
    // steps) and cosine node j (eighths).
    let film = FilmTable::new(&measured::cuprite_nk(), &jc, 0.0);
    for (i, j) in [
        (0, 8),
        (4, 8),
        (10, 8),
        (16, 8),
        (24, 8),
        (30, 8),
        (12, 4),
        (20, 2),
        (40, 6),
    ] {
        line(
            &format!("film_{}nm_cos{}/8", 5 * i, j),
            srgb(film.node(i, j)),
        );
    }
}
