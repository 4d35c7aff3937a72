//! Integration tests of the geometry BVH against brute force, watertightness on closed meshes,
//! self-intersection avoidance with `offset_ray_origin`, and degenerate inputs.

use bslc_accel::*;
use bslc_math::{warp, Frame, Pcg32, Vec3};

fn rv(rng: &mut Pcg32) -> Vec3 {
    Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32())
}

fn brute(pos: &[Vec3], tris: &[[u32; 3]], sph: &[Sphere], ray: &Ray) -> Option<Hit> {
    let tr = TriRay::new(ray.d);
    let mut best: Option<Hit> = None;
    let mut r = *ray;
    for (i, t) in tris.iter().enumerate() {
        let [a, b, c] = t.map(|k| pos[k as usize]);
        if let Some((t, u, v)) = intersect_triangle(&r, &tr, a, b, c) {
            r.tmax = t;
            best = Some(Hit {
                t,
                prim: i as u32,
                u,
                v,
            });
        }
    }
    for (i, s) in sph.iter().enumerate() {
        if let Some(t) = intersect_sphere(&r, s) {
            r.tmax = t;
            best = Some(Hit {
                t,
                prim: (tris.len() + i) as u32,
                u: 0.0,
                v: 0.0,
            });
        }
    }
    best
}

