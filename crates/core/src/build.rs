//! Turns a Mitsuba scene description (`bslc-scene` IR) into a renderable [`Scene`].
//!
//! All semantic validation of the scene happens here, with diagnostics that point at the file,
//! line and column of the offending element: unknown plugin types (naming the supported ones),
//! missing or ill-typed properties, unreadable or invalid meshes, and invalid settings such as a
//! zero resolution. Properties that are never read are reported as warnings (errors with
//! `strict`), as Mitsuba does.

use crate::camera::{Camera, FovAxis};
use crate::film::Filter;
use crate::light::{EnvMap, Light, LightKind};
use crate::material::{Material, MaterialModel, Scalar};
use crate::scene::{MeshShape, Scene, Shape, ShapeGeometry};
use crate::texture::{Bitmap, Texture, UvTransform, WrapMode};
use bslc_bsdf::{MicrofacetType, RoughPlasticLut};
use bslc_math::Frame;
use bslc_math::{Vec2, Vec3};
use bslc_scene::FloatOrTexture;
use bslc_scene::{ColorUse, RgbOrTexture};
use bslc_scene::{Diagnostic, ObjectId, PluginClass, Props, SceneDesc};
use std::path::Path;
use std::sync::Arc;

/// Options of scene loading.
#[derive(Clone, Debug, Default)]
pub struct BuildOptions {
    /// Treat warnings (unused properties) as errors.
    pub strict: bool,
    /// Overrides the film resolution (width, height).
    pub resolution: Option<(u32, u32)>,
}

/// A scene with what the integrator factory still needs.
pub struct LoadedScene {
    pub scene: Scene,
    pub desc: SceneDesc,
    /// The `<integrator>` object, if the file has one.
    pub integrator: Option<ObjectId>,
    /// Rendered warnings (already formatted with file:line:col).
    pub warnings: Vec<String>,
}

/// A scene that could not be loaded; the message is fully rendered (file:line:col, excerpt).
#[derive(Debug)]
pub struct BuildError {
    pub message: String,
    /// The scene is valid but uses a feature bslc does not have (an `unsupported: ...`
    /// diagnostic), as opposed to a malformed or inconsistent scene. APIs map the two to
    /// different error classes (Python: `bslc.Unsupported` vs `bslc.SceneError`).
    pub unsupported: bool,
}

impl BuildError {
    /// The error of a list of diagnostics (unsupported when the first error is).
    fn from_diagnostics(diags: &[Diagnostic], message: String) -> BuildError {
        let first = diags
            .iter()
            .find(|d| d.severity == bslc_scene::Severity::Error)
            .or(diags.first());
        BuildError {
            message,
            unsupported: first.is_some_and(|d| d.message.starts_with("unsupported")),
        }
    }
}

impl std::fmt::Display for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for BuildError {}

/// The shape plugins bslc supports.
pub const SHAPE_TYPES: &[&str] = &[
    "obj",
    "ply",
    "serialized",
    "rectangle",
    "cube",
    "disk",
    "sphere",
];
/// The BSDF plugins bslc supports.
pub const BSDF_TYPES: &[&str] = &[
    "diffuse",
    "conductor",
    "roughconductor",
    "dielectric",
    "roughdielectric",
    "thindielectric",
    "plastic",
    "roughplastic",
    "twosided",
];
/// The emitter plugins bslc supports.
pub const EMITTER_TYPES: &[&str] = &["area", "point", "spot", "directional", "constant", "envmap"];
/// The texture plugins bslc supports.
pub const TEXTURE_TYPES: &[&str] = &["bitmap", "checkerboard"];
/// The integrators bslc has.
pub const INTEGRATOR_TYPES: &[&str] = &[
    "ao", "normals", "path", "direct", "ptracer", "moment", "bdpt", "lvcbpt", "bslc",
];

/// Loads and builds a scene file. `params` are `-D name=value` overrides.
pub fn build_scene(
    path: &Path,
    params: &[(String, String)],
    opts: &BuildOptions,
) -> Result<LoadedScene, BuildError> {
    let (desc, diags) = bslc_scene::load_file(path, params)
        .map_err(|e| BuildError::from_diagnostics(&e.diagnostics, e.render()))?;
    build_desc(desc, diags, opts)
}

/// Builds a scene from an already parsed description.
pub fn build_desc(
    desc: SceneDesc,
    mut diags: Vec<Diagnostic>,
    opts: &BuildOptions,
) -> Result<LoadedScene, BuildError> {
    let mut result = Builder {
        desc: &desc,
        warnings: Vec::new(),
        textures: Vec::new(),
    }
    .build();
    if let (Ok((scene, _, _)), Some((w, h))) = (&mut result, opts.resolution) {
        if w == 0 || h == 0 {
            return Err(BuildError {
                message: format!("error: resolution must be positive, got {w}x{h}"),
                unsupported: false,
            });
        }
        scene.camera = scene.camera.with_resolution(w, h);
    }
    match result {
        Ok((scene, integrator, warnings)) => {
            diags.extend(warnings);
            if opts.strict && !diags.is_empty() {
                let message = bslc_scene::render_all(&diags, &desc.sources);
                return Err(BuildError::from_diagnostics(&diags, message));
            }
            let warnings = diags.iter().map(|d| d.render(&desc.sources)).collect();
            Ok(LoadedScene {
                scene,
                desc,
                integrator,
                warnings,
            })
        }
        Err(e) => {
            let message = e.render(&desc.sources);
            Err(BuildError::from_diagnostics(
                std::slice::from_ref(&e),
                message,
            ))
        }
    }
}

