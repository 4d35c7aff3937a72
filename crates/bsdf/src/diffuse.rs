//! Mitsuba's `diffuse`: the one-sided Lambertian BRDF f = reflectance/π, sampled with the
//! cosine-weighted hemisphere (Malley's method), density cos θ/π. Zero unless both directions are
//! above the surface (use [`crate::Bsdf::two_sided`] for two-sided surfaces).

use crate::{BsdfFlags, BsdfSample, BsdfUniforms, BxdfModel, TransportMode};
use bslc_math::warp::{cosine_hemisphere_pdf, square_to_cosine_hemisphere};
use bslc_math::{Rgb, Vec3, INV_PI};

/// Lambertian reflector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diffuse {
    /// Mitsuba `reflectance` (default 0.5).
    pub reflectance: Rgb,
}

impl Diffuse {
    pub fn new(reflectance: Rgb) -> Diffuse {
        Diffuse { reflectance }
    }
}

impl BxdfModel for Diffuse {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::DIFFUSE_REFLECTION
    }

    #[inline]
    fn eval(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> Rgb {
        if wo.z > 0.0 && wi.z > 0.0 {
            self.reflectance * INV_PI
        } else {
            Rgb::ZERO
        }
    }

    #[inline]
    fn pdf(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> f32 {
        if wo.z > 0.0 && wi.z > 0.0 {
            cosine_hemisphere_pdf(wi)
        } else {
            0.0
        }
    }

    #[inline]
    fn sample(&self, wo: Vec3, u: BsdfUniforms, _mode: TransportMode) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = square_to_cosine_hemisphere(u.dir[0], u.dir[1]);
        if wi.z <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi,
            f: self.reflectance * INV_PI,
            pdf: cosine_hemisphere_pdf(wi),
            lobe: BsdfFlags::DIFFUSE_REFLECTION,
            eta: 1.0,
        })
    }
}
