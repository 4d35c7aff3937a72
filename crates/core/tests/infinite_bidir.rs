//! Light subpaths from infinite emitters (docs/algorithm.md §c, "Infinite emitters"): every
//! bidirectional integrator (`bdpt`, `lvcbpt`, `bslc`) against `path` on
//! scenes/test/sun_mirror — the glass-ball caustic under an importance-sampled envmap sun, seen
//! only in a GGX near-mirror (α = 1e-3); the same under a constant sky; and a directional sun
//! over a rough metal ball seen in a rougher mirror (α = 0.05; a delta sun through smooth glass,
//! or glinting off a near-mirror, makes caustics that `path` cannot render).
//!
//! Why: before, infinite emitters started no light subpaths and their paths were weighted by NEE
//! and the emitter hit alone. Now their light subpaths start on the disk of the scene's bounding
//! sphere and every technique takes part, with solid-angle densities at x_0 and p_pos·|cos| at
//! x_1. A wrong density or count shows up here as a biased image mean; the share of the
//! connections (exactly zero before: infinite emitters are the only emitters here) shows that
//! the new techniques actually carry part of the image.
//!
//! Checks per integrator: per-pixel two-sided Z-test (Šidák α = 0.01) passing for ≥ 99 % of the
//! pixel channels and the image means within 1 % + 3 standard errors of their difference
//! (`common::assert_means_agree`; pixels are independent with the box filter); the light-tracing
//! connections' share above 0.02 % (exactly 0 before); for `bslc` under the suns, culling
//! accepted vertices.
//!
//! The per-pixel test is where `path` is weakest: under the envmap sun about 1 % of the values
//! (the mirror's top rows) differ by ~1e-4 absolute at |z| 4-6 from all three bidirectional
//! integrators alike, which find light there that `path` almost never samples (the α = 1e-3
//! GGX tail of the mirror toward the sunlit floor, reached by light tracing and connections);
//! `path`'s variance estimate there is too small. Those pixels agree at depth 2, and the
//! unweighted NEE, hit and light-tracing techniques each agree with `path` at α = 0.3.
//!
//! Also: under a directional sun through the smooth glass ball (a caustic `path` cannot render)
//! `bslc`'s culling technique alone matches the regular connections of its class; the same seed
//! gives bit-identical images on one and two threads.
//!
//! Default tier: 5 tests, the four comparisons about 10-20 s each on 2 busy cores (dev
//! profile), the determinism check under a second.

use bslc_core::integrator::factory::{create_integrator, IntegratorOverrides};
use bslc_core::integrator::Budget;

#[allow(dead_code)]
mod common;

const SCENE: &str = "test/sun_mirror/scene.xml";
const MAX_DEPTH: i64 = 8;
const W: u32 = 24;
const H: u32 = 18;

/// (image, variance of the mean).
type Image = (Vec<f32>, Vec<f32>);

/// Renders with `integrator`: the image and the statistics lines.
fn render(
    s: &bslc_core::LoadedScene,
    integrator: &str,
    spp: u32,
    seed: u64,
) -> (Image, Vec<(String, String)>) {
    let overrides = IntegratorOverrides {
        type_name: Some(integrator.into()),
        max_depth: Some(MAX_DEPTH),
        ..Default::default()
    };
    let (mut integ, _) = match create_integrator(&s.desc, None, &overrides) {
        Ok(x) => x,
        Err(e) => panic!("{integrator}: {}", e.message),
    };
    let out = integ.render(&s.scene, Budget::Samples(spp), seed, |_| {});
    (
        (out.film.image(), out.film.variance_of_mean()),
        out.statistics,
    )
}

/// The number at the start of the statistics line `key` (a share "12.34 %" or a count).
fn stat(lines: &[(String, String)], key: &str) -> f64 {
    let Some((_, v)) = lines.iter().find(|(k, _)| k == key) else {
        panic!("no statistics line '{key}' in {lines:?}");
    };
    match v.split_whitespace().next().map(str::parse::<f64>) {
        Some(Ok(x)) => x,
        _ => panic!("statistics line '{key}' = '{v}' is not a number"),
    }
}

/// `path` at `path_spp` against each bidirectional integrator at `spp`; `culling`: `bslc` must
/// accept vertices (where the caustic puts light vertices of index ≥ 2 in the mirror's lobe).
fn check(params: &[(&str, &str)], path_spp: u32, spp: u32, culling: bool) {
    let s = common::scene(SCENE, params, W, H);
    let (reference, _) = render(&s, "path", path_spp, 1);
    for integrator in ["bdpt", "lvcbpt", "bslc"] {
        let (img, st) = render(&s, integrator, spp, 2);
        let name = format!("{params:?} {integrator} ({spp} spp) vs path ({path_spp} spp)");
        common::assert_means_agree(&name, &img, &reference);
        let conn = stat(&st, "share connection (s>=2,t>=2)");
        let lt = stat(&st, "share light tracing (t=1)");
        eprintln!("{name}: shares: connections {conn} %, light tracing {lt} %");
        // Exactly 0 before infinite emitters started light subpaths (the only emitters here).
        assert!(
            conn > 0.02,
            "{name}: connection share {conn} % (no light subpaths?)"
        );
        if integrator == "bslc" && culling {
            let acc = stat(&st, "culling: accepted vertices per glossy vertex");
            eprintln!("{name}: culling accepted {acc} per glossy vertex");
            assert!(acc > 0.0, "{name}: culling accepted nothing");
        }
    }
}

