//! The geometry BVH used for rendering: a 4-wide BVH collapsed from the binary SAH tree, with
//! structure-of-arrays child bounds and leaves of SoA packets of 4 triangles, plus analytic
//! spheres.
//!
//! Traversal (one ray, 4 boxes at a time with SSE, see [`crate::simd`]):
//! - Box test: slab test with per-ray near/far plane selection by direction sign. The far-plane
//!   reciprocal is scaled by `1 + 2 gamma(3)` (Ize, "Robust BVH Ray Traversal", JCGT 2013), so
//!   rounding can never cull a box the ray really touches, which keeps the watertight triangle test
//!   watertight through the tree (flat boxes of axis-aligned triangles included). Zero direction
//!   components are replaced by a tiny value so no NaN appears (`0 * inf`).
//! - Closest hit visits hit children nearest-first (sorted entry distances) and skips popped nodes
//!   whose entry distance is beyond the current closest hit. Any hit exits at the first hit.
//! - Triangle packets run the watertight test of [`crate::prim::intersect_triangle`] with exactly
//!   the same operations in each lane, so results are bit-identical to the scalar routine. Lanes
//!   where an edge function is exactly 0 (ray through an edge or vertex) are redone by the scalar
//!   routine, which resolves them in `f64`. Unused lanes hold NaN vertices, which never hit.
//!
//! Width 4 / SSE was chosen because SSE2 is the x86_64 baseline (no runtime dispatch needed) and the
//! same code maps onto a portable `[f32; 4]` fallback elsewhere.
//!
//! Primitive ids: `0..num_triangles` are triangle indices (into the input slice), and
//! `num_triangles + i` is sphere `i`. Triangles with out-of-range indices, non-finite vertices or
//! zero area, and spheres with non-finite data or radius <= 0 are left out and never hit.

use crate::build::{build_binary, BinaryBvh, BuildConfig};
use crate::geom::{Aabb, Hit, Ray};
use crate::prim::{intersect_sphere, intersect_triangle, Sphere, TriRay};
use crate::simd::F4;
use glam::Vec3;

const LEAF: u32 = 1 << 31;
/// Empty child slot: refers to the reserved empty leaf 0, so even a spurious box hit is harmless.
const EMPTY: u32 = LEAF;
/// Traversal stack size: the binary depth is at most `MAX_SAH_DEPTH + 32` = 80 and each 4-wide
/// level pushes at most 3 entries.
const STACK: usize = 256;

/// 4-wide node: SoA bounds `[min x, min y, min z, max x, max y, max z]` and 4 child references
/// (inner node index, `LEAF | leaf index`, or `EMPTY`).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node4 {
    b: [F4; 6],
    child: [u32; 4],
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

/// 4-wide BVH over triangles and spheres. `Send + Sync`; queries take `&self`.
#[derive(Clone, Debug)]
pub struct GeometryBvh {
    nodes: Vec<Node4>,
    leaves: Vec<Leaf>,
    packets: Vec<TriPacket>,
    spheres: Vec<Sphere>,
    sphere_ids: Vec<u32>,
    num_triangles: u32,
    bounds: Aabb,
}

/// Per-ray constants of the box test.
struct BoxRay {
    o: [F4; 3],
    rd_near: [F4; 3],
    rd_far: [F4; 3],
    near: [usize; 3],
    far: [usize; 3],
}

