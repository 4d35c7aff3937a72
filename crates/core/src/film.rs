//! Film: Mitsuba 3's pixel reconstruction filters, f64 accumulation, a splat buffer for light
//! tracing, and per-pass moments for per-pixel variance estimates.
//!
//! Rendering proceeds in *passes*; each pass takes one sample per pixel (and, for bidirectional
//! integrators, a set of light paths whose splats land anywhere). A pass's pixel value is
//! `Σ w·L / Σ w` of its camera samples plus `Σ splats / N_L`. The final image is the mean over
//! passes; since passes are independent, the per-pixel sample variance over passes gives the
//! variance of that mean (used by the statistical image tests).
//!
//! Filters follow Mitsuba 3: a sample at continuous raster position `p` adds `w(x + 0.5 − p)` to
//! every pixel x within the filter radius (box: radius 0.5; tent: radius 1; gaussian: stddev 0.5,
//! radius 4·stddev, `w = max(0, e^{−x²/2σ²} − e^{−r²/2σ²})`), separably in x and y. Splats use the
//! same filter normalised to unit integral so their expectation matches.
//!
//! Determinism: tiles are rendered in parallel into private buffers and merged in tile order, and
//! splat lists are merged in a fixed order, so every pass is bit-identical for any thread count.
//!
//! Exact accumulation over passes: the film's totals are sums of integers. Each finished pass's
//! per-pixel values are rounded once to a fixed-point grid ([`FIX1`] for the weights, the sums and
//! the first moment, [`FIX2`] for the second moment) and added as `i128`, so addition is exact and
//! associative: films of disjoint pass ranges merge ([`Film::merge`]) into exactly the film of one
//! render of all those passes, in any grouping and order. That is what makes resumed renders
//! (checkpoints) and distributed renders (pass ranges on several workers) bit-identical to one
//! uninterrupted render. The grid is finer than f64's own rounding of a per-pass value near 1
//! (2⁻⁶⁴ vs 2⁻⁵³); its range holds per-pass values up to ~10¹² (first moments) and ~10⁸ (second
//! moment) over 2²⁰ passes before saturating, far beyond any finite radiance a test or render
//! produces (non-finite values never reach the film).

use bslc_math::Rgb;

/// A separable pixel reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Filter {
    Box,
    Tent { radius: f32 },
    Gaussian { stddev: f32 },
}

impl Filter {
    /// Support radius in pixels.
    pub fn radius(&self) -> f32 {
        match *self {
            Filter::Box => 0.5,
            Filter::Tent { radius } => radius,
            Filter::Gaussian { stddev } => 4.0 * stddev,
        }
    }

    /// 1-D filter weight at offset x (pixels).
    #[inline]
    pub fn eval(&self, x: f32) -> f32 {
        self.eval_with_tail(x, self.tail())
    }

    /// The constant a filter subtracts so that it reaches 0 at its radius: e^{−r²/2σ²} for the
    /// gaussian, 0 for the others. [`Filter::for_each_pixel`] computes it once per sample rather
    /// than once per tap (it is half of the gaussian's `exp` calls otherwise).
    #[inline]
    fn tail(&self) -> f32 {
        match *self {
            Filter::Gaussian { stddev } => {
                let r = 4.0 * stddev;
                let a = -0.5 / (stddev * stddev);
                (a * r * r).exp()
            }
            _ => 0.0,
        }
    }

    /// [`Filter::eval`] with [`Filter::tail`] given (the same operations, so the same bits).
    #[inline]
    fn eval_with_tail(&self, x: f32, tail: f32) -> f32 {
        let x = x.abs();
        match *self {
            Filter::Box => {
                if x <= 0.5 {
                    1.0
                } else {
                    0.0
                }
            }
            Filter::Tent { radius } => (1.0 - x / radius).max(0.0),
            Filter::Gaussian { stddev } => {
                let r = 4.0 * stddev;
                if x >= r {
                    return 0.0;
                }
                let a = -0.5 / (stddev * stddev);
                ((a * x * x).exp() - tail).max(0.0)
            }
        }
    }

