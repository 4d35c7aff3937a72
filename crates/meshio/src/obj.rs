//! Wavefront OBJ with the semantics of Mitsuba 3's `obj` shape, our own parser (the `tobj`
//! crate gives no line numbers in its errors and uses its own corner-dedup rules).
//!
//! - `v x y z [w]`, `vn x y z`, `vt u [v [w]]` (extra values ignored, a missing `v` is 0);
//!   `f` with corners `v`, `v/vt`, `v//vn` or `v/vt/vn`; everything else (`o`, `g`, `s`,
//!   `usemtl`, `mtllib`, `l`, `p`, ...) is ignored, as are comments after `#`.
//! - Indices are 1-based; negative indices are relative to the elements defined so far
//!   (`-1` = the last one). An index must refer to an element defined earlier in the file.
//! - Polygons are fan-triangulated around their first corner: (0,1,2), (0,2,3), ...
//! - Each distinct corner triple (v, vt, vn) becomes one output vertex, numbered in order of
//!   first use, like Mitsuba's vertex map; unreferenced `v` lines produce no vertex.
//! - `flip_tex_coords` (Mitsuba's default: true) maps v to 1 - v.
//! - Normals and uvs are all-or-nothing: a mesh where some corners have `vn` and others not is
//!   an error (Mitsuba would read uninitialised memory there), likewise for `vt`. Without any
//!   `vn` the mesh has no normals; Mitsuba then computes them, see
//!   [`crate::Mesh::compute_vertex_normals`].
//! - Non-finite numbers and zero-length normals are errors with their line number.

use crate::error::{Location, MeshError, MeshErrorKind};
use crate::Mesh;
use glam::{Vec2, Vec3};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::path::Path;

/// Loads an OBJ file (see the module doc).
pub fn load_obj(path: impl AsRef<Path>, flip_tex_coords: bool) -> Result<Mesh, MeshError> {
    let path = path.as_ref();
    let bytes = crate::read_file(path)?;
    parse_obj(path, &bytes, flip_tex_coords)
}

/// A small multiplicative hasher for the corner map: SipHash is several times slower and
/// resistance to adversarial keys does not matter for mesh files.
#[derive(Default)]
struct CornerHasher(u64);

impl Hasher for CornerHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

const NONE: u32 = u32::MAX;

struct Ctx<'a> {
    path: &'a Path,
    line: usize,
}

