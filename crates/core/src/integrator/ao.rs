//! Ambient occlusion and shading-normal integrators: simple estimators that make the foundation
//! (camera, BVH, film, drivers) testable end to end before BSDFs and emitters exist.
//!
//! `ao`: at the first hit, the fraction of cosine-weighted directions (about the shading normal,
//! on the side the ray came from) that escape within `max_distance`. With cosine sampling the
//! estimator is the plain visibility indicator, so an unoccluded plane renders exactly 1.
//! `normals`: the world-space shading normal at the first hit (components in [−1, 1]), 0 on a miss.

use super::factory::{AnyIntegrator, IntegratorArgs};
use super::{Integrator, SampleContext};
use crate::camera::CameraRay;
use crate::scene::Scene;
use bslc_accel::Ray;
use bslc_math::{warp, Frame, Rgb};
use bslc_scene::Diagnostic;

/// Which quantity the integrator outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AoMode {
    AmbientOcclusion,
    Normals,
}

/// The `ao` / `normals` integrator.
#[derive(Clone, Debug)]
pub struct AoIntegrator {
    pub mode: AoMode,
    /// Occlusion rays per camera sample.
    pub shading_samples: u32,
    /// Occluders farther than this are ignored (infinite by default).
    pub max_distance: f32,
}

impl Integrator for AoIntegrator {
    type Scratch = ();

    fn name(&self) -> &'static str {
        match self.mode {
            AoMode::AmbientOcclusion => "ao",
            AoMode::Normals => "normals",
        }
    }

    fn li(&self, scene: &Scene, ray: &CameraRay, ctx: &mut SampleContext, _: &mut ()) -> Rgb {
        let Some(its) = scene.intersect(&Ray::new(ray.origin, ray.dir, f32::INFINITY)) else {
            return Rgb::ZERO;
        };
        // Face the shading normal toward the viewer so that both sides of a surface are shaded.
        let n = if its.frame.n.dot(ray.dir) > 0.0 {
            -its.frame.n
        } else {
            its.frame.n
        };
        if self.mode == AoMode::Normals {
            return its.frame.n;
        }
        let frame = Frame::from_normal(n);
        let mut visible = 0u32;
        for _ in 0..self.shading_samples {
            let u = ctx.sampler.next_2d();
            let w = frame.to_world(warp::square_to_cosine_hemisphere(u.x, u.y));
            // Directions below the geometric surface are blocked by the surface itself.
            if w.dot(its.ng) * n.dot(its.ng) <= 0.0 {
                continue;
            }
            let o = its.spawn_point(w);
            if !scene.occluded(&Ray::new(o, w, self.max_distance)) {
                visible += 1;
            }
        }
        Rgb::splat(visible as f32 / self.shading_samples as f32)
    }
}

/// Reads `ao` (`shading_samples`, default 1; `max_distance`, default unbounded) or `normals`.
pub(crate) fn from_props(a: &mut IntegratorArgs) -> Result<AnyIntegrator, Diagnostic> {
    let props = a.props;
    let name = a.name;
    let (samples, dist) = match props {
        Some(p) => (
            p.int_or("shading_samples", 1)?,
            p.float_or("max_distance", f64::INFINITY)?,
        ),
        None => (1, f64::INFINITY),
    };
    if samples <= 0 {
        return Err(Diagnostic::error(
            "shading_samples must be positive",
            props.and_then(|p| p.property("shading_samples").map(|x| x.value_span)),
        ));
    }
    Ok(AnyIntegrator::Ao(AoIntegrator {
        mode: if name == "ao" {
            AoMode::AmbientOcclusion
        } else {
            AoMode::Normals
        },
        shading_samples: samples as u32,
        max_distance: dist as f32,
    }))
}
