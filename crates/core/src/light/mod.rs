//! Emitters with Mitsuba 3's semantics, each with the two families of sampling that the
//! integrators need, and every density that MIS needs (pbrt-v4 §12 and Veach 1997 §10 notation):
//!
//! - **Incident sampling** (next-event estimation) from a reference point: `sample_li` returns a
//!   direction toward the light, the unoccluded emitted radiance along it, and its solid-angle
//!   density; `pdf_li` gives that density for a light point hit by a BSDF-sampled ray.
//! - **Emission sampling** (light subpaths): `sample_le` returns a point, normal, direction, the
//!   emitted quantity and the densities of position (area measure) and direction (solid angle);
//!   `pdf_le` evaluates both for a given point and direction.
//!
//! Conventions: `w` directions point *away from the light* for emission and *toward the light*
//! from the reference point for incident sampling. Delta positions (point, spot) and delta
//! directions (directional) are flagged; their "pdf" is 1 and the value carries the delta's
//! weight. Area emitters are one-sided: they emit on the side of the shading normal. Distant
//! emitters (directional, constant, envmap) emit from a disk of the scene's bounding-sphere radius.
//!
//! One file per emitter plugin, each reading its own properties (`from_props`) and evaluating
//! itself: [`area`], [`point`], [`spot`], [`directional`], [`constant`], [`envmap`]. [`EMITTERS`]
//! maps the XML `type=` names to them.
//!
//! **Adding an emitter**: write `light/<name>.rs` with its type and an `impl Emitter` (its
//! properties in `from_site`, its sampling and densities; the defaults cover what a non-area,
//! non-environment emitter does not have), add `pub mod <name>; pub use <name>::<Type>;` here, and
//! one line `"<xml name>" => <Variant>(<Type>),` in the `emitter_plugins!` list below: the
//! [`LightKind`] variant, its dispatch and the registry entry are generated from that list. [`distribution`] holds the one CDF
//! inversion that triangle, texel and light selection share; [`selection`] picks lights.

pub mod area;
pub mod constant;
pub mod directional;
pub mod distribution;
pub mod envmap;
pub mod point;
pub mod selection;
pub mod spot;

pub use area::AreaLight;
pub use constant::ConstantLight;
pub use directional::DirectionalLight;
pub use distribution::{AreaDistribution, Distribution2D};
pub use envmap::{env_uv, EnvMap, EnvmapLight};
pub use point::PointLight;
pub use selection::LightSelection;
pub use spot::SpotLight;

use crate::plugin::{BResult, BuildCtx, Registry};
use crate::scene::{Interaction, Scene, Shape};
use bslc_math::{warp, Frame, Rgb, Vec2, Vec3, PI};
use bslc_scene::{Diagnostic, ObjectId, Props};

/// An emitter of the scene.
#[derive(Clone, Debug)]
pub struct Light {
    pub kind: LightKind,
    pub type_name: String,
    /// Shape index for area emitters.
    pub shape: Option<u32>,
}

/// Result of incident (NEE) sampling.
#[derive(Clone, Copy, Debug)]
pub struct LiSample {
    /// Unit direction from the reference point toward the light.
    pub wi: Vec3,
    /// Distance to the light point (infinite for distant lights).
    pub dist: f32,
    /// Emitted radiance arriving along `wi` (unoccluded); for delta lights the intensity/d² or
    /// irradiance.
    pub radiance: Rgb,
    /// Solid-angle density at the reference point (1 for delta lights).
    pub pdf: f32,
    /// Light point and its normal (for distant lights a far point and −wi).
    pub p: Vec3,
    pub n: Vec3,
    pub delta: bool,
    pub infinite: bool,
}

