//! Triangle-mesh file formats and the analytic meshes of Mitsuba 3's shapes.
//!
//! Loaders: Wavefront OBJ ([`load_obj`], Mitsuba's `obj` semantics), Stanford PLY ([`load_ply`],
//! ascii and binary, our own parser) and Mitsuba's `.serialized` ([`load_serialized`]).
//! Generators ([`shapes`]): `rectangle`, `cube`, `disk` in Mitsuba's local conventions, and a
//! UV sphere for tests.
//!
//! Conventions: a [`Mesh`] is an indexed triangle list in the file's (local) space; normals and
//! uvs, when present, are per vertex and of the same length as `positions`; normals are unit
//! length. Triangles are counter-clockwise as stored; degenerate (zero-area) triangles are kept.
//! Meshes without triangles are an error ([`MeshErrorKind::Empty`]), never an empty value.
//! Every failure is a [`MeshError`] with the path and a line / element index; nothing here
//! panics on a bad file, and allocations are bounded by the file size, not by header claims.

mod error;
mod obj;
mod ply;
mod serialized;
pub mod shapes;

pub use error::{Location, MeshError, MeshErrorKind};
pub use obj::{load_obj, parse_obj};
pub use ply::{load_ply, parse_ply};
pub use serialized::{load_serialized, parse_serialized};

use glam::{Vec2, Vec3};
use std::path::Path;

/// An indexed triangle mesh (see the crate conventions).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Axis-aligned bounds of the positions (`None` for no vertices).
    pub fn bbox(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
        )
    }

    /// Checks the invariants of the crate conventions and normalises the normals. Loaders call
    /// it last; code that builds meshes by hand may call it too.
    pub fn validate(&mut self, path: &Path) -> Result<(), MeshError> {
        let err = |loc, kind, msg: String| Err(MeshError::new(path, loc, kind, msg));
        let n = self.positions.len();
        if self.triangles.is_empty() {
            return err(
                Location::File,
                MeshErrorKind::Empty,
                format!("mesh has no triangles ({n} vertices)"),
            );
        }
        if n > u32::MAX as usize {
            return err(
                Location::File,
                MeshErrorKind::Unsupported,
                format!("{n} vertices exceed 2^32"),
            );
        }
        for (i, p) in self.positions.iter().enumerate() {
            if !p.is_finite() {
                return err(
                    Location::Element("vertex", i),
                    MeshErrorKind::NonFinite,
                    format!("position {p} is not finite"),
                );
            }
        }
        if let Some(normals) = &mut self.normals {
            if normals.len() != n {
                return err(
                    Location::File,
                    MeshErrorKind::Parse,
                    format!("{} normals for {n} vertices", normals.len()),
                );
            }
            for (i, nm) in normals.iter_mut().enumerate() {
                let len = nm.length();
                if !(len.is_finite() && len > 0.0) {
                    return err(
                        Location::Element("vertex", i),
                        MeshErrorKind::NonFinite,
                        format!("normal {nm} is not finite or has zero length"),
                    );
                }
                *nm /= len;
            }
        }
        if let Some(uvs) = &self.uvs {
            if uvs.len() != n {
                return err(
                    Location::File,
                    MeshErrorKind::Parse,
                    format!("{} uvs for {n} vertices", uvs.len()),
                );
            }
            for (i, uv) in uvs.iter().enumerate() {
                if !uv.is_finite() {
                    return err(
                        Location::Element("vertex", i),
                        MeshErrorKind::NonFinite,
                        format!("uv {uv} is not finite"),
                    );
                }
            }
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            for &v in tri {
                if v as usize >= n {
                    return err(
                        Location::Element("triangle", t),
                        MeshErrorKind::IndexOutOfRange,
                        format!("vertex index {v} out of range ({n} vertices)"),
                    );
                }
            }
        }
        Ok(())
    }

    /// Replaces the normals by angle-weighted vertex normals (Thürmer & Wüthrich, "Computing
    /// Vertex Normals from Polygonal Facets", JGT 1998), the scheme Mitsuba 3 applies to meshes
    /// loaded without normals. Each triangle adds its unit face normal times its interior angle
    /// at the vertex. Vertices without a usable face (isolated, or only degenerate faces) get
    /// +z, so the result is always unit length. Assumes valid indices (see [`Mesh::validate`]).
    pub fn compute_vertex_normals(&mut self) {
        let mut acc = vec![Vec3::ZERO; self.positions.len()];
        for tri in &self.triangles {
            let p = tri.map(|i| self.positions[i as usize]);
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            let len2 = n.length_squared();
            if !(len2 > 0.0 && len2.is_finite()) {
                continue;
            }
            let n = n / len2.sqrt();
            for k in 0..3 {
                let e0 = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                let e1 = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                let angle = e0.dot(e1).clamp(-1.0, 1.0).acos();
                acc[tri[k] as usize] += n * angle;
            }
        }
        for a in &mut acc {
            *a = a.try_normalize().unwrap_or(Vec3::Z);
        }
        self.normals = Some(acc);
    }
}

/// Reads a whole file, as every loader does first (meshes are parsed from memory: simpler
/// bounds checks and a single system call).
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, MeshError> {
    if path.is_dir() {
        return Err(MeshError::new(
            path,
            Location::File,
            MeshErrorKind::Io,
            "is a directory",
        ));
    }
    std::fs::read(path).map_err(|e| MeshError::io(path, &e))
}
