//! Every emitter type under every bidirectional integrator (`bdpt`, `lvcbpt`, `bslc`, `vcm`; `bslcvcm` on the area light) against
//! the Mitsuba 3.9.1 references of refs/ (path-traced by Mitsuba, see refs/README.md): area,
//! point, spot, directional, constant and envmap, one reference scene each.
//!
//! Why: the bidirectional integrators reach each emitter type through different techniques.
//! Point and spot lights (delta positions) start light subpaths but can be neither hit nor seen;
//! area lights take part in every technique; the infinite emitters (directional, constant,
//! envmap) start light subpaths on the disk of the scene's bounding sphere, with solid-angle
//! densities at their endpoint (docs/algorithm.md §c, "Infinite emitters"; deeper paths and a
//! caustic under them: tests/infinite_bidir.rs). A bug in any one of these paths (e.g. the point light splatted
//! into the image by light tracing, 64× too bright before it was fixed) shows up here as a
//! biased image mean or a failing Z-test, while `path` against the same references passes.
//!
//! Each case renders at the reference's 32×32 with the scene's own `max_depth` (2 in all six
//! scenes; the integrator is built by type, so the scene's `<integrator>` node, written for
//! `path`/`direct`, is not used and `max_depth` is passed explicitly) and checks
//! - the image mean: |mean/ref − 1| ≤ 1 % + 4 standard errors of that ratio, from both
//!   variances of the mean (pixels treated as independent);
//! - the per-pixel, per-channel two-sided Z-test (Šidák-corrected family-wise α = 0.01), at
//!   least 99 % of the values passing;
//! - long tier only: the same Z-test over 8×8-pixel block sums (every block must pass), which
//!   sees a small regional bias that single pixels are too noisy to show. (At the default
//!   tier's 128 spp the per-pixel variance estimates of rare bright paths, e.g. highlights seen
//!   through smooth BSDFs, are too low for block sums.)
//!
//! Default tier: 18 cases, about 25-50 s in total on 2 (busy) cores (dev profile); long tier
//! (`-- --ignored`): 18 cases, about 5 minutes.

use bslc_core::integrator::factory::{create_integrator, IntegratorOverrides};
use bslc_core::integrator::Budget;
use bslc_testkit::special::{normal_cdf, sidak};
use bslc_testkit::ztest::compare;

#[allow(dead_code)]
mod common;

/// The scenes' own `max_depth` (the sphere-grid fragment's path node and Mitsuba's `direct`).
const MAX_DEPTH: i64 = 2;
/// Reference size (refs/refs.json).
const RES: u32 = 32;
/// Side of the Z-test blocks.
const BLOCK: usize = 8;

struct Case {
    /// refs/<reference>.exr
    reference: &'static str,
    /// Scene path under scenes/.
    scene: &'static str,
    integrator: &'static str,
    spp: u32,
    /// Smallest passing fraction of the per-pixel Z-test.
    min_pass: f64,
    /// Also require every 8×8 block to pass (long tier: at default-tier sample counts the
    /// per-pixel variance estimates of rare, bright paths are too low for block sums).
    blocks: bool,
}

/// Reference image and its variance of the mean, interleaved RGB.
fn reference(name: &str) -> (Vec<f32>, Vec<f32>) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../refs")
        .join(format!("{name}.exr"));
    let img = match bslc_imageio::read_exr(&path) {
        Ok(i) => i,
        Err(e) => panic!("{}: {e}", path.display()),
    };
    assert_eq!(
        (img.width as u32, img.height as u32),
        (RES, RES),
        "{name}: reference size"
    );
    let mean = img.to_rgb_interleaved().expect("reference has R, G, B");
    let ch = |n: &str| {
        img.channel(n)
            .unwrap_or_else(|| panic!("{name}: no channel {n}"))
            .data
            .clone()
    };
    let (r, g, b) = (ch("variance.R"), ch("variance.G"), ch("variance.B"));
    let var = (0..r.len()).flat_map(|i| [r[i], g[i], b[i]]).collect();
    (mean, var)
}

/// Z-test over BLOCK×BLOCK sums per channel: (passed, tested, worst |z|, its block index·3+c).
fn block_ztest(
    a: &[f32],
    va: &[f32],
    b: &[f32],
    vb: &[f32],
    w: usize,
    h: usize,
) -> (usize, usize, f64, usize) {
    let (bw, bh) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
    let mut sums = vec![(0.0f64, 0.0f64); 3 * bw * bh];
    for y in 0..h {
        for x in 0..w {
            let k = (y / BLOCK) * bw + x / BLOCK;
            for c in 0..3 {
                let i = 3 * (y * w + x) + c;
                let e = &mut sums[3 * k + c];
                e.0 += a[i] as f64 - b[i] as f64;
                e.1 += va[i] as f64 + vb[i] as f64;
            }
        }
    }
    let level = sidak(0.01, sums.len());
    let mut passed = 0;
    let mut worst = (0.0, 0);
    for (j, &(d, v)) in sums.iter().enumerate() {
        let ok = if v > 0.0 {
            let z = d / v.sqrt();
            if z.abs() > worst.0 {
                worst = (z.abs(), j);
            }
            2.0 * (1.0 - normal_cdf(z.abs())) > level
        } else {
            d == 0.0
        };
        passed += ok as usize;
    }
    (passed, sums.len(), worst.0, worst.1)
}

