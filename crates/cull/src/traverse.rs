//! Hierarchical Russian roulette over the culling BVH (§b.5–b.7 of `docs/algorithm.md`; Tokuyoshi &
//! Harada 2018, "Semi-stratified random number assignment in top-down BVH traversal").
//!
//! Each visited node carries `(m, hi)`: `m` is the minimum of the (virtual) random numbers of its
//! vertices and `hi` the upper bound of the stratum `m` was drawn from. A node is culled iff the
//! conservative ellipsoid–box test says `E(sqrt(C/m))` misses its box; at a vertex the exact
//! roulette `ξ_y = m < P(z, y)` decides.
//!
//! Random numbers come from a counter-based hash keyed by `(key, node id, purpose)` with
//! `bslc_math::hash_u64`, never from a sequential stream, so the assignment of every vertex is the
//! same whether or not other subtrees are culled (the culled and the visit-all traversals accept
//! identical sets). Node ids: an inner node's index in the stored layout; the virtual node that
//! splits item `j` off a leaf starting at slot `f` is `2⁶³ | f | (j+1) << 32`; the root draw uses
//! `u64::MAX`. Purposes: the low 32 bits of `hash_u64(&[key, id])` choose the inheriting child, the
//! high 32 bits give ξ′ (f32); the f64 variant takes ξ′ from `hash_u64(&[key, id, 1])`.
//!
//! Traversal order: an inner node draws both children's `(m, hi)`, tests both child boxes (stored
//! in the parent's cache line) and descends into the smaller surviving child, pushing the larger
//! one; so a culled child is never fetched and the stack stays bounded (see `STACK_SIZE`).
//! When the next pending entry is an inner node too, it is expanded together with the current
//! node ("pairing"): the two nodes' dependent chains (hash → stratum → divide → square root →
//! box test) are independent and overlap in the CPU, and since the pending entry is replaced in
//! place by its entered children, leaves are still reached in the same depth-first order (the
//! accepted vertices are reported in slot order, as without pairing).
//!
//! Node test (§b.6): in the space `T(x) = diag(1/A,1/B,1/B)·Rᵀ(x − z)` the spheroid `E(s)` is the
//! sphere of radius `s` centred at `(s·e, 0, 0)`; the node box maps to a parallelepiped whose AABB
//! (centre `T(b)`, half-extents `|M| h`) is tested against the sphere with Arvo's distance. Two
//! more conservative tests must pass as well (each is a necessary condition for the box to meet
//! the acceptance region, so their conjunction is still conservative): the box must meet the
//! out-of-plane slab `|b·(x − z)| ≤ s W` of [`Spheroid::slab_half`] (a proved bound of the lobe,
//! ≈ cos θ_v times narrower than the spheroid across the plane of incidence; for an anisotropic
//! lobe the slab across its narrow axis, plus a second one along its wide axis,
//! [`Spheroid::slab2_half`], docs/algorithm.md §b.8), and the world AABB
//! of `E(s)` (centre `z + s A e r`, half-extents `s sqrt(A² r_j² + B²(1 − r_j²))`). A
//! transmission lobe (§b.9) adds an alternative and a condition: the box passes if it meets the
//! conjunction above *or* the tail ball `|x − z| ≤ s ρ_S` ([`Spheroid::ball`]), and it must meet
//! the far half-space ([`Spheroid::halfspace`]); reflection lobes have neither (no ball, zero
//! normal), which leaves their test unchanged. Everything is
//! evaluated in f64 (A/B ≈ 5000 at α = 1e‑4 would amplify f32 rounding of `b − z` into ~1e‑3
//! relative errors of the minor coordinates), and `s²` is inflated by `1 + NODE_TEST_MARGIN` to
//! absorb the ≈1e‑7 slack of the lobe bound (measured, `tests/bounds.rs`) and the f32 rounding of
//! `P` and of the scale `s`. The slab and the world AABB are kept because they remove boxes that
//! the Arvo test alone lets through (see docs/culling.md for the measured shares).
//!
//! Per-query cost is dominated by the tested boxes, so three things keep the cost of a box low
//! and independent of the tree size: both children's lines (an inner node, or a leaf's first
//! vertex) are prefetched when a node is entered, before its hash and box tests; pairing (above)
//! overlaps two independent nodes; and at an entered leaf each vertex first gets the conservative
//! point test [`NodeTest::point_may_accept`] (`y ∈ E(sqrt(C/ξ_y))`, implied by `ξ_y < P`), so `P`
//! is evaluated only for the vertices that pass (`CullStats::vertices_tested` counts those).
//! The measurements behind these choices, and what was tried and not kept, are in
//! docs/culling.md ("Traversal: what was measured and tried").

use crate::bvh::{CullBvh, LEAF_BIT};
use crate::lobe::{accept_prob, EyeLobe, Spheroid};
use crate::minofn::{min_iid_f32, min_iid_f64};
use bslc_math::hash_u64;
use bslc_math::rng::mix64;
use bslc_math::rng::{u32_to_unit_f32, u64_to_unit_f64};
use glam::{DVec3, Vec3};

/// Relative inflation of `s²` in the node test (false positives only; see module doc).
pub const NODE_TEST_MARGIN: f64 = 1e-5;

