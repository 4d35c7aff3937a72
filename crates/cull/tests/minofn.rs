//! docs/algorithm.md §d.1: minimum-of-N numbers against Beta(1, N); precision of the expm1/log1p form;
//! ξ/N uniform on [0, 1/N); empirical minima match both forms.
//!
//! KS thresholds: fixed seeds; under H0 a p-value below 1e-3 has probability 1e-3 per test.

use bslc_cull::{min_iid_cdf, min_iid_f32, min_iid_f64, min_stratified};
use bslc_math::Pcg32;
use bslc_testkit::ks::{ks_one_sample, ks_two_sample, ks_uniform};

const NS: [f64; 5] = [1.0, 2.0, 10.0, 1e3, 1e6];

#[test]
fn f64_inverse_cdf_is_beta_1_n() {
    for (k, &n) in NS.iter().enumerate() {
        let mut rng = Pcg32::new(100 + k as u64, 1);
        let s: Vec<f64> = (0..20_000)
            .map(|_| min_iid_f64(rng.next_f64(), n))
            .collect();
        let r = ks_one_sample(&s, |x| min_iid_cdf(x, n));
        assert!(r.p_value > 1e-3, "N = {n}: {r:?}");
    }
}

#[test]
fn naive_f32_inverse_cdf_is_fine_for_small_n_and_broken_for_large_n() {
    for (k, &n) in NS[..4].iter().enumerate() {
        let mut rng = Pcg32::new(200 + k as u64, 1);
        let s: Vec<f64> = (0..20_000)
            .map(|_| min_iid_f32(rng.next_f32(), n as u32) as f64)
            .collect();
        let r = ks_one_sample(&s, |x| min_iid_cdf(x, n));
        assert!(r.p_value > 1e-3, "N = {n}: {r:?}");
    }
    // N = 1e6: (1−ξ)^{1/N} rounds to 1 for ξ ≲ N·2⁻²⁵ ≈ 3 %, so ~3 % of the minima are exactly 0
    // and the rest sit on a 6e-8 grid (relative step 6 %): the talk's single-precision artefact.
    let mut rng = Pcg32::new(299, 1);
    let s: Vec<f64> = (0..20_000)
        .map(|_| min_iid_f32(rng.next_f32(), 1_000_000) as f64)
        .collect();
    let zeros = s.iter().filter(|&&x| x == 0.0).count() as f64 / s.len() as f64;
    assert!(zeros > 0.01, "zero fraction {zeros}");
    let r = ks_one_sample(&s, |x| min_iid_cdf(x, 1e6));
    assert!(r.p_value < 1e-6, "artefact not reproduced: {r:?}");
}

#[test]
fn f64_form_is_accurate_at_one_million() {
    let n = 1e6;
    // Small ξ: m = ξ/N · (1 + ξ (N−1)/(2N) + O(ξ²)); for ξ ≤ 1e-6 the truncation is < 1e-12 relative.
    let mut xi = 1e-300f64;
    while xi <= 1e-6 {
        let m = min_iid_f64(xi, n);
        let approx = xi / n * (1.0 + xi * (n - 1.0) / (2.0 * n));
        assert!(m > 0.0, "underflow at ξ = {xi}");
        assert!(
            (m - approx).abs() <= 1e-12 * approx,
            "ξ = {xi}: {m} vs {approx}"
        );
        xi *= 3.7;
    }
    // Whole range: the CDF round trip F(m(ξ)) = ξ to 1e-10 relative (F is well conditioned here).
    for i in 1..2000 {
        let xi = 1.0 - (i as f64 / 2000.0).powi(6);
        let m = min_iid_f64(xi, n);
        let back = min_iid_cdf(m, n);
        assert!((back - xi).abs() <= 1e-10 * xi, "ξ = {xi}: F(m) = {back}");
    }
    // The smallest nonzero 53-bit uniform does not underflow; ξ = 0 gives exactly 0.
    assert!(min_iid_f64(2f64.powi(-53), 1e6) > 0.0);
    assert!(min_iid_f64(2f64.powi(-53), 1e12) > 0.0);
    assert_eq!(min_iid_f64(0.0, 1e6), 0.0);
    // The naive f64 form loses everything at ξ = 1e-10 (1 − ξ keeps only 6 digits of ξ, and the
    // 1e-6 power of it cancels against 1): show that the fix matters.
    let naive = 1.0 - (1.0f64 - 1e-10).powf(1e-6);
    let good = min_iid_f64(1e-10, 1e6);
    assert!((naive - good).abs() > 1e-3 * good, "{naive} vs {good}");
}

#[test]
fn stratified_min_is_uniform_in_lowest_stratum() {
    for &n in &[1u32, 7, 1000, 1_000_000] {
        let mut rng = Pcg32::new(n as u64, 5);
        let s: Vec<f32> = (0..20_000)
            .map(|_| min_stratified(rng.next_f32(), n))
            .collect();
        assert!(s
            .iter()
            .all(|&m| (m as f64) < 1.0 / n as f64 * (1.0 + 1.2e-7)));
        let scaled: Vec<f64> = s.iter().map(|&m| m as f64 * n as f64).collect();
        let r = ks_uniform(&scaled);
        assert!(r.p_value > 1e-3, "N = {n}: {r:?}");
    }
}

#[test]
fn empirical_minima_match_both_forms() {
    let trials = 4000;
    for &n in &[10usize, 1000] {
        let mut rng = Pcg32::new(7 + n as u64, 9);
        let emp: Vec<f64> = (0..trials)
            .map(|_| (0..n).map(|_| rng.next_f64()).fold(1.0, f64::min))
            .collect();
        let inv: Vec<f64> = (0..trials)
            .map(|_| min_iid_f64(rng.next_f64(), n as f64))
            .collect();
        let r = ks_two_sample(&emp, &inv);
        assert!(r.p_value > 1e-3, "iid N = {n}: {r:?}");
        let r = ks_one_sample(&emp, |x| min_iid_cdf(x, n as f64));
        assert!(r.p_value > 1e-3, "iid N = {n} vs Beta: {r:?}");
        // 1D-stratified: one value per stratum [k/N, (k+1)/N).
        let emp_s: Vec<f64> = (0..trials)
            .map(|_| {
                (0..n)
                    .map(|k| (k as f64 + rng.next_f64()) / n as f64)
                    .fold(1.0, f64::min)
            })
            .collect();
        let inv_s: Vec<f64> = (0..trials)
            .map(|_| min_stratified(rng.next_f32(), n as u32) as f64)
            .collect();
        let r = ks_two_sample(&emp_s, &inv_s);
        assert!(r.p_value > 1e-3, "stratified N = {n}: {r:?}");
    }
}