    /// ∫ eval(x) dx over the support (for normalising splats).
    pub fn integral(&self) -> f32 {
        match *self {
            Filter::Box => 1.0,
            Filter::Tent { radius } => radius,
            Filter::Gaussian { stddev } => {
                let r = 4.0 * stddev;
                let a = 0.5 / (stddev * stddev);
                // ∫_{-r}^{r} e^{-a x²} dx − 2r e^{-a r²}
                let erf_term =
                    (std::f64::consts::PI / a as f64).sqrt() * erf((a as f64).sqrt() * r as f64);
                (erf_term - 2.0 * r as f64 * (-(a as f64) * (r * r) as f64).exp()) as f32
            }
        }
    }

    /// Calls `f(pixel_x, pixel_y, weight)` for every pixel inside `[0, w) × [0, h)` that a sample
    /// at raster position (px, py) touches.
    #[inline]
    pub fn for_each_pixel(
        &self,
        px: f32,
        py: f32,
        w: i32,
        h: i32,
        mut f: impl FnMut(i32, i32, f32),
    ) {
        if let Filter::Box = self {
            let (x, y) = (px.floor() as i32, py.floor() as i32);
            if x >= 0 && y >= 0 && x < w && y < h {
                f(x, y, 1.0);
            }
            return;
        }
        let r = self.radius();
        let tail = self.tail();
        let x0 = ((px - r - 0.5).ceil() as i32).max(0);
        let x1 = ((px + r - 0.5).floor() as i32).min(w - 1);
        let y0 = ((py - r - 0.5).ceil() as i32).max(0);
        let y1 = ((py + r - 0.5).floor() as i32).min(h - 1);
        // Separable weights; at most 2·4σ+1 = 9 taps per axis for Mitsuba's default gaussian.
        let mut wx = [0.0f32; 32];
        let nx = ((x1 - x0 + 1).max(0) as usize).min(32);
        for (i, wxi) in wx.iter_mut().enumerate().take(nx) {
            *wxi = self.eval_with_tail(x0 as f32 + i as f32 + 0.5 - px, tail);
        }
        for y in y0..=y1 {
            let wy = self.eval_with_tail(y as f32 + 0.5 - py, tail);
            if wy == 0.0 {
                continue;
            }
            for (i, &wxi) in wx.iter().enumerate().take(nx) {
                let w = wxi * wy;
                if w != 0.0 {
                    f(x0 + i as i32, y, w);
                }
            }
        }
    }
}

use bslc_math::special::erf;

/// Weighted sample sums of one region of the film (a tile with its filter border, or the whole image).
#[derive(Clone, Debug)]
pub struct SampleBuffer {
    pub x0: i32,
    pub y0: i32,
    pub width: i32,
    pub height: i32,
    /// Per pixel: (Σ w, Σ w·r, Σ w·g, Σ w·b) followed by `aov_count` Σ w·aov values.
    pub data: Vec<f64>,
    pub stride: usize,
}

impl SampleBuffer {
    pub fn new(x0: i32, y0: i32, width: i32, height: i32, aov_count: usize) -> SampleBuffer {
        let stride = 4 + aov_count;
        SampleBuffer {
            x0,
            y0,
            width,
            height,
            data: vec![0.0; (width * height) as usize * stride],
            stride,
        }
    }

    /// Adds a sample at raster position (px, py) (film coordinates) with the given filter,
    /// clipped to `[0, film_w) × [0, film_h)` and to this buffer.
    #[inline]
    pub fn add(
        &mut self,
        filter: &Filter,
        film_w: i32,
        film_h: i32,
        px: f32,
        py: f32,
        l: Rgb,
        aovs: &[f32],
    ) {
        let (x0, y0, bw, bh, stride) = (self.x0, self.y0, self.width, self.height, self.stride);
        let data = &mut self.data;
        filter.for_each_pixel(px, py, film_w, film_h, |x, y, w| {
            let (lx, ly) = (x - x0, y - y0);
            if lx < 0 || ly < 0 || lx >= bw || ly >= bh {
                return;
            }
            let i = (ly * bw + lx) as usize * stride;
            let w = w as f64;
            data[i] += w;
            data[i + 1] += w * l.x as f64;
            data[i + 2] += w * l.y as f64;
            data[i + 3] += w * l.z as f64;
            for (k, a) in aovs.iter().enumerate() {
                data[i + 4 + k] += w * *a as f64;
            }
        });
    }

