//! `lvcbpt`: bidirectional path tracing with a light vertex cache (Davidovič et al. 2014), MIS as
//! docs/algorithm.md §c with explicit count factors, evaluated with the recursive form of
//! [`super::mis`] (Q at light vertices, W at eye vertices).
//!
//! Per pass ([`Integrator::begin_pass`]): N_L light subpaths are traced in parallel, each from its
//! own sampler keyed by (seed, pass, path index), into per-chunk buffers that are concatenated in
//! path-index order (thread-count independent). Once |V| (the non-delta surface vertices, index ≥ 1)
//! is known, n_C (default: the average cached vertices per light path, rounded, ≥ 1) and
//! n_VC = n_C·N_L/|V| are fixed, the Q partials are computed along each path and the t = 1
//! connections are splatted (returned from `begin_pass`, divided by N_L by the driver).
//!
//! Per camera sample ([`Integrator::li`]): the eye subpath is traced, its W partials computed, and
//! every non-delta eye vertex gets NEE (s = 1), its emitter hit (s = 0) and n_C connections to
//! cache vertices chosen uniformly, each weighted by |V|/(n_C·N_L).
//!
//! The culling integrator plugs into the generic parameter `H` ([`ExtraCount`]); the places that
//! call it are the light walk (c_m of Q, lobe toward the successor), the eye walk (stored W terms,
//! `y_index = None`), and at connection time `conn_counts` (c_{s−1}, c_s, c_{s+1}), `lt_weight`
//! (c_{s−1}), `nee_weight` and `hit_weight` (c_2). Its own connections come from
//! [`ExtraCount::extra_connections`] at every non-delta eye vertex after the regular ones: with
//! the combined count c_s = n_VC + n_extra of technique s, the weight w_s of `conn_weight` is
//! split by the shares n_VC/c_s (regular) and n_extra/c_s (extra), so both estimators become
//! contrib·w_s/c_s (the regular one contrib·w_s·(n_VC/c_s)/n_VC; the extra one, whose sampling
//! multiplicity is n_extra, contrib·w_s·(n_extra/c_s)/n_extra). With n_extra = 0 the regular
//! weight is used unchanged (bit-identical to plain LVC-BPT).
//!
//! Vertex merging (`vcm`, `bslcvcm`: [`LvcBptIntegrator::merge`], module [`super::vcm`]) is one
//! more count per vertex, η·p→_j ([`Counts::merge`]), in every count above; the light pass then
//! also builds the pass's range-search grid, and every non-delta eye vertex merges after its
//! connections (no random numbers: the connection stream is that of LVC-BPT).

use super::decompose::Code;
use super::mis::{eye_sum, light_sum, weight_among, weight_from_sums};
use super::vcm::{HashGrid, MergeOptions, VcmMode};
use super::vertex::{
    delta_within, eye_extras, eye_partials, light_partials, Counts, Vertex, VertexKind, DELTA,
    PREV_DELTA, PREV_NO_EXTRA_LIGHT_END, UNHITTABLE,
};
use super::*;
use crate::camera::CameraRay;
use crate::integrator::{Integrator, SampleContext, Technique};
use crate::sampler::Sampler;
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Light paths per parallel chunk of the light pass.
const CHUNK: usize = 256;
/// Sampler tag of LVC light paths.
const LVC_TAG: u64 = 0x4c56_4350_4154_4853;

/// Per-pass cache and timing state.
#[derive(Debug, Default)]
pub(super) struct PassState {
    cache: Vec<Vertex>,
    /// With `decompose`: the light-side label code of every cache vertex (same order).
    cache_code: Vec<super::decompose::Code>,
    n_l: f64,
    n_c: u32,
    n_vc: f32,
    light_time: Duration,
    cache_time: Duration,
    eye_time: Duration,
    eye_start: Option<Instant>,
    passes: u64,
    cache_total: u64,
    light_vertices_total: u64,
    /// Merging radius r_i of the pass and η_VCM = π r_i² N_L (0 without merging).
    pub(super) radius: f32,
    pub(super) eta: f32,
    /// Range-search grid over the cache (built only with merging).
    pub(super) grid: HashGrid,
    grid_time: Duration,
}

