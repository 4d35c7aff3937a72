//! docs/algorithm.md §d.10 (the parts owned by culling) and construction edge cases: P = 0 below the
//! tangent plane, P = 1 at d = 0, empty BVH, a single vertex (acceptance frequency = P),
//! topology validation errors, empty subtrees, degenerate deep trees (stack bound), collapse,
//! determinism, callback order (slot order, also on random unbalanced trees), memory per vertex.

mod common;

use bslc_cull::{
    accept_prob, CullBuildError, CullBvh, CullStats, EyeLobe, RandomVariant, TopoNode,
};
use bslc_math::{hash_u64, Pcg32};
use common::{
    c_for_target, median_topology, query_aimed_at, random_lobe, random_topology, surface_points,
};
use glam::Vec3;

const VARIANTS: [RandomVariant; 3] = [
    RandomVariant::SemiStratified,
    RandomVariant::NonStratifiedF32,
    RandomVariant::NonStratifiedF64,
];

fn accepted(
    bvh: &CullBvh,
    lobe: &EyeLobe,
    c: f32,
    v: RandomVariant,
    key: u64,
    cull: bool,
) -> Vec<u32> {
    let mut out = Vec::new();
    let mut st = CullStats::default();
    bvh.cull(lobe, c, v, key, cull, &mut st, |i, _| out.push(i));
    out.sort_unstable();
    out
}

#[test]
fn below_tangent_plane_is_never_accepted() {
    let lobe = EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::new(0.0, 0.6, 0.8), 0.01, 1.0).unwrap();
    let mut rng = Pcg32::new(3, 3);
    let pts: Vec<Vec3> = (0..500)
        .map(|i| {
            let p = Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, -rng.next_f32());
            // Some exactly on the plane.
            if i % 5 == 0 {
                Vec3::new(p.x, p.y, 0.0)
            } else {
                p
            }
        })
        .collect();
    for &y in &pts {
        assert_eq!(accept_prob(&lobe, y, f32::INFINITY), 0.0);
        assert_eq!(accept_prob(&lobe, y, 1e30), 0.0);
    }
    let (nodes, idx) = median_topology(&pts, 4);
    let bvh = CullBvh::from_topology(&nodes, &idx, &pts, None).unwrap();
    for v in VARIANTS {
        for cull in [true, false] {
            assert!(accepted(&bvh, &lobe, f32::INFINITY, v, 1, cull).is_empty());
        }
    }
}

#[test]
fn zero_distance_gives_probability_one() {
    let z = Vec3::new(1.0, 2.0, 3.0);
    let lobe = EyeLobe::new(z, Vec3::Z, Vec3::new(0.6, 0.0, 0.8), 1e-4, 1.0).unwrap();
    for c in [1e-30f32, 1e-3, 1.0, 1e30, f32::INFINITY] {
        assert_eq!(accept_prob(&lobe, z, c), 1.0);
    }
    // A tiny step into the upper hemisphere along the mirror direction: C q/d² is huge.
    let y = z + Vec3::new(-0.6, 0.0, 0.8) * 1e-5;
    assert_eq!(accept_prob(&lobe, y, 1e-6), 1.0);
    // C ≤ 0 or NaN never accepts.
    assert_eq!(accept_prob(&lobe, z, 0.0), 0.0);
    assert_eq!(accept_prob(&lobe, z, f32::NAN), 0.0);
    // A vertex at z is accepted by every variant and every key.
    let pts = vec![z, z + Vec3::X * 50.0, z - Vec3::Z * 3.0];
    let (nodes, idx) = median_topology(&pts, 1);
    let bvh = CullBvh::from_topology(&nodes, &idx, &pts, None).unwrap();
    for v in VARIANTS {
        for key in 0..200 {
            assert!(accepted(&bvh, &lobe, 1e-6, v, key, true).contains(&0));
        }
    }
}

