//! Format semantics and every error case, on small files written by hand or by the test-only
//! writers below, plus fuzzing by truncation and mutation.

use bslc_meshio::*;
use bslc_testkit::rng::XorShift;
use glam::{Vec2, Vec3};
use std::io::Write;
use std::path::Path;

fn obj(text: &str) -> Result<Mesh, MeshError> {
    parse_obj(Path::new("meshes/a.obj"), text.as_bytes(), true)
}

fn ply(bytes: &[u8]) -> Result<Mesh, MeshError> {
    parse_ply(Path::new("m.ply"), bytes)
}

#[track_caller]
fn err_is(r: Result<Mesh, MeshError>, kind: MeshErrorKind, text: &str) {
    match r {
        Ok(m) => panic!(
            "expected error '{text}', got a mesh of {} vertices",
            m.vertex_count()
        ),
        Err(e) => {
            assert_eq!(e.kind, kind, "{e}");
            assert_eq!(e.to_string(), text);
        }
    }
}

// ---------------------------------------------------------------- OBJ

#[test]
fn obj_fan_triangulation_dedup_and_relative_indices() {
    let m = obj("# a pentagon and a quad sharing an edge\n\
                 o thing\ng group\nusemtl red\ns 1\n\
                 v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n\
                 v 3 0 0 1.0\n\
                 f 1 2 3 4 5\n\
                 f -5 -1 -4\n\
                 l 1 2\n")
    .unwrap();
    // Pentagon fan (0,1,2), (0,2,3), (0,3,4); then -5 = v2, -1 = v6 (new), -4 = v3.
    assert_eq!(
        m.triangles,
        vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [1, 5, 2]]
    );
    assert_eq!(m.positions.len(), 6);
    assert_eq!(m.positions[5], Vec3::new(3.0, 0.0, 0.0));
    assert!(m.normals.is_none() && m.uvs.is_none());
}

#[test]
fn obj_corners_with_different_uv_become_different_vertices() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0.25\nvt 0 1\nvt 0.5 0.5\n\
                vn 0 0 2\n\
                f 1/1/1 2/2/1 3/3/1\nf 1/4/1 3/3/1 2/2/1\n";
    let m = obj(text).unwrap();
    // Vertex 1 appears with vt 1 and vt 4: two output vertices; the others are shared.
    assert_eq!(m.positions.len(), 4);
    assert_eq!(m.triangles, vec![[0, 1, 2], [3, 2, 1]]);
    let uv = m.uvs.as_ref().unwrap();
    assert_eq!(uv[1], Vec2::new(1.0, 0.75), "flipped v");
    assert_eq!(uv[3], Vec2::new(0.5, 0.5));
    assert_eq!(m.normals.as_ref().unwrap()[0], Vec3::Z, "normalised");
    let raw = parse_obj(Path::new("a.obj"), text.as_bytes(), false).unwrap();
    assert_eq!(raw.uvs.as_ref().unwrap()[1], Vec2::new(1.0, 0.25));
    // v//vn corners and CRLF line ends.
    let m = obj("v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nvn 0 0 1\r\nf 1//1 2//1 3//1\r\n").unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    assert!(m.uvs.is_none() && m.normals.is_some());
}

#[test]
fn obj_degenerate_faces_are_kept() {
    let m = obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 1 2\n").unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 0, 1]]);
}

