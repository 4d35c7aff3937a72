//! docs/algorithm.md §d.5–d.6: the lobe bound `sqrt(q) ≤ ρ_E` (equality at ω = r and in the plane of
//! incidence, exactness at v = n) and the conservativeness of the stretched-space Arvo node test
//! against an exact oracle (box-constrained least squares, solved by enumerating the 27 active
//! sets), plus its false-positive rate (a performance metric, printed); the out-of-plane slab
//! bound of `Spheroid::slab_half` and the node test's use of it.

mod common;

use bslc_cull::{accept_prob, EyeLobe, NodeTest, Spheroid};
use bslc_math::warp::square_to_uniform_sphere;
use bslc_math::{Frame, Pcg32};
use common::{random_lobe, unit_ball};
use glam::{DVec3, Vec3};

const ALPHAS: [f32; 7] = [1e-4, 1e-3, 1e-2, 0.1, 0.3, 0.7, 1.0];
const COS_V: [f64; 6] = [1.0, 0.9, 0.5, 0.1, 0.01, 1e-3];

fn lobe_with(alpha: f32, cos_v: f64, rng: &mut Pcg32) -> EyeLobe {
    let (n, v) = normal_view_with(cos_v, rng);
    EyeLobe::new(Vec3::ZERO, n, v.as_vec3(), alpha, 0.5 + rng.next_f32()).unwrap()
}

/// A random normal and a view direction at `n·v = cos_v`, random azimuth.
fn normal_view_with(cos_v: f64, rng: &mut Pcg32) -> (Vec3, DVec3) {
    let n = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
    let f = Frame::from_normal(n);
    let st = (1.0 - cos_v * cos_v).max(0.0).sqrt();
    let ph = 2.0 * std::f64::consts::PI * rng.next_f64();
    let v_loc = DVec3::new(st * ph.cos(), st * ph.sin(), cos_v);
    let v = f.s.as_dvec3() * v_loc.x + f.t.as_dvec3() * v_loc.y + n.as_dvec3() * v_loc.z;
    (n, v)
}

/// Ratio sqrt(q)/ρ_E for direction ω (unit).
fn ratio(lobe: &EyeLobe, w: DVec3) -> f64 {
    lobe.q(w).sqrt() / lobe.spheroid().radial(w)
}

/// A unit direction at angle `ang` from `axis`, random azimuth.
fn perturb(axis: DVec3, ang: f64, rng: &mut Pcg32) -> DVec3 {
    let a = square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3();
    let p = (a - a.dot(axis) * axis).normalize();
    axis * ang.cos() + p * ang.sin()
}

#[test]
fn lobe_is_bounded_by_spheroid() {
    let mut rng = Pcg32::new(61, 1);
    let mut worst: f64 = 0.0;
    for &alpha in &ALPHAS {
        for &cv in &COS_V {
            for _ in 0..20 {
                let lobe = lobe_with(alpha, cv, &mut rng);
                let n = lobe.normal();
                let r = lobe.mirror();
                let check = |w: DVec3, worst: &mut f64| {
                    if w.dot(n) <= 0.0 {
                        return;
                    }
                    let x = ratio(&lobe, w);
                    assert!(x <= 1.0 + 1e-5, "α={alpha} n·v={cv}: ratio {x} at {w:?}");
                    *worst = worst.max(x);
                };
                for _ in 0..200 {
                    let w = square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3();
                    check(w, &mut worst);
                }
                for &k in &[0.1, 1.0, 10.0, 100.0] {
                    for _ in 0..50 {
                        let ang = k * alpha as f64 * rng.next_f64();
                        check(perturb(r, ang, &mut rng), &mut worst);
                    }
                }
                // Peak: equality at ω = r, and ρ_E(r) = A(1+e) = sqrt(k_s/(4π α² n·v)).
                let sph = lobe.spheroid();
                let peak = sph.a * (1.0 + sph.e);
                assert!((lobe.q(r).sqrt() / peak - 1.0).abs() < 1e-9);
                assert!((sph.radial(r) / peak - 1.0).abs() < 1e-9);
                // Plane of incidence (n, v): equality.
                let v = lobe.view();
                // (Skipped at near-normal incidence, where the plane is ill-defined in f64.)
                let tang = v - v.dot(n) * n;
                let (e1, e2) = (n, tang.normalize_or_zero());
                if tang.length() > 1e-6 {
                    for _ in 0..50 {
                        let th = (rng.next_f64() - 0.5) * std::f64::consts::PI * 0.999;
                        let w = e1 * th.cos() + e2 * th.sin();
                        let x = ratio(&lobe, w);
                        assert!(
                            (x - 1.0).abs() < 1e-7,
                            "in-plane ratio {x} α={alpha} cv={cv} th={th} w·n={}",
                            w.dot(n)
                        );
                    }
                }
            }
        }
    }
    println!("max sqrt(q)/ρ_E − 1 = {:e}", worst - 1.0);
}