#[test]
fn empty_bvh_accepts_nothing() {
    let lobe = EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::Z, 0.1, 1.0).unwrap();
    for bvh in [
        CullBvh::from_topology(&[], &[], &[], None).unwrap(),
        CullBvh::from_topology(&[TopoNode::Leaf { first: 0, count: 0 }], &[], &[], None).unwrap(),
        CullBvh::default(),
    ] {
        assert!(bvh.is_empty());
        assert_eq!(bvh.node_count(), 0);
        assert_eq!(bvh.bounds(), None);
        let mut st = CullStats::default();
        bvh.cull(
            &lobe,
            f32::INFINITY,
            RandomVariant::SemiStratified,
            0,
            false,
            &mut st,
            |_, _| panic!("accepted from an empty BVH"),
        );
        assert_eq!(st, CullStats::default());
    }
}

#[test]
fn single_vertex_is_accepted_with_probability_p() {
    let lobe = EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::new(0.0, 0.6, 0.8), 0.1, 1.0).unwrap();
    let y = Vec3::new(0.0, -0.6, 0.8) * 2.0 + Vec3::X * 0.05;
    let pts = [y];
    let bvh =
        CullBvh::from_topology(&[TopoNode::Leaf { first: 0, count: 1 }], &[0], &pts, None).unwrap();
    let c = c_for_target(&lobe, y, 0.3);
    let p = accept_prob(&lobe, y, c) as f64;
    assert!((p - 0.3).abs() < 1e-5);
    let m = 40_000u64;
    for v in VARIANTS {
        let hits = (0..m)
            .filter(|&k| !accepted(&bvh, &lobe, c, v, k, true).is_empty())
            .count() as f64;
        // Binomial: sd = sqrt(m p (1-p)); 4σ.
        let sd = (m as f64 * p * (1.0 - p)).sqrt();
        assert!(
            (hits - m as f64 * p).abs() < 4.0 * sd,
            "{v:?}: {hits} vs {}",
            m as f64 * p
        );
    }
}

#[test]
fn invalid_topologies_are_rejected() {
    let pts = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let leaf = |first, count| TopoNode::Leaf { first, count };
    let inner = |left, right| TopoNode::Inner { left, right };
    let e = |n: &[TopoNode], i: &[u32], p: &[Vec3]| CullBvh::from_topology(n, i, p, None).err();
    assert_eq!(
        e(&[inner(1, 5), leaf(0, 1)], &[0], &pts),
        Some(CullBuildError::ChildOutOfRange { node: 0 })
    );
    assert_eq!(
        e(&[inner(1, 1), leaf(0, 1)], &[0], &pts),
        Some(CullBuildError::NodeReused { node: 1 })
    );
    assert_eq!(
        e(&[inner(0, 1), leaf(0, 1)], &[0], &pts),
        Some(CullBuildError::NodeReused { node: 0 })
    );
    assert_eq!(
        e(&[leaf(1, 3)], &[0, 1, 2], &pts),
        Some(CullBuildError::LeafRangeOutOfBounds { node: 0 })
    );
    assert_eq!(
        e(&[leaf(0, 2)], &[0, 7], &pts),
        Some(CullBuildError::PointIndexOutOfRange { slot: 1 })
    );
    assert_eq!(
        e(&[inner(1, 2), leaf(0, 1), leaf(1, 1)], &[2, 2], &pts),
        Some(CullBuildError::DuplicatePoint { point: 2 })
    );
    assert_eq!(
        e(
            &[leaf(0, 2)],
            &[0, 1],
            &[Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)]
        ),
        Some(CullBuildError::NonFinitePoint { point: 1 })
    );
    assert_eq!(
        CullBvh::from_topology(&[leaf(0, 1)], &[0], &pts, Some(&[0.5])).err(),
        Some(CullBuildError::BadPrecomputedXi)
    );
    // Display is informative.
    assert!(CullBuildError::NodeReused { node: 4 }
        .to_string()
        .contains("node 4"));
}

