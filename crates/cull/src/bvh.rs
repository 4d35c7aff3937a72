//! The culling BVH over light-vertex positions (§b.3 item 4–5 of `docs/algorithm.md`).
//!
//! The topology (which points go together) comes from the project's shared SAH builder
//! ([`CullBvh::build`] calls `bslc_accel::build_binary` and converts its tree with
//! [`topology_from_binary`]) or from any caller as a list of [`TopoNode`]s; this module validates it, re-lays it out into a compact depth-first array and
//! computes tight bounds, subtree counts and (optionally) per-node minima of precomputed numbers
//! bottom-up.
//!
//! Layout conventions (why): inner nodes are stored in depth-first pre-order with the **smaller**
//! child (by vertex count) as child 0, so an inner child 0 sits at the next index (cache-friendly),
//! and vertices are stored in the same order, so every subtree is a contiguous slot range. The
//! traversal descends into the smaller child and pushes the larger one, which bounds the pending
//! stack by log₂(N) + 1 entries (every pending entry's parent is at most half the size of the
//! previous one), so a small fixed stack can never overflow (see `traverse`). Empty subtrees are dropped, and
//! inner subtrees with at most `collapse_max` vertices become single multi-vertex leaves (the
//! traversal splits leaf items one at a time, §b.5, so this is only a speed/memory trade-off).
//!
//! Stored layout: one 64-byte cache line per *inner* node holding both children's f32 AABBs (the
//! traversal tests a child before fetching it, so culled children cost no memory traffic), and
//! 16 bytes per vertex (position + original index); with precomputed numbers add 4 bytes per
//! vertex and 8 per inner node. Leaves are not stored as nodes: a child reference `LEAF_BIT |
//! first slot` plus the child's vertex count (known during traversal) describes them.

use crate::lobe::EyeLobe;
use bslc_accel::{build_binary, Aabb, BinaryBvh, BuildConfig};
use glam::Vec3;
use std::fmt;

/// One node of the input topology (from the shared SAH builder). The root is node 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TopoNode {
    /// Inner node with two children (indices into the node list).
    Inner { left: u32, right: u32 },
    /// Leaf holding `indices[first .. first + count]`.
    Leaf { first: u32, count: u32 },
}

/// Why a topology was rejected by [`CullBvh::from_topology`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CullBuildError {
    /// A child index is outside the node list.
    ChildOutOfRange { node: u32 },
    /// A node is reachable twice (the topology is not a tree).
    NodeReused { node: u32 },
    /// A leaf's slot range is outside `indices`.
    LeafRangeOutOfBounds { node: u32 },
    /// `indices[slot]` is not a valid point index.
    PointIndexOutOfRange { slot: u32 },
    /// A point index appears in two leaf slots.
    DuplicatePoint { point: u32 },
    /// A point has a NaN/∞ coordinate.
    NonFinitePoint { point: u32 },
    /// `precomputed_xi` is present but its length is not `points.len()`, or holds NaN.
    BadPrecomputedXi,
    /// More than 2³¹ − 1 vertices.
    TooManyVertices,
}

impl fmt::Display for CullBuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CullBuildError::ChildOutOfRange { node } => {
                write!(f, "culling BVH topology: child of node {node} out of range")
            }
            CullBuildError::NodeReused { node } => {
                write!(f, "culling BVH topology: node {node} reachable twice")
            }
            CullBuildError::LeafRangeOutOfBounds { node } => {
                write!(f, "culling BVH topology: leaf {node} range out of bounds")
            }
            CullBuildError::PointIndexOutOfRange { slot } => {
                write!(f, "culling BVH topology: index slot {slot} out of range")
            }
            CullBuildError::DuplicatePoint { point } => {
                write!(f, "culling BVH topology: point {point} referenced twice")
            }
            CullBuildError::NonFinitePoint { point } => {
                write!(f, "culling BVH: point {point} is not finite")
            }
            CullBuildError::BadPrecomputedXi => {
                write!(
                    f,
                    "culling BVH: precomputed numbers have wrong length or NaN"
                )
            }
            CullBuildError::TooManyVertices => write!(f, "culling BVH: too many vertices"),
        }
    }
}

impl std::error::Error for CullBuildError {}

pub(crate) const LEAF_BIT: u32 = 1 << 31;