impl Ctx<'_> {
    fn err(&self, kind: MeshErrorKind, msg: String) -> MeshError {
        MeshError::new(self.path, Location::Line(self.line), kind, msg)
    }

    fn floats<'t>(
        &self,
        tokens: &mut impl Iterator<Item = &'t [u8]>,
        out: &mut [f32],
        required: usize,
        what: &str,
    ) -> Result<(), MeshError> {
        for (i, slot) in out.iter_mut().enumerate() {
            match tokens.next() {
                Some(t) => {
                    let v = std::str::from_utf8(t)
                        .ok()
                        .and_then(|s| s.parse::<f32>().ok())
                        .ok_or_else(|| {
                            self.err(
                                MeshErrorKind::Parse,
                                format!(
                                    "cannot parse {what} component '{}'",
                                    String::from_utf8_lossy(t)
                                ),
                            )
                        })?;
                    if !v.is_finite() {
                        return Err(self.err(
                            MeshErrorKind::NonFinite,
                            format!("{what} component {v} is not finite"),
                        ));
                    }
                    *slot = v;
                }
                None if i >= required => *slot = 0.0,
                None => {
                    return Err(self.err(
                        MeshErrorKind::Parse,
                        format!("{what} needs {required} numbers, found {i}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Resolves a 1-based or negative OBJ index into a 0-based one below `count`.
    fn index(&self, tok: &[u8], count: usize, what: &str, plural: &str) -> Result<u32, MeshError> {
        let v: i64 = std::str::from_utf8(tok)
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| {
                self.err(
                    MeshErrorKind::Parse,
                    format!(
                        "cannot parse {what} index '{}'",
                        String::from_utf8_lossy(tok)
                    ),
                )
            })?;
        let resolved = if v > 0 { v - 1 } else { count as i64 + v };
        if v == 0 || resolved < 0 || resolved >= count as i64 {
            let why = if v == 0 {
                "is invalid (OBJ indices start at 1)".to_string()
            } else {
                format!("out of range ({count} {plural})")
            };
            return Err(self.err(
                MeshErrorKind::IndexOutOfRange,
                format!("{what} index {v} {why}"),
            ));
        }
        Ok(resolved as u32)
    }
}

fn is_space(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r' || b == b'\x0b' || b == b'\x0c'
}

/// Parses OBJ text held in memory; `path` is used for messages only.
pub fn parse_obj(path: &Path, bytes: &[u8], flip_tex_coords: bool) -> Result<Mesh, MeshError> {
    let guess = bytes.len() / 40;
    let mut v: Vec<Vec3> = Vec::with_capacity(guess);
    let mut vn: Vec<Vec3> = Vec::new();
    let mut vt: Vec<Vec2> = Vec::new();
    let mut map: HashMap<[u32; 3], u32, BuildHasherDefault<CornerHasher>> = HashMap::default();
    let mut keys: Vec<[u32; 3]> = Vec::with_capacity(guess);
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(guess);
    // First line with a corner lacking vt / vn, and whether any corner had them.
    let (mut no_vt_line, mut no_vn_line) = (0usize, 0usize);
    let (mut any_vt, mut any_vn) = (false, false);
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    let mut ctx = Ctx { path, line: 0 };

    for raw in bytes.split(|&b| b == b'\n') {
        ctx.line += 1;
        let line = match raw.iter().position(|&b| b == b'#') {
            Some(c) => &raw[..c],
            None => raw,
        };
        let mut tokens = line.split(|&b| is_space(b)).filter(|t| !t.is_empty());
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            b"v" => {
                let mut p = [0.0f32; 3];
                ctx.floats(&mut tokens, &mut p, 3, "vertex position")?;
                v.push(Vec3::from_array(p));
            }
            b"vn" => {
                let mut n = [0.0f32; 3];
                ctx.floats(&mut tokens, &mut n, 3, "normal")?;
                let n = Vec3::from_array(n);
                let len = n.length();
                if !(len > 0.0 && len.is_finite()) {
                    return Err(ctx.err(
                        MeshErrorKind::NonFinite,
                        format!("normal {n} has zero length"),
                    ));
                }
                vn.push(n / len);
            }
            b"vt" => {
                let mut t = [0.0f32; 2];
                ctx.floats(&mut tokens, &mut t, 1, "texture coordinate")?;
                if flip_tex_coords {
                    t[1] = 1.0 - t[1];
                }
                vt.push(Vec2::from_array(t));
            }
            b"f" => {
                corners.clear();
                for corner in tokens {
                    let mut parts = corner.split(|&b| b == b'/');
                    let pv = parts.next().unwrap_or(&[]);
                    let pt = parts.next().unwrap_or(&[]);
                    let pn = parts.next().unwrap_or(&[]);
                    if parts.next().is_some() || pv.is_empty() {
                        return Err(ctx.err(
                            MeshErrorKind::Parse,
                            format!(
                                "malformed face corner '{}'",
                                String::from_utf8_lossy(corner)
                            ),
                        ));
                    }
                    let iv = ctx.index(pv, v.len(), "face", "vertices")?;
                    let it = if pt.is_empty() {
                        NONE
                    } else {
                        ctx.index(pt, vt.len(), "texture coordinate", "texture coordinates")?
                    };
                    let inn = if pn.is_empty() {
                        NONE
                    } else {
                        ctx.index(pn, vn.len(), "normal", "normals")?
                    };
                    if it == NONE {
                        if no_vt_line == 0 {
                            no_vt_line = ctx.line;
                        }
                    } else {
                        any_vt = true;
                    }
                    if inn == NONE {
                        if no_vn_line == 0 {
                            no_vn_line = ctx.line;
                        }
                    } else {
                        any_vn = true;
                    }
                    let key = [iv, it, inn];
                    let next = keys.len() as u32;
                    let id = *map.entry(key).or_insert_with(|| {
                        keys.push(key);
                        next
                    });
                    corners.push(id);
                }
                if corners.len() < 3 {
                    return Err(ctx.err(
                        MeshErrorKind::Parse,
                        format!("face with {} corners (at least 3 needed)", corners.len()),
                    ));
                }
                for k in 2..corners.len() {
                    triangles.push([corners[0], corners[k - 1], corners[k]]);
                }
            }
            _ => {}
        }
    }

    for (any, line, what) in [
        (any_vn, no_vn_line, "normal"),
        (any_vt, no_vt_line, "texture coordinate"),
    ] {
        if any && line != 0 {
            ctx.line = line;
            return Err(ctx.err(
                MeshErrorKind::Parse,
                format!("face corner without a {what} index, while other corners have one"),
            ));
        }
    }

    let mut mesh = Mesh {
        positions: keys.iter().map(|k| v[k[0] as usize]).collect(),
        normals: any_vn.then(|| keys.iter().map(|k| vn[k[2] as usize]).collect()),
        uvs: any_vt.then(|| keys.iter().map(|k| vt[k[1] as usize]).collect()),
        triangles,
    };
    mesh.validate(path)?;
    Ok(mesh)
}
