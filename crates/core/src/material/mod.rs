//! Materials: Mitsuba BSDF plugins with their textured parameters, turned into a `bslc-bsdf`
//! value per hit (textures evaluated at the hit's uv).
//!
//! Scalar textured parameters (roughness) use the texture's luminance, as Mitsuba's `eval_1` does
//! for RGB bitmaps. Roughplastic's tables depend only on (distribution, α, η), so they are built
//! once per material.

//!
//! One file per BSDF plugin reads its properties ([`diffuse`], [`conductor`], [`dielectric`],
//! [`plastic`], [`twosided`]); [`BSDFS`] maps the XML names to them.
//!
//! **Adding a BSDF**: write `material/<name>.rs` with its type and an `impl BsdfPlugin` (its
//! properties in `from_props`, its `bslc-bsdf` model at a hit in `bsdf`, `albedo`, and
//! `TRANSMISSIVE` if `twosided` must refuse it), add `pub mod <name>; pub use <name>::<Type>;`
//! here, and one line `"<xml name>" => <Variant>(<Type>),` in the `bsdf_plugins!` list below: the
//! [`MaterialModel`] variant, its dispatch and the [`BSDFS`] entry are generated from it. (The
//! model itself, if new, is a file of `bslc-bsdf`.)

pub mod conductor;
pub mod dielectric;
pub mod diffuse;
pub mod plastic;
pub mod twosided;

pub use conductor::{ConductorMaterial, RoughConductorMaterial};
pub use dielectric::{
    DielectricMaterial, RoughDielectricMaterial, SmoothDielectric, ThinDielectricMaterial,
};
pub use diffuse::DiffuseMaterial;
pub use plastic::{PlasticMaterial, RoughPlasticMaterial};

use crate::plugin::{BResult, BuildCtx, Registry};
use crate::texture::Texture;
use bslc_bsdf::{Bsdf, BsdfModel, MicrofacetType};
use bslc_math::{luminance, Rgb, Vec2};
use bslc_scene::{Diagnostic, FloatOrTexture, ObjectId, Props};

/// A scalar parameter that may be textured.
#[derive(Clone, Debug)]
pub enum Scalar {
    Value(f32),
    Texture(Texture),
}

impl Scalar {
    /// Whether the value depends on the hit's uv.
    pub fn is_textured(&self) -> bool {
        matches!(self, Scalar::Texture(t) if t.as_constant().is_none())
    }

    #[inline]
    pub fn eval(&self, uv: Vec2) -> f32 {
        match self {
            Scalar::Value(v) => *v,
            Scalar::Texture(t) => luminance(t.eval(uv)),
        }
    }
}

/// What every BSDF plugin implements (in its own file): its properties, and its `bslc-bsdf`
/// model at a hit. [`MaterialModel`] forwards to the variant's implementation by a `match`.
pub(crate) trait BsdfPlugin: Sized {
    /// Transmits light (so it cannot be nested in `twosided`).
    const TRANSMISSIVE: bool = false;
    /// Reads the plugin's properties.
    fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<Self>;
    /// The model with its textures evaluated at `uv`.
    fn bsdf(&self, uv: Vec2) -> BsdfModel;
    /// An albedo estimate for the AOV (diffuse or specular reflectance at uv).
    fn albedo(&self, uv: Vec2) -> Rgb;
    /// Whether `bsdf` or `albedo` depend on uv (a non-constant texture). The default, true, is
    /// always safe; a plugin that says false lets hits on analytic shapes skip computing the uv
    /// (sphere: an atan2 and an acos per hit), which cannot change its results.
    fn uses_uv(&self) -> bool {
        true
    }
}

/// Generates, from the one list of plugins, the [`MaterialModel`] enum, its dispatch to
/// [`BsdfPlugin`] and the [`BSDFS`] registry (`twosided`, which wraps a model, last).
macro_rules! bsdf_plugins {
    ($($name:literal => $Variant:ident($Ty:ty)),* $(,)?) => {
        /// The BSDF model of a material with unevaluated (textured) parameters.
        #[derive(Clone, Debug)]
        pub enum MaterialModel {
            $($Variant($Ty)),*
        }

        /// The BSDF plugins, by XML `type=` name (`twosided` last: the list of BSDFs it may wrap
        /// is this one without it).
        pub(crate) static BSDFS: Registry<BsdfCtor> = Registry::new(
            "bsdf",
            &[
                $(($name, |ctx, p| Ok(MaterialModel::$Variant(<$Ty>::from_props(ctx, p)?))),)*
                ("twosided", twosided::from_props),
            ],
        );

        impl MaterialModel {
            #[inline]
            fn bsdf(&self, uv: Vec2) -> BsdfModel {
                match self { $(MaterialModel::$Variant(m) => m.bsdf(uv)),* }
            }
            fn albedo(&self, uv: Vec2) -> Rgb {
                match self { $(MaterialModel::$Variant(m) => m.albedo(uv)),* }
            }
            fn uses_uv(&self) -> bool {
                match self { $(MaterialModel::$Variant(m) => m.uses_uv()),* }
            }
            pub(crate) fn transmissive(&self) -> bool {
                match self { $(MaterialModel::$Variant(_) => <$Ty as BsdfPlugin>::TRANSMISSIVE),* }
            }
        }
    };
}

// The BSDF plugins: XML `type=` name => variant (type, in its own file). Adding a BSDF is a file
// implementing [`BsdfPlugin`], its `pub mod`/`pub use` above, and one line here.
bsdf_plugins! {
    "diffuse" => Diffuse(DiffuseMaterial),
    "conductor" => Conductor(ConductorMaterial),
    "roughconductor" => RoughConductor(RoughConductorMaterial),
    "dielectric" => Dielectric(DielectricMaterial),
    "roughdielectric" => RoughDielectric(RoughDielectricMaterial),
    "thindielectric" => ThinDielectric(ThinDielectricMaterial),
    "plastic" => Plastic(PlasticMaterial),
    "roughplastic" => RoughPlastic(RoughPlasticMaterial),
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
            model: MaterialModel::Diffuse(DiffuseMaterial {
                reflectance: Texture::Constant(Rgb::splat(0.5)),
            }),
            type_name: "diffuse".into(),
            twosided: false,
            name: "default".into(),
        }
    }

    /// The BSDF at texture coordinates `uv`.
    #[inline]
    pub fn bsdf(&self, uv: Vec2) -> Bsdf {
        Bsdf {
            model: self.model.bsdf(uv),
            two_sided: self.twosided,
        }
    }

    /// An albedo estimate for the AOV (diffuse or specular reflectance at uv).
    pub fn albedo(&self, uv: Vec2) -> Rgb {
        self.model.albedo(uv)
    }

    /// Whether [`Material::bsdf`] or [`Material::albedo`] may depend on uv (see
    /// [`crate::scene::Shape::uv_used`]).
    pub fn uses_uv(&self) -> bool {
        self.model.uses_uv()
    }
}

/// Reads a BSDF's properties into its model.
pub(crate) type BsdfCtor = fn(&mut BuildCtx, &Props) -> BResult<MaterialModel>;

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
