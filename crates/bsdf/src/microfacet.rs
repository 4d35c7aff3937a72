//! Microfacet distributions (Walter et al. 2007, "Microfacet Models for Refraction through Rough
//! Surfaces"), as Mitsuba 3 defines them:
//!
//! * GGX / Trowbridge–Reitz and Beckmann normal distributions D(m), anisotropic (α_u along the
//!   frame's s axis, α_v along t), α clamped to ≥ 1e-4;
//! * Smith's **separable** masking–shadowing G(wo, wi, m) = G1(wo, m) G1(wi, m) (Mitsuba 3 uses
//!   the separable form, not the height-correlated one). GGX: G1 = 2 / (1 + sqrt(1 + α²tan²θ)).
//!   Beckmann: G1 = 1/(1 + Λ(a)), a = 1/(α tan θ), Λ = (e^{−a²}/(a√π) − erfc a)/2, evaluated
//!   exactly (Mitsuba uses a rational fit of it with < 0.35 % error);
//! * visible-normal sampling (Heitz & d'Eon 2014): for GGX the exact hemisphere construction of
//!   Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4)); for Beckmann the
//!   stretch / sample-α=1-slopes / unstretch scheme, where the visible slope marginal is inverted
//!   numerically (safeguarded Newton in f64) as in Jakob 2014, "An Improved Visible Normal
//!   Sampling Routine for the Beckmann Distribution"; plus classic D(m)cosθ_m sampling when
//!   `sample_visible` is false.
//!
//! Precision down to α = 1e-4 in f32 (we never turn a rough lobe into a mirror): D is computed
//! from the half-vector components, D_GGX = 1/(π α_u α_v (x²/α_u² + y²/α_v² + z²)²), never from
//! 1 − cos²θ; G1 uses (α_u v_x)² + (α_v v_y)² over v_z²; sampled normals are built from slopes
//! (normalize(−slope, 1)); callers build half vectors with `util::half_vector` (f64
//! renormalisation) so the slope of h keeps relative precision at grazing angles.

use bslc_math::{Vec3, PI};

/// Which normal distribution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MicrofacetType {
    Beckmann,
    Ggx,
}

impl MicrofacetType {
    /// Parses Mitsuba's `distribution` parameter ("beckmann" | "ggx", case-insensitive).
    pub fn from_name(name: &str) -> Result<MicrofacetType, String> {
        match name.to_ascii_lowercase().as_str() {
            "beckmann" => Ok(MicrofacetType::Beckmann),
            "ggx" => Ok(MicrofacetType::Ggx),
            _ => Err(format!(
                "invalid microfacet distribution \"{name}\": must be \"beckmann\" or \"ggx\""
            )),
        }
    }
}

/// Smallest roughness, as in Mitsuba.
pub const ALPHA_MIN: f32 = 1e-4;

/// An anisotropic microfacet distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microfacet {
    pub ty: MicrofacetType,
    pub alpha_u: f32,
    pub alpha_v: f32,
    /// Sample visible normals (Mitsuba's `sample_visible`, default true) or D(m) cos θ_m.
    pub sample_visible: bool,
}

#[inline]
fn clamp_alpha(a: f32) -> f32 {
    // NaN (e.g. from a broken texture) also becomes the minimum.
    if a >= ALPHA_MIN {
        a
    } else {
        ALPHA_MIN
    }
}

impl Microfacet {
    /// Distribution with roughness (α_u, α_v), each clamped to ≥ 1e-4.
    pub fn new(ty: MicrofacetType, alpha_u: f32, alpha_v: f32, sample_visible: bool) -> Self {
        Microfacet {
            ty,
            alpha_u: clamp_alpha(alpha_u),
            alpha_v: clamp_alpha(alpha_v),
            sample_visible,
        }
    }

    /// Isotropic distribution.
    pub fn isotropic(ty: MicrofacetType, alpha: f32) -> Self {
        Self::new(ty, alpha, alpha, true)
    }

    /// Same distribution with both roughnesses scaled (Walter's sampling trick in
    /// roughdielectric without visible-normal sampling).
    pub fn scaled(&self, s: f32) -> Self {
        Self::new(
            self.ty,
            self.alpha_u * s,
            self.alpha_v * s,
            self.sample_visible,
        )
    }

    #[inline]
    pub fn is_isotropic(&self) -> bool {
        self.alpha_u == self.alpha_v
    }

