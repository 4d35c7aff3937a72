//! `dielectric`, `thindielectric` and `roughdielectric`: interfaces between `ext_ior` (default
//! "air") and `int_ior` (default "bk7"), numbers or Mitsuba's names, with
//! `specular_reflectance` and `specular_transmittance`; the rough one with a microfacet
//! `distribution` and `alpha` or `alpha_u`/`alpha_v`.

use super::{alphas, distribution, ior, BsdfPlugin, Scalar};
use crate::plugin::{BResult, BuildCtx};
use crate::texture::Texture;
use bslc_bsdf::{BsdfModel, Dielectric, MicrofacetType, RoughDielectric, ThinDielectric};
use bslc_math::{Rgb, Vec2};
use bslc_scene::{ColorUse, Props};

/// The properties the smooth kinds share.
#[derive(Clone, Debug)]
pub struct SmoothDielectric {
    pub int_ior: f32,
    pub ext_ior: f32,
    pub specular_r: Texture,
    pub specular_t: Texture,
}

impl SmoothDielectric {
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        let int_ior = ior(p, "int_ior", "bk7")?;
        let ext_ior = ior(p, "ext_ior", "air")?;
        let specular_r = ctx.color(p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?;
        let specular_t = ctx.color(p, "specular_transmittance", ColorUse::Reflectance, [1.0; 3])?;
        Ok(SmoothDielectric {
            int_ior,
            ext_ior,
            specular_r,
            specular_t,
        })
    }
}

/// A smooth kind: its type (a [`SmoothDielectric`]) and its `bslc-bsdf` model.
macro_rules! smooth_kind {
    ($(#[$doc:meta])* $Ty:ident => $Model:ident) => {
        $(#[$doc])*
        #[derive(Clone, Debug)]
        pub struct $Ty(pub SmoothDielectric);

        impl BsdfPlugin for $Ty {
            const TRANSMISSIVE: bool = true;

            fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
                Ok($Ty(SmoothDielectric::from_props(ctx, p)?))
            }

            #[inline]
            fn bsdf(&self, uv: Vec2) -> BsdfModel {
                let d = &self.0;
                $Model::new(d.int_ior, d.ext_ior, d.specular_r.eval(uv), d.specular_t.eval(uv))
                    .into()
            }

            fn albedo(&self, uv: Vec2) -> Rgb {
                self.0.specular_t.eval(uv)
            }

            fn uses_uv(&self) -> bool {
                self.0.specular_r.as_constant().is_none()
                    || self.0.specular_t.as_constant().is_none()
            }
        }
    };
}

smooth_kind!(
    /// `dielectric`: a smooth interface.
    DielectricMaterial => Dielectric
);
smooth_kind!(
    /// `thindielectric`: a smooth thin slab.
    ThinDielectricMaterial => ThinDielectric
);

/// `roughdielectric`.
#[derive(Clone, Debug)]
pub struct RoughDielectricMaterial {
    pub distribution: MicrofacetType,
    pub alpha_u: Scalar,
    pub alpha_v: Scalar,
    pub int_ior: f32,
    pub ext_ior: f32,
    pub specular_r: Texture,
    pub specular_t: Texture,
    pub sample_visible: bool,
}

impl BsdfPlugin for RoughDielectricMaterial {
    const TRANSMISSIVE: bool = true;

    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        let distribution = distribution(p)?;
        let (alpha_u, alpha_v) = alphas(ctx, p)?;
        Ok(RoughDielectricMaterial {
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

    #[inline]
    fn bsdf(&self, uv: Vec2) -> BsdfModel {
        RoughDielectric::new(
            self.distribution,
            self.alpha_u.eval(uv),
            self.alpha_v.eval(uv),
            self.int_ior,
            self.ext_ior,
            self.specular_r.eval(uv),
            self.specular_t.eval(uv),
            self.sample_visible,
        )
        .into()
    }

    fn albedo(&self, uv: Vec2) -> Rgb {
        self.specular_t.eval(uv)
    }
}
