//! Bidirectional path tracing: `bdpt` (Veach 1997 ch. 10, all (s,t) techniques, one light subpath
//! per camera sample) and `lvcbpt` (light vertex cache BPT, Davidovič et al. 2014), with MIS
//! weights from the pure functions of [`mis`] (docs/algorithm.md §c).
//!
//! Techniques (s light vertices, t eye vertices, k = s+t−1 segments):
//! * s = 0: the eye subpath hits an emitter (count 1);
//! * s = 1, t ≥ 2: next-event estimation with a fresh light sample (count 1; its different x_0
//!   density is folded into the count as p_NEE/p_emit);
//! * s ≥ 2, t ≥ 2: vertex connections (count 1 in `bdpt`, n_VC = n_C·N_L/|V| in `lvcbpt`, plus the
//!   culling hook's extra count, [`ExtraCount`]);
//! * t = 1: light tracing, splatted through the camera's importance and raster mapping (count N_L
//!   with per-pixel camera densities; `bdpt` pushes one light path's splats per camera sample into
//!   `ctx.splats`, the driver divides by N_L = pixel count).
//!
//! Infinite emitters (envmap, constant, directional) start light subpaths as in pbrt-v4: a
//! direction from the emitter's directional distribution, then a point on the disk of the scene's
//! bounding sphere perpendicular to it (p_pos = 1/(πR²)). Their paths get the full MIS like area
//! lights; the endpoint x_0 is a direction, so p→_0 and p←_0 are solid-angle densities and
//! p→_1 = p_pos·|cos θ_1| (docs/algorithm.md §c, "Infinite emitters"). The one technique left out
//! is light tracing of x_0 itself (s = 1, t = 1: the camera seeing the environment directly,
//! which a disk point reaches with probability 0): that one-segment path has only its emitter
//! hit, weight 1.
//!
//! Options (XML properties of `<integrator type="bdpt"|"lvcbpt">`):
//! `max_depth` (segments, −1 unbounded, as `path`), `rr_depth` (5), `hide_emitters`,
//! `heuristic` ("balance" default | "power") or `power_heuristic` (bool),
//! `strategy` ("s,t": render only that technique) with `unweighted` (bool: without MIS weight),
//! `strategy_images` (bool) + `strategy_max_depth` (int, default 4): AOV channels
//! `st_<s>_<t>.R/G/B` (weighted) and `st_<s>_<t>_unweighted.R/G/B` for every technique with t ≥ 2
//! and k ≤ strategy_max_depth (t = 1 goes through splats and cannot be an AOV: use `strategy`).
//! `lvcbpt` adds `light_paths` (N_L per pass, 0 = pixel count) and `connections` (n_C, 0 = the
//! average number of cached vertices per light path, rounded, at least 1).
//! `lvcbpt` and `bslc` (not `bdpt`, `vcm`, `bslcvcm`: a clear error) take `decompose` (bool),
//! `decompose_depth` (1..=12, default 4) and `decompose_prefix` (e.g. "EG"; at most 5 labels
//! after it): error-decomposition AOVs by technique and path class, after the strategy images
//! (module [`decompose`]). `bslc` takes every `lvcbpt` option plus `c`, `alpha_max`,
//! `light_alpha_min`, `rng` and `culling` (see [`bslc`]).

pub mod bslc;
#[doc(hidden)]
pub mod check;
pub mod classic;
pub mod decompose;
pub mod lvc;
pub mod mis;
pub mod vcm;
pub mod vertex;

use crate::camera::CameraProjection;
use crate::film::Splat;
use crate::scene::Scene;
use bslc_bsdf::TransportMode;
use bslc_math::{luminance, Rgb, Vec3};
use mis::{ratio, Heuristic};
use std::sync::Mutex;
use vertex::{Vertex, VertexKind, INFINITE_LIGHT, POINT_LIGHT, PREV_DELTA, UNHITTABLE};

pub use bslc::{BslcIntegrator, BslcOptions, CullHook};
pub use classic::BdptIntegrator;
pub use lvc::LvcBptIntegrator;

/// Hook for the count factor of one extra technique per (eye endpoint, light-side neighbour): the
/// backward-culling technique n^cull_j = N_L · P(x_j, x_{j−1}) · e_j (docs/algorithm.md §c). Both MIS
/// forms include it for every regular connection technique j (2 ≤ j ≤ k−1); hit, NEE and light
/// tracing never call it.
pub trait ExtraCount: Send + Sync {
    /// Raw (not β-powered) extra count of the technique whose eye endpoint is `z` = x_j, with the
    /// "view" direction `view` (unit, from z toward x_{j+1}, its eye-side neighbour) and light
    /// endpoint y = x_{j−1} at position `y`. `y_excluded`: y cannot be this technique's light
    /// endpoint — it is delta (then the technique is invalid anyway) or the hook excluded it
    /// ([`ExtraCount::excludes_light_endpoint`], the vertex flag `NO_EXTRA_LIGHT_END`); the count
    /// must then be 0. `y_index` = j−1, the light-subpath index of y, when known; `None` for terms
    /// stored on eye subpaths, whose use guarantees j−1 ≥ 2. At connection time y's exact
    /// position is known, so a hook whose count depends on it reproduces the value its own
    /// sampling used bit for bit.
    #[allow(clippy::too_many_arguments)]
    fn extra_count_at(
        &self,
        scene: &Scene,
        z: &Vertex,
        view: Vec3,
        y: Vec3,
        y_excluded: bool,
        y_index: Option<u32>,
    ) -> f32;