/// Which techniques contribute to the image (verification of the extra technique; docs/algorithm.md
/// §d.9). Both restricted modes estimate the same quantity — the sum over every eye vertex z and
/// every cached light vertex y with extra count n_extra(z, y) > 0 of the *unweighted* connection
/// contribution — by two independent estimators, so their images must agree within confidence
/// intervals; the regular techniques (NEE, emitter hits, light tracing) are off in both.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Techniques {
    /// All techniques, combined by MIS (the renderer).
    #[default]
    All,
    /// Only the extra technique's own connections, weight 1: contrib / n_extra per selection.
    ExtraOnly,
    /// Only regular cache connections whose (z, y) the extra technique could have selected
    /// (n_extra > 0), weight 1: contrib · |V|/(n_C·N_L).
    RegularInExtraClass,
    /// As `RegularInExtraClass`, but connecting every eye vertex to *every* cached vertex of the
    /// class (contrib / N_L each): the exact sum that both estimators above estimate, given the
    /// pass's light cache and eye paths. It draws (and ignores) the same n_C random indices as
    /// `ExtraOnly`, so that with the same seed both see identical light caches and eye paths and
    /// their per-pixel difference isolates the culling roulette (a paired test; cost ∝ |V|).
    RegularInExtraClassAll,
}

/// LVC-BPT integrator with an extra-technique hook `H`.
#[derive(Debug, Default)]
pub struct LvcBptIntegrator<H: ExtraCount = NoExtra> {
    pub set: BdptSettings,
    /// N_L per pass (0: the pixel count).
    pub light_paths: u32,
    /// n_C (0: average cached vertices per light path).
    pub connections: u32,
    pub hook: H,
    pub techniques: Techniques,
    /// Vertex merging (`vcm`, `bslcvcm`; module [`super::vcm`]); None: plain LVC-BPT.
    pub merge: Option<MergeOptions>,
    pub stats: Stats,
    pub(super) state: PassState,
}

/// Per-tile scratch (`S`: the hook's scratch, `E`: its [`ExtraCount::EyeData`]).
pub struct LvcScratch<S = (), E = ()> {
    pub eye: Vec<Vertex>,
    /// The hook's data of every eye vertex of the current eye subpath (`eye_data[i]` of
    /// `eye[i]`), built once per subpath and used by all its counts with eye endpoint `eye[i]`.
    pub eye_data: Vec<E>,
    stats: LocalStats,
    pub hook: S,
}

impl<S: Default, E> Default for LvcScratch<S, E> {
    fn default() -> Self {
        LvcScratch {
            eye: Vec::new(),
            eye_data: Vec::new(),
            stats: LocalStats::default(),
            hook: S::default(),
        }
    }
}

impl<H: ExtraCount> LvcBptIntegrator<H> {
    pub fn new(set: BdptSettings, light_paths: u32, connections: u32, hook: H) -> Self {
        LvcBptIntegrator {
            set,
            light_paths,
            connections,
            hook,
            techniques: Techniques::All,
            merge: None,
            stats: Stats::default(),
            state: PassState::default(),
        }
    }

    /// True when the passes build the merge grid (merging on: `vcm` / `bslcvcm`, mode ≠ `vc`).
    pub fn merges(&self) -> bool {
        self.merge.is_some_and(|m| m.mode != VcmMode::Vc)
    }

    /// Heap bytes of the current pass's merge grid (0 without merging).
    pub fn merge_grid_bytes(&self) -> u64 {
        self.state.grid.heap_bytes()
    }

    /// The light vertex cache of the current pass.
    pub fn cache(&self) -> &[Vertex] {
        &self.state.cache
    }

    pub(super) fn counts(&self) -> Counts {
        Counts {
            n_vc: self.state.n_vc,
            n_l: self.state.n_l as f32,
            h: self.set.heuristic,
            eta: self.state.eta,
            vc: if self.connections_run() { 1.0 } else { 0.0 },
        }
    }

    /// The connection techniques (NEE, cache connections, light tracing) run: all but `vcm`'s
    /// merging-only mode.
    #[inline]
    pub(super) fn connections_run(&self) -> bool {
        self.merge.is_none_or(|m| m.mode != VcmMode::Vm)
    }

    /// Mean vertices per light path of pass 0 over its first `paths` light paths: (all vertices,
    /// cached ones, non-delta ones that may splat). A pilot for memory estimates: the light cache
    /// of a pass holds about N_L times the cached mean.
    pub fn pilot_light_vertices(&self, scene: &Scene, seed: u64, paths: usize) -> (f64, f64, f64) {
        let mut verts = Vec::new();
        let (mut all, mut cached, mut splat) = (0usize, 0usize, 0usize);
        for i in 0..paths {
            verts.clear();
            self.trace_light_path(scene, seed, 0, i, &mut verts);
            all += verts.len();
            cached += verts
                .iter()
                .filter(|v| v.kind == VertexKind::Surface && v.flags & DELTA == 0)
                .count();
            splat += verts
                .iter()
                .filter(|v| !(v.kind == VertexKind::Surface && v.delta()))
                .count();
        }
        let n = paths.max(1) as f64;
        (all as f64 / n, cached as f64 / n, splat as f64 / n)
    }