struct Builder<'a> {
    desc: &'a SceneDesc,
    warnings: Vec<Diagnostic>,
    textures: Vec<(ObjectId, Texture)>,
}

type BResult<T> = Result<T, Diagnostic>;

fn unsupported(desc: &SceneDesc, id: ObjectId, what: &str, supported: &[&str]) -> Diagnostic {
    let o = desc.object(id);
    Diagnostic::error(
        format!(
            "unsupported: {what} '{}' (supported: {})",
            o.type_name,
            supported.join(", ")
        ),
        Some(o.type_span),
    )
}

impl<'a> Builder<'a> {
    fn build(mut self) -> BResult<(Scene, Option<ObjectId>, Vec<Diagnostic>)> {
        let desc = self.desc;
        let root = desc.object(desc.root);
        let mut sensor = None;
        let mut integrator = None;
        let mut shapes = Vec::new();
        let mut materials: Vec<Material> = Vec::new();
        let mut material_of_object: Vec<(ObjectId, u32)> = Vec::new();
        let mut lights = Vec::new();
        for child in &root.children {
            let id = child.object;
            let o = desc.object(id);
            match o.class {
                PluginClass::Sensor => {
                    if sensor.is_some() {
                        self.warnings.push(Diagnostic::warning(
                            "only the first sensor is used",
                            Some(o.span),
                        ));
                    } else {
                        sensor = Some(id);
                    }
                }
                PluginClass::Integrator => integrator = Some(id),
                PluginClass::Shape if !child.is_ref => {
                    self.shape(
                        id,
                        &mut shapes,
                        &mut materials,
                        &mut material_of_object,
                        &mut lights,
                    )?;
                }
                PluginClass::Bsdf => {
                    self.material(id, &mut materials, &mut material_of_object)?;
                }
                PluginClass::Emitter => {
                    // An area emitter declared at the top level with an id is a template that
                    // shapes reference; it is instantiated per shape.
                    if o.type_name == "area" && o.id.is_some() {
                        continue;
                    }
                    self.emitter(id, &shapes, None, &mut lights)?;
                }
                PluginClass::Texture => self.texture(id)?,
                PluginClass::Medium | PluginClass::Phase | PluginClass::Volume => {
                    return Err(Diagnostic::error(
                        format!("unsupported: {} (participating media)", o.class.tag()),
                        Some(o.span),
                    ))
                }
                _ => {}
            }
        }
        if let Some(i) = integrator {
            let o = desc.object(i);
            if !INTEGRATOR_TYPES.contains(&o.type_name.as_str()) {
                return Err(unsupported(desc, i, "integrator", INTEGRATOR_TYPES));
            }
        }
        let Some(sensor) = sensor else {
            return Err(Diagnostic::error(
                "the scene has no <sensor>",
                Some(root.span),
            ));
        };
        let (camera, filter, spp) = self.sensor(sensor)?;
        if shapes.is_empty() {
            self.warnings.push(Diagnostic::warning(
                "the scene has no shapes",
                Some(root.span),
            ));
        }
        let scene = Scene::new(shapes, materials, lights, camera, filter, spp);
        Ok((scene, integrator, self.warnings))
    }

    fn finish(&mut self, props: &Props) {
        self.warnings.extend(props.unused());
    }

