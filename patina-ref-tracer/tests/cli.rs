//! End-to-end runs of the `patina` binary: it succeeds on a valid scene, writes what it says,
//! and fails with exit code 1 and one clear message on bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn patina() -> Command {
    Command::new(env!("CARGO_BIN_EXE_patina"))
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("patina-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn age_bakes_ages_renders_and_reports_timings() {
    let out = fresh_dir("age");
    let run = patina()
        .args(["age"])
        .arg(data("scene.toml"))
        .args(["--years", "0,3", "--spp", "2", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for f in [
        "age_0.png",
        "age_0.exr",
        "age_3.png",
        "contact_sheet.png",
        "geometry_quad.exr",
        "geometry_quad_incline.png",
        "thickness_object0_3y.exr",
    ] {
        assert!(out.join(f).is_file(), "missing {f}; stdout: {stdout}");
    }
    // The closing line of timings names every stage with rays, seconds and Mrays/s.
    let last = stdout.lines().last().unwrap_or_default();
    for stage in ["bake:", "age:", "render:", "Mrays/s"] {
        assert!(last.contains(stage), "{last}");
    }
    // The frame decodes and has the camera's size.
    let img = image::open(out.join("age_3.png")).unwrap();
    assert_eq!((img.width(), img.height()), (32, 24));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn errors_exit_non_zero_with_one_message() {
    let dir = fresh_dir("errors");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[camera]\nlook_from = [0, 0, 1]\nlook_at = [0, 0, 0]\nvfov = 30\nresolution = [8, 8]\nbogus = 1\n",
    )
    .unwrap();
    for (args, expect) in [
        (
            vec!["render".to_string(), bad.display().to_string()],
            "bad.toml:6",
        ),
        (
            vec![
                "render".to_string(),
                dir.join("missing.toml").display().to_string(),
            ],
            "missing.toml",
        ),
        (
            vec![
                "age".to_string(),
                data("scene.toml").display().to_string(),
                "--environment".to_string(),
                "moon".to_string(),
            ],
            "moon",
        ),
    ] {
        let run = patina().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.starts_with("patina: error: ") && stderr.contains(expect),
            "{stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
