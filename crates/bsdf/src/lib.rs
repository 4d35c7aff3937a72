//! BSDFs of bslc: Mitsuba 3's `diffuse`, `conductor`, `roughconductor`, `dielectric`,
//! `roughdielectric`, `thindielectric`, `plastic`, `roughplastic` and `twosided` plugins, with their
//! parameters and semantics, as small `Copy` value types (no allocation, no `dyn`), plus the
//! world-space wrapper [`SurfaceBsdf`] that owns the shading-normal corrections.
//!
//! # Conventions (the contract for every caller)
//!
//! * **Local shading frame**: the shading normal is +z. All [`BxdfModel`] methods take and return
//!   local directions. [`SurfaceBsdf`] converts from/to world space.
//! * **Directions point away from the surface.** `wo` is the GIVEN direction, toward the previous
//!   vertex of the subpath being traced (the camera side for camera subpaths, the light side for
//!   light subpaths); `wi` is the SAMPLED direction, toward the next vertex. (pbrt's reading of the
//!   letters. **Mitsuba and Tungsten swap them**: Mitsuba's `si.wi` is our `wo`, its `bs.wo` is
//!   our `wi`. SmallVCM calls ours "fixed" (`wo`) and "generated" (`wi`).)
//! * **Transport mode** ([`TransportMode`]) is passed to every call: `Radiance` for camera
//!   subpaths (the quantity carried is radiance, so `wi` points toward the light), `Importance` for
//!   light subpaths (`wi` points toward the camera). The BSDFs themselves are not symmetric under
//!   refraction: in `Radiance` mode a refraction scales by 1/η² where η = η(wi side)/η(wo side)
//!   (Veach's thesis §5.2, the adjoint BSDF); in `Importance` mode no scaling is applied. So
//!   `f_importance(wo, wi) = f_radiance(wi, wo)` (checked by the tests).
//! * **`eval(wo, wi, mode)` returns f without the cosine.** A caller multiplies by `|wi·n_s|`.
//! * **`sample(wo, u, mode)`**, with `u` the lobe-choice and direction uniforms
//!   ([`BsdfUniforms`]), returns a [`BsdfSample`] with `wi`, `f`, `pdf`, the sampled lobe and
//!   `eta`, such that `f · |wi.z| / pdf` is the Monte Carlo weight. For non-delta lobes,
//!   `f` and `pdf` equal `eval(wo, wi)` and `pdf(wo, wi)` (the whole BSDF, all lobes, as Mitsuba
//!   does). For a delta lobe `f` is the delta-scaled value and `pdf` the discrete probability of
//!   choosing that lobe; `eval`/`pdf` of delta lobes are 0.
//! * **`pdf(wo, wi, mode)`** is a density per unit solid angle of `wi`. No BSDF's pdf depends on
//!   the mode; the argument is there for uniformity. `pdf_pair(wo, wi, mode)` returns
//!   `(pdf(wo, wi), pdf(wi, wo))`: the forward density and the reverse one (of sampling `wo` given
//!   `wi`) that bidirectional MIS needs.
//! * **`eta`** of a sample is η(wi side)/η(wo side): `int_ior/ext_ior` when entering a dielectric
//!   from outside, its inverse when leaving, 1 for reflection and thin-dielectric transmission.
//! * Flags ([`BsdfFlags`]) are DIFFUSE / GLOSSY / DELTA × REFLECTION / TRANSMISSION.
//! * Roughness α is clamped to ≥ 1e-4 as in Mitsuba, and the microfacet code stays a genuinely rough
//!   lobe down to that value in `f32` (no conversion to a mirror; see [`microfacet`]).
//! * Colour is linear RGB ([`Rgb`]); parameters are already evaluated (textures are the caller's
//!   business).

