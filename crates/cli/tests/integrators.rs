//! `--integrator NAME` through the command line, exactly as a user types it: the scene's
//! integrator settings that every Mitsuba integrator shares (`max_depth`, `rr_depth`,
//! `hide_emitters`) carry over when the type changes, and properties only the scene's type knows
//! are reported in one warning line.
//!
//! The deterministic checks here are in the default tier. The statistical matrix (every
//! integrator × every scene with a Mitsuba reference, chosen through `--integrator`) is in
//! `integrator_matrix.rs`.

mod common;

use common::{bslc, scratch};
use std::path::Path;

/// A diffuse box seen from inside, lit by an area light on its ceiling; the camera sees walls and
/// the light. `integrator` is the scene's own integrator node.
fn box_scene(integrator: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
  {integrator}
  <sensor type="perspective"><float name="fov" value="60"/>
    <transform name="to_world"><lookat origin="0,0,0.9" target="0,0.3,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
      <rfilter type="box"/></film></sensor>
  <bsdf type="diffuse" id="w"><rgb name="reflectance" value="0.8"/></bsdf>
  <shape type="cube"><transform name="to_world"><scale value="1"/></transform>
    <boolean name="flip_normals" value="true"/><ref id="w"/></shape>
  <shape type="rectangle"><transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/>
    <translate y="0.99"/></transform>
    <emitter type="area"><rgb name="radiance" value="4"/></emitter></shape>
</scene>
"#
    )
}

struct Out {
    code: i32,
    stderr: String,
    rgb: Vec<f32>,
}

fn render(dir: &Path, xml: &str, args: &[&str]) -> Out {
    std::fs::write(dir.join("scene.xml"), xml).unwrap();
    let out = bslc()
        .current_dir(dir)
        .args(["render", "scene.xml", "-o", "out.exr", "--spp", "4"])
        .args(args)
        .output()
        .unwrap();
    let code = out.status.code().unwrap_or(-1);
    let rgb = if code == 0 {
        bslc_imageio::read_exr(dir.join("out.exr"))
            .unwrap()
            .to_rgb_interleaved()
            .unwrap()
    } else {
        Vec::new()
    };
    Out {
        code,
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        rgb,
    }
}

/// Renders `box_scene(node)` once per integrator of `names`, each chosen with `--integrator` (plus
/// `args`), in its own scratch directory `{tag}-{name}`.
fn render_each<'a>(tag: &str, node: &str, names: &[&'a str], args: &[&str]) -> Vec<(&'a str, Out)> {
    let xml = box_scene(node);
    names
        .iter()
        .map(|&name| {
            let dir = scratch(&format!("{tag}-{name}"));
            let mut all = vec!["--integrator", name];
            all.extend_from_slice(args);
            (name, render(&dir, &xml, &all))
        })
        .collect()
}

const ALL: [&str; 6] = ["path", "bdpt", "lvcbpt", "bslc", "vcm", "bslcvcm"];

/// The scene asks `path` with max_depth = 1 (emitters seen directly, nothing else): every
/// integrator chosen with `--integrator` must render exactly that, so pixels that see only walls
/// are exactly zero. Before the fix the bidirectional
/// integrators dropped max_depth (unbounded) and lit the walls.
#[test]
fn max_depth_carries_over_to_every_integrator() {
    let node = r#"<integrator type="path"><integer name="max_depth" value="1"/></integrator>"#;
    for (name, o) in render_each("depth", node, &ALL, &["--quiet"]) {
        assert_eq!(o.code, 0, "{name}: {}", o.stderr);
        let zero = o.rgb.iter().filter(|&&v| v == 0.0).count();
        let lit = o.rgb.iter().filter(|&&v| v > 0.0).count();
        // The light covers part of the upper image; everything else is wall.
        assert!(
            zero > o.rgb.len() / 2 && lit > 0,
            "{name}: {zero} zero and {lit} lit values of {}: max_depth 1 was not applied",
            o.rgb.len()
        );
    }
}