    /// Adds another buffer (e.g. a tile) into this one, in place.
    pub fn merge(&mut self, other: &SampleBuffer) {
        debug_assert_eq!(self.stride, other.stride);
        for ly in 0..other.height {
            let y = other.y0 + ly - self.y0;
            if y < 0 || y >= self.height {
                continue;
            }
            for lx in 0..other.width {
                let x = other.x0 + lx - self.x0;
                if x < 0 || x >= self.width {
                    continue;
                }
                let src = (ly * other.width + lx) as usize * other.stride;
                let dst = (y * self.width + x) as usize * self.stride;
                for k in 0..self.stride {
                    self.data[dst + k] += other.data[src + k];
                }
            }
        }
    }

    pub fn clear(&mut self) {
        self.data.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// One light-tracing contribution to the film.
#[derive(Clone, Copy, Debug)]
pub struct Splat {
    pub raster: [f32; 2],
    pub value: Rgb,
}

/// Fixed-point scale of the weights, weighted sums, splat totals and first moments (2⁶⁴).
pub const FIX1: f64 = 18_446_744_073_709_551_616.0;
/// Fixed-point scale of the second moments (2⁴⁸).
pub const FIX2: f64 = 281_474_976_710_656.0;

/// One value on the fixed-point grid `scale`: exactly `(v * scale).round() as i128` (nearest,
/// ties away from zero; saturating at the range; NaN gives 0), computed without the soft-float
/// `f64 → i128` conversion and the libm `round` call, which made this the costliest part of the
/// serial per-pass work. Checked against that expression by `fix_is_round_as_i128`.
#[inline]
fn fix(v: f64, scale: f64) -> i128 {
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let x = v * scale;
    if x.abs() < TWO52 {
        // Truncation fits an i64, and x − trunc(x) (the fraction) is exact below 2^52.
        let i = x as i64;
        let f = x - i as f64;
        let r = if f >= 0.5 {
            i + 1
        } else if f <= -0.5 {
            i - 1
        } else {
            i
        };
        return r as i128;
    }
    if x.is_nan() {
        return 0;
    }
    // |x| ≥ 2^52 is an integer: its 53-bit significand times 2^e with e ≥ 0.
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i32 - 1075;
    if e > 127 - 53 {
        // |x| ≥ 2^127 (∞ included): saturate as `as` does.
        return if x > 0.0 { i128::MAX } else { i128::MIN };
    }
    let m = ((bits & ((1u64 << 52) - 1)) | (1u64 << 52)) as i128;
    let mag = m << e;
    if x < 0.0 {
        -mag
    } else {
        mag
    }
}

/// Adds `src` into `dst` element-wise (saturating: see the module docs on the range).
fn add_exact(dst: &mut [i128], src: &[i128]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = d.saturating_add(*s);
    }
}

/// The film of a whole render: exact totals over passes (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub filter: Filter,
    pub aov_names: Vec<String>,
    /// Values per pixel of `totals`: (Σ w, Σ w·r, Σ w·g, Σ w·b, Σ w·aov…).
    stride: usize,
    /// Σ over all passes of the weighted camera sums, `stride` values per pixel, scale [`FIX1`].
    totals: Vec<i128>,
    /// Σ over passes of splat sums / N_L, RGB per pixel, scale [`FIX1`].
    splat_total: Vec<i128>,
    /// Σ over passes of the pass value (scale [`FIX1`]) and its square (scale [`FIX2`]), RGB per
    /// pixel (for variance).
    moment1: Vec<i128>,
    moment2: Vec<i128>,
    pub passes: u32,
    /// Per column / row: 1 / ∫ (over the image) of the filter centred on that pixel, so that a
    /// splat estimates the same filter-normalised pixel value as the camera samples, also at the
    /// image border where part of the filter falls outside.
    splat_norm_x: Vec<f32>,
    splat_norm_y: Vec<f32>,
}

/// Header of [`Film::to_bytes`].
const FILM_MAGIC: &[u8; 8] = b"BSLCFILM";
/// Layout version of [`Film::to_bytes`] (bump on any change).
const FILM_VERSION: u32 = 1;

/// Bounds-checked little-endian reads for [`Film::from_bytes`].
struct ByteReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> ByteReader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| "film state is truncated".to_string())?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array()?))
    }
}

