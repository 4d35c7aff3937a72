//! `envmap`: an equirectangular environment map (`filename`, `scale`, `to_world`), with
//! Mitsuba's mapping `u = atan2(x, −z)/2π`, `v = acos(y)/π` in the map's local frame and its
//! lookup: columns at texel centres, rows on a pole-to-pole lattice (see [`lattice_eval`]).
//! Directions are sampled from a 2-D distribution over the texels (luminance × sin θ), the same
//! one for next-event estimation and emission, so both use the same density.

use super::distribution::Distribution2D;
use super::{distant_origin, distant_pdf_pos, Emitter, EmitterSite, LeSample, LiSample};
use crate::plugin::{BResult, BuildCtx};
use crate::scene::Scene;
use crate::texture::{load_bitmap, Texture, UvTransform, WrapMode};
use bslc_math::{luminance, Rgb, Vec2, Vec3, INV_PI, PI};
use bslc_scene::{Diagnostic, Props};
use std::sync::Arc;

/// An equirectangular environment map and its sampling distribution.
#[derive(Debug)]
pub struct EnvMap {
    pub texture: Texture,
    pub width: usize,
    pub height: usize,
    dist: Distribution2D,
    mean: Rgb,
}

impl EnvMap {
    /// Builds the map and its sampling distribution (luminance × sin θ per texel).
    pub fn new(texture: Texture, width: usize, height: usize) -> EnvMap {
        let mut weights = vec![0.0f32; width * height];
        for y in 0..height {
            let sin_t = ((y as f32 + 0.5) / height as f32 * PI).sin();
            for x in 0..width {
                let uv = Vec2::new(
                    (x as f32 + 0.5) / width as f32,
                    (y as f32 + 0.5) / height as f32,
                );
                // Bilinear lookups spread into neighbours: use the max of the 3×3 neighbourhood so
                // that every direction with radiance has positive density.
                let mut m = 0.0f32;
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let uvn =
                            uv + Vec2::new(dx as f32 / width as f32, dy as f32 / height as f32);
                        let uvn = Vec2::new(uvn.x.rem_euclid(1.0), uvn.y.clamp(0.0, 0.999_999));
                        m = m.max(luminance(lattice_eval(&texture, uvn)));
                    }
                }
                weights[y * width + x] = m * sin_t + 1e-6 * sin_t;
            }
        }
        let mean = texture.mean();
        EnvMap {
            dist: Distribution2D::new(&weights, width, height),
            texture,
            width,
            height,
            mean,
        }
    }

    /// Samples a world direction toward the environment: (direction, uv, solid-angle pdf).
    /// Shared by incident and emission sampling so both use the same density.
    #[inline]
    fn sample_direction(&self, to_world: &glam::Mat3, u: Vec2) -> Option<(Vec3, Vec2, f32)> {
        let (uv, cell_p) = self.dist.sample(u);
        let (wl, sin_t) = env_dir(uv);
        if !(sin_t > 0.0) || cell_p <= 0.0 {
            return None;
        }
        let w = (*to_world * wl).normalize();
        let pdf = cell_p * (self.width * self.height) as f32 / (2.0 * PI * PI * sin_t);
        Some((w, uv, pdf))
    }

    /// Solid-angle density of [`Self::sample_direction`] for a direction in the map's frame.
    fn pdf(&self, w_local: Vec3) -> f32 {
        let uv = env_uv(w_local);
        // sin θ from the x/z components: 1 − y² loses all precision near the poles.
        let sin_t = (w_local.x * w_local.x + w_local.z * w_local.z).sqrt();
        if !(sin_t > 0.0) {
            return 0.0;
        }
        self.dist.cell_pmf(uv) * (self.width * self.height) as f32 / (2.0 * PI * PI * sin_t)
    }

    /// Radiance of the map at `uv` (before `scale`), with Mitsuba 3's envmap lattice.
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        lattice_eval(&self.texture, uv)
    }
}

/// Mitsuba 3's envmap lookup (measured against mitsuba 3.9.1's `envmap.eval`): bilinear, columns
/// at texel centres `u = (x + ½)/W` wrapping around in φ, but rows on a lattice from pole to pole,
/// `v = y/(H − 1)` (row 0 at θ = 0, the last row at θ = π), clamped — not texel centres.
fn lattice_eval(texture: &Texture, uv: Vec2) -> Rgb {
    let Texture::Bitmap { bitmap, .. } = texture else {
        return texture.eval(uv);
    };
    let (w, h) = (bitmap.width, bitmap.height);
    let fx = uv.x * w as f32 - 0.5;
    let x0 = fx.floor();
    let tx = fx - x0;
    let x0 = (x0 as i64).rem_euclid(w as i64) as usize;
    let x1 = (x0 + 1) % w;
    let fy = (uv.y * (h.max(2) - 1) as f32).clamp(0.0, (h - 1) as f32);
    let y0 = (fy.floor() as usize).min(h - 1);
    let ty = fy - y0 as f32;
    let y1 = (y0 + 1).min(h - 1);
    let t = |x: usize, y: usize| bitmap.texels[y * w + x];
    let a = t(x0, y0) * (1.0 - tx) + t(x1, y0) * tx;
    let b = t(x0, y1) * (1.0 - tx) + t(x1, y1) * tx;
    a * (1.0 - ty) + b * ty
}

