//! The repository README's Bevy snippet is the crate example that `cargo test --doc` compiles
//! (the README's own snippets are doc-tested in the root workspace, which has no Bevy, so there
//! it is marked `ignore`): the two must stay the same code.

use std::path::Path;

/// The lines of the first code block after `heading` in the README, fence excluded.
fn readme_block(heading: &str) -> Vec<String> {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"))
            .expect("the repository README");
    let after = &readme[readme.find(heading).expect("the Bevy section")..];
    let start = after
        .find("```rust,ignore\n")
        .expect("an ignored rust block")
        + "```rust,ignore\n".len();
    let body = &after[start..];
    body[..body.find("```\n").expect("the block's end")]
        .lines()
        .map(str::to_owned)
        .collect()
}

/// The lines of the crate docs' `no_run` example, `//!` stripped.
fn crate_example() -> Vec<String> {
    let lib = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs"))
        .expect("src/lib.rs");
    lib.lines()
        .skip_while(|l| *l != "//! ```no_run")
        .skip(1)
        .take_while(|l| *l != "//! ```")
        .map(|l| {
            l.strip_prefix("//! ")
                .or(l.strip_prefix("//!"))
                .unwrap_or(l)
                .to_owned()
        })
        .collect()
}

#[test]
fn the_readme_shows_the_compiled_crate_example() {
    let readme = readme_block("### In Bevy");
    let example = crate_example();
    assert!(example.len() > 20, "crate example not found: {example:?}");
    assert_eq!(
        readme, example,
        "README's Bevy snippet and src/lib.rs's example differ"
    );
}
