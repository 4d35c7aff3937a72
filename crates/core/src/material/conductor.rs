//! `conductor` and `roughconductor`: Fresnel conductors given by `eta`/`k` or a named
//! `material` (default "none", a perfect mirror), times `specular_reflectance`; the rough one
//! with a microfacet `distribution` and `alpha` or `alpha_u`/`alpha_v`.

use super::{alphas, distribution, MaterialModel};
use crate::plugin::{rgb, BResult, BuildCtx};
use bslc_math::Vec3;
use bslc_scene::{ColorUse, Diagnostic, Props};

pub(crate) fn conductor(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    let (eta, k) = conductor_ior(p)?;
    Ok(MaterialModel::Conductor {
        eta,
        k,
        specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
    })
}

pub(crate) fn roughconductor(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    let distribution = distribution(p)?;
    let (alpha_u, alpha_v) = alphas(ctx, p)?;
    let (eta, k) = conductor_ior(p)?;
    Ok(MaterialModel::RoughConductor {
        distribution,
        alpha_u,
        alpha_v,
        eta,
        k,
        specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
        sample_visible: p.bool_or("sample_visible", true)?,
    })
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
