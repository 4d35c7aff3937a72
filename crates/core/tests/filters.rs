//! The splatting integrators (`bdpt`, `lvcbpt`, `bslc` splat their light-tracing contributions,
//! t = 1, onto the film) with the scenes' own tent and gaussian reconstruction filters, against
//! `path` (camera samples only) rendering the same scene with the same filter. The other
//! whole-renderer tests force a box filter; these catch a splat normalisation that disagrees with
//! the camera samples' Σ w·L / Σ w, in the interior and at the image border (where part of a wide
//! filter falls outside the image).
//!
//! Per-pixel two-sample Z-tests (Šidák α = 0.01, ≥ 99 % of pixel channels, image means within 1 %).
//! A wide filter correlates neighbouring pixels; that leaves each pixel's Z-test valid and only
//! widens the spread of the pass fraction, which the 1 % allowance covers at these sizes.

use bslc_core::film::Filter;
use bslc_core::integrator::bdpt::bslc::{BslcOptions, CullC, CullHook};
use bslc_core::integrator::bdpt::mis::Heuristic;
use bslc_core::integrator::bdpt::{
    BdptIntegrator, BdptSettings, BslcIntegrator, LvcBptIntegrator, NoExtra,
};
use bslc_core::integrator::path::PathIntegrator;
use bslc_core::LoadedScene;
use bslc_testkit::ztest::compare;

mod common;
use common::{assert_means_agree, run, scene_with_filter};

const CBOX: &str = "mitsuba3-cbox/cbox.xml";
const SDG: &str = "sdg-mirror-caustic/scene.xml";
const CAUSTIC: &str = "mitsuba3-tutorials-cbox-caustic/cbox.xml";

fn settings(max_depth: i32) -> BdptSettings {
    BdptSettings {
        max_depth,
        heuristic: Heuristic::Balance,
        ..Default::default()
    }
}

fn path_tracer(max_depth: i32) -> PathIntegrator {
    PathIntegrator {
        max_depth,
        ..Default::default()
    }
}

fn bslc(max_depth: i32) -> BslcIntegrator {
    BslcIntegrator::new(LvcBptIntegrator::new(
        settings(max_depth),
        0,
        0,
        // C = 1 (as bslc_integrator.rs): culling accepts about half a vertex per glossy eye
        // vertex, so its connections carry a large share of the caustic.
        CullHook::new(BslcOptions {
            c: CullC::Absolute(1.0),
            ..Default::default()
        }),
    ))
}

fn assert_agree(name: &str, a: &(Vec<f32>, Vec<f32>), b: &(Vec<f32>, Vec<f32>)) {
    let rep = compare(&a.0, &a.1, &b.0, Some(&b.1), 0.01);
    eprintln!("{name}: {}", rep.summary());
    assert!(rep.ok(0.99, 0.01), "{name}: {}", rep.summary());
}

/// Loads a scene with its own filter (asserting which one it is) or with `force`.
fn load(rel: &str, w: u32, h: u32, force: Option<Filter>, expect: Filter) -> LoadedScene {
    let s = scene_with_filter(rel, &[], w, h, force);
    assert_eq!(s.scene.filter, expect, "{rel}: unexpected filter");
    s
}

/// Mitsuba's cbox.xml uses the gaussian filter (stddev 0.5, radius 2 pixels).
#[test]
fn gaussian_filter_cbox_bdpt_lvcbpt_match_path() {
    let s = load(CBOX, 24, 24, None, Filter::Gaussian { stddev: 0.5 });
    let pt = run(&s, &mut path_tracer(6), 4096, 1);
    let bd = run(&s, &mut BdptIntegrator::new(settings(6)), 1024, 2);
    assert_agree("gaussian cbox bdpt vs path", &bd, &pt);
    let mut lv = LvcBptIntegrator::new(settings(6), 0, 0, NoExtra);
    let lv = run(&s, &mut lv, 1024, 3);
    assert_agree("gaussian cbox lvcbpt vs path", &lv, &pt);
}

/// The glass/mirror Cornell box uses the tent filter (radius 1): delta chains, caustic splats.
#[test]
fn tent_filter_glass_mirror_cbox_bdpt_lvcbpt_match_path() {
    let s = load(CAUSTIC, 24, 24, None, Filter::Tent { radius: 1.0 });
    let pt = run(&s, &mut path_tracer(6), 4096, 1);
    let bd = run(&s, &mut BdptIntegrator::new(settings(6)), 1024, 2);
    assert_agree("tent caustic cbox bdpt vs path", &bd, &pt);
    let mut lv = LvcBptIntegrator::new(settings(6), 0, 0, NoExtra);
    let lv = run(&s, &mut lv, 1024, 3);
    assert_agree("tent caustic cbox lvcbpt vs path", &lv, &pt);
}

/// sdg-mirror-caustic (box filter in the file) forced to tent and to gaussian, mirror α = 0.01
/// (GGX, ≤ α_max: `bslc`'s culling technique is active and carries much of the caustic), against
/// `lvcbpt` with the same filter, as bslc_integrator.rs does with the box filter (`path` converges
/// too slowly on this caustic for a fast test; `lvcbpt`'s tent/gaussian splats are checked against
/// `path` above).
#[test]
fn tent_and_gaussian_filters_sdg_bslc_matches_lvcbpt() {
    for f in [
        Filter::Tent { radius: 1.0 },
        Filter::Gaussian { stddev: 0.5 },
    ] {
        let s = scene_with_filter(SDG, &[("mirror_alpha", "0.01")], 24, 18, Some(f));
        assert_eq!(s.scene.filter, f);
        let mut lv = LvcBptIntegrator::new(settings(8), 0, 0, NoExtra);
        let reference = run(&s, &mut lv, 2048, 1);
        let mut b = bslc(8);
        let img = run(&s, &mut b, 1024, 2);
        let name = format!("{f:?} sdg bslc vs lvcbpt");
        assert!(
            b.cull_totals().cull.accepted > 0,
            "{name}: culling accepted nothing"
        );
        // The caustic's heavy tail leaves the mean's s.e. at 0.5-0.7 % at 24×18: means within
        // 1 % + 3 s.e. of the mean difference, as `sdg_check` in bdpt_render.rs.
        assert_means_agree(&name, &img, &reference);
    }
}