#[test]
fn empty_subtrees_and_collapse_do_not_change_precomputed_results() {
    let mut rng = Pcg32::new(8, 8);
    let pts = surface_points(700, 3, &mut rng);
    let xi: Vec<f32> = (0..pts.len()).map(|_| rng.next_f32()).collect();
    let (mut nodes, idx) = median_topology(&pts, 2);
    // Graft empty leaves: replace the root by Inner{empty, Inner{old root, empty}}.
    let old_root = nodes[0];
    let n = nodes.len() as u32;
    nodes.push(old_root);
    nodes.push(TopoNode::Leaf { first: 0, count: 0 });
    nodes.push(TopoNode::Inner {
        left: n,
        right: n + 3,
    });
    nodes.push(TopoNode::Leaf { first: 0, count: 0 });
    nodes[0] = TopoNode::Inner {
        left: n + 1,
        right: n + 2,
    };
    let grafted = CullBvh::from_topology_with(&nodes, &idx, &pts, Some(&xi), 0).unwrap();
    let (plain_nodes, _) = median_topology(&pts, 2);
    let plain = CullBvh::from_topology_with(&plain_nodes, &idx, &pts, Some(&xi), 0).unwrap();
    assert_eq!(grafted.node_count(), plain.node_count());
    let collapsed = CullBvh::from_topology_with(&plain_nodes, &idx, &pts, Some(&xi), 8).unwrap();
    assert!(collapsed.node_count() < plain.node_count());
    let mut total = 0;
    for k in 0..100u64 {
        let target = pts[(k * 7) as usize % pts.len()];
        let z = target + Vec3::new(1.0, 2.0, -0.5) * (0.3 + k as f32 * 0.05);
        let alpha = [1e-2, 1e-3, 1e-4][k as usize % 3];
        let Some((lobe, c)) = query_aimed_at(&mut rng, z, target, alpha, 0.5, 2.0) else {
            continue;
        };
        let a = accepted(&plain, &lobe, c, RandomVariant::Precomputed, 0, true);
        assert_eq!(
            a,
            accepted(&grafted, &lobe, c, RandomVariant::Precomputed, 0, true)
        );
        assert_eq!(
            a,
            accepted(&collapsed, &lobe, c, RandomVariant::Precomputed, 0, true)
        );
        total += a.len();
    }
    assert!(total > 50, "{total}");
}

#[test]
fn degenerate_chain_topology_keeps_the_stack_bounded() {
    // A chain: every inner node has one single-item leaf and the rest (depth 5000).
    let n = 5000u32;
    let mut rng = Pcg32::new(9, 9);
    let pts = surface_points(n as usize, 2, &mut rng);
    let xi: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
    let mut nodes = Vec::new();
    for i in 0..n - 1 {
        let base = nodes.len() as u32;
        // Alternate the side of the big child so the relayout has to swap.
        if i % 2 == 0 {
            nodes.push(TopoNode::Inner {
                left: base + 1,
                right: base + 2,
            });
        } else {
            nodes.push(TopoNode::Inner {
                left: base + 2,
                right: base + 1,
            });
        }
        nodes.push(TopoNode::Leaf { first: i, count: 1 });
    }
    nodes.push(TopoNode::Leaf {
        first: n - 1,
        count: 1,
    });
    let idx: Vec<u32> = (0..n).collect();
    let bvh = CullBvh::from_topology_with(&nodes, &idx, &pts, Some(&xi), 0).unwrap();
    assert_eq!(bvh.len(), n as usize);
    let mut total = 0;
    for k in 0..50u64 {
        let Some(lobe) = random_lobe(&mut rng, pts[k as usize * 13], 0.05) else {
            continue;
        };
        let c = 1e-2 * (k + 1) as f32;
        for v in VARIANTS.iter().copied().chain([RandomVariant::Precomputed]) {
            let a = accepted(&bvh, &lobe, c, v, k, true);
            assert_eq!(a, accepted(&bvh, &lobe, c, v, k, false));
            total += a.len();
        }
        let mut want = Vec::new();
        bvh.brute_force(&lobe, c, |i| xi[i as usize], |i, _| want.push(i));
        want.sort_unstable();
        assert_eq!(
            accepted(&bvh, &lobe, c, RandomVariant::Precomputed, 0, true),
            want
        );
    }
    assert!(total > 0);
}

