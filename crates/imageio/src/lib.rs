//! Image file formats of the renderer: OpenEXR, PFM and 8-bit PNG output; EXR, PFM, PNG, JPEG,
//! BMP and Radiance HDR input.
//!
//! Conventions:
//! - An [`Image`] is a set of named `f32` planes ([`Channel`]), row-major, top row first, all of
//!   `width * height` samples. Colour channels are `R`, `G`, `B` (optionally `A`, or `Y` for grey);
//!   extra layers use dotted names (`albedo.R`), the convention of OpenEXR and of Mitsuba 3's
//!   `mi.Bitmap`, which reads only the first part of a file (so we write one part).
//! - Values are linear radiance. PNG output applies exposure `2^stops` then the sRGB OETF
//!   (IEC 61966-2-1); 8/16-bit inputs are decoded through the inverse unless the caller asks for
//!   raw values ([`Decode::Raw`], Mitsuba's `raw` bitmap flag: masks and alpha).
//! - Every write is atomic (temporary sibling, fsync, rename; see [`atomic`]), every failure is an
//!   [`ImageError`] naming the file; nothing here panics on a bad file.

mod atomic;
mod color;
mod error;
mod exr_io;
mod ldr;
pub mod metrics;
mod pfm;

pub use atomic::write_bytes_atomic;
pub use color::{linear_to_srgb, srgb_to_linear};
pub use error::{ImageError, ImageErrorKind};
pub use exr_io::{read_exr, read_exr_with_metadata, write_exr, write_exr_with, ExrCompression};
pub use ldr::write_png;
pub use pfm::{read_pfm, write_pfm};

use std::path::Path;

/// One named plane of samples, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    pub data: Vec<f32>,
}

/// A multi-channel floating-point image (see the module conventions).
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub channels: Vec<Channel>,
}

/// How integer-valued (8/16-bit) inputs are turned into floats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decode {
    /// Colour channels go through the inverse sRGB transfer function; alpha stays linear.
    /// Right for reflectance textures.
    Linear,
    /// Values are only rescaled to [0, 1]. Right for masks, alpha and roughness maps.
    Raw,
}

impl Image {
    /// An image with no channels yet.
    pub fn new(width: usize, height: usize) -> Image {
        Image {
            width,
            height,
            channels: Vec::new(),
        }
    }

    /// An image with channels `R`, `G`, `B` from interleaved RGB data (`3 * width * height`
    /// values). A wrong length is not checked here but reported by every writer.
    pub fn rgb(width: usize, height: usize, data: Vec<f32>) -> Image {
        let mut img = Image::new(width, height);
        let [r, g, b] = deinterleave3(&data);
        img.channels.push(Channel {
            name: "R".into(),
            data: r,
        });
        img.channels.push(Channel {
            name: "G".into(),
            data: g,
        });
        img.channels.push(Channel {
            name: "B".into(),
            data: b,
        });
        img
    }

    pub fn pixel_count(&self) -> usize {
        self.width * self.height
    }

    /// Adds one channel.
    pub fn add_channel(&mut self, name: impl Into<String>, data: Vec<f32>) {
        self.channels.push(Channel {
            name: name.into(),
            data,
        });
    }

