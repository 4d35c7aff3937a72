//! Helpers shared by the whole-renderer tests: loading a bundled scene at a test resolution and
//! rendering it to (image, variance of the mean).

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