impl BoxRay {
    #[inline(always)]
    fn new(ray: &Ray) -> BoxRay {
        // 1 + 2 gamma(3) with gamma(n) = n u / (1 - n u), u = 2^-24.
        const SCALE: f32 =
            1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);
        let mut o = [F4::splat(0.0); 3];
        let mut rn = [F4::splat(0.0); 3];
        let mut rf = [F4::splat(0.0); 3];
        let mut near = [0; 3];
        let mut far = [0; 3];
        for a in 0..3 {
            let d = ray.d[a];
            let d = if d.abs() < 1e-30 {
                1e-30f32.copysign(d)
            } else {
                d
            };
            let r = 1.0 / d;
            o[a] = F4::splat(ray.o[a]);
            rn[a] = F4::splat(r);
            rf[a] = F4::splat(r * SCALE);
            if r >= 0.0 {
                near[a] = a;
                far[a] = a + 3;
            } else {
                near[a] = a + 3;
                far[a] = a;
            }
        }
        BoxRay {
            o,
            rd_near: rn,
            rd_far: rf,
            near,
            far,
        }
    }

    /// Entry distances and hit mask of the 4 children for the interval `(0, tmax)`.
    #[inline(always)]
    fn test(&self, n: &Node4, tmax: f32) -> (F4, u32) {
        let tnx = n.b[self.near[0]].sub(self.o[0]).mul(self.rd_near[0]);
        let tny = n.b[self.near[1]].sub(self.o[1]).mul(self.rd_near[1]);
        let tnz = n.b[self.near[2]].sub(self.o[2]).mul(self.rd_near[2]);
        let tfx = n.b[self.far[0]].sub(self.o[0]).mul(self.rd_far[0]);
        let tfy = n.b[self.far[1]].sub(self.o[1]).mul(self.rd_far[1]);
        let tfz = n.b[self.far[2]].sub(self.o[2]).mul(self.rd_far[2]);
        let tn = tnx.max(tny).max(tnz.max(F4::splat(0.0)));
        let tf = tfx.min(tfy).min(tfz.min(F4::splat(tmax)));
        (tn, tn.le(tf).bits())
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
        (
            ax.sub(pr.s[0].mul(az)),
            ay.sub(pr.s[1].mul(az)),
            pr.s[2].mul(az),
        )
    };
    let (ax, ay, az) = vtx(0);
    let (bx, by, bz) = vtx(1);
    let (cx, cy, cz) = vtx(2);
    let u = cx.mul(by).sub(cy.mul(bx));
    let v = ax.mul(cy).sub(ay.mul(cx));
    let w = bx.mul(ay).sub(by.mul(ax));
    let redo = u.eq(zero).or(v.eq(zero)).or(w.eq(zero));
    let neg = u.lt(zero).or(v.lt(zero)).or(w.lt(zero));
    let pos = u.gt(zero).or(v.gt(zero)).or(w.gt(zero));
    let det = u.add(v).add(w);
    let tt = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
    let t = tt.div(det);
    let good = t.gt(zero).and(t.lt(F4::splat(tmax)));
    let good = det.eq(zero).andnot(good);
    let good = neg.and(pos).andnot(good);
    let redo_bits = redo.bits();
    PacketHits {
        mask: good.bits() & !redo_bits,
        redo: redo_bits,
        t,
        v,
        w,
        det,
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
    /// Builds the BVH (parallel on the current rayon pool).
    pub fn build(positions: &[Vec3], triangles: &[[u32; 3]], spheres: &[Sphere]) -> GeometryBvh {
        let cfg = BuildConfig {
            bins: 16,
            max_leaf_size: 8,
            block_size: 4,
            traversal_cost: 1.0,
            parallel_threshold: 4096,
        };
        Self::build_with(positions, triangles, spheres, &cfg)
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
        let bin = build_binary(&bounds, &cents, cfg);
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
            g.nodes.push(Node4 {
                b: empty_bounds(),
                child: [EMPTY; 4],
            });
            let c = ctx.leaf(&mut g, 0);
            set_child(&mut g.nodes[0], 0, &bin.nodes[0].bounds, c);
        } else {
            ctx.inner(&mut g, 0);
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

    /// Number of 4-wide nodes (statistics).
    pub fn num_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Closest hit with `0 < t < ray.tmax`.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        if self.nodes.is_empty() || !(ray.o.is_finite() && ray.d.is_finite()) {
            return None;
        }
        let br = BoxRay::new(ray);
        let tr = TriRay::new(ray.d);
        let pr = PacketRay::new(ray, &tr);
        let mut tmax = ray.tmax;
        let mut best: Option<Hit> = None;
        let mut stack = [(0u32, 0f32); STACK];
        let mut sp = 0usize;
        let mut cur = 0u32;
        'outer: loop {
            if cur & LEAF == 0 {
                let node = &self.nodes[cur as usize];
                let (tn, mut bits) = br.test(node, tmax);
                if bits != 0 {
                    let first = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if bits == 0 {
                        cur = node.child[first];
                        continue;
                    }
                    // Two or more children: order by entry distance, push the farther ones.
                    let ta = tn.to_array();
                    let mut c = [(0u32, 0f32); 4];
                    c[0] = (node.child[first], ta[first]);
                    let mut n = 1;
                    while bits != 0 {
                        let i = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        let e = (node.child[i], ta[i]);
                        // Insertion into descending order (nearest last).
                        let mut j = n;
                        while j > 0 && c[j - 1].1 < e.1 {
                            c[j] = c[j - 1];
                            j -= 1;
                        }
                        c[j] = e;
                        n += 1;
                    }
                    stack[sp..sp + n - 1].copy_from_slice(&c[..n - 1]);
                    sp += n - 1;
                    cur = c[n - 1].0;
                    continue;
                }
            } else {
                self.leaf_closest(cur & !LEAF, ray, &tr, &pr, &mut tmax, &mut best);
            }
            loop {
                if sp == 0 {
                    break 'outer;
                }
                sp -= 1;
                let (c, d) = stack[sp];
                if d < tmax {
                    cur = c;
                    continue 'outer;
                }
            }
        }
        best
    }

    #[inline(always)]
    fn leaf_closest(
        &self,
        li: u32,
        ray: &Ray,
        tr: &TriRay,
        pr: &PacketRay,
        tmax: &mut f32,
        best: &mut Option<Hit>,
    ) {
        let leaf = self.leaves[li as usize];
        let s = leaf.tri_start as usize;
        for pk in &self.packets[s..s + leaf.tri_count as usize] {
            let h = packet_test(pk, pr, *tmax);
            if h.mask != 0 {
                let ta = h.t.to_array();
                let mut bl = usize::MAX;
                let mut m = h.mask;
                while m != 0 {
                    let l = m.trailing_zeros() as usize;
                    m &= m - 1;
                    if ta[l] < *tmax {
                        *tmax = ta[l];
                        bl = l;
                    }
                }
                if bl != usize::MAX {
                    let det = h.det.to_array()[bl];
                    *best = Some(Hit {
                        t: ta[bl],
                        prim: pk.id[bl],
                        u: h.v.to_array()[bl] / det,
                        v: h.w.to_array()[bl] / det,
                    });
                }
            }
            if h.redo != 0 {
                self.redo_closest(pk, h.redo, ray, tr, tmax, best);
            }
        }
        let s = leaf.sph_start as usize;
        for i in s..s + leaf.sph_count as usize {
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

    /// True when any primitive is hit with `0 < t < ray.tmax`.
    pub fn occluded(&self, ray: &Ray) -> bool {
        if self.nodes.is_empty() || !(ray.o.is_finite() && ray.d.is_finite()) {
            return false;
        }
        let br = BoxRay::new(ray);
        let tr = TriRay::new(ray.d);
        let pr = PacketRay::new(ray, &tr);
        let tmax = ray.tmax;
        let mut stack = [0u32; STACK];
        let mut sp = 0usize;
        let mut cur = 0u32;
        loop {
            if cur & LEAF == 0 {
                let node = &self.nodes[cur as usize];
                let (_, mut bits) = br.test(node, tmax);
                if bits != 0 {
                    let first = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    while bits != 0 {
                        let i = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        stack[sp] = node.child[i];
                        sp += 1;
                    }
                    cur = node.child[first];
                    continue;
                }
            } else if self.leaf_any(cur & !LEAF, ray, &tr, &pr) {
                return true;
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            cur = stack[sp];
        }
    }

    #[inline(always)]
    fn leaf_any(&self, li: u32, ray: &Ray, tr: &TriRay, pr: &PacketRay) -> bool {
        let leaf = self.leaves[li as usize];
        let s = leaf.tri_start as usize;
        for pk in &self.packets[s..s + leaf.tri_count as usize] {
            let h = packet_test(pk, pr, ray.tmax);
            if h.mask != 0 {
                return true;
            }
            if h.redo != 0 && self.redo_any(pk, h.redo, ray, tr) {
                return true;
            }
        }
        let s = leaf.sph_start as usize;
        self.spheres[s..s + leaf.sph_count as usize]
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

fn empty_bounds() -> [F4; 6] {
    let inf = F4::splat(f32::INFINITY);
    let ninf = F4::splat(f32::NEG_INFINITY);
    [inf, inf, inf, ninf, ninf, ninf]
}

fn set_child(n: &mut Node4, slot: usize, b: &Aabb, c: u32) {
    let vals = [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z];
    for (k, &v) in vals.iter().enumerate() {
        let mut a = n.b[k].to_array();
        a[slot] = v;
        n.b[k] = F4::new(a);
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
    /// Emits the 4-wide node for binary inner node `bi`; returns its index.
    fn inner(&self, g: &mut GeometryBvh, bi: u32) -> u32 {
        let nodes = &self.bin.nodes;
        let mut kids: Vec<u32> = nodes[bi as usize]
            .children()
            .map_or(vec![bi], |c| c.to_vec());
        // Open the largest inner child until there are 4 children.
        while kids.len() < 4 {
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
        let me = g.nodes.len() as u32;
        g.nodes.push(Node4 {
            b: empty_bounds(),
            child: [EMPTY; 4],
        });
        for (slot, &k) in kids.iter().enumerate() {
            let nd = &nodes[k as usize];
            let c = if nd.is_leaf() {
                self.leaf(g, k)
            } else {
                self.inner(g, k)
            };
            set_child(&mut g.nodes[me as usize], slot, &nd.bounds, c);
        }
        me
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
        let li = g.leaves.len() as u32;
        g.leaves.push(leaf);
        LEAF | li
    }
}
