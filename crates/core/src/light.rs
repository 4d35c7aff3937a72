//! Emitters with Mitsuba 3's semantics, each with the two families of sampling that the
//! integrators need, and every density that MIS needs (pbrt-v4 §12 and Veach 1997 §10 notation):
//!
//! - **Incident sampling** (next-event estimation) from a reference point: `sample_li` returns a
//!   direction toward the light, the unoccluded emitted radiance along it, and its solid-angle
//!   density; `pdf_li` gives that density for a light point hit by a BSDF-sampled ray.
//! - **Emission sampling** (light subpaths): `sample_le` returns a point, normal, direction, the
//!   emitted quantity and the densities of position (area measure) and direction (solid angle);
//!   `pdf_le` evaluates both for a given point and direction.
//!
//! Conventions: `w` directions point *away from the light* for emission and *toward the light*
//! from the reference point for incident sampling. Delta positions (point, spot) and delta
//! directions (directional) are flagged; their "pdf" is 1 and the value carries the delta's
//! weight. Area emitters are one-sided: they emit on the side of the shading normal. Distant
//! emitters (directional, constant, envmap) emit from a disk of the scene's bounding-sphere radius.
//!
//! Emitter types: `area` (radiance, constant or texture), `point` (intensity), `spot` (intensity,
//! cutoff_angle (20°), beam_width (¾ cutoff) with Mitsuba's linear angular falloff), `directional`
//! (irradiance, direction), `constant` (radiance), `envmap` (equirectangular, scale, to_world;
//! Mitsuba's mapping `u = atan2(x, −z)/2π`, `v = acos(y)/π` in the map's local frame, and its
//! lookup: columns at texel centres, rows on a pole-to-pole lattice, see `lattice_eval`).

use crate::scene::{Interaction, Scene, ShapeGeometry};
use crate::texture::Texture;
use bslc_math::{luminance, warp, Frame, Rgb, Vec2, Vec3, INV_PI, PI};
use std::sync::Arc;

/// Inverts a normalised f32 CDF: the bin containing `u` and `u` rescaled to [0, 1) within it.
fn pick_cdf(cdf: &[f32], u: f32) -> (usize, f32) {
    let i = cdf.partition_point(|&c| c <= u).min(cdf.len() - 1);
    let lo = if i == 0 { 0.0 } else { cdf[i - 1] };
    let hi = cdf[i];
    let ur = if hi > lo {
        ((u - lo) / (hi - lo)).clamp(0.0, 1.0 - f32::EPSILON)
    } else {
        0.5
    };
    (i, ur)
}

/// Sampling distribution over a mesh's triangles (proportional to area).
#[derive(Clone, Debug, Default)]
pub struct AreaDistribution {
    cdf: Vec<f32>,
    pub total_area: f32,
}

impl AreaDistribution {
    fn new(areas: &[f32]) -> AreaDistribution {
        let mut cdf = Vec::with_capacity(areas.len());
        let mut acc = 0.0f64;
        for &a in areas {
            acc += a as f64;
            cdf.push(acc as f32);
        }
        let total = acc as f32;
        if total > 0.0 {
            cdf.iter_mut().for_each(|c| *c /= total);
        }
        AreaDistribution {
            cdf,
            total_area: total,
        }
    }

    /// Picks a triangle and rescales `u` for reuse.
    fn sample(&self, u: f32) -> (usize, f32) {
        pick_cdf(&self.cdf, u)
    }
}

/// A 2-D piecewise-constant distribution (rows × columns), for environment maps.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    w: usize,
    h: usize,
    /// Per row: conditional CDF over columns (w entries, normalised).
    cond_cdf: Vec<f32>,
    /// Marginal CDF over rows.
    marg_cdf: Vec<f32>,
}

