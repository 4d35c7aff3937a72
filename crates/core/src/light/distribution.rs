//! Piecewise-constant distributions over f32 CDFs: the one CDF inversion ([`pick_cdf`]) that
//! triangle selection on mesh emitters, environment-map sampling and light selection share, the
//! 1-D distribution over a mesh's triangles and the 2-D distribution over an environment map's
//! texels.
//!
//! Every probability here is the step `cdf[i] − cdf[i−1]` of the f32 CDF that is inverted, not
//! the normalised weight it came from: the two differ for bins whose share is near the CDF's
//! float spacing, and sampling and density must agree on the probability actually used.

use bslc_math::Vec2;

/// Inverts a normalised f32 CDF: the bin containing `u` and `u` rescaled to [0, 1) within it
/// (0.5 for an empty bin, which only a `u` outside [0, 1) can select).
#[inline]
pub(crate) fn pick_cdf(cdf: &[f32], u: f32) -> (usize, f32) {
    // The first i with cdf[i] > u: then cdf[i−1] ≤ u < cdf[i] (the clamp only matters for u ≥ 1,
    // outside the contract).
    let i = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
    let lo = if i == 0 { 0.0 } else { cdf[i - 1] };
    let hi = cdf[i];
    let ur = if hi > lo {
        ((u - lo) / (hi - lo)).clamp(0.0, 1.0 - f32::EPSILON)
    } else {
        0.5
    };
    (i, ur)
}

/// Probability of bin `i` of a normalised CDF: the step that [`pick_cdf`] selects it with.
#[inline]
pub(crate) fn cdf_step(cdf: &[f32], i: usize) -> f32 {
    let lo = if i == 0 { 0.0 } else { cdf[i - 1] };
    cdf[i] - lo
}

/// Sampling distribution over a mesh's triangles (proportional to area).
#[derive(Clone, Debug, Default)]
pub struct AreaDistribution {
    cdf: Vec<f32>,
    pub total_area: f32,
}

impl AreaDistribution {
    pub(crate) fn new(areas: &[f32]) -> AreaDistribution {
        let mut cdf = Vec::with_capacity(areas.len());
        let mut acc = 0.0f64;
        for &a in areas {
            acc += a as f64;
            cdf.push(acc as f32);
        }
        let total = acc as f32;
        if total > 0.0 {
            cdf.iter_mut().for_each(|c| *c /= total);
        }
        AreaDistribution {
            cdf,
            total_area: total,
        }
    }

    /// A single piece of the given area (an analytic shape sampled by its own parametrisation).
    pub(crate) fn single(total_area: f32) -> AreaDistribution {
        AreaDistribution {
            cdf: vec![1.0],
            total_area,
        }
    }

    /// Picks a triangle and rescales `u` for reuse.
    #[inline]
    pub(crate) fn sample(&self, u: f32) -> (usize, f32) {
        pick_cdf(&self.cdf, u)
    }
}

/// A 2-D piecewise-constant distribution (rows × columns), for environment maps.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    w: usize,
    h: usize,
    /// Per row: conditional CDF over columns (w entries, normalised).
    cond_cdf: Vec<f32>,
    /// Marginal CDF over rows.
    marg_cdf: Vec<f32>,
}

impl Distribution2D {
    pub(crate) fn new(weights: &[f32], w: usize, h: usize) -> Distribution2D {
        let mut cond_cdf = vec![0.0f32; w * h];
        let mut row_sums = vec![0.0f64; h];
        for y in 0..h {
            let mut acc = 0.0f64;
            for x in 0..w {
                acc += weights[y * w + x].max(0.0) as f64;
                cond_cdf[y * w + x] = acc as f32;
            }
            row_sums[y] = acc;
            for x in 0..w {
                cond_cdf[y * w + x] = if acc > 0.0 {
                    (cond_cdf[y * w + x] as f64 / acc) as f32
                } else {
                    (x + 1) as f32 / w as f32
                };
            }
        }
        let total: f64 = row_sums.iter().sum();
        let mut marg_cdf = vec![0.0f32; h];
        let mut acc = 0.0f64;
        for y in 0..h {
            acc += row_sums[y];
            marg_cdf[y] = if total > 0.0 {
                (acc / total) as f32
            } else {
                (y + 1) as f32 / h as f32
            };
        }
        Distribution2D {
            w,
            h,
            cond_cdf,
            marg_cdf,
        }
    }

    /// Continuous sample in [0,1)² and the probability of its cell.
    pub(crate) fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (y, uy) = pick_cdf(&self.marg_cdf, u.y);
        let row = &self.cond_cdf[y * self.w..(y + 1) * self.w];
        let (x, ux) = pick_cdf(row, u.x);
        let p = cdf_step(&self.marg_cdf, y) * cdf_step(row, x);
        (
            Vec2::new(Self::in_cell(x, ux, self.w), Self::in_cell(y, uy, self.h)),
            p,
        )
    }

    /// (i + t)/n, kept strictly inside cell i: for t near 1 the division rounds up to (i + 1)/n,
    /// which [`Self::cell_pmf`] would attribute to the next cell.
    #[inline]
    fn in_cell(i: usize, t: f32, n: usize) -> f32 {
        let x = (i as f32 + t) / n as f32;
        let hi = (i + 1) as f32 / n as f32;
        if x < hi && ((x * n as f32) as usize) <= i {
            x
        } else {
            // The largest float below hi that still maps to cell i.
            let mut y = f32::from_bits(hi.to_bits() - 1);
            while y > 0.0 && (y * n as f32) as usize > i {
                y = f32::from_bits(y.to_bits() - 1);
            }
            y
        }
    }

    /// The probability of the cell containing `uv` (the density of [`Self::sample`] per cell).
    pub(crate) fn cell_pmf(&self, uv: Vec2) -> f32 {
        let x = ((uv.x * self.w as f32) as usize).min(self.w - 1);
        let y = ((uv.y * self.h as f32) as usize).min(self.h - 1);
        let row = &self.cond_cdf[y * self.w..(y + 1) * self.w];
        cdf_step(&self.marg_cdf, y) * cdf_step(row, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sampling a cell and looking the sample's uv up again gives the same cell probability.
    #[test]
    fn distribution2d_sample_and_cell_pmf_agree() {
        let (w, h) = (16, 8);
        let weights: Vec<f32> = (0..w * h)
            .map(|i| 0.01 + ((i * 37) % 11) as f32 * (i % 3) as f32)
            .collect();
        let d = Distribution2D::new(&weights, w, h);
        let mut rng = bslc_math::Pcg32::new(3, 4);
        for _ in 0..10_000 {
            let u = Vec2::new(rng.next_f32(), rng.next_f32());
            let (uv, p) = d.sample(u);
            let q = d.cell_pmf(uv);
            assert!((p - q).abs() <= 1e-6 * p, "u {u:?} uv {uv:?}: {p} vs {q}");
        }
    }
}
