//! Bad inputs that once got through (a panic, an abort, hours of work, a silent no-op or a
//! misleading message) now give one line naming the file, the field and the value.
//!
//! Each case runs the `patina` binary end to end on a mutated copy of the test scene
//! (`tests/data/scene.toml`: a UV-mapped quad and a sphere, aged in texture space).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use patina_ref_tracer::limits::{MAX_PIXELS, MAX_RAYS, MAX_SAMPLES};
use patina_ref_tracer::scene::Scene;

fn patina() -> Command {
    Command::new(env!("CARGO_BIN_EXE_patina"))
}

fn data(name: &str) -> PathBuf {
    // The tracer's test scene and mesh, shared with its own tests.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../patina-ref-tracer/tests/data")
        .join(name)
}

/// A fresh folder holding a copy of the test mesh.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("patina-bad-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(data("quad.obj"), dir.join("quad.obj")).unwrap();
    dir
}

/// The test scene with `from` replaced by `to` (which must occur), written into `dir`.
fn mutated(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(data("scene.toml")).unwrap();
    assert!(text.contains(from), "`{from}` is not in the test scene");
    let path = dir.join(name);
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

/// 1-based line of the first line of `path` that starts with `prefix`.
fn line_of(path: &Path, prefix: &str) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .position(|l| l.starts_with(prefix))
        .expect("prefix in file")
        + 1
}

fn run(args: &[&str], scene: &Path, rest: &[&str]) -> Output {
    patina().args(args).arg(scene).args(rest).output().unwrap()
}

/// Asserts a run failed with exit code 1 and exactly one line of stderr containing every one
/// of `needles`; returns that line.
fn one_line_error(out: &Output, needles: &[&str]) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "not one line: {stderr}");
    assert!(stderr.starts_with("patina: error: "), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "`{n}` missing from: {stderr}");
    }
    stderr
}

