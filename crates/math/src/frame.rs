//! Orthonormal shading frames.
//!
//! The basis is built with the branchless construction of Duff et al. 2017, "Building an Orthonormal
//! Basis, Revisited" (JCGT 6(1)), which is continuous except at n.z = -1 exactly and has no
//! precision collapse near the poles.

use glam::Vec3;

/// An orthonormal frame (s, t, n); `n` is the local +z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub s: Vec3,
    pub t: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// Frame around a unit normal `n`.
    #[inline]
    pub fn from_normal(n: Vec3) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    /// Frame with normal `n` whose first tangent is the projection of `dpdu` (for anisotropic BSDFs
    /// and texture-aligned frames). Falls back to [`Frame::from_normal`] when `dpdu` is degenerate.
    #[inline]
    pub fn from_normal_tangent(n: Vec3, dpdu: Vec3) -> Frame {
        let s = dpdu - n * n.dot(dpdu);
        let len2 = s.length_squared();
        if !(len2 > 1e-12) {
            return Frame::from_normal(n);
        }
        let s = s / len2.sqrt();
        Frame {
            s,
            t: n.cross(s),
            n,
        }
    }

    /// World → local.
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }

    /// Local → world.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Pcg32;
    use crate::warp::square_to_uniform_sphere;

    #[test]
    fn frames_are_orthonormal_and_round_trip() {
        let mut rng = Pcg32::new(7, 1);
        let mut dirs: Vec<Vec3> = (0..10_000)
            .map(|_| square_to_uniform_sphere(rng.next_f32(), rng.next_f32()))
            .collect();
        dirs.extend([
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.0, 1e-7, -1.0).normalize(),
        ]);
        for n in dirs {
            let f = Frame::from_normal(n);
            for (a, b) in [(f.s, f.t), (f.s, f.n), (f.t, f.n)] {
                assert!(a.dot(b).abs() < 1e-5, "not orthogonal for n = {n:?}");
            }
            for v in [f.s, f.t, f.n] {
                assert!((v.length() - 1.0).abs() < 1e-5);
            }
            // right-handed: s × t = n
            assert!((f.s.cross(f.t) - f.n).length() < 1e-5);
            let w = Vec3::new(0.3, -0.5, 0.8).normalize();
            assert!((f.to_world(f.to_local(w)) - w).length() < 1e-5);
            assert!((f.to_local(n) - Vec3::Z).length() < 1e-5);
        }
    }
}
