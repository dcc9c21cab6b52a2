//! Property tests: the three parsers (OBJ, TOML scene, `.ray`) return errors, never panic, on
//! random bytes and on random mutations of valid files.

use std::path::{Path, PathBuf};

use patina_ref_tracer::geometry::Mesh;
use patina_ref_tracer::scene::{ray_file, toml_file};
use proptest::prelude::*;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A mutation of `base`: replace, insert or delete a few byte ranges.
fn mutated(base: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let len = base.len();
    prop::collection::vec((0..len.max(1), 0usize..3, any::<u8>(), 0usize..8), 1..6).prop_map(
        move |edits| {
            let mut v = base.clone();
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
        },
    )
}

/// Bytes biased towards the characters the formats use.
fn format_bytes() -> impl Strategy<Value = Vec<u8>> {
    let alphabet: Vec<u8> = b"v vt vn f # \n/0123456789.-e[]{}=\",camera_shape".to_vec();
    prop::collection::vec(prop::sample::select(alphabet), 0..200)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn obj_parser_never_panics_on_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let _ = Mesh::parse_obj(&bytes, Path::new("random.obj"));
    }

    #[test]
    fn obj_parser_never_panics_on_format_like_bytes(bytes in format_bytes()) {
        let _ = Mesh::parse_obj(&bytes, Path::new("random.obj"));
    }

    #[test]
    fn obj_parser_never_panics_on_mutations(bytes in mutated(std::fs::read(data("quad.obj")).unwrap())) {
        if let Ok(m) = Mesh::parse_obj(&bytes, Path::new("mutated.obj")) {
            // Whatever parses is valid.
            prop_assert!(!m.triangles.is_empty());
            prop_assert!(m.positions.iter().all(|p| p.is_finite()));
            prop_assert!(m.normals.iter().all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-3));
        }
    }

    #[test]
    fn toml_scene_parser_never_panics_on_random_text(text in "\\PC{0,200}") {
        let _ = toml_file::parse(&text, &data("random.toml"));
    }

    #[test]
    fn toml_scene_parser_never_panics_on_mutations(bytes in mutated(std::fs::read(data("scene.toml")).unwrap())) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = toml_file::parse(&text, &data("mutated.toml"));
    }

    #[test]
    fn ray_parser_never_panics_on_random_text(text in "\\PC{0,200}") {
        let _ = ray_file::parse(&text, Path::new("random.ray"));
    }

    #[test]
    fn ray_parser_never_panics_on_mutations(bytes in mutated(std::fs::read(data("all_commands.ray")).unwrap())) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(scene) = ray_file::parse(&text, Path::new("mutated.ray")) {
            prop_assert!(scene.camera.camera().is_ok());
        }
    }
}
