//! docs/algorithm.md §d.3–d.4: hierarchical culling accepts exactly the brute-force set.
//!
//! * precomputed numbers: `cull(Precomputed)` = {y : ξ_y < P(z, y)} for random z, v, α (down to
//!   1e-4, including grazing v) and C;
//! * on-the-fly numbers (counter-based RNG): the culled traversal, the visit-all traversal and the
//!   brute force over the numbers reported by `assign` accept identical sets with identical P.
//!
//! Both run on median-split topologies and on the shared SAH builder's tree (`CullBvh::build`).
//! These are exact (bit-level) comparisons; they also assert that the cases are non-trivial (many
//! vertices accepted overall) and that culling actually skips nodes.

mod common;

use bslc_cull::{CullBvh, CullStats, EyeLobe, RandomVariant};
use bslc_math::warp::square_to_uniform_sphere;
use bslc_math::{hash_u64, Pcg32};
use common::{
    aniso_lobe_aimed_at, c_for_target, lobe_aimed_at, median_topology, random_lobe, surface_points,
    trans_lobe_aimed_at,
};
use glam::Vec3;

struct Case {
    lobe: EyeLobe,
    c: f32,
}

const ALPHAS: [f32; 5] = [0.3, 1e-1, 1e-2, 1e-3, 1e-4];
const COS_V: [f64; 5] = [1.0, 0.7, 0.2, 0.02, 1e-3];

/// (α_u, α_v) of the anisotropic cases (docs/algorithm.md §b.8): ratios up to 100 either way.
const ANISO: [(f32, f32); 5] = [
    (1e-4, 1e-2),
    (1e-2, 1e-4),
    (1e-3, 1e-1),
    (0.3, 0.03),
    (1e-4, 1e-3),
];

/// η_ω/η_v of the transmission cases (docs/algorithm.md §b.9).
const ETAS: [f32; 4] = [1.5, 1.0 / 1.5, 1.33, 1.0 / 2.4];

/// Which lobes [`cases_of`] aims.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Isotropic,
    /// (α_u, α_v) from [`ANISO`].
    Anisotropic,
    /// Rough-dielectric transmission with η from [`ETAS`].
    Transmission,
}

fn cases(points: &[Vec3], count: usize, seed: u64) -> Vec<Case> {
    cases_of(points, count, seed, Kind::Isotropic)
}

/// Random cases with lobes of `kind` (isotropic: α from [`ALPHAS`]).
fn cases_of(points: &[Vec3], count: usize, seed: u64, kind: Kind) -> Vec<Case> {
    let mut rng = Pcg32::new(seed, 3);
    let mut out = Vec::new();
    // Lobes that do not exist (transmission beyond the critical angle) move on to the next
    // parameters, so that no case index can repeat forever.
    let mut missing = 0;
    while out.len() < count {
        let k = out.len() + missing;
        let alpha = ALPHAS[k % ALPHAS.len()];
        let target = points[rng.next_below(points.len() as u32) as usize];
        let dir = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
        let z = target + dir * (0.5 + 10.0 * rng.next_f32());
        let lobe = if k % 7 == 6 {
            // Unaimed random lobe: mostly misses everything.
            random_lobe(&mut rng, z, alpha)
        } else {
            let cos_v = COS_V[(k / ALPHAS.len()) % COS_V.len()];
            let ks = 0.5 + rng.next_f32();
            match kind {
                Kind::Anisotropic => {
                    let (au, av) = ANISO[(k / 3) % ANISO.len()];
                    aniso_lobe_aimed_at(&mut rng, z, target, au, av, cos_v, ks)
                }
                Kind::Transmission => {
                    let eta = ETAS[(k / 3) % ETAS.len()];
                    trans_lobe_aimed_at(&mut rng, z, target, alpha.min(0.15), eta, cos_v)
                }
                Kind::Isotropic => lobe_aimed_at(&mut rng, z, target, alpha, cos_v, ks),
            }
        };
        let Some(lobe) = lobe else {
            missing += usize::from(kind == Kind::Transmission);
            continue;
        };
        // P at the target log-uniform in [1e-3, 1e3] (capped at 1 for the target itself).
        let p_target = 10f64.powf(rng.next_f64() * 6.0 - 3.0);
        let c = c_for_target(&lobe, target, p_target);
        if !(c > 0.0 && c.is_finite()) {
            continue;
        }
        out.push(Case { lobe, c });
    }
    out
}