fn check(c: &Case) {
    let (ref_img, ref_var) = reference(c.reference);
    let loaded = common::scene(c.scene, &[], RES, RES);
    let overrides = IntegratorOverrides {
        type_name: Some(c.integrator.into()),
        max_depth: Some(MAX_DEPTH),
        ..Default::default()
    };
    let (mut integ, _) = match create_integrator(&loaded.desc, None, &overrides) {
        Ok(x) => x,
        Err(e) => panic!("{}: {}", c.integrator, e.message),
    };
    let out = integ.render(&loaded.scene, Budget::Samples(c.spp), 0x5eed, |_| {});
    let img = out.film.image();
    let var = out.film.variance_of_mean();
    let name = format!("{} / {} ({} spp)", c.reference, c.integrator, c.spp);

    let rep = compare(&img, &var, &ref_img, Some(&ref_var), 0.01);
    let ref_sum: f64 = ref_img.iter().map(|&v| v as f64).sum();
    let img_sum: f64 = img.iter().map(|&v| v as f64).sum();
    let var_sum: f64 = var.iter().chain(ref_var.iter()).map(|&v| v as f64).sum();
    let ratio = img_sum / ref_sum;
    let se = var_sum.sqrt() / ref_sum;
    let tol = 0.01 + 4.0 * se;
    let (bp, bt, bz, bi) = block_ztest(&img, &var, &ref_img, &ref_var, RES as usize, RES as usize);
    eprintln!(
        "{name}: mean ratio {ratio:.4} (s.e. {:.3} %, tolerance {:.2} %); {}; blocks {bp}/{bt} pass, worst |z| {bz:.2} at {bi}",
        100.0 * se,
        100.0 * tol,
        rep.summary()
    );
    assert!(
        (ratio - 1.0).abs() <= tol,
        "{name}: image mean ratio {ratio:.4} vs Mitsuba outside 1 % + 4 s.e. = {:.2} %",
        100.0 * tol
    );
    assert!(
        rep.pass_fraction() >= c.min_pass,
        "{name}: per-pixel Z-test {}",
        rep.summary()
    );
    assert!(
        !c.blocks || bp == bt,
        "{name}: block Z-test: {bp}/{bt} pass, worst |z| {bz:.2} at block·3+channel {bi}"
    );
}