/// Mitsuba's equirectangular mapping: local direction → uv.
#[inline]
pub fn env_uv(w: Vec3) -> Vec2 {
    let u = w.x.atan2(-w.z) * (0.5 * INV_PI);
    let v = w.y.clamp(-1.0, 1.0).acos() * INV_PI;
    Vec2::new(u - u.floor(), v.min(0.999_999_94))
}

/// uv → local direction and sin θ.
#[inline]
fn env_dir(uv: Vec2) -> (Vec3, f32) {
    let phi = uv.x * 2.0 * PI;
    let theta = uv.y * PI;
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    // inverse of u = atan2(x, −z)/2π, v = acos(y)/π
    (Vec3::new(sp * st, ct, -cp * st), st)
}

/// The `envmap` emitter: a map placed by a rotation.
#[derive(Clone, Debug)]
pub struct EnvmapLight {
    pub map: Arc<EnvMap>,
    pub to_world: glam::Mat3,
    pub to_local: glam::Mat3,
    pub scale: f32,
}

impl Emitter for EnvmapLight {
    const INFINITE: bool = true;
    const ENVIRONMENT: bool = true;

    fn from_site(_ctx: &mut BuildCtx, p: &Props, site: &EmitterSite) -> BResult<EnvmapLight> {
        let desc = p.scene();
        let file = p.string_required("filename")?;
        let span = p.property("filename").map(|x| x.value_span);
        let Some(path) = desc.resolve_path(p.object().span, file) else {
            return Err(Diagnostic::error(
                format!("environment map not found: '{file}'"),
                span,
            ));
        };
        let bitmap = load_bitmap(&path, false).map_err(|e| Diagnostic::error(e, span))?;
        let (w, h) = (bitmap.width, bitmap.height);
        let tex = Texture::Bitmap {
            bitmap: Arc::new(bitmap),
            bilinear: true,
            wrap: WrapMode::Repeat,
            to_uv: UvTransform::IDENTITY,
        };
        let scale = p.float_or("scale", 1.0)? as f32;
        let m = glam::Mat3::from_mat4(site.to_world.as_mat4());
        let to_world3 = orthonormalize(m);
        Ok(EnvmapLight {
            map: Arc::new(EnvMap::new(tex, w, h)),
            to_world: to_world3,
            to_local: to_world3.transpose(),
            scale,
        })
    }

    fn power(&self, disk: f32) -> f32 {
        4.0 * PI * disk * luminance(self.map.mean) * self.scale
    }

    /// Radiance arriving from world direction `w` (toward the environment).
    #[inline]
    fn environment_radiance(&self, w: Vec3) -> Rgb {
        self.map.eval(env_uv(self.to_local * w)) * self.scale
    }

    fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
        let (wi, uv, pdf) = self.map.sample_direction(&self.to_world, u)?;
        let far = 2.0 * scene.bounds_radius;
        Some(LiSample {
            wi,
            dist: f32::INFINITY,
            radiance: self.map.eval(uv) * self.scale,
            pdf,
            p: p_ref + wi * far,
            n: -wi,
            delta: false,
            infinite: true,
        })
    }

    fn pdf_li(&self, _scene: &Scene, p_ref: Vec3, p: Vec3, _n: Vec3) -> f32 {
        let w = (p - p_ref).normalize_or_zero();
        self.map.pdf(self.to_local * w)
    }

    fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        let (w, uv, pdf_dir) = self.map.sample_direction(&self.to_world, u_dir)?;
        let dir = -w;
        Some(LeSample {
            p: distant_origin(scene, dir, u_pos),
            n: dir,
            dir,
            le: self.map.eval(uv) * self.scale,
            pdf_pos: distant_pdf_pos(scene),
            pdf_dir,
            delta_pos: false,
            delta_dir: false,
        })
    }

    fn pdf_le(&self, scene: &Scene, _n: Vec3, dir: Vec3) -> (f32, f32) {
        (distant_pdf_pos(scene), self.map.pdf(self.to_local * -dir))
    }
}

/// Gram–Schmidt on the columns of a 3×3 matrix (envmap rotations may carry scale).
fn orthonormalize(m: glam::Mat3) -> glam::Mat3 {
    let x = m.x_axis.normalize_or_zero();
    let y = (m.y_axis - x * x.dot(m.y_axis)).normalize_or_zero();
    let z = if x.cross(y).dot(m.z_axis) >= 0.0 {
        x.cross(y)
    } else {
        -x.cross(y)
    };
    glam::Mat3::from_cols(x, y, z)
}
