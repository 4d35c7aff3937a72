//! Integrators and the shared render driver.
//!
//! The driver renders in passes of one sample per pixel over 16×16 tiles in parallel. Each tile
//! accumulates into a private buffer (with a filter border) and collects its splats; the driver
//! merges tiles and splats in tile order, which keeps images bit-identical on any thread count.
//! Integrators with a per-pass preprocess (the light pass of cache-based BPT) do it in
//! [`Integrator::begin_pass`], which may splat too.
//!
//! Non-finite values never reach the film: integrators test each technique's weighted
//! contribution with [`NonFinite::check`] (through [`SampleContext::non_finite`]) before adding
//! it, the driver tests every splat (light tracing, t = 1), every camera sample's total and every
//! AOV value, and each discarded value is counted per technique ([`RenderOutput::non_finite`],
//! also the last line of [`RenderOutput::statistics`]), so a NaN/Inf is reported, not hidden.

use crate::camera::CameraRay;
use crate::film::{Film, SampleBuffer, Splat};
use crate::sampler::Sampler;
use crate::scene::Scene;
use bslc_math::Rgb;
use rayon::prelude::*;

pub mod ao;
pub mod bdpt;
pub mod factory;
pub mod path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Per-sample context handed to an integrator.
pub struct SampleContext<'a> {
    pub sampler: Sampler,
    /// Light-tracing contributions of this sample (raster position + value per light path).
    pub splats: &'a mut Vec<Splat>,
    /// AOV values of this sample (same order as [`Integrator::aov_names`]).
    pub aovs: &'a mut [f32],
    /// Index of the pass (the sample index of every pixel).
    pub pass: u32,
    pub pixel: u32,
    /// Counter of discarded non-finite contributions of this tile.
    pub non_finite: &'a mut NonFinite,
}

/// Technique classes of [`NonFinite`] (the integrators' techniques, and the driver's own checks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Technique {
    /// Emitter hit by the eye path (s = 0; `path`: BSDF sampling), environment included.
    Hit = 0,
    /// Next-event estimation (s = 1).
    Nee = 1,
    /// Vertex connection (s ≥ 2, t ≥ 2), regular.
    Connection = 2,
    /// Connection selected by backward culling (`bslc`).
    Culling = 3,
    /// Light-tracing splat (t = 1), checked by the driver.
    LightTrace = 4,
    /// A camera sample's total (finite terms can still sum to ∞), checked by the driver.
    Sample = 5,
    /// An AOV value, checked by the driver.
    Aov = 6,
    /// Vertex merging (`vcm`, `bslcvcm`).
    Merge = 7,
}

/// Names of the non-finite counters, in [`Technique`] order (also the Python package's).
pub const TECHNIQUE_NAMES: [&str; 8] = [
    "hit",
    "nee",
    "connection",
    "culling",
    "light tracing",
    "sample total",
    "aov",
    "merging",
];

/// Counts of non-finite (NaN/±∞) values discarded per [`Technique`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NonFinite {
    pub counts: [u64; 8],
}

impl NonFinite {
    /// `Some(v)` if `v` is finite; otherwise counts it under `t` and returns None.
    #[inline]
    pub fn check(&mut self, t: Technique, v: Rgb) -> Option<Rgb> {
        if v.is_finite() {
            Some(v)
        } else {
            self.counts[t as usize] += 1;
            None
        }
    }

