//! Property tests of the pure BPT MIS functions (`integrator::bdpt::mis`) on random synthetic
//! paths: partition of unity, recursive = explicit, and zero weight through delta vertices, for
//! both heuristics and with arbitrary count factors including random extra (culling) counts;
//! with vertex merging (`vcm`): the same over connections and merges together.

use bslc_core::integrator::bdpt::mis::{
    merge_valid, technique_valid, weight_explicit, weight_recursive, Heuristic, MisVertex, Tech,
    VcmPath,
};
use bslc_math::Pcg32;

/// Log-uniform positive value in [lo, hi].
fn log_uniform(rng: &mut Pcg32, lo: f32, hi: f32) -> f32 {
    (lo.ln() + (hi.ln() - lo.ln()) * rng.next_f32()).exp()
}

struct Synthetic {
    v: Vec<MisVertex>,
    counts: Vec<f32>,
    light_delta: bool,
}

/// A random path of 1..=10 edges: positive pdfs over 4 decades, ~25 % delta vertices (never the
/// camera), counts like LVC-BPT (hit 1, NEE ratio, n_VC, N_L) plus random extra counts on the
/// regular connection techniques (some of them 0).
fn random_path(rng: &mut Pcg32, delta_prob: f32) -> Synthetic {
    let k = 1 + rng.next_below(10) as usize;
    let mut v: Vec<MisVertex> = (0..=k)
        .map(|_| MisVertex {
            fwd: log_uniform(rng, 1e-2, 1e2),
            rev: log_uniform(rng, 1e-2, 1e2),
            delta: rng.next_f32() < delta_prob,
        })
        .collect();
    v[k].delta = false;
    let n_vc = log_uniform(rng, 0.1, 10.0);
    let n_l = log_uniform(rng, 1.0, 1e3);
    let counts = (0..=k)
        .map(|j| {
            if j == k {
                n_l
            } else if j == 0 {
                1.0
            } else if j == 1 {
                log_uniform(rng, 0.5, 2.0)
            } else {
                let extra = if rng.next_f32() < 0.3 {
                    0.0
                } else {
                    log_uniform(rng, 1e-3, 1e3)
                };
                n_vc + extra
            }
        })
        .collect();
    Synthetic {
        v,
        counts,
        light_delta: rng.next_f32() < 0.2,
    }
}

#[test]
fn weights_sum_to_one_both_heuristics_with_delta_vertices() {
    let mut rng = Pcg32::new(11, 3);
    let mut paths_with_valid = 0;
    for h in [Heuristic::Balance, Heuristic::Power] {
        for _ in 0..5000 {
            let p = random_path(&mut rng, 0.25);
            let k = p.v.len() - 1;
            let any_valid = (0..=k).any(|s| technique_valid(&p.v, s, p.light_delta));
            let sum: f64 = (0..=k)
                .map(|s| weight_explicit(&p.v, &p.counts, s, p.light_delta, h) as f64)
                .sum();
            if any_valid {
                paths_with_valid += 1;
                assert!((sum - 1.0).abs() < 1e-5, "{h:?} k={k}: Σw = {sum}");
            } else {
                assert_eq!(sum, 0.0);
            }
            let sum_r: f64 = (0..=k)
                .map(|s| weight_recursive(&p.v, &p.counts, s, p.light_delta, h) as f64)
                .sum();
            if any_valid {
                assert!((sum_r - 1.0).abs() < 1e-4, "{h:?} k={k}: Σw_rec = {sum_r}");
            }
        }
    }
    // The generator must mostly produce paths that some technique can sample.
    assert!(paths_with_valid > 8000, "{paths_with_valid}");
}

