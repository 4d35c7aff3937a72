//! Every integrator × every scene that has a Mitsuba 3 reference in refs/, chosen through
//! `--integrator` on the command line exactly as a user types it (the scene keeps its own
//! `<integrator>` node, whose shared settings must carry over):
//!
//!     bslc render SCENE --integrator NAME --res WxH --spp N -D k=v… --variance -o out.exr
//!
//! Criterion: the image mean within 1 % + 4 standard errors of the reference's, the standard
//! error from both images' variances of the mean (pixels independent; ×2 for scenes whose film
//! has a tent or Gaussian filter, whose neighbouring pixels correlate). This is the check that
//! caught `--integrator` dropping `max_depth` (+1.3 % on the Cornell box, +2.4 % on veach-bidir)
//! and the 64× point light. The sdg references at α = 1e-3/1e-4 have their own, run-averaged
//! test (crates/core/tests/sdg_target_alpha.rs).
//!
//! Long tier (about 5 minutes on 2 cores): `cargo test -p bslc --test integrator_matrix -- --ignored`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const INTEGRATORS: [&str; 4] = ["path", "bdpt", "lvcbpt", "bslc"];

/// (mean, variance of the mean) per value, RGB interleaved.
fn read(path: &Path) -> (Vec<f64>, Vec<f64>) {
    let img = bslc_imageio::read_exr(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let m = img.to_rgb_interleaved().expect("R, G, B");
    let ch = |n: &str| {
        img.channel(n)
            .unwrap_or_else(|| panic!("{}: no {n}", path.display()))
            .data
            .clone()
    };
    let (r, g, b) = (ch("variance.R"), ch("variance.G"), ch("variance.B"));
    (
        m.iter().map(|&v| v as f64).collect(),
        (0..r.len())
            .flat_map(|i| [r[i] as f64, g[i] as f64, b[i] as f64])
            .collect(),
    )
}

fn check(name: &str, scene: &str, res: &str, spp: u32, defines: &[&str], wide_filter: bool) {
    let (ref_mean, ref_var) = read(&repo().join("refs").join(format!("{name}.exr")));
    let dir = std::env::temp_dir().join(format!("bslc-matrix-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures = Vec::new();
    for integ in INTEGRATORS {
        let out = dir.join(format!("{integ}.exr"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_bslc"));
        cmd.arg("render")
            .arg(repo().join(scene))
            .args(["--integrator", integ, "--res", res, "--spp"])
            .arg(spp.to_string())
            .args(["--variance", "--quiet", "-o"])
            .arg(&out);
        for d in defines {
            cmd.args(["-D", d]);
        }
        let o = cmd.output().unwrap();
        assert!(
            o.status.success(),
            "{name} {integ}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let (m, v) = read(&out);
        assert_eq!(m.len(), ref_mean.len(), "{name} {integ}: image size");
        let sum_ref: f64 = ref_mean.iter().sum();
        let sum: f64 = m.iter().sum();
        let var: f64 = v.iter().chain(ref_var.iter()).sum();
        let k = if wide_filter { 2.0 } else { 1.0 };
        let se = k * var.sqrt() / sum_ref;
        let ratio = sum / sum_ref;
        let tol = 0.01 + 4.0 * se;
        eprintln!(
            "{name:22} {integ:7} mean ratio {ratio:.4} (z {:+.2}), tolerance {:.2} %",
            (ratio - 1.0) / se,
            100.0 * tol
        );
        if (ratio - 1.0).abs() > tol {
            failures.push(format!(
                "{integ}: mean ratio {ratio:.4} outside 1 ± {tol:.4}"
            ));
        }
    }
    assert!(failures.is_empty(), "{name}: {}", failures.join("; "));
}

macro_rules! matrix {
    ($($fn:ident: $name:literal, $scene:literal, $res:literal, $spp:literal, [$($d:literal),*], $wide:literal;)*) => {
        $(
            #[test]
            #[ignore = "long: every integrator through --integrator against a Mitsuba reference"]
            fn $fn() {
                check($name, $scene, $res, $spp, &[$($d),*], $wide);
            }
        )*
    };
}

matrix! {
    arealight: "arealight", "scenes/test/bsdf_spheres/test_arealight_path.xml", "32x32", 256, [], true;
    bitterli_cbox: "bitterli_cbox", "scenes/bitterli-cornell-box/scene_v3.xml", "32x32", 256, [], true;
    cbox: "cbox", "scenes/mitsuba3-cbox/cbox.xml", "32x32", 256, ["max_depth=6"], true;
    cbox_caustic: "cbox_caustic", "scenes/mitsuba3-tutorials-cbox-caustic/cbox.xml", "32x32", 512, [], true;
    constant: "constant", "scenes/test/bsdf_spheres/test_constant_path.xml", "32x32", 128, [], true;
    directional_direct: "directional_direct", "scenes/mitsuba3-data-tests/tests/scenes/floating_sphere/test_directional_direct.xml", "32x32", 256, [], false;
    envmap: "envmap", "scenes/test/bsdf_spheres/test_envmap_path.xml", "32x32", 256, [], true;
    infinite_mirrors: "infinite_mirrors", "scenes/mitsuba3-data-tests/tests/scenes/infinite_mirrors/scene_path.xml", "32x32", 256, [], false;
    matpreview: "matpreview", "scenes/mitsuba3-matpreview/matpreview.xml", "32x24", 256, ["width=32", "height=24"], true;
    pointlight: "pointlight", "scenes/test/bsdf_spheres/test_pointlight_path.xml", "32x32", 256, [], true;
    roughdielectric: "roughdielectric", "scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughdielectric_path.xml", "32x32", 256, [], true;
    roughplastic_linear: "roughplastic_linear", "scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughplastic_linear_path.xml", "32x32", 256, [], true;
    roughplastic_nonlinear: "roughplastic_nonlinear", "scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughplastic_nonlinear_path.xml", "32x32", 256, [], true;
    sdg_mirror_caustic: "sdg_mirror_caustic_hq", "scenes/sdg-mirror-caustic/scene.xml", "32x32", 1024, ["mirror_alpha=0.01", "resx=32", "resy=32"], false;
    spot_direct: "spot_direct", "scenes/test/spot_light/test_spot_direct.xml", "32x32", 512, [], false;
    veach_ajar: "veach_ajar", "scenes/bitterli-veach-ajar/scene_v3.xml", "32x18", 1024, [], true;
    veach_mis_bitterli: "veach_mis_bitterli", "scenes/bitterli-veach-mis/scene_v3.xml", "48x27", 256, [], true;
    veach_mis_mitsuba: "veach_mis_mitsuba", "scenes/mitsuba3-veach-mis/scene.xml", "48x32", 256, [], true;
}
