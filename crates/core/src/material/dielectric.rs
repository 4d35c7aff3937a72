//! `dielectric`, `thindielectric` and `roughdielectric`: interfaces between `ext_ior` (default
//! "air") and `int_ior` (default "bk7"), numbers or Mitsuba's names, with
//! `specular_reflectance` and `specular_transmittance`; the rough one with a microfacet
//! `distribution` and `alpha` or `alpha_u`/`alpha_v`.

use super::{alphas, distribution, ior, MaterialModel};
use crate::plugin::{BResult, BuildCtx};
use crate::texture::Texture;
use bslc_scene::{ColorUse, Props};

/// The smooth kinds share their properties: (int_ior, ext_ior, specular_r, specular_t).
fn smooth(ctx: &mut BuildCtx, p: &Props) -> BResult<(f32, f32, Texture, Texture)> {
    let int_ior = ior(p, "int_ior", "bk7")?;
    let ext_ior = ior(p, "ext_ior", "air")?;
    let specular_r = ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?;
    let specular_t = ctx.color(p, "specular_transmittance", ColorUse::Reflectance, [1.0; 3])?;
    Ok((int_ior, ext_ior, specular_r, specular_t))
}

pub(crate) fn dielectric(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    let (int_ior, ext_ior, specular_r, specular_t) = smooth(ctx, p)?;
    Ok(MaterialModel::Dielectric {
        int_ior,
        ext_ior,
        specular_r,
        specular_t,
    })
}

pub(crate) fn thindielectric(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    let (int_ior, ext_ior, specular_r, specular_t) = smooth(ctx, p)?;
    Ok(MaterialModel::ThinDielectric {
        int_ior,
        ext_ior,
        specular_r,
        specular_t,
    })
}

pub(crate) fn roughdielectric(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    let distribution = distribution(p)?;
    let (alpha_u, alpha_v) = alphas(ctx, p)?;
    Ok(MaterialModel::RoughDielectric {
        distribution,
        alpha_u,
        alpha_v,
        int_ior: ior(p, "int_ior", "bk7")?,
        ext_ior: ior(p, "ext_ior", "air")?,
        specular_r: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
        specular_t: ctx.color(p, "specular_transmittance", ColorUse::Reflectance, [1.0; 3])?,
        sample_visible: p.bool_or("sample_visible", true)?,
    })
}