    /// Traces light path `i` of a pass into `out` (all its vertices, y_0 first).
    fn trace_light_path(
        &self,
        scene: &Scene,
        seed: u64,
        pass: u32,
        i: usize,
        out: &mut Vec<Vertex>,
    ) {
        if self.set.light_vertices() == 0 || scene.lights.is_empty() {
            return;
        }
        let mut sampler = Sampler::for_key(&[seed, LVC_TAG, pass as u64, i as u64]);
        trace_light_subpath(scene, &mut sampler, &self.set, &self.hook, out);
    }

    /// c_m (β applied) of the techniques whose eye endpoint is light vertex `y` (index m ≥ 1,
    /// non-delta) with its lobe viewing `view`: the connection's plus merging at y.
    #[inline]
    pub(super) fn light_endpoint_count(
        &self,
        scene: &Scene,
        y: &Vertex,
        view: Vec3,
        c: &Counts,
    ) -> f32 {
        self.endpoint_connection_count(scene, y, y, view, c) + c.merge(y.fwd)
    }

    /// The connection (or NEE) count alone of the technique with eye endpoint x_m = `at` (lobe
    /// viewing `view`) and light endpoint `y`'s predecessor, y being the light vertex at x_m
    /// (`at` is y itself, or the eye vertex merged with it).
    #[inline]
    pub(super) fn endpoint_connection_count(
        &self,
        scene: &Scene,
        y: &Vertex,
        at: &Vertex,
        view: Vec3,
        c: &Counts,
    ) -> f32 {
        if y.index == 1 {
            c.nee(y.nee_ratio)
        } else if y.flags & PREV_DELTA != 0 {
            0.0
        } else {
            let extra = self.hook.extra_count_at(
                scene,
                at,
                view,
                y.prev_p,
                y.flags & PREV_NO_EXTRA_LIGHT_END != 0,
                Some(y.index as u32 - 1),
            );
            c.connection(extra)
        }
    }

    /// The hook's [`ExtraCount::EyeData`] of every vertex of the eye subpath `eye`, into `out`.
    pub(super) fn eye_data_into(&self, scene: &Scene, eye: &[Vertex], out: &mut Vec<H::EyeData>) {
        out.clear();
        out.extend(eye.iter().map(|z| self.hook.eye_data(scene, z)));
    }