    /// Whether the extra technique never takes a vertex with BSDF `bsdf` as its light endpoint
    /// (called once when a subpath vertex is created; the answer is kept in the vertex's flags,
    /// so it must depend on the BSDF alone). The technique must then never select such a vertex,
    /// and every count with it as light endpoint is 0 (`y_excluded`). Default: none excluded.
    #[inline]
    fn excludes_light_endpoint(&self, _bsdf: &bslc_bsdf::SurfaceBsdf) -> bool {
        false
    }

    /// As [`ExtraCount::extra_count_at`] with the light endpoint given by its unit direction
    /// `to_y` from z and its distance `dist_y` (the records stored along subpaths).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn extra_count(
        &self,
        scene: &Scene,
        z: &Vertex,
        view: Vec3,
        to_y: Vec3,
        dist_y: f32,
        y_excluded: bool,
        y_index: Option<u32>,
    ) -> f32 {
        self.extra_count_at(scene, z, view, z.p() + to_y * dist_y, y_excluded, y_index)
    }

    /// Per-tile scratch of the hook's extra connections (statistics, buffers).
    type Scratch: Default + Send;

    /// What the hook precomputes once per eye-subpath vertex z for its counts with z as eye
    /// endpoint viewing z's own predecessor (`bslc`: the culling lobe). An eye vertex takes part
    /// in about seven counts per path (its traversal, its connections, the eye-endpoint counts of
    /// the next vertex's NEE and connections); building it once serves them all.
    type EyeData: Send;

    /// The [`ExtraCount::EyeData`] of eye-subpath vertex `z` (view `z.wo`).
    fn eye_data(&self, scene: &Scene, z: &Vertex) -> Self::EyeData;

    /// [`ExtraCount::extra_count_at`] for an eye-subpath vertex z viewing `z.wo`, from its
    /// precomputed `eye` data: the same value bit for bit.
    fn extra_count_eye(
        &self,
        eye: &Self::EyeData,
        y: Vec3,
        y_excluded: bool,
        y_index: Option<u32>,
    ) -> f32;

    /// Extension point for the extra technique's own connections at a non-delta eye vertex z
    /// (index ≥ 1), given by its precomputed data `eye` ([`ExtraCount::eye_data`]): calls
    /// `on_accept(cache_index, p)` for every light-cache vertex it selects, where the caller
    /// connects and weights it (see `lvc`). `id` is unique per eye vertex within a pass. Must not
    /// consume the eye sampler's random numbers. The default selects nothing.
    #[inline]
    fn extra_connections(
        &self,
        _eye: &Self::EyeData,
        _id: u64,
        _scratch: &mut Self::Scratch,
        _on_accept: impl FnMut(u32, f32),
    ) {
    }

    /// Flushes per-tile scratch statistics (called once per tile).
    #[inline]
    fn flush(&self, _scratch: &mut Self::Scratch) {}
}

/// No extra technique (plain BPT / LVC-BPT).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoExtra;

impl ExtraCount for NoExtra {
    type Scratch = ();
    type EyeData = ();
    #[inline]
    fn eye_data(&self, _: &Scene, _: &Vertex) {}
    #[inline]
    fn extra_count_eye(&self, _: &(), _: Vec3, _: bool, _: Option<u32>) -> f32 {
        0.0
    }
    #[inline]
    fn extra_count_at(
        &self,
        _: &Scene,
        _: &Vertex,
        _: Vec3,
        _: Vec3,
        _: bool,
        _: Option<u32>,
    ) -> f32 {
        0.0
    }
}

/// Settings shared by both integrators.
#[derive(Clone, Debug)]
pub struct BdptSettings {
    /// Maximum number of path segments (−1: unbounded).
    pub max_depth: i32,
    pub rr_depth: i32,
    pub hide_emitters: bool,
    pub heuristic: Heuristic,
    /// Render only this (s, t) technique.
    pub strategy: Option<(u32, u32)>,
    /// With `strategy`: drop the MIS weight.
    pub unweighted: bool,
    /// Write per-technique AOV images (t ≥ 2) up to this path length (0: off).
    pub strategy_max_depth: u32,
    /// Error-decomposition AOVs (`lvcbpt`, `bslc`; module [`decompose`]); None: off.
    pub decompose: Option<decompose::Decompose>,
}

impl Default for BdptSettings {
    fn default() -> Self {
        BdptSettings {
            max_depth: -1,
            rr_depth: 5,
            hide_emitters: false,
            heuristic: Heuristic::Balance,
            strategy: None,
            unweighted: false,
            strategy_max_depth: 0,
            decompose: None,
        }
    }
}

/// Hard cap on subpath vertices when `max_depth` is unbounded (RR ends paths long before).
const UNBOUNDED_VERTICES: usize = 1024;

