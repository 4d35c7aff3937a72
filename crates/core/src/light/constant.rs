//! `constant`: uniform `radiance` from every direction, sampled uniformly over the sphere (for
//! both next-event estimation and emission, which starts on the scene's bounding disk).

use super::{distant_origin, distant_pdf_pos, LeSample, LiSample};
use crate::plugin::{rgb, BResult, BuildCtx};
use crate::scene::Scene;
use bslc_math::{luminance, warp, Rgb, Vec2, Vec3, PI};
use bslc_scene::{ColorUse, Props};

#[derive(Clone, Debug)]
pub struct ConstantLight {
    pub radiance: Rgb,
}

impl ConstantLight {
    pub(crate) fn from_props(
        _ctx: &mut BuildCtx,
        p: &Props,
        _to_world: &glam::DMat4,
    ) -> BResult<ConstantLight> {
        Ok(ConstantLight {
            radiance: rgb(p
                .rgb_as("radiance", ColorUse::Emission)?
                .unwrap_or([1.0; 3])),
        })
    }

    /// `disk`: the area of the scene's bounding disk, π r².
    pub(crate) fn power(&self, disk: f32) -> f32 {
        4.0 * PI * disk * luminance(self.radiance)
    }

    pub(crate) fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
        let wi = warp::square_to_uniform_sphere(u.x, u.y);
        let far = 2.0 * scene.bounds_radius;
        Some(LiSample {
            wi,
            dist: f32::INFINITY,
            radiance: self.radiance,
            pdf: warp::UNIFORM_SPHERE_PDF,
            p: p_ref + wi * far,
            n: -wi,
            delta: false,
            infinite: true,
        })
    }

    pub(crate) fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        let w = warp::square_to_uniform_sphere(u_dir.x, u_dir.y); // toward the environment
        let dir = -w;
        Some(LeSample {
            p: distant_origin(scene, dir, u_pos),
            n: dir,
            dir,
            le: self.radiance,
            pdf_pos: distant_pdf_pos(scene),
            pdf_dir: warp::UNIFORM_SPHERE_PDF,
            delta_pos: false,
            delta_dir: false,
        })
    }

    pub(crate) fn pdf_le(&self, scene: &Scene) -> (f32, f32) {
        (distant_pdf_pos(scene), warp::UNIFORM_SPHERE_PDF)
    }
}
