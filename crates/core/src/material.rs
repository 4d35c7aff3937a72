//! Materials: Mitsuba BSDF plugins with their textured parameters, turned into a `bslc-bsdf`
//! value per hit (textures evaluated at the hit's uv).
//!
//! Scalar textured parameters (roughness) use the texture's luminance, as Mitsuba's `eval_1` does
//! for RGB bitmaps. Roughplastic's tables depend only on (distribution, α, η), so they are built
//! once per material.

use crate::texture::Texture;
use bslc_bsdf::{
    Bsdf, BsdfModel, Conductor, Dielectric, Diffuse, MicrofacetType, Plastic, RoughConductor,
    RoughDielectric, RoughPlastic, RoughPlasticLut, ThinDielectric,
};
use bslc_math::{luminance, Rgb, Vec2};

/// A scalar parameter that may be textured.
#[derive(Clone, Debug)]
pub enum Scalar {
    Value(f32),
    Texture(Texture),
}

impl Scalar {
    #[inline]
    pub fn eval(&self, uv: Vec2) -> f32 {
        match self {
            Scalar::Value(v) => *v,
            Scalar::Texture(t) => luminance(t.eval(uv)),
        }
    }
}

/// The BSDF model of a material with unevaluated (textured) parameters.
#[derive(Clone, Debug)]
pub enum MaterialModel {
    Diffuse {
        reflectance: Texture,
    },
    Conductor {
        eta: Rgb,
        k: Rgb,
        specular: Texture,
    },
    RoughConductor {
        distribution: MicrofacetType,
        alpha_u: Scalar,
        alpha_v: Scalar,
        eta: Rgb,
        k: Rgb,
        specular: Texture,
        sample_visible: bool,
    },
    Dielectric {
        int_ior: f32,
        ext_ior: f32,
        specular_r: Texture,
        specular_t: Texture,
    },
    RoughDielectric {
        distribution: MicrofacetType,
        alpha_u: Scalar,
        alpha_v: Scalar,
        int_ior: f32,
        ext_ior: f32,
        specular_r: Texture,
        specular_t: Texture,
        sample_visible: bool,
    },
    ThinDielectric {
        int_ior: f32,
        ext_ior: f32,
        specular_r: Texture,
        specular_t: Texture,
    },
    Plastic {
        diffuse: Texture,
        specular: Texture,
        int_ior: f32,
        ext_ior: f32,
        nonlinear: bool,
    },
    RoughPlastic {
        lut: Box<RoughPlasticLut>,
        diffuse: Texture,
        specular: Texture,
        nonlinear: bool,
        sample_visible: bool,
    },
}

/// A material of the scene.
#[derive(Clone, Debug)]
pub struct Material {
    pub model: MaterialModel,
    /// Mitsuba plugin type (`diffuse`, `roughconductor`, ...), with `twosided` unwrapped.
    pub type_name: String,
    /// Whether the material was wrapped in `twosided`.
    pub twosided: bool,
    /// The XML id or a generated name, for diagnostics.
    pub name: String,
}

impl Material {
    /// Mitsuba's default BSDF (diffuse, reflectance 0.5).
    pub fn default_diffuse() -> Material {
        Material {
            model: MaterialModel::Diffuse {
                reflectance: Texture::Constant(Rgb::splat(0.5)),
            },
            type_name: "diffuse".into(),
            twosided: false,
            name: "default".into(),
        }
    }

    /// The BSDF at texture coordinates `uv`.
    #[inline]
    pub fn bsdf(&self, uv: Vec2) -> Bsdf {
        let model: BsdfModel = match &self.model {
            MaterialModel::Diffuse { reflectance } => Diffuse::new(reflectance.eval(uv)).into(),
            MaterialModel::Conductor { eta, k, specular } => {
                Conductor::new(*eta, *k, specular.eval(uv)).into()
            }
            MaterialModel::RoughConductor {
                distribution,
                alpha_u,
                alpha_v,
                eta,
                k,
                specular,
                sample_visible,
            } => RoughConductor::new(
                *distribution,
                alpha_u.eval(uv),
                alpha_v.eval(uv),
                *eta,
                *k,
                specular.eval(uv),
                *sample_visible,
            )
            .into(),
            MaterialModel::Dielectric {
                int_ior,
                ext_ior,
                specular_r,
                specular_t,
            } => {
                Dielectric::new(*int_ior, *ext_ior, specular_r.eval(uv), specular_t.eval(uv)).into()
            }
            MaterialModel::RoughDielectric {
                distribution,
                alpha_u,
                alpha_v,
                int_ior,
                ext_ior,
                specular_r,
                specular_t,
                sample_visible,
            } => RoughDielectric::new(
                *distribution,
                alpha_u.eval(uv),
                alpha_v.eval(uv),
                *int_ior,
                *ext_ior,
                specular_r.eval(uv),
                specular_t.eval(uv),
                *sample_visible,
            )
            .into(),
            MaterialModel::ThinDielectric {
                int_ior,
                ext_ior,
                specular_r,
                specular_t,
            } => ThinDielectric::new(*int_ior, *ext_ior, specular_r.eval(uv), specular_t.eval(uv))
                .into(),
            MaterialModel::Plastic {
                diffuse,
                specular,
                int_ior,
                ext_ior,
                nonlinear,
            } => Plastic::new(
                diffuse.eval(uv),
                specular.eval(uv),
                *int_ior,
                *ext_ior,
                *nonlinear,
            )
            .into(),
            MaterialModel::RoughPlastic {
                lut,
                diffuse,
                specular,
                nonlinear,
                sample_visible,
            } => RoughPlastic::new(
                lut,
                diffuse.eval(uv),
                specular.eval(uv),
                *nonlinear,
                *sample_visible,
            )
            .into(),
        };
        Bsdf {
            model,
            two_sided: self.twosided,
        }
    }

    /// An albedo estimate for the AOV (diffuse or specular reflectance at uv).
    pub fn albedo(&self, uv: Vec2) -> Rgb {
        match &self.model {
            MaterialModel::Diffuse { reflectance } => reflectance.eval(uv),
            MaterialModel::Conductor { specular, .. }
            | MaterialModel::RoughConductor { specular, .. } => specular.eval(uv),
            MaterialModel::Dielectric { specular_t, .. }
            | MaterialModel::RoughDielectric { specular_t, .. }
            | MaterialModel::ThinDielectric { specular_t, .. } => specular_t.eval(uv),
            MaterialModel::Plastic { diffuse, .. }
            | MaterialModel::RoughPlastic { diffuse, .. } => diffuse.eval(uv),
        }
    }
}