#[test]
fn obj_errors_name_file_and_line() {
    use MeshErrorKind::*;
    let v4 = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n";
    err_is(
        obj(&format!("{v4}f 1 2 5\n")),
        IndexOutOfRange,
        "meshes/a.obj:5: face index 5 out of range (4 vertices)",
    );
    err_is(
        obj(&format!("{v4}f 1 2 -5\n")),
        IndexOutOfRange,
        "meshes/a.obj:5: face index -5 out of range (4 vertices)",
    );
    err_is(
        obj(&format!("{v4}f 0 1 2\n")),
        IndexOutOfRange,
        "meshes/a.obj:5: face index 0 is invalid (OBJ indices start at 1)",
    );
    err_is(
        obj(&format!("{v4}vt 0 0\nf 1/2 2/1 3/1\n")),
        IndexOutOfRange,
        "meshes/a.obj:6: texture coordinate index 2 out of range (1 texture coordinates)",
    );
    err_is(
        obj(&format!("{v4}f 1//1 2//1 3//1\n")),
        IndexOutOfRange,
        "meshes/a.obj:5: normal index 1 out of range (0 normals)",
    );
    err_is(
        obj("v 0 0 0\nv 1 x 0\n"),
        Parse,
        "meshes/a.obj:2: cannot parse vertex position component 'x'",
    );
    err_is(
        obj("v 0 0\n"),
        Parse,
        "meshes/a.obj:1: vertex position needs 3 numbers, found 2",
    );
    err_is(
        obj("v 0 0 0\nv 1 nan 0\n"),
        NonFinite,
        "meshes/a.obj:2: vertex position component NaN is not finite",
    );
    err_is(
        obj("v 0 0 inf\n"),
        NonFinite,
        "meshes/a.obj:1: vertex position component inf is not finite",
    );
    err_is(
        obj("vn 0 0 0\n"),
        NonFinite,
        "meshes/a.obj:1: normal [0, 0, 0] has zero length",
    );
    err_is(
        obj("vt 0 NaN\n"),
        NonFinite,
        "meshes/a.obj:1: texture coordinate component NaN is not finite",
    );
    err_is(
        obj(&format!("{v4}f 1 2\n")),
        Parse,
        "meshes/a.obj:5: face with 2 corners (at least 3 needed)",
    );
    err_is(
        obj(&format!("{v4}f 1/1/1/1 2 3\n")),
        Parse,
        "meshes/a.obj:5: malformed face corner '1/1/1/1'",
    );
    err_is(
        obj(&format!("{v4}f 1 2 3.5\n")),
        Parse,
        "meshes/a.obj:5: cannot parse face index '3.5'",
    );
    err_is(
        obj(&format!("{v4}vn 0 0 1\nf 1//1 2//1 3//1\nf 1 3 4\n")),
        Parse,
        "meshes/a.obj:7: face corner without a normal index, while other corners have one",
    );
    err_is(
        obj(&format!("{v4}vt 0 0\nf 1 2 3\nf 1/1 3/1 4/1\n")),
        Parse,
        "meshes/a.obj:6: face corner without a texture coordinate index, while other corners have one",
    );
    err_is(
        obj(v4),
        Empty,
        "meshes/a.obj: mesh has no triangles (0 vertices)",
    );
    err_is(
        obj(""),
        Empty,
        "meshes/a.obj: mesh has no triangles (0 vertices)",
    );
    let e = load_obj("/nonexistent/dir/x.obj", true).unwrap_err();
    assert_eq!(e.kind, Io);
    assert!(
        e.to_string()
            .starts_with("/nonexistent/dir/x.obj: cannot read"),
        "{e}"
    );
}

// ---------------------------------------------------------------- PLY

/// The reference mesh of the ascii/binary comparison: a quad and a triangle with normals,
/// uvs (named s, t), an extra per-vertex colour, an `edge` element between vertices and faces,
/// a per-face list of extra values and a trailing `material` element.
const ASCII_PLY: &str = "ply\n\
format ascii 1.0\n\
comment written by hand\n\
element vertex 5\n\
property float x\nproperty float y\nproperty float z\n\
property uchar red\n\
property float nx\nproperty float ny\nproperty float nz\n\
property float s\nproperty float t\n\
element edge 2\n\
property int vertex1\nproperty int vertex2\n\
element face 2\n\
property list uchar float extra\n\
property list uchar int vertex_indices\n\
property uchar flags\n\
element material 1\n\
property list uint uchar name\n\
end_header\n\
0 0 0 255 0 0 2 0 0\n\
1 0 0 0 0 0 1 1 0\n\
1 1 0 7 0 0 1 1 1\n\
0 1 0 9 0 0 3 0 1\n\
2 0 0.5 1 0 0.6 0.8 0.5 0.25\n\
0 1\n1 2\n\
2 0.5 0.25 4 0 1 2 3 9\n\
0 3 3 1 4 1\n\
3 65 66 67\n";