/// `leaf_max = 0` means the shared SAH builder ([`CullBvh::build`]); otherwise a median-split
/// topology with leaves of ≤ `leaf_max`.
fn build(n: usize, leaf_max: usize, seed: u64, xi: Option<&[f32]>) -> (CullBvh, Vec<Vec3>) {
    let mut rng = Pcg32::new(seed, 1);
    let pts = surface_points(n, 5, &mut rng);
    if leaf_max == 0 {
        return (CullBvh::build(&pts, xi).unwrap(), pts);
    }
    let (nodes, idx) = median_topology(&pts, leaf_max);
    (CullBvh::from_topology(&nodes, &idx, &pts, xi).unwrap(), pts)
}

fn run(
    bvh: &CullBvh,
    case: &Case,
    v: RandomVariant,
    key: u64,
    cull: bool,
) -> (Vec<(u32, u32)>, CullStats) {
    let mut out = Vec::new();
    let mut stats = CullStats::default();
    bvh.cull(&case.lobe, case.c, v, key, cull, &mut stats, |i, p| {
        out.push((i, p.to_bits()))
    });
    (out, stats)
}

/// Asserts that `accepted` (from a traversal) is exactly the brute-force set of `case` with the
/// per-vertex numbers `xi`: the same vertices with bit-identical P. Returns its size.
fn assert_brute_force(
    bvh: &CullBvh,
    case: &Case,
    xi: &[f32],
    accepted: &[(u32, u32)],
    what: &str,
) -> usize {
    let mut want = Vec::new();
    bvh.brute_force(
        &case.lobe,
        case.c,
        |i| xi[i as usize],
        |i, p| want.push((i, p.to_bits())),
    );
    let mut got = accepted.to_vec();
    got.sort_unstable();
    want.sort_unstable();
    assert_eq!(
        got,
        want,
        "{what}: α = {}, C = {}",
        case.lobe.alpha(),
        case.c
    );
    got.len()
}

#[test]
fn precomputed_culling_equals_brute_force() {
    let n = 3000;
    let mut rng = Pcg32::new(17, 2);
    let xi: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
    let mut total_accepted = 0usize;
    let mut culled_cases = 0usize;
    let mut count = 0usize;
    for (b, leaf_max) in [1usize, 4, 8, 0].into_iter().enumerate() {
        let (bvh, _pts) = build(n, leaf_max, 100 + b as u64, Some(&xi));
        let pts: Vec<Vec3> = bvh
            .vertices()
            .iter()
            .map(|v| Vec3::from_array(v.pos))
            .collect();
        for case in cases(&pts, 150, 200 + b as u64) {
            let (got, stats) = run(&bvh, &case, RandomVariant::Precomputed, 0, true);
            total_accepted += assert_brute_force(&bvh, &case, &xi, &got, "precomputed");
            count += 1;
            if (stats.nodes_visited as usize) < bvh.node_count() / 2 {
                culled_cases += 1;
            }
        }
    }
    assert!(
        total_accepted > 2000,
        "cases too trivial: {total_accepted} accepted"
    );
    assert!(
        culled_cases * 2 > count,
        "culling rarely skipped nodes: {culled_cases}/{count}"
    );
}

#[test]
fn on_the_fly_culled_equals_visit_all_equals_brute_force() {
    let n = 3000;
    let mut total_accepted = 0usize;
    for (b, leaf_max) in [1usize, 8, 0].into_iter().enumerate() {
        let (bvh, _) = build(n, leaf_max, 300 + b as u64, None);
        let pts: Vec<Vec3> = bvh
            .vertices()
            .iter()
            .map(|v| Vec3::from_array(v.pos))
            .collect();
        for (k, case) in cases(&pts, 120, 400 + b as u64).iter().enumerate() {
            for v in [
                RandomVariant::SemiStratified,
                RandomVariant::NonStratifiedF32,
                RandomVariant::NonStratifiedF64,
            ] {
                let key = hash_u64(&[b as u64, k as u64]);
                let (culled, s1) = run(&bvh, case, v, key, true);
                let (all, s2) = run(&bvh, case, v, key, false);
                assert_eq!(
                    culled,
                    all,
                    "{v:?} α = {} C = {}",
                    case.lobe.alpha(),
                    case.c
                );
                assert_eq!(s2.nodes_visited as usize, bvh.node_count());
                assert_eq!(s2.vertices_tested as usize, n);
                assert!(s1.nodes_visited <= s2.nodes_visited);
                let mut xs = vec![f32::NAN; n];
                bvh.assign(v, key, |_, _| {}, |i, x| xs[i as usize] = x);
                total_accepted += assert_brute_force(&bvh, case, &xs, &culled, &format!("{v:?}"));
            }
        }
    }
    assert!(
        total_accepted > 2000,
        "cases too trivial: {total_accepted} accepted"
    );
}

