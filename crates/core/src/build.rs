//! Turns a Mitsuba scene description (`bslc-scene` IR) into a renderable [`Scene`].
//!
//! This module only orchestrates: it walks the description, hands every plugin object to the
//! registry of its class (`shape::SHAPES`, `material::BSDFS`, `light::EMITTERS`,
//! `texture::TEXTURES`, `sensor::SENSORS`, `integrator::INTEGRATORS`), whose plugins read and
//! validate their own properties, and assembles the results. All diagnostics point at the file,
//! line and column of the offending element: unknown plugin types (naming the supported ones,
//! from the registry), missing or ill-typed properties, unreadable or invalid meshes, and invalid
//! settings such as a zero resolution. Properties that are never read are reported as warnings
//! (errors with `strict`), as Mitsuba does.

use crate::light::{build_emitter, Light, LightKind};
use crate::material::{build_material, Material};
use crate::plugin::{BResult, BuildCtx};
use crate::scene::{Scene, Shape};
use crate::sensor::{SensorParts, SENSORS};
use crate::shape::SHAPES;
use crate::texture::TEXTURES;
use bslc_scene::{Diagnostic, ObjectId, PluginClass, Props, SceneDesc};
use std::path::Path;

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
        ctx: BuildCtx::new(&desc),
        materials: Vec::new(),
        material_of_object: Vec::new(),
        shapes: Vec::new(),
        lights: Vec::new(),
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

/// The scene under construction.
struct Builder<'a> {
    ctx: BuildCtx<'a>,
    materials: Vec<Material>,
    /// Material index of each BSDF object built so far (references share one material).
    material_of_object: Vec<(ObjectId, u32)>,
    shapes: Vec<Shape>,
    lights: Vec<Light>,
}

