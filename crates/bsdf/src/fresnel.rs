//! Fresnel equations (unpolarised):
//! * [`fresnel_dielectric`]: exact reflectance at a real-IOR interface with total internal
//!   reflection, with Mitsuba 3's argument convention (signed cos θ of the given direction and
//!   η = η_inside/η_outside; a negative cosine means the direction is inside);
//! * [`fresnel_conductor`]: exact reflectance for a complex relative IOR η + i k per channel
//!   (the textbook closed form, e.g. Born & Wolf; the formulation of Moeller's "Optics" in terms
//!   of a² + b² used by Mitsuba);
//! * [`fresnel_diffuse_reflectance`]: hemispherical-cosine average of the dielectric reflectance
//!   ("Fdr") by the same fits Mitsuba uses (Egan & Hilgeman 1973 for η < 1, d'Eon & Irving 2011
//!   for η ≥ 1), needed by `plastic`.

use bslc_math::{safe_sqrt, Rgb};

/// Result of [`fresnel_dielectric`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FresnelDielectric {
    /// Reflectance F ∈ [0, 1] (1 under total internal reflection).
    pub r: f32,
    /// Signed cosine of the refracted direction: opposite sign to `cos_theta_i` (0 under TIR).
    pub cos_theta_t: f32,
    /// η of the transmitted side over η of the incident side.
    pub eta_it: f32,
    /// Its inverse.
    pub eta_ti: f32,
}

/// Unpolarised Fresnel reflectance of a dielectric interface. `cos_theta_i` is the cosine between
/// the direction and the normal (negative = the direction is on the inside), `eta` is the relative
/// IOR η_inside/η_outside.
#[inline]
pub fn fresnel_dielectric(cos_theta_i: f32, eta: f32) -> FresnelDielectric {
    let outside = cos_theta_i >= 0.0;
    let (eta_it, eta_ti) = if outside {
        (eta, 1.0 / eta)
    } else {
        (1.0 / eta, eta)
    };
    // Snell: sin²θt = η_ti² sin²θi.
    let cos_t2 = 1.0 - eta_ti * eta_ti * (1.0 - cos_theta_i * cos_theta_i);
    let ci = cos_theta_i.abs();
    let ct = safe_sqrt(cos_t2);
    let r = if eta == 1.0 {
        0.0
    } else if ci == 0.0 {
        1.0
    } else {
        // Amplitude coefficients for s and p polarisation (ct = 0 under TIR gives r = 1).
        let a_s = (ci - eta_it * ct) / (ci + eta_it * ct);
        let a_p = (eta_it * ci - ct) / (eta_it * ci + ct);
        0.5 * (a_s * a_s + a_p * a_p)
    };
    let cos_theta_t = if cos_t2 >= 0.0 {
        if outside {
            -ct
        } else {
            ct
        }
    } else {
        0.0
    };
    FresnelDielectric {
        r: r.clamp(0.0, 1.0),
        cos_theta_t,
        eta_it,
        eta_ti,
    }
}

/// Fresnel reflectance of a refraction pair given both (absolute) cosines with the interface
/// normal and η_t/η_i. Exactly symmetric in the two sides and free of the cancellation of
/// 1 − η²sin²θ near the critical angle, so rough-dielectric transmission stays reciprocal
/// (adjoint) to f32 precision.
#[inline]
pub fn fresnel_dielectric_pair(cos_i: f32, cos_t: f32, eta_ti_over: f32) -> f32 {
    let (ci, ct, e) = (cos_i.abs(), cos_t.abs(), eta_ti_over);
    let a_s = (ci - e * ct) / (ci + e * ct);
    let a_p = (e * ci - ct) / (e * ci + ct);
    let r = 0.5 * (a_s * a_s + a_p * a_p);
    if r.is_finite() {
        r.clamp(0.0, 1.0)
    } else {
        1.0
    }
}