/// Result of emission sampling.
#[derive(Clone, Copy, Debug)]
pub struct LeSample {
    pub p: Vec3,
    /// Surface normal at `p` (the emission axis for point-like lights, `dir` for distant ones).
    pub n: Vec3,
    /// Emission direction (away from the light).
    pub dir: Vec3,
    /// Emitted radiance (or intensity / irradiance for delta lights) along `dir`.
    pub le: Rgb,
    /// Density of `p` in area measure (1 for delta positions).
    pub pdf_pos: f32,
    /// Density of `dir` in solid angle (1 for delta directions).
    pub pdf_dir: f32,
    pub delta_pos: bool,
    pub delta_dir: bool,
}

/// Where an emitter is declared: its `to_world`, and for `area` the shape it is nested in.
pub(crate) struct EmitterSite<'s> {
    pub to_world: glam::DMat4,
    pub shapes: &'s [Shape],
    pub shape: Option<u32>,
}

/// Reads an emitter's properties into its [`LightKind`].
pub(crate) type EmitterCtor = fn(&mut BuildCtx, &Props, &EmitterSite) -> BResult<LightKind>;

/// What every emitter plugin implements (in its own file). [`LightKind`] forwards each method to
/// the variant's implementation by a `match` (enum dispatch: no `dyn`, so calls inline).
pub(crate) trait Emitter: Sized {
    /// Delta position (point-like): never hit by rays, emission pdf counts only directions.
    const DELTA_POSITION: bool = false;
    /// Delta direction (directional): never hit by rays.
    const DELTA_DIRECTION: bool = false;
    /// "At infinity" (directional, constant, envmap).
    const INFINITE: bool = false;
    /// Hit by escaping rays ([`Emitter::environment_radiance`]).
    const ENVIRONMENT: bool = false;

    /// Reads the plugin's own properties; `site` is where it is declared.
    fn from_site(ctx: &mut BuildCtx, p: &Props, site: &EmitterSite) -> BResult<Self>;

    /// Approximate emitted power; `disk` is the area of the scene's bounding disk, π r².
    fn power(&self, disk: f32) -> f32;

    /// Radiance emitted from a surface interaction toward `w` (area emitters).
    #[inline]
    fn emitted(&self, _its: &Interaction, _w: Vec3) -> Rgb {
        Rgb::ZERO
    }

    /// Radiance arriving from direction `w` (environment emitters).
    #[inline]
    fn environment_radiance(&self, _w: Vec3) -> Rgb {
        Rgb::ZERO
    }

    /// See [`Light::sample_li`].
    fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample>;

    /// See [`Light::pdf_li`]; 0 for delta emitters, which are never hit.
    #[inline]
    fn pdf_li(&self, _scene: &Scene, _p_ref: Vec3, _p: Vec3, _n: Vec3) -> f32 {
        0.0
    }

    /// See [`Light::sample_le`].
    fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample>;

    /// See [`Light::pdf_le`].
    fn pdf_le(&self, scene: &Scene, n: Vec3, dir: Vec3) -> (f32, f32);
}