/// Closed UV sphere with shared vertices (poles are single vertices).
fn uv_sphere(c: Vec3, r: f32, nu: u32, nv: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = vec![c + Vec3::Z * r];
    for j in 1..nv {
        let th = std::f32::consts::PI * j as f32 / nv as f32;
        for i in 0..nu {
            let ph = 2.0 * std::f32::consts::PI * i as f32 / nu as f32;
            p.push(c + r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    p.push(c - Vec3::Z * r);
    let last = p.len() as u32 - 1;
    let idx = |j: u32, i: u32| 1 + (j - 1) * nu + (i % nu);
    let mut t = Vec::new();
    for i in 0..nu {
        t.push([0, idx(1, i), idx(1, i + 1)]);
        t.push([last, idx(nv - 1, i + 1), idx(nv - 1, i)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            t.push([idx(j, i), idx(j + 1, i), idx(j + 1, i + 1)]);
            t.push([idx(j, i), idx(j + 1, i + 1), idx(j, i + 1)]);
        }
    }
    (p, t)
}

/// Closed axis-aligned box `[lo, hi]`, each face an n x n grid with shared vertices along
/// face seams handled by welding (exact same coordinates).
fn grid_box(lo: Vec3, hi: Vec3, n: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p: Vec<Vec3> = Vec::new();
    let mut t = Vec::new();
    let find = |q: Vec3, p: &mut Vec<Vec3>| -> u32 {
        if let Some(i) = p.iter().position(|x| *x == q) {
            i as u32
        } else {
            p.push(q);
            p.len() as u32 - 1
        }
    };
    for axis in 0..3 {
        for side in 0..2 {
            let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut grid = vec![0u32; ((n + 1) * (n + 1)) as usize];
            for j in 0..=n {
                for i in 0..=n {
                    let mut q = Vec3::ZERO;
                    q[axis] = if side == 0 { lo[axis] } else { hi[axis] };
                    q[a1] = lo[a1] + (hi[a1] - lo[a1]) * i as f32 / n as f32;
                    q[a2] = lo[a2] + (hi[a2] - lo[a2]) * j as f32 / n as f32;
                    grid[(j * (n + 1) + i) as usize] = find(q, &mut p);
                }
            }
            for j in 0..n {
                for i in 0..n {
                    let g = |i: u32, j: u32| grid[(j * (n + 1) + i) as usize];
                    t.push([g(i, j), g(i + 1, j), g(i + 1, j + 1)]);
                    t.push([g(i, j), g(i + 1, j + 1), g(i, j + 1)]);
                }
            }
        }
    }
    (p, t)
}

fn random_scene(rng: &mut Pcg32, nt: usize, ns: usize) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<Sphere>) {
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    for i in 0..nt {
        let c = rv(rng) * 10.0;
        let size = 0.05 + rng.next_f32();
        for _ in 0..3 {
            pos.push(c + (rv(rng) - 0.5) * size);
        }
        let k = 3 * i as u32;
        tris.push([k, k + 1, k + 2]);
    }
    let sph = (0..ns)
        .map(|_| Sphere {
            center: rv(rng) * 10.0,
            radius: 0.05 + 0.5 * rng.next_f32(),
        })
        .collect();
    (pos, tris, sph)
}

fn random_ray(rng: &mut Pcg32) -> Ray {
    // Half from inside the scene, half from outside.
    let o = if rng.next_f32() < 0.5 {
        rv(rng) * 10.0
    } else {
        (rv(rng) - 0.5) * 60.0 + 5.0
    };
    let d = warp::square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
    let d = d * (0.5 + rng.next_f32()); // not unit length on purpose
    let tmax = if rng.next_f32() < 0.5 {
        f32::INFINITY
    } else {
        20.0 * rng.next_f32()
    };
    Ray::new(o, d, tmax)
}

#[test]
fn closest_and_any_hit_equal_brute_force() {
    let mut rng = Pcg32::new(1234, 5);
    for (nt, ns) in [(1, 0), (0, 1), (7, 3), (300, 20), (3000, 60)] {
        let (pos, tris, sph) = random_scene(&mut rng, nt, ns);
        let bvh = GeometryBvh::build(&pos, &tris, &sph);
        let mut portable = bvh.clone();
        portable.force_portable();
        assert_eq!(bvh.num_triangles(), nt as u32);
        let mut hits = 0;
        for _ in 0..3000 {
            let r = random_ray(&mut rng);
            let a = bvh.intersect(&r);
            // Both SIMD paths give bit-identical answers.
            assert_eq!(portable.intersect(&r), a);
            assert_eq!(portable.occluded(&r), bvh.occluded(&r));
            let b = brute(&pos, &tris, &sph, &r);
            match (a, b) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert_eq!(a.prim, b.prim, "ray {r:?}");
                    assert!((a.t - b.t).abs() <= 1e-5 * b.t, "t {} vs {}", a.t, b.t);
                    assert!((a.u - b.u).abs() <= 1e-5 && (a.v - b.v).abs() <= 1e-5);
                    assert!(a.t > 0.0 && a.t < r.tmax);
                }
                _ => panic!("bvh {a:?} vs brute {b:?} for {r:?}"),
            }
            assert_eq!(bvh.occluded(&r), b.is_some(), "occluded mismatch {r:?}");
        }
        // The scenes are dense enough that a good share of rays hit something.
        if nt >= 3000 {
            assert!(hits > 300, "only {hits} hits");
        }
    }
}

/// Every triangle twice (and every few a third time): closest hits tie everywhere, so the hit
/// chosen depends on the lane order; the AVX (packet pairs) and portable paths must agree exactly.
#[test]
fn duplicated_triangles_tie_identically_on_both_paths() {
    let mut rng = Pcg32::new(4321, 9);
    let (pos, mut tris, _) = random_scene(&mut rng, 1500, 0);
    let n = tris.len();
    for i in 0..n {
        tris.push(tris[i]);
        if i % 3 == 0 {
            let [a, b, c] = tris[i];
            tris.push([b, c, a]);
        }
    }
    let bvh = GeometryBvh::build(&pos, &tris, &[]);
    let mut portable = bvh.clone();
    portable.force_portable();
    let mut hits = 0;
    for _ in 0..4000 {
        let r = random_ray(&mut rng);
        let a = bvh.intersect(&r);
        assert_eq!(portable.intersect(&r), a, "ray {r:?}");
        assert_eq!(portable.occluded(&r), bvh.occluded(&r));
        if let Some(h) = a {
            hits += 1;
            let b = brute(&pos, &tris, &[], &r).map(|b| b.t);
            assert_eq!(Some(h.t), b, "ray {r:?}");
        }
    }
    assert!(hits > 300, "only {hits} hits");
}

#[test]
fn barycentrics_reconstruct_the_hit_point() {
    let mut rng = Pcg32::new(99, 1);
    let (pos, tris, sph) = random_scene(&mut rng, 3000, 0);
    let bvh = GeometryBvh::build(&pos, &tris, &sph);
    let mut n = 0;
    for _ in 0..2000 {
        let r = random_ray(&mut rng);
        if let Some(h) = bvh.intersect(&r) {
            let [a, b, c] = tris[h.prim as usize].map(|k| pos[k as usize]);
            let p = a * (1.0 - h.u - h.v) + b * h.u + c * h.v;
            assert!(
                (p - r.at(h.t)).length() < 1e-4 * (1.0 + r.o.length()),
                "{p} vs {}",
                r.at(h.t)
            );
            assert!(h.u >= 0.0 && h.v >= 0.0 && h.u + h.v <= 1.0 + 1e-6);
            n += 1;
        }
    }
    assert!(n > 100);
}

#[test]
fn closed_meshes_are_watertight_at_edges_and_vertices() {
    let mut rng = Pcg32::new(7, 7);
    let meshes = [
        uv_sphere(Vec3::new(0.3, -0.2, 0.1), 2.0, 37, 23),
        grid_box(Vec3::splat(-1.0), Vec3::new(2.0, 1.5, 1.0), 9),
        uv_sphere(Vec3::splat(1.0e4), 3.0, 64, 32),
        // Flat, axis-aligned faces far from the origin: exercises the conservative box test.
        grid_box(
            Vec3::new(1.0e4, -2.0e4, 5.0e3),
            Vec3::new(1.0e4 + 7.0, -2.0e4 + 3.0, 5.0e3 + 5.0),
            7,
        ),
    ];
    for (pos, tris) in &meshes {
        let bvh = GeometryBvh::build(pos, tris, &[]);
        let mut portable = bvh.clone();
        portable.force_portable();
        let center = pos.iter().fold(Vec3::ZERO, |a, &p| a + p) / pos.len() as f32;
        // Targets: every vertex and every edge midpoint, plus random points near edges.
        let mut targets: Vec<Vec3> = pos.clone();
        for t in tris {
            for e in 0..3 {
                let (a, b) = (pos[t[e] as usize], pos[t[(e + 1) % 3] as usize]);
                targets.push((a + b) * 0.5);
                let s = rng.next_f32();
                targets.push(a + (b - a) * s);
            }
        }
        for origin in [center, center + (rv(&mut rng) - 0.5) * 0.1] {
            for &q in &targets {
                let r = Ray::new(origin, q - origin, f32::INFINITY);
                assert!(
                    bvh.intersect(&r).is_some(),
                    "miss towards {q} from {origin}"
                );
                assert!(bvh.occluded(&r), "occlusion miss towards {q}");
                // Edge and vertex rays take the scalar redo path: still bit-identical.
                assert_eq!(portable.intersect(&r), bvh.intersect(&r));
                assert!(portable.occluded(&r));
            }
        }
    }
}

#[test]
fn degenerate_and_empty_scenes() {
    let bvh = GeometryBvh::build(&[], &[], &[]);
    let r = Ray::new(Vec3::ZERO, Vec3::X, f32::INFINITY);
    assert!(bvh.intersect(&r).is_none() && !bvh.occluded(&r));
    assert!(bvh.bounds().is_empty());
    // Degenerate triangles (collinear, repeated, out-of-range index, NaN vertex) and bad spheres.
    let pos = vec![
        Vec3::new(0.0, -1.0, 1.0),
        Vec3::new(0.0, 1.0, 1.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(f32::NAN, 0.0, 1.0),
        Vec3::new(0.0, 1.0, 3.0),
    ];
    let tris = vec![[0, 1, 2], [0, 0, 0], [0, 1, 17], [0, 1, 3], [0, 1, 4]];
    let sph = vec![
        Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: 0.0,
        },
        Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: f32::NAN,
        },
        Sphere {
            center: Vec3::new(0.0, 0.0, 9.0),
            radius: 1.0,
        },
    ];
    let bvh = GeometryBvh::build(&pos, &tris, &sph);
    assert_eq!(bvh.num_triangles(), 5);
    let r = Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z, f32::INFINITY);
    // Only the valid triangle 4 (plane x = 0 through z in [1, 3]) ... is parallel to the ray's
    // plane; the ray runs along x = 0, so it is edge-on and does not count as a hit; the valid
    // sphere (id 5 + 2) is hit at t = 9.
    let h = bvh.intersect(&r).expect("sphere hit");
    assert_eq!(h.prim, 7);
    assert!((h.t - 9.0).abs() < 1e-5);
    // NaN and zero-direction rays: no hit, no panic.
    for r in [
        Ray::new(Vec3::NAN, Vec3::Z, f32::INFINITY),
        Ray::new(Vec3::ZERO, Vec3::ZERO, f32::INFINITY),
        Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 1.0), f32::INFINITY),
    ] {
        assert!(bvh.intersect(&r).is_none());
        assert!(!bvh.occluded(&r));
    }
}

