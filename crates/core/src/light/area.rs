//! `area`: a one-sided emitter of `radiance` (a colour or a texture) nested in a shape, emitting
//! on the side of the shading normal. Mesh emitters are sampled uniformly in area (triangles by
//! area, then uniformly in the triangle); spheres by the cone they subtend from the reference
//! point for next-event estimation and uniformly in area for emission.

use super::distribution::AreaDistribution;
use super::{Emitter, EmitterSite, LeSample, LiSample};
use crate::plugin::{BResult, BuildCtx};
use crate::scene::{Interaction, Scene, Shape, ShapeGeometry};
use crate::texture::Texture;
use bslc_math::{luminance, warp, Frame, Rgb, Vec2, Vec3, INV_PI, PI};
use bslc_scene::{ColorUse, Props};
use std::sync::Arc;

#[derive(Clone, Debug)]
pub struct AreaLight {
    /// Index of the shape that emits.
    pub shape: u32,
    pub radiance: Texture,
    pub dist: Arc<AreaDistribution>,
}

impl AreaLight {
    /// An area light on `shape` (computing its sampling distribution).
    pub fn new(scene_shapes: &[Shape], shape: u32, radiance: Texture) -> AreaLight {
        let dist = match &scene_shapes[shape as usize].geometry {
            ShapeGeometry::Mesh(m) => {
                let areas: Vec<f32> = m.triangles.iter().map(|t| m.triangle_area(t)).collect();
                AreaDistribution::new(&areas)
            }
            ShapeGeometry::Sphere { radius, .. } => {
                AreaDistribution::single(4.0 * PI * radius * radius)
            }
        };
        AreaLight {
            shape,
            radiance,
            dist: Arc::new(dist),
        }
    }
}

impl Emitter for AreaLight {
    /// Reads the emitter's own property (`radiance`) and attaches it to the shape it is nested in.
    fn from_site(ctx: &mut BuildCtx, p: &Props, site: &EmitterSite) -> BResult<AreaLight> {
        let radiance = ctx.color(p, "radiance", ColorUse::Emission, [1.0; 3])?;
        let Some(s) = site.shape else {
            return Err(p.error("an 'area' emitter must be nested in a shape"));
        };
        Ok(AreaLight::new(site.shapes, s, radiance))
    }

    fn power(&self, _disk: f32) -> f32 {
        PI * self.dist.total_area * luminance(self.radiance.mean())
    }

    /// Radiance emitted from a surface interaction toward direction `w`.
    #[inline]
    fn emitted(&self, its: &Interaction, w: Vec3) -> Rgb {
        if its.frame.n.dot(w) > 0.0 {
            self.radiance.eval(its.uv)
        } else {
            Rgb::ZERO
        }
    }

    fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
        let sh = &scene.shapes[self.shape as usize];
        match &sh.geometry {
            ShapeGeometry::Sphere { center, radius } => {
                let (p, n, pdf_solid) =
                    sample_sphere_cone(*center, *radius, p_ref, u, sh.flip_normals)?;
                let v = p - p_ref;
                let dist2 = v.length_squared();
                let d = dist2.sqrt();
                let wi = v / d;
                let le = if n.dot(-wi) > 0.0 {
                    // The uv (two inverse trig calls) only for a textured radiance.
                    match self.radiance.as_constant() {
                        Some(c) => c,
                        None => self.radiance.eval(sphere_uv(*center, p)),
                    }
                } else {
                    Rgb::ZERO
                };
                Some(LiSample {
                    wi,
                    dist: d,
                    radiance: le,
                    pdf: pdf_solid,
                    p,
                    n,
                    delta: false,
                    infinite: false,
                })
            }
            ShapeGeometry::Mesh(_) => {
                let (p, n, uv) = self.sample_mesh_point(scene, u)?;
                let v = p - p_ref;
                let dist2 = v.length_squared();
                if !(dist2 > 0.0) {
                    return None;
                }
                let d = dist2.sqrt();
                let wi = v / d;
                let cos_l = n.dot(-wi);
                if cos_l <= 0.0 {
                    return None;
                }
                let pdf = dist2 / (cos_l * self.dist.total_area);
                Some(LiSample {
                    wi,
                    dist: d,
                    radiance: self.radiance.eval(uv),
                    pdf,
                    p,
                    n,
                    delta: false,
                    infinite: false,
                })
            }
        }
    }

    fn pdf_li(&self, scene: &Scene, p_ref: Vec3, p: Vec3, n: Vec3) -> f32 {
        let sh = &scene.shapes[self.shape as usize];
        match &sh.geometry {
            ShapeGeometry::Sphere { center, radius } => {
                sphere_cone_pdf(*center, *radius, p_ref, p, n)
            }
            ShapeGeometry::Mesh(_) => {
                let v = p - p_ref;
                let d2 = v.length_squared();
                let cos_l = n.dot(-v) / d2.sqrt();
                if cos_l <= 0.0 || !(d2 > 0.0) {
                    return 0.0;
                }
                d2 / (cos_l * self.dist.total_area)
            }
        }
    }

    fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        let sh = &scene.shapes[self.shape as usize];
        let (p, n, uv) = match &sh.geometry {
            ShapeGeometry::Sphere { center, radius } => {
                let w = warp::square_to_uniform_sphere(u_pos.x, u_pos.y);
                let p = *center + w * *radius;
                let n = if sh.flip_normals { -w } else { w };
                (p, n, sphere_uv(*center, p))
            }
            ShapeGeometry::Mesh(_) => self.sample_mesh_point(scene, u_pos)?,
        };
        let local = warp::square_to_cosine_hemisphere(u_dir.x, u_dir.y);
        let dir = Frame::from_normal(n).to_world(local);
        Some(LeSample {
            p,
            n,
            dir,
            le: self.radiance.eval(uv),
            pdf_pos: 1.0 / self.dist.total_area,
            pdf_dir: local.z * INV_PI,
            delta_pos: false,
            delta_dir: false,
        })
    }

    fn pdf_le(&self, _scene: &Scene, n: Vec3, dir: Vec3) -> (f32, f32) {
        (1.0 / self.dist.total_area, n.dot(dir).max(0.0) * INV_PI)
    }
}

impl AreaLight {
    /// Uniform point on a mesh emitter: (position, shading-side normal, uv).
    fn sample_mesh_point(&self, scene: &Scene, u: Vec2) -> Option<(Vec3, Vec3, Vec2)> {
        let sh = &scene.shapes[self.shape as usize];
        let ShapeGeometry::Mesh(m) = &sh.geometry else {
            return None;
        };
        if m.triangles.is_empty() || !(self.dist.total_area > 0.0) {
            return None;
        }
        let (ti, ur) = self.dist.sample(u.x);
        let [i0, i1, i2] = m.triangles[ti];
        let b = warp::square_to_uniform_triangle(ur, u.y);
        let w = 1.0 - b.x - b.y;
        let (p0, p1, p2) = (
            m.positions[i0 as usize],
            m.positions[i1 as usize],
            m.positions[i2 as usize],
        );
        let p = p0 * w + p1 * b.x + p2 * b.y;
        let mut n = match &m.normals {
            Some(ns) => (ns[i0 as usize] * w + ns[i1 as usize] * b.x + ns[i2 as usize] * b.y)
                .normalize_or_zero(),
            None => (p1 - p0).cross(p2 - p0).normalize_or_zero(),
        };
        if n == Vec3::ZERO {
            n = (p1 - p0).cross(p2 - p0).normalize_or_zero();
        }
        if sh.flip_normals {
            n = -n;
        }
        let uv = match &m.uvs {
            Some(t) => t[i0 as usize] * w + t[i1 as usize] * b.x + t[i2 as usize] * b.y,
            None => b,
        };
        Some((p, n, uv))
    }
}