    fn sensor(&mut self, id: ObjectId) -> BResult<(Camera, Filter, u32)> {
        let desc = self.desc;
        let o = desc.object(id);
        if o.type_name != "perspective" {
            return Err(unsupported(desc, id, "sensor", &["perspective"]));
        }
        let p = Props::new(desc, id);
        let to_world = p.transform_or("to_world", glam::DMat4::IDENTITY)?;
        // Mitsuba's default is `focal_length` = 50mm (not a fixed fov), spanning the diagonal.
        let fov = match p.float("fov")? {
            Some(f) => f,
            None => {
                let fl = p.string("focal_length")?.unwrap_or("50mm");
                // Mitsuba: a 35 mm-equivalent focal length over the diagonal of a 36×24 mm frame.
                let mm: f64 = fl.trim_end_matches("mm").trim().parse().map_err(|_| {
                    Diagnostic::error(
                        format!("invalid focal_length '{fl}'"),
                        p.property("focal_length").map(|x| x.value_span),
                    )
                })?;
                let diag = (36.0f64 * 36.0 + 24.0 * 24.0).sqrt();
                (2.0 * (diag / (2.0 * mm)).atan()).to_degrees()
            }
        };
        let axis_name =
            if p.float("fov").ok().flatten().is_some() || p.string("fov_axis")?.is_some() {
                p.string_or("fov_axis", "x")?.to_string()
            } else {
                "diagonal".to_string()
            };
        let Some(fov_axis) = FovAxis::parse(&axis_name) else {
            return Err(Diagnostic::error(
                format!(
                    "invalid fov_axis '{axis_name}' (expected x, y, diagonal, smaller or larger)"
                ),
                p.property("fov_axis").map(|x| x.value_span),
            ));
        };
        if !(fov > 0.0 && fov < 180.0) {
            return Err(Diagnostic::error(
                format!("fov must be in (0, 180), got {fov}"),
                p.property("fov").map(|x| x.value_span),
            ));
        }
        let near_clip = p.float_or("near_clip", 1e-2)? as f32;
        let far_clip = p.float_or("far_clip", 1e4)? as f32;
        // Properties of thin-lens cameras that a pinhole ignores (Mitsuba accepts them too).
        let _ = p.float("focus_distance")?;
        let _ = p.float("principal_point_offset_x")?;
        let _ = p.float("principal_point_offset_y")?;
        let film = p.children_of_class(PluginClass::Film).first().copied();
        let sampler = p.children_of_class(PluginClass::Sampler).first().copied();
        self.finish(&p);
        let (width, height, filter) = match film {
            Some(f) => self.film(f)?,
            None => (768, 576, Filter::Gaussian { stddev: 0.5 }),
        };
        let spp = match sampler {
            Some(s) => {
                let sp = Props::new(desc, s);
                let so = desc.object(s);
                const SAMPLERS: &[&str] = &[
                    "independent",
                    "stratified",
                    "multijitter",
                    "ldsampler",
                    "orthogonal",
                    "ldsampler",
                ];
                if !SAMPLERS.contains(&so.type_name.as_str()) {
                    return Err(unsupported(desc, s, "sampler", SAMPLERS));
                }
                if so.type_name != "independent" {
                    self.warnings.push(Diagnostic::warning(
                        format!(
                            "sampler '{}' is rendered with bslc's independent sampler",
                            so.type_name
                        ),
                        Some(so.type_span),
                    ));
                }
                let n = sp.int_or("sample_count", 4)?;
                let _ = sp.int("seed")?;
                let _ = sp.bool("jitter")?;
                let _ = sp.int("dimension")?;
                self.finish(&sp);
                if n <= 0 {
                    return Err(Diagnostic::error(
                        format!("sample_count must be positive, got {n}"),
                        sp.property("sample_count").map(|x| x.value_span),
                    ));
                }
                n as u32
            }
            None => 4,
        };
        let m = to_world.as_mat4();
        Ok((
            Camera::new(m, fov as f32, fov_axis, width, height, near_clip, far_clip),
            filter,
            spp,
        ))
    }

    fn film(&mut self, id: ObjectId) -> BResult<(u32, u32, Filter)> {
        let desc = self.desc;
        let o = desc.object(id);
        if o.type_name != "hdrfilm" {
            return Err(unsupported(desc, id, "film", &["hdrfilm"]));
        }
        let p = Props::new(desc, id);
        let w = p.int_or("width", 768)?;
        let h = p.int_or("height", 576)?;
        for (name, v) in [("width", w), ("height", h)] {
            if v <= 0 || v > 1 << 16 {
                return Err(Diagnostic::error(
                    format!("film {name} must be in 1..=65536, got {v}"),
                    p.property(name).map(|x| x.value_span).or(Some(o.span)),
                ));
            }
        }
        for s in ["pixel_format", "component_format", "file_format"] {
            let _ = p.string(s)?;
        }
        for b in ["banner", "high_quality_edges", "sample_border"] {
            let _ = p.bool(b)?;
        }
        let mut filter = Filter::Gaussian { stddev: 0.5 };
        for c in p.children_of_class(PluginClass::RFilter) {
            filter = self.rfilter(c)?;
        }
        self.finish(&p);
        Ok((w as u32, h as u32, filter))
    }

    fn rfilter(&mut self, id: ObjectId) -> BResult<Filter> {
        let desc = self.desc;
        let p = Props::new(desc, id);
        let f = match desc.object(id).type_name.as_str() {
            "box" => Filter::Box,
            "tent" => Filter::Tent {
                radius: p.float_or("radius", 1.0)? as f32,
            },
            "gaussian" => Filter::Gaussian {
                stddev: p.float_or("stddev", 0.5)? as f32,
            },
            _ => {
                return Err(unsupported(
                    desc,
                    id,
                    "rfilter",
                    &["box", "tent", "gaussian"],
                ))
            }
        };
        self.finish(&p);
        Ok(f)
    }

