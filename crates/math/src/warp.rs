//! Warps from the unit square to sampling domains, each with its density (and inverse where the
//! renderer needs one). Densities are per unit solid angle for directions and per unit area for
//! points.

use crate::{INV_PI, PI};
use glam::{Vec2, Vec3};

/// Uniform direction on the unit sphere. Density: 1/(4π).
#[inline]
pub fn square_to_uniform_sphere(u1: f32, u2: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = crate::safe_sqrt(1.0 - z * z);
    let phi = 2.0 * PI * u2;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Density of [`square_to_uniform_sphere`].
pub const UNIFORM_SPHERE_PDF: f32 = 0.25 * INV_PI;

/// Uniform point on the unit disk by Shirley–Chiu's concentric map (low distortion).
#[inline]
pub fn square_to_concentric_disk(u1: f32, u2: f32) -> Vec2 {
    let a = 2.0 * u1 - 1.0;
    let b = 2.0 * u2 - 1.0;
    if a == 0.0 && b == 0.0 {
        return Vec2::ZERO;
    }
    let (r, phi) = if a * a > b * b {
        (a, (PI / 4.0) * (b / a))
    } else {
        (b, PI / 2.0 - (PI / 4.0) * (a / b))
    };
    Vec2::new(r * phi.cos(), r * phi.sin())
}

/// Cosine-weighted direction on the +z hemisphere (Malley's method). Density: cos θ / π.
#[inline]
pub fn square_to_cosine_hemisphere(u1: f32, u2: f32) -> Vec3 {
    let p = square_to_concentric_disk(u1, u2);
    let z = crate::safe_sqrt(1.0 - p.length_squared());
    Vec3::new(p.x, p.y, z)
}

/// Density of [`square_to_cosine_hemisphere`] for a local direction `w`.
#[inline]
pub fn cosine_hemisphere_pdf(w: Vec3) -> f32 {
    w.z.max(0.0) * INV_PI
}

/// Uniform direction in the cone around +z with cos(half angle) = `cos_max`.
/// Density: 1 / (2π (1 − cos_max)).
#[inline]
pub fn square_to_uniform_cone(u1: f32, u2: f32, cos_max: f32) -> Vec3 {
    let cos_t = 1.0 - u1 * (1.0 - cos_max);
    let sin_t = crate::safe_sqrt(1.0 - cos_t * cos_t);
    let phi = 2.0 * PI * u2;
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// Density of [`square_to_uniform_cone`].
#[inline]
pub fn uniform_cone_pdf(cos_max: f32) -> f32 {
    1.0 / (2.0 * PI * (1.0 - cos_max))
}

/// Uniform barycentrics (b1, b2) on a triangle (the low-distortion square-to-triangle map of
/// Heitz 2019, "A Low-Distortion Map Between Triangle and Square"). The point is
/// (1 − b1 − b2)·p0 + b1·p1 + b2·p2.
#[inline]
pub fn square_to_uniform_triangle(u1: f32, u2: f32) -> Vec2 {
    let (b0, b1);
    if u1 < u2 {
        b0 = u1 / 2.0;
        b1 = u2 - b0;
    } else {
        b1 = u2 / 2.0;
        b0 = u1 - b1;
    }
    Vec2::new(b0, b1)
}

/// Standard normal sample pair by Box–Muller (for Gaussian pixel filters and tests).
#[inline]
pub fn square_to_std_normal(u1: f32, u2: f32) -> Vec2 {
    let r = (-2.0 * (1.0 - u1).ln()).sqrt();
    let phi = 2.0 * PI * u2;
    Vec2::new(r * phi.cos(), r * phi.sin())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Pcg32;

    /// Monte Carlo integral of pdf over the domain via uniform sphere sampling must be 1.
    fn integrate_sphere(pdf: impl Fn(Vec3) -> f32) -> f64 {
        let mut rng = Pcg32::new(11, 3);
        let n = 400_000;
        let mut s = 0.0f64;
        for _ in 0..n {
            let w = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
            s += pdf(w) as f64 / UNIFORM_SPHERE_PDF as f64;
        }
        s / n as f64
    }

    #[test]
    fn cosine_pdf_integrates_to_one_and_matches_samples() {
        let total = integrate_sphere(cosine_hemisphere_pdf);
        assert!((total - 1.0).abs() < 0.01, "{total}");
        // E[cos θ] under cos/π is 2/3.
        let mut rng = Pcg32::new(5, 5);
        let n = 200_000;
        let mean: f64 = (0..n)
            .map(|_| square_to_cosine_hemisphere(rng.next_f32(), rng.next_f32()).z as f64)
            .sum::<f64>()
            / n as f64;
        assert!((mean - 2.0 / 3.0).abs() < 0.005, "{mean}");
    }

    #[test]
    fn cone_samples_stay_inside_and_pdf_normalises() {
        let cos_max = 0.8f32;
        let total = integrate_sphere(|w| {
            if w.z >= cos_max {
                uniform_cone_pdf(cos_max)
            } else {
                0.0
            }
        });
        assert!((total - 1.0).abs() < 0.02, "{total}");
        let mut rng = Pcg32::new(9, 1);
        for _ in 0..10_000 {
            let w = square_to_uniform_cone(rng.next_f32(), rng.next_f32(), cos_max);
            assert!(w.z >= cos_max - 1e-6 && (w.length() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn disk_and_triangle_maps_are_uniform() {
        let mut rng = Pcg32::new(2, 8);
        let n = 200_000;
        let (mut inner, mut tri_b1) = (0usize, 0.0f64);
        for _ in 0..n {
            let p = square_to_concentric_disk(rng.next_f32(), rng.next_f32());
            assert!(p.length() <= 1.0 + 1e-6);
            if p.length() < 0.5 {
                inner += 1;
            }
            let b = square_to_uniform_triangle(rng.next_f32(), rng.next_f32());
            assert!(b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6);
            tri_b1 += b.x as f64;
        }
        // P(r < 0.5) = 0.25 for a uniform disk; binomial sd ≈ 0.001.
        assert!((inner as f64 / n as f64 - 0.25).abs() < 0.005);
        // E[b1] = 1/3 on a uniform triangle.
        assert!((tri_b1 / n as f64 - 1.0 / 3.0).abs() < 0.003);
    }
}