#[test]
fn recursive_equals_explicit() {
    let mut rng = Pcg32::new(12, 5);
    let mut compared = 0;
    for h in [Heuristic::Balance, Heuristic::Power] {
        for _ in 0..5000 {
            let p = random_path(&mut rng, 0.2);
            let k = p.v.len() - 1;
            for s in 0..=k {
                let e = weight_explicit(&p.v, &p.counts, s, p.light_delta, h);
                let r = weight_recursive(&p.v, &p.counts, s, p.light_delta, h);
                // Relative to the weight, with an absolute floor for weights ~0 where f32
                // round-off of the denominators dominates.
                let tol = 1e-5 * e.abs().max(1e-3);
                assert!(
                    (e - r).abs() <= tol,
                    "{h:?} k={k} s={s}: explicit {e} recursive {r}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 50_000);
}

#[test]
fn techniques_through_delta_vertices_have_zero_weight() {
    let mut rng = Pcg32::new(13, 7);
    let mut zeroed = 0;
    for h in [Heuristic::Balance, Heuristic::Power] {
        for _ in 0..3000 {
            let p = random_path(&mut rng, 0.35);
            let k = p.v.len() - 1;
            for s in 0..=k {
                let endpoint_delta = if s == 0 {
                    p.v[0].delta || p.light_delta
                } else {
                    p.v[s - 1].delta || p.v[s].delta
                };
                if endpoint_delta {
                    zeroed += 1;
                    assert_eq!(weight_explicit(&p.v, &p.counts, s, p.light_delta, h), 0.0);
                    assert_eq!(weight_recursive(&p.v, &p.counts, s, p.light_delta, h), 0.0);
                } else {
                    assert!(weight_explicit(&p.v, &p.counts, s, p.light_delta, h) > 0.0);
                }
            }
        }
    }
    assert!(zeroed > 1000, "{zeroed}");
}

/// Changing one technique's extra count changes the weights of *all* valid techniques of the path
/// consistently (the extra term is part of every denominator) and the explicit and recursive forms
/// agree on the result.
#[test]
fn extra_count_enters_every_weight() {
    let mut rng = Pcg32::new(14, 9);
    let mut checked = 0;
    let mut strictly = 0;
    for _ in 0..2000 {
        let mut p = random_path(&mut rng, 0.0);
        let k = p.v.len() - 1;
        if k < 4 {
            continue;
        }
        let j = 2 + rng.next_below((k - 2) as u32) as usize; // 2 ≤ j ≤ k−1
        let before: Vec<f32> = (0..=k)
            .map(|s| weight_explicit(&p.v, &p.counts, s, p.light_delta, Heuristic::Balance))
            .collect();
        p.counts[j] += 100.0;
        for (s, &before_s) in before.iter().enumerate() {
            let after = weight_explicit(&p.v, &p.counts, s, p.light_delta, Heuristic::Balance);
            let rec = weight_recursive(&p.v, &p.counts, s, p.light_delta, Heuristic::Balance);
            assert!((after - rec).abs() <= 1e-5 * after.max(1e-3));
            if s == j {
                assert!(after > before_s);
            } else if before_s > 0.0 {
                assert!(after <= before_s, "s={s} j={j}: {before_s} -> {after}");
                if after < before_s {
                    strictly += 1;
                }
            }
        }
        checked += 1;
    }
    assert!(checked > 500);
    assert!(strictly > 2 * checked, "{strictly} of {checked}");
}

/// A 2-edge path x_0 (light), x_1, x_2 (camera) and its counts: p_0 = rev0·rev1·rev2 = 0.5,
/// p_1 = fwd0·rev1·rev2 = 0.125, p_2 = fwd0·fwd1·rev2 = 1.5.
fn hand_path() -> ([MisVertex; 3], [f32; 3]) {
    let m = |fwd, rev| MisVertex {
        fwd,
        rev,
        delta: false,
    };
    ([m(0.5, 2.0), m(3.0, 0.25), m(0.0, 1.0)], [1.0, 1.5, 4.0])
}

/// The balance weight equals the closed form n_s p_s / Σ n_j p_j on a hand-made 2-edge path.
#[test]
fn balance_weight_matches_hand_computation() {
    let (v, c) = hand_path();
    // p_0 = rev0·rev1·rev2 = 0.5, p_1 = fwd0·rev1·rev2 = 0.125, p_2 = fwd0·fwd1·rev2 = 1.5.
    let p = [0.5f64, 0.125, 1.5];
    let total: f64 = (0..3).map(|j| c[j] as f64 * p[j]).sum();
    for s in 0..3 {
        let e = weight_explicit(&v, &c, s, false, Heuristic::Balance) as f64;
        assert!((e - c[s] as f64 * p[s] / total).abs() < 1e-7, "s={s}");
        let pw: f64 = (0..3).map(|j| (c[j] as f64 * p[j]).powi(2)).sum();
        let e2 = weight_explicit(&v, &c, s, false, Heuristic::Power) as f64;
        assert!(
            (e2 - (c[s] as f64 * p[s]).powi(2) / pw).abs() < 1e-7,
            "s={s}"
        );
    }
}

/// Every technique of a path with merging: the connection techniques 0..=k and merges at 1..k−1.
fn vcm_techniques(k: usize) -> impl Iterator<Item = Tech> {
    (0..=k)
        .map(Tech::Connect)
        .chain((1..k.max(1)).map(Tech::Merge))
}

/// With merging (η over 6 decades, with the culling-like extra counts of `random_path`), the
/// weights of all connection and merge techniques sum to 1, the recursive form (what `vcm`
/// evaluates) equals the explicit one, merges at delta vertices get weight 0, and merging takes
/// weight from the connections (a path only merging can sample gets all of it).
#[test]
fn vcm_weights_sum_to_one_and_recursive_equals_explicit() {
    let mut rng = Pcg32::new(15, 11);
    let (mut with_merge, mut compared, mut merge_weight_total) = (0, 0, 0.0f64);
    for h in [Heuristic::Balance, Heuristic::Power] {
        for _ in 0..5000 {
            let p = random_path(&mut rng, 0.25);
            let k = p.v.len() - 1;
            let eta = log_uniform(&mut rng, 1e-3, 1e3);
            let any_valid = (0..=k).any(|s| technique_valid(&p.v, s, p.light_delta))
                || (1..k).any(|j| merge_valid(&p.v, j));
            let vp = VcmPath {
                v: &p.v,
                counts: &p.counts,
                eta,
                light_delta: p.light_delta,
            };
            let mut sum = 0.0f64;
            let mut sum_r = 0.0f64;
            for t in vcm_techniques(k) {
                let e = vp.weight_explicit(t, h);
                let r = vp.weight_recursive(t, h);
                let tol = 1e-5 * e.abs().max(1e-3);
                assert!((e - r).abs() <= tol, "{h:?} k={k} {t:?}: {e} vs {r}");
                compared += 1;
                if let Tech::Merge(j) = t {
                    if p.v[j].delta {
                        assert_eq!(e, 0.0);
                        assert_eq!(r, 0.0);
                    } else {
                        assert!(e > 0.0, "{t:?}");
                    }
                    merge_weight_total += e as f64;
                }
                sum += e as f64;
                sum_r += r as f64;
            }
            if any_valid {
                assert!((sum - 1.0).abs() < 1e-5, "{h:?} k={k}: Σw = {sum}");
                assert!((sum_r - 1.0).abs() < 1e-4, "{h:?} k={k}: Σw_rec = {sum_r}");
                if (1..k).any(|j| merge_valid(&p.v, j)) {
                    with_merge += 1;
                }
            } else {
                assert_eq!(sum, 0.0);
            }
        }
    }
    assert!(with_merge > 5000, "{with_merge}");
    assert!(compared > 60_000, "{compared}");
    assert!(merge_weight_total > 1000.0, "{merge_weight_total}");
}

/// η = 0 reproduces the connection-only weights bit for bit (what makes `vcm` with `mode = vc`
/// the `lvcbpt` estimator), and the merge weight matches the closed form η p→_j p_j / Σ on a
/// hand-made path.
#[test]
fn vcm_without_merging_is_lvcbpt_and_matches_hand_computation() {
    let mut rng = Pcg32::new(16, 13);
    for _ in 0..2000 {
        let p = random_path(&mut rng, 0.25);
        let k = p.v.len() - 1;
        let vp = VcmPath {
            v: &p.v,
            counts: &p.counts,
            eta: 0.0,
            light_delta: p.light_delta,
        };
        for s in 0..=k {
            for h in [Heuristic::Balance, Heuristic::Power] {
                let a = weight_recursive(&p.v, &p.counts, s, p.light_delta, h);
                let b = vp.weight_recursive(Tech::Connect(s), h);
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
    }
    // x_0 (light), x_1, x_2 (camera): p_0 = 0.5, p_1 = 0.125, p_2 = 1.5 as above; merge at x_1:
    // η·p→_1·p_1 = η·3·0.125.
    let (v, c) = hand_path();
    let vp = VcmPath {
        v: &v,
        counts: &c,
        eta: 0.7,
        light_delta: false,
    };
    let terms = [0.5, 1.5 * 0.125, 4.0 * 1.5, 0.7 * 3.0 * 0.125];
    let total: f64 = terms.iter().sum();
    let w = vp.weight_explicit(Tech::Merge(1), Heuristic::Balance) as f64;
    assert!((w - terms[3] / total).abs() < 1e-7, "{w}");
    let w1 = vp.weight_recursive(Tech::Connect(1), Heuristic::Balance) as f64;
    assert!((w1 - terms[1] / total).abs() < 1e-6, "{w1}");
}