    /// Adds `prefix.R`, `prefix.G`, `prefix.B` from interleaved RGB data (an AOV layer).
    pub fn add_channels(&mut self, prefix: &str, rgb: &[f32]) {
        let [r, g, b] = deinterleave3(rgb);
        self.add_channel(format!("{prefix}.R"), r);
        self.add_channel(format!("{prefix}.G"), g);
        self.add_channel(format!("{prefix}.B"), b);
    }

    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }

    pub fn channel_mut(&mut self, name: &str) -> Option<&mut Channel> {
        self.channels.iter_mut().find(|c| c.name == name)
    }

    /// Indices of the channels that make up colour: `R,G,B`, else `Y` three times, else the only
    /// channel three times.
    pub fn color_channels(&self) -> Option<[usize; 3]> {
        let idx = |n: &str| self.channels.iter().position(|c| c.name == n);
        if let (Some(r), Some(g), Some(b)) = (idx("R"), idx("G"), idx("B")) {
            return Some([r, g, b]);
        }
        if let Some(y) = idx("Y") {
            return Some([y, y, y]);
        }
        if self.channels.len() == 1 {
            return Some([0, 0, 0]);
        }
        None
    }

    /// Colour of pixel (x, y) (see [`Image::color_channels`]); `None` outside or without colour.
    pub fn rgb_at(&self, x: usize, y: usize) -> Option<[f32; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let [r, g, b] = self.color_channels()?;
        let i = y * self.width + x;
        let get = |c: usize| self.channels[c].data.get(i).copied();
        Some([get(r)?, get(g)?, get(b)?])
    }

    /// Alpha of pixel (x, y): channel `A` if present, else 1.
    pub fn alpha_at(&self, x: usize, y: usize) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        match self.channel("A") {
            Some(a) => a.data.get(y * self.width + x).copied(),
            None => Some(1.0),
        }
    }

    /// Interleaved RGB of the whole image (`3 * width * height` values), for textures.
    pub fn to_rgb_interleaved(&self) -> Option<Vec<f32>> {
        let [r, g, b] = self.color_channels()?;
        let n = self.pixel_count();
        let (r, g, b) = (
            &self.channels[r].data,
            &self.channels[g].data,
            &self.channels[b].data,
        );
        if r.len() != n || g.len() != n || b.len() != n {
            return None;
        }
        let mut out = Vec::with_capacity(3 * n);
        for i in 0..n {
            out.extend_from_slice(&[r[i], g[i], b[i]]);
        }
        Some(out)
    }

    /// Interleaved RGBA of the whole image (`4 * width * height` values); alpha 1 without `A`.
    pub fn to_rgba_interleaved(&self) -> Option<Vec<f32>> {
        let rgb = self.to_rgb_interleaved()?;
        let n = self.pixel_count();
        let alpha = match self.channel("A") {
            Some(a) if a.data.len() == n => Some(&a.data),
            Some(_) => return None,
            None => None,
        };
        let mut out = Vec::with_capacity(4 * n);
        for i in 0..n {
            out.extend_from_slice(&rgb[3 * i..3 * i + 3]);
            out.push(alpha.map_or(1.0, |a| a[i]));
        }
        Some(out)
    }

    /// Checks what every writer needs: a size whose sample count fits, channel lengths equal to
    /// `width * height`, unique non-empty names, at least one channel.
    pub fn validate(&self) -> Result<(), String> {
        let n = self
            .width
            .checked_mul(self.height)
            .ok_or_else(|| format!("image size {}x{} overflows", self.width, self.height))?;
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} is empty",
                self.width, self.height
            ));
        }
        if self.channels.is_empty() {
            return Err("image has no channels".into());
        }
        for (i, c) in self.channels.iter().enumerate() {
            if c.name.is_empty() {
                return Err(format!("channel {i} has an empty name"));
            }
            if c.data.len() != n {
                return Err(format!(
                    "channel '{}' has {} samples, expected {} ({}x{})",
                    c.name,
                    c.data.len(),
                    n,
                    self.width,
                    self.height
                ));
            }
            if self.channels[..i].iter().any(|o| o.name == c.name) {
                return Err(format!("duplicate channel name '{}'", c.name));
            }
        }
        Ok(())
    }
}

/// Same as [`Image::rgb`].
pub fn rgb(width: usize, height: usize, data: Vec<f32>) -> Image {
    Image::rgb(width, height, data)
}

fn deinterleave3(data: &[f32]) -> [Vec<f32>; 3] {
    let n = data.len() / 3;
    let mut out = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    for px in data.chunks_exact(3) {
        for k in 0..3 {
            out[k].push(px[k]);
        }
    }
    out
}

/// The extensions [`write_image`] understands, for error messages.
pub const WRITE_EXTENSIONS: &str = ".exr, .png, .pfm";
/// The extensions [`read_image`] understands, for error messages.
pub const READ_EXTENSIONS: &str = ".exr, .pfm, .png, .jpg/.jpeg, .bmp, .hdr";

fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Writes `image` in the format named by the extension of `path` (`.exr`, `.png`, `.pfm`).
/// `metadata` is stored only by EXR, `exposure_stops` is used only by PNG.
pub fn write_image(
    path: impl AsRef<Path>,
    image: &Image,
    metadata: &[(String, String)],
    exposure_stops: f32,
) -> Result<(), ImageError> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "exr" => write_exr(path, image, metadata),
        "png" => write_png(path, image, exposure_stops),
        "pfm" => write_pfm(path, image),
        other => Err(ImageError::unsupported(
            path,
            format!("unknown output extension '{other}' (supported: {WRITE_EXTENSIONS})"),
        )),
    }
}

/// Reads an image as linear floats ([`Decode::Linear`]).
pub fn read_image(path: impl AsRef<Path>) -> Result<Image, ImageError> {
    read_image_with(path, Decode::Linear)
}

/// Reads an image; `decode` says how 8/16-bit formats are mapped to floats (EXR, PFM and HDR are
/// floating point already and are returned unchanged).
pub fn read_image_with(path: impl AsRef<Path>, decode: Decode) -> Result<Image, ImageError> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "exr" => read_exr(path),
        "pfm" => read_pfm(path),
        "png" | "jpg" | "jpeg" | "bmp" | "hdr" => ldr::read_with_image_crate(path, decode),
        other => Err(ImageError::unsupported(
            path,
            format!("unknown image extension '{other}' (supported: {READ_EXTENSIONS})"),
        )),
    }
}
