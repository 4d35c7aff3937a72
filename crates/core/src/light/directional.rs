//! `directional`: a distant light of `irradiance` arriving along `direction` (or +z of
//! `to_world`). A delta direction: emission starts on the disk of the scene's bounding sphere
//! facing the light ([`super::distant_origin`]).

use super::{distant_origin, distant_pdf_pos, Emitter, EmitterSite, LeSample, LiSample};
use crate::plugin::{rgb, BResult, BuildCtx};
use crate::scene::Scene;
use bslc_math::{luminance, Rgb, Vec2, Vec3};
use bslc_scene::{ColorUse, Diagnostic, Props};

#[derive(Clone, Debug)]
pub struct DirectionalLight {
    /// Unit direction of propagation (away from the light).
    pub dir: Vec3,
    pub irradiance: Rgb,
}

impl Emitter for DirectionalLight {
    const DELTA_DIRECTION: bool = true;
    const INFINITE: bool = true;

    fn from_site(_ctx: &mut BuildCtx, p: &Props, site: &EmitterSite) -> BResult<DirectionalLight> {
        let d = match p.vector("direction")? {
            Some(d) => d,
            None => site.to_world.transform_vector3(glam::DVec3::Z),
        };
        if !(d.length() > 0.0) {
            return Err(Diagnostic::error(
                "directional: direction must be non-zero",
                Some(p.object().span),
            ));
        }
        Ok(DirectionalLight {
            dir: d.normalize().as_vec3(),
            irradiance: rgb(p
                .rgb_as("irradiance", ColorUse::Emission)?
                .unwrap_or([1.0; 3])),
        })
    }

    fn power(&self, disk: f32) -> f32 {
        disk * luminance(self.irradiance)
    }

    fn sample_li(&self, scene: &Scene, p_ref: Vec3, _u: Vec2) -> Option<LiSample> {
        let wi = -self.dir;
        let far = 2.0 * scene.bounds_radius;
        Some(LiSample {
            wi,
            dist: f32::INFINITY,
            radiance: self.irradiance,
            pdf: 1.0,
            p: p_ref + wi * far,
            n: self.dir,
            delta: true,
            infinite: true,
        })
    }

    fn sample_le(&self, scene: &Scene, u_pos: Vec2, _u_dir: Vec2) -> Option<LeSample> {
        Some(LeSample {
            p: distant_origin(scene, self.dir, u_pos),
            n: self.dir,
            dir: self.dir,
            le: self.irradiance,
            pdf_pos: distant_pdf_pos(scene),
            pdf_dir: 1.0,
            delta_pos: false,
            delta_dir: true,
        })
    }

    fn pdf_le(&self, scene: &Scene, _n: Vec3, _dir: Vec3) -> (f32, f32) {
        (distant_pdf_pos(scene), 1.0)
    }
}
