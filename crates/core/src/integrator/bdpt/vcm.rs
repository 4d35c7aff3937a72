//! `vcm` and `bslcvcm`: vertex connection and merging (Georgiev, Křivánek, Davidovič, Slusallek
//! 2012; equivalently Hachisuka, Pantaleoni, Jensen 2012) on top of the light vertex cache of
//! `lvcbpt`, and the same with the backward-culling technique of `bslc` (docs/vcm.md).
//!
//! Per pass i (1-based) the light pass of [`LvcBptIntegrator`] fills the cache V; every cached
//! vertex (non-delta surface vertex of light index ≥ 1) goes into a [`HashGrid`] with cell 2r_i,
//! r_i = r_0 · i^((a−1)/2) (`radius_alpha` a, default 0.75). Every non-delta eye vertex z (index
//! ≥ 1) merges with each cached y within r_i of it: the path x_0 … x_m = y (light), x_m ≈ z,
//! x_{m+1} … x_k (eye) is estimated with the constant kernel 1/(π r_i²) and the photon flux
//! β_y/N_L, i.e. contrib = β_z · f_z(ω_o, ω_y) · |cos_s(ω_y)|/|cos_g(ω_y)| · β_y / η with
//! η_VCM = π r_i² N_L (the shading-to-geometric cosine ratio converts the photon's flux through
//! the geometric surface into the shading-normal radiance integral).
//!
//! MIS: one balance (or power) heuristic over every technique, in the count-factor form of
//! [`super::mis`]: merging at x_j is one more count (η·p→_j)^β at index j beside the connection's
//! c_j (module docs of `mis`, `Counts::merge`); the stored Q/W partials of `lvc` carry it, and the
//! merge's own weight is `LvcBptIntegrator::merge_weight`. Merging is valid exactly at the
//! non-delta interior vertices (the same rule `delta_within` applies in every sum, and the one
//! the sampling uses: delta eye vertices do not merge, delta light vertices are not cached). With
//! the culling hook (`bslcvcm`) the count N_L·P of the culling technique sits beside n_VC and η
//! in the same sums, so the three techniques that compete for L-S-S-D-G-E paths (merge at D,
//! culling at G, cache connection G–D) share one partition of unity.
//!
//! Modes (`mode`): `vcm` (all techniques), `vc` (η = 0: connections only; the same estimator as
//! `lvcbpt`, bit for bit), `vm` (merging only, progressive photon mapping: n_VC, NEE and light
//! tracing get count 0 and are not run; emitter hits stay; every emitter, infinite ones included,
//! starts light subpaths, so merging reaches what NEE would have).
//!
//! Consistency: merging is biased for r > 0; the bias of a smooth integrand is O(r²) and
//! vanishes with the schedule r_i → 0 (a ∈ (0, 1)). Options (XML properties, besides all of
//! `lvcbpt`, and for `bslcvcm` all of `bslc`): `radius` (float, r_0 in scene units; default
//! `radius_pixels` footprints, else `radius_factor` × the scene's bounding-sphere radius),
//! `radius_pixels` (float, r_0 in pixel footprints at the depth of the scene's centre),
//! `radius_factor` (float, default [`DEFAULT_RADIUS_FACTOR`]), `radius_alpha` (float in (0, 1], default 0.75; 1 keeps r fixed),
//! `mode` ("vcm" | "vc" | "vm").
//!
//! Determinism: the grid is built sequentially from the cache, which is in path-index order;
//! merging draws no random numbers.

use super::bslc::cli_or_xml;
use super::lvc::LvcBptIntegrator;
use super::mis::{eye_sum, ratio, weight_among};
use super::vertex::{Counts, Vertex};
use super::{accumulate, ExtraCount, LocalStats};
use crate::integrator::factory::{AnyIntegrator, IntegratorArgs, MergeOverrides};
use crate::integrator::{NonFinite, Technique};
use crate::scene::Scene;
use bslc_bsdf::{SurfaceBsdf, TransportMode};
use bslc_math::{Rgb, Vec3};
use bslc_scene::{Diagnostic, Props};

/// Default r_0 relative to the scene's bounding-sphere radius (SmallVCM's default factor).
pub const DEFAULT_RADIUS_FACTOR: f32 = 0.003;
/// Default exponent a of the radius schedule (SmallVCM, Knaus & Zwicker 2011).
pub const DEFAULT_RADIUS_ALPHA: f32 = 0.75;

/// Which techniques `vcm` runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VcmMode {
    /// Connections and merging.
    #[default]
    Vcm,
    /// Connections only (`lvcbpt`).
    Vc,
    /// Merging only (progressive photon mapping).
    Vm,
}

