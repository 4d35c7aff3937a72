//! `checkerboard`: `color0` where ⌊2u⌋ + ⌊2v⌋ is even, else `color1` (defaults 0.4 and 0.2).

use super::{Texture, UvTransform};
use crate::plugin::{rgb, BResult, BuildCtx};
use bslc_scene::Props;

pub(crate) fn from_props(_ctx: &mut BuildCtx, p: &Props, to_uv: UvTransform) -> BResult<Texture> {
    let c0 = p.rgb_or("color0", [0.4; 3])?;
    let c1 = p.rgb_or("color1", [0.2; 3])?;
    Ok(Texture::Checkerboard {
        color0: rgb(c0),
        color1: rgb(c1),
        to_uv,
    })
}
