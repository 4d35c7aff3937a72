//! `spot`: a point light emitting into a cone around the +z axis of `to_world`, with Mitsuba's
//! falloff: full `intensity` inside `beam_width` (default ¾ of the cutoff), falling linearly in
//! angle to zero at `cutoff_angle` (default 20°). Emission samples the cone uniformly.

use super::{point_li, Emitter, EmitterSite, LeSample, LiSample};
use crate::plugin::{rgb, BResult, BuildCtx};
use crate::scene::Scene;
use bslc_math::{luminance, warp, Frame, Rgb, Vec2, Vec3, PI};
use bslc_scene::{ColorUse, Diagnostic, Props};

#[derive(Clone, Debug)]
pub struct SpotLight {
    pub position: Vec3,
    pub frame: Frame,
    pub intensity: Rgb,
    pub cutoff: f32,
    pub beam: f32,
    pub cos_cutoff: f32,
    pub cos_beam: f32,
}

impl Emitter for SpotLight {
    const DELTA_POSITION: bool = true;

    fn from_site(_ctx: &mut BuildCtx, p: &Props, site: &EmitterSite) -> BResult<SpotLight> {
        if p.has("texture") {
            return Err(p.error("unsupported: textured spot lights ('texture' parameter)"));
        }
        let cutoff = p.float_or("cutoff_angle", 20.0)?;
        let beam = p.float_or("beam_width", cutoff * 0.75)?;
        if !(cutoff > 0.0 && cutoff <= 90.0 && beam > 0.0 && beam <= cutoff) {
            return Err(Diagnostic::error(
                "spot: need 0 < beam_width <= cutoff_angle <= 90",
                Some(p.object().span),
            ));
        }
        let pos = site.to_world.transform_point3(glam::DVec3::ZERO).as_vec3();
        let axis = site
            .to_world
            .transform_vector3(glam::DVec3::Z)
            .normalize()
            .as_vec3();
        let (c, b) = (cutoff.to_radians() as f32, beam.to_radians() as f32);
        Ok(SpotLight {
            position: pos,
            frame: Frame::from_normal(axis),
            intensity: rgb(p
                .rgb_as("intensity", ColorUse::Emission)?
                .unwrap_or([1.0; 3])),
            cutoff: c,
            beam: b,
            cos_cutoff: c.cos(),
            cos_beam: b.cos(),
        })
    }

    fn power(&self, _disk: f32) -> f32 {
        2.0 * PI * (1.0 - 0.5 * (self.cos_cutoff + self.cos_beam)) * luminance(self.intensity)
    }

    #[inline]
    fn sample_li(&self, _scene: &Scene, p_ref: Vec3, _u: Vec2) -> Option<LiSample> {
        point_li(self.position, p_ref, |wi, d2| {
            let f = self.falloff(self.frame.n.dot(-wi));
            (f != 0.0).then(|| self.intensity * (f / d2))
        })
    }

    fn sample_le(&self, _scene: &Scene, _u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        let local = warp::square_to_uniform_cone(u_dir.x, u_dir.y, self.cos_cutoff);
        let dir = self.frame.to_world(local);
        let f = self.falloff(local.z);
        Some(LeSample {
            p: self.position,
            n: self.frame.n,
            dir,
            le: self.intensity * f,
            pdf_pos: 1.0,
            pdf_dir: warp::uniform_cone_pdf(self.cos_cutoff),
            delta_pos: true,
            delta_dir: false,
        })
    }

    fn pdf_le(&self, _scene: &Scene, _n: Vec3, dir: Vec3) -> (f32, f32) {
        (
            1.0,
            if self.frame.n.dot(dir) > self.cos_cutoff {
                warp::uniform_cone_pdf(self.cos_cutoff)
            } else {
                0.0
            },
        )
    }
}

impl SpotLight {
    /// Mitsuba's angular falloff at cos θ from the axis.
    #[inline]
    fn falloff(&self, cos_t: f32) -> f32 {
        if cos_t <= self.cos_cutoff {
            return 0.0;
        }
        if cos_t >= self.cos_beam {
            return 1.0;
        }
        ((self.cutoff - cos_t.clamp(-1.0, 1.0).acos()) / (self.cutoff - self.beam)).clamp(0.0, 1.0)
    }
}