/// The out-of-plane slab of `Spheroid::slab_half` (proof in `lobe.rs`): `sqrt(q(ω)) |ω·b| ≤ W`
/// for every ω, `W` matches its closed form, and for small α it is nearly attained (≥ 80 % of
/// W is reached by some direction), i.e. it really is ≈ cos θ_v · B.
#[test]
fn lobe_is_bounded_by_out_of_plane_slab() {
    let mut rng = Pcg32::new(65, 1);
    let mut used = 0;
    for &alpha in &ALPHAS {
        for &cv in &COS_V {
            for _ in 0..20 {
                let lobe = lobe_with(alpha, cv, &mut rng);
                let sph = *lobe.spheroid();
                let (n, v) = (lobe.normal(), lobe.view());
                let (a, cos_v) = (lobe.alpha(), lobe.cos_v());
                let sin_v = (1.0 - cos_v * cos_v).max(0.0).sqrt();
                let w = sph.b * (cos_v / (1.0 - a * a).sqrt() + a * sin_v / (1.0 - a * a));
                if sph.slab_half == f64::INFINITY {
                    // Only allowed when the slab would not be tighter than the spheroid.
                    assert!(
                        w >= sph.b || sin_v <= 1e-6,
                        "α={alpha} cv={cv}: slab unused"
                    );
                    continue;
                }
                used += 1;
                assert!((sph.slab_half / w - 1.0).abs() < 1e-12);
                let b = sph.slab_normal;
                assert!(b.dot(n).abs() < 1e-9 && b.dot(v).abs() < 1e-9);
                let f = |om: DVec3| {
                    if om.dot(n) <= 0.0 {
                        0.0
                    } else {
                        lobe.q(om).sqrt() * om.dot(b).abs()
                    }
                };
                let mut best: f64 = 0.0;
                let ut = (v - v.dot(n) * n).normalize_or_zero();
                for k in 0..3000 {
                    let om = if k < 1000 {
                        square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3()
                    } else {
                        // Half vectors near n, mostly out of the plane of incidence.
                        let th = a * 4.0 * rng.next_f64() / (1.0 - a * a).max(1e-3).sqrt();
                        let ph = std::f64::consts::FRAC_PI_2 + (rng.next_f64() - 0.5) * 0.6;
                        let h =
                            (ut * (th.sin() * ph.cos()) + b * (th.sin() * ph.sin())) + n * th.cos();
                        let h = h.normalize();
                        (2.0 * v.dot(h) * h - v).normalize()
                    };
                    let x = f(om);
                    assert!(
                        x <= w * (1.0 + 1e-9),
                        "α={alpha} cv={cv}: {x} > W = {w} at {om:?}"
                    );
                    best = best.max(x);
                }
                if alpha <= 1e-2 && cv >= 0.1 {
                    assert!(best >= 0.8 * w, "α={alpha} cv={cv}: max {best} vs W {w}");
                }
            }
        }
    }
    assert!(used > 300, "{used}");
}

#[test]
fn spheroid_is_exact_at_normal_incidence() {
    let mut rng = Pcg32::new(62, 1);
    for &alpha in &ALPHAS {
        let lobe = lobe_with(alpha, 1.0, &mut rng);
        for _ in 0..2000 {
            let w = square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3();
            if w.dot(lobe.normal()) <= 0.0 {
                continue;
            }
            let x = ratio(&lobe, w);
            assert!((x - 1.0).abs() < 1e-7, "α={alpha}: ratio {x}");
        }
        // Near the peak too.
        for _ in 0..500 {
            let w = perturb(lobe.mirror(), alpha as f64 * 3.0 * rng.next_f64(), &mut rng);
            if w.dot(lobe.normal()) > 0.0 {
                assert!((ratio(&lobe, w) - 1.0).abs() < 1e-7);
            }
        }
    }
}

#[test]
fn accepted_vertices_lie_in_the_scaled_spheroid() {
    // Direct check of the consequence used by culling: ξ < P(z, y) ⇒ y ∈ E(sqrt(C/ξ)).
    let mut rng = Pcg32::new(63, 1);
    let mut inside_count = 0;
    for k in 0..2000 {
        let alpha = ALPHAS[k % 5];
        let Some(lobe) = random_lobe(&mut rng, Vec3::ZERO, alpha) else {
            continue;
        };
        let sph = *lobe.spheroid();
        let xi = rng.next_f32().max(1e-6);
        let c = 10f32.powf(rng.next_f32() * 4.0 - 2.0);
        let s = (c as f64 / xi as f64).sqrt();
        for _ in 0..50 {
            // Points inside 1.2·E(s) and nearby.
            let u = unit_ball(&mut rng) * 1.2;
            let y = sph.focus
                + s * (sph.axis * sph.a * (u.x + sph.e)
                    + sph.t1 * sph.b * u.y
                    + sph.t2 * sph.b * u.z);
            let y = y.as_vec3();
            if xi < accept_prob(&lobe, y, c) {
                inside_count += 1;
                assert!(
                    sph.contains(s * (1.0 + 1e-6), y.as_dvec3()),
                    "α={alpha} accepted outside"
                );
                assert!(
                    sph.in_slab(s * (1.0 + 1e-6), y.as_dvec3()),
                    "α={alpha} accepted outside the slab"
                );
            }
        }
    }
    assert!(inside_count > 1000, "{inside_count}");
}