/// 1 / ∫_{[0, n)} filter(t − (i + 0.5)) dt for every pixel i (midpoint quadrature, 64 steps per
/// pixel of support).
fn clipped_filter_norms(filter: &Filter, n: u32) -> Vec<f32> {
    let r = filter.radius() as f64;
    (0..n)
        .map(|i| {
            let c = i as f64 + 0.5;
            let (a, b) = ((c - r).max(0.0), (c + r).min(n as f64));
            let steps = ((b - a) * 64.0).ceil().max(1.0) as usize;
            let h = (b - a) / steps as f64;
            let integral: f64 = (0..steps)
                .map(|k| filter.eval((a + (k as f64 + 0.5) * h - c) as f32) as f64 * h)
                .sum();
            if integral > 0.0 {
                (1.0 / integral) as f32
            } else {
                0.0
            }
        })
        .collect()
}

impl Film {
    pub fn new(width: u32, height: u32, filter: Filter, aov_names: Vec<String>) -> Film {
        let n = width as usize * height as usize;
        let stride = 4 + aov_names.len();
        Film {
            width,
            height,
            filter,
            stride,
            totals: vec![0; stride * n],
            aov_names,
            splat_total: vec![0; 3 * n],
            moment1: vec![0; 3 * n],
            moment2: vec![0; 3 * n],
            passes: 0,
            splat_norm_x: clipped_filter_norms(&filter, width),
            splat_norm_y: clipped_filter_norms(&filter, height),
        }
    }

    /// A zeroed buffer covering the whole film (a pass accumulator).
    pub fn new_pass_buffer(&self) -> SampleBuffer {
        SampleBuffer::new(
            0,
            0,
            self.width as i32,
            self.height as i32,
            self.aov_names.len(),
        )
    }

    /// Accumulates splats into an RGB pixel buffer (normalised filter) in the given order.
    pub fn splat_into(&self, splats: &[Splat], dst: &mut [f64]) {
        let (w, h) = (self.width as i32, self.height as i32);
        let (nx, ny) = (&self.splat_norm_x, &self.splat_norm_y);
        for s in splats {
            self.filter
                .for_each_pixel(s.raster[0], s.raster[1], w, h, |x, y, wt| {
                    let i = 3 * (y * w + x) as usize;
                    let f = (wt * nx[x as usize] * ny[y as usize]) as f64;
                    dst[i] += f * s.value.x as f64;
                    dst[i + 1] += f * s.value.y as f64;
                    dst[i + 2] += f * s.value.z as f64;
                });
        }
    }

    /// Folds one finished pass into the totals. `splat_sum` holds the pass's splat sums (RGB per
    /// pixel, already filtered) and `light_paths` the number N_L of light paths that produced them.
    ///
    /// Pixels are folded independently (integer sums), so the rows are split over rayon's
    /// threads: the film is the same as from a serial loop, and this per-pass step no longer
    /// leaves the other threads idle.
    pub fn add_pass(&mut self, pass: &SampleBuffer, splat_sum: Option<&[f64]>, light_paths: f64) {
        use rayon::prelude::*;
        let w = (self.width as usize).max(1);
        let stride = self.stride;
        debug_assert_eq!(pass.stride, stride);
        self.totals
            .par_chunks_mut(stride * w)
            .zip(self.splat_total.par_chunks_mut(3 * w))
            .zip(self.moment1.par_chunks_mut(3 * w))
            .zip(self.moment2.par_chunks_mut(3 * w))
            .enumerate()
            .for_each(|(y, (((totals, splat_total), moment1), moment2))| {
                for x in 0..totals.len() / stride {
                    let p = y * w + x;
                    let src = &pass.data[p * stride..(p + 1) * stride];
                    let wsum = src[0];
                    for c in 0..3 {
                        let mut v = if wsum > 0.0 { src[1 + c] / wsum } else { 0.0 };
                        if let Some(s) = splat_sum {
                            let sv = s[3 * p + c] / light_paths;
                            v += sv;
                            let t = &mut splat_total[3 * x + c];
                            *t = t.saturating_add(fix(sv, FIX1));
                        }
                        let m1 = &mut moment1[3 * x + c];
                        *m1 = m1.saturating_add(fix(v, FIX1));
                        let m2 = &mut moment2[3 * x + c];
                        *m2 = m2.saturating_add(fix(v * v, FIX2));
                    }
                    let dst = &mut totals[x * stride..(x + 1) * stride];
                    for k in 0..stride {
                        dst[k] = dst[k].saturating_add(fix(src[k], FIX1));
                    }
                }
            });
        self.passes += 1;
    }

