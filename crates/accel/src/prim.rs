//! Primitive intersection routines (scalar reference versions) and the ray-origin offset.
//!
//! - Triangles: the watertight test of Woop, Benthin and Wald, "Watertight Ray/Triangle
//!   Intersection" (JCGT 2013). The ray is transformed so that it points along +z (axis permutation
//!   `kx, ky, kz` plus a shear), then the three 2D edge functions `U, V, W` are evaluated; when any is
//!   exactly zero it is recomputed in `f64`, where the products of `f32` values are exact, so the sign
//!   is exact and neighbouring triangles agree on shared edges. No back-face culling.
//!   The SIMD kernel in [`crate::bvh`] performs exactly the same `f32` operations in the same order,
//!   so its results are bit-identical to [`intersect_triangle`].
//! - Spheres: the quadratic is solved as in Haines et al., "Precision Improvements for Ray/Sphere
//!   Intersection" (Ray Tracing Gems, ch. 7): the discriminant is computed from the squared
//!   distance of the centre to the ray line (no catastrophic cancellation of `b^2 - ac`) and the
//!   roots as `c/q`, `q/a` with `q = -(b + sign(b) sqrt(disc))`.
//! - [`offset_ray_origin`]: Wächter and Binder, "A Fast and Robust Method for Avoiding
//!   Self-Intersection" (Ray Tracing Gems, ch. 6): move the point a fixed number of float ULPs along
//!   the geometric normal (a fixed distance near the origin, where ULPs are tiny), on the side of `w`.

use crate::geom::Ray;
use glam::Vec3;

/// An analytic sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub center: Vec3,
    /// Radius (> 0; spheres with a non-positive or non-finite radius are never hit).
    pub radius: f32,
}

impl Sphere {
    /// Projects a (numerically inexact) point back onto the sphere surface. Hit points on spheres
    /// should be computed this way before calling [`offset_ray_origin`], so that the offset only has
    /// to cover the rounding of this projection, not the error of `o + t d`.
    #[inline]
    pub fn reproject(&self, p: Vec3) -> Vec3 {
        let n = (p - self.center).normalize_or_zero();
        self.center + n * self.radius
    }
}

/// Per-ray constants of the watertight triangle test: axis permutation and shear.
#[derive(Clone, Copy, Debug)]
pub struct TriRay {
    /// Permuted axes; `kz` is the dominant direction axis.
    pub k: [usize; 3],
    /// Shear constants `(dx/dz, dy/dz, 1/dz)` in the permuted frame.
    pub s: [f32; 3],
}

