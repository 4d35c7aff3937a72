//! Render checkpoints: everything needed to continue an interrupted render bit-identically.
//!
//! A checkpoint is a text header followed by the exact film state ([`Film::to_bytes`]):
//!
//! ```text
//! BSLC-CHECKPOINT 1
//! <key>\t<value>          one entry a line, values escaped (\\, \t, \n)
//! ...
//! (empty line)
//! <film bytes>
//! ```
//!
//! The header holds the render options in canonical form (`option <id>` entries, see
//! `main::canonical_options`), a content hash of every scene source and referenced resource
//! (`file <path>`), the seed, the index of the next pass, the render time used so far and the
//! non-finite counts. Passes are seeded by their index, so continuing the film from the next
//! pass gives exactly the image of one uninterrupted render; resuming is refused when a file or
//! an option differs, naming it.
//!
//! Checkpoints are written atomically (temporary sibling, fsync, rename), so a crash or a
//! `kill -9` at any moment leaves either the previous checkpoint or the new one.

use bslc_core::film::Film;
use bslc_core::integrator::NonFinite;
use std::path::{Path, PathBuf};

const MAGIC: &str = "BSLC-CHECKPOINT 1";

/// The state of a render between passes.
#[derive(Debug)]
pub struct Checkpoint {
    /// `(key, value)` in canonical order: options, files, and the render state entries.
    pub options: Vec<(String, String)>,
    /// Content hash per scene file (sources and resources), path as loaded.
    pub files: Vec<(String, String)>,
    pub seed: u64,
    /// Index of the first pass still to render.
    pub next_pass: u32,
    /// Seconds of rendering already spent (for time budgets and the metadata).
    pub elapsed: f64,
    pub non_finite: NonFinite,
    pub film: Film,
}

/// FNV-1a, 64 bit: a stable content hash for change detection (not for security: the point is to
/// notice an edited scene or mesh, not an adversary).
pub fn content_hash(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}-{}", bytes.len())
}

/// Content hashes of the scene's XML sources and of every file a `filename` property refers to
/// (meshes, textures), in load order, by absolute path (the same files however the scene was
/// named on the command line).
pub fn scene_files(desc: &bslc_scene::SceneDesc) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for i in 0..desc.sources.len() {
        let id = bslc_scene::FileId(i as u32);
        if let Some(f) = desc.sources.file(id) {
            out.push((
                absolute(&f.path).display().to_string(),
                content_hash(f.text.as_bytes()),
            ));
        }
    }
    for obj in &desc.objects {
        for p in &obj.props {
            if let (true, bslc_scene::Value::String(rel)) = (p.name == "filename", &p.value) {
                if let Some(path) = desc.resolve_path(p.value_span, rel) {
                    let key = absolute(&path).display().to_string();
                    if out.iter().any(|(k, _)| *k == key) {
                        continue;
                    }
                    let hash = match std::fs::read(&path) {
                        Ok(b) => content_hash(&b),
                        Err(e) => format!("unreadable: {e}"),
                    };
                    out.push((key, hash));
                }
            }
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('\t', "\\t")
        .replace('\n', "\\n")
}

fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut it = s.chars();
    while let Some(c) = it.next() {
        if c == '\\' {
            match it.next() {
                Some('t') => out.push('\t'),
                Some('n') => out.push('\n'),
                Some(o) => out.push(o),
                None => out.push('\\'),
            }
        } else {
            out.push(c);
        }
    }
    out
}

