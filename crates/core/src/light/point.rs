//! `point`: an isotropic point light of radiant `intensity` at `position` (or the origin of
//! `to_world`). A delta position: it cannot be hit, and its emission pdf counts only directions.

use super::{point_li, Emitter, EmitterSite, LeSample, LiSample};
use crate::plugin::{rgb, BResult, BuildCtx};
use crate::scene::Scene;
use bslc_math::{luminance, warp, Rgb, Vec2, Vec3, PI};
use bslc_scene::{ColorUse, Props};

#[derive(Clone, Debug)]
pub struct PointLight {
    pub position: Vec3,
    pub intensity: Rgb,
}

impl Emitter for PointLight {
    const DELTA_POSITION: bool = true;

    fn from_site(_ctx: &mut BuildCtx, p: &Props, site: &EmitterSite) -> BResult<PointLight> {
        let pos = match p.point("position")? {
            Some(x) => x,
            None => site.to_world.transform_point3(glam::DVec3::ZERO),
        };
        Ok(PointLight {
            position: pos.as_vec3(),
            intensity: rgb(p
                .rgb_as("intensity", ColorUse::Emission)?
                .unwrap_or([1.0; 3])),
        })
    }

    fn power(&self, _disk: f32) -> f32 {
        4.0 * PI * luminance(self.intensity)
    }

    #[inline]
    fn sample_li(&self, _scene: &Scene, p_ref: Vec3, _u: Vec2) -> Option<LiSample> {
        point_li(self.position, p_ref, |_, d2| Some(self.intensity / d2))
    }

    fn sample_le(&self, _scene: &Scene, _u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        let dir = warp::square_to_uniform_sphere(u_dir.x, u_dir.y);
        Some(LeSample {
            p: self.position,
            n: dir,
            dir,
            le: self.intensity,
            pdf_pos: 1.0,
            pdf_dir: warp::UNIFORM_SPHERE_PDF,
            delta_pos: true,
            delta_dir: false,
        })
    }

    fn pdf_le(&self, _scene: &Scene, _n: Vec3, _dir: Vec3) -> (f32, f32) {
        (1.0, warp::UNIFORM_SPHERE_PDF)
    }
}