    /// c (β applied) of the techniques with eye endpoint `eye[j]` (j ≥ 0; hook data `ed[j]`) and
    /// light endpoint `eye[j+1]` at light index `y_index`, delta if `y_delta`; `fwd_light` is p→
    /// of `eye[j]`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(super) fn eye_endpoint_count(
        &self,
        eye: &[Vertex],
        ed: &[H::EyeData],
        j: usize,
        y_delta: bool,
        y_index: u32,
        fwd_light: f32,
        c: &Counts,
    ) -> f32 {
        let y = &eye[j + 1];
        // z's lobe toward y in the weighted path is the one its eye subpath sampled (z.wo).
        super::vertex::eye_endpoint_count(eye, j, y_delta, fwd_light, c, || {
            self.hook
                .extra_count_eye(&ed[j], y.p(), y.no_extra_light_end(), Some(y_index))
        })
    }

    /// Weight of light tracing from light vertex `y` (s = index + 1 = k).
    pub(super) fn lt_weight(&self, scene: &Scene, y: &Vertex, tc: &ToCamera, c: &Counts) -> f32 {
        let h = c.h;
        let cs = c.light_tracing();
        let light = if y.kind == VertexKind::Light {
            let c0 = if y.flags & UNHITTABLE != 0 { 0.0 } else { 1.0 };
            h.apply(ratio(tc.y_rev, y.fwd)) * c0
        } else {
            let cm = self.light_endpoint_count(scene, y, tc.dir, c);
            light_sum(
                y.partial,
                cm,
                h.apply(ratio(tc.y_rev, y.fwd)),
                h.apply(ratio(tc.y_prev_rev, y.fwd_prev)),
            )
        };
        weight_from_sums(cs, light, 0.0)
    }

    /// Weight of NEE at eye vertex `eye[i]` (s = 1).
    pub(super) fn nee_weight(
        &self,
        eye: &[Vertex],
        ed: &[H::EyeData],
        i: usize,
        n: &Nee,
        c: &Counts,
    ) -> f32 {
        let h = c.h;
        let z = &eye[i];
        let c0 = if n.y0.flags & UNHITTABLE != 0 {
            0.0
        } else {
            1.0
        };
        let light = h.apply(ratio(n.y_rev, n.y0.fwd)) * c0;
        let c1 = c.nee(n.nee_ratio);
        let c2 = self.eye_endpoint_count(eye, ed, i - 1, z.delta(), 1, n.z_prev_rev, c);
        let eye_s = eye_sum(
            z.partial,
            c2,
            h.apply(ratio(n.z_rev, z.fwd)),
            h.apply(ratio(n.z_prev_rev, z.fwd_prev)),
        );
        // Merging at z (x_1) shares the index of NEE.
        weight_among(c1, c.merge(n.z_rev), light, eye_s)
    }

    /// Weight of the emitter hit at eye vertex `eye[i]` (s = 0).
    pub(super) fn hit_weight(
        &self,
        eye: &[Vertex],
        ed: &[H::EyeData],
        i: usize,
        hit: &Hit,
        c: &Counts,
    ) -> f32 {
        let h = c.h;
        let z = &eye[i];
        let u0 = h.apply(ratio(hit.fwd0, z.fwd));
        let eye_s = if i == 1 {
            u0 * c.light_tracing()
        } else {
            let zp = &eye[i - 1];
            // zp and zpp are interior: their sampled lobes are the path's (delta_within).
            let zp_delta = delta_within(eye, i - 1);
            let c1 = if zp_delta {
                0.0
            } else {
                c.nee(hit.nee_ratio) + c.merge(hit.fwd1)
            };
            let u1 = h.apply(ratio(hit.fwd1, z.fwd_prev));
            // W_0 = c_2 + u_2·W_1, recomputed: technique 2's light endpoint has index 1.
            let zpp = &eye[i - 2];
            let c2 = self.eye_endpoint_count(eye, ed, i - 2, zp_delta, 1, zpp.rev, c);
            let u2 = h.apply(ratio(zpp.rev, zpp.fwd));
            let w0 = c2 + u2 * zp.partial;
            eye_sum(w0, c1, u0, u1)
        };
        weight_from_sums(h.apply(1.0), 0.0, eye_s)
    }

    /// Extra count n_extra of connecting cache vertex `y` to the eye vertex whose hook data is
    /// `z_data` (exact y: the value the hook's own selection used, bit for bit).
    #[inline]
    pub(super) fn conn_extra_count(&self, y: &Vertex, z_data: &H::EyeData) -> f32 {
        self.hook
            .extra_count_eye(z_data, y.p(), y.no_extra_light_end(), Some(y.index as u32))
    }

    /// Weight w_s of the connection technique of cache vertex `y` with eye vertex `eye[i]`
    /// (combined count c_s = n_VC + n_extra) and the raw n_extra of technique s.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn conn_weight(
        &self,
        scene: &Scene,
        y: &Vertex,
        eye: &[Vertex],
        ed: &[H::EyeData],
        i: usize,
        cn: &Connection,
        c: &Counts,
    ) -> (f32, f32) {
        let h = c.h;
        let z = &eye[i];
        let s = y.index as u32 + 1;
        let cm = self.light_endpoint_count(scene, y, cn.dir, c);
        let light = light_sum(
            y.partial,
            cm,
            h.apply(ratio(cn.y_rev, y.fwd)),
            h.apply(ratio(cn.y_prev_rev, y.fwd_prev)),
        );
        let extra_s = self.conn_extra_count(y, &ed[i]);
        let cs = c.connection(extra_s);
        let c_next = self.eye_endpoint_count(eye, ed, i - 1, eye[i].delta(), s, cn.z_prev_rev, c);
        let eye_s = eye_sum(
            z.partial,
            c_next,
            h.apply(ratio(cn.z_rev, z.fwd)),
            h.apply(ratio(cn.z_prev_rev, z.fwd_prev)),
        );
        // Merging at z shares the connection's index.
        (weight_among(cs, c.merge(cn.z_rev), light, eye_s), extra_s)
    }
}

impl<H: ExtraCount> Integrator for LvcBptIntegrator<H> {
    type Scratch = LvcScratch<H::Scratch, H::EyeData>;

