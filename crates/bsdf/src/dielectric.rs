//! Mitsuba's `dielectric` (smooth interface), `roughdielectric` (Walter et al. 2007 microfacet
//! BSDF) and `thindielectric` (a thin slab with inter-reflections, no refraction offset).
//!
//! η = int_ior / ext_ior; +z points to the exterior. Radiance mode scales refraction by
//! 1/η_wi-over-wo² (Veach's adjoint, see crate docs); importance mode does not.
//!
//! roughdielectric, with h the generalised half vector (h ∝ wo + η_wi/wo·wi, oriented to +z):
//! * reflection:   f = R · F(wo·h) D(h) G(wo, wi, h) / (4 |cos θo| |cos θi|)
//! * transmission: f = T · s · η² (1 − F) D G |wo·h||wi·h| / (|cos θo||cos θi| (wo·h + η wi·h)²)
//!   with η = η(wi side)/η(wo side), s = 1/η² (Radiance) or 1 (Importance).
//! * pdf = p_m(h) · (F or 1 − F) · |dh/dwi|, dh/dwi = 1/(4|wi·h|) (reflection) or
//!   η²|wi·h|/(wo·h + η wi·h)² (transmission), where p_m is the visible-normal density of the
//!   given direction flipped to +z (Heitz & d'Eon 2014), or D(m)cos θm with α scaled by
//!   (1.2 − 0.2 sqrt|cos θo|) when `sample_visible` is false (Walter's trick, as Mitsuba).

use crate::fresnel::{fresnel_dielectric, fresnel_dielectric_pair, fresnel_transmittance_pair};
use crate::microfacet::{Microfacet, MicrofacetType};
use crate::util::{half_vector, reflect, reflect_z};
use crate::{BsdfFlags, BsdfSample, BsdfUniforms, BxdfModel, GgxTransmission, TransportMode};
use bslc_math::{max_component, Rgb, Vec3};

/// Smooth dielectric interface (delta reflection + delta transmission).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dielectric {
    /// int_ior / ext_ior.
    pub eta: f32,
    pub specular_reflectance: Rgb,
    pub specular_transmittance: Rgb,
}

impl Dielectric {
    /// Mitsuba `dielectric`: `int_ior` (default "bk7" = 1.5046), `ext_ior` (default "air" =
    /// 1.000277), `specular_reflectance`, `specular_transmittance` (defaults 1). Use
    /// [`crate::parse_ior`] for named IORs.
    pub fn new(
        int_ior: f32,
        ext_ior: f32,
        specular_reflectance: Rgb,
        specular_transmittance: Rgb,
    ) -> Dielectric {
        Dielectric {
            eta: int_ior / ext_ior,
            specular_reflectance,
            specular_transmittance,
        }
    }
}

impl BxdfModel for Dielectric {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::DELTA_REFLECTION | BsdfFlags::DELTA_TRANSMISSION
    }
    bxdf_eval_pdf!(delta);
    fn sample(&self, wo: Vec3, u: BsdfUniforms, mode: TransportMode) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        let fr = fresnel_dielectric(wo.z, self.eta);
        let refracted = || {
            let wi = Vec3::new(-fr.eta_ti * wo.x, -fr.eta_ti * wo.y, fr.cos_theta_t);
            let scale = match mode {
                TransportMode::Radiance => fr.eta_ti * fr.eta_ti,
                TransportMode::Importance => 1.0,
            };
            (wi, scale, fr.eta_it)
        };
        let (reflectance, transmittance) = (self.specular_reflectance, self.specular_transmittance);
        sample_smooth_interface(wo, u.lobe, fr.r, reflectance, transmittance, refracted)
    }
}