    /// Registers a BSDF node (validating its type) and returns its material index.
    fn material(
        &mut self,
        id: ObjectId,
        materials: &mut Vec<Material>,
        map: &mut Vec<(ObjectId, u32)>,
    ) -> BResult<u32> {
        if let Some(&(_, m)) = map.iter().find(|(o, _)| *o == id) {
            return Ok(m);
        }
        let desc = self.desc;
        let o = desc.object(id);
        if !BSDF_TYPES.contains(&o.type_name.as_str()) {
            return Err(unsupported(desc, id, "bsdf", BSDF_TYPES));
        }
        let (inner, twosided) = if o.type_name == "twosided" {
            let tp = Props::new(desc, id);
            let inner = tp.children_of_class(PluginClass::Bsdf);
            self.finish(&tp);
            match inner.as_slice() {
                [one] => {
                    let io = desc.object(*one);
                    if !BSDF_TYPES.contains(&io.type_name.as_str()) || io.type_name == "twosided" {
                        return Err(unsupported(
                            desc,
                            *one,
                            "bsdf inside twosided",
                            &BSDF_TYPES[..BSDF_TYPES.len() - 1],
                        ));
                    }
                    (*one, true)
                }
                [] => {
                    return Err(Diagnostic::error(
                        "twosided needs a nested bsdf",
                        Some(o.span),
                    ))
                }
                _ => {
                    return Err(Diagnostic::error(
                        "unsupported: twosided with different front and back BSDFs",
                        Some(o.span),
                    ))
                }
            }
        } else {
            (id, false)
        };
        let model = self.material_model(inner)?;
        if twosided {
            // Mitsuba refuses transmissive BSDFs inside twosided.
            if matches!(
                model,
                MaterialModel::Dielectric { .. }
                    | MaterialModel::RoughDielectric { .. }
                    | MaterialModel::ThinDielectric { .. }
            ) {
                return Err(Diagnostic::error(
                    "twosided: BSDFs with transmission cannot be nested",
                    Some(o.span),
                ));
            }
        }
        let idx = materials.len() as u32;
        materials.push(Material {
            model,
            type_name: desc.object(inner).type_name.clone(),
            twosided,
            name: o.id.clone().unwrap_or_else(|| format!("bsdf#{}", id.0)),
        });
        map.push((id, idx));
        Ok(idx)
    }

    fn scalar(&mut self, p: &Props, name: &str, default: f64) -> BResult<Scalar> {
        Ok(match p.float_or_texture(name)? {
            None => Scalar::Value(default as f32),
            Some(FloatOrTexture::Float(v)) => Scalar::Value(v as f32),
            Some(FloatOrTexture::Texture(t)) => Scalar::Texture(self.texture_obj(t)?),
        })
    }

