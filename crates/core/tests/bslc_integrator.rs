//! Whole-renderer tests of `bslc` (LVC-BPT + backward stochastic light culling): agreement with
//! `lvcbpt` by per-pixel two-sample Z-tests (Šidák α = 0.01, ≥ 99 % of pixel channels, image
//! means within 1 %) on sdg-mirror-caustic at α = 0.01, where culling is active; bit-identity with
//! `lvcbpt` on a diffuse-only scene (no eligible vertex ⇒ same random streams, same weights);
//! culled vs unculled traversal bit-identical (same accepted sets); 1 vs 2 threads bit-identical.

use bslc_core::integrator::bdpt::bslc::{BslcOptions, CullC, CullHook};
use bslc_core::integrator::bdpt::{BdptSettings, BslcIntegrator, LvcBptIntegrator, NoExtra};
use bslc_core::integrator::Integrator;
use bslc_core::BuildOptions;
use bslc_cull::RandomVariant;
use bslc_testkit::ztest::compare;

const CBOX: &str = "mitsuba3-cbox/cbox.xml";
const SDG: &str = "sdg-mirror-caustic/scene.xml";

mod common;
use common::{assert_means_agree, render_on_threads, run, scene};

fn settings(max_depth: i32) -> BdptSettings {
    BdptSettings {
        max_depth,
        ..Default::default()
    }
}

fn lvc(max_depth: i32) -> LvcBptIntegrator<NoExtra> {
    LvcBptIntegrator::new(settings(max_depth), 0, 0, NoExtra)
}

fn bslc(max_depth: i32, opts: BslcOptions) -> BslcIntegrator {
    BslcIntegrator::new(LvcBptIntegrator::new(
        settings(max_depth),
        0,
        0,
        CullHook::new(opts),
    ))
}

/// (image, variance of the mean) of a render.
type Render = (Vec<f32>, Vec<f32>);

/// `lvcbpt` (`spp_ref` spp, seed 1) and `bslc` with `opts` but C = 1 (1024 spp, seed 2) on `s`:
/// (lvcbpt image, bslc image, bslc's culling totals).
fn lvcbpt_and_bslc(
    s: &bslc_core::LoadedScene,
    spp_ref: u32,
    opts: BslcOptions,
) -> (
    Render,
    Render,
    bslc_core::integrator::bdpt::bslc::CullTotals,
) {
    let reference = run(s, &mut lvc(8), spp_ref, 1);
    let mut b = bslc(
        8,
        BslcOptions {
            c: CullC::Absolute(1.0),
            ..opts
        },
    );
    let img = run(s, &mut b, 1024, 2);
    (reference, img, b.cull_totals())
}

fn assert_agree(name: &str, a: &(Vec<f32>, Vec<f32>), b: &(Vec<f32>, Vec<f32>)) {
    let rep = compare(&a.0, &a.1, &b.0, Some(&b.1), 0.01);
    eprintln!("{name}: {}", rep.summary());
    assert!(rep.ok(0.99, 0.01), "{name}: {}", rep.summary());
}

fn bit_equal(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// `bslc` estimates the same image as `lvcbpt` where culling is active (α = 0.01 ≤ α_max), and
/// culling actually accepted connections.
#[test]
fn bslc_matches_lvcbpt_sdg_mirror_caustic() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    // C = 1: about half an accepted vertex per glossy eye vertex at this N_L (432), so the
    // culling technique carries a large share of the caustic.
    let (reference, img, t) = lvcbpt_and_bslc(&s, 2048, BslcOptions::default());
    eprintln!(
        "sdg bslc: traversals {}, accepted {}, nodes {}",
        t.traversals, t.cull.accepted, t.cull.nodes_visited
    );
    assert!(
        t.traversals > 0 && t.cull.accepted > 0,
        "culling inactive: {t:?}"
    );
    assert_agree("sdg bslc vs lvcbpt", &img, &reference);
    // Power heuristic: the combined count c_s is powered as one technique and split by shares.
    let mut bp = BslcIntegrator::new(LvcBptIntegrator::new(
        BdptSettings {
            max_depth: 8,
            heuristic: bslc_core::integrator::bdpt::mis::Heuristic::Power,
            ..Default::default()
        },
        0,
        0,
        CullHook::new(BslcOptions {
            c: CullC::Absolute(1.0),
            ..Default::default()
        }),
    ));
    let imgp = run(&s, &mut bp, 1024, 3);
    assert!(bp.cull_totals().cull.accepted > 0);
    assert_agree("sdg bslc power vs lvcbpt", &imgp, &reference);
}

