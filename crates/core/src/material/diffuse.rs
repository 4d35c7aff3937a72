//! `diffuse`: Lambertian `reflectance` (default 0.5, a colour or a texture).

use super::BsdfPlugin;
use crate::plugin::{BResult, BuildCtx};
use crate::texture::Texture;
use bslc_bsdf::{BsdfModel, Diffuse};
use bslc_math::{Rgb, Vec2};
use bslc_scene::{ColorUse, Props};

#[derive(Clone, Debug)]
pub struct DiffuseMaterial {
    pub reflectance: Texture,
}

impl BsdfPlugin for DiffuseMaterial {
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self> {
        Ok(DiffuseMaterial {
            reflectance: ctx.color(p, "reflectance", ColorUse::Reflectance, [0.5; 3])?,
        })
    }

    #[inline]
    fn bsdf(&self, uv: Vec2) -> BsdfModel {
        Diffuse::new(self.reflectance.eval(uv)).into()
    }

    fn albedo(&self, uv: Vec2) -> Rgb {
        self.reflectance.eval(uv)
    }

    fn uses_uv(&self) -> bool {
        self.reflectance.as_constant().is_none()
    }
}
