//! `bslc`: light-vertex-cache BPT with backward stochastic light culling (Tokuyoshi & Harada 2018;
//! docs/algorithm.md §b.3, §b.7, §c, §e).
//!
//! [`BslcIntegrator`] is [`LvcBptIntegrator`] with the [`CullHook`] extra technique. Per pass,
//! after the LVC light pass has built the cache V, a culling BVH ([`bslc_cull::CullBvh`]) is built
//! over V_B = {y ∈ V : light index ≥ 2, y not near-specular} (V holds only non-delta surface
//! vertices; near-specular: below). At every glossy eye vertex z — its BSDF's GGX reflection lobe
//! exists with max(α_u, α_v) ≤ `alpha_max` (anisotropic lobes: docs/algorithm.md §b.8), or its
//! rough-dielectric GGX transmission lobe with α ≤ `alpha_max` (culled over the transmitted lobe
//! only, §b.9), z non-delta — the lobe ([`eye_lobe`]: n = shading normal, flipped for two-sided
//! BSDFs seen from below or toward v for a dielectric, v = z's `wo`, k_s or k_t of the lobe) runs
//! the hierarchical roulette; each accepted y (probability P = [`bslc_cull::accept_prob`]) is
//! connected by `lvc`, which weights it with the combined count c_s = n_VC + N_L·P split by the
//! share N_L·P/c_s (module docs of `lvc`).
//!
//! MIS count factor (the [`ExtraCount`] implementation): n^cull_s = N_L·P(x_s, x_{s−1}) when x_s
//! is culling-eligible for its view direction toward x_{s+1} and x_{s−1} is non-delta, not
//! near-specular (below) and has light index ≥ 2, else 0. The lobe comes from the one helper
//! [`eye_lobe`] everywhere, so the count at connection time ([`ExtraCount::extra_count_at`],
//! exact y) reproduces the traversal's P bit for bit; for an eye-subpath vertex (view = its `wo`)
//! the lobe is built once per eye subpath ([`ExtraCount::eye_data`]) and shared by the traversal
//! and all its eye-side counts, which is the same value. Terms stored along subpaths and
//! recomputed at other connections use the exact vertex position too (`Vertex::prev_p`; z + d·ω
//! from the offset ray was off by up to 2 % of P at α = 1e-4).
//!
//! Near-specular light vertices are left out of V_B (option `light_alpha_min`, default
//! [`DEFAULT_LIGHT_ALPHA_MIN`]): a light vertex whose BSDF is a GGX conductor or rough dielectric
//! (no diffuse part; a rough plastic's diffuse base keeps it a good connection target) with
//! max(α_u, α_v) < `light_alpha_min`. Such a y contributes to a connection only when z lies in its
//! own narrow reflection cone (solid angle ≈ π·α_y²), and not at all from z on y's own plane of a
//! planar mirror (zero geometry term), yet on a near-mirror it sits right where the glossy eye
//! vertices are, so every traversal descends the boxes around z that hold it (docs/culling.md,
//! "Culling overhead"). Leaving it out is unbiased because it is done consistently: the culling
//! technique then simply never samples such a y, and its MIS count factor n^cull (docs/algorithm.md
//! §c, count factors) is 0 for every path whose light endpoint x_{s−1} is such a vertex, whichever
//! subpath the vertex lies on — so the weights of the remaining techniques still sum to 1 on every
//! path. The decision depends on the BSDF alone and is made once per subpath vertex when it is
//! created ([`ExtraCount::excludes_light_endpoint`] → the vertex flag `NO_EXTRA_LIGHT_END`, and
//! `PREV_NO_EXTRA_LIGHT_END` on its successor); the counts and the V_B filter read the flags.
//!
//! Random numbers of the roulette are counter-based: `cull_key(pass_key, id)` with
//! `pass_key = hash(seed, tag, pass)` and `id = pixel << 16 | eye index`; the eye sampler is never
//! touched, so a scene without eligible vertices renders bit-identically to `lvcbpt`.
//!
//! Consistency of the counts with the technique actually performed: the culling technique samples
//! only V_B of the pass, so every count uses the same eligibility (light index ≥ 2, non-delta, not
//! near-specular, finite position; a non-finite y counts 0). If the pass's BVH cannot be built
//! (more than 2³¹ − 1 points, more cache vertices than u32 indices, failed allocation of the point
//! list, any [`bslc_cull::CullBuildError`], or the test hook [`BslcIntegrator::fail_build_on`]),
//! the hook is disabled for that pass (every extra count 0, no traversal) and the light pass is
//! traced again — from the same counter-based samplers, so the same light paths — so that the
//! stored Q partials and the t = 1 splats lose the culling term too: the pass renders exactly as
//! `lvcbpt` and its weights still sum to 1. Such passes are reported in the statistics with the
//! first reason. An empty V_B needs nothing: the technique was performed and selected nothing. (An
//! allocation failure inside the BVH builder itself aborts the process with the allocator's
//! message: not silent.)
//!
//! Each pass is unbiased whichever way it goes. A failure decided by the pass's own light paths
//! (its size) selects passes by their content, which in principle can correlate the choice of
//! estimator with its value; the genuine failures above are all-or-nothing in practice (≥ 2³¹
//! points, or no memory), and the statistics line says how many passes failed.
//!
//! Options (XML properties of `<integrator type="bslc">`, besides all of `lvcbpt`): `c_rel`
//! (float, the scale-free culling parameter: C = `c_rel`·R² with R the radius of the scene's
//! bounding sphere; default [`DEFAULT_C_REL`]) or `c` (float, an absolute C in scene units², to
//! reproduce the talk; at most one of the two), `alpha_max` (float, default 0.15), `rng`
//! ("semi_stratified" default | "f32" | "f64" | "precomputed"), `culling` (bool, default true;
//! false visits every node: same accepted set, for verification). Neither form of C is normalised
//! by N_L. Why C is relative to R² (docs/culling.md, "Scale-free C"): P = min(C·q/d², 1) has q
//! dimensionless and d² in units², so an absolute C makes the culling depend on the unit the scene
//! is modelled in; with C ∝ R², scaling the geometry by s scales C and d² by s² and leaves every P
//! (so every accepted set, count and statistic) unchanged. `anisotropic` (bool, default true; false culls
//! anisotropic GGX lobes with the isotropic lobe of α_u, the baseline of docs/culling.md's
//! brushed-mirror figure). `light_alpha_min` (float in [0, 1], default [`DEFAULT_LIGHT_ALPHA_MIN`];
//! 0 keeps every light vertex): the near-specular exclusion above.

