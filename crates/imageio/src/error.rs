//! The single error type of the crate: every failure names the file it concerns.
//!
//! Conventions: `Display` reads `path: message`, so a CLI can print it as is. The `kind`
//! lets callers and tests tell failures apart without matching on text.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, coarsely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageErrorKind {
    /// The operating system refused (missing file or directory, permissions, disk full).
    Io,
    /// The file's bytes are not a valid image of the format (truncated, garbage, bad header).
    Format,
    /// A valid file or a request that this crate does not handle (unknown extension, deep data).
    Unsupported,
    /// The in-memory image given to a writer is inconsistent (channel lengths, names).
    InvalidImage,
}

/// An error with the path of the file concerned.
#[derive(Debug)]
pub struct ImageError {
    pub path: PathBuf,
    pub kind: ImageErrorKind,
    pub message: String,
}

impl ImageError {
    pub fn new(path: &Path, kind: ImageErrorKind, message: impl Into<String>) -> Self {
        ImageError {
            path: path.to_path_buf(),
            kind,
            message: message.into(),
        }
    }

    pub(crate) fn io(path: &Path, what: &str, err: &std::io::Error) -> Self {
        ImageError::new(path, ImageErrorKind::Io, format!("{what}: {err}"))
    }

    pub(crate) fn format(path: &Path, message: impl Into<String>) -> Self {
        ImageError::new(path, ImageErrorKind::Format, message)
    }

    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> Self {
        ImageError::new(path, ImageErrorKind::InvalidImage, message)
    }

    pub(crate) fn unsupported(path: &Path, message: impl Into<String>) -> Self {
        ImageError::new(path, ImageErrorKind::Unsupported, message)
    }
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for ImageError {}
