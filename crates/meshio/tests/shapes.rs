//! The analytic shape meshes: Mitsuba's conventions (spot values printed by Mitsuba 3.9.1 from
//! `mi.traverse(mi.load_dict({'type': 'cube'}))`, and its `rectangle` / `disk` uv at ray hits)
//! and geometric consistency (winding agrees with normals, areas converge).

use bslc_meshio::shapes::*;
use bslc_meshio::Mesh;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;
use std::path::Path;

fn tri(m: &Mesh, t: [u32; 3]) -> [Vec3; 3] {
    t.map(|i| m.positions[i as usize])
}

fn area(m: &Mesh) -> f64 {
    m.triangles
        .iter()
        .map(|&t| {
            let [a, b, c] = tri(m, t);
            0.5 * (b - a).cross(c - a).length() as f64
        })
        .sum()
}

/// Every triangle is counter-clockwise around the normals of its vertices.
#[track_caller]
fn winding_matches_normals(m: &Mesh) {
    let n = m.normals.as_ref().unwrap();
    for &t in &m.triangles {
        let [a, b, c] = tri(m, t);
        let g = (b - a).cross(c - a);
        assert!(g.length() > 0.0, "degenerate {t:?}");
        for i in t {
            assert!(g.normalize().dot(n[i as usize]) > 0.5, "{t:?}");
        }
    }
}

#[test]
fn rectangle_follows_mitsuba() {
    let mut m = rectangle();
    m.validate(Path::new("rectangle")).unwrap();
    winding_matches_normals(&m);
    assert!((area(&m) - 4.0).abs() < 1e-6);
    // Mitsuba: a hit at (0.5, -0.5) has uv (0.75, 0.25) and normal +z; uv is affine in (x, y),
    // so checking the corners checks every point.
    for (p, uv) in m.positions.iter().zip(m.uvs.as_ref().unwrap()) {
        assert_eq!(*uv, Vec2::new((p.x + 1.0) / 2.0, (p.y + 1.0) / 2.0));
        assert_eq!(p.z, 0.0);
    }
    assert!(m.normals.as_ref().unwrap().iter().all(|&n| n == Vec3::Z));
}

#[test]
fn cube_follows_mitsuba() {
    let mut m = cube();
    m.validate(Path::new("cube")).unwrap();
    assert_eq!((m.vertex_count(), m.triangle_count()), (24, 12));
    winding_matches_normals(&m);
    assert!((area(&m) - 24.0).abs() < 1e-5);
    let uv = m.uvs.as_ref().unwrap();
    let n = m.normals.as_ref().unwrap();
    // Spot values from Mitsuba's arrays.
    assert_eq!(
        (m.positions[0], uv[0], n[0]),
        (Vec3::new(1.0, -1.0, -1.0), Vec2::new(0.0, 1.0), -Vec3::Y)
    );
    assert_eq!(
        (m.positions[5], uv[5]),
        (Vec3::new(-1.0, 1.0, -1.0), Vec2::new(1.0, 1.0))
    );
    assert_eq!(
        (m.positions[14], uv[14], n[14]),
        (Vec3::new(-1.0, 1.0, 1.0), Vec2::new(1.0, 0.0), Vec3::Z)
    );
    assert_eq!(
        (m.positions[23], uv[23], n[23]),
        (Vec3::new(-1.0, 1.0, -1.0), Vec2::new(0.0, 0.0), -Vec3::Z)
    );
    assert_eq!(m.triangles[0], [0, 1, 2]);
    assert_eq!(m.triangles[11], [23, 20, 22]);
    // Outward: each normal points from the centre to its face.
    for (p, n) in m.positions.iter().zip(n) {
        assert_eq!(p.dot(*n), 1.0);
    }
}

#[test]
fn disk_follows_mitsuba_polar_uv() {
    for s in [3u32, 7, 64] {
        let mut m = disk(s);
        m.validate(Path::new("disk")).unwrap();
        winding_matches_normals(&m);
        // Exact area of the inscribed polygon.
        let exact = 0.5 * s as f64 * (2.0 * std::f64::consts::PI / s as f64).sin();
        assert!((area(&m) - exact).abs() < 1e-5, "{s}: {}", area(&m));
        for (p, uv) in m.positions.iter().zip(m.uvs.as_ref().unwrap()) {
            let r = p.length();
            assert!((uv.x - r).abs() < 1e-6);
            if r > 0.5 && uv.y < 1.0 {
                // Mitsuba's v = φ / 2π with φ in [0, 2π); the seam copy has v = 1.
                let phi = p.y.atan2(p.x).rem_euclid(2.0 * PI);
                assert!((uv.y - phi / (2.0 * PI)).abs() < 1e-5, "{p} {uv}");
            }
        }
    }
    // Mitsuba: a hit at (0.5, 0.5) has uv (0.7071, 0.125) — on the rim direction φ = π/4.
    let m = disk(8);
    let i = m
        .positions
        .iter()
        .position(|p| (p.x - p.y).abs() < 1e-6 && p.x > 0.5)
        .unwrap();
    assert!((m.uvs.as_ref().unwrap()[i].y - 0.125).abs() < 1e-6);
    assert!((area(&disk(256)) - std::f64::consts::PI).abs() < 4e-4);
}

#[test]
fn uv_sphere_is_a_closed_outward_unit_sphere() {
    let mut m = uv_sphere(64);
    m.validate(Path::new("sphere")).unwrap();
    winding_matches_normals(&m);
    for (p, n) in m.positions.iter().zip(m.normals.as_ref().unwrap()) {
        assert!((p.length() - 1.0).abs() < 1e-6);
        assert!((*p - *n).length() < 1e-6);
    }
    // Polyhedral area converges to 4π from below at O(1/n²): 64 columns give ~0.2 % deficit.
    let a = area(&m);
    assert!(
        a < 4.0 * std::f64::consts::PI && a > 4.0 * std::f64::consts::PI * 0.995,
        "{a}"
    );
    // 64 columns x 32 rows, minus one triangle per column at each pole.
    assert_eq!(m.triangle_count(), 2 * 64 * 32 - 2 * 64);
    for (p, uv) in m.positions.iter().zip(m.uvs.as_ref().unwrap()) {
        let theta = p.z.clamp(-1.0, 1.0).acos();
        assert!((uv.y - theta / PI).abs() < 1e-5, "{p} {uv}");
    }
}
