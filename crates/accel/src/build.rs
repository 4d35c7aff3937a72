//! Generic binary BVH builder: binned surface-area heuristic (Wald 2007, "On fast Construction of
//! SAH-based Bounding Volume Hierarchies"), parallel over subtrees and, for large nodes, over the
//! binning pass (rayon).
//!
//! Items are given by bounds and centroids only, so the same builder serves triangles, spheres and
//! points (zero-extent bounds, e.g. the light-vertex tree of stochastic light culling).
//!
//! Conventions:
//! - Node 0 is the root; nodes are in depth-first pre-order, the left child of an inner node `i` is
//!   `i + 1`. An empty input gives no nodes.
//! - Every node (inner or leaf) covers a contiguous range of `indices` (its subtree's items), so
//!   per-node item counts are free.
//! - Deterministic: the bins are reduced with exact operations (integer counts, min/max), the
//!   partition and the node layout do not depend on scheduling, so the output is the same for any
//!   thread count.
//! - SAH cost of a leaf with `n` items counts `ceil(n / block_size)` intersection units, so leaves
//!   fill SIMD packets (`block_size` 4 for the 4-wide triangle kernel, 1 for generic use).
//! - Fallbacks: when all centroids coincide the items are split in half (object median, only if the
//!   leaf would be too large); when the node box has zero area (collinear or coincident points) the
//!   split is the median along the largest centroid axis. The same median split is used below
//!   depth [`MAX_SAH_DEPTH`], so the depth is at most `MAX_SAH_DEPTH + 32`.

use crate::geom::Aabb;
use glam::{Vec3, Vec3A};
use rayon::prelude::*;

/// Builder parameters.
#[derive(Clone, Copy, Debug)]
pub struct BuildConfig {
    /// Number of SAH bins per axis (clamped to 2..=64).
    pub bins: usize,
    /// Maximum items per leaf (>= 1).
    pub max_leaf_size: usize,
    /// Items counted as one intersection unit by the SAH (>= 1).
    pub block_size: usize,
    /// Cost of one traversal step relative to one intersection unit.
    pub traversal_cost: f32,
    /// Subtrees with fewer items than this are built on one thread.
    pub parallel_threshold: usize,
}

impl Default for BuildConfig {
    fn default() -> Self {
        BuildConfig {
            bins: 16,
            max_leaf_size: 4,
            block_size: 1,
            traversal_cost: 1.0,
            parallel_threshold: 4096,
        }
    }
}

const NONE: u32 = u32::MAX;

/// A node of a [`BinaryBvh`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinaryNode {
    /// Bounds of all items below.
    pub bounds: Aabb,
    first: u32,
    count: u32,
    child: [u32; 2],
    /// Inner node that the SAH would have made a leaf (see [`BinaryNode::is_soft_leaf`]).
    soft: bool,
}

impl BinaryNode {
    /// True for leaves.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.child[0] == NONE
    }

    /// The two child node indices of an inner node, `None` for leaves.
    #[inline]
    pub fn children(&self) -> Option<[u32; 2]> {
        if self.is_leaf() {
            None
        } else {
            Some(self.child)
        }
    }

    /// True for an inner node of at most `max_leaf_size` items that the SAH would have made a
    /// leaf but that was split further because the builder was asked for smaller hard leaves
    /// (the geometry BVH's collapse uses it as a leaf unless it has free child slots). Never set
    /// by [`build_binary`].
    #[inline]
    pub fn is_soft_leaf(&self) -> bool {
        self.soft
    }

    /// Range into [`BinaryBvh::indices`] of all items below this node (the leaf's items for a leaf).
    #[inline]
    pub fn items(&self) -> std::ops::Range<usize> {
        self.first as usize..(self.first + self.count) as usize
    }

    /// Number of items below this node.
    #[inline]
    pub fn item_count(&self) -> u32 {
        self.count
    }
}

/// A binary BVH over items `0..n`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BinaryBvh {
    /// Nodes, root first (empty for no items).
    pub nodes: Vec<BinaryNode>,
    /// Item indices; node ranges point into this.
    pub indices: Vec<u32>,
}