macro_rules! cases {
    ($($(#[$m:meta])* $fn:ident: $reference:literal, $scene:ident, $integrator:literal, $spp:literal, $blocks:literal;)*) => {
        $(
            $(#[$m])*
            #[test]
            fn $fn() {
                check(&Case {
                    reference: $reference,
                    scene: $scene,
                    integrator: $integrator,
                    spp: $spp,
                    min_pass: 0.99,
                    blocks: $blocks,
                });
            }
        )*
    };
}

const POINT: &str = "test/bsdf_spheres/test_pointlight_path.xml";
const SPOT: &str = "test/spot_light/test_spot_direct.xml";
const AREA: &str = "test/bsdf_spheres/test_arealight_path.xml";
const DIRECTIONAL: &str =
    "mitsuba3-data-tests/tests/scenes/floating_sphere/test_directional_direct.xml";
const CONSTANT: &str = "test/bsdf_spheres/test_constant_path.xml";
const ENVMAP: &str = "test/bsdf_spheres/test_envmap_path.xml";

// Default tier: image mean and per-pixel Z-test.
cases! {
    point_bdpt: "pointlight", POINT, "bdpt", 128, false;
    point_lvcbpt: "pointlight", POINT, "lvcbpt", 128, false;
    point_bslc: "pointlight", POINT, "bslc", 128, false;
    spot_bdpt: "spot_direct", SPOT, "bdpt", 512, false;
    spot_lvcbpt: "spot_direct", SPOT, "lvcbpt", 512, false;
    spot_bslc: "spot_direct", SPOT, "bslc", 512, false;
    area_bdpt: "arealight", AREA, "bdpt", 128, false;
    area_lvcbpt: "arealight", AREA, "lvcbpt", 128, false;
    area_bslc: "arealight", AREA, "bslc", 128, false;
    directional_bdpt: "directional_direct", DIRECTIONAL, "bdpt", 256, false;
    directional_lvcbpt: "directional_direct", DIRECTIONAL, "lvcbpt", 256, false;
    directional_bslc: "directional_direct", DIRECTIONAL, "bslc", 256, false;
    constant_bdpt: "constant", CONSTANT, "bdpt", 128, false;
    constant_lvcbpt: "constant", CONSTANT, "lvcbpt", 128, false;
    constant_bslc: "constant", CONSTANT, "bslc", 128, false;
    envmap_bdpt: "envmap", ENVMAP, "bdpt", 128, false;
    envmap_lvcbpt: "envmap", ENVMAP, "lvcbpt", 128, false;
    envmap_bslc: "envmap", ENVMAP, "bslc", 128, false;
    // Vertex merging at its default radius (0.003 of the scene radius: bias far below the
    // tolerance at these sample counts).
    point_vcm: "pointlight", POINT, "vcm", 128, false;
    spot_vcm: "spot_direct", SPOT, "vcm", 512, false;
    area_vcm: "arealight", AREA, "vcm", 128, false;
    directional_vcm: "directional_direct", DIRECTIONAL, "vcm", 256, false;
    constant_vcm: "constant", CONSTANT, "vcm", 128, false;
    envmap_vcm: "envmap", ENVMAP, "vcm", 128, false;
    area_bslcvcm: "arealight", AREA, "bslcvcm", 128, false;
}

// Long tier: 1024 spp and the 8×8 block Z-test, which catches regional biases such as the
// smooth-plastic highlight lost by the MIS of mixed delta BSDFs (3 of 48 block values failed at
// 1024 spp before that fix). The directional scene stays at 256 spp: its pixels' only noise is
// the pixel jitter, and from ~1024 spp on the per-pixel test resolves sub-pixel geometry
// differences of the sphere's silhouette and shadow against Mitsuba that `path` shares (94.7 %
// pass at 1024 spp for every integrator; the blocks pass).
cases! {
    #[ignore = "long: point light, bdpt, 1024 spp with block Z-test (about 20 s)"]
    long_point_bdpt: "pointlight", POINT, "bdpt", 1024, true;
    #[ignore = "long: point light, lvcbpt, 1024 spp with block Z-test (about 20 s)"]
    long_point_lvcbpt: "pointlight", POINT, "lvcbpt", 1024, true;
    #[ignore = "long: point light, bslc, 1024 spp with block Z-test (about 20 s)"]
    long_point_bslc: "pointlight", POINT, "bslc", 1024, true;
    #[ignore = "long: spot light, bdpt, 2048 spp with block Z-test (about 15 s)"]
    long_spot_bdpt: "spot_direct", SPOT, "bdpt", 2048, true;
    #[ignore = "long: spot light, lvcbpt, 2048 spp with block Z-test (about 15 s)"]
    long_spot_lvcbpt: "spot_direct", SPOT, "lvcbpt", 2048, true;
    #[ignore = "long: spot light, bslc, 2048 spp with block Z-test (about 15 s)"]
    long_spot_bslc: "spot_direct", SPOT, "bslc", 2048, true;
    #[ignore = "long: area light, bdpt, 1024 spp with block Z-test (about 30 s)"]
    long_area_bdpt: "arealight", AREA, "bdpt", 1024, true;
    #[ignore = "long: area light, lvcbpt, 1024 spp with block Z-test (about 30 s)"]
    long_area_lvcbpt: "arealight", AREA, "lvcbpt", 1024, true;
    #[ignore = "long: area light, bslc, 1024 spp with block Z-test (about 30 s)"]
    long_area_bslc: "arealight", AREA, "bslc", 1024, true;
    #[ignore = "long: directional light, bdpt, 256 spp with block Z-test (about 5 s)"]
    long_directional_bdpt: "directional_direct", DIRECTIONAL, "bdpt", 256, true;
    #[ignore = "long: directional light, lvcbpt, 256 spp with block Z-test (about 5 s)"]
    long_directional_lvcbpt: "directional_direct", DIRECTIONAL, "lvcbpt", 256, true;
    #[ignore = "long: directional light, bslc, 256 spp with block Z-test (about 5 s)"]
    long_directional_bslc: "directional_direct", DIRECTIONAL, "bslc", 256, true;
    #[ignore = "long: constant, bdpt, 1024 spp with block Z-test (about 20 s)"]
    long_constant_bdpt: "constant", CONSTANT, "bdpt", 1024, true;
    #[ignore = "long: constant, lvcbpt, 1024 spp with block Z-test (about 20 s)"]
    long_constant_lvcbpt: "constant", CONSTANT, "lvcbpt", 1024, true;
    #[ignore = "long: constant, bslc, 1024 spp with block Z-test (about 20 s)"]
    long_constant_bslc: "constant", CONSTANT, "bslc", 1024, true;
    #[ignore = "long: envmap, bdpt, 1024 spp with block Z-test (about 20 s)"]
    long_envmap_bdpt: "envmap", ENVMAP, "bdpt", 1024, true;
    #[ignore = "long: envmap, lvcbpt, 1024 spp with block Z-test (about 20 s)"]
    long_envmap_lvcbpt: "envmap", ENVMAP, "lvcbpt", 1024, true;
    #[ignore = "long: envmap, bslc, 1024 spp with block Z-test (about 20 s)"]
    long_envmap_bslc: "envmap", ENVMAP, "bslc", 1024, true;
}
