//! Subpath vertices of bidirectional path tracing and the random walks that create them.
//!
//! Conventions: a light subpath is y_0 (on the emitter) … y_m; an eye subpath is z_0 (the pinhole
//! camera) … z_n. Every [`Vertex`] stores two area-measure densities: `fwd`, the density with
//! which its own subpath sampled it, and `rev`, the density of sampling it from the other side
//! (filled in when the walk has gone two vertices further; the two connection-dependent ones are
//! recomputed at each connection). In the path notation of [`super::mis`] a light vertex has
//! p→ = `fwd`, p← = `rev` and an eye vertex p→ = `rev`, p← = `fwd`, so the ratio `rev/fwd` is r_i
//! on the light side and u_i on the eye side.
//!
//! Densities are converted from solid angle to area with the *geometric* cosine at the receiving
//! vertex over the squared distance; throughputs use shading cosines (the adjoint BSDF correction
//! lives in `SurfaceBsdf`). Russian roulette follows `path` (from `rr_depth`, q = min(max β·η²,
//! 0.95); light subpaths use β relative to β(y_1)); it is *not* part of the MIS densities (RR
//! probabilities depend on the throughput, so reverse ones are undefined), which keeps the weights a
//! partition of unity and the estimator unbiased.
//!
//! `extra` holds the raw extra count factor (the culling hook's n^cull) of the technique whose eye
//! endpoint is this vertex: on light subpaths with the lobe viewing the light-path successor and the
//! predecessor as light endpoint (set by the walk), on eye subpaths with the lobe viewing the eye
//! predecessor and the eye successor as light endpoint (set after the walk by [`eye_extras`] from
//! the hook's per-vertex data, which the other counts of the eye vertex reuse). `partial` is Q
//! (light) or W (eye) of the recursive MIS form.

use super::mis::{ratio, Heuristic};
use super::ExtraCount;
use crate::scene::{Interaction, Scene};
use bslc_accel::Ray;
use bslc_bsdf::{BsdfFlags, BsdfUniforms, SurfaceBsdf, TransportMode};
use bslc_math::{max_component, Frame, Rgb, Vec3};

/// Kind of a subpath vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VertexKind {
    Surface,
    /// y_0 of a light subpath.
    Light,
    /// z_0 of an eye subpath.
    Camera,
}

/// Vertex flag: the BSDF is delta-only (no connection can end here).
pub const DELTA: u8 = 1;
/// Vertex flag: the predecessor on the own subpath is delta.
pub const PREV_DELTA: u8 = 2;
/// Vertex flag (light vertex y_0): the emitter cannot be hit by rays (delta position).
pub const UNHITTABLE: u8 = 4;
/// Vertex flag (light vertex y_0): point-like light (no cosine at the emitter).
pub const POINT_LIGHT: u8 = 8;
/// Vertex flag (light vertex y_0): an infinite emitter (envmap, constant, directional). Its
/// "position" is a direction: its own densities `fwd`/`rev` are solid-angle densities of that
/// direction, the successor's `fwd` is the disk density projected onto it (p_pos·|cos|, no 1/d²)
/// and the successor's `g_prev` is 1 (docs/algorithm.md §c, "Infinite emitters").
pub const INFINITE_LIGHT: u8 = 16;
/// Vertex flag: the hook's extra technique never takes this vertex as its light endpoint
/// ([`ExtraCount::excludes_light_endpoint`], decided once from the BSDF when the vertex is
/// created; `bslc`: near-specular light vertices, left out of V_B). Every extra count whose light
/// endpoint is this vertex is then 0.
pub const NO_EXTRA_LIGHT_END: u8 = 32;
/// Vertex flag: the predecessor on the own subpath has [`NO_EXTRA_LIGHT_END`] (the light endpoint
/// of the techniques that end a light subpath here and connect from the predecessor).
pub const PREV_NO_EXTRA_LIGHT_END: u8 = 64;

