//! Mitsuba's `plastic` (smooth dielectric coating over a Lambertian base) and `roughplastic`
//! (rough coating), following Mitsuba 3's model:
//!
//! * specular layer: delta reflection with F(cos θo) (plastic) or the microfacet BRDF
//!   F(wo·h) D G /(4 cos θo cos θi) (roughplastic), times `specular_reflectance`;
//! * diffuse layer: f_d = ρ' · t_o t_i / (π η²) with ρ' = ρ / (1 − Fdr_int) (or
//!   ρ/(1 − ρ·Fdr_int) when `nonlinear`), where t = 1 − F(cos) (plastic) or the rough interface's
//!   directional transmittance from a precomputed table (roughplastic), and Fdr_int is the
//!   internal diffuse reflectance of the interface: the Egan–Hilgeman / d'Eon–Irving fit of
//!   Fdr(1/η) (plastic), or 2·mean(μ R_int(μ)) of the rough interface seen from inside
//!   (roughplastic), both as Mitsuba computes them;
//! * sampling: the specular lobe with probability p_s = F_s w / (F_s w + (1 − F_s)(1 − w)), where
//!   F_s = 1 − t_o and w = mean(specular) / (mean(diffuse) + mean(specular)) is Mitsuba's
//!   `specular_sampling_weight` (Mitsuba computes the means over the whole textures; by default we
//!   use the per-hit values, see [`Plastic::with_sampling_weight`]), else the cosine hemisphere.
//!   roughplastic's pdf is the mixture p_s·p_spec + (1 − p_s)·cos θi/π, and sample returns the
//!   whole BSDF (both layers), as Mitsuba does.

use crate::fresnel::{fresnel_dielectric, fresnel_diffuse_reflectance};
use crate::microfacet::{Microfacet, MicrofacetType};
use crate::util::{half_vector, reflect, reflect_z};
use crate::{BsdfFlags, BsdfSample, BsdfUniforms, BxdfModel, GgxLobe, TransportMode};
use bslc_math::warp::{cosine_hemisphere_pdf, square_to_cosine_hemisphere};
use bslc_math::{max_component, Rgb, Vec3, INV_PI};

#[inline]
fn mean(c: Rgb) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

#[inline]
fn sampling_weight(diffuse: Rgb, specular: Rgb) -> f32 {
    let (d, s) = (mean(diffuse), mean(specular));
    if d + s > 0.0 {
        s / (d + s)
    } else {
        0.5
    }
}

#[inline]
fn specular_probability(t_o: f32, w: f32) -> f32 {
    let ps = (1.0 - t_o) * w;
    let pd = t_o * (1.0 - w);
    if ps + pd > 0.0 {
        ps / (ps + pd)
    } else {
        0.0
    }
}

/// Smooth plastic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plastic {
    pub diffuse_reflectance: Rgb,
    pub specular_reflectance: Rgb,
    /// int_ior / ext_ior.
    pub eta: f32,
    pub nonlinear: bool,
    pub specular_sampling_weight: f32,
    /// Internal diffuse Fresnel reflectance Fdr(1/η).
    pub fdr_int: f32,
}

impl Plastic {
    /// Mitsuba `plastic`: `diffuse_reflectance` (default 0.5), `specular_reflectance` (1),
    /// `int_ior` ("polypropylene" = 1.49), `ext_ior` ("air"), `nonlinear` (false).
    pub fn new(
        diffuse_reflectance: Rgb,
        specular_reflectance: Rgb,
        int_ior: f32,
        ext_ior: f32,
        nonlinear: bool,
    ) -> Plastic {
        let eta = int_ior / ext_ior;
        Plastic {
            diffuse_reflectance,
            specular_reflectance,
            eta,
            nonlinear,
            specular_sampling_weight: sampling_weight(diffuse_reflectance, specular_reflectance),
            fdr_int: fresnel_diffuse_reflectance(1.0 / eta),
        }
    }

    /// Overrides the specular sampling weight (Mitsuba uses texture means; only variance changes).
    pub fn with_sampling_weight(mut self, w: f32) -> Plastic {
        self.specular_sampling_weight = w.clamp(0.0, 1.0);
        self
    }