use super::lvc::Techniques;
use super::lvc::{LvcBptIntegrator, LvcScratch};
use super::vertex::{Vertex, VertexKind};
use super::{Class, ExtraCount};
use crate::camera::CameraRay;
use crate::film::Splat;
use crate::integrator::factory::{AnyIntegrator, IntegratorArgs, IntegratorOverrides};
use crate::integrator::{Integrator, SampleContext};
use crate::scene::Scene;
use bslc_bsdf::{BsdfFlags, SurfaceBsdf};
use bslc_cull::{accept_prob, cull_key, CullBvh, CullStats, EyeLobe, RandomVariant};
use bslc_math::{hash_u64, Rgb, Vec3};
use bslc_scene::{Diagnostic, Props};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Absolute C of the culling probability (scene units²) that the default [`DEFAULT_C_REL`]
/// reproduces on sdg-mirror-caustic: 2⁻⁸, chosen by the equal-time sweep in docs/culling.md
/// (sdg-mirror-caustic, 400×300, 30 s, C = 2⁻¹⁶ … 64 at α = 1e-2, 1e-3, 1e-4): within 5 % of the
/// lowest caustic-crop relMSE at every α (the lowest at 1e-2). Because P = min(C·q/d², 1)
/// saturates at 1 where the GGX lobe is strong, even this small C gathers the lobe core of a
/// near-mirror deterministically and samples only its fringe; larger C mostly buys costly fringe
/// connections (at α = 1e-2, C = 2 accepts ≈ 50 vertices per glossy eye vertex at 400×300 and the
/// sample rate falls 7×), smaller C (2⁻¹⁶) loses the core at α = 1e-2 (crop relMSE 20× worse).
/// Scene-dependent (docs/algorithm.md §e.8): the accepted count outside the core grows ∝ C·|V_B|.
pub const DEFAULT_C: f32 = 1.0 / 256.0;
/// R² of sdg-mirror-caustic's bounding sphere, the scene [`DEFAULT_C`] was tuned on: its box is
/// [−3, 3] × [0, 3.52] × [−3, 3] (floor to the top of the light sphere), half diagonal
/// (3, 1.76, 3), R² = 21.0976 (21.097597 as the renderer computes it in f32).
pub const SDG_BOUNDS_R2: f32 = 21.097_597;
/// Default relative culling parameter: C = `c_rel`·R². [`DEFAULT_C`] / [`SDG_BOUNDS_R2`] ≈
/// 1.8515e-4, rounded to the f32 for which `c_rel`·R² gives exactly 2⁻⁸ on sdg (one ulp above
/// the nearest quotient, whose product is 1 ulp low), so that sdg renders bit-identically with the
/// default of the absolute C it was tuned with.
#[allow(clippy::excessive_precision)]
pub const DEFAULT_C_REL: f32 = 1.851_514_2e-4;
/// Default roughness cap of culling-eligible vertices.
pub const DEFAULT_ALPHA_MAX: f32 = 0.15;
/// Default `light_alpha_min`: light vertices on GGX conductors/rough dielectrics with
/// max(α_u, α_v) below it are left out of V_B (module docs). 0.02 leaves sdg's mirror out at
/// α = 1e-4, 1e-3 and 1e-2 (and the brushed mirror, max α = 1e-2) while keeping every lobe the
/// culling is tuned for as a light endpoint from α ≈ 0.02 up; measured in docs/culling.md
/// ("Culling overhead", near-specular light vertices).
pub const DEFAULT_LIGHT_ALPHA_MIN: f32 = 0.02;
/// Tag of the per-pass culling key.
const BSLC_TAG: u64 = 0x4253_4c43_4355_4c4c;