    /// D(m) per unit solid angle of m (0 for m.z ≤ 0). `m` must be unit length.
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        if m.z <= 0.0 {
            return 0.0;
        }
        let x = m.x / self.alpha_u;
        let y = m.y / self.alpha_v;
        let r = match self.ty {
            MicrofacetType::Ggx => {
                let t = x * x + y * y + m.z * m.z;
                1.0 / (PI * self.alpha_u * self.alpha_v * t * t)
            }
            MicrofacetType::Beckmann => {
                let z2 = m.z * m.z;
                (-(x * x + y * y) / z2).exp() / (PI * self.alpha_u * self.alpha_v * z2 * z2)
            }
        };
        if r.is_finite() {
            r
        } else {
            0.0
        }
    }

    /// Smith's G1(v, m) (0 when v sees the back of m or m's back from the front).
    #[inline]
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy = (self.alpha_u * v.x).powi(2) + (self.alpha_v * v.y).powi(2);
        if xy == 0.0 {
            return 1.0;
        }
        // α²tan²θ along v's azimuth.
        let t2 = xy / (v.z * v.z);
        match self.ty {
            MicrofacetType::Ggx => 2.0 / (1.0 + (1.0 + t2).sqrt()),
            MicrofacetType::Beckmann => {
                let a = 1.0 / (t2 as f64).sqrt();
                if a > 6.0 {
                    // Λ < e^{-36}: no masking.
                    return 1.0;
                }
                let lambda = 0.5 * ((-a * a).exp() / (a * std::f64::consts::PI.sqrt()) - erfc(a));
                (1.0 / (1.0 + lambda.max(0.0))) as f32
            }
        }
    }

    /// Separable Smith masking–shadowing G1(wo, m) G1(wi, m).
    #[inline]
    pub fn g(&self, wo: Vec3, wi: Vec3, m: Vec3) -> f32 {
        self.g1(wo, m) * self.g1(wi, m)
    }

    /// Density of [`Microfacet::sample`] per unit solid angle of m, given v (v.z > 0).
    #[inline]
    pub fn pdf(&self, v: Vec3, m: Vec3) -> f32 {
        if self.sample_visible {
            if v.z <= 0.0 {
                return 0.0;
            }
            self.d(m) * self.g1(v, m) * v.dot(m).abs() / v.z
        } else {
            self.d(m) * m.z
        }
    }

    /// Samples a microfacet normal given v (v.z > 0 for visible sampling).
    pub fn sample(&self, v: Vec3, u: [f32; 2]) -> Vec3 {
        if self.sample_visible {
            match self.ty {
                MicrofacetType::Ggx => self.sample_vndf_ggx(v, u),
                MicrofacetType::Beckmann => self.sample_vndf_beckmann(v, u),
            }
        } else {
            self.sample_ndf(u)
        }
    }

    /// Classic sampling of D(m) cos θ_m (Walter et al. 2007, eqs. 28/35 with the anisotropic
    /// azimuth of Mitsuba). The normal is built from its slope so α = 1e-4 keeps precision.
    fn sample_ndf(&self, u: [f32; 2]) -> Vec3 {
        let u1 = u[0].min(1.0 - f32::EPSILON) as f64;
        let (cos_phi, sin_phi, alpha2) = if self.is_isotropic() {
            let phi = 2.0 * std::f64::consts::PI * u[1] as f64;
            (phi.cos(), phi.sin(), (self.alpha_u as f64).powi(2))
        } else {
            // φ with tan φ = (α_v/α_u) tan(2πu₂), in the quadrant of 2πu₂.
            let phi0 = 2.0 * std::f64::consts::PI * u[1] as f64;
            let (au, av) = (self.alpha_u as f64, self.alpha_v as f64);
            let phi = (av * phi0.sin()).atan2(au * phi0.cos());
            let (c, s) = (phi.cos(), phi.sin());
            (c, s, 1.0 / ((c / au).powi(2) + (s / av).powi(2)))
        };
        let tan2 = match self.ty {
            MicrofacetType::Beckmann => -alpha2 * (1.0 - u1).ln(),
            MicrofacetType::Ggx => alpha2 * u1 / (1.0 - u1),
        };
        let t = tan2.sqrt();
        let m = bslc_math::DVec3::new(cos_phi * t, sin_phi * t, 1.0).normalize();
        m.as_vec3()
    }

    /// Heitz 2018: sample the visible hemisphere of the stretched (α = 1) configuration.
    fn sample_vndf_ggx(&self, v: Vec3, u: [f32; 2]) -> Vec3 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let vh = Vec3::new(au * v.x, av * v.y, v.z).normalize();
        let lensq = vh.x * vh.x + vh.y * vh.y;
        let t1 = if lensq > 0.0 {
            Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt()
        } else {
            Vec3::X
        };
        let t2 = vh.cross(t1);
        // Uniform disk point, then warp its half so the projected hemisphere is covered.
        let r = u[0].sqrt();
        let phi = 2.0 * PI * u[1];
        let p1 = r * phi.cos();
        let mut p2 = r * phi.sin();
        let s = 0.5 * (1.0 + vh.z);
        p2 = (1.0 - s) * bslc_math::safe_sqrt(1.0 - p1 * p1) + s * p2;
        let nz = bslc_math::safe_sqrt(1.0 - p1 * p1 - p2 * p2);
        let nh = t1 * p1 + t2 * p2 + vh * nz;
        // Unstretch. Keep z > 0 (a tiny positive floor avoids a degenerate normal).
        Vec3::new(au * nh.x, av * nh.y, nh.z.max(1e-30)).normalize()
    }

    /// Beckmann visible normals: stretch v, sample α = 1 visible slopes, rotate and unstretch.
    fn sample_vndf_beckmann(&self, v: Vec3, u: [f32; 2]) -> Vec3 {
        let (au, av) = (self.alpha_u as f64, self.alpha_v as f64);
        let vs = bslc_math::DVec3::new(au * v.x as f64, av * v.y as f64, v.z as f64).normalize();
        let sin_t = (vs.x * vs.x + vs.y * vs.y).sqrt();
        let (cos_phi, sin_phi) = if sin_t > 0.0 {
            (vs.x / sin_t, vs.y / sin_t)
        } else {
            (1.0, 0.0)
        };
        let (sx, sy) = beckmann_visible_slopes_11(vs.z, sin_t, u);
        // Rotate by the azimuth of the stretched v, unstretch.
        let x = (cos_phi * sx - sin_phi * sy) * au;
        let y = (sin_phi * sx + cos_phi * sy) * av;
        bslc_math::DVec3::new(-x, -y, 1.0).normalize().as_vec3()
    }
}