impl VcmMode {
    pub fn name(self) -> &'static str {
        match self {
            VcmMode::Vcm => "vcm",
            VcmMode::Vc => "vc",
            VcmMode::Vm => "vm",
        }
    }
}

/// Merging options of `vcm` / `bslcvcm`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeOptions {
    /// r_0 in scene units; None: `radius_pixels` footprints, else `radius_factor` × the scene's
    /// bounding-sphere radius.
    pub radius: Option<f32>,
    /// r_0 in pixel footprints at the depth of the scene's bounding-sphere centre.
    pub radius_pixels: Option<f32>,
    pub radius_factor: f32,
    /// a of r_i = r_0 · i^((a−1)/2).
    pub alpha: f32,
    pub mode: VcmMode,
}

impl Default for MergeOptions {
    fn default() -> Self {
        MergeOptions {
            radius: None,
            radius_pixels: None,
            radius_factor: DEFAULT_RADIUS_FACTOR,
            alpha: DEFAULT_RADIUS_ALPHA,
            mode: VcmMode::Vcm,
        }
    }
}

impl MergeOptions {
    /// r_0 of the scene: `radius`, else `radius_pixels` × the width of one pixel's footprint at
    /// the depth of the bounding-sphere centre (2·tan(fov_x/2)·depth/width; the depth along the
    /// view axis, at least 1 % of the scene radius), else `radius_factor` × the scene radius.
    pub fn base_radius(&self, scene: &Scene) -> f32 {
        if let Some(r) = self.radius {
            return r;
        }
        if let Some(k) = self.radius_pixels {
            let cam = &scene.camera;
            let depth = cam
                .forward
                .dot(scene.bounds_center - cam.origin)
                .max(0.01 * scene.bounds_radius);
            return k * 2.0 * cam.tan_half_x * depth / cam.width.max(1) as f32;
        }
        self.radius_factor * scene.bounds_radius
    }

    /// r_i of pass `pass` (0-based; i = pass + 1).
    pub fn pass_radius(&self, scene: &Scene, pass: u32) -> f32 {
        let i = pass as f64 + 1.0;
        (self.base_radius(scene) as f64 * i.powf((self.alpha as f64 - 1.0) * 0.5)) as f32
    }
}

/// Uniform hash grid over the light-vertex cache for the radius search (cell = 2r, so a ball of
/// radius r touches at most 2×2×2 cells). Buckets are a counting sort of the cache indices by
/// cell hash; collisions only add candidates, which the distance test drops.
#[derive(Clone, Debug, Default)]
pub struct HashGrid {
    inv_cell: f32,
    radius: f32,
    mask: usize,
    /// Bucket b holds `items[starts[b]..starts[b + 1]]`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

#[inline]
fn cell_hash(c: [i64; 3], mask: usize) -> usize {
    // Large primes (Teschner et al. 2003), wrapping.
    let h = (c[0].wrapping_mul(73_856_093))
        ^ (c[1].wrapping_mul(19_349_663))
        ^ (c[2].wrapping_mul(83_492_791));
    (h as u64 as usize) & mask
}

impl HashGrid {
    pub fn clear(&mut self) {
        self.starts.clear();
        self.items.clear();
        self.radius = 0.0;
    }

    fn cell_of(&self, p: Vec3, shift: f32) -> [i64; 3] {
        let f = |x: f32| (x * self.inv_cell - shift).floor() as i64;
        [f(p.x), f(p.y), f(p.z)]
    }

    /// Builds the grid over the finite positions of `cache` for radius `r` (> 0).
    pub fn build(&mut self, cache: &[Vertex], r: f32) {
        self.clear();
        if !(r > 0.0) || !r.is_finite() || cache.len() >= u32::MAX as usize {
            return;
        }
        self.radius = r;
        self.inv_cell = 0.5 / r;
        let n = cache.len().max(1).next_power_of_two();
        self.mask = n - 1;
        self.starts.resize(n + 1, 0);
        let key = |g: &HashGrid, y: &Vertex| {
            y.p()
                .is_finite()
                .then(|| cell_hash(g.cell_of(y.p(), 0.0), g.mask))
        };
        for y in cache {
            if let Some(b) = key(self, y) {
                self.starts[b + 1] += 1;
            }
        }
        for b in 0..n {
            self.starts[b + 1] += self.starts[b];
        }
        let mut fill = self.starts.clone();
        self.items.resize(self.starts[n] as usize, 0);
        for (ci, y) in cache.iter().enumerate() {
            if let Some(b) = key(self, y) {
                self.items[fill[b] as usize] = ci as u32;
                fill[b] += 1;
            }
        }
    }

