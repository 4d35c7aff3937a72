//! Every error class reports the offending place as `path:line:col` and never panics. Each test
//! pins the first rendered line of the first error exactly.

use bslc_scene::{load_file, load_str, ColorUse, Diagnostic, PluginClass, Props, Severity};
use std::path::{Path, PathBuf};

const V: &str = "/virtual/scene.xml";

/// Loads `xml` (must fail) and returns the first line of each rendered error.
fn errors(xml: &str) -> Vec<String> {
    errors_with(xml, &[])
}

fn errors_with(xml: &str, params: &[(&str, &str)]) -> Vec<String> {
    let params: Vec<(String, String)> = params
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    match load_str(xml, Path::new(V), &params) {
        Ok(_) => panic!("expected an error for:\n{xml}"),
        Err(e) => e
            .errors()
            .map(|d| {
                d.render(&e.sources)
                    .lines()
                    .next()
                    .unwrap_or("")
                    .to_string()
            })
            .collect(),
    }
}

fn first(xml: &str) -> String {
    errors(xml).into_iter().next().unwrap()
}

fn scene(body: &str) -> String {
    format!("<scene version=\"3.0.0\">\n{body}\n</scene>\n")
}

/// A fresh temporary directory for file-based tests.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bslc-scene-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn malformed_xml_reports_position() {
    let e = first("<scene version=\"3.0.0\">\n  <float name=\"x\" value=\"1\"\n</scene>\n");
    assert_eq!(
        e,
        "/virtual/scene.xml:3:1: error: malformed XML: invalid name token"
    );
    let e = first("<scene version=\"3.0.0\">\n  <float name=\"x\" value=\"1\"/>\n");
    assert!(
        e.starts_with("/virtual/scene.xml:3:1: error: malformed XML"),
        "{e}"
    );
}

#[test]
fn unknown_tag_and_attribute() {
    assert_eq!(
        first(&scene("  <foo name=\"x\"/>")),
        "/virtual/scene.xml:2:4: error: unknown tag <foo>"
    );
    assert_eq!(
        first(&scene("  <float name=\"x\" value=\"1\" bogus=\"2\"/>")),
        "/virtual/scene.xml:2:29: error: unexpected attribute \"bogus\" in <float>"
    );
    assert_eq!(
        first(&scene("  <bsdf type=\"diffuse\" flavour=\"2\"/>")),
        "/virtual/scene.xml:2:24: error: unexpected attribute \"flavour\" in <bsdf>"
    );
    assert_eq!(
        first(&scene("  <blackbody name=\"x\" temperature=\"3000\"/>")),
        "/virtual/scene.xml:2:3: error: unsupported: blackbody"
    );
    assert_eq!(
        first(&scene("  <translate x=\"1\"/>")),
        "/virtual/scene.xml:2:3: error: <translate> can only appear inside a <transform>"
    );
    assert_eq!(
        first(&scene("  <shape type=\"sphere\">\n    <transform name=\"to_world\">\n      <shear x=\"1\"/>\n    </transform>\n  </shape>")),
        "/virtual/scene.xml:4:8: error: unexpected <shear> inside <transform>"
    );
}

#[test]
fn missing_required_attributes() {
    assert_eq!(
        first(&scene("  <float name=\"x\"/>")),
        "/virtual/scene.xml:2:3: error: missing required attribute \"value\" in <float>"
    );
    assert_eq!(
        first(&scene("  <bsdf id=\"a\"/>")),
        "/virtual/scene.xml:2:3: error: missing required attribute \"type\" in <bsdf>"
    );
    assert_eq!(
        first(&scene(
            "  <shape type=\"sphere\">\n    <point name=\"center\" x=\"1\" y=\"2\"/>\n  </shape>"
        )),
        "/virtual/scene.xml:3:5: error: missing required attribute \"z\" in <point>"
    );
    assert_eq!(
        first("<scene>\n</scene>"),
        "/virtual/scene.xml:1:1: error: missing required attribute \"version\" in root element <scene>"
    );
}