impl BdptSettings {
    /// Vertices of an eye subpath (camera + max_depth surface vertices).
    pub fn eye_vertices(&self) -> usize {
        if self.max_depth < 0 {
            UNBOUNDED_VERTICES
        } else {
            self.max_depth as usize + 1
        }
    }
    /// Vertices of a light subpath (y_0 .. y_{max_depth−1}).
    pub fn light_vertices(&self) -> usize {
        if self.max_depth < 0 {
            UNBOUNDED_VERTICES
        } else {
            self.max_depth as usize
        }
    }
    /// Path of `k` segments allowed.
    #[inline]
    pub fn depth_ok(&self, k: usize) -> bool {
        self.max_depth < 0 || k <= self.max_depth as usize
    }
    /// Weight multiplier policy for technique (s, t): None = skip, Some(true) = use the MIS
    /// weight, Some(false) = weight 1. With `hide_emitters`, every technique of the one-segment
    /// path (s + t = 2: the emitter seen directly, by an emitter hit or by light tracing its
    /// endpoint) is skipped, so all of that path's techniques are hidden together.
    #[inline]
    pub fn policy(&self, s: usize, t: usize) -> Option<bool> {
        if self.hide_emitters && s + t == 2 {
            return None;
        }
        match self.strategy {
            Some((ss, tt)) if (ss as usize, tt as usize) != (s, t) => None,
            Some(_) => Some(!self.unweighted),
            None => Some(true),
        }
    }
    /// AOV channel names of the strategy images.
    pub fn aov_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        for k in 1..=self.strategy_max_depth as usize {
            for s in 0..k {
                let t = k + 1 - s;
                for suffix in ["", "_unweighted"] {
                    for c in ["R", "G", "B"] {
                        names.push(format!("st_{s}_{t}{suffix}.{c}"));
                    }
                }
            }
        }
        if let Some(d) = &self.decompose {
            names.extend(d.names());
        }
        names
    }
    /// Offset of technique (s, t ≥ 2) in the AOV array (6 floats per technique), if written.
    #[inline]
    pub fn aov_offset(&self, s: usize, t: usize) -> Option<usize> {
        let k = s + t - 1;
        if t < 2 || k == 0 || k > self.strategy_max_depth as usize {
            return None;
        }
        // Techniques with t ≥ 2 of lengths 1..k−1 come first: Σ_{k'<k} k' = k(k−1)/2.
        Some(6 * (k * (k - 1) / 2 + s))
    }
}

/// Error for an integrator that does not write the `decompose` AOVs (`bdpt`: its light tracing
/// and connections are per camera sample, not yet labelled; merging: no merge channel), with
/// the span of the option.
pub(crate) fn reject_decompose(
    set: &BdptSettings,
    props: Option<&bslc_scene::Props>,
    who: &str,
) -> Result<(), bslc_scene::Diagnostic> {
    if set.decompose.is_none() {
        return Ok(());
    }
    Err(bslc_scene::Diagnostic::error(
        format!("{who}: decompose is supported by lvcbpt and bslc (technique = mis) only"),
        props.and_then(|p| p.property("decompose").map(|x| x.value_span)),
    ))
}

/// Records a weighted contribution of technique (s, t) in the strategy AOVs.
#[inline]
pub(crate) fn record_aov(
    set: &BdptSettings,
    aovs: &mut [f32],
    s: usize,
    t: usize,
    unweighted: Rgb,
    w: f32,
) {
    if let Some(o) = set.aov_offset(s, t) {
        let wv = unweighted * w;
        aovs[o] += wv.x;
        aovs[o + 1] += wv.y;
        aovs[o + 2] += wv.z;
        aovs[o + 3] += unweighted.x;
        aovs[o + 4] += unweighted.y;
        aovs[o + 5] += unweighted.z;
    }
}

/// Adds the contribution `v` of technique `tech` to the sample's radiance `l` and to the
/// statistics of its class (culled connections count as connections), unless it is not finite:
/// then `nf` counts it for `tech` and it is dropped. Returns whether it was added (the caller
/// then records its strategy AOV).
#[inline]
pub(crate) fn accumulate(
    l: &mut Rgb,
    stats: &mut LocalStats,
    nf: &mut crate::integrator::NonFinite,
    tech: crate::integrator::Technique,
    v: Rgb,
) -> bool {
    use crate::integrator::Technique as T;
    let class = match tech {
        T::Hit => Class::Hit,
        T::Nee => Class::Nee,
        T::LightTrace => Class::LightTrace,
        T::Connection | T::Culling | T::Merge | T::Sample | T::Aov => Class::Connect,
    };
    match nf.check(tech, v) {
        Some(v) => {
            *l += v;
            stats.add(class, v);
            true
        }
        None => false,
    }
}

/// Technique classes for the statistics.
#[derive(Clone, Copy, Debug)]
pub enum Class {
    Hit = 0,
    Nee = 1,
    Connect = 2,
    LightTrace = 3,
}

/// Per-thread statistics, flushed into [`Stats`] once per tile.
#[derive(Clone, Debug, Default)]
pub struct LocalStats {
    /// Σ luminance of weighted contributions per class (light tracing: splat values).
    pub class_sum: [f64; 4],
    pub eye_vertices: u64,
    pub connections: u64,
    pub samples: u64,
    /// Extra-technique (culling) selections handed to the connection code.
    pub extra_selected: u64,
    /// Shadow rays traced for them (selections with a zero BSDF/cosine product trace none).
    pub extra_shadow_rays: u64,
    /// Of those, unoccluded connections with a finite, non-zero contribution.
    pub extra_connected: u64,
    /// Light vertices merged (`vcm`): found within r with a non-zero contribution.
    pub merges: u64,
}

impl LocalStats {
    pub fn merge(&mut self, o: &LocalStats) {
        for i in 0..4 {
            self.class_sum[i] += o.class_sum[i];
        }
        self.eye_vertices += o.eye_vertices;
        self.connections += o.connections;
        self.samples += o.samples;
        self.extra_selected += o.extra_selected;
        self.extra_shadow_rays += o.extra_shadow_rays;
        self.extra_connected += o.extra_connected;
        self.merges += o.merges;
    }
    #[inline]
    pub fn add(&mut self, c: Class, v: Rgb) {
        self.class_sum[c as usize] += luminance(v) as f64;
    }
}

/// Accumulated statistics of an integrator.
#[derive(Debug, Default)]
pub struct Stats {
    pub inner: Mutex<LocalStats>,
}

