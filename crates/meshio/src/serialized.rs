//! Mitsuba's `.serialized` mesh format (versions 3 and 4), as documented for Mitsuba 3's
//! `serialized` shape.
//!
//! Layout (little endian): each shape is `u16 0x041C`, `u16 version`, then a zlib stream with
//! `u32 flags`, (v4) a NUL-terminated name, `u64 vertex_count`, `u64 triangle_count`, positions,
//! normals if flag `0x1`, uvs if `0x2`, colours if `0x8` (skipped), then `u32` triangle indices
//! (`u64` when there are more than 2^32 vertices: refused here). Values are `f32`, or `f64` when
//! flag `0x2000` is set. The file ends with one offset per shape (`u64` in v4, `u32` in v3) and
//! a `u32` shape count. Shape 0 starts at offset 0.
//!
//! Like Mitsuba 3: uvs are not flipped and the face-normals flag `0x10` is ignored (it is a
//! plugin parameter there); without normals in the file the mesh has none (Mitsuba computes
//! them: [`crate::Mesh::compute_vertex_normals`]).
//!
//! Robustness: vectors grow with the decompressed data actually read, so a corrupt count cannot
//! trigger a huge allocation; every truncation is reported with the shape index.

use crate::error::{Location, MeshError, MeshErrorKind};
use crate::Mesh;
use flate2::read::ZlibDecoder;
use glam::{Vec2, Vec3};
use std::io::Read;
use std::path::Path;

const MAGIC: u16 = 0x041C;
const HAS_NORMALS: u32 = 0x0001;
const HAS_UVS: u32 = 0x0002;
const HAS_COLORS: u32 = 0x0008;
const DOUBLE: u32 = 0x2000;

/// Loads shape `shape_index` of a `.serialized` file.
pub fn load_serialized(path: impl AsRef<Path>, shape_index: u32) -> Result<Mesh, MeshError> {
    let path = path.as_ref();
    let bytes = crate::read_file(path)?;
    parse_serialized(path, &bytes, shape_index)
}