// `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// The `eval` and `pdf` methods of a [`BxdfModel`] impl: `delta` (no density: both 0) or
/// `from_eval_pdf` / `from_eval_pdf_mode` (the two halves of the model's own `eval_pdf`, which
/// computes value and density together; with or without the transport mode).
macro_rules! bxdf_eval_pdf {
    (delta) => {
        fn eval(&self, _wo: Vec3, _wi: Vec3, _mode: TransportMode) -> Rgb {
            Rgb::ZERO
        }
        fn pdf(&self, _wo: Vec3, _wi: Vec3, _mode: TransportMode) -> f32 {
            0.0
        }
    };
    (from_eval_pdf) => {
        #[inline]
        fn eval(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> Rgb {
            self.eval_pdf(wo, wi).0
        }
        #[inline]
        fn pdf(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> f32 {
            self.eval_pdf(wo, wi).1
        }
        #[inline]
        fn eval_and_pdf(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> (Rgb, f32) {
            self.eval_pdf(wo, wi)
        }
    };
    (from_eval_pdf_mode) => {
        #[inline]
        fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
            self.eval_pdf(wo, wi, mode).0
        }
        #[inline]
        fn pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32 {
            self.eval_pdf(wo, wi, mode).1
        }
        #[inline]
        fn eval_and_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
            self.eval_pdf(wo, wi, mode)
        }
    };
}

pub mod conductor;
pub mod dielectric;
pub mod diffuse;
pub mod fresnel;
pub mod microfacet;
pub mod plastic;
pub mod presets;
pub mod surface;

pub use bslc_math::{Frame, Rgb, Vec3};
pub use conductor::{Conductor, RoughConductor};
pub use dielectric::{Dielectric, RoughDielectric, ThinDielectric};
pub use diffuse::Diffuse;
pub use microfacet::{Microfacet, MicrofacetType};
pub use plastic::{Plastic, RoughPlastic, RoughPlasticLut};
pub use presets::{conductor_preset, conductor_preset_names, ior_names, lookup_ior, parse_ior};
pub use surface::SurfaceBsdf;

use std::ops::{BitAnd, BitOr, BitOrAssign};

/// Which quantity the subpath carries (Veach's adjoint distinction).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TransportMode {
    /// Camera subpaths: radiance flows from `wi` to `wo`.
    Radiance,
    /// Light subpaths: importance flows from `wi` to `wo` (light flows from `wo` to `wi`).
    Importance,
}

/// Lobe flags: {DIFFUSE, GLOSSY, DELTA} × {REFLECTION, TRANSMISSION}.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct BsdfFlags(pub u8);

impl BsdfFlags {
    pub const NONE: BsdfFlags = BsdfFlags(0);
    pub const DIFFUSE_REFLECTION: BsdfFlags = BsdfFlags(1);
    pub const DIFFUSE_TRANSMISSION: BsdfFlags = BsdfFlags(2);
    pub const GLOSSY_REFLECTION: BsdfFlags = BsdfFlags(4);
    pub const GLOSSY_TRANSMISSION: BsdfFlags = BsdfFlags(8);
    pub const DELTA_REFLECTION: BsdfFlags = BsdfFlags(16);
    pub const DELTA_TRANSMISSION: BsdfFlags = BsdfFlags(32);
    pub const REFLECTION: BsdfFlags = BsdfFlags(1 | 4 | 16);
    pub const TRANSMISSION: BsdfFlags = BsdfFlags(2 | 8 | 32);
    pub const DIFFUSE: BsdfFlags = BsdfFlags(1 | 2);
    pub const GLOSSY: BsdfFlags = BsdfFlags(4 | 8);
    pub const DELTA: BsdfFlags = BsdfFlags(16 | 32);
    /// Lobes that have a density (diffuse or glossy).
    pub const SMOOTH: BsdfFlags = BsdfFlags(1 | 2 | 4 | 8);