/// One subpath vertex (≈150 bytes; the BSDF is re-evaluated from the material when needed).
#[derive(Clone, Copy, Debug)]
pub struct Vertex {
    /// Surface point (for y_0: position, geometric normal = emitter normal; for z_0 the camera
    /// origin with the forward axis as normal).
    pub its: Interaction,
    /// Unit direction toward the predecessor on the own subpath.
    pub wo: Vec3,
    /// Throughput of the own subpath up to this vertex (for y_0: Le / (p_pos · p_select)).
    pub beta: Rgb,
    /// Own-subpath area density of this vertex.
    pub fwd: f32,
    /// Other-side area density of this vertex.
    pub rev: f32,
    /// `fwd` of the predecessor.
    pub fwd_prev: f32,
    /// |cos_geo(predecessor)| / d²: turns a solid-angle density at this vertex toward the
    /// predecessor into the predecessor's area density (0 for a camera predecessor).
    pub g_prev: f32,
    /// Distance to the predecessor.
    pub prev_dist: f32,
    /// Position of the predecessor (exact: the culling count of a technique whose light endpoint
    /// is the predecessor needs it; z + d·ω from the offset ray direction is off by up to the
    /// 256-ulp origin offset, several percent of P in a GGX α = 1e-4 lobe fringe).
    pub prev_p: Vec3,
    /// Raw extra count factor (see the module docs).
    pub extra: f32,
    /// Q (light) or W (eye) partial sum of the recursive MIS form (β already applied).
    pub partial: f32,
    /// Light y_1: p_NEE(y_0 | y_1) / p_emit(y_0), the NEE count folded into c_1.
    pub nee_ratio: f32,
    /// Light index for y_0 (and the light of the subpath for the other light vertices).
    pub light: u32,
    /// Index on the own subpath.
    pub index: u16,
    pub flags: u8,
    pub kind: VertexKind,
}

impl Vertex {
    #[inline]
    pub fn delta(&self) -> bool {
        self.flags & DELTA != 0
    }
    /// This vertex cannot be the light endpoint of the extra technique: delta, or excluded by
    /// the hook ([`NO_EXTRA_LIGHT_END`]).
    #[inline]
    pub fn no_extra_light_end(&self) -> bool {
        self.flags & (DELTA | NO_EXTRA_LIGHT_END) != 0
    }
    #[inline]
    pub fn p(&self) -> Vec3 {
        self.its.p
    }
    /// World BSDF of a surface vertex.
    #[inline]
    pub fn bsdf(&self, scene: &Scene) -> SurfaceBsdf {
        let shape = &scene.shapes[self.its.shape as usize];
        SurfaceBsdf::new(
            scene.materials[shape.material as usize].bsdf(self.its.uv),
            self.its.frame,
            self.its.ng,
        )
    }
    /// The light endpoint y_0 at `p` (normal `n`) of light `light`, with throughput `beta` and
    /// forward area pdf `fwd` (light selection included); no predecessor. (The camera endpoint
    /// z_0 is the same record with kind `Camera`.)
    pub fn light_endpoint(p: Vec3, n: Vec3, beta: Rgb, fwd: f32, light: u32, flags: u8) -> Vertex {
        Vertex {
            its: Vertex::point(p, n),
            wo: Vec3::ZERO,
            beta,
            fwd,
            rev: 0.0,
            fwd_prev: 0.0,
            g_prev: 0.0,
            prev_dist: 0.0,
            prev_p: Vec3::ZERO,
            extra: 0.0,
            partial: 0.0,
            nee_ratio: 1.0,
            light,
            index: 0,
            flags,
            kind: VertexKind::Light,
        }
    }
    /// Pseudo interaction for a light or camera endpoint.
    pub fn point(p: Vec3, n: Vec3) -> Interaction {
        Interaction {
            p,
            t: 0.0,
            ng: n,
            frame: Frame::from_normal(n),
            uv: bslc_math::Vec2::ZERO,
            shape: u32::MAX,
            prim: 0,
        }
    }
}

/// Where an eye subpath left the scene.
#[derive(Clone, Copy, Debug)]
pub struct Escape {
    pub dir: Vec3,
    pub beta: Rgb,
    /// Solid-angle density of `dir` at the last vertex.
    pub pdf: f32,
    /// The direction was sampled from a delta lobe (or is the camera ray).
    pub delta: bool,
    /// Segments of the path up to the environment.
    pub depth: u32,
}

