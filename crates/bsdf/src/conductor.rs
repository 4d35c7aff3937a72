//! Mitsuba's `conductor` (smooth mirror with exact conductor Fresnel) and `roughconductor`
//! (Torrance–Sparrow microfacet BRDF of Walter et al. 2007 with conductor Fresnel):
//!
//!   f(wo, wi) = specular_reflectance · F(wo·h; η, k) · D(h) · G1(wo, h) G1(wi, h) / (4 cos θo cos θi),
//!   h = normalize(wo + wi).
//!
//! Sampling (roughconductor): a microfacet normal from the visible normals of wo (or from
//! D(m) cos θm when `sample_visible` is false), then wi = reflect(wo, m). The density is
//! D_wo(h) / (4 |wo·h|) with D_wo(h) = G1(wo, h) |wo·h| D(h) / cos θo (visible), or
//! D(h) cos θh / (4 |wi·h|). Both sides must be above the surface (one-sided, as Mitsuba).
//! `sample` returns eval/pdf recomputed at the final wi so that sample and eval/pdf agree to
//! rounding even at α = 1e-4.

use crate::fresnel::fresnel_conductor;
use crate::microfacet::{Microfacet, MicrofacetType};
use crate::presets::conductor_preset;
use crate::util::{half_vector, reflect, reflect_z};
use crate::{BsdfFlags, BsdfSample, BsdfUniforms, BxdfModel, GgxLobe, TransportMode};
use bslc_math::{max_component, Rgb, Vec3};

/// Smooth conductor (delta reflection).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conductor {
    /// Real part of the relative IOR (Mitsuba `eta`).
    pub eta: Rgb,
    /// Imaginary part (Mitsuba `k`).
    pub k: Rgb,
    /// Mitsuba `specular_reflectance` (default 1).
    pub specular_reflectance: Rgb,
}

impl Conductor {
    pub fn new(eta: Rgb, k: Rgb, specular_reflectance: Rgb) -> Conductor {
        Conductor {
            eta,
            k,
            specular_reflectance,
        }
    }

    /// Conductor from a Mitsuba `material` preset name ("Au", "Cu", ..., "none").
    pub fn from_material(name: &str, specular_reflectance: Rgb) -> Result<Conductor, String> {
        let (eta, k) = conductor_preset(name)?;
        Ok(Conductor::new(eta, k, specular_reflectance))
    }
}

impl BxdfModel for Conductor {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::DELTA_REFLECTION
    }
    bxdf_eval_pdf!(delta);
    fn sample(&self, wo: Vec3, _u: BsdfUniforms, _mode: TransportMode) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = reflect_z(wo);
        let f = self.specular_reflectance * fresnel_conductor(wo.z, self.eta, self.k);
        Some(BsdfSample {
            wi,
            f: f / wi.z,
            pdf: 1.0,
            lobe: BsdfFlags::DELTA_REFLECTION,
            eta: 1.0,
        })
    }
}

/// Rough conductor (glossy reflection).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughConductor {
    pub distribution: Microfacet,
    pub eta: Rgb,
    pub k: Rgb,
    pub specular_reflectance: Rgb,
}

impl RoughConductor {
    /// Mitsuba `roughconductor` with `distribution`, `alpha_u`/`alpha_v` (pass the same value for
    /// `alpha`; clamped to ≥ 1e-4), `eta`, `k`, `specular_reflectance`, `sample_visible`.
    pub fn new(
        distribution: MicrofacetType,
        alpha_u: f32,
        alpha_v: f32,
        eta: Rgb,
        k: Rgb,
        specular_reflectance: Rgb,
        sample_visible: bool,
    ) -> RoughConductor {
        RoughConductor {
            distribution: Microfacet::new(distribution, alpha_u, alpha_v, sample_visible),
            eta,
            k,
            specular_reflectance,
        }
    }

    /// Same with (η, k) from a Mitsuba `material` preset.
    pub fn from_material(
        distribution: MicrofacetType,
        alpha_u: f32,
        alpha_v: f32,
        material: &str,
        specular_reflectance: Rgb,
        sample_visible: bool,
    ) -> Result<RoughConductor, String> {
        let (eta, k) = conductor_preset(material)?;
        Ok(RoughConductor::new(
            distribution,
            alpha_u,
            alpha_v,
            eta,
            k,
            specular_reflectance,
            sample_visible,
        ))
    }

    /// Some(lobe) for a GGX distribution (α_u ≠ α_v included: anisotropic lobes are culled with
    /// their own bound, docs/algorithm.md §b.8).
    pub fn ggx_reflection_lobe(&self) -> Option<GgxLobe> {
        let d = &self.distribution;
        (d.ty == MicrofacetType::Ggx).then(|| GgxLobe {
            alpha_u: d.alpha_u,
            alpha_v: d.alpha_v,
            ks: max_component(self.specular_reflectance),
        })
    }

    #[inline]
    fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Rgb, f32) {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return (Rgb::ZERO, 0.0);
        }
        let Some(h) = half_vector(wo, wi, 1.0) else {
            return (Rgb::ZERO, 0.0);
        };
        let d = self.distribution.d(h);
        if d == 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let g1o = self.distribution.g1(wo, h);
        let g = g1o * self.distribution.g1(wi, h);
        let f = self.specular_reflectance
            * fresnel_conductor(wo.dot(h).clamp(0.0, 1.0), self.eta, self.k)
            * (d * g / (4.0 * wo.z * wi.z));
        let pdf = if self.distribution.sample_visible {
            d * g1o / (4.0 * wo.z)
        } else {
            d * h.z / (4.0 * wi.dot(h).abs())
        };
        (f, pdf)
    }
}

impl BxdfModel for RoughConductor {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::GLOSSY_REFLECTION
    }
    bxdf_eval_pdf!(from_eval_pdf);
    fn sample(&self, wo: Vec3, u: BsdfUniforms, _mode: TransportMode) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let m = self.distribution.sample(wo, u.dir);
        // Back-facing microfacets (possible with classic D·cos sampling) have G1 = 0 and their
        // reflection does not have h = m: the pdf assigns them no density, so reject them.
        if wo.dot(m) <= 0.0 {
            return None;
        }
        let wi = reflect(wo, m);
        if wi.z <= 0.0 {
            return None;
        }
        BsdfSample::from_eval_pdf(wi, self.eval_pdf(wo, wi), BsdfFlags::GLOSSY_REFLECTION, 1.0)
    }
}
