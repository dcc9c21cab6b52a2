//! Output files are written atomically: a crash or an error never leaves a half-written file
//! under the final name, and a file the user had is replaced only by a complete one.

use std::path::Path;

use crate::error::{Error, Result};

/// An output failure on `path`, as an [`Error::Write`].
pub fn write_error(path: &Path, message: impl Into<String>) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(message.into()),
    }
}

/// Runs `write` on a temporary file beside `path`, then renames it over `path`, so that a
/// crash or error never leaves a half-written file under the final name.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| write_error(path, "not a file path"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    // Keep the real extension last: the image writers pick the format from it.
    if let Some(ext) = path.extension() {
        tmp_name.push(".");
        tmp_name.push(ext);
    }
    let tmp = dir.join(tmp_name);
    let result = write(&tmp).and_then(|()| {
        std::fs::rename(&tmp, path)
            .map_err(|e| write_error(path, format!("renaming into place: {e}")))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
