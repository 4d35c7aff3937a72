//! Unbiasedness at the renderer's target roughness: `bslc`, `lvcbpt` and `bdpt` on
//! sdg-mirror-caustic at GGX α = 1e-3 and α = 1e-4 against independent Mitsuba 3 references
//! (refs/sdg_a1e3.exr, refs/sdg_a1e4.exr: 48×36, 16 × 65536 spp of Mitsuba's path tracer, made by
//! `tools/mitsuba_ref.py refs-all --only sdg_a1e3,sdg_a1e4 --variant llvm_ad_rgb`).
//!
//! ## Why the test averages independent runs, and what its tolerance can detect
//!
//! At these roughnesses every unbiased estimator of this image is heavy-tailed. The floor lit by
//! the light's reflection in the mirror (L-G-D-G-E) and the caustic (L-S-S-D-G-E), both seen in
//! the mirror, are found by rare events: an emitter hit after a near-specular bounce, or a cache
//! vertex inside a lobe of width ≈ α·d. At 48×36 and 32 spp one such event moves the image mean by
//! ≈ 12 %, and the per-pixel variance that a single render estimates from its passes misses the
//! events it has not seen, so its standard error is too small exactly when it matters.
//!
//! The test therefore renders K independent runs (distinct seeds) and takes the standard error of
//! the image mean from the spread of the K run means (Student-t free: K is large enough that the
//! 3-SE band is conservative for the near-Gaussian mean of K run means, each of which already sums
//! thousands of events' chances). The criterion is the issue's: the image mean within 1 % plus 3
//! standard errors of the difference (ours from the runs, the reference's from its 16 Mitsuba
//! renders). The printed `detectable` figure is the smallest relative bias the test would flag
//! (1 % + 3 SE); it is asserted to stay below a bound so that the test cannot pass by being vague.
//!
//! Blocks: 4×4-pixel block means (108 blocks × 3 channels) with a two-sided Z-test whose
//! variance adds both sides: ours is the largest of the run-spread estimate, the pooled per-pass
//! film estimate (the first is unbiased but noisy with K runs, the second misses unseen rare
//! events) and the floor below, the reference's from its variance channels. Šidák-corrected at a family-wise
//! α = 0.01; ≥ 99 % of the tested block values must pass.
//!
//! Some blocks cannot be decided at any affordable budget: at α = 1e-3 one pixel of the ball's
//! image (x 22, y 12) holds 0.88 of radiance in events of ≈ 7.5e3 that occur ≈ 1.2e-4 times per
//! sample, for `path` and the bidirectional integrators alike (they agree there on a camera
//! zoomed onto that pixel: `tools/zoom_pixel.py`); 12 runs × 1536 spp see about two such events,
//! so such a block reads calm and low. A block is therefore tested only when the budget resolves
//! it: its effective number of samples in the reference, m²/v, scaled by our samples over the
//! reference's, must predict at least 25 events (relative error ≤ 20 %). The share of the image
//! in the blocks left out is printed and bounded, so the test cannot pass by leaving everything
//! out; the image-mean test above covers every pixel.
//!
//! Our side's block variance has a floor: the reference's per-sample variance at our sample
//! count. Without it the test was invalid exactly where the trap is: at α = 1e-4, floor blocks of
//! the mirror read 5-30 % below the reference in all 12 runs of `lvcbpt` with a tiny run spread,
//! yet a camera zoomed onto one of them (x 36..39, y 32..35, reference 0.2013; Mitsuba zoomed
//! 0.198 ± 0.002) reads 0.139 at 1024 spp and 0.247 at 4096 spp with `lvcbpt` (`bdpt` 0.241,
//! `bslc` 0.230; `path` 0.188 at 1024 spp, 0.2040 ± 0.0017 at high spp): rare events that 12 × 1536
//! spp over the whole frame do not see. The reference is path traced, and the path tracer's
//! per-sample variance counts those events. For `path` the floor is its own variance. For a
//! bidirectional estimator it is right where the estimator is as efficient per sample as path
//! tracing, lowers the test's power where it is more efficient, and where it is less efficient a
//! correct block can still fail (a false alarm, never a false pass). The printed `median
//! detectable block bias` is the resulting power: ≈ 50 % at this budget, so the block test
//! catches gross block errors and the image mean the fine ones.
//!
//! These are long-tier tests (`cargo test -p bslc-core --test sdg_target_alpha -- --ignored`),
//! gated in CI. The culling technique alone against the regular connections of its class at
//! α = 1e-4 (`cull_only` vs `regular_cull_class_all`) is here too, as a paired test (see its docs
//! for why only a paired comparison decides it).