    #[inline]
    fn diffuse_term(&self, t_o: f32, t_i: f32) -> Rgb {
        let d = self.diffuse_reflectance;
        let denom = if self.nonlinear {
            Rgb::ONE - d * self.fdr_int
        } else {
            Rgb::splat(1.0 - self.fdr_int)
        };
        d / denom * (t_o * t_i * INV_PI / (self.eta * self.eta))
    }
}

impl BxdfModel for Plastic {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::DELTA_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION
    }
    fn eval(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> Rgb {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return Rgb::ZERO;
        }
        let t_o = 1.0 - fresnel_dielectric(wo.z, self.eta).r;
        let t_i = 1.0 - fresnel_dielectric(wi.z, self.eta).r;
        self.diffuse_term(t_o, t_i)
    }
    fn pdf(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> f32 {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return 0.0;
        }
        let t_o = 1.0 - fresnel_dielectric(wo.z, self.eta).r;
        (1.0 - specular_probability(t_o, self.specular_sampling_weight)) * cosine_hemisphere_pdf(wi)
    }
    fn sample(&self, wo: Vec3, u: BsdfUniforms, _mode: TransportMode) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let t_o = 1.0 - fresnel_dielectric(wo.z, self.eta).r;
        let ps = specular_probability(t_o, self.specular_sampling_weight);
        if u.lobe < ps {
            let wi = reflect_z(wo);
            Some(BsdfSample {
                wi,
                f: self.specular_reflectance * ((1.0 - t_o) / wi.z),
                pdf: ps,
                lobe: BsdfFlags::DELTA_REFLECTION,
                eta: 1.0,
            })
        } else {
            let wi = square_to_cosine_hemisphere(u.dir[0], u.dir[1]);
            if wi.z <= 0.0 {
                return None;
            }
            let t_i = 1.0 - fresnel_dielectric(wi.z, self.eta).r;
            Some(BsdfSample {
                wi,
                f: self.diffuse_term(t_o, t_i),
                pdf: (1.0 - ps) * cosine_hemisphere_pdf(wi),
                lobe: BsdfFlags::DIFFUSE_REFLECTION,
                eta: 1.0,
            })
        }
    }
}

/// Resolution of roughplastic's transmittance table (Mitsuba's MTS_ROUGH_TRANSMITTANCE_RES).
pub const ROUGH_TRANSMITTANCE_RES: usize = 64;

/// Per-material precomputation of roughplastic (depends on distribution, α and η only): the
/// rough interface's directional transmittance t(μ) (refraction with masking of the refracted
/// direction, see [`rough_transmittance`]) on 64 cos θ values in [0, 1] (linear
/// interpolation), and the internal diffuse reflectance. R(μ) = E_{m ~ VNDF}[F(wo·m) G1(wi, m)]
/// is integrated by Gauss–Legendre quadrature over the visible-normal sampling square, as
/// Mitsuba's `eval_reflectance` does (we use 32² nodes for η > 1 like Mitsuba and 64² for the
/// internal η < 1 case, where Mitsuba uses 128²). Build once per material, not per hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughPlasticLut {
    pub ty: MicrofacetType,
    pub alpha: f32,
    pub eta: f32,
    pub external_transmittance: [f32; ROUGH_TRANSMITTANCE_RES],
    pub internal_reflectance: f32,
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n; Golub–Welsch not needed).
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pn1 = p0;
            dp = n as f64 * (z * pn - pn1) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// E_{m ~ VNDF(wo)}[g(m)] for wo = (√(1−μ²), 0, μ), by the tensor-product Gauss–Legendre rule
/// `nodes` on [0, 1]² of the sampler's uniforms (shared by the reflectance and transmittance
/// tables); `g` gives None where the integrand is zero.
fn vndf_expectation(
    distr: &Microfacet,
    mu: f32,
    nodes: &(Vec<f64>, Vec<f64>),
    g: impl Fn(Vec3, Vec3) -> Option<f32>,
) -> f32 {
    let wo = Vec3::new(bslc_math::safe_sqrt(1.0 - mu * mu), 0.0, mu);
    let (x, w) = nodes;
    let mut acc = 0.0f64;
    for (xa, wa) in x.iter().zip(w) {
        for (xb, wb) in x.iter().zip(w) {
            let u = [(0.5 * xa + 0.5) as f32, (0.5 * xb + 0.5) as f32];
            let m = distr.sample(wo, u);
            if let Some(v) = g(wo, m) {
                acc += v as f64 * wa * wb * 0.25;
            }
        }
    }
    acc as f32
}