/// Stack capacity. Without pairing the layout (smaller child first) bounds the pending entries
/// by log₂(N) + 1 ≤ 32: the parents of successive entries at least halve in size. Pairing expands
/// the top entry in place (raising `sp` by at most 2) and is only done while `sp ≤ PAIR_MAX_SP`;
/// above that, the entries pushed form such a halving chain again, so `sp ≤ 50 + 32 < 96`.
const STACK_SIZE: usize = 96;
const PAIR_MAX_SP: usize = 48;

const ROOT_ID: u64 = u64::MAX;

/// The traversal key for one eye vertex of one iteration: `hash_u64(&[iteration_seed, eye_vertex_id])`.
/// Any injective-enough combination works; this one is the recommended convention.
#[inline]
pub fn cull_key(iteration_seed: u64, eye_vertex_id: u64) -> u64 {
    hash_u64(&[iteration_seed, eye_vertex_id])
}

/// How the per-vertex random numbers ξ_y are generated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RandomVariant {
    /// Semi-stratified top-down assignment in f32 (the talk's recommendation; §b.5).
    #[default]
    SemiStratified,
    /// Non-stratified (iid) assignment with the naive f32 inverse CDF (reproduces the talk's
    /// precision artefact for large N).
    NonStratifiedF32,
    /// Non-stratified assignment with `−expm1(log1p(−ξ)/N)` in f64.
    NonStratifiedF64,
    /// One fixed number per vertex given at build time; nodes store the minimum (correlated).
    Precomputed,
}

/// Traversal counters (accumulated: `cull` adds to them).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CullStats {
    /// Nodes whose box was tested (or, with culling disabled, visited).
    pub nodes_visited: u64,
    /// Vertices for which `P(z, y)` was evaluated (with culling, vertices rejected by the
    /// conservative pre-test [`NodeTest::point_may_accept`] are not counted).
    pub vertices_tested: u64,
    /// Vertices accepted by the roulette.
    pub accepted: u64,
}

impl std::ops::AddAssign for CullStats {
    fn add_assign(&mut self, o: CullStats) {
        self.nodes_visited += o.nodes_visited;
        self.vertices_tested += o.vertices_tested;
        self.accepted += o.accepted;
    }
}

/// Per-query precomputation of the conservative ellipsoid–AABB test (§b.6).
#[derive(Clone, Copy, Debug)]
pub struct NodeTest {
    z: DVec3,
    rows: [DVec3; 3],
    abs_rows: [DVec3; 3],
    e: f64,
    c: f32,
    /// Out-of-plane slab normal and its absolute value, and `W²(1 + margin)` (1e300 = no slab).
    slab: DVec3,
    slab_abs: DVec3,
    w2: f64,
    /// The second slab (anisotropic lobes, §b.8), same layout.
    slab2: DVec3,
    slab2_abs: DVec3,
    w2b: f64,
    /// Transmission lobes (§b.9): squared tail-ball radius at scale 1 (inflated; −1 = none) and
    /// the far half-space's normal (zero = none).
    ball2: f64,
    half: DVec3,
    half_abs: DVec3,
    /// Whether the lobe has the transmission parts at all.
    transmission: bool,
    /// World-space AABB of `E(1)` relative to z: centre `A e r`, half-extents
    /// `sqrt(A² r_j² + B² (1 − r_j²))` (inflated); `E(s)`'s box is `s` times this.
    wc: DVec3,
    wh: DVec3,
}

impl NodeTest {
    /// Test for the spheroid of `lobe` with roulette parameter `c`.
    pub fn new(sph: &Spheroid, c: f32) -> NodeTest {
        let rows = [sph.axis / sph.a, sph.t1 / sph.b, sph.t2 / sph.b];
        NodeTest {
            z: sph.focus,
            rows,
            abs_rows: [rows[0].abs(), rows[1].abs(), rows[2].abs()],
            e: sph.e,
            c,
            slab: sph.slab_normal,
            slab_abs: sph.slab_normal.abs(),
            wc: sph.axis * (sph.a * sph.e),
            wh: DVec3::new(
                world_half(sph, sph.axis.x),
                world_half(sph, sph.axis.y),
                world_half(sph, sph.axis.z),
            ),
            w2: slab_w2(sph.slab_half),
            slab2: sph.slab2_normal,
            slab2_abs: sph.slab2_normal.abs(),
            w2b: slab_w2(sph.slab2_half),
            ball2: if sph.ball > 0.0 {
                sph.ball * sph.ball * (1.0 + NODE_TEST_MARGIN)
            } else {
                -1.0
            },
            half: sph.halfspace,
            half_abs: sph.halfspace.abs(),
            transmission: sph.ball > 0.0 || sph.halfspace != DVec3::ZERO,
        }
    }

    /// The transmission parts (§b.9) for a box of centre `c` and half-extents `h` (relative to
    /// z) at scale `s`, combined with `core` (the spheroid, slab and world-AABB result):
    /// `(core ∨ box meets the tail ball) ∧ box meets the far half-space`. Reflection lobes have
    /// no ball (`ball2 < 0`) and a zero half-space normal, so this is `core`.
    #[inline(always)]
    fn with_transmission(&self, core: bool, c: [f64; 3], h: [f64; 3], s2: f64) -> bool {
        // (Constant per query, so perfectly predicted: reflection lobes pay nothing here.)
        if !self.transmission {
            return core;
        }
        let mut d2 = 0.0;
        let mut hd = 0.0;
        for j in 0..3 {
            let d = (c[j].abs() - h[j]).max(0.0);
            d2 += d * d;
            hd += self.half[j] * c[j] - self.half_abs[j] * h[j];
        }
        (core | (d2 <= s2 * self.ball2)) & (hd <= 0.0)
    }