fn reference_mesh() -> Mesh {
    ply(ASCII_PLY.as_bytes()).unwrap()
}

/// Test-only binary PLY writer for the reference mesh's data with chosen types.
fn binary_ply(big_endian: bool, pos_double: bool, index_type: &str, count_type: &str) -> Vec<u8> {
    let m = reference_mesh();
    let mut h = String::from("ply\n");
    h += if big_endian {
        "format binary_big_endian 1.0\n"
    } else {
        "format binary_little_endian 1.0\n"
    };
    let ft = if pos_double { "double" } else { "float" };
    h += &format!(
        "element vertex {}\nproperty {ft} x\nproperty {ft} y\nproperty {ft} z\n",
        m.positions.len()
    );
    h += "property uchar red\nproperty float nx\nproperty float ny\nproperty float nz\n";
    h += "property float texture_u\nproperty float texture_v\n";
    h += "element edge 2\nproperty int vertex1\nproperty int vertex2\n";
    h += &format!("element face 2\nproperty list uchar float extra\nproperty list {count_type} {index_type} vertex_index\nproperty uchar flags\n");
    h += "element material 1\nproperty list uint uchar name\nend_header\n";
    let mut b = h.into_bytes();
    macro_rules! put {
        ($v:expr) => {
            if big_endian {
                b.extend_from_slice(&$v.to_be_bytes())
            } else {
                b.extend_from_slice(&$v.to_le_bytes())
            }
        };
    }
    let normals = m.normals.as_ref().unwrap();
    let uvs = m.uvs.as_ref().unwrap();
    // Normals in the reference are already normalised; write the raw unnormalised ones of the
    // ascii file for vertex 0 and 3 to check that normalisation happens in both paths.
    let raw_n = [
        Vec3::new(0.0, 0.0, 2.0),
        Vec3::Z,
        Vec3::Z,
        Vec3::new(0.0, 0.0, 3.0),
        normals[4],
    ];
    for i in 0..m.positions.len() {
        for c in m.positions[i].to_array() {
            if pos_double {
                put!(c as f64)
            } else {
                put!(c)
            }
        }
        b.push(i as u8);
        for c in raw_n[i].to_array() {
            put!(c);
        }
        for c in uvs[i].to_array() {
            put!(c);
        }
    }
    for (a, c) in [(0i32, 1i32), (1, 2)] {
        put!(a);
        put!(c);
    }
    let faces: [&[u32]; 2] = [&[0, 1, 2, 3], &[3, 1, 4]];
    for (k, f) in faces.iter().enumerate() {
        b.push(k as u8); // `extra` list: k floats
        for _ in 0..k {
            put!(0.5f32);
        }
        match count_type {
            "uchar" => b.push(f.len() as u8),
            "ushort" => put!(f.len() as u16),
            _ => put!(f.len() as u32),
        }
        for &i in *f {
            match index_type {
                "uchar" => b.push(i as u8),
                "short" => put!(i as i16),
                "uint" => put!(i),
                _ => put!(i as i32),
            }
        }
        b.push(9);
    }
    put!(3u32);
    b.extend_from_slice(b"ABC");
    b
}

