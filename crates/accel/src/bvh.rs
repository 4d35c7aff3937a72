//! The geometry BVH used for rendering: an 8-wide BVH collapsed from the binary SAH tree (the
//! largest inner child is opened until a node has 8 children), with structure-of-arrays child
//! bounds (256-byte nodes, siblings stored contiguously) and leaves of SoA packets of 4
//! triangles, plus analytic spheres.
//!
//! Build: the binary SAH tree allows leaves of up to 8 triangles (2 packets), but such leaves are
//! split further into "soft" leaves ([`crate::BinaryNode::is_soft_leaf`]); the collapse opens soft
//! leaves like inner nodes while a node has free child slots (tighter boxes at no extra node
//! fetch, much as Embree fills its wide nodes) and keeps them whole otherwise.
//!
//! Traversal (one ray, 8 boxes at a time):
//! - Box test: slab test with per-ray near/far plane selection by direction sign. The far-plane
//!   reciprocal is scaled by `1 + 2 gamma(3)` (Ize, "Robust BVH Ray Traversal", JCGT 2013), so
//!   rounding can never cull a box the ray really touches, which keeps the watertight triangle test
//!   watertight through the tree (flat boxes of axis-aligned triangles included; the test
//!   `closed_meshes_are_watertight_at_edges_and_vertices` fails without the scale). Zero direction
//!   components are replaced by a tiny value so no NaN appears (`0 * inf`). No FMA: it would break
//!   that error bound for origins far from zero.
//! - The 8 lanes run as one AVX register when `is_x86_feature_detected!("avx")` held at build time
//!   (stored in the struct), otherwise as two SSE2 halves (x86_64 baseline) or two `[f32; 4]`
//!   halves (other targets). Both paths give identical results (tested).
//! - Closest hit visits hit children nearest-first (sorted entry distances), prefetches them, and
//!   skips popped nodes whose entry distance is beyond the current closest hit. Any hit visits the
//!   nearest child first and exits at the first hit.
//! - Triangle packets (4-wide SSE; with AVX, two packets of a leaf as one 8-lane kernel) run the
//!   watertight test of [`crate::prim::intersect_triangle`] with exactly the same operations in
//!   each lane, so results are bit-identical to the scalar routine; lane hits are taken in the
//!   same order on both paths (ties go to the first lane), so AVX and portable results agree. Lanes where an edge function is exactly 0 (ray
//!   through an edge or vertex) are redone by the scalar routine, which resolves them in `f64`.
//!   Unused lanes hold NaN vertices, which never hit (and fail the early-out sign test).
//!
//! Width 8 was chosen by measurement: the first 4-wide SSE version reached 0.4-0.7x of Embree's
//! throughput in the same runs, the 8-wide one (with the AVX box test) 0.6-0.9x before further
//! tuning, 0.7-1.0x with soft leaves and packet pairs (see `crates/bench`; the shared machine
//! makes absolute numbers noisy).
//!
//! Primitive ids: `0..num_triangles` are triangle indices (into the input slice), and
//! `num_triangles + i` is sphere `i`. Triangles with out-of-range indices, non-finite vertices or
//! zero area, and spheres with non-finite data or radius <= 0 are left out and never hit.

use crate::build::{build_binary_soft, BinaryBvh, BuildConfig};
use crate::geom::{Aabb, Hit, Ray};
use crate::prim::{intersect_sphere, intersect_triangle, Sphere, TriRay};
use crate::simd::{prefetch, F4};
use glam::Vec3;

/// The body of a public query: `miss` for an empty tree or a non-finite ray, else the AVX
/// variant for the tree's (pairs, prefetch) settings when the CPU has AVX, else the SSE one.
macro_rules! query_isa {
    ($self:ident, $ray:ident, $miss:expr, $avx:ident, $sse:ident) => {{
        if $self.nodes.is_empty() || !($ray.o.is_finite() && $ray.d.is_finite()) {
            return $miss;
        }
        #[cfg(target_arch = "x86_64")]
        if $self.avx {
            // SAFETY: `avx` is set only when `is_x86_feature_detected!("avx")` held at build time.
            return unsafe {
                match ($self.pairs, $self.prefetch) {
                    (true, true) => $self.$avx::<true, true>($ray),
                    (true, false) => $self.$avx::<true, false>($ray),
                    (false, true) => $self.$avx::<false, true>($ray),
                    (false, false) => $self.$avx::<false, false>($ray),
                }
            };
        }
        $self.$sse($ray)
    }};
}

/// The start of both traversal loops at the inner node `$cur`: tests its 8 child boxes (`$test`,
/// entry distances converted by `$arr`) and descends straight into a lone hit child (a `continue`
/// of the enclosing loop, the common case that needs no ordering). Evaluates to Some((node, entry
/// distances, first hit child, bits of the other hit children)) when two or more are hit, None
/// when none is.
macro_rules! hit_children {
    ($self:ident, $cur:ident, $vr:ident, $tmax:expr, $test:expr, $arr:expr) => {{
        let node = &$self.nodes[$cur as usize];
        let (tn, mut bits) = ($test)(node, &$vr, $tmax);
        if bits == 0 {
            None
        } else {
            let first = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            if bits == 0 {
                $cur = node.child[first];
                continue;
            }
            Some((node, ($arr)(tn), first, bits))
        }
    }};
}