    fn name(&self) -> &'static str {
        if self.merge.is_some() {
            "vcm"
        } else {
            "lvcbpt"
        }
    }

    fn aov_names(&self) -> Vec<String> {
        self.set.aov_names()
    }

    fn light_paths_per_pass(&self, scene: &Scene) -> f64 {
        if self.light_paths > 0 {
            self.light_paths as f64
        } else {
            scene.camera.pixel_count() as f64
        }
    }

    /// The light pass; None, with the pass state untouched, once `cancel` is set while the light
    /// paths are traced (the longest part).
    fn begin_pass_cancellable(
        &mut self,
        scene: &Scene,
        seed: u64,
        pass: u32,
        cancel: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<Splat>> {
        let t0 = Instant::now();
        if let Some(s) = self.state.eye_start.take() {
            self.state.eye_time += t0.duration_since(s);
        }
        let n_l = self.light_paths_per_pass(scene) as usize;
        let chunks: Vec<usize> = (0..n_l).step_by(CHUNK).collect();
        let this: &Self = self;
        // Phase 1: trace (parallel, per-chunk buffers in path order).
        let mut traced: Vec<(Vec<Vertex>, Vec<u32>)> = chunks
            .par_iter()
            .map(|&start| {
                let end = (start + CHUNK).min(n_l);
                let mut verts = Vec::new();
                let mut offsets = Vec::with_capacity(end - start + 1);
                offsets.push(0u32);
                if cancel() {
                    // The pass is abandoned below: skip the work.
                    return (verts, offsets);
                }
                for i in start..end {
                    this.trace_light_path(scene, seed, pass, i, &mut verts);
                    offsets.push(verts.len() as u32);
                }
                // Every chunk's buffer stays alive until the cache is built: without this, the
                // doubling growth leaves up to as much unused capacity as data in each of them
                // (the memory estimate counts the vertices, not the slack).
                verts.shrink_to_fit();
                (verts, offsets)
            })
            .collect();
        if cancel() {
            // Nothing of the pass state has changed yet (only the eye-time bookkeeping).
            return None;
        }
        let t1 = Instant::now();
        // Counts of the pass.
        let cacheable = |v: &Vertex| v.kind == VertexKind::Surface && v.flags & DELTA == 0;
        let n_cache: usize = traced
            .iter()
            .map(|(v, _)| v.iter().filter(|v| cacheable(v)).count())
            .sum();
        let n_c = if self.connections > 0 {
            self.connections
        } else {
            ((n_cache as f64 / n_l.max(1) as f64).round() as u32).max(1)
        };
        self.state.n_l = n_l as f64;
        self.state.n_c = n_c;
        self.state.n_vc = if n_cache > 0 && self.connections_run() {
            (n_c as f64 * n_l as f64 / n_cache as f64) as f32
        } else {
            0.0
        };
        // Merging: r_i of the pass and η = π r_i² N_L, needed by the Q partials below.
        (self.state.radius, self.state.eta) = match &self.merge {
            Some(m) if self.merges() => {
                let r = m.pass_radius(scene, pass);
                (
                    r,
                    (std::f64::consts::PI * (r as f64).powi(2) * n_l as f64) as f32,
                )
            }
            _ => (0.0, 0.0),
        };
        let counts = self.counts();
        // Q partials along every path, then the flat cache in path order.
        let mut cache = std::mem::take(&mut self.state.cache);
        cache.clear();
        cache.reserve(n_cache);
        let mut total_vertices = 0u64;
        let mut cache_code = std::mem::take(&mut self.state.cache_code);
        cache_code.clear();
        let mut codes = Vec::new();
        for (verts, offsets) in traced.iter_mut() {
            for w in offsets.windows(2) {
                let path = &mut verts[w[0] as usize..w[1] as usize];
                light_partials(path, &counts);
                if let Some(d) = &self.set.decompose {
                    codes.clear();
                    d.light_codes(scene, path, &mut codes);
                    let kept = path.iter().zip(&codes).filter(|(v, _)| cacheable(v));
                    cache_code.extend(kept.map(|(_, c)| *c));
                }
            }
            total_vertices += verts.len() as u64;
            cache.extend(verts.iter().filter(|v| cacheable(v)).copied());
        }
        self.state.cache_code = cache_code;
        let tg = Instant::now();
        if self.state.eta > 0.0 {
            self.state.grid.build(&cache, self.state.radius);
        } else {
            self.state.grid.clear();
        }
        self.state.grid_time += tg.elapsed();
        let t2 = Instant::now();
        // t = 1 splats (parallel per chunk, concatenated in order).
        let this: &Self = self;
        let splat_parts: Vec<(Vec<Splat>, f64)> = traced
            .par_iter()
            .map(|(verts, _)| {
                let mut out = Vec::new();
                let mut sum = 0.0f64;
                for y in verts {
                    if y.kind == VertexKind::Surface && y.delta() {
                        continue;
                    }
                    if this.set.policy(y.index as usize + 1, 1).is_none()
                        || this.techniques != Techniques::All
                        || counts.vc == 0.0
                    {
                        continue;
                    }
                    let Some(tc) = to_camera(scene, y) else {
                        continue;
                    };
                    let w = if this.set.policy(y.index as usize + 1, 1) == Some(true) {
                        this.lt_weight(scene, y, &tc, &counts)
                    } else {
                        1.0
                    };
                    let v = tc.contrib * w;
                    if v != Rgb::ZERO {
                        // Non-finite splats are counted and discarded by the driver.
                        if v.is_finite() {
                            sum += luminance(v) as f64;
                        }
                        out.push(splat(tc.splat_raster, v));
                    }
                }
                (out, sum)
            })
            .collect();
        let mut splats = Vec::with_capacity(splat_parts.iter().map(|p| p.0.len()).sum());
        let mut lt_sum = 0.0;
        for (p, s) in splat_parts {
            splats.extend(p);
            lt_sum += s;
        }
        let t3 = Instant::now();
        self.state.cache_total += cache.len() as u64;
        self.state.light_vertices_total += total_vertices;
        self.state.cache = cache;
        self.state.light_time += (t1 - t0) + (t3 - t2);
        self.state.cache_time += t2 - t1;
        self.state.passes += 1;
        if let Ok(mut g) = self.stats.inner.lock() {
            g.class_sum[Class::LightTrace as usize] += lt_sum;
        }
        self.state.eye_start = Some(Instant::now());
        Some(splats)
    }

    fn li(
        &self,
        scene: &Scene,
        cam_ray: &CameraRay,
        ctx: &mut SampleContext,
        sc: &mut LvcScratch<H::Scratch, H::EyeData>,
    ) -> Rgb {
        let set = &self.set;
        let c = self.counts();
        let LvcScratch {
            eye,
            eye_data,
            stats,
            hook: hook_scratch,
        } = sc;
        let sampler = &mut ctx.sampler;
        let nf = &mut *ctx.non_finite;
        let escape = trace_eye_subpath(scene, sampler, set, &self.hook, cam_ray, eye);
        self.eye_data_into(scene, eye, eye_data);
        let ed: &[H::EyeData] = eye_data;
        eye_extras(&self.hook, eye, ed);
        eye_partials(eye, &c);
        stats.samples += 1;
        let cache = &self.state.cache;
        let n_cache = cache.len();
        let conn_scale = n_cache as f32 / (self.state.n_c as f32 * c.n_l);
        let mut l = Rgb::ZERO;
        let all = self.techniques == Techniques::All;
        // `decompose`: labels of eye[1..=i] (module `decompose`); stays empty when off.
        let dec = set.decompose.as_ref();
        let mut prefix = Code::default();
        for i in 1..eye.len() {
            let z = eye[i];
            let t = i + 1;
            stats.eye_vertices += 1;
            // An emitter hit at z ends the path there: its interior is eye[1..i−1].
            let before_z = prefix;
            if let Some(d) = dec {
                prefix = prefix.push(d.label(scene, &z));
            }
            if all {
                let w = |hit: &Hit| self.hit_weight(eye, ed, i, hit, &c);
                let v = add_emitter_hit(scene, set, eye, i, &mut l, stats, nf, ctx.aovs, w);
                if let (Some(d), Some(v)) = (dec, v) {
                    d.record(ctx.aovs, Technique::Hit, before_z, v);
                }
            }
            if z.delta() {
                continue;
            }
            if c.eta > 0.0 && all {
                self.merge_at(scene, eye, ed, i, &c, &mut l, stats, nf);
            }
            if all && set.depth_ok(i + 1) && !scene.lights.is_empty() {
                if let Some(pol) = set.policy(1, t) {
                    if let Some(n) = nee(scene, &z, sampler) {
                        let w = if !pol {
                            1.0
                        } else if c.vc == 0.0 {
                            // Merging only: NEE is not a technique (every emitter, infinite
                            // ones included, starts light subpaths that merging reaches).
                            0.0
                        } else {
                            self.nee_weight(eye, ed, i, &n, &c)
                        };
                        if accumulate(&mut l, stats, nf, Technique::Nee, n.contrib * w) {
                            record_aov(set, ctx.aovs, 1, t, n.contrib, w);
                            if let Some(d) = dec {
                                d.record(ctx.aovs, Technique::Nee, prefix, n.contrib * w);
                            }
                        }
                    }
                }
            }
            if n_cache == 0 || !set.depth_ok(i + 2) || c.vc == 0.0 {
                continue;
            }
            if self.techniques == Techniques::RegularInExtraClassAll {
                for _ in 0..self.state.n_c {
                    sampler.next_index(n_cache as u32);
                }
                for y in cache {
                    let s = y.index as usize + 1;
                    if !set.depth_ok(s + i)
                        || set.policy(s, t).is_none()
                        || !(self.conn_extra_count(y, &ed[i]) > 0.0)
                    {
                        continue;
                    }
                    stats.connections += 1;
                    if let Some(cn) = connect(scene, y, &z) {
                        let v = cn.contrib * (1.0 / c.n_l);
                        if let Some(v) = nf.check(Technique::Connection, v) {
                            l += v;
                            stats.add(Class::Connect, v);
                        }
                    }
                }
                continue;
            }
            for _ in 0..self.state.n_c {
                let ci = sampler.next_index(n_cache as u32) as usize;
                let y = &cache[ci];
                let s = y.index as usize + 1;
                stats.connections += 1;
                if !set.depth_ok(s + i) || self.techniques == Techniques::ExtraOnly {
                    continue;
                }
                if self.techniques == Techniques::RegularInExtraClass {
                    if !(self.conn_extra_count(y, &ed[i]) > 0.0) || set.policy(s, t).is_none() {
                        continue;
                    }
                    if let Some(cn) = connect(scene, y, &z) {
                        accumulate(
                            &mut l,
                            stats,
                            nf,
                            Technique::Connection,
                            cn.contrib * conn_scale,
                        );
                    }
                    continue;
                }
                let Some(pol) = set.policy(s, t) else {
                    continue;
                };
                let Some(cn) = connect(scene, y, &z) else {
                    continue;
                };
                let w = if pol {
                    let (w, extra_s) = self.conn_weight(scene, y, eye, ed, i, &cn, &c);
                    if extra_s > 0.0 {
                        w * (c.n_vc / (c.n_vc + extra_s))
                    } else {
                        w
                    }
                } else {
                    1.0
                };
                let v = cn.contrib * (w * conn_scale);
                if accumulate(&mut l, stats, nf, Technique::Connection, v) {
                    record_aov(set, ctx.aovs, s, t, cn.contrib * conn_scale, w);
                    if let Some(d) = dec {
                        let code = prefix.join(self.state.cache_code[ci]);
                        d.record(ctx.aovs, Technique::Connection, code, v);
                    }
                }
            }
            // Extra technique (backward culling): light endpoints have index ≥ 2, so s ≥ 3.
            if set.depth_ok(i + 3)
                && !matches!(
                    self.techniques,
                    Techniques::RegularInExtraClass | Techniques::RegularInExtraClassAll
                )
            {
                let id = ((ctx.pixel as u64) << 16) | i as u64;
                let aovs = &mut *ctx.aovs;
                let eye_ref: &[Vertex] = eye;
                let cache_code = &self.state.cache_code;
                self.hook
                    .extra_connections(&ed[i], id, hook_scratch, |ci, p| {
                        let Some(y) = cache.get(ci as usize) else {
                            return;
                        };
                        let s = y.index as usize + 1;
                        if !set.depth_ok(s + i) {
                            return;
                        }
                        // `unweighted` strategies render the regular connection alone (it
                        // estimates the whole technique); the extra one would double it.
                        if set.policy(s, t) != Some(true) {
                            return;
                        }
                        stats.extra_selected += 1;
                        let Some(cn) = connect_counted(scene, y, &z, &mut stats.extra_shadow_rays)
                        else {
                            return;
                        };
                        if !all {
                            // Culling alone, weight 1: contrib / n_extra (= contrib/(N_L·P)).
                            let extra = self.conn_extra_count(y, &ed[i]);
                            if !(extra > 0.0) {
                                return;
                            }
                            let v = cn.contrib * (1.0 / extra);
                            if accumulate(&mut l, stats, nf, Technique::Culling, v) {
                                stats.extra_connected += 1;
                            }
                            return;
                        }
                        let (w, extra_s) = self.conn_weight(scene, y, eye_ref, ed, i, &cn, &c);
                        if !(extra_s > 0.0) || !(p > 0.0) {
                            // Cannot happen when the hook is consistent: its selection implies
                            // n_extra > 0 for this technique.
                            return;
                        }
                        // contrib · w_s/c_s = (contrib/n_extra) · (w_s · n_extra/c_s).
                        let (w, unweighted) = (
                            w * (extra_s / (c.n_vc + extra_s)),
                            cn.contrib * (1.0 / extra_s),
                        );
                        if accumulate(&mut l, stats, nf, Technique::Culling, unweighted * w) {
                            stats.extra_connected += 1;
                            record_aov(set, aovs, s, t, unweighted, w);
                            if let Some(d) = dec {
                                let code = prefix.join(cache_code[ci as usize]);
                                d.record(aovs, Technique::Culling, code, unweighted * w);
                            }
                        }
                    });
            }
        }
        if let (true, Some(esc), Some(env)) = (all, escape, scene.environment) {
            let v = add_env_hit(scene, set, eye, &esc, env, &mut l, stats, nf, |eye, hit| {
                // `eye` holds the escape's pseudo vertex too: `ed` covers the vertices before
                // it, the only eye endpoints the hit's counts use.
                self.hit_weight(eye, ed, eye.len() - 1, hit, &c)
            });
            if let (Some(d), Some(v)) = (dec, v) {
                // The environment follows the last eye vertex: all of them are interior.
                d.record(ctx.aovs, Technique::Hit, prefix, v);
            }
        }
        if last_in_tile(scene, ctx.pixel) {
            self.stats.flush(stats);
            self.hook.flush(hook_scratch);
        }
        l
    }

    fn statistics(&self) -> Vec<(String, String)> {
        let st = self.stats.snapshot();
        let ps = &self.state;
        let mut out = Vec::new();
        class_share_lines(&st, ps.n_l.max(1.0), &mut out);
        let passes = ps.passes.max(1) as f64;
        out.push((
            "connections per eye vertex".into(),
            format!(
                "{:.3}",
                st.connections as f64 / (st.eye_vertices.max(1)) as f64
            ),
        ));
        out.push(("light paths per pass (N_L)".into(), format!("{}", ps.n_l)));
        out.push(("connections per vertex (n_C)".into(), format!("{}", ps.n_c)));
        out.push((
            "cache size (mean |V| per pass)".into(),
            format!("{:.1}", ps.cache_total as f64 / passes),
        ));
        out.push((
            "light vertices per path (all)".into(),
            format!(
                "{:.3}",
                ps.light_vertices_total as f64 / (passes * ps.n_l.max(1.0))
            ),
        ));
        let eye_time = ps.eye_time + ps.eye_start.map(|s| s.elapsed()).unwrap_or(Duration::ZERO);
        out.push((
            "time light pass (trace + t=1)".into(),
            format!("{:.3} s", ps.light_time.as_secs_f64()),
        ));
        out.push((
            "time cache build".into(),
            format!("{:.3} s", ps.cache_time.as_secs_f64()),
        ));
        out.push((
            "time eye pass".into(),
            format!("{:.3} s", eye_time.as_secs_f64()),
        ));
        if let Some(m) = &self.merge {
            out.push((
                "merging: mode, radius of the last pass".into(),
                format!("{}, {}", m.mode.name(), ps.radius),
            ));
            out.push((
                "merging: light vertices merged per eye vertex".into(),
                format!("{:.3}", st.merges as f64 / (st.eye_vertices.max(1)) as f64),
            ));
            out.push((
                "merging: time grid build".into(),
                format!("{:.3} s", ps.grid_time.as_secs_f64()),
            ));
        }
        out
    }
}