    /// All bits of `other` are set.
    #[inline]
    pub fn contains(self, other: BsdfFlags) -> bool {
        self.0 & other.0 == other.0
    }
    /// Some bit of `other` is set.
    #[inline]
    pub fn intersects(self, other: BsdfFlags) -> bool {
        self.0 & other.0 != 0
    }
    /// Non-empty and made of delta lobes only (no density to evaluate: skip NEE/connections).
    #[inline]
    pub fn is_delta_only(self) -> bool {
        self.0 != 0 && !self.intersects(BsdfFlags::SMOOTH)
    }
    #[inline]
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

impl BitOr for BsdfFlags {
    type Output = BsdfFlags;
    fn bitor(self, rhs: BsdfFlags) -> BsdfFlags {
        BsdfFlags(self.0 | rhs.0)
    }
}
impl BitOrAssign for BsdfFlags {
    fn bitor_assign(&mut self, rhs: BsdfFlags) {
        self.0 |= rhs.0;
    }
}
impl BitAnd for BsdfFlags {
    type Output = BsdfFlags;
    fn bitand(self, rhs: BsdfFlags) -> BsdfFlags {
        BsdfFlags(self.0 & rhs.0)
    }
}

/// The uniform random numbers of one [`BxdfModel::sample`] call: `lobe` chooses among the lobes
/// (by their probabilities), `dir` samples the direction within the chosen lobe. (One value, so
/// every model and wrapper passes them on together.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfUniforms {
    pub lobe: f32,
    pub dir: [f32; 2],
}

impl BsdfUniforms {
    #[inline]
    pub const fn new(lobe: f32, dir: [f32; 2]) -> BsdfUniforms {
        BsdfUniforms { lobe, dir }
    }
}

/// Result of [`BxdfModel::sample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// Sampled direction (local frame, or world frame from [`SurfaceBsdf`]).
    pub wi: Vec3,
    /// BSDF value without cosine; for delta lobes the delta-scaled value (see crate docs).
    pub f: Rgb,
    /// Solid-angle density of `wi` (non-delta) or the discrete lobe probability (delta).
    pub pdf: f32,
    /// The lobe that was sampled (exactly one flag bit).
    pub lobe: BsdfFlags,
    /// η(wi side)/η(wo side) (1 for reflection).
    pub eta: f32,
}

impl BsdfSample {
    /// The sample of a non-delta lobe from its `(f, pdf)`; None when the pdf is not positive and
    /// finite (the sample cannot be weighted).
    #[inline]
    pub(crate) fn from_eval_pdf(
        wi: Vec3,
        (f, pdf): (Rgb, f32),
        lobe: BsdfFlags,
        eta: f32,
    ) -> Option<BsdfSample> {
        if !(pdf > 0.0) || !pdf.is_finite() {
            return None;
        }
        Some(BsdfSample {
            wi,
            f,
            pdf,
            lobe,
            eta,
        })
    }

    /// Monte Carlo weight `f · |cos| / pdf`, with `cos_wi` the cosine to use (local: `wi.z`).
    #[inline]
    pub fn weight(&self, cos_wi: f32) -> Rgb {
        self.f * (cos_wi.abs() / self.pdf)
    }
    /// True if the sampled lobe is a delta lobe.
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.lobe.intersects(BsdfFlags::DELTA)
    }
}

/// GGX reflection lobe of a BSDF, for the culling technique's lobe q (docs/algorithm.md §b.2,
/// anisotropic lobes §b.8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GgxLobe {
    /// GGX roughness α_u along the shading frame's s axis (already clamped to ≥ 1e-4).
    pub alpha_u: f32,
    /// GGX roughness α_v along the shading frame's t axis (equal to `alpha_u` when isotropic).
    pub alpha_v: f32,
    /// Specular albedo scalar: the maximum channel of the lobe's `specular_reflectance` (the
    /// Fresnel factor is bounded by 1, as the culling design prescribes).
    pub ks: f32,
}

/// Isotropic GGX transmission lobe of a rough dielectric, for the culling technique's
/// transmitted lobe q_t (docs/algorithm.md §b.9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GgxTransmission {
    /// GGX roughness α (already clamped to ≥ 1e-4).
    pub alpha: f32,
    /// Relative IOR int_ior/ext_ior (the side the shading normal points to is the exterior).
    pub eta: f32,
    /// Transmission scale: the maximum channel of `specular_transmittance` (Fresnel and
    /// masking are bounded by 1).
    pub kt: f32,
}

