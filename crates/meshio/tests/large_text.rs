//! Huge but valid text meshes (OBJ, ascii PLY) load in linear time: 4× the triangles must take
//! well under 8× the time (a loader quadratic in the file size would take 16×). Best of three
//! timings per size, in-process, so that a busy machine disturbs the ratio little.

use std::path::Path;
use std::time::Instant;

/// An n × n vertex grid, two triangles per cell, as OBJ and as ascii PLY.
fn grid(n: usize) -> (Vec<u8>, Vec<u8>) {
    let mut obj = String::with_capacity(n * n * 60);
    let mut ply = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        n * n,
        2 * (n - 1) * (n - 1)
    );
    for y in 0..n {
        for x in 0..n {
            let v = format!("{} {} 0\n", x as f32 / n as f32, y as f32 / n as f32);
            obj.push_str("v ");
            obj.push_str(&v);
            ply.push_str(&v);
        }
    }
    for y in 0..n - 1 {
        for x in 0..n - 1 {
            let i = y * n + x;
            obj.push_str(&format!("f {} {} {}\n", i + 1, i + 2, i + n + 1));
            obj.push_str(&format!("f {} {} {}\n", i + 2, i + n + 2, i + n + 1));
            ply.push_str(&format!("3 {} {} {}\n", i, i + 1, i + n));
            ply.push_str(&format!("3 {} {} {}\n", i + 1, i + n + 1, i + n));
        }
    }
    (obj.into_bytes(), ply.into_bytes())
}

fn best_of_3(f: impl Fn() -> usize, expect_tris: usize) -> f64 {
    (0..3)
        .map(|_| {
            let t0 = Instant::now();
            assert_eq!(f(), expect_tris);
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn huge_text_meshes_load_in_linear_time() {
    let (small, large) = (250usize, 500usize);
    let tris = |n: usize| 2 * (n - 1) * (n - 1);
    let (obj_s, ply_s) = grid(small);
    let (obj_l, ply_l) = grid(large);
    let p = Path::new("grid");
    let obj = |b: &[u8]| {
        bslc_meshio::parse_obj(p, b, false)
            .unwrap()
            .triangle_count()
    };
    let ply = |b: &[u8]| bslc_meshio::parse_ply(p, b).unwrap().triangle_count();
    for (fmt, ts, tl) in [
        (
            "obj",
            best_of_3(|| obj(&obj_s), tris(small)),
            best_of_3(|| obj(&obj_l), tris(large)),
        ),
        (
            "ply",
            best_of_3(|| ply(&ply_s), tris(small)),
            best_of_3(|| ply(&ply_l), tris(large)),
        ),
    ] {
        let ratio = tl / ts;
        eprintln!(
            "{fmt}: {} / {} triangles: {ts:.4} s / {tl:.4} s, ratio {ratio:.2}",
            tris(small),
            tris(large)
        );
        assert!(
            ratio < 8.0,
            "{fmt}: 4× the triangles took {ratio:.1}× the time"
        );
    }
}
