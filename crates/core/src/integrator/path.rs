//! `path`: unidirectional path tracing with next-event estimation and BSDF sampling combined by
//! multiple importance sampling (power heuristic, Veach 1997 §9.2), Russian roulette, and
//! Mitsuba 3's semantics for `max_depth` (number of path segments: 1 = emitters seen directly,
//! 2 = direct illumination, −1 = unbounded), `rr_depth` (default 5) and `hide_emitters`.
//!
//! This is the reference estimator every bidirectional integrator is checked against.
//! AOVs (first hit): `albedo.R/G/B`, `normal.X/Y/Z` (shading normal, world space), `depth.Z`
//! (distance along the camera ray).

use super::factory::{AnyIntegrator, IntegratorArgs};
use super::{Integrator, SampleContext, Technique};
use crate::camera::CameraRay;
use crate::scene::{Interaction, Scene};
use bslc_accel::Ray;
use bslc_bsdf::{BsdfUniforms, SurfaceBsdf, TransportMode};
use bslc_math::{max_component, Rgb, Vec3};
use bslc_scene::Diagnostic;

/// Settings of the path tracer.
#[derive(Clone, Debug)]
pub struct PathIntegrator {
    /// Maximum number of path segments (−1: unbounded).
    pub max_depth: i32,
    /// Depth from which Russian roulette starts.
    pub rr_depth: i32,
    pub hide_emitters: bool,
    /// Write albedo / normal / depth AOVs.
    pub aovs: bool,
}

impl Default for PathIntegrator {
    fn default() -> Self {
        PathIntegrator {
            max_depth: -1,
            rr_depth: 5,
            hide_emitters: false,
            aovs: false,
        }
    }
}

/// Power heuristic with β = 2.
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 && a2.is_finite() {
        a2 / (a2 + b2)
    } else if a.is_infinite() {
        1.0
    } else {
        0.0
    }
}

/// Next-event estimation at a surface point: light selection, light sampling, shadow ray and the
/// MIS weight against BSDF sampling. Returns the contribution without the path throughput.
pub fn estimate_direct(
    scene: &Scene,
    its: &Interaction,
    bsdf: &SurfaceBsdf,
    wo: Vec3,
    u_sel: f32,
    u: bslc_math::Vec2,
) -> Rgb {
    let Some((li, sel_pdf, _)) = scene.light_selection.sample(u_sel) else {
        return Rgb::ZERO;
    };
    let light = &scene.lights[li as usize];
    let Some(ls) = light.sample_li(scene, its.p, u) else {
        return Rgb::ZERO;
    };
    if ls.pdf <= 0.0 || ls.radiance == Rgb::ZERO {
        return Rgb::ZERO;
    }
    // f and the BSDF pdf for the MIS weight in one evaluation (same values as eval + pdf).
    let (f, bsdf_pdf) = bsdf.eval_and_pdf(wo, ls.wi, TransportMode::Radiance);
    if f == Rgb::ZERO {
        return Rgb::ZERO;
    }
    let o = its.spawn_point(ls.wi);
    let visible = if ls.infinite {
        !scene.occluded(&Ray::new(o, ls.wi, f32::INFINITY))
    } else {
        // Offset the far end off the light surface too.
        let target = bslc_accel::offset_ray_origin(ls.p, ls.n, -ls.wi);
        !scene.occluded_segment(o, target)
    };
    if !visible {
        return Rgb::ZERO;
    }
    let cos = bsdf.cos_shading(ls.wi);
    let light_pdf = ls.pdf * sel_pdf;
    let w = if ls.delta {
        1.0
    } else {
        power_heuristic(light_pdf, bsdf_pdf)
    };
    f * ls.radiance * (cos * w / light_pdf)
}

impl Integrator for PathIntegrator {
    type Scratch = ();