impl Stats {
    pub fn flush(&self, local: &mut LocalStats) {
        if let Ok(mut g) = self.inner.lock() {
            g.merge(local);
        }
        *local = LocalStats::default();
    }
    pub fn snapshot(&self) -> LocalStats {
        self.inner.lock().map(|g| g.clone()).unwrap_or_default()
    }
}

/// Whether `pixel` is the last pixel of its 16×16 driver tile (statistics flush point).
#[inline]
pub(crate) fn last_in_tile(scene: &Scene, pixel: u32) -> bool {
    let w = scene.camera.width;
    let h = scene.camera.height;
    let (x, y) = (pixel % w, pixel / w);
    (x % 16 == 15 || x + 1 == w) && (y % 16 == 15 || y + 1 == h)
}

/// Shares of the image per technique class (light tracing divided by N_L per pass).
pub(crate) fn class_share_lines(st: &LocalStats, n_l: f64, out: &mut Vec<(String, String)>) {
    let camera_norm = 1.0;
    let lt_norm = if n_l > 0.0 { 1.0 / n_l } else { 0.0 };
    // Per pass, camera samples are summed over pixels and splats over light paths/N_L·pixels;
    // both sums relate to the image mean by the same pixel count.
    let parts = [
        st.class_sum[0] * camera_norm,
        st.class_sum[1] * camera_norm,
        st.class_sum[2] * camera_norm,
        st.class_sum[3] * lt_norm * 1.0,
    ];
    let total: f64 = parts.iter().sum();
    for (name, v) in [
        "hit (s=0)",
        "nee (s=1)",
        "connection (s>=2,t>=2)",
        "light tracing (t=1)",
    ]
    .iter()
    .zip(parts)
    {
        out.push((
            format!("share {name}"),
            format!("{:.2} %", if total > 0.0 { 100.0 * v / total } else { 0.0 }),
        ));
    }
}

/// A light subpath endpoint y_0 from emission sampling, with the first ray, its throughput and
/// the density of the first segment's endpoint for [`vertex::random_walk`]: the solid-angle
/// density of the direction for finite emitters, the disk's area density p_pos for infinite ones
/// (projected onto y_1 without 1/d², see `INFINITE_LIGHT`). None for failed samples.
pub(crate) fn start_light_path(
    scene: &Scene,
    sampler: &mut crate::sampler::Sampler,
) -> Option<(Vertex, bslc_accel::Ray, Rgb, f32, bool)> {
    let (li, sel, _) = scene.light_selection.sample(sampler.next_1d())?;
    let u_pos = sampler.next_2d();
    let u_dir = sampler.next_2d();
    let light = &scene.lights[li as usize];
    let le = light.sample_le(scene, u_pos, u_dir)?;
    if !(le.pdf_pos > 0.0 && le.pdf_dir > 0.0) || le.le == Rgb::ZERO {
        return None;
    }
    let origin = bslc_accel::offset_ray_origin(le.p, le.n, le.dir);
    let ray = bslc_accel::Ray::new(origin, le.dir, f32::INFINITY);
    let flags = emitter_flags(light);
    if light.is_infinite() {
        // x_0 is the direction: p→_0 = p_dir·p_select (solid angle); the disk is perpendicular
        // to it, so no cosine.
        let fwd = le.pdf_dir * sel;
        let beta = le.le / (le.pdf_pos * fwd);
        let y0 = Vertex::light_endpoint(le.p, le.dir, beta, fwd, li, flags);
        return Some((y0, ray, beta, le.pdf_pos, false));
    }
    let point = light.is_delta_position();
    let fwd = le.pdf_pos * sel;
    let y0 = Vertex::light_endpoint(le.p, le.n, le.le / fwd, fwd, li, flags);
    let cos = if point { 1.0 } else { le.n.dot(le.dir).abs() };
    let beta = le.le * (cos / (fwd * le.pdf_dir));
    Some((y0, ray, beta, le.pdf_dir, false))
}

/// The flags of a light endpoint y_0 on `light`: point-like lights are unhittable, delta
/// directions too, infinite emitters are marked.
pub(crate) fn emitter_flags(light: &crate::light::Light) -> u8 {
    let mut flags = 0;
    if light.is_delta_position() {
        flags |= POINT_LIGHT | UNHITTABLE;
    }
    if light.is_infinite() {
        flags |= INFINITE_LIGHT;
        if light.is_delta_direction() {
            flags |= UNHITTABLE;
        }
    }
    flags
}

/// Appends one light subpath to `out` (its emitter endpoint y_0 at the current end, then the
/// random walk), as `bdpt` and the light pass of `lvcbpt` trace it; nothing when no emitter
/// starts a subpath.
pub(crate) fn trace_light_subpath<H: ExtraCount>(
    scene: &Scene,
    sampler: &mut crate::sampler::Sampler,
    set: &BdptSettings,
    hook: &H,
    out: &mut Vec<Vertex>,
) {
    let Some((y0, ray, beta, pdf_dir, _)) = start_light_path(scene, sampler) else {
        return;
    };
    let base = out.len();
    out.push(y0);
    let ws = vertex::WalkSettings {
        mode: TransportMode::Importance,
        max_vertices: set.light_vertices(),
        rr_depth: set.rr_depth,
        hook,
    };
    vertex::random_walk(scene, sampler, ray, beta, pdf_dir, false, out, base, &ws);
}