    /// Conservative: false if the box `[lo, hi]` certainly misses `E(s)` with `s² = C/m`.
    /// `m ≤ 0` (or `C = ∞`) means an unbounded ellipsoid: always true.
    #[inline]
    pub fn intersects(&self, lo: Vec3, hi: Vec3, m: f32) -> bool {
        self.intersects_scaled(lo, hi, self.scale(m))
    }

    /// An upper bound of the scale `s = sqrt(C/m)` of the largest ellipsoid for minimum `m`
    /// (∞ for m ≤ 0 or overflow). Computed in f32 (the f64 divide and square root were a
    /// measurable part of the per-node cost) and inflated by 4e-7, which exceeds the ≤ 1.2e-7
    /// relative error of the two correctly rounded f32 operations: a larger `s` only enlarges the
    /// tested ellipsoid (E(s) ⊂ E(s') for s ≤ s'), so the test stays conservative.
    #[inline(always)]
    pub fn scale(&self, m: f32) -> f64 {
        ((self.c / m).sqrt() * (1.0 + 4e-7)) as f64
    }

    /// As [`NodeTest::intersects`] for a precomputed scale `s` (NaN/∞ ⇒ true).
    #[inline(always)]
    pub fn intersects_scaled(&self, lo: Vec3, hi: Vec3, s: f64) -> bool {
        if !(s < 1e150) {
            return true;
        }
        let lo = lo.as_dvec3();
        let hi = hi.as_dvec3();
        // Exact in f64: sums and differences of two f32 values.
        let center = (lo + hi) * 0.5 - self.z;
        let half = (hi - lo) * 0.5;
        // Early accept: z inside the box (z is inside every E(s)).
        if center.abs().cmple(half).all() {
            return true;
        }
        let s2 = s * s;
        let t0 = self.rows[0].dot(center);
        let t1 = self.rows[1].dot(center);
        let t2 = self.rows[2].dot(center);
        let h0 = self.abs_rows[0].dot(half);
        let h1 = self.abs_rows[1].dot(half);
        let h2 = self.abs_rows[2].dot(half);
        let d0 = ((s * self.e - t0).abs() - h0).max(0.0);
        let d1 = (t1.abs() - h1).max(0.0);
        let d2 = (t2.abs() - h2).max(0.0);
        let db = (self.slab.dot(center).abs() - self.slab_abs.dot(half)).max(0.0);
        let db2 = (self.slab2.dot(center).abs() - self.slab2_abs.dot(half)).max(0.0);
        let world = ((center - self.wc * s).abs() - half - self.wh * s)
            .cmple(DVec3::ZERO)
            .all();
        let core = (d0 * d0 + d1 * d1 + d2 * d2 <= s2 * (1.0 + NODE_TEST_MARGIN))
            & (db * db <= s2 * self.w2)
            & (db2 * db2 <= s2 * self.w2b)
            & world;
        self.with_transmission(core, center.to_array(), half.to_array(), s2)
    }
}

impl NodeTest {
    /// Conservative vertex pre-test: false only if `y` certainly lies outside `E(sqrt(C/ξ))`, in
    /// which case `ξ ≥ P(z, y)` and the roulette rejects `y` (an accepted vertex lies in the
    /// acceptance region of scale `sqrt(C/ξ_y)`, the bound every node test relies on). It is the
    /// node test for the zero-extent box `[y, y]` without the world-AABB part, so it inherits that
    /// test's margins. About a third of the cost of [`accept_prob`] (one f32 divide and square
    /// root, five f64 dot products), and most vertices of an entered leaf fail it.
    #[inline(always)]
    pub fn point_may_accept(&self, y: Vec3, xi: f32) -> bool {
        let s = self.scale(xi);
        if !(s < 1e150) {
            return true;
        }
        let c = y.as_dvec3() - self.z;
        let d0 = s * self.e - self.rows[0].dot(c);
        let d1 = self.rows[1].dot(c);
        let d2 = self.rows[2].dot(c);
        let db = self.slab.dot(c);
        let db2 = self.slab2.dot(c);
        let s2 = s * s;
        let core = (d0 * d0 + d1 * d1 + d2 * d2 <= s2 * (1.0 + NODE_TEST_MARGIN))
            & (db * db <= s2 * self.w2)
            & (db2 * db2 <= s2 * self.w2b);
        self.with_transmission(core, c.to_array(), [0.0; 3], s2)
    }