/// Direction at elevation `sin_el` above the plane with normal `n` (negative: below).
fn grazing_dir(rng: &mut Pcg32, n: Vec3, sin_el: f32) -> Vec3 {
    let f = Frame::from_normal(n);
    let phi = 2.0 * std::f32::consts::PI * rng.next_f32();
    let cos_el = (1.0 - sin_el * sin_el).max(0.0).sqrt();
    f.to_world(Vec3::new(cos_el * phi.cos(), cos_el * phi.sin(), sin_el))
        .normalize()
}

fn grazing_sin(rng: &mut Pcg32) -> f32 {
    // Log-uniform elevations between 1e-7 and 1e-1.
    10f32.powf(-7.0 + 6.0 * rng.next_f32())
}

#[test]
fn offset_origin_prevents_self_intersection_triangles() {
    let mut rng = Pcg32::new(2024, 3);
    for case in 0..20000 {
        let scale = [1.0f32, 100.0, 1.0e4][case % 3];
        let c = (rv(&mut rng) - 0.5) * 2.0 * scale;
        let size = 0.01 * scale.max(1.0) * (0.1 + rng.next_f32());
        let v = [0, 1, 2].map(|_| c + (rv(&mut rng) - 0.5) * size);
        let ng = (v[1] - v[0]).cross(v[2] - v[0]);
        if ng.length() < 1e-6 * size * size {
            continue;
        }
        let b = warp::square_to_uniform_triangle(rng.next_f32(), rng.next_f32());
        let p = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
        let side = if rng.next_f32() < 0.5 { 1.0 } else { -1.0 };
        let w = {
            let se = grazing_sin(&mut rng);
            grazing_dir(&mut rng, ng.normalize() * side, se)
        };
        // Rounding in `grazing_dir` can put w on the other side; then it is not a leaving ray.
        if ng.dot(w) * side <= 0.0 {
            continue;
        }
        let o = offset_ray_origin(p, ng, w);
        let r = Ray::new(o, w, f32::INFINITY);
        let hit = intersect_triangle(&r, &TriRay::new(w), v[0], v[1], v[2]);
        assert!(hit.is_none(), "case {case}: re-hit {hit:?} p={p} w={w}");
    }
}