    fn name(&self) -> &'static str {
        "path"
    }

    fn aov_names(&self) -> Vec<String> {
        if !self.aovs {
            return Vec::new();
        }
        [
            "albedo.R", "albedo.G", "albedo.B", "normal.X", "normal.Y", "normal.Z", "depth.Z",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    }

    fn li(&self, scene: &Scene, cam: &CameraRay, ctx: &mut SampleContext, _: &mut ()) -> Rgb {
        // Mitsuba: max_depth 0 renders nothing (not even emitters seen directly).
        if self.max_depth == 0 {
            return Rgb::ZERO;
        }
        let mut l = Rgb::ZERO;
        let mut beta = Rgb::ONE;
        let mut ray = Ray::new(cam.origin, cam.dir, f32::INFINITY);
        let mut depth = 0i32; // segments traced so far
        let mut prev_pdf = 0.0f32;
        let mut prev_delta = true;
        let mut prev_p = cam.origin;
        let mut eta_scale = 1.0f32;
        let sampler = &mut ctx.sampler;
        let nf = &mut *ctx.non_finite;
        loop {
            let hit = scene.intersect(&ray);
            depth += 1;
            let Some(its) = hit else {
                if let Some(env) = scene.environment {
                    if !(depth == 1 && self.hide_emitters) {
                        let light = &scene.lights[env as usize];
                        let le = light.environment_radiance(ray.d);
                        let w = if prev_delta {
                            1.0
                        } else {
                            let pl = light.pdf_li(scene, prev_p, prev_p + ray.d, -ray.d)
                                * scene.light_selection.pmf(env);
                            power_heuristic(prev_pdf, pl)
                        };
                        if let Some(v) = nf.check(Technique::Hit, beta * le * w) {
                            l += v;
                        }
                    }
                }
                break;
            };
            let wo = -ray.d;
            let shape = &scene.shapes[its.shape as usize];
            if depth == 1 && self.aovs {
                let m = &scene.materials[shape.material as usize];
                let a = m.albedo(its.uv);
                let n = its.frame.n;
                ctx.aovs
                    .copy_from_slice(&[a.x, a.y, a.z, n.x, n.y, n.z, its.t]);
            }
            if let Some(e) = shape.emitter {
                if !(depth == 1 && self.hide_emitters) {
                    let light = &scene.lights[e as usize];
                    let le = light.emitted(&its, wo);
                    if le != Rgb::ZERO {
                        let w = if prev_delta {
                            1.0
                        } else {
                            let pl = light.pdf_li(scene, prev_p, its.p, its.frame.n)
                                * scene.light_selection.pmf(e);
                            power_heuristic(prev_pdf, pl)
                        };
                        if let Some(v) = nf.check(Technique::Hit, beta * le * w) {
                            l += v;
                        }
                    }
                }
            }
            if self.max_depth >= 0 && depth >= self.max_depth {
                break;
            }
            let bsdf = SurfaceBsdf::new(
                scene.materials[shape.material as usize].bsdf(its.uv),
                its.frame,
                its.ng,
            );
            let u_sel = sampler.next_1d();
            let u_light = sampler.next_2d();
            if !bsdf.is_delta() && !scene.lights.is_empty() {
                let d = beta * estimate_direct(scene, &its, &bsdf, wo, u_sel, u_light);
                if let Some(v) = nf.check(Technique::Nee, d) {
                    l += v;
                }
            }
            let u_lobe = sampler.next_1d();
            let u_dir = sampler.next_2d();
            let u = BsdfUniforms::new(u_lobe, [u_dir.x, u_dir.y]);
            let Some(s) = bsdf.sample(wo, u, TransportMode::Radiance) else {
                break;
            };
            if !(s.pdf > 0.0) {
                break;
            }
            beta *= s.weight(bsdf.cos_shading(s.wi));
            if beta == Rgb::ZERO || !beta.is_finite() {
                break;
            }
            if s.lobe.intersects(bslc_bsdf::BsdfFlags::TRANSMISSION) {
                eta_scale *= s.eta * s.eta;
            }
            prev_pdf = s.pdf;
            prev_delta = s.is_delta();
            prev_p = its.p;
            if depth >= self.rr_depth {
                // Mitsuba: survive with q = min(max(β)·η², 0.95).
                let q = (max_component(beta) * eta_scale).min(0.95);
                if sampler.next_1d() >= q {
                    break;
                }
                beta /= q;
            }
            ray = Ray::new(its.spawn_point(s.wi), s.wi, f32::INFINITY);
        }
        l
    }
}

/// Reads `path`, and Mitsuba's `direct` and `ptracer`, which have the same expectation as `path`
/// limited to the same depth (direct: max_depth 2) and are rendered by it.
pub(crate) fn from_props(a: &mut IntegratorArgs) -> Result<AnyIntegrator, Diagnostic> {
    let props = a.props;
    let name = a.name;
    let mut pt = PathIntegrator::default();
    if name == "direct" {
        pt.max_depth = 2;
        if let Some(p) = props {
            let _ = p.int("emitter_samples")?;
            let _ = p.int("bsdf_samples")?;
            let _ = p.int("shading_samples")?;
            pt.hide_emitters = p.bool_or("hide_emitters", false)?;
        }
    } else if let Some(p) = props {
        if name == "ptracer" {
            let _ = p.int("samples_per_pass")?;
        }
        pt.max_depth = p.int_or("max_depth", -1)? as i32;
        pt.rr_depth = p.int_or("rr_depth", 5)? as i32;
        pt.hide_emitters = p.bool_or("hide_emitters", false)?;
    }
    if let Some(d) = a.overrides.max_depth {
        pt.max_depth = d as i32;
    }
    let span = |n: &str| props.and_then(|p| p.property(n).map(|x| x.value_span));
    if pt.max_depth < -1 {
        return Err(Diagnostic::error(
            "max_depth must be -1 (unbounded) or >= 0",
            span("max_depth"),
        ));
    }
    if pt.rr_depth <= 0 {
        return Err(Diagnostic::error(
            "rr_depth must be positive",
            span("rr_depth"),
        ));
    }
    pt.aovs = a.overrides.aovs;
    Ok(AnyIntegrator::Path(pt))
}