/// Generates, from the one list of plugins, the [`LightKind`] enum, its dispatch to [`Emitter`]
/// and the [`EMITTERS`] registry.
macro_rules! emitter_plugins {
    ($($name:literal => $Variant:ident($Ty:ident)),* $(,)?) => {
        /// The kinds of emitter, one per plugin.
        #[derive(Clone, Debug)]
        pub enum LightKind {
            $($Variant($Ty)),*
        }

        /// The emitter plugins, by XML `type=` name (the order of the "supported: …" list).
        pub(crate) static EMITTERS: Registry<EmitterCtor> = Registry::new(
            "emitter",
            &[$(($name, |ctx, p, site| Ok(LightKind::$Variant($Ty::from_site(ctx, p, site)?)))),*],
        );

        impl LightKind {
            #[inline]
            fn delta_position(&self) -> bool {
                match self { $(LightKind::$Variant(_) => <$Ty as Emitter>::DELTA_POSITION),* }
            }
            #[inline]
            fn delta_direction(&self) -> bool {
                match self { $(LightKind::$Variant(_) => <$Ty as Emitter>::DELTA_DIRECTION),* }
            }
            #[inline]
            fn infinite(&self) -> bool {
                match self { $(LightKind::$Variant(_) => <$Ty as Emitter>::INFINITE),* }
            }
            #[inline]
            fn environment(&self) -> bool {
                match self { $(LightKind::$Variant(_) => <$Ty as Emitter>::ENVIRONMENT),* }
            }
            #[inline]
            fn power(&self, disk: f32) -> f32 {
                match self { $(LightKind::$Variant(l) => l.power(disk)),* }
            }
            #[inline]
            fn emitted(&self, its: &Interaction, w: Vec3) -> Rgb {
                match self { $(LightKind::$Variant(l) => l.emitted(its, w)),* }
            }
            #[inline]
            fn environment_radiance(&self, w: Vec3) -> Rgb {
                match self { $(LightKind::$Variant(l) => l.environment_radiance(w)),* }
            }
            #[inline]
            fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
                match self { $(LightKind::$Variant(l) => l.sample_li(scene, p_ref, u)),* }
            }
            #[inline]
            fn pdf_li(&self, scene: &Scene, p_ref: Vec3, p: Vec3, n: Vec3) -> f32 {
                match self { $(LightKind::$Variant(l) => l.pdf_li(scene, p_ref, p, n)),* }
            }
            #[inline]
            fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
                match self { $(LightKind::$Variant(l) => l.sample_le(scene, u_pos, u_dir)),* }
            }
            #[inline]
            fn pdf_le(&self, scene: &Scene, n: Vec3, dir: Vec3) -> (f32, f32) {
                match self { $(LightKind::$Variant(l) => l.pdf_le(scene, n, dir)),* }
            }
        }
    };
}

// The emitter plugins: XML `type=` name => variant (type, in its own file). Adding an emitter is
// a file implementing [`Emitter`], its `pub mod`/`pub use` above, and one line here.
emitter_plugins! {
    "area" => Area(AreaLight),
    "point" => Point(PointLight),
    "spot" => Spot(SpotLight),
    "directional" => Directional(DirectionalLight),
    "constant" => Constant(ConstantLight),
    "envmap" => Envmap(EnvmapLight),
}

/// Builds the emitter `id`. An `area` emitter must be nested in a shape (`shape`, already in
/// `shapes`); every other kind must not be.
pub(crate) fn build_emitter(
    ctx: &mut BuildCtx,
    id: ObjectId,
    shapes: &[Shape],
    shape: Option<u32>,
) -> BResult<Light> {
    let desc = ctx.desc;
    let o = desc.object(id);
    let ctor = EMITTERS.get(desc, id)?;
    if (o.type_name == "area") != shape.is_some() {
        return Err(Diagnostic::error(
            if shape.is_some() {
                format!(
                    "emitter '{}' cannot be attached to a shape (only 'area' can)",
                    o.type_name
                )
            } else {
                "an 'area' emitter must be nested in a shape".to_string()
            },
            Some(o.type_span),
        ));
    }
    let p = Props::new(desc, id);
    let site = EmitterSite {
        to_world: p.transform_or("to_world", glam::DMat4::IDENTITY)?,
        shapes,
        shape,
    };
    let kind = ctor(ctx, &p, &site)?;
    ctx.finish(&p);
    Ok(Light {
        kind,
        type_name: o.type_name.clone(),
        shape,
    })
}

/// Next-event estimation toward an emitter at the single point `position` (point and spot
/// lights): `radiance(wi, d²)` gives the arriving radiance along `wi` (None: no emission that way).
#[inline]
fn point_li(
    position: Vec3,
    p_ref: Vec3,
    radiance: impl FnOnce(Vec3, f32) -> Option<Rgb>,
) -> Option<LiSample> {
    let v = position - p_ref;
    let d2 = v.length_squared();
    if !(d2 > 0.0) {
        return None;
    }
    let d = d2.sqrt();
    let wi = v / d;
    Some(LiSample {
        wi,
        dist: d,
        radiance: radiance(wi, d2)?,
        pdf: 1.0,
        p: position,
        n: -wi,
        delta: true,
        infinite: false,
    })
}