/// Build-time binary node in pre-order: AABB plus two words.
/// * inner: `w0` = vertex count of the first (smaller) child at `i + 1`, `w1` = index of the
///   second child;
/// * leaf: `w0` = `LEAF_BIT | count`, `w1` = first vertex slot.
#[derive(Clone, Copy, Debug)]
struct BuildNode {
    lo: [f32; 3],
    w0: u32,
    hi: [f32; 3],
    w1: u32,
}

/// Stored inner node, one cache line: the boxes of both children (so a culled child is never
/// fetched), the children references and the first child's vertex count.
/// `child[k]` is `LEAF_BIT | first slot` for a leaf (its count is the child's vertex count, known
/// during traversal) or the index of another inner node. `child[0]` is the smaller child.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug)]
pub(crate) struct Inner {
    pub lo: [[f32; 3]; 2],
    pub hi: [[f32; 3]; 2],
    pub child: [u32; 2],
    pub left_count: u32,
    pub _pad: u32,
}

/// A stored light vertex: its position and its index into the caller's `points` slice.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CullVertex {
    pub pos: [f32; 3],
    pub index: u32,
}

/// Default for `collapse_max` in [`CullBvh::from_topology`]: inner subtrees with at most this many
/// vertices are stored as one leaf (chosen by `examples/cullbench.rs`; re-checked with the vertex
/// pre-test: 4, 8 and 16 give the same CPU time within noise, 4 the fewest vertices per query).
pub const DEFAULT_COLLAPSE_MAX: u32 = 4;

/// BVH over light-vertex positions for backward stochastic light culling.
#[derive(Clone, Debug, Default)]
pub struct CullBvh {
    pub(crate) inners: Vec<Inner>,
    /// Reference of the root (inner index, or `LEAF_BIT | 0` when the root is a leaf).
    pub(crate) root: u32,
    pub(crate) root_lo: [f32; 3],
    pub(crate) root_hi: [f32; 3],
    pub(crate) verts: Vec<CullVertex>,
    /// Per-slot precomputed ξ (only with precomputed numbers).
    pub(crate) xi: Vec<f32>,
    /// Per inner node, the minimum precomputed ξ of each child's subtree.
    pub(crate) child_min: Vec<[f32; 2]>,
    /// Minimum precomputed ξ over everything.
    pub(crate) root_min: f32,
}

impl CullBvh {
    /// Builds the culling BVH from a shared-builder topology (root = node 0; `indices` maps leaf
    /// slots to indices into `points`), collapsing subtrees of ≤ [`DEFAULT_COLLAPSE_MAX`] vertices.
    /// With `precomputed_xi` (one number per point, indexed like `points`) the per-node minima
    /// for [`crate::RandomVariant::Precomputed`] are stored too.
    ///
    /// An empty `nodes` list, or a topology without vertices, gives an empty BVH. Points not
    /// referenced by any leaf are simply absent.
    pub fn from_topology(
        nodes: &[TopoNode],
        indices: &[u32],
        points: &[Vec3],
        precomputed_xi: Option<&[f32]>,
    ) -> Result<CullBvh, CullBuildError> {
        Self::from_topology_with(nodes, indices, points, precomputed_xi, DEFAULT_COLLAPSE_MAX)
    }

    /// Builds the culling BVH over `points` with the project's shared binned-SAH builder
    /// ([`bslc_accel::build_binary`] on zero-extent boxes, configured by [`cull_build_config`]) and
    /// converts its topology ([`topology_from_binary`]) as [`CullBvh::from_topology`] does.
    /// Deterministic (the shared builder's output does not depend on the thread count).
    ///
    /// Errors: a NaN/∞ coordinate ([`CullBuildError::NonFinitePoint`]), ≥ 2³¹ points, or bad
    /// `precomputed_xi` (see [`CullBvh::from_topology`]). An empty `points` gives an empty BVH.
    pub fn build(
        points: &[Vec3],
        precomputed_xi: Option<&[f32]>,
    ) -> Result<CullBvh, CullBuildError> {
        Self::build_with(
            points,
            precomputed_xi,
            &cull_build_config(),
            DEFAULT_COLLAPSE_MAX,
        )
    }