    /// Discarded values of technique `t`.
    pub fn get(&self, t: Technique) -> u64 {
        self.counts[t as usize]
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    pub fn merge(&mut self, o: &NonFinite) {
        for (a, b) in self.counts.iter_mut().zip(o.counts) {
            *a += b;
        }
    }

    /// "0", or the total with the non-zero techniques: "3 (nee 2, light tracing 1)".
    pub fn summary(&self) -> String {
        let parts: Vec<String> = TECHNIQUE_NAMES
            .iter()
            .zip(self.counts)
            .filter(|(_, c)| *c > 0)
            .map(|(n, c)| format!("{n} {c}"))
            .collect();
        if parts.is_empty() {
            "0".into()
        } else {
            format!("{} ({})", self.total(), parts.join(", "))
        }
    }
}

/// Statistics key of the non-finite line.
pub const NON_FINITE_KEY: &str = "non-finite contributions (discarded, not in the image)";

/// A rendering algorithm.
pub trait Integrator: Send + Sync {
    /// Per-thread scratch memory (subpath buffers) reused across samples of a tile.
    type Scratch: Default + Send;

    /// Name used in metadata and statistics.
    fn name(&self) -> &'static str;

    /// Names of the AOV channels this integrator writes (`albedo.R`, ...), flattened.
    fn aov_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Called once before each pass; returns the splats of the pass's light paths (in a
    /// deterministic order) and may update per-pass state (a light vertex cache). The light pass
    /// that is never cancelled: integrators implement [`Integrator::begin_pass_cancellable`].
    fn begin_pass(&mut self, scene: &Scene, seed: u64, pass: u32) -> Vec<Splat> {
        self.begin_pass_cancellable(scene, seed, pass, &|| false)
            .unwrap_or_default()
    }

    /// [`Integrator::begin_pass`] that gives up (returning None, with the integrator's per-pass
    /// state as before the call) once `cancel` returns true: integrators with a light pass
    /// override it (the default has none: no splats, no state), and those whose light pass is long
    /// (N_L light paths) check `cancel` so that an interrupt is answered within a fraction of a
    /// pass.
    fn begin_pass_cancellable(
        &mut self,
        _scene: &Scene,
        _seed: u64,
        _pass: u32,
        _cancel: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<Splat>> {
        Some(Vec::new())
    }

    /// Number of light paths N_L whose splats a pass's splat buffer holds (the splat sum is
    /// divided by it). Integrators that trace one light path per camera sample return the pixel
    /// count; integrators that do not splat may return anything positive.
    fn light_paths_per_pass(&self, scene: &Scene) -> f64 {
        scene.camera.pixel_count() as f64
    }

    /// Radiance estimate of one camera sample.
    fn li(
        &self,
        scene: &Scene,
        ray: &CameraRay,
        ctx: &mut SampleContext,
        scratch: &mut Self::Scratch,
    ) -> Rgb;

    /// Integrator-specific statistics for the report (name, value).
    fn statistics(&self) -> Vec<(String, String)> {
        Vec::new()
    }
}

/// How long to render.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    Samples(u32),
    /// Wall-clock seconds (passes keep being started until the time runs out), with an optional
    /// sample cap.
    Time(Duration, Option<u32>),
}

/// Progress report after each pass.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub passes_done: u32,
    pub passes_total: Option<u32>,
    pub elapsed: Duration,
    pub time_budget: Option<Duration>,
    pub camera_samples: u64,
}

/// Where a render starts and what may stop it early: resuming a checkpoint, rendering one range
/// of a frame's passes (distributed rendering), interrupts. Passes are seeded by their index, so
/// passes `[a, b)` rendered by any call are exactly the passes `[a, b)` of one whole render, and
/// [`Film::merge`] of the parts is bit-identical to the whole.
#[derive(Default)]
pub struct RenderControl<'a> {
    /// Index of the first pass to render.
    pub first_pass: u32,
    /// A film to continue (e.g. from a checkpoint: its passes count as done); `None`: empty.
    pub film: Option<Film>,
    /// Polled between tiles: once set, the pass in flight is abandoned (its partial sums are
    /// dropped, so the film holds whole passes only) and the render returns with `interrupted`.
    pub cancel: Option<&'a AtomicBool>,
}

