//! Atomic file replacement: write a temporary sibling, fsync it, rename it over the target.
//!
//! Why: a render that dies mid-write (disk full, kill, a bug in an encoder) must never leave a
//! truncated image where a good one was. The temporary file lives in the target's directory so
//! the final `rename` stays on one file system and is atomic on POSIX. Its name is unique
//! (process id, a process-wide counter and the clock) and it is opened with `create_new`, so
//! two writers never share a temporary. On any error the temporary is removed and the target
//! is left as it was.

use crate::error::ImageError;
use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Removes the temporary file when dropped unless `keep` was called (covers early returns and
/// unwinding alike).
struct TempGuard {
    path: Option<PathBuf>,
}

impl TempGuard {
    fn keep(&mut self) {
        self.path = None;
    }
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if let Some(p) = self.path.take() {
            let _ = fs::remove_file(p);
        }
    }
}

fn temp_path(target: &Path) -> PathBuf {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(".{name}.tmp-{}-{n}-{nanos}", std::process::id()))
}

/// Writes `target` atomically with the bytes produced by `write`.
pub(crate) fn write_atomic<F>(target: &Path, write: F) -> Result<(), ImageError>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<(), ImageError>,
{
    if target.file_name().is_none() {
        return Err(ImageError::invalid(target, "output path has no file name"));
    }
    let tmp = temp_path(target);
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| ImageError::io(target, "cannot create temporary file", &e))?;
    let mut guard = TempGuard {
        path: Some(tmp.clone()),
    };
    let mut writer = BufWriter::with_capacity(1 << 20, file);
    write(&mut writer)?;
    writer
        .flush()
        .map_err(|e| ImageError::io(target, "write failed", &e))?;
    let file = writer
        .into_inner()
        .map_err(|e| ImageError::io(target, "write failed", e.error()))?;
    file.sync_all()
        .map_err(|e| ImageError::io(target, "fsync failed", &e))?;
    drop(file);
    fs::rename(&tmp, target)
        .map_err(|e| ImageError::io(target, "cannot rename temporary file", &e))?;
    guard.keep();
    // Make the rename itself durable; failure here does not make the image wrong, so ignore it.
    if let Some(dir) = target.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Writes a whole in-memory buffer atomically (also used for render checkpoints).
pub fn write_bytes_atomic(target: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    write_atomic(target, |w| {
        w.write_all(bytes)
            .map_err(|e| ImageError::io(target, "write failed", &e))
    })
}