use bslc_core::build::build_scene;
use bslc_core::film::Film;
use bslc_core::integrator::factory::{
    create_integrator, AnyIntegrator, CullOverrides, IntegratorOverrides,
};
use bslc_core::integrator::Budget;
use bslc_core::BuildOptions;
use std::path::{Path, PathBuf};

const W: usize = 48;
const H: usize = 36;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// One side of a comparison: per-pixel mean and variance of the mean (RGB interleaved), and the
/// image mean with its standard error.
struct Side {
    mean: Vec<f64>,
    /// Per-value variance of the mean from the films (per-pass moments) or the reference runs.
    var: Vec<f64>,
    /// Independent runs' images (empty for the reference, whose `var` comes from its runs).
    runs: Vec<Vec<f64>>,
    image_mean: f64,
    image_se: f64,
}

fn read_ref(name: &str) -> Side {
    let p = repo().join("refs").join(format!("{name}.exr"));
    let r = bslc_imageio::read_exr(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert_eq!((r.width, r.height), (W, H), "{name}: reference size");
    let m: Vec<f64> = r
        .to_rgb_interleaved()
        .expect("R, G, B")
        .iter()
        .map(|&v| v as f64)
        .collect();
    let ch = |n: &str| {
        r.channel(n)
            .unwrap_or_else(|| panic!("{name}: no {n}"))
            .data
            .clone()
    };
    let (vr, vg, vb) = (ch("variance.R"), ch("variance.G"), ch("variance.B"));
    let var: Vec<f64> = (0..vr.len())
        .flat_map(|i| [vr[i] as f64, vg[i] as f64, vb[i] as f64])
        .collect();
    let n = m.len() as f64;
    Side {
        image_mean: m.iter().sum::<f64>() / n,
        image_se: var.iter().sum::<f64>().sqrt() / n,
        mean: m,
        var,
        runs: Vec::new(),
    }
}

/// The film's image as f64 values.
fn image_f64(f: &Film) -> Vec<f64> {
    f.image().iter().map(|&v| v as f64).collect()
}

/// K renders of sdg at `alpha` (48×36) through the integrator factory with `ov` (seeds
/// `seed0 + 7919·k`); `setup` adjusts each integrator before it renders.
fn render_films(
    alpha: &str,
    ov: &IntegratorOverrides,
    k: u32,
    spp: u32,
    seed0: u64,
    setup: impl Fn(&mut AnyIntegrator),
) -> Vec<Film> {
    let params = vec![("mirror_alpha".to_string(), alpha.to_string())];
    let loaded = build_scene(
        &repo().join("scenes/sdg-mirror-caustic/scene.xml"),
        &params,
        &BuildOptions {
            strict: false,
            resolution: Some((W as u32, H as u32)),
        },
    )
    .unwrap_or_else(|e| panic!("{}", e.message));
    (0..k)
        .map(|i| {
            let (mut integ, _) = create_integrator(&loaded.desc, loaded.integrator, ov)
                .unwrap_or_else(|e| panic!("{}", e.message));
            setup(&mut integ);
            integ
                .render(
                    &loaded.scene,
                    Budget::Samples(spp),
                    seed0 + 7919 * i as u64,
                    |_| {},
                )
                .film
        })
        .collect()
}

/// K independent renders through the integrator factory exactly as `--integrator NAME` builds
/// it (the scene's max_depth 12 carries over), combined.
fn render_runs(
    alpha: &str,
    integrator: &str,
    cull: CullOverrides,
    k: u32,
    spp: u32,
    seed0: u64,
) -> Side {
    let ov = IntegratorOverrides {
        type_name: Some(integrator.to_string()),
        cull,
        ..Default::default()
    };
    let films = render_films(alpha, &ov, k, spp, seed0, |_| {});
    let kk = k as f64;
    let mut film_var = vec![0.0; 3 * W * H];
    for f in &films {
        for (a, &b) in film_var.iter_mut().zip(&f.variance_of_mean()) {
            *a += b as f64 / (kk * kk);
        }
    }
    let runs: Vec<Vec<f64>> = films.iter().map(image_f64).collect();
    let kf = k as f64;
    let n = runs[0].len();
    let mut mean = vec![0.0; n];
    for r in &runs {
        for (m, &v) in mean.iter_mut().zip(r) {
            *m += v / kf;
        }
    }
    let run_means: Vec<f64> = runs
        .iter()
        .map(|r| r.iter().sum::<f64>() / n as f64)
        .collect();
    let (image_mean, image_se) = mean_se(&run_means);
    Side {
        mean,
        var: film_var,
        runs,
        image_mean,
        image_se,
    }
}

/// Block means (size b×b pixels) of per-pixel values, per channel; and the variance of those
/// block means from per-pixel variances (pixels independent under the box filter).
fn blocks(v: &[f64], b: usize, squared_weights: bool) -> Vec<f64> {
    let (bw, bh) = (W / b, H / b);
    let mut out = vec![0.0; bw * bh * 3];
    let w = if squared_weights {
        1.0 / ((b * b) as f64).powi(2)
    } else {
        1.0 / (b * b) as f64
    };
    for (i, &x) in v.iter().enumerate() {
        let px = i / 3;
        let (x0, y0) = (px % W, px / W);
        out[((y0 / b) * bw + x0 / b) * 3 + i % 3] += x * w;
    }
    out
}

/// Variance of a side's block means: the larger of the run-spread estimate (unbiased, noisy
/// with K runs) and the film/reference estimate (misses rare events a run has not seen).
fn block_var(s: &Side, b: usize) -> Vec<f64> {
    let film = blocks(&s.var, b, true);
    if s.runs.is_empty() {
        return film;
    }
    let k = s.runs.len() as f64;
    let m = blocks(&s.mean, b, false);
    let rb: Vec<Vec<f64>> = s.runs.iter().map(|r| blocks(r, b, false)).collect();
    (0..m.len())
        .map(|j| {
            let spread = rb.iter().map(|r| (r[j] - m[j]).powi(2)).sum::<f64>() / (k - 1.0) / k;
            spread.max(film[j])
        })
        .collect()
}

/// Two-sided Šidák-corrected threshold |z| for `m` tests at family-wise `alpha`.
fn sidak_z(m: usize, alpha: f64) -> f64 {
    let a = 1.0 - (1.0 - alpha).powf(1.0 / m as f64);
    bslc_math::special::inverse_normal_cdf(1.0 - a / 2.0)
}

struct Blocks {
    pass: f64,
    worst: f64,
    /// Block values tested, of `total`.
    tested: usize,
    total: usize,
    /// Share of the image (reference side) in the blocks left out as unresolvable.
    excluded_share: f64,
    /// Median over the tested block values of the threshold |z|·σ / reference: the relative
    /// block bias the test would flag (its power).
    median_detectable: f64,
}

/// Smallest predicted number of effective samples ("events") of a block at the test's budget
/// for its Z-test to be valid (predicted relative standard error ≤ 20 %).
const MIN_EVENTS: f64 = 25.0;

/// Block Z-test of `a` against `b` at block size `size`; prints the worst failing blocks.
///
/// Only blocks that the test's budget can resolve are tested. A block's effective number of
/// samples in `b` is m²/v (mean², variance of the mean): for a rare-event estimator it counts the
/// events seen. Scaled by `budget_ratio` (a's samples per pixel over b's) it predicts how many
/// events `a` sees, assuming `a` is as efficient per sample as `b` (the references are path traced,
/// and the bidirectional estimators reach these classes at the same rates: the heavy classes
/// here are sampled by emitter hits and NEE alike). Below `MIN_EVENTS` neither a's mean nor its
/// variance estimate is near-Gaussian (a run that saw no event looks calm and low), so such a block
/// is left out of the Z-test; how many were left out, and the share of the image they hold, is
/// returned and bounded by the caller.
fn block_test(a: &Side, b: &Side, size: usize, budget_ratio: f64, label: &str) -> Blocks {
    let (ma, mb) = (blocks(&a.mean, size, false), blocks(&b.mean, size, false));
    let (va, vb) = (block_var(a, size), block_var(b, size));
    // Our variance is at least the reference's per-sample variance at our sample count: the
    // reference is the path tracer, whose per-sample variance includes the rare events that K
    // runs may not have seen (a run that misses them looks calm). For `path` this is its own
    // variance; an estimator that is more efficient than path tracing in a block is only made
    // less sensitive there, never falsely flagged.
    let va: Vec<f64> = va
        .iter()
        .zip(&vb)
        .map(|(&x, &r)| x.max(r / budget_ratio))
        .collect();
    let mut tested = Vec::new();
    let mut excluded_mass = 0.0;
    for j in 0..ma.len() {
        let events = if vb[j] > 0.0 {
            mb[j] * mb[j] / vb[j] * budget_ratio
        } else {
            f64::INFINITY
        };
        if events >= MIN_EVENTS {
            tested.push(j);
        } else {
            excluded_mass += mb[j];
        }
    }
    let zt = sidak_z(tested.len().max(1), 0.01);
    let mut fails = Vec::new();
    let mut worst: f64 = 0.0;
    let mut detectable: Vec<f64> = tested
        .iter()
        .filter(|&&j| mb[j] > 0.0)
        .map(|&j| zt * (va[j] + vb[j]).sqrt() / mb[j])
        .collect();
    detectable.sort_by(f64::total_cmp);
    let median_detectable = detectable.get(detectable.len() / 2).copied().unwrap_or(0.0);
    for &j in &tested {
        let s = (va[j] + vb[j]).sqrt();
        let d = ma[j] - mb[j];
        let z = if s > 0.0 {
            d / s
        } else if d == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        worst = worst.max(z.abs());
        if z.abs() > zt {
            fails.push((j, z));
        }
    }
    fails.sort_by(|x, y| y.1.abs().total_cmp(&x.1.abs()));
    let bw = W / size;
    for &(j, z) in fails.iter().take(6) {
        let (blk, c) = (j / 3, j % 3);
        eprintln!(
            "  {label}: failing {size}x{size} block at x {} y {} channel {c}: {:.5} ± {:.5} vs {:.5} ± {:.5}, z {z:+.2}",
            size * (blk % bw),
            size * (blk / bw),
            ma[j],
            va[j].sqrt(),
            mb[j],
            vb[j].sqrt()
        );
    }
    Blocks {
        pass: 1.0 - fails.len() as f64 / tested.len().max(1) as f64,
        worst,
        tested: tested.len(),
        total: ma.len(),
        excluded_share: excluded_mass / mb.iter().sum::<f64>(),
        median_detectable,
    }
}

/// Asserts that `a` and `b` estimate the same image: the image mean within 1 % + 3 standard
/// errors (both sides), that tolerance itself at most `max_tol` (a vague test fails), and the 4×4
/// block Z-test over the blocks the budget resolves passing ≥ 99 %, with at most `max_excluded`
/// of the image left out as unresolvable. `budget_ratio`: a's samples per pixel over b's.
fn assert_agree(
    label: &str,
    a: &Side,
    b: &Side,
    budget_ratio: f64,
    max_tol: f64,
    max_excluded: f64,
) {
    let se = (a.image_se.powi(2) + b.image_se.powi(2)).sqrt();
    let ratio = a.image_mean / b.image_mean;
    let tol = 0.01 + 3.0 * se / b.image_mean;
    let z = (a.image_mean - b.image_mean) / se;
    let bl = block_test(a, b, BLOCK, budget_ratio, label);
    eprintln!(
        "{label}: mean {:.5} vs {:.5}, ratio {ratio:.4}, z {z:+.2}, tolerance (1 % + 3 SE) {:.2} %; \
         4x4 blocks passing {:.1} % of {} resolvable values (of {}; worst |z| {:.2}; median detectable block bias {:.1} %; left out: {:.1} % of the image)",
        a.image_mean,
        b.image_mean,
        100.0 * tol,
        100.0 * bl.pass,
        bl.tested,
        bl.total,
        bl.worst,
        100.0 * bl.median_detectable,
        100.0 * bl.excluded_share
    );
    assert!(
        tol <= max_tol,
        "{label}: tolerance {:.2} % is above {:.2} %: too few samples for the test to mean anything",
        100.0 * tol,
        100.0 * max_tol
    );
    assert!(
        (ratio - 1.0).abs() <= tol,
        "{label}: image mean ratio {ratio:.4} outside 1 ± {tol:.4} (z {z:+.2})"
    );
    assert!(
        bl.excluded_share <= max_excluded,
        "{label}: {:.1} % of the image is in blocks this budget cannot resolve (at most {:.1} %)",
        100.0 * bl.excluded_share,
        100.0 * max_excluded
    );
    assert!(
        bl.pass >= 0.99,
        "{label}: {:.1} % of the resolvable 4x4 blocks pass (worst |z| {:.2})",
        100.0 * bl.pass,
        bl.worst
    );
}

/// Block size of the block test (pixels).
const BLOCK: usize = 4;

/// Samples per pixel of the references (16 runs × 65536).
const REF_SPP: f64 = 16.0 * 65536.0;

/// Largest share of the image that may sit in blocks left out of the block test as unresolvable
/// at the test's budget.
const MAX_EXCLUDED: f64 = 0.25;

/// Runs `integrator` at `alpha` against the Mitsuba reference.
fn check(reference: &str, alpha: &str, integrator: &str, k: u32, spp: u32, max_tol: f64) {
    // BSLC_SDG_SPP_SCALE multiplies the sample count (calibration runs only).
    let scale: u32 = std::env::var("BSLC_SDG_SPP_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let spp = spp * scale;
    let b = read_ref(reference);
    let t0 = std::time::Instant::now();
    let a = render_runs(alpha, integrator, CullOverrides::default(), k, spp, 0x5eed);
    let label = format!(
        "{integrator} at alpha {alpha} ({k} runs x {spp} spp, {:.0} s)",
        t0.elapsed().as_secs_f64()
    );
    let budget_ratio = (k * spp) as f64 / REF_SPP;
    assert_agree(&label, &a, &b, budget_ratio, max_tol, MAX_EXCLUDED);
}

// Budgets: K = 12 runs each, spp chosen so that each case takes about 2 minutes on 2 cores in
// the dev profile. The bounds on the tolerance are the measured tolerances with headroom.

/// One long-tier test per (reference, α, integrator): K runs × spp, tolerance bound.
macro_rules! sdg_case {
    ($($name:ident: $reference:literal, $alpha:literal, $integrator:literal, $k:literal x $spp:literal, $tol:literal;)*) => {
        $(
            #[test]
            #[ignore = "long: about 2-5 minutes"]
            fn $name() {
                check($reference, $alpha, $integrator, $k, $spp, $tol);
            }
        )*
    };
}

sdg_case! {
    path_alpha_1e3: "sdg_a1e3", "0.001", "path", 12 x 3072, 0.06;
    bslc_alpha_1e3: "sdg_a1e3", "0.001", "bslc", 12 x 1536, 0.06;
    lvcbpt_alpha_1e3: "sdg_a1e3", "0.001", "lvcbpt", 12 x 1536, 0.06;
    bdpt_alpha_1e3: "sdg_a1e3", "0.001", "bdpt", 12 x 1536, 0.06;
    path_alpha_1e4: "sdg_a1e4", "0.0001", "path", 12 x 3072, 0.08;
    bslc_alpha_1e4: "sdg_a1e4", "0.0001", "bslc", 12 x 1536, 0.08;
    lvcbpt_alpha_1e4: "sdg_a1e4", "0.0001", "lvcbpt", 12 x 1536, 0.08;
    bdpt_alpha_1e4: "sdg_a1e4", "0.0001", "bdpt", 12 x 1536, 0.08;
}

/// Per-run images of `technique` (K runs, seeds `seed0 + 7919·k`) of `bslc` at `alpha` with C and
/// N_L (light paths per pass) given.
fn technique_runs(
    alpha: &str,
    technique: &str,
    c: f64,
    light_paths: u32,
    k: u32,
    spp: u32,
    seed0: u64,
) -> Vec<Vec<f64>> {
    let ov = IntegratorOverrides {
        type_name: Some("bslc".to_string()),
        cull: CullOverrides {
            c: Some(c),
            technique: Some(technique.to_string()),
            ..Default::default()
        },
        ..Default::default()
    };
    let films = render_films(alpha, &ov, k, spp, seed0, |integ| {
        let AnyIntegrator::Bslc(b) = integ else {
            panic!("not bslc");
        };
        b.inner.light_paths = light_paths;
    });
    films.iter().map(image_f64).collect()
}

/// Mean and standard error of the mean of `x`.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

/// The culling technique alone (`cull_only`, weight 1, contribution / (N_L·P) per accepted
/// vertex) against the regular connections of its class (`regular_cull_class_all`: every eye
/// vertex connected to every cached vertex that culling could select, contribution / N_L each) at
/// α = 1e-4 with the default C, as a **paired** test.
///
/// Why paired: an unpaired comparison cannot be decided here. The class's image comes from the
/// few cached light vertices that happen to land inside a lobe of width ≈ α·d; which ones exist
/// is the light paths' variance, and it is the same heavy tail for every estimator of the class
/// (an unpaired run at 12 × 256 against 12 × 32 spp left a tolerance of 250 %). Given the pass
/// — its light cache and its eye paths — `regular_cull_class_all` is the exact sum over the
/// class, and `cull_only` is a Russian roulette over the same terms whose conditional mean is
/// that sum iff the culling is unbiased (the traversal may skip no vertex with P > 0, and each
/// accepted one is divided by its own P). Both modes draw the same random numbers for everything
/// but the roulette, so with the same seed they see the same caches and eye paths; the
/// per-run difference of their images then carries only the roulette's variance, which is
/// bounded (contribution / P ≤ a constant / C), and its mean must be zero.
///
/// Criterion: the ratio of the two image means within 1 ± (0.5 % + 3 standard errors of the
/// paired ratio), with that tolerance itself at most 2 % (so the test is decisive; a wrong P in the
/// division shows as a ratio ≠ 1, a skipped node as a ratio < 1), and the paired 4×4 block differences passing a Šidák-corrected
/// Z-test (family-wise α = 0.01) in ≥ 99 % of the blocks where the class is not empty. N_L = 512
/// light paths per pass keeps the exhaustive side's cost (∝ cache size) affordable.
#[test]
#[ignore = "long: about 1 minute"]
fn cull_only_matches_regular_class_alpha_1e4_paired() {
    paired_cull_check(1.0 / 256.0, PAIRED_SPP, false);
}

/// As [`cull_only_matches_regular_class_alpha_1e4_paired`] at C = 16: P = 1 over most of the lobe,
/// so acceptances are dense enough for the paired 4×4 block test to resolve most of the class
/// (at the default C the roulette accepts so rarely per run that only the image mean is decided).
/// It checks the traversal per block: a node culled while it held a vertex with P ≥ ξ would lose
/// that vertex's term in the blocks it lights.
#[test]
#[ignore = "long: about 1-2 minutes"]
fn cull_only_matches_regular_class_alpha_1e4_paired_blocks() {
    paired_cull_check(16.0, PAIRED_SPP, true);
}

fn paired_cull_check(c: f64, spp: u32, check_blocks: bool) {
    let scale: u32 = std::env::var("BSLC_SDG_SPP_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let (k, spp, n_l) = (PAIRED_RUNS, spp * scale, 512);
    // BSLC_PAIRED_C overrides C (calibration runs only).
    let c = std::env::var("BSLC_PAIRED_C")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(c);
    let t0 = std::time::Instant::now();
    let a = technique_runs("0.0001", "cull_only", c, n_l, k, spp, 0xc011);
    let b = technique_runs("0.0001", "regular_cull_class_all", c, n_l, k, spp, 0xc011);
    let n = (W * H * 3) as f64;
    let means =
        |r: &[Vec<f64>]| -> Vec<f64> { r.iter().map(|x| x.iter().sum::<f64>() / n).collect() };
    let (ma, mb) = (means(&a), means(&b));
    let d: Vec<f64> = ma.iter().zip(&mb).map(|(x, y)| x - y).collect();
    let (class_mean, class_se) = mean_se(&mb);
    let (cull_mean, _) = mean_se(&ma);
    let (dm, dse) = mean_se(&d);
    // The ratio of the two image means, with the paired residuals' standard error (delta
    // method): a multiplicative error of the roulette (a wrong P in the division) moves the ratio
    // by itself, while the class's own run-to-run spread (≈ 70 %) cancels in the residuals.
    let ratio = ma.iter().sum::<f64>() / mb.iter().sum::<f64>();
    let resid: Vec<f64> = ma.iter().zip(&mb).map(|(x, y)| x - ratio * y).collect();
    let ratio_se = mean_se(&resid).1 / class_mean;
    let tol = 0.005 + 3.0 * ratio_se;
    // Blocks: paired differences per 4x4 block and channel.
    let blocks_of = |r: &Vec<f64>| blocks(r, BLOCK, false);
    let (ba, bb): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (
        a.iter().map(blocks_of).collect(),
        b.iter().map(blocks_of).collect(),
    );
    let nb = ba[0].len();
    let mut tested = 0;
    let mut fails = Vec::new();
    let mut zs = Vec::new();
    let (mut excluded, mut total) = (0.0, 0.0);
    for j in 0..nb {
        let dj: Vec<f64> = (0..k as usize).map(|r| ba[r][j] - bb[r][j]).collect();
        let class_j = bb.iter().map(|r| r[j]).sum::<f64>() / k as f64;
        total += class_j;
        // Resolvable: the roulette accepted something in this block in at least half the runs.
        // Elsewhere the class is the lobe's far fringe (GGX tails at P ≪ 1/(K·spp)), which no
        // budget resolves by acceptances; its share of the class is bounded below.
        let seen = ba.iter().filter(|r| r[j] != 0.0).count();
        if 2 * seen < k as usize {
            excluded += class_j;
            continue;
        }
        let (m, se) = mean_se(&dj);
        zs.push((j, m, se));
    }
    let excluded_share = excluded / total.max(f64::MIN_POSITIVE);
    let zt = sidak_z(zs.len().max(1), 0.01);
    for &(j, m, se) in &zs {
        tested += 1;
        let z = if se > 0.0 {
            m / se
        } else if m == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        if z.abs() > zt {
            fails.push((j, z));
        }
    }
    let pass = 1.0 - fails.len() as f64 / tested.max(1) as f64;
    eprintln!(
        "cull_only vs regular_cull_class_all at alpha 1e-4 (paired, {k} runs x {spp} spp, N_L {n_l}, C {c}, {:.0} s): \
         class mean {class_mean:.6} ± {class_se:.6} (spread of the class itself {:.1} %), cull_only {cull_mean:.6}, \
         paired difference {dm:+.3e} ± {dse:.3e}, ratio {ratio:.5} ± {ratio_se:.5} (tolerance 0.5 % + 3 SE = {:.3} %); \
         4x4 blocks passing {:.1} % of {tested} resolvable (left out: {:.4} % of the class)",
        t0.elapsed().as_secs_f64(),
        100.0 * class_se / class_mean,
        100.0 * tol,
        100.0 * pass,
        100.0 * excluded_share
    );
    let bw = W / BLOCK;
    for &(j, z) in fails.iter().take(8) {
        let (blk, ch) = (j / 3, j % 3);
        let am = ba.iter().map(|r| r[j]).sum::<f64>() / k as f64;
        let bm = bb.iter().map(|r| r[j]).sum::<f64>() / k as f64;
        eprintln!(
            "  failing 4x4 block x {} y {} channel {ch}: cull_only {am:.4e}, exact class sum {bm:.4e}, z {z:+.2}",
            BLOCK * (blk % bw),
            BLOCK * (blk / bw)
        );
    }
    assert!(class_mean > 1e-4, "the class is empty: {class_mean}");
    assert!(tol <= 0.02, "tolerance {:.2} %: not decisive", 100.0 * tol);
    assert!(
        (ratio - 1.0).abs() <= tol,
        "cull_only / exact class sum = {ratio:.5} (tolerance {:.3} %)",
        100.0 * tol
    );
    if !check_blocks {
        return;
    }
    assert!(
        excluded_share <= 0.05,
        "{:.2} % of the class is in blocks the roulette does not resolve",
        100.0 * excluded_share
    );
    assert!(tested >= 100, "only {tested} block values resolvable");
    assert!(
        pass >= 0.99,
        "{:.1} % of the paired blocks pass",
        100.0 * pass
    );
}

/// Paired runs of the culling check and their samples per pixel.
const PAIRED_RUNS: u32 = 16;
const PAIRED_SPP: u32 = 16;