    /// An IOR given as a number or one of Mitsuba's names.
    fn ior(&mut self, p: &Props, name: &str, default: &str) -> BResult<f32> {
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

    fn distribution(&mut self, p: &Props) -> BResult<MicrofacetType> {
        let d = p.string_or("distribution", "beckmann")?;
        MicrofacetType::from_name(d)
            .map_err(|e| Diagnostic::error(e, p.property("distribution").map(|x| x.value_span)))
    }

    /// (alpha_u, alpha_v) from `alpha` or the anisotropic pair (Mitsuba default 0.1).
    fn alphas(&mut self, p: &Props) -> BResult<(Scalar, Scalar)> {
        if p.has("alpha_u") || p.has("alpha_v") {
            if p.has("alpha") {
                return Err(p.error("specify either alpha or alpha_u/alpha_v, not both"));
            }
            let u = self.scalar(p, "alpha_u", 0.1)?;
            let v = self.scalar(p, "alpha_v", 0.1)?;
            Ok((u, v))
        } else {
            let a = self.scalar(p, "alpha", 0.1)?;
            Ok((a.clone(), a))
        }
    }

    /// (eta, k) of a conductor: explicit values or a `material` preset (default "none").
    fn conductor_ior(&mut self, p: &Props) -> BResult<(Vec3, Vec3)> {
        let has_eta = p.has("eta") || p.has("k");
        if has_eta {
            if p.has("material") {
                return Err(p.error("specify either material or eta/k, not both"));
            }
            let eta = rgb(p.rgb_as("eta", ColorUse::Unbounded)?.unwrap_or([0.0; 3]));
            let k = rgb(p.rgb_as("k", ColorUse::Unbounded)?.unwrap_or([1.0; 3]));
            Ok((eta, k))
        } else {
            let m = p.string_or("material", "none")?;
            bslc_bsdf::conductor_preset(m)
                .map_err(|e| Diagnostic::error(e, p.property("material").map(|x| x.value_span)))
        }
    }

    fn material_model(&mut self, id: ObjectId) -> BResult<MaterialModel> {
        let desc = self.desc;
        let p = Props::new(desc, id);
        let m = match desc.object(id).type_name.as_str() {
            "diffuse" => MaterialModel::Diffuse {
                reflectance: self.color(&p, "reflectance", ColorUse::Reflectance, [0.5; 3])?,
            },
            "conductor" => {
                let (eta, k) = self.conductor_ior(&p)?;
                MaterialModel::Conductor {
                    eta,
                    k,
                    specular: self.color(
                        &p,
                        "specular_reflectance",
                        ColorUse::Reflectance,
                        [1.0; 3],
                    )?,
                }
            }
            "roughconductor" => {
                let distribution = self.distribution(&p)?;
                let (alpha_u, alpha_v) = self.alphas(&p)?;
                let (eta, k) = self.conductor_ior(&p)?;
                MaterialModel::RoughConductor {
                    distribution,
                    alpha_u,
                    alpha_v,
                    eta,
                    k,
                    specular: self.color(
                        &p,
                        "specular_reflectance",
                        ColorUse::Reflectance,
                        [1.0; 3],
                    )?,
                    sample_visible: p.bool_or("sample_visible", true)?,
                }
            }
            t @ ("dielectric" | "thindielectric") => {
                let int_ior = self.ior(&p, "int_ior", "bk7")?;
                let ext_ior = self.ior(&p, "ext_ior", "air")?;
                let specular_r =
                    self.color(&p, "specular_reflectance", ColorUse::Reflectance, [1.0; 3])?;
                let specular_t = self.color(
                    &p,
                    "specular_transmittance",
                    ColorUse::Reflectance,
                    [1.0; 3],
                )?;
                if t == "dielectric" {
                    MaterialModel::Dielectric {
                        int_ior,
                        ext_ior,
                        specular_r,
                        specular_t,
                    }
                } else {
                    MaterialModel::ThinDielectric {
                        int_ior,
                        ext_ior,
                        specular_r,
                        specular_t,
                    }
                }
            }
            "roughdielectric" => {
                let distribution = self.distribution(&p)?;
                let (alpha_u, alpha_v) = self.alphas(&p)?;
                MaterialModel::RoughDielectric {
                    distribution,
                    alpha_u,
                    alpha_v,
                    int_ior: self.ior(&p, "int_ior", "bk7")?,
                    ext_ior: self.ior(&p, "ext_ior", "air")?,
                    specular_r: self.color(
                        &p,
                        "specular_reflectance",
                        ColorUse::Reflectance,
                        [1.0; 3],
                    )?,
                    specular_t: self.color(
                        &p,
                        "specular_transmittance",
                        ColorUse::Reflectance,
                        [1.0; 3],
                    )?,
                    sample_visible: p.bool_or("sample_visible", true)?,
                }
            }
            "plastic" => MaterialModel::Plastic {
                diffuse: self.color(&p, "diffuse_reflectance", ColorUse::Reflectance, [0.5; 3])?,
                specular: self.color(
                    &p,
                    "specular_reflectance",
                    ColorUse::Reflectance,
                    [1.0; 3],
                )?,
                int_ior: self.ior(&p, "int_ior", "polypropylene")?,
                ext_ior: self.ior(&p, "ext_ior", "air")?,
                nonlinear: p.bool_or("nonlinear", false)?,
            },
            _ => {
                // roughplastic (the caller checked the type list)
                let distribution = self.distribution(&p)?;
                let alpha = match self.scalar(&p, "alpha", 0.1)? {
                    Scalar::Value(v) => v,
                    Scalar::Texture(_) => return Err(p.error(
                        "unsupported: textured alpha on roughplastic (Mitsuba's is constant too)",
                    )),
                };
                let int_ior = self.ior(&p, "int_ior", "polypropylene")?;
                let ext_ior = self.ior(&p, "ext_ior", "air")?;
                MaterialModel::RoughPlastic {
                    lut: Box::new(RoughPlasticLut::new(distribution, alpha, int_ior, ext_ior)),
                    diffuse: self.color(
                        &p,
                        "diffuse_reflectance",
                        ColorUse::Reflectance,
                        [0.5; 3],
                    )?,
                    specular: self.color(
                        &p,
                        "specular_reflectance",
                        ColorUse::Reflectance,
                        [1.0; 3],
                    )?,
                    nonlinear: p.bool_or("nonlinear", false)?,
                    sample_visible: p.bool_or("sample_visible", true)?,
                }
            }
        };
        self.finish(&p);
        Ok(m)
    }

    fn texture(&mut self, id: ObjectId) -> BResult<()> {
        let desc = self.desc;
        let o = desc.object(id);
        if !TEXTURE_TYPES.contains(&o.type_name.as_str()) {
            return Err(unsupported(desc, id, "texture", TEXTURE_TYPES));
        }
        Ok(())
    }

    /// Builds a texture node (cached, so shared references share the bitmap).
    fn texture_obj(&mut self, id: ObjectId) -> BResult<Texture> {
        if let Some((_, t)) = self.textures.iter().find(|(o, _)| *o == id) {
            return Ok(t.clone());
        }
        self.texture(id)?;
        let desc = self.desc;
        let o = desc.object(id);
        let p = Props::new(desc, id);
        let to_uv = UvTransform::from_mat4(&p.transform_or("to_uv", glam::DMat4::IDENTITY)?);
        let t = match o.type_name.as_str() {
            "checkerboard" => {
                let c0 = p.rgb_or("color0", [0.4; 3])?;
                let c1 = p.rgb_or("color1", [0.2; 3])?;
                Texture::Checkerboard {
                    color0: rgb(c0),
                    color1: rgb(c1),
                    to_uv,
                }
            }
            _ => {
                let file = p.string_required("filename")?;
                let span = p.property("filename").map(|x| x.value_span);
                let Some(path) = desc.resolve_path(o.span, file) else {
                    return Err(Diagnostic::error(
                        format!("texture file not found: '{file}'"),
                        span,
                    ));
                };
                let raw = p.bool_or("raw", false)?;
                let bilinear = match p.string_or("filter_type", "bilinear")? {
                    "bilinear" => true,
                    "nearest" => false,
                    other => {
                        return Err(Diagnostic::error(
                            format!("invalid filter_type '{other}' (expected bilinear or nearest)"),
                            p.property("filter_type").map(|x| x.value_span),
                        ))
                    }
                };
                let wrap = match p.string_or("wrap_mode", "repeat")? {
                    "repeat" => WrapMode::Repeat,
                    "mirror" => WrapMode::Mirror,
                    "clamp" => WrapMode::Clamp,
                    other => {
                        return Err(Diagnostic::error(
                            format!(
                                "invalid wrap_mode '{other}' (expected repeat, mirror or clamp)"
                            ),
                            p.property("wrap_mode").map(|x| x.value_span),
                        ))
                    }
                };
                let _ = p.string("format")?;
                let bitmap = load_bitmap(&path, raw).map_err(|e| Diagnostic::error(e, span))?;
                Texture::Bitmap {
                    bitmap: Arc::new(bitmap),
                    bilinear,
                    wrap,
                    to_uv,
                }
            }
        };
        self.finish(&p);
        self.textures.push((id, t.clone()));
        Ok(t)
    }

    /// A colour property that may be a value or a texture.
    fn color(
        &mut self,
        p: &Props,
        name: &str,
        usage: ColorUse,
        default: [f64; 3],
    ) -> BResult<Texture> {
        Ok(match p.rgb_or_texture_as(name, usage)? {
            None => Texture::Constant(rgb(default)),
            Some(RgbOrTexture::Rgb(c)) => Texture::Constant(rgb(c)),
            Some(RgbOrTexture::Texture(t)) => self.texture_obj(t)?,
        })
    }

    /// Builds an emitter. Area emitters are built by [`Builder::shape`] once their shape exists.
    fn emitter(
        &mut self,
        id: ObjectId,
        shapes: &[Shape],
        shape: Option<u32>,
        lights: &mut Vec<Light>,
    ) -> BResult<()> {
        let desc = self.desc;
        let o = desc.object(id);
        if !EMITTER_TYPES.contains(&o.type_name.as_str()) {
            return Err(unsupported(desc, id, "emitter", EMITTER_TYPES));
        }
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
        let to_world = p.transform_or("to_world", glam::DMat4::IDENTITY)?;
        let kind = match o.type_name.as_str() {
            "area" => {
                let radiance = self.color(&p, "radiance", ColorUse::Emission, [1.0; 3])?;
                self.finish(&p);
                let Some(s) = shape else {
                    unreachable!("checked above")
                };
                let l = Light::area(shapes, s, radiance);
                lights.push(l);
                return Ok(());
            }
            "point" => {
                let pos = match p.point("position")? {
                    Some(x) => x,
                    None => to_world.transform_point3(glam::DVec3::ZERO),
                };
                LightKind::Point {
                    position: pos.as_vec3(),
                    intensity: rgb(p
                        .rgb_as("intensity", ColorUse::Emission)?
                        .unwrap_or([1.0; 3])),
                }
            }
            "spot" => {
                if p.has("texture") {
                    return Err(p.error("unsupported: textured spot lights ('texture' parameter)"));
                }
                let cutoff = p.float_or("cutoff_angle", 20.0)?;
                let beam = p.float_or("beam_width", cutoff * 0.75)?;
                if !(cutoff > 0.0 && cutoff <= 90.0 && beam > 0.0 && beam <= cutoff) {
                    return Err(Diagnostic::error(
                        "spot: need 0 < beam_width <= cutoff_angle <= 90",
                        Some(o.span),
                    ));
                }
                let pos = to_world.transform_point3(glam::DVec3::ZERO).as_vec3();
                let axis = to_world
                    .transform_vector3(glam::DVec3::Z)
                    .normalize()
                    .as_vec3();
                let (c, b) = (cutoff.to_radians() as f32, beam.to_radians() as f32);
                LightKind::Spot {
                    position: pos,
                    frame: Frame::from_normal(axis),
                    intensity: rgb(p
                        .rgb_as("intensity", ColorUse::Emission)?
                        .unwrap_or([1.0; 3])),
                    cutoff: c,
                    beam: b,
                    cos_cutoff: c.cos(),
                    cos_beam: b.cos(),
                }
            }
            "directional" => {
                let d = match p.vector("direction")? {
                    Some(d) => d,
                    None => to_world.transform_vector3(glam::DVec3::Z),
                };
                if !(d.length() > 0.0) {
                    return Err(Diagnostic::error(
                        "directional: direction must be non-zero",
                        Some(o.span),
                    ));
                }
                LightKind::Directional {
                    dir: d.normalize().as_vec3(),
                    irradiance: rgb(p
                        .rgb_as("irradiance", ColorUse::Emission)?
                        .unwrap_or([1.0; 3])),
                }
            }
            "constant" => LightKind::Constant {
                radiance: rgb(p
                    .rgb_as("radiance", ColorUse::Emission)?
                    .unwrap_or([1.0; 3])),
            },
            _ => {
                // envmap
                let file = p.string_required("filename")?;
                let span = p.property("filename").map(|x| x.value_span);
                let Some(path) = desc.resolve_path(o.span, file) else {
                    return Err(Diagnostic::error(
                        format!("environment map not found: '{file}'"),
                        span,
                    ));
                };
                let bitmap = load_bitmap(&path, false).map_err(|e| Diagnostic::error(e, span))?;
                let (w, h) = (bitmap.width, bitmap.height);
                let tex = Texture::Bitmap {
                    bitmap: Arc::new(bitmap),
                    bilinear: true,
                    wrap: WrapMode::Repeat,
                    to_uv: UvTransform::IDENTITY,
                };
                let scale = p.float_or("scale", 1.0)? as f32;
                let m = glam::Mat3::from_mat4(to_world.as_mat4());
                let to_world3 = orthonormalize(m);
                let map = EnvMap::new(tex, w, h);
                LightKind::Envmap {
                    map: Arc::new(map),
                    to_world: to_world3,
                    to_local: to_world3.transpose(),
                    scale,
                }
            }
        };
        self.finish(&p);
        lights.push(Light {
            kind,
            type_name: o.type_name.clone(),
            shape: None,
        });
        Ok(())
    }

    fn shape(
        &mut self,
        id: ObjectId,
        shapes: &mut Vec<Shape>,
        materials: &mut Vec<Material>,
        map: &mut Vec<(ObjectId, u32)>,
        lights: &mut Vec<Light>,
    ) -> BResult<()> {
        let desc = self.desc;
        let o = desc.object(id);
        let kind = o.type_name.as_str();
        if !SHAPE_TYPES.contains(&kind) {
            return Err(unsupported(desc, id, "shape", SHAPE_TYPES));
        }
        let p = Props::new(desc, id);
        let to_world = p.transform_or("to_world", glam::DMat4::IDENTITY)?;
        let flip_normals = p.bool_or("flip_normals", false)?;
        let geometry = match kind {
            "sphere" => {
                let c = p.point_or("center", glam::DVec3::ZERO)?;
                let r = p.float_or("radius", 1.0)?;
                let center = to_world.transform_point3(c);
                // The radius scales with the transform, which must be a similarity.
                let sx = to_world.transform_vector3(glam::DVec3::X).length();
                let sy = to_world.transform_vector3(glam::DVec3::Y).length();
                let sz = to_world.transform_vector3(glam::DVec3::Z).length();
                if (sx - sy).abs() > 1e-6 * sx || (sx - sz).abs() > 1e-6 * sx {
                    return Err(Diagnostic::error(
                        "unsupported: sphere with a non-uniformly scaled to_world",
                        p.property("to_world").map(|x| x.value_span),
                    ));
                }
                let radius = r * sx;
                if !(radius > 0.0 && radius.is_finite() && center.is_finite()) {
                    return Err(Diagnostic::error(
                        format!("sphere radius must be positive and finite, got {radius}"),
                        p.property("radius").map(|x| x.value_span).or(Some(o.span)),
                    ));
                }
                ShapeGeometry::Sphere {
                    center: center.as_vec3(),
                    radius: radius as f32,
                }
            }
            _ => {
                let mesh = self.load_mesh(&p, id)?;
                let face_normals = p.bool_or("face_normals", false)?;
                ShapeGeometry::Mesh(transform_mesh(mesh, &to_world, face_normals))
            }
        };
        // BSDF: nested or referenced; Mitsuba's default is a diffuse BSDF with reflectance 0.5.
        let mut material = None;
        let mut emitter_obj = None;
        for c in p.children_of_class(PluginClass::Bsdf) {
            material = Some(self.material(c, materials, map)?);
        }
        if let Some(&e) = p.children_of_class(PluginClass::Emitter).first() {
            emitter_obj = Some(e);
        }
        self.finish(&p);
        let material = match material {
            Some(m) => m,
            None => {
                materials.push(Material::default_diffuse());
                materials.len() as u32 - 1
            }
        };
        let shape_index = shapes.len() as u32;
        shapes.push(Shape {
            geometry,
            material,
            emitter: None,
            flip_normals,
            first_prim: 0,
            name: o.id.clone().unwrap_or_else(|| format!("{kind}#{}", id.0)),
        });
        if let Some(e) = emitter_obj {
            self.emitter(e, shapes, Some(shape_index), lights)?;
            shapes[shape_index as usize].emitter = Some(lights.len() as u32 - 1);
        }
        Ok(())
    }

    fn load_mesh(&mut self, p: &Props, id: ObjectId) -> BResult<bslc_meshio::Mesh> {
        let desc = self.desc;
        let o = desc.object(id);
        let kind = o.type_name.as_str();
        let mesh = match kind {
            "rectangle" => bslc_meshio::shapes::rectangle(),
            "cube" => bslc_meshio::shapes::cube(),
            "disk" => bslc_meshio::shapes::disk(64),
            _ => {
                let file = p.string_required("filename")?;
                let span = p.property("filename").map(|x| x.value_span);
                let Some(path) = desc.resolve_path(o.span, file) else {
                    return Err(Diagnostic::error(
                        format!("mesh file not found: '{file}'"),
                        span,
                    ));
                };
                let r = match kind {
                    "obj" => bslc_meshio::load_obj(&path, p.bool_or("flip_tex_coords", true)?),
                    "ply" => bslc_meshio::load_ply(&path),
                    _ => {
                        let index = p.int_or("shape_index", 0)?;
                        if index < 0 {
                            return Err(Diagnostic::error(
                                "shape_index must be non-negative",
                                p.property("shape_index").map(|x| x.value_span),
                            ));
                        }
                        bslc_meshio::load_serialized(&path, index as u32)
                    }
                };
                r.map_err(|e| Diagnostic::error(format!("cannot load mesh: {e}"), span))?
            }
        };
        Ok(mesh)
    }
}

/// Applies `to_world` to a mesh (normals by the inverse transpose) and drops vertex normals when
/// `face_normals` is requested.
fn transform_mesh(
    mut m: bslc_meshio::Mesh,
    to_world: &glam::DMat4,
    face_normals: bool,
) -> MeshShape {
    // Mitsuba computes smooth vertex normals for meshes that have none, unless face_normals.
    if m.normals.is_none() && !face_normals {
        m.compute_vertex_normals();
    }
    let positions = m
        .positions
        .iter()
        .map(|&v| to_world.transform_point3(v.as_dvec3()).as_vec3())
        .collect();
    let normal_matrix = to_world.inverse().transpose();
    let normals = if face_normals {
        None
    } else {
        m.normals.map(|ns| {
            ns.iter()
                .map(|&n| {
                    normal_matrix
                        .transform_vector3(n.as_dvec3())
                        .normalize_or_zero()
                        .as_vec3()
                })
                .collect::<Vec<Vec3>>()
        })
    };
    let uvs: Option<Vec<Vec2>> = m.uvs;
    MeshShape {
        positions,
        normals,
        uvs,
        triangles: m.triangles,
    }
}

fn rgb(c: [f64; 3]) -> Vec3 {
    Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// Gram–Schmidt on the columns of a 3×3 matrix (envmap rotations may carry scale).
fn orthonormalize(m: glam::Mat3) -> glam::Mat3 {
    let x = m.x_axis.normalize_or_zero();
    let y = (m.y_axis - x * x.dot(m.y_axis)).normalize_or_zero();
    let z = if x.cross(y).dot(m.z_axis) >= 0.0 {
        x.cross(y)
    } else {
        -x.cross(y)
    };
    glam::Mat3::from_cols(x, y, z)
}

/// Loads an image file as linear RGB texels (`raw`: no sRGB decoding of 8-bit images).
fn load_bitmap(path: &Path, raw: bool) -> Result<Bitmap, String> {
    let decode = if raw {
        bslc_imageio::Decode::Raw
    } else {
        bslc_imageio::Decode::Linear
    };
    let img = bslc_imageio::read_image_with(path, decode)
        .map_err(|e| format!("cannot load image: {e}"))?;
    let data = img
        .to_rgb_interleaved()
        .ok_or_else(|| format!("cannot load image '{}': no colour channels", path.display()))?;
    if img.width == 0 || img.height == 0 {
        return Err(format!("image '{}' is empty", path.display()));
    }
    let texels = data
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    Ok(Bitmap {
        width: img.width,
        height: img.height,
        texels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn build(xml: &str) -> Result<LoadedScene, BuildError> {
        let path = Path::new("/virtual/scene.xml");
        let (desc, diags) = bslc_scene::load_str(xml, path, &[])
            .map_err(|e| BuildError::from_diagnostics(&e.diagnostics, e.render()))?;
        build_desc(desc, diags, &BuildOptions::default())
    }

    #[test]
    fn unsupported_features_are_told_apart_from_malformed_scenes() {
        let head = r#"<scene version="3.0.0"><sensor type="perspective"/>"#;
        let e = build(&format!("{head}<shape type=\"teapot\"/></scene>")).err();
        let e = e.expect("teapot must fail");
        assert!(e.unsupported, "{}", e.message);
        assert!(e.message.contains("scene.xml:1:"), "{}", e.message);
        let e = build(&format!(
            "{head}<shape type=\"sphere\"><float name=\"radius\" value=\"x\"/></shape></scene>"
        ))
        .err();
        let e = e.expect("ill-typed radius must fail");
        assert!(!e.unsupported, "{}", e.message);
        let e = build("<scene version=\"3.0.0\"><shape type=\"sphere\">").err();
        assert!(!e.expect("malformed XML must fail").unsupported);
    }
}
