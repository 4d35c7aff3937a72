//! Command-line behaviour on good and bad input: exit codes, located messages, atomic output.

mod common;

use common::{bslc, run, scene, scratch, Run};
use std::path::Path;

/// `bslc render scene.xml -o OUT --quiet --integrator INTEGRATOR ARGS…` in `dir`.
fn render_to(dir: &Path, out: &str, integrator: &str, args: &[&str]) -> Run {
    let mut all = vec![
        "render",
        "scene.xml",
        "-o",
        out,
        "--quiet",
        "--integrator",
        integrator,
    ];
    all.extend_from_slice(args);
    run(dir, &all)
}

/// Renders scene.xml in `dir` with `integrator` and `args` over an existing good image.
fn render_over_good(dir: &Path, integrator: &str, args: &[&str]) -> Run {
    std::fs::write(dir.join("good.exr"), b"previous good image").unwrap();
    render_to(dir, "good.exr", integrator, args)
}

/// Renders `xml` (written as scene.xml) over an existing good image and checks the failure.
fn expect_bad(
    name: &str,
    xml: &str,
    extra_files: &[(&str, &[u8])],
    args: &[&str],
    needle: &str,
    location: Option<&str>,
) {
    let dir = scratch(name);
    std::fs::write(dir.join("scene.xml"), xml).unwrap();
    for (f, data) in extra_files {
        std::fs::write(dir.join(f), data).unwrap();
    }
    let r = render_over_good(&dir, "ao", args);
    assert_eq!(
        r.code, 2,
        "{name}: exit code {} (stderr: {})",
        r.code, r.stderr
    );
    assert!(
        r.stderr.contains(needle),
        "{name}: message lacks '{needle}':\n{}",
        r.stderr
    );
    if let Some(loc) = location {
        assert!(
            r.stderr.contains(loc),
            "{name}: message lacks location '{loc}':\n{}",
            r.stderr
        );
    }
    assert!(
        !r.stderr.contains("panicked"),
        "{name}: panic:\n{}",
        r.stderr
    );
    // The previous output is untouched and no temporary file is left behind.
    assert_eq!(
        std::fs::read(dir.join("good.exr")).unwrap(),
        b"previous good image",
        "{name}: output clobbered"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "scene.xml" && n != "good.exr" && !extra_files.iter().any(|(f, _)| f == n))
        .collect();
    assert!(leftovers.is_empty(), "{name}: stray files {leftovers:?}");
}

const RECT: &str = r#"<shape type="rectangle"/>"#;

#[test]
fn malformed_xml() {
    expect_bad(
        "malformed",
        "<scene version=\"3.0.0\">\n<shape type=\"rectangle\">\n</scene>\n",
        &[],
        &[],
        "error",
        Some("scene.xml:3:"),
    );
}