/// Directional albedo of a rough dielectric interface's reflection seen from (√(1−μ²), 0, μ).
fn rough_reflectance(distr: &Microfacet, mu: f32, eta: f32, nodes: &(Vec<f64>, Vec<f64>)) -> f32 {
    vndf_expectation(distr, mu, nodes, |wo, m| {
        let wi = reflect(wo, m);
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return None;
        }
        let f = fresnel_dielectric(wo.dot(m), eta).r;
        Some(distr.g1(wi, m) * f)
    })
}

/// Directional transmittance of a rough dielectric interface seen from (√(1−μ²), 0, μ), as
/// Mitsuba 3's `eval_transmittance`: T(μ) = E_{m ~ VNDF}[(1 − F(wo·m)) G1(wt, m)] with wt the
/// direction refracted through m. This is *not* 1 − R: the masking of the refracted direction
/// removes energy too (using 1 − R made the diffuse base up to ~8 % brighter than Mitsuba's).
fn rough_transmittance(distr: &Microfacet, mu: f32, eta: f32, nodes: &(Vec<f64>, Vec<f64>)) -> f32 {
    vndf_expectation(distr, mu, nodes, |wo, m| {
        let c = wo.dot(m);
        let fr = fresnel_dielectric(c, eta);
        // Refraction through m: wt = m (c η_ti + cos θt) − wo η_ti (cos θt signed, < 0).
        let wt = m * (c * fr.eta_ti + fr.cos_theta_t) - wo * fr.eta_ti;
        if wt.z * wo.z >= 0.0 {
            return None;
        }
        Some(distr.g1(wt, m) * (1.0 - fr.r))
    })
}

impl RoughPlasticLut {
    /// Precomputes the tables for `distribution`, isotropic `alpha` (clamped ≥ 1e-4) and
    /// η = int_ior/ext_ior.
    pub fn new(
        distribution: MicrofacetType,
        alpha: f32,
        int_ior: f32,
        ext_ior: f32,
    ) -> RoughPlasticLut {
        let eta = int_ior / ext_ior;
        // Mitsuba builds these tables with visible-normal sampling whatever `sample_visible` says.
        let distr = Microfacet::new(distribution, alpha, alpha, true);
        let n_ext = if eta > 1.0 { 32 } else { 64 };
        let n_int = if eta > 1.0 { 64 } else { 32 };
        let ext_nodes = gauss_legendre(n_ext);
        let int_nodes = gauss_legendre(n_int);
        let mut ext = [0.0f32; ROUGH_TRANSMITTANCE_RES];
        let mut internal = 0.0f64;
        for (i, t) in ext.iter_mut().enumerate() {
            let mu = (i as f32 / (ROUGH_TRANSMITTANCE_RES - 1) as f32).max(1e-6);
            *t = rough_transmittance(&distr, mu, eta, &ext_nodes);
            internal += (rough_reflectance(&distr, mu, 1.0 / eta, &int_nodes) * mu) as f64;
        }
        RoughPlasticLut {
            ty: distribution,
            alpha: distr.alpha_u,
            eta,
            external_transmittance: ext,
            internal_reflectance: (2.0 * internal / ROUGH_TRANSMITTANCE_RES as f64) as f32,
        }
    }

    /// Linear interpolation of the external transmittance at cos θ ∈ [0, 1].
    #[inline]
    pub fn transmittance(&self, cos_theta: f32) -> f32 {
        let x = cos_theta.clamp(0.0, 1.0) * (ROUGH_TRANSMITTANCE_RES - 1) as f32;
        let i = (x as usize).min(ROUGH_TRANSMITTANCE_RES - 2);
        let w1 = x - i as f32;
        (1.0 - w1) * self.external_transmittance[i] + w1 * self.external_transmittance[i + 1]
    }
}

/// Rough plastic (glossy specular layer + diffuse base).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoughPlastic {
    pub distribution: Microfacet,
    pub diffuse_reflectance: Rgb,
    pub specular_reflectance: Rgb,
    pub nonlinear: bool,
    pub specular_sampling_weight: f32,
    pub lut: RoughPlasticLut,
}

