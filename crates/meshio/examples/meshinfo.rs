//! Prints vertex/triangle counts, bounds and load time of mesh files (a manual check tool):
//! `cargo run -p bslc-meshio --example meshinfo -- FILE [SHAPE_INDEX]`.

use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: meshinfo FILE [SHAPE_INDEX]");
        std::process::exit(2);
    };
    let t = Instant::now();
    let result = if path.ends_with(".obj") {
        bslc_meshio::load_obj(path, true)
    } else if path.ends_with(".ply") {
        bslc_meshio::load_ply(path)
    } else {
        let index = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
        bslc_meshio::load_serialized(path, index)
    };
    let dt = t.elapsed();
    match result {
        Ok(m) => {
            let (lo, hi) = m.bbox().unwrap_or_default();
            println!(
                "{path}: {} vertices, {} triangles, normals {}, uvs {}, bbox {lo} .. {hi}, {:.2} ms",
                m.vertex_count(),
                m.triangle_count(),
                m.normals.is_some(),
                m.uvs.is_some(),
                dt.as_secs_f64() * 1e3
            );
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