/// Result of a render.
pub struct RenderOutput {
    pub film: Film,
    pub elapsed: Duration,
    /// Passes rendered by this call (the film may hold more when it was continued).
    pub passes: u32,
    /// Index of the pass after the last one rendered (first_pass + passes).
    pub next_pass: u32,
    /// True when [`RenderControl::cancel`] stopped the render before its budget was used.
    pub interrupted: bool,
    /// Integrator statistics, then the [`NON_FINITE_KEY`] line.
    pub statistics: Vec<(String, String)>,
    /// Non-finite values discarded per technique.
    pub non_finite: NonFinite,
}

const TILE: i32 = 16;

static RAYS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

thread_local! {
    static LOCAL_RAYS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Counts one traced ray (closest-hit or shadow) on this thread.
#[inline]
pub fn count_ray() {
    LOCAL_RAYS.with(|c| c.set(c.get() + 1));
}

fn flush_ray_count() {
    let n = LOCAL_RAYS.with(|c| c.replace(0));
    RAYS.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
}

/// Total rays traced by this process so far (flushed after every tile).
pub fn rays_traced() -> u64 {
    RAYS.load(std::sync::atomic::Ordering::Relaxed)
}

/// Renders `scene` with `integrator`: passes `0..` until the budget is used.
pub fn render<I: Integrator>(
    scene: &Scene,
    integrator: &mut I,
    budget: Budget,
    seed: u64,
    progress: impl FnMut(&Progress),
) -> RenderOutput {
    render_with(
        scene,
        integrator,
        budget,
        seed,
        RenderControl::default(),
        progress,
    )
}

/// Renders passes `control.first_pass..` of `scene` with `integrator` into `control.film` (or a
/// new film) until the budget (counted for this call) is used or `control.cancel` is set.
/// A continued film must have been made for the same scene and integrator (its size, filter and
/// AOVs are checked: a mismatch panics, since callers validate resumed state before).
pub fn render_with<I: Integrator>(
    scene: &Scene,
    integrator: &mut I,
    budget: Budget,
    seed: u64,
    control: RenderControl,
    mut progress: impl FnMut(&Progress),
) -> RenderOutput {
    let start = Instant::now();
    let cam = &scene.camera;
    let (w, h) = (cam.width as i32, cam.height as i32);
    let filter = scene.filter;
    let aov_names = integrator.aov_names();
    let aov_count = aov_names.len();
    let mut film = match control.film {
        Some(f) => {
            assert!(
                f.width == cam.width
                    && f.height == cam.height
                    && f.filter == filter
                    && f.aov_names == aov_names,
                "continued film does not match the scene and integrator"
            );
            f
        }
        None => Film::new(cam.width, cam.height, filter, aov_names),
    };
    let passes_before = film.passes;
    let cancelled = || control.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let mut interrupted = false;
    let border = (filter.radius() - 0.5).ceil().max(0.0) as i32;
    let tiles: Vec<(i32, i32)> = (0..h)
        .step_by(TILE as usize)
        .flat_map(|y| (0..w).step_by(TILE as usize).map(move |x| (x, y)))
        .collect();
    let (max_passes, deadline) = match budget {
        Budget::Samples(n) => (Some(n), None),
        Budget::Time(t, cap) => (cap, Some(t)),
    };
    let mut done = 0u32;
    let mut pass_buf = film.new_pass_buffer();
    let mut splat_buf = vec![0.0f64; 3 * cam.pixel_count()];
    let mut non_finite = NonFinite::default();
    loop {
        if let Some(m) = max_passes {
            if done >= m {
                break;
            }
        }
        if let Some(d) = deadline {
            if start.elapsed() >= d && done > 0 {
                break;
            }
        }
        if cancelled() {
            interrupted = true;
            break;
        }
        let pass = control.first_pass + done;
        let Some(mut light_splats) =
            integrator.begin_pass_cancellable(scene, seed, pass, &cancelled)
        else {
            interrupted = true;
            break;
        };
        drop_non_finite_splats(&mut light_splats, &mut non_finite);
        let integ: &I = integrator;
        let results: Vec<(SampleBuffer, Vec<Splat>, NonFinite)> = tiles
            .par_iter()
            .map(|&(tx, ty)| {
                if cancelled() {
                    // The pass is dropped below: skip the work.
                    return (
                        SampleBuffer::new(0, 0, 0, 0, aov_count),
                        Vec::new(),
                        NonFinite::default(),
                    );
                }
                let tw = TILE.min(w - tx);
                let th = TILE.min(h - ty);
                let mut buf = SampleBuffer::new(
                    tx - border,
                    ty - border,
                    tw + 2 * border,
                    th + 2 * border,
                    aov_count,
                );
                let mut splats = Vec::new();
                let mut scratch = I::Scratch::default();
                let mut aovs = vec![0.0f32; aov_count];
                let mut nf = NonFinite::default();
                for y in ty..ty + th {
                    for x in tx..tx + tw {
                        let pixel = (y * w + x) as u32;
                        let mut sampler = Sampler::for_pixel(seed, pixel as u64, pass as u64);
                        let jitter = sampler.next_2d();
                        let (px, py) = (x as f32 + jitter.x, y as f32 + jitter.y);
                        let ray = cam.generate_ray(px, py);
                        aovs.iter_mut().for_each(|a| *a = 0.0);
                        let mut ctx = SampleContext {
                            sampler,
                            splats: &mut splats,
                            aovs: &mut aovs,
                            pass,
                            pixel,
                            non_finite: &mut nf,
                        };
                        let l = integ.li(scene, &ray, &mut ctx, &mut scratch);
                        // A NaN/Inf sample would poison the pixel forever: counted, not added.
                        let l = nf.check(Technique::Sample, l).unwrap_or(Rgb::ZERO);
                        for a in aovs.iter_mut().filter(|a| !a.is_finite()) {
                            nf.counts[Technique::Aov as usize] += 1;
                            *a = 0.0;
                        }
                        buf.add(&filter, w, h, px, py, l, &aovs);
                    }
                }
                flush_ray_count();
                drop_non_finite_splats(&mut splats, &mut nf);
                (buf, splats, nf)
            })
            .collect();
        if cancelled() {
            // Some tiles may have been skipped: the pass is incomplete and is not added.
            interrupted = true;
            break;
        }
        pass_buf.clear();
        splat_buf.iter_mut().for_each(|v| *v = 0.0);
        film.splat_into(&light_splats, &mut splat_buf);
        let mut any_splat = !light_splats.is_empty();
        for (buf, splats, nf) in &results {
            non_finite.merge(nf);
            pass_buf.merge(buf);
            film.splat_into(splats, &mut splat_buf);
            any_splat |= !splats.is_empty();
        }
        let n_l = integrator.light_paths_per_pass(scene);
        film.add_pass(&pass_buf, any_splat.then_some(&splat_buf[..]), n_l);
        done += 1;
        progress(&Progress {
            passes_done: film.passes,
            passes_total: max_passes.map(|m| passes_before + m),
            elapsed: start.elapsed(),
            time_budget: deadline,
            camera_samples: film.passes as u64 * cam.pixel_count() as u64,
        });
    }
    let mut statistics = integrator.statistics();
    statistics.push((NON_FINITE_KEY.to_string(), non_finite.summary()));
    RenderOutput {
        film,
        elapsed: start.elapsed(),
        passes: done,
        next_pass: control.first_pass + done,
        interrupted,
        statistics,
        non_finite,
    }
}

/// Removes non-finite splats (light tracing, t = 1), counting them.
fn drop_non_finite_splats(splats: &mut Vec<Splat>, nf: &mut NonFinite) {
    splats.retain(|s| {
        // A non-finite raster position would land on an arbitrary pixel: counted the same way.
        let v = if s.raster.iter().all(|r| r.is_finite()) {
            s.value
        } else {
            Rgb::splat(f32::NAN)
        };
        nf.check(Technique::LightTrace, v).is_some()
    });
}