/// Traces the eye subpath of `cam_ray` into the cleared `eye` (camera endpoint z_0 first);
/// returns the escape record if it leaves the scene.
pub(crate) fn trace_eye_subpath<H: ExtraCount>(
    scene: &Scene,
    sampler: &mut crate::sampler::Sampler,
    set: &BdptSettings,
    hook: &H,
    cam_ray: &crate::camera::CameraRay,
    eye: &mut Vec<Vertex>,
) -> Option<vertex::Escape> {
    eye.clear();
    eye.push(camera_vertex(scene));
    let ws = vertex::WalkSettings {
        mode: TransportMode::Radiance,
        max_vertices: set.eye_vertices(),
        rr_depth: set.rr_depth,
        hook,
    };
    let ray = bslc_accel::Ray::new(cam_ray.origin, cam_ray.dir, f32::INFINITY);
    let pdf0 = scene.camera.pdf_direction(cam_ray.cos_theta);
    vertex::random_walk(scene, sampler, ray, Rgb::ONE, pdf0, false, eye, 0, &ws)
}

/// The camera endpoint z_0 of an eye subpath.
pub(crate) fn camera_vertex(scene: &Scene) -> Vertex {
    let cam = &scene.camera;
    Vertex {
        kind: VertexKind::Camera,
        ..Vertex::light_endpoint(cam.origin, cam.forward, Rgb::ONE, 1.0, 0, 0)
    }
}

/// A vertex connection (unoccluded contribution and the four connection-dependent densities).
pub(crate) struct Connection {
    pub contrib: Rgb,
    /// p← of y (z's BSDF sampling y), area.
    pub y_rev: f32,
    /// p← of y's predecessor (y's BSDF given the direction from z), area.
    pub y_prev_rev: f32,
    /// p→ of z (y's BSDF sampling z), area.
    pub z_rev: f32,
    /// p→ of z's predecessor (z's BSDF given the direction from y), area.
    pub z_prev_rev: f32,
    /// Unit direction y → z.
    pub dir: Vec3,
}

/// Connects surface light vertex `y` (index ≥ 1) with surface eye vertex `z` (index ≥ 1); both
/// non-delta. Visibility is tested only if the contribution is nonzero.
pub(crate) fn connect(scene: &Scene, y: &Vertex, z: &Vertex) -> Option<Connection> {
    connect_counted(scene, y, z, &mut 0)
}

/// [`connect`], adding 1 to `shadow_rays` when the visibility ray is actually traced (the BSDFs
/// and the geometry term are evaluated first, so zero contributions cost no ray).
pub(crate) fn connect_counted(
    scene: &Scene,
    y: &Vertex,
    z: &Vertex,
    shadow_rays: &mut u64,
) -> Option<Connection> {
    let v = z.p() - y.p();
    let d2 = v.length_squared();
    if !(d2 > 0.0) {
        return None;
    }
    let dist = d2.sqrt();
    let dir = v / dist;
    let by = y.bsdf(scene);
    let bz = z.bsdf(scene);
    // f with the forward pdf in one evaluation each; the reverse pdfs only once visible. (The
    // same values as eval + pdf_pair: pdf_pair's first element is pdf(wo, wi).)
    let (fy, py_fwd) = by.eval_and_pdf(y.wo, dir, TransportMode::Importance);
    if fy == Rgb::ZERO {
        return None;
    }
    let (fz, pz_fwd) = bz.eval_and_pdf(z.wo, -dir, TransportMode::Radiance);
    if fz == Rgb::ZERO {
        return None;
    }
    let contrib = y.beta * fy * z.beta * fz * (by.cos_shading(dir) * bz.cos_shading(dir) / d2);
    // A non-finite contribution is passed on: the caller counts and discards it (never silently).
    if contrib == Rgb::ZERO {
        return None;
    }
    let o = y.its.spawn_point(dir);
    let target = bslc_accel::offset_ray_origin(z.p(), z.its.ng, -dir);
    *shadow_rays += 1;
    if scene.occluded_segment(o, target) {
        return None;
    }
    let py_rev = by.pdf(dir, y.wo, TransportMode::Importance);
    let pz_rev = bz.pdf(-dir, z.wo, TransportMode::Radiance);
    Some(Connection {
        contrib,
        y_rev: pz_fwd * y.its.ng.dot(dir).abs() / d2,
        y_prev_rev: py_rev * y.g_prev,
        z_rev: py_fwd * z.its.ng.dot(dir).abs() / d2,
        z_prev_rev: pz_rev * z.g_prev,
        dir,
    })
}

/// Next-event estimation at eye vertex `z` (surface, non-delta).
pub(crate) struct Nee {
    pub contrib: Rgb,
    /// Light endpoint x_0 (fwd = emission area density incl. selection).
    pub y0: Vertex,
    pub nee_ratio: f32,
    /// p← of x_0 (z's BSDF sampling the light point), area.
    pub y_rev: f32,
    /// p→ of z (emission toward z), area.
    pub z_rev: f32,
    /// p→ of z's predecessor, area.
    pub z_prev_rev: f32,
}

pub(crate) fn nee(scene: &Scene, z: &Vertex, sampler: &mut crate::sampler::Sampler) -> Option<Nee> {
    let u_sel = sampler.next_1d();
    let u = sampler.next_2d();
    let (li, sel, _) = scene.light_selection.sample(u_sel)?;
    let ls = scene.lights[li as usize].sample_li(scene, z.p(), u)?;
    nee_from_sample(scene, z, li, sel, &ls)
}