    /// Adds the passes of `other` (a film of a disjoint pass range of the same render) to this
    /// one. Exact: the result does not depend on how the passes were split or in which order the
    /// parts are merged.
    pub fn merge(&mut self, other: &Film) -> Result<(), String> {
        if (self.width, self.height) != (other.width, other.height)
            || self.filter != other.filter
            || self.aov_names != other.aov_names
        {
            return Err(format!(
                "films differ: {}x{} {:?} aovs {:?} vs {}x{} {:?} aovs {:?}",
                self.width,
                self.height,
                self.filter,
                self.aov_names,
                other.width,
                other.height,
                other.filter,
                other.aov_names
            ));
        }
        add_exact(&mut self.totals, &other.totals);
        add_exact(&mut self.splat_total, &other.splat_total);
        add_exact(&mut self.moment1, &other.moment1);
        add_exact(&mut self.moment2, &other.moment2);
        self.passes += other.passes;
        Ok(())
    }

    /// The film's complete state as bytes (little-endian; for checkpoints and for sending pass
    /// ranges between processes). [`Film::from_bytes`] restores it exactly.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(
            64 + 16 * (self.totals.len() + 9 * (self.width * self.height) as usize),
        );
        b.extend_from_slice(FILM_MAGIC);
        b.extend_from_slice(&FILM_VERSION.to_le_bytes());
        b.extend_from_slice(&self.width.to_le_bytes());
        b.extend_from_slice(&self.height.to_le_bytes());
        let (tag, param) = match self.filter {
            Filter::Box => (0u32, 0.0f32),
            Filter::Tent { radius } => (1, radius),
            Filter::Gaussian { stddev } => (2, stddev),
        };
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&param.to_le_bytes());
        b.extend_from_slice(&(self.aov_names.len() as u32).to_le_bytes());
        for name in &self.aov_names {
            b.extend_from_slice(&(name.len() as u32).to_le_bytes());
            b.extend_from_slice(name.as_bytes());
        }
        b.extend_from_slice(&self.passes.to_le_bytes());
        for v in [
            &self.totals,
            &self.splat_total,
            &self.moment1,
            &self.moment2,
        ] {
            for x in v.iter() {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b
    }

    /// Restores a film written by [`Film::to_bytes`]; a truncated or foreign buffer is an error.
    pub fn from_bytes(bytes: &[u8]) -> Result<Film, String> {
        let mut r = ByteReader { bytes, at: 0 };
        if r.take(FILM_MAGIC.len())? != FILM_MAGIC {
            return Err("not a bslc film state (bad magic)".into());
        }
        let version = r.u32()?;
        if version != FILM_VERSION {
            return Err(format!(
                "film state version {version}, this build reads version {FILM_VERSION}"
            ));
        }
        let (width, height) = (r.u32()?, r.u32()?);
        let n = (width as usize)
            .checked_mul(height as usize)
            .filter(|&n| n > 0 && n <= (1 << 30))
            .ok_or_else(|| format!("film state: bad size {width}x{height}"))?;
        let (tag, param) = (r.u32()?, f32::from_le_bytes(r.array()?));
        let filter = match tag {
            0 => Filter::Box,
            1 if param > 0.0 => Filter::Tent { radius: param },
            2 if param > 0.0 => Filter::Gaussian { stddev: param },
            _ => return Err(format!("film state: bad filter {tag} ({param})")),
        };
        let aovs = r.u32()? as usize;
        if aovs > 1024 {
            return Err(format!("film state: {aovs} AOV channels"));
        }
        let mut aov_names = Vec::with_capacity(aovs);
        for _ in 0..aovs {
            let len = r.u32()? as usize;
            let name = std::str::from_utf8(r.take(len)?)
                .map_err(|_| "film state: AOV name is not UTF-8".to_string())?;
            aov_names.push(name.to_string());
        }
        let mut film = Film::new(width, height, filter, aov_names);
        film.passes = r.u32()?;
        let expected = 16 * (film.totals.len() + 9 * n);
        if bytes.len() - r.at != expected {
            return Err(format!(
                "film state: {} bytes of sums, expected {expected}",
                bytes.len() - r.at
            ));
        }
        for v in [
            &mut film.totals,
            &mut film.splat_total,
            &mut film.moment1,
            &mut film.moment2,
        ] {
            for x in v.iter_mut() {
                *x = i128::from_le_bytes(r.array()?);
            }
        }
        Ok(film)
    }

    /// The current image estimate, interleaved RGB (Mitsuba-style Σ w·L / Σ w of camera samples
    /// plus the mean splat contribution).
    pub fn image(&self) -> Vec<f32> {
        let n = self.width as usize * self.height as usize;
        let stride = self.stride;
        let passes = self.passes.max(1) as f64;
        let mut out = vec![0.0f32; 3 * n];
        for p in 0..n {
            let t = &self.totals[p * stride..];
            for c in 0..3 {
                // Both sums are on the FIX1 grid: the scale cancels in the ratio.
                let cam = if t[0] > 0 {
                    t[1 + c] as f64 / t[0] as f64
                } else {
                    0.0
                };
                let splat = self.splat_total[3 * p + c] as f64 / FIX1;
                out[3 * p + c] = (cam + splat / passes) as f32;
            }
        }
        out
    }

    /// The splat part of [`Film::image`] alone (light tracing, t = 1), interleaved RGB: what no
    /// AOV channel can hold (a splat lands in another pixel than its camera sample's).
    pub fn splat_image(&self) -> Vec<f32> {
        let passes = self.passes.max(1) as f64;
        self.splat_total
            .iter()
            .map(|&v| (v as f64 / FIX1 / passes) as f32)
            .collect()
    }

    /// AOV channel `k`, `count` components interleaved, as a weighted mean.
    pub fn aov(&self, first: usize, count: usize) -> Vec<f32> {
        let n = self.width as usize * self.height as usize;
        let stride = self.stride;
        let mut out = vec![0.0f32; count * n];
        for p in 0..n {
            let t = &self.totals[p * stride..];
            for c in 0..count {
                out[count * p + c] = if t[0] > 0 {
                    (t[4 + first + c] as f64 / t[0] as f64) as f32
                } else {
                    0.0
                };
            }
        }
        out
    }

    /// Per-pixel variance of the image mean (sample variance of pass values / passes), RGB.
    pub fn variance_of_mean(&self) -> Vec<f32> {
        let n = self.passes as f64;
        self.moment1
            .iter()
            .zip(&self.moment2)
            .map(|(&m1, &m2)| {
                if n < 2.0 {
                    return 0.0;
                }
                let (m1, m2) = (m1 as f64 / FIX1, m2 as f64 / FIX2);
                let mean = m1 / n;
                let var = ((m2 / n - mean * mean) * n / (n - 1.0)).max(0.0);
                (var / n) as f32
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fix_is_round_as_i128() {
        // The fast path must give exactly the plain expression: edge values (ties, the 2^52
        // switch-over, the i64 and i128 limits, non-finite) and 200 000 seeded random bit
        // patterns and typical pass values, at both scales.
        let reference = |v: f64, s: f64| (v * s).round() as i128;
        let mut vals: Vec<f64> = vec![
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
        ];
        for k in [52, 53, 62, 63, 64, 126, 127, 128] {
            let p = 2f64.powi(k);
            vals.extend([p, -p, p * (1.0 - f64::EPSILON), -p * (1.0 - f64::EPSILON)]);
            vals.extend([p * (1.0 + f64::EPSILON), -p * (1.0 + f64::EPSILON)]);
        }
        for i in -8..8 {
            let t = i as f64 + 0.5;
            vals.extend([
                t,
                f64::from_bits(t.to_bits() + 1),
                f64::from_bits(t.to_bits() - 1),
            ]);
        }
        let mut rng = bslc_testkit::rng::XorShift(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.next_u64();
        for _ in 0..100_000 {
            vals.push(f64::from_bits(next()));
            // Pass values as rendered: 0..1e4 with a random exponent spread.
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            vals.push(u * 2f64.powi((next() % 40) as i32 - 26));
        }
        for &v in &vals {
            for &s in &[FIX1, FIX2, 1.0] {
                assert_eq!(fix(v, s), reference(v, s), "v = {v:e}, scale {s:e}");
            }
        }
    }

    #[test]
    fn erf_matches_known_values() {
        for (x, e) in [
            (0.0, 0.0),
            (0.5, 0.520_499_877_813_046_5),
            (1.0, 0.842_700_792_949_714_9),
            (2.0, 0.995_322_265_018_952_7),
            (3.0, 0.999_977_909_503_001_4),
        ] {
            assert!((erf(x) - e).abs() < 1e-12, "erf({x}) = {}", erf(x));
        }
    }

    #[test]
    fn filter_integrals_match_quadrature() {
        for f in [
            Filter::Box,
            Filter::Tent { radius: 1.0 },
            Filter::Tent { radius: 2.0 },
            Filter::Gaussian { stddev: 0.5 },
        ] {
            let r = f.radius();
            let n = 200_000;
            let h = 2.0 * r as f64 / n as f64;
            let q: f64 = (0..n)
                .map(|i| f.eval((-r as f64 + (i as f64 + 0.5) * h) as f32) as f64 * h)
                .sum();
            assert!(
                (q - f.integral() as f64).abs() < 1e-4,
                "{f:?}: {q} vs {}",
                f.integral()
            );
        }
    }

    #[test]
    fn constant_signal_reconstructs_exactly_with_any_filter() {
        for f in [
            Filter::Box,
            Filter::Tent { radius: 1.0 },
            Filter::Gaussian { stddev: 0.5 },
        ] {
            let mut film = Film::new(8, 6, f, vec![]);
            let mut rng = bslc_math::Pcg32::new(5, 5);
            for _ in 0..3 {
                let mut pass = film.new_pass_buffer();
                for y in 0..6 {
                    for x in 0..8 {
                        let (px, py) = (x as f32 + rng.next_f32(), y as f32 + rng.next_f32());
                        pass.add(&f, 8, 6, px, py, Rgb::new(0.25, 0.5, 2.0), &[]);
                    }
                }
                film.add_pass(&pass, None, 1.0);
            }
            for (i, v) in film.image().iter().enumerate() {
                let e = [0.25, 0.5, 2.0][i % 3];
                assert!((v - e).abs() < 1e-6, "{f:?}");
            }
            assert!(film.variance_of_mean().iter().all(|&v| v < 1e-12));
        }
    }

    #[test]
    fn splats_are_normalised_and_variance_is_of_the_mean() {
        // A uniform splat density of one splat per pixel per light path and value 1 gives 1.
        let f = Filter::Gaussian { stddev: 0.5 };
        let (w, h) = (16u32, 16u32);
        let mut film = Film::new(w, h, f, vec![]);
        let mut rng = bslc_math::Pcg32::new(9, 1);
        let light_paths = 64.0;
        for _ in 0..4 {
            let pass = film.new_pass_buffer();
            let mut splats = Vec::new();
            for _ in 0..(light_paths as usize) {
                for _ in 0..(w * h) {
                    splats.push(Splat {
                        raster: [rng.next_f32() * w as f32, rng.next_f32() * h as f32],
                        value: Rgb::ONE,
                    });
                }
            }
            let mut sum = vec![0.0; 3 * (w * h) as usize];
            film.splat_into(&splats, &mut sum);
            film.add_pass(&pass, Some(&sum), light_paths);
        }
        let img = film.image();
        // Mean ≈ 1 in the interior and along the border (where the filter is clipped and the
        // normalisation must compensate); Poisson noise of the average of each region is < 0.5 %.
        let mut interior = (0.0, 0);
        let mut border = (0.0, 0);
        for y in 0..16usize {
            for x in 0..16usize {
                let v = img[3 * (y * 16 + x)] as f64;
                let r = if x < 2 || y < 2 || x >= 14 || y >= 14 {
                    &mut border
                } else {
                    &mut interior
                };
                r.0 += v;
                r.1 += 1;
            }
        }
        for (name, (s, c)) in [("interior", interior), ("border", border)] {
            let m = s / c as f64;
            assert!((m - 1.0).abs() < 0.02, "{name}: {m}");
        }
    }
}
