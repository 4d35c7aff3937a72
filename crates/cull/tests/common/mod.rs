//! Shared test/bench helpers (not public API): a deterministic median-split topology builder, a
//! random unbalanced topology builder, synthetic light-vertex clouds and lobes aimed at them.
#![allow(dead_code)]

use bslc_cull::{accept_prob, EyeLobe, TopoNode};
use bslc_math::warp::square_to_uniform_sphere;
use bslc_math::{Frame, Pcg32};
use glam::{DVec3, Vec3};

/// Median-split binary BVH topology over `points` (split the largest box extent at the median),
/// leaves of at most `leaf_max` items. Root = node 0.
pub fn median_topology(points: &[Vec3], leaf_max: usize) -> (Vec<TopoNode>, Vec<u32>) {
    let mut idx: Vec<u32> = (0..points.len() as u32).collect();
    let mut nodes = Vec::new();
    if points.is_empty() {
        return (nodes, idx);
    }
    // Explicit stack: (node slot, start, end).
    nodes.push(TopoNode::Leaf { first: 0, count: 0 });
    let mut stack = vec![(0usize, 0usize, points.len())];
    while let Some((slot, a, b)) = stack.pop() {
        if b - a <= leaf_max.max(1) {
            nodes[slot] = TopoNode::Leaf {
                first: a as u32,
                count: (b - a) as u32,
            };
            continue;
        }
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for &i in &idx[a..b] {
            lo = lo.min(points[i as usize]);
            hi = hi.max(points[i as usize]);
        }
        let ext = hi - lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = (a + b) / 2;
        idx[a..b].select_nth_unstable_by(mid - a, |&p, &q| {
            points[p as usize][axis].total_cmp(&points[q as usize][axis])
        });
        let l = nodes.len();
        nodes.push(TopoNode::Leaf { first: 0, count: 0 });
        nodes.push(TopoNode::Leaf { first: 0, count: 0 });
        nodes[slot] = TopoNode::Inner {
            left: l as u32,
            right: l as u32 + 1,
        };
        stack.push((l, a, mid));
        stack.push((l + 1, mid, b));
    }
    (nodes, idx)
}

/// Random unbalanced topology over `n` items: a random permutation, split at a uniformly random
/// count, leaves of 1..=leaf_max items (random), children stored in random order.
pub fn random_topology(n: usize, rng: &mut Pcg32, leaf_max: u32) -> (Vec<TopoNode>, Vec<u32>) {
    let mut idx: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        let j = rng.next_below(i as u32 + 1) as usize;
        idx.swap(i, j);
    }
    let mut nodes = vec![TopoNode::Leaf { first: 0, count: 0 }];
    let mut stack = vec![(0usize, 0usize, n)];
    while let Some((slot, a, b)) = stack.pop() {
        let cnt = (b - a) as u32;
        if cnt <= 1 || (cnt <= leaf_max && rng.next_below(2) == 0) {
            nodes[slot] = TopoNode::Leaf {
                first: a as u32,
                count: cnt,
            };
            continue;
        }
        let k = 1 + rng.next_below(cnt - 1) as usize;
        let l = nodes.len();
        nodes.push(TopoNode::Leaf { first: 0, count: 0 });
        nodes.push(TopoNode::Leaf { first: 0, count: 0 });
        let (left, right) = if rng.next_below(2) == 0 {
            (l, l + 1)
        } else {
            (l + 1, l)
        };
        nodes[slot] = TopoNode::Inner {
            left: left as u32,
            right: right as u32,
        };
        stack.push((left, a, a + k));
        stack.push((right, a + k, b));
    }
    (nodes, idx)
}

/// Points scattered on `planes` random square patches (side ~2–6) inside [-10, 10]³, with a small
/// fraction on a sphere shell, as a stand-in for light vertices on scene surfaces.
pub fn surface_points(n: usize, planes: usize, rng: &mut Pcg32) -> Vec<Vec3> {
    let patches: Vec<(Vec3, Frame, f32)> = (0..planes.max(1))
        .map(|_| {
            let c = Vec3::new(
                rng.next_f32() * 16.0 - 8.0,
                rng.next_f32() * 16.0 - 8.0,
                rng.next_f32() * 16.0 - 8.0,
            );
            let nrm = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
            (c, Frame::from_normal(nrm), 1.0 + 2.0 * rng.next_f32())
        })
        .collect();
    (0..n)
        .map(|i| {
            if i % 16 == 15 {
                let d = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
                return d * 9.0;
            }
            let (c, f, half) = patches[rng.next_below(patches.len() as u32) as usize];
            let u = (rng.next_f32() * 2.0 - 1.0) * half;
            let v = (rng.next_f32() * 2.0 - 1.0) * half;
            c + f.s * u + f.t * v
        })
        .collect()
}

/// A lobe at a random eye vertex whose mirror direction points at `target`, with `n·v = cos_v`.
/// Returns `None` only in degenerate draws.
pub fn lobe_aimed_at(
    rng: &mut Pcg32,
    z: Vec3,
    target: Vec3,
    alpha: f32,
    cos_v: f64,
    k_s: f32,
) -> Option<EyeLobe> {
    let (n, v) = aimed_normal_view(rng, z, target, cos_v)?;
    EyeLobe::new(z, n.as_vec3(), v.as_vec3(), alpha, k_s)
}