impl TriRay {
    /// Precomputes the permutation and shear for direction `d` (Woop et al. 2013, Fig. 1).
    #[inline]
    pub fn new(d: Vec3) -> TriRay {
        let a = d.abs();
        let kz = if a.x > a.y {
            if a.x > a.z {
                0
            } else {
                2
            }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Swapping keeps the winding of the projected triangle, so the sign of `det` is stable.
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let inv = 1.0 / d[kz];
        TriRay {
            k: [kx, ky, kz],
            s: [d[kx] * inv, d[ky] * inv, inv],
        }
    }
}

/// Exact-sign 2D edge function `ax*by - ay*bx` evaluated in `f64` (products of two `f32` are exact
/// in `f64`, so only the final subtraction rounds).
#[inline]
pub(crate) fn edge_f64(ax: f32, ay: f32, bx: f32, by: f32) -> f32 {
    (ax as f64 * by as f64 - ay as f64 * bx as f64) as f32
}

/// Watertight ray/triangle intersection. Returns `(t, u, v)` with `0 < t < ray.tmax` and
/// `p = (1-u-v) p0 + u p1 + v p2`. Degenerate (zero-area in projection) triangles never hit.
#[inline]
pub fn intersect_triangle(
    ray: &Ray,
    tr: &TriRay,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
) -> Option<(f32, f32, f32)> {
    let [kx, ky, kz] = tr.k;
    let [sx, sy, sz] = tr.s;
    let a = p0 - ray.o;
    let b = p1 - ray.o;
    let c = p2 - ray.o;
    let ax = a[kx] - sx * a[kz];
    let ay = a[ky] - sy * a[kz];
    let bx = b[kx] - sx * b[kz];
    let by = b[ky] - sy * b[kz];
    let cx = c[kx] - sx * c[kz];
    let cy = c[ky] - sy * c[kz];
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        u = edge_f64(cx, cy, bx, by);
        v = edge_f64(ax, ay, cx, cy);
        w = edge_f64(bx, by, ax, ay);
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let az = sz * a[kz];
    let bz = sz * b[kz];
    let cz = sz * c[kz];
    let tt = u * az + v * bz + w * cz;
    let t = tt / det;
    // `!(t > 0)` also rejects NaN.
    if !(t > 0.0 && t < ray.tmax) {
        return None;
    }
    Some((t, v / det, w / det))
}

/// Robust ray/sphere intersection: the smallest root in `(0, tmax)`.
#[inline]
pub fn intersect_sphere(ray: &Ray, s: &Sphere) -> Option<f32> {
    let r = s.radius;
    if !(r > 0.0 && r.is_finite()) {
        return None;
    }
    let f = ray.o - s.center;
    let a = ray.d.length_squared();
    if !(a > 0.0) {
        return None;
    }
    let b = f.dot(ray.d);
    // Distance vector from the centre to the closest point of the ray line.
    let l = f - ray.d * (b / a);
    let disc = a * (r * r - l.length_squared());
    if !(disc >= 0.0) {
        return None;
    }
    let c = f.length_squared() - r * r;
    let q = -(b + disc.sqrt().copysign(b));
    // Roots t0 = c/q and t1 = q/a; sort them.
    let (t0, t1) = {
        let x0 = c / q;
        let x1 = q / a;
        if x0 <= x1 {
            (x0, x1)
        } else {
            (x1, x0)
        }
    };
    if t0 > 0.0 && t0 < ray.tmax {
        Some(t0)
    } else if t1 > 0.0 && t1 < ray.tmax {
        Some(t1)
    } else {
        None
    }
}

/// Offsets a surface point `p` with geometric normal `ng` to the side of direction `w`, so that
/// a ray from the returned point in direction `w` does not re-hit the surface it starts on
/// (Wächter and Binder 2019). The offset is a fixed number of ULPs per component along the normal,
/// and a small fixed distance for components near zero where ULPs become denormal-small.
#[inline]
pub fn offset_ray_origin(p: Vec3, ng: Vec3, w: Vec3) -> Vec3 {
    // Tuned so that grazing rays on triangles and spheres with coordinates up to 1e4 never
    // re-hit (see tests); 2^-16 relative ~ 1.5e-5, 1/32 switch-over as in the original method.
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let n = ng.normalize_or_zero();
    let n = if n.dot(w) < 0.0 { -n } else { n };
    let mut out = p;
    for i in 0..3 {
        let pi = p[i];
        let ni = n[i];
        out[i] = if pi.abs() < ORIGIN {
            pi + FLOAT_SCALE * ni
        } else {
            let of = (INT_SCALE * ni) as i32;
            // Moving the bit pattern away from zero grows |p|; towards zero shrinks it.
            let of = if pi < 0.0 { -of } else { of };
            f32::from_bits((pi.to_bits() as i32).wrapping_add(of) as u32)
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_simple_hit_and_barycentrics() {
        let r = Ray::new(Vec3::new(0.25, 0.25, -1.0), Vec3::Z, f32::INFINITY);
        let tr = TriRay::new(r.d);
        let h = intersect_triangle(&r, &tr, Vec3::ZERO, Vec3::X, Vec3::Y);
        let (t, u, v) = h.expect("must hit");
        assert!((t - 1.0).abs() < 1e-6);
        assert!((u - 0.25).abs() < 1e-6 && (v - 0.25).abs() < 1e-6);
        // Outside the triangle.
        let r2 = Ray::new(Vec3::new(0.75, 0.75, -1.0), Vec3::Z, f32::INFINITY);
        assert!(intersect_triangle(&r2, &tr, Vec3::ZERO, Vec3::X, Vec3::Y).is_none());
        // tmax excludes it.
        let r3 = Ray::new(r.o, r.d, 0.999);
        assert!(intersect_triangle(&r3, &tr, Vec3::ZERO, Vec3::X, Vec3::Y).is_none());
        // Behind the origin.
        let r4 = Ray::new(r.o, -r.d, f32::INFINITY);
        let tr4 = TriRay::new(r4.d);
        assert!(intersect_triangle(&r4, &tr4, Vec3::ZERO, Vec3::X, Vec3::Y).is_none());
    }

    #[test]
    fn degenerate_triangle_never_hits() {
        let r = Ray::new(Vec3::new(0.5, 0.0, -1.0), Vec3::Z, f32::INFINITY);
        let tr = TriRay::new(r.d);
        assert!(intersect_triangle(&r, &tr, Vec3::ZERO, Vec3::X, Vec3::X * 2.0).is_none());
        assert!(intersect_triangle(&r, &tr, Vec3::X, Vec3::X, Vec3::X).is_none());
    }

    #[test]
    fn sphere_hits_outside_and_inside() {
        let s = Sphere {
            center: Vec3::new(0.0, 0.0, 5.0),
            radius: 1.0,
        };
        let r = Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY);
        assert!((intersect_sphere(&r, &s).unwrap() - 4.0).abs() < 1e-6);
        let inside = Ray::new(s.center, Vec3::new(0.0, 0.0, -2.0), f32::INFINITY);
        assert!((intersect_sphere(&inside, &s).unwrap() - 0.5).abs() < 1e-6);
        let miss = Ray::new(Vec3::new(1.01, 0.0, 0.0), Vec3::Z, f32::INFINITY);
        assert!(intersect_sphere(&miss, &s).is_none());
        let short = Ray::new(Vec3::ZERO, Vec3::Z, 3.9);
        assert!(intersect_sphere(&short, &s).is_none());
    }

    #[test]
    fn sphere_far_away_small_is_precise() {
        // Naive b^2 - ac loses everything here: distance 1e4, radius 1e-2.
        let s = Sphere {
            center: Vec3::new(0.0, 0.0, 1.0e4),
            radius: 1.0e-2,
        };
        let r = Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY);
        let t = intersect_sphere(&r, &s).expect("hit");
        assert!((t - (1.0e4 - 1.0e-2)).abs() < 2e-3, "t = {t}");
        let grazing = Ray::new(Vec3::new(0.0099, 0.0, 0.0), Vec3::Z, f32::INFINITY);
        assert!(intersect_sphere(&grazing, &s).is_some());
    }

    #[test]
    fn offset_moves_to_side_of_w() {
        let p = Vec3::new(100.0, 0.0, -3.0);
        let n = Vec3::new(0.0, 0.0, 1.0);
        let up = offset_ray_origin(p, n, Vec3::new(1.0, 0.0, 0.1));
        let down = offset_ray_origin(p, n, Vec3::new(1.0, 0.0, -0.1));
        assert!(up.z > p.z && down.z < p.z);
        assert_eq!(up.x, p.x);
        // Near zero the fixed distance is used.
        let q = offset_ray_origin(Vec3::ZERO, n, n);
        assert_eq!(q.z, 1.0 / 65536.0);
    }
}
