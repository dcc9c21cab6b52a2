//! File IO (feature `std`): EXR for layer and geometry maps, the 2003 24-bit RGB codec as PNG,
//! and false-colour PNG previews.
//!
//! Every error is an [`IoError`] naming the file and the problem (wrong size, NaN or negative
//! value with its channel and texel, missing channel, truncated or foreign file). Files are
//! written atomically: to a temporary file in the same directory, then renamed over the
//! target, so a reader never sees a half-written file.

mod exr_maps;
mod preview;
mod rgb24;

pub use exr_maps::{
    read_geom_maps_exr, read_layer_maps_exr, write_geom_maps_exr, write_layer_maps_exr,
    LAYER_ORDER_ATTRIBUTE,
};
pub use preview::{write_false_colour_png, write_srgb_png, FalseColour};
pub use rgb24::Rgb24Codec;

use crate::MapError;
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};
use std::string::String;
use std::sync::atomic::{AtomicU64, Ordering};

/// What went wrong with a file.
#[derive(Debug)]
pub enum IoErrorKind {
    /// The operating system refused (not found, permission, disk full, ...).
    Os(std::io::Error),
    /// The file is not of the expected format, or is truncated or corrupt; the decoder's
    /// message.
    Decode(String),
    /// A channel the reader needs is not in the file.
    MissingChannel(String),
    /// The file decoded, but its contents are invalid (size, NaN, negative, range).
    Invalid(MapError),
    /// Anything else about the contents, in words.
    Format(String),
}

/// An IO error: the file and what was wrong with it.
#[derive(Debug)]
pub struct IoError {
    /// The file concerned.
    pub path: PathBuf,
    /// The problem.
    pub kind: IoErrorKind,
}

impl IoError {
    pub(crate) fn new(path: &Path, kind: IoErrorKind) -> Self {
        IoError {
            path: path.to_path_buf(),
            kind,
        }
    }
    pub(crate) fn invalid(path: &Path, e: MapError) -> Self {
        Self::new(path, IoErrorKind::Invalid(e))
    }
    pub(crate) fn format(path: &Path, msg: impl Into<String>) -> Self {
        Self::new(path, IoErrorKind::Format(msg.into()))
    }
}

impl fmt::Display for IoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            IoErrorKind::Os(e) => write!(f, "{p}: {e}"),
            IoErrorKind::Decode(m) => write!(
                f,
                "{p}: cannot decode (truncated, corrupt or not this format): {m}"
            ),
            IoErrorKind::MissingChannel(c) => write!(f, "{p}: no channel named `{c}`"),
            IoErrorKind::Invalid(e) => write!(f, "{p}: {e}"),
            IoErrorKind::Format(m) => write!(f, "{p}: {m}"),
        }
    }
}

impl std::error::Error for IoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            IoErrorKind::Os(e) => Some(e),
            IoErrorKind::Invalid(e) => Some(e),
            _ => None,
        }
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `path` atomically: `write` fills a temporary file in the same directory, which is
/// then renamed over `path`. On any error the temporary file is removed.
pub(crate) fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), IoError>,
) -> Result<(), IoError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| IoError::format(path, "not a file path"))?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(std::format!(".tmp-{}-{n}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = write(&tmp).and_then(|()| {
        // Flush to disk before the rename makes the file visible under its name.
        fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| IoError::new(path, IoErrorKind::Os(e)))?;
        fs::rename(&tmp, path).map_err(|e| IoError::new(path, IoErrorKind::Os(e)))
    });
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically.
#[cfg(test)]
pub(crate) fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomically(path, |tmp| {
        use std::io::Write;
        let mut f = fs::File::create(tmp).map_err(|e| IoError::new(path, IoErrorKind::Os(e)))?;
        f.write_all(bytes)
            .map_err(|e| IoError::new(path, IoErrorKind::Os(e)))
    })
}

#[cfg(test)]
pub(crate) mod test_dir {
    use std::path::PathBuf;

    /// A fresh directory under the system temp dir for one test.
    pub fn fresh(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(std::format!(
            "patina-maps-test-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_no_temp_and_reports_path() {
        let d = test_dir::fresh("atomic");
        let p = d.join("a.bin");
        write_bytes_atomically(&p, b"hello").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"hello");
        let names: std::vec::Vec<_> = fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1);
        // A failing writer leaves the old file intact and no temp file behind.
        let e = write_atomically(&p, |tmp| {
            fs::write(tmp, b"partial").unwrap();
            Err(IoError::format(&p, "boom"))
        })
        .unwrap_err();
        assert!(std::format!("{e}").contains("a.bin"));
        assert_eq!(fs::read(&p).unwrap(), b"hello");
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1);
        // Missing directory: an OS error naming the file.
        let e = write_bytes_atomically(&d.join("no/such/dir/x.bin"), b"x").unwrap_err();
        assert!(std::format!("{e}").contains("x.bin"), "{e}");
    }
}