/// Area density of a distant emitter's origin: uniform on the disk of the scene's bounding radius.
#[inline]
fn distant_pdf_pos(scene: &Scene) -> f32 {
    1.0 / (PI * scene.bounds_radius * scene.bounds_radius)
}

/// The origin of an emission sample of a distant emitter propagating along `dir`: a point on the
/// disk of the scene's bounding radius through its centre, perpendicular to `dir`, moved back by
/// that radius so the whole scene lies ahead.
fn distant_origin(scene: &Scene, dir: Vec3, u: Vec2) -> Vec3 {
    let r = scene.bounds_radius;
    let f = Frame::from_normal(dir);
    let d = warp::square_to_concentric_disk(u.x, u.y) * r;
    scene.bounds_center + f.s * d.x + f.t * d.y - dir * r
}

impl Light {
    /// Builds an area light on `shape` (computing its sampling distribution).
    pub fn area(scene_shapes: &[Shape], shape: u32, radiance: crate::texture::Texture) -> Light {
        Light {
            kind: LightKind::Area(AreaLight::new(scene_shapes, shape, radiance)),
            type_name: "area".into(),
            shape: Some(shape),
        }
    }

    pub fn is_delta_position(&self) -> bool {
        self.kind.delta_position()
    }

    pub fn is_delta_direction(&self) -> bool {
        self.kind.delta_direction()
    }

    /// Delta lights cannot be hit by rays.
    pub fn is_delta(&self) -> bool {
        self.is_delta_position() || self.is_delta_direction()
    }

    /// Distant lights (directional, constant, envmap) are "at infinity".
    pub fn is_infinite(&self) -> bool {
        self.kind.infinite()
    }

    /// Environment lights can be hit by escaping rays.
    pub fn is_environment(&self) -> bool {
        self.kind.environment()
    }

    /// Approximate emitted power (for light selection; any positive heuristic is unbiased).
    pub fn power(&self, scene_radius: f32) -> f32 {
        let disk = PI * scene_radius * scene_radius;
        self.kind.power(disk).max(0.0)
    }

    /// Radiance emitted from a surface interaction toward direction `w` (area lights only).
    #[inline]
    pub fn emitted(&self, its: &Interaction, w: Vec3) -> Rgb {
        self.kind.emitted(its, w)
    }

    /// Radiance arriving from direction `w` (toward the environment) for environment lights.
    #[inline]
    pub fn environment_radiance(&self, w: Vec3) -> Rgb {
        self.kind.environment_radiance(w)
    }

    /// Incident sampling from reference point `p_ref`.
    pub fn sample_li(&self, scene: &Scene, p_ref: Vec3, u: Vec2) -> Option<LiSample> {
        self.kind.sample_li(scene, p_ref, u)
    }

    /// Solid-angle density of [`Light::sample_li`] from `p_ref` producing the light point `p`
    /// with normal `n` (area lights), or direction `w` (environment lights; pass `p = p_ref + w`).
    pub fn pdf_li(&self, scene: &Scene, p_ref: Vec3, p: Vec3, n: Vec3) -> f32 {
        self.kind.pdf_li(scene, p_ref, p, n)
    }

    /// Emission sampling with two 2-D uniforms (position, direction).
    pub fn sample_le(&self, scene: &Scene, u_pos: Vec2, u_dir: Vec2) -> Option<LeSample> {
        self.kind.sample_le(scene, u_pos, u_dir)
    }

    /// Densities (area, solid angle) of [`Light::sample_le`] producing point `p` with normal `n`
    /// and direction `dir` (away from the light).
    pub fn pdf_le(&self, scene: &Scene, n: Vec3, dir: Vec3) -> (f32, f32) {
        self.kind.pdf_le(scene, n, dir)
    }
}