/// Anisotropic lobes (α ratios up to 100, grazing views) and transmission lobes (into and out
/// of dense media): precomputed and on-the-fly culled traversals accept exactly the
/// brute-force set, and culling skips nodes.
#[test]
fn anisotropic_and_transmission_culled_equals_brute_force() {
    let n = 3000;
    let mut rng = Pcg32::new(19, 2);
    let xi: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
    let (mut total, mut culled_cases, mut count) = (0usize, 0usize, 0usize);
    for (b, leaf_max) in [4usize, 0].into_iter().enumerate() {
        let (bvh, _) = build(n, leaf_max, 500 + b as u64, Some(&xi));
        let pts: Vec<Vec3> = bvh
            .vertices()
            .iter()
            .map(|v| Vec3::from_array(v.pos))
            .collect();
        let mut all = cases_of(&pts, 150, 600 + b as u64, Kind::Anisotropic);
        all.extend(cases_of(&pts, 150, 700 + b as u64, Kind::Transmission));
        for (k, case) in all.iter().enumerate() {
            let (got, stats) = run(&bvh, case, RandomVariant::Precomputed, 0, true);
            total += assert_brute_force(&bvh, case, &xi, &got, "anisotropic precomputed");
            count += 1;
            if (stats.nodes_visited as usize) < bvh.node_count() / 2 {
                culled_cases += 1;
            }
            let key = hash_u64(&[7, b as u64, k as u64]);
            let (culled, _) = run(&bvh, case, RandomVariant::SemiStratified, key, true);
            let (all, _) = run(&bvh, case, RandomVariant::SemiStratified, key, false);
            assert_eq!(culled, all, "anisotropic semi-stratified case {k}");
            let mut xs = vec![f32::NAN; n];
            bvh.assign(
                RandomVariant::SemiStratified,
                key,
                |_, _| {},
                |i, x| xs[i as usize] = x,
            );
            total += assert_brute_force(&bvh, case, &xs, &culled, "anisotropic semi-stratified");
        }
    }
    assert!(total > 4000, "cases too trivial: {total} accepted");
    assert!(
        culled_cases * 2 > count,
        "culling rarely skipped nodes: {culled_cases}/{count}"
    );
}

/// Heavy tier: 1e5 vertices, many more cases (run with `--ignored`).
#[test]
#[ignore = "long: culled = brute force on a 1e5-vertex cache (~30 s)"]
fn heavy_equivalence_large_cache() {
    let n = 100_000;
    let mut rng = Pcg32::new(77, 2);
    let xi: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
    let (bvh, _) = build(n, 8, 900, Some(&xi));
    let pts: Vec<Vec3> = bvh
        .vertices()
        .iter()
        .map(|v| Vec3::from_array(v.pos))
        .collect();
    let mut total = 0usize;
    for (k, case) in cases(&pts, 1500, 901).iter().enumerate() {
        let (got, _) = run(&bvh, case, RandomVariant::Precomputed, 0, true);
        let accepted = assert_brute_force(&bvh, case, &xi, &got, &format!("precomputed case {k}"));
        let key = hash_u64(&[9, k as u64]);
        let (a, _) = run(&bvh, case, RandomVariant::SemiStratified, key, true);
        let (b, _) = run(&bvh, case, RandomVariant::SemiStratified, key, false);
        assert_eq!(a, b, "semi-stratified case {k}");
        total += accepted;
    }
    assert!(total > 10_000, "{total}");
}

#[test]
fn equivalence_far_from_origin() {
    // Scene offset by ~1e4: f32 positions have ~1e-3 spacing there, lobes at α = 1e-4 are ~1e-3
    // wide at distance 10, so rounding of z and y matters; the f64 test must stay exact.
    let n = 3000;
    let mut rng = Pcg32::new(31, 2);
    let off = Vec3::new(1.0e4, -3.0e3, 5.0e3);
    let pts: Vec<Vec3> = surface_points(n, 5, &mut rng)
        .into_iter()
        .map(|p| p + off)
        .collect();
    let xi: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
    let (nodes, idx) = median_topology(&pts, 4);
    let bvh = CullBvh::from_topology(&nodes, &idx, &pts, Some(&xi)).unwrap();
    let mut total = 0usize;
    for case in cases(&pts, 200, 32) {
        let (got, _) = run(&bvh, &case, RandomVariant::Precomputed, 0, true);
        total += assert_brute_force(&bvh, &case, &xi, &got, "far from the origin");
    }
    assert!(total > 500, "{total}");
}