impl BinaryBvh {
    /// Depth of the tree (1 for a single leaf, 0 when empty).
    pub fn depth(&self) -> usize {
        fn rec(b: &BinaryBvh, i: u32) -> usize {
            match b.nodes[i as usize].children() {
                None => 1,
                Some([l, r]) => 1 + rec(b, l).max(rec(b, r)),
            }
        }
        if self.nodes.is_empty() {
            0
        } else {
            rec(self, 0)
        }
    }
}

/// Working copy of an item: bounds, centroid and id, partitioned in place.
#[derive(Clone, Copy)]
struct Ref {
    min: Vec3A,
    max: Vec3A,
    c: Vec3A,
    id: u32,
}

/// SIMD-friendly box for the hot binning loops.
#[derive(Clone, Copy)]
struct BoxA {
    min: Vec3A,
    max: Vec3A,
}

impl BoxA {
    const EMPTY: BoxA = BoxA {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
    };
    #[inline(always)]
    fn union(self, o: BoxA) -> BoxA {
        BoxA {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    #[inline(always)]
    fn area(self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
}

#[derive(Clone, Copy)]
struct Bounds2 {
    b: Aabb,
    c: Aabb,
}

impl Bounds2 {
    const EMPTY: Bounds2 = Bounds2 {
        b: Aabb::EMPTY,
        c: Aabb::EMPTY,
    };
    fn merge(self, o: Bounds2) -> Bounds2 {
        Bounds2 {
            b: self.b.union(&o.b),
            c: self.c.union(&o.c),
        }
    }
}

fn bounds_of(refs: &[Ref]) -> Bounds2 {
    let mut bmin = Vec3A::INFINITY;
    let mut bmax = Vec3A::NEG_INFINITY;
    let mut cmin = Vec3A::INFINITY;
    let mut cmax = Vec3A::NEG_INFINITY;
    for r in refs {
        bmin = bmin.min(r.min);
        bmax = bmax.max(r.max);
        cmin = cmin.min(r.c);
        cmax = cmax.max(r.c);
    }
    Bounds2 {
        b: Aabb::new(bmin.into(), bmax.into()),
        c: Aabb::new(cmin.into(), cmax.into()),
    }
}

fn bounds_par(refs: &[Ref], cfg: &BuildConfig) -> Bounds2 {
    if refs.len() < cfg.parallel_threshold * 4 {
        bounds_of(refs)
    } else {
        refs.par_chunks(cfg.parallel_threshold)
            .map(bounds_of)
            .reduce(|| Bounds2::EMPTY, Bounds2::merge)
    }
}

const MAX_BINS: usize = 32;

/// Below this depth the SAH decides; deeper nodes (pathological inputs only) use median splits,
/// which bounds the tree depth by `MAX_SAH_DEPTH + log2(n)` (traversal stacks rely on this).
pub const MAX_SAH_DEPTH: usize = 48;

/// Bin counts and bounds for the three axes.
#[derive(Clone)]
struct Bins {
    count: [[u32; MAX_BINS]; 3],
    bounds: [[BoxA; MAX_BINS]; 3],
}

impl Bins {
    fn new() -> Bins {
        Bins {
            count: [[0; MAX_BINS]; 3],
            bounds: [[BoxA::EMPTY; MAX_BINS]; 3],
        }
    }
    fn merge(mut self, o: Bins) -> Bins {
        for a in 0..3 {
            for i in 0..MAX_BINS {
                self.count[a][i] += o.count[a][i];
                self.bounds[a][i] = self.bounds[a][i].union(o.bounds[a][i]);
            }
        }
        self
    }
}

/// Maps centroids to bins; the same mapping is used for binning and for partitioning, so the
/// partition matches the counts exactly.
#[derive(Clone, Copy)]
struct Binner {
    base: Vec3A,
    scale: Vec3A,
    nb: usize,
}

impl Binner {
    #[inline(always)]
    fn bin(&self, c: Vec3A, axis: usize) -> usize {
        let f = (c[axis] - self.base[axis]) * self.scale[axis];
        // `as usize` saturates and maps NaN to 0.
        (f as usize).min(self.nb - 1)
    }
}

fn bin_refs(refs: &[Ref], bn: &Binner) -> Bins {
    let mut bins = Bins::new();
    let nb = bn.nb;
    for r in refs {
        let rb = BoxA {
            min: r.min,
            max: r.max,
        };
        let f = (r.c - bn.base) * bn.scale;
        // `as usize` saturates and maps NaN to 0; same mapping as `Binner::bin`.
        let idx = [
            (f.x as usize).min(nb - 1),
            (f.y as usize).min(nb - 1),
            (f.z as usize).min(nb - 1),
        ];
        for (a, &i) in idx.iter().enumerate() {
            bins.count[a][i] += 1;
            bins.bounds[a][i] = bins.bounds[a][i].union(rb);
        }
    }
    bins
}

/// In-place partition; returns the number of items for which `pred` holds (placed first).
fn partition(refs: &mut [Ref], pred: impl Fn(&Ref) -> bool) -> usize {
    let mut i = 0;
    let mut j = refs.len();
    loop {
        while i < j && pred(&refs[i]) {
            i += 1;
        }
        while i < j && !pred(&refs[j - 1]) {
            j -= 1;
        }
        if i >= j {
            return i;
        }
        refs.swap(i, j - 1);
        i += 1;
        j -= 1;
    }
}

struct Ctx<'a> {
    cfg: &'a BuildConfig,
    nb: usize,
    /// Leaves larger than this are always split (marking the node soft when the SAH would have
    /// kept it as a leaf); equals `cfg.max_leaf_size` for plain builds.
    hard_leaf: usize,
}

impl Ctx<'_> {
    #[inline]
    fn blocks(&self, n: usize) -> f32 {
        n.div_ceil(self.cfg.block_size) as f32
    }

    /// Builds the subtree of `refs` (whose first element is item slot `first`) into `out`,
    /// returning the index of its root in `out`.
    fn build(
        &self,
        refs: &mut [Ref],
        first: usize,
        bnd: Bounds2,
        depth: usize,
        out: &mut Vec<BinaryNode>,
    ) -> u32 {
        let n = refs.len();
        let me = out.len() as u32;
        out.push(BinaryNode {
            bounds: bnd.b,
            first: first as u32,
            count: n as u32,
            child: [NONE, NONE],
            soft: false,
        });
        let max_leaf = self.cfg.max_leaf_size;
        if n <= 1 {
            return me;
        }
        let mid = match self.choose_split(refs, bnd, depth) {
            Some((m, soft)) => {
                out[me as usize].soft = soft;
                m
            }
            None => return me,
        };
        let (lr, rr) = refs.split_at_mut(mid);
        let (lb, rb) = if n >= self.cfg.parallel_threshold {
            rayon::join(|| bounds_par(lr, self.cfg), || bounds_par(rr, self.cfg))
        } else {
            (bounds_of(lr), bounds_of(rr))
        };
        let right;
        if n >= self.cfg.parallel_threshold {
            // Right subtree into its own vector, then appended: the layout is the same as the
            // sequential one, independent of scheduling.
            let (_, rv) = rayon::join(
                || {
                    self.build(lr, first, lb, depth + 1, out);
                },
                || {
                    let mut v = Vec::with_capacity(2 * rr.len() / max_leaf.max(1) + 1);
                    self.build(rr, first + mid, rb, depth + 1, &mut v);
                    v
                },
            );
            let off = out.len() as u32;
            right = off;
            out.extend(rv.into_iter().map(|mut nd| {
                if !nd.is_leaf() {
                    nd.child[0] += off;
                    nd.child[1] += off;
                }
                nd
            }));
        } else {
            self.build(lr, first, lb, depth + 1, out);
            right = out.len() as u32;
            self.build(rr, first + mid, rb, depth + 1, out);
        }
        out[me as usize].child = [me + 1, right];
        me
    }

    /// Chooses a split (reordering `refs`) and returns the size of the left part and whether the
    /// node is soft (a leaf for `max_leaf_size`, split only because it exceeds `hard_leaf`), or
    /// `None` to make a leaf.
    fn choose_split(&self, refs: &mut [Ref], bnd: Bounds2, depth: usize) -> Option<(usize, bool)> {
        let n = refs.len();
        let max_leaf = self.cfg.max_leaf_size;
        // A node the SAH (or a fallback) would keep as a leaf: split in any case when larger
        // than a hard leaf.
        let keep = |mid: usize| (n > self.hard_leaf).then_some((mid, true));
        let ce = bnd.c.extent();
        if ce.max_element() <= 0.0 || !ce.is_finite() {
            // All centroids coincide (or are not finite): no spatial split exists.
            return if n > max_leaf {
                Some((n / 2, false))
            } else {
                keep(n / 2)
            };
        }
        let parent_area = bnd.b.surface_area();
        if !(parent_area > 0.0) || !parent_area.is_finite() || depth >= MAX_SAH_DEPTH {
            // Flat/linear point sets: the SAH is uninformative; median split on the widest axis.
            if n <= self.hard_leaf {
                return None;
            }
            let axis = bnd.c.largest_axis();
            let mid = n / 2;
            refs.select_nth_unstable_by(mid, |a, b| {
                a.c[axis].total_cmp(&b.c[axis]).then(a.id.cmp(&b.id))
            });
            return Some((mid, n <= max_leaf));
        }
        let nb = self.nb;
        let scale = Vec3::select(
            ce.cmpgt(Vec3::ZERO),
            Vec3::splat(nb as f32 * (1.0 - 1e-6)) / ce,
            Vec3::ZERO,
        );
        let bn = Binner {
            base: bnd.c.min.into(),
            scale: scale.into(),
            nb,
        };
        let bins = if n >= self.cfg.parallel_threshold * 4 {
            refs.par_chunks(self.cfg.parallel_threshold)
                .map(|c| bin_refs(c, &bn))
                .reduce(Bins::new, Bins::merge)
        } else {
            bin_refs(refs, &bn)
        };
        // Sweep: cost of splitting after bin i = A_L * blocks(N_L) + A_R * blocks(N_R).
        let mut best = (f32::INFINITY, 0usize, 0usize);
        for a in 0..3 {
            if scale[a] == 0.0 {
                continue;
            }
            let mut right_area = [0f32; MAX_BINS];
            let mut rb = BoxA::EMPTY;
            let mut rc = 0usize;
            for i in (1..nb).rev() {
                rb = rb.union(bins.bounds[a][i]);
                rc += bins.count[a][i] as usize;
                right_area[i] = rb.area() * self.blocks(rc);
            }
            let mut lb = BoxA::EMPTY;
            let mut lc = 0usize;
            for i in 0..nb - 1 {
                lb = lb.union(bins.bounds[a][i]);
                lc += bins.count[a][i] as usize;
                if lc == 0 || lc == n {
                    continue;
                }
                let cost = lb.area() * self.blocks(lc) + right_area[i + 1];
                if cost < best.0 {
                    best = (cost, a, i);
                }
            }
        }
        let (cost, axis, split) = best;
        if !cost.is_finite() {
            return if n > max_leaf {
                Some((n / 2, false))
            } else {
                keep(n / 2)
            };
        }
        let split_cost = self.cfg.traversal_cost + cost / parent_area;
        let leaf_cost = self.blocks(n);
        let soft = n <= max_leaf && leaf_cost <= split_cost;
        if soft && n <= self.hard_leaf {
            return None;
        }
        let mid = partition(refs, |r| bn.bin(r.c, axis) <= split);
        debug_assert!(mid > 0 && mid < n);
        Some((mid, soft))
    }
}

/// Builds a binary BVH over `bounds.len()` items with the given per-item bounds and centroids
/// (`centroids.len()` must equal `bounds.len()`; extra entries of the longer slice are ignored).
pub fn build_binary(bounds: &[Aabb], centroids: &[Vec3], cfg: &BuildConfig) -> BinaryBvh {
    build_binary_soft(bounds, centroids, cfg, cfg.max_leaf_size)
}

/// [`build_binary`] that splits SAH leaves of more than `hard_leaf` items further, marking them
/// [`BinaryNode::is_soft_leaf`] (all final leaves then have at most `hard_leaf` items).
pub(crate) fn build_binary_soft(
    bounds: &[Aabb],
    centroids: &[Vec3],
    cfg: &BuildConfig,
    hard_leaf: usize,
) -> BinaryBvh {
    let n = bounds.len().min(centroids.len());
    if n == 0 {
        return BinaryBvh::default();
    }
    let mut cfg = *cfg;
    cfg.max_leaf_size = cfg.max_leaf_size.max(1);
    cfg.block_size = cfg.block_size.max(1);
    cfg.parallel_threshold = cfg.parallel_threshold.max(64);
    let nb = cfg.bins.clamp(2, MAX_BINS);
    let mut refs: Vec<Ref> = (0..n)
        .into_par_iter()
        .with_min_len(4096)
        .map(|i| Ref {
            min: bounds[i].min.into(),
            max: bounds[i].max.into(),
            c: centroids[i].into(),
            id: i as u32,
        })
        .collect();
    let ctx = Ctx {
        cfg: &cfg,
        nb,
        hard_leaf: hard_leaf.clamp(1, cfg.max_leaf_size),
    };
    let bnd = bounds_par(&refs, &cfg);
    let mut nodes = Vec::with_capacity(2 * n / cfg.max_leaf_size + 1);
    ctx.build(&mut refs, 0, bnd, 0, &mut nodes);
    let indices = refs.par_iter().with_min_len(4096).map(|r| r.id).collect();
    BinaryBvh { nodes, indices }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_math::Pcg32;

    fn random_boxes(n: usize, seed: u64) -> (Vec<Aabb>, Vec<Vec3>) {
        let mut rng = Pcg32::new(seed, 1);
        let mut b = Vec::new();
        let mut c = Vec::new();
        for _ in 0..n {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 100.0;
            let e = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let bb = Aabb::new(p - e, p + e);
            b.push(bb);
            c.push(bb.centroid());
        }
        (b, c)
    }

    /// Checks structure: every item exactly once, children bounds inside parents, leaf sizes.
    fn check(bvh: &BinaryBvh, bounds: &[Aabb], max_leaf: usize) {
        let n = bounds.len();
        let mut seen = vec![false; n];
        for &i in &bvh.indices {
            assert!(!seen[i as usize], "item {i} twice");
            seen[i as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        for (ni, nd) in bvh.nodes.iter().enumerate() {
            match nd.children() {
                None => {
                    assert!(nd.item_count() as usize <= max_leaf && nd.item_count() > 0);
                    for &it in &bvh.indices[nd.items()] {
                        assert!(nd.bounds.contains_box(&bounds[it as usize]));
                    }
                }
                Some([l, r]) => {
                    assert_eq!(l as usize, ni + 1);
                    let (ln, rn) = (&bvh.nodes[l as usize], &bvh.nodes[r as usize]);
                    assert!(
                        nd.bounds.contains_box(&ln.bounds) && nd.bounds.contains_box(&rn.bounds)
                    );
                    assert_eq!(ln.item_count() + rn.item_count(), nd.item_count());
                    assert_eq!(ln.items().start, nd.items().start);
                    assert_eq!(ln.items().end, rn.items().start);
                }
            }
        }
    }

    #[test]
    fn builds_valid_tree_on_random_boxes() {
        let (b, c) = random_boxes(20000, 7);
        let cfg = BuildConfig {
            max_leaf_size: 4,
            ..Default::default()
        };
        let bvh = build_binary(&b, &c, &cfg);
        check(&bvh, &b, 4);
        // SAH on uniformly scattered boxes gives a balanced tree: depth close to log2(n / 4) ~ 12.
        assert!(bvh.depth() < 40, "depth {}", bvh.depth());
        assert_eq!(bvh.nodes[0].item_count(), 20000);
    }

    #[test]
    fn deterministic_across_thread_counts() {
        let (b, c) = random_boxes(50000, 3);
        let cfg = BuildConfig {
            max_leaf_size: 8,
            parallel_threshold: 256,
            ..Default::default()
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let a = one.install(|| build_binary(&b, &c, &cfg));
        let z = four.install(|| build_binary(&b, &c, &cfg));
        assert_eq!(a, z);
    }

    /// The soft build refines the plain one: cutting it at soft nodes gives exactly the plain
    /// tree's leaves (same item ranges with the same items), and every final leaf has <= hard
    /// items.
    #[test]
    fn soft_leaves_refine_the_plain_tree() {
        let (b, c) = random_boxes(20000, 5);
        let cfg = BuildConfig {
            max_leaf_size: 8,
            block_size: 4,
            ..Default::default()
        };
        let plain = build_binary(&b, &c, &cfg);
        let soft = build_binary_soft(&b, &c, &cfg, 4);
        assert!(plain.nodes.iter().all(|n| !n.is_soft_leaf()));
        fn cut(t: &BinaryBvh, i: u32, out: &mut Vec<(usize, usize)>) {
            let n = &t.nodes[i as usize];
            match n.children() {
                Some([l, r]) if !n.is_soft_leaf() => {
                    cut(t, l, out);
                    cut(t, r, out);
                }
                _ => out.push((n.items().start, n.items().end)),
            }
        }
        let (mut a, mut z) = (Vec::new(), Vec::new());
        cut(&plain, 0, &mut a);
        cut(&soft, 0, &mut z);
        assert_eq!(a, z);
        // Same items in each cut range (only their order inside a soft node may differ).
        for &(lo, hi) in &a {
            let mut x = plain.indices[lo..hi].to_vec();
            let mut y = soft.indices[lo..hi].to_vec();
            x.sort_unstable();
            y.sort_unstable();
            assert_eq!(x, y);
        }
        let nsoft = soft.nodes.iter().filter(|n| n.is_soft_leaf()).count();
        assert!(nsoft > 100, "only {nsoft} soft nodes");
        for n in &soft.nodes {
            if n.is_leaf() {
                assert!(n.item_count() <= 4);
            }
            if n.is_soft_leaf() {
                assert!(n.item_count() > 4 && n.item_count() <= 8);
            }
        }
        check(&soft, &b, 4);
    }

    #[test]
    fn points_and_degenerate_inputs() {
        let mut rng = Pcg32::new(11, 2);
        // Random points with leaf size 1..8.
        for ml in [1usize, 3, 8] {
            let pts: Vec<Vec3> = (0..3000)
                .map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()))
                .collect();
            let b: Vec<Aabb> = pts.iter().map(|&p| Aabb::from_point(p)).collect();
            let cfg = BuildConfig {
                max_leaf_size: ml,
                ..Default::default()
            };
            let bvh = build_binary(&b, &pts, &cfg);
            check(&bvh, &b, ml);
        }
        // Collinear points (zero-area boxes everywhere) and all-coincident points.
        let line: Vec<Vec3> = (0..1000).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        let same: Vec<Vec3> = vec![Vec3::ONE; 1000];
        for pts in [line, same] {
            let b: Vec<Aabb> = pts.iter().map(|&p| Aabb::from_point(p)).collect();
            let bvh = build_binary(
                &b,
                &pts,
                &BuildConfig {
                    max_leaf_size: 2,
                    ..Default::default()
                },
            );
            check(&bvh, &b, 2);
            // Median splits keep it balanced: depth = ceil(log2(1000/2)) + 1 = 10.
            assert!(bvh.depth() <= 11, "depth {}", bvh.depth());
        }
        assert!(build_binary(&[], &[], &BuildConfig::default())
            .nodes
            .is_empty());
        let one = build_binary(
            &[Aabb::from_point(Vec3::ZERO)],
            &[Vec3::ZERO],
            &BuildConfig::default(),
        );
        assert_eq!(one.nodes.len(), 1);
        assert!(one.nodes[0].is_leaf());
    }
}
