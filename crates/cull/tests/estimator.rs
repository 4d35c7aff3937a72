//! docs/algorithm.md §d.8: single-eye-vertex estimator expectation over a frozen light cache.
//!
//! `F = Σ_{accepted y} contrib_y / P(z, y)` must have mean `Σ_y contrib_y` (z-test at 4σ with σ
//! estimated from the M trials), the mean accepted count must be `Σ_y P(z, y)` (4σ), and with
//! `C → ∞` (P ≡ 1 wherever q > 0) `F` equals the sum deterministically.

mod common;

use bslc_cull::{accept_prob, CullBvh, CullStats, EyeLobe, RandomVariant};
use bslc_math::{hash_u64, Pcg32};
use common::{c_for_target, median_topology, refraction_pair, surface_points};
use glam::Vec3;

struct Cache {
    pts: Vec<Vec3>,
    contrib: Vec<f64>,
    lobe: EyeLobe,
    c: f32,
}

/// 2000 light vertices around an eye vertex at the origin with n = +z (a few below the tangent
/// plane, which get P = 0 and contrib 0: other techniques cover them). `kind` 0: contrib ∝ q/d²
/// times a random factor; kind 1: random contrib on every vertex with P ≥ 1e-3 (0 elsewhere).
fn cache(kind: u32, seed: u64) -> Cache {
    cache_with(kind, seed, Lobe::Isotropic)
}

/// The lobe of [`cache_with`].
#[derive(Clone, Copy)]
enum Lobe {
    Isotropic,
    /// (α_u, α_v), α_u along x.
    Anisotropic(f32, f32),
    /// (α, η): rough-dielectric transmission refracting toward the target.
    Transmission(f32, f32),
}

/// As [`cache`] with another lobe aimed at the same vertex.
fn cache_with(kind: u32, seed: u64, lobe: Lobe) -> Cache {
    let mut rng = Pcg32::new(seed, 4);
    let pts: Vec<Vec3> = surface_points(2000, 4, &mut rng)
        .into_iter()
        .map(|p| {
            Vec3::new(
                p.x,
                p.y,
                p.z.abs() * 0.5 + 0.2 - 0.3 * (p.x > 7.5) as i32 as f32,
            )
        })
        .collect();
    // Normal +z, view direction chosen so that the mirror direction points at one vertex.
    let target = pts[7];
    let r = target.normalize();
    let v = 2.0 * r.z * Vec3::Z - r;
    let lobe = match lobe {
        Lobe::Isotropic => EyeLobe::new(Vec3::ZERO, Vec3::Z, v, 0.05, 0.9),
        Lobe::Anisotropic(au, av) => {
            EyeLobe::new_anisotropic(Vec3::ZERO, Vec3::Z, Vec3::X, v, au, av, 0.9)
        }
        Lobe::Transmission(alpha, eta) => {
            let (n, v) = refraction_pair(&mut rng, r.as_dvec3(), eta as f64, 0.9).unwrap();
            EyeLobe::new_transmission(Vec3::ZERO, n.as_vec3(), v.as_vec3(), alpha, eta, 0.9)
        }
    }
    .unwrap();
    // Aim for Σ P ≈ 20 accepted connections.
    let c1 = c_for_target(&lobe, target, 1.0);
    let sum1: f64 = pts.iter().map(|&y| accept_prob(&lobe, y, c1) as f64).sum();
    let c = c1 * (20.0 / sum1) as f32;
    let contrib = pts
        .iter()
        .map(|&y| {
            let p = accept_prob(&lobe, y, c) as f64;
            let u = 0.5 + rng.next_f64();
            match kind {
                0 => {
                    let d = y.as_dvec3() - lobe.z.as_dvec3();
                    u * lobe.q(d.normalize()) / d.length_squared()
                }
                _ => {
                    if p >= 1e-3 {
                        u
                    } else {
                        0.0
                    }
                }
            }
        })
        .collect();
    Cache {
        pts,
        contrib,
        lobe,
        c,
    }
}

fn bvh_for(pts: &[Vec3], xi: Option<&[f32]>) -> CullBvh {
    let (nodes, idx) = median_topology(pts, 4);
    CullBvh::from_topology(&nodes, &idx, pts, xi).unwrap()
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (x.len() as f64 - 1.0);
    (m, (v / x.len() as f64).sqrt())
}