/// The sample of a smooth interface, shared by [`Dielectric`] and [`ThinDielectric`]: mirror
/// reflection with probability `r` (their reflectance at `wo`), else transmission along the
/// direction `refracted()` returns with its radiance scale (1/η² in radiance mode through a
/// refraction, Veach §5.2) and η(wi side)/η(wo side). The f of either delta lobe is its albedo
/// times its probability over |cos θ_i|, so the weight f·|cos θ_i|/pdf is the albedo (times the
/// scale).
#[inline]
fn sample_smooth_interface(
    wo: Vec3,
    u_lobe: f32,
    r: f32,
    reflectance: Rgb,
    transmittance: Rgb,
    refracted: impl FnOnce() -> (Vec3, f32, f32),
) -> Option<BsdfSample> {
    if u_lobe < r {
        let wi = reflect_z(wo);
        return Some(BsdfSample {
            wi,
            f: reflectance * (r / wi.z.abs()),
            pdf: r,
            lobe: BsdfFlags::DELTA_REFLECTION,
            eta: 1.0,
        });
    }
    let t = 1.0 - r;
    if !(t > 0.0) {
        return None;
    }
    let (wi, scale, eta) = refracted();
    if wi.z == 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        f: transmittance * (scale * t / wi.z.abs()),
        pdf: t,
        lobe: BsdfFlags::DELTA_TRANSMISSION,
        eta,
    })
}

/// Rough dielectric interface (glossy reflection + glossy transmission).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughDielectric {
    pub distribution: Microfacet,
    /// int_ior / ext_ior.
    pub eta: f32,
    pub specular_reflectance: Rgb,
    pub specular_transmittance: Rgb,
}

impl RoughDielectric {
    /// Mitsuba `roughdielectric`: `distribution`, `alpha_u`/`alpha_v` (clamped to ≥ 1e-4),
    /// `int_ior`, `ext_ior`, `specular_reflectance`, `specular_transmittance`, `sample_visible`.
    pub fn new(
        distribution: MicrofacetType,
        alpha_u: f32,
        alpha_v: f32,
        int_ior: f32,
        ext_ior: f32,
        specular_reflectance: Rgb,
        specular_transmittance: Rgb,
        sample_visible: bool,
    ) -> RoughDielectric {
        RoughDielectric {
            distribution: Microfacet::new(distribution, alpha_u, alpha_v, sample_visible),
            eta: int_ior / ext_ior,
            specular_reflectance,
            specular_transmittance,
        }
    }

    /// Some(lobe) for an isotropic GGX distribution (docs/algorithm.md §b.9).
    pub fn ggx_transmission_lobe(&self) -> Option<GgxTransmission> {
        let d = &self.distribution;
        (d.ty == MicrofacetType::Ggx && d.is_isotropic()).then(|| GgxTransmission {
            alpha: d.alpha_u,
            eta: self.eta,
            kt: max_component(self.specular_transmittance),
        })
    }

    /// The distribution used for sampling given cos θo (Walter's widened lobe without VNDF).
    #[inline]
    fn sampling_distribution(&self, cos_o: f32) -> Microfacet {
        if self.distribution.sample_visible {
            self.distribution
        } else {
            self.distribution.scaled(1.2 - 0.2 * cos_o.abs().sqrt())
        }
    }

    #[inline]
    fn eval_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        let (co, ci) = (wo.z, wi.z);
        if co == 0.0 || ci == 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let is_reflection = co * ci > 0.0;
        // η of the wi side over the wo side (for transmission).
        let eta = if co > 0.0 { self.eta } else { 1.0 / self.eta };
        let s = if is_reflection { 1.0 } else { eta as f64 };
        let Some(mut h) = half_vector(wo, wi, s) else {
            return (Rgb::ZERO, 0.0);
        };
        if h.z < 0.0 {
            h = -h;
        }
        let (dot_o, dot_i) = (wo.dot(h), wi.dot(h));
        // Each direction must see the side of the microfacet it is on.
        if dot_o * co <= 0.0 || dot_i * ci <= 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let d = self.distribution.d(h);
        if d == 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        // For transmission both cosines are known: the symmetric two-cosine forms avoid the
        // Snell square root and the cancellation in 1 − F.
        let (fr, ft) = if is_reflection {
            let r = fresnel_dielectric(dot_o, self.eta).r;
            (r, 1.0 - r)
        } else {
            (
                fresnel_dielectric_pair(dot_o, dot_i, eta),
                fresnel_transmittance_pair(dot_o, dot_i, eta),
            )
        };
        let g = self.distribution.g(wo, wi, h);
        let wo_up = if co < 0.0 { -wo } else { wo };
        let pm = self.sampling_distribution(co).pdf(wo_up, h);
        if is_reflection {
            let f = self.specular_reflectance * (fr * d * g / (4.0 * co.abs() * ci.abs()));
            let pdf = pm * fr / (4.0 * dot_i.abs());
            (f, pdf)
        } else {
            let denom = dot_o + eta * dot_i;
            let denom2 = denom * denom;
            let scale = match mode {
                TransportMode::Radiance => 1.0 / (eta * eta),
                TransportMode::Importance => 1.0,
            };
            let val = scale * eta * eta * ft * d * g * (dot_o * dot_i).abs()
                / (co.abs() * ci.abs() * denom2);
            let pdf = pm * ft * eta * eta * dot_i.abs() / denom2;
            (self.specular_transmittance * val, pdf)
        }
    }
}

