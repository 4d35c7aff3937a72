//! What every plugin's `from_props` shares: the build context ([`BuildCtx`]: the scene
//! description, the warnings collected so far and the texture cache) and the [`Registry`] type
//! that maps XML `type=` names to constructors.
//!
//! Each plugin class has one registry next to its plugins (`light::EMITTERS`,
//! `material::BSDFS`, `texture::TEXTURES`, `shape::SHAPES`, `sensor::SENSORS`, …). The registry
//! is the only list of names: lookups of an unknown name fail with "unsupported: CLASS 'NAME'
//! (supported: …)" printed from the same entries, so the message cannot drift from the code.

use crate::texture::Texture;
use bslc_math::Vec3;
use bslc_scene::{ColorUse, Diagnostic, ObjectId, Props, RgbOrTexture, SceneDesc};

/// Result of reading a plugin: a diagnostic with a span on failure.
pub(crate) type BResult<T> = Result<T, Diagnostic>;

/// Constructors of one plugin class by XML `type=` name, in the order error messages list them.
pub struct Registry<C: 'static> {
    class: &'static str,
    entries: &'static [(&'static str, C)],
}

impl<C: Copy> Registry<C> {
    pub(crate) const fn new(class: &'static str, entries: &'static [(&'static str, C)]) -> Self {
        Registry { class, entries }
    }

    /// The plugin class, as error messages name it (`emitter`, `bsdf`, …).
    pub fn class(&self) -> &'static str {
        self.class
    }

    /// The supported names, in registry order.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.entries.iter().map(|(n, _)| *n)
    }

    /// Whether `name` is registered.
    pub fn contains(&self, name: &str) -> bool {
        self.find(name).is_some()
    }

    /// The constructor registered as `name`.
    pub fn find(&self, name: &str) -> Option<C> {
        self.entries
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, c)| *c)
    }

    /// The constructor for object `id`, or "unsupported: CLASS 'NAME' (supported: …)" at its
    /// `type=` attribute.
    pub(crate) fn get(&self, desc: &SceneDesc, id: ObjectId) -> BResult<C> {
        let o = desc.object(id);
        self.find(&o.type_name)
            .ok_or_else(|| self.unsupported(desc, id, self.class))
    }

    /// The "unsupported" error for object `id`, naming the plugin as `what`.
    pub(crate) fn unsupported(&self, desc: &SceneDesc, id: ObjectId, what: &str) -> Diagnostic {
        self.unsupported_without(desc, id, what, "")
    }

    /// [`Self::unsupported`] with the entry `except` left out of the list (for a context in
    /// which that plugin is not allowed).
    pub(crate) fn unsupported_without(
        &self,
        desc: &SceneDesc,
        id: ObjectId,
        what: &str,
        except: &str,
    ) -> Diagnostic {
        let o = desc.object(id);
        let names: Vec<&str> = self.names().filter(|n| *n != except).collect();
        Diagnostic::error(
            format!(
                "unsupported: {what} '{}' (supported: {})",
                o.type_name,
                names.join(", ")
            ),
            Some(o.type_span),
        )
    }
}

/// The state shared by the plugins while a scene is built.
pub(crate) struct BuildCtx<'a> {
    pub desc: &'a SceneDesc,
    /// Warnings so far (unused properties, ignored settings).
    pub warnings: Vec<Diagnostic>,
    /// Textures built so far, so that references share one bitmap.
    textures: Vec<(ObjectId, Texture)>,
}

impl<'a> BuildCtx<'a> {
    pub fn new(desc: &'a SceneDesc) -> Self {
        BuildCtx {
            desc,
            warnings: Vec::new(),
            textures: Vec::new(),
        }
    }

    /// Ends reading a plugin: its properties that nothing read become warnings.
    pub fn finish(&mut self, props: &Props) {
        self.warnings.extend(props.unused());
    }

    /// The texture object `id` (built once; later references share it).
    pub fn texture(&mut self, id: ObjectId) -> BResult<Texture> {
        if let Some((_, t)) = self.textures.iter().find(|(o, _)| *o == id) {
            return Ok(t.clone());
        }
        let t = crate::texture::build_texture(self, id)?;
        self.textures.push((id, t.clone()));
        Ok(t)
    }

    /// A colour property that may be a value or a texture.
    pub fn color(
        &mut self,
        p: &Props,
        name: &str,
        usage: ColorUse,
        default: [f64; 3],
    ) -> BResult<Texture> {
        Ok(match p.rgb_or_texture_as(name, usage)? {
            None => Texture::Constant(rgb(default)),
            Some(RgbOrTexture::Rgb(c)) => Texture::Constant(rgb(c)),
            Some(RgbOrTexture::Texture(t)) => self.texture(t)?,
        })
    }
}

/// An XML colour as the renderer's f32 RGB.
pub(crate) fn rgb(c: [f64; 3]) -> Vec3 {
    Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// The required `filename` property of `p`, resolved against the scene's search path, with the
/// span of its value (for errors about the file's contents). `what` names the file in the
/// "not found" error ("mesh file", "texture file", "environment map").
pub(crate) fn required_file(
    p: &Props,
    what: &str,
) -> BResult<(std::path::PathBuf, Option<bslc_scene::Span>)> {
    let file = p.string_required("filename")?;
    let span = p.property("filename").map(|x| x.value_span);
    match p.scene().resolve_path(p.object().span, file) {
        Some(path) => Ok((path, span)),
        None => Err(Diagnostic::error(
            format!("{what} not found: '{file}'"),
            span,
        )),
    }
}
