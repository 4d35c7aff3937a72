//! The corpus of malformed inputs: every class of bad scene, mesh, texture and command-line value
//! is refused with exit code 2, a message naming the problem (with `file:line:col` for scene
//! errors), no panic and no output file (an existing output is left as it was). (Huge but valid
//! text meshes: bslc-meshio's tests/large_text.rs.)

mod common;

use common::{run, scene, scratch};

fn obj_shape(file: &str) -> String {
    scene(&format!(
        r#"<shape type="obj"><string name="filename" value="{file}"/></shape>"#
    ))
}

fn ply_shape(file: &str) -> String {
    scene(&format!(
        r#"<shape type="ply"><string name="filename" value="{file}"/></shape>"#
    ))
}

fn textured(file: &str) -> String {
    scene(&format!(
        r#"<shape type="rectangle"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{file}"/></texture></bsdf></shape>"#
    ))
}

const RECT: &str = r#"<shape type="rectangle"/>"#;

const PLY_HEAD: &str = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

/// One class of bad input.
struct Case {
    class: &'static str,
    xml: String,
    files: Vec<(&'static str, Vec<u8>)>,
    args: Vec<&'static str>,
    /// Text the message must contain.
    needle: &'static str,
    /// `file:line:` prefix the message must contain (scene errors).
    location: Option<&'static str>,
}

fn case(class: &'static str, xml: String, needle: &'static str, loc: Option<&'static str>) -> Case {
    Case {
        class,
        xml,
        files: vec![],
        args: vec![],
        needle,
        location: loc,
    }
}

fn with_file(mut c: Case, name: &'static str, data: &[u8]) -> Case {
    c.files.push((name, data.to_vec()));
    c
}

/// A mesh or texture file `file` holding `data`, read by the scene `scene_of(file)`, refused with
/// a message naming the file at the scene's line 6.
fn bad_file(
    class: &'static str,
    scene_of: impl Fn(&'static str) -> String,
    file: &'static str,
    data: &[u8],
) -> Case {
    with_file(case(class, scene_of(file), file, L6), file, data)
}

fn with_args(mut c: Case, args: &[&'static str]) -> Case {
    c.args.extend_from_slice(args);
    c
}

/// The location of the first line of [`scene`]'s body.
const L6: Option<&str> = Some("scene.xml:6:");

fn cases() -> Vec<Case> {
    let mut ply_truncated = PLY_HEAD.as_bytes().to_vec();
    ply_truncated.extend_from_slice(&[0, 0, 0, 0]);
    let mut ply_bad_index = PLY_HEAD.as_bytes().to_vec();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        ply_bad_index.extend_from_slice(&v.to_le_bytes());
    }
    ply_bad_index.push(3);
    for i in [0i32, 1, 7] {
        ply_bad_index.extend_from_slice(&i.to_le_bytes());
    }
    let serialized = |file: &str, index: i32| {
        scene(&format!(
            r#"<shape type="serialized"><string name="filename" value="{file}"/><integer name="shape_index" value="{index}"/></shape>"#
        ))
    };
    vec![
        // --- scene XML
        case(
            "malformed XML",
            "<scene version=\"3.0.0\">\n<shape type=\"rectangle\">\n</scene>\n".into(),
            "error",
            Some("scene.xml:3:"),
        ),
        case(
            "not XML",
            "\u{1}\u{2}binary garbage".into(),
            "error",
            Some("scene.xml:1:"),
        ),
        case(
            "root is not <scene>",
            "<shape type=\"rectangle\"/>\n".into(),
            "scene",
            Some("scene.xml:1:"),
        ),
        case("unknown tag", scene("<teapot/>"), "teapot", L6),
        // Mitsuba 3 refuses it too; rendered, the second would be sampled but never hit.
        case(
            "two environment emitters",
            scene(concat!(
                r#"<emitter type="constant"/>"#,
                "\n",
                r#"<emitter type="constant"><rgb name="radiance" value="2"/></emitter>"#
            )),
            "only one environment emitter",
            Some("scene.xml:7:"),
        ),
        case(
            "unknown shape plugin",
            scene(r#"<shape type="teapot"/>"#),
            "unsupported: shape 'teapot'",
            L6,
        ),
        case(
            "unknown bsdf plugin",
            scene(r#"<shape type="rectangle"><bsdf type="velvet"/></shape>"#),
            "velvet",
            L6,
        ),
        case(
            "unknown emitter plugin",
            scene(r#"<emitter type="laser"/>"#),
            "laser",
            L6,
        ),
        case(
            "unknown integrator plugin",
            scene(r#"<integrator type="photonmap"/>"#),
            "photonmap",
            L6,
        ),
        case(
            "missing required property",
            scene(r#"<shape type="obj"/>"#),
            "filename",
            L6,
        ),
        case(
            "unparsable float",
            scene(r#"<shape type="sphere"><float name="radius" value="big"/></shape>"#),
            "radius",
            L6,
        ),
        case(
            "property of the wrong type",
            scene(r#"<shape type="sphere"><string name="radius" value="1"/></shape>"#),
            "expected float",
            L6,
        ),
        case(
            "unparsable integer",
            scene(
                r#"<integrator type="path"><integer name="max_depth" value="1.5"/></integrator>"#,
            ),
            "max_depth",
            L6,
        ),
        case(
            "unparsable boolean",
            scene(
                r#"<integrator type="path"><boolean name="hide_emitters" value="maybe"/></integrator>"#,
            ),
            "maybe",
            L6,
        ),
        case(
            "malformed rgb",
            scene(r#"<emitter type="constant"><rgb name="radiance" value="1, 2"/></emitter>"#),
            "rgb",
            L6,
        ),
        case(
            "malformed spectrum",
            scene(
                r#"<emitter type="constant"><spectrum name="radiance" value="400:1, 300"/></emitter>"#,
            ),
            "spectrum",
            L6,
        ),
        case(
            "unresolved parameter",
            scene(r#"<shape type="sphere"><float name="radius" value="$r"/></shape>"#),
            "$r",
            L6,
        ),
        case(
            "missing include",
            scene(r#"<include filename="nowhere.xml"/>"#),
            "nowhere.xml",
            L6,
        ),
        with_file(
            with_file(
                case(
                    "include cycle",
                    scene(r#"<include filename="a.xml"/>"#),
                    "cycle",
                    Some(".xml:1:"),
                ),
                "a.xml",
                b"<scene version=\"3.0.0\"><include filename=\"b.xml\"/></scene>",
            ),
            "b.xml",
            b"<scene version=\"3.0.0\"><include filename=\"a.xml\"/></scene>",
        ),
        case(
            "duplicate id",
            scene(r#"<bsdf type="diffuse" id="m"/><bsdf type="diffuse" id="m"/>"#),
            "duplicate",
            L6,
        ),
        case(
            "dangling reference",
            scene(r#"<shape type="rectangle"><ref id="nope"/></shape>"#),
            "nope",
            L6,
        ),
        with_args(
            case(
                "zero film width",
                scene(RECT),
                "width",
                Some("scene.xml:5:"),
            ),
            &["-D", "w=0"],
        ),
        with_args(
            case(
                "negative film width",
                scene(RECT),
                "width",
                Some("scene.xml:5:"),
            ),
            &["-D", "w=-4"],
        ),
        case(
            "negative sphere radius",
            scene(r#"<shape type="sphere"><float name="radius" value="-1"/></shape>"#),
            "radius",
            L6,
        ),
        case(
            "non-finite value",
            scene(r#"<shape type="sphere"><float name="radius" value="inf"/></shape>"#),
            "radius",
            L6,
        ),
        with_args(
            case(
                "invalid max_depth",
                scene(
                    r#"<integrator type="path"><integer name="max_depth" value="-5"/></integrator>"#,
                ),
                "max_depth",
                L6,
            ),
            &["--integrator", "path"],
        ),
        case(
            "degenerate look-at",
            scene(
                r#"<shape type="rectangle"><transform name="to_world"><lookat origin="0,0,0" target="0,0,0"/></transform></shape>"#,
            ),
            "lookat",
            L6,
        ),
        with_args(
            case(
                "unused property under --strict",
                scene(r#"<shape type="sphere"><float name="radiu" value="1"/></shape>"#),
                "radiu",
                L6,
            ),
            &["--strict"],
        ),
        // --- meshes
        case("missing mesh file", obj_shape("m.obj"), "m.obj", L6),
        bad_file(
            "OBJ index out of range",
            obj_shape,
            "m.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n",
        ),
        bad_file(
            "OBJ non-finite vertex",
            obj_shape,
            "m.obj",
            b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
        ),
        bad_file(
            "OBJ malformed face",
            obj_shape,
            "m.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 x 3\n",
        ),
        bad_file(
            "PLY truncated binary body",
            ply_shape,
            "m.ply",
            &ply_truncated,
        ),
        bad_file(
            "PLY bad magic",
            ply_shape,
            "m.ply",
            b"plx\nformat ascii 1.0\nend_header\n",
        ),
        bad_file(
            "PLY unknown format",
            ply_shape,
            "m.ply",
            b"ply\nformat binary_middle_endian 1.0\nelement vertex 0\nend_header\n",
        ),
        bad_file(
            "PLY face index out of range",
            ply_shape,
            "m.ply",
            &ply_bad_index,
        ),
        bad_file(
            "serialized bad magic",
            |f| serialized(f, 0),
            "m.serialized",
            b"\x00\x00\x04\x00garbage garbage garbage",
        ),
        bad_file(
            "serialized shape index out of range",
            |f| serialized(f, 5),
            "m.serialized",
            b"\x1c\x04\x04\x00xx\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00",
        ),
        // --- textures
        case("missing texture", textured("t.png"), "t.png", L6),
        bad_file(
            "corrupt PNG",
            textured,
            "t.png",
            b"\x89PNG\r\n\x1a\nnot really a png",
        ),
        bad_file(
            "corrupt EXR",
            textured,
            "t.exr",
            b"v/1\x01\x02\x00\x00\x00garbage",
        ),
        bad_file(
            "unsupported texture format",
            textured,
            "t.tga",
            b"\x00\x00\x02\x00",
        ),
        // --- command-line values
        with_args(
            case("-D without '='", scene(RECT), "NAME=VALUE", None),
            &["-D", "w"],
        ),
        with_args(case("--spp 0", scene(RECT), "--spp", None), &["--spp", "0"]),
        with_args(
            case("--spp not a number", scene(RECT), "--spp", None),
            &["--spp", "x"],
        ),
        with_args(
            case("--time negative", scene(RECT), "--time", None),
            &["--time=-1"],
        ),
        with_args(
            case("--threads 0", scene(RECT), "--threads", None),
            &["--threads", "0"],
        ),
        with_args(
            case("--res malformed", scene(RECT), "--res", None),
            &["--res", "8by8"],
        ),
        with_args(
            case("--integrator unknown", scene(RECT), "photonmap", None),
            &["--integrator", "photonmap"],
        ),
        with_args(
            case("--cull-c negative", scene(RECT), "c", None),
            &["--integrator", "bslc", "--cull-c", "-1"],
        ),
        with_args(
            case("--max-memory malformed", scene(RECT), "--max-memory", None),
            &["--max-memory", "lots"],
        ),
        with_args(
            case(
                "render over --max-memory",
                scene(RECT),
                "more than --max-memory",
                None,
            ),
            &["--max-memory", "1K"],
        ),
        with_args(
            case(
                "--light-paths on a non-cache integrator",
                scene(RECT),
                "--light-paths",
                None,
            ),
            &["--light-paths", "10"],
        ),
        with_args(
            case(
                "--checkpoint-every 0",
                scene(RECT),
                "--checkpoint-every",
                None,
            ),
            &["--checkpoint", "c.bslck", "--checkpoint-every", "0"],
        ),
        with_args(
            case(
                "--resume of a missing checkpoint",
                scene(RECT),
                "nothing.bslck",
                None,
            ),
            &["--resume", "nothing.bslck"],
        ),
        with_args(
            case(
                "output directory missing",
                scene(RECT),
                "does not exist",
                None,
            ),
            &["-o", "no/such/dir/out.exr"],
        ),
        with_args(
            case(
                "output extension unsupported",
                scene(RECT),
                "unsupported extension",
                None,
            ),
            &["-o", "out.tga"],
        ),
    ]
}

#[test]
fn every_class_of_bad_input_is_refused_cleanly() {
    let cases = cases();
    let mut classes: Vec<&str> = cases.iter().map(|c| c.class).collect();
    classes.sort();
    classes.dedup();
    assert_eq!(classes.len(), cases.len(), "duplicate class names");
    assert!(cases.len() >= 40, "only {} classes", cases.len());
    // Four at a time: each case is one short process, mostly start-up.
    let failures: Vec<String> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..4)
            .map(|t| {
                let cases = &cases;
                sc.spawn(move || {
                    let mut failures = Vec::new();
                    for (i, c) in cases.iter().enumerate().skip(t).step_by(4) {
                        check_case(i, c, &mut failures);
                    }
                    failures
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(
        failures.is_empty(),
        "{} of {} classes failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

fn check_case(i: usize, c: &Case, failures: &mut Vec<String>) {
    {
        let dir = scratch(&format!("c{i}"));
        std::fs::write(dir.join("scene.xml"), &c.xml).unwrap();
        for (f, data) in &c.files {
            std::fs::write(dir.join(f), data).unwrap();
        }
        std::fs::write(dir.join("good.exr"), b"previous good image").unwrap();
        let mut args = vec!["render", "scene.xml", "--quiet"];
        if !c.args.contains(&"-o") {
            args.extend(["-o", "good.exr"]);
        }
        if !c.args.contains(&"--integrator") {
            args.extend(["--integrator", "ao"]);
        }
        args.extend(&c.args);
        let common::Run { code, stderr, .. } = run(&dir, &args);
        let mut problems = Vec::new();
        if code != 2 {
            problems.push(format!("exit code {code}"));
        }
        if !stderr.contains(c.needle) {
            problems.push(format!("message lacks '{}'", c.needle));
        }
        if let Some(loc) = c.location {
            if !stderr.contains(loc) {
                problems.push(format!("message lacks location '{loc}'"));
            }
        }
        if stderr.contains("panicked") {
            problems.push("panic".into());
        }
        if std::fs::read(dir.join("good.exr")).unwrap() != b"previous good image" {
            problems.push("output clobbered".into());
        }
        let stray: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != "scene.xml" && n != "good.exr" && !c.files.iter().any(|(f, _)| f == n))
            .collect();
        if !stray.is_empty() {
            problems.push(format!("stray files {stray:?}"));
        }
        if !problems.is_empty() {
            failures.push(format!("{}: {}\n{stderr}", c.class, problems.join(", ")));
        }
    }
}
