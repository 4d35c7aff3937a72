//! Integrators and the shared render driver.
//!
//! The driver renders in passes of one sample per pixel over 16×16 tiles in parallel. Each tile
//! accumulates into a private buffer (with a filter border) and collects its splats; the driver
//! merges tiles and splats in tile order, which keeps images bit-identical on any thread count.
//! Integrators with a per-pass preprocess (the light pass of cache-based BPT) do it in
//! [`Integrator::begin_pass`], which may splat too.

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
}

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
    /// deterministic order) and may update per-pass state (a light vertex cache).
    fn begin_pass(&mut self, _scene: &Scene, _seed: u64, _pass: u32) -> Vec<Splat> {
        Vec::new()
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

/// Result of a render.
pub struct RenderOutput {
    pub film: Film,
    pub elapsed: Duration,
    pub passes: u32,
    pub statistics: Vec<(String, String)>,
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

/// Renders `scene` with `integrator`.
pub fn render<I: Integrator>(
    scene: &Scene,
    integrator: &mut I,
    budget: Budget,
    seed: u64,
    mut progress: impl FnMut(&Progress),
) -> RenderOutput {
    let start = Instant::now();
    let cam = &scene.camera;
    let (w, h) = (cam.width as i32, cam.height as i32);
    let filter = scene.filter;
    let aov_names = integrator.aov_names();
    let aov_count = aov_names.len();
    let mut film = Film::new(cam.width, cam.height, filter, aov_names);
    let border = (filter.radius() - 0.5).ceil().max(0.0) as i32;
    let tiles: Vec<(i32, i32)> = (0..h)
        .step_by(TILE as usize)
        .flat_map(|y| (0..w).step_by(TILE as usize).map(move |x| (x, y)))
        .collect();
    let (max_passes, deadline) = match budget {
        Budget::Samples(n) => (Some(n), None),
        Budget::Time(t, cap) => (cap, Some(t)),
    };
    let mut pass = 0u32;
    let mut pass_buf = film.new_pass_buffer();
    let mut splat_buf = vec![0.0f64; 3 * cam.pixel_count()];
    loop {
        if let Some(m) = max_passes {
            if pass >= m {
                break;
            }
        }
        if let Some(d) = deadline {
            if start.elapsed() >= d && pass > 0 {
                break;
            }
        }
        let light_splats = integrator.begin_pass(scene, seed, pass);
        let integ: &I = integrator;
        let results: Vec<(SampleBuffer, Vec<Splat>)> = tiles
            .par_iter()
            .map(|&(tx, ty)| {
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
                        };
                        let mut l = integ.li(scene, &ray, &mut ctx, &mut scratch);
                        if !l.is_finite() {
                            // Guard: a NaN/Inf sample would poison the pixel forever.
                            l = Rgb::ZERO;
                        }
                        buf.add(&filter, w, h, px, py, l, &aovs);
                    }
                }
                flush_ray_count();
                (buf, splats)
            })
            .collect();
        pass_buf.clear();
        splat_buf.iter_mut().for_each(|v| *v = 0.0);
        film.splat_into(&light_splats, &mut splat_buf);
        let mut any_splat = !light_splats.is_empty();
        for (buf, splats) in &results {
            pass_buf.merge(buf);
            film.splat_into(splats, &mut splat_buf);
            any_splat |= !splats.is_empty();
        }
        let n_l = integrator.light_paths_per_pass(scene);
        film.add_pass(&pass_buf, any_splat.then_some(&splat_buf[..]), n_l);
        pass += 1;
        progress(&Progress {
            passes_done: pass,
            passes_total: max_passes,
            elapsed: start.elapsed(),
            time_budget: deadline,
            camera_samples: pass as u64 * cam.pixel_count() as u64,
        });
    }
    RenderOutput {
        film,
        elapsed: start.elapsed(),
        passes: pass,
        statistics: integrator.statistics(),
    }
}
