//! Property tests: the three parsers (OBJ, TOML scene, `.ray`) return errors, never panic, on
//! random bytes and on random mutations of valid files.

use std::path::{Path, PathBuf};

use patina_ref_tracer::geometry::Mesh;
use patina_ref_tracer::scene::{ray_file, toml_file};
use patina_testkit::{check, Rng};

/// Each property runs on 300 random inputs.
const CASES: usize = 300;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A mutation of `base`: one to five edits, each replacing, inserting or deleting a few bytes at
/// a random place.
fn mutated(base: &[u8], rng: &mut Rng) -> Vec<u8> {
    let len = base.len();
    let edits = rng.vec_of(1..6, |rng| {
        (
            rng.below(len.max(1)),
            rng.below(3),
            rng.byte(),
            rng.below(8),
        )
    });
    let mut v = base.to_vec();
    for (pos, kind, byte, n) in edits {
        let pos = pos.min(v.len());
        match kind {
            0 => {
                for b in v.iter_mut().skip(pos).take(n.max(1)) {
                    *b = byte;
                }
            }
            1 => {
                for _ in 0..n.max(1) {
                    v.insert(pos, byte);
                }
            }
            _ => {
                let end = (pos + n).min(v.len());
                v.drain(pos..end);
            }
        }
    }
    v
}

/// Bytes biased towards the characters the formats use.
fn format_bytes(rng: &mut Rng) -> Vec<u8> {
    let alphabet: &[u8] = b"v vt vn f # \n/0123456789.-e[]{}=\",camera_shape";
    rng.vec_of(0..200, |rng| *rng.choose(alphabet))
}

#[test]
fn obj_parser_never_panics_on_random_bytes() {
    check(
        0x5046_0001,
        CASES,
        |rng| rng.vec_of(0..300, Rng::byte),
        |bytes| {
            let _ = Mesh::parse_obj(bytes, Path::new("random.obj"));
        },
    );
}

#[test]
fn obj_parser_never_panics_on_format_like_bytes() {
    check(0x5046_0002, CASES, format_bytes, |bytes| {
        let _ = Mesh::parse_obj(bytes, Path::new("random.obj"));
    });
}

#[test]
fn obj_parser_never_panics_on_mutations() {
    let base = std::fs::read(data("quad.obj")).unwrap();
    check(
        0x5046_0003,
        CASES,
        |rng| mutated(&base, rng),
        |bytes| {
            if let Ok(m) = Mesh::parse_obj(bytes, Path::new("mutated.obj")) {
                // Whatever parses is valid.
                assert!(!m.triangles.is_empty());
                assert!(m.positions.iter().all(|p| p.is_finite()));
                assert!(m
                    .normals
                    .iter()
                    .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3));
            }
        },
    );
}

#[test]
fn toml_scene_parser_never_panics_on_random_text() {
    check(
        0x5046_0004,
        CASES,
        |rng| rng.printable_string(0..=200),
        |text| {
            let _ = toml_file::parse(text, &data("random.toml"));
        },
    );
}

#[test]
fn toml_scene_parser_never_panics_on_mutations() {
    let base = std::fs::read(data("scene.toml")).unwrap();
    check(
        0x5046_0005,
        CASES,
        |rng| mutated(&base, rng),
        |bytes| {
            let text = String::from_utf8_lossy(bytes);
            let _ = toml_file::parse(&text, &data("mutated.toml"));
        },
    );
}

#[test]
fn ray_parser_never_panics_on_random_text() {
    check(
        0x5046_0006,
        CASES,
        |rng| rng.printable_string(0..=200),
        |text| {
            let _ = ray_file::parse(text, Path::new("random.ray"));
        },
    );
}

#[test]
fn ray_parser_never_panics_on_mutations() {
    let base = std::fs::read(data("all_commands.ray")).unwrap();
    check(
        0x5046_0007,
        CASES,
        |rng| mutated(&base, rng),
        |bytes| {
            let text = String::from_utf8_lossy(bytes);
            if let Ok(scene) = ray_file::parse(&text, Path::new("mutated.ray")) {
                assert!(scene.camera.camera().is_ok());
            }
        },
    );
}