/// The interface every BSDF model implements (local frame; see the crate docs for conventions).
pub trait BxdfModel {
    /// Lobes this BSDF has.
    fn flags(&self) -> BsdfFlags;
    /// f(wo, wi) without the cosine; 0 for delta lobes.
    fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb;
    /// Solid-angle density with which `sample` produces `wi` given `wo` (0 for delta lobes).
    fn pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32;
    /// Samples `wi` given `wo` from a lobe-choice uniform and a 2-D uniform (`u`).
    fn sample(&self, wo: Vec3, u: BsdfUniforms, mode: TransportMode) -> Option<BsdfSample>;
    /// (forward, reverse) densities: `(pdf(wo, wi), pdf(wi, wo))`.
    fn pdf_pair(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (f32, f32) {
        (self.pdf(wo, wi, mode), self.pdf(wi, wo, mode))
    }
    /// `(eval, pdf)` of the same pair: exactly the two values [`BxdfModel::eval`] and
    /// [`BxdfModel::pdf`] return, computed once where the model shares the work (microfacet
    /// models: half vector, D, G1 and Fresnel), which is what next-event estimation needs.
    #[inline]
    fn eval_and_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        (self.eval(wo, wi, mode), self.pdf(wo, wi, mode))
    }
}

/// The closed set of BSDF models. (RoughPlastic carries its 64-entry table by value, so the enum
/// is ~300 bytes: a deliberate choice to keep `Bsdf` `Copy` and free of lifetimes.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BsdfModel {
    Diffuse(Diffuse),
    Conductor(Conductor),
    RoughConductor(RoughConductor),
    Dielectric(Dielectric),
    RoughDielectric(RoughDielectric),
    ThinDielectric(ThinDielectric),
    Plastic(Plastic),
    RoughPlastic(RoughPlastic),
}

macro_rules! dispatch {
    ($self:expr, $b:ident => $e:expr) => {
        match $self {
            BsdfModel::Diffuse($b) => $e,
            BsdfModel::Conductor($b) => $e,
            BsdfModel::RoughConductor($b) => $e,
            BsdfModel::Dielectric($b) => $e,
            BsdfModel::RoughDielectric($b) => $e,
            BsdfModel::ThinDielectric($b) => $e,
            BsdfModel::Plastic($b) => $e,
            BsdfModel::RoughPlastic($b) => $e,
        }
    };
}

impl BxdfModel for BsdfModel {
    #[inline]
    fn flags(&self) -> BsdfFlags {
        dispatch!(self, b => b.flags())
    }
    #[inline]
    fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        dispatch!(self, b => b.eval(wo, wi, mode))
    }
    #[inline]
    fn pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32 {
        dispatch!(self, b => b.pdf(wo, wi, mode))
    }
    #[inline]
    fn sample(&self, wo: Vec3, u: BsdfUniforms, mode: TransportMode) -> Option<BsdfSample> {
        dispatch!(self, b => b.sample(wo, u, mode))
    }
    #[inline]
    fn eval_and_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        dispatch!(self, b => b.eval_and_pdf(wo, wi, mode))
    }
}

macro_rules! impl_from {
    ($($t:ident),*) => {$(
        impl From<$t> for BsdfModel {
            fn from(b: $t) -> BsdfModel { BsdfModel::$t(b) }
        }
        impl From<$t> for Bsdf {
            fn from(b: $t) -> Bsdf { Bsdf::new(BsdfModel::$t(b)) }
        }
    )*};
}
impl_from!(
    Diffuse,
    Conductor,
    RoughConductor,
    Dielectric,
    RoughDielectric,
    ThinDielectric,
    Plastic,
    RoughPlastic
);

/// A BSDF value: a model, optionally made two-sided (Mitsuba's `twosided` with the same BSDF on
/// both sides: when `wo` is below the surface, both directions are mirrored through the tangent
/// plane before the model is called).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bsdf {
    pub model: BsdfModel,
    pub two_sided: bool,
}

#[inline]
fn flip_z(v: Vec3) -> Vec3 {
    Vec3::new(v.x, v.y, -v.z)
}

impl Bsdf {
    /// One-sided BSDF.
    pub fn new(model: impl Into<BsdfModel>) -> Bsdf {
        Bsdf {
            model: model.into(),
            two_sided: false,
        }
    }