/// `hide_emitters` carries over too: with max_depth 1 and hidden emitters the image is black.
/// (This also caught light tracing's s = 1, t = 1 technique, the emitter seen directly, which
/// `hide_emitters` did not hide in `bdpt`/`lvcbpt`/`bslc`.)
#[test]
fn hide_emitters_carries_over() {
    let node = r#"<integrator type="path"><integer name="max_depth" value="1"/>
        <boolean name="hide_emitters" value="true"/></integrator>"#;
    for (name, o) in render_each("hide", node, &ALL[1..], &["--quiet"]) {
        assert_eq!(o.code, 0, "{name}: {}", o.stderr);
        assert!(
            o.rgb.iter().all(|&v| v == 0.0),
            "{name}: hide_emitters was dropped"
        );
    }
}

/// rr_depth carries over: an invalid value in the scene's node is reported whichever integrator
/// is chosen (it is read, not dropped), with the scene location.
#[test]
fn rr_depth_carries_over() {
    let node = r#"<integrator type="path"><integer name="rr_depth" value="0"/></integrator>"#;
    for (name, o) in render_each("rr", node, &ALL, &[]) {
        assert_eq!(o.code, 2, "{name}: {}", o.stderr);
        assert!(
            o.stderr.contains("rr_depth must be positive") && o.stderr.contains("scene.xml:2:"),
            "{name}: {}",
            o.stderr
        );
    }
}

/// Properties only the scene's type knows are named in one warning line; those the new type
/// reads (light_paths for bslc) are used, not reported.
#[test]
fn properties_of_the_replaced_type_are_one_warning() {
    let xml = box_scene(
        r#"<integrator type="bslc"><integer name="max_depth" value="3"/>
        <float name="c" value="0.5"/><string name="rng" value="f64"/>
        <integer name="light_paths" value="32"/></integrator>"#,
    );
    let dir = scratch("warn-lvcbpt");
    let o = render(&dir, &xml, &["--integrator", "lvcbpt"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let lines: Vec<&str> = o.stderr.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(lines.len(), 1, "expected one warning line: {}", o.stderr);
    assert!(
        lines[0].contains("--integrator lvcbpt replaces the scene's 'bslc' integrator")
            && lines[0].contains("c, rng")
            && !lines[0].contains("light_paths")
            && !lines[0].contains("max_depth"),
        "{}",
        lines[0]
    );
    // light_paths is read by lvcbpt: the statistics report it.
    assert!(
        o.stderr.contains("light paths per pass (N_L): 32") || o.stderr.contains("N_L): 32"),
        "light_paths did not carry over: {}",
        o.stderr
    );
    // The same type gives no such warning.
    let dir = scratch("warn-bslc");
    let o = render(&dir, &xml, &["--integrator", "bslc"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(!o.stderr.contains("warning"), "{}", o.stderr);
}

/// The merging options of `vcm` / `bslcvcm`: an invalid XML value is an error at its scene
/// location, an invalid command-line value names the option, and the command-line options are
/// refused for integrators that do not merge; valid ones render.
#[test]
fn merging_options_are_checked() {
    let bad_mode =
        box_scene(r#"<integrator type="vcm"><string name="mode" value="ppm"/></integrator>"#);
    let dir = scratch("vcm-mode");
    let o = render(&dir, &bad_mode, &[]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("mode must be vcm, vc or vm, not 'ppm'")
            && o.stderr.contains("scene.xml:2:"),
        "{}",
        o.stderr
    );
    let xml = box_scene(r#"<integrator type="vcm"/>"#);
    let dir = scratch("vcm-cli");
    for (args, msg) in [
        (
            &["--radius=-1"][..],
            "radius must be a positive finite number",
        ),
        (
            &["--radius-alpha", "1.5"][..],
            "radius_alpha must be in (0, 1]",
        ),
        (
            &["--integrator", "path", "--vcm-mode", "vm"][..],
            "apply to the vcm and bslcvcm integrators only",
        ),
    ] {
        let o = render(&dir, &xml, args);
        assert_eq!(o.code, 2, "{args:?}: {}", o.stderr);
        assert!(o.stderr.contains(msg), "{args:?}: {}", o.stderr);
    }
    for name in ["vcm", "bslcvcm"] {
        let o = render(
            &dir,
            &xml,
            &[
                "--integrator",
                name,
                "--radius",
                "0.05",
                "--vcm-mode",
                "vm",
                "--quiet",
            ],
        );
        assert_eq!(o.code, 0, "{name}: {}", o.stderr);
        assert!(o.rgb.iter().any(|&v| v > 0.0), "{name}: black image");
    }
}