/// The culling parameter C of P = min(C·q/d², 1), as given (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CullC {
    /// C = value · R², R the radius of the scene's bounding sphere (XML `c_rel`; the default).
    Relative(f32),
    /// C in scene units² (XML `c`; the talk's form).
    Absolute(f32),
}

impl CullC {
    /// The absolute C for a scene whose bounding sphere has radius `bounds_radius`.
    #[inline]
    pub fn resolve(self, bounds_radius: f32) -> f32 {
        match self {
            CullC::Relative(c) => c * (bounds_radius * bounds_radius),
            CullC::Absolute(c) => c,
        }
    }
}

impl std::fmt::Display for CullC {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CullC::Relative(c) => write!(f, "c_rel = {c}"),
            CullC::Absolute(c) => write!(f, "c = {c} (absolute)"),
        }
    }
}

/// Culling options.
#[derive(Clone, Copy, Debug)]
pub struct BslcOptions {
    pub c: CullC,
    pub alpha_max: f32,
    pub rng: RandomVariant,
    /// false: visit every node (verification; same accepted set).
    pub culling: bool,
    /// true (default): anisotropic GGX lobes are culled with their own lobe and bound
    /// (docs/algorithm.md §b.8); false: with the isotropic lobe of α_u (the comparison
    /// baseline; eligibility still by max(α_u, α_v) ≤ `alpha_max`).
    pub anisotropic: bool,
    /// Light vertices whose BSDF is near-specular below this α are left out of V_B
    /// ([`near_specular`]; 0: none).
    pub light_alpha_min: f32,
}

impl Default for BslcOptions {
    fn default() -> Self {
        BslcOptions {
            c: CullC::Relative(DEFAULT_C_REL),
            alpha_max: DEFAULT_ALPHA_MAX,
            rng: RandomVariant::SemiStratified,
            culling: true,
            anisotropic: true,
            light_alpha_min: DEFAULT_LIGHT_ALPHA_MIN,
        }
    }
}

/// Warning printed when `rng` = `f32` is chosen: that variant computes each node's minimum
/// naively in single precision, which collapses small minima for large subtrees (docs/culling.md);
/// it exists to reproduce that artefact of the talk, not for real renders.
pub const F32_RNG_WARNING: &str = "bslc: rng=f32 exists only to reproduce the talk's single-precision artefact (naive non-stratified minima); it is not meant for real renders (use semi_stratified, the default)";

/// Parses the `rng` option.
pub fn parse_rng(s: &str) -> Option<RandomVariant> {
    match s {
        "semi_stratified" => Some(RandomVariant::SemiStratified),
        "f32" => Some(RandomVariant::NonStratifiedF32),
        "f64" => Some(RandomVariant::NonStratifiedF64),
        "precomputed" => Some(RandomVariant::Precomputed),
        _ => None,
    }
}

/// Accumulated traversal counters.
#[derive(Clone, Copy, Debug, Default)]
pub struct CullTotals {
    /// Glossy eye vertices that ran the traversal.
    pub traversals: u64,
    pub cull: CullStats,
}

/// Per-tile scratch of the hook.
#[derive(Clone, Copy, Debug, Default)]
pub struct CullScratch {
    totals: CullTotals,
}

/// The culling technique as an LVC-BPT hook: MIS counts and the per-eye-vertex traversal.
#[derive(Debug, Default)]
pub struct CullHook {
    pub opts: BslcOptions,
    /// N_L of the current pass.
    n_l: f32,
    pass_key: u64,
    /// The absolute C of the current pass (`opts.c` resolved against the scene's bounds).
    c_abs: f32,
    bvh: CullBvh,
    /// BVH point index → cache index.
    map: Vec<u32>,
    totals: Mutex<CullTotals>,
    /// The culling technique is off in the current pass (its BVH could not be built): every
    /// extra count is 0 and nothing is selected.
    disabled: bool,
}

