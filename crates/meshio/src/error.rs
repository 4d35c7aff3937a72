//! The error type of the mesh loaders: the file, where in it (line of a text format, element
//! index of a binary one, shape of a `.serialized` file) and what is wrong.
//!
//! `Display` gives `path:line: message` for line-based formats (the compiler convention editors
//! understand) and `path: element N: message` otherwise.

use std::fmt;
use std::path::{Path, PathBuf};

/// Coarse classification, for callers and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshErrorKind {
    /// The file could not be opened or read.
    Io,
    /// Malformed content: bad header, unparsable number, wrong token count.
    Parse,
    /// The file ends before the data its header announced.
    Truncated,
    /// A face refers to a vertex, normal or texture coordinate that does not exist.
    IndexOutOfRange,
    /// A NaN or infinite position / normal / uv, or a zero-length normal.
    NonFinite,
    /// The mesh has no triangles (we refuse empty meshes rather than return them).
    Empty,
    /// Valid but not handled here (e.g. more than 2^32 vertices, an unknown version).
    Unsupported,
}

/// Where in the file the problem is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// The whole file (or unknown).
    File,
    /// A 1-based line number of a text file.
    Line(usize),
    /// The 0-based index of an element (`vertex 12`, `face 7`, `triangle 3`, `shape 2`).
    Element(&'static str, usize),
}

#[derive(Debug, Clone)]
pub struct MeshError {
    pub path: PathBuf,
    pub location: Location,
    pub kind: MeshErrorKind,
    pub message: String,
}

impl MeshError {
    pub fn new(
        path: &Path,
        location: Location,
        kind: MeshErrorKind,
        message: impl Into<String>,
    ) -> Self {
        MeshError {
            path: path.to_path_buf(),
            location,
            kind,
            message: message.into(),
        }
    }

    pub(crate) fn io(path: &Path, err: &std::io::Error) -> Self {
        MeshError::new(
            path,
            Location::File,
            MeshErrorKind::Io,
            format!("cannot read: {err}"),
        )
    }
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.location {
            Location::File => write!(f, "{p}: {}", self.message),
            Location::Line(l) => write!(f, "{p}:{l}: {}", self.message),
            Location::Element(e, i) => write!(f, "{p}: {e} {i}: {}", self.message),
        }
    }
}

impl std::error::Error for MeshError {}