fn le_u16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Parses a `.serialized` file held in memory; `path` is used for messages only.
pub fn parse_serialized(path: &Path, bytes: &[u8], shape_index: u32) -> Result<Mesh, MeshError> {
    let file_err = |kind, msg: String| MeshError::new(path, Location::File, kind, msg);
    let shape_loc = Location::Element("shape", shape_index as usize);
    let shape_err = |kind, msg: String| MeshError::new(path, shape_loc.clone(), kind, msg);

    let (magic, version) = match (le_u16(bytes, 0), le_u16(bytes, 2)) {
        (Some(m), Some(v)) => (m, v),
        _ => {
            return Err(file_err(
                MeshErrorKind::Truncated,
                "truncated: file shorter than its header".into(),
            ))
        }
    };
    if magic != MAGIC {
        return Err(file_err(
            MeshErrorKind::Parse,
            format!("not a serialized mesh (magic {magic:#06x})"),
        ));
    }
    if version != 3 && version != 4 {
        return Err(file_err(
            MeshErrorKind::Unsupported,
            format!("unsupported serialized version {version}"),
        ));
    }
    let offset = if shape_index == 0 {
        0usize
    } else {
        let len = bytes.len();
        let count = len
            .checked_sub(4)
            .and_then(|at| le_u32(bytes, at))
            .ok_or_else(|| {
                file_err(
                    MeshErrorKind::Truncated,
                    "truncated: no shape dictionary".into(),
                )
            })?;
        if shape_index >= count {
            return Err(file_err(
                MeshErrorKind::IndexOutOfRange,
                format!("shape index {shape_index} out of range ({count} shapes)"),
            ));
        }
        let width = if version == 4 { 8 } else { 4 };
        let table = (count as usize)
            .checked_mul(width)
            .and_then(|t| len.checked_sub(4 + t))
            .ok_or_else(|| {
                file_err(
                    MeshErrorKind::Parse,
                    format!("shape dictionary of {count} entries does not fit the file"),
                )
            })?;
        let at = table + shape_index as usize * width;
        let off = if version == 4 {
            le_u64(bytes, at)
        } else {
            le_u32(bytes, at).map(u64::from)
        };
        let off = off
            .and_then(|o| usize::try_from(o).ok())
            .filter(|&o| o < table)
            .ok_or_else(|| {
                shape_err(
                    MeshErrorKind::Parse,
                    "shape offset points outside the file".into(),
                )
            })?;
        if le_u16(bytes, off) != Some(MAGIC) || le_u16(bytes, off + 2) != Some(version) {
            return Err(shape_err(
                MeshErrorKind::Parse,
                "no shape header at the dictionary's offset".into(),
            ));
        }
        off
    };

    let mut z = ZlibDecoder::new(&bytes[(offset + 4).min(bytes.len())..]);
    let trunc = |what: &str| {
        shape_err(
            MeshErrorKind::Truncated,
            format!("truncated: stream ends in {what}"),
        )
    };
    let mut read_exact = |buf: &mut [u8], what: &str| -> Result<(), MeshError> {
        z.read_exact(buf).map_err(|e| match e.kind() {
            std::io::ErrorKind::UnexpectedEof => trunc(what),
            _ => shape_err(
                MeshErrorKind::Parse,
                format!("corrupt compressed data in {what}: {e}"),
            ),
        })
    };
    let mut b4 = [0u8; 4];
    read_exact(&mut b4, "the flags")?;
    let flags = u32::from_le_bytes(b4);
    if version == 4 {
        // The shape name: read and discarded (bounded, so garbage cannot loop for long).
        let mut ch = [0u8; 1];
        let mut n = 0usize;
        loop {
            read_exact(&mut ch, "the shape name")?;
            if ch[0] == 0 {
                break;
            }
            n += 1;
            if n > 1 << 16 {
                return Err(shape_err(
                    MeshErrorKind::Parse,
                    "shape name longer than 64 KiB".into(),
                ));
            }
        }
    }
    let mut b8 = [0u8; 8];
    read_exact(&mut b8, "the vertex count")?;
    let vertex_count = u64::from_le_bytes(b8);
    read_exact(&mut b8, "the triangle count")?;
    let tri_count = u64::from_le_bytes(b8);
    if vertex_count > u32::MAX as u64 {
        return Err(shape_err(
            MeshErrorKind::Unsupported,
            format!("{vertex_count} vertices exceed 2^32"),
        ));
    }
    let (vc, tc) = (
        vertex_count as usize,
        usize::try_from(tri_count).unwrap_or(usize::MAX),
    );
    let double = flags & DOUBLE != 0;

    // Reads `n` groups of `dim` reals, in chunks, so memory follows the data really present.
    let mut reals = |n: usize, dim: usize, what: &str| -> Result<Vec<f32>, MeshError> {
        let total = n.checked_mul(dim).ok_or_else(|| trunc(what))?;
        let size = if double { 8 } else { 4 };
        let mut out = Vec::with_capacity(total.min(1 << 20));
        let mut chunk = vec![0u8; 1 << 16];
        let mut left = total;
        while left > 0 {
            let k = left.min(chunk.len() / size);
            let buf = &mut chunk[..k * size];
            read_exact(buf, what)?;
            if double {
                out.extend(
                    buf.chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])) as f32),
                );
            } else {
                out.extend(
                    buf.chunks_exact(4)
                        .map(|c| f32::from_le_bytes(c.try_into().unwrap_or([0; 4]))),
                );
            }
            left -= k;
        }
        Ok(out)
    };
    let to3 = |v: Vec<f32>| {
        v.chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect::<Vec<_>>()
    };
    let positions = to3(reals(vc, 3, "the positions")?);
    let normals = if flags & HAS_NORMALS != 0 {
        Some(to3(reals(vc, 3, "the normals")?))
    } else {
        None
    };
    let uvs = if flags & HAS_UVS != 0 {
        Some(
            reals(vc, 2, "the texture coordinates")?
                .chunks_exact(2)
                .map(|c| Vec2::new(c[0], c[1]))
                .collect(),
        )
    } else {
        None
    };
    if flags & HAS_COLORS != 0 {
        reals(vc, 3, "the vertex colours")?;
    }
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(tc.min(1 << 20));
    let mut chunk = vec![0u8; 12 * 4096];
    let mut left = tc;
    while left > 0 {
        let k = left.min(4096);
        let buf = &mut chunk[..12 * k];
        read_exact(buf, "the triangle indices")?;
        for c in buf.chunks_exact(12) {
            let i = |o: usize| u32::from_le_bytes([c[o], c[o + 1], c[o + 2], c[o + 3]]);
            triangles.push([i(0), i(4), i(8)]);
        }
        left -= k;
    }
    let mut mesh = Mesh {
        positions,
        normals,
        uvs,
        triangles,
    };
    mesh.validate(path).map_err(|mut e| {
        // Name the shape too: "file: shape 2: triangle 7: ...".
        if let Location::Element(what, i) = e.location {
            e.message = format!("{what} {i}: {}", e.message);
        }
        e.location = shape_loc.clone();
        e
    })?;
    Ok(mesh)
}
