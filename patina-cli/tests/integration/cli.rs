//! End-to-end runs of the `patina` binary: it succeeds on a valid scene, writes what it says,
//! and fails with exit code 1 and one clear message on bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn patina() -> Command {
    Command::new(env!("CARGO_BIN_EXE_patina"))
}

fn data(name: &str) -> PathBuf {
    // The tracer's test scene and mesh, shared with its own tests.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../patina-ref-tracer/tests/data")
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
        "thickness_quad_3y.exr",
    ] {
        assert!(out.join(f).is_file(), "missing {f}; stdout: {stdout}");
    }
    // Thickness maps are named after the object, as geometry maps are; the index name of
    // earlier releases still reads the same map.
    let legacy = std::fs::read(out.join("thickness_object0_3y.exr")).unwrap();
    assert_eq!(
        legacy,
        std::fs::read(out.join("thickness_quad_3y.exr")).unwrap()
    );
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

fn run_ok(args: &[&std::ffi::OsStr]) -> String {
    let run = patina().args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{args:?}\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    stdout
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

/// The test scene with its `[aging]` table replaced by `aging` (mesh path made absolute).
fn scene_with_aging(dir: &Path, aging: &str) -> PathBuf {
    let text = std::fs::read_to_string(data("scene.toml")).unwrap();
    let head = &text[..text.find("[aging]").unwrap()];
    let head = head.replace(
        "mesh = \"quad.obj\"",
        &format!("mesh = {:?}", data("quad.obj").display().to_string()),
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, format!("{head}{aging}")).unwrap();
    path
}

fn layer_bits(path: &Path) -> (Vec<String>, Vec<Vec<u32>>) {
    let (maps, names) = patina_maps::io::read_layer_maps_exr(path).unwrap();
    let bits = (0..maps.layer_count())
        .map(|l| {
            maps.layer_map(l)
                .into_vec()
                .into_iter()
                .map(f32::to_bits)
                .collect()
        })
        .collect();
    (names, bits)
}

const PROGRAM_AGING: &str = r#"[aging]
seed = 5
map_size = [24, 24]
exposure_rays = 16
max_distance = 10
gutter = 2
program = [
  { layer = "cuprite", grow = "steady", rate = 0.05, steps = 20, scaling = "incline*exposure" },
  { layer = "brochantite", grow = "random_deposition", factor = 3, amount = 0.5, relax = 2, scaling = "incline*shelter" },
  { op = "polish", level = 1.2 },
]
"#;

#[test]
fn maps_commands_step_by_step_reproduce_the_scene_program() {
    let dir = fresh_dir("maps-steps");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = scene_with_aging(&dir, PROGRAM_AGING);
    // The one-command pipeline.
    let age_out = dir.join("age");
    let stdout = run_ok(&[
        os("age"),
        scene.as_os_str(),
        os("--spp"),
        os("1"),
        os("-o"),
        age_out.as_os_str(),
    ]);
    assert!(stdout.contains("frames"), "{stdout}");
    let piped = age_out.join("thickness_object0_program.exr");
    // The same by hand: bake, grow, grow, polish, each as step i of seed 5.
    let by_hand = dir.join("hand");
    run_ok(&[
        os("maps"),
        os("bake"),
        scene.as_os_str(),
        os("-o"),
        by_hand.as_os_str(),
    ]);
    let geom = by_hand.join("geometry_quad.exr");
    let (a, b, c) = (
        by_hand.join("a.exr"),
        by_hand.join("b.exr"),
        by_hand.join("c.exr"),
    );
    let common = |step: &str| {
        vec![
            os("-g").to_owned(),
            geom.as_os_str().to_owned(),
            os("--seed").to_owned(),
            os("5").to_owned(),
            os("--step").to_owned(),
            os(step).to_owned(),
        ]
    };
    let mut args: Vec<std::ffi::OsString> = vec!["maps".into(), "grow".into(), "steady".into()];
    args.extend(common("0"));
    for s in [
        "-o",
        a.to_str().unwrap(),
        "--layer",
        "cuprite",
        "--rate",
        "0.05",
        "--steps",
        "20",
        "--scaling",
        "incline*exposure",
    ] {
        args.push(s.into());
    }
    run_ok(&args.iter().map(|s| s.as_os_str()).collect::<Vec<_>>());
    let mut args: Vec<std::ffi::OsString> =
        vec!["maps".into(), "grow".into(), "random_deposition".into()];
    args.extend(common("1"));
    for s in [
        "-i",
        a.to_str().unwrap(),
        "-o",
        b.to_str().unwrap(),
        "--layer",
        "brochantite",
        "--factor",
        "3",
        "--amount",
        "0.5",
        "--relax",
        "2",
        "--scaling",
        "incline*shelter",
    ] {
        args.push(s.into());
    }
    run_ok(&args.iter().map(|s| s.as_os_str()).collect::<Vec<_>>());
    let mut args: Vec<std::ffi::OsString> = vec!["maps".into(), "op".into(), "polish".into()];
    args.extend(common("2"));
    for s in [
        "-i",
        b.to_str().unwrap(),
        "-o",
        c.to_str().unwrap(),
        "--level",
        "1.2",
    ] {
        args.push(s.into());
    }
    run_ok(&args.iter().map(|s| s.as_os_str()).collect::<Vec<_>>());

    let (names, piped_bits) = layer_bits(&piped);
    assert_eq!(names, ["cuprite", "brochantite"]);
    let (hand_names, hand_bits) = layer_bits(&c);
    assert_eq!(hand_names, names);
    assert!(
        hand_bits == piped_bits,
        "step-by-step maps differ from `patina age`"
    );
    // Polish capped every total at 1.2 µm, and both layers grew somewhere.
    let (maps, _) = patina_maps::io::read_layer_maps_exr(&c).unwrap();
    assert!(maps.totals().as_slice().iter().all(|&t| t <= 1.2 + 1e-6));
    assert!(maps.layer_map(0).mean() > 0.0 && maps.layer_map(1).mean() > 0.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn maps_convert_round_trips_within_the_stated_quantisation_and_show_writes_a_png() {
    let dir = fresh_dir("maps-convert");
    std::fs::create_dir_all(&dir).unwrap();
    // A 16x8 stack with known values and geometry, written with patina-maps directly.
    let inc = patina_maps::Map::from_fn(16, 8, |x, _| x as f32 / 7.5 - 1.0);
    let exp = patina_maps::Map::from_fn(16, 8, |_, y| y as f32 / 7.0);
    let geom =
        patina_maps::GeomMaps::new(inc, exp, patina_maps::Map::new(16, 8, true), None).unwrap();
    let mut layers = patina_maps::LayerMaps::new(16, 8, 2);
    for y in 0..8 {
        for x in 0..16 {
            layers.set(0, x, y, 0.37 * x as f32);
            layers.set(1, x, y, 7.9 * y as f32 + 0.013 * x as f32);
        }
    }
    let (g, l) = (dir.join("g.exr"), dir.join("l.exr"));
    patina_maps::io::write_geom_maps_exr(&g, &geom).unwrap();
    patina_maps::io::write_layer_maps_exr(&l, &layers, &["cuprite", "atacamite"]).unwrap();
    let stem = dir.join("rgb");
    let out = run_ok(&[
        os("maps"),
        os("convert"),
        l.as_os_str(),
        os("-g"),
        g.as_os_str(),
        os("-o"),
        stem.as_os_str(),
    ]);
    assert!(
        out.contains("0.5 µm") && out.contains("error <= 0.25 µm"),
        "{out}"
    );
    let back = dir.join("back.exr");
    let g2 = dir.join("g2.exr");
    run_ok(&[
        os("maps"),
        os("convert"),
        dir.join("rgb_cuprite.png").as_os_str(),
        dir.join("rgb_atacamite.png").as_os_str(),
        os("-o"),
        back.as_os_str(),
        os("--geometry-out"),
        g2.as_os_str(),
    ]);
    let (maps, names) = patina_maps::io::read_layer_maps_exr(&back).unwrap();
    assert_eq!(names, ["cuprite", "atacamite"]);
    for l in 0..2 {
        for y in 0..8 {
            for x in 0..16 {
                let (a, b) = (layers.get(l, x, y), maps.get(l, x, y));
                assert!(
                    (a - b).abs() <= 0.25 + 1e-5,
                    "layer {l} ({x},{y}): {a} -> {b}"
                );
            }
        }
    }
    let geom2 = patina_maps::io::read_geom_maps_exr(&g2).unwrap();
    for i in 0..16 * 8 {
        assert!(
            (geom.incline.as_slice()[i] - geom2.incline.as_slice()[i]).abs() <= 1.0 / 255.0 + 1e-6
        );
        assert!(
            (geom.exposure.as_slice()[i] - geom2.exposure.as_slice()[i]).abs()
                <= 0.5 / 255.0 + 1e-6
        );
    }
    // Show: a false-colour PNG of the map's size; the brightest texel is the thickest.
    let png = dir.join("show.png");
    let out = run_ok(&[
        os("maps"),
        os("show"),
        back.as_os_str(),
        os("--channel"),
        os("atacamite"),
        os("-o"),
        png.as_os_str(),
    ]);
    assert!(out.contains("pale yellow"), "{out}");
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (16, 8));
    let luma = |x, y| {
        img.get_pixel(x, y)
            .0
            .iter()
            .map(|&c| u32::from(c))
            .sum::<u32>()
    };
    assert!(luma(15, 7) > luma(0, 0), "thick should be brighter");
    // Too thick for 255 levels of 0.5 µm: an error, not a clipped file.
    let mut thick = patina_maps::LayerMaps::new(16, 8, 1);
    thick.set(0, 3, 3, 200.0);
    let t = dir.join("thick.exr");
    patina_maps::io::write_layer_maps_exr(&t, &thick, &["cuprite"]).unwrap();
    let run = patina()
        .args([
            os("maps"),
            os("convert"),
            t.as_os_str(),
            os("-g"),
            g.as_os_str(),
            os("-o"),
            stem.as_os_str(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("200"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn maps_and_program_errors_exit_non_zero_with_one_message() {
    let dir = fresh_dir("maps-errors");
    std::fs::create_dir_all(&dir).unwrap();
    let program = dir.join("p.toml");
    std::fs::write(
        &program,
        "program = [\n  { op = \"polish\", level = 1, shine = 2 },\n]\n",
    )
    .unwrap();
    let g = dir.join("none.exr");
    for (args, expect) in [
        (
            vec![
                "age".to_string(),
                data("scene.toml").display().to_string(),
                "--program".into(),
                program.display().to_string(),
            ],
            "p.toml:2",
        ),
        (
            vec![
                "maps".into(),
                "op".into(),
                "polish".into(),
                "-g".into(),
                g.display().to_string(),
                "-o".into(),
                "x.exr".into(),
                "--level".into(),
                "-3".into(),
            ],
            "--level",
        ),
        (
            vec![
                "maps".into(),
                "grow".into(),
                "dla".into(),
                "-g".into(),
                g.display().to_string(),
                "-o".into(),
                "x.exr".into(),
            ],
            "dla",
        ),
        (
            vec![
                "maps".into(),
                "op".into(),
                "erode".into(),
                "-g".into(),
                g.display().to_string(),
                "-o".into(),
                "x.exr".into(),
                "--amount".into(),
                "1".into(),
            ],
            "none.exr",
        ),
    ] {
        let run = patina().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.starts_with("patina: error: ") && stderr.contains(expect),
            "{expect}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn age_runs_a_program_file_after_the_environment() {
    let dir = fresh_dir("age-program");
    std::fs::create_dir_all(&dir).unwrap();
    // Urban aging for 10 years, then erode 0.2 µm and polish to 0.5 µm: the quad's cuprite
    // (0.8 sqrt(10) = 2.5 µm by the Urban preset) ends at exactly 0.5 µm wherever it grew.
    let program = dir.join("p.toml");
    std::fs::write(
        &program,
        "environment = \"urban\"\nprogram = [\n  { op = \"erode\", amount = 0.2 },\n  { op = \"polish\", level = 0.5 },\n]\n",
    )
    .unwrap();
    let out = dir.join("out");
    run_ok(&[
        os("age"),
        data("scene.toml").as_os_str(),
        os("--program"),
        program.as_os_str(),
        os("--years"),
        os("10"),
        os("--spp"),
        os("1"),
        os("-o"),
        out.as_os_str(),
    ]);
    let (maps, names) =
        patina_maps::io::read_layer_maps_exr(out.join("thickness_object0_10y.exr")).unwrap();
    assert_eq!(names, ["cuprite", "black_crust", "brochantite"]);
    let totals = maps.totals();
    let max = totals.as_slice().iter().copied().fold(0.0f32, f32::max);
    assert!((max - 0.5).abs() < 1e-6, "max total {max}");
    // Ages without an environment are refused.
    let scene = scene_with_aging(&dir, PROGRAM_AGING);
    let run = patina()
        .args([os("age"), scene.as_os_str(), os("--years"), os("5")])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("environment"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