    /// Heap bytes of a grid over `vertices` cached vertices: (kept, build). Kept from the build
    /// to the end of the eye pass: `items` (4 B per vertex) and `starts` (4 B per bucket, the
    /// bucket count being `vertices` rounded up to a power of two, so 4–8 B per vertex).
    /// Alive only during the build: the fill cursors, a copy of `starts`. The memory estimate
    /// (crate::memory) counts these; [`HashGrid::heap_bytes`] is what a built grid holds.
    pub fn bytes_for(vertices: u64) -> (u64, u64) {
        let starts = 4 * (vertices.max(1).next_power_of_two() + 1);
        (4 * vertices + starts, starts)
    }

    /// Heap bytes this grid holds (its vectors' capacities).
    pub fn heap_bytes(&self) -> u64 {
        4 * (self.starts.capacity() + self.items.capacity()) as u64
    }

    /// Calls `f(cache_index)` for every cached vertex within the build radius of `p` (each once).
    pub fn for_each_within(&self, cache: &[Vertex], p: Vec3, mut f: impl FnMut(u32)) {
        if self.items.is_empty() || !p.is_finite() {
            return;
        }
        let r2 = self.radius * self.radius;
        let base = self.cell_of(p, 0.5);
        let mut seen = [usize::MAX; 8];
        for (n, d) in (0..8)
            .map(|d| [d & 1, (d >> 1) & 1, (d >> 2) & 1])
            .enumerate()
        {
            let cell = [base[0] + d[0], base[1] + d[1], base[2] + d[2]];
            let b = cell_hash(cell, self.mask);
            // Two probed cells can share a bucket: visit it once.
            if seen[..n].contains(&b) {
                continue;
            }
            seen[n] = b;
            for &ci in &self.items[self.starts[b] as usize..self.starts[b + 1] as usize] {
                if (cache[ci as usize].p() - p).length_squared() <= r2 {
                    f(ci);
                }
            }
        }
    }
}

/// A merge of light vertex y with eye vertex z: the unweighted contribution (before 1/η) and
/// the two merge-dependent densities.
pub(crate) struct Merge {
    pub contrib: Rgb,
    /// p← of y's predecessor: z's BSDF sampling ω_y (toward it) from z's `wo`, area.
    pub y_prev_rev: f32,
    /// p→ of z's predecessor: z's BSDF sampling its `wo` from ω_y, area.
    pub z_prev_rev: f32,
}

/// Merges cached light vertex `y` with eye vertex `z` (both non-delta surface vertices); `bz` is
/// z's BSDF (`z.bsdf(scene)`), built once per eye vertex by the caller rather than per candidate.
pub(crate) fn merge(bz: &SurfaceBsdf, y: &Vertex, z: &Vertex) -> Option<Merge> {
    let wi = y.wo;
    // f with the forward pdf in one evaluation (as in `connect`).
    let (f, pz_fwd) = bz.eval_and_pdf(z.wo, wi, TransportMode::Radiance);
    if f == Rgb::ZERO {
        return None;
    }
    let cos_g = z.its.ng.dot(wi).abs();
    if !(cos_g > 0.0) {
        return None;
    }
    let contrib = z.beta * f * y.beta * (bz.cos_shading(wi) / cos_g);
    if contrib == Rgb::ZERO {
        return None;
    }
    let pz_rev = bz.pdf(wi, z.wo, TransportMode::Radiance);
    Some(Merge {
        contrib,
        y_prev_rev: pz_fwd * y.g_prev,
        z_prev_rev: pz_rev * z.g_prev,
    })
}

impl<H: ExtraCount> LvcBptIntegrator<H> {
    /// MIS weight of merging cached light vertex `y` (light index m) with eye vertex `eye[i]`:
    /// (η·p→_m)^β over the sum of all techniques relative to p_m. Light side r_{m−1}·Q_m (y's
    /// stored Q is c_{m−1} + r_{m−2}·Q_{m−1}); at index m the connection (or NEE) count of eye
    /// endpoint z with y's predecessor as light endpoint; eye side u_m·(c_{m+1} + u_{m+1}·W).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn merge_weight(
        &self,
        scene: &Scene,
        y: &Vertex,
        eye: &[Vertex],
        ed: &[H::EyeData],
        i: usize,
        mg: &Merge,
        c: &Counts,
    ) -> f32 {
        let h = c.h;
        let z = &eye[i];
        let own = c.merge(y.fwd);
        let light = h.apply(ratio(mg.y_prev_rev, y.fwd_prev)) * y.partial;
        let conn = self.endpoint_connection_count(scene, y, z, z.wo, c);
        let c_next =
            self.eye_endpoint_count(eye, ed, i - 1, false, y.index as u32, mg.z_prev_rev, c);
        let eye_s = eye_sum(
            z.partial,
            c_next,
            h.apply(ratio(y.fwd, z.fwd)),
            h.apply(ratio(mg.z_prev_rev, z.fwd_prev)),
        );
        weight_among(own, conn, light, eye_s)
    }

