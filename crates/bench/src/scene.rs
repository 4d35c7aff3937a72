//! Benchmark scenes: generated meshes and a minimal loader for the OBJ/PLY shapes of a Mitsuba 0.6
//! style `scene_v3.xml` (shape `filename` + `to_world` `matrix`, and the perspective sensor).
//!
//! The XML handling is a deliberately small tag scanner (not a full XML parser): it only has to
//! read the benchmark scenes in `/work/shared/scenes`.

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

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("{name}=\"");
    let s = tag.find(&key)? + key.len();
    let e = tag[s..].find('"')? + s;
    Some(&tag[s..e])
}

fn parse_matrix(s: &str) -> Result<Mat4, String> {
    let v: Vec<f32> = s
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|x| !x.is_empty())
        .map(|x| {
            x.parse::<f32>()
                .map_err(|e| format!("bad matrix value {x}: {e}"))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != 16 {
        return Err(format!("matrix needs 16 values, got {}", v.len()));
    }
    // Row-major in the file.
    Ok(Mat4::from_cols_array(&[
        v[0], v[4], v[8], v[12], v[1], v[5], v[9], v[13], v[2], v[6], v[10], v[14], v[3], v[7],
        v[11], v[15],
    ]))
}

fn load_obj(path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), String> {
    let (models, _) = tobj::load_obj(path, &tobj::GPU_LOAD_OPTIONS)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for m in models {
        let base = pos.len() as u32;
        pos.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2])),
        );
        tris.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|c| [c[0] + base, c[1] + base, c[2] + base]),
        );
    }
    Ok((pos, tris))
}

fn load_ply(path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), String> {
    use ply_rs_bw::ply::Property;
    let mut f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let p = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let ply = p
        .read_ply(&mut f)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let num = |p: Option<&Property>| -> f32 {
        match p {
            Some(Property::Float(x)) => *x,
            Some(Property::Double(x)) => *x as f32,
            _ => f32::NAN,
        }
    };
    let pos: Vec<Vec3> = ply
        .payload
        .get("vertex")
        .ok_or("ply without vertices")?
        .iter()
        .map(|v| Vec3::new(num(v.get("x")), num(v.get("y")), num(v.get("z"))))
        .collect();
    let mut tris = Vec::new();
    for f in ply.payload.get("face").map(|v| v.as_slice()).unwrap_or(&[]) {
        let idx: Vec<u32> = match f.get("vertex_indices").or(f.get("vertex_index")) {
            Some(Property::ListInt(v)) => v.iter().map(|&x| x as u32).collect(),
            Some(Property::ListUInt(v)) => v.clone(),
            Some(Property::ListUShort(v)) => v.iter().map(|&x| x as u32).collect(),
            Some(Property::ListUChar(v)) => v.iter().map(|&x| x as u32).collect(),
            _ => return Err("ply face without vertex indices".into()),
        };
        for k in 1..idx.len().saturating_sub(1) {
            tris.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    Ok((pos, tris))
}

/// Loads all OBJ/PLY shapes of a Mitsuba scene XML with their transforms, and its camera.
pub fn load_mitsuba_xml(path: &Path) -> Result<Mesh, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut mesh = Mesh::default();
    let mut rest = text.as_str();
    while let Some(s) = rest.find("<shape") {
        let block_end = rest[s..].find("</shape>").map_or(rest.len(), |e| s + e);
        let block = &rest[s..block_end];
        rest = &rest[block_end.min(rest.len())..];
        if rest.starts_with("</shape>") {
            rest = &rest[8..];
        }
        let head = &block[..block.find('>').unwrap_or(block.len())];
        let ty = attr(head, "type").unwrap_or("");
        if ty != "obj" && ty != "ply" {
            continue;
        }
        let Some(fname) = block
            .find("name=\"filename\"")
            .and_then(|i| attr(&block[i..], "value"))
        else {
            continue;
        };
        let m = match block
            .find("<matrix")
            .and_then(|i| attr(&block[i..], "value"))
        {
            Some(v) => parse_matrix(v)?,
            None => Mat4::IDENTITY,
        };
        let file = dir.join(fname);
        let (p, t) = if ty == "obj" {
            load_obj(&file)?
        } else {
            load_ply(&file)?
        };
        mesh.append(&p, &t, m);
    }
    if let Some(s) = text.find("<sensor") {
        let block = &text[s..text[s..].find("</sensor>").map_or(text.len(), |e| s + e)];
        let fov = block
            .find("name=\"fov\"")
            .and_then(|i| attr(&block[i..], "value"))
            .and_then(|v| v.parse::<f32>().ok())
            .unwrap_or(45.0);
        if let Some(v) = block
            .find("<matrix")
            .and_then(|i| attr(&block[i..], "value"))
        {
            let m = parse_matrix(v)?;
            let o = m.transform_point3(Vec3::ZERO);
            let f = m.transform_vector3(Vec3::Z).normalize();
            let up = m.transform_vector3(Vec3::Y).normalize();
            mesh.camera = Some((o, f, up, fov));
        }
    }
    if mesh.triangles.is_empty() {
        return Err(format!("{}: no obj/ply shapes found", path.display()));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_scene_size_and_matrix_parsing() {
        let m = displaced_sphere_in_box(10_000);
        // 2 nu (nv - 1) sphere triangles + 12 box triangles, nv = 50, nu = 100.
        assert_eq!(m.triangles.len(), 2 * 100 * 49 + 12);
        assert!(m
            .triangles
            .iter()
            .all(|t| t.iter().all(|&i| (i as usize) < m.positions.len())));
        let t = parse_matrix("1 0 0 5 0 1 0 6 0 0 1 7 0 0 0 1").unwrap();
        assert_eq!(t.transform_point3(Vec3::ZERO), Vec3::new(5.0, 6.0, 7.0));
        assert!(parse_matrix("1 2 3").is_err());
    }
}