/// Fresnel transmittance 1 − R of a refraction pair (see [`fresnel_dielectric_pair`]), computed
/// as ½[(1 − a_s²) + (1 − a_p²)] = 2 e c_i c_t [1/(c_i + e c_t)² + 1/(e c_i + c_t)²] so that it keeps
/// relative precision when R → 1 (grazing microfacets in the far tails of a tiny-α lobe).
#[inline]
pub fn fresnel_transmittance_pair(cos_i: f32, cos_t: f32, eta_ti_over: f32) -> f32 {
    let (ci, ct, e) = (cos_i.abs(), cos_t.abs(), eta_ti_over);
    let (a, b) = (ci + e * ct, e * ci + ct);
    let t = 2.0 * e * ci * ct * (1.0 / (a * a) + 1.0 / (b * b));
    if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Unpolarised Fresnel reflectance of a conductor with relative complex IOR `eta + i k` (one
/// channel), for `cos_theta_i` ≥ 0.
#[inline]
pub fn fresnel_conductor_1(cos_theta_i: f32, eta: f32, k: f32) -> f32 {
    let c2 = cos_theta_i * cos_theta_i;
    let s2 = 1.0 - c2;
    let s4 = s2 * s2;
    // a² + b² = |η̃² − sin²θ| with η̃ = η + ik, and a = Re sqrt(η̃² − sin²θ).
    let t1 = eta * eta - k * k - s2;
    let a2pb2 = safe_sqrt(t1 * t1 + 4.0 * k * k * eta * eta);
    let a = safe_sqrt(0.5 * (a2pb2 + t1));
    let term1 = a2pb2 + c2;
    let term2 = 2.0 * cos_theta_i * a;
    let rs = (term1 - term2) / (term1 + term2);
    let term3 = a2pb2 * c2 + s4;
    let term4 = term2 * s2;
    let rp = rs * (term3 - term4) / (term3 + term4);
    let r = 0.5 * (rs + rp);
    if r.is_finite() {
        r.clamp(0.0, 1.0)
    } else {
        1.0
    }
}

/// Per-channel conductor Fresnel reflectance.
#[inline]
pub fn fresnel_conductor(cos_theta_i: f32, eta: Rgb, k: Rgb) -> Rgb {
    Rgb::new(
        fresnel_conductor_1(cos_theta_i, eta.x, k.x),
        fresnel_conductor_1(cos_theta_i, eta.y, k.y),
        fresnel_conductor_1(cos_theta_i, eta.z, k.z),
    )
}

/// Diffuse Fresnel reflectance Fdr(η) = ∫ F(cos θ, η) 2 cos θ sin θ dθ, approximated by the fits
/// Mitsuba uses: Egan & Hilgeman (1973) for η < 1, d'Eon & Irving (2011) otherwise.
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    if eta < 1.0 {
        -1.4399 * eta * eta + 0.7099 * eta + 0.6681 + 0.0636 / eta
    } else {
        let x = 1.0 / eta;
        // Horner form of 0.919317 − 3.4793x + 6.75335x² − 7.80989x³ + 4.98554x⁴ − 1.36881x⁵.
        0.919317 + x * (-3.4793 + x * (6.75335 + x * (-7.80989 + x * (4.98554 + x * -1.36881))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_normal_incidence_and_tir() {
        // F0 = ((η−1)/(η+1))² from both sides.
        let f = fresnel_dielectric(1.0, 1.5);
        assert!((f.r - 0.04).abs() < 1e-6);
        assert!((f.cos_theta_t + 1.0).abs() < 1e-6 && f.eta_it == 1.5);
        let g = fresnel_dielectric(-1.0, 1.5);
        assert!((g.r - 0.04).abs() < 1e-6 && (g.cos_theta_t - 1.0).abs() < 1e-6);
        // Inside, beyond the critical angle asin(1/1.5) = 41.8°: total internal reflection.
        let t = fresnel_dielectric(-(50f32.to_radians().cos()), 1.5);
        assert_eq!(t.r, 1.0);
        assert_eq!(t.cos_theta_t, 0.0);
        // Reciprocity of F across the interface (Stokes): F(θi) outside = F(θt) inside.
        let ci = 0.6f32;
        let o = fresnel_dielectric(ci, 1.33);
        let i = fresnel_dielectric(o.cos_theta_t, 1.33);
        assert!((o.r - i.r).abs() < 1e-6, "{} {}", o.r, i.r);
        assert!((i.cos_theta_t - ci).abs() < 1e-5);
    }

    #[test]
    fn conductor_limits() {
        // k = 0 reduces to the dielectric formula.
        for c in [0.1f32, 0.5, 0.9, 1.0] {
            let a = fresnel_conductor_1(c, 1.5, 0.0);
            let b = fresnel_dielectric(c, 1.5).r;
            assert!((a - b).abs() < 2e-6, "{c}: {a} {b}");
        }
        // Normal incidence: ((η−1)² + k²)/((η+1)² + k²).
        let (e, k) = (0.2f32, 3.9f32);
        let f0 = ((e - 1.0) * (e - 1.0) + k * k) / ((e + 1.0) * (e + 1.0) + k * k);
        assert!((fresnel_conductor_1(1.0, e, k) - f0).abs() < 1e-6);
        // Mitsuba's default conductor (η = 0, k = 1) is a perfect mirror; grazing gives 1.
        assert!((fresnel_conductor_1(0.3, 0.0, 1.0) - 1.0).abs() < 1e-6);
        assert!((fresnel_conductor_1(0.0, 0.2, 3.9) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn diffuse_fresnel_fits_match_quadrature() {
        // Fdr by midpoint quadrature of 2 cosθ F dcosθ… = ∫₀¹ F(μ) 2μ dμ; the fits are within
        // 1 % for these η (Mitsuba's documented accuracy is 0.1–0.6 % here).
        for eta in [1.0 / 1.5f32, 1.33, 1.5, 1.9] {
            let n = 20_000;
            let mut s = 0.0f64;
            for i in 0..n {
                let mu = (i as f64 + 0.5) / n as f64;
                s += 2.0 * mu * fresnel_dielectric(mu as f32, eta).r as f64 / n as f64;
            }
            let fit = fresnel_diffuse_reflectance(eta) as f64;
            assert!(
                ((fit - s) / s).abs() < 0.01,
                "eta {eta}: fit {fit} quad {s}"
            );
        }
    }
}