/// Closest-hit traversal loop, shared by the SIMD paths: `$mk` builds the vector ray constants,
/// `$test` is the 8-child box test, `$arr` converts entry distances to an array.
macro_rules! closest_loop {
    ($self:ident, $ray:ident, $mk:expr, $test:expr, $arr:expr, $avx:expr, $pf:expr) => {{
        let vr = ($mk)(&BoxRay::new($ray));
        let tr = TriRay::new($ray.d);
        let pr = PacketRay::new($ray, &tr);
        let mut tmax = $ray.tmax;
        let mut best: Option<Hit> = None;
        let mut stack = Stack::new((0u32, 0f32));
        let mut cur = 0u32;
        'outer: loop {
            if cur & LEAF == 0 {
                if let Some((node, ta, first, mut bits)) =
                    hit_children!($self, cur, vr, tmax, $test, $arr)
                {
                    // Two or more children: order by entry distance, push the farther ones.
                    let mut c = [(0u32, 0f32); W];
                    c[0] = (node.child[first], ta[first]);
                    $self.prefetch_ref::<{ $pf }>(c[0].0);
                    let mut n = 1;
                    while bits != 0 {
                        let i = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        let e = (node.child[i], ta[i]);
                        $self.prefetch_ref::<{ $pf }>(e.0);
                        // Insertion into descending order (nearest last).
                        let mut j = n;
                        while j > 0 && c[j - 1].1 < e.1 {
                            c[j] = c[j - 1];
                            j -= 1;
                        }
                        c[j] = e;
                        n += 1;
                    }
                    for &e in &c[..n - 1] {
                        stack.push(e);
                    }
                    cur = c[n - 1].0;
                    continue;
                }
            } else {
                $self.leaf_closest::<{ $avx }>(cur, $ray, &tr, &pr, &mut tmax, &mut best);
            }
            loop {
                match stack.pop() {
                    None => break 'outer,
                    Some((c, d)) => {
                        if d < tmax {
                            cur = c;
                            continue 'outer;
                        }
                    }
                }
            }
        }
        best
    }};
}

/// Any-hit traversal loop: exit at the first hit; the nearest hit child is visited first (it is
/// the most likely occluder), the others are pushed unsorted.
macro_rules! any_loop {
    ($self:ident, $ray:ident, $mk:expr, $test:expr, $arr:expr, $avx:expr, $pf:expr) => {{
        let vr = ($mk)(&BoxRay::new($ray));
        let tr = TriRay::new($ray.d);
        let pr = PacketRay::new($ray, &tr);
        let tmax = $ray.tmax;
        let mut stack = Stack::new(0u32);
        let mut cur = 0u32;
        loop {
            if cur & LEAF == 0 {
                if let Some((node, ta, first, mut bits)) =
                    hit_children!($self, cur, vr, tmax, $test, $arr)
                {
                    $self.prefetch_ref::<{ $pf }>(node.child[first]);
                    let mut best = first;
                    while bits != 0 {
                        let i = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        $self.prefetch_ref::<{ $pf }>(node.child[i]);
                        if ta[i] < ta[best] {
                            stack.push(node.child[best]);
                            best = i;
                        } else {
                            stack.push(node.child[i]);
                        }
                    }
                    cur = node.child[best];
                    continue;
                }
            } else if $self.leaf_any::<{ $avx }>(cur, $ray, &tr, &pr) {
                return true;
            }
            match stack.pop() {
                None => return false,
                Some(c) => cur = c,
            }
        }
    }};
}

const LEAF: u32 = 1 << 31;
/// Leaf references: `LEAF | n << 28 | start` is a triangle-only leaf of `n` (1..=7) packets
/// starting at packet `start` (no extra indirection); `LEAF | index` (n = 0) refers to the leaf
/// table (leaves with spheres or many packets).
const LEAF_N_SHIFT: u32 = 28;
const LEAF_INDEX: u32 = (1 << LEAF_N_SHIFT) - 1;
/// Empty child slot: refers to the reserved empty leaf 0, so even a spurious box hit is harmless.
const EMPTY: u32 = LEAF;
/// Inline traversal stack entries (small: zeroing it is part of the per-ray cost); deeper stacks
/// spill to the heap (rare: needs many multi-child hits along one path).
const STACK: usize = 24;
/// Branching factor.
const W: usize = 8;

/// 8-wide node: SoA bounds rows `[min x, min y, min z, max x, max y, max z]` of 8 lanes each and 8
/// child references (inner node index, `LEAF | leaf index`; empty slots are `EMPTY` with inverted
/// bounds). 256 bytes, 64-byte aligned, so every row is 32-byte aligned.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node8 {
    b: [[f32; W]; 6],
    child: [u32; W],
}

/// LIFO stack with an inline part and a heap spill (allocated only on overflow).
struct Stack<T: Copy> {
    a: [T; STACK],
    n: usize,
    spill: Vec<T>,
}

impl<T: Copy> Stack<T> {
    #[inline(always)]
    fn new(z: T) -> Self {
        Stack {
            a: [z; STACK],
            n: 0,
            spill: Vec::new(),
        }
    }
    #[inline(always)]
    fn push(&mut self, x: T) {
        if self.n < STACK {
            self.a[self.n] = x;
            self.n += 1;
        } else {
            self.spill.push(x);
        }
    }
    #[inline(always)]
    fn pop(&mut self) -> Option<T> {
        if !self.spill.is_empty() {
            return self.spill.pop();
        }
        if self.n == 0 {
            return None;
        }
        self.n -= 1;
        Some(self.a[self.n])
    }
}

/// Four triangles, SoA: `p[vertex][axis]`, and their primitive ids.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct TriPacket {
    p: [[F4; 3]; 3],
    id: [u32; 4],
}

#[derive(Clone, Copy, Debug)]
struct Leaf {
    tri_start: u32,
    tri_count: u32,
    sph_start: u32,
    sph_count: u32,
}

impl Leaf {
    /// The leaf's triangle packets, as indices into `GeometryBvh::packets`.
    #[inline(always)]
    fn packets(self) -> std::ops::Range<usize> {
        let s = self.tri_start as usize;
        s..s + self.tri_count as usize
    }
    /// The leaf's spheres, as indices into `GeometryBvh::spheres`.
    #[inline(always)]
    fn spheres(self) -> std::ops::Range<usize> {
        let s = self.sph_start as usize;
        s..s + self.sph_count as usize
    }
}