/// Settings of a random walk.
pub struct WalkSettings<'a, H: ExtraCount> {
    pub mode: TransportMode,
    /// Maximum number of vertices of the subpath (including its endpoint y_0 / z_0).
    pub max_vertices: usize,
    pub rr_depth: i32,
    pub hook: &'a H,
}

/// Extends the subpath `path[base..]` (which holds its endpoint) by a random walk. Returns the escape record of eye
/// subpaths that leave the scene.
pub fn random_walk<H: ExtraCount>(
    scene: &Scene,
    sampler: &mut crate::sampler::Sampler,
    mut ray: Ray,
    mut beta: Rgb,
    mut pdf_dir: f32,
    mut dir_delta: bool,
    path: &mut Vec<Vertex>,
    base: usize,
    ws: &WalkSettings<H>,
) -> Option<Escape> {
    let mut eta_scale = 1.0f32;
    let beta_ref = match ws.mode {
        TransportMode::Radiance => 1.0,
        TransportMode::Importance => max_component(beta).max(1e-30),
    };
    loop {
        if path.len() - base >= ws.max_vertices {
            return None;
        }
        let hit = scene.intersect(&ray);
        let n = path.len() - base;
        let Some(its) = hit else {
            return (ws.mode == TransportMode::Radiance).then_some(Escape {
                dir: ray.d,
                beta,
                pdf: pdf_dir,
                delta: dir_delta,
                depth: n as u32,
            });
        };
        let bsdf = push_vertex(scene, path, base, its, ray.d, beta, pdf_dir, dir_delta, ws)?;
        let wo = path[base + n].wo;
        if path.len() - base >= ws.max_vertices {
            return None;
        }
        let u_lobe = sampler.next_1d();
        let u = sampler.next_2d();
        let s = bsdf.sample(wo, BsdfUniforms::new(u_lobe, [u.x, u.y]), ws.mode)?;
        if !(s.pdf > 0.0) {
            return None;
        }
        let delta = s.is_delta();
        let pdf_rev = if delta {
            s.pdf
        } else {
            bsdf.pdf(s.wi, wo, ws.mode)
        };
        record_direction(scene, path, base, s.wi, pdf_rev, ws);
        beta *= s.weight(bsdf.cos_shading(s.wi));
        if beta == Rgb::ZERO || !beta.is_finite() {
            return None;
        }
        if ws.mode == TransportMode::Radiance && s.lobe.intersects(BsdfFlags::TRANSMISSION) {
            eta_scale *= s.eta * s.eta;
        }
        if n as i32 >= ws.rr_depth {
            let q = (max_component(beta) / beta_ref * eta_scale).min(0.95);
            if sampler.next_1d() >= q {
                return None;
            }
            beta /= q;
        }
        pdf_dir = s.pdf;
        dir_delta = delta;
        ray = Ray::new(its.spawn_point(s.wi), s.wi, f32::INFINITY);
    }
}

