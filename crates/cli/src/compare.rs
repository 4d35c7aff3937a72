//! `bslc compare REF IMG...`: error metrics of images against a reference, for equal-time studies
//! (the Tokuyoshi–Harada talk compares methods by pictures and relMSE at equal time).
//!
//! Metrics, per image, over all pixels p and colour channels c (f64 accumulation):
//! - MSE = mean (x − r)²;
//! - relMSE = mean (x − r)² / (r² + ε), ε = 0.01 (the definition used in shared/design/peers.md;
//!   ε keeps near-black reference pixels from dominating);
//! - robust relMSE: the per-pixel relative error e_p = mean_c (x − r)² / (r² + ε) with the largest
//!   `--trim` fraction of pixels (default 0.1 %) dropped, so a few fireflies do not decide a ranking;
//! - mean ratio per channel = mean(x_c) / mean(r_c) (bias check; null when the reference mean is 0).
//!
//! Non-finite samples (NaN/Inf) in either image are counted, reported, and treated as 0 so the
//! metrics stay finite (a renderer producing them is visibly penalised through the count and the
//! error it causes).
//!
//! Error images (`--error-images DIR`): per-pixel RMS relative error √e_p mapped on a fixed log scale,
//! log10 in [`ERR_LOG10_MIN`, `ERR_LOG10_MAX`], through a monotone-luminance black–purple–orange–yellow
//! ramp (perceptually ordered: brighter = larger error). The scale is fixed, not per image, so maps of
//! different methods can be compared side by side. `--previews DIR` writes sRGB PNGs of the
//! reference and of every image (same exposure), which the equal-time report shows.
//!
//! Agreement test (`--ztest`, both images need `variance.R/G/B` channels = variance of the mean, as
//! `bslc render --variance` and tools/mitsuba_ref.py write them): Mitsuba's image-regression test —
//! per pixel and channel z = (x − r)/√(var_x + var_r), two-sided, Šidák-corrected at a family-wise
//! α = 0.01 — reported as the pass fraction; the same over 8×8-pixel block sums (less sensitive
//! to heavy-tailed per-pixel estimates); and the z of the difference of the image means (pixels
//! taken as independent). Two unbiased estimators agree when ≈ 100 % pass and |mean z| is small.
//!
//! Exit codes follow the CLI: 2 for bad input (unreadable file, size mismatch, bad arguments).

use crate::{bad_input, Failure};
use bslc_imageio::Image;
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// ε of relMSE.
pub const REL_EPS: f64 = 0.01;
/// Lower end of the error map's log10 scale (RMS relative error 0.001 = black).
pub const ERR_LOG10_MIN: f64 = -3.0;
/// Upper end of the error map's log10 scale (RMS relative error 10 = light yellow).
pub const ERR_LOG10_MAX: f64 = 1.0;

#[derive(Args)]
pub struct CompareArgs {
    /// Reference image (.exr, .pfm, .hdr, .png ...).
    reference: PathBuf,
    /// Images to compare against the reference.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write false-colour error images (<stem>-error.png) into this directory.
    #[arg(long, value_name = "DIR")]
    error_images: Option<PathBuf>,
    /// Write sRGB previews (<stem>.png, reference.png) into this directory.
    #[arg(long, value_name = "DIR")]
    previews: Option<PathBuf>,
    /// Exposure in stops for the previews.
    #[arg(long, default_value_t = 0.0)]
    exposure: f32,
    /// Fraction of pixels with the largest errors dropped by the robust relMSE.
    #[arg(long, default_value_t = 0.001)]
    trim: f64,
    /// Also report metrics over a region, as X,Y,W,H in pixels (e.g. around a caustic).
    #[arg(long, value_name = "X,Y,W,H")]
    region: Option<String>,
    /// Also run the per-pixel Z-test of agreement (needs variance.R/G/B channels in both images).
    #[arg(long)]
    ztest: bool,
}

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

