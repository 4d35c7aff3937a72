//! Textures: constant values, bitmaps and checkerboards with Mitsuba 3's conventions.
//!
//! - `bitmap`: image rows are stored top row first and looked up at `(u·W, v·H)` after the
//!   `to_uv` transform (Mitsuba's OBJ loader flips v by default so that this matches the usual
//!   convention). Filtering `bilinear` (default) or `nearest`; `wrap_mode` repeat (default),
//!   mirror or clamp. 8-bit sRGB images are linearised unless `raw` is set.
//! - `checkerboard`: `color0` where ⌊2u⌋ + ⌊2v⌋ is even, else `color1` (defaults 0.4 and 0.2).
//!
//! Each plugin reads its properties in its own file ([`bitmap`], [`checkerboard`]); [`TEXTURES`]
//! maps the XML names to them.

pub mod bitmap;
pub mod checkerboard;

pub(crate) use bitmap::load_bitmap;

use crate::plugin::{BResult, BuildCtx, Registry};
use bslc_math::{Rgb, Vec2};
use bslc_scene::{ObjectId, Props};
use std::sync::Arc;

/// Reads a texture's own properties; `to_uv` (common to all) is read by [`build_texture`].
pub(crate) type TextureCtor = fn(&mut BuildCtx, &Props, UvTransform) -> BResult<Texture>;

/// The texture plugins, by XML `type=` name.
pub(crate) static TEXTURES: Registry<TextureCtor> = Registry::new(
    "texture",
    &[
        ("bitmap", bitmap::from_props),
        ("checkerboard", checkerboard::from_props),
    ],
);

/// Builds texture object `id` (uncached; [`BuildCtx::texture`] caches).
pub(crate) fn build_texture(ctx: &mut BuildCtx, id: ObjectId) -> BResult<Texture> {
    let ctor = TEXTURES.get(ctx.desc, id)?;
    let p = Props::new(ctx.desc, id);
    let to_uv = UvTransform::from_mat4(&p.transform_or("to_uv", glam::DMat4::IDENTITY)?);
    let t = ctor(ctx, &p, to_uv)?;
    ctx.finish(&p);
    Ok(t)
}

/// How coordinates outside [0, 1) are mapped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WrapMode {
    Repeat,
    Mirror,
    Clamp,
}

/// A bitmap's pixels (linear RGB, top row first).
#[derive(Debug)]
pub struct Bitmap {
    pub width: usize,
    pub height: usize,
    pub texels: Vec<Rgb>,
}

/// A 2-D affine uv transform (`to_uv`): uv' = M · (u, v, 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub m: [[f32; 3]; 2],
}

impl UvTransform {
    pub const IDENTITY: UvTransform = UvTransform {
        m: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
    };

    /// From a 4×4 matrix acting on (u, v, 0, 1), as Mitsuba's `to_uv` does.
    pub fn from_mat4(m: &glam::DMat4) -> UvTransform {
        let c = m.to_cols_array_2d();
        UvTransform {
            m: [
                [c[0][0] as f32, c[1][0] as f32, c[3][0] as f32],
                [c[0][1] as f32, c[1][1] as f32, c[3][1] as f32],
            ],
        }
    }

    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        Vec2::new(
            self.m[0][0] * uv.x + self.m[0][1] * uv.y + self.m[0][2],
            self.m[1][0] * uv.x + self.m[1][1] * uv.y + self.m[1][2],
        )
    }
}

/// A spatially varying RGB quantity.
#[derive(Clone, Debug)]
pub enum Texture {
    Constant(Rgb),
    Bitmap {
        bitmap: Arc<Bitmap>,
        bilinear: bool,
        wrap: WrapMode,
        to_uv: UvTransform,
    },
    Checkerboard {
        color0: Rgb,
        color1: Rgb,
        to_uv: UvTransform,
    },
}

fn wrap(i: i64, n: usize, mode: WrapMode) -> usize {
    let n = n as i64;
    match mode {
        WrapMode::Repeat => i.rem_euclid(n) as usize,
        WrapMode::Clamp => i.clamp(0, n - 1) as usize,
        WrapMode::Mirror => {
            let p = i.rem_euclid(2 * n);
            (if p < n { p } else { 2 * n - 1 - p }) as usize
        }
    }
}