/// "Culling technique only" (docs/algorithm.md §d.9): the culling connections alone with weight 1
/// (contrib/(N_L·P)) and the regular cache connections restricted to the (z, y) pairs culling can
/// select (n_cull > 0), weight 1, are two independent estimators of the same image — every glossy
/// eye vertex's unweighted connections to V_B — so they must agree within confidence intervals.
/// α = 0.1 keeps the regular estimator's tail light enough for a per-pixel Z-test; C = 16 makes
/// culling accept ≈ 1 vertex per glossy eye vertex. Also checks the shadow-ray statistics.
#[test]
fn cull_only_matches_regular_connections_in_its_class() {
    let s = scene(SDG, &[("mirror_alpha", "0.1")], 24, 18);
    cull_only_vs_regular_in_class(&s, 2048, 512);
}

/// Behind the frosted pane (α = 0.1): the culling technique over transmission lobes
/// (docs/algorithm.md §b.9) alone, weight 1, against the exact sum of its class given the pass
/// (`regular_cull_class_all`, every cached vertex connected), paired: the same seed gives the same
/// light and eye paths, so the two differ only by the roulette, whose expectation is that sum.
#[test]
fn cull_only_matches_its_class_sum_through_frosted_glass() {
    let s = scene(FROSTED, &[("pane_alpha", "0.1")], 24, 18);
    cull_only_vs_class_sum_paired(&s);
}

/// The same paired test on the brushed mirror (anisotropic lobes, docs/algorithm.md §b.8).
#[test]
fn cull_only_matches_its_class_sum_on_the_brushed_mirror() {
    let s = scene(SDG_BRUSHED, &[], 24, 18);
    cull_only_vs_class_sum_paired(&s);
}

/// `cull_only` against `regular_cull_class_all` (C = 16), same seed: per-pixel Z-tests with
/// independent-sample variances (which overstate the paired difference's: conservative) and
/// means within 1 % (the pairing removes the light paths' heavy tail, which makes an unpaired
/// comparison of these caustics swing by several %).
fn cull_only_vs_class_sum_paired(s: &bslc_core::LoadedScene) {
    use bslc_core::integrator::bdpt::lvc::Techniques;
    let opts = BslcOptions {
        c: CullC::Absolute(16.0),
        ..Default::default()
    };
    let mut all = bslc(8, opts);
    all.inner.techniques = Techniques::RegularInExtraClassAll;
    let reference = run(s, &mut all, SPP_PAIRED, 12);
    let mut cull = bslc(8, opts);
    cull.inner.techniques = Techniques::ExtraOnly;
    let img = run(s, &mut cull, SPP_PAIRED, 12);
    assert!(cull.cull_totals().cull.accepted > 1000);
    let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
    assert!(mean(&reference.0) > 1e-3, "empty class");
    assert_agree("cull only vs its class sum (paired)", &img, &reference);
}

/// Samples per pixel of the paired tests.
const SPP_PAIRED: u32 = 256;

/// `cull_only` (C = 16) against `regular_cull_class` on `s` (spp of each), with the shadow-ray
/// statistics.
fn cull_only_vs_regular_in_class(s: &bslc_core::LoadedScene, spp_regular: u32, spp_cull: u32) {
    use bslc_core::integrator::bdpt::lvc::Techniques;
    let opts = BslcOptions {
        c: CullC::Absolute(16.0),
        ..Default::default()
    };
    let mut regular = bslc(8, opts);
    regular.inner.techniques = Techniques::RegularInExtraClass;
    let reference = run(s, &mut regular, spp_regular, 11);
    let mut cull = bslc(8, opts);
    cull.inner.techniques = Techniques::ExtraOnly;
    let img = run(s, &mut cull, spp_cull, 12);
    let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
    // The class is a real part of the image, not empty.
    assert!(
        mean(&reference.0) > 1e-3,
        "empty class: {}",
        mean(&reference.0)
    );
    assert_eq!(
        regular.cull_totals().cull.accepted,
        0,
        "regular mode ran culling"
    );
    assert_agree("cull only vs regular in its class", &img, &reference);
    // Statistics: every selection is connected at most once; occluded ones trace a ray and
    // connect nothing (the caustic sphere occludes part of the floor).
    let st = cull.inner.stats.snapshot();
    let t = cull.cull_totals();
    eprintln!(
        "accepted {}, selected {}, shadow rays {}, connected {}",
        t.cull.accepted, st.extra_selected, st.extra_shadow_rays, st.extra_connected
    );
    assert!(st.extra_selected <= t.cull.accepted && st.extra_selected > 0);
    assert!(st.extra_shadow_rays <= st.extra_selected);
    assert!(st.extra_connected < st.extra_shadow_rays && st.extra_connected > 0);
}