impl Distribution2D {
    fn new(weights: &[f32], w: usize, h: usize) -> Distribution2D {
        let mut cond_cdf = vec![0.0f32; w * h];
        let mut row_sums = vec![0.0f64; h];
        for y in 0..h {
            let mut acc = 0.0f64;
            for x in 0..w {
                acc += weights[y * w + x].max(0.0) as f64;
                cond_cdf[y * w + x] = acc as f32;
            }
            row_sums[y] = acc;
            for x in 0..w {
                cond_cdf[y * w + x] = if acc > 0.0 {
                    (cond_cdf[y * w + x] as f64 / acc) as f32
                } else {
                    (x + 1) as f32 / w as f32
                };
            }
        }
        let total: f64 = row_sums.iter().sum();
        let mut marg_cdf = vec![0.0f32; h];
        let mut acc = 0.0f64;
        for y in 0..h {
            acc += row_sums[y];
            marg_cdf[y] = if total > 0.0 {
                (acc / total) as f32
            } else {
                (y + 1) as f32 / h as f32
            };
        }
        Distribution2D {
            w,
            h,
            cond_cdf,
            marg_cdf,
        }
    }

    fn pick(cdf: &[f32], u: f32) -> (usize, f32) {
        pick_cdf(cdf, u)
    }

    /// Probability of bin `i` of a normalised CDF: the step actually taken by [`Self::pick`].
    /// (Deriving it from the f32 CDF rather than from the weights keeps sampling and density
    /// consistent for bins whose probability is near the CDF's float spacing.)
    #[inline]
    fn step(cdf: &[f32], i: usize) -> f32 {
        let lo = if i == 0 { 0.0 } else { cdf[i - 1] };
        cdf[i] - lo
    }

    /// Continuous sample in [0,1)² and the probability of its cell.
    fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (y, uy) = Self::pick(&self.marg_cdf, u.y);
        let row = &self.cond_cdf[y * self.w..(y + 1) * self.w];
        let (x, ux) = Self::pick(row, u.x);
        let p = Self::step(&self.marg_cdf, y) * Self::step(row, x);
        (
            Vec2::new(Self::in_cell(x, ux, self.w), Self::in_cell(y, uy, self.h)),
            p,
        )
    }

    /// (i + t)/n, kept strictly inside cell i: for t near 1 the division rounds up to (i + 1)/n,
    /// which [`Self::cell_pmf`] would attribute to the next cell.
    #[inline]
    fn in_cell(i: usize, t: f32, n: usize) -> f32 {
        let x = (i as f32 + t) / n as f32;
        let hi = (i + 1) as f32 / n as f32;
        if x < hi && ((x * n as f32) as usize) <= i {
            x
        } else {
            // The largest float below hi that still maps to cell i.
            let mut y = f32::from_bits(hi.to_bits() - 1);
            while y > 0.0 && (y * n as f32) as usize > i {
                y = f32::from_bits(y.to_bits() - 1);
            }
            y
        }
    }

    fn cell_pmf(&self, uv: Vec2) -> f32 {
        let x = ((uv.x * self.w as f32) as usize).min(self.w - 1);
        let y = ((uv.y * self.h as f32) as usize).min(self.h - 1);
        let row = &self.cond_cdf[y * self.w..(y + 1) * self.w];
        Self::step(&self.marg_cdf, y) * Self::step(row, x)
    }
}

/// An equirectangular environment map.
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
}