/// 8-wide BVH over triangles and spheres. `Send + Sync`; queries take `&self`.
#[derive(Clone, Debug)]
pub struct GeometryBvh {
    nodes: Vec<Node8>,
    leaves: Vec<Leaf>,
    packets: Vec<TriPacket>,
    spheres: Vec<Sphere>,
    sphere_ids: Vec<u32>,
    num_triangles: u32,
    bounds: Aabb,
    /// AVX was detected at build time: use the 8-lane AVX box test.
    avx: bool,
    /// With AVX: test pairs of leaf packets as one 8-lane kernel (see [`GeometryBvh::set_packet_pairs`]).
    pairs: bool,
    /// With AVX: prefetch the children to be visited (see [`GeometryBvh::set_prefetch`]).
    prefetch: bool,
}

/// Per-ray constants of the box test (scalar; splatted by each SIMD path).
struct BoxRay {
    o: [f32; 3],
    rd_near: [f32; 3],
    rd_far: [f32; 3],
    near: [usize; 3],
    far: [usize; 3],
}

impl BoxRay {
    #[inline(always)]
    fn new(ray: &Ray) -> BoxRay {
        // 1 + 2 gamma(3) with gamma(n) = n u / (1 - n u), u = 2^-24.
        const SCALE: f32 =
            1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);
        let mut b = BoxRay {
            o: [0.0; 3],
            rd_near: [0.0; 3],
            rd_far: [0.0; 3],
            near: [0; 3],
            far: [0; 3],
        };
        for a in 0..3 {
            let d = ray.d[a];
            let d = if d.abs() < 1e-30 {
                1e-30f32.copysign(d)
            } else {
                d
            };
            let r = 1.0 / d;
            b.o[a] = ray.o[a];
            b.rd_near[a] = r;
            b.rd_far[a] = r * SCALE;
            if r >= 0.0 {
                b.near[a] = a;
                b.far[a] = a + 3;
            } else {
                b.near[a] = a + 3;
                b.far[a] = a;
            }
        }
        b
    }
}

/// The box-test constants of a [`BoxRay`] splatted into the vectors `V` of one box test (the
/// 4-lane halves of the portable test, the 8 lanes of the AVX one).
struct VecRay<V> {
    o: [V; 3],
    rn: [V; 3],
    rf: [V; 3],
    near: [usize; 3],
    far: [usize; 3],
}

impl<V> VecRay<V> {
    #[inline(always)]
    fn new(b: &BoxRay, splat: impl Fn(f32) -> V) -> VecRay<V> {
        VecRay {
            o: b.o.map(&splat),
            rn: b.rd_near.map(&splat),
            rf: b.rd_far.map(&splat),
            near: b.near,
            far: b.far,
        }
    }
}

/// Portable box test: the 8 lanes as two 4-lane halves (SSE on x86_64).
type SseRay = VecRay<F4>;

#[inline(always)]
fn sse_ray(b: &BoxRay) -> SseRay {
    VecRay::new(b, F4::splat)
}

#[inline(always)]
fn half(row: &[f32; W], h: usize) -> F4 {
    F4::new([row[4 * h], row[4 * h + 1], row[4 * h + 2], row[4 * h + 3]])
}

/// Entry distances and hit mask of the 8 children for the interval `(0, tmax)`.
#[inline(always)]
fn sse_test(n: &Node8, r: &SseRay, tmax: f32) -> ([F4; 2], u32) {
    let mut tn = [F4::splat(0.0); 2];
    let mut bits = 0;
    for (h, tnh) in tn.iter_mut().enumerate() {
        let tnx = half(&n.b[r.near[0]], h).sub(r.o[0]).mul(r.rn[0]);
        let tny = half(&n.b[r.near[1]], h).sub(r.o[1]).mul(r.rn[1]);
        let tnz = half(&n.b[r.near[2]], h).sub(r.o[2]).mul(r.rn[2]);
        let tfx = half(&n.b[r.far[0]], h).sub(r.o[0]).mul(r.rf[0]);
        let tfy = half(&n.b[r.far[1]], h).sub(r.o[1]).mul(r.rf[1]);
        let tfz = half(&n.b[r.far[2]], h).sub(r.o[2]).mul(r.rf[2]);
        let a = tnx.max(tny).max(tnz.max(F4::splat(0.0)));
        let f = tfx.min(tfy).min(tfz.min(F4::splat(tmax)));
        *tnh = a;
        bits |= a.le(f).bits() << (4 * h);
    }
    (tn, bits)
}

