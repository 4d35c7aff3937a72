//! Special functions for the statistical tests, all in `f64`:
//! log-gamma (Lanczos approximation, g = 7, 9 terms), the regularised incomplete gamma functions
//! P(a, x) and Q(a, x) (series for x < a + 1, Lentz's continued fraction otherwise, evaluated by
//! `bslc_math::special::continued_fraction`; Numerical Recipes §6.2 structure), the χ² CDF /
//! survival function built on them, erf / erfc (as P(½, x²) / Q(½, x²), so they keep relative
//! precision in the tails), the standard normal CDF and its inverse (Acklam's rational
//! approximation refined by one Halley step on erfc).
//!
//! Accuracy target: 1e-10 relative or better over the arguments the tests use (checked against
//! closed forms in the unit tests below: Q(n, x) = e^{-x} Σ_{k<n} x^k/k! for integer n, and
//! erfc for half-integer shapes).

use bslc_math::special::continued_fraction;
use std::f64::consts::PI;

/// ln Γ(x) for x > 0 (Lanczos, g = 7; relative error ≈ 1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_93,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_13,
        -176.615_029_162_140_59,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_571_6e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection keeps the approximation in its accurate range.
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Series for P(a, x), converges quickly for x < a + 1.
fn gamma_p_series(a: f64, x: f64) -> f64 {
    let mut ap = a;
    let mut sum = 1.0 / a;
    let mut del = sum;
    for _ in 0..10_000 {
        ap += 1.0;
        del *= x / ap;
        sum += del;
        if del.abs() < sum.abs() * 1e-17 {
            break;
        }
    }
    sum * (-x + a * x.ln() - ln_gamma(a)).exp()
}

/// Continued fraction for Q(a, x), converges quickly for x ≥ a + 1:
/// Q = e^{−x} x^a / Γ(a) · 1/(b₀ + a₁/(b₁ + …)) with b_i = x + 1 − a + 2i, a_i = −i (i − a).
fn gamma_q_cf(a: f64, x: f64) -> f64 {
    let b0 = x + 1.0 - a;
    let term = |i: usize| {
        let i = i as f64;
        (-i * (i - a), b0 + 2.0 * i)
    };
    (-x + a * x.ln() - ln_gamma(a)).exp() / continued_fraction(b0, term, 1e-16, 10_000)
}

/// Regularised lower incomplete gamma P(a, x) = γ(a, x)/Γ(a), a > 0, x ≥ 0.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x < a + 1.0 {
        gamma_p_series(a, x)
    } else {
        1.0 - gamma_q_cf(a, x)
    }
}

/// Regularised upper incomplete gamma Q(a, x) = 1 − P(a, x), computed directly in the tail.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x < a + 1.0 {
        1.0 - gamma_p_series(a, x)
    } else {
        gamma_q_cf(a, x)
    }
}

/// CDF of the χ² distribution with `dof` degrees of freedom.
pub fn chi2_cdf(x: f64, dof: f64) -> f64 {
    gamma_p(0.5 * dof, 0.5 * x)
}

/// Survival function (p-value) of the χ² distribution: P(X ≥ x).
pub fn chi2_sf(x: f64, dof: f64) -> f64 {
    gamma_q(0.5 * dof, 0.5 * x)
}

/// erf, erfc, Φ, its inverse and the Šidák correction are shared with the renderer (the
/// `bslc compare` binary uses them at run time, so they live in `bslc_math::special`).
pub use bslc_math::special::{erf, erfc, inverse_normal_cdf, normal_cdf, sidak};

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn ln_gamma_matches_factorials() {
        let mut f = 1.0f64;
        for n in 1..60u32 {
            // Γ(n) = (n−1)!
            assert!(rel(ln_gamma(n as f64).exp(), f) < 1e-12 || n == 1, "n={n}");
            f *= n as f64;
        }
        // Γ(1/2) = √π
        assert!(rel(ln_gamma(0.5), 0.5 * PI.ln()) < 1e-13);
    }

    #[test]
    fn incomplete_gamma_matches_poisson_sums() {
        // Q(n, x) = e^{-x} Σ_{k<n} x^k / k! for integer n.
        for n in [1u32, 2, 3, 5, 10, 25, 60] {
            for x in [0.1f64, 0.7, 1.0, 3.3, 8.0, 20.0, 55.0, 90.0] {
                let mut term = (-x).exp();
                let mut q = 0.0;
                for k in 0..n {
                    if k > 0 {
                        term *= x / k as f64;
                    }
                    q += term;
                }
                let got = gamma_q(n as f64, x);
                assert!(
                    (got - q).abs() <= 1e-10 * q.max(1e-300) || (got - q).abs() < 1e-300,
                    "Q({n},{x}) = {got} vs {q}"
                );
                let p = gamma_p(n as f64, x);
                assert!((p - (1.0 - q)).abs() < 1e-12, "P({n},{x})");
            }
        }
    }

    #[test]
    fn erf_and_normal_values() {
        // Reference values (17 significant digits) of erf/erfc.
        assert!(rel(erf(0.5), 0.520_499_877_813_046_5) < 1e-13);
        assert!(rel(erf(1.0), 0.842_700_792_949_714_9) < 1e-13);
        assert!(rel(erfc(3.0), 2.209_049_699_858_544e-5) < 1e-11);
        assert!(rel(erfc(6.0), 2.151_973_671_249_891_3e-17) < 1e-10);
        assert!(rel(erf(-0.3), -0.328_626_759_459_127_4) < 1e-13);
        // χ²(1) at the 95 % quantile 3.841458820694124.
        assert!((chi2_cdf(3.841_458_820_694_124, 1.0) - 0.95).abs() < 1e-12);
        // χ²(k=2): CDF = 1 − e^{−x/2}.
        assert!(rel(chi2_sf(7.0, 2.0), (-3.5f64).exp()) < 1e-12);
        for p in [1e-12, 1e-6, 0.001, 0.02, 0.3, 0.5, 0.77, 0.98, 0.999_999] {
            let x = inverse_normal_cdf(p);
            assert!(rel(normal_cdf(x), p) < 1e-10, "p={p}");
        }
        assert!(inverse_normal_cdf(0.5).abs() < 1e-15);
        assert!((inverse_normal_cdf(0.975) - 1.959_963_984_540_054).abs() < 1e-12);
        assert!((sidak(0.01, 1) - 0.01).abs() < 1e-15);
        assert!((1.0 - (1.0 - sidak(0.01, 50)).powi(50) - 0.01).abs() < 1e-14);
    }
}
