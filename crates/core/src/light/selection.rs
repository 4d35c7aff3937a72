//! Light selection: which emitter a light subpath or a next-event estimate starts from, with
//! probability proportional to an estimate of its emitted power.

use super::distribution::{cdf_step, pick_cdf};
use super::Light;

/// Light selection proportional to emitted power (pbrt's `PowerLightSampler`). The pmf of light
/// i is the step cdf[i] − cdf[i−1] of the f32 CDF that [`LightSelection::sample`] inverts, not the
/// normalised power: for lights whose share is near the CDF's float spacing the two differ by
/// large factors (a share below half an ulp of its CDF entry is never sampled at all), and every
/// MIS weight and NEE estimate divides by the probability actually used.
#[derive(Clone, Debug, Default)]
pub struct LightSelection {
    /// Normalised, non-decreasing, last entry exactly 1.
    cdf: Vec<f32>,
    /// pmf[i] = cdf[i] − cdf[i−1] (f32), the exact probability that `sample` picks i.
    pmf: Vec<f32>,
}

impl LightSelection {
    pub fn by_power(lights: &[Light], scene_radius: f32) -> LightSelection {
        let powers: Vec<f64> = lights
            .iter()
            .map(|l| l.power(scene_radius) as f64)
            .collect();
        LightSelection::from_weights(&powers)
    }

    /// Selection proportional to `weights` (non-finite or negative entries count as 0; all zero:
    /// uniform).
    pub fn from_weights(weights: &[f64]) -> LightSelection {
        let mut p: Vec<f64> = weights
            .iter()
            .map(|&w| if w.is_finite() && w > 0.0 { w } else { 0.0 })
            .collect();
        let total: f64 = p.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            p.iter_mut().for_each(|v| *v = 1.0);
        }
        let total: f64 = p.iter().sum();
        let mut acc = 0.0f64;
        let mut cdf: Vec<f32> = p
            .iter()
            .map(|v| {
                acc += v / total;
                (acc as f32).min(1.0)
            })
            .collect();
        // The last entry must be exactly 1 so that every u in [0, 1) falls into a step of the
        // CDF: u ≥ cdf[last] < 1 would otherwise be clamped to the last light with a probability
        // the steps do not record. Trailing zero-weight lights keep a zero step.
        if let Some(last) = p.iter().rposition(|&v| v > 0.0) {
            cdf[last..].iter_mut().for_each(|c| *c = 1.0);
        }
        let pmf = (0..cdf.len()).map(|i| cdf_step(&cdf, i)).collect();
        LightSelection { cdf, pmf }
    }

    /// Picks a light for u in [0, 1); returns (index, probability, rescaled u).
    #[inline]
    pub fn sample(&self, u: f32) -> Option<(u32, f32, f32)> {
        if self.cdf.is_empty() {
            return None;
        }
        // The bin's step is the pmf (both are cdf[i] − cdf[i−1] in f32), so the rescaled u of
        // the shared inversion is the one this selection needs; an empty step is never picked
        // for u in [0, 1).
        let (i, ur) = pick_cdf(&self.cdf, u);
        let p = self.pmf[i];
        if !(p > 0.0) {
            return None;
        }
        Some((i as u32, p, ur))
    }

    #[inline]
    pub fn pmf(&self, light: u32) -> f32 {
        self.pmf.get(light as usize).copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Powers spanning 15 decades: f64-normalised shares and the f32 CDF steps disagree (the
    /// smallest shares are below the CDF's float spacing near 1). The pmf must be the CDF step,
    /// the exact preimage of each light under `sample` must be [cdf[i−1], cdf[i]), and the
    /// sampled frequencies must match the pmf.
    #[test]
    fn light_selection_pmf_is_the_f32_cdf_step() {
        let powers = [1e-9, 2.5e5, 3e-8, 1.0, 0.0, 7.3e-3, 1e6, 4e-2, 1e-12, 0.0];
        let sel = LightSelection::from_weights(&powers);
        let total: f64 = powers.iter().sum();
        let mut disagree = 0;
        for (i, &power) in powers.iter().enumerate() {
            let lo = if i == 0 { 0.0 } else { sel.cdf[i - 1] };
            let step = sel.cdf[i] - lo;
            assert_eq!(sel.pmf(i as u32), step, "light {i}");
            if (power / total) as f32 != step {
                disagree += 1;
            }
            if step > 0.0 {
                // Exact preimage: the first and last f32 of the step select i, with pmf step.
                let last = f32::from_bits(sel.cdf[i].to_bits() - 1);
                for u in [lo, last] {
                    let (j, p, ur) = sel.sample(u).expect("lights");
                    assert_eq!((j as usize, p), (i, step), "u {u}");
                    assert!((0.0..1.0).contains(&ur));
                }
                // The neighbours on either side belong to other lights.
                if lo > 0.0 {
                    let below = f32::from_bits(lo.to_bits() - 1);
                    assert_ne!(sel.sample(below).expect("lights").0 as usize, i);
                }
                if sel.cdf[i] < 1.0 {
                    assert_ne!(sel.sample(sel.cdf[i]).expect("lights").0 as usize, i);
                }
            }
        }
        // The chosen powers must exercise the difference (else this test could not fail before).
        assert!(disagree >= 3, "only {disagree} lights disagree");
        assert_eq!(*sel.cdf.last().expect("lights"), 1.0);
        // Zero-power lights and shares far below the spacing are never selected, with pmf 0.
        for i in [4usize, 8, 9] {
            assert_eq!(sel.pmf(i as u32), 0.0, "light {i}");
        }
        // Sampled frequencies on a fine uniform grid (every multiple of 2^-24 in [0, 1), the
        // resolution of the samplers' f32 uniforms): the count of grid points in a step
        // [lo, hi) with lo, hi multiples of 2^-24 is exactly step · 2^24; steps that are
        // not are below 2^-24 off.
        let n = 1u32 << 24;
        let mut counts = vec![0u64; powers.len()];
        for k in 0..n {
            let (i, p, _) = sel.sample(k as f32 / n as f32).expect("lights");
            assert_eq!(p, sel.pmf(i));
            counts[i as usize] += 1;
        }
        for (i, &c) in counts.iter().enumerate() {
            let expected = sel.pmf(i as u32) as f64 * n as f64;
            assert!(
                (c as f64 - expected).abs() <= 1.0,
                "light {i}: {c} grid points vs pmf·2^24 = {expected}"
            );
        }
    }
}