#[inline(always)]
fn sse_arr(v: [F4; 2]) -> [f32; W] {
    let (a, b) = (v[0].to_array(), v[1].to_array());
    [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
}

/// The same box test with 8-lane AVX registers. These helpers carry no `#[target_feature]`
/// themselves (so that they can be force-inlined); they are `unsafe` and only called from
/// functions compiled with AVX enabled, after runtime detection.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{BoxRay, Node8, PacketRay, TriPacket, VecRay, W};
    use std::arch::x86_64::*;

    pub(super) type AvxRay = VecRay<__m256>;

    /// # Safety
    /// The CPU must support AVX.
    #[inline(always)]
    pub(super) unsafe fn ray(b: &BoxRay) -> AvxRay {
        // SAFETY: AVX is available (caller contract); a register-only intrinsic.
        VecRay::new(b, |x| unsafe { _mm256_set1_ps(x) })
    }

    /// # Safety
    /// The CPU must support AVX.
    #[inline(always)]
    unsafe fn row(n: &Node8, k: usize) -> __m256 {
        let r: &[f32; W] = &n.b[k];
        // SAFETY: `Node8` is 64-byte aligned and its rows are 32 bytes each, so `r` is a valid,
        // 32-byte aligned block of 8 f32; AVX is available (caller contract).
        unsafe { _mm256_load_ps(r.as_ptr()) }
    }

    /// Entry distances and hit mask of the 8 children for the interval `(0, tmax)`.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[inline(always)]
    pub(super) unsafe fn test(n: &Node8, r: &AvxRay, tmax: f32) -> (__m256, u32) {
        // SAFETY: AVX is available (caller contract); loads go through `row`.
        unsafe {
            let tnx = _mm256_mul_ps(_mm256_sub_ps(row(n, r.near[0]), r.o[0]), r.rn[0]);
            let tny = _mm256_mul_ps(_mm256_sub_ps(row(n, r.near[1]), r.o[1]), r.rn[1]);
            let tnz = _mm256_mul_ps(_mm256_sub_ps(row(n, r.near[2]), r.o[2]), r.rn[2]);
            let tfx = _mm256_mul_ps(_mm256_sub_ps(row(n, r.far[0]), r.o[0]), r.rf[0]);
            let tfy = _mm256_mul_ps(_mm256_sub_ps(row(n, r.far[1]), r.o[1]), r.rf[1]);
            let tfz = _mm256_mul_ps(_mm256_sub_ps(row(n, r.far[2]), r.o[2]), r.rf[2]);
            let tn = _mm256_max_ps(
                _mm256_max_ps(tnx, tny),
                _mm256_max_ps(tnz, _mm256_setzero_ps()),
            );
            let tf = _mm256_min_ps(
                _mm256_min_ps(tfx, tfy),
                _mm256_min_ps(tfz, _mm256_set1_ps(tmax)),
            );
            let m = _mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf);
            (tn, _mm256_movemask_ps(m) as u32)
        }
    }

    /// Lane results of [`pair_test`] (lanes 0-3: first packet, 4-7: second).
    pub(super) struct PairHits {
        pub mask: u32,
        pub redo: u32,
        pub t: [f32; 8],
        pub v: [f32; 8],
        pub w: [f32; 8],
        pub det: [f32; 8],
    }

    /// The watertight packet test of [`super::packet_test`] on two packets at once, with exactly
    /// the same operations per lane (so the same bits).
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[inline(always)]
    pub(super) unsafe fn pair_test(
        p0: &TriPacket,
        p1: &TriPacket,
        pr: &PacketRay,
        tmax: f32,
    ) -> PairHits {
        // SAFETY: AVX is available (caller contract); register-only intrinsics and stores into
        // local arrays of 8 f32.
        unsafe {
            // Macros, not closures: closures would not inherit the caller's AVX feature and
            // would be compiled as real calls.
            let [kx, ky, kz] = pr.k;
            macro_rules! sp {
                ($f:expr) => {
                    _mm256_set_m128($f.0, $f.0)
                };
            }
            let (o0, o1, o2) = (sp!(pr.o[0]), sp!(pr.o[1]), sp!(pr.o[2]));
            let (s0, s1, s2) = (sp!(pr.s[0]), sp!(pr.s[1]), sp!(pr.s[2]));
            macro_rules! vtx {
                ($i:expr) => {{
                    let ax = _mm256_sub_ps(_mm256_set_m128(p1.p[$i][kx].0, p0.p[$i][kx].0), o0);
                    let ay = _mm256_sub_ps(_mm256_set_m128(p1.p[$i][ky].0, p0.p[$i][ky].0), o1);
                    let az = _mm256_sub_ps(_mm256_set_m128(p1.p[$i][kz].0, p0.p[$i][kz].0), o2);
                    (
                        _mm256_sub_ps(ax, _mm256_mul_ps(s0, az)),
                        _mm256_sub_ps(ay, _mm256_mul_ps(s1, az)),
                        az,
                    )
                }};
            }
            let (ax, ay, az) = vtx!(0);
            let (bx, by, bz) = vtx!(1);
            let (cx, cy, cz) = vtx!(2);
            let u = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
            let v = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
            let w = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
            let z = _mm256_setzero_ps();
            macro_rules! cmp {
                ($op:ident, $a:expr) => {
                    _mm256_cmp_ps::<$op>($a, z)
                };
            }
            let redo = _mm256_movemask_ps(_mm256_or_ps(
                _mm256_or_ps(cmp!(_CMP_EQ_OQ, u), cmp!(_CMP_EQ_OQ, v)),
                cmp!(_CMP_EQ_OQ, w),
            )) as u32;
            let nonneg = _mm256_and_ps(
                _mm256_and_ps(cmp!(_CMP_GE_OQ, u), cmp!(_CMP_GE_OQ, v)),
                cmp!(_CMP_GE_OQ, w),
            );
            let nonpos = _mm256_and_ps(
                _mm256_and_ps(cmp!(_CMP_LE_OQ, u), cmp!(_CMP_LE_OQ, v)),
                cmp!(_CMP_LE_OQ, w),
            );
            let ok = _mm256_movemask_ps(_mm256_or_ps(nonneg, nonpos)) as u32 & !redo;
            let mut h = PairHits {
                mask: 0,
                redo,
                t: [0.0; 8],
                v: [0.0; 8],
                w: [0.0; 8],
                det: [0.0; 8],
            };
            if ok | redo == 0 {
                return h;
            }
            let (az, bz, cz) = (
                _mm256_mul_ps(s2, az),
                _mm256_mul_ps(s2, bz),
                _mm256_mul_ps(s2, cz),
            );
            let det = _mm256_add_ps(_mm256_add_ps(u, v), w);
            let tt = _mm256_add_ps(
                _mm256_add_ps(_mm256_mul_ps(u, az), _mm256_mul_ps(v, bz)),
                _mm256_mul_ps(w, cz),
            );
            let t = _mm256_div_ps(tt, det);
            let good = _mm256_and_ps(
                _mm256_cmp_ps::<_CMP_GT_OQ>(t, z),
                _mm256_cmp_ps::<_CMP_LT_OQ>(t, _mm256_set1_ps(tmax)),
            );
            let good = _mm256_andnot_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(det, z), good);
            h.mask = _mm256_movemask_ps(good) as u32 & ok;
            if h.mask | redo != 0 {
                _mm256_storeu_ps(h.t.as_mut_ptr(), t);
                _mm256_storeu_ps(h.v.as_mut_ptr(), v);
                _mm256_storeu_ps(h.w.as_mut_ptr(), w);
                _mm256_storeu_ps(h.det.as_mut_ptr(), det);
            }
            h
        }
    }

    /// # Safety
    /// The CPU must support AVX.
    #[inline(always)]
    pub(super) unsafe fn arr(v: __m256) -> [f32; W] {
        let mut a = [0f32; W];
        // SAFETY: `a` is a local array of 8 f32 (unaligned store); AVX is available.
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) };
        a
    }
}