#[test]
fn envmap_sun_glass_caustic_in_near_mirror() {
    check(&[("sky", "sun_envmap")], 4096, 1024, true);
}

#[test]
fn constant_sky_glass_ball_in_near_mirror() {
    check(&[("sky", "constant")], 2048, 512, false);
}

/// The mirror is rougher here (α = 0.05): the sun's glint off a near-mirror onto the floor
/// (sun → mirror → floor → mirror → camera) is a caustic of a delta light through a
/// near-delta lobe, which `path` samples only by BSDF-sampling the floor into the mirror's
/// ~1e-3 rad reflection of the sun: at α = 1e-3 its estimate misses it and its variance
/// estimate with it (the bidirectional integrators, which sample it by light subpaths, failed
/// the per-pixel test against it on exactly those pixels at 4096 spp, |z| up to 19).
#[test]
fn directional_sun_metal_ball_in_mirror() {
    check(
        &[
            ("sky", "directional"),
            ("ball", "MetalBSDF"),
            ("mirror_alpha", "0.05"),
        ],
        2048,
        512,
        true,
    );
}

/// The caustic `path` cannot render, a directional sun through the smooth glass ball (env-S-S-D
/// with a delta direction: only light subpaths reach it), seen in the mirror: `bslc`'s culling
/// technique alone (weight 1, contrib/(N_L·P)) against the regular cache connections of the
/// same (z, y) class (weight 1), two independent estimators of the same image
/// (docs/algorithm.md §d.9), as `bslc_integrator.rs` checks it under an area light. The mirror is
/// at α = 0.15 (= alpha_max, still eligible) so that the regular estimator's tail allows a
/// per-pixel test (at α = 0.1 and C = 0.75·R², 98.1 % of the values passed, means within 0.5 %),
/// C = 0.15·R² makes culling accept about 3 vertices per glossy eye vertex. (At α = 1e-3 `bdpt` and `lvcbpt` all
/// but miss this caustic at 4096 spp — 0.03-0.09 against `bslc`'s ~3 in its pixels — with a
/// variance estimate far too small for any comparison: the problem culling addresses.)
#[test]
fn directional_sun_glass_caustic_cull_only_matches_its_class() {
    use bslc_core::integrator::bdpt::bslc::{BslcOptions, CullC, CullHook};
    use bslc_core::integrator::bdpt::lvc::Techniques;
    use bslc_core::integrator::bdpt::{BdptSettings, BslcIntegrator, LvcBptIntegrator};
    let s = common::scene(
        SCENE,
        &[("sky", "directional"), ("mirror_alpha", "0.15")],
        W,
        H,
    );
    let bslc = |techniques| {
        let set = BdptSettings {
            max_depth: MAX_DEPTH as i32,
            ..Default::default()
        };
        let opts = BslcOptions {
            c: CullC::Relative(0.15),
            ..Default::default()
        };
        let mut b = BslcIntegrator::new(LvcBptIntegrator::new(set, 0, 0, CullHook::new(opts)));
        b.inner.techniques = techniques;
        b
    };
    let mut regular = bslc(Techniques::RegularInExtraClass);
    let reference = common::run(&s, &mut regular, 2048, 11);
    let mut cull = bslc(Techniques::ExtraOnly);
    let img = common::run(&s, &mut cull, 512, 12);
    let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
    let t = cull.cull_totals();
    eprintln!(
        "class mean {:.4e} (regular) vs {:.4e} (culling); accepted per glossy vertex {:.3}",
        mean(&reference.0),
        mean(&img.0),
        t.cull.accepted as f64 / t.traversals.max(1) as f64
    );
    assert!(mean(&reference.0) > 1e-3, "empty class");
    common::assert_means_agree(
        "directional caustic: cull only vs its class",
        &img,
        &reference,
    );
}

/// Determinism with infinite-emitter light subpaths: the same seed gives the same image bits on
/// one and two threads (the light subpaths' samplers are keyed by pass and path index).
#[test]
fn bit_identical_on_one_and_two_threads_under_envmap() {
    use bslc_core::integrator::bdpt::{
        BdptIntegrator, BdptSettings, BslcIntegrator, BslcOptions, CullHook, LvcBptIntegrator,
        NoExtra,
    };
    let s = common::scene(SCENE, &[("sky", "sun_envmap")], W, H);
    let set = BdptSettings {
        max_depth: MAX_DEPTH as i32,
        ..Default::default()
    };
    let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<u32>>();
    let bdpt = |t| common::render_on_threads(&s, &mut BdptIntegrator::new(set.clone()), t);
    assert_eq!(bits(bdpt(1)), bits(bdpt(2)), "bdpt");
    let lvc = |t| {
        let mut i = LvcBptIntegrator::new(set.clone(), 0, 0, NoExtra);
        common::render_on_threads(&s, &mut i, t)
    };
    assert_eq!(bits(lvc(1)), bits(lvc(2)), "lvcbpt");
    let bslc = |t| {
        let hook = CullHook::new(BslcOptions::default());
        let mut i = BslcIntegrator::new(LvcBptIntegrator::new(set.clone(), 0, 0, hook));
        common::render_on_threads(&s, &mut i, t)
    };
    assert_eq!(bits(bslc(1)), bits(bslc(2)), "bslc");
}