/// Appends the surface vertex `its` to the subpath `path[base..]`, reached from its last vertex
/// along the unit ray direction `d` sampled there with solid-angle density `pdf_dir` (`dir_delta`:
/// from a delta lobe), with throughput `beta`: its densities, flags and NEE ratio (light y_1).
/// Returns the vertex's BSDF, or None for a degenerate segment. Shared by [`random_walk`] and
/// [`replay_walk`], so the MIS records checked on replayed paths are the ones rendering stores.
#[allow(clippy::too_many_arguments)]
#[inline]
fn push_vertex<H: ExtraCount>(
    scene: &Scene,
    path: &mut Vec<Vertex>,
    base: usize,
    its: Interaction,
    d: Vec3,
    beta: Rgb,
    pdf_dir: f32,
    dir_delta: bool,
    ws: &WalkSettings<H>,
) -> Option<SurfaceBsdf> {
    let n = path.len() - base;
    let prev = path[base + n - 1];
    let d2 = (its.p - prev.p()).length_squared();
    if !(d2 > 0.0) {
        return None;
    }
    let cos_here = its.ng.dot(d).abs();
    // From an infinite emitter `pdf_dir` is the area density of the ray's origin on the disk
    // facing it: parallel rays map dA_disk onto |cos| dA here, with no 1/d².
    let from_infinite = prev.kind == VertexKind::Light && prev.flags & INFINITE_LIGHT != 0;
    let g_prev = match prev.kind {
        VertexKind::Camera => 0.0,
        VertexKind::Light if from_infinite => 1.0,
        VertexKind::Light if prev.flags & POINT_LIGHT != 0 => 1.0 / d2,
        _ => prev.its.ng.dot(d).abs() / d2,
    };
    let fwd = if from_infinite {
        pdf_dir * cos_here
    } else {
        pdf_dir * cos_here / d2
    };
    let shape = &scene.shapes[its.shape as usize];
    let bsdf = SurfaceBsdf::new(
        scene.materials[shape.material as usize].bsdf(its.uv),
        its.frame,
        its.ng,
    );
    let mut flags = if bsdf.is_delta() { DELTA } else { 0 };
    if dir_delta {
        flags |= PREV_DELTA;
    }
    // Decided once per vertex (not per count evaluation): every count with this vertex or its
    // predecessor as the extra technique's light endpoint reads the flags.
    if ws.hook.excludes_light_endpoint(&bsdf) {
        flags |= NO_EXTRA_LIGHT_END;
    }
    if prev.flags & NO_EXTRA_LIGHT_END != 0 {
        flags |= PREV_NO_EXTRA_LIGHT_END;
    }
    let mut v = Vertex {
        its,
        wo: -d,
        beta,
        fwd,
        rev: 0.0,
        fwd_prev: prev.fwd,
        g_prev,
        prev_dist: d2.sqrt(),
        prev_p: prev.p(),
        extra: 0.0,
        partial: 0.0,
        nee_ratio: 1.0,
        light: prev.light,
        index: n as u16,
        flags,
        kind: VertexKind::Surface,
    };
    if ws.mode == TransportMode::Importance && n == 1 {
        v.nee_ratio = nee_ratio(scene, &path[base], v.p());
    }
    path.push(v);
    Some(bsdf)
}

/// Eye side: the extra count of every surface vertex `eye[j]` of an eye subpath as eye endpoint
/// with its successor as light endpoint (exact position; z's lobe views its own predecessor), from
/// the hook's data `ed[j]` of [`ExtraCount::eye_data`]. Called after the walk (and its replay),
/// before the partial sums.
pub fn eye_extras<H: ExtraCount>(hook: &H, eye: &mut [Vertex], ed: &[H::EyeData]) {
    for j in 1..eye.len().saturating_sub(1) {
        if eye[j].kind != VertexKind::Surface {
            continue;
        }
        let y = &eye[j + 1];
        eye[j].extra = hook.extra_count_eye(&ed[j], y.p(), y.no_extra_light_end(), None);
    }
}

/// Records the direction `wi` sampled at the last vertex of `path[base..]`, whose BSDF samples the
/// reverse direction with density `pdf_rev`: the predecessor's `rev` and, on light subpaths, this
/// vertex's extra count (lobe toward the successor, the exact predecessor as light endpoint).
#[inline]
fn record_direction<H: ExtraCount>(
    scene: &Scene,
    path: &mut [Vertex],
    base: usize,
    wi: Vec3,
    pdf_rev: f32,
    ws: &WalkSettings<H>,
) {
    let n = path.len() - base - 1;
    let v = path[base + n];
    if n >= 1 {
        path[base + n - 1].rev = pdf_rev * v.g_prev;
    }
    if ws.mode == TransportMode::Importance && n >= 2 {
        let prev = path[base + n - 1];
        path[base + n].extra = ws.hook.extra_count_at(
            scene,
            &v,
            wi,
            prev.p(),
            prev.no_extra_light_end(),
            Some((n - 1) as u32),
        );
    }
}