#[test]
fn unknown_plugin_names_the_supported_ones() {
    let xml = scene(r#"<shape type="teapot"/>"#);
    expect_bad(
        "unknown",
        &xml,
        &[],
        &[],
        "unsupported: shape 'teapot' (supported: obj, ply",
        Some("scene.xml:6:"),
    );
}

#[test]
fn missing_required_property() {
    let xml = scene(r#"<shape type="obj"/>"#);
    expect_bad("missing", &xml, &[], &[], "filename", Some("scene.xml:6:"));
}

#[test]
fn wrong_value_type() {
    let xml = scene(r#"<shape type="sphere"><float name="radius" value="big"/></shape>"#);
    expect_bad("wrongtype", &xml, &[], &[], "radius", Some("scene.xml:6:"));
    let xml = scene(r#"<shape type="sphere"><string name="radius" value="1"/></shape>"#);
    expect_bad(
        "wrongtype2",
        &xml,
        &[],
        &[],
        "expected float",
        Some("scene.xml:6:"),
    );
}

#[test]
fn unresolved_parameter() {
    let xml = scene(r#"<shape type="sphere"><float name="radius" value="$r"/></shape>"#);
    expect_bad("unresolved", &xml, &[], &[], "$r", Some("scene.xml:6:"));
}

#[test]
fn include_cycle() {
    let xml = scene(r#"<include filename="a.xml"/>"#);
    let a = b"<scene version=\"3.0.0\"><include filename=\"b.xml\"/></scene>";
    let b = b"<scene version=\"3.0.0\"><include filename=\"a.xml\"/></scene>";
    expect_bad(
        "cycle",
        &xml,
        &[("a.xml", a), ("b.xml", b)],
        &[],
        "cycle",
        Some(".xml:1:"),
    );
}

#[test]
fn duplicate_id_and_dangling_ref() {
    let xml = scene(r#"<bsdf type="diffuse" id="m"/><bsdf type="diffuse" id="m"/>"#);
    expect_bad("dupid", &xml, &[], &[], "duplicate", Some("scene.xml:6:"));
    let xml = scene(r#"<shape type="rectangle"><ref id="nope"/></shape>"#);
    expect_bad("dangling", &xml, &[], &[], "nope", Some("scene.xml:6:"));
}

#[test]
fn missing_truncated_and_invalid_meshes() {
    let xml = scene(r#"<shape type="obj"><string name="filename" value="m.obj"/></shape>"#);
    expect_bad("nomesh", &xml, &[], &[], "m.obj", Some("scene.xml:6:"));
    let bad_index = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
    expect_bad(
        "badindex",
        &xml,
        &[("m.obj", bad_index)],
        &[],
        "m.obj",
        Some("scene.xml:6:"),
    );
    let nan = b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n";
    expect_bad(
        "nan",
        &xml,
        &[("m.obj", nan)],
        &[],
        "m.obj",
        Some("scene.xml:6:"),
    );
    let ply_xml = scene(r#"<shape type="ply"><string name="filename" value="m.ply"/></shape>"#);
    let truncated = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\x00\x00\x00\x00";
    expect_bad(
        "truncated",
        &ply_xml,
        &[("m.ply", truncated)],
        &[],
        "m.ply",
        Some("scene.xml:6:"),
    );
}

#[test]
fn zero_resolution_and_spp() {
    let xml = scene(RECT);
    expect_bad(
        "zerores",
        &xml,
        &[],
        &["-D", "w=0"],
        "width",
        Some("scene.xml:5:"),
    );
    expect_bad("zerospp", &xml, &[], &["--spp", "0"], "spp", None);
    expect_bad(
        "negres",
        &xml,
        &[],
        &["-D", "w=-4"],
        "width",
        Some("scene.xml:5:"),
    );
}

#[test]
fn unwritable_output_fails_before_rendering() {
    let dir = scratch("unwritable");
    std::fs::write(dir.join("scene.xml"), scene(RECT)).unwrap();
    for (out, needle) in [
        ("no/such/dir/out.exr", "does not exist"),
        ("out.tga", "unsupported extension"),
    ] {
        let r = render_to(&dir, out, "ao", &[]);
        r.expect(2, &r.stderr, needle);
    }
}

#[test]
fn good_render_writes_exr_png_and_pfm_with_metadata() {
    let dir = scratch("good");
    std::fs::write(dir.join("scene.xml"), scene(RECT)).unwrap();
    for out in ["a.exr", "a.png", "a.pfm"] {
        let r = render_to(&dir, out, "ao", &["--spp", "2", "--seed", "5"]);
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    let img = bslc_imageio::read_image(dir.join("a.exr")).unwrap();
    assert_eq!((img.width, img.height), (8, 8));
    // An open rectangle seen from the front: AO is 1 inside it, 0 outside, filtered in between.
    let rgb = img.to_rgb_interleaved().unwrap();
    assert!(rgb.iter().all(|&v| (0.0..=1.0).contains(&v)));
    let centre = img.rgb_at(4, 4).unwrap();
    assert!(centre.iter().all(|&v| (v - 1.0).abs() < 1e-6), "{centre:?}");
    assert!(img.rgb_at(0, 0).unwrap().iter().all(|&v| v < 0.05));
    let pfm = bslc_imageio::read_image(dir.join("a.pfm")).unwrap();
    assert_eq!(pfm.to_rgb_interleaved().unwrap(), rgb);
    // The EXR carries the render's metadata.
    let (_, meta) = bslc_imageio::read_exr_with_metadata(dir.join("a.exr")).unwrap();
    let get = |k: &str| {
        meta.iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
            .unwrap_or_else(|| panic!("metadata '{k}' missing in {meta:?}"))
    };
    assert_eq!(get("integrator"), "ao");
    assert_eq!(get("spp"), "2");
    assert_eq!(get("seed"), "5");
    assert_eq!(get("scene"), "scene.xml");
    assert!(get("renderer").starts_with("bslc "), "{meta:?}");
    let t: f64 = get("render_time").parse().unwrap();
    assert!(t >= 0.0 && t.is_finite(), "render_time {t}");
    // The PNG is the same image through the sRGB curve (exposure 0), 8 bits per channel: decoded
    // back to linear it matches the EXR within half a code step times the steepest slope of the
    // sRGB EOTF (2.4 / 1.055, at code 255).
    let png = bslc_imageio::read_image(dir.join("a.png")).unwrap();
    assert_eq!((png.width, png.height), (8, 8));
    let png_rgb = png.to_rgb_interleaved().unwrap();
    for (i, (&p, &e)) in png_rgb.iter().zip(&rgb).enumerate() {
        assert!(
            (p - e).abs() <= 0.5 * (2.4 / 1.055) / 255.0 + 1e-6,
            "value {i}: png {p} vs exr {e}"
        );
    }
    let raw = bslc_imageio::read_image_with(dir.join("a.png"), bslc_imageio::Decode::Raw).unwrap();
    assert_eq!(raw.rgb_at(4, 4).unwrap(), [1.0, 1.0, 1.0]);
}

#[test]
fn info_describes_the_scene() {
    let dir = scratch("info");
    std::fs::write(dir.join("scene.xml"), scene(RECT)).unwrap();
    let out = bslc()
        .current_dir(&dir)
        .args(["info", "scene.xml"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("resolution: 8x8"), "{s}");
    assert!(s.contains("shapes: 1 (2 triangles, 0 spheres)"), "{s}");
}

/// Culling options: checked like the XML properties, exit 2 with a message naming the option, and
/// refused for integrators other than `bslc`; the previous output stays untouched.
#[test]
fn culling_options_are_checked() {
    let xml = scene(RECT);
    expect_bad(
        "cull-not-bslc",
        &xml,
        &[],
        &["--cull-c", "4"],
        "apply to the bslc and bslcvcm integrators only",
        None,
    );
    let dir = scratch("cull-opts");
    std::fs::write(dir.join("scene.xml"), &xml).unwrap();
    for (args, needle) in [
        (&["--cull-c=-1"][..], "c must be a positive"),
        (&["--cull-c", "inf"][..], "c must be a positive"),
        (&["--cull-c-rel", "0"][..], "c_rel must be a positive"),
        (
            &["--cull-c", "1", "--cull-c-rel", "1"][..],
            "cannot be used with",
        ),
        (&["--alpha-max", "0"][..], "alpha_max must be in (0, 1]"),
        (
            &["--light-alpha-min", "2"][..],
            "light_alpha_min must be in [0, 1]",
        ),
        (&["--cull-rng", "pcg"][..], "rng must be semi_stratified"),
        (&["--technique", "cull"][..], "technique must be mis"),
    ] {
        let r = render_over_good(&dir, "bslc", &[&["--spp", "1"][..], args].concat());
        assert_eq!(r.code, 2, "{args:?}: exit {} ({})", r.code, r.stderr);
        assert!(r.stderr.contains(needle), "{args:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{args:?}: {}", r.stderr);
        assert_eq!(
            std::fs::read(dir.join("good.exr")).unwrap(),
            b"previous good image"
        );
    }
    // Good values render.
    let r = render_to(
        &dir,
        "ok.exr",
        "bslc",
        &[
            "--spp",
            "1",
            "--cull-c-rel",
            "0.5",
            "--alpha-max",
            "0.3",
            "--cull-rng",
            "f64",
            "--no-culling",
            "--cull-isotropic",
            "--technique",
            "cull_only",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(dir.join("ok.exr").exists());
}

/// `--cull-rng f32` and the XML `rng=f32` print one warning line that the variant only
/// reproduces the talk's precision artefact (hidden by `--quiet`); other variants print none.
#[test]
fn f32_cull_rng_warns() {
    let dir = scratch("cull-rng-f32");
    let needle = "rng=f32 exists only to reproduce";
    let render = |xml: &str, extra: &[&str]| {
        std::fs::write(dir.join("scene.xml"), xml).unwrap();
        let mut all = vec![
            "render",
            "scene.xml",
            "-o",
            "out.exr",
            "--integrator",
            "bslc",
            "--spp",
            "1",
        ];
        all.extend_from_slice(extra);
        let r = run(&dir, &all);
        assert_eq!(r.code, 0, "{extra:?}: {}", r.stderr);
        r.stderr
    };
    let plain = scene(RECT);
    let e = render(&plain, &["--cull-rng", "f32"]);
    let lines: Vec<&str> = e.lines().filter(|l| l.contains(needle)).collect();
    assert_eq!(lines.len(), 1, "{e}");
    assert!(lines[0].starts_with("warning: "), "{e}");
    assert!(lines[0].contains("not meant for real renders"), "{e}");
    let xml = scene(&format!(
        r#"<integrator type="bslc"><string name="rng" value="f32"/></integrator>{RECT}"#
    ));
    let e = render(&xml, &[]);
    assert_eq!(e.lines().filter(|l| l.contains(needle)).count(), 1, "{e}");
    let e = render(&plain, &["--cull-rng", "f64"]);
    assert!(!e.contains(needle), "{e}");
    let e = render(&plain, &[]);
    assert!(!e.contains(needle), "{e}");
    let e = render(&plain, &["--cull-rng", "f32", "--quiet"]);
    assert!(!e.contains(needle), "{e}");
}
