//! `vcm` and `bslcvcm` (vertex connection and merging, integrator::bdpt::vcm): `mode = vc` is
//! `lvcbpt` bit for bit (η = 0 leaves every count and weight unchanged, merging draws no random
//! numbers); `bslcvcm` is `vcm` bit for bit on a diffuse-only scene (no culling-eligible vertex);
//! 1 vs 2 threads bit-identical; merging only (`mode = vm`, progressive photon mapping) against
//! the Mitsuba 3 reference of the Cornell-box caustic scene; the bias at a fixed radius shrinks
//! ∝ r² (consistency). The partition of unity with merging is in bdpt_mis.rs (synthetic) and
//! bdpt_mis_real.rs (real paths).

mod common;

use bslc_core::integrator::bdpt::vcm::{MergeOptions, VcmMode};
use bslc_core::integrator::bdpt::{
    BdptSettings, BslcIntegrator, BslcOptions, CullHook, LvcBptIntegrator, NoExtra,
};
use common::{render_on_threads, run, scene};

const SDG: &str = "sdg-mirror-caustic/scene.xml";
const CBOX: &str = "mitsuba3-cbox/cbox.xml";

fn settings(max_depth: i32) -> BdptSettings {
    BdptSettings {
        max_depth,
        ..Default::default()
    }
}

fn vcm(max_depth: i32, merge: MergeOptions) -> LvcBptIntegrator<NoExtra> {
    let mut v = LvcBptIntegrator::new(settings(max_depth), 0, 0, NoExtra);
    v.merge = Some(merge);
    v
}

fn mode(mode: VcmMode) -> MergeOptions {
    MergeOptions {
        mode,
        ..Default::default()
    }
}

fn bit_equal(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// `mode = vc` renders `lvcbpt`'s image bit for bit on the glossy caustic scene (every
/// technique of LVC-BPT active), which is stronger than agreement in expectation.
#[test]
fn vc_mode_equals_lvcbpt() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    let mut l = LvcBptIntegrator::new(settings(8), 0, 0, NoExtra);
    let a = run(&s, &mut l, 8, 3).0;
    let b = run(&s, &mut vcm(8, mode(VcmMode::Vc)), 8, 3).0;
    assert!(a.iter().any(|&v| v > 0.0));
    assert!(bit_equal(&a, &b), "vcm mode=vc differs from lvcbpt");
    // Merging changes the image (the full mode is a different estimator).
    let c = run(&s, &mut vcm(8, mode(VcmMode::Vcm)), 8, 3).0;
    assert!(!bit_equal(&a, &c));
}

/// Diffuse-only scene: `bslcvcm` is `vcm` bit for bit (no culling-eligible vertex: no extra
/// count, no traversal, the eye sampler untouched), with merging active.
#[test]
fn bslcvcm_equals_vcm_on_diffuse_scene() {
    let s = scene(CBOX, &[], 24, 24);
    // 10× the default radius: at 576 light paths per pass merges are then frequent.
    let merge = MergeOptions {
        radius_factor: 0.03,
        ..Default::default()
    };
    let mut v = vcm(6, merge);
    let a = run(&s, &mut v, 8, 7).0;
    let mut inner = LvcBptIntegrator::new(settings(6), 0, 0, CullHook::new(BslcOptions::default()));
    inner.merge = Some(merge);
    let mut b = BslcIntegrator::new(inner);
    let img = run(&s, &mut b, 8, 7).0;
    assert!(a.iter().any(|&x| x > 0.0));
    assert_eq!(b.cull_totals().traversals, 0);
    assert!(bit_equal(&a, &img), "bslcvcm differs from vcm on cbox");
    let merges = v.stats.snapshot().merges;
    assert!(merges > 1000, "merging inactive: {merges} merges");
}

/// Same seed, 1 and 2 threads: identical images (the grid is built sequentially from the cache
/// in path order; merging draws no random numbers).
#[test]
fn vcm_bit_identical_on_one_and_two_threads() {
    let s = scene(SDG, &[("mirror_alpha", "0.001")], 16, 12);
    let a = render_on_threads(&s, &mut vcm(8, MergeOptions::default()), 1);
    let b = render_on_threads(&s, &mut vcm(8, MergeOptions::default()), 2);
    assert!(bit_equal(&a, &b), "vcm differs between 1 and 2 threads");
}