#[test]
fn ply_ascii_reads_all_attributes_and_skips_the_rest() {
    let m = reference_mesh();
    assert_eq!(m.positions.len(), 5);
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [3, 1, 4]]);
    assert_eq!(m.positions[4], Vec3::new(2.0, 0.0, 0.5));
    let n = m.normals.as_ref().unwrap();
    assert_eq!(n[0], Vec3::Z);
    assert_eq!(n[3], Vec3::Z);
    assert!((n[4] - Vec3::new(0.0, 0.6, 0.8)).length() < 1e-6);
    assert_eq!(
        m.uvs.as_ref().unwrap()[4],
        Vec2::new(0.5, 0.25),
        "s,t read as uv, not flipped"
    );
}

#[test]
fn ply_binary_variants_equal_ascii() {
    let reference = reference_mesh();
    for be in [false, true] {
        for dbl in [false, true] {
            for (it, ct) in [
                ("int", "uchar"),
                ("uint", "ushort"),
                ("uchar", "uint"),
                ("short", "uchar"),
            ] {
                let m = ply(&binary_ply(be, dbl, it, ct))
                    .unwrap_or_else(|e| panic!("{be} {dbl} {it} {ct}: {e}"));
                assert_eq!(m, reference, "big endian {be}, double {dbl}, {ct} {it}");
            }
        }
    }
}