#[test]
fn vertex_pre_test_never_rejects_an_accepted_vertex() {
    // `NodeTest::point_may_accept(y, ξ)` (used by the culled traversal to skip the evaluation of
    // P at most leaf vertices) must be true whenever ξ < P(z, y), including points in the thin
    // shell around the scaled spheroid, far from the origin (f32 rounding of z and y) and at
    // α = 1e-4; and it must reject most points clearly outside, or it would be useless.
    let mut rng = Pcg32::new(64, 1);
    let (mut accepted, mut rejected_outside, mut outside) = (0usize, 0usize, 0usize);
    for k in 0..3000 {
        let alpha = ALPHAS[k % 5];
        let off = if k % 3 == 0 {
            Vec3::new(3.0e3, -1.0e3, 2.0e3)
        } else {
            Vec3::ZERO
        };
        let Some(lobe) = random_lobe(&mut rng, off, alpha) else {
            continue;
        };
        let sph = *lobe.spheroid();
        let xi = if k % 50 == 0 {
            0.0
        } else {
            rng.next_f32().max(1e-7)
        };
        let c = 10f32.powf(rng.next_f32() * 4.0 - 2.0);
        let test = NodeTest::new(&sph, c);
        let s = (c as f64 / xi.max(1e-7) as f64).sqrt();
        for j in 0..40 {
            // Half the points in a shell 0.99–1.01 of E(s) (where rounding matters), the rest in
            // 1.5·E(s).
            let mut u = unit_ball(&mut rng);
            if j % 2 == 0 {
                u = u.normalize() * (0.99 + 0.02 * rng.next_f64());
            } else {
                u *= 1.5;
            }
            let y = sph.focus
                + s * (sph.axis * sph.a * (u.x + sph.e)
                    + sph.t1 * sph.b * u.y
                    + sph.t2 * sph.b * u.z);
            let y = y.as_vec3();
            let may = test.point_may_accept(y, xi);
            if xi < accept_prob(&lobe, y, c) {
                accepted += 1;
                assert!(may, "α={alpha} k={k}: accepted vertex pre-rejected");
            }
            if u.length() > 1.2 {
                outside += 1;
                rejected_outside += usize::from(!may);
            }
        }
    }
    assert!(accepted > 5000, "{accepted}");
    // Points beyond 1.2·E(s) are outside E(s(1 + margin)) and must be rejected (exactly those
    // with ξ > 0; ξ = 0 accepts everything).
    assert!(
        rejected_outside as f64 > 0.95 * outside as f64,
        "{rejected_outside}/{outside}"
    );
}

/// Exact squared distance in test space from the sphere centre to the image of the box
/// (min over u ∈ [-1,1]³ of |g + Mh u|²), by active-set enumeration with QR least squares.
fn exact_dist2(sph: &Spheroid, s: f64, lo: DVec3, hi: DVec3) -> f64 {
    let c = (lo + hi) * 0.5;
    let h = (hi - lo) * 0.5;
    let g = sph.to_test_space(c) - DVec3::new(s * sph.e, 0.0, 0.0);
    let col = |j: usize| {
        let mut e = DVec3::ZERO;
        e[j] = h[j];
        DVec3::new(
            e.dot(sph.axis) / sph.a,
            e.dot(sph.t1) / sph.b,
            e.dot(sph.t2) / sph.b,
        )
    };
    let cols = [col(0), col(1), col(2)];
    let mut best = f64::INFINITY;
    for pat in 0..27 {
        // Each coordinate: 0 → −1, 1 → +1, 2 → free.
        let code = [pat % 3, (pat / 3) % 3, pat / 9];
        let mut rhs = -g;
        let mut free = Vec::new();
        let mut u = [0.0f64; 3];
        for j in 0..3 {
            match code[j] {
                0 => u[j] = -1.0,
                1 => u[j] = 1.0,
                _ => free.push(j),
            }
            if code[j] != 2 {
                rhs -= cols[j] * u[j];
            }
        }
        // Modified Gram–Schmidt QR of the free columns; skip degenerate (zero-extent) ones.
        let mut q: Vec<DVec3> = Vec::new();
        let mut rmat = [[0.0f64; 3]; 3];
        let mut ok = true;
        for (a, &j) in free.iter().enumerate() {
            let mut w = cols[j];
            for (b, qb) in q.iter().enumerate() {
                rmat[b][a] = qb.dot(w);
                w -= *qb * rmat[b][a];
            }
            let nn = w.length();
            if nn.is_nan() || nn <= 1e-300 {
                ok = false;
                break;
            }
            rmat[a][a] = nn;
            q.push(w / nn);
        }
        if !ok {
            continue;
        }
        let qt: Vec<f64> = q.iter().map(|qb| qb.dot(rhs)).collect();
        let k = free.len();
        let mut sol = [0.0f64; 3];
        for a in (0..k).rev() {
            let mut t = qt[a];
            for b in a + 1..k {
                t -= rmat[a][b] * sol[b];
            }
            sol[a] = t / rmat[a][a];
        }
        if sol[..k].iter().any(|x| x.abs() > 1.0 + 1e-12) {
            continue;
        }
        for (a, &j) in free.iter().enumerate() {
            u[j] = sol[a].clamp(-1.0, 1.0);
        }
        let r = g + cols[0] * u[0] + cols[1] * u[1] + cols[2] * u[2];
        best = best.min(r.length_squared());
    }
    best
}