fn check(cache: &Cache, variant: RandomVariant, trials: usize) {
    let truth: f64 = cache.contrib.iter().sum();
    let sum_p: f64 = cache
        .pts
        .iter()
        .map(|&y| accept_prob(&cache.lobe, y, cache.c) as f64)
        .sum();
    let fixed = bvh_for(&cache.pts, None);
    let mut rng = Pcg32::new(5, 5);
    let (mut est, mut cnt) = (Vec::with_capacity(trials), Vec::with_capacity(trials));
    for t in 0..trials {
        let mut f = 0.0f64;
        let mut k = 0.0f64;
        let mut stats = CullStats::default();
        let mut on = |i: u32, p: f32| {
            f += cache.contrib[i as usize] / p as f64;
            k += 1.0;
        };
        if variant == RandomVariant::Precomputed {
            // Fresh per-vertex numbers every trial (the precomputed scheme is unbiased per draw).
            let xi: Vec<f32> = (0..cache.pts.len()).map(|_| rng.next_f32()).collect();
            let bvh = bvh_for(&cache.pts, Some(&xi));
            bvh.cull(&cache.lobe, cache.c, variant, 0, true, &mut stats, &mut on);
        } else {
            let key = hash_u64(&[0xe57, t as u64]);
            fixed.cull(
                &cache.lobe,
                cache.c,
                variant,
                key,
                true,
                &mut stats,
                &mut on,
            );
        }
        est.push(f);
        cnt.push(k);
    }
    let (m, sd) = mean_sd(&est);
    assert!(
        (m - truth).abs() < 4.0 * sd,
        "{variant:?}: mean {m} vs truth {truth} (σ {sd})"
    );
    let (mc, sdc) = mean_sd(&cnt);
    assert!(
        (mc - sum_p).abs() < 4.0 * sdc,
        "{variant:?}: mean count {mc} vs ΣP {sum_p} (σ {sdc})"
    );
    // Relative precision actually achieved, so the test is not vacuous.
    assert!(
        sd < 0.05 * truth,
        "{variant:?}: σ {sd} too large for truth {truth}"
    );
}

#[test]
fn estimator_is_unbiased_semi_stratified() {
    for kind in 0..2 {
        check(&cache(kind, 1), RandomVariant::SemiStratified, 20_000);
    }
}

#[test]
fn estimator_is_unbiased_non_stratified() {
    for kind in 0..2 {
        check(&cache(kind, 2), RandomVariant::NonStratifiedF64, 10_000);
        check(&cache(kind, 3), RandomVariant::NonStratifiedF32, 10_000);
    }
}

#[test]
fn estimator_is_unbiased_precomputed() {
    check(&cache(0, 4), RandomVariant::Precomputed, 3000);
}

/// Anisotropic lobes (docs/algorithm.md §b.8, ratios 10 and 100) and transmission lobes
/// (§b.9, into and out of glass).
#[test]
fn estimator_is_unbiased_anisotropic_and_transmission() {
    let lobes = [
        Lobe::Anisotropic(0.01, 0.1),
        Lobe::Anisotropic(0.1, 0.001),
        Lobe::Transmission(0.05, 1.5),
        Lobe::Transmission(0.05, 1.0 / 1.5),
    ];
    for (k, lobe) in lobes.into_iter().enumerate() {
        for kind in 0..2 {
            let c = cache_with(kind, 20 + k as u64, lobe);
            check(&c, RandomVariant::SemiStratified, 20_000);
        }
    }
}

#[test]
fn infinite_c_gives_the_exact_sum() {
    let cache = cache(0, 6);
    let bvh = bvh_for(&cache.pts, None);
    let truth: f64 = cache.contrib.iter().sum();
    let visible = cache
        .pts
        .iter()
        .filter(|&&y| accept_prob(&cache.lobe, y, 1.0) > 0.0)
        .count() as u64;
    assert!(
        visible < cache.pts.len() as u64,
        "want some vertices below the plane"
    );
    for c in [f32::INFINITY, 1e30] {
        for v in [
            RandomVariant::SemiStratified,
            RandomVariant::NonStratifiedF64,
        ] {
            for t in 0..3u64 {
                let mut f = 0.0f64;
                let mut stats = CullStats::default();
                bvh.cull(&cache.lobe, c, v, t, true, &mut stats, |i, p| {
                    assert_eq!(p, 1.0);
                    f += cache.contrib[i as usize] / p as f64;
                });
                assert_eq!(stats.accepted, visible);
                assert!((f - truth).abs() <= 1e-12 * truth, "{f} vs {truth}");
            }
        }
    }
}

/// Heavy tier: ten times the trials on more caches (run with `--ignored`).
#[test]
#[ignore = "long: estimator expectation, ten times the trials (< 1 min)"]
fn heavy_estimator_many_trials() {
    for seed in 10..14 {
        for kind in 0..2 {
            check(&cache(kind, seed), RandomVariant::SemiStratified, 200_000);
            check(&cache(kind, seed), RandomVariant::NonStratifiedF64, 100_000);
        }
    }
}