/// As [`lobe_aimed_at`] for an anisotropic lobe (α_u along a random tangent, α_v across it).
#[allow(clippy::too_many_arguments)]
pub fn aniso_lobe_aimed_at(
    rng: &mut Pcg32,
    z: Vec3,
    target: Vec3,
    alpha_u: f32,
    alpha_v: f32,
    cos_v: f64,
    k_s: f32,
) -> Option<EyeLobe> {
    let (n, v) = aimed_normal_view(rng, z, target, cos_v)?;
    let tangent = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
    EyeLobe::new_anisotropic(z, n.as_vec3(), tangent, v.as_vec3(), alpha_u, alpha_v, k_s)
}

/// A transmission lobe (`eta` = η_ω/η_v) at `z` with `n·v = cos_v` whose refracted direction
/// points from `z` at `target`; None beyond the critical angle or in degenerate draws.
pub fn trans_lobe_aimed_at(
    rng: &mut Pcg32,
    z: Vec3,
    target: Vec3,
    alpha: f32,
    eta: f32,
    cos_v: f64,
) -> Option<EyeLobe> {
    let t = (target.as_dvec3() - z.as_dvec3()).normalize();
    let (n, v) = refraction_pair(rng, t, eta as f64, cos_v)?;
    EyeLobe::new_transmission(
        z,
        n.as_vec3(),
        v.as_vec3(),
        alpha,
        eta,
        0.5 + rng.next_f32(),
    )
}

/// (n, v) with `n·v = cos_v` such that v refracts (Snell ratio 1/eta) into the unit direction
/// `t`; None beyond the critical angle.
pub fn refraction_pair(rng: &mut Pcg32, t: DVec3, eta: f64, cos_v: f64) -> Option<(DVec3, DVec3)> {
    let sin_v = (1.0 - cos_v * cos_v).max(0.0).sqrt();
    let sin_t = sin_v / eta;
    if !(sin_t < 1.0) {
        return None;
    }
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    let a = square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3();
    let perp = a - a.dot(t) * t;
    if perp.length_squared() < 1e-6 {
        return None;
    }
    let n = -cos_t * t + sin_t * perp.normalize();
    let lat = t - t.dot(n) * n;
    let p = if lat.length_squared() > 1e-24 {
        lat.normalize()
    } else {
        DVec3::ZERO
    };
    Some((n, cos_v * n - sin_v * p))
}

/// (n, v) with `n·v = cos_v` whose mirror direction points from `z` at `target`.
fn aimed_normal_view(rng: &mut Pcg32, z: Vec3, target: Vec3, cos_v: f64) -> Option<(DVec3, DVec3)> {
    let r = (target.as_dvec3() - z.as_dvec3()).normalize();
    // n makes angle θ with r, where cos θ = n·r = n·v.
    let th = cos_v.clamp(-1.0, 1.0).acos();
    let perp = {
        let a = square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3();
        let p = a - a.dot(r) * r;
        if p.length_squared() < 1e-6 {
            return None;
        }
        p.normalize()
    };
    let n = r * th.cos() + perp * th.sin();
    let v = 2.0 * n.dot(r) * n - r;
    Some((n, v))
}

/// Random lobe at `z` with random n and v in n's hemisphere (v's polar angle uniform in cos).
pub fn random_lobe(rng: &mut Pcg32, z: Vec3, alpha: f32) -> Option<EyeLobe> {
    let n = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
    let f = Frame::from_normal(n);
    let ct = 1e-3 + (1.0 - 1e-3) * rng.next_f32();
    let st = (1.0 - ct * ct).max(0.0).sqrt();
    let ph = 2.0 * std::f32::consts::PI * rng.next_f32();
    let v = f.to_world(Vec3::new(st * ph.cos(), st * ph.sin(), ct));
    EyeLobe::new(z, n, v, alpha, 0.5 + rng.next_f32())
}

/// `C` such that `P(z, target) = p_target` (before the cap at 1).
pub fn c_for_target(lobe: &EyeLobe, target: Vec3, p_target: f64) -> f32 {
    let d = target.as_dvec3() - lobe.z.as_dvec3();
    let q = lobe.q(d.normalize());
    (p_target * d.length_squared() / q) as f32
}

/// A query aimed at `target`: [`lobe_aimed_at`] (with k_s = 1) and the c that gives `target`
/// the acceptance weight `p_target` ([`c_for_target`]); `None` in degenerate draws.
pub fn query_aimed_at(
    rng: &mut Pcg32,
    z: Vec3,
    target: Vec3,
    alpha: f32,
    cos_v: f64,
    p_target: f64,
) -> Option<(EyeLobe, f32)> {
    let lobe = lobe_aimed_at(rng, z, target, alpha, cos_v, 1.0)?;
    let c = c_for_target(&lobe, target, p_target);
    Some((lobe, c))
}

/// Brute-force P over all points (test reference).
pub fn all_p(lobe: &EyeLobe, points: &[Vec3], c: f32) -> Vec<f32> {
    points.iter().map(|&y| accept_prob(lobe, y, c)).collect()
}

/// Uniform point in the unit ball (f64).
pub fn unit_ball(rng: &mut Pcg32) -> DVec3 {
    loop {
        let p = DVec3::new(
            rng.next_f64() * 2.0 - 1.0,
            rng.next_f64() * 2.0 - 1.0,
            rng.next_f64() * 2.0 - 1.0,
        );
        if p.length_squared() <= 1.0 {
            return p;
        }
    }
}