/// NEE at `z` toward the light sample `ls` of light `li` (selected with probability `sel`):
/// visibility, contribution and densities.
pub(crate) fn nee_from_sample(
    scene: &Scene,
    z: &Vertex,
    li: u32,
    sel: f32,
    ls: &crate::light::LiSample,
) -> Option<Nee> {
    let light = &scene.lights[li as usize];
    if !(ls.pdf > 0.0) || ls.radiance == Rgb::ZERO {
        return None;
    }
    let bz = z.bsdf(scene);
    // f with the forward pdf in one evaluation (as in `connect`).
    let (f, pz_fwd) = bz.eval_and_pdf(z.wo, ls.wi, TransportMode::Radiance);
    if f == Rgb::ZERO {
        return None;
    }
    // A non-finite contribution is passed on: the caller counts and discards it.
    let contrib = z.beta * f * ls.radiance * (bz.cos_shading(ls.wi) / (ls.pdf * sel));
    let o = z.its.spawn_point(ls.wi);
    let visible = if ls.infinite {
        !scene.occluded(&bslc_accel::Ray::new(o, ls.wi, f32::INFINITY))
    } else {
        let target = bslc_accel::offset_ray_origin(ls.p, ls.n, -ls.wi);
        !scene.occluded_segment(o, target)
    };
    if !visible {
        return None;
    }
    let pz_rev = bz.pdf(ls.wi, z.wo, TransportMode::Radiance);
    let flags = emitter_flags(light);
    let cos_z = z.its.ng.dot(ls.wi).abs();
    if ls.infinite {
        // x_0 is the direction −wi (solid-angle densities); emission reaches z from the disk
        // with p_pos·|cos θ_z|.
        let dir = -ls.wi;
        let (pos, pdir) = light.pdf_le(scene, dir, dir);
        let fwd0 = pdir * sel;
        let y0 = Vertex::light_endpoint(ls.p, dir, Rgb::ZERO, fwd0, li, flags);
        return Some(Nee {
            contrib,
            y0,
            nee_ratio: ratio(ls.pdf * sel, fwd0),
            y_rev: pz_fwd,
            z_rev: pos * cos_z,
            z_prev_rev: pz_rev * z.g_prev,
        });
    }
    let point = light.is_delta_position();
    let (pos, pdir) = light.pdf_le(scene, ls.n, -ls.wi);
    let fwd0 = if point { sel } else { pos * sel };
    let d2 = ls.dist * ls.dist;
    let cos_l = if point { 1.0 } else { ls.n.dot(ls.wi).abs() };
    let p_nee_area = if point {
        sel
    } else {
        ls.pdf * sel * cos_l / d2
    };
    let y0 = Vertex::light_endpoint(ls.p, ls.n, Rgb::ZERO, fwd0, li, flags);
    Some(Nee {
        contrib,
        y0,
        nee_ratio: ratio(p_nee_area, fwd0),
        y_rev: pz_fwd * cos_l / d2,
        z_rev: pdir * cos_z / d2,
        z_prev_rev: pz_rev * z.g_prev,
    })
}

/// The s = 0 technique at eye vertex `eye[i]` (t = i + 1 eye vertices): the emitter hit there,
/// weighted by `weight` when the strategy settings weigh it, added to `l` (and its AOV).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn add_emitter_hit(
    scene: &Scene,
    set: &BdptSettings,
    eye: &[Vertex],
    i: usize,
    l: &mut Rgb,
    stats: &mut LocalStats,
    nf: &mut crate::integrator::NonFinite,
    aovs: &mut [f32],
    weight: impl FnOnce(&Hit) -> f32,
) -> Option<Rgb> {
    let t = i + 1;
    let pol = set.policy(0, t)?;
    let hit = hit_emitter(scene, &eye[i], &eye[i - 1])?;
    let w = if pol { weight(&hit) } else { 1.0 };
    if accumulate(
        l,
        stats,
        nf,
        crate::integrator::Technique::Hit,
        hit.contrib * w,
    ) {
        record_aov(set, aovs, 0, t, hit.contrib, w);
        return Some(hit.contrib * w);
    }
    None
}

/// Emitter hit at eye vertex `z` (surface with an area emitter), predecessor `zp`.
pub(crate) struct Hit {
    pub contrib: Rgb,
    /// p→ of z = x_0 (emission area density incl. selection).
    pub fwd0: f32,
    /// p→ of x_1 = zp (emission direction density toward zp, area); unused if zp is the camera.
    pub fwd1: f32,
    /// NEE ratio p_NEE(x_0 | x_1)/p_emit(x_0) (1 if zp is the camera).
    pub nee_ratio: f32,
}

pub(crate) fn hit_emitter(scene: &Scene, z: &Vertex, zp: &Vertex) -> Option<Hit> {
    let e = scene.shapes[z.its.shape as usize].emitter?;
    let light = &scene.lights[e as usize];
    let le = light.emitted(&z.its, z.wo);
    if le == Rgb::ZERO {
        return None;
    }
    let sel = scene.light_selection.pmf(e);
    let n = z.its.frame.n;
    let (pos, pdir) = light.pdf_le(scene, n, z.wo);
    let fwd0 = pos * sel;
    let mut h = Hit {
        contrib: z.beta * le,
        fwd0,
        fwd1: pdir * z.g_prev,
        nee_ratio: 1.0,
    };
    if zp.kind == VertexKind::Surface {
        let d2 = z.prev_dist * z.prev_dist;
        let cos = n.dot(z.wo).abs();
        let p_nee = light.pdf_li(scene, zp.p(), z.p(), n) * sel * cos / d2;
        h.nee_ratio = ratio(p_nee, fwd0);
    }
    Some(h)
}

