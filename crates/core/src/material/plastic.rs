//! `plastic` and `roughplastic`: a diffuse base (`diffuse_reflectance`, default 0.5) under a
//! dielectric coating (`int_ior` default "polypropylene", `ext_ior` "air"),
//! `specular_reflectance`, `nonlinear`; the rough one with a microfacet `distribution` and a
//! constant `alpha` (its tables are built once per material).

use super::{distribution, ior, scalar, BsdfPlugin, Scalar};
use crate::plugin::{BResult, BuildCtx};
use crate::texture::Texture;
use bslc_bsdf::{BsdfModel, Plastic, RoughPlastic, RoughPlasticLut};
use bslc_math::{Rgb, Vec2};
use bslc_scene::{ColorUse, Props};

#[derive(Clone, Debug)]
pub struct PlasticMaterial {
    pub diffuse: Texture,
    pub specular: Texture,
    pub int_ior: f32,
    pub ext_ior: f32,
    pub nonlinear: bool,
}

impl BsdfPlugin for PlasticMaterial {
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        Ok(PlasticMaterial {
            diffuse: ctx.color(p, "diffuse_reflectance", ColorUse::Reflectance, [0.5; 3])?,
            specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
            int_ior: ior(p, "int_ior", "polypropylene")?,
            ext_ior: ior(p, "ext_ior", "air")?,
            nonlinear: p.bool_or("nonlinear", false)?,
        })
    }

    #[inline]
    fn bsdf(&self, uv: Vec2) -> BsdfModel {
        Plastic::new(
            self.diffuse.eval(uv),
            self.specular.eval(uv),
            self.int_ior,
            self.ext_ior,
            self.nonlinear,
        )
        .into()
    }

    fn albedo(&self, uv: Vec2) -> Rgb {
        self.diffuse.eval(uv)
    }
}

#[derive(Clone, Debug)]
pub struct RoughPlasticMaterial {
    pub lut: Box<RoughPlasticLut>,
    pub diffuse: Texture,
    pub specular: Texture,
    pub nonlinear: bool,
    pub sample_visible: bool,
}

impl BsdfPlugin for RoughPlasticMaterial {
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        let distribution = distribution(p)?;
        let alpha = match scalar(ctx, p, "alpha", 0.1)? {
            Scalar::Value(v) => v,
            Scalar::Texture(_) => {
                return Err(p.error(
                    "unsupported: textured alpha on roughplastic (Mitsuba's is constant too)",
                ))
            }
        };
        let int_ior = ior(p, "int_ior", "polypropylene")?;
        let ext_ior = ior(p, "ext_ior", "air")?;
        Ok(RoughPlasticMaterial {
            lut: Box::new(RoughPlasticLut::new(distribution, alpha, int_ior, ext_ior)),
            diffuse: ctx.color(p, "diffuse_reflectance", ColorUse::Reflectance, [0.5; 3])?,
            specular: ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?,
            nonlinear: p.bool_or("nonlinear", false)?,
            sample_visible: p.bool_or("sample_visible", true)?,
        })
    }

    #[inline]
    fn bsdf(&self, uv: Vec2) -> BsdfModel {
        RoughPlastic::new(
            &self.lut,
            self.diffuse.eval(uv),
            self.specular.eval(uv),
            self.nonlinear,
            self.sample_visible,
        )
        .into()
    }

    fn albedo(&self, uv: Vec2) -> Rgb {
        self.diffuse.eval(uv)
    }
}