    /// Mitsuba's `twosided`: the same BSDF on both sides. Like Mitsuba, refuses models with a
    /// transmission component.
    pub fn two_sided(model: impl Into<BsdfModel>) -> Result<Bsdf, String> {
        let model = model.into();
        if model.flags().intersects(BsdfFlags::TRANSMISSION) {
            return Err(
                "twosided: only BSDFs without a transmission component can be nested".to_string(),
            );
        }
        Ok(Bsdf {
            model,
            two_sided: true,
        })
    }

    /// True if all lobes are delta lobes (no density: skip light sampling and connections).
    #[inline]
    pub fn is_delta(&self) -> bool {
        self.model.flags().is_delta_only()
    }

    /// GGX reflection lobe if this BSDF has one (roughconductor with GGX, isotropic or not;
    /// roughplastic's specular layer with GGX); None otherwise.
    pub fn ggx_reflection_lobe(&self) -> Option<GgxLobe> {
        match &self.model {
            BsdfModel::RoughConductor(b) => b.ggx_reflection_lobe(),
            BsdfModel::RoughPlastic(b) => b.ggx_reflection_lobe(),
            _ => None,
        }
    }

    /// Isotropic GGX transmission lobe if this BSDF has one (roughdielectric with GGX and
    /// α_u = α_v); None otherwise.
    pub fn ggx_transmission_lobe(&self) -> Option<GgxTransmission> {
        match &self.model {
            BsdfModel::RoughDielectric(b) => b.ggx_transmission_lobe(),
            _ => None,
        }
    }

    #[inline]
    fn orient(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3, bool) {
        if self.two_sided && wo.z < 0.0 {
            (flip_z(wo), flip_z(wi), true)
        } else {
            (wo, wi, false)
        }
    }
}

impl BxdfModel for Bsdf {
    #[inline]
    fn flags(&self) -> BsdfFlags {
        self.model.flags()
    }
    #[inline]
    fn eval(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        let (wo, wi, _) = self.orient(wo, wi);
        self.model.eval(wo, wi, mode)
    }
    #[inline]
    fn pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> f32 {
        let (wo, wi, _) = self.orient(wo, wi);
        self.model.pdf(wo, wi, mode)
    }
    #[inline]
    fn eval_and_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        let (wo, wi, _) = self.orient(wo, wi);
        self.model.eval_and_pdf(wo, wi, mode)
    }
    #[inline]
    fn sample(&self, wo: Vec3, u: BsdfUniforms, mode: TransportMode) -> Option<BsdfSample> {
        let (wo, _, flipped) = self.orient(wo, wo);
        let mut s = self.model.sample(wo, u, mode)?;
        if flipped {
            s.wi = flip_z(s.wi);
        }
        Some(s)
    }
}

/// Shared helpers for the models.
pub(crate) mod util {
    use bslc_math::{DVec3, Vec3};

    /// Mirror reflection about +z.
    #[inline]
    pub fn reflect_z(w: Vec3) -> Vec3 {
        Vec3::new(-w.x, -w.y, w.z)
    }

    /// Reflection of `w` about the unit normal `m`.
    #[inline]
    pub fn reflect(w: Vec3, m: Vec3) -> Vec3 {
        m * (2.0 * w.dot(m)) - w
    }

    /// Generalised half vector normalize(a/|a| + s·b/|b|) computed in f64 from the directions the
    /// f32 triples represent. Why f64: near grazing incidence with α ~ 1e-4 the tangential part of
    /// a + b is a difference of nearly equal numbers whose error is dominated by the (unnormalised)
    /// length of the f32 inputs, not by their direction; renormalising in f64 keeps the half
    /// vector's slope to relative precision (≈1e-7) instead of ~1e-2.
    #[inline]
    pub fn half_vector(a: Vec3, b: Vec3, s: f64) -> Option<Vec3> {
        let a = a.as_dvec3();
        let b = b.as_dvec3();
        let (la, lb) = (a.length(), b.length());
        if !(la > 0.0 && lb > 0.0) {
            return None;
        }
        let h: DVec3 = a / la + b * (s / lb);
        let l = h.length();
        if !(l > 0.0 && l.is_finite()) {
            return None;
        }
        Some((h / l).as_vec3())
    }
}