#[test]
fn wrong_value_types() {
    assert_eq!(
        first(&scene("  <float name=\"x\" value=\"abc\"/>")),
        "/virtual/scene.xml:2:26: error: could not parse float value \"abc\""
    );
    assert_eq!(
        first(&scene("  <integer name=\"n\" value=\"1.5\"/>")),
        "/virtual/scene.xml:2:28: error: could not parse integer value \"1.5\""
    );
    assert_eq!(
        first(&scene("  <integer name=\"n\" value=\"+5\"/>")),
        "/virtual/scene.xml:2:28: error: could not parse integer value \"+5\""
    );
    assert_eq!(
        first(&scene("  <boolean name=\"b\" value=\"yes\"/>")),
        "/virtual/scene.xml:2:28: error: could not parse boolean value \"yes\": must be \"true\" or \"false\""
    );
    assert_eq!(
        first(&scene("  <rgb name=\"c\" value=\"0.5, x, 1\"/>")),
        "/virtual/scene.xml:2:24: error: could not parse float value \"x\" in <rgb>"
    );
    assert_eq!(
        first(&scene(
            "  <spectrum name=\"s\" value=\"400:0.5, 300:0.1\"/>"
        )),
        "/virtual/scene.xml:2:29: error: spectrum wavelengths must be strictly increasing"
    );
}

#[test]
fn wrong_component_counts() {
    assert_eq!(
        first(&scene("  <rgb name=\"c\" value=\"0.5, 1\"/>")),
        "/virtual/scene.xml:2:24: error: <rgb> requires one or three values, found 2"
    );
    assert_eq!(
        first(&scene("  <vector name=\"d\" value=\"0, 1\"/>")),
        "/virtual/scene.xml:2:27: error: \"value\" of <vector> must have 1 or 3 components, found 2"
    );
    assert_eq!(
        first(&scene("  <transform name=\"t\">\n    <matrix value=\"1 0 0 0 0 1 0 0 0 0 1 0 0 0 0\"/>\n  </transform>")),
        "/virtual/scene.xml:3:20: error: <matrix> requires 9 or 16 values, found 15"
    );
    assert_eq!(
        first(&scene("  <transform name=\"t\">\n    <lookat origin=\"0, 0\" target=\"0, 0, 1\"/>\n  </transform>")),
        "/virtual/scene.xml:3:21: error: \"origin\" of <lookat> requires three values, found 2"
    );
    assert_eq!(
        first(&scene(
            "  <transform name=\"t\">\n    <rotate angle=\"30\"/>\n  </transform>"
        )),
        "/virtual/scene.xml:3:5: error: rotation axis cannot be zero"
    );
}

#[test]
fn parameters() {
    assert_eq!(
        first(&scene("  <integer name=\"n\" value=\"$spp\"/>")),
        "/virtual/scene.xml:2:28: error: undefined parameter $spp"
    );
    // Embedded use, an escaped dollar and a command-line override of a default.
    let xml = scene(
        "  <default name=\"r\" value=\"0.25\"/>\n  <default name=\"rr\" value=\"9\"/>\n  <bsdf type=\"diffuse\" id=\"b\">\n    <rgb name=\"reflectance\" value=\"$r, $r, $rr\"/>\n    <string name=\"s\" value=\"\\$r is $r\"/>\n  </bsdf>",
    );
    let (s, w) = load_str(&xml, Path::new(V), &[]).unwrap();
    assert!(w.is_empty());
    let p = Props::new(&s, s.find_id("b").unwrap());
    assert_eq!(p.rgb("reflectance").unwrap(), Some([0.25, 0.25, 9.0]));
    assert_eq!(p.string("s").unwrap(), Some("$r is 0.25"));
    let (s, w) = load_str(
        &xml,
        Path::new(V),
        &[("r".into(), "0.5".into()), ("unused".into(), "1".into())],
    )
    .unwrap();
    let p = Props::new(&s, s.find_id("b").unwrap());
    assert_eq!(p.rgb("reflectance").unwrap(), Some([0.5, 0.5, 9.0]));
    assert_eq!(w.len(), 1);
    assert_eq!(w[0].severity, Severity::Warning);
    assert_eq!(w[0].message, "unused parameter -D unused=1");
}