/// The culling lobe of vertex `z` viewing `view` (unit, toward its eye-side neighbour), or None
/// if z is not culling-eligible (not a non-delta surface vertex with a GGX reflection lobe of
/// max(α_u, α_v) ≤ `alpha_max` or an isotropic GGX rough-dielectric transmission lobe of
/// α ≤ `alpha_max`, or `view` below the surface, or beyond the critical angle). Anisotropic lobes use the shading
/// frame's s axis as the α_u direction (the BSDF's local x, docs/algorithm.md §b.8), or the
/// isotropic lobe of α_u when `opts.anisotropic` is false. The single construction used by the
/// traversal and every MIS count.
pub fn eye_lobe(scene: &Scene, z: &Vertex, view: Vec3, opts: &BslcOptions) -> Option<EyeLobe> {
    if z.kind != VertexKind::Surface || z.delta() {
        return None;
    }
    let shape = scene.shapes.get(z.its.shape as usize)?;
    let bsdf = scene.materials.get(shape.material as usize)?.bsdf(z.its.uv);
    if let Some(g) = bsdf.ggx_transmission_lobe() {
        // Rough dielectric: cull over the transmitted lobe only (light vertices behind the
        // interface; docs/algorithm.md §b.9). n is turned to view's side; η is then the far
        // side's IOR over view's.
        if !(g.alpha <= opts.alpha_max) {
            return None;
        }
        let n = z.its.frame.n;
        let (n, eta) = if n.dot(view) >= 0.0 {
            (n, g.eta)
        } else {
            (-n, 1.0 / g.eta)
        };
        return EyeLobe::new_transmission(z.p(), n, view, g.alpha, eta, g.kt);
    }
    let g = bsdf.ggx_reflection_lobe()?;
    if !(g.alpha_u.max(g.alpha_v) <= opts.alpha_max) {
        return None;
    }
    let mut n = z.its.frame.n;
    // A two-sided BSDF seen from below acts mirrored through the tangent plane.
    if bsdf.two_sided && n.dot(view) < 0.0 {
        n = -n;
    }
    if opts.anisotropic {
        // (α_u = α_v gives exactly the isotropic lobe.) Mirroring n keeps s, and the NDF is
        // symmetric under t → −t, so the flipped frame describes the same lobe.
        let s = z.its.frame.s;
        EyeLobe::new_anisotropic(z.p(), n, s, view, g.alpha_u, g.alpha_v, g.ks)
    } else {
        EyeLobe::new(z.p(), n, view, g.alpha_u, g.ks)
    }
}

/// Whether `bsdf` is near-specular below `alpha_min`: a GGX rough conductor (isotropic or not) or
/// an isotropic GGX rough dielectric, without any diffuse lobe, whose max(α_u, α_v) <
/// `alpha_min`. A BSDF with a diffuse part (rough plastic) is never near-specular: its diffuse
/// lobe makes it a good connection target from anywhere. Other microfacet models (Beckmann) are
/// kept (conservative: only the efficiency is at stake).
pub fn near_specular(bsdf: &SurfaceBsdf, alpha_min: f32) -> bool {
    if bsdf.flags().intersects(BsdfFlags::DIFFUSE) {
        return false;
    }
    let alpha = if let Some(g) = bsdf.ggx_transmission_lobe() {
        g.alpha
    } else if let Some(g) = bsdf.ggx_reflection_lobe() {
        g.alpha_u.max(g.alpha_v)
    } else {
        return false;
    };
    alpha < alpha_min
}

/// Whether cache vertex `y` belongs to V_B, the set the culling BVH is built over: the cache
/// holds the non-delta surface vertices (index ≥ 1); V_B drops index 1, the near-specular ones
/// (flagged when created, [`near_specular`]) and any non-finite position (which
/// `CullHook::count` gives count 0, matching).
#[inline]
pub fn in_culling_set(y: &Vertex) -> bool {
    y.index >= 2 && !y.no_extra_light_end() && y.p().is_finite()
}

impl CullHook {
    pub fn new(opts: BslcOptions) -> CullHook {
        CullHook {
            opts,
            ..Default::default()
        }
    }

    /// The absolute C used in the current pass.
    pub fn c_abs(&self) -> f32 {
        self.c_abs
    }

    /// Totals so far.
    pub fn totals(&self) -> CullTotals {
        self.totals.lock().map(|g| *g).unwrap_or_default()
    }

