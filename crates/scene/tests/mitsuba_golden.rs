//! Cross-check against Mitsuba 3.9.1's own parser: for every bundled top-level scene the IR must have
//! the same objects (class, plugin type, id, file, position) in the same order, the same properties
//! with the same values, the same child edges, and spectra must convert to the same sRGB values.
//! The golden file was produced by `tests/golden/dump_mitsuba_parse.py` (see the README there).

use bslc_scene::{load_file, ColorUse, ObjectId, SceneDesc, Spectrum, Value};
use std::path::Path;

struct Node {
    line: usize,
    class: String,
    ty: String,
    id: Option<String>,
    file: u32,
    offset: u32,
    props: Vec<(String, String, Vec<String>)>,
    srgb: Vec<(String, String, [f64; 3])>,
    children: Vec<(Option<String>, u32)>,
}

fn parse_golden(text: &str) -> Vec<(String, Vec<Node>)> {
    let mut out: Vec<(String, Vec<Node>)> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let (head, rest) = line.split_once(' ').unwrap_or((line, ""));
        match head {
            "file" => out.push((rest.to_string(), Vec::new())),
            "node" => {
                let f: Vec<&str> = rest.split(' ').collect();
                out.last_mut().unwrap().1.push(Node {
                    line: ln + 1,
                    class: f[1].into(),
                    ty: f[2].into(),
                    id: (f[3] != "-").then(|| f[3].to_string()),
                    file: f[4].parse().unwrap(),
                    offset: f[5].parse().unwrap(),
                    props: Vec::new(),
                    srgb: Vec::new(),
                    children: Vec::new(),
                });
            }
            _ => {
                let node = out.last_mut().unwrap().1.last_mut().unwrap();
                let mut it = rest.splitn(3, ' ');
                let (a, b, c) = (
                    it.next().unwrap_or(""),
                    it.next().unwrap_or(""),
                    it.next().unwrap_or(""),
                );
                match head {
                    "child" => node
                        .children
                        .push(((a != "-").then(|| a.to_string()), b.parse().unwrap())),
                    "prop" => {
                        let vals = if b == "string" {
                            vec![c.to_string()]
                        } else {
                            c.split(' ').map(str::to_string).collect()
                        };
                        node.props.push((a.into(), b.into(), vals))
                    }
                    "srgb" => {
                        let v: Vec<f64> = c.split(' ').map(|x| x.parse().unwrap()).collect();
                        node.srgb.push((a.into(), b.into(), [v[0], v[1], v[2]]));
                    }
                    _ => panic!("bad golden line {}: {line}", ln + 1),
                }
            }
        }
    }
    out
}

fn class_name(s: &SceneDesc, id: ObjectId) -> String {
    format!("{:?}", s.object(id).class)
}

fn nums(v: &[String]) -> Vec<f64> {
    v.iter().map(|x| x.parse::<f64>().unwrap()).collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * (1.0 + b.abs())
}

#[test]
fn ir_matches_mitsuba_parser_on_all_scenes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let golden = std::fs::read_to_string(dir.join("golden/mitsuba-3.9.1-parse.txt")).unwrap();
    let scenes = parse_golden(&golden);
    assert_eq!(scenes.len(), 33);
    let (mut n_props, mut n_srgb) = (0, 0);
    for (rel, nodes) in &scenes {
        let (s, _) = load_file(&dir.join("data").join(rel), &[])
            .unwrap_or_else(|e| panic!("{rel}: {}", e.render()));
        assert_eq!(s.objects.len(), nodes.len(), "{rel}: object count");
        for (i, g) in nodes.iter().enumerate() {
            let id = ObjectId(i as u32);
            let o = s.object(id);
            let ctx = format!("{rel} node {i} (golden line {})", g.line);
            assert_eq!(class_name(&s, id), g.class, "{ctx}");
            assert_eq!(o.type_name, g.ty, "{ctx}");
            assert_eq!(o.id, g.id, "{ctx}");
            assert_eq!(o.span.file.0, g.file, "{ctx}: file index");
            // pugixml's offset_debug points at the tag name, one byte after '<'.
            assert_eq!(o.span.start + 1, g.offset, "{ctx}: offset");
            assert_eq!(o.props.len(), g.props.len(), "{ctx}: property count");
            for (name, kind, vals) in &g.props {
                n_props += 1;
                let p = o
                    .prop(name)
                    .unwrap_or_else(|| panic!("{ctx}: missing property {name}"));
                let ok = match (kind.as_str(), &p.value) {
                    ("int", Value::Integer(v)) => vals[0].parse::<i64>().unwrap() == *v,
                    ("float", Value::Float(v)) => nums(vals)[0] == *v,
                    ("bool", Value::Boolean(v)) => (vals[0] == "true") == *v,
                    ("string", Value::String(v)) => vals[0] == *v,
                    ("vector", Value::Vector(v) | Value::Point(v)) => nums(vals) == v.to_array(),
                    ("color", Value::Rgb(v)) => nums(vals) == v.to_vec(),
                    ("transform", Value::Transform(m)) => {
                        let want = nums(vals);
                        (0..16).all(|k| close(m.col(k % 4)[k / 4], want[k], 1e-12))
                    }
                    ("spectrum", Value::Spectrum(Spectrum::Uniform(v))) => {
                        vals[0] == "uniform" && nums(&vals[1..])[0] == *v
                    }
                    (
                        "spectrum",
                        Value::Spectrum(Spectrum::Sampled {
                            wavelengths,
                            values,
                        }),
                    ) => {
                        let f = nums(vals);
                        let n = f[0] as usize;
                        n == wavelengths.len()
                            && (0..n).all(|k| {
                                f[1 + 2 * k] == wavelengths[k] && f[2 + 2 * k] == values[k]
                            })
                    }
                    _ => false,
                };
                assert!(
                    ok,
                    "{ctx}: property {name}: golden {kind} {vals:?}, ours {:?}",
                    p.value
                );
            }
            for (name, usage, want) in &g.srgb {
                n_srgb += 1;
                let Value::Spectrum(sp) = &o.prop(name).unwrap().value else {
                    panic!("{ctx}: {name} is not a spectrum");
                };
                let u = match usage.as_str() {
                    "reflectance" => ColorUse::Reflectance,
                    "unbounded" => ColorUse::Unbounded,
                    _ => ColorUse::Emission,
                };
                let got = sp.to_rgb(u);
                for k in 0..3 {
                    assert!(
                        (got[k] - want[k]).abs() <= 1e-4 * want[k].abs().max(1e-3),
                        "{ctx}: {name} as {usage}: got {got:?}, Mitsuba {want:?}"
                    );
                }
            }
            let kids: Vec<(Option<String>, u32)> = o
                .children
                .iter()
                .map(|c| (c.name.clone(), c.object.0))
                .collect();
            assert_eq!(kids, g.children, "{ctx}: children");
        }
    }
    // Guard against a golden file that silently lost its content.
    assert!(
        n_props > 1000 && n_srgb > 30,
        "props {n_props}, srgb {n_srgb}"
    );
}