/// Per-ray constants of the packet triangle test.
struct PacketRay {
    k: [usize; 3],
    o: [F4; 3],
    s: [F4; 3],
}

impl PacketRay {
    #[inline(always)]
    fn new(ray: &Ray, tr: &TriRay) -> PacketRay {
        PacketRay {
            k: tr.k,
            o: [
                F4::splat(ray.o[tr.k[0]]),
                F4::splat(ray.o[tr.k[1]]),
                F4::splat(ray.o[tr.k[2]]),
            ],
            s: [F4::splat(tr.s[0]), F4::splat(tr.s[1]), F4::splat(tr.s[2])],
        }
    }
}

/// Lane results of the packet test.
struct PacketHits {
    /// Lanes with a valid hit in `(0, tmax)`.
    mask: u32,
    /// Lanes with an edge function exactly 0: must be redone by the scalar routine.
    redo: u32,
    t: F4,
    v: F4,
    w: F4,
    det: F4,
}

/// Watertight test of 4 triangles; the same operations as [`intersect_triangle`], lane-wise.
#[inline(always)]
fn packet_test(pk: &TriPacket, pr: &PacketRay, tmax: f32) -> PacketHits {
    let [kx, ky, kz] = pr.k;
    let zero = F4::splat(0.0);
    let vtx = |i: usize| {
        let ax = pk.p[i][kx].sub(pr.o[0]);
        let ay = pk.p[i][ky].sub(pr.o[1]);
        let az = pk.p[i][kz].sub(pr.o[2]);
        (ax.sub(pr.s[0].mul(az)), ay.sub(pr.s[1].mul(az)), az)
    };
    let (ax, ay, az) = vtx(0);
    let (bx, by, bz) = vtx(1);
    let (cx, cy, cz) = vtx(2);
    let u = cx.mul(by).sub(cy.mul(bx));
    let v = ax.mul(cy).sub(ay.mul(cx));
    let w = bx.mul(ay).sub(by.mul(ax));
    let redo = u.eq(zero).or(v.eq(zero)).or(w.eq(zero)).bits();
    // "All >= 0 or all <= 0": the complement of the scalar mixed-sign test for numbers, and false
    // for the NaN padding lanes, so partially filled packets can exit early too.
    let nonneg = u.ge(zero).and(v.ge(zero)).and(w.ge(zero));
    let nonpos = u.le(zero).and(v.le(zero)).and(w.le(zero));
    let ok = nonneg.or(nonpos).bits() & !redo;
    if ok | redo == 0 {
        return PacketHits {
            mask: 0,
            redo: 0,
            t: zero,
            v: zero,
            w: zero,
            det: zero,
        };
    }
    let (az, bz, cz) = (pr.s[2].mul(az), pr.s[2].mul(bz), pr.s[2].mul(cz));
    let det = u.add(v).add(w);
    let tt = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
    let t = tt.div(det);
    let good = t.gt(zero).and(t.lt(F4::splat(tmax)));
    let good = det.eq(zero).andnot(good);
    PacketHits {
        mask: good.bits() & ok,
        redo,
        t,
        v,
        w,
        det,
    }
}

/// Takes the lane hits of `mask` in lane order: a lane replaces the current closest hit only when
/// strictly nearer (so ties keep the first lane), then records the winner.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn take_lanes(
    mut mask: u32,
    t: &[f32],
    v: &[f32],
    w: &[f32],
    det: &[f32],
    tmax: &mut f32,
    best: &mut Option<Hit>,
    id: impl Fn(usize) -> u32,
) {
    let mut bl = usize::MAX;
    while mask != 0 {
        let l = mask.trailing_zeros() as usize;
        mask &= mask - 1;
        if t[l] < *tmax {
            *tmax = t[l];
            bl = l;
        }
    }
    if bl != usize::MAX {
        *best = Some(Hit {
            t: t[bl],
            prim: id(bl),
            u: v[bl] / det[bl],
            v: w[bl] / det[bl],
        });
    }
}

/// Vertices of lane `l` of a packet (for the rare scalar redo).
#[inline(never)]
fn packet_lane(pk: &TriPacket, l: usize) -> [Vec3; 3] {
    let g = |i: usize| {
        Vec3::new(
            pk.p[i][0].to_array()[l],
            pk.p[i][1].to_array()[l],
            pk.p[i][2].to_array()[l],
        )
    };
    [g(0), g(1), g(2)]
}

fn detect_avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn tri_ok(positions: &[Vec3], t: &[u32; 3]) -> Option<[Vec3; 3]> {
    let g = |i: u32| positions.get(i as usize).copied().filter(|p| p.is_finite());
    let v = [g(t[0])?, g(t[1])?, g(t[2])?];
    let n = (v[1] - v[0]).cross(v[2] - v[0]);
    if n == Vec3::ZERO || !n.is_finite() {
        return None;
    }
    Some(v)
}