    /// The count N_L·P with light endpoint `y`: 0 if the technique is off this pass or y is not
    /// in V_B (delta or near-specular, light index below 2, or a non-finite position; see
    /// `BslcIntegrator::begin_pass`), else from the eye lobe given by `lobe` (called only then;
    /// None: z not culling-eligible).
    #[inline]
    fn count_if<L: std::borrow::Borrow<EyeLobe>>(
        &self,
        y: Vec3,
        y_excluded: bool,
        y_index: Option<u32>,
        lobe: impl FnOnce() -> Option<L>,
    ) -> f32 {
        if y_excluded || y_index.is_some_and(|j| j < 2) || self.disabled || !y.is_finite() {
            return 0.0;
        }
        match lobe() {
            Some(lobe) => self.n_l * accept_prob(lobe.borrow(), y, self.c_abs),
            None => 0.0,
        }
    }
}

impl ExtraCount for CullHook {
    type Scratch = CullScratch;

    fn extra_count_at(
        &self,
        scene: &Scene,
        z: &Vertex,
        view: Vec3,
        y: Vec3,
        y_excluded: bool,
        y_index: Option<u32>,
    ) -> f32 {
        self.count_if(y, y_excluded, y_index, || {
            eye_lobe(scene, z, view, &self.opts)
        })
    }

    type EyeData = Option<EyeLobe>;

    #[inline]
    fn eye_data(&self, scene: &Scene, z: &Vertex) -> Option<EyeLobe> {
        eye_lobe(scene, z, z.wo, &self.opts)
    }

    #[inline]
    fn extra_count_eye(&self, eye: &Option<EyeLobe>, y: Vec3, ex: bool, j: Option<u32>) -> f32 {
        self.count_if(y, ex, j, || eye.as_ref())
    }

    #[inline]
    fn excludes_light_endpoint(&self, bsdf: &SurfaceBsdf) -> bool {
        near_specular(bsdf, self.opts.light_alpha_min)
    }

    fn extra_connections(
        &self,
        eye: &Option<EyeLobe>,
        id: u64,
        scratch: &mut CullScratch,
        mut on_accept: impl FnMut(u32, f32),
    ) {
        if self.disabled || self.bvh.is_empty() {
            return;
        }
        let Some(lobe) = eye else {
            return;
        };
        scratch.totals.traversals += 1;
        let map = &self.map;
        self.bvh.cull(
            lobe,
            self.c_abs,
            self.opts.rng,
            cull_key(self.pass_key, id),
            self.opts.culling,
            &mut scratch.totals.cull,
            |k, p| {
                if let Some(&ci) = map.get(k as usize) {
                    on_accept(ci, p);
                }
            },
        );
    }

    fn flush(&self, scratch: &mut CullScratch) {
        if let Ok(mut g) = self.totals.lock() {
            g.traversals += scratch.totals.traversals;
            g.cull += scratch.totals.cull;
        }
        *scratch = CullScratch::default();
    }
}

/// The `bslc` integrator.
#[derive(Debug, Default)]
pub struct BslcIntegrator {
    pub inner: LvcBptIntegrator<CullHook>,
    points: Vec<Vec3>,
    xi: Vec<f32>,
    build_time: Duration,
    passes: u64,
    bvh_total: u64,
    build_errors: u64,
    /// Why the first failed pass had no culling BVH.
    first_build_error: Option<String>,
    /// Test hook: passes (by index) whose BVH build is treated as failed, to exercise the failure
    /// path (module docs). Independent of the pass's content, so it selects no passes by it.
    pub fail_build_on: Option<fn(u32) -> bool>,
}

/// Why a pass has no culling BVH.
#[derive(Clone, Debug)]
enum PassBuildError {
    /// More cache vertices than the u32 indices of the BVH's point map.
    CacheTooLarge(usize),
    /// [`BslcIntegrator::fail_build_on`] chose this pass.
    Forced,
    /// The point list could not be allocated.
    Alloc(usize),
    Build(bslc_cull::CullBuildError),
}

impl std::fmt::Display for PassBuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PassBuildError::CacheTooLarge(n) => {
                write!(f, "light vertex cache of {n} vertices exceeds u32 indices")
            }
            PassBuildError::Forced => write!(f, "failure forced by the test hook"),
            PassBuildError::Alloc(n) => write!(f, "cannot allocate {n} culling vertices"),
            PassBuildError::Build(e) => write!(f, "{e}"),
        }
    }
}

impl BslcIntegrator {
    pub fn new(inner: LvcBptIntegrator<CullHook>) -> BslcIntegrator {
        BslcIntegrator {
            inner,
            ..Default::default()
        }
    }