/// A random roulette query: C log-uniform in [1e-2, 1e2], a node minimum m, the scale
/// s = sqrt(C/m) and the node test.
fn random_query(rng: &mut Pcg32, sph: &Spheroid) -> (f32, f32, f64, NodeTest) {
    let c = 10f32.powf(rng.next_f32() * 4.0 - 2.0);
    let m = rng.next_f32().max(1e-7);
    let s = (c as f64 / m as f64).sqrt();
    (c, m, s, NodeTest::new(sph, c))
}

/// Box half-extents log-uniform over `decades` decades below 1, per axis.
fn log_extents(rng: &mut Pcg32, decades: f64) -> DVec3 {
    DVec3::new(
        10f64.powf(-decades * rng.next_f64()),
        10f64.powf(-decades * rng.next_f64()),
        10f64.powf(-decades * rng.next_f64()),
    )
}

/// The 8 corners of the box `[lo, hi]` and `interior` uniform points inside it.
fn box_points(rng: &mut Pcg32, lo: Vec3, hi: Vec3, interior: usize) -> Vec<DVec3> {
    (0..8 + interior)
        .map(|i| {
            let t = if i < 8 {
                DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64)
            } else {
                DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64())
            };
            lo.as_dvec3() + (hi - lo).as_dvec3() * t
        })
        .collect()
}

#[test]
fn node_test_is_conservative_and_reports_false_positives() {
    let mut rng = Pcg32::new(64, 1);
    let (mut exact_miss, mut false_pos, mut hits) = (0u64, 0u64, 0u64);
    for k in 0..6000 {
        let alpha = ALPHAS[k % 5];
        let z = (square_to_uniform_sphere(rng.next_f32(), rng.next_f32()) * 5.0).as_dvec3();
        let Some(lobe) = random_lobe(&mut rng, z.as_vec3(), alpha) else {
            continue;
        };
        let sph = *lobe.spheroid();
        let (_, m, s, test) = random_query(&mut rng, &sph);
        // A box around a point of the scaled region [−1.5, 1.5]-ball in test space, extents
        // log-uniform from 1e-4 to 1 of the semi-major axis.
        let u = unit_ball(&mut rng) * 1.5;
        let centre = sph.focus
            + s * (sph.axis * sph.a * (u.x + sph.e) + sph.t1 * sph.b * u.y + sph.t2 * sph.b * u.z);
        let ext = log_extents(&mut rng, 4.0) * (s * sph.a);
        let lo = (centre - ext).as_vec3();
        let hi = (centre + ext).as_vec3();
        let got = test.intersects(lo, hi, m);
        let d2 = exact_dist2(&sph, s, lo.as_dvec3(), hi.as_dvec3());
        // Sampled-point oracle: corners and random interior points.
        let sampled_inside = box_points(&mut rng, lo, hi, 24)
            .iter()
            .any(|&p| sph.contains(s, p) && sph.in_slab(s, p));
        // Exact box–slab test (the slab bounds the acceptance region too, see lobe.rs).
        let (cb, hb) = ((lo + hi).as_dvec3() * 0.5, (hi - lo).as_dvec3() * 0.5);
        let meets_slab = (sph.slab_normal.dot(cb - sph.focus)).abs()
            - sph.slab_normal.abs().dot(hb)
            <= s * sph.slab_half;
        if sampled_inside {
            assert!(
                d2 <= s * s * (1.0 + 1e-9),
                "oracle disagrees with sampled point"
            );
        }
        if (d2 <= s * s && meets_slab) || sampled_inside {
            hits += 1;
            assert!(got, "false negative: α={alpha} s={s} d²={d2} s²={}", s * s);
        } else {
            exact_miss += 1;
            if got {
                false_pos += 1;
            }
        }
    }
    assert!(
        hits > 1000 && exact_miss > 1000,
        "hits {hits}, misses {exact_miss}"
    );
    let fp = false_pos as f64 / exact_miss as f64;
    println!("node test: {hits} intersecting, {exact_miss} disjoint, false-positive rate {fp:.4}");
    // Performance sanity bound, not a correctness property.
    assert!(fp < 0.5, "false-positive rate {fp}");
}