    /// As [`CullBvh::build`] with an explicit builder configuration and collapse threshold (for
    /// benchmarks and tests).
    pub fn build_with(
        points: &[Vec3],
        precomputed_xi: Option<&[f32]>,
        cfg: &BuildConfig,
        collapse_max: u32,
    ) -> Result<CullBvh, CullBuildError> {
        if points.len() >= LEAF_BIT as usize {
            return Err(CullBuildError::TooManyVertices);
        }
        // Checked before the builder sees the points: NaN centroids would make its binning
        // meaningless.
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(CullBuildError::NonFinitePoint { point: i as u32 });
        }
        if let Some(xi) = precomputed_xi {
            if xi.len() != points.len() || xi.iter().any(|x| x.is_nan()) {
                return Err(CullBuildError::BadPrecomputedXi);
            }
        }
        let boxes: Vec<Aabb> = points.iter().map(|&p| Aabb::from_point(p)).collect();
        let bin = build_binary(&boxes, points, cfg);
        drop(boxes);
        let nodes = topology_from_binary(&bin);
        Self::from_topology_with(&nodes, &bin.indices, points, precomputed_xi, collapse_max)
    }

    /// As [`CullBvh::from_topology`] with an explicit collapse threshold (0 or 1 keeps the input
    /// topology as is).
    pub fn from_topology_with(
        nodes: &[TopoNode],
        indices: &[u32],
        points: &[Vec3],
        precomputed_xi: Option<&[f32]>,
        collapse_max: u32,
    ) -> Result<CullBvh, CullBuildError> {
        if let Some(xi) = precomputed_xi {
            if xi.len() != points.len() || xi.iter().any(|x| x.is_nan()) {
                return Err(CullBuildError::BadPrecomputedXi);
            }
        }
        let mut bvh = CullBvh::default();
        let mut bnodes: Vec<BuildNode> = Vec::new();
        if nodes.is_empty() {
            return Ok(bvh);
        }
        let counts = subtree_counts(nodes, indices)?;
        if counts[0] == 0 {
            return Ok(bvh);
        }
        if counts[0] >= LEAF_BIT as u64 {
            return Err(CullBuildError::TooManyVertices);
        }
        let mut used = vec![false; points.len()];
        // Pre-order emission; the stack holds (topology node, emitted parent whose w1 to patch).
        let mut stack: Vec<(u32, u32)> = vec![(0, u32::MAX)];
        let mut gather: Vec<u32> = Vec::new();
        while let Some((mut t, parent)) = stack.pop() {
            // Skip through inner nodes with an empty child.
            while let TopoNode::Inner { left, right } = nodes[t as usize] {
                if counts[left as usize] == 0 {
                    t = right;
                } else if counts[right as usize] == 0 {
                    t = left;
                } else {
                    break;
                }
            }
            let me = bnodes.len() as u32;
            if parent != u32::MAX {
                bnodes[parent as usize].w1 = me;
            }
            let cnt = counts[t as usize] as u32;
            match nodes[t as usize] {
                TopoNode::Inner { left, right } if cnt > collapse_max => {
                    let (cl, cr) = (counts[left as usize], counts[right as usize]);
                    let (small, large) = if cl <= cr {
                        (left, right)
                    } else {
                        (right, left)
                    };
                    bnodes.push(BuildNode {
                        lo: [0.0; 3],
                        w0: counts[small as usize] as u32,
                        hi: [0.0; 3],
                        w1: 0,
                    });
                    // The large child is popped after the whole small subtree is emitted.
                    stack.push((large, me));
                    stack.push((small, u32::MAX));
                }
                _ => {
                    // Leaf, or a small inner subtree collapsed into one leaf (items in DFS order).
                    let first = bvh.verts.len() as u32;
                    gather.clear();
                    gather.push(t);
                    while let Some(g) = gather.pop() {
                        match nodes[g as usize] {
                            TopoNode::Inner { left, right } => {
                                gather.push(right);
                                gather.push(left);
                            }
                            TopoNode::Leaf { first, count } => {
                                for slot in first..first + count {
                                    let p = indices[slot as usize];
                                    let pt = points
                                        .get(p as usize)
                                        .ok_or(CullBuildError::PointIndexOutOfRange { slot })?;
                                    if !pt.is_finite() {
                                        return Err(CullBuildError::NonFinitePoint { point: p });
                                    }
                                    if std::mem::replace(&mut used[p as usize], true) {
                                        return Err(CullBuildError::DuplicatePoint { point: p });
                                    }
                                    bvh.verts.push(CullVertex {
                                        pos: pt.to_array(),
                                        index: p,
                                    });
                                    if let Some(xi) = precomputed_xi {
                                        bvh.xi.push(xi[p as usize]);
                                    }
                                }
                            }
                        }
                    }
                    bnodes.push(BuildNode {
                        lo: [0.0; 3],
                        w0: LEAF_BIT | cnt,
                        hi: [0.0; 3],
                        w1: first,
                    });
                }
            }
        }
        let with_xi = precomputed_xi.is_some();
        let node_min = compute_bounds(&mut bnodes, &bvh.verts, &bvh.xi, with_xi);
        bvh.pack(&bnodes, &node_min, with_xi);
        Ok(bvh)
    }

    /// Converts the pre-order binary nodes into the stored layout (inner nodes holding their
    /// children's boxes).
    fn pack(&mut self, bnodes: &[BuildNode], node_min: &[f32], with_xi: bool) {
        let is_leaf = |i: usize| bnodes[i].w0 & LEAF_BIT != 0;
        // Inner indices in pre-order.
        let mut inner_of = vec![u32::MAX; bnodes.len()];
        let mut k = 0u32;
        for (i, slot) in inner_of.iter_mut().enumerate() {
            if !is_leaf(i) {
                *slot = k;
                k += 1;
            }
        }
        let reference = |i: usize| {
            if is_leaf(i) {
                LEAF_BIT | bnodes[i].w1
            } else {
                inner_of[i]
            }
        };
        self.root = reference(0);
        self.root_lo = bnodes[0].lo;
        self.root_hi = bnodes[0].hi;
        if with_xi {
            self.root_min = node_min[0];
        }
        self.inners.reserve_exact(k as usize);
        for (i, n) in bnodes.iter().enumerate() {
            if is_leaf(i) {
                continue;
            }
            let (a, b) = (i + 1, n.w1 as usize);
            self.inners.push(Inner {
                lo: [bnodes[a].lo, bnodes[b].lo],
                hi: [bnodes[a].hi, bnodes[b].hi],
                child: [reference(a), reference(b)],
                left_count: n.w0,
                _pad: 0,
            });
            if with_xi {
                self.child_min.push([node_min[a], node_min[b]]);
            }
        }
    }

    /// Number of stored vertices.
    #[inline]
    pub fn len(&self) -> usize {
        self.verts.len()
    }

    /// True when no vertex is stored.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.verts.is_empty()
    }

    /// Number of BVH nodes (inner nodes and leaves; 0 when empty).
    #[inline]
    pub fn node_count(&self) -> usize {
        if self.verts.is_empty() {
            0
        } else {
            2 * self.inners.len() + 1
        }
    }

    /// True when the BVH was built with precomputed numbers.
    #[inline]
    pub fn has_precomputed(&self) -> bool {
        !self.verts.is_empty() && self.xi.len() == self.verts.len()
    }

    /// Stored vertices in slot order (every subtree occupies a contiguous slot range).
    #[inline]
    pub fn vertices(&self) -> &[CullVertex] {
        &self.verts
    }

    /// Heap bytes used by the node, vertex and precomputed-number arrays.
    pub fn memory_bytes(&self) -> usize {
        self.inners.len() * std::mem::size_of::<Inner>()
            + self.verts.len() * std::mem::size_of::<CullVertex>()
            + self.xi.len() * 4
            + self.child_min.len() * 8
    }

    /// World AABB of the whole BVH (`None` when empty).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        if self.verts.is_empty() {
            None
        } else {
            Some((
                Vec3::from_array(self.root_lo),
                Vec3::from_array(self.root_hi),
            ))
        }
    }

    /// Brute-force reference: calls `f(original_index, P)` for every vertex with `ξ_y < P(z,y)`
    /// where `ξ_y = xi_of(original_index)`. Test/verification helper.
    pub fn brute_force(
        &self,
        lobe: &EyeLobe,
        c: f32,
        mut xi_of: impl FnMut(u32) -> f32,
        mut f: impl FnMut(u32, f32),
    ) {
        for v in &self.verts {
            let p = crate::lobe::accept_prob(lobe, Vec3::from_array(v.pos), c);
            if xi_of(v.index) < p {
                f(v.index, p);
            }
        }
    }
}