impl Texture {
    /// Value at texture coordinates `uv`.
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Checkerboard {
                color0,
                color1,
                to_uv,
            } => {
                let p = to_uv.apply(uv);
                let a = (2.0 * p.x).floor() as i64 + (2.0 * p.y).floor() as i64;
                if a.rem_euclid(2) == 0 {
                    *color0
                } else {
                    *color1
                }
            }
            Texture::Bitmap {
                bitmap,
                bilinear,
                wrap: mode,
                to_uv,
            } => {
                let p = to_uv.apply(uv);
                let (w, h) = (bitmap.width, bitmap.height);
                let x = p.x * w as f32;
                let y = p.y * h as f32;
                let texel =
                    |ix: i64, iy: i64| bitmap.texels[wrap(iy, h, *mode) * w + wrap(ix, w, *mode)];
                if !*bilinear {
                    return texel(x.floor() as i64, y.floor() as i64);
                }
                let (fx, fy) = (x - 0.5, y - 0.5);
                let (x0, y0) = (fx.floor(), fy.floor());
                let (tx, ty) = (fx - x0, fy - y0);
                let (x0, y0) = (x0 as i64, y0 as i64);
                let a = texel(x0, y0) * (1.0 - tx) + texel(x0 + 1, y0) * tx;
                let b = texel(x0, y0 + 1) * (1.0 - tx) + texel(x0 + 1, y0 + 1) * tx;
                a * (1.0 - ty) + b * ty
            }
        }
    }

    /// Mean value over the texture domain (for light power estimates and albedo hints).
    pub fn mean(&self) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Checkerboard { color0, color1, .. } => (*color0 + *color1) * 0.5,
            Texture::Bitmap { bitmap, .. } => {
                let s: Rgb = bitmap.texels.iter().copied().sum();
                s / bitmap.texels.len().max(1) as f32
            }
        }
    }

    /// Whether the texture is a constant.
    pub fn as_constant(&self) -> Option<Rgb> {
        match self {
            Texture::Constant(c) => Some(*c),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bitmap_2x2() -> Texture {
        let texels = vec![
            Rgb::new(0.0, 0.0, 0.0),
            Rgb::new(1.0, 0.0, 0.0),
            Rgb::new(0.0, 1.0, 0.0),
            Rgb::new(0.0, 0.0, 1.0),
        ];
        Texture::Bitmap {
            bitmap: Arc::new(Bitmap {
                width: 2,
                height: 2,
                texels,
            }),
            bilinear: true,
            wrap: WrapMode::Repeat,
            to_uv: UvTransform::IDENTITY,
        }
    }

    #[test]
    fn bilinear_hits_texel_centres_and_interpolates() {
        let t = bitmap_2x2();
        assert_eq!(t.eval(Vec2::new(0.25, 0.25)), Rgb::new(0.0, 0.0, 0.0));
        assert_eq!(t.eval(Vec2::new(0.75, 0.25)), Rgb::new(1.0, 0.0, 0.0));
        assert_eq!(t.eval(Vec2::new(0.25, 0.75)), Rgb::new(0.0, 1.0, 0.0));
        let mid = t.eval(Vec2::new(0.5, 0.25));
        assert!((mid - Rgb::new(0.5, 0.0, 0.0)).length() < 1e-6);
        // repeat: u = 1.25 equals u = 0.25
        assert_eq!(t.eval(Vec2::new(1.25, 0.25)), t.eval(Vec2::new(0.25, 0.25)));
        assert!((t.mean() - Rgb::splat(0.25)).length() < 1e-6);
    }

    #[test]
    fn wrap_modes() {
        assert_eq!(wrap(-1, 4, WrapMode::Repeat), 3);
        assert_eq!(wrap(-1, 4, WrapMode::Clamp), 0);
        assert_eq!(wrap(-1, 4, WrapMode::Mirror), 0);
        assert_eq!(wrap(4, 4, WrapMode::Mirror), 3);
        assert_eq!(wrap(9, 4, WrapMode::Clamp), 3);
    }

    #[test]
    fn checkerboard_alternates() {
        let t = Texture::Checkerboard {
            color0: Rgb::splat(0.4),
            color1: Rgb::splat(0.2),
            to_uv: UvTransform::IDENTITY,
        };
        assert_eq!(t.eval(Vec2::new(0.1, 0.1)), Rgb::splat(0.4));
        assert_eq!(t.eval(Vec2::new(0.6, 0.1)), Rgb::splat(0.2));
        assert_eq!(t.eval(Vec2::new(0.6, 0.6)), Rgb::splat(0.4));
    }
}