#[test]
fn huge_mesh_scales_are_refused_before_the_bvh_build() {
    // 1e30 and 1e25 panicked inside obvhs; 1e20 happened to survive for the corpus's mesh but
    // not for the quad (its BVH cost overflows f32 from 1e19 on).
    let dir = fresh_dir("scale");
    for s in ["1e30", "1e25", "1e20", "1e13"] {
        let scene = mutated(
            &dir,
            "scale.toml",
            "mesh = \"quad.obj\"",
            &format!("mesh = \"quad.obj\"\nscale = {s}"),
        );
        let line = line_of(&scene, "scale");
        for cmd in ["render", "bake"] {
            let out = run(&[cmd], &scene, &["-o", dir.join("o").to_str().unwrap()]);
            one_line_error(
                &out,
                &[
                    &format!("scale.toml:{line}:"),
                    "objects[0].scale",
                    &format!("scale = {s}"),
                    "1e12",
                ],
            );
        }
    }
    // A translation out of range is blamed on `translate`.
    let scene = mutated(
        &dir,
        "far.toml",
        "mesh = \"quad.obj\"",
        "mesh = \"quad.obj\"\ntranslate = [0, 5e12, 0]",
    );
    let out = run(
        &["render"],
        &scene,
        &["-o", dir.join("o.png").to_str().unwrap()],
    );
    one_line_error(&out, &["objects[0].translate", "5e12"]);
    // A scale so small that every triangle loses its area.
    let scene = mutated(
        &dir,
        "tiny.toml",
        "mesh = \"quad.obj\"",
        "mesh = \"quad.obj\"\nscale = 1e-30",
    );
    let out = run(
        &["render"],
        &scene,
        &["-o", dir.join("o.png").to_str().unwrap()],
    );
    one_line_error(&out, &["objects[0].scale", "1e-30", "zero area"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn huge_resolutions_and_map_sizes_are_refused_not_allocated() {
    let dir = fresh_dir("resolution");
    let scene = mutated(
        &dir,
        "res.toml",
        "resolution = [32, 24]",
        "resolution = [1000000000, 1000000000]",
    );
    let line = line_of(&scene, "resolution");
    // Render (an 8 GB film) and a screen-space bake (a 4e18 B map) both used to abort.
    let screen = mutated(
        &dir,
        "res_screen.toml",
        "resolution = [32, 24]",
        "resolution = [1000000000, 1000000000]",
    );
    let text = std::fs::read_to_string(&screen).unwrap();
    std::fs::write(
        &screen,
        text.replace("gutter = 2", "gutter = 2\nspace = \"screen\""),
    )
    .unwrap();
    for (cmd, path) in [("render", &scene), ("bake", &screen)] {
        let out = run(&[cmd], path, &["-o", dir.join("o").to_str().unwrap()]);
        let name = path.file_name().unwrap().to_str().unwrap();
        one_line_error(
            &out,
            &[
                &format!("{name}:{line}:"),
                "camera.resolution",
                "1000000000 x 1000000000",
                &MAX_PIXELS.to_string(),
            ],
        );
    }
    // The limit itself is allowed: 16384 x 16384 is exactly 2^28.
    assert_eq!(16384u64 * 16384, MAX_PIXELS);
    let scene = mutated(
        &dir,
        "map.toml",
        "map_size = [24, 24]",
        "map_size = [16385, 16384]",
    );
    let out = run(&["bake"], &scene, &["-o", dir.join("o").to_str().unwrap()]);
    one_line_error(&out, &["aging.map_size", "16385 x 16384", "texels"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sample_counts_and_work_beyond_the_limits_are_refused_with_the_numbers() {
    let dir = fresh_dir("work");
    let scene = mutated(
        &dir,
        "spp.toml",
        "gutter = 2",
        "gutter = 2\n\n[render]\nspp = 4294967295",
    );
    let out = run(
        &["render"],
        &scene,
        &["-o", dir.join("o.png").to_str().unwrap()],
    );
    one_line_error(
        &out,
        &[
            &format!("spp.toml:{}:", line_of(&scene, "spp")),
            "render.spp",
            "4294967295",
            &MAX_SAMPLES.to_string(),
        ],
    );
    // The same through the command line, for render and age.
    for cmd in ["render", "age"] {
        let out = run(
            &[cmd],
            &data("scene.toml"),
            &["--spp", "4294967295", "-o", dir.join("o").to_str().unwrap()],
        );
        one_line_error(&out, &["--spp", "4294967295"]);
    }
    // Allowed per pixel, but 32 x 24 pixels x 9 segments x 2^24 spp = 1.16e11 > 2^36: the
    // message carries the estimate, computed here independently.
    let spp = 1u64 << 24;
    let estimate = 32 * 24 * 9 * spp;
    assert!(estimate > MAX_RAYS);
    let out = run(
        &["render"],
        &data("scene.toml"),
        &[
            "--spp",
            &spp.to_string(),
            "-o",
            dir.join("o.png").to_str().unwrap(),
        ],
    );
    one_line_error(&out, &["--spp", &format!("{:.3e}", estimate as f64)]);

    let scene = mutated(
        &dir,
        "rays.toml",
        "exposure_rays = 16",
        "exposure_rays = 4294967295",
    );
    let out = run(&["bake"], &scene, &["-o", dir.join("o").to_str().unwrap()]);
    one_line_error(
        &out,
        &[
            &format!("rays.toml:{}:", line_of(&scene, "exposure_rays")),
            "aging.exposure_rays",
            "4294967295",
        ],
    );
    // 4096^2 texels x 2^20 rays = 1.76e13, far beyond 2^36.
    let scene = mutated(
        &dir,
        "bake_work.toml",
        "exposure_rays = 16",
        "exposure_rays = 1048576",
    );
    let text = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(
        &scene,
        text.replace("map_size = [24, 24]", "map_size = [4096, 4096]"),
    )
    .unwrap();
    let estimate = 4096u64 * 4096 * (1 << 20);
    let out = run(&["bake"], &scene, &["-o", dir.join("o").to_str().unwrap()]);
    one_line_error(
        &out,
        &["aging.exposure_rays", &format!("{:.3e}", estimate as f64)],
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn paths_and_ages_beyond_their_limits_are_refused_at_their_key() {
    let dir = fresh_dir("depth");
    let scene = mutated(
        &dir,
        "depth.toml",
        "gutter = 2",
        "gutter = 2\n\n[render]\nspp = 1\nmax_depth = 4294967295",
    );
    let out = run(
        &["render"],
        &scene,
        &["-o", dir.join("o.png").to_str().unwrap()],
    );
    one_line_error(
        &out,
        &[
            &format!("depth.toml:{}:", line_of(&scene, "max_depth")),
            "render.max_depth",
            "4294967295",
        ],
    );
    // patina-maps ages at most 10000 years; the scene file and --years say so up front.
    let scene = mutated(&dir, "years.toml", "years = [1]", "years = [1, 1e30]");
    let out = run(&["bake"], &scene, &["-o", dir.join("o").to_str().unwrap()]);
    one_line_error(
        &out,
        &[
            &format!("years.toml:{}:", line_of(&scene, "years")),
            "aging.years",
            "1e30",
            "10000",
        ],
    );
    for (cmd, years, shown) in [
        ("render", "1e30", "1e30"),
        ("age", "0,nan", "NaN"),
        ("render", "-1", "-1"),
    ] {
        let out = run(
            &[cmd],
            &data("scene.toml"),
            &[
                &format!("--years={years}"),
                "--spp",
                "1",
                "-o",
                dir.join("o").to_str().unwrap(),
            ],
        );
        one_line_error(&out, &["--years", shown]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bake_with_nothing_to_bake_is_an_error_and_writes_nothing() {
    let dir = fresh_dir("empty");
    let scene = dir.join("empty.toml");
    std::fs::write(
        &scene,
        "[camera]\nlook_from = [0, 2, 5]\nlook_at = [0, 0, 0]\nvfov = 40\nresolution = [8, 8]\n\n\
         [aging]\nenvironment = \"urban\"\nyears = [1]\n",
    )
    .unwrap();
    let out_dir = dir.join("maps");
    let out = run(&["bake"], &scene, &["-o", out_dir.to_str().unwrap()]);
    let line = one_line_error(&out, &["empty.toml", "aging.space", "no objects"]);
    assert!(
        !String::from_utf8_lossy(&out.stdout).contains("maps in"),
        "{line}"
    );
    assert!(!out_dir.exists());
    // Objects, but none aged: still nothing for a texture-space bake to write.
    let scene = mutated(
        &dir,
        "unaged.toml",
        "thickness = \"aging\"",
        "thickness = 1",
    );
    let out = run(&["bake"], &scene, &["-o", out_dir.to_str().unwrap()]);
    one_line_error(
        &out,
        &["unaged.toml", "aging.space", "none of the 2 objects"],
    );
    assert!(!out_dir.exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn truncated_toml_gives_one_line_with_line_and_column() {
    let dir = fresh_dir("truncated");
    let text = std::fs::read_to_string(data("scene.toml")).unwrap();
    // Cut inside a table header: `toml` says what it expected on a second line.
    let cut = text.find("[camera]").unwrap() + 5;
    let scene = dir.join("cut.toml");
    std::fs::write(&scene, &text[..cut]).unwrap();
    let out = run(&["render"], &scene, &[]);
    one_line_error(&out, &["cut.toml:2:", "invalid table header", "expected"]);
    // Every truncation that fails fails in one line naming the file.
    for cut in (1..text.len()).step_by(5) {
        if !text.is_char_boundary(cut) {
            continue;
        }
        std::fs::write(&scene, &text[..cut]).unwrap();
        let out = run(&["bake"], &scene, &["-o", dir.join("o").to_str().unwrap()]);
        if !out.status.success() {
            one_line_error(&out, &["cut.toml"]);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unwritable_outputs_say_write_or_create_with_the_path() {
    let dir = fresh_dir("unwritable");
    // A plain file where a directory is needed.
    let file = dir.join("a_file");
    std::fs::write(&file, "x").unwrap();
    let inside = file.join("x.png");
    let out = run(
        &["render"],
        &data("scene.toml"),
        &["--spp", "1", "-o", inside.to_str().unwrap()],
    );
    let line = one_line_error(&out, &["a_file", "cannot create directory"]);
    assert!(!line.contains("cannot read"), "{line}");
    for cmd in ["bake", "age"] {
        let out = run(
            &[cmd],
            &data("scene.toml"),
            &["-o", file.join("maps").to_str().unwrap()],
        );
        one_line_error(&out, &["a_file", "cannot create directory"]);
    }
    // A directory where the image should go: the rename into place fails.
    let taken = dir.join("taken.png");
    std::fs::create_dir_all(&taken).unwrap();
    let out = run(
        &["render"],
        &data("scene.toml"),
        &["--spp", "1", "-o", taken.to_str().unwrap()],
    );
    let line = one_line_error(&out, &["taken.png", "cannot write"]);
    assert!(!line.contains("cannot read"), "{line}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The format of a file from its first bytes.
fn magic(path: &Path) -> &'static str {
    let bytes = std::fs::read(path).unwrap();
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        "png"
    } else if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        "exr"
    } else {
        "other"
    }
}

#[test]
fn render_writes_each_format_once_under_its_own_name() {
    let dir = fresh_dir("formats");
    for (given, png, exr) in [
        ("x.exr", "x.png", "x.exr"),
        ("y.png", "y.png", "y.exr"),
        ("z", "z.png", "z.exr"),
    ] {
        let out = run(
            &["render"],
            &data("scene.toml"),
            &["--spp", "1", "-o", dir.join(given).to_str().unwrap()],
        );
        assert!(out.status.success(), "{out:?}");
        assert_eq!(magic(&dir.join(png)), "png", "{given}");
        assert_eq!(magic(&dir.join(exr)), "exr", "{given}");
    }
    // Nothing else: no file without an extension from `-o z`, no temporary files.
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["quad.obj", "x.exr", "x.png", "y.exr", "y.png", "z.exr", "z.png"]
    );
    // A format patina does not write is refused, and nothing is written.
    let out = run(
        &["render"],
        &data("scene.toml"),
        &["--spp", "1", "-o", dir.join("w.jpg").to_str().unwrap()],
    );
    one_line_error(&out, &["w.jpg", ".jpg", "-o"]);
    assert!(!dir.join("w.jpg").exists() && !dir.join("w.png").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn non_finite_and_extreme_numbers_in_any_field_are_errors_or_harmless() {
    // Every number of the test scene, replaced in turn by values that break naive parsers:
    // either the scene is refused in one line naming the file and the line, or it loads and its
    // world builds (the BVH build is what panicked before).
    let text = std::fs::read_to_string(data("scene.toml")).unwrap();
    let dir = fresh_dir("numbers");
    let path = dir.join("n.toml");
    let numbers: Vec<(usize, usize)> = {
        let b = text.as_bytes();
        let mut v = Vec::new();
        let mut i = 0;
        while i < b.len() {
            let starts = (b[i].is_ascii_digit() || b[i] == b'-')
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
            let comment = text[..i].rsplit('\n').next().unwrap_or("").contains('#');
            if starts && !comment {
                let mut j = i + 1;
                while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                    j += 1;
                }
                if text[i..j].chars().any(|c| c.is_ascii_digit()) {
                    v.push((i, j));
                }
                i = j;
            } else {
                i += 1;
            }
        }
        v
    };
    assert!(numbers.len() > 20, "{}", numbers.len());
    let mut refused = 0;
    for &(a, b) in &numbers {
        let line = text[..a].matches('\n').count() + 1;
        for v in [
            "nan", "inf", "-inf", "1e39", "3e38", "-3e38", "1e30", "1e-30", "0", "-1",
        ] {
            let t = format!("{}{v}{}", &text[..a], &text[b..]);
            std::fs::write(&path, &t).unwrap();
            match Scene::load(&path) {
                Ok(s) => {
                    let _ = s.build_world();
                }
                Err(e) => {
                    refused += 1;
                    let msg = e.to_string();
                    assert_eq!(msg.lines().count(), 1, "{v} at line {line}: {msg}");
                    let loc = e.location().expect("a location");
                    assert!(loc.path.ends_with("n.toml"), "{msg}");
                    assert!(loc.line.is_some(), "{v} at line {line}: {msg}");
                }
            }
        }
    }
    assert!(refused > numbers.len(), "only {refused} refusals");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ray_files_with_far_geometry_or_huge_colours_are_refused_at_the_line() {
    let dir = fresh_dir("ray");
    let camera = "#camera 0 1 6  0 0 -1  0 1 0  0.4\n";
    for (body, line, needle) in [
        ("#vertex 1e30 0 0  0 1 0  0 0\n", 2, "#vertex px py pz"),
        ("#shape_sphere -1  0 0 0  3e38\n", 2, "#shape_sphere r"),
        (
            "#light_point 1 1 1  0 2e12 0  1 0 0\n",
            2,
            "#light_point px py pz",
        ),
        ("#background 3e38 1 1\n", 2, "#background"),
    ] {
        let path = dir.join("far.ray");
        std::fs::write(&path, format!("{camera}{body}")).unwrap();
        let out = run(
            &["render"],
            &path,
            &["-o", dir.join("o.png").to_str().unwrap()],
        );
        one_line_error(&out, &[&format!("far.ray:{line}"), needle]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unknown_fit_option_value_is_refused_before_the_texture_is_read() {
    let dir = fresh_dir("fit-gloss");
    let out_dir = dir.join("fit");
    // The texture does not exist either: the option is checked first, and nothing is written.
    let out = patina()
        .args(["fit", "missing.png", "--gloss", "shiny", "-o"])
        .arg(&out_dir)
        .output()
        .unwrap();
    one_line_error(&out, &["--gloss", "shiny", "included, excluded"]);
    assert!(!out_dir.exists());
}