/// A pass whose culling BVH cannot be built (forced here by `fail_build_on`, the path every build
/// failure takes) drops the culling technique from its MIS counts too: with every pass failing the
/// image is `lvcbpt`'s bit for bit (no culling term anywhere, including the light pass's stored
/// partials and t = 1 splats), while the same renderer with its BVH differs.
#[test]
fn failed_culling_builds_render_as_lvcbpt() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    let opts = BslcOptions {
        c: CullC::Absolute(1.0),
        ..Default::default()
    };
    let reference = run(&s, &mut lvc(8), 16, 3).0;
    let mut failing = bslc(8, opts);
    failing.fail_build_on = Some(|_| true);
    let img = run(&s, &mut failing, 16, 3).0;
    assert_eq!(failing.build_failures(), 16, "every pass must fail");
    assert_eq!(failing.cull_totals().traversals, 0);
    assert!(reference.iter().any(|&v| v > 0.0));
    assert!(
        bit_equal(&img, &reference),
        "failed culling passes differ from lvcbpt"
    );
    let stats = failing.statistics();
    let line = stats
        .iter()
        .find(|(k, _)| k.starts_with("culling: passes without culling"));
    match line {
        Some((_, v)) => assert!(v.starts_with("16 of 16") && v.contains("forced"), "{v}"),
        None => panic!("no failure line in {stats:?}"),
    }
    let mut working = bslc(8, opts);
    let with_culling = run(&s, &mut working, 16, 3).0;
    assert_eq!(working.build_failures(), 0);
    assert!(working.cull_totals().cull.accepted > 0);
    assert!(!bit_equal(&with_culling, &reference));
}

/// A failed pass between working ones (pass 1 of 3): the film is the sum of its passes, so the
/// failed pass, recovered as 3·mixed₃ − bslc₁ − (3·bslc₃ − 2·bslc₂), must equal `lvcbpt`'s
/// pass 1, 2·lvc₂ − lvc₁ (up to f32 rounding of the images), and passes 0 and 2 keep culling (the
/// hook is re-enabled after the failure).
#[test]
fn failed_pass_between_working_passes_is_an_lvcbpt_pass() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    let opts = BslcOptions {
        c: CullC::Absolute(1.0),
        ..Default::default()
    };
    let seed = 4;
    let bslc_img = |spp: u32| run(&s, &mut bslc(8, opts), spp, seed).0;
    let lvc_img = |spp: u32| run(&s, &mut lvc(8), spp, seed).0;
    let (b1, b2, b3) = (bslc_img(1), bslc_img(2), bslc_img(3));
    let (l1, l2) = (lvc_img(1), lvc_img(2));
    let mut mixed = bslc(8, opts);
    mixed.fail_build_on = Some(|pass| pass == 1);
    let m3 = run(&s, &mut mixed, 3, seed).0;
    assert_eq!(mixed.build_failures(), 1);
    assert!(mixed.cull_totals().cull.accepted > 0);
    let mut worst = 0.0f64;
    let mut differs_from_bslc = false;
    for i in 0..m3.len() {
        let f = |v: &[f32]| v[i] as f64;
        let failed_pass = 3.0 * f(&m3) - f(&b1) - (3.0 * f(&b3) - 2.0 * f(&b2));
        let lvc_pass = 2.0 * f(&l2) - f(&l1);
        let bslc_pass = 2.0 * f(&b2) - f(&b1);
        // Rounding of the f32 images: a few ulps of the largest term.
        let scale = [3.0 * f(&m3), f(&b1), 3.0 * f(&b3), 2.0 * f(&l2)]
            .iter()
            .fold(1e-30f64, |a, &b| a.max(b.abs()));
        let err = (failed_pass - lvc_pass).abs() / scale;
        worst = worst.max(err);
        differs_from_bslc |= (bslc_pass - lvc_pass).abs() / scale > 1e-3;
        assert!(
            err < 1e-5,
            "value {i}: failed pass {failed_pass} vs lvcbpt pass {lvc_pass}"
        );
    }
    eprintln!("worst relative deviation {worst:e}");
    assert!(differs_from_bslc, "culling does not change pass 1");
}

