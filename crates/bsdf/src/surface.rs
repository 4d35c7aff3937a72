//! World-space BSDF at a surface point: the BSDF, its shading frame and the geometric normal.
//! This is the one place that (1) converts between world and local directions, (2) rejects light
//! leaks caused by shading normals, and (3) applies Veach's adjoint correction for shading normals
//! in importance transport (Veach's thesis §5.3, eq. 5.18; pbrt-v3 §16.1.3).
//!
//! * Leak rejection: a pair that the shading frame classes as reflection (same side of n_s) but
//!   that lies on opposite sides of n_g, or as transmission but on the same side of n_g, has f = 0
//!   and pdf = 0, and such samples are rejected (None). Directions exactly in the geometric tangent
//!   plane are rejected too.
//! * Shading-normal correction: in `Importance` mode, f is multiplied by
//!   |wo·n_s| |wi·n_g| / (|wo·n_g| |wi·n_s|), so that for both modes the caller forms the
//!   throughput with the *shading* cosine: weight = f · |wi·n_s| / pdf. (Radiance mode needs no
//!   correction.) pdfs are never corrected (they are densities of the sampling procedure).

use crate::{
    Bsdf, BsdfFlags, BsdfSample, BsdfUniforms, BxdfModel, GgxLobe, GgxTransmission, TransportMode,
};
use bslc_math::{Frame, Rgb, Vec3};

/// A BSDF placed in the world at a hit point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceBsdf {
    pub bsdf: Bsdf,
    /// Shading frame (n = shading normal).
    pub frame: Frame,
    /// Geometric normal (unit; its orientation need not match the shading normal's side).
    pub ng: Vec3,
}

impl SurfaceBsdf {
    pub fn new(bsdf: Bsdf, frame: Frame, ng: Vec3) -> SurfaceBsdf {
        SurfaceBsdf { bsdf, frame, ng }
    }

    #[inline]
    pub fn to_local(&self, w: Vec3) -> Vec3 {
        self.frame.to_local(w)
    }
    #[inline]
    pub fn to_world(&self, w: Vec3) -> Vec3 {
        self.frame.to_world(w)
    }
    #[inline]
    pub fn flags(&self) -> BsdfFlags {
        self.bsdf.flags()
    }
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.bsdf.is_delta()
    }
    #[inline]
    pub fn ggx_reflection_lobe(&self) -> Option<GgxLobe> {
        self.bsdf.ggx_reflection_lobe()
    }
    #[inline]
    pub fn ggx_transmission_lobe(&self) -> Option<GgxTransmission> {
        self.bsdf.ggx_transmission_lobe()
    }

    /// True if the world pair is consistent between the shading and geometric normals.
    #[inline]
    fn consistent(&self, wo: Vec3, wi: Vec3, wo_l: Vec3, wi_l: Vec3) -> bool {
        let (go, gi) = (wo.dot(self.ng), wi.dot(self.ng));
        if go == 0.0 || gi == 0.0 {
            return false;
        }
        let geometric_reflection = go * gi > 0.0;
        let shading_reflection = wo_l.z * wi_l.z > 0.0;
        geometric_reflection == shading_reflection
    }

    /// |wo·n_s||wi·n_g| / (|wo·n_g||wi·n_s|) in importance mode, 1 in radiance mode.
    #[inline]
    fn adjoint_factor(
        &self,
        wo: Vec3,
        wi: Vec3,
        wo_l: Vec3,
        wi_l: Vec3,
        mode: TransportMode,
    ) -> f32 {
        match mode {
            TransportMode::Radiance => 1.0,
            TransportMode::Importance => {
                let num = wo_l.z.abs() * wi.dot(self.ng).abs();
                let den = wo.dot(self.ng).abs() * wi_l.z.abs();
                if den > 0.0 {
                    num / den
                } else {
                    0.0
                }
            }
        }
    }

    /// World-space f(wo, wi) without cosine (with the importance-mode correction).
    pub fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        let (wo_l, wi_l) = (self.to_local(wo), self.to_local(wi));
        if !self.consistent(wo, wi, wo_l, wi_l) {
            return Rgb::ZERO;
        }
        self.bsdf.eval(wo_l, wi_l, mode) * self.adjoint_factor(wo, wi, wo_l, wi_l, mode)
    }

    /// World-space solid-angle pdf of sampling wi given wo (0 for leaking pairs).
    pub fn pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32 {
        let (wo_l, wi_l) = (self.to_local(wo), self.to_local(wi));
        if !self.consistent(wo, wi, wo_l, wi_l) {
            return 0.0;
        }
        self.bsdf.pdf(wo_l, wi_l, mode)
    }

    /// `(eval(wo, wi, mode), pdf(wo, wi, mode))`, bit for bit, with the frame change, the
    /// leak test and the model's shared terms computed once (next-event estimation needs both).
    pub fn eval_and_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        let (wo_l, wi_l) = (self.to_local(wo), self.to_local(wi));
        if !self.consistent(wo, wi, wo_l, wi_l) {
            return (Rgb::ZERO, 0.0);
        }
        let (f, pdf) = self.bsdf.eval_and_pdf(wo_l, wi_l, mode);
        (f * self.adjoint_factor(wo, wi, wo_l, wi_l, mode), pdf)
    }

    /// (forward, reverse) pdfs in world space: (pdf(wo → wi), pdf(wi → wo)).
    pub fn pdf_pair(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (f32, f32) {
        let (wo_l, wi_l) = (self.to_local(wo), self.to_local(wi));
        if !self.consistent(wo, wi, wo_l, wi_l) {
            return (0.0, 0.0);
        }
        self.bsdf.pdf_pair(wo_l, wi_l, mode)
    }

    /// Samples a world-space wi; `f` includes the importance-mode correction, so the weight is
    /// `f · |wi·n_s| / pdf` in both modes.
    pub fn sample(&self, wo: Vec3, u: BsdfUniforms, mode: TransportMode) -> Option<BsdfSample> {
        let wo_l = self.to_local(wo);
        let mut s = self.bsdf.sample(wo_l, u, mode)?;
        let wi_l = s.wi;
        let wi = self.to_world(wi_l);
        if !self.consistent(wo, wi, wo_l, wi_l) {
            return None;
        }
        s.f *= self.adjoint_factor(wo, wi, wo_l, wi_l, mode);
        s.wi = wi;
        Some(s)
    }

    /// |wi·n_s| for a world direction (the cosine callers multiply by).
    #[inline]
    pub fn cos_shading(&self, w: Vec3) -> f32 {
        w.dot(self.frame.n).abs()
    }
}
