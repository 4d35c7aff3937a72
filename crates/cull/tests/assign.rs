//! docs/algorithm.md §d.2: the top-down random-number assignment on random unbalanced trees.
//!
//! * semi-stratified: every vertex's ξ_y is U[0,1) (KS per vertex), each node's value is the
//!   minimum over its subtree (exact), the root minimum is below 1/N;
//! * non-stratified (f64): vertices are iid uniform (KS per vertex, pairwise correlations ≈ 0),
//!   the root value is Beta(1, N);
//! * precomputed: node values are subtree minima of the given numbers.
//!
//! Thresholds: per-vertex KS p > 1e-4 (≈100 tests per run ⇒ family-wise false alarm ≈ 1 %); the
//! correlation bound 5/√M is five standard deviations of a null correlation estimate.

mod common;

use bslc_cull::{min_iid_cdf, CullBvh, RandomVariant};
use bslc_math::{hash_u64, Pcg32};
use bslc_testkit::ks::{ks_one_sample, ks_uniform};
use common::{random_topology, surface_points};

const TRIALS: usize = 4000;

fn random_bvh(n: usize, seed: u64, collapse: u32, xi: Option<&[f32]>) -> CullBvh {
    let mut rng = Pcg32::new(seed, 77);
    let pts = surface_points(n, 2, &mut rng);
    let (nodes, idx) = random_topology(n, &mut rng, 8);
    CullBvh::from_topology_with(&nodes, &idx, &pts, xi, collapse).unwrap()
}

/// Per-trial vertex values indexed [trial][original index] and root values.
fn draws(bvh: &CullBvh, variant: RandomVariant, seed: u64) -> (Vec<Vec<f32>>, Vec<f32>) {
    let n = bvh.len();
    let mut all = Vec::with_capacity(TRIALS);
    let mut roots = Vec::with_capacity(TRIALS);
    for t in 0..TRIALS {
        let mut xs = vec![f32::NAN; n];
        let mut root = f32::NAN;
        bvh.assign(
            variant,
            hash_u64(&[seed, t as u64]),
            |slots, m| {
                if slots.start == 0 && slots.end as usize == n {
                    root = m;
                }
            },
            |i, x| xs[i as usize] = x,
        );
        assert!(xs.iter().all(|x| !x.is_nan()), "a vertex got no number");
        all.push(xs);
        roots.push(root);
    }
    (all, roots)
}

fn check_node_minima(bvh: &CullBvh, variant: RandomVariant, key: u64) {
    let slot_of: Vec<u32> = {
        let mut s = vec![0u32; bvh.len()];
        for (slot, v) in bvh.vertices().iter().enumerate() {
            s[v.index as usize] = slot as u32;
        }
        s
    };
    let mut by_slot = vec![f32::NAN; bvh.len()];
    let mut node_vals = Vec::new();
    bvh.assign(
        variant,
        key,
        |slots, m| node_vals.push((slots, m)),
        |i, x| by_slot[slot_of[i as usize] as usize] = x,
    );
    assert_eq!(node_vals.len(), bvh.node_count());
    for (r, m) in node_vals {
        assert!(!r.is_empty());
        let mn = by_slot[r.start as usize..r.end as usize]
            .iter()
            .fold(f32::INFINITY, |a, &b| a.min(b));
        assert_eq!(
            m, mn,
            "node {r:?}: value {m} vs subtree min {mn} ({variant:?})"
        );
    }
}

#[test]
fn semi_stratified_vertices_are_uniform_and_root_below_one_over_n() {
    for (k, &n) in [1usize, 2, 5, 17, 33].iter().enumerate() {
        for collapse in [0, 4] {
            let bvh = random_bvh(n, 10 + k as u64, collapse, None);
            let (all, roots) = draws(&bvh, RandomVariant::SemiStratified, 1000 + k as u64);
            for i in 0..n {
                let s: Vec<f64> = all.iter().map(|x| x[i] as f64).collect();
                let r = ks_uniform(&s);
                assert!(
                    r.p_value > 1e-4,
                    "N={n} collapse={collapse} vertex {i}: {r:?}"
                );
            }
            let bound = 1.0 / n as f64 * (1.0 + 1.2e-7);
            assert!(roots.iter().all(|&m| (m as f64) < bound), "N = {n}");
            // Root = minimum over all vertices in every draw.
            for (x, &root) in all.iter().zip(&roots) {
                assert_eq!(x.iter().fold(f32::INFINITY, |a, &b| a.min(b)), root);
            }
        }
    }
}

