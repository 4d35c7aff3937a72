//! `conductor` and `roughconductor`: Fresnel conductors given by `eta`/`k` or a named
//! `material` (default "none", a perfect mirror), times `specular_reflectance`; the rough one
//! with a microfacet `distribution` and `alpha` or `alpha_u`/`alpha_v`.

use super::{alphas, distribution, BsdfPlugin, Scalar};
use crate::plugin::{rgb, BResult, BuildCtx};
use crate::texture::Texture;
use bslc_bsdf::{BsdfModel, Conductor, MicrofacetType, RoughConductor};
use bslc_math::{Rgb, Vec2, Vec3};
use bslc_scene::{ColorUse, Diagnostic, Props};

#[derive(Clone, Debug)]
pub struct ConductorMaterial {
    pub eta: Rgb,
    pub k: Rgb,
    pub specular: Texture,
}

impl BsdfPlugin for ConductorMaterial {
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        let (eta, k) = conductor_ior(p)?;
        Ok(ConductorMaterial {
            eta,
            k,
            specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
        })
    }

    #[inline]
    fn bsdf(&self, uv: Vec2) -> BsdfModel {
        Conductor::new(self.eta, self.k, self.specular.eval(uv)).into()
    }

    fn albedo(&self, uv: Vec2) -> Rgb {
        self.specular.eval(uv)
    }

    fn uses_uv(&self) -> bool {
        self.specular.as_constant().is_none()
    }
}

#[derive(Clone, Debug)]
pub struct RoughConductorMaterial {
    pub distribution: MicrofacetType,
    pub alpha_u: Scalar,
    pub alpha_v: Scalar,
    pub eta: Rgb,
    pub k: Rgb,
    pub specular: Texture,
    pub sample_visible: bool,
}

impl BsdfPlugin for RoughConductorMaterial {
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        let distribution = distribution(p)?;
        let (alpha_u, alpha_v) = alphas(ctx, p)?;
        let (eta, k) = conductor_ior(p)?;
        Ok(RoughConductorMaterial {
            distribution,
            alpha_u,
            alpha_v,
            eta,
            k,
            specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
            sample_visible: p.bool_or("sample_visible", true)?,
        })
    }

    #[inline]
    fn bsdf(&self, uv: Vec2) -> BsdfModel {
        RoughConductor::new(
            self.distribution,
            self.alpha_u.eval(uv),
            self.alpha_v.eval(uv),
            self.eta,
            self.k,
            self.specular.eval(uv),
            self.sample_visible,
        )
        .into()
    }

    fn albedo(&self, uv: Vec2) -> Rgb {
        self.specular.eval(uv)
    }

    fn uses_uv(&self) -> bool {
        self.specular.as_constant().is_none()
            || self.alpha_u.is_textured()
            || self.alpha_v.is_textured()
    }
}

/// (eta, k) of a conductor: explicit values or a `material` preset (default "none").
fn conductor_ior(p: &Props) -> BResult<(Vec3, Vec3)> {
    let has_eta = p.has("eta") || p.has("k");
    if has_eta {
        if p.has("material") {
            return Err(p.error("specify either material or eta/k, not both"));
        }
        let eta = rgb(p.rgb_as("eta", ColorUse::Unbounded)?.unwrap_or([0.0; 3]));
        let k = rgb(p.rgb_as("k", ColorUse::Unbounded)?.unwrap_or([1.0; 3]));
        Ok((eta, k))
    } else {
        let m = p.string_or("material", "none")?;
        bslc_bsdf::conductor_preset(m)
            .map_err(|e| Diagnostic::error(e, p.property("material").map(|x| x.value_span)))
    }
}
