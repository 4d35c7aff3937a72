//! `bitmap`: an image file looked up at `(u·W, v·H)` after `to_uv`, filtered `bilinear`
//! (default) or `nearest`, wrapped by `wrap_mode` (repeat, mirror, clamp); 8-bit sRGB images are
//! linearised unless `raw` is set. [`load_bitmap`] is shared with the `envmap` emitter.

use super::{Bitmap, Texture, UvTransform, WrapMode};
use crate::plugin::{required_file, BResult, BuildCtx};
use bslc_math::Vec3;
use bslc_scene::{Diagnostic, Props};
use std::path::Path;
use std::sync::Arc;

pub(crate) fn from_props(_ctx: &mut BuildCtx, p: &Props, to_uv: UvTransform) -> BResult<Texture> {
    let (path, span) = required_file(p, "texture file")?;
    let raw = p.bool_or("raw", false)?;
    let bilinear = match p.string_or("filter_type", "bilinear")? {
        "bilinear" => true,
        "nearest" => false,
        other => {
            return Err(Diagnostic::error(
                format!("invalid filter_type '{other}' (expected bilinear or nearest)"),
                p.property("filter_type").map(|x| x.value_span),
            ))
        }
    };
    let wrap = match p.string_or("wrap_mode", "repeat")? {
        "repeat" => WrapMode::Repeat,
        "mirror" => WrapMode::Mirror,
        "clamp" => WrapMode::Clamp,
        other => {
            return Err(Diagnostic::error(
                format!("invalid wrap_mode '{other}' (expected repeat, mirror or clamp)"),
                p.property("wrap_mode").map(|x| x.value_span),
            ))
        }
    };
    let _ = p.string("format")?;
    let bitmap = load_bitmap(&path, raw).map_err(|e| Diagnostic::error(e, span))?;
    Ok(Texture::Bitmap {
        bitmap: Arc::new(bitmap),
        bilinear,
        wrap,
        to_uv,
    })
}

/// Loads an image file as linear RGB texels (`raw`: no sRGB decoding of 8-bit images).
pub(crate) fn load_bitmap(path: &Path, raw: bool) -> Result<Bitmap, String> {
    let decode = if raw {
        bslc_imageio::Decode::Raw
    } else {
        bslc_imageio::Decode::Linear
    };
    let img = bslc_imageio::read_image_with(path, decode)
        .map_err(|e| format!("cannot load image: {e}"))?;
    let data = img
        .to_rgb_interleaved()
        .ok_or_else(|| format!("cannot load image '{}': no colour channels", path.display()))?;
    if img.width == 0 || img.height == 0 {
        return Err(format!("image '{}' is empty", path.display()));
    }
    let texels = data
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    Ok(Bitmap {
        width: img.width,
        height: img.height,
        texels,
    })
}