/// Test hook (MIS checks on real paths): extends the subpath `path` (which holds only its
/// endpoint) through the given surface interactions with the bookkeeping of [`random_walk`], the
/// directions taken instead of sampled. Each ray starts where rendering starts it (the offset
/// origin of a surface or light endpoint, the camera origin) and aims at the next point; `pdf0`
/// gives the endpoint's solid-angle density of the first direction. Non-delta densities are
/// evaluated; at a delta vertex the lobe whose direction matches is found by sampling both ends
/// of the lobe-selection range. Throughputs are left at 1. None if a segment is degenerate or a
/// direction cannot be sampled; an empty `points` leaves the endpoint alone (a path of one
/// segment: the camera sees the emitter).
///
/// `exact_origins` starts every ray at the vertex itself instead (no self-intersection offset):
/// the records are then those of the path's exact geometry, which is what every connection
/// evaluates, so the records of different techniques agree up to f32 round-off. The tests use it
/// to separate the MIS formulas from the offset-origin inconsistency (see `tests/bdpt_mis_real.rs`).
#[doc(hidden)]
pub fn replay_walk<H: ExtraCount>(
    scene: &Scene,
    path: &mut Vec<Vertex>,
    pdf0: impl Fn(Vec3) -> f32,
    points: &[Interaction],
    ws: &WalkSettings<H>,
    exact_origins: bool,
) -> Option<()> {
    let origin = |v: &Vertex, target: Vec3| match v.kind {
        _ if exact_origins => v.p(),
        VertexKind::Camera => v.p(),
        // An infinite emitter's y_0 stands for a direction, which rendering samples exactly (its
        // pseudo point lies on that direction's line through x_1): no offset.
        VertexKind::Light if v.flags & INFINITE_LIGHT != 0 => v.p(),
        _ => bslc_accel::offset_ray_origin(v.p(), v.its.ng, target - v.p()),
    };
    let first = path.last()?;
    let Some(p0) = points.first() else {
        return Some(());
    };
    let mut d = (p0.p - origin(first, p0.p)).normalize();
    let mut pdf_dir = pdf0(d);
    let mut dir_delta = false;
    for (i, its) in points.iter().enumerate() {
        let bsdf = push_vertex(scene, path, 0, *its, d, Rgb::ONE, pdf_dir, dir_delta, ws)?;
        let Some(next) = points.get(i + 1) else {
            break;
        };
        let v = *path.last()?;
        let wi = (next.p - origin(&v, next.p)).normalize();
        let (fwd, rev, delta) = replayed_pdfs(&bsdf, v.wo, wi, ws.mode)?;
        record_direction(scene, path, 0, wi, rev, ws);
        (d, pdf_dir, dir_delta) = (wi, fwd, delta);
    }
    Some(())
}

/// The densities (forward, reverse, delta) a walk at a vertex with BSDF `bsdf` and `wo` records
/// for the direction `wi` (test hook of [`replay_walk`]): evaluated for a non-delta BSDF; at a
/// delta one the lobe whose direction matches is found by sampling both ends of the
/// lobe-selection range. None if the direction cannot be sampled.
fn replayed_pdfs(
    bsdf: &SurfaceBsdf,
    wo: Vec3,
    wi: Vec3,
    mode: TransportMode,
) -> Option<(f32, f32, bool)> {
    let (fwd, rev, delta) = if bsdf.is_delta() {
        let s = [0.0, 1.0 - f32::EPSILON]
            .iter()
            .filter_map(|&u| bsdf.sample(wo, BsdfUniforms::new(u, [0.5, 0.5]), mode))
            .find(|s| s.is_delta() && s.wi.dot(wi) > 1.0 - 1e-4)?;
        (s.pdf, s.pdf, true)
    } else {
        (bsdf.pdf(wo, wi, mode), bsdf.pdf(wi, wo, mode), false)
    };
    (fwd > 0.0 && rev > 0.0).then_some((fwd, rev, delta))
}

/// Test hook (MIS checks on real paths): the eye subpath `path` (replayed by [`replay_walk`])
/// leaves the scene along `dir` from its last vertex: records the direction as [`random_walk`]
/// does before the escape and returns the escape record (throughput 1). None if the direction
/// cannot be sampled there.
#[doc(hidden)]
pub fn replay_escape<H: ExtraCount>(
    scene: &Scene,
    path: &mut [Vertex],
    dir: Vec3,
    ws: &WalkSettings<H>,
) -> Option<Escape> {
    let v = *path.last()?;
    if v.kind != VertexKind::Surface {
        return None;
    }
    let (fwd, rev, delta) = replayed_pdfs(&v.bsdf(scene), v.wo, dir, ws.mode)?;
    record_direction(scene, path, 0, dir, rev, ws);
    Some(Escape {
        dir,
        beta: Rgb::ONE,
        pdf: fwd,
        delta,
        depth: path.len() as u32,
    })
}

