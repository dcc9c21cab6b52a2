//! Golden-image comparison for the integration tests.
//!
//! A golden image is a small PNG under `tests/golden/`. A render matches it when
//! - at most `max_bad_fraction` of the 8-bit channel values differ by more than `tau`, and
//! - the RMSE over all channels (in 8-bit units) is at most `max_rmse`.
//!
//! Goldens are written only when `PATINA_BLESS=1`; a missing golden fails the test. On failure
//! the actual image and an amplified difference image are written under
//! `target/golden-failures/` and the metrics are printed.
#![allow(dead_code)]

use std::path::PathBuf;

/// Pass/fail thresholds of a golden comparison.
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    /// A channel is "bad" when it differs by more than this (8-bit units).
    pub tau: u8,
    /// Largest allowed fraction of bad channels.
    pub max_bad_fraction: f64,
    /// Largest allowed RMSE (8-bit units).
    pub max_rmse: f64,
}

/// The default for path-traced goldens: Monte Carlo noise is identical run to run (the renders
/// are deterministic), so these margins absorb only floating-point differences between
/// platforms and compilers: 1% of channels may be off by more than 8 levels, RMSE <= 3 levels.
pub const RENDER_TOLERANCE: Tolerance = Tolerance {
    tau: 8,
    max_bad_fraction: 0.01,
    max_rmse: 3.0,
};

/// Metrics of one comparison.
#[derive(Clone, Copy, Debug)]
pub struct Metrics {
    /// Fraction of channels off by more than `tau`.
    pub bad_fraction: f64,
    /// RMSE in 8-bit units.
    pub rmse: f64,
    /// Largest single-channel difference.
    pub max_diff: u8,
}

fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Compares `rgb` (`width x height`, 8-bit sRGB) with `tests/golden/<name>.png`.
pub fn assert_golden(name: &str, width: u32, height: u32, rgb: &[u8], tol: Tolerance) {
    let golden_path = workspace_root()
        .join("tests/golden")
        .join(format!("{name}.png"));
    if std::env::var("PATINA_BLESS").as_deref() == Ok("1") {
        std::fs::create_dir_all(golden_path.parent().unwrap()).unwrap();
        image::save_buffer(&golden_path, rgb, width, height, image::ColorType::Rgb8).unwrap();
        eprintln!("blessed {}", golden_path.display());
        return;
    }
    let golden = match image::open(&golden_path) {
        Ok(img) => img.to_rgb8(),
        Err(e) => {
            let actual = write_failure(name, width, height, rgb, None);
            panic!(
                "golden {} is missing or unreadable ({e}); actual image written to {}; \
                 run with PATINA_BLESS=1 to create it",
                golden_path.display(),
                actual.display()
            );
        }
    };
    assert_eq!(
        (golden.width(), golden.height()),
        (width, height),
        "golden {} has a different size",
        golden_path.display()
    );
    let m = compare(golden.as_raw(), rgb, tol.tau);
    if m.bad_fraction > tol.max_bad_fraction || m.rmse > tol.max_rmse {
        let actual = write_failure(name, width, height, rgb, Some(golden.as_raw()));
        panic!(
            "{name}: {:.3}% of channels off by > {} (max {:.3}%), RMSE {:.3} (max {:.3}), largest \
             difference {}; actual and difference images under {}",
            m.bad_fraction * 100.0,
            tol.tau,
            tol.max_bad_fraction * 100.0,
            m.rmse,
            tol.max_rmse,
            m.max_diff,
            actual.parent().unwrap().display()
        );
    }
    eprintln!(
        "{name}: {:.3}% channels > {}, RMSE {:.3}, max diff {}",
        m.bad_fraction * 100.0,
        tol.tau,
        m.rmse,
        m.max_diff
    );
}

/// The metrics of `actual` against `expected`.
pub fn compare(expected: &[u8], actual: &[u8], tau: u8) -> Metrics {
    assert_eq!(expected.len(), actual.len());
    let mut bad = 0usize;
    let mut sq = 0f64;
    let mut max_diff = 0u8;
    for (&e, &a) in expected.iter().zip(actual) {
        let d = e.abs_diff(a);
        max_diff = max_diff.max(d);
        if d > tau {
            bad += 1;
        }
        sq += f64::from(d) * f64::from(d);
    }
    let n = expected.len().max(1) as f64;
    Metrics {
        bad_fraction: bad as f64 / n,
        rmse: (sq / n).sqrt(),
        max_diff,
    }
}

fn write_failure(name: &str, w: u32, h: u32, rgb: &[u8], golden: Option<&[u8]>) -> PathBuf {
    let dir = workspace_root().join("target/golden-failures");
    std::fs::create_dir_all(&dir).unwrap();
    let actual = dir.join(format!("{name}.actual.png"));
    image::save_buffer(&actual, rgb, w, h, image::ColorType::Rgb8).unwrap();
    if let Some(g) = golden {
        // Differences amplified 8x so small errors are visible.
        let diff: Vec<u8> = g
            .iter()
            .zip(rgb)
            .map(|(&a, &b)| a.abs_diff(b).saturating_mul(8))
            .collect();
        image::save_buffer(
            dir.join(format!("{name}.diff.png")),
            &diff,
            w,
            h,
            image::ColorType::Rgb8,
        )
        .unwrap();
    }
    actual
}
