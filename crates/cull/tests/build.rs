//! Glue to the shared builder: `CullBvh::build` equals `from_topology` on the converted
//! `bslc_accel::build_binary` topology, is deterministic, and rejects bad input with errors.
//! (The culling equivalence tests of `tests/equivalence.rs` also run on `CullBvh::build` trees.)

mod common;

use bslc_accel::{build_binary, Aabb};
use bslc_cull::{
    cull_build_config, topology_from_binary, CullBuildError, CullBvh, CullStats, EyeLobe,
    RandomVariant, TopoNode,
};
use bslc_math::warp::square_to_uniform_sphere;
use bslc_math::{hash_u64, Pcg32};
use common::{query_aimed_at, surface_points};
use glam::Vec3;

fn lobes(pts: &[Vec3], count: usize, seed: u64) -> Vec<(EyeLobe, f32)> {
    let mut rng = Pcg32::new(seed, 5);
    let mut out = Vec::new();
    while out.len() < count {
        let target = pts[rng.next_below(pts.len() as u32) as usize];
        let z = target + square_to_uniform_sphere(rng.next_f32(), rng.next_f32()) * 3.0;
        let alpha = [1e-2f32, 1e-3, 1e-4][out.len() % 3];
        let cos_v = 0.1 + 0.9 * rng.next_f64();
        if let Some((l, c)) = query_aimed_at(&mut rng, z, target, alpha, cos_v, 0.5) {
            if c > 0.0 && c.is_finite() {
                out.push((l, c));
            }
        }
    }
    out
}

fn accepted(bvh: &CullBvh, lobe: &EyeLobe, c: f32, key: u64) -> (Vec<(u32, u32)>, CullStats) {
    let mut out = Vec::new();
    let mut st = CullStats::default();
    bvh.cull(
        lobe,
        c,
        RandomVariant::SemiStratified,
        key,
        true,
        &mut st,
        |i, p| out.push((i, p.to_bits())),
    );
    (out, st)
}

#[test]
fn build_equals_from_topology_of_converted_shared_tree() {
    let mut rng = Pcg32::new(81, 1);
    let pts = surface_points(20_000, 6, &mut rng);
    let xi: Vec<f32> = (0..pts.len()).map(|_| rng.next_f32()).collect();
    let built = CullBvh::build(&pts, Some(&xi)).unwrap();
    let boxes: Vec<Aabb> = pts.iter().map(|&p| Aabb::from_point(p)).collect();
    let bin = build_binary(&boxes, &pts, &cull_build_config());
    let topo = topology_from_binary(&bin);
    // The conversion keeps node numbering and leaf ranges.
    assert_eq!(topo.len(), bin.nodes.len());
    for (t, n) in topo.iter().zip(&bin.nodes) {
        match (*t, n.children()) {
            (TopoNode::Inner { left, right }, Some(ch)) => assert_eq!([left, right], ch),
            (TopoNode::Leaf { first, count }, None) => {
                assert_eq!(first as usize..(first + count) as usize, n.items())
            }
            _ => panic!("node kind differs"),
        }
    }
    let manual = CullBvh::from_topology(&topo, &bin.indices, &pts, Some(&xi)).unwrap();
    assert_eq!(built.vertices(), manual.vertices());
    assert_eq!(built.node_count(), manual.node_count());
    assert_eq!(built.bounds(), manual.bounds());
    assert_eq!(built.memory_bytes(), manual.memory_bytes());
    assert!(built.has_precomputed());
    assert_eq!(built.len(), pts.len());
    // Same traversal results (bit-identical P, same order) and the build is deterministic.
    let again = CullBvh::build(&pts, Some(&xi)).unwrap();
    assert_eq!(again.vertices(), built.vertices());
    let mut total = 0;
    for (k, (l, c)) in lobes(&pts, 60, 82).iter().enumerate() {
        let key = hash_u64(&[3, k as u64]);
        let a = accepted(&built, l, *c, key);
        assert_eq!(a, accepted(&manual, l, *c, key));
        assert_eq!(a, accepted(&again, l, *c, key));
        total += a.0.len();
    }
    assert!(total > 30, "cases too trivial: {total}");
    // Memory budget of the stored BVH: ≤ 48 B per vertex (with precomputed numbers).
    let per = built.memory_bytes() as f64 / pts.len() as f64;
    assert!(per <= 48.0, "{per} B/vertex");
}

#[test]
fn build_rejects_bad_input_and_handles_empty() {
    let mut pts = vec![Vec3::ZERO, Vec3::ONE, Vec3::X];
    let e = CullBvh::build(&pts, Some(&[0.5, 0.5])).err();
    assert_eq!(e, Some(CullBuildError::BadPrecomputedXi));
    let e = CullBvh::build(&pts, Some(&[0.5, f32::NAN, 0.5])).err();
    assert_eq!(e, Some(CullBuildError::BadPrecomputedXi));
    pts[1].y = f32::NAN;
    assert_eq!(
        CullBvh::build(&pts, None).err(),
        Some(CullBuildError::NonFinitePoint { point: 1 })
    );
    pts[1].y = f32::INFINITY;
    assert_eq!(
        CullBvh::build(&pts, None).err(),
        Some(CullBuildError::NonFinitePoint { point: 1 })
    );
    let empty = CullBvh::build(&[], None).unwrap();
    assert!(empty.is_empty() && empty.node_count() == 0 && empty.bounds().is_none());
    let one = CullBvh::build(&[Vec3::new(1.0, 2.0, 3.0)], None).unwrap();
    assert_eq!(one.len(), 1);
    assert_eq!(one.node_count(), 1);
    // Coincident points (zero-area boxes everywhere) still give a valid tree over all of them.
    let same = vec![Vec3::splat(2.0); 100];
    let b = CullBvh::build(&same, None).unwrap();
    let mut idx: Vec<u32> = b.vertices().iter().map(|v| v.index).collect();
    idx.sort_unstable();
    assert_eq!(idx, (0..100).collect::<Vec<u32>>());
}