#[test]
fn ply_errors() {
    use MeshErrorKind::*;
    let good = binary_ply(false, false, "int", "uchar");
    let header_len = good.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    // Vertex records are 3*4 + 1 + 3*4 + 2*4 = 33 bytes: cut inside vertex 2.
    err_is(
        ply(&good[..header_len + 33 * 2 + 10]),
        Truncated,
        "m.ply: truncated: expected 5 vertices, file ends after 2",
    );
    // Cut in the faces (after the 16 bytes of edges and the first face record of 1+1+16+1).
    err_is(
        ply(&good[..header_len + 33 * 5 + 16 + 19 + 3]),
        Truncated,
        "m.ply: truncated: expected 2 faces, file ends after 1",
    );
    err_is(
        ply(&good[..header_len + 33 * 5 + 5]),
        Truncated,
        "m.ply: truncated: expected 2 'edge' elements, file ends after 0",
    );
    err_is(
        ply(&good[..good.len() - 1]),
        Truncated,
        "m.ply: truncated: expected 1 'material' elements, file ends after 0",
    );
    let mut bad = good.clone();
    bad[header_len + 33 * 5 + 16 + 19 + 2 + 4] = 7; // second face, second index: 1 → 7
    err_is(
        ply(&bad),
        IndexOutOfRange,
        "m.ply: face 1: vertex index 7 out of range (5 vertices)",
    );
    let mut nan = good.clone();
    nan[header_len + 33 + 4..header_len + 33 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    err_is(
        ply(&nan),
        NonFinite,
        "m.ply: vertex 1: position [1, NaN, 0] is not finite",
    );
    let mut zero_n = good.clone();
    zero_n[header_len + 13 + 8..header_len + 13 + 12].copy_from_slice(&0f32.to_le_bytes());
    err_is(
        ply(&zero_n),
        NonFinite,
        "m.ply: vertex 0: normal [0, 0, 0] is not finite or has zero length",
    );
    // ascii: errors give the line.
    let a = ASCII_PLY.replace("1 1 0 7 0 0 1 1 1", "1 1 0 7 0 zero 1 1 1");
    err_is(
        ply(a.as_bytes()),
        Parse,
        "m.ply:26: vertex 2: cannot parse number 'zero'",
    );
    let a = ASCII_PLY.replace("0 3 3 1 4 1", "0 3 3 1 9 1");
    err_is(
        ply(a.as_bytes()),
        IndexOutOfRange,
        "m.ply:32: face 1: vertex index 9 out of range (5 vertices)",
    );
    let a = ASCII_PLY.replace("0 3 3 1 4 1", "0 2 3 1 1");
    err_is(
        ply(a.as_bytes()),
        Parse,
        "m.ply:32: face 1: polygon with 2 vertices",
    );
    let a = ASCII_PLY.replace("0 3 3 1 4 1", "0 3 3 1 4.5 1");
    err_is(
        ply(a.as_bytes()),
        Parse,
        "m.ply:32: face 1: '4.5' is not an integer",
    );
    let cut = &ASCII_PLY[..ASCII_PLY.find("2 0 0.5 1").unwrap()];
    err_is(
        ply(cut.as_bytes()),
        Truncated,
        "m.ply: truncated: expected 5 vertices, file ends after 4",
    );
    // Headers.
    err_is(
        ply(b"plx\n"),
        Parse,
        "m.ply:1: not a PLY file (first line is not 'ply')",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nelement vertex 1\n"),
        Truncated,
        "m.ply: truncated: header has no end_header line",
    );
    err_is(
        ply(b"ply\nformat binary 1.0\nend_header\n"),
        Parse,
        "m.ply:2: unknown PLY format Some(\"binary\")",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty real x\nend_header\n"),
        Parse,
        "m.ply:4: unknown property type 'real'",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n"),
        Parse,
        "m.ply:3: bad element count '-1'",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nproperty float x\nend_header\n"),
        Parse,
        "m.ply:3: property before any element",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nbogus\nend_header\n"),
        Parse,
        "m.ply:3: unknown header keyword 'bogus'",
    );
    err_is(
        ply(b"ply\nelement vertex 0\nend_header\n"),
        Parse,
        "m.ply:3: header has no format line",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n"),
        Parse,
        "m.ply: vertex element lacks scalar x, y, z",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n"),
        Empty,
        "m.ply: mesh has no triangles (1 vertices)",
    );
    err_is(
        ply(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int idx\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        Parse,
        "m.ply: face element has no list vertex_indices / vertex_index",
    );
    // A huge count in a tiny file is a truncation, not an allocation.
    let huge = b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
    err_is(
        ply(huge),
        Truncated,
        "m.ply: truncated: expected 4000000000000 vertices, file ends after 0",
    );
}

// ---------------------------------------------------------------- serialized

/// Test-only writer of one `.serialized` shape stream (version 3 or 4).
fn serialized_shape(version: u16, m: &Mesh, double: bool, colors: bool) -> Vec<u8> {
    let mut raw = Vec::new();
    let mut flags = if double { 0x2000u32 } else { 0x1000 };
    if m.normals.is_some() {
        flags |= 1;
    }
    if m.uvs.is_some() {
        flags |= 2;
    }
    if colors {
        flags |= 8;
    }
    raw.extend_from_slice(&flags.to_le_bytes());
    if version == 4 {
        raw.extend_from_slice(b"test shape\0");
    }
    raw.extend_from_slice(&(m.positions.len() as u64).to_le_bytes());
    raw.extend_from_slice(&(m.triangles.len() as u64).to_le_bytes());
    let real = |raw: &mut Vec<u8>, v: f32| {
        if double {
            raw.extend_from_slice(&(v as f64).to_le_bytes())
        } else {
            raw.extend_from_slice(&v.to_le_bytes())
        }
    };
    for p in &m.positions {
        p.to_array().iter().for_each(|&c| real(&mut raw, c));
    }
    for n in m.normals.iter().flatten() {
        n.to_array().iter().for_each(|&c| real(&mut raw, c));
    }
    for uv in m.uvs.iter().flatten() {
        uv.to_array().iter().for_each(|&c| real(&mut raw, c));
    }
    if colors {
        for _ in 0..3 * m.positions.len() {
            real(&mut raw, 0.5);
        }
    }
    for t in &m.triangles {
        t.iter()
            .for_each(|i| raw.extend_from_slice(&i.to_le_bytes()));
    }
    let mut out = Vec::new();
    out.extend_from_slice(&0x041Cu16.to_le_bytes());
    out.extend_from_slice(&version.to_le_bytes());
    let mut z = flate2::write::ZlibEncoder::new(out, flate2::Compression::default());
    z.write_all(&raw).unwrap();
    z.finish().unwrap()
}

/// A whole file: the shapes concatenated and the end-of-file dictionary.
fn serialized_file(version: u16, shapes: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut offsets = Vec::new();
    for s in shapes {
        offsets.push(out.len() as u64);
        out.extend_from_slice(s);
    }
    for o in offsets {
        if version == 4 {
            out.extend_from_slice(&o.to_le_bytes());
        } else {
            out.extend_from_slice(&(o as u32).to_le_bytes());
        }
    }
    out.extend_from_slice(&(shapes.len() as u32).to_le_bytes());
    out
}

#[test]
fn serialized_round_trips_v3_v4_single_double() {
    let a = shapes::cube();
    let mut b = shapes::uv_sphere(12);
    b.uvs = None;
    let mut c = shapes::disk(5);
    c.normals = None;
    for version in [3u16, 4] {
        for double in [false, true] {
            let file = serialized_file(
                version,
                &[
                    serialized_shape(version, &a, double, false),
                    serialized_shape(version, &b, double, true),
                    serialized_shape(version, &c, double, false),
                ],
            );
            let p = Path::new("t.serialized");
            for (i, m) in [&a, &b, &c].iter().enumerate() {
                let got = parse_serialized(p, &file, i as u32).unwrap();
                assert_eq!(got.triangles, m.triangles);
                assert_eq!(got.uvs, m.uvs, "v{version} double {double} shape {i}");
                assert_eq!(got.positions.len(), m.positions.len());
                for (g, e) in got.positions.iter().zip(&m.positions) {
                    assert!((*g - *e).length() < 1e-6);
                }
                assert_eq!(got.normals.is_some(), m.normals.is_some());
            }
        }
    }
}

#[test]
fn serialized_errors() {
    use MeshErrorKind::*;
    let p = Path::new("t.serialized");
    let shape = serialized_shape(4, &shapes::cube(), false, false);
    let file = serialized_file(4, &[shape.clone(), shape.clone()]);
    let s = |b: &[u8], i| parse_serialized(p, b, i);
    err_is(
        s(&file, 2),
        IndexOutOfRange,
        "t.serialized: shape index 2 out of range (2 shapes)",
    );
    err_is(
        s(&file[..1], 0),
        Truncated,
        "t.serialized: truncated: file shorter than its header",
    );
    err_is(
        s(b"\x1d\x04\x04\x00", 0),
        Parse,
        "t.serialized: not a serialized mesh (magic 0x041d)",
    );
    err_is(
        s(b"\x1c\x04\x05\x00", 0),
        Unsupported,
        "t.serialized: unsupported serialized version 5",
    );
    err_is(
        s(&shape[..shape.len() / 2], 0),
        Truncated,
        "t.serialized: shape 0: truncated: stream ends in the positions",
    );
    let mut garbage = shape.clone();
    for b in &mut garbage[6..20] {
        *b ^= 0x5a;
    }
    let e = s(&garbage, 0).unwrap_err();
    assert!(matches!(e.kind, Parse | Truncated), "{e}");
    assert!(e.to_string().starts_with("t.serialized: shape 0: "), "{e}");
    // A bad offset in the dictionary.
    let mut bad = file.clone();
    let n = bad.len();
    bad[n - 12..n - 4].copy_from_slice(&12345678u64.to_le_bytes());
    err_is(
        s(&bad, 1),
        Parse,
        "t.serialized: shape 1: shape offset points outside the file",
    );
    // An out-of-range index inside the stream.
    let mut m = shapes::cube();
    m.triangles[3][1] = 99;
    err_is(
        s(&serialized_shape(4, &m, false, false), 0),
        IndexOutOfRange,
        "t.serialized: shape 0: triangle 3: vertex index 99 out of range (24 vertices)",
    );
}

// ---------------------------------------------------------------- fuzzing

/// Truncated and mutated copies of valid files must give a mesh or an error, never a panic or
/// an abort. Mutations favour the bytes that steer parsing (digits, separators, headers).
#[test]
fn fuzzed_files_never_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let read = |n: &str| std::fs::read(dir.join(n)).unwrap();
    let obj_seed = read("veach_ajar_Mesh014.obj");
    let ply_ascii = read("bunny_lowres.ply");
    let ply_bin = binary_ply(true, false, "int", "uchar");
    let ser = serialized_file(
        4,
        &[
            serialized_shape(4, &shapes::uv_sphere(8), false, true),
            serialized_shape(4, &shapes::cube(), true, false),
        ],
    );
    let mut rng = XorShift(0x2545_F491_4F6C_DD1D);
    let alphabet = b"0123456789-+./ \n\te#fvntx";
    let (mut cases, mut errors, mut truncations) = (0, 0, 0);
    for (kind, seed) in [
        ("obj", &obj_seed),
        ("ply", &ply_ascii),
        ("ply", &ply_bin),
        ("ser", &ser),
    ] {
        let n = if kind == "ser" { 600 } else { 900 };
        for case in 0..n {
            let mut b = seed.clone();
            if case % 3 == 0 {
                b.truncate((rng.next_u64() as usize) % b.len());
                truncations += 1;
            } else {
                for _ in 0..1 + rng.next_u64() % 6 {
                    let i = (rng.next_u64() as usize) % b.len();
                    b[i] = if rng.next_u64() & 1 == 0 {
                        alphabet[(rng.next_u64() as usize) % alphabet.len()]
                    } else {
                        rng.next_u64() as u8
                    };
                }
            }
            cases += 1;
            let r = match kind {
                "obj" => parse_obj(Path::new("f.obj"), &b, true),
                "ply" => parse_ply(Path::new("f.ply"), &b),
                _ => parse_serialized(Path::new("f.serialized"), &b, (case % 3) as u32),
            };
            if let Err(e) = r {
                errors += 1;
                assert!(e.to_string().starts_with("f."), "{e}");
            } else if let Ok(m) = r {
                // Whatever was accepted satisfies the crate invariants.
                let mut m2 = m.clone();
                m2.validate(Path::new("x")).unwrap();
            }
        }
    }
    assert_eq!(cases, 3300);
    assert!(
        errors >= truncations / 2,
        "{errors} errors, {truncations} truncations"
    );
}

#[test]
fn ply_binary_vertex_records_with_lists_use_the_general_reader() {
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
property list uchar float junk\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar uint vertex_indices\nend_header\n"
        .to_vec();
    let verts = [
        ([0.0f32, 0.0, 0.0], 0u8),
        ([1.0, 0.0, 0.0], 2),
        ([0.0, 1.0, 2.0], 1),
    ];
    for (p, junk) in verts {
        b.extend_from_slice(&p[0].to_le_bytes());
        b.push(junk);
        for k in 0..junk {
            b.extend_from_slice(&(k as f32 + 9.0).to_le_bytes());
        }
        b.extend_from_slice(&p[1].to_le_bytes());
        b.extend_from_slice(&p[2].to_le_bytes());
    }
    let vertex_end = b.len();
    b.push(3);
    for i in [2u32, 0, 1] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    let m = ply(&b).unwrap();
    assert_eq!(
        m.positions,
        vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, 1.0, 2.0)]
    );
    assert_eq!(m.triangles, vec![[2, 0, 1]]);
    // Cut inside the list of vertex 1.
    let cut = vertex_end - 12 - 12;
    err_is(
        ply(&b[..cut]),
        MeshErrorKind::Truncated,
        "m.ply: truncated: expected 3 vertices, file ends after 1",
    );
}

#[test]
fn ply_elements_without_properties_are_skipped_at_once() {
    // A huge count of empty records must neither loop nor allocate.
    let text = "ply\nformat ascii 1.0\nelement nothing 18000000000000000000\n\
element vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_index\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let t = std::time::Instant::now();
    let m = ply(text.as_bytes()).unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    assert!(t.elapsed().as_secs_f64() < 1.0);
}