    /// Totals of the culling traversals so far.
    pub fn cull_totals(&self) -> CullTotals {
        self.inner.hook.totals()
    }

    /// Passes rendered without the culling technique because its BVH could not be built.
    pub fn build_failures(&self) -> u64 {
        self.build_errors
    }

    fn light_trace_sum(&self) -> f64 {
        self.inner.stats.snapshot().class_sum[Class::LightTrace as usize]
    }

    fn set_light_trace_sum(&self, v: f64) {
        if let Ok(mut g) = self.inner.stats.inner.lock() {
            g.class_sum[Class::LightTrace as usize] = v;
        }
    }

    /// Builds the culling BVH of the current cache over V_B (and its point → cache map).
    fn build_bvh(&mut self, pass: u32) -> Result<CullBvh, PassBuildError> {
        let mut map = std::mem::take(&mut self.inner.hook.map);
        let r = self.build_bvh_into(&mut map, pass);
        self.inner.hook.map = map;
        r
    }

    fn build_bvh_into(&mut self, map: &mut Vec<u32>, pass: u32) -> Result<CullBvh, PassBuildError> {
        let cache = self.inner.cache();
        if cache.len() > u32::MAX as usize {
            return Err(PassBuildError::CacheTooLarge(cache.len()));
        }
        self.points.clear();
        map.clear();
        let n = cache.iter().filter(|y| in_culling_set(y)).count();
        if self.fail_build_on.is_some_and(|f| f(pass)) {
            return Err(PassBuildError::Forced);
        }
        if self.points.try_reserve_exact(n).is_err() || map.try_reserve_exact(n).is_err() {
            return Err(PassBuildError::Alloc(n));
        }
        for (ci, y) in cache.iter().enumerate() {
            if in_culling_set(y) {
                self.points.push(y.p());
                map.push(ci as u32);
            }
        }
        let xi = if self.inner.hook.opts.rng == RandomVariant::Precomputed {
            let key = self.inner.hook.pass_key;
            self.xi.clear();
            if self.xi.try_reserve_exact(n).is_err() {
                return Err(PassBuildError::Alloc(n));
            }
            self.xi.extend((0..self.points.len() as u64).map(|k| {
                // 24 high bits → [0, 1) in f32 exactly.
                (hash_u64(&[key, k]) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
            }));
            Some(self.xi.as_slice())
        } else {
            None
        };
        CullBvh::build(&self.points, xi).map_err(PassBuildError::Build)
    }
}

impl Integrator for BslcIntegrator {
    type Scratch = LvcScratch<CullScratch, Option<EyeLobe>>;

    fn name(&self) -> &'static str {
        if self.inner.merge.is_some() {
            "bslcvcm"
        } else {
            "bslc"
        }
    }

    fn aov_names(&self) -> Vec<String> {
        self.inner.aov_names()
    }

    fn light_paths_per_pass(&self, scene: &Scene) -> f64 {
        self.inner.light_paths_per_pass(scene)
    }