    /// Merging at the non-delta eye vertex `eye[i]` (index ≥ 1): every cached light vertex within
    /// the pass's radius, weighted, accumulated into `l`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn merge_at(
        &self,
        scene: &Scene,
        eye: &[Vertex],
        ed: &[H::EyeData],
        i: usize,
        c: &Counts,
        l: &mut Rgb,
        stats: &mut LocalStats,
        nf: &mut NonFinite,
    ) {
        // Merging is not an (s, t) technique: a strategy selection renders connections only.
        if self.set.strategy.is_some() {
            return;
        }
        let z = &eye[i];
        let cache = self.cache();
        let inv_eta = 1.0 / c.eta;
        let bz = z.bsdf(scene);
        self.state.grid.for_each_within(cache, z.p(), |ci| {
            let y = &cache[ci as usize];
            if !self.set.depth_ok(y.index as usize + i) {
                return;
            }
            let Some(mg) = merge(&bz, y, z) else {
                return;
            };
            let w = self.merge_weight(scene, y, eye, ed, i, &mg, c);
            if accumulate(l, stats, nf, Technique::Merge, mg.contrib * (w * inv_eta)) {
                stats.merges += 1;
            }
        });
    }
}

/// Reads the merging options (see the module docs): XML properties, then the command-line
/// overrides (an invalid override has no span; the message names the option).
pub(crate) fn merge_options(
    props: Option<&Props>,
    ov: &MergeOverrides,
    name: &str,
) -> Result<MergeOptions, Diagnostic> {
    let mut o = MergeOptions::default();
    let positive = |v: f64| v > 0.0 && v.is_finite() && v <= f32::MAX as f64;
    let float = |p: &Props, n: &str| p.float(n);
    for (key, cli) in [
        ("radius", ov.radius),
        ("radius_factor", ov.radius_factor),
        ("radius_pixels", ov.radius_pixels),
    ] {
        if let Some((r, span)) = cli_or_xml(cli, props, key, float)? {
            if !positive(r) {
                return Err(Diagnostic::error(
                    format!("{name}: {key} must be a positive finite number, not {r}"),
                    span,
                ));
            }
            match key {
                "radius" => o.radius = Some(r as f32),
                "radius_pixels" => o.radius_pixels = Some(r as f32),
                _ => o.radius_factor = r as f32,
            }
        }
    }
    if let Some((a, span)) = cli_or_xml(ov.radius_alpha, props, "radius_alpha", float)? {
        if !(a > 0.0 && a <= 1.0) {
            return Err(Diagnostic::error(
                format!("{name}: radius_alpha must be in (0, 1], not {a}"),
                span,
            ));
        }
        o.alpha = a as f32;
    }
    if let Some((m, span)) = cli_or_xml(ov.mode.as_deref(), props, "mode", |p, n| p.string(n))? {
        o.mode = match m {
            "vcm" => VcmMode::Vcm,
            "vc" => VcmMode::Vc,
            "vm" => VcmMode::Vm,
            other => {
                return Err(Diagnostic::error(
                    format!("{name}: mode must be vcm, vc or vm, not '{other}'"),
                    span,
                ))
            }
        };
    }
    Ok(o)
}

/// Reads `vcm`: the settings of `lvcbpt` and the merging options.
pub(crate) fn from_props(a: &mut IntegratorArgs) -> Result<AnyIntegrator, Diagnostic> {
    let set = super::bdpt_settings(a.props, a.overrides)?;
    super::reject_decompose(&set, a.props, "vcm")?;
    let (lp, nc) = super::lvc::cache_counts(a.props)?;
    let mut lvc = LvcBptIntegrator::new(set, lp, nc, super::NoExtra);
    lvc.merge = Some(merge_options(a.props, &a.overrides.merge, "vcm")?);
    Ok(AnyIntegrator::Lvc(Box::new(lvc)))
}

/// Reads `bslcvcm`: the settings of `bslc` and the merging options.
pub(crate) fn from_props_culling(a: &mut IntegratorArgs) -> Result<AnyIntegrator, Diagnostic> {
    let merge = merge_options(a.props, &a.overrides.merge, "bslcvcm")?;
    let mut any = super::bslc::from_props(a)?;
    if let AnyIntegrator::Bslc(b) = &mut any {
        super::reject_decompose(&b.inner.set, a.props, "bslcvcm")?;
        b.inner.merge = Some(merge);
    }
    Ok(any)
}
