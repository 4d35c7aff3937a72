//! Kolmogorov–Smirnov goodness-of-fit tests (one-sample against a continuous CDF, two-sample)
//! with asymptotic p-values.
//!
//! * Statistic: `D = sup_x |F_n(x) − F(x)|` (one-sample) or `sup_x |F_n(x) − G_m(x)|`
//!   (two-sample), computed exactly from the sorted samples.
//! * p-value: the Kolmogorov limit law `Q(λ) = P(K > λ) = 2 Σ_{k≥1} (−1)^{k−1} e^{−2k²λ²}`, with
//!   Stephens' (1970) small-sample correction `λ = (√n_e + 0.12 + 0.11/√n_e) · D`, where `n_e = n`
//!   for one sample and `n m/(n + m)` for two samples. For λ < 1.18 the alternating series
//!   converges slowly, so there we use the Jacobi-theta form
//!   `1 − Q(λ) = √(2π)/λ Σ_{k≥1} e^{−(2k−1)²π²/(8λ²)}`.
//!
//! The asymptotic law assumes continuous distributions; samples quantised to f32 (2⁻²⁴ steps) are
//! fine for n ≪ 2²⁴. A NaN sample makes the test fail (D = 1, p = 0), so broken samplers cannot
//! pass silently.

/// Result of a KS test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KsResult {
    /// The KS distance D.
    pub statistic: f64,
    /// Asymptotic p-value (probability of a D at least this large under the null hypothesis).
    pub p_value: f64,
    /// Effective sample size `n_e` used for the p-value.
    pub n_eff: f64,
}

/// Kolmogorov survival function `Q(λ) = P(K > λ)`.
pub fn kolmogorov_q(lambda: f64) -> f64 {
    if lambda.is_nan() {
        return f64::NAN;
    }
    if lambda <= 0.0 {
        return 1.0;
    }
    if lambda < 1.18 {
        // Theta-function form of the CDF: terms fall off as e^{-(2k-1)² π²/(8λ²)}.
        let f = -std::f64::consts::PI * std::f64::consts::PI / (8.0 * lambda * lambda);
        let mut sum = 0.0;
        for k in 1..=8 {
            let j = (2 * k - 1) as f64;
            sum += (f * j * j).exp();
        }
        let cdf = (2.0 * std::f64::consts::PI).sqrt() / lambda * sum;
        (1.0 - cdf).clamp(0.0, 1.0)
    } else {
        let mut sum = 0.0;
        let mut sign = 1.0;
        for k in 1..=100 {
            let kf = k as f64;
            let term = (-2.0 * kf * kf * lambda * lambda).exp();
            sum += sign * term;
            if term < 1e-18 {
                break;
            }
            sign = -sign;
        }
        (2.0 * sum).clamp(0.0, 1.0)
    }
}

/// p-value for a KS distance `d` with effective sample size `n_eff` (Stephens' correction).
pub fn ks_p_value(d: f64, n_eff: f64) -> f64 {
    let sn = n_eff.sqrt();
    kolmogorov_q((sn + 0.12 + 0.11 / sn) * d)
}

fn sorted(samples: &[f64]) -> Option<Vec<f64>> {
    if samples.iter().any(|x| x.is_nan()) {
        return None;
    }
    let mut v = samples.to_vec();
    v.sort_by(f64::total_cmp);
    Some(v)
}

/// One-sample KS statistic of `samples` against the continuous CDF `cdf` (1 if any sample is NaN).
pub fn ks_statistic(samples: &[f64], cdf: impl Fn(f64) -> f64) -> f64 {
    let Some(v) = sorted(samples) else {
        return 1.0;
    };
    let n = v.len() as f64;
    let mut d: f64 = 0.0;
    for (i, &x) in v.iter().enumerate() {
        let f = cdf(x);
        if f.is_nan() {
            return 1.0;
        }
        // The empirical CDF jumps from i/n to (i+1)/n at x.
        d = d.max(f - i as f64 / n).max((i + 1) as f64 / n - f);
    }
    d
}

/// One-sample KS test against the continuous CDF `cdf`.
pub fn ks_one_sample(samples: &[f64], cdf: impl Fn(f64) -> f64) -> KsResult {
    let n = samples.len() as f64;
    let statistic = ks_statistic(samples, &cdf);
    let broken = samples.iter().any(|&x| x.is_nan() || cdf(x).is_nan());
    let p_value = if broken {
        0.0
    } else if samples.is_empty() {
        1.0
    } else {
        ks_p_value(statistic, n)
    };
    KsResult {
        statistic,
        p_value,
        n_eff: n,
    }
}