// ---------------------------------------------------------------------------------------------
// Anisotropic lobes (docs/algorithm.md §b.8) and transmission lobes (§b.9).

/// (α_u, α_v) pairs: ratios up to 100 either way, down to α = 1e-4 and up to α = 1.
const ANISO: [(f32, f32); 8] = [
    (1e-4, 1e-2),
    (1e-2, 1e-4),
    (1e-3, 1e-2),
    (0.1, 1e-3),
    (0.01, 1.0),
    (0.3, 0.03),
    (1e-4, 3e-4),
    (0.5, 0.05),
];

/// η_ω/η_v of the transmission tests: into and out of glass, water and diamond.
const ETAS: [f32; 6] = [1.5, 1.0 / 1.5, 1.33, 1.0 / 1.33, 2.4, 1.0 / 2.4];
/// GGX α of the transmission tests (α_max = 0.15 is the default cap).
const T_ALPHAS: [f32; 4] = [1e-4, 1e-3, 1e-2, 0.15];

/// An anisotropic lobe at the origin with random n, `n·v = cos_v` and a random tangent.
fn aniso_lobe_with(au: f32, av: f32, cos_v: f64, rng: &mut Pcg32) -> EyeLobe {
    let (n, v) = normal_view_with(cos_v, rng);
    let tangent = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
    let ks = 0.5 + rng.next_f32();
    EyeLobe::new_anisotropic(Vec3::ZERO, n, tangent, v.as_vec3(), au, av, ks).unwrap()
}

/// A transmission lobe at the origin with random n and `n·v = cos_v` (None beyond the critical
/// angle or where the bound is not defined).
fn trans_lobe_with(alpha: f32, eta: f32, cos_v: f64, rng: &mut Pcg32) -> Option<EyeLobe> {
    let (n, v) = normal_view_with(cos_v, rng);
    EyeLobe::new_transmission(Vec3::ZERO, n, v.as_vec3(), alpha, eta, 0.5 + rng.next_f32())
}

/// Test case `k` of the anisotropic (even k) or transmission (odd k) family.
fn mixed_lobe(k: usize, rng: &mut Pcg32) -> Option<EyeLobe> {
    let cv = COS_V[(k / 2) % COS_V.len()];
    if k.is_multiple_of(2) {
        let (au, av) = ANISO[(k / 2) % ANISO.len()];
        Some(aniso_lobe_with(au, av, cv, rng))
    } else {
        let eta = ETAS[(k / 2) % ETAS.len()];
        let alpha = T_ALPHAS[(k / 7) % T_ALPHAS.len()];
        trans_lobe_with(alpha, eta, cv, rng)
    }
}

/// Refraction of v (unit, on n's side of the microfacet h) through h with Snell ratio
/// `r` = η_v/η_ω; None at total internal reflection.
fn refract(v: DVec3, h: DVec3, r: f64) -> Option<DVec3> {
    let ci = v.dot(h);
    let ct2 = 1.0 - r * r * (1.0 - ci * ci);
    (ct2 > 0.0).then(|| (-r * v + (r * ci - ct2.sqrt()) * h).normalize())
}

/// Directions of a lobe's core and fringe: half vectors with slopes (α_u x, α_v y) about n,
/// (x, y) uniform in [−k, k]², reflected about (or refracted through) them; plus uniform ones.
fn lobe_directions(lobe: &EyeLobe, rng: &mut Pcg32, count: usize) -> Vec<DVec3> {
    let (s, t) = lobe.tangent();
    let (n, v) = (lobe.normal(), lobe.view());
    let (au, av) = lobe.alpha_uv();
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        if i % 5 == 0 {
            out.push(square_to_uniform_sphere(rng.next_f32(), rng.next_f32()).as_dvec3());
            continue;
        }
        let k = [0.3, 1.0, 3.0, 30.0][i % 4];
        let x = (2.0 * rng.next_f64() - 1.0) * k * au;
        let y = (2.0 * rng.next_f64() - 1.0) * k * av;
        let h = (s * x + t * y + n).normalize();
        if lobe.is_transmission() {
            out.extend(refract(v, h, 1.0 / lobe.eta()));
        } else {
            out.push((2.0 * v.dot(h) * h - v).normalize());
        }
    }
    out
}