    /// [`NodeTest::intersects_scaled`] for the two child boxes of an inner node at once
    /// (branch-free, lane-parallel so the compiler can use 2-wide f64 SIMD).
    #[inline(always)]
    pub fn intersects_pair(
        &self,
        lo: &[[f32; 3]; 2],
        hi: &[[f32; 3]; 2],
        s: [f64; 2],
    ) -> [bool; 2] {
        let mut out = [false; 2];
        for k in 0..2 {
            let mut c = [0.0f64; 3];
            let mut h = [0.0f64; 3];
            let mut inside = true;
            for j in 0..3 {
                let (l, u) = (lo[k][j] as f64, hi[k][j] as f64);
                c[j] = (l + u) * 0.5 - self.z[j];
                h[j] = (u - l) * 0.5;
                inside &= c[j].abs() <= h[j];
            }
            let mut t = [0.0f64; 3];
            let mut e = [0.0f64; 3];
            for i in 0..3 {
                t[i] = self.rows[i].x * c[0] + self.rows[i].y * c[1] + self.rows[i].z * c[2];
                e[i] = self.abs_rows[i].x * h[0]
                    + self.abs_rows[i].y * h[1]
                    + self.abs_rows[i].z * h[2];
            }
            let tb = self.slab.x * c[0] + self.slab.y * c[1] + self.slab.z * c[2];
            let eb = self.slab_abs.x * h[0] + self.slab_abs.y * h[1] + self.slab_abs.z * h[2];
            let tb2 = self.slab2.x * c[0] + self.slab2.y * c[1] + self.slab2.z * c[2];
            let eb2 = self.slab2_abs.x * h[0] + self.slab2_abs.y * h[1] + self.slab2_abs.z * h[2];
            let sk = s[k];
            let d0 = ((sk * self.e - t[0]).abs() - e[0]).max(0.0);
            let d1 = (t[1].abs() - e[1]).max(0.0);
            let d2 = (t[2].abs() - e[2]).max(0.0);
            let db = (tb.abs() - eb).max(0.0);
            let db2 = (tb2.abs() - eb2).max(0.0);
            let mut world = true;
            for j in 0..3 {
                world &= (c[j] - self.wc[j] * sk).abs() <= h[j] + self.wh[j] * sk;
            }
            let core = (d0 * d0 + d1 * d1 + d2 * d2 <= sk * sk * (1.0 + NODE_TEST_MARGIN))
                & (db * db <= sk * sk * self.w2)
                & (db2 * db2 <= sk * sk * self.w2b)
                & world;
            let hit = self.with_transmission(core, c, h, sk * sk);
            out[k] = inside | !(sk < 1e150) | hit;
        }
        out
    }
}

/// `W²(1 + margin)` of a slab of half-width `w` at scale 1 (1e300 = no slab: `w` infinite or
/// not below 1e100).
fn slab_w2(w: f64) -> f64 {
    if w < 1e100 {
        w * w * (1.0 + NODE_TEST_MARGIN)
    } else {
        1e300
    }
}

/// Half-extent along a world axis of the unit-scale spheroid, `sqrt(A² r_j² + B²(1 − r_j²))`,
/// inflated by the node-test margin.
fn world_half(sph: &Spheroid, rj: f64) -> f64 {
    let a2 = sph.a * sph.a;
    let b2 = sph.b * sph.b;
    (a2 * rj * rj + b2 * (1.0 - rj * rj).max(0.0)).sqrt() * (1.0 + NODE_TEST_MARGIN)
}

/// `hash_u64(&[key, id])` with the first folding round hoisted out of the traversal:
/// `hash_u64` folds its words sequentially (`h ← mix64(h ^ (w + G))`), so hashing `[key, id]`
/// is one `mix64` per node once `key` has been folded in. Bit-identical (unit-tested).
#[derive(Clone, Copy)]
struct KeyHash {
    h1: u64,
}

const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

impl KeyHash {
    #[inline(always)]
    fn new(key: u64) -> KeyHash {
        KeyHash {
            h1: mix64(GOLDEN ^ key.wrapping_add(GOLDEN)),
        }
    }
    /// `hash_u64(&[key, id])`.
    #[inline(always)]
    fn node(&self, id: u64) -> u64 {
        mix64(self.h1 ^ id.wrapping_add(GOLDEN))
    }
    /// `hash_u64(&[key, id, 1])` from `node(id)`.
    #[inline(always)]
    fn extend1(h: u64) -> u64 {
        mix64(h ^ 1u64.wrapping_add(GOLDEN))
    }
}

/// What the traversal does at a node: compute the scale of a new minimum, test a box.
trait Filter {
    fn scale(&self, m: f32) -> f64;
    fn enter(&self, lo: &[f32; 3], hi: &[f32; 3], s: f64) -> bool;
    fn enter_pair(&self, lo: &[[f32; 3]; 2], hi: &[[f32; 3]; 2], s: [f64; 2]) -> [bool; 2];
}

/// Visit everything (culling disabled, or the assignment export).
struct VisitAll;

impl Filter for VisitAll {
    #[inline(always)]
    fn scale(&self, _: f32) -> f64 {
        0.0
    }
    #[inline(always)]
    fn enter(&self, _: &[f32; 3], _: &[f32; 3], _: f64) -> bool {
        true
    }
    #[inline(always)]
    fn enter_pair(&self, _: &[[f32; 3]; 2], _: &[[f32; 3]; 2], _: [f64; 2]) -> [bool; 2] {
        [true; 2]
    }
}

