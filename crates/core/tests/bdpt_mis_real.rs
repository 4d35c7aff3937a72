//! MIS partition of unity on real paths: full paths sampled by the renderer's walks in bundled
//! scenes, every (s, t) technique's weight evaluated by the production weight code from the
//! subpath records rendering stores (hook `integrator::bdpt::check`), for `bdpt`, `lvcbpt` and
//! `bslc` (whose connection techniques include the culling count N_L·P). The weights of a path
//! must sum to 1 (relative 1e-3, f32), and the culling counts stored along the subpaths must equal
//! the count the roulette uses at connection time.

#[allow(dead_code)]
mod common;

use bslc_core::integrator::bdpt::check::{sample_paths, PathCheck};
use bslc_core::integrator::bdpt::{
    BdptIntegrator, BdptSettings, BslcIntegrator, BslcOptions, CullHook, LvcBptIntegrator, NoExtra,
};
use bslc_core::integrator::Integrator;
use bslc_core::scene::{Interaction, Scene};

/// Tolerance of |Σw − 1|.
const TOL: f64 = 1e-3;

#[derive(Debug, Default)]
struct Summary {
    paths: usize,
    /// Paths the replay could not rebuild (degenerate segment, direction not sampleable).
    unreplayable: usize,
    /// Paths where a technique that can sample them failed to evaluate (skipped from the sum).
    incomplete: usize,
    worst: f64,
    /// Paths with |Σw − 1| ≥ TOL.
    over: usize,
    /// Paths with a non-zero culling share.
    culled: usize,
    /// Worst relative deviation of a stored or recomputed culling count from the connection-time
    /// count, and how many counts were compared.
    worst_count: f64,
    counts: usize,
    /// worst_count per kind: stored on the light subpath, stored on the eye subpath, recomputed as
    /// light endpoint's neighbour, recomputed as eye endpoint's neighbour.
    worst_kind: [f64; 4],
}

fn rel(a: f32, b: f32) -> f64 {
    let (a, b) = (a as f64, b as f64);
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

fn summarise(
    paths: &[Vec<Interaction>],
    check: impl Fn(&[Interaction]) -> Option<PathCheck>,
) -> Summary {
    let mut sm = Summary::default();
    for x in paths {
        let Some(c) = check(x) else {
            sm.unreplayable += 1;
            continue;
        };
        if !c.missing.is_empty() {
            sm.incomplete += 1;
            continue;
        }
        sm.paths += 1;
        let dev = (c.sum() - 1.0).abs();
        sm.worst = sm.worst.max(dev);
        sm.over += usize::from(dev >= TOL);
        if c.weights.iter().any(|w| w.cull_share > 0.0) {
            sm.culled += 1;
        }
        for cc in &c.counts {
            let d = [
                cc.stored_light.map_or(0.0, |v| rel(v, cc.at_connection)),
                rel(cc.stored_eye, cc.at_connection),
                cc.light_endpoint.map_or(0.0, |(got, want)| rel(got, want)),
                rel(cc.eye_endpoint.0, cc.eye_endpoint.1),
            ];
            for (w, d) in sm.worst_kind.iter_mut().zip(d) {
                *w = w.max(d);
                sm.worst_count = sm.worst_count.max(d);
            }
            sm.counts += 1;
        }
    }
    sm
}

/// Checks one scene for all three integrators; returns the summaries (bdpt, lvcbpt, bslc).
fn check_scene(name: &str, scene: &Scene, samples: u64, max_k: usize) -> [Summary; 3] {
    let paths = sample_paths(scene, 7, samples, max_k);
    let set = BdptSettings::default();
    let bdpt = BdptIntegrator::new(set.clone());
    let mut lvc = LvcBptIntegrator::new(set.clone(), 0, 0, NoExtra);
    lvc.begin_pass(scene, 1, 0);
    let mut bslc = BslcIntegrator::new(LvcBptIntegrator::new(
        set,
        0,
        0,
        CullHook::new(BslcOptions::default()),
    ));
    bslc.begin_pass(scene, 1, 0);
    let out = [
        summarise(&paths, |x| bdpt.check_path(scene, x)),
        summarise(&paths, |x| lvc.check_path(scene, x)),
        summarise(&paths, |x| bslc.inner.check_path(scene, x)),
    ];
    for (integ, sm) in ["bdpt", "lvcbpt", "bslc"].iter().zip(&out) {
        eprintln!(
            "{name} {integ}: {} paths, worst |sum-1| = {:.3e}; unreplayable {}, incomplete {}; \
             culled {}; counts {} worst rel {:.3e}",
            sm.paths,
            sm.worst,
            sm.unreplayable,
            sm.incomplete,
            sm.culled,
            sm.counts,
            sm.worst_count
        );
    }
    out
}

/// Every path's weights sum to 1 within TOL, except at most `over_per_mille` ‰ of them (which
/// stay within 10·TOL); stored counts equal connection-time counts within TOL.
fn assert_ok(name: &str, out: &[Summary; 3], min_paths: usize, over_per_mille: usize) {
    for (integ, sm) in ["bdpt", "lvcbpt", "bslc"].iter().zip(out) {
        assert!(sm.paths >= min_paths, "{name} {integ}: {sm:?}");
        assert!(
            sm.over * 1000 <= over_per_mille * sm.paths,
            "{name} {integ}: {sm:?}"
        );
        assert!(sm.worst < 10.0 * TOL, "{name} {integ}: {sm:?}");
        assert!(sm.worst_count < TOL, "{name} {integ}: {sm:?}");
        // Replay and evaluation failures must be rare.
        assert!(
            (sm.unreplayable + sm.incomplete) * 4 <= sm.paths,
            "{name} {integ}: {sm:?}"
        );
    }
}

#[test]
fn sdg_alpha_1e4() {
    let s = common::scene(
        "sdg-mirror-caustic/scene.xml",
        &[("mirror_alpha", "0.0001")],
        48,
        36,
    );
    let out = check_scene("sdg 1e-4", &s.scene, 8000, 8);
    assert_ok("sdg 1e-4", &out, 1000, 0);
    assert!(out[2].culled > 200, "{:?}", out[2]);
}

#[test]
fn sdg_alpha_1e3() {
    let s = common::scene(
        "sdg-mirror-caustic/scene.xml",
        &[("mirror_alpha", "0.001")],
        48,
        36,
    );
    let out = check_scene("sdg 1e-3", &s.scene, 8000, 8);
    assert_ok("sdg 1e-3", &out, 1000, 0);
    assert!(out[2].culled > 200, "{:?}", out[2]);
}

#[test]
fn cbox() {
    let s = common::scene("mitsuba3-cbox/cbox.xml", &[], 48, 36);
    let out = check_scene("cbox", &s.scene, 1000, 8);
    assert_ok("cbox", &out, 1000, 2);
}

#[test]
fn veach_mis() {
    let s = common::scene("mitsuba3-veach-mis/scene.xml", &[], 48, 36);
    let out = check_scene("veach-mis", &s.scene, 6000, 8);
    assert_ok("veach-mis", &out, 1000, 1);
}