#[test]
fn offset_origin_prevents_self_intersection_spheres() {
    let mut rng = Pcg32::new(77, 9);
    for case in 0..20000 {
        let scale = [1.0f32, 100.0, 1.0e4][case % 3];
        let s = Sphere {
            center: (rv(&mut rng) - 0.5) * 2.0 * scale,
            radius: 0.01 * scale.max(1.0) * (0.1 + 10.0 * rng.next_f32()),
        };
        let dir = warp::square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
        let p = s.reproject(s.center + dir * s.radius);
        let n = (p - s.center).normalize();
        // Leaving outwards at a grazing angle: must not re-hit.
        let w = {
            let se = grazing_sin(&mut rng);
            grazing_dir(&mut rng, n, se)
        };
        if n.dot(w) <= 0.0 {
            continue;
        }
        let o = offset_ray_origin(p, n, w);
        let hit = intersect_sphere(&Ray::new(o, w, f32::INFINITY), &s);
        assert!(
            hit.is_none(),
            "case {case}: re-hit at {hit:?}, {s:?} p={p:?} o={o:?} w={w:?} n={n:?}"
        );
        // Entering (refraction-like) at a steep angle: hits the far side at the chord length
        // 2 r sin(elevation), not at t ~ 0.
        let sin_el = 0.2 + 0.8 * rng.next_f32();
        let w = grazing_dir(&mut rng, -n, sin_el);
        let o = offset_ray_origin(p, n, w);
        let t = intersect_sphere(&Ray::new(o, w, f32::INFINITY), &s).expect("far side");
        let chord = 2.0 * s.radius * sin_el;
        assert!(
            (t - chord).abs() < 1e-3 * chord + 1e-3 * scale,
            "t {t} vs {chord}"
        );
    }
}

