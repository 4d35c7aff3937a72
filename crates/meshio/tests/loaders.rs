//! Integration tests of the mesh loaders against the real files in tests/data.
//!
//! Expected numbers come from Mitsuba 3.9.1 (`pip install mitsuba==3.9.1`, variant scalar_rgb):
//! `s = mi.load_dict({'type': 'obj' | 'ply' | 'serialized', 'filename': f[, 'shape_index': i]})`,
//! `s.vertex_count()`, `s.face_count()`, `s.bbox()`, and `mi.traverse(s)` for
//! `vertex_positions`, `faces`, `vertex_texcoords`, `vertex_normals` (first vertex, first and
//! last triangle). Tolerances: 1e-6 relative (the values pass through f32 text or binary once).

use bslc_meshio::*;
use glam::{Vec2, Vec3};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn close3(a: Vec3, b: [f32; 3], tol: f32) -> bool {
    (a - Vec3::from_array(b)).abs().max_element()
        <= tol * (1.0 + Vec3::from_array(b).abs().max_element())
}

#[track_caller]
fn assert_close3(a: Vec3, b: [f32; 3], tol: f32) {
    assert!(close3(a, b, tol), "{a} vs {b:?}");
}

struct Expect {
    file: &'static str,
    v: usize,
    f: usize,
    lo: [f32; 3],
    hi: [f32; 3],
    normals: bool,
    uvs: bool,
    v0: [f32; 3],
    f0: [u32; 3],
    flast: [u32; 3],
}

#[rustfmt::skip]
const MITSUBA: &[Expect] = &[
    Expect { file: "cbox_back.obj", v: 4, f: 2, lo: [0.0, 0.0, 559.2], hi: [556.0, 548.8, 559.2], normals: false, uvs: false, v0: [549.6, 0.0, 559.2], f0: [0, 1, 2], flast: [0, 2, 3] },
    Expect { file: "cbox_ceiling.obj", v: 8, f: 4, lo: [0.0, 548.8, 0.0], hi: [556.0, 548.8, 559.2], normals: false, uvs: false, v0: [556.0, 548.8, 0.0], f0: [0, 1, 2], flast: [4, 6, 7] },
    Expect { file: "cbox_floor.obj", v: 4, f: 2, lo: [0.0, 0.0, 0.0], hi: [552.8, 0.0, 559.2], normals: false, uvs: false, v0: [552.8, 0.0, 0.0], f0: [0, 1, 2], flast: [0, 2, 3] },
    Expect { file: "cbox_greenwall.obj", v: 4, f: 2, lo: [0.0, 0.0, 0.0], hi: [0.0, 548.8, 559.2], normals: false, uvs: false, v0: [0.0, 0.0, 559.2], f0: [0, 1, 2], flast: [0, 2, 3] },
    Expect { file: "cbox_largebox.obj", v: 24, f: 12, lo: [265.0, 0.0, 247.0], hi: [472.0, 330.0, 456.0], normals: true, uvs: false, v0: [423.0, 330.0, 247.0], f0: [0, 1, 2], flast: [20, 22, 23] },
    Expect { file: "cbox_luminaire.obj", v: 4, f: 2, lo: [213.0, 548.8, 227.0], hi: [343.0, 548.8, 332.0], normals: false, uvs: false, v0: [343.0, 548.8, 227.0], f0: [0, 1, 2], flast: [0, 2, 3] },
    Expect { file: "cbox_redwall.obj", v: 4, f: 2, lo: [549.6, 0.0, 0.0], hi: [556.0, 548.8, 559.2], normals: false, uvs: false, v0: [552.8, 0.0, 0.0], f0: [0, 1, 2], flast: [0, 2, 3] },
    Expect { file: "cbox_smallbox.obj", v: 24, f: 12, lo: [82.0, 0.0, 65.0], hi: [290.0, 165.0, 272.0], normals: true, uvs: false, v0: [130.0, 165.0, 65.0], f0: [0, 1, 2], flast: [20, 22, 23] },
    Expect { file: "rectangle.obj", v: 4, f: 2, lo: [-1.0, -1.0, 0.0], hi: [1.0, 1.0, 0.0], normals: false, uvs: true, v0: [1.0, -1.0, 0.0], f0: [0, 1, 2], flast: [0, 3, 1] },
    Expect { file: "veach_ajar_Mesh014.obj", v: 112, f: 104, lo: [-6.6368561, 0.0, -7.6], hi: [2.85, 3.8, 0.599999], normals: true, uvs: true, v0: [-2.85, 0.0, -4.6278071], f0: [0, 1, 2], flast: [107, 110, 111] },
    Expect { file: "bunny_lowres.ply", v: 453, f: 948, lo: [-0.0931466, 0.0336204, -0.056644], hi: [0.0581591, 0.181897, 0.0578008], normals: false, uvs: false, v0: [-0.0312216, 0.126304, 0.00514924], f0: [164, 94, 98], flast: [435, 423, 430] },
    Expect { file: "sphere.ply", v: 422, f: 840, lo: [-126.0, -127.0, -127.0], hi: [125.0, 126.0, 127.0], normals: false, uvs: false, v0: [0.0, 0.0, -127.0], f0: [0, 1, 2], flast: [420, 421, 391] },
];

fn load(file: &str) -> Mesh {
    let p = data(file);
    if file.ends_with(".obj") {
        load_obj(&p, true).unwrap()
    } else {
        load_ply(&p).unwrap()
    }
}