#[test]
fn ids_and_references() {
    assert_eq!(
        first(&scene(
            "  <bsdf type=\"diffuse\" id=\"a\"/>\n  <bsdf type=\"conductor\" id=\"a\"/>"
        )),
        "/virtual/scene.xml:3:30: error: duplicate id \"a\""
    );
    assert_eq!(
        first(&scene(
            "  <shape type=\"sphere\">\n    <ref id=\"nope\"/>\n  </shape>"
        )),
        "/virtual/scene.xml:3:14: error: unresolved reference to id \"nope\""
    );
    assert_eq!(
        first(&scene("  <bsdf type=\"twosided\" id=\"a\">\n    <bsdf type=\"mask\" id=\"b\">\n      <ref id=\"a\"/>\n    </bsdf>\n  </bsdf>")),
        "/virtual/scene.xml:4:7: error: circular reference: \"a\" -> \"b\" -> \"a\""
    );
    // Forward references and aliases resolve; a named ref becomes a named child.
    let xml = scene("  <shape type=\"sphere\" id=\"s\">\n    <ref id=\"later\" name=\"bsdf\"/>\n  </shape>\n  <bsdf type=\"diffuse\" id=\"later\"/>\n  <alias id=\"later\" as=\"other\"/>\n  <shape type=\"sphere\" id=\"t\"><ref id=\"other\"/></shape>");
    let (s, _) = load_str(&xml, Path::new(V), &[]).unwrap();
    let b = s.find_id("later").unwrap();
    let p = Props::new(&s, s.find_id("s").unwrap());
    assert_eq!(p.child("bsdf"), Some(b));
    assert_eq!(s.find_id("other"), Some(b));
    assert_eq!(s.find_id("nobody"), None);
    let t = Props::new(&s, s.find_id("t").unwrap());
    assert_eq!(t.children_of_class(PluginClass::Bsdf), vec![b]);
    assert_eq!(
        first(&scene("  <alias id=\"ghost\" as=\"x\"/>")),
        "/virtual/scene.xml:2:14: error: alias source id \"ghost\" not found (it must be declared before the alias)"
    );
    assert_eq!(
        first(&scene("  <bsdf type=\"diffuse\" id=\"b\">\n    <float name=\"x\" value=\"1\"/>\n    <float name=\"x\" value=\"2\"/>\n  </bsdf>")),
        "/virtual/scene.xml:4:5: error: parameter \"x\" specified more than once"
    );
}

#[test]
fn versions_and_root() {
    assert_eq!(
        first("<scene version=\"0.6.0\">\n</scene>"),
        "/virtual/scene.xml:1:17: error: unsupported version \"0.6.0\": only scene format versions 2.x and 3.x are supported"
    );
    assert_eq!(
        first("<scene version=\"three\">\n</scene>"),
        "/virtual/scene.xml:1:17: error: invalid version number \"three\" (expected e.g. \"3.0.0\")"
    );
    assert_eq!(
        first("<bsdf version=\"3.0.0\" type=\"diffuse\"/>"),
        "/virtual/scene.xml:1:1: error: the root element of a scene file must be <scene>, found <bsdf>"
    );
    // 2.x files are read as they are.
    assert!(load_str("<scene version='2.1.0'/>", Path::new(V), &[]).is_ok());
}