/// p_NEE(y_0 | x) / p_emit(y_0) in area measure for a light endpoint `y0` and a receiver at `x`.
/// For an infinite emitter both are solid-angle densities of the direction (1 for a delta
/// direction, which both techniques sample with the same delta).
pub fn nee_ratio(scene: &Scene, y0: &Vertex, x: Vec3) -> f32 {
    if y0.flags & POINT_LIGHT != 0 {
        return 1.0;
    }
    let light = &scene.lights[y0.light as usize];
    let sel = scene.light_selection.pmf(y0.light);
    if y0.flags & INFINITE_LIGHT != 0 {
        if light.is_delta_direction() {
            return 1.0;
        }
        // y0's normal is its propagation direction: the light lies along −n from x.
        let n = y0.its.ng;
        return ratio(light.pdf_li(scene, x, x - n, n) * sel, y0.fwd);
    }
    let v = x - y0.p();
    let d2 = v.length_squared();
    let cos = y0.its.ng.dot(v).abs() / d2.sqrt();
    let p_nee = light.pdf_li(scene, x, y0.p(), y0.its.ng) * sel * cos / d2;
    ratio(p_nee, y0.fwd)
}

/// Whether `path[i]` is delta for the MIS of a path that continues along its own subpath to
/// `path[i + 1]`: a delta-only BSDF, or a surface vertex that the subpath left through a delta
/// lobe of a mixed BSDF (smooth plastic's coating; recorded as PREV_DELTA on the successor). No
/// technique can connect there: a connection evaluates only the non-delta part, a different
/// path. (The camera ray sets PREV_DELTA on z_1 too; the camera is not a surface.) A subpath
/// endpoint without a successor keeps its own flag.
#[inline]
pub fn delta_within(path: &[Vertex], i: usize) -> bool {
    path[i].delta()
        || (path[i].kind == VertexKind::Surface
            && path.get(i + 1).is_some_and(|n| n.flags & PREV_DELTA != 0))
}

/// Count factors of the techniques: n_VC for cache connections, N_L for light tracing, and the
/// vertex-merging factor η_VCM = π r² N_L (`vcm`, docs/vcm.md; 0 without merging).
///
/// Merging at a non-delta interior vertex x_j has the effective density η·p→_j·p_j (p_j the path
/// pdf of connection technique j), so it enters every sum of [`super::mis`] as one more count at
/// index j, [`Counts::merge`] = (η·p→_j)^β, beside the connection count c_j^β. `vc` is 1 when the
/// connection techniques (NEE, cache connections, light tracing) run and 0 in merging-only mode;
/// the emitter hit always runs. With η = 0 and vc = 1 every count is bit for bit that of LVC-BPT
/// (x + 0 and x·1 are exact).
#[derive(Clone, Copy, Debug)]
pub struct Counts {
    pub n_vc: f32,
    pub n_l: f32,
    pub h: Heuristic,
    /// η_VCM = π r² N_L of the pass (0: no merging).
    pub eta: f32,
    /// 1: the connection techniques run; 0: merging only.
    pub vc: f32,
}

impl Counts {
    /// Counts of plain LVC-BPT (no merging).
    pub fn connections_only(n_vc: f32, n_l: f32, h: Heuristic) -> Counts {
        Counts {
            n_vc,
            n_l,
            h,
            eta: 0.0,
            vc: 1.0,
        }
    }
    /// (η·p→_j)^β of merging at a vertex whose light-side area density is `fwd_light` (0 without
    /// merging; the caller decides validity: a non-delta interior vertex).
    #[inline]
    pub fn merge(&self, fwd_light: f32) -> f32 {
        if self.eta > 0.0 {
            self.h.apply(self.eta * fwd_light)
        } else {
            0.0
        }
    }
    /// c_1^β of NEE with its density ratio p_NEE/p_emit folded in.
    #[inline]
    pub fn nee(&self, nee_ratio: f32) -> f32 {
        self.h.apply(nee_ratio * self.vc)
    }
    /// c^β of light tracing (N_L).
    #[inline]
    pub fn light_tracing(&self) -> f32 {
        self.h.apply(self.n_l * self.vc)
    }
    /// c^β of a cache connection with extra count `extra` (the culling hook's).
    #[inline]
    pub fn connection(&self, extra: f32) -> f32 {
        self.h.apply(self.n_vc + extra)
    }
}