#[test]
fn real_meshes_match_mitsuba() {
    for e in MITSUBA {
        let m = load(e.file);
        assert_eq!(
            (m.vertex_count(), m.triangle_count()),
            (e.v, e.f),
            "{}",
            e.file
        );
        let (lo, hi) = m.bbox().unwrap();
        assert!(
            close3(lo, e.lo, 1e-6) && close3(hi, e.hi, 1e-6),
            "{}: {lo} {hi}",
            e.file
        );
        assert_eq!(
            (m.normals.is_some(), m.uvs.is_some()),
            (e.normals, e.uvs),
            "{}",
            e.file
        );
        assert!(
            close3(m.positions[0], e.v0, 1e-6),
            "{}: {}",
            e.file,
            m.positions[0]
        );
        assert_eq!(m.triangles[0], e.f0, "{}", e.file);
        assert_eq!(*m.triangles.last().unwrap(), e.flast, "{}", e.file);
    }
}

#[test]
fn obj_uvs_and_normals_match_mitsuba() {
    // rectangle.obj: vertex 0 is `2/1` (first corner used), vt 1 = (1, 1) flipped to (1, 0).
    let m = load_obj(data("rectangle.obj"), true).unwrap();
    assert_eq!(m.uvs.as_ref().unwrap()[0], Vec2::new(1.0, 0.0));
    let unflipped = load_obj(data("rectangle.obj"), false).unwrap();
    assert_eq!(unflipped.uvs.as_ref().unwrap()[0], Vec2::new(1.0, 1.0));
    assert_eq!(unflipped.positions, m.positions);
    let m = load_obj(data("veach_ajar_Mesh014.obj"), true).unwrap();
    assert_eq!(m.uvs.as_ref().unwrap()[0], Vec2::new(0.0, 1.0));
    assert_close3(m.normals.as_ref().unwrap()[0], [0.0, 0.0, 1.0], 1e-6);
    let m = load_obj(data("cbox_smallbox.obj"), true).unwrap();
    assert_close3(m.normals.as_ref().unwrap()[0], [0.0, 1.0, 0.0], 1e-6);
    for n in m.normals.as_ref().unwrap() {
        assert!((n.length() - 1.0).abs() < 1e-6);
    }
}

#[test]
fn computed_normals_match_mitsuba() {
    // Meshes without normals: Mitsuba's recompute_vertex_normals (vertex 0).
    for (file, n0) in [
        ("bunny_lowres.ply", [0.12910060, 0.97763962, -0.16599321]),
        ("sphere.ply", [0.0014167087, 0.0014468542, -0.99999791]),
        (
            "cbox_redwall.obj",
            [-0.99995804, 0.0087112095, -0.0028269556],
        ),
    ] {
        let mut m = load(file);
        m.compute_vertex_normals();
        assert_close3(m.normals.as_ref().unwrap()[0], n0, 2e-5);
        m.validate(Path::new(file)).unwrap();
    }
}

#[test]
fn serialized_matpreview_matches_mitsuba() {
    struct S {
        v: usize,
        f: usize,
        lo: [f32; 3],
        hi: [f32; 3],
        v0: [f32; 3],
        flast: [u32; 3],
        uv0: [f32; 2],
        n0: [f32; 3],
    }
    #[rustfmt::skip]
    let shapes = [
        S { v: 289, f: 512, lo: [-1.002427, -1.0, 0.0], hi: [1.131355, 0.6228086, 1.29644], v0: [-0.50486624, 0.57472086, 0.784379], flast: [285, 288, 286], uv0: [0.64465803, 0.80923563], n0: [-0.00054934883, -0.9891029, 0.14722551] },
        S { v: 2078, f: 3936, lo: [-0.9272718, -0.92727184, -0.031111598], hi: [0.9272718, 0.92727184, 1.686867], v0: [0.66702855, 0.27629226, 0.062822938], flast: [1861, 2077, 1865], uv0: [0.15914541, 0.31697714], n0: [0.070864968, 0.029359221, 0.9970538] },
        S { v: 29439, f: 57152, lo: [-1.219943, -1.219943, -1.176495], hi: [1.003021, 1.219943, 1.013164], v0: [0.047490597, -0.44950319, -0.90268445], flast: [29438, 29380, 29428], uv0: [0.90392703, 0.86437035], n0: [0.046815902, -0.38725355, -0.92078394] },
    ];
    for (i, s) in shapes.iter().enumerate() {
        let m = load_serialized(data("matpreview.serialized"), i as u32).unwrap();
        assert_eq!(
            (m.vertex_count(), m.triangle_count()),
            (s.v, s.f),
            "shape {i}"
        );
        let (lo, hi) = m.bbox().unwrap();
        assert!(
            close3(lo, s.lo, 1e-6) && close3(hi, s.hi, 1e-6),
            "shape {i}: {lo} {hi}"
        );
        assert_close3(m.positions[0], s.v0, 1e-6);
        assert_eq!(m.triangles[0], [0, 1, 2]);
        assert_eq!(*m.triangles.last().unwrap(), s.flast);
        let uv = m.uvs.as_ref().unwrap()[0];
        assert!(
            (uv - Vec2::from_array(s.uv0)).abs().max_element() < 1e-6,
            "{uv}"
        );
        assert_close3(m.normals.as_ref().unwrap()[0], s.n0, 1e-5);
    }
    let e = load_serialized(data("matpreview.serialized"), 3).unwrap_err();
    assert_eq!(e.kind, MeshErrorKind::IndexOutOfRange);
    assert!(
        e.to_string()
            .ends_with("matpreview.serialized: shape index 3 out of range (3 shapes)"),
        "{e}"
    );
}

#[test]
fn loads_are_fast() {
    // The largest test file (2078 + 29439 vertices of zlib data) must load well under a second
    // even in the dev profile; in practice it takes about 15 ms.
    let t = std::time::Instant::now();
    for i in 0..3 {
        load_serialized(data("matpreview.serialized"), i).unwrap();
    }
    load_ply(data("bunny_lowres.ply")).unwrap();
    assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
}