/// The oracle: q is the anisotropic GGX NDF (α_u along the lobe's s, α_v along t) over
/// 4 n·v, times k_s, computed independently from the normalised half vector; α_u = α_v gives
/// exactly the isotropic lobe.
#[test]
fn anisotropic_q_is_the_ggx_ndf() {
    let mut rng = Pcg32::new(71, 1);
    for &(au, av) in &ANISO {
        for &cv in &COS_V {
            let lobe = aniso_lobe_with(au, av, cv, &mut rng);
            let (s, t) = lobe.tangent();
            let (n, v) = (lobe.normal(), lobe.view());
            let r = lobe.mirror();
            let ks = lobe.q(r) * 4.0 * std::f64::consts::PI * (au as f64) * (av as f64) * cv;
            for w in lobe_directions(&lobe, &mut rng, 500) {
                if w.dot(n) <= 0.0 {
                    assert_eq!(lobe.q(w), 0.0);
                    continue;
                }
                let h = (v + w).normalize();
                let (x, y, z) = (h.dot(s) / au as f64, h.dot(t) / av as f64, h.dot(n));
                let d = 1.0
                    / (std::f64::consts::PI
                        * au as f64
                        * av as f64
                        * (x * x + y * y + z * z).powi(2));
                let q = ks * d / (4.0 * cv);
                assert!(
                    (lobe.q(w) / q - 1.0).abs() < 1e-9,
                    "({au}, {av}) cv={cv}: q {} vs {q}",
                    lobe.q(w)
                );
            }
        }
    }
    // Isotropic input: the very same lobe as EyeLobe::new.
    let (n, v) = (Vec3::new(0.1, 0.2, 0.9), Vec3::new(0.5, -0.1, 0.7));
    let a = EyeLobe::new(Vec3::ONE, n, v, 1e-3, 0.7).unwrap();
    let b = EyeLobe::new_anisotropic(Vec3::ONE, n, Vec3::X, v, 1e-3, 1e-3, 0.7).unwrap();
    assert_eq!(a.spheroid(), b.spheroid());
    let w = a.mirror();
    assert_eq!(a.q(w).to_bits(), b.q(w).to_bits());
    // A tangent parallel to n is rejected, not silently replaced.
    assert!(
        EyeLobe::new_anisotropic(Vec3::ZERO, Vec3::Z, Vec3::Z, Vec3::Z, 1e-3, 1e-2, 1.0).is_none()
    );
}

