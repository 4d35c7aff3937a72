//! `constant`: uniform `radiance` from every direction, sampled uniformly over the sphere (for
//! both next-event estimation and emission, which starts on the scene's bounding disk).

use super::{distant_origin, distant_pdf_pos, Emitter, EmitterSite, LeSample, LiSample};
use crate::plugin::{rgb, BResult, BuildCtx};
use crate::scene::Scene;
use bslc_math::{luminance, warp, Rgb, Vec2, Vec3, PI};
use bslc_scene::{ColorUse, Props};

#[derive(Clone, Debug)]
pub struct ConstantLight {
    pub radiance: Rgb,
}

impl Emitter for ConstantLight {
    const INFINITE: bool = true;
    const ENVIRONMENT: bool = true;

    fn from_site(_ctx: &mut BuildCtx, p: &Props, _site: &EmitterSite) -> BResult<ConstantLight> {
        Ok(ConstantLight {
            radiance: rgb(p
                .rgb_as("radiance", ColorUse::Emission)?
                .unwrap_or([1.0; 3])),
        })
    }

    fn power(&self, disk: f32) -> f32 {
        4.0 * PI * disk * luminance(self.radiance)
    }

    #[inline]
    fn environment_radiance(&self, _w: Vec3) -> Rgb {
        self.radiance
    }

    fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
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

    #[inline]
    fn pdf_li(&self, _scene: &Scene, _p_ref: Vec3, _p: Vec3, _n: Vec3) -> f32 {
        warp::UNIFORM_SPHERE_PDF
    }

    fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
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

    fn pdf_le(&self, scene: &Scene, _n: Vec3, _dir: Vec3) -> (f32, f32) {
        (distant_pdf_pos(scene), warp::UNIFORM_SPHERE_PDF)
    }
}