impl EnvMap {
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

/// The kinds of emitter.
#[derive(Clone, Debug)]
pub enum LightKind {
    Area {
        shape: u32,
        radiance: Texture,
        dist: Arc<AreaDistribution>,
    },
    Point {
        position: Vec3,
        intensity: Rgb,
    },
    Spot {
        position: Vec3,
        frame: Frame,
        intensity: Rgb,
        cutoff: f32,
        beam: f32,
        cos_cutoff: f32,
        cos_beam: f32,
    },
    Directional {
        dir: Vec3,
        irradiance: Rgb,
    },
    Constant {
        radiance: Rgb,
    },
    Envmap {
        map: Arc<EnvMap>,
        to_world: glam::Mat3,
        to_local: glam::Mat3,
        scale: f32,
    },
}

/// An emitter of the scene.
#[derive(Clone, Debug)]
pub struct Light {
    pub kind: LightKind,
    pub type_name: String,
    /// Shape index for area emitters.
    pub shape: Option<u32>,
}

/// Result of incident (NEE) sampling.
#[derive(Clone, Copy, Debug)]
pub struct LiSample {
    /// Unit direction from the reference point toward the light.
    pub wi: Vec3,
    /// Distance to the light point (infinite for distant lights).
    pub dist: f32,
    /// Emitted radiance arriving along `wi` (unoccluded); for delta lights the intensity/d² or
    /// irradiance.
    pub radiance: Rgb,
    /// Solid-angle density at the reference point (1 for delta lights).
    pub pdf: f32,
    /// Light point and its normal (for distant lights a far point and −wi).
    pub p: Vec3,
    pub n: Vec3,
    pub delta: bool,
    pub infinite: bool,
}

/// Result of emission sampling.
#[derive(Clone, Copy, Debug)]
pub struct LeSample {
    pub p: Vec3,
    /// Surface normal at `p` (the emission axis for point-like lights, `dir` for distant ones).
    pub n: Vec3,
    /// Emission direction (away from the light).
    pub dir: Vec3,
    /// Emitted radiance (or intensity / irradiance for delta lights) along `dir`.
    pub le: Rgb,
    /// Density of `p` in area measure (1 for delta positions).
    pub pdf_pos: f32,
    /// Density of `dir` in solid angle (1 for delta directions).
    pub pdf_dir: f32,
    pub delta_pos: bool,
    pub delta_dir: bool,
}

#[inline]
fn spot_falloff(cos_t: f32, cutoff: f32, beam: f32, cos_cutoff: f32, cos_beam: f32) -> f32 {
    if cos_t <= cos_cutoff {
        return 0.0;
    }
    if cos_t >= cos_beam {
        return 1.0;
    }
    ((cutoff - cos_t.clamp(-1.0, 1.0).acos()) / (cutoff - beam)).clamp(0.0, 1.0)
}

impl Light {
    /// Builds an area light on `shape` (computing its sampling distribution).
    pub fn area(scene_shapes: &[crate::scene::Shape], shape: u32, radiance: Texture) -> Light {
        let dist = match &scene_shapes[shape as usize].geometry {
            ShapeGeometry::Mesh(m) => {
                let areas: Vec<f32> = m
                    .triangles
                    .iter()
                    .map(|t| {
                        let (a, b, c) = (
                            m.positions[t[0] as usize],
                            m.positions[t[1] as usize],
                            m.positions[t[2] as usize],
                        );
                        0.5 * (b - a).cross(c - a).length()
                    })
                    .collect();
                AreaDistribution::new(&areas)
            }
            ShapeGeometry::Sphere { radius, .. } => AreaDistribution {
                cdf: vec![1.0],
                total_area: 4.0 * PI * radius * radius,
            },
        };
        Light {
            kind: LightKind::Area {
                shape,
                radiance,
                dist: Arc::new(dist),
            },
            type_name: "area".into(),
            shape: Some(shape),
        }
    }

    pub fn is_delta_position(&self) -> bool {
        matches!(self.kind, LightKind::Point { .. } | LightKind::Spot { .. })
    }

    pub fn is_delta_direction(&self) -> bool {
        matches!(self.kind, LightKind::Directional { .. })
    }

    /// Delta lights cannot be hit by rays.
    pub fn is_delta(&self) -> bool {
        self.is_delta_position() || self.is_delta_direction()
    }

    /// Distant lights (directional, constant, envmap) are "at infinity".
    pub fn is_infinite(&self) -> bool {
        matches!(
            self.kind,
            LightKind::Directional { .. } | LightKind::Constant { .. } | LightKind::Envmap { .. }
        )
    }

    /// Environment lights can be hit by escaping rays.
    pub fn is_environment(&self) -> bool {
        matches!(
            self.kind,
            LightKind::Constant { .. } | LightKind::Envmap { .. }
        )
    }

    /// Approximate emitted power (for light selection; any positive heuristic is unbiased).
    pub fn power(&self, scene_radius: f32) -> f32 {
        let disk = PI * scene_radius * scene_radius;
        match &self.kind {
            LightKind::Area { radiance, dist, .. } => {
                PI * dist.total_area * luminance(radiance.mean())
            }
            LightKind::Point { intensity, .. } => 4.0 * PI * luminance(*intensity),
            LightKind::Spot {
                intensity,
                cos_cutoff,
                cos_beam,
                ..
            } => 2.0 * PI * (1.0 - 0.5 * (cos_cutoff + cos_beam)) * luminance(*intensity),
            LightKind::Directional { irradiance, .. } => disk * luminance(*irradiance),
            LightKind::Constant { radiance } => 4.0 * PI * disk * luminance(*radiance),
            LightKind::Envmap { map, scale, .. } => 4.0 * PI * disk * luminance(map.mean) * scale,
        }
        .max(0.0)
    }

