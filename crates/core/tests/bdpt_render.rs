//! Whole-renderer tests of `bdpt` and `lvcbpt`: per-pixel two-sample Z-tests (Šidák α = 0.01,
//! ≥ 99 % of pixel channels, image means within 1 %) against `path` and against each other on the
//! bundled scenes at low resolution (sdg-mirror-caustic: means within 1 % + 3 s.e., see
//! `sdg_check`); every single technique (unweighted) against the analytic value inside an
//! emitting diffuse sphere; bit-identical images on 1 and 2 threads.

use bslc_core::integrator::bdpt::mis::Heuristic;
use bslc_core::integrator::bdpt::{BdptIntegrator, BdptSettings, LvcBptIntegrator, NoExtra};
use bslc_core::integrator::path::PathIntegrator;
use bslc_core::integrator::Integrator;
use bslc_core::LoadedScene;
use bslc_testkit::ztest::compare;

mod common;
use common::{assert_means_agree, inside_sphere_xml, load_xml, render_on_threads, run, scene};

fn path_tracer(max_depth: i32) -> PathIntegrator {
    PathIntegrator {
        max_depth,
        ..Default::default()
    }
}

fn bdpt(max_depth: i32, h: Heuristic) -> BdptIntegrator {
    BdptIntegrator::new(BdptSettings {
        max_depth,
        heuristic: h,
        ..Default::default()
    })
}

fn lvc(max_depth: i32, h: Heuristic) -> LvcBptIntegrator<NoExtra> {
    LvcBptIntegrator::new(
        BdptSettings {
            max_depth,
            heuristic: h,
            ..Default::default()
        },
        0,
        0,
        NoExtra,
    )
}

fn assert_agree(name: &str, a: &(Vec<f32>, Vec<f32>), b: &(Vec<f32>, Vec<f32>)) {
    let rep = compare(&a.0, &a.1, &b.0, Some(&b.1), 0.01);
    // Standard error of the relative mean difference (pixels independent), for the log.
    let sum_b: f64 = b.0.iter().map(|&v| v as f64).sum();
    let var_sum: f64 = a.1.iter().chain(b.1.iter()).map(|&v| v as f64).sum();
    eprintln!(
        "{name}: {} (s.e. of the mean difference {:.3} %)",
        rep.summary(),
        100.0 * var_sum.sqrt() / sum_b
    );
    assert!(rep.ok(0.99, 0.01), "{name}: {}", rep.summary());
}

const CBOX: &str = "mitsuba3-cbox/cbox.xml";
const VEACH: &str = "mitsuba3-veach-mis/scene.xml";
const CAUSTIC: &str = "mitsuba3-tutorials-cbox-caustic/cbox.xml";
const SDG: &str = "sdg-mirror-caustic/scene.xml";

#[test]
fn bdpt_matches_path_cbox() {
    let s = scene(CBOX, &[], 24, 24);
    let pt = run(&s, &mut path_tracer(6), 4096, 1);
    let bd = run(&s, &mut bdpt(6, Heuristic::Balance), 1024, 2);
    assert_agree("cbox bdpt balance", &bd, &pt);
    let bdp = run(&s, &mut bdpt(6, Heuristic::Power), 1024, 3);
    assert_agree("cbox bdpt power", &bdp, &pt);
    let lv = run(&s, &mut lvc(6, Heuristic::Balance), 1024, 4);
    assert_agree("cbox lvcbpt vs bdpt", &lv, &bd);
    let lvp = run(&s, &mut lvc(6, Heuristic::Power), 1024, 5);
    assert_agree("cbox lvcbpt power vs path", &lvp, &pt);
}

#[test]
fn bdpt_matches_path_veach_mis() {
    let s = scene(VEACH, &[], 32, 24);
    let pt = run(&s, &mut path_tracer(3), 4096, 1);
    let bd = run(&s, &mut bdpt(3, Heuristic::Balance), 2048, 2);
    assert_agree("veach bdpt", &bd, &pt);
    let lv = run(&s, &mut lvc(3, Heuristic::Power), 2048, 3);
    assert_agree("veach lvcbpt vs bdpt", &lv, &bd);
}

#[test]
fn bdpt_matches_path_glass_mirror_cbox() {
    let s = scene(CAUSTIC, &[], 24, 24);
    let pt = run(&s, &mut path_tracer(6), 4096, 1);
    let bd = run(&s, &mut bdpt(6, Heuristic::Balance), 1024, 2);
    assert_agree("caustic cbox bdpt", &bd, &pt);
    let lv = run(&s, &mut lvc(6, Heuristic::Balance), 1024, 3);
    assert_agree("caustic cbox lvcbpt vs bdpt", &lv, &bd);
}