impl<'a> Builder<'a> {
    fn build(mut self) -> BResult<(Scene, Option<ObjectId>, Vec<Diagnostic>)> {
        let desc = self.ctx.desc;
        let root = desc.object(desc.root);
        let mut sensor = None;
        let mut integrator = None;
        for child in &root.children {
            let id = child.object;
            let o = desc.object(id);
            match o.class {
                PluginClass::Sensor => {
                    if sensor.is_some() {
                        self.ctx.warnings.push(Diagnostic::warning(
                            "only the first sensor is used",
                            Some(o.span),
                        ));
                    } else {
                        sensor = Some(id);
                    }
                }
                PluginClass::Integrator => integrator = Some(id),
                PluginClass::Shape if !child.is_ref => self.shape(id)?,
                PluginClass::Bsdf => {
                    self.material(id)?;
                }
                PluginClass::Emitter => {
                    // An area emitter declared at the top level with an id is a template that
                    // shapes reference; it is instantiated per shape.
                    if o.type_name == "area" && o.id.is_some() {
                        continue;
                    }
                    let light = build_emitter(&mut self.ctx, id, &self.shapes, None)?;
                    // Escaping rays see one environment (Scene::environment); a second one
                    // would still be sampled by NEE and light paths but never hit, a silently
                    // biased image. Mitsuba 3 refuses such a scene too.
                    if light.is_environment() && self.lights.iter().any(|l| l.is_environment()) {
                        return Err(Diagnostic::error(
                            format!(
                                "only one environment emitter (envmap, constant) can be specified \
                                 per scene; this {} emitter is a second one",
                                o.type_name
                            ),
                            Some(o.span),
                        ));
                    }
                    self.lights.push(light);
                }
                // Top-level textures are built where they are referenced; check the type here.
                PluginClass::Texture => {
                    TEXTURES.get(desc, id)?;
                }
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
            crate::integrator::factory::INTEGRATORS.get(desc, i)?;
        }
        let Some(sensor) = sensor else {
            return Err(Diagnostic::error(
                "the scene has no <sensor>",
                Some(root.span),
            ));
        };
        let ctor = SENSORS.get(desc, sensor)?;
        let SensorParts {
            camera,
            filter,
            spp,
        } = ctor(&mut self.ctx, &Props::new(desc, sensor))?;
        if self.shapes.is_empty() {
            self.ctx.warnings.push(Diagnostic::warning(
                "the scene has no shapes",
                Some(root.span),
            ));
        }
        let scene = Scene::new(
            self.shapes,
            self.materials,
            self.lights,
            camera,
            filter,
            spp,
        );
        Ok((scene, integrator, self.ctx.warnings))
    }

    /// The material index of BSDF object `id`, building it on first use.
    fn material(&mut self, id: ObjectId) -> BResult<u32> {
        if let Some(&(_, m)) = self.material_of_object.iter().find(|(o, _)| *o == id) {
            return Ok(m);
        }
        let m = build_material(&mut self.ctx, id)?;
        let idx = self.materials.len() as u32;
        self.materials.push(m);
        self.material_of_object.push((id, idx));
        Ok(idx)
    }

    /// Builds shape `id` with its material and, if it has one, its area emitter.
    fn shape(&mut self, id: ObjectId) -> BResult<()> {
        let desc = self.ctx.desc;
        let o = desc.object(id);
        let ctor = SHAPES.get(desc, id)?;
        let p = Props::new(desc, id);
        let to_world = p.transform_or("to_world", glam::DMat4::IDENTITY)?;
        let flip_normals = p.bool_or("flip_normals", false)?;
        let geometry = ctor(&mut self.ctx, &p, &to_world)?;
        // BSDF: nested or referenced; Mitsuba's default is a diffuse BSDF with reflectance 0.5.
        let mut material = None;
        for c in p.children_of_class(PluginClass::Bsdf) {
            material = Some(self.material(c)?);
        }
        let emitter = p.children_of_class(PluginClass::Emitter).first().copied();
        self.ctx.finish(&p);
        let material = match material {
            Some(m) => m,
            None => {
                self.materials.push(Material::default_diffuse());
                self.materials.len() as u32 - 1
            }
        };
        let shape_index = self.shapes.len() as u32;
        self.shapes.push(Shape {
            geometry,
            material,
            emitter: None,
            flip_normals,
            first_prim: 0,
            uv_used: self.materials[material as usize].uses_uv(),
            name: o
                .id
                .clone()
                .unwrap_or_else(|| format!("{}#{}", o.type_name, id.0)),
        });
        if let Some(e) = emitter {
            let light = build_emitter(&mut self.ctx, e, &self.shapes, Some(shape_index))?;
            let radiance_textured = match &light.kind {
                LightKind::Area(a) => a.radiance.as_constant().is_none(),
                _ => true,
            };
            self.lights.push(light);
            let shape = &mut self.shapes[shape_index as usize];
            shape.emitter = Some(self.lights.len() as u32 - 1);
            shape.uv_used |= radiance_textured;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_math::{Vec2, Vec3};

    fn build(xml: &str) -> Result<LoadedScene, BuildError> {
        let path = Path::new("/virtual/scene.xml");
        let (desc, diags) = bslc_scene::load_str(xml, path, &[])
            .map_err(|e| BuildError::from_diagnostics(&e.diagnostics, e.render()))?;
        build_desc(desc, diags, &BuildOptions::default())
    }

    #[test]
    fn sphere_uv_is_computed_exactly_where_something_reads_it() {
        // Shape::uv_used: textured material or emitter -> true; constant ones -> false (the
        // sphere hit then skips its atan2/acos and leaves uv = 0, which nothing reads).
        let sphere = |x: f32, inner: &str| {
            format!(
                r#"<shape type="sphere"><point name="center" x="{x}" y="0" z="0"/>{inner}</shape>"#
            )
        };
        let xml = format!(
            r#"<scene version="3.0.0"><sensor type="perspective"/>{}{}{}{}{}</scene>"#,
            sphere(0.0, r#"<bsdf type="diffuse"/>"#),
            sphere(
                3.0,
                r#"<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf>"#
            ),
            sphere(
                6.0,
                r#"<emitter type="area"><texture type="checkerboard" name="radiance"/></emitter>"#
            ),
            sphere(
                9.0,
                r#"<bsdf type="roughconductor"><texture type="checkerboard" name="alpha"/></bsdf>"#
            ),
            sphere(
                12.0,
                r#"<emitter type="area"><rgb name="radiance" value="1"/></emitter>"#
            ),
        );
        let scene = match build(&xml) {
            Ok(l) => l.scene,
            Err(e) => panic!("{}", e.message),
        };
        let used: Vec<bool> = scene.shapes.iter().map(|s| s.uv_used).collect();
        assert_eq!(used, [false, true, true, true, false]);
        // Hits from -z at offset (0.5, 0.5) from the centre: n = (0.5, 0.5, -1/sqrt 2), so
        // Mitsuba's uv is (phi / 2pi, theta / pi) = (1/8, 3/4) where it is read, (0, 0) elsewhere.
        let hit = |cx: f32| {
            let o = Vec3::new(cx + 0.5, 0.5, -5.0);
            let its = scene
                .intersect(&bslc_accel::Ray::new(o, Vec3::Z, f32::INFINITY))
                .expect("hit");
            (its.shape, its.uv)
        };
        let (s, uv) = hit(3.0);
        assert_eq!(s, 1);
        assert!(
            (uv.x - 0.125).abs() < 1e-5 && (uv.y - 0.75).abs() < 1e-5,
            "{uv}"
        );
        let (s, uv) = hit(0.0);
        assert_eq!((s, uv), (0, Vec2::ZERO));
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