    /// Radiance emitted from a surface interaction toward direction `w` (area lights only).
    #[inline]
    pub fn emitted(&self, its: &Interaction, w: Vec3) -> Rgb {
        match &self.kind {
            LightKind::Area { radiance, .. } => {
                if its.frame.n.dot(w) > 0.0 {
                    radiance.eval(its.uv)
                } else {
                    Rgb::ZERO
                }
            }
            _ => Rgb::ZERO,
        }
    }

    /// Radiance arriving from direction `w` (toward the environment) for environment lights.
    #[inline]
    pub fn environment_radiance(&self, w: Vec3) -> Rgb {
        match &self.kind {
            LightKind::Constant { radiance } => *radiance,
            LightKind::Envmap {
                map,
                to_local,
                scale,
                ..
            } => map.eval(env_uv(*to_local * w)) * *scale,
            _ => Rgb::ZERO,
        }
    }

    /// Incident sampling from reference point `p_ref`.
    pub fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
        match &self.kind {
            LightKind::Area {
                shape,
                radiance,
                dist,
            } => {
                let sh = &scene.shapes[*shape as usize];
                match &sh.geometry {
                    ShapeGeometry::Sphere { center, radius } => {
                        let (p, n, pdf_solid) =
                            sample_sphere_cone(*center, *radius, p_ref, u, sh.flip_normals)?;
                        let v = p - p_ref;
                        let dist2 = v.length_squared();
                        let d = dist2.sqrt();
                        let wi = v / d;
                        let uvs = sphere_uv(*center, p);
                        let frame_n = n;
                        let le = if frame_n.dot(-wi) > 0.0 {
                            radiance.eval(uvs)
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
                        let (p, n, uv) = sample_mesh_point(scene, *shape, dist, u)?;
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
                        let pdf = dist2 / (cos_l * dist.total_area);
                        Some(LiSample {
                            wi,
                            dist: d,
                            radiance: radiance.eval(uv),
                            pdf,
                            p,
                            n,
                            delta: false,
                            infinite: false,
                        })
                    }
                }
            }
            LightKind::Point {
                position,
                intensity,
            } => {
                let v = *position - p_ref;
                let d2 = v.length_squared();
                if !(d2 > 0.0) {
                    return None;
                }
                let d = d2.sqrt();
                let wi = v / d;
                Some(LiSample {
                    wi,
                    dist: d,
                    radiance: *intensity / d2,
                    pdf: 1.0,
                    p: *position,
                    n: -wi,
                    delta: true,
                    infinite: false,
                })
            }
            LightKind::Spot {
                position,
                frame,
                intensity,
                cutoff,
                beam,
                cos_cutoff,
                cos_beam,
            } => {
                let v = *position - p_ref;
                let d2 = v.length_squared();
                if !(d2 > 0.0) {
                    return None;
                }
                let d = d2.sqrt();
                let wi = v / d;
                let f = spot_falloff(frame.n.dot(-wi), *cutoff, *beam, *cos_cutoff, *cos_beam);
                if f == 0.0 {
                    return None;
                }
                Some(LiSample {
                    wi,
                    dist: d,
                    radiance: *intensity * (f / d2),
                    pdf: 1.0,
                    p: *position,
                    n: -wi,
                    delta: true,
                    infinite: false,
                })
            }
            LightKind::Directional { dir, irradiance } => {
                let wi = -*dir;
                let far = 2.0 * scene.bounds_radius;
                Some(LiSample {
                    wi,
                    dist: f32::INFINITY,
                    radiance: *irradiance,
                    pdf: 1.0,
                    p: p_ref + wi * far,
                    n: *dir,
                    delta: true,
                    infinite: true,
                })
            }
            LightKind::Constant { radiance } => {
                let wi = warp::square_to_uniform_sphere(u.x, u.y);
                let far = 2.0 * scene.bounds_radius;
                Some(LiSample {
                    wi,
                    dist: f32::INFINITY,
                    radiance: *radiance,
                    pdf: warp::UNIFORM_SPHERE_PDF,
                    p: p_ref + wi * far,
                    n: -wi,
                    delta: false,
                    infinite: true,
                })
            }
            LightKind::Envmap {
                map,
                to_world,
                scale,
                ..
            } => {
                let (wi, uv, pdf) = map.sample_direction(to_world, u)?;
                let far = 2.0 * scene.bounds_radius;
                Some(LiSample {
                    wi,
                    dist: f32::INFINITY,
                    radiance: map.eval(uv) * *scale,
                    pdf,
                    p: p_ref + wi * far,
                    n: -wi,
                    delta: false,
                    infinite: true,
                })
            }
        }
    }