fn ztest(img: &Rgb, var: &[Vec<f64>; 3], reference: &Rgb, ref_var: &[Vec<f64>; 3]) -> ZTest {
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
fn variance_planes(path: &Path, img: &Image) -> Result<[Vec<f64>; 3], Failure> {
    let mut out: [Vec<f64>; 3] = Default::default();
    for (k, name) in ["variance.R", "variance.G", "variance.B"]
        .iter()
        .enumerate()
    {
        let ch = img.channel(name).ok_or_else(|| {
            bad_input(format!(
                "error: --ztest: '{}' has no {name} channel (render with --variance)",
                path.display()
            ))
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
struct Rgb {
    width: usize,
    height: usize,
    planes: [Vec<f64>; 3],
    non_finite: usize,
}

fn to_rgb(path: &Path, img: &Image) -> Result<Rgb, Failure> {
    let idx = img.color_channels().ok_or_else(|| {
        bad_input(format!(
            "error: '{}' has no colour channels (R,G,B or Y)",
            path.display()
        ))
    })?;
    let n = img.pixel_count();
    let mut non_finite = 0;
    let mut planes: [Vec<f64>; 3] = Default::default();
    for (k, &ci) in idx.iter().enumerate() {
        let data = &img.channels[ci].data;
        if data.len() != n {
            return Err(bad_input(format!(
                "error: '{}': channel '{}' has {} samples, expected {n}",
                path.display(),
                img.channels[ci].name,
                data.len()
            )));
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

/// Variance-of-the-mean planes (R, G, B).
type VariancePlanes = [Vec<f64>; 3];
/// A read image: colour planes, EXR metadata, variance planes if asked for.
type ReadImage = (Rgb, Vec<(String, String)>, Option<VariancePlanes>);

/// Reads an image, (for EXR) its string metadata and, if `variance`, its variance planes.
fn read(path: &Path, variance: bool) -> Result<ReadImage, Failure> {
    let is_exr = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let (img, meta) = if is_exr {
        bslc_imageio::read_exr_with_metadata(path)
    } else {
        bslc_imageio::read_image(path).map(|i| (i, Vec::new()))
    }
    .map_err(|e| bad_input(format!("error: cannot read image: {e}")))?;
    if img.width == 0 || img.height == 0 {
        return Err(bad_input(format!("error: '{}' is empty", path.display())));
    }
    let var = if variance {
        Some(variance_planes(path, &img)?)
    } else {
        None
    };
    Ok((to_rgb(path, &img)?, meta, var))
}

/// Per-pixel relative error e_p = mean_c (x − r)² / (r² + ε), over the pixels in `pixels`.
fn pixel_errors(img: &Rgb, reference: &Rgb, pixels: &[usize]) -> Vec<f64> {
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
fn metrics(img: &Rgb, reference: &Rgb, pixels: &[usize], trim: f64) -> Metrics {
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

/// The error map's colour ramp, sRGB-encoded stops at t = 0, 0.25, 0.5, 0.75, 1. Luminance rises
/// monotonically along it, so it reads correctly in grey too.
const RAMP: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.02],
    [0.25, 0.04, 0.45],
    [0.72, 0.18, 0.40],
    [0.98, 0.55, 0.10],
    [0.99, 0.99, 0.75],
];

/// sRGB colour of t in [0, 1] on [`RAMP`].
pub fn ramp(t: f64) -> [f64; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let s = t * (RAMP.len() - 1) as f64;
    let i = (s.floor() as usize).min(RAMP.len() - 2);
    let f = s - i as f64;
    let mut out = [0.0; 3];
    for c in 0..3 {
        out[c] = RAMP[i][c] * (1.0 - f) + RAMP[i + 1][c] * f;
    }
    out
}

/// The false-colour error image of `img` (see the module doc), as linear RGB for the PNG writer.
fn error_image(img: &Rgb, reference: &Rgb) -> Image {
    let all: Vec<usize> = (0..img.width * img.height).collect();
    let errs = pixel_errors(img, reference, &all);
    let mut data = Vec::with_capacity(3 * errs.len());
    for e in errs {
        let l = 0.5 * e.max(1e-30).log10(); // log10 of the RMS relative error
        let t = (l - ERR_LOG10_MIN) / (ERR_LOG10_MAX - ERR_LOG10_MIN);
        // The PNG writer applies the sRGB OETF: hand it linear values so the ramp comes out exact.
        for c in ramp(t) {
            data.push(bslc_imageio::srgb_to_linear(c as f32));
        }
    }
    Image::rgb(img.width, img.height, data)
}

fn rgb_image(img: &Rgb) -> Image {
    let mut data = Vec::with_capacity(3 * img.width * img.height);
    for p in 0..img.width * img.height {
        for c in 0..3 {
            data.push(img.planes[c][p] as f32);
        }
    }
    Image::rgb(img.width, img.height, data)
}

fn parse_region(s: &str, w: usize, h: usize) -> Result<Vec<usize>, Failure> {
    let v: Vec<usize> = s
        .split(',')
        .map(|t| t.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad_input(format!("error: --region expects X,Y,W,H, got '{s}'")))?;
    let [x, y, rw, rh] = v[..] else {
        return Err(bad_input(format!(
            "error: --region expects X,Y,W,H, got '{s}'"
        )));
    };
    if rw == 0 || rh == 0 || x.saturating_add(rw) > w || y.saturating_add(rh) > h {
        return Err(bad_input(format!(
            "error: --region {s} is empty or outside the {w}x{h} image"
        )));
    }
    Ok((y..y + rh)
        .flat_map(|yy| (x..x + rw).map(move |xx| yy * w + xx))
        .collect())
}

fn ensure_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| {
        bad_input(format!(
            "error: cannot create directory '{}': {e}",
            dir.display()
        ))
    })
}

/// A file stem unique among those already used (`name`, `name-2`, ...).
fn unique_stem(path: &Path, used: &mut Vec<String>) -> String {
    let base = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "image".into());
    let mut stem = base.clone();
    let mut k = 2;
    while used.contains(&stem) || stem == "reference" {
        stem = format!("{base}-{k}");
        k += 1;
    }
    used.push(stem.clone());
    stem
}

struct Row {
    path: PathBuf,
    meta: Vec<(String, String)>,
    non_finite: usize,
    all: Metrics,
    region: Option<Metrics>,
    error_image: Option<PathBuf>,
    preview: Option<PathBuf>,
    ztest: Option<ZTest>,
}

pub fn compare(a: CompareArgs) -> Result<(), Failure> {
    if !(0.0..0.5).contains(&a.trim) {
        return Err(bad_input("error: --trim must be in [0, 0.5)"));
    }
    if !a.exposure.is_finite() {
        return Err(bad_input("error: --exposure must be finite"));
    }
    let (reference, ref_meta, ref_var) = read(&a.reference, a.ztest)?;
    let (w, h) = (reference.width, reference.height);
    let region = match &a.region {
        Some(s) => Some(parse_region(s, w, h)?),
        None => None,
    };
    // Read every image first, so a bad one fails before any output is written.
    let mut inputs = Vec::new();
    for p in &a.images {
        let (img, meta, var) = read(p, a.ztest)?;
        if (img.width, img.height) != (w, h) {
            return Err(bad_input(format!(
                "error: size mismatch: '{}' is {}x{} but the reference '{}' is {w}x{h}",
                p.display(),
                img.width,
                img.height,
                a.reference.display()
            )));
        }
        inputs.push((p.clone(), img, meta, var));
    }
    for d in [&a.error_images, &a.previews].into_iter().flatten() {
        ensure_dir(d)?;
    }
    let write_png = |path: &Path, img: &Image, exposure: f32| {
        bslc_imageio::write_png(path, img, exposure)
            .map_err(|e| bad_input(format!("error: cannot write '{}': {e}", path.display())))
    };
    let ref_preview = match &a.previews {
        Some(d) => {
            let p = d.join("reference.png");
            write_png(&p, &rgb_image(&reference), a.exposure)?;
            Some(p)
        }
        None => None,
    };
    let all_pixels: Vec<usize> = (0..w * h).collect();
    let mut used = Vec::new();
    let mut rows = Vec::new();
    for (path, img, meta, var) in inputs {
        let stem = unique_stem(&path, &mut used);
        let error_image = match &a.error_images {
            Some(d) => {
                let p = d.join(format!("{stem}-error.png"));
                write_png(&p, &error_image(&img, &reference), 0.0)?;
                Some(p)
            }
            None => None,
        };
        let preview = match &a.previews {
            Some(d) => {
                let p = d.join(format!("{stem}.png"));
                write_png(&p, &rgb_image(&img), a.exposure)?;
                Some(p)
            }
            None => None,
        };
        rows.push(Row {
            all: metrics(&img, &reference, &all_pixels, a.trim),
            region: region
                .as_ref()
                .map(|px| metrics(&img, &reference, px, a.trim)),
            ztest: match (&var, &ref_var) {
                (Some(v), Some(rv)) => Some(ztest(&img, v, &reference, rv)),
                _ => None,
            },
            non_finite: img.non_finite,
            path,
            meta,
            error_image,
            preview,
        });
    }
    if reference.non_finite > 0 {
        eprintln!(
            "warning: reference '{}' has {} non-finite samples (treated as 0)",
            a.reference.display(),
            reference.non_finite
        );
    }
    for r in &rows {
        if r.non_finite > 0 {
            eprintln!(
                "warning: '{}' has {} non-finite samples (treated as 0)",
                r.path.display(),
                r.non_finite
            );
        }
    }
    if a.json {
        println!(
            "{}",
            to_json(&a, &reference, &ref_meta, ref_preview.as_deref(), &rows)
        );
    } else {
        print_table(&rows, region.is_some());
    }
    Ok(())
}

fn print_table(rows: &[Row], with_region: bool) {
    let width = rows
        .iter()
        .map(|r| r.path.display().to_string().len())
        .max()
        .unwrap_or(5)
        .max(5);
    let ratio = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    println!(
        "{:width$}  {:>11}  {:>11}  {:>11}  mean ratio R G B{}",
        "image",
        "MSE",
        "relMSE",
        "relMSE-rob",
        if with_region { "  region relMSE" } else { "" }
    );
    for r in rows {
        let m = &r.all;
        println!(
            "{:width$}  {:>11.4e}  {:>11.4e}  {:>11.4e}  {} {} {}{}",
            r.path.display(),
            m.mse,
            m.rel_mse,
            m.rel_mse_robust,
            ratio(m.mean_ratio[0]),
            ratio(m.mean_ratio[1]),
            ratio(m.mean_ratio[2]),
            r.region
                .as_ref()
                .map_or(String::new(), |g| format!("  {:.4e}", g.rel_mse))
        );
    }
    for r in rows {
        if let Some(z) = &r.ztest {
            println!(
                "{}: z-test {:.3} % of {} values pass (blocks {ZTEST_BLOCK}x{ZTEST_BLOCK}: {:.3} % of {}), worst |z| {:.2}, mean diff {:+.4} % (z {:+.2})",
                r.path.display(),
                100.0 * z.pass_fraction,
                z.tested,
                100.0 * z.block_pass_fraction,
                z.block_tested,
                z.worst_z,
                100.0 * z.mean_rel_diff,
                z.mean_z
            );
        }
    }
}

/// A JSON string literal.
fn js(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A JSON number (null when not finite, which JSON cannot carry).
fn jn(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        "null".into()
    }
}

fn jmeta(meta: &[(String, String)]) -> String {
    let items: Vec<String> = meta
        .iter()
        .map(|(k, v)| format!("{}: {}", js(k), js(v)))
        .collect();
    format!("{{{}}}", items.join(", "))
}

fn jpath(p: Option<&Path>) -> String {
    p.map_or("null".into(), |p| js(&p.display().to_string()))
}

fn jmetrics(m: &Metrics) -> String {
    let mean: Vec<String> = m.mean.iter().map(|&v| jn(v)).collect();
    let ratio: Vec<String> = m
        .mean_ratio
        .iter()
        .map(|v| v.map_or("null".into(), jn))
        .collect();
    format!(
        "\"mse\": {}, \"rel_mse\": {}, \"rel_mse_robust\": {}, \"mean\": [{}], \"mean_ratio\": [{}]",
        jn(m.mse),
        jn(m.rel_mse),
        jn(m.rel_mse_robust),
        mean.join(", "),
        ratio.join(", ")
    )
}

fn to_json(
    a: &CompareArgs,
    reference: &Rgb,
    ref_meta: &[(String, String)],
    ref_preview: Option<&Path>,
    rows: &[Row],
) -> String {
    let n = (reference.width * reference.height) as f64;
    let ref_mean: Vec<String> = reference
        .planes
        .iter()
        .map(|p| jn(p.iter().sum::<f64>() / n))
        .collect();
    let mut s = String::new();
    let _ = writeln!(s, "{{");
    let _ = writeln!(
        s,
        "  \"reference\": {{\"path\": {}, \"width\": {}, \"height\": {}, \"mean\": [{}], \"non_finite\": {}, \"preview\": {}, \"metadata\": {}}},",
        js(&a.reference.display().to_string()),
        reference.width,
        reference.height,
        ref_mean.join(", "),
        reference.non_finite,
        jpath(ref_preview),
        jmeta(ref_meta)
    );
    let _ = writeln!(
        s,
        "  \"definitions\": {{\"rel_eps\": {}, \"trim\": {}, \"error_map\": {{\"quantity\": \"log10 RMS relative error per pixel\", \"log10_min\": {}, \"log10_max\": {}, \"colormap\": \"black-purple-orange-yellow\"}}, \"region\": {}}},",
        jn(REL_EPS),
        jn(a.trim),
        jn(ERR_LOG10_MIN),
        jn(ERR_LOG10_MAX),
        a.region.as_deref().map_or("null".into(), js)
    );
    let _ = writeln!(s, "  \"images\": [");
    for (i, r) in rows.iter().enumerate() {
        let region = r
            .region
            .as_ref()
            .map_or("null".into(), |m| format!("{{{}}}", jmetrics(m)));
        let ztest = r.ztest.as_ref().map_or("null".into(), |z| {
            format!(
                "{{\"tested\": {}, \"pass_fraction\": {}, \"worst_z\": {}, \"block\": {ZTEST_BLOCK}, \"block_tested\": {}, \"block_pass_fraction\": {}, \"mean_rel_diff\": {}, \"mean_z\": {}}}",
                z.tested,
                jn(z.pass_fraction),
                jn(z.worst_z),
                z.block_tested,
                jn(z.block_pass_fraction),
                jn(z.mean_rel_diff),
                jn(z.mean_z)
            )
        });
        let _ = write!(
            s,
            "    {{\"path\": {}, {}, \"non_finite\": {}, \"region\": {}, \"error_image\": {}, \"preview\": {}, \"metadata\": {}, \"ztest\": {}}}",
            js(&r.path.display().to_string()),
            jmetrics(&r.all),
            r.non_finite,
            region,
            jpath(r.error_image.as_deref()),
            jpath(r.preview.as_deref()),
            jmeta(&r.meta),
            ztest
        );
        let _ = writeln!(s, "{}", if i + 1 < rows.len() { "," } else { "" });
    }
    let _ = writeln!(s, "  ]");
    let _ = write!(s, "}}");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(w: usize, h: usize, v: [f64; 3]) -> Rgb {
        Rgb {
            width: w,
            height: h,
            planes: v.map(|c| vec![c; w * h]),
            non_finite: 0,
        }
    }

    #[test]
    fn metrics_of_a_constant_offset_match_the_formulas() {
        let r = flat(4, 2, [1.0, 0.5, 0.0]);
        let x = flat(4, 2, [1.1, 0.5, 0.2]);
        let px: Vec<usize> = (0..8).collect();
        let m = metrics(&x, &r, &px, 0.0);
        let want_mse = (0.01 + 0.0 + 0.04) / 3.0;
        let want_rel = (0.01 / 1.01 + 0.0 + 0.04 / 0.01) / 3.0;
        assert!((m.mse - want_mse).abs() < 1e-12, "{}", m.mse);
        assert!((m.rel_mse - want_rel).abs() < 1e-12, "{}", m.rel_mse);
        assert!((m.rel_mse_robust - want_rel).abs() < 1e-12);
        assert!((m.mean_ratio[0].unwrap_or(0.0) - 1.1).abs() < 1e-12);
        assert_eq!(m.mean_ratio[2], None);
    }

    #[test]
    fn robust_relmse_drops_the_worst_pixels_only() {
        // 2000 pixels, two of them fireflies: trimming 0.1 % drops exactly those two.
        let r = flat(2000, 1, [1.0; 3]);
        let mut x = flat(2000, 1, [1.0; 3]);
        for c in 0..3 {
            x.planes[c][7] = 101.0;
            x.planes[c][1500] = 51.0;
            x.planes[c][3] = 1.1;
        }
        let px: Vec<usize> = (0..2000).collect();
        let m = metrics(&x, &r, &px, 0.001);
        let small = 0.01 / 1.01;
        assert!((m.rel_mse_robust - small / 1998.0).abs() < 1e-12);
        let full = (10000.0 / 1.01 + 2500.0 / 1.01 + small) / 2000.0;
        assert!((m.rel_mse - full).abs() < 1e-9);
    }

    #[test]
    fn ramp_luminance_is_monotone() {
        let lum = |c: [f64; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        let mut prev = -1.0;
        for i in 0..=100 {
            let l = lum(ramp(i as f64 / 100.0));
            assert!(l > prev, "luminance falls at t = {}", i as f64 / 100.0);
            prev = l;
        }
    }
}