impl Filter for NodeTest {
    #[inline(always)]
    fn scale(&self, m: f32) -> f64 {
        NodeTest::scale(self, m)
    }
    #[inline(always)]
    fn enter(&self, lo: &[f32; 3], hi: &[f32; 3], s: f64) -> bool {
        self.intersects_scaled(Vec3::from_array(*lo), Vec3::from_array(*hi), s)
    }
    #[inline(always)]
    fn enter_pair(&self, lo: &[[f32; 3]; 2], hi: &[[f32; 3]; 2], s: [f64; 2]) -> [bool; 2] {
        self.intersects_pair(lo, hi, s)
    }
}

const MODE_SEMI: u8 = 0;
const MODE_F32: u8 = 1;
const MODE_F64: u8 = 2;
const MODE_PRE: u8 = 3;

/// RNG id of the virtual node splitting item `j` off a leaf starting at `first` (bit 63 keeps
/// these apart from inner-node ids, which are < 2³¹).
#[inline(always)]
fn leaf_item_id(first: u32, j: u32) -> u64 {
    (1u64 << 63) | first as u64 | ((j as u64 + 1) << 32)
}

/// A pending subtree: its reference, vertex count, first slot and `(m, hi)` with the scale.
#[derive(Clone, Copy)]
struct Entry {
    node: u32,
    count: u32,
    first: u32,
    m: f32,
    hi: f32,
    /// sqrt(C/m) (upper bound), computed once per new minimum (the inheriting child reuses it).
    s: f64,
}

/// The other child's `(m', hi')` for a group of `n_o` vertices, given the parent's `(m, hi)`.
#[inline(always)]
fn other_child<const MODE: u8>(m: f32, hi: f32, h: u64, n_o: u32) -> (f32, f32) {
    let xi = u32_to_unit_f32((h >> 32) as u32);
    match MODE {
        MODE_SEMI => {
            let inv = 1.0 / n_o as f32;
            let rest = 1.0 - hi;
            (hi + rest * xi * inv, hi + rest * inv)
        }
        MODE_F32 => (m + (1.0 - m) * min_iid_f32(xi, n_o), 0.0),
        _ => {
            let xi64 = u64_to_unit_f64(KeyHash::extend1(h));
            let m64 = m as f64;
            // Rounding to nearest keeps m' ≥ m (m is an f32), which the node test relies on.
            (
                (m64 + (1.0 - m64) * min_iid_f64(xi64, n_o as f64)) as f32,
                0.0,
            )
        }
    }
}

/// True with probability `num/den` (from 32 random bits; exact up to 2⁻³² granularity).
#[inline(always)]
fn choose(bits: u32, num: u32, den: u32) -> bool {
    ((bits as u64 * den as u64) >> 32) < num as u64
}

/// Hint the cache about the line of a node we will pop later (no semantic effect).
#[inline(always)]
fn prefetch<T>(p: &T) {
    bslc_accel::prefetch(p, 1);
}

impl CullBvh {
    /// Backward stochastic light culling for one eye vertex (§b.7): calls
    /// `on_accept(original_index, P)` for every light vertex `y` with `ξ_y < P(z, y)`
    /// (`P` = [`accept_prob`]`(lobe, y, c)`, bit-identical).
    ///
    /// * `variant` chooses how ξ_y are generated; `key` identifies the draw (hash the iteration /
    ///   seed and the eye-vertex id into it, e.g. `hash_u64(&[iteration, eye_id])`); equal keys give
    ///   equal results.
    /// * `cull_enabled = false` visits every node (verification): same accepted set, slower.
    /// * `stats` is accumulated into (`nodes_visited` counts node boxes tested, inner or leaf).
    /// * [`RandomVariant::Precomputed`] on a BVH built without numbers accepts nothing.
    ///
    /// No allocation; the stack is a fixed array.
    pub fn cull(
        &self,
        lobe: &EyeLobe,
        c: f32,
        variant: RandomVariant,
        key: u64,
        cull_enabled: bool,
        stats: &mut CullStats,
        mut on_accept: impl FnMut(u32, f32),
    ) {
        if self.verts.is_empty() || !(c > 0.0) {
            return;
        }
        let test = NodeTest::new(lobe.spheroid(), c);
        let mut tested = 0u64;
        let mut accepted = 0u64;
        let verts = &self.verts;
        let mut item = |slot: u32, xi: f32| {
            let v = &verts[slot as usize];
            // With culling, vertices outside their own E(sqrt(C/ξ_y)) are rejected without
            // evaluating P (same accepted set; `vertices_tested` counts P evaluations).
            if cull_enabled && !test.point_may_accept(Vec3::from_array(v.pos), xi) {
                return;
            }
            tested += 1;
            let p = accept_prob(lobe, Vec3::from_array(v.pos), c);
            if xi < p {
                accepted += 1;
                on_accept(v.index, p);
            }
        };
        let nop = |_: std::ops::Range<u32>, _: f32| {};
        let all = &VisitAll;
        let visited = match (variant, cull_enabled) {
            (RandomVariant::Precomputed, _) if !self.has_precomputed() => return,
            (RandomVariant::SemiStratified, true) => self.walk_semi_culled(key, &test, &mut item),
            (RandomVariant::SemiStratified, false) => {
                self.walk::<MODE_SEMI>(key, all, nop, &mut item)
            }
            (RandomVariant::NonStratifiedF32, true) => {
                self.walk::<MODE_F32>(key, &test, nop, &mut item)
            }
            (RandomVariant::NonStratifiedF32, false) => {
                self.walk::<MODE_F32>(key, all, nop, &mut item)
            }
            (RandomVariant::NonStratifiedF64, true) => {
                self.walk::<MODE_F64>(key, &test, nop, &mut item)
            }
            (RandomVariant::NonStratifiedF64, false) => {
                self.walk::<MODE_F64>(key, all, nop, &mut item)
            }
            (RandomVariant::Precomputed, true) => self.walk::<MODE_PRE>(key, &test, nop, &mut item),
            (RandomVariant::Precomputed, false) => self.walk::<MODE_PRE>(key, all, nop, &mut item),
        };
        stats.nodes_visited += visited;
        stats.vertices_tested += tested;
        stats.accepted += accepted;
    }