    /// Solid-angle density of [`Light::sample_li`] from `p_ref` producing the light point `p`
    /// with normal `n` (area lights), or direction `w` (environment lights; pass `p = p_ref + w`).
    pub fn pdf_li(&self, scene: &Scene, p_ref: Vec3, p: Vec3, n: Vec3) -> f32 {
        match &self.kind {
            LightKind::Area { shape, dist, .. } => {
                let sh = &scene.shapes[*shape as usize];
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
                        d2 / (cos_l * dist.total_area)
                    }
                }
            }
            LightKind::Constant { .. } => warp::UNIFORM_SPHERE_PDF,
            LightKind::Envmap { map, to_local, .. } => {
                let w = (p - p_ref).normalize_or_zero();
                env_pdf(map, *to_local * w)
            }
            _ => 0.0,
        }
    }

    /// Emission sampling with two 2-D uniforms (position, direction).
    pub fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        match &self.kind {
            LightKind::Area {
                shape,
                radiance,
                dist,
            } => {
                let sh = &scene.shapes[*shape as usize];
                let (p, n, uv) = match &sh.geometry {
                    ShapeGeometry::Sphere { center, radius } => {
                        let w = warp::square_to_uniform_sphere(u_pos.x, u_pos.y);
                        let p = *center + w * *radius;
                        let n = if sh.flip_normals { -w } else { w };
                        (p, n, sphere_uv(*center, p))
                    }
                    ShapeGeometry::Mesh(_) => sample_mesh_point(scene, *shape, dist, u_pos)?,
                };
                let local = warp::square_to_cosine_hemisphere(u_dir.x, u_dir.y);
                let dir = Frame::from_normal(n).to_world(local);
                Some(LeSample {
                    p,
                    n,
                    dir,
                    le: radiance.eval(uv),
                    pdf_pos: 1.0 / dist.total_area,
                    pdf_dir: local.z * INV_PI,
                    delta_pos: false,
                    delta_dir: false,
                })
            }
            LightKind::Point {
                position,
                intensity,
            } => {
                let dir = warp::square_to_uniform_sphere(u_dir.x, u_dir.y);
                Some(LeSample {
                    p: *position,
                    n: dir,
                    dir,
                    le: *intensity,
                    pdf_pos: 1.0,
                    pdf_dir: warp::UNIFORM_SPHERE_PDF,
                    delta_pos: true,
                    delta_dir: false,
                })
            }
            LightKind::Spot {
                position,
                frame,
                intensity,
                cutoff,
                beam,
                cos_cutoff,
                cos_beam,
            } => {
                let local = warp::square_to_uniform_cone(u_dir.x, u_dir.y, *cos_cutoff);
                let dir = frame.to_world(local);
                let f = spot_falloff(local.z, *cutoff, *beam, *cos_cutoff, *cos_beam);
                Some(LeSample {
                    p: *position,
                    n: frame.n,
                    dir,
                    le: *intensity * f,
                    pdf_pos: 1.0,
                    pdf_dir: warp::uniform_cone_pdf(*cos_cutoff),
                    delta_pos: true,
                    delta_dir: false,
                })
            }
            LightKind::Directional { dir, irradiance } => {
                let r = scene.bounds_radius;
                let p = disk_point(scene.bounds_center, *dir, r, u_pos);
                Some(LeSample {
                    p,
                    n: *dir,
                    dir: *dir,
                    le: *irradiance,
                    pdf_pos: 1.0 / (PI * r * r),
                    pdf_dir: 1.0,
                    delta_pos: false,
                    delta_dir: true,
                })
            }
            LightKind::Constant { radiance } => {
                let w = warp::square_to_uniform_sphere(u_dir.x, u_dir.y); // toward the environment
                let r = scene.bounds_radius;
                let dir = -w;
                let p = disk_point(scene.bounds_center, dir, r, u_pos);
                Some(LeSample {
                    p,
                    n: dir,
                    dir,
                    le: *radiance,
                    pdf_pos: 1.0 / (PI * r * r),
                    pdf_dir: warp::UNIFORM_SPHERE_PDF,
                    delta_pos: false,
                    delta_dir: false,
                })
            }
            LightKind::Envmap {
                map,
                to_world,
                scale,
                ..
            } => {
                let (w, uv, pdf_dir) = map.sample_direction(to_world, u_dir)?;
                let r = scene.bounds_radius;
                let dir = -w;
                let p = disk_point(scene.bounds_center, dir, r, u_pos);
                Some(LeSample {
                    p,
                    n: dir,
                    dir,
                    le: map.eval(uv) * *scale,
                    pdf_pos: 1.0 / (PI * r * r),
                    pdf_dir,
                    delta_pos: false,
                    delta_dir: false,
                })
            }
        }
    }

    /// Densities (area, solid angle) of [`Light::sample_le`] producing point `p` with normal `n`
    /// and direction `dir` (away from the light).
    pub fn pdf_le(&self, scene: &Scene, n: Vec3, dir: Vec3) -> (f32, f32) {
        match &self.kind {
            LightKind::Area { dist, .. } => (1.0 / dist.total_area, n.dot(dir).max(0.0) * INV_PI),
            LightKind::Point { .. } => (1.0, warp::UNIFORM_SPHERE_PDF),
            LightKind::Spot {
                frame, cos_cutoff, ..
            } => (
                1.0,
                if frame.n.dot(dir) > *cos_cutoff {
                    warp::uniform_cone_pdf(*cos_cutoff)
                } else {
                    0.0
                },
            ),
            LightKind::Directional { .. } => {
                (1.0 / (PI * scene.bounds_radius * scene.bounds_radius), 1.0)
            }
            LightKind::Constant { .. } => (
                1.0 / (PI * scene.bounds_radius * scene.bounds_radius),
                warp::UNIFORM_SPHERE_PDF,
            ),
            LightKind::Envmap { map, to_local, .. } => (
                1.0 / (PI * scene.bounds_radius * scene.bounds_radius),
                env_pdf(map, *to_local * -dir),
            ),
        }
    }
}