/// Reads `light_paths` and `connections` (0 = automatic) of `lvcbpt` and `bslc`.
pub(crate) fn cache_counts(
    props: Option<&bslc_scene::Props>,
) -> Result<(u32, u32), bslc_scene::Diagnostic> {
    let (lp, nc) = match props {
        Some(p) => (p.int_or("light_paths", 0)?, p.int_or("connections", 0)?),
        None => (0, 0),
    };
    if !(0..=u32::MAX as i64).contains(&lp) || !(0..=1 << 20).contains(&nc) {
        return Err(bslc_scene::Diagnostic::error(
            "lvcbpt: light_paths and connections must be >= 0 (0 = automatic)",
            props.and_then(|p| p.property("light_paths").map(|x| x.value_span)),
        ));
    }
    Ok((lp as u32, nc as u32))
}

/// Reads `lvcbpt`: the settings of [`super::bdpt_settings`] and [`cache_counts`].
pub(crate) fn from_props(
    a: &mut crate::integrator::factory::IntegratorArgs,
) -> Result<crate::integrator::factory::AnyIntegrator, bslc_scene::Diagnostic> {
    let set = super::bdpt_settings(a.props, a.overrides)?;
    let (lp, nc) = cache_counts(a.props)?;
    Ok(crate::integrator::factory::AnyIntegrator::Lvc(Box::new(
        LvcBptIntegrator::new(set, lp, nc, NoExtra),
    )))
}