#[test]
fn bit_identical_on_one_and_two_threads() {
    // The glass/mirror Cornell box exercises delta vertices, splats and the cache.
    let s = scene(CAUSTIC, &[], 40, 24);
    let a = render_on_threads(&s, &mut bdpt(6, Heuristic::Balance), 1);
    let b = render_on_threads(&s, &mut bdpt(6, Heuristic::Balance), 2);
    assert!(a.iter().any(|&v| v > 0.0));
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "bdpt differs between 1 and 2 threads"
    );
    let a = render_on_threads(&s, &mut lvc(6, Heuristic::Power), 1);
    let b = render_on_threads(&s, &mut lvc(6, Heuristic::Power), 2);
    assert!(a.iter().any(|&v| v > 0.0));
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "lvcbpt differs between 1 and 2 threads"
    );
}

/// Camera inside a sphere of radius 2 whose inner surface is diffuse (albedo ρ) and emits Le
/// (the scene of tests/render.rs), 16×16 pixels, box filter.
fn inside_sphere(rho: f64, le: f64) -> LoadedScene {
    load_xml(&inside_sphere_xml(rho, le, ""))
}

fn single_settings(s: u32, t: u32) -> BdptSettings {
    BdptSettings {
        max_depth: (s + t - 1) as i32,
        strategy: Some((s, t)),
        unweighted: true,
        ..Default::default()
    }
}

fn single_technique(s: u32, t: u32) -> BdptIntegrator {
    BdptIntegrator::new(single_settings(s, t))
}

fn single_technique_lvc(s: u32, t: u32) -> LvcBptIntegrator<NoExtra> {
    LvcBptIntegrator::new(single_settings(s, t), 0, 0, NoExtra)
}

/// Every technique (s, t) of length k = s + t − 1 ≤ `max_k`, alone and unweighted, inside the
/// emitting diffuse sphere (ρ = 0.5, Le = 2): its expectation is Le·ρ^{k−1} at every pixel (k − 1
/// diffuse bounces, cosine-weighted sampling; RR starts after rr_depth = 5 segments, so k ≤ 5 is
/// RR-free, which the exactness argument below needs). Every technique can sample
/// every path there and all contributions are bounded: the geometry term between two points of a
/// sphere is the constant 1/(4R²), so there is no corner singularity.
///
/// With t ≥ 2 every sample is *exactly* Le·ρ^{k−1} (cosine sampling cancels f·cos/pdf = ρ, uniform
/// area sampling of the sphere cancels G/pdf_A, and the camera's We·cos/pdf cancels), so those
/// images must equal the analytic value to f32 round-off (relative 1e-5 over ≤ 5 vertices and the
/// film's accumulation) at every pixel: any pdf/cosine/β error shows up as a deterministic
/// deviation. The film variance of such images is round-off only, so a Z-test would be
/// meaningless there. Light tracing (t = 1) is random (which pixel a vertex projects into, and
/// the camera importance), so it gets the per-pixel Z-test against the noiseless analytic value
/// (Šidák α = 0.01, ≥ 99 % of values) and the mean within 1 % (spp chosen so that the standard
/// error of the image mean is < 0.3 %), plus |mean − expected| ≤ 4 standard errors.
///
/// `make(s, t)` builds the single-technique integrator; `exact(s, t)` says whether its samples are
/// deterministic (bdpt: t ≥ 2; lvcbpt: t ≥ 2 and s ≤ 1, since its connections pick random cached
/// vertices and are checked statistically like t = 1). Random techniques render `rand_spp`.
fn check_sphere_techniques<I: Integrator>(
    make: impl Fn(u32, u32) -> I,
    exact: impl Fn(u32, u32) -> bool,
    max_k: u32,
    spp: u32,
    rand_spp: u32,
    seed: u64,
) {
    assert!(
        max_k <= 5,
        "RR (rr_depth 5) makes longer t ≥ 2 samples random"
    );
    let (rho, le) = (0.5, 2.0);
    let s = inside_sphere(rho, le);
    for k in 1..=max_k {
        let expected = le * rho.powi(k as i32 - 1);
        for st in 0..=k {
            let t = k + 1 - st;
            let n_spp = if exact(st, t) { spp } else { rand_spp };
            let t0 = std::time::Instant::now();
            let img = run(
                &s,
                &mut make(st, t),
                n_spp,
                seed + 16 * k as u64 + st as u64,
            );
            let n = img.0.len() as f64;
            let mean = img.0.iter().map(|&v| v as f64).sum::<f64>() / n;
            if exact(st, t) {
                let worst = img
                    .0
                    .iter()
                    .map(|&v| ((v as f64 - expected) / expected).abs())
                    .fold(0.0, f64::max);
                eprintln!(
                    "({st},{t}) k={k}: mean {mean:.6} expected {expected}, worst pixel rel. error {worst:.2e} ({:.2?})",
                    t0.elapsed()
                );
                assert!(
                    worst <= 1e-5,
                    "({st},{t}): a pixel deviates from {expected} by {worst:.3e} (relative)"
                );
            } else {
                let reference = vec![expected as f32; img.0.len()];
                let rep = compare(&img.0, &img.1, &reference, None, 0.01);
                // Channels of a pixel are identical (grey scene): one sample per pixel.
                let se = img
                    .1
                    .iter()
                    .step_by(3)
                    .map(|&v| v as f64)
                    .sum::<f64>()
                    .sqrt()
                    / (n / 3.0);
                let z = (mean - expected) / se;
                eprintln!(
                    "({st},{t}) k={k}: {} | mean {mean:.5} expected {expected:.5} s.e. {:.3} % z {z:.2} ({:.2?})",
                    rep.summary(),
                    100.0 * se / expected,
                    t0.elapsed()
                );
                assert!(rep.ok(0.99, 0.01), "({st},{t}): {}", rep.summary());
                assert!(
                    z.abs() <= 4.0,
                    "({st},{t}): mean {mean} vs {expected}, z = {z}"
                );
            }
        }
    }
}