/// The s = 0 technique of an eye subpath `eye` escaping to the environment emitter `env`
/// (record `esc`): the environment is appended to `eye` as its light endpoint (a direction:
/// `fwd` = the escape's solid-angle density, `g_prev` = 1, `PREV_DELTA` after a delta lobe),
/// `weight(eye, hit)` gives the MIS weight of the full path, then it is removed again. The
/// one-segment path (the camera ray escapes) has weight 1: light tracing of an infinite x_0 is
/// not a technique (module docs).
#[allow(clippy::too_many_arguments)]
pub(crate) fn add_env_hit(
    scene: &Scene,
    set: &BdptSettings,
    eye: &mut Vec<Vertex>,
    esc: &vertex::Escape,
    env: u32,
    l: &mut Rgb,
    stats: &mut LocalStats,
    nf: &mut crate::integrator::NonFinite,
    weight: impl FnOnce(&[Vertex], &Hit) -> f32,
) -> Option<Rgb> {
    let pol = set.policy(0, esc.depth as usize + 1)?;
    let &last = eye.last()?;
    let light = &scene.lights[env as usize];
    let le = light.environment_radiance(esc.dir);
    if le == Rgb::ZERO {
        return None;
    }
    let w = if !pol || esc.depth <= 1 {
        1.0
    } else {
        eye.push(env_endpoint(scene, &last, esc, env, eye.len()));
        let hit = env_hit_record(scene, eye);
        let w = weight(eye, &hit);
        eye.pop();
        w
    };
    let v = esc.beta * le * w;
    accumulate(l, stats, nf, crate::integrator::Technique::Hit, v).then_some(v)
}

/// The light endpoint x_0 of an eye subpath that escaped to the environment emitter `env` from
/// its last vertex `last` (index `index` − 1): a direction, with `fwd` = the escape's solid-angle
/// density, `g_prev` = 1 and `PREV_DELTA` after a delta lobe (p→_0 is set by
/// [`env_hit_record`]).
pub(crate) fn env_endpoint(
    scene: &Scene,
    last: &Vertex,
    esc: &vertex::Escape,
    env: u32,
    index: usize,
) -> Vertex {
    // A delta direction (directional) is unhittable: the test replays of its paths use this
    // endpoint too; rendering escapes only to environment emitters.
    let mut flags = INFINITE_LIGHT | (emitter_flags(&scene.lights[env as usize]) & UNHITTABLE);
    if esc.delta {
        flags |= PREV_DELTA;
    }
    let far = last.p() + esc.dir * (2.0 * scene.bounds_radius);
    Vertex {
        fwd: esc.pdf,
        fwd_prev: last.fwd,
        g_prev: 1.0,
        prev_p: last.p(),
        index: index as u16,
        ..Vertex::light_endpoint(far, -esc.dir, Rgb::ZERO, 0.0, env, flags)
    }
}

/// The emitter-hit record of an eye subpath `eye` ending in an [`env_endpoint`]: p→_0 =
/// p_dir·p_select (solid angle), p→_1 = p_pos·|cos θ_1| and the NEE ratio of the direction.
pub(crate) fn env_hit_record(scene: &Scene, eye: &[Vertex]) -> Hit {
    let (x0, x1) = (eye[eye.len() - 1], eye[eye.len() - 2]);
    let light = &scene.lights[x0.light as usize];
    let sel = scene.light_selection.pmf(x0.light);
    let dir = x0.its.ng;
    let (pos, pdir) = light.pdf_le(scene, dir, dir);
    let fwd0 = pdir * sel;
    let p_nee = light.pdf_li(scene, x1.p(), x1.p() - dir, dir) * sel;
    Hit {
        contrib: Rgb::ZERO,
        fwd0,
        fwd1: pos * x1.its.ng.dot(dir).abs(),
        nee_ratio: ratio(p_nee, fwd0),
    }
}

/// Light tracing of light vertex `y` to the camera (t = 1).
pub(crate) struct ToCamera {
    pub splat_raster: [f32; 2],
    pub contrib: Rgb,
    /// p← of y (camera sampling y), area.
    pub y_rev: f32,
    /// p← of y's predecessor (y's BSDF given the direction from the camera), area.
    pub y_prev_rev: f32,
    /// Unit direction from y toward the camera.
    pub dir: Vec3,
}

pub(crate) fn to_camera(scene: &Scene, y: &Vertex) -> Option<ToCamera> {
    // A delta-position emitter (point, spot) has no surface: no camera ray can see it (Mitsuba's
    // point and spot `eval` are zero, and `path` never hits them), so the one-segment path
    // light → camera does not exist in the image being estimated. Its only technique would be
    // this (s = 1, t = 1) splat, so skipping it changes no other path's MIS weights.
    // An infinite emitter's y_0 is a direction, not a point: the camera would see it only along
    // that exact direction (probability 0 for a sampled disk point). The camera ray escaping
    // samples this one-segment path instead, with weight 1 (module docs).
    if y.kind == VertexKind::Light && y.flags & (POINT_LIGHT | INFINITE_LIGHT) != 0 {
        return None;
    }
    let cam = &scene.camera;
    let CameraProjection {
        raster,
        dir,
        distance,
        cos_theta,
        importance,
    } = cam.project(y.p())?;
    let w = -dir; // from y toward the camera
    let d2 = distance * distance;
    let (f_cos, y_prev_rev) = match y.kind {
        VertexKind::Surface => {
            let b = y.bsdf(scene);
            let f = b.eval(y.wo, w, TransportMode::Importance);
            let (_, prev) = b.pdf_pair(y.wo, w, TransportMode::Importance);
            (f * b.cos_shading(w), prev * y.g_prev)
        }
        VertexKind::Light => (emission_toward(scene, y, w), 0.0),
        VertexKind::Camera => return None,
    };
    if f_cos == Rgb::ZERO {
        return None;
    }
    // A non-finite contribution is passed on: the driver counts and discards the splat.
    let contrib = y.beta * f_cos * (importance * cos_theta / d2);
    if contrib == Rgb::ZERO {
        return None;
    }
    let o = if y.kind == VertexKind::Surface {
        y.its.spawn_point(w)
    } else {
        bslc_accel::offset_ray_origin(y.p(), y.its.ng, w)
    };
    if scene.occluded_segment(o, cam.origin) {
        return None;
    }
    let cos_y = if y.flags & POINT_LIGHT != 0 {
        1.0
    } else {
        y.its.ng.dot(w).abs()
    };
    Some(ToCamera {
        splat_raster: raster,
        contrib,
        y_rev: cam.pdf_direction(cos_theta) * cos_y / d2,
        y_prev_rev,
        dir: w,
    })
}

