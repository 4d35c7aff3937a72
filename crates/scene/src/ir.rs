//! The scene description produced by the parser: a flat arena of plugin objects with typed
//! properties and source spans. No plugin semantics live here; the core crate interprets objects by
//! querying them through [`crate::Props`].

use crate::source::{FileId, SourceMap, Span};
use crate::spectrum::Spectrum;
use glam::{DMat4, DVec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The kind of a plugin object, i.e. its XML tag.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PluginClass {
    Scene,
    Shape,
    Bsdf,
    Emitter,
    Sensor,
    Film,
    RFilter,
    Sampler,
    Integrator,
    Texture,
    Medium,
    Phase,
    Volume,
    /// A `<spectrum type="...">` plugin object (Mitsuba treats these as textures).
    Spectrum,
}

impl PluginClass {
    pub const ALL: [PluginClass; 14] = [
        PluginClass::Scene,
        PluginClass::Shape,
        PluginClass::Bsdf,
        PluginClass::Emitter,
        PluginClass::Sensor,
        PluginClass::Film,
        PluginClass::RFilter,
        PluginClass::Sampler,
        PluginClass::Integrator,
        PluginClass::Texture,
        PluginClass::Medium,
        PluginClass::Phase,
        PluginClass::Volume,
        PluginClass::Spectrum,
    ];

    /// The XML tag of this class.
    pub fn tag(self) -> &'static str {
        match self {
            PluginClass::Scene => "scene",
            PluginClass::Shape => "shape",
            PluginClass::Bsdf => "bsdf",
            PluginClass::Emitter => "emitter",
            PluginClass::Sensor => "sensor",
            PluginClass::Film => "film",
            PluginClass::RFilter => "rfilter",
            PluginClass::Sampler => "sampler",
            PluginClass::Integrator => "integrator",
            PluginClass::Texture => "texture",
            PluginClass::Medium => "medium",
            PluginClass::Phase => "phase",
            PluginClass::Volume => "volume",
            PluginClass::Spectrum => "spectrum",
        }
    }

    /// The class of an object tag (`<spectrum>` is only an object with a `type`, decided by the caller).
    pub fn from_tag(tag: &str) -> Option<PluginClass> {
        PluginClass::ALL
            .into_iter()
            .find(|c| *c != PluginClass::Spectrum && c.tag() == tag)
    }
}

/// Index of an object in [`SceneDesc::objects`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectId(pub u32);

/// A child edge: an object nested in (or referenced from) its parent.
#[derive(Clone, Debug, PartialEq)]
pub struct Child {
    pub object: ObjectId,
    /// Parameter name (`name=` on the nested element, the `<ref>` or the `<include>`).
    pub name: Option<String>,
    /// The nested element, `<ref>` or `<include>` that created the edge.
    pub span: Span,
    /// True when the edge comes from `<ref id=...>` (the object is shared).
    pub is_ref: bool,
}

/// One plugin object (`<bsdf type="diffuse">` …).
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    pub class: PluginClass,
    /// Plugin type (`type=` attribute, after `$` substitution); `"scene"` for the scene root.
    pub type_name: String,
    /// Span of the `type` attribute value (for the root scene: of the tag name).
    pub type_span: Span,
    pub id: Option<String>,
    /// `name=` of the element itself, when it was nested as a named parameter.
    pub name: Option<String>,
    pub props: Vec<Property>,
    /// Nested and referenced objects, in document order.
    pub children: Vec<Child>,
    /// Span of the start tag (`<bsdf type="diffuse" id="x">`).
    pub span: Span,
}

impl Object {
    pub fn prop(&self, name: &str) -> Option<&Property> {
        self.props.iter().find(|p| p.name == name)
    }

    pub fn child_ids(&self) -> impl Iterator<Item = ObjectId> + '_ {
        self.children.iter().map(|c| c.object)
    }
}

/// One property element (`<float name="alpha" value="0.1"/>`).
#[derive(Clone, Debug, PartialEq)]
pub struct Property {
    pub name: String,
    pub value: Value,
    /// The whole property element.
    pub span: Span,
    /// The value-carrying attribute (`value`, or the first of `x`/`y`/`z`, or the element for
    /// `<transform>`).
    pub value_span: Span,
}

/// A typed property value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Integer(i64),
    Float(f64),
    Boolean(bool),
    String(String),
    Rgb([f64; 3]),
    /// Kept unconverted: the RGB value depends on how the plugin uses it (see
    /// [`crate::ColorUse`]); [`crate::Props::rgb`] converts it.
    Spectrum(Spectrum),
    Point(DVec3),
    Vector(DVec3),
    Transform(DMat4),
}

impl Value {
    /// The XML tag name of the value's type, used in "expected X, found Y" messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Integer(_) => "integer",
            Value::Float(_) => "float",
            Value::Boolean(_) => "boolean",
            Value::String(_) => "string",
            Value::Rgb(_) => "rgb",
            Value::Spectrum(_) => "spectrum",
            Value::Point(_) => "point",
            Value::Vector(_) => "vector",
            Value::Transform(_) => "transform",
        }
    }
}

/// The file search path of one source file.
#[derive(Clone, Debug, Default)]
pub(crate) struct FileSearch {
    /// In priority order: `<path>` entries (latest first), the file's directory, then the search
    /// path inherited from the including file.
    pub dirs: Vec<PathBuf>,
}

/// A parsed scene: an arena of objects rooted at `root`, plus the sources for diagnostics.
#[derive(Clone, Debug)]
pub struct SceneDesc {
    pub objects: Vec<Object>,
    pub root: ObjectId,
    pub sources: SourceMap,
    pub(crate) search: Vec<FileSearch>,
    /// `id` attributes and `<alias>` names.
    pub(crate) ids: HashMap<String, ObjectId>,
}

impl SceneDesc {
    pub fn object(&self, id: ObjectId) -> &Object {
        &self.objects[id.0 as usize]
    }

    /// Looks an object up by its `id` attribute or an `<alias>` of it.
    pub fn find_id(&self, id: &str) -> Option<ObjectId> {
        self.ids.get(id).copied()
    }

    /// The directories searched for relative paths mentioned in `file`, in priority order.
    pub fn search_path(&self, file: FileId) -> Vec<PathBuf> {
        let root_file = self.object(self.root).span.file;
        let mut out: Vec<PathBuf> = Vec::new();
        // Mitsuba 3 resolves plugin file names with the main file's resolver (its directory plus the
        // `<path>` entries of the main file) even for objects defined in included files, so that
        // comes first; the including chain of `file` is a fallback for fragments that name files
        // relative to themselves.
        for f in [root_file, file] {
            if let Some(s) = self.search.get(f.0 as usize) {
                for d in &s.dirs {
                    if !out.contains(d) {
                        out.push(d.clone());
                    }
                }
            }
        }
        out
    }

    /// Resolves a path mentioned at `from` (e.g. a mesh `filename`) to an existing file: absolute
    /// paths are returned if they exist; relative ones are tried against [`Self::search_path`] of the
    /// file containing `from`. `None` if nothing exists.
    pub fn resolve_path(&self, from: Span, rel: &str) -> Option<PathBuf> {
        let p = Path::new(rel);
        if p.is_absolute() {
            return p.exists().then(|| p.to_path_buf());
        }
        self.search_path(from.file)
            .into_iter()
            .map(|d| d.join(p))
            .find(|c| c.exists())
    }
}