/// One-sample KS test against U[0, 1).
pub fn ks_uniform(samples: &[f64]) -> KsResult {
    ks_one_sample(samples, |x| x.clamp(0.0, 1.0))
}

/// Two-sample KS test (are `a` and `b` drawn from the same continuous distribution?).
pub fn ks_two_sample(a: &[f64], b: &[f64]) -> KsResult {
    let n_eff = if a.is_empty() || b.is_empty() {
        0.0
    } else {
        a.len() as f64 * b.len() as f64 / (a.len() + b.len()) as f64
    };
    let (Some(x), Some(y)) = (sorted(a), sorted(b)) else {
        return KsResult {
            statistic: 1.0,
            p_value: 0.0,
            n_eff,
        };
    };
    if x.is_empty() || y.is_empty() {
        return KsResult {
            statistic: 0.0,
            p_value: 1.0,
            n_eff,
        };
    }
    let (n, m) = (x.len() as f64, y.len() as f64);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < x.len() && j < y.len() {
        // Step past every copy of the smallest remaining value in both samples (ties).
        let t = x[i].min(y[j]);
        while i < x.len() && x[i] == t {
            i += 1;
        }
        while j < y.len() && y[j] == t {
            j += 1;
        }
        d = d.max((i as f64 / n - j as f64 / m).abs());
    }
    KsResult {
        statistic: d,
        p_value: ks_p_value(d, n_eff),
        n_eff,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_math::Pcg32;

    #[test]
    fn kolmogorov_q_matches_reference_values() {
        // Reference values from the series evaluated to 200 terms in double precision.
        let cases = [
            (0.3, 0.9999906941986655),
            (0.5, 0.9639452436648751),
            (1.0, 0.26999967167735456),
            (1.2, 0.11224966667072496),
            (1.3580986, 0.0500000106802808),
            (2.0, 0.0006709252557796953),
        ];
        for (l, q) in cases {
            let got = kolmogorov_q(l);
            assert!((got - q).abs() < 1e-12, "Q({l}) = {got}, want {q}");
        }
        // The two branches agree at the switch point.
        let (a, b) = (kolmogorov_q(1.18 - 1e-12), kolmogorov_q(1.18 + 1e-12));
        assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        assert_eq!(kolmogorov_q(0.0), 1.0);
    }

    #[test]
    fn statistic_of_tiny_samples_is_exact() {
        // One sample at 0.5 against U[0,1): D = 0.5.
        assert!((ks_statistic(&[0.5], |x| x) - 0.5).abs() < 1e-15);
        // Two samples at 0.25 and 0.75: D = 0.25.
        assert!((ks_statistic(&[0.75, 0.25], |x| x) - 0.25).abs() < 1e-15);
        // Disjoint samples: two-sample D = 1.
        assert_eq!(ks_two_sample(&[0.0, 0.1], &[0.5, 0.6]).statistic, 1.0);
        assert_eq!(ks_uniform(&[0.1, f64::NAN]).p_value, 0.0);
    }

    #[test]
    fn uniform_samples_pass_and_shifted_samples_fail() {
        let mut rng = Pcg32::new(1234, 7);
        let n = 20_000;
        let u: Vec<f64> = (0..n).map(|_| rng.next_f64()).collect();
        let r = ks_uniform(&u);
        // Fixed seed; under H0 p < 1e-3 happens with probability 1e-3.
        assert!(r.p_value > 1e-3, "{r:?}");
        // A 2 % shift is 2.8 standard deviations of D·√n … with n = 20000, D ≈ 0.02 ⇒ λ ≈ 2.8.
        let shifted: Vec<f64> = u.iter().map(|x| (x * 0.98 + 0.02).min(1.0)).collect();
        let r = ks_uniform(&shifted);
        assert!(r.p_value < 1e-4, "{r:?}");
    }

    #[test]
    fn two_sample_detects_difference() {
        let mut rng = Pcg32::new(99, 3);
        let a: Vec<f64> = (0..5000).map(|_| rng.next_f64()).collect();
        let b: Vec<f64> = (0..7000).map(|_| rng.next_f64()).collect();
        let r = ks_two_sample(&a, &b);
        assert!(r.p_value > 1e-3, "{r:?}");
        // Squared uniforms (Beta(1/2, 1)) differ from uniforms by D = 1/4 at x = 1/4.
        let c: Vec<f64> = (0..5000).map(|_| rng.next_f64().powi(2)).collect();
        let r = ks_two_sample(&a, &c);
        assert!((r.statistic - 0.25).abs() < 0.04, "{r:?}");
        assert!(r.p_value < 1e-10, "{r:?}");
    }
}