impl GeometryBvh {
    /// Bytes of the BVH's own arrays (nodes, leaves, triangle packets, spheres): what it keeps
    /// alive after the build, for memory estimates.
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.nodes.capacity() * size_of::<Node8>()
            + self.leaves.capacity() * size_of::<Leaf>()
            + self.packets.capacity() * size_of::<TriPacket>()
            + self.spheres.capacity() * size_of::<Sphere>()
            + self.sphere_ids.capacity() * size_of::<u32>()
    }

    /// Builds the BVH (parallel on the current rayon pool).
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]], spheres: &[Sphere]) -> GeometryBvh {
        Self::build_with(positions, triangles, spheres, &Self::default_config())
    }

    /// Builder settings used by [`GeometryBvh::build`] (leaves fill 4-triangle packets).
    pub fn default_config() -> BuildConfig {
        BuildConfig {
            bins: 16,
            max_leaf_size: 8,
            block_size: 4,
            traversal_cost: 1.0,
            parallel_threshold: 4096,
        }
    }

    /// [`GeometryBvh::build`] with explicit builder settings (for benchmarks and tuning).
    pub fn build_with(
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        spheres: &[Sphere],
        cfg: &BuildConfig,
    ) -> GeometryBvh {
        use rayon::prelude::*;
        let nt = triangles.len() as u32;
        // Item list: valid triangles then valid spheres, as primitive ids.
        let tri_items: Vec<(u32, Aabb)> = triangles
            .par_iter()
            .enumerate()
            .with_min_len(4096)
            .filter_map(|(i, t)| {
                let v = tri_ok(positions, t)?;
                Some((i as u32, Aabb::from_point(v[0]).grow(v[1]).grow(v[2])))
            })
            .collect();
        let sph_items = spheres.iter().enumerate().filter_map(|(i, s)| {
            let ok = s.center.is_finite() && s.radius > 0.0 && s.radius.is_finite();
            ok.then(|| {
                let r = Vec3::splat(s.radius);
                (nt + i as u32, Aabb::new(s.center - r, s.center + r))
            })
        });
        let items: Vec<(u32, Aabb)> = tri_items.into_iter().chain(sph_items).collect();
        let bounds: Vec<Aabb> = items.iter().map(|x| x.1).collect();
        let cents: Vec<Vec3> = bounds.iter().map(|b| b.centroid()).collect();
        // Leaves of more than one packet are split further (soft leaves) so that the collapse can
        // fill free child slots with them.
        let bin = build_binary_soft(&bounds, &cents, cfg, cfg.block_size);
        let mut g = GeometryBvh {
            nodes: Vec::with_capacity(bin.nodes.len() / 2 + 1),
            leaves: vec![Leaf {
                tri_start: 0,
                tri_count: 0,
                sph_start: 0,
                sph_count: 0,
            }],
            packets: Vec::with_capacity(items.len() / 3 + 1),
            spheres: Vec::new(),
            sphere_ids: Vec::new(),
            num_triangles: nt,
            bounds: bin.nodes.first().map_or(Aabb::EMPTY, |n| n.bounds),
            avx: detect_avx(),
            pairs: true,
            prefetch: true,
        };
        if bin.nodes.is_empty() {
            return g;
        }
        let ctx = Collapse {
            bin: &bin,
            items: &items,
            positions,
            triangles,
            spheres,
            nt,
        };
        if bin.nodes[0].is_leaf() {
            g.nodes.push(empty_node());
            let c = ctx.leaf(&mut g, 0);
            set_child(&mut g.nodes[0], 0, &bin.nodes[0].bounds, c);
        } else {
            g.nodes.push(empty_node());
            ctx.inner(&mut g, 0, 0);
        }
        g
    }

    /// Number of triangles given to `build` (the offset of sphere ids).
    pub fn num_triangles(&self) -> u32 {
        self.num_triangles
    }

    /// Bounds of all valid primitives (empty box for an empty scene).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Uses the portable (SSE2 / scalar-array) box test even where AVX is available; for tests and
    /// benchmarks of the fallback path.
    pub fn force_portable(&mut self) {
        self.avx = false;
    }

    /// With AVX, tests pairs of leaf triangle packets as one 8-lane kernel (default on); off
    /// runs them packet by packet. Results are identical either way; for benchmarks.
    pub fn set_packet_pairs(&mut self, on: bool) {
        self.pairs = on;
    }

    /// With AVX, prefetches the nodes / first packets of the children a node visit will
    /// traverse (default on); for benchmarks.
    pub fn set_prefetch(&mut self, on: bool) {
        self.prefetch = on;
    }

    /// True when queries use the AVX box test.
    pub fn uses_avx(&self) -> bool {
        self.avx
    }

    /// Number of 8-wide nodes (statistics).
    pub fn num_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Closest hit with `0 < t < ray.tmax`.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        query_isa!(self, ray, None, intersect_avx, intersect_sse)
    }

    fn intersect_sse(&self, ray: &Ray) -> Option<Hit> {
        closest_loop!(self, ray, sse_ray, sse_test, sse_arr, false, true)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn intersect_avx<const PAIRS: bool, const PF: bool>(&self, ray: &Ray) -> Option<Hit> {
        // SAFETY (all three): this function is compiled with AVX and only called after detection.
        let mk = |b: &BoxRay| unsafe { avx::ray(b) };
        let test = |n: &Node8, r: &avx::AvxRay, t: f32| unsafe { avx::test(n, r, t) };
        let arr = |v| unsafe { avx::arr(v) };
        closest_loop!(self, ray, mk, test, arr, PAIRS, PF)
    }

    /// True when any primitive is hit with `0 < t < ray.tmax`.
    pub fn occluded(&self, ray: &Ray) -> bool {
        query_isa!(self, ray, false, occluded_avx, occluded_sse)
    }

    fn occluded_sse(&self, ray: &Ray) -> bool {
        any_loop!(self, ray, sse_ray, sse_test, sse_arr, false, true)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn occluded_avx<const PAIRS: bool, const PF: bool>(&self, ray: &Ray) -> bool {
        // SAFETY (all three): this function is compiled with AVX and only called after detection.
        let mk = |b: &BoxRay| unsafe { avx::ray(b) };
        let test = |n: &Node8, r: &avx::AvxRay, t: f32| unsafe { avx::test(n, r, t) };
        let arr = |v| unsafe { avx::arr(v) };
        any_loop!(self, ray, mk, test, arr, PAIRS, PF)
    }

    /// Prefetches what a child reference points to (node or first triangle packet).
    #[inline(always)]
    fn prefetch_ref<const PF: bool>(&self, c: u32) {
        if !PF {
            return;
        }
        if c & LEAF == 0 {
            if let Some(n) = self.nodes.get(c as usize) {
                prefetch(n, std::mem::size_of::<Node8>());
            }
        } else if (c & !LEAF) >> LEAF_N_SHIFT != 0 {
            if let Some(p) = self.packets.get((c & LEAF_INDEX) as usize) {
                prefetch(p, std::mem::size_of::<TriPacket>());
            }
        }
    }

    /// The leaf `li` refers to and its triangle packets (what both leaf kernels start from).
    #[inline(always)]
    fn leaf_packets(&self, li: u32) -> (Leaf, &[TriPacket]) {
        let leaf = self.leaf(li);
        (leaf, &self.packets[leaf.packets()])
    }

    /// Decodes a leaf reference.
    #[inline(always)]
    fn leaf(&self, c: u32) -> Leaf {
        let n = (c & !LEAF) >> LEAF_N_SHIFT;
        let i = c & LEAF_INDEX;
        if n != 0 {
            Leaf {
                tri_start: i,
                tri_count: n,
                sph_start: 0,
                sph_count: 0,
            }
        } else {
            self.leaves[i as usize]
        }
    }

    /// Closest hit in a leaf. With `AVX` (only instantiated inside AVX-enabled functions) pairs
    /// of packets are tested as one 8-lane kernel; the hits are taken in the same order as the
    /// packet-by-packet path (lanes in order, strict `<`), so both give identical results.
    #[inline(always)]
    fn leaf_closest<const AVX: bool>(
        &self,
        li: u32,
        ray: &Ray,
        tr: &TriRay,
        pr: &PacketRay,
        tmax: &mut f32,
        best: &mut Option<Hit>,
    ) {
        let (leaf, pks) = self.leaf_packets(li);
        #[cfg(target_arch = "x86_64")]
        let pks = if AVX && pks.len() >= 2 {
            let mut it = pks.chunks_exact(2);
            for pair in &mut it {
                let (p0, p1) = (&pair[0], &pair[1]);
                // SAFETY: `AVX` is true only in functions compiled with AVX after detection.
                let h = unsafe { avx::pair_test(p0, p1, pr, *tmax) };
                if h.redo == 0 {
                    if h.mask != 0 {
                        take_lanes(h.mask, &h.t, &h.v, &h.w, &h.det, tmax, best, |l| {
                            pair[l >> 2].id[l & 3]
                        });
                    }
                } else {
                    // Rare: keep the packet-by-packet order of lane hits and scalar redos.
                    take_lanes(h.mask & 15, &h.t, &h.v, &h.w, &h.det, tmax, best, |l| {
                        p0.id[l]
                    });
                    if h.redo & 15 != 0 {
                        self.redo_closest(p0, h.redo & 15, ray, tr, tmax, best);
                    }
                    let hi = |a: &[f32; 8]| [a[4], a[5], a[6], a[7]];
                    let (t, v, w, det) = (hi(&h.t), hi(&h.v), hi(&h.w), hi(&h.det));
                    take_lanes(h.mask >> 4, &t, &v, &w, &det, tmax, best, |l| p1.id[l]);
                    if h.redo >> 4 != 0 {
                        self.redo_closest(p1, h.redo >> 4, ray, tr, tmax, best);
                    }
                }
            }
            it.remainder()
        } else {
            pks
        };
        for pk in pks {
            let h = packet_test(pk, pr, *tmax);
            if h.mask != 0 {
                let (t, v, w, det) = (
                    h.t.to_array(),
                    h.v.to_array(),
                    h.w.to_array(),
                    h.det.to_array(),
                );
                take_lanes(h.mask, &t, &v, &w, &det, tmax, best, |l| pk.id[l]);
            }
            if h.redo != 0 {
                self.redo_closest(pk, h.redo, ray, tr, tmax, best);
            }
        }
        for i in leaf.spheres() {
            let r = Ray {
                tmax: *tmax,
                ..*ray
            };
            if let Some(t) = intersect_sphere(&r, &self.spheres[i]) {
                *tmax = t;
                *best = Some(Hit {
                    t,
                    prim: self.sphere_ids[i],
                    u: 0.0,
                    v: 0.0,
                });
            }
        }
    }

    #[cold]
    #[inline(never)]
    fn redo_closest(
        &self,
        pk: &TriPacket,
        mut m: u32,
        ray: &Ray,
        tr: &TriRay,
        tmax: &mut f32,
        best: &mut Option<Hit>,
    ) {
        while m != 0 {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            let [a, b, c] = packet_lane(pk, l);
            let r = Ray {
                tmax: *tmax,
                ..*ray
            };
            if let Some((t, u, v)) = intersect_triangle(&r, tr, a, b, c) {
                *tmax = t;
                *best = Some(Hit {
                    t,
                    prim: pk.id[l],
                    u,
                    v,
                });
            }
        }
    }

    /// Any hit in a leaf (pairs of packets as one 8-lane kernel with `AVX`, as in
    /// [`GeometryBvh::leaf_closest`]).
    #[inline(always)]
    fn leaf_any<const AVX: bool>(&self, li: u32, ray: &Ray, tr: &TriRay, pr: &PacketRay) -> bool {
        let (leaf, pks) = self.leaf_packets(li);
        #[cfg(target_arch = "x86_64")]
        let pks = if AVX && pks.len() >= 2 {
            let mut it = pks.chunks_exact(2);
            for pair in &mut it {
                // SAFETY: `AVX` is true only in functions compiled with AVX after detection.
                let h = unsafe { avx::pair_test(&pair[0], &pair[1], pr, ray.tmax) };
                if h.mask != 0 {
                    return true;
                }
                if h.redo != 0
                    && ((h.redo & 15 != 0 && self.redo_any(&pair[0], h.redo & 15, ray, tr))
                        || (h.redo >> 4 != 0 && self.redo_any(&pair[1], h.redo >> 4, ray, tr)))
                {
                    return true;
                }
            }
            it.remainder()
        } else {
            pks
        };
        for pk in pks {
            let h = packet_test(pk, pr, ray.tmax);
            if h.mask != 0 {
                return true;
            }
            if h.redo != 0 && self.redo_any(pk, h.redo, ray, tr) {
                return true;
            }
        }
        self.spheres[leaf.spheres()]
            .iter()
            .any(|sp| intersect_sphere(ray, sp).is_some())
    }

    #[cold]
    #[inline(never)]
    fn redo_any(&self, pk: &TriPacket, mut m: u32, ray: &Ray, tr: &TriRay) -> bool {
        while m != 0 {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            let [a, b, c] = packet_lane(pk, l);
            if intersect_triangle(ray, tr, a, b, c).is_some() {
                return true;
            }
        }
        false
    }
}

fn empty_node() -> Node8 {
    let (i, n) = (f32::INFINITY, f32::NEG_INFINITY);
    Node8 {
        b: [[i; W], [i; W], [i; W], [n; W], [n; W], [n; W]],
        child: [EMPTY; W],
    }
}

fn set_child(n: &mut Node8, slot: usize, b: &Aabb, c: u32) {
    let vals = [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z];
    for (row, &v) in n.b.iter_mut().zip(&vals) {
        row[slot] = v;
    }
    n.child[slot] = c;
}

struct Collapse<'a> {
    bin: &'a BinaryBvh,
    items: &'a [(u32, Aabb)],
    positions: &'a [Vec3],
    triangles: &'a [[u32; 3]],
    spheres: &'a [Sphere],
    nt: u32,
}

