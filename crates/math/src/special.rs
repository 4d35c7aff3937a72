//! Special functions in f64: erf, erfc, the standard normal CDF and its inverse, and the Šidák
//! correction (used by the Beckmann microfacet sampler, pixel filters, `bslc compare --ztest` and
//! the statistical test harness; one copy for all).

/// erfc in f64 (Taylor series of erf for |x| < 2.5, [`continued_fraction`] above; ~1e-15).
pub fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.5 {
        return 1.0 - erf_series(x);
    }
    // erfc x = e^{−x²}/√π · 1/(x + 1/2/(x + 1/(x + 3/2/(x + …)))).
    let f = continued_fraction(x, |n| (n as f64 * 0.5, x), 1e-16, 200);
    (-x * x).exp() / (f * std::f64::consts::PI.sqrt())
}

/// The continued fraction b₀ + a₁/(b₁ + a₂/(b₂ + …)) by the modified Lentz method (Numerical
/// Recipes §5.2): `term(n)` gives (aₙ, bₙ) for n = 1, 2, …; stops once a term changes the value
/// by less than the relative `eps`, or after `max_terms − 1` terms. One copy for erfc here and the
/// incomplete gamma function of bslc-testkit.
pub fn continued_fraction(
    b0: f64,
    term: impl Fn(usize) -> (f64, f64),
    eps: f64,
    max_terms: usize,
) -> f64 {
    // Lentz's substitute for a zero denominator.
    const TINY: f64 = 1e-300;
    let guard = |v: f64| if v.abs() < TINY { TINY } else { v };
    let mut f = guard(b0);
    let mut c = f;
    let mut d = 0.0;
    for n in 1..max_terms {
        let (a, b) = term(n);
        d = 1.0 / guard(b + a * d);
        c = guard(b + a / c);
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < eps {
            break;
        }
    }
    f
}

/// erf by its Maclaurin series (used for |x| < 2.5, where it converges in < 60 terms).
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    for n in 1..200 {
        term *= -x2 / n as f64;
        let t = term / (2 * n + 1) as f64;
        sum += t;
        if t.abs() < 1e-17 * sum.abs() {
            break;
        }
    }
    sum * 2.0 / std::f64::consts::PI.sqrt()
}

/// erf in f64.
pub fn erf(x: f64) -> f64 {
    if x.abs() < 2.5 {
        erf_series(x)
    } else {
        1.0 - erfc(x)
    }
}

/// Standard normal CDF Φ(x).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// Šidák-corrected per-test significance for `m` tests with family-wise significance `alpha`:
/// 1 − (1 − α)^(1/m).
pub fn sidak(alpha: f64, m: usize) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / m.max(1) as f64)
}

/// Inverse standard normal CDF (Acklam's approximation, relative error 1.15e-9, then one Newton
/// step on erfc).
pub fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let mut x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - 0.02425 {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    };
    let e = 0.5 * erfc(-x * std::f64::consts::FRAC_1_SQRT_2) - p;
    let dens = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    if dens > 0.0 {
        x -= e / dens;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed forms: the golden ratio 1 + 1/(1 + 1/(1 + …)) and √2 = 1 + 1/(2 + 1/(2 + …)),
    /// and erfc against values to 16 digits on both sides of the series/fraction switch. (The
    /// fraction's value is a product of ~40 rounded factors here, hence 1e-13 rather than 1 ulp.)
    #[test]
    fn continued_fraction_and_erfc_match_closed_forms() {
        let phi = continued_fraction(1.0, |_| (1.0, 1.0), 1e-16, 200);
        assert!((phi - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-13, "{phi}");
        let sqrt2 = continued_fraction(1.0, |_| (1.0, 2.0), 1e-16, 200);
        assert!((sqrt2 - 2f64.sqrt()).abs() < 1e-13, "{sqrt2}");
        // erfc(2) = 4.677734981047266e-3 (series: 1 − erf loses ~3 digits to cancellation),
        // erfc(3) = 2.209049699858544e-5 (the fraction).
        for (x, want, tol) in [
            (2.0, 4.677_734_981_047_266e-3, 1e-12),
            (3.0, 2.209_049_699_858_544e-5, 1e-14),
        ] {
            let got = erfc(x);
            assert!(((got - want) / want).abs() < tol, "erfc({x}) = {got}");
        }
    }
}