#[test]
fn node_values_are_subtree_minima() {
    for (k, &n) in [3usize, 17, 64, 200].iter().enumerate() {
        let mut rng = Pcg32::new(5 + k as u64, 1);
        let xi: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
        for collapse in [0, 4] {
            let bvh = random_bvh(n, 40 + k as u64, collapse, Some(&xi));
            for t in 0..20u64 {
                for v in [
                    RandomVariant::SemiStratified,
                    RandomVariant::NonStratifiedF32,
                    RandomVariant::NonStratifiedF64,
                ] {
                    check_node_minima(&bvh, v, hash_u64(&[k as u64, t]));
                }
            }
            check_node_minima(&bvh, RandomVariant::Precomputed, 0);
            // Precomputed numbers are passed through unchanged.
            bvh.assign(
                RandomVariant::Precomputed,
                0,
                |_, _| {},
                |i, x| assert_eq!(x, xi[i as usize]),
            );
        }
    }
}

#[test]
fn non_stratified_vertices_are_iid_uniform() {
    for (k, &n) in [2usize, 9, 17].iter().enumerate() {
        let bvh = random_bvh(n, 60 + k as u64, 0, None);
        let (all, roots) = draws(&bvh, RandomVariant::NonStratifiedF64, 2000 + k as u64);
        for i in 0..n {
            let s: Vec<f64> = all.iter().map(|x| x[i] as f64).collect();
            let r = ks_uniform(&s);
            assert!(r.p_value > 1e-4, "N={n} vertex {i}: {r:?}");
        }
        let r = ks_one_sample(&roots.iter().map(|&m| m as f64).collect::<Vec<_>>(), |x| {
            min_iid_cdf(x, n as f64)
        });
        assert!(r.p_value > 1e-4, "N={n} root vs Beta(1,N): {r:?}");
        let bound = 5.0 / (TRIALS as f64).sqrt();
        for i in 0..n {
            for j in i + 1..n {
                let rho = correlation(&all, i, j);
                assert!(rho.abs() < bound, "N={n} pair ({i},{j}): ρ = {rho}");
            }
        }
    }
}

#[test]
fn semi_stratified_is_negatively_correlated() {
    // Partial stratification: pairs are negatively correlated on average, so the variance of the sum
    // is below the iid value N/12. With M = 4000 draws the relative standard error of a variance
    // estimate is ≈ √(2/M) = 2.2 %; we require a reduction of more than 10 %.
    let n = 33;
    let bvh = random_bvh(n, 90, 0, None);
    let (all, _) = draws(&bvh, RandomVariant::SemiStratified, 3000);
    let sums: Vec<f64> = all
        .iter()
        .map(|x| x.iter().map(|&v| v as f64).sum())
        .collect();
    let mean = sums.iter().sum::<f64>() / TRIALS as f64;
    let var = sums.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (TRIALS as f64 - 1.0);
    assert!(
        var < 0.9 * n as f64 / 12.0,
        "var(sum) = {var}, iid {}",
        n as f64 / 12.0
    );
    assert!((mean - n as f64 / 2.0).abs() < 5.0 * (var / TRIALS as f64).sqrt());
}

fn correlation(all: &[Vec<f32>], i: usize, j: usize) -> f64 {
    let m = all.len() as f64;
    let (mut si, mut sj, mut sii, mut sjj, mut sij) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for x in all {
        let (a, b) = (x[i] as f64, x[j] as f64);
        si += a;
        sj += b;
        sii += a * a;
        sjj += b * b;
        sij += a * b;
    }
    let cov = sij / m - si / m * sj / m;
    let vi = sii / m - (si / m).powi(2);
    let vj = sjj / m - (sj / m).powi(2);
    cov / (vi * vj).sqrt()
}

/// Heavy tier: larger random trees, per-vertex KS with 4e4 draws (run with `--ignored`).
#[test]
#[ignore = "long: larger trees, per-vertex KS with 4e4 draws (a few s)"]
fn heavy_semi_stratified_marginals() {
    for (k, &n) in [64usize, 200].iter().enumerate() {
        let bvh = random_bvh(n, 500 + k as u64, 4, None);
        let trials = 40_000;
        let mut cols = vec![Vec::with_capacity(trials); n];
        for t in 0..trials {
            bvh.assign(
                RandomVariant::SemiStratified,
                hash_u64(&[77, t as u64]),
                |_, _| {},
                |i, x| cols[i as usize].push(x as f64),
            );
        }
        for (i, col) in cols.iter().enumerate() {
            let r = ks_uniform(col);
            // n ≤ 200 tests per tree: p > 1e-5 keeps the family-wise false alarm ≈ 0.2 %.
            assert!(r.p_value > 1e-5, "N={n} vertex {i}: {r:?}");
        }
    }
}