fn sphere_uv(center: Vec3, p: Vec3) -> Vec2 {
    let n = (p - center).normalize_or_zero();
    let phi = n.y.atan2(n.x);
    let phi = if phi < 0.0 { phi + 2.0 * PI } else { phi };
    Vec2::new(phi * 0.5 * INV_PI, n.z.clamp(-1.0, 1.0).acos() * INV_PI)
}

/// Whether `p_ref` is inside (or on) the sphere: there the cone is undefined and sampling falls
/// back to uniform area sampling.
#[inline]
fn inside_sphere(dc2: f32, r2: f32) -> bool {
    dc2 <= r2 * (1.0 + 1e-4)
}

/// Solid-angle density at `p_ref` of a uniform area sample `p` (normal `n`) on a sphere of
/// squared radius `r2` (None where the sample is seen edge-on).
#[inline]
fn sphere_area_pdf(p_ref: Vec3, p: Vec3, n: Vec3, r2: f32) -> Option<f32> {
    let v = p - p_ref;
    let d2 = v.length_squared();
    let cos_l = n.dot(-v).abs() / d2.sqrt();
    if cos_l <= 0.0 {
        return None;
    }
    Some(d2 / (cos_l * 4.0 * PI * r2))
}

/// Samples the cone of directions subtended by a sphere from outside (uniform in solid angle);
/// inside the sphere falls back to uniform area sampling. Returns (point, normal, solid-angle pdf).
fn sample_sphere_cone(
    center: Vec3,
    radius: f32,
    p_ref: Vec3,
    u: Vec2,
    flip: bool,
) -> Option<(Vec3, Vec3, f32)> {
    let dc = center - p_ref;
    let dc2 = dc.length_squared();
    let r2 = radius * radius;
    if inside_sphere(dc2, r2) {
        let w = warp::square_to_uniform_sphere(u.x, u.y);
        let p = center + w * radius;
        let pdf = sphere_area_pdf(p_ref, p, w, r2)?;
        return Some((p, if flip { -w } else { w }, pdf));
    }
    let dist_c = dc2.sqrt();
    let sin2_max = r2 / dc2;
    let cos_max = bslc_math::safe_sqrt(1.0 - sin2_max);
    // 1 − cos_max computed stably for tiny spheres.
    let one_minus_cos = sin2_max / (1.0 + cos_max);
    let cos_t = 1.0 - u.x * one_minus_cos;
    let sin2_t = (u.x * one_minus_cos) * (2.0 - u.x * one_minus_cos);
    let sin_t = bslc_math::safe_sqrt(sin2_t);
    let phi = 2.0 * PI * u.y;
    let f = Frame::from_normal(dc / dist_c);
    let wi = f.to_world(Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t));
    // Intersect the ray with the sphere (near root) for the sampled point.
    let b = wi.dot(dc);
    let disc = (r2 - (dc - wi * b).length_squared()).max(0.0);
    let t = b - disc.sqrt();
    let p = p_ref + wi * t.max(0.0);
    let n = (p - center).normalize_or_zero();
    Some((
        p,
        if flip { -n } else { n },
        1.0 / (2.0 * PI * one_minus_cos),
    ))
}

fn sphere_cone_pdf(center: Vec3, radius: f32, p_ref: Vec3, p: Vec3, n: Vec3) -> f32 {
    let dc2 = (center - p_ref).length_squared();
    let r2 = radius * radius;
    if inside_sphere(dc2, r2) {
        return sphere_area_pdf(p_ref, p, n, r2).unwrap_or(0.0);
    }
    let sin2_max = r2 / dc2;
    let cos_max = bslc_math::safe_sqrt(1.0 - sin2_max);
    1.0 / (2.0 * PI * (sin2_max / (1.0 + cos_max)))
}