/// Diffuse-only scene: no culling-eligible vertex, so `bslc` must reproduce `lvcbpt` bit for bit
/// (the culling consumes none of the eye sampler's numbers and adds no count).
#[test]
fn bslc_equals_lvcbpt_on_diffuse_scene() {
    let s = scene(CBOX, &[], 24, 24);
    let a = run(&s, &mut lvc(6), 8, 7).0;
    let mut b = bslc(6, BslcOptions::default());
    let img = run(&s, &mut b, 8, 7).0;
    assert!(a.iter().any(|&v| v > 0.0));
    assert_eq!(b.cull_totals().traversals, 0);
    assert!(bit_equal(&a, &img), "bslc differs from lvcbpt on cbox");
}

/// Culled traversal vs visiting every node: identical accepted sets, so identical images, for
/// every random-number variant.
#[test]
fn culled_equals_unculled() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    for rng in [
        RandomVariant::SemiStratified,
        RandomVariant::NonStratifiedF32,
        RandomVariant::NonStratifiedF64,
        RandomVariant::Precomputed,
    ] {
        let opts = BslcOptions {
            rng,
            c: CullC::Absolute(1.0),
            ..Default::default()
        };
        let mut on = bslc(8, opts);
        let a = run(&s, &mut on, 4, 3).0;
        let mut off = bslc(
            8,
            BslcOptions {
                culling: false,
                ..opts
            },
        );
        let b = run(&s, &mut off, 4, 3).0;
        let (ta, tb) = (on.cull_totals(), off.cull_totals());
        assert!(ta.cull.accepted > 0, "{rng:?}: nothing accepted");
        assert_eq!(ta.cull.accepted, tb.cull.accepted, "{rng:?}");
        assert!(
            ta.cull.nodes_visited < tb.cull.nodes_visited,
            "{rng:?}: culling visited {} ≥ {} nodes",
            ta.cull.nodes_visited,
            tb.cull.nodes_visited
        );
        assert!(bit_equal(&a, &b), "{rng:?}: culled image differs");
    }
}

#[test]
fn bslc_bit_identical_on_one_and_two_threads() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 40, 24);
    // C = 1: culling accepts vertices at this small N_L (the default 2⁻⁸ hardly would).
    let opts = BslcOptions {
        c: CullC::Absolute(1.0),
        ..Default::default()
    };
    let mut i1 = bslc(8, opts);
    let a = render_on_threads(&s, &mut i1, 1);
    let mut i2 = bslc(8, opts);
    let b = render_on_threads(&s, &mut i2, 2);
    assert!(i1.cull_totals().cull.accepted > 0);
    assert!(a.iter().any(|&v| v > 0.0));
    assert!(bit_equal(&a, &b), "bslc differs between 1 and 2 threads");
}

