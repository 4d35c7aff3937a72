//! Error metrics of an image against a reference, as `bslc compare` reports them (its module
//! docs define them): MSE, relMSE, robust relMSE, mean ratios, and Mitsuba's per-pixel and block
//! Z-test of agreement. Kept here, apart from the command line, so that every front end (the CLI,
//! the Python package) computes the same numbers from the same code.
//!
//! Errors are messages (`error: ...`) naming the image by the label the caller passes.

use crate::Image;

/// ε of relMSE.
pub const REL_EPS: f64 = 0.01;

/// Side of the blocks of the block Z-test.
pub const ZTEST_BLOCK: usize = 8;

/// Result of the agreement test (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct ZTest {
    pub tested: usize,
    pub pass_fraction: f64,
    pub worst_z: f64,
    pub block_tested: usize,
    pub block_pass_fraction: f64,
    /// (mean x − mean r) / mean r.
    pub mean_rel_diff: f64,
    /// z of the difference of the image means.
    pub mean_z: f64,
}

/// Two-sided Šidák-corrected Z-test over value pairs (x, r, var_x + var_r).
fn ztest_values(vals: &[(f64, f64, f64)]) -> (usize, f64, f64) {
    use bslc_math::special::{normal_cdf, sidak};
    let level = sidak(0.01, vals.len().max(1));
    let mut passed = 0;
    let mut worst = 0.0f64;
    for &(x, r, v) in vals {
        let ok = if v > 0.0 {
            let z = (x - r) / v.sqrt();
            worst = worst.max(z.abs());
            2.0 * (1.0 - normal_cdf(z.abs())) > level
        } else {
            (x - r).abs() <= 1e-5 * x.abs().max(r.abs()).max(1e-6)
        };
        passed += ok as usize;
    }
    (vals.len(), passed as f64 / vals.len().max(1) as f64, worst)
}

/// The agreement test of `img` (variance planes `var`) against `reference` (`ref_var`).
pub fn ztest(img: &Rgb, var: &[Vec<f64>; 3], reference: &Rgb, ref_var: &[Vec<f64>; 3]) -> ZTest {
    let (w, h) = (img.width, img.height);
    let mut vals = Vec::with_capacity(3 * w * h);
    let (bw, bh) = (w.div_ceil(ZTEST_BLOCK), h.div_ceil(ZTEST_BLOCK));
    let mut blocks = vec![(0.0, 0.0, 0.0); 3 * bw * bh];
    let (mut sx, mut sr, mut sv) = (0.0, 0.0, 0.0);
    for y in 0..h {
        for x in 0..w {
            let p = y * w + x;
            let b = (y / ZTEST_BLOCK) * bw + x / ZTEST_BLOCK;
            for c in 0..3 {
                let (a, r) = (img.planes[c][p], reference.planes[c][p]);
                let v = var[c][p] + ref_var[c][p];
                vals.push((a, r, v));
                let e = &mut blocks[3 * b + c];
                e.0 += a;
                e.1 += r;
                e.2 += v;
                sx += a;
                sr += r;
                sv += v;
            }
        }
    }
    let (tested, pass_fraction, worst_z) = ztest_values(&vals);
    let (block_tested, block_pass_fraction, _) = ztest_values(&blocks);
    ZTest {
        tested,
        pass_fraction,
        worst_z,
        block_tested,
        block_pass_fraction,
        mean_rel_diff: if sr != 0.0 { sx / sr - 1.0 } else { 0.0 },
        mean_z: if sv > 0.0 { (sx - sr) / sv.sqrt() } else { 0.0 },
    }
}

/// The `variance.R/G/B` planes of an image (non-finite values count as 0).
pub fn variance_planes(label: &str, img: &Image) -> Result<[Vec<f64>; 3], String> {
    let mut out: [Vec<f64>; 3] = Default::default();
    for (k, name) in ["variance.R", "variance.G", "variance.B"]
        .iter()
        .enumerate()
    {
        let ch = img.channel(name).ok_or_else(|| {
            format!("error: --ztest: '{label}' has no {name} channel (render with --variance)")
        })?;
        out[k] = ch
            .data
            .iter()
            .map(|&v| if v.is_finite() { v as f64 } else { 0.0 })
            .collect();
    }
    Ok(out)
}