    /// The default traversal (semi-stratified, culled), compiled a second time for AVX2 and
    /// taken when the CPU has it (runtime detection; the crate is built for the x86-64 baseline).
    /// Same operations, so the same results bit for bit: Rust never contracts `a·b + c` into an
    /// FMA on its own, and the wider registers only change how the f64 lanes of the two child
    /// tests (and of `accept_prob`) are packed. Measured in docs/culling.md ("Culling overhead").
    #[inline(always)]
    fn walk_semi_culled(&self, key: u64, test: &NodeTest, item: &mut impl FnMut(u32, f32)) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (detected just above), the only requirement of
            // `walk_semi_avx2`.
            return unsafe { self.walk_semi_avx2(key, test, item) };
        }
        self.walk::<MODE_SEMI>(key, test, |_, _| {}, item)
    }

    /// [`CullBvh::walk_semi_culled`] with AVX2 code generation (the whole traversal, its node
    /// tests and the leaf closure are inlined into it).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn walk_semi_avx2(
        &self,
        key: u64,
        test: &NodeTest,
        item: &mut impl FnMut(u32, f32),
    ) -> u64 {
        self.walk::<MODE_SEMI>(key, test, |_, _| {}, item)
    }

    /// The full random-number assignment of one draw without culling (verification): calls
    /// `on_node(slots, m)` for every node — `slots` is the node's contiguous range of slots in
    /// [`CullBvh::vertices`], `m` its value (the minimum over the subtree) — and
    /// `on_vertex(original_index, ξ_y)` for every vertex. It runs the same traversal code as
    /// [`CullBvh::cull`], so `cull` accepts exactly `{y : ξ_y < P(z, y)}` for these ξ_y.
    pub fn assign(
        &self,
        variant: RandomVariant,
        key: u64,
        mut on_node: impl FnMut(std::ops::Range<u32>, f32),
        mut on_vertex: impl FnMut(u32, f32),
    ) {
        if self.verts.is_empty() {
            return;
        }
        let verts = &self.verts;
        let mut item = |slot: u32, xi: f32| on_vertex(verts[slot as usize].index, xi);
        let t = &VisitAll;
        match variant {
            RandomVariant::SemiStratified => {
                self.walk::<MODE_SEMI>(key, t, &mut on_node, &mut item)
            }
            RandomVariant::NonStratifiedF32 => {
                self.walk::<MODE_F32>(key, t, &mut on_node, &mut item)
            }
            RandomVariant::NonStratifiedF64 => {
                self.walk::<MODE_F64>(key, t, &mut on_node, &mut item)
            }
            RandomVariant::Precomputed => {
                if !self.has_precomputed() {
                    return;
                }
                self.walk::<MODE_PRE>(key, t, &mut on_node, &mut item)
            }
        };
    }

    /// Iterative traversal. At an inner node the two children's `(m, hi)` are drawn (the same
    /// numbers whatever is culled), then each child's box — stored in the parent — is tested with
    /// its own scale, and only surviving children are entered. Returns the number of boxes
    /// tested. `item(slot, ξ_y)` is called for every vertex of an entered leaf.
    #[inline(always)]
    fn walk<const MODE: u8>(
        &self,
        key: u64,
        filter: &impl Filter,
        mut on_node: impl FnMut(std::ops::Range<u32>, f32),
        mut item: impl FnMut(u32, f32),
    ) -> u64 {
        let total = self.verts.len() as u32;
        let kh = KeyHash::new(key);
        let (m0, hi0) = match MODE {
            MODE_SEMI => {
                let h = hash_u64(&[key, ROOT_ID]);
                let inv = 1.0 / total as f32;
                (u32_to_unit_f32((h >> 32) as u32) * inv, inv)
            }
            MODE_F32 => {
                let h = hash_u64(&[key, ROOT_ID]);
                (min_iid_f32(u32_to_unit_f32((h >> 32) as u32), total), 0.0)
            }
            MODE_F64 => {
                let xi = u64_to_unit_f64(hash_u64(&[key, ROOT_ID, 1]));
                (min_iid_f64(xi, total as f64) as f32, 0.0)
            }
            _ => (self.root_min, 0.0),
        };
        let s0 = filter.scale(m0);
        on_node(0..total, m0);
        if !filter.enter(&self.root_lo, &self.root_hi, s0) {
            return 1;
        }
        let mut visited = 1u64;
        let empty = Entry {
            node: 0,
            count: 0,
            first: 0,
            m: 0.0,
            hi: 0.0,
            s: 0.0,
        };
        let mut stack = [empty; STACK_SIZE];
        let mut sp = 0usize;
        let mut cur = Entry {
            node: self.root,
            count: total,
            first: 0,
            m: m0,
            hi: hi0,
            s: s0,
        };
        loop {
            if cur.node & LEAF_BIT != 0 {
                self.leaf::<MODE>(kh, cur, &mut item);
            } else if sp > 0 && sp <= PAIR_MAX_SP && stack[sp - 1].node & LEAF_BIT == 0 {
                // Two independent inner nodes at once: the current one and the next pending one
                // (expanded in place, so the leaves are still reached in the same depth-first
                // order and `on_accept` sees the same sequence). Their dependent chains overlap.
                let next = stack[sp - 1];
                let ([ca, cb], [ea, eb]) =
                    self.expand::<MODE>(kh, filter, &cur, &mut on_node, &mut visited);
                let ([na, nb], [fa, fb]) =
                    self.expand::<MODE>(kh, filter, &next, &mut on_node, &mut visited);
                sp -= 1;
                stack[sp] = nb;
                sp += fb as usize;
                stack[sp] = na;
                sp += fa as usize;
                if eb {
                    stack[sp] = cb;
                    sp += 1;
                }
                if ea {
                    cur = ca;
                    continue;
                }
            } else {
                let ([a, b], [enter_a, enter_b]) =
                    self.expand::<MODE>(kh, filter, &cur, &mut on_node, &mut visited);
                // (A branch-free variant — write both entries, advance `sp` by the test results
                // — measured no better.)
                if enter_b {
                    stack[sp] = b;
                    sp += 1;
                }
                if enter_a {
                    cur = a;
                    continue;
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            cur = stack[sp];
        }
        visited
    }

    /// One inner node: draws both children's `(m, hi)` (the same numbers whatever is culled),
    /// reports them to `on_node`, tests both child boxes (stored in the node) and returns the
    /// children's entries and whether each is entered.
    #[inline(always)]
    fn expand<const MODE: u8>(
        &self,
        kh: KeyHash,
        filter: &impl Filter,
        cur: &Entry,
        on_node: &mut impl FnMut(std::ops::Range<u32>, f32),
        visited: &mut u64,
    ) -> ([Entry; 2], [bool; 2]) {
        let inner = &self.inners[cur.node as usize];
        // Start fetching both children now, ≈ 100 cycles of hashing and box tests before
        // either is needed (profiling showed the node load as the hottest instruction at
        // 1e6 vertices); a culled child's prefetch only costs bandwidth.
        self.prefetch_child(inner.child[0]);
        self.prefetch_child(inner.child[1]);
        let n0 = inner.left_count;
        let n1 = cur.count - n0;
        let (a, b) = if MODE == MODE_PRE {
            let mins = self.child_min[cur.node as usize];
            (
                (mins[0], 0.0, filter.scale(mins[0])),
                (mins[1], 0.0, filter.scale(mins[1])),
            )
        } else {
            let h = kh.node(cur.node as u64);
            let inherit0 = choose(h as u32, n0, cur.count);
            let n_o = if inherit0 { n1 } else { n0 };
            let (mo, hio) = other_child::<MODE>(cur.m, cur.hi, h, n_o);
            let other = (mo, hio, filter.scale(mo));
            let same = (cur.m, cur.hi, cur.s);
            if inherit0 {
                (same, other)
            } else {
                (other, same)
            }
        };
        *visited += 2;
        on_node(cur.first..cur.first + n0, a.0);
        on_node(cur.first + n0..cur.first + cur.count, b.0);
        let enter = filter.enter_pair(&inner.lo, &inner.hi, [a.2, b.2]);
        (
            [
                Entry {
                    node: inner.child[0],
                    count: n0,
                    first: cur.first,
                    m: a.0,
                    hi: a.1,
                    s: a.2,
                },
                Entry {
                    node: inner.child[1],
                    count: n1,
                    first: cur.first + n0,
                    m: b.0,
                    hi: b.1,
                    s: b.2,
                },
            ],
            enter,
        )
    }

    /// Cache hint for a child reference: the inner node's line, or a leaf's first vertex.
    #[inline(always)]
    fn prefetch_child(&self, node: u32) {
        if node & LEAF_BIT == 0 {
            // (Also prefetching the child's own first child, one more level ahead, measured no
            // gain.)
            if let Some(n) = self.inners.get(node as usize) {
                prefetch(n);
            }
        } else if let Some(v) = self.verts.get((node & !LEAF_BIT) as usize) {
            prefetch(v);
        }
    }

    /// Vertices of an entered leaf: split off one item at a time (§b.5), then call `item`.
    #[inline(always)]
    fn leaf<const MODE: u8>(&self, kh: KeyHash, cur: Entry, item: &mut impl FnMut(u32, f32)) {
        let first = cur.node & !LEAF_BIT;
        let count = cur.count;
        if MODE == MODE_PRE {
            for s in first..first + count {
                item(s, self.xi[s as usize]);
            }
            return;
        }
        let (mut m, mut hi) = (cur.m, cur.hi);
        for j in 0..count - 1 {
            let n_rem = count - j;
            let h = kh.node(leaf_item_id(first, j));
            if choose(h as u32, 1, n_rem) {
                // Item j inherits (m, hi); the remaining n_rem − 1 items get a new minimum.
                item(first + j, m);
                let (mo, hio) = other_child::<MODE>(m, hi, h, n_rem - 1);
                m = mo;
                hi = hio;
            } else {
                let (mo, _) = other_child::<MODE>(m, hi, h, 1);
                item(first + j, mo);
            }
        }
        item(first + count - 1, m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hoisted_hash_equals_hash_u64() {
        for key in [0u64, 1, 42, u64::MAX, 0x1234_5678_9abc_def0] {
            let kh = KeyHash::new(key);
            for id in [0u64, 1, 7, 1 << 40, u64::MAX, leaf_item_id(5, 3)] {
                let h = kh.node(id);
                assert_eq!(h, hash_u64(&[key, id]));
                assert_eq!(KeyHash::extend1(h), hash_u64(&[key, id, 1]));
            }
        }
    }

    #[test]
    fn pair_test_equals_single_test() {
        use bslc_math::Pcg32;
        let mut rng = Pcg32::new(3, 4);
        for k in 0..20_000 {
            let n = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, 1.0).normalize();
            let v = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, 0.3).normalize();
            let alpha = [1e-4f32, 1e-2, 0.3, 1.0][k % 4];
            let Some(lobe) = EyeLobe::new(Vec3::ZERO, n, v, alpha, 1.0) else {
                continue;
            };
            let t = NodeTest::new(lobe.spheroid(), 0.5);
            let mut lo = [[0.0f32; 3]; 2];
            let mut hi = [[0.0f32; 3]; 2];
            for b in 0..2 {
                for j in 0..3 {
                    let c = rng.next_f32() * 8.0 - 4.0;
                    let h = rng.next_f32() * 2.0;
                    lo[b][j] = c - h;
                    hi[b][j] = c + h;
                }
            }
            let m = [
                rng.next_f32(),
                if k % 10 == 0 { 0.0 } else { rng.next_f32() },
            ];
            let s = [t.scale(m[0]), t.scale(m[1])];
            let pair = t.intersects_pair(&lo, &hi, s);
            for b in 0..2 {
                let single =
                    t.intersects_scaled(Vec3::from_array(lo[b]), Vec3::from_array(hi[b]), s[b]);
                assert_eq!(pair[b], single);
            }
        }
    }

    /// The AVX2 build of the default traversal and the baseline build visit the same boxes and
    /// accept the same vertices, with the same P, in the same order (it is the same code; this
    /// guards against a divergence creeping into one of the two paths, e.g. a feature-dependent
    /// `mul_add`).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_walk_matches_baseline_walk() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = bslc_math::Pcg32::new(5, 9);
        // Points on a plane and in a cloud above it; lobes of three roughnesses aimed down at it.
        let pts: Vec<Vec3> = (0..20_000)
            .map(|i| {
                let (x, y) = (rng.next_f32() * 4.0 - 2.0, rng.next_f32() * 4.0 - 2.0);
                let h = if i % 3 == 0 {
                    rng.next_f32() * 2.0
                } else {
                    0.0
                };
                Vec3::new(x, h, y)
            })
            .collect();
        let bvh = CullBvh::build(&pts, None).expect("build");
        let mut queries = 0;
        let mut accepted_total = 0;
        for q in 0..300u64 {
            let alpha = [1e-2, 1e-3, 1e-4][q as usize % 3];
            let z = Vec3::new(
                rng.next_f32() - 0.5,
                1.0 + rng.next_f32(),
                rng.next_f32() - 0.5,
            );
            let n = Vec3::new(rng.next_f32() - 0.5, -1.0, rng.next_f32() - 0.5).normalize();
            let v =
                (n + Vec3::new(rng.next_f32() - 0.5, 0.0, rng.next_f32() - 0.5) * 0.8).normalize();
            let Some(lobe) = EyeLobe::new(z, n, v, alpha, 1.0) else {
                continue;
            };
            queries += 1;
            let test = NodeTest::new(lobe.spheroid(), 0.05);
            let run = |avx: bool| {
                let mut out = Vec::new();
                let mut item = |slot: u32, xi: f32| {
                    let y = Vec3::from_array(bvh.verts[slot as usize].pos);
                    if test.point_may_accept(y, xi) {
                        let p = accept_prob(&lobe, y, 0.05);
                        if xi < p {
                            out.push((slot, p.to_bits()));
                        }
                    }
                };
                let key = hash_u64(&[3, q]);
                let visited = if avx {
                    // SAFETY: AVX2 was detected at the start of the test.
                    unsafe { bvh.walk_semi_avx2(key, &test, &mut item) }
                } else {
                    bvh.walk::<MODE_SEMI>(key, &test, |_, _| {}, &mut item)
                };
                (visited, out)
            };
            let (a, b) = (run(true), run(false));
            assert_eq!(a, b, "query {q}");
            accepted_total += a.1.len();
        }
        assert!(
            queries > 200 && accepted_total > 100,
            "{queries} queries, {accepted_total} accepted"
        );
    }
}