/// Leaf size of the shared builder used by [`CullBvh::build`] (chosen by `examples/cullbench.rs`;
/// the result is then collapsed to leaves of ≤ [`DEFAULT_COLLAPSE_MAX`] vertices).
pub const BUILD_MAX_LEAF: usize = 4;

/// The [`BuildConfig`] used by [`CullBvh::build`]: binned SAH, leaves of ≤ [`BUILD_MAX_LEAF`]
/// points, one point per SAH intersection unit.
pub fn cull_build_config() -> BuildConfig {
    BuildConfig {
        bins: 8,
        max_leaf_size: BUILD_MAX_LEAF,
        block_size: 1,
        // Leaves of up to 4 points are then kept rather than split to singletons (which the
        // collapse would undo): fewer nodes to build, same tree after collapsing.
        traversal_cost: 4.0,
        ..BuildConfig::default()
    }
}

/// Converts a shared-builder [`BinaryBvh`] (root 0, each node a contiguous range of `indices`)
/// into the [`TopoNode`] list accepted by [`CullBvh::from_topology`] (same node numbering; use
/// `bin.indices` as the index list).
pub fn topology_from_binary(bin: &BinaryBvh) -> Vec<TopoNode> {
    bin.nodes
        .iter()
        .map(|n| match n.children() {
            Some([left, right]) => TopoNode::Inner { left, right },
            None => {
                let r = n.items();
                TopoNode::Leaf {
                    first: r.start as u32,
                    count: (r.end - r.start) as u32,
                }
            }
        })
        .collect()
}

