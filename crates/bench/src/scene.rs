//! Benchmark scenes: generated meshes, and the triangle meshes and camera of any Mitsuba scene
//! loaded with bslc's scene loader.

use glam::{Mat4, Vec3};
use std::path::Path;

/// A triangle mesh plus an optional camera.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Triangles (indices into `positions`).
    pub triangles: Vec<[u32; 3]>,
    /// Camera: origin, forward, up, vertical fov in degrees.
    pub camera: Option<(Vec3, Vec3, Vec3, f32)>,
}

impl Mesh {
    fn append(&mut self, pos: &[Vec3], tris: &[[u32; 3]], m: Mat4) {
        let base = self.positions.len() as u32;
        self.positions
            .extend(pos.iter().map(|&p| m.transform_point3(p)));
        self.triangles
            .extend(tris.iter().map(|t| t.map(|i| i + base)));
    }
}

/// A displaced, finely tessellated sphere (about `2 nu (nv - 1)` triangles) inside a closed box
/// `[-2, 2]^3` (each face a 2x2-triangle quad). The camera sits inside the box.
pub fn displaced_sphere_in_box(target_tris: usize) -> Mesh {
    let nv = ((target_tris as f64 / 4.0).sqrt().max(4.0)) as u32;
    let nu = 2 * nv;
    let mut m = Mesh::default();
    let disp = |th: f32, ph: f32| {
        1.0 + 0.08 * (7.0 * th).sin() * (9.0 * ph).sin() + 0.03 * (31.0 * th + 17.0 * ph).sin()
    };
    let pt = |th: f32, ph: f32| {
        let r = disp(th, ph);
        r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    let pi = std::f32::consts::PI;
    m.positions.push(pt(0.0, 0.0));
    for j in 1..nv {
        let th = pi * j as f32 / nv as f32;
        for i in 0..nu {
            m.positions.push(pt(th, 2.0 * pi * i as f32 / nu as f32));
        }
    }
    m.positions.push(pt(pi, 0.0));
    let last = m.positions.len() as u32 - 1;
    let idx = |j: u32, i: u32| 1 + (j - 1) * nu + (i % nu);
    for i in 0..nu {
        m.triangles.push([0, idx(1, i + 1), idx(1, i)]);
        m.triangles.push([last, idx(nv - 1, i), idx(nv - 1, i + 1)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            m.triangles
                .push([idx(j, i), idx(j, i + 1), idx(j + 1, i + 1)]);
            m.triangles
                .push([idx(j, i), idx(j + 1, i + 1), idx(j + 1, i)]);
        }
    }
    // Closed box.
    let b = 2.0f32;
    let corners: Vec<Vec3> = (0..8)
        .map(|k| {
            Vec3::new(
                if k & 1 == 0 { -b } else { b },
                if k & 2 == 0 { -b } else { b },
                if k & 4 == 0 { -b } else { b },
            )
        })
        .collect();
    let quads = [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ];
    let mut tris = Vec::new();
    for q in quads {
        tris.push([q[0], q[1], q[2]]);
        tris.push([q[0], q[2], q[3]]);
    }
    m.append(&corners, &tris, Mat4::IDENTITY);
    m.camera = Some((
        Vec3::new(0.3, 0.6, -1.9),
        Vec3::new(-0.15, -0.3, 1.0).normalize(),
        Vec3::Y,
        70.0,
    ));
    m
}

/// Loads all triangle meshes of a Mitsuba scene (through bslc's own scene loader, so the geometry
/// is exactly what the renderer traces) and its camera. Analytic spheres are left out so that
/// Embree and bslc trace the same triangle sets.
pub fn load_mitsuba_xml(path: &Path) -> Result<Mesh, String> {
    let loaded = bslc_core::build_scene(path, &[], &bslc_core::BuildOptions::default())
        .map_err(|e| e.message)?;
    let scene = &loaded.scene;
    let mut mesh = Mesh::default();
    for shape in &scene.shapes {
        if let bslc_core::scene::ShapeGeometry::Mesh(m) = &shape.geometry {
            mesh.append(&m.positions, &m.triangles, Mat4::IDENTITY);
        }
    }
    let cam = &scene.camera;
    let fov = 2.0 * cam.tan_half_y.atan().to_degrees();
    mesh.camera = Some((cam.origin, cam.forward, cam.up, fov));
    if mesh.triangles.is_empty() {
        return Err(format!("{}: no triangle meshes", path.display()));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_scene_has_the_expected_size() {
        let m = displaced_sphere_in_box(10_000);
        // 2 nu (nv - 1) sphere triangles + 12 box triangles, nv = 50, nu = 100.
        assert_eq!(m.triangles.len(), 2 * 100 * 49 + 12);
        assert!(m
            .triangles
            .iter()
            .all(|t| t.iter().all(|&i| (i as usize) < m.positions.len())));
    }
}
