//! Analytic meshes of Mitsuba 3's built-in shapes, in their local space.
//!
//! - [`rectangle`]: the square [-1, 1]² in z = 0, normal +z, uv = ((x + 1) / 2, (y + 1) / 2)
//!   (Mitsuba's `rectangle`: uv (0, 0) at (-1, -1)).
//! - [`cube`]: [-1, 1]³ as Mitsuba's `cube` mesh: 24 vertices (4 per face, so normals are flat
//!   and outward), 12 triangles, each face mapped onto [0, 1]² with Mitsuba's corner order and
//!   uvs (corners 0..3 get (0,1), (1,1), (1,0), (0,0); triangles (0,1,2), (3,0,2)).
//! - [`disk`]: the unit disk in z = 0, normal +z, with Mitsuba's polar parameterisation
//!   uv = (r, φ / 2π), φ ∈ [0, 2π) from +x towards +y. Each wedge has its own centre vertex and
//!   the seam at φ = 0 is duplicated, so uv interpolation never wraps.
//! - [`uv_sphere`]: a latitude/longitude unit sphere for tests, uv = (φ / 2π, θ / π) with θ
//!   measured from +z (Mitsuba's `sphere` parameterisation).
//!
//! All triangles are counter-clockwise seen from the side their normals point to.

use crate::Mesh;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// The [-1, 1]² square in z = 0 (see the module doc).
pub fn rectangle() -> Mesh {
    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    Mesh {
        positions: corners.iter().map(|&(x, y)| Vec3::new(x, y, 0.0)).collect(),
        normals: Some(vec![Vec3::Z; 4]),
        uvs: Some(
            corners
                .iter()
                .map(|&(x, y)| Vec2::new(0.5 * (x + 1.0), 0.5 * (y + 1.0)))
                .collect(),
        ),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    }
}

/// The [-1, 1]³ cube with Mitsuba's per-face vertices and uvs (see the module doc).
pub fn cube() -> Mesh {
    // Per face: outward normal and its four corners in Mitsuba's order.
    #[rustfmt::skip]
    const FACES: [([f32; 3], [[f32; 3]; 4]); 6] = [
        ([0.0, -1.0, 0.0], [[1.0, -1.0, -1.0], [1.0, -1.0, 1.0], [-1.0, -1.0, 1.0], [-1.0, -1.0, -1.0]]),
        ([0.0, 1.0, 0.0], [[1.0, 1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]),
        ([1.0, 0.0, 0.0], [[1.0, -1.0, -1.0], [1.0, 1.0, -1.0], [1.0, 1.0, 1.0], [1.0, -1.0, 1.0]]),
        ([0.0, 0.0, 1.0], [[1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0]]),
        ([-1.0, 0.0, 0.0], [[-1.0, -1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, -1.0]]),
        ([0.0, 0.0, -1.0], [[1.0, 1.0, -1.0], [1.0, -1.0, -1.0], [-1.0, -1.0, -1.0], [-1.0, 1.0, -1.0]]),
    ];
    const UV: [[f32; 2]; 4] = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
    let mut m = Mesh {
        normals: Some(Vec::new()),
        uvs: Some(Vec::new()),
        ..Mesh::default()
    };
    for (f, (n, corners)) in FACES.iter().enumerate() {
        let b = 4 * f as u32;
        for (c, uv) in corners.iter().zip(UV) {
            m.positions.push(Vec3::from_array(*c));
            m.normals
                .get_or_insert_with(Vec::new)
                .push(Vec3::from_array(*n));
            m.uvs
                .get_or_insert_with(Vec::new)
                .push(Vec2::from_array(uv));
        }
        m.triangles.push([b, b + 1, b + 2]);
        m.triangles.push([b + 3, b, b + 2]);
    }
    m
}

/// The unit disk in z = 0 with `segments` wedges (at least 3; see the module doc).
pub fn disk(segments: u32) -> Mesh {
    let s = segments.max(3);
    let mut m = Mesh {
        normals: Some(Vec::new()),
        uvs: Some(Vec::new()),
        ..Mesh::default()
    };
    // Vertices 0..s: wedge centres; s..=2s: rim points at φ = 2π j / s (the last repeats the
    // first position with v = 1).
    for i in 0..s {
        m.positions.push(Vec3::ZERO);
        m.uvs
            .get_or_insert_with(Vec::new)
            .push(Vec2::new(0.0, (i as f32 + 0.5) / s as f32));
    }
    for j in 0..=s {
        let v = j as f32 / s as f32;
        let phi = if j == s { 0.0 } else { 2.0 * PI * v };
        m.positions.push(Vec3::new(phi.cos(), phi.sin(), 0.0));
        m.uvs.get_or_insert_with(Vec::new).push(Vec2::new(1.0, v));
    }
    m.normals = Some(vec![Vec3::Z; m.positions.len()]);
    for i in 0..s {
        m.triangles.push([i, s + i, s + i + 1]);
    }
    m
}

/// A unit latitude/longitude sphere with `segments` columns and `segments / 2` rows (at least
/// 4 and 2), for tests; pole triangles that would be degenerate are left out.
pub fn uv_sphere(segments: u32) -> Mesh {
    let cols = segments.max(4);
    let rows = (cols / 2).max(2);
    let mut m = Mesh {
        uvs: Some(Vec::new()),
        ..Mesh::default()
    };
    for r in 0..=rows {
        let v = r as f32 / rows as f32;
        let theta = PI * v;
        for c in 0..=cols {
            let u = c as f32 / cols as f32;
            let phi = if c == cols { 0.0 } else { 2.0 * PI * u };
            let (st, ct) = if r == rows {
                (0.0, -1.0)
            } else {
                theta.sin_cos()
            };
            m.positions
                .push(Vec3::new(st * phi.cos(), st * phi.sin(), ct));
            m.uvs.get_or_insert_with(Vec::new).push(Vec2::new(u, v));
        }
    }
    m.normals = Some(m.positions.clone());
    let w = cols + 1;
    for r in 0..rows {
        for c in 0..cols {
            let (a, b, cc, d) = (
                r * w + c,
                r * w + c + 1,
                (r + 1) * w + c + 1,
                (r + 1) * w + c,
            );
            // (a, d, c) and (a, c, b) are counter-clockwise seen from outside. The first
            // collapses at the south pole (d = c there), the second at the north pole (a = b).
            if r != rows - 1 {
                m.triangles.push([a, d, cc]);
            }
            if r != 0 {
                m.triangles.push([a, cc, b]);
            }
        }
    }
    m
}
