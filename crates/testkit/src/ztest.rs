//! Per-pixel Z-tests between images (Mitsuba 3's image-regression design): each pixel channel's
//! difference is divided by the standard error from the variance estimates, two-sided p-values are
//! compared with a Šidák-corrected level over all tested values, and a test passes when at least
//! `min_pass_fraction` of them pass and the image means agree within `mean_tolerance` (relative).
//!
//! Inputs are interleaved RGB: a mean image and the variance *of that mean* per channel (e.g. the
//! pass-variance divided by the number of passes), for one or both sides.

use crate::special::{normal_cdf, sidak};

/// Outcome of an image comparison.
#[derive(Clone, Debug)]
pub struct ZTestReport {
    pub tested: usize,
    pub passed: usize,
    /// Σ test / Σ reference over all channels, minus 1.
    pub mean_rel_diff: f64,
    /// Per-channel mean ratio test/reference − 1.
    pub channel_rel_diff: [f64; 3],
    pub level: f64,
    /// The worst |z| seen and its index (pixel·3 + channel).
    pub worst: (f64, usize),
}

impl ZTestReport {
    pub fn pass_fraction(&self) -> f64 {
        if self.tested == 0 {
            1.0
        } else {
            self.passed as f64 / self.tested as f64
        }
    }

    /// Whether the comparison passes the given thresholds.
    pub fn ok(&self, min_pass_fraction: f64, mean_tolerance: f64) -> bool {
        self.pass_fraction() >= min_pass_fraction && self.mean_rel_diff.abs() <= mean_tolerance
    }

    pub fn summary(&self) -> String {
        format!(
            "{}/{} values pass ({:.3} %), mean rel diff {:+.4} % (R {:+.3} %, G {:+.3} %, B {:+.3} %), worst |z| {:.2} at value {}",
            self.passed,
            self.tested,
            100.0 * self.pass_fraction(),
            100.0 * self.mean_rel_diff,
            100.0 * self.channel_rel_diff[0],
            100.0 * self.channel_rel_diff[1],
            100.0 * self.channel_rel_diff[2],
            self.worst.0,
            self.worst.1
        )
    }
}

/// Two-sample Z-test: `a` and `b` with variances of their means `var_a`, `var_b`. Values where both
/// variances are zero pass iff they agree to 1e-5 relative. `alpha` is the family-wise level before
/// the Šidák correction (Mitsuba uses 0.01).
pub fn compare(
    a: &[f32],
    var_a: &[f32],
    b: &[f32],
    var_b: Option<&[f32]>,
    alpha: f64,
) -> ZTestReport {
    assert_eq!(a.len(), b.len(), "image sizes differ");
    assert_eq!(a.len(), var_a.len());
    let n = a.len();
    let level = sidak(alpha, n.max(1));
    let mut passed = 0;
    let mut worst = (0.0f64, 0usize);
    let (mut sa, mut sb) = (0.0f64, 0.0f64);
    let mut ca = [0.0f64; 3];
    let mut cb = [0.0f64; 3];
    for i in 0..n {
        let (x, y) = (a[i] as f64, b[i] as f64);
        sa += x;
        sb += y;
        ca[i % 3] += x;
        cb[i % 3] += y;
        let v = var_a[i] as f64 + var_b.map(|v| v[i] as f64).unwrap_or(0.0);
        let d = x - y;
        let ok = if v > 0.0 {
            let z = d / v.sqrt();
            if z.abs() > worst.0 {
                worst = (z.abs(), i);
            }
            let p = 2.0 * (1.0 - normal_cdf(z.abs()));
            p > level
        } else {
            d.abs() <= 1e-5 * x.abs().max(y.abs()).max(1e-6)
        };
        if ok {
            passed += 1;
        }
    }
    let rel = |s: f64, t: f64| {
        if t != 0.0 {
            s / t - 1.0
        } else if s == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    };
    ZTestReport {
        tested: n,
        passed,
        mean_rel_diff: rel(sa, sb),
        channel_rel_diff: [rel(ca[0], cb[0]), rel(ca[1], cb[1]), rel(ca[2], cb[2])],
        level,
        worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_math::Pcg32;

    fn noisy(mean: &[f32], sd: f32, rng: &mut Pcg32) -> Vec<f32> {
        mean.iter()
            .map(|&m| {
                let u1 = rng.next_f32().max(1e-7);
                let u2 = rng.next_f32();
                let g = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos();
                m + sd * g
            })
            .collect()
    }

    #[test]
    fn equal_means_pass_and_biased_images_fail() {
        let mut rng = Pcg32::new(1, 1);
        let truth: Vec<f32> = (0..3 * 4096).map(|i| 1.0 + (i % 7) as f32 * 0.1).collect();
        let sd = 0.05f32;
        let var = vec![sd * sd; truth.len()];
        let a = noisy(&truth, sd, &mut rng);
        let b = noisy(&truth, sd, &mut rng);
        let r = compare(&a, &var, &b, Some(&var), 0.01);
        assert!(r.ok(0.99, 0.01), "{}", r.summary());
        // A 2 % bias shifts z by 0.02·1.3/0.07 ≈ 0.4 per value: pixel tests barely notice, the
        // mean test must.
        let biased: Vec<f32> = b.iter().map(|v| v * 1.02).collect();
        let r = compare(&a, &var, &biased, Some(&var), 0.01);
        assert!(!r.ok(0.99, 0.01), "{}", r.summary());
        // A large local error (10 sd on 5 % of values) fails the per-pixel fraction.
        let mut spotted = b.clone();
        for i in (0..spotted.len()).step_by(20) {
            spotted[i] += 10.0 * sd * std::f32::consts::SQRT_2;
        }
        let r = compare(&a, &var, &spotted, Some(&var), 0.01);
        assert!(r.pass_fraction() < 0.99, "{}", r.summary());
    }
}