/// Metrics of one image against the reference (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Metrics {
    pub mse: f64,
    pub rel_mse: f64,
    pub rel_mse_robust: f64,
    pub mean: [f64; 3],
    pub mean_ratio: [Option<f64>; 3],
}

/// Colour planes of an image as three slices, with the non-finite count.
pub struct Rgb {
    pub width: usize,
    pub height: usize,
    pub planes: [Vec<f64>; 3],
    /// Non-finite samples, replaced by 0.
    pub non_finite: usize,
}

/// The colour planes of `img` (non-finite samples count as 0 and are counted).
pub fn to_rgb(label: &str, img: &Image) -> Result<Rgb, String> {
    let idx = img
        .color_channels()
        .ok_or_else(|| format!("error: '{label}' has no colour channels (R,G,B or Y)"))?;
    let n = img.pixel_count();
    let mut non_finite = 0;
    let mut planes: [Vec<f64>; 3] = Default::default();
    for (k, &ci) in idx.iter().enumerate() {
        let data = &img.channels[ci].data;
        if data.len() != n {
            return Err(format!(
                "error: '{label}': channel '{}' has {} samples, expected {n}",
                img.channels[ci].name,
                data.len()
            ));
        }
        planes[k] = data
            .iter()
            .map(|&v| {
                if v.is_finite() {
                    v as f64
                } else {
                    non_finite += 1;
                    0.0
                }
            })
            .collect();
    }
    Ok(Rgb {
        width: img.width,
        height: img.height,
        planes,
        non_finite,
    })
}

/// Per-pixel relative error e_p = mean_c (x − r)² / (r² + ε), over the pixels in `pixels`.
pub fn pixel_errors(img: &Rgb, reference: &Rgb, pixels: &[usize]) -> Vec<f64> {
    pixels
        .iter()
        .map(|&p| {
            (0..3)
                .map(|c| {
                    let (x, r) = (img.planes[c][p], reference.planes[c][p]);
                    (x - r) * (x - r) / (r * r + REL_EPS)
                })
                .sum::<f64>()
                / 3.0
        })
        .collect()
}

/// Metrics over the given pixel indices (non-empty).
pub fn metrics(img: &Rgb, reference: &Rgb, pixels: &[usize], trim: f64) -> Metrics {
    let n = pixels.len().max(1) as f64;
    let mut se = 0.0;
    let mut mean = [0.0; 3];
    let mut ref_mean = [0.0; 3];
    for &p in pixels {
        for c in 0..3 {
            let (x, r) = (img.planes[c][p], reference.planes[c][p]);
            se += (x - r) * (x - r);
            mean[c] += x;
            ref_mean[c] += r;
        }
    }
    let mut errs = pixel_errors(img, reference, pixels);
    let rel_mse = errs.iter().sum::<f64>() / n;
    // Trim the largest floor(trim * n) pixel errors (sorting is fine at image sizes).
    let drop = ((trim * pixels.len() as f64).floor() as usize).min(pixels.len().saturating_sub(1));
    errs.sort_unstable_by(|a, b| a.total_cmp(b));
    let kept = &errs[..errs.len() - drop];
    let rel_mse_robust = kept.iter().sum::<f64>() / kept.len().max(1) as f64;
    let mean = mean.map(|m| m / n);
    let ref_mean = ref_mean.map(|m| m / n);
    let mut mean_ratio = [None; 3];
    for c in 0..3 {
        if ref_mean[c] != 0.0 {
            mean_ratio[c] = Some(mean[c] / ref_mean[c]);
        }
    }
    Metrics {
        mse: se / (3.0 * n),
        rel_mse,
        rel_mse_robust,
        mean,
        mean_ratio,
    }
}

/// The pixel indices of a region given as `X,Y,W,H` in a `w`×`h` image.
pub fn parse_region(s: &str, w: usize, h: usize) -> Result<Vec<usize>, String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|t| t.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("error: --region expects X,Y,W,H, got '{s}'"))?;
    let [x, y, rw, rh] = v[..] else {
        return Err(format!("error: --region expects X,Y,W,H, got '{s}'"));
    };
    if rw == 0 || rh == 0 || x.saturating_add(rw) > w || y.saturating_add(rh) > h {
        return Err(format!(
            "error: --region {s} is empty or outside the {w}x{h} image"
        ));
    }
    Ok((y..y + rh)
        .flat_map(|yy| (x..x + rw).map(move |xx| yy * w + xx))
        .collect())
}
