//! `plastic` and `roughplastic`: a diffuse base (`diffuse_reflectance`, default 0.5) under a
//! dielectric coating (`int_ior` default "polypropylene", `ext_ior` "air"),
//! `specular_reflectance`, `nonlinear`; the rough one with a microfacet `distribution` and a
//! constant `alpha` (its tables are built once per material).

use super::{distribution, ior, scalar, MaterialModel, Scalar};
use crate::plugin::{BResult, BuildCtx};
use bslc_bsdf::RoughPlasticLut;
use bslc_scene::{ColorUse, Props};

pub(crate) fn plastic(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    Ok(MaterialModel::Plastic {
        diffuse: ctx.color(p, "diffuse_reflectance", ColorUse::Reflectance, [0.5; 3])?,
        specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
        int_ior: ior(p, "int_ior", "polypropylene")?,
        ext_ior: ior(p, "ext_ior", "air")?,
        nonlinear: p.bool_or("nonlinear", false)?,
    })
}

pub(crate) fn roughplastic(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    let distribution = distribution(p)?;
    let alpha = match scalar(ctx, p, "alpha", 0.1)? {
        Scalar::Value(v) => v,
        Scalar::Texture(_) => {
            return Err(
                p.error("unsupported: textured alpha on roughplastic (Mitsuba's is constant too)")
            )
        }
    };
    let int_ior = ior(p, "int_ior", "polypropylene")?;
    let ext_ior = ior(p, "ext_ior", "air")?;
    Ok(MaterialModel::RoughPlastic {
        lut: Box::new(RoughPlasticLut::new(distribution, alpha, int_ior, ext_ior)),
        diffuse: ctx.color(p, "diffuse_reflectance", ColorUse::Reflectance, [0.5; 3])?,
        specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
        nonlinear: p.bool_or("nonlinear", false)?,
        sample_visible: p.bool_or("sample_visible", true)?,
    })
}
