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
//! variance adds both sides: ours is the larger of the run-spread estimate and the pooled
//! per-pass film estimate (the first is unbiased but noisy with K runs, the second misses unseen
//! rare events), the reference's from its variance channels. Šidák-corrected at a family-wise
//! α = 0.01; ≥ 99 % of the block values must pass.
//!
//! These are long-tier tests (`cargo test -p bslc-core --test sdg_target_alpha -- --ignored`),
//! gated in CI. The culling technique alone against the regular connections of its class at
//! α = 1e-4 (`cull_only` vs `regular_cull_class`) is here too.

use bslc_core::build::build_scene;
use bslc_core::integrator::factory::{create_integrator, CullOverrides, IntegratorOverrides};
use bslc_core::integrator::Budget;
use bslc_core::BuildOptions;
use std::path::{Path, PathBuf};

const W: usize = 48;
const H: usize = 36;
const BLOCK: usize = 4;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Mean and variance of the mean, RGB interleaved.
struct Img {
    mean: Vec<f64>,
    var: Vec<f64>,
}

fn read_ref(name: &str) -> Img {
    let p = repo().join("refs").join(format!("{name}.exr"));
    let r = bslc_imageio::read_exr(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert_eq!((r.width, r.height), (W, H), "{name}: reference size");
    let m = r.to_rgb_interleaved().expect("R, G, B");
    let ch = |n: &str| r.channel(n).unwrap_or_else(|| panic!("{name}: no {n}")).data.clone();
    let (vr, vg, vb) = (ch("variance.R"), ch("variance.G"), ch("variance.B"));
    Img {
        mean: m.iter().map(|&v| v as f64).collect(),
        var: (0..vr.len())
            .flat_map(|i| [vr[i] as f64, vg[i] as f64, vb[i] as f64])
            .collect(),
    }
}

/// K independent renders through the integrator factory exactly as `--integrator NAME` builds
/// it (the scene's max_depth 12 carries over). Returns per-run (image, film variance of mean).
fn runs(
    alpha: &str,
    integrator: &str,
    cull: CullOverrides,
    k: u32,
    spp: u32,
    seed0: u64,
) -> Vec<(Vec<f32>, Vec<f32>)> {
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
    let ov = IntegratorOverrides {
        type_name: Some(integrator.to_string()),
        cull,
        ..Default::default()
    };
    (0..k)
        .map(|i| {
            let (mut integ, _) = create_integrator(&loaded.desc, loaded.integrator, &ov)
                .unwrap_or_else(|e| panic!("{}", e.message));
            let out = integ.render(
                &loaded.scene,
                Budget::Samples(spp),
                seed0 + 7919 * i as u64,
                |_| {},
            );
            (out.film.image(), out.film.variance_of_mean())
        })
        .collect()
}

/// Combines K runs: per-pixel mean; per-block variance of the mean from the run spread and from
/// the films; per-run image means.
struct Combined {
    mean: Vec<f64>,
    run_means: Vec<f64>,
    block_mean: Vec<f64>,
    block_var: Vec<f64>,
}

fn block_index(i: usize) -> usize {
    let px = i / 3;
    let (x, y) = (px % W, px / W);
    ((y / BLOCK) * (W / BLOCK) + x / BLOCK) * 3 + i % 3
}

const NB: usize = (W / BLOCK) * (H / BLOCK) * 3;

fn blocks(v: &[f64]) -> Vec<f64> {
    let mut b = vec![0.0; NB];
    for (i, &x) in v.iter().enumerate() {
        b[block_index(i)] += x / (BLOCK * BLOCK) as f64;
    }
    b
}

fn combine(rs: &[(Vec<f32>, Vec<f32>)]) -> Combined {
    let k = rs.len() as f64;
    let n = rs[0].0.len();
    let mut mean = vec![0.0; n];
    let mut film_var = vec![0.0; n];
    for (img, var) in rs {
        for i in 0..n {
            mean[i] += img[i] as f64 / k;
            film_var[i] += var[i] as f64 / (k * k);
        }
    }
    let run_blocks: Vec<Vec<f64>> = rs
        .iter()
        .map(|(img, _)| blocks(&img.iter().map(|&v| v as f64).collect::<Vec<_>>()))
        .collect();
    let block_mean = blocks(&mean);
    // Film estimate of a block mean's variance: pixels are independent under the box filter.
    let film_block_var: Vec<f64> = {
        let mut b = vec![0.0; NB];
        for (i, &v) in film_var.iter().enumerate() {
            b[block_index(i)] += v / ((BLOCK * BLOCK) as f64).powi(2);
        }
        b
    };
    let block_var = (0..NB)
        .map(|j| {
            let spread = run_blocks
                .iter()
                .map(|rb| (rb[j] - block_mean[j]).powi(2))
                .sum::<f64>()
                / (k - 1.0)
                / k;
            spread.max(film_block_var[j])
        })
        .collect();
    let run_means = rs
        .iter()
        .map(|(img, _)| img.iter().map(|&v| v as f64).sum::<f64>() / n as f64)
        .collect();
    Combined {
        mean,
        run_means,
        block_mean,
        block_var,
    }
}

/// Two-sided Šidák-corrected threshold |z| for `m` tests at family-wise `alpha`.
fn sidak_z(m: usize, alpha: f64) -> f64 {
    let a = 1.0 - (1.0 - alpha).powf(1.0 / m as f64);
    bslc_math::special::inverse_normal_cdf(1.0 - a / 2.0)
}

struct Verdict {
    ratio: f64,
    z: f64,
    detectable: f64,
    block_pass: f64,
    worst_block_z: f64,
}

/// Compares combined runs `a` with (mean, variance of mean) `b`.
fn verdict(a: &Combined, b: &Img) -> Verdict {
    let k = a.run_means.len() as f64;
    let m = a.run_means.iter().sum::<f64>() / k;
    let se_a = (a.run_means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1.0) / k).sqrt();
    let n = b.mean.len() as f64;
    let m_b = b.mean.iter().sum::<f64>() / n;
    let se_b = b.var.iter().sum::<f64>().sqrt() / n;
    let se = (se_a * se_a + se_b * se_b).sqrt();
    let ref_blocks = blocks(&b.mean);
    let ref_block_var: Vec<f64> = {
        let mut v = vec![0.0; NB];
        for (i, &x) in b.var.iter().enumerate() {
            v[block_index(i)] += x / ((BLOCK * BLOCK) as f64).powi(2);
        }
        v
    };
    let zt = sidak_z(NB, 0.01);
    let mut pass = 0;
    let mut worst: f64 = 0.0;
    let mut fails = Vec::new();
    for j in 0..NB {
        let s = (a.block_var[j] + ref_block_var[j]).sqrt();
        let d = a.block_mean[j] - ref_blocks[j];
        let z = if s > 0.0 {
            d / s
        } else if d == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        if z.abs() <= zt {
            pass += 1;
        } else {
            fails.push((j, z));
        }
        worst = worst.max(z.abs());
    }
    fails.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    for &(j, z) in fails.iter().take(8) {
        let (blk, c) = (j / 3, j % 3);
        eprintln!(
            "  failing block x {} y {} channel {c}: ours {:.5} ± {:.5}, reference {:.5} ± {:.5}, z {z:+.2}",
            BLOCK * (blk % (W / BLOCK)),
            BLOCK * (blk / (W / BLOCK)),
            a.block_mean[j],
            a.block_var[j].sqrt(),
            ref_blocks[j],
            ref_block_var[j].sqrt()
        );
    }
    debug_assert_eq!(a.mean.len(), b.mean.len());
    Verdict {
        ratio: m / m_b,
        z: (m - m_b) / se,
        detectable: 0.01 + 3.0 * se / m_b,
        block_pass: pass as f64 / NB as f64,
        worst_block_z: worst,
    }
}