/// Bottom-up bounds (children have larger indices than their parent in pre-order); returns the
/// per-node minimum of the precomputed numbers (empty without them).
fn compute_bounds(
    nodes: &mut [BuildNode],
    verts: &[CullVertex],
    xi: &[f32],
    with_xi: bool,
) -> Vec<f32> {
    let mut node_min = if with_xi {
        vec![f32::INFINITY; nodes.len()]
    } else {
        Vec::new()
    };
    for i in (0..nodes.len()).rev() {
        let n = nodes[i];
        let (mut lo, mut hi, mut mn) = (Vec3::INFINITY, Vec3::NEG_INFINITY, f32::INFINITY);
        if n.w0 & LEAF_BIT != 0 {
            let first = n.w1 as usize;
            let cnt = (n.w0 & !LEAF_BIT) as usize;
            for s in first..first + cnt {
                let p = Vec3::from_array(verts[s].pos);
                lo = lo.min(p);
                hi = hi.max(p);
                if with_xi {
                    mn = mn.min(xi[s]);
                }
            }
        } else {
            for c in [i + 1, n.w1 as usize] {
                let cn = &nodes[c];
                lo = lo.min(Vec3::from_array(cn.lo));
                hi = hi.max(Vec3::from_array(cn.hi));
                if with_xi {
                    mn = mn.min(node_min[c]);
                }
            }
        }
        nodes[i].lo = lo.to_array();
        nodes[i].hi = hi.to_array();
        if with_xi {
            node_min[i] = mn;
        }
    }
    node_min
}

/// Validates the topology and returns the vertex count of every node's subtree (0 for nodes not
/// reachable from the root).
fn subtree_counts(nodes: &[TopoNode], indices: &[u32]) -> Result<Vec<u64>, CullBuildError> {
    let n = nodes.len();
    let mut seen = vec![false; n];
    let mut order: Vec<u32> = Vec::with_capacity(n);
    let mut stack = vec![0u32];
    seen[0] = true;
    while let Some(i) = stack.pop() {
        order.push(i);
        match nodes[i as usize] {
            TopoNode::Inner { left, right } => {
                for c in [left, right] {
                    if c as usize >= n {
                        return Err(CullBuildError::ChildOutOfRange { node: i });
                    }
                    if std::mem::replace(&mut seen[c as usize], true) {
                        return Err(CullBuildError::NodeReused { node: c });
                    }
                    stack.push(c);
                }
            }
            TopoNode::Leaf { first, count } => {
                if first as u64 + count as u64 > indices.len() as u64 {
                    return Err(CullBuildError::LeafRangeOutOfBounds { node: i });
                }
            }
        }
    }
    let mut counts = vec![0u64; n];
    for &i in order.iter().rev() {
        counts[i as usize] = match nodes[i as usize] {
            TopoNode::Inner { left, right } => counts[left as usize] + counts[right as usize],
            TopoNode::Leaf { count, .. } => count as u64,
        };
    }
    Ok(counts)
}
