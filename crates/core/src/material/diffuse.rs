//! `diffuse`: Lambertian `reflectance` (default 0.5, a colour or a texture).

use super::MaterialModel;
use crate::plugin::{BResult, BuildCtx};
use bslc_scene::{ColorUse, Props};

pub(crate) fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    Ok(MaterialModel::Diffuse {
        reflectance: ctx.color(p, "reflectance", ColorUse::Reflectance, [0.5; 3])?,
    })
}
