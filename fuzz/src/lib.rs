//! Helpers shared by the fuzz targets: splitting one fuzz input into several files (a scene and
//! what it includes or references) and writing them into a private scratch directory, since the
//! scene loader reads includes, meshes and textures from disk.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Every `Props` accessor on every object of a scene (the same code as bslc-scene's mutation
/// test runs, included from its test helpers so the two cannot drift apart).
#[path = "../../crates/scene/tests/common/accessors.rs"]
pub mod accessors;

/// Separator between the parts of a multi-file input (see [`split`]).
pub const SEPARATOR: &[u8] = b"\n@@FILE\n";

/// File names of the parts, in order: the scene, two files it may `<include>`, the `-D`
/// parameters (one `name=value` a line), and resources it may reference.
pub const PARTS: [&str; 7] = [
    "main.xml",
    "inc1.xml",
    "inc2.xml",
    "params.txt",
    "mesh.obj",
    "mesh.ply",
    "tex.png",
];

/// Splits `data` at [`SEPARATOR`] into at most `PARTS.len()` parts (the last keeps the rest).
pub fn split(data: &[u8]) -> Vec<&[u8]> {
    let mut parts = Vec::new();
    let mut rest = data;
    while parts.len() + 1 < PARTS.len() {
        match rest.windows(SEPARATOR.len()).position(|w| w == SEPARATOR) {
            Some(i) => {
                parts.push(&rest[..i]);
                rest = &rest[i + SEPARATOR.len()..];
            }
            None => break,
        }
    }
    parts.push(rest);
    parts
}

/// This process's scratch directory (one per fuzzing process, so parallel jobs do not collide).
pub fn scratch_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("bslc-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("cannot create the fuzz scratch directory");
        d
    })
}

/// Writes the parts of `data` as the files of [`PARTS`] (absent parts are removed, so nothing
/// leaks from the previous input) and returns the path of the scene and the parameters.
pub fn write_scene_files(data: &[u8]) -> (PathBuf, Vec<(String, String)>) {
    let dir = scratch_dir();
    let parts = split(data);
    let mut params = Vec::new();
    for (i, name) in PARTS.iter().enumerate() {
        let path = dir.join(name);
        match parts.get(i) {
            Some(bytes) if i == 3 => {
                let _ = std::fs::remove_file(&path);
                for line in String::from_utf8_lossy(bytes).lines() {
                    if let Some((k, v)) = line.split_once('=') {
                        params.push((k.to_string(), v.to_string()));
                    }
                }
            }
            Some(bytes) => std::fs::write(&path, bytes).expect("cannot write a fuzz scratch file"),
            None => {
                let _ = std::fs::remove_file(&path);
            }
        }
    }
    (dir.join(PARTS[0]), params)
}

/// Writes `data` to a scratch file named `name` and returns its path (for path-based readers).
pub fn write_file(name: &str, data: &[u8]) -> PathBuf {
    let path = scratch_dir().join(name);
    std::fs::write(&path, data).expect("cannot write a fuzz scratch file");
    path
}
