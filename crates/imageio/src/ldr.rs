//! 8-bit output (PNG) and the formats read through the `image` crate (PNG, JPEG, BMP, HDR).
//!
//! PNG output: colour times `2^exposure_stops`, clamped to [0, 1], sRGB OETF, rounded to 8 bits;
//! an `A` channel (if any) is written linearly as alpha; a grey image (`Y` or a single channel)
//! is written as an 8-bit grey PNG.
//!
//! Input: integer formats are scaled to [0, 1] and, with [`Decode::Linear`], decoded through the
//! sRGB EOTF (colour only, never alpha); Radiance HDR is floating point and returned as is.

use crate::atomic::write_bytes_atomic;
use crate::color::{encode_srgb8, srgb8_table, srgb_to_linear};
use crate::error::ImageError;
use crate::{Channel, Decode, Image};
use image::{DynamicImage, ExtendedColorType, ImageEncoder};
use std::path::Path;

/// Writes an 8-bit sRGB PNG (see the module doc).
pub fn write_png(
    path: impl AsRef<Path>,
    image: &Image,
    exposure_stops: f32,
) -> Result<(), ImageError> {
    let path = path.as_ref();
    image.validate().map_err(|m| ImageError::invalid(path, m))?;
    if !exposure_stops.is_finite() {
        return Err(ImageError::invalid(
            path,
            format!("exposure {exposure_stops} is not finite"),
        ));
    }
    let (w, h) = (image.width, image.height);
    let (w32, h32) = match (u32::try_from(w), u32::try_from(h)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(ImageError::invalid(path, "image too large for PNG")),
    };
    let idx = image
        .color_channels()
        .ok_or_else(|| ImageError::invalid(path, "PNG needs channels R,G,B or Y"))?;
    let grey = idx[0] == idx[1] && idx[1] == idx[2];
    let alpha = image.channel("A").map(|c| &c.data);
    let scale = exposure_stops.exp2();
    let comps = if grey { 1 } else { 3 } + usize::from(alpha.is_some());
    let mut px = Vec::with_capacity(comps * w * h);
    let color: Vec<&Vec<f32>> = if grey {
        vec![&image.channels[idx[0]].data]
    } else {
        idx.iter().map(|&c| &image.channels[c].data).collect()
    };
    for i in 0..w * h {
        for c in &color {
            px.push(encode_srgb8(c[i] * scale));
        }
        if let Some(a) = alpha {
            let v = if a[i].is_nan() {
                0.0
            } else {
                a[i].clamp(0.0, 1.0)
            };
            px.push((v * 255.0 + 0.5).floor() as u8);
        }
    }
    let ct = match (grey, alpha.is_some()) {
        (true, false) => ExtendedColorType::L8,
        (true, true) => ExtendedColorType::La8,
        (false, false) => ExtendedColorType::Rgb8,
        (false, true) => ExtendedColorType::Rgba8,
    };
    let mut encoded = Vec::new();
    image::codecs::png::PngEncoder::new(&mut encoded)
        .write_image(&px, w32, h32, ct)
        .map_err(|e| ImageError::invalid(path, format!("PNG encoding failed: {e}")))?;
    write_bytes_atomic(path, &encoded)
}

fn map_image_error(path: &Path, e: image::ImageError) -> ImageError {
    use image::ImageError as E;
    match e {
        E::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            ImageError::format(path, "truncated image file")
        }
        E::IoError(io) => ImageError::io(path, "cannot read", &io),
        E::Unsupported(u) => ImageError::unsupported(path, u.to_string()),
        E::Limits(l) => ImageError::unsupported(path, format!("image exceeds limits: {l}")),
        other => ImageError::format(path, other.to_string()),
    }
}

/// Reads PNG / JPEG / BMP / HDR (and anything else the enabled `image` codecs recognise).
pub(crate) fn read_with_image_crate(path: &Path, decode: Decode) -> Result<Image, ImageError> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| ImageError::io(path, "cannot open", &e))?
        .with_guessed_format()
        .map_err(|e| ImageError::io(path, "cannot read", &e))?;
    let img = reader.decode().map_err(|e| map_image_error(path, e))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let names: &[&str] = match (img.color().has_color(), img.color().has_alpha()) {
        (false, false) => &["Y"],
        (false, true) => &["Y", "A"],
        (true, false) => &["R", "G", "B"],
        (true, true) => &["R", "G", "B", "A"],
    };
    let k = names.len();
    // Interleaved samples as floats; `is_color[c]` says whether plane c gets the sRGB decode.
    let lut = srgb8_table();
    let linear = decode == Decode::Linear;
    let samples: Vec<f32> = match &img {
        DynamicImage::ImageLuma8(b) => to_f32_u8(b.as_raw(), k, linear, &lut),
        DynamicImage::ImageLumaA8(b) => to_f32_u8(b.as_raw(), k, linear, &lut),
        DynamicImage::ImageRgb8(b) => to_f32_u8(b.as_raw(), k, linear, &lut),
        DynamicImage::ImageRgba8(b) => to_f32_u8(b.as_raw(), k, linear, &lut),
        DynamicImage::ImageLuma16(b) => to_f32_u16(b.as_raw(), k, linear),
        DynamicImage::ImageLumaA16(b) => to_f32_u16(b.as_raw(), k, linear),
        DynamicImage::ImageRgb16(b) => to_f32_u16(b.as_raw(), k, linear),
        DynamicImage::ImageRgba16(b) => to_f32_u16(b.as_raw(), k, linear),
        DynamicImage::ImageRgb32F(b) => b.as_raw().clone(),
        DynamicImage::ImageRgba32F(b) => b.as_raw().clone(),
        other => {
            return Err(ImageError::unsupported(
                path,
                format!("unsupported pixel layout {:?}", other.color()),
            ))
        }
    };
    if samples.len() != w * h * k {
        return Err(ImageError::format(
            path,
            "decoder returned a wrong number of samples",
        ));
    }
    let mut channels: Vec<Channel> = names
        .iter()
        .map(|n| Channel {
            name: (*n).to_string(),
            data: Vec::with_capacity(w * h),
        })
        .collect();
    for px in samples.chunks_exact(k) {
        for (c, v) in channels.iter_mut().zip(px) {
            c.data.push(*v);
        }
    }
    Ok(Image {
        width: w,
        height: h,
        channels,
    })
}

/// Alpha is the last component of LA / RGBA layouts and is never sRGB-decoded.
fn is_alpha(component: usize, k: usize) -> bool {
    (k == 2 || k == 4) && component == k - 1
}

fn to_f32_u8(raw: &[u8], k: usize, linear: bool, lut: &[f32; 256]) -> Vec<f32> {
    raw.iter()
        .enumerate()
        .map(|(i, &v)| {
            if linear && !is_alpha(i % k, k) {
                lut[v as usize]
            } else {
                f32::from(v) / 255.0
            }
        })
        .collect()
}

fn to_f32_u16(raw: &[u16], k: usize, linear: bool) -> Vec<f32> {
    raw.iter()
        .enumerate()
        .map(|(i, &v)| {
            let x = f32::from(v) / 65535.0;
            if linear && !is_alpha(i % k, k) {
                srgb_to_linear(x)
            } else {
                x
            }
        })
        .collect()
}