impl Collapse<'_> {
    /// Fills the (already allocated) 8-wide node `me` for binary inner node `bi`.
    fn inner(&self, g: &mut GeometryBvh, bi: u32, me: u32) {
        let nodes = &self.bin.nodes;
        let mut kids: Vec<u32> = nodes[bi as usize]
            .children()
            .map_or(vec![bi], |c| c.to_vec());
        // Open the largest inner child (soft leaves included) until there are W children.
        while kids.len() < W {
            let mut best: Option<(usize, f32)> = None;
            for (i, &k) in kids.iter().enumerate() {
                let nd = &nodes[k as usize];
                if !nd.is_leaf() {
                    let a = nd.bounds.surface_area();
                    if best.is_none_or(|(_, ba)| a > ba) {
                        best = Some((i, a));
                    }
                }
            }
            let Some((i, _)) = best else { break };
            let [l, r] = nodes[kids[i] as usize]
                .children()
                .unwrap_or([kids[i], kids[i]]);
            kids[i] = l;
            kids.insert(i + 1, r);
        }
        // Siblings are stored contiguously (inner children's nodes next to each other, leaf
        // children's packets next to each other): they are usually visited together.
        let mut pending = Vec::new();
        for (slot, &k) in kids.iter().enumerate() {
            let nd = &nodes[k as usize];
            let c = if nd.is_leaf() || nd.is_soft_leaf() {
                self.leaf(g, k)
            } else {
                let idx = g.nodes.len() as u32;
                g.nodes.push(empty_node());
                pending.push((idx, k));
                idx
            };
            set_child(&mut g.nodes[me as usize], slot, &nd.bounds, c);
        }
        for (idx, k) in pending {
            self.inner(g, k, idx);
        }
    }

    /// Emits the leaf for binary leaf `bi`; returns its child reference.
    fn leaf(&self, g: &mut GeometryBvh, bi: u32) -> u32 {
        let nd = &self.bin.nodes[bi as usize];
        let ids = nd
            .items()
            .map(|i| self.items[self.bin.indices[i] as usize].0);
        let (tris, sphs): (Vec<u32>, Vec<u32>) = ids.partition(|&id| id < self.nt);
        let leaf = Leaf {
            tri_start: g.packets.len() as u32,
            tri_count: tris.len().div_ceil(4) as u32,
            sph_start: g.spheres.len() as u32,
            sph_count: sphs.len() as u32,
        };
        for chunk in tris.chunks(4) {
            let mut p = [[[f32::NAN; 4]; 3]; 3];
            let mut id = [u32::MAX; 4];
            for (l, &t) in chunk.iter().enumerate() {
                let tri = self.triangles[t as usize];
                for (vi, &pi) in tri.iter().enumerate() {
                    let v = self.positions[pi as usize];
                    for a in 0..3 {
                        p[vi][a][l] = v[a];
                    }
                }
                id[l] = t;
            }
            g.packets.push(TriPacket {
                p: p.map(|v| v.map(F4::new)),
                id,
            });
        }
        for &s in &sphs {
            g.spheres.push(self.spheres[(s - self.nt) as usize]);
            g.sphere_ids.push(s);
        }
        if leaf.sph_count == 0 && (1..8).contains(&leaf.tri_count) && leaf.tri_start <= LEAF_INDEX {
            return LEAF | leaf.tri_count << LEAF_N_SHIFT | leaf.tri_start;
        }
        let li = g.leaves.len() as u32;
        g.leaves.push(leaf);
        LEAF | (li & LEAF_INDEX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stack_spills_and_stays_lifo() {
        let mut s = Stack::new(0u32);
        for i in 0..(3 * STACK as u32) {
            s.push(i);
        }
        for i in (0..(3 * STACK as u32)).rev() {
            assert_eq!(s.pop(), Some(i));
        }
        assert_eq!(s.pop(), None);
        // Interleaved pushes and pops across the inline/spill boundary.
        for i in 0..(STACK as u32 + 2) {
            s.push(i);
        }
        assert_eq!(s.pop(), Some(STACK as u32 + 1));
        s.push(99);
        assert_eq!(s.pop(), Some(99));
        assert_eq!(s.pop(), Some(STACK as u32));
        assert_eq!(s.pop(), Some(STACK as u32 - 1));
    }

    #[test]
    fn nodes_are_256_bytes_and_aligned() {
        assert_eq!(std::mem::size_of::<Node8>(), 256);
        assert_eq!(std::mem::align_of::<Node8>(), 64);
        assert_eq!(std::mem::size_of::<TriPacket>(), 160);
    }
}