#[test]
fn results_are_deterministic_per_key() {
    let mut rng = Pcg32::new(10, 1);
    let pts = surface_points(5000, 4, &mut rng);
    let (nodes, idx) = median_topology(&pts, 4);
    let bvh = CullBvh::from_topology(&nodes, &idx, &pts, None).unwrap();
    let target = pts[100];
    let (lobe, c) = query_aimed_at(&mut rng, target + Vec3::ONE, target, 0.02, 0.7, 20.0).unwrap();
    let a = accepted(&bvh, &lobe, c, RandomVariant::SemiStratified, 42, true);
    assert!(a.len() > 3);
    assert_eq!(
        a,
        accepted(&bvh, &lobe, c, RandomVariant::SemiStratified, 42, true)
    );
    let differs = (0..10u64)
        .filter(|&k| {
            accepted(
                &bvh,
                &lobe,
                c,
                RandomVariant::SemiStratified,
                hash_u64(&[k]),
                true,
            ) != a
        })
        .count();
    assert!(differs >= 9, "keys do not decorrelate: {differs}/10");
    // The P reported to the callback is bit-identical to accept_prob.
    let mut st = CullStats::default();
    bvh.cull(
        &lobe,
        c,
        RandomVariant::SemiStratified,
        42,
        true,
        &mut st,
        |i, p| {
            assert_eq!(
                p.to_bits(),
                accept_prob(&lobe, pts[i as usize], c).to_bits()
            );
        },
    );
    assert_eq!(st.accepted as usize, a.len());
}

#[test]
fn accepted_vertices_are_reported_in_slot_order() {
    // The traversal expands the next pending node early ("pairing"); leaves must still be reached
    // depth-first, i.e. `on_accept` sees increasing slots, with and without culling. Random
    // unbalanced trees (deep, irregular stacks) and the SAH tree; many accepted per query.
    let mut total = 0usize;
    for seed in 0..5u64 {
        let mut rng = Pcg32::new(300 + seed, 1);
        let n = 4000;
        let pts = surface_points(n, 3, &mut rng);
        let bvh = if seed == 4 {
            CullBvh::build(&pts, None).unwrap()
        } else {
            let (nodes, idx) = random_topology(n, &mut rng, 6);
            CullBvh::from_topology(&nodes, &idx, &pts, None).unwrap()
        };
        let mut slot_of = vec![0u32; n];
        for (sl, v) in bvh.vertices().iter().enumerate() {
            slot_of[v.index as usize] = sl as u32;
        }
        for k in 0..20u64 {
            let target = pts[rng.next_below(n as u32) as usize];
            let z = target + Vec3::new(0.5, 1.0, -0.7) * (1.0 + 0.2 * k as f32);
            let alpha = [1e-1, 1e-2, 1e-3][k as usize % 3];
            let Some((lobe, c)) = query_aimed_at(&mut rng, z, target, alpha, 0.6, 50.0) else {
                continue;
            };
            for v in VARIANTS {
                for cull in [true, false] {
                    let mut slots = Vec::new();
                    bvh.cull(
                        &lobe,
                        c,
                        v,
                        hash_u64(&[seed, k]),
                        cull,
                        &mut CullStats::default(),
                        |i, _| slots.push(slot_of[i as usize]),
                    );
                    assert!(
                        slots.windows(2).all(|w| w[0] < w[1]),
                        "seed {seed} query {k} {v:?} cull={cull}: not in slot order"
                    );
                    total += slots.len();
                }
            }
        }
    }
    assert!(total > 2000, "cases too trivial: {total}");
}

#[test]
fn memory_per_vertex() {
    let mut rng = Pcg32::new(11, 1);
    let pts = surface_points(100_000, 4, &mut rng);
    for leaf in [1usize, 2, 4, 8] {
        let (nodes, idx) = median_topology(&pts, leaf);
        let bvh = CullBvh::from_topology(&nodes, &idx, &pts, None).unwrap();
        let per = bvh.memory_bytes() as f64 / bvh.len() as f64;
        println!(
            "leaf ≤ {leaf}: {per:.1} bytes/vertex ({} nodes)",
            bvh.node_count()
        );
        // 16 B per vertex + 64 B per inner node; with the default collapse (leaves of up to 4
        // items) a median split has about N/3 inner nodes (≈ 21 B per vertex).
        assert!(per <= 48.0, "leaf {leaf}: {per} bytes/vertex");
    }
}