/// The transmission oracle: for half vectors h sampled about n, ω = refract(v, h) (Snell, built
/// independently) has q(ω) = k_t D(h) (v·h)|ω·h| r² / (n·v (r v·h − |ω·h|)²), r = 1/η — Walter
/// et al.'s BTDF (radiance mode) times |n·ω| with F = G = 1; q = 0 on v's side; beyond the
/// critical angle there is no lobe.
#[test]
fn transmission_q_is_the_ggx_btdf() {
    let mut rng = Pcg32::new(75, 1);
    let mut checked = 0;
    for &eta in &ETAS {
        for &alpha in &T_ALPHAS {
            for &cv in &COS_V {
                let Some(lobe) = trans_lobe_with(alpha, eta, cv, &mut rng) else {
                    // Only beyond the critical angle (leaving the denser medium).
                    let sin_v = (1.0 - cv * cv).sqrt();
                    assert!(eta < 1.0 && sin_v * (1.0 / eta as f64) >= 0.5, "{eta} {cv}");
                    continue;
                };
                let (n, v) = (lobe.normal(), lobe.view());
                // The lobe's n·v (the f32 inputs round the requested cv).
                let cv = lobe.cos_v();
                let (r, a2) = (1.0 / eta as f64, (alpha as f64).powi(2));
                let h0 = n;
                let ct0 = (1.0 - r * r * (1.0 - cv * cv)).sqrt();
                let d0 = 1.0 / (std::f64::consts::PI * a2);
                let f0 = cv * ct0 * r * r / (cv * (r * cv - ct0).powi(2));
                let kt = lobe.q(refract(v, h0, r).unwrap()) / (d0 * f0);
                for w in lobe_directions(&lobe, &mut rng, 400) {
                    if w.dot(n) >= 0.0 {
                        assert_eq!(lobe.q(w), 0.0);
                        continue;
                    }
                    // The generalized half vector of (v, ω), oriented to n.
                    let mut h = (v + eta as f64 * w).normalize();
                    if h.dot(n) < 0.0 {
                        h = -h;
                    }
                    let (ci, co) = (v.dot(h), w.dot(h));
                    if !(ci > 0.0 && co < 0.0) {
                        assert_eq!(lobe.q(w), 0.0);
                        continue;
                    }
                    // (sin² θ_h from the tangential part: no 1 − cos² cancellation.)
                    let c = h.dot(n);
                    let st2 = (h - c * n).length_squared();
                    let d = a2 / (std::f64::consts::PI * (a2 * c * c + st2).powi(2));
                    let q = kt * d * ci * (-co) * r * r / (cv * (r * ci + co).powi(2));
                    assert!(
                        (lobe.q(w) / q - 1.0).abs() < 1e-9,
                        "η={eta} α={alpha} cv={cv}: q {} vs {q}",
                        lobe.q(w)
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}

/// The bounds of §b.8 and §b.9 against the exact lobe over random frames (α ratios up to 100,
/// η into and out of dense media, views down to n·v = 1e-3): every point sqrt(q(ω)) ω of the
/// polar plot lies in the region; anisotropic lobes also attain their peak exactly and, when
/// narrow, have slabs that are tight (some direction reaches a good fraction of each half-width:
/// three distinct extents that follow the lobe, not the isotropic spheroid of α_M in disguise).
#[test]
fn anisotropic_and_transmission_lobes_are_bounded() {
    let mut rng = Pcg32::new(72, 1);
    let (mut worst_slab, mut trans_lobes): (f64, usize) = (0.0, 0);
    let mut tight = Vec::new();
    for k in 0..2 * ANISO.len() * COS_V.len() * 6 {
        let Some(lobe) = mixed_lobe(k, &mut rng) else {
            continue;
        };
        let sph = *lobe.spheroid();
        let z = sph.focus;
        let (mut best1, mut best2): (f64, f64) = (0.0, 0.0);
        for w in lobe_directions(&lobe, &mut rng, 1500) {
            let x = lobe.q(w).sqrt();
            if x == 0.0 {
                continue;
            }
            assert!(
                sph.in_region(1.0 + 1e-7, z + w * x),
                "case {k} (transmission {}): lobe point outside the region",
                lobe.is_transmission()
            );
            if !lobe.is_transmission() {
                let r1 = x * w.dot(sph.slab_normal).abs() / sph.slab_half;
                let r2 = x * w.dot(sph.slab2_normal).abs() / sph.slab2_half;
                worst_slab = worst_slab.max(r1.max(r2));
                best1 = best1.max(r1);
                best2 = best2.max(r2);
            }
        }
        if lobe.is_transmission() {
            trans_lobes += 1;
            continue;
        }
        assert!(sph.slab_half.is_finite() && sph.slab2_half.is_finite());
        let peak = sph.a * (1.0 + sph.e);
        assert!((lobe.q(lobe.mirror()).sqrt() / peak - 1.0).abs() < 1e-9);
        let (au, av) = lobe.alpha_uv();
        if au.max(av) <= 1e-2 && lobe.cos_v() >= 0.1 {
            tight.push((best1, best2));
            assert!(
                best1 >= 0.2 && best2 >= 0.4,
                "({au}, {av}): slabs loose: {best1} {best2}"
            );
        }
    }
    assert!(
        trans_lobes > 100 && tight.len() > 20,
        "{trans_lobes} {}",
        tight.len()
    );
    let m1 = tight.iter().map(|t| t.0).sum::<f64>() / tight.len() as f64;
    let m2 = tight.iter().map(|t| t.1).sum::<f64>() / tight.len() as f64;
    println!(
        "max slab ratio = {worst_slab}; mean attained fraction of W₁ {m1:.3}, of W₂ {m2:.3} \
         (narrow anisotropic lobes); {trans_lobes} transmission lobes inside their region"
    );
}

/// Transmission peak and tightness: sqrt(q) at the refracted direction against the region's
/// extent along it (the spheroid's A(1 + e)); printed, and bounded so that the region is a
/// needle along the lobe rather than a ball.
#[test]
fn transmission_region_is_a_needle() {
    let mut rng = Pcg32::new(76, 1);
    for &eta in &ETAS {
        for &alpha in &[1e-4f32, 1e-3, 1e-2] {
            let Some(lobe) = trans_lobe_with(alpha, eta, 0.8, &mut rng) else {
                continue;
            };
            let sph = *lobe.spheroid();
            let peak = lobe.q(sph.axis).sqrt();
            let len = sph.a * (1.0 + sph.e);
            let ratio = peak / len;
            println!(
                "η={eta:.3} α={alpha}: peak/extent {ratio:.3}, width/extent {:.2e}, tail ball/extent {:.2e}",
                sph.b / len,
                sph.ball / len
            );
            assert!(ratio > 0.1 && ratio <= 1.0 + 1e-9, "{ratio}");
            assert!(sph.b / len < 20.0 * alpha as f64 && sph.ball / len < 10.0 * alpha as f64);
        }
    }
}

/// The consequence used by culling: ξ < P(z, y) ⇒ y in the scaled region, and the vertex
/// pre-test never rejects an accepted vertex (anisotropic and transmission lobes).
#[test]
fn anisotropic_and_transmission_accepted_vertices_lie_in_the_scaled_region() {
    let mut rng = Pcg32::new(73, 1);
    let mut accepted = [0usize; 2];
    for k in 0..3200 {
        let Some(lobe) = mixed_lobe(k, &mut rng) else {
            continue;
        };
        let sph = *lobe.spheroid();
        let xi = rng.next_f32().max(1e-7);
        let c = 10f32.powf(rng.next_f32() * 4.0 - 2.0);
        let test = NodeTest::new(&sph, c);
        let s = (c as f64 / xi as f64).sqrt();
        for w in lobe_directions(&lobe, &mut rng, 60) {
            // A point at a random fraction of the lobe's radius in direction ω (most accepted),
            // and one just beyond it.
            let x = lobe.q(w).sqrt() * s;
            for f in [rng.next_f64(), 0.999, 1.001] {
                let y = (w * x * f).as_vec3();
                if xi < accept_prob(&lobe, y, c) {
                    accepted[k % 2] += 1;
                    let yd = y.as_dvec3();
                    assert!(sph.in_region(s * (1.0 + 1e-6), yd), "case {k}: outside");
                    assert!(test.point_may_accept(y, xi), "case {k}: pre-rejected");
                }
            }
        }
    }
    assert!(accepted[0] > 20_000 && accepted[1] > 10_000, "{accepted:?}");
}

/// Node test against the exact acceptance region: a box that contains a point y with
/// ξ = m < P(z, y) (sampled: corners and interior points) must pass and meet the bounding region;
/// boxes exactly disjoint from it (spheroid by the distance oracle, slabs and half-space by
/// projection, ball by distance) must mostly fail (false-positive rate printed, with the share of
/// them that the spheroid alone would let through).
#[test]
fn anisotropic_and_transmission_node_test_is_conservative() {
    let mut rng = Pcg32::new(74, 1);
    let (mut hits, mut misses, mut fp, mut sph_pass) = (0u64, 0u64, 0u64, 0u64);
    for k in 0..12000 {
        let Some(lobe) = mixed_lobe(k, &mut rng) else {
            continue;
        };
        let sph = *lobe.spheroid();
        let (c, m, s, test) = random_query(&mut rng, &sph);
        // Box around a point at up to 1.5× the lobe radius in a lobe direction, half of them
        // shifted off the lobe by up to the spheroid's minor semi-axis (inside the spheroid but
        // mostly off the slabs); extents log-uniform from 1e-5 to 1 of a tenth of the peak radius.
        let dirs = lobe_directions(&lobe, &mut rng, 2);
        let Some(&w) = dirs.last() else { continue };
        let rad = lobe.q(sph.axis).sqrt() * s;
        let shift = if k % 4 < 2 {
            unit_ball(&mut rng) * (s * sph.b)
        } else {
            DVec3::ZERO
        };
        let centre = sph.focus + w * (lobe.q(w).sqrt() * s * 1.5 * rng.next_f64()) + shift;
        let ext = log_extents(&mut rng, 5.0) * (rad * 0.1);
        let (lo, hi) = ((centre - ext).as_vec3(), (centre + ext).as_vec3());
        let got = test.intersects(lo, hi, m);
        let accepted_inside = box_points(&mut rng, lo, hi, 40)
            .iter()
            .any(|&p| m < accept_prob(&lobe, p.as_vec3(), c));
        // Exact disjointness from the bounding region.
        let (cb, hb) = (
            (lo + hi).as_dvec3() * 0.5 - sph.focus,
            (hi - lo).as_dvec3() * 0.5,
        );
        let meets = |nrm: DVec3, half: f64| nrm.dot(cb).abs() - nrm.abs().dot(hb) <= s * half;
        let meets_sph = exact_dist2(&sph, s, lo.as_dvec3(), hi.as_dvec3()) <= s * s;
        let core = meets_sph
            && meets(sph.slab_normal, sph.slab_half)
            && meets(sph.slab2_normal, sph.slab2_half);
        let ball_d = (cb.abs() - hb).max(DVec3::ZERO).length();
        let in_half = sph.halfspace.dot(cb) - sph.halfspace.abs().dot(hb) <= 0.0;
        let disjoint = !((core || ball_d <= s * sph.ball) && in_half);
        if accepted_inside {
            hits += 1;
            assert!(got, "case {k}: box with an accepted point culled");
            assert!(!disjoint, "case {k}: accepted point outside the bound");
        } else if disjoint {
            misses += 1;
            fp += u64::from(got);
            sph_pass += u64::from(meets_sph);
        }
    }
    assert!(hits > 1000 && misses > 1000, "hits {hits}, misses {misses}");
    let fpr = fp as f64 / misses as f64;
    println!(
        "node test: {hits} boxes with accepted points (all passed), {misses} outside the \
         bounding region: false-positive rate {fpr:.3}; {:.3} of those meet the spheroid",
        sph_pass as f64 / misses as f64
    );
    assert!(fpr < 0.5, "{fpr}");
}
