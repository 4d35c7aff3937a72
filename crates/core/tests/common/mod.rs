//! Helpers shared by the whole-renderer tests: loading a bundled scene at a test resolution or an
//! XML string, the analytic inside-a-sphere scene, rendering to (image, variance of the mean) on
//! a given number of threads, and the image-mean agreement check of the heavy-tailed caustics.

use bslc_core::build::build_scene;
use bslc_core::film::Filter;
use bslc_core::integrator::{render, Budget, Integrator};
use bslc_core::{BuildOptions, LoadedScene};

/// Loads `scenes/<rel>` with `-D` parameters at w×h, with a box filter (the scenes' tent and
/// gaussian filters are covered by tests/filters.rs; a box filter keeps pixels independent, so the
/// per-pixel Z-tests of the other tests need not think about filter correlations).
#[allow(dead_code)]
pub fn scene(rel: &str, params: &[(&str, &str)], w: u32, h: u32) -> LoadedScene {
    scene_with_filter(rel, params, w, h, Some(Filter::Box))
}

/// Loads `scenes/<rel>` with `-D` parameters at w×h, with `filter` or (None) the scene's own
/// reconstruction filter.
#[allow(dead_code)]
pub fn scene_with_filter(
    rel: &str,
    params: &[(&str, &str)],
    w: u32,
    h: u32,
    filter: Option<Filter>,
) -> LoadedScene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(rel);
    let params: Vec<(String, String)> = params
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let opts = BuildOptions {
        strict: false,
        resolution: Some((w, h)),
    };
    let mut s = match build_scene(&path, &params, &opts) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    if let Some(f) = filter {
        s.scene.filter = f;
    }
    s
}

/// (image, variance of the mean) of a render.
pub fn run<I: Integrator>(
    s: &LoadedScene,
    integ: &mut I,
    spp: u32,
    seed: u64,
) -> (Vec<f32>, Vec<f32>) {
    let out = render(&s.scene, integ, Budget::Samples(spp), seed, |_| {});
    (out.film.image(), out.film.variance_of_mean())
}

/// Builds a scene from XML text (relative paths resolve against the crate directory).
#[allow(dead_code)]
pub fn load_xml(xml: &str) -> LoadedScene {
    let (desc, diags) = match bslc_scene::load_str(xml, std::path::Path::new("test.xml"), &[]) {
        Ok(x) => x,
        Err(e) => panic!("{}", e.render()),
    };
    match bslc_core::build::build_desc(desc, diags, &BuildOptions::default()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// Camera inside a sphere of radius 2 whose inner surface is diffuse (albedo ρ) and emits Le, 16×16
/// pixels, box filter: every ray sees L = Le Σ_{k<d} ρ^k for max_depth d (Le/(1−ρ) unbounded).
/// `integrator` is an XML fragment placed in the scene (may be empty).
#[allow(dead_code)]
pub fn inside_sphere_xml(rho: f64, le: f64, integrator: &str) -> String {
    let sensor = sensor_xml(60.0, "0.1,0.2,0", "1,0.3,0.2", 16);
    format!(
        r#"<scene version="3.0.0">
  {integrator}
  {sensor}
  <shape type="sphere">
    <float name="radius" value="2"/>
    <boolean name="flip_normals" value="true"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="{le}"/></emitter>
  </shape>
</scene>"#
    )
}

/// A perspective sensor (field of view `fov` degrees, looking from `origin` at `target`, up +y)
/// with an n×n box-filtered film.
#[allow(dead_code)]
pub fn sensor_xml(fov: f64, origin: &str, target: &str, n: u32) -> String {
    format!(
        r#"<sensor type="perspective">
    <float name="fov" value="{fov}"/>
    <transform name="to_world"><lookat origin="{origin}" target="{target}" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="{n}"/><integer name="height" value="{n}"/><rfilter type="box"/></film>
  </sensor>"#
    )
}

/// The image of a 4 spp render (seed 9) on a pool of `threads` threads, for determinism tests.
#[allow(dead_code)]
pub fn render_on_threads<I: Integrator>(
    s: &LoadedScene,
    integ: &mut I,
    threads: usize,
) -> Vec<f32> {
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    pool.install(|| run(s, integ, 4, 9).0)
}

/// Agreement of image `a` with `b` for heavy-tailed caustics: per-pixel Z-tests pass for ≥ 99 % of
/// the pixel channels (Šidák α = 0.01), and the image means agree within 1 % + 3 standard errors
/// of their difference (from both images' variances of the mean; pixels are independent with a
/// box filter, and the filter tests accept the same bound).
#[allow(dead_code)]
pub fn assert_means_agree(name: &str, a: &(Vec<f32>, Vec<f32>), b: &(Vec<f32>, Vec<f32>)) {
    let rep = bslc_testkit::ztest::compare(&a.0, &a.1, &b.0, Some(&b.1), 0.01);
    let sum_b: f64 = b.0.iter().map(|&v| v as f64).sum();
    let var_sum: f64 = a.1.iter().chain(b.1.iter()).map(|&v| v as f64).sum();
    let se = var_sum.sqrt() / sum_b;
    eprintln!("{name}: {} (s.e. {:.3} %)", rep.summary(), 100.0 * se);
    assert!(rep.pass_fraction() >= 0.99, "{name}: {}", rep.summary());
    assert!(
        rep.mean_rel_diff.abs() <= 0.01 + 3.0 * se,
        "{name}: mean differs by {:.3} % > 1 % + 3 s.e. ({:.3} %)",
        100.0 * rep.mean_rel_diff,
        100.0 * se
    );
}