impl BxdfModel for RoughDielectric {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::GLOSSY_REFLECTION | BsdfFlags::GLOSSY_TRANSMISSION
    }
    bxdf_eval_pdf!(from_eval_pdf_mode);
    fn sample(&self, wo: Vec3, u: BsdfUniforms, mode: TransportMode) -> Option<BsdfSample> {
        let co = wo.z;
        if co == 0.0 {
            return None;
        }
        let wo_up = if co < 0.0 { -wo } else { wo };
        let m = self.sampling_distribution(co).sample(wo_up, u.dir);
        // Back-facing microfacets (classic sampling) carry no density in pdf(): reject.
        if wo_up.dot(m) <= 0.0 {
            return None;
        }
        let fr = fresnel_dielectric(wo.dot(m), self.eta);
        let (wi, lobe, eta) = if u.lobe < fr.r {
            let wi = reflect(wo, m);
            if wi.z * co <= 0.0 {
                return None;
            }
            (wi, BsdfFlags::GLOSSY_REFLECTION, 1.0)
        } else {
            // Refraction about m: wi = m (wo·m η_ti + cos θt) − η_ti wo.
            let wi = m * (wo.dot(m) * fr.eta_ti + fr.cos_theta_t) - wo * fr.eta_ti;
            if wi.z * co >= 0.0 {
                return None;
            }
            (wi, BsdfFlags::GLOSSY_TRANSMISSION, fr.eta_it)
        };
        BsdfSample::from_eval_pdf(wi, self.eval_pdf(wo, wi, mode), lobe, eta)
    }
}

/// Thin dielectric slab: reflection with the slab's total reflectance R' = R + T²R/(1 − R²), and
/// straight-through transmission T' = 1 − R' (no offset, no refraction, η = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThinDielectric {
    pub eta: f32,
    pub specular_reflectance: Rgb,
    pub specular_transmittance: Rgb,
}

impl ThinDielectric {
    /// Mitsuba `thindielectric`: `int_ior`, `ext_ior`, `specular_reflectance`,
    /// `specular_transmittance`.
    pub fn new(
        int_ior: f32,
        ext_ior: f32,
        specular_reflectance: Rgb,
        specular_transmittance: Rgb,
    ) -> ThinDielectric {
        ThinDielectric {
            eta: int_ior / ext_ior,
            specular_reflectance,
            specular_transmittance,
        }
    }

    /// Total reflectance of the slab at |cos θ|.
    #[inline]
    pub fn reflectance(&self, cos_theta: f32) -> f32 {
        let mut r = fresnel_dielectric(cos_theta.abs(), self.eta).r;
        if r < 1.0 {
            let t = 1.0 - r;
            r += t * t * r / (1.0 - r * r);
        }
        r
    }
}

impl BxdfModel for ThinDielectric {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::DELTA_REFLECTION | BsdfFlags::DELTA_TRANSMISSION
    }
    bxdf_eval_pdf!(delta);
    fn sample(&self, wo: Vec3, u: BsdfUniforms, _mode: TransportMode) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        // Straight through the slab: no bending and no radiance scale (the two refractions
        // cancel); wi.z = −wo.z ≠ 0.
        let (reflectance, transmittance) = (self.specular_reflectance, self.specular_transmittance);
        let r = self.reflectance(wo.z);
        sample_smooth_interface(wo, u.lobe, r, reflectance, transmittance, || {
            (-wo, 1.0, 1.0)
        })
    }
}