#[test]
fn offset_rays_leaving_convex_meshes_hit_nothing() {
    // Through the whole BVH: points on a tessellated convex mesh and on analytic spheres, rays
    // leaving outwards at grazing angles, at coordinates up to 1e4.
    let mut rng = Pcg32::new(5, 5);
    for c in [Vec3::ZERO, Vec3::new(1.0e4, -1.0e4, 5.0e3)] {
        let (pos, tris) = uv_sphere(c, 5.0, 48, 24);
        let bvh = GeometryBvh::build(&pos, &tris, &[]);
        for _ in 0..5000 {
            let t = tris[rng.next_below(tris.len() as u32) as usize];
            let v = t.map(|k| pos[k as usize]);
            let ng = (v[1] - v[0]).cross(v[2] - v[0]);
            let b = warp::square_to_uniform_triangle(rng.next_f32(), rng.next_f32());
            let p = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
            let w = {
                let se = grazing_sin(&mut rng);
                grazing_dir(&mut rng, ng.normalize(), se)
            };
            if ng.dot(w) <= 0.0 {
                continue;
            }
            let r = Ray::new(offset_ray_origin(p, ng, w), w, f32::INFINITY);
            assert!(bvh.intersect(&r).is_none() && !bvh.occluded(&r));
        }
        let sph = [Sphere {
            center: c,
            radius: 3.0,
        }];
        let bvh = GeometryBvh::build(&[], &[], &sph);
        for _ in 0..5000 {
            let d = warp::square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
            let p = sph[0].reproject(c + d * 3.0);
            let n = (p - c).normalize();
            let w = {
                let se = grazing_sin(&mut rng);
                grazing_dir(&mut rng, n, se)
            };
            if n.dot(w) <= 0.0 {
                continue;
            }
            let r = Ray::new(offset_ray_origin(p, n, w), w, f32::INFINITY);
            assert!(bvh.intersect(&r).is_none() && !bvh.occluded(&r));
        }
    }
}

#[test]
fn sphere_ids_follow_triangles() {
    let pos = vec![
        Vec3::new(-1.0, -1.0, 2.0),
        Vec3::new(1.0, -1.0, 2.0),
        Vec3::new(0.0, 1.0, 2.0),
    ];
    let tris = vec![[0, 1, 2], [0, 1, 2]];
    let sph = vec![
        Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: 1.0,
        },
        Sphere {
            center: Vec3::new(0.0, 0.0, 1.0),
            radius: 0.5,
        },
    ];
    let bvh = GeometryBvh::build(&pos, &tris, &sph);
    let r = Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY);
    let h = bvh.intersect(&r).unwrap();
    assert_eq!(h.prim, 3);
    assert!((h.t - 0.5).abs() < 1e-6);
    let r = Ray::new(Vec3::new(0.0, 0.0, 1.75), Vec3::Z, f32::INFINITY);
    let h = bvh.intersect(&r).unwrap();
    assert!(h.prim < 2 && (h.t - 0.25).abs() < 1e-6);
    assert!(bvh.occluded(&Ray::new(Vec3::ZERO, Vec3::Z, 0.6)));
    assert!(!bvh.occluded(&Ray::new(Vec3::ZERO, Vec3::Z, 0.5)));
    let b = bvh.bounds();
    assert_eq!(b.min, Vec3::new(-1.0, -1.0, 0.5));
    assert_eq!(b.max, Vec3::new(1.0, 1.0, 6.0));
}

#[test]
fn geometry_bvh_is_send_and_sync() {
    fn check<T: Send + Sync + Clone>(t: &T) -> T {
        t.clone()
    }
    let (pos, tris) = uv_sphere(Vec3::ZERO, 1.0, 8, 4);
    let bvh = check(&GeometryBvh::build(&pos, &tris, &[]));
    // Queries from several threads agree with the single-threaded answer.
    let r = Ray::new(Vec3::new(0.0, 0.0, -3.0), Vec3::Z, f32::INFINITY);
    let want = bvh.intersect(&r);
    assert!(want.is_some());
    std::thread::scope(|s| {
        let hs: Vec<_> = (0..2).map(|_| s.spawn(|| bvh.intersect(&r))).collect();
        for h in hs {
            assert_eq!(h.join().unwrap(), want);
        }
    });
}