/// Runs `integrator` at `alpha` and asserts agreement with the Mitsuba reference. `max_detectable`
/// bounds the test's own tolerance (1 % + 3 SE, relative) so that a vague test fails.
fn check(reference: &str, alpha: &str, integrator: &str, k: u32, spp: u32, max_detectable: f64) {
    let b = read_ref(reference);
    let t0 = std::time::Instant::now();
    // BSLC_SDG_SPP_SCALE multiplies the sample count (calibration runs only).
    let scale: u32 = std::env::var("BSLC_SDG_SPP_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let spp = spp * scale;
    let rs = runs(alpha, integrator, CullOverrides::default(), k, spp, 0x5eed);
    let a = combine(&rs);
    let v = verdict(&a, &b);
    eprintln!(
        "{integrator} at alpha {alpha} ({k} runs x {spp} spp, {:.0} s): mean ratio {:.4}, z {:+.2}, \
         tolerance (1 % + 3 SE) {:.2} %, blocks passing {:.1} % (worst |z| {:.2})",
        t0.elapsed().as_secs_f64(),
        v.ratio,
        v.z,
        100.0 * v.detectable,
        100.0 * v.block_pass,
        v.worst_block_z
    );
    assert!(
        v.detectable <= max_detectable,
        "{integrator} at alpha {alpha}: tolerance {:.2} % is above {:.2} %: too few samples to \
         mean anything",
        100.0 * v.detectable,
        100.0 * max_detectable
    );
    assert!(
        (v.ratio - 1.0).abs() <= v.detectable,
        "{integrator} at alpha {alpha}: image mean ratio {:.4} outside 1 ± {:.4} (z {:+.2})",
        v.ratio,
        v.detectable,
        v.z
    );
    assert!(
        v.block_pass >= 0.99,
        "{integrator} at alpha {alpha}: {:.1} % of 4x4 blocks pass (worst |z| {:.2})",
        100.0 * v.block_pass,
        v.worst_block_z
    );
}

// Budgets: K = 12 runs each; spp chosen so each case takes about 2-3 minutes on 2 cores in the
// dev profile (bdpt costs more per sample). The bounds on the tolerance are the measured
// tolerances with headroom (see the closing note of the issue for the measured figures).

#[test]
#[ignore = "long: about 2-3 minutes"]
fn bslc_alpha_1e3() {
    check("sdg_a1e3", "0.001", "bslc", 12, 192, 0.06);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn lvcbpt_alpha_1e3() {
    check("sdg_a1e3", "0.001", "lvcbpt", 12, 256, 0.06);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn bdpt_alpha_1e3() {
    check("sdg_a1e3", "0.001", "bdpt", 12, 192, 0.06);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn bslc_alpha_1e4() {
    check("sdg_a1e4", "0.0001", "bslc", 12, 192, 0.08);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn lvcbpt_alpha_1e4() {
    check("sdg_a1e4", "0.0001", "lvcbpt", 12, 256, 0.08);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn bdpt_alpha_1e4() {
    check("sdg_a1e4", "0.0001", "bdpt", 12, 192, 0.08);
}

/// The culling technique alone (weight 1) against the regular cache connections restricted to
/// the pairs culling can select (weight 1) at α = 1e-4: two independent estimators of the same
/// image part. C = 4096 so that the culling accepts ≈ 0.3 vertices per glossy eye vertex here
/// (at the default C the lobe of width α·d holds almost no cache vertex at 48×36, and both
/// images would be nearly empty). Same statistics as above, both sides from run spreads.
#[test]
#[ignore = "long: about 2 minutes"]
fn cull_only_matches_regular_class_alpha_1e4() {
    let cull = |t: &str| CullOverrides {
        c: Some(4096.0),
        technique: Some(t.to_string()),
        ..Default::default()
    };
    let a = combine(&runs("0.0001", "bslc", cull("cull_only"), 12, 64, 101));
    let b = combine(&runs(
        "0.0001",
        "bslc",
        cull("regular_cull_class"),
        12,
        64,
        202,
    ));
    // b as a reference: its variance of the mean from its run spread, per pixel.
    let kb = 12.0;
    let bm = &b.mean;
    let bvar: Vec<f64> = {
        // Per-pixel run spread is not kept; the block test below uses b's block variances, so
        // spread b's block variance evenly over its pixels (exact for the block sums used).
        let mut v = vec![0.0; bm.len()];
        for (i, x) in v.iter_mut().enumerate() {
            *x = b.block_var[block_index(i)] * (BLOCK * BLOCK) as f64;
        }
        v
    };
    let se_b = (b.run_means.iter().map(|x| {
        let m = b.run_means.iter().sum::<f64>() / kb;
        (x - m).powi(2)
    }))
    .sum::<f64>()
        / (kb - 1.0)
        / kb;
    let reference = Img {
        mean: bm.clone(),
        var: bvar,
    };
    let mut v = verdict(&a, &reference);
    // The image-mean SE of b is its run spread (the block-variance spread above over-counts it).
    let m_b = bm.iter().sum::<f64>() / bm.len() as f64;
    let m_a = a.run_means.iter().sum::<f64>() / 12.0;
    let se_a = a
        .run_means
        .iter()
        .map(|x| (x - m_a).powi(2))
        .sum::<f64>()
        / 11.0
        / 12.0;
    let se = (se_a + se_b).sqrt();
    v.z = (m_a - m_b) / se;
    v.detectable = 0.01 + 3.0 * se / m_b;
    eprintln!(
        "cull_only vs regular_cull_class at alpha 1e-4: means {m_a:.5} / {m_b:.5} (ratio {:.4}, z {:+.2}), \
         tolerance {:.2} %, blocks passing {:.1} % (worst |z| {:.2})",
        v.ratio,
        v.z,
        100.0 * v.detectable,
        100.0 * v.block_pass,
        v.worst_block_z
    );
    assert!(m_b > 1e-4, "the class is empty: {m_b}");
    assert!(v.detectable <= 0.15, "tolerance {:.2} %", 100.0 * v.detectable);
    assert!((v.ratio - 1.0).abs() <= v.detectable, "ratio {:.4}", v.ratio);
    assert!(v.block_pass >= 0.99, "blocks {:.1} %", 100.0 * v.block_pass);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn path_alpha_1e3() {
    check("sdg_a1e3", "0.001", "path", 12, 768, 0.06);
}

#[test]
#[ignore = "long: about 2-3 minutes"]
fn path_alpha_1e4() {
    check("sdg_a1e4", "0.0001", "path", 12, 768, 0.08);
}