/// Visible slopes of the α = 1 Beckmann surface seen from (sin θ, 0, cos θ). With the normal
/// m ∝ (−x, −y, 1), the visible density of slopes is ∝ max(0, cos θ − x sin θ) e^{−x²−y²}/π, so y
/// is N(0, ½) and x has the (scaled) CDF C(x) = erfc(−x) + tan θ e^{−x²}/√π on x < cot θ, which is
/// inverted by safeguarded Newton iteration.
fn beckmann_visible_slopes_11(cos_t: f64, sin_t: f64, u: [f32; 2]) -> (f64, f64) {
    let u1 = (u[0] as f64).clamp(1e-12, 1.0 - 1e-12);
    let u2 = (u[1] as f64).clamp(1e-12, 1.0 - 1e-12);
    let y = inverse_normal_cdf(u2) * std::f64::consts::FRAC_1_SQRT_2;
    let inv_sqrt_pi = 1.0 / std::f64::consts::PI.sqrt();
    if sin_t < 1e-9 * cos_t {
        // Normal incidence: x is N(0, ½) too.
        return (inverse_normal_cdf(u1) * std::f64::consts::FRAC_1_SQRT_2, y);
    }
    let tan_t = sin_t / cos_t;
    let cot_t = cos_t / sin_t;
    let cdf = |x: f64| erfc(-x) + tan_t * inv_sqrt_pi * (-x * x).exp();
    let hi0 = cot_t.min(9.0);
    let target = u1 * cdf(hi0);
    let (mut lo, mut hi) = (-9.0f64, hi0);
    let mut x = (inverse_normal_cdf(u1) * std::f64::consts::FRAC_1_SQRT_2).clamp(lo, hi);
    for _ in 0..100 {
        let f = cdf(x) - target;
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        if f.abs() <= 1e-14 * target || hi - lo < 1e-15 * (1.0 + x.abs()) {
            break;
        }
        let dfdx = 2.0 * inv_sqrt_pi * (-x * x).exp() * (1.0 - x * tan_t);
        let xn = x - f / dfdx;
        x = if dfdx > 0.0 && xn > lo && xn < hi {
            xn
        } else {
            0.5 * (lo + hi)
        };
    }
    (x, y)
}

pub use bslc_math::special::{erf, erfc, inverse_normal_cdf};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_values() {
        assert!((erf(0.5) - 0.520_499_877_813_046_5).abs() < 1e-14);
        assert!((erfc(3.0) / 2.209_049_699_858_544e-5 - 1.0).abs() < 1e-12);
        assert!((erfc(-1.0) - 1.842_700_792_949_715).abs() < 1e-14);
        assert!((inverse_normal_cdf(0.975) - 1.959_963_984_540_054).abs() < 1e-10);
    }

    #[test]
    fn alpha_is_clamped_and_d_is_finite_at_tiny_alpha() {
        let m = Microfacet::new(MicrofacetType::Ggx, 0.0, f32::NAN, true);
        assert_eq!((m.alpha_u, m.alpha_v), (1e-4, 1e-4));
        // Peak D = 1/(π α²) = 3.18e7 at α = 1e-4; a tilt of one α gives D/4 (GGX).
        let peak = m.d(Vec3::Z);
        assert!((peak / (1.0 / (PI * 1e-8)) - 1.0).abs() < 1e-5);
        let h = Vec3::new(1e-4, 0.0, 1.0).normalize();
        assert!((m.d(h) / peak - 0.25).abs() < 1e-4, "{}", m.d(h) / peak);
    }
}