#[test]
fn single_techniques_unweighted_match_analytic_inside_sphere() {
    check_sphere_techniques(single_technique, |_, t| t >= 2, 4, 16, 8192, 1000);
}

/// lvcbpt's techniques alone: the cache connections (s ≥ 2, t ≥ 2, count n_VC = n_C·N_L/|V|) and
/// its light tracing (N_L light paths per pass) are random and tested statistically.
#[test]
fn lvcbpt_single_techniques_unweighted_match_analytic_inside_sphere() {
    check_sphere_techniques(
        single_technique_lvc,
        |s, t| t >= 2 && s <= 1,
        4,
        16,
        8192,
        4000,
    );
}

#[test]
#[ignore = "long: every technique to depth 5, 32768 spp (~2 min)"]
fn single_techniques_unweighted_match_analytic_inside_sphere_deep() {
    check_sphere_techniques(single_technique, |_, t| t >= 2, 5, 64, 32768, 2000);
}

/// Agreement for the caustic seen in the glossy mirror (sdg-mirror-caustic, mirror α = 0.01,
/// max_depth 8) at a tiny resolution (fast tier 24×18: 1296 values, so the 99 % criterion
/// tolerates 4 grey pixels; at 16×12 a single heavy-tailed pixel already uses the whole margin):
/// per-pixel Z-test ≥ 99 % (Šidák α = 0.01) for bdpt vs path,
/// lvcbpt vs path and lvcbpt vs bdpt, and the image means within 1 % + 3 standard errors of the
/// mean difference. Why not 1 % flat: the L-S-S-D-G-E caustic is a firefly source for `path`
/// (and, less so, for BPT), and the measured standard error of the relative mean difference is
/// ≈ 2 % at 16384 path spp + 4096 bdpt/lvcbpt spp at 24×18 (≈ 20 s), and still ≈ 0.6 % in the
/// heavy tier (16×12, 262144 + 65536 spp, ≈ 4 min); 1 % flat at 3 σ would need ≈ 0.33 %, i.e.
/// ~40× the fast tier's samples.
fn sdg_check(res: (u32, u32), pt_spp: u32, bd_spp: u32, seed: u64) {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], res.0, res.1);
    let pt = run(&s, &mut path_tracer(8), pt_spp, seed);
    let bd = run(&s, &mut bdpt(8, Heuristic::Balance), bd_spp, seed + 1);
    let lv = run(&s, &mut lvc(8, Heuristic::Balance), bd_spp, seed + 2);
    let check = assert_means_agree;
    check("sdg bdpt vs path", &bd, &pt);
    check("sdg lvcbpt vs path", &lv, &pt);
    check("sdg lvcbpt vs bdpt", &lv, &bd);
}

#[test]
fn bdpt_matches_path_sdg_mirror_caustic() {
    sdg_check((24, 18), 16384, 4096, 11);
}

/// Heavy tier: 16×12 with 16× the samples per pixel of the fast tier (s.e. ≈ 0.6 %), same criterion.
#[test]
#[ignore = "long: sdg caustic, 262144 path + 65536 bdpt/lvcbpt spp (~4 min)"]
fn bdpt_matches_path_sdg_mirror_caustic_heavy() {
    sdg_check((16, 12), 262144, 65536, 21);
}