impl RoughPlastic {
    /// Mitsuba `roughplastic`: `distribution`/`alpha`/`int_ior`/`ext_ior` come from the
    /// precomputed `lut` (Mitsuba's roughplastic is isotropic; defaults beckmann, 0.1,
    /// polypropylene, air), plus `diffuse_reflectance` (0.5), `specular_reflectance` (1),
    /// `nonlinear` (false), `sample_visible` (true).
    pub fn new(
        lut: &RoughPlasticLut,
        diffuse_reflectance: Rgb,
        specular_reflectance: Rgb,
        nonlinear: bool,
        sample_visible: bool,
    ) -> RoughPlastic {
        RoughPlastic {
            distribution: Microfacet::new(lut.ty, lut.alpha, lut.alpha, sample_visible),
            diffuse_reflectance,
            specular_reflectance,
            nonlinear,
            specular_sampling_weight: sampling_weight(diffuse_reflectance, specular_reflectance),
            lut: *lut,
        }
    }

    /// Overrides the specular sampling weight (Mitsuba uses texture means; only variance changes).
    pub fn with_sampling_weight(mut self, w: f32) -> RoughPlastic {
        self.specular_sampling_weight = w.clamp(0.0, 1.0);
        self
    }

    /// The specular layer as a GGX lobe (None for Beckmann).
    pub fn ggx_reflection_lobe(&self) -> Option<GgxLobe> {
        (self.distribution.ty == MicrofacetType::Ggx).then(|| GgxLobe {
            alpha_u: self.distribution.alpha_u,
            alpha_v: self.distribution.alpha_v,
            ks: max_component(self.specular_reflectance),
        })
    }

    #[inline]
    fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Rgb, f32) {
        if !(wo.z > 0.0 && wi.z > 0.0) {
            return (Rgb::ZERO, 0.0);
        }
        let eta = self.lut.eta;
        let t_o = self.lut.transmittance(wo.z);
        let t_i = self.lut.transmittance(wi.z);
        let ps = specular_probability(t_o, self.specular_sampling_weight);
        // Diffuse base.
        let d = self.diffuse_reflectance;
        let ri = self.lut.internal_reflectance;
        let denom = if self.nonlinear {
            Rgb::ONE - d * ri
        } else {
            Rgb::splat(1.0 - ri)
        };
        let mut f = d / denom * (t_o * t_i * INV_PI / (eta * eta));
        let mut pdf = (1.0 - ps) * cosine_hemisphere_pdf(wi);
        // Specular layer.
        if let Some(h) = half_vector(wo, wi, 1.0) {
            let dm = self.distribution.d(h);
            if dm > 0.0 {
                let g1o = self.distribution.g1(wo, h);
                let g = g1o * self.distribution.g1(wi, h);
                let fr = fresnel_dielectric(wo.dot(h), eta).r;
                f += self.specular_reflectance * (fr * dm * g / (4.0 * wo.z * wi.z));
                let p_spec = if self.distribution.sample_visible {
                    dm * g1o / (4.0 * wo.z)
                } else {
                    dm * h.z / (4.0 * wi.dot(h).abs())
                };
                pdf += ps * p_spec;
            }
        }
        (f, pdf)
    }
}

impl BxdfModel for RoughPlastic {
    fn flags(&self) -> BsdfFlags {
        BsdfFlags::GLOSSY_REFLECTION | BsdfFlags::DIFFUSE_REFLECTION
    }
    bxdf_eval_pdf!(from_eval_pdf);
    fn sample(&self, wo: Vec3, u: BsdfUniforms, _mode: TransportMode) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let ps = specular_probability(self.lut.transmittance(wo.z), self.specular_sampling_weight);
        let (wi, lobe) = if u.lobe < ps {
            let m = self.distribution.sample(wo, u.dir);
            if wo.dot(m) <= 0.0 {
                return None;
            }
            (reflect(wo, m), BsdfFlags::GLOSSY_REFLECTION)
        } else {
            (
                square_to_cosine_hemisphere(u.dir[0], u.dir[1]),
                BsdfFlags::DIFFUSE_REFLECTION,
            )
        };
        if wi.z <= 0.0 {
            return None;
        }
        BsdfSample::from_eval_pdf(wi, self.eval_pdf(wo, wi), lobe, 1.0)
    }
}