#[test]
fn includes_cycles_and_missing_files() {
    let d = temp_dir("inc");
    std::fs::write(
        d.join("a.xml"),
        "<scene version=\"3.0.0\">\n  <include filename=\"b.xml\"/>\n</scene>\n",
    )
    .unwrap();
    std::fs::write(
        d.join("b.xml"),
        "<scene version=\"3.0.0\">\n    <include filename=\"a.xml\"/>\n</scene>\n",
    )
    .unwrap();
    let e = load_file(&d.join("a.xml"), &[]).unwrap_err();
    let first_line = e.errors().next().unwrap().render(&e.sources);
    let first_line = first_line.lines().next().unwrap();
    assert_eq!(
        first_line,
        format!(
            "{}:2:24: error: include cycle: \"a.xml\" is already being included",
            d.join("b.xml").display()
        )
    );
    assert!(e
        .errors()
        .next()
        .unwrap()
        .notes
        .iter()
        .any(|n| n.starts_with("in file included from")));

    assert_eq!(
        first(&scene("  <include filename=\"missing.xml\"/>")),
        "/virtual/scene.xml:2:22: error: included file \"missing.xml\" not found"
    );
    // Errors inside an included file point into that file.
    std::fs::write(d.join("bad.xml"), "<scene version=\"3.0.0\">\n  <float name=\"x\" value=\"oops\"/>\n  <bsdf type=\"diffuse\"/>\n</scene>\n").unwrap();
    std::fs::write(
        d.join("main.xml"),
        scene("  <include filename=\"bad.xml\"/>"),
    )
    .unwrap();
    let e = load_file(&d.join("main.xml"), &[]).unwrap_err();
    let msgs: Vec<String> = e
        .diagnostics
        .iter()
        .map(|x| x.render(&e.sources).lines().next().unwrap().to_string())
        .collect();
    assert_eq!(
        msgs,
        vec![format!(
            "{}:2:26: error: could not parse float value \"oops\"",
            d.join("bad.xml").display()
        ),]
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn include_path_and_resource_resolution() {
    let d = temp_dir("res");
    std::fs::create_dir_all(d.join("frag")).unwrap();
    std::fs::create_dir_all(d.join("assets/meshes")).unwrap();
    std::fs::write(d.join("assets/meshes/m.obj"), "").unwrap();
    std::fs::write(d.join("frag/local.obj"), "").unwrap();
    std::fs::write(
        d.join("frag/shapes.xml"),
        "<scene version=\"3.0.0\">\n  <shape type=\"obj\" id=\"s1\">\n    <string name=\"filename\" value=\"meshes/m.obj\"/>\n    <ref id=\"white\"/>\n  </shape>\n  <shape type=\"obj\" id=\"s2\">\n    <string name=\"filename\" value=\"local.obj\"/>\n  </shape>\n</scene>\n",
    )
    .unwrap();
    std::fs::write(
        d.join("frag/mat.xml"),
        "<bsdf version=\"3.0.0\" type=\"diffuse\" id=\"white\"/>\n",
    )
    .unwrap();
    std::fs::write(
        d.join("main.xml"),
        "<scene version=\"3.0.0\">\n  <path value=\"assets\"/>\n  <include filename=\"frag/mat.xml\"/>\n  <include filename=\"frag/shapes.xml\"/>\n</scene>\n",
    )
    .unwrap();
    let (s, w) = load_file(&d.join("main.xml"), &[]).unwrap();
    assert!(w.is_empty(), "{w:?}");
    let white = s.find_id("white").unwrap();
    assert_eq!(s.object(white).class, PluginClass::Bsdf);
    // The included non-scene root became a child of the scene root.
    assert!(s.object(s.root).child_ids().any(|c| c == white));
    for (id, rel, want) in [
        ("s1", "meshes/m.obj", d.join("assets/meshes/m.obj")),
        ("s2", "local.obj", d.join("frag/local.obj")),
    ] {
        let p = Props::new(&s, s.find_id(id).unwrap());
        let f = p.property("filename").unwrap();
        assert_eq!(p.string("filename").unwrap(), Some(rel));
        let got = s.resolve_path(f.value_span, rel).unwrap();
        assert_eq!(
            std::fs::canonicalize(got).unwrap(),
            std::fs::canonicalize(want).unwrap()
        );
    }
    let p = Props::new(&s, s.find_id("s1").unwrap());
    assert_eq!(s.resolve_path(p.object().span, "nothere.obj"), None);
    // <spectrum filename=...> is read through the same search path.
    std::fs::write(d.join("assets/s.spd"), "# test\n400 0.5\n700 0.5\n").unwrap();
    std::fs::write(
        d.join("spd.xml"),
        "<scene version=\"3.0.0\">\n  <path value=\"assets\"/>\n  <bsdf type=\"diffuse\" id=\"b\">\n    <spectrum name=\"reflectance\" filename=\"s.spd\"/>\n  </bsdf>\n</scene>\n",
    )
    .unwrap();
    let (s, _) = load_file(&d.join("spd.xml"), &[]).unwrap();
    let c = Props::new(&s, s.find_id("b").unwrap())
        .rgb_as("reflectance", ColorUse::Reflectance)
        .unwrap()
        .unwrap();
    // A flat 0.5 reflectance over 400..700 nm integrated against D65. Reference: Mitsuba 3.9.1
    // scalar_rgb, <spectrum name="reflectance" value="400:0.5, 700:0.5"/> in a diffuse BSDF, read
    // with mi.traverse: [0.4976710081100464, 0.4998781979084015, 0.49745455384254456].
    let want = [0.4976710081100464, 0.4998781979084015, 0.49745455384254456];
    for (v, w) in c.iter().zip(want) {
        assert!((v - w).abs() <= 1e-4 * w, "{c:?}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn props_type_errors_required_and_unused() {
    let xml = scene("  <bsdf type=\"roughconductor\" id=\"c\">\n    <string name=\"alpha\" value=\"rough\"/>\n    <integer name=\"n\" value=\"3\"/>\n    <float name=\"foo\" value=\"1\"/>\n    <texture type=\"bitmap\" name=\"specular_reflectance\"/>\n    <bsdf type=\"diffuse\"/>\n  </bsdf>");
    let (s, _) = load_str(&xml, Path::new(V), &[]).unwrap();
    let p = Props::new(&s, s.find_id("c").unwrap());
    let render = |d: Diagnostic| d.render(&s.sources).lines().next().unwrap().to_string();
    assert_eq!(
        render(p.float("alpha").unwrap_err()),
        "/virtual/scene.xml:3:33: error: roughconductor: property 'alpha': expected float, found string"
    );
    assert_eq!(
        render(p.float_required("beta").unwrap_err()),
        "/virtual/scene.xml:2:3: error: roughconductor: missing required property 'beta'"
    );
    // An integer is accepted as a float, not the other way round.
    assert_eq!(p.float("n").unwrap(), Some(3.0));
    assert_eq!(p.int_or("n", 0).unwrap(), 3);
    assert_eq!(p.float_or("gamma", 0.5).unwrap(), 0.5);
    assert!(matches!(
        p.rgb_or_texture("specular_reflectance").unwrap(),
        Some(bslc_scene::RgbOrTexture::Texture(_))
    ));
    let unused: Vec<String> = p.unused().into_iter().map(render).collect();
    assert_eq!(
        unused,
        vec![
            "/virtual/scene.xml:5:5: warning: unused property 'foo' of roughconductor".to_string(),
            "/virtual/scene.xml:7:5: warning: unused nested <bsdf type=\"diffuse\"> in roughconductor".to_string(),
        ]
    );
}

#[test]
fn render_has_source_line_and_caret() {
    let xml = scene("  <float name=\"x\" value=\"abc\"/>");
    let e = load_str(&xml, Path::new(V), &[]).unwrap_err();
    assert_eq!(
        e.render(),
        format!(
            "/virtual/scene.xml:2:26: error: could not parse float value \"abc\"\n  |\n2 |   <float name=\"x\" value=\"abc\"/>\n  | {}^^^",
            " ".repeat(25)
        )
    );
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let n = 100_000;
    let xml = format!(
        "<scene version=\"3.0.0\">{}{}</scene>",
        "<bsdf type=\"a\">".repeat(n),
        "</bsdf>".repeat(n)
    );
    let errs = errors(&xml);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0].ends_with("error: elements nested more than 200 levels deep"),
        "{errs:?}"
    );
}

#[test]
fn type_span_lets_core_report_unknown_plugin_types() {
    let xml = scene("  <bsdf type=\"$kind\" id=\"b\"/>");
    let (s, _) = load_str(&xml, Path::new(V), &[("kind".into(), "velvet".into())]).unwrap();
    let p = Props::new(&s, s.find_id("b").unwrap());
    assert_eq!(p.type_name(), "velvet");
    let d = p.error_at(
        p.object().type_span,
        "unknown bsdf type (supported: diffuse, conductor)",
    );
    assert_eq!(
        d.render(&s.sources).lines().next().unwrap(),
        "/virtual/scene.xml:2:15: error: velvet: unknown bsdf type (supported: diffuse, conductor)"
    );
}
