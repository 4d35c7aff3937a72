//! Materials: Mitsuba BSDF plugins with their textured parameters, turned into a `bslc-bsdf`
//! value per hit (textures evaluated at the hit's uv).
//!
//! Scalar textured parameters (roughness) use the texture's luminance, as Mitsuba's `eval_1` does
//! for RGB bitmaps. Roughplastic's tables depend only on (distribution, α, η), so they are built
//! once per material.

//!
//! One file per BSDF plugin reads its properties ([`diffuse`], [`conductor`], [`dielectric`],
//! [`plastic`], [`twosided`]); [`BSDFS`] maps the XML names to them.

pub mod conductor;
pub mod dielectric;
pub mod diffuse;
pub mod plastic;
pub mod twosided;

use crate::plugin::{BResult, BuildCtx, Registry};
use crate::texture::Texture;
use bslc_bsdf::{
    Bsdf, BsdfModel, Conductor, Dielectric, Diffuse, MicrofacetType, Plastic, RoughConductor,
    RoughDielectric, RoughPlastic, RoughPlasticLut, ThinDielectric,
};
use bslc_math::{luminance, Rgb, Vec2};
use bslc_scene::{Diagnostic, FloatOrTexture, ObjectId, Props};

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

/// Reads a BSDF's properties into its model.
pub(crate) type BsdfCtor = fn(&mut BuildCtx, &Props) -> BResult<MaterialModel>;

/// The BSDF plugins, by XML `type=` name (`twosided` last: the list of BSDFs it may wrap is this
/// one without it).
pub(crate) static BSDFS: Registry<BsdfCtor> = Registry::new(
    "bsdf",
    &[
        ("diffuse", diffuse::from_props),
        ("conductor", conductor::conductor),
        ("roughconductor", conductor::roughconductor),
        ("dielectric", dielectric::dielectric),
        ("roughdielectric", dielectric::roughdielectric),
        ("thindielectric", dielectric::thindielectric),
        ("plastic", plastic::plastic),
        ("roughplastic", plastic::roughplastic),
        ("twosided", twosided::from_props),
    ],
);

/// Builds the material of BSDF object `id` (unwrapping `twosided`).
pub(crate) fn build_material(ctx: &mut BuildCtx, id: ObjectId) -> BResult<Material> {
    let desc = ctx.desc;
    let o = desc.object(id);
    BSDFS.get(desc, id)?;
    let (inner, twosided) = if o.type_name == "twosided" {
        (twosided::inner(ctx, id)?, true)
    } else {
        (id, false)
    };
    let ctor = BSDFS.get(desc, inner)?;
    let p = Props::new(desc, inner);
    let model = ctor(ctx, &p)?;
    ctx.finish(&p);
    if twosided {
        twosided::check(ctx, id, &model)?;
    }
    Ok(Material {
        model,
        type_name: desc.object(inner).type_name.clone(),
        twosided,
        name: o.id.clone().unwrap_or_else(|| format!("bsdf#{}", id.0)),
    })
}

/// A scalar property that may be a texture.
pub(crate) fn scalar(ctx: &mut BuildCtx, p: &Props, name: &str, default: f64) -> BResult<Scalar> {
    Ok(match p.float_or_texture(name)? {
        None => Scalar::Value(default as f32),
        Some(FloatOrTexture::Float(v)) => Scalar::Value(v as f32),
        Some(FloatOrTexture::Texture(t)) => Scalar::Texture(ctx.texture(t)?),
    })
}

/// An IOR given as a number or one of Mitsuba's names.
pub(crate) fn ior(p: &Props, name: &str, default: &str) -> BResult<f32> {
    let span = p.property(name).map(|x| x.value_span);
    let v = match p.property(name).map(|x| &x.value) {
        None => bslc_bsdf::parse_ior(default),
        Some(bslc_scene::Value::String(s)) => {
            p.mark_queried(name);
            bslc_bsdf::parse_ior(s)
        }
        Some(_) => Ok(p.float_required(name)? as f32),
    };
    let v = v.map_err(|e| Diagnostic::error(e, span))?;
    if !(v > 0.0 && v.is_finite()) {
        return Err(Diagnostic::error(
            format!("{name} must be positive, got {v}"),
            span,
        ));
    }
    Ok(v)
}

/// The microfacet `distribution` (Mitsuba default beckmann).
pub(crate) fn distribution(p: &Props) -> BResult<MicrofacetType> {
    let d = p.string_or("distribution", "beckmann")?;
    MicrofacetType::from_name(d)
        .map_err(|e| Diagnostic::error(e, p.property("distribution").map(|x| x.value_span)))
}

/// (alpha_u, alpha_v) from `alpha` or the anisotropic pair (Mitsuba default 0.1).
pub(crate) fn alphas(ctx: &mut BuildCtx, p: &Props) -> BResult<(Scalar, Scalar)> {
    if p.has("alpha_u") || p.has("alpha_v") {
        if p.has("alpha") {
            return Err(p.error("specify either alpha or alpha_u/alpha_v, not both"));
        }
        let u = scalar(ctx, p, "alpha_u", 0.1)?;
        let v = scalar(ctx, p, "alpha_v", 0.1)?;
        Ok((u, v))
    } else {
        let a = scalar(ctx, p, "alpha", 0.1)?;
        Ok((a.clone(), a))
    }
}