/// c_m (β applied) of the techniques with eye endpoint `path[m]` on a *light* subpath (lobe toward
/// `path[m+1]`), as stored: m = 0 hit, m = 1 NEE (with the NEE ratio), m ≥ 2 n_VC + extra, plus
/// for m ≥ 1 merging at `path[m]` (p→ = its own `fwd`) when it is non-delta.
#[inline]
pub fn light_count(path: &[Vertex], m: usize, c: &Counts) -> f32 {
    if m == 0 {
        return if path[0].flags & UNHITTABLE != 0 {
            0.0
        } else {
            1.0
        };
    }
    if delta_within(path, m) {
        return 0.0;
    }
    let merge = c.merge(path[m].fwd);
    if m == 1 {
        c.nee(path[1].nee_ratio) + merge
    } else if delta_within(path, m - 1) {
        merge
    } else {
        c.connection(path[m].extra) + merge
    }
}

/// Fills Q_m (`partial`) along a light subpath: Q_0 = 0, Q_{m+1} = c_m + r_{m−1}·Q_m.
pub fn light_partials(path: &mut [Vertex], c: &Counts) {
    if path.is_empty() {
        return;
    }
    path[0].partial = 0.0;
    for n in 1..path.len() {
        let r_prev = if n >= 2 {
            c.h.apply(ratio(path[n - 2].rev, path[n - 2].fwd))
        } else {
            0.0
        };
        let cm = light_count(path, n - 1, c);
        path[n].partial = super::mis::light_partial_next(path[n - 1].partial, cm, r_prev);
    }
}

/// c (β applied) of the techniques with eye endpoint `path[j]` on an *eye* subpath and its light
/// endpoint, which is delta if `y_delta`; `fwd_light` is p→ of `path[j]` (its density sampled
/// from the light side along this path). Connection: 0 through delta vertices, N_L for light
/// tracing (j = 0), else n_VC + `extra()` (the extra count, evaluated only when needed). Merging
/// at `path[j]` (j ≥ 1, non-delta) adds [`Counts::merge`] whatever the light endpoint. The one
/// rule for the counts stored along eye subpaths ([`eye_count`]) and those recomputed at
/// connection time (`lvc`).
#[inline]
pub fn eye_endpoint_count(
    path: &[Vertex],
    j: usize,
    y_delta: bool,
    fwd_light: f32,
    c: &Counts,
    extra: impl FnOnce() -> f32,
) -> f32 {
    if j == 0 {
        // The light endpoint cannot be delta for light tracing either; no merging at the camera.
        return if y_delta { 0.0 } else { c.light_tracing() };
    }
    if delta_within(path, j) {
        return 0.0;
    }
    let merge = c.merge(fwd_light);
    if y_delta {
        merge
    } else {
        c.connection(extra()) + merge
    }
}

/// c (β applied) of the technique with eye endpoint `path[j]` on an *eye* subpath and light
/// endpoint `path[j+1]`, as stored (index of the light endpoint assumed ≥ 2).
#[inline]
pub fn eye_count(path: &[Vertex], j: usize, c: &Counts) -> f32 {
    let fwd_light = path[j].rev;
    eye_endpoint_count(path, j, delta_within(path, j + 1), fwd_light, c, || {
        path[j].extra
    })
}

/// Fills W (`partial`) along an eye subpath: W(z_1) = 0, W(z_n) = c(z_{n−2}) + u(z_{n−2})·W(z_{n−1}).
pub fn eye_partials(path: &mut [Vertex], c: &Counts) {
    for n in 0..path.len() {
        path[n].partial = if n < 2 {
            0.0
        } else {
            let u = c.h.apply(ratio(path[n - 2].rev, path[n - 2].fwd));
            super::mis::eye_partial_next(path[n - 1].partial, eye_count(path, n - 2, c), u)
        };
    }
}