/// Le(y_0 → w)·cos relative to the value stored in y_0's throughput (which holds Le along the
/// sampled emission direction): area lights emit uniformly over the front hemisphere. Only area
/// lights reach here: delta-position emitters are invisible to the camera and an infinite
/// emitter's endpoint is a direction (see [`to_camera`]).
fn emission_toward(scene: &Scene, y0: &Vertex, w: Vec3) -> Rgb {
    use crate::light::LightKind;
    let light = &scene.lights[y0.light as usize];
    match &light.kind {
        LightKind::Area(_) => {
            let c = y0.its.ng.dot(w);
            if c > 0.0 {
                Rgb::splat(c)
            } else {
                Rgb::ZERO
            }
        }
        _ => Rgb::ZERO,
    }
}

/// Splat pushed for a light-tracing contribution.
#[inline]
pub(crate) fn splat(raster: [f32; 2], value: Rgb) -> Splat {
    Splat { raster, value }
}

/// Reads the settings shared by `bdpt`, `lvcbpt` and `bslc` (see the module docs).
pub(crate) fn bdpt_settings(
    props: Option<&bslc_scene::Props>,
    overrides: &crate::integrator::factory::IntegratorOverrides,
) -> Result<BdptSettings, bslc_scene::Diagnostic> {
    use bslc_scene::Diagnostic;
    let mut set = BdptSettings::default();
    if let Some(p) = props {
        let span = |n: &str| p.property(n).map(|x| x.value_span);
        set.max_depth = p.int_or("max_depth", -1)?.clamp(-2, i32::MAX as i64) as i32;
        set.rr_depth = p
            .int_or("rr_depth", 5)?
            .clamp(i32::MIN as i64, i32::MAX as i64) as i32;
        set.hide_emitters = p.bool_or("hide_emitters", false)?;
        set.heuristic = match p.string("heuristic")? {
            None | Some("balance") => Heuristic::Balance,
            Some("power") => Heuristic::Power,
            Some(other) => {
                return Err(Diagnostic::error(
                    format!("heuristic must be 'balance' or 'power', not '{other}'"),
                    span("heuristic"),
                ))
            }
        };
        if p.bool_or("power_heuristic", false)? {
            set.heuristic = Heuristic::Power;
        }
        if let Some(st) = p.string("strategy")? {
            let parsed: Option<(u32, u32)> = st
                .split_once(',')
                .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
            match parsed {
                Some((s, t)) if t >= 1 => set.strategy = Some((s, t)),
                _ => {
                    return Err(Diagnostic::error(
                        format!("strategy must be 's,t' with t >= 1, not '{st}'"),
                        span("strategy"),
                    ))
                }
            }
        }
        set.unweighted = p.bool_or("unweighted", false)?;
        let d = p.int_or("strategy_max_depth", 4)?;
        if !(1..=16).contains(&d) {
            return Err(Diagnostic::error(
                "strategy_max_depth must be in 1..=16",
                span("strategy_max_depth"),
            ));
        }
        if p.bool_or("strategy_images", false)? {
            set.strategy_max_depth = d as u32;
        }
        let dd = p.int_or("decompose_depth", 4)?;
        let prefix = match p.string("decompose_prefix")? {
            None => decompose::Code::default(),
            Some(sig) => decompose::Decompose::parse_prefix(sig).ok_or_else(|| {
                Diagnostic::error(
                    format!("decompose_prefix must be E followed by D, G, S, not '{sig}'"),
                    span("decompose_prefix"),
                )
            })?,
        };
        let free = dd - prefix.n as i64;
        if !(1..=decompose::MAX_DEPTH as i64).contains(&dd)
            || !(1..=decompose::MAX_FREE as i64).contains(&free)
        {
            return Err(Diagnostic::error(
                format!(
                    "decompose_depth must be in 1..={} and exceed the prefix's labels by 1..={}",
                    decompose::MAX_DEPTH,
                    decompose::MAX_FREE
                ),
                span("decompose_depth"),
            ));
        }
        if p.bool_or("decompose", false)? {
            set.decompose = Some(decompose::Decompose {
                depth: dd as u32,
                prefix,
                alpha_max: bslc::DEFAULT_ALPHA_MAX,
                // The channels follow the strategy images (6 floats per technique of t ≥ 2).
                base: 3 * set.strategy_max_depth as usize * (set.strategy_max_depth as usize + 1),
            });
        }
        if set.rr_depth <= 0 {
            return Err(Diagnostic::error(
                "rr_depth must be positive",
                span("rr_depth"),
            ));
        }
    }
    if let Some(d) = overrides.max_depth {
        set.max_depth = d.clamp(-2, i32::MAX as i64) as i32;
    }
    if set.max_depth < -1 {
        return Err(Diagnostic::error(
            "max_depth must be -1 (unbounded) or >= 0",
            props.and_then(|p| p.property("max_depth").map(|x| x.value_span)),
        ));
    }
    Ok(set)
}
