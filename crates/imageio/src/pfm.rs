//! Portable Float Map (PFM): `PF` (RGB) or `Pf` (grey) header, width and height, a scale whose
//! sign gives the byte order (negative = little endian), then 32-bit floats with rows stored
//! **bottom to top** (the format's rule), flipped here to our top-first convention.
//!
//! We write little endian (`-1.0`) and accept both byte orders when reading; the scale's
//! magnitude is ignored (the values are absolute radiance for our purposes).

use crate::atomic::write_bytes_atomic;
use crate::error::ImageError;
use crate::{Channel, Image};
use std::path::Path;

/// Writes `R, G, B` (or `Y` / a single channel as grey `Pf`) as little-endian PFM.
pub fn write_pfm(path: impl AsRef<Path>, image: &Image) -> Result<(), ImageError> {
    let path = path.as_ref();
    image.validate().map_err(|m| ImageError::invalid(path, m))?;
    let idx = image
        .color_channels()
        .ok_or_else(|| ImageError::invalid(path, "PFM needs channels R,G,B or Y"))?;
    let grey = idx[0] == idx[1] && idx[1] == idx[2];
    let comps: &[usize] = if grey { &idx[..1] } else { &idx[..] };
    let (w, h) = (image.width, image.height);
    let header = format!("{}\n{w} {h}\n-1.0\n", if grey { "Pf" } else { "PF" });
    let mut bytes = Vec::with_capacity(header.len() + 4 * comps.len() * w * h);
    bytes.extend_from_slice(header.as_bytes());
    for y in (0..h).rev() {
        for x in 0..w {
            for &c in comps {
                bytes.extend_from_slice(&image.channels[c].data[y * w + x].to_le_bytes());
            }
        }
    }
    write_bytes_atomic(path, &bytes)
}

/// Reads a PFM file (either byte order).
pub fn read_pfm(path: impl AsRef<Path>) -> Result<Image, ImageError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| ImageError::io(path, "cannot read", &e))?;
    parse_pfm(path, &bytes)
}

fn parse_pfm(path: &Path, bytes: &[u8]) -> Result<Image, ImageError> {
    // Header: three whitespace-separated tokens after the magic, then exactly one whitespace
    // byte before the raster.
    let mut pos = 0usize;
    let mut token = |what: &str| -> Result<String, ImageError> {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && pos - start < 64 {
            pos += 1;
        }
        if start == pos {
            return Err(ImageError::format(
                path,
                format!("PFM header: missing {what}"),
            ));
        }
        Ok(String::from_utf8_lossy(&bytes[start..pos]).into_owned())
    };
    let magic = token("magic")?;
    let comps = match magic.as_str() {
        "PF" => 3,
        "Pf" => 1,
        _ => {
            return Err(ImageError::format(
                path,
                format!("not a PFM file (magic '{magic}')"),
            ))
        }
    };
    let parse_dim = |s: String, what: &str| -> Result<usize, ImageError> {
        s.parse::<usize>()
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| ImageError::format(path, format!("PFM header: bad {what} '{s}'")))
    };
    let w = parse_dim(token("width")?, "width")?;
    let h = parse_dim(token("height")?, "height")?;
    let scale_s = token("scale")?;
    let scale: f32 = scale_s
        .parse()
        .ok()
        .filter(|s: &f32| s.is_finite() && *s != 0.0)
        .ok_or_else(|| ImageError::format(path, format!("PFM header: bad scale '{scale_s}'")))?;
    if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
        return Err(ImageError::format(
            path,
            "truncated: PFM header not terminated",
        ));
    }
    pos += 1;
    let little = scale < 0.0;
    let n = w
        .checked_mul(h)
        .and_then(|n| n.checked_mul(comps))
        .filter(|&n| n <= (1usize << 34))
        .ok_or_else(|| ImageError::format(path, format!("PFM size {w}x{h} is too large")))?;
    let raster = &bytes[pos..];
    if raster.len() / 4 < n {
        return Err(ImageError::format(
            path,
            format!(
                "truncated: expected {} bytes of pixel data ({w}x{h}x{comps} floats), file has {}",
                n * 4,
                raster.len()
            ),
        ));
    }
    let mut planes = vec![vec![0.0f32; w * h]; comps];
    for (i, chunk) in raster[..n * 4].chunks_exact(4).enumerate() {
        let b = [chunk[0], chunk[1], chunk[2], chunk[3]];
        let v = if little {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        };
        let px = i / comps;
        let (x, y_from_bottom) = (px % w, px / w);
        planes[i % comps][(h - 1 - y_from_bottom) * w + x] = v;
    }
    let names: &[&str] = if comps == 3 { &["R", "G", "B"] } else { &["Y"] };
    let channels = names
        .iter()
        .zip(planes)
        .map(|(n, data)| Channel {
            name: (*n).to_string(),
            data,
        })
        .collect();
    Ok(Image {
        width: w,
        height: h,
        channels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn big_endian_grey_is_read_bottom_up() {
        let mut f = b"Pf\n2 2\n1.0\n".to_vec();
        for v in [1.0f32, 2.0, 3.0, 4.0] {
            f.extend_from_slice(&v.to_be_bytes());
        }
        let img = parse_pfm(Path::new("x.pfm"), &f).unwrap();
        // File rows are bottom first: (1,2) is the bottom row, so the top row is (3,4).
        assert_eq!(img.channels[0].name, "Y");
        assert_eq!(img.channels[0].data, vec![3.0, 4.0, 1.0, 2.0]);
    }

    #[test]
    fn truncated_and_garbage_headers_are_errors() {
        let p = Path::new("t.pfm");
        for bad in [
            &b""[..],
            b"PF",
            b"PF\n2",
            b"PF\n2 2\n",
            b"PF\n2 2\n-1.0",
            b"P6\n2 2\n255\n",
        ] {
            assert!(
                parse_pfm(p, bad).is_err(),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
        let e = parse_pfm(p, b"PF\n2 2\n-1.0\n\0\0\0\0").unwrap_err();
        assert!(
            e.to_string().contains("truncated: expected 48 bytes"),
            "{e}"
        );
    }
}