impl Checkpoint {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut h = String::new();
        h.push_str(MAGIC);
        h.push('\n');
        let mut line = |k: &str, v: &str| {
            h.push_str(&escape(k));
            h.push('\t');
            h.push_str(&escape(v));
            h.push('\n');
        };
        for (k, v) in &self.options {
            line(&format!("option {k}"), v);
        }
        for (k, v) in &self.files {
            line(&format!("file {k}"), v);
        }
        line("seed", &self.seed.to_string());
        line("next_pass", &self.next_pass.to_string());
        // Bit pattern: the time is restored exactly (it decides when a time budget ends).
        line("elapsed", &format!("{:016x}", self.elapsed.to_bits()));
        let nf: Vec<String> = self
            .non_finite
            .counts
            .iter()
            .map(|c| c.to_string())
            .collect();
        line("non_finite", &nf.join(" "));
        h.push('\n');
        let mut b = h.into_bytes();
        b.extend_from_slice(&self.film.to_bytes());
        b
    }

    /// Parses a checkpoint; any malformation is an error message (never a panic).
    pub fn from_bytes(bytes: &[u8]) -> Result<Checkpoint, String> {
        let end = bytes
            .windows(2)
            .position(|w| w == b"\n\n")
            .ok_or("not a bslc checkpoint (no header end)")?;
        let header = std::str::from_utf8(&bytes[..end + 1])
            .map_err(|_| "not a bslc checkpoint (header is not UTF-8)")?;
        let mut lines = header.lines();
        if lines.next() != Some(MAGIC) {
            return Err(format!(
                "not a bslc checkpoint (first line is not '{MAGIC}')"
            ));
        }
        let mut options = Vec::new();
        let mut files = Vec::new();
        let (mut seed, mut next_pass, mut elapsed, mut non_finite) = (None, None, None, None);
        for l in lines {
            let (k, v) = l
                .split_once('\t')
                .ok_or_else(|| format!("malformed checkpoint line '{l}'"))?;
            let (k, v) = (unescape(k), unescape(v));
            let bad = || format!("malformed checkpoint entry '{k}': '{v}'");
            if let Some(id) = k.strip_prefix("option ") {
                options.push((id.to_string(), v));
            } else if let Some(p) = k.strip_prefix("file ") {
                files.push((p.to_string(), v));
            } else {
                match k.as_str() {
                    "seed" => seed = Some(v.parse::<u64>().map_err(|_| bad())?),
                    "next_pass" => next_pass = Some(v.parse::<u32>().map_err(|_| bad())?),
                    "elapsed" => {
                        let bits = u64::from_str_radix(&v, 16).map_err(|_| bad())?;
                        let t = f64::from_bits(bits);
                        if !(t >= 0.0 && t.is_finite()) {
                            return Err(bad());
                        }
                        elapsed = Some(t);
                    }
                    "non_finite" => {
                        let mut nf = NonFinite::default();
                        let parts: Vec<&str> = v.split(' ').collect();
                        if parts.len() != nf.counts.len() {
                            return Err(bad());
                        }
                        for (c, p) in nf.counts.iter_mut().zip(parts) {
                            *c = p.parse().map_err(|_| bad())?;
                        }
                        non_finite = Some(nf);
                    }
                    _ => return Err(format!("unknown checkpoint entry '{k}'")),
                }
            }
        }
        let missing = |what: &str| format!("checkpoint lacks '{what}'");
        let film = Film::from_bytes(&bytes[end + 2..])
            .map_err(|e| format!("checkpoint film state: {e}"))?;
        let next_pass = next_pass.ok_or_else(|| missing("next_pass"))?;
        if film.passes > next_pass {
            return Err(format!(
                "inconsistent checkpoint: {} passes in the film but the next pass is {next_pass}",
                film.passes
            ));
        }
        Ok(Checkpoint {
            options,
            files,
            seed: seed.ok_or_else(|| missing("seed"))?,
            next_pass,
            elapsed: elapsed.ok_or_else(|| missing("elapsed"))?,
            non_finite: non_finite.ok_or_else(|| missing("non_finite"))?,
            film,
        })
    }

    pub fn read(path: &Path) -> Result<Checkpoint, String> {
        let bytes = std::fs::read(path)
            .map_err(|e| format!("cannot read checkpoint '{}': {e}", path.display()))?;
        Checkpoint::from_bytes(&bytes).map_err(|e| format!("checkpoint '{}': {e}", path.display()))
    }

    /// Writes atomically: a kill at any moment leaves the previous checkpoint or this one.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        bslc_imageio::write_bytes_atomic(path, &self.to_bytes())
            .map_err(|e| format!("cannot write checkpoint '{}': {e}", path.display()))
    }

    pub fn option(&self, id: &str) -> Option<&str> {
        self.options
            .iter()
            .find(|(k, _)| k == id)
            .map(|(_, v)| v.as_str())
    }
}

/// The first difference between the files a checkpoint was made from and the current ones.
pub fn file_difference(saved: &[(String, String)], now: &[(String, String)]) -> Option<String> {
    for (path, hash) in saved {
        match now.iter().find(|(p, _)| p == path) {
            None => {
                return Some(format!(
                    "the scene no longer uses '{path}' (the checkpoint's scene did)"
                ))
            }
            Some((_, h)) if h != hash => {
                return Some(format!(
                    "'{path}' changed since the checkpoint (content hash {hash}, now {h})"
                ))
            }
            _ => {}
        }
    }
    now.iter()
        .find(|(p, _)| !saved.iter().any(|(s, _)| s == p))
        .map(|(p, _)| format!("the scene now uses '{p}', which the checkpoint's scene did not"))
}

/// Absolute form of a path (for comparing scenes given by different relative paths).
pub fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_core::film::Filter;

    fn sample() -> Checkpoint {
        let mut nf = NonFinite::default();
        nf.counts[1] = 3;
        Checkpoint {
            options: vec![
                ("seed".into(), "7".into()),
                ("define".into(), "a=b\tc\nd\\".into()),
            ],
            files: vec![("/x/scene.xml".into(), content_hash(b"<scene/>"))],
            seed: 7,
            next_pass: 5,
            elapsed: 1.25,
            non_finite: nf,
            film: Film::new(3, 2, Filter::Box, vec![]),
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let c = sample();
        let back = Checkpoint::from_bytes(&c.to_bytes()).unwrap();
        assert_eq!(back.options, c.options);
        assert_eq!(back.files, c.files);
        assert_eq!((back.seed, back.next_pass, back.elapsed), (7, 5, 1.25));
        assert_eq!(back.non_finite, c.non_finite);
        assert_eq!(back.film, c.film);
    }

    #[test]
    fn every_truncation_is_an_error_not_a_panic() {
        let b = sample().to_bytes();
        for n in 0..b.len() {
            assert!(
                Checkpoint::from_bytes(&b[..n]).is_err(),
                "prefix {n} accepted"
            );
        }
    }

    #[test]
    fn differences_are_named() {
        let a = vec![("s.xml".to_string(), "1".to_string())];
        let b = vec![("s.xml".to_string(), "2".to_string())];
        assert!(file_difference(&a, &b).unwrap().contains("'s.xml' changed"));
        assert!(file_difference(&a, &a).is_none());
        assert!(file_difference(&a, &[]).unwrap().contains("no longer uses"));
    }
}