    fn begin_pass_cancellable(
        &mut self,
        scene: &Scene,
        seed: u64,
        pass: u32,
        cancel: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<Splat>> {
        // N_L must be known by the hook before the light walk evaluates its counts; the same
        // conversion as lvc's (usize → f64 → f32).
        let n_l = self.inner.light_paths_per_pass(scene) as usize;
        self.inner.hook.n_l = n_l as f64 as f32;
        self.inner.hook.pass_key = hash_u64(&[seed, BSLC_TAG, pass as u64]);
        self.inner.hook.c_abs = self.inner.hook.opts.c.resolve(scene.bounds_radius);
        self.inner.hook.disabled = false;
        let lt_share_before = self.light_trace_sum();
        let mut splats = self
            .inner
            .begin_pass_cancellable(scene, seed, pass, cancel)?;
        let t0 = Instant::now();
        let built = self.build_bvh(pass);
        self.passes += 1;
        self.build_time += t0.elapsed();
        match built {
            Ok(bvh) => {
                self.inner.hook.bvh = bvh;
                self.bvh_total += self.points.len() as u64;
            }
            Err(e) => {
                // The light pass above stored Q partials and weighted its splats with culling
                // counts; trace it again with the technique off (same samplers, same paths) so
                // this pass is plain LVC-BPT throughout. The light-tracing share of the discarded
                // trace is taken out of the statistics again.
                self.build_errors += 1;
                self.first_build_error.get_or_insert_with(|| e.to_string());
                self.inner.hook.bvh = CullBvh::default();
                self.inner.hook.map.clear();
                self.inner.hook.disabled = true;
                self.set_light_trace_sum(lt_share_before);
                splats = self.inner.begin_pass(scene, seed, pass);
            }
        }
        Some(splats)
    }

    fn li(
        &self,
        scene: &Scene,
        ray: &CameraRay,
        ctx: &mut SampleContext,
        scratch: &mut Self::Scratch,
    ) -> Rgb {
        self.inner.li(scene, ray, ctx, scratch)
    }

    fn statistics(&self) -> Vec<(String, String)> {
        let mut out = self.inner.statistics();
        let t = self.cull_totals();
        let per = |x: u64| x as f64 / t.traversals.max(1) as f64;
        out.push((
            "culling: glossy eye vertices (traversals)".into(),
            format!("{}", t.traversals),
        ));
        out.push((
            "culling: nodes visited per glossy vertex".into(),
            format!("{:.2}", per(t.cull.nodes_visited)),
        ));
        out.push((
            "culling: vertices tested per glossy vertex".into(),
            format!("{:.2}", per(t.cull.vertices_tested)),
        ));
        out.push((
            "culling: accepted vertices per glossy vertex".into(),
            format!("{:.3}", per(t.cull.accepted)),
        ));
        // Accepted vertices beyond the path-length limit, or whose BSDF/cosine product is zero,
        // trace no shadow ray; occluded ones trace one and connect nothing.
        let st = self.inner.stats.snapshot();
        out.push((
            "culling: shadow rays per glossy vertex".into(),
            format!("{:.3}", per(st.extra_shadow_rays)),
        ));
        out.push((
            "culling: unoccluded connections per glossy vertex".into(),
            format!("{:.3}", per(st.extra_connected)),
        ));
        out.push((
            "culling: BVH vertices (mean |V_B| per pass with a BVH)".into(),
            format!(
                "{:.1}",
                self.bvh_total as f64 / (self.passes - self.build_errors).max(1) as f64
            ),
        ));
        out.push((
            "culling: time BVH build".into(),
            format!("{:.3} s", self.build_time.as_secs_f64()),
        ));
        if self.build_errors > 0 {
            out.push((
                "culling: passes without culling (BVH build failed; MIS without its counts)".into(),
                format!(
                    "{} of {} (first: {})",
                    self.build_errors,
                    self.passes,
                    self.first_build_error.as_deref().unwrap_or("?")
                ),
            ));
        }
        out.push((
            "culling: C (scene units²), given as, alpha_max, light_alpha_min".into(),
            format!(
                "{}, {}, {}, {}",
                self.inner.hook.c_abs,
                self.inner.hook.opts.c,
                self.inner.hook.opts.alpha_max,
                self.inner.hook.opts.light_alpha_min
            ),
        ));
        out
    }
}

/// Reads `bslc`: the settings of `lvcbpt` and the culling options (XML, then command line).
pub(crate) fn from_props(a: &mut IntegratorArgs) -> Result<AnyIntegrator, Diagnostic> {
    let mut set = super::bdpt_settings(a.props, a.overrides)?;
    let (lp, nc) = super::lvc::cache_counts(a.props)?;
    let opts = bslc_options(a.props, a.overrides)?;
    if opts.rng == bslc_cull::RandomVariant::NonStratifiedF32 {
        a.warnings.push(Diagnostic::warning(F32_RNG_WARNING, None));
    }
    if let Some(d) = &mut set.decompose {
        // The G label is exactly this integrator's culling eligibility.
        d.alpha_max = opts.alpha_max;
    }
    let mut lvc = LvcBptIntegrator::new(set, lp, nc, CullHook::new(opts));
    lvc.techniques = bslc_techniques(a.props, a.overrides)?;
    if lvc.techniques != Techniques::All {
        super::reject_decompose(&lvc.set, a.props, "bslc with technique != mis")?;
    }
    Ok(AnyIntegrator::Bslc(Box::new(BslcIntegrator::new(lvc))))
}

/// Where an option's value came from: the command line (no span: the message names the option)
/// or an XML property (its value's span).
pub(crate) type Sourced<T> = Option<(T, Option<bslc_scene::Span>)>;

/// Option `name`: the command-line value if given, else the XML property read by `read`, else
/// None. Returns the value with the span to report an invalid value at.
pub(crate) fn cli_or_xml<'a, T>(
    cli: Option<T>,
    props: Option<&Props<'a>>,
    name: &str,
    read: impl FnOnce(&Props<'a>, &str) -> Result<Option<T>, Diagnostic>,
) -> Result<Sourced<T>, Diagnostic> {
    if let Some(v) = cli {
        return Ok(Some((v, None)));
    }
    let Some(p) = props else {
        return Ok(None);
    };
    let span = p.property(name).map(|x| x.value_span);
    Ok(read(p, name)?.map(|v| (v, span)))
}

/// Reads the culling options of `bslc` (see `integrator::bdpt::bslc` docs): XML properties, then
/// the command-line overrides. An error from an override has no span (it names the option).
pub(crate) fn bslc_options(
    props: Option<&Props>,
    ov: &IntegratorOverrides,
) -> Result<BslcOptions, Diagnostic> {
    let mut o = BslcOptions::default();
    let ov = &ov.cull;
    // The command line beats the XML for C as a whole: `--cull-c` replaces an XML `c_rel`.
    let (abs, rel) = if ov.c.is_some() || ov.c_rel.is_some() {
        (ov.c.map(|c| (c, None)), ov.c_rel.map(|c| (c, None)))
    } else {
        (
            cli_or_xml(None, props, "c", |p, n| p.float(n))?,
            cli_or_xml(None, props, "c_rel", |p, n| p.float(n))?,
        )
    };
    let positive = |name: &str, (c, span): (f64, Option<bslc_scene::Span>)| {
        if c > 0.0 && c.is_finite() && c <= f32::MAX as f64 {
            Ok(c as f32)
        } else {
            Err(Diagnostic::error(
                format!("bslc: {name} must be a positive finite number, not {c}"),
                span,
            ))
        }
    };
    o.c =
        match (abs, rel) {
            (Some(_), Some((_, span))) => return Err(Diagnostic::error(
                "bslc: give either c (absolute, scene units²) or c_rel (relative to the squared \
                 bounding-sphere radius), not both",
                span,
            )),
            (Some(a), None) => CullC::Absolute(positive("c", a)?),
            (None, Some(r)) => CullC::Relative(positive("c_rel", r)?),
            (None, None) => o.c,
        };
    if let Some((a, span)) = cli_or_xml(ov.alpha_max, props, "alpha_max", |p, n| p.float(n))? {
        if !(a > 0.0 && a <= 1.0) {
            return Err(Diagnostic::error(
                format!("bslc: alpha_max must be in (0, 1], not {a}"),
                span,
            ));
        }
        o.alpha_max = a as f32;
    }
    if let Some((r, span)) = cli_or_xml(ov.rng.as_deref(), props, "rng", |p, n| p.string(n))? {
        o.rng = parse_rng(r).ok_or_else(|| {
            Diagnostic::error(
                format!("bslc: rng must be semi_stratified, f32, f64 or precomputed, not '{r}'"),
                span,
            )
        })?;
    }
    if let Some((b, _)) = cli_or_xml(ov.culling, props, "culling", |p, n| p.bool(n))? {
        o.culling = b;
    }
    if let Some((b, _)) = cli_or_xml(ov.anisotropic, props, "anisotropic", |p, n| p.bool(n))? {
        o.anisotropic = b;
    }
    if let Some((a, span)) = cli_or_xml(ov.light_alpha_min, props, "light_alpha_min", |p, n| {
        p.float(n)
    })? {
        if !(0.0..=1.0).contains(&a) {
            return Err(Diagnostic::error(
                format!("bslc: light_alpha_min must be in [0, 1], not {a}"),
                span,
            ));
        }
        o.light_alpha_min = a as f32;
    }
    Ok(o)
}

/// Reads `bslc`'s `technique` option: "mis" (default, the renderer), "cull_only" (the culling
/// technique alone, weight 1), "regular_cull_class" (regular cache connections restricted to the
/// pairs culling could select, weight 1) or "regular_cull_class_all" (the same class connected to
/// every cached vertex: its exact sum given the pass); the last three estimate the same image
/// (verification, docs/algorithm.md §d.9; see [`Techniques`]).
fn bslc_techniques(
    props: Option<&Props>,
    ov: &IntegratorOverrides,
) -> Result<Techniques, Diagnostic> {
    let t = cli_or_xml(ov.cull.technique.as_deref(), props, "technique", |p, n| {
        p.string(n)
    })?;
    match t {
        None | Some(("mis", _)) => Ok(Techniques::All),
        Some(("cull_only", _)) => Ok(Techniques::ExtraOnly),
        Some(("regular_cull_class", _)) => Ok(Techniques::RegularInExtraClass),
        Some(("regular_cull_class_all", _)) => Ok(Techniques::RegularInExtraClassAll),
        Some((other, span)) => Err(Diagnostic::error(
            format!(
                "bslc: technique must be mis, cull_only, regular_cull_class or \
                 regular_cull_class_all, not '{other}'"
            ),
            span,
        )),
    }
}