/// Loads sdg-mirror-caustic with its `<integrator>` element replaced by `bslc` with `props`.
fn bslc_from_xml(
    props: &str,
) -> Result<(bslc_core::integrator::factory::AnyIntegrator, usize), String> {
    use bslc_core::integrator::factory::{create_integrator, IntegratorOverrides};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(SDG);
    let text = std::fs::read_to_string(&path).map_err(|e| e.to_string())?;
    let text = text.replace(
        r#"<integrator type="$integrator">"#,
        &format!(r#"<integrator type="bslc">{props}"#),
    );
    let (desc, diags) = bslc_scene::load_str(&text, &path, &[]).map_err(|e| format!("{e:?}"))?;
    let opts = BuildOptions {
        strict: false,
        resolution: Some((8, 6)),
    };
    let loaded = bslc_core::build::build_desc(desc, diags, &opts).map_err(|e| e.message)?;
    let (integ, warnings) = create_integrator(
        &loaded.desc,
        loaded.integrator,
        &IntegratorOverrides::default(),
    )
    .map_err(|d| d.message.clone())?;
    Ok((integ, warnings.len()))
}

/// The XML options reach the integrator (all read: no unused-property warnings); bad values are
/// errors.
#[test]
fn bslc_options_from_xml() {
    use bslc_core::integrator::factory::AnyIntegrator;
    let r = bslc_from_xml(
        r#"<float name="c" value="0.5"/><float name="alpha_max" value="0.2"/>
           <string name="rng" value="f64"/><boolean name="culling" value="false"/>
           <string name="technique" value="cull_only"/>
           <boolean name="anisotropic" value="false"/>
           <float name="light_alpha_min" value="0"/>"#,
    );
    match r {
        Ok((AnyIntegrator::Bslc(b), warnings)) => {
            let o = b.inner.hook.opts;
            assert_eq!(warnings, 0);
            assert!(!o.anisotropic && BslcOptions::default().anisotropic);
            assert_eq!(o.light_alpha_min, 0.0);
            assert_eq!(o.c, CullC::Absolute(0.5));
            assert_eq!(o.alpha_max, 0.2);
            assert_eq!(o.rng, RandomVariant::NonStratifiedF64);
            assert!(!o.culling);
            assert_eq!(
                b.inner.techniques,
                bslc_core::integrator::bdpt::lvc::Techniques::ExtraOnly
            );
            assert_eq!(b.inner.set.max_depth, 12);
        }
        Ok(_) => panic!("not a bslc integrator"),
        Err(e) => panic!("{e}"),
    }
    match bslc_from_xml(r#"<float name="c_rel" value="0.25"/>"#) {
        Ok((AnyIntegrator::Bslc(b), warnings)) => {
            assert_eq!(warnings, 0);
            assert_eq!(b.inner.hook.opts.c, CullC::Relative(0.25));
        }
        _ => panic!("c_rel"),
    }
    match bslc_from_xml("") {
        Ok((AnyIntegrator::Bslc(b), _)) => {
            let o = b.inner.hook.opts;
            assert_eq!(
                o.c,
                CullC::Relative(bslc_core::integrator::bdpt::bslc::DEFAULT_C_REL)
            );
            assert_eq!(o.rng, RandomVariant::SemiStratified);
            assert!(o.culling);
            assert_eq!(
                o.light_alpha_min,
                bslc_core::integrator::bdpt::bslc::DEFAULT_LIGHT_ALPHA_MIN
            );
        }
        _ => panic!("defaults"),
    }
    for bad in [
        r#"<string name="rng" value="pcg"/>"#,
        r#"<float name="c" value="-1"/>"#,
        r#"<float name="c_rel" value="0"/>"#,
        r#"<float name="c_rel" value="inf"/>"#,
        r#"<float name="c" value="1"/><float name="c_rel" value="1"/>"#,
        r#"<float name="alpha_max" value="0"/>"#,
        r#"<float name="light_alpha_min" value="-0.1"/>"#,
        r#"<float name="light_alpha_min" value="1.5"/>"#,
        r#"<string name="technique" value="cull"/>"#,
    ] {
        assert!(bslc_from_xml(bad).is_err(), "{bad} accepted");
    }
}

/// Culling statistics and image of one `bslc` render: (glossy eye vertices, nodes visited and
/// accepted vertices per glossy vertex, the absolute C used, (image, variance of the mean)).
fn cull_run(
    s: &bslc_core::LoadedScene,
    c: CullC,
    spp: u32,
) -> (u64, f64, f64, f32, (Vec<f32>, Vec<f32>)) {
    let mut b = bslc(
        8,
        BslcOptions {
            c,
            ..Default::default()
        },
    );
    let img = run(s, &mut b, spp, 3);
    let t = b.cull_totals();
    let per = |x: u64| x as f64 / t.traversals.max(1) as f64;
    (
        t.traversals,
        per(t.cull.nodes_visited),
        per(t.cull.accepted),
        b.inner.hook.c_abs(),
        img,
    )
}

/// Scale-free C (docs/culling.md, "Scale-free C"): sdg-mirror-caustic modelled in millimetres
/// (scenes/test/sdg_scaled, every length ×1000, same radiance) renders with the default relative
/// C the same culling statistics and image mean as in metres, and the default reproduces the
/// tuned absolute C = 2⁻⁸ on sdg exactly. The same seed gives the same random streams, so the two renders
/// differ only by float rounding of the scaled geometry: the statistics are asserted within
/// 0.5 % (observed: identical traversal counts, per-vertex statistics within 0.11 %, every pixel
/// within 1e-4 relative) and the means
/// within 3 standard errors of their difference (treating the renders as independent, which
/// only loosens the bound). Control: with the absolute C the accepted count changes by > 10×.
#[test]
fn bslc_scale_free_c_sdg_x1000() {
    let params = [("mirror_alpha", "0.01")];
    let m = scene(SDG, &params, 24, 18);
    let mm = scene("test/sdg_scaled/scene_x1000.xml", &params, 24, 18);
    let r_ratio = mm.scene.bounds_radius / m.scene.bounds_radius;
    assert!((r_ratio / 1000.0 - 1.0).abs() < 1e-5, "R ratio {r_ratio}");
    // The default, and 64 times more culling (P below 1 on more of the lobe).
    let default = BslcOptions::default().c;
    let CullC::Relative(c_rel) = default else {
        panic!("the default C is not relative: {default}");
    };
    let mut acc_default = 0.0;
    for rel in [default, CullC::Relative(64.0 * c_rel)] {
        let (n_m, nodes_m, acc_m, c_m, img_m) = cull_run(&m, rel, 32);
        let (n_mm, nodes_mm, acc_mm, c_mm, img_mm) = cull_run(&mm, rel, 32);
        eprintln!(
            "{rel}: m: R² {} C {c_m} traversals {n_m} nodes {nodes_m:.4} accepted {acc_m:.5}",
            m.scene.bounds_radius * m.scene.bounds_radius
        );
        eprintln!("{rel}: mm: C {c_mm} traversals {n_mm} nodes {nodes_mm:.4} accepted {acc_mm:.5}");
        if rel == default {
            // The default is the tuned C on sdg.
            let tuned = bslc_core::integrator::bdpt::bslc::DEFAULT_C;
            assert_eq!(c_m, tuned, "C on sdg");
            acc_default = acc_m;
        }
        assert!(
            acc_m * n_m as f64 > 50.0,
            "culling inactive: {acc_m} accepted per glossy vertex"
        );
        let close = |a: f64, b: f64| (a / b - 1.0).abs() <= 5e-3;
        assert!(close(n_m as f64, n_mm as f64), "traversals {n_m} vs {n_mm}");
        assert!(close(nodes_m, nodes_mm), "nodes {nodes_m} vs {nodes_mm}");
        assert!(close(acc_m, acc_mm), "accepted {acc_m} vs {acc_mm}");
        let sum = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>();
        let (mean_m, mean_mm) = (sum(&img_m.0), sum(&img_mm.0));
        let se = (sum(&img_m.1) + sum(&img_mm.1)).sqrt();
        let max_pixel = img_m
            .0
            .iter()
            .zip(&img_mm.0)
            .map(|(a, b)| ((a - b).abs() / a.abs().max(1e-3)) as f64)
            .fold(0.0, f64::max);
        eprintln!(
            "{rel}: image sums {mean_m} vs {mean_mm}, s.e. of the difference {se}, largest \
             pixel difference {max_pixel:.2e} (relative)"
        );
        assert!(
            (mean_m - mean_mm).abs() <= 3.0 * se,
            "means {mean_m} vs {mean_mm} (s.e. {se})"
        );
    }
    // Control: the absolute C of the metre scene is 10⁶ times too small in millimetres.
    let c_m = default.resolve(m.scene.bounds_radius);
    let (_, _, acc_abs, _, _) = cull_run(&mm, CullC::Absolute(c_m), 16);
    eprintln!("mm with absolute C {c_m}: accepted {acc_abs:.5}");
    assert!(
        acc_abs * 10.0 < acc_default,
        "absolute C not scale-dependent? {acc_abs} vs {acc_default}"
    );
}

/// Brushed-mirror variant of sdg-mirror-caustic (α_u = 1e-4 horizontal, α_v = 1e-2 vertical).
const SDG_BRUSHED: &str = "sdg-mirror-caustic/scene_brushed.xml";
/// The glass-ball caustic behind a frosted pane (roughdielectric α = 1e-3).
const FROSTED: &str = "test/frosted_pane/scene.xml";

/// The eye vertex where the ray from `o` toward `target` first meets a surface of `s`, seen
/// from `o` (camera ray, index 1), after `skip` delta interfaces passed straight through.
fn eye_vertex_at(
    s: &bslc_core::LoadedScene,
    o: bslc_math::Vec3,
    target: bslc_math::Vec3,
    skip: usize,
) -> bslc_core::integrator::bdpt::vertex::Vertex {
    use bslc_core::integrator::bdpt::vertex::{Vertex, VertexKind};
    use bslc_math::Rgb;
    let d = (target - o).normalize();
    let mut org = o;
    let mut its = None;
    for _ in 0..=skip {
        let hit = s
            .scene
            .intersect(&bslc_accel::Ray::new(org, d, f32::INFINITY))
            .expect("the ray hits the scene");
        org = hit.spawn_point(d);
        its = Some(hit);
    }
    let its = its.unwrap();
    Vertex {
        its,
        wo: -d,
        beta: Rgb::ONE,
        fwd: 1.0,
        rev: 1.0,
        fwd_prev: 1.0,
        g_prev: 1.0,
        prev_dist: 1.0,
        prev_p: o,
        extra: 0.0,
        partial: 0.0,
        nee_ratio: 0.0,
        light: 0,
        index: 1,
        flags: 0,
        kind: VertexKind::Surface,
    }
}

/// For directions sampled from z's BSDF (of the lobe's side: reflection or transmission), the
/// range of q/(f·|cos θ_i|) and the number of samples for which `other`'s q is below 1 % of
/// f·|cos θ_i|.
fn lobe_over_bsdf(
    s: &bslc_core::LoadedScene,
    z: &bslc_core::integrator::bdpt::vertex::Vertex,
    lobe: &bslc_cull::EyeLobe,
    other: Option<&bslc_cull::EyeLobe>,
) -> (f64, f64, usize, usize) {
    use bslc_bsdf::TransportMode;
    let bsdf = z.bsdf(&s.scene);
    let mut rng = bslc_math::Pcg32::new(5, 14);
    let (mut n, mut other_small) = (0, 0);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for _ in 0..8000 {
        let u = [rng.next_f32(), rng.next_f32()];
        let Some(smp) = bsdf.sample(
            z.wo,
            bslc_bsdf::BsdfUniforms::new(rng.next_f32(), u),
            TransportMode::Radiance,
        ) else {
            continue;
        };
        let wi = smp.wi.normalize();
        // Only the lobe's side (a rough dielectric's reflection is not culled).
        let far = (wi.dot(lobe.normal().as_vec3()) < 0.0) == lobe.is_transmission();
        let f = bsdf.eval(z.wo, wi, TransportMode::Radiance);
        let fc = bslc_math::max_component(f) as f64 * wi.dot(z.its.frame.n).abs() as f64;
        if !(fc > 0.0 && far) {
            continue;
        }
        let ratio = lobe.q(wi.as_dvec3()) / fc;
        lo = lo.min(ratio);
        hi = hi.max(ratio);
        n += 1;
        if let Some(o) = other {
            other_small += usize::from(o.q(wi.as_dvec3()) < 0.01 * fc);
        }
    }
    eprintln!("q/(f cos) over {n} BSDF samples: [{lo}, {hi}]; other lobe < 1 %: {other_small}");
    (lo, hi, n, other_small)
}

/// The anisotropic culling lobe of a real eye vertex follows its BSDF (docs/algorithm.md §b.8):
/// at a point of the brushed mirror seen from the camera, for directions sampled from the BSDF,
/// f·|cos θ_i| ≤ q (q drops only Fresnel and masking, both ≤ 1; k_s = 1), and q/(f·|cos θ_i|)
/// stays near 1/(F G) across the whole lobe (its wide axis included). The isotropic lobe of α_u
/// (`anisotropic` = false) misses most of those directions.
#[test]
fn anisotropic_lobe_follows_the_bsdf() {
    use bslc_core::integrator::bdpt::bslc::eye_lobe;
    use bslc_math::Vec3;
    let s = scene(SDG_BRUSHED, &[], 8, 6);
    let z = eye_vertex_at(&s, Vec3::new(0.0, 1.6, -1.0), Vec3::new(0.1, 1.0, -2.0), 0);
    let opts = BslcOptions::default();
    let lobe = eye_lobe(&s.scene, &z, z.wo, &opts).expect("eligible");
    assert!(lobe.is_anisotropic());
    let iso_opts = BslcOptions {
        anisotropic: false,
        ..opts
    };
    let iso = eye_lobe(&s.scene, &z, z.wo, &iso_opts).expect("eligible");
    assert!(!iso.is_anisotropic());
    let (lo, hi, n, iso_small) = lobe_over_bsdf(&s, &z, &lobe, Some(&iso));
    assert!(n > 6000, "{n}");
    // f32 evaluation of the BSDF: allow 1e-3 below the bound.
    assert!(lo >= 0.999, "q below f·cos: {lo}");
    // Aluminium Fresnel ≈ 0.9 and G ≈ 1 at this view: q/(f cos) ≈ 1/(F G) everywhere.
    assert!(hi < 1.25, "q far above f·cos: {hi}");
    assert!(
        iso_small > n / 2,
        "isotropic lobe of α_u covers the lobe: {iso_small}/{n}"
    );
}

/// The transmission lobe of the eye vertex on the frosted face of the pane (reached through the
/// smooth near face, so seen from inside the glass: η = 1/1.5) follows the BSDF's transmission
/// (docs/algorithm.md §b.9): q/(f·|cos θ_i|) = 1/((1 − F) G) ≥ 1, close to 1, over the sampled
/// transmitted directions.
#[test]
fn transmission_lobe_follows_the_bsdf() {
    use bslc_core::integrator::bdpt::bslc::eye_lobe;
    use bslc_math::Vec3;
    let s = scene(FROSTED, &[], 8, 6);
    let z = eye_vertex_at(
        &s,
        Vec3::new(0.0, 1.0, -2.2),
        Vec3::new(-0.1, 0.15, -0.25),
        1,
    );
    let lobe = eye_lobe(&s.scene, &z, z.wo, &BslcOptions::default()).expect("eligible");
    assert!(lobe.is_transmission());
    assert!((lobe.eta() - 1.0 / 1.5).abs() < 1e-6, "{}", lobe.eta());
    let (lo, hi, n, _) = lobe_over_bsdf(&s, &z, &lobe, None);
    assert!(n > 6000, "{n}");
    assert!(lo >= 0.999, "q below f·cos: {lo}");
    assert!(hi < 1.25, "q far above f·cos: {hi}");
}

/// `bslc` with anisotropic lobes estimates the same image as `lvcbpt` on the brushed mirror (and
/// so does the isotropic-α_u baseline), with culling active: per-pixel Z-tests and image means
/// within 1 % + 3 standard errors (the caustic seen in a brushed mirror is heavy-tailed for
/// `lvcbpt` at this sample count, so a bare 1 % mean test would test its noise).
#[test]
fn bslc_matches_lvcbpt_brushed_mirror() {
    let s = scene(SDG_BRUSHED, &[], 24, 18);
    let (reference, img, t) = lvcbpt_and_bslc(&s, 1024, BslcOptions::default());
    assert!(
        t.traversals > 10_000 && t.cull.accepted > 100,
        "culling inactive: {t:?}"
    );
    assert_means_agree("brushed, anisotropic lobes", &reference, &img);
    let iso = BslcOptions {
        c: CullC::Absolute(1.0),
        anisotropic: false,
        ..Default::default()
    };
    let mut b = bslc(8, iso);
    let img = run(&s, &mut b, 1024, 2);
    assert!(b.cull_totals().cull.accepted > 100);
    assert_means_agree("brushed, isotropic lobe of α_u", &reference, &img);
}

/// `bslc` with transmission lobes estimates the same image as `lvcbpt` behind the frosted pane,
/// with culling active (same checks as on the brushed mirror).
#[test]
fn bslc_matches_lvcbpt_frosted_pane() {
    let s = scene(FROSTED, &[], 24, 18);
    let (reference, img, t) = lvcbpt_and_bslc(&s, 1024, BslcOptions::default());
    assert!(
        t.traversals > 10_000 && t.cull.accepted > 100,
        "culling inactive: {t:?}"
    );
    assert_means_agree("frosted pane", &reference, &img);
}