/// A point on the disk of radius r through `center` perpendicular to `dir`, moved back by r.
fn disk_point(center: Vec3, dir: Vec3, r: f32, u: Vec2) -> Vec3 {
    let f = Frame::from_normal(dir);
    let d = warp::square_to_concentric_disk(u.x, u.y) * r;
    center + f.s * d.x + f.t * d.y - dir * r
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

fn env_pdf(map: &EnvMap, w_local: Vec3) -> f32 {
    let uv = env_uv(w_local);
    // sin θ from the x/z components: 1 − y² loses all precision near the poles.
    let sin_t = (w_local.x * w_local.x + w_local.z * w_local.z).sqrt();
    if !(sin_t > 0.0) {
        return 0.0;
    }
    map.dist.cell_pmf(uv) * (map.width * map.height) as f32 / (2.0 * PI * PI * sin_t)
}

fn sphere_uv(center: Vec3, p: Vec3) -> Vec2 {
    let n = (p - center).normalize_or_zero();
    let phi = n.y.atan2(n.x);
    let phi = if phi < 0.0 { phi + 2.0 * PI } else { phi };
    Vec2::new(phi * 0.5 * INV_PI, n.z.clamp(-1.0, 1.0).acos() * INV_PI)
}

/// Uniform point on a mesh emitter: (position, shading-side normal, uv).
fn sample_mesh_point(
    scene: &Scene,
    shape: u32,
    dist: &AreaDistribution,
    u: Vec2,
) -> Option<(Vec3, Vec3, Vec2)> {
    let sh = &scene.shapes[shape as usize];
    let ShapeGeometry::Mesh(m) = &sh.geometry else {
        return None;
    };
    if m.triangles.is_empty() || !(dist.total_area > 0.0) {
        return None;
    }
    let (ti, ur) = dist.sample(u.x);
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
    if dc2 <= r2 * (1.0 + 1e-4) {
        let w = warp::square_to_uniform_sphere(u.x, u.y);
        let p = center + w * radius;
        let v = p - p_ref;
        let d2 = v.length_squared();
        let cos_l = w.dot(-v).abs() / d2.sqrt();
        if cos_l <= 0.0 {
            return None;
        }
        let pdf = d2 / (cos_l * 4.0 * PI * r2);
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
    if dc2 <= r2 * (1.0 + 1e-4) {
        let v = p - p_ref;
        let d2 = v.length_squared();
        let cos_l = n.dot(-v).abs() / d2.sqrt();
        if cos_l <= 0.0 {
            return 0.0;
        }
        return d2 / (cos_l * 4.0 * PI * r2);
    }
    let sin2_max = r2 / dc2;
    let cos_max = bslc_math::safe_sqrt(1.0 - sin2_max);
    1.0 / (2.0 * PI * (sin2_max / (1.0 + cos_max)))
}

/// Light selection proportional to emitted power (pbrt's `PowerLightSampler`). The pmf of light
/// i is the step cdf[i] − cdf[i−1] of the f32 CDF that [`LightSelection::sample`] inverts, not the
/// normalised power: for lights whose share is near the CDF's float spacing the two differ by
/// large factors (a share below half an ulp of its CDF entry is never sampled at all), and every
/// MIS weight and NEE estimate divides by the probability actually used.
#[derive(Clone, Debug, Default)]
pub struct LightSelection {
    /// Normalised, non-decreasing, last entry exactly 1.
    cdf: Vec<f32>,
    /// pmf[i] = cdf[i] − cdf[i−1] (f32), the exact probability that `sample` picks i.
    pmf: Vec<f32>,
}

impl LightSelection {
    pub fn by_power(lights: &[Light], scene_radius: f32) -> LightSelection {
        let powers: Vec<f64> = lights
            .iter()
            .map(|l| l.power(scene_radius) as f64)
            .collect();
        LightSelection::from_weights(&powers)
    }

    /// Selection proportional to `weights` (non-finite or negative entries count as 0; all zero:
    /// uniform).
    pub fn from_weights(weights: &[f64]) -> LightSelection {
        let mut p: Vec<f64> = weights
            .iter()
            .map(|&w| if w.is_finite() && w > 0.0 { w } else { 0.0 })
            .collect();
        let total: f64 = p.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            p.iter_mut().for_each(|v| *v = 1.0);
        }
        let total: f64 = p.iter().sum();
        let mut acc = 0.0f64;
        let mut cdf: Vec<f32> = p
            .iter()
            .map(|v| {
                acc += v / total;
                (acc as f32).min(1.0)
            })
            .collect();
        // The last entry must be exactly 1 so that every u in [0, 1) falls into a step of the
        // CDF: u ≥ cdf[last] < 1 would otherwise be clamped to the last light with a probability
        // the steps do not record. Trailing zero-weight lights keep a zero step.
        if let Some(last) = p.iter().rposition(|&v| v > 0.0) {
            cdf[last..].iter_mut().for_each(|c| *c = 1.0);
        }
        let pmf = (0..cdf.len())
            .map(|i| cdf[i] - if i == 0 { 0.0 } else { cdf[i - 1] })
            .collect();
        LightSelection { cdf, pmf }
    }

    /// Picks a light for u in [0, 1); returns (index, probability, rescaled u).
    #[inline]
    pub fn sample(&self, u: f32) -> Option<(u32, f32, f32)> {
        if self.cdf.is_empty() {
            return None;
        }
        // The first i with cdf[i] > u: then cdf[i−1] ≤ u < cdf[i], a non-empty step, so i has a
        // positive pmf (the clamp only matters for u ≥ 1, outside the contract).
        let i = self
            .cdf
            .partition_point(|&c| c <= u)
            .min(self.cdf.len() - 1);
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        let p = self.pmf[i];
        if !(p > 0.0) {
            return None;
        }
        let ur = ((u - lo) / p).clamp(0.0, 1.0 - f32::EPSILON);
        Some((i as u32, p, ur))
    }

    #[inline]
    pub fn pmf(&self, light: u32) -> f32 {
        self.pmf.get(light as usize).copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sampling a cell and looking the sample's uv up again gives the same cell probability.
    #[test]
    fn distribution2d_sample_and_cell_pmf_agree() {
        let (w, h) = (16, 8);
        let weights: Vec<f32> = (0..w * h)
            .map(|i| 0.01 + ((i * 37) % 11) as f32 * (i % 3) as f32)
            .collect();
        let d = Distribution2D::new(&weights, w, h);
        let mut rng = bslc_math::Pcg32::new(3, 4);
        for _ in 0..10_000 {
            let u = Vec2::new(rng.next_f32(), rng.next_f32());
            let (uv, p) = d.sample(u);
            let q = d.cell_pmf(uv);
            assert!((p - q).abs() <= 1e-6 * p, "u {u:?} uv {uv:?}: {p} vs {q}");
        }
    }

    /// Powers spanning 15 decades: f64-normalised shares and the f32 CDF steps disagree (the
    /// smallest shares are below the CDF's float spacing near 1). The pmf must be the CDF step,
    /// the exact preimage of each light under `sample` must be [cdf[i−1], cdf[i]), and the
    /// sampled frequencies must match the pmf.
    #[test]
    fn light_selection_pmf_is_the_f32_cdf_step() {
        let powers = [1e-9, 2.5e5, 3e-8, 1.0, 0.0, 7.3e-3, 1e6, 4e-2, 1e-12, 0.0];
        let sel = LightSelection::from_weights(&powers);
        let total: f64 = powers.iter().sum();
        let mut disagree = 0;
        for (i, &power) in powers.iter().enumerate() {
            let lo = if i == 0 { 0.0 } else { sel.cdf[i - 1] };
            let step = sel.cdf[i] - lo;
            assert_eq!(sel.pmf(i as u32), step, "light {i}");
            if (power / total) as f32 != step {
                disagree += 1;
            }
            if step > 0.0 {
                // Exact preimage: the first and last f32 of the step select i, with pmf step.
                let last = f32::from_bits(sel.cdf[i].to_bits() - 1);
                for u in [lo, last] {
                    let (j, p, ur) = sel.sample(u).expect("lights");
                    assert_eq!((j as usize, p), (i, step), "u {u}");
                    assert!((0.0..1.0).contains(&ur));
                }
                // The neighbours on either side belong to other lights.
                if lo > 0.0 {
                    let below = f32::from_bits(lo.to_bits() - 1);
                    assert_ne!(sel.sample(below).expect("lights").0 as usize, i);
                }
                if sel.cdf[i] < 1.0 {
                    assert_ne!(sel.sample(sel.cdf[i]).expect("lights").0 as usize, i);
                }
            }
        }
        // The chosen powers must exercise the difference (else this test could not fail before).
        assert!(disagree >= 3, "only {disagree} lights disagree");
        assert_eq!(*sel.cdf.last().expect("lights"), 1.0);
        // Zero-power lights and shares far below the spacing are never selected, with pmf 0.
        for i in [4usize, 8, 9] {
            assert_eq!(sel.pmf(i as u32), 0.0, "light {i}");
        }
        // Sampled frequencies on a fine uniform grid (every multiple of 2^-24 in [0, 1), the
        // resolution of the samplers' f32 uniforms): the count of grid points in a step
        // [lo, hi) with lo, hi multiples of 2^-24 is exactly step · 2^24; steps that are
        // not are below 2^-24 off.
        let n = 1u32 << 24;
        let mut counts = vec![0u64; powers.len()];
        for k in 0..n {
            let (i, p, _) = sel.sample(k as f32 / n as f32).expect("lights");
            assert_eq!(p, sel.pmf(i));
            counts[i as usize] += 1;
        }
        for (i, &c) in counts.iter().enumerate() {
            let expected = sel.pmf(i as u32) as f64 * n as f64;
            assert!(
                (c as f64 - expected).abs() <= 1.0,
                "light {i}: {c} grid points vs pmf·2^24 = {expected}"
            );
        }
    }
}
