//! Typed, query-tracking access to the properties of one object, for the core crate.
//!
//! Mirrors Mitsuba's `Properties`: every accessor marks what it read, and [`Props::unused`] turns
//! everything never read into warnings ("unused property 'foo' of roughconductor"), which catches
//! misspelt parameter names. Type errors point at the value attribute; missing required properties
//! point at the object's start tag. Colour-valued accessors take a [`ColorUse`] because Mitsuba
//! converts spectra differently for reflectances, unbounded quantities and emission.

use crate::diag::Diagnostic;
use crate::ir::{Object, ObjectId, PluginClass, Property, SceneDesc, Value};
use crate::source::Span;
use crate::spectrum::{ColorUse, Spectrum};
use glam::{DMat4, DVec3};
use std::cell::RefCell;

/// A colour parameter given either as a constant or as a texture object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RgbOrTexture {
    Rgb([f64; 3]),
    Texture(ObjectId),
}

/// A scalar parameter given either as a constant or as a texture object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FloatOrTexture {
    Float(f64),
    Texture(ObjectId),
}

/// Query-tracking view of one object.
pub struct Props<'a> {
    scene: &'a SceneDesc,
    id: ObjectId,
    obj: &'a Object,
    queried_props: RefCell<Vec<bool>>,
    queried_children: RefCell<Vec<bool>>,
}

type R<T> = Result<T, Diagnostic>;

/// What a lookup found under a name.
enum Found<'a> {
    Prop(&'a Property),
    Child(usize),
}

/// For each optional accessor `get`, the pair `get_or` (the value or a default) and
/// `get_required` (the value or a "missing property" error at the object).
macro_rules! with_default_and_required {
    ($($get:ident, $or:ident, $req:ident: $t:ty;)*) => {
        $(
            #[doc = concat!("[`Self::", stringify!($get), "`], or `default` when absent.")]
            pub fn $or(&self, name: &str, default: $t) -> R<$t> {
                Ok(self.$get(name)?.unwrap_or(default))
            }

            #[doc = concat!("[`Self::", stringify!($get), "`], or an error when absent.")]
            pub fn $req(&self, name: &str) -> R<$t> {
                self.$get(name)?.ok_or_else(|| self.missing(name))
            }
        )*
    };
}

impl<'a> Props<'a> {
    pub fn new(scene: &'a SceneDesc, id: ObjectId) -> Self {
        let obj = scene.object(id);
        Props {
            scene,
            id,
            obj,
            queried_props: RefCell::new(vec![false; obj.props.len()]),
            queried_children: RefCell::new(vec![false; obj.children.len()]),
        }
    }

    pub fn id(&self) -> ObjectId {
        self.id
    }

    pub fn object(&self) -> &'a Object {
        self.obj
    }

    pub fn scene(&self) -> &'a SceneDesc {
        self.scene
    }

    pub fn type_name(&self) -> &'a str {
        &self.obj.type_name
    }

    pub fn class(&self) -> PluginClass {
        self.obj.class
    }

    /// An error at the object's start tag, prefixed with the plugin type (`"diffuse: ..."`).
    pub fn error(&self, msg: impl std::fmt::Display) -> Diagnostic {
        Diagnostic::error(
            format!("{}: {msg}", self.obj.type_name),
            Some(self.obj.span),
        )
    }

    /// An error at `span`, prefixed with the plugin type.
    pub fn error_at(&self, span: Span, msg: impl std::fmt::Display) -> Diagnostic {
        Diagnostic::error(format!("{}: {msg}", self.obj.type_name), Some(span))
    }

    /// Whether a property or named child exists (does not mark it as queried).
    pub fn has(&self, name: &str) -> bool {
        self.obj.props.iter().any(|p| p.name == name)
            || self
                .obj
                .children
                .iter()
                .any(|c| c.name.as_deref() == Some(name))
    }

    /// The raw property (marks it as queried).
    pub fn property(&self, name: &str) -> Option<&'a Property> {
        let i = self.obj.props.iter().position(|p| p.name == name)?;
        self.queried_props.borrow_mut()[i] = true;
        Some(&self.obj.props[i])
    }

    /// Marks a property or named child as used without reading it.
    pub fn mark_queried(&self, name: &str) {
        let _ = self.find(name);
    }

    fn find(&self, name: &str) -> Option<Found<'a>> {
        if let Some(p) = self.property(name) {
            return Some(Found::Prop(p));
        }
        self.child_index(name).map(Found::Child)
    }

    /// The index of the child named `name`, marked as queried.
    fn child_index(&self, name: &str) -> Option<usize> {
        let i = self
            .obj
            .children
            .iter()
            .position(|c| c.name.as_deref() == Some(name))?;
        self.queried_children.borrow_mut()[i] = true;
        Some(i)
    }

    fn child_desc(&self, i: usize) -> String {
        let o = self.scene.object(self.obj.children[i].object);
        format!("<{} type=\"{}\">", o.class.tag(), o.type_name)
    }

    fn wrong_type(&self, name: &str, found: Found<'a>, expected: &str) -> Diagnostic {
        match found {
            Found::Prop(p) => self.error_at(
                p.value_span,
                format!(
                    "property '{name}': expected {expected}, found {}",
                    p.value.type_name()
                ),
            ),
            Found::Child(i) => self.error_at(
                self.obj.children[i].span,
                format!(
                    "property '{name}': expected {expected}, found {}",
                    self.child_desc(i)
                ),
            ),
        }
    }

    fn missing(&self, name: &str) -> Diagnostic {
        self.error(format!("missing required property '{name}'"))
    }

    /// Generic typed lookup: `Ok(None)` if absent, an error if present with the wrong type.
    fn get<T>(
        &self,
        name: &str,
        expected: &str,
        f: impl FnOnce(&'a Value) -> Option<T>,
    ) -> R<Option<T>> {
        match self.find(name) {
            None => Ok(None),
            Some(Found::Prop(p)) => match f(&p.value) {
                Some(v) => Ok(Some(v)),
                None => Err(self.wrong_type(name, Found::Prop(p), expected)),
            },
            Some(found) => Err(self.wrong_type(name, found, expected)),
        }
    }

    // ---- scalars ------------------------------------------------------------------------------

    /// A float; integers are accepted too.
    pub fn float(&self, name: &str) -> R<Option<f64>> {
        self.get(name, "float", |v| match v {
            Value::Float(f) => Some(*f),
            Value::Integer(i) => Some(*i as f64),
            _ => None,
        })
    }

    pub fn int(&self, name: &str) -> R<Option<i64>> {
        self.get(name, "integer", |v| match v {
            Value::Integer(i) => Some(*i),
            _ => None,
        })
    }

    pub fn bool(&self, name: &str) -> R<Option<bool>> {
        self.get(name, "boolean", |v| match v {
            Value::Boolean(b) => Some(*b),
            _ => None,
        })
    }

    pub fn string(&self, name: &str) -> R<Option<&'a str>> {
        self.get(name, "string", |v| match v {
            Value::String(s) => Some(s.as_str()),
            _ => None,
        })
    }

    // ---- colours ------------------------------------------------------------------------------

    /// A reflectance-like colour: `<rgb>`, a float/integer (grey) or a `<spectrum>` converted with
    /// [`ColorUse::Reflectance`].
    pub fn rgb(&self, name: &str) -> R<Option<[f64; 3]>> {
        self.rgb_as(name, ColorUse::Reflectance)
    }

    /// A colour whose spectrum conversion follows `usage` (use [`ColorUse::Emission`] for emitter
    /// radiance/intensity/irradiance, [`ColorUse::Unbounded`] for e.g. conductor `eta`/`k`).
    pub fn rgb_as(&self, name: &str, usage: ColorUse) -> R<Option<[f64; 3]>> {
        self.get(name, "rgb", |v| value_rgb(v, usage))
    }

    /// The unconverted spectrum, if the property was given as `<spectrum>`.
    pub fn spectrum(&self, name: &str) -> R<Option<&'a Spectrum>> {
        self.get(name, "spectrum", |v| match v {
            Value::Spectrum(s) => Some(s),
            _ => None,
        })
    }

    // ---- vectors and transforms ---------------------------------------------------------------

    /// A `<point>` (a `<vector>` is accepted too: Mitsuba stores both as 3-vectors).
    pub fn point(&self, name: &str) -> R<Option<DVec3>> {
        self.get(name, "point", |v| match v {
            Value::Point(p) | Value::Vector(p) => Some(*p),
            _ => None,
        })
    }

    /// A `<vector>` (a `<point>` is accepted too).
    pub fn vector(&self, name: &str) -> R<Option<DVec3>> {
        self.get(name, "vector", |v| match v {
            Value::Point(p) | Value::Vector(p) => Some(*p),
            _ => None,
        })
    }

    pub fn transform(&self, name: &str) -> R<Option<DMat4>> {
        self.get(name, "transform", |v| match v {
            Value::Transform(m) => Some(*m),
            _ => None,
        })
    }

    // ---- defaults and required values ---------------------------------------------------------

    with_default_and_required! {
        float, float_or, float_required: f64;
        int, int_or, int_required: i64;
        bool, bool_or, bool_required: bool;
        string, string_or, string_required: &'a str;
        rgb, rgb_or, rgb_required: [f64; 3];
        point, point_or, point_required: DVec3;
        vector, vector_or, vector_required: DVec3;
        transform, transform_or, transform_required: DMat4;
    }

    // ---- value-or-texture ---------------------------------------------------------------------

    /// A colour given as a value (see [`Props::rgb`]) or as a named `<texture>` / `<spectrum type>`
    /// child.
    pub fn rgb_or_texture(&self, name: &str) -> R<Option<RgbOrTexture>> {
        self.rgb_or_texture_as(name, ColorUse::Reflectance)
    }

    pub fn rgb_or_texture_as(&self, name: &str, usage: ColorUse) -> R<Option<RgbOrTexture>> {
        match self.find(name) {
            None => Ok(None),
            Some(Found::Prop(p)) => match value_rgb(&p.value, usage) {
                Some(c) => Ok(Some(RgbOrTexture::Rgb(c))),
                None => Err(self.wrong_type(name, Found::Prop(p), "rgb or texture")),
            },
            Some(Found::Child(i)) => match self.texture_child(i) {
                Some(id) => Ok(Some(RgbOrTexture::Texture(id))),
                None => Err(self.wrong_type(name, Found::Child(i), "rgb or texture")),
            },
        }
    }

    /// A scalar given as a float/integer (or a uniform spectrum) or as a named texture child.
    pub fn float_or_texture(&self, name: &str) -> R<Option<FloatOrTexture>> {
        match self.find(name) {
            None => Ok(None),
            Some(Found::Prop(p)) => match &p.value {
                Value::Float(f) => Ok(Some(FloatOrTexture::Float(*f))),
                Value::Integer(i) => Ok(Some(FloatOrTexture::Float(*i as f64))),
                Value::Spectrum(Spectrum::Uniform(f)) => Ok(Some(FloatOrTexture::Float(*f))),
                _ => Err(self.wrong_type(name, Found::Prop(p), "float or texture")),
            },
            Some(Found::Child(i)) => match self.texture_child(i) {
                Some(id) => Ok(Some(FloatOrTexture::Texture(id))),
                None => Err(self.wrong_type(name, Found::Child(i), "float or texture")),
            },
        }
    }

    fn texture_child(&self, i: usize) -> Option<ObjectId> {
        let id = self.obj.children[i].object;
        matches!(
            self.scene.object(id).class,
            PluginClass::Texture | PluginClass::Spectrum
        )
        .then_some(id)
    }

    // ---- children -----------------------------------------------------------------------------

    /// The named child object (nested with `name=`, or `<ref name=>`), marked as queried.
    pub fn child(&self, name: &str) -> Option<ObjectId> {
        self.child_index(name).map(|i| self.obj.children[i].object)
    }

    /// All children of a class in document order (named or not), marked as queried.
    pub fn children_of_class(&self, class: PluginClass) -> Vec<ObjectId> {
        let mut q = self.queried_children.borrow_mut();
        let mut out = Vec::new();
        for (i, c) in self.obj.children.iter().enumerate() {
            if self.scene.object(c.object).class == class {
                q[i] = true;
                out.push(c.object);
            }
        }
        out
    }

    /// The properties and the children (with their index) never queried through this view, in
    /// document order.
    fn unqueried(&self) -> (Vec<&'a Property>, Vec<usize>) {
        let props = self
            .obj
            .props
            .iter()
            .zip(self.queried_props.borrow().iter())
            .filter(|(_, q)| !**q)
            .map(|(p, _)| p)
            .collect();
        let children = self
            .queried_children
            .borrow()
            .iter()
            .enumerate()
            .filter(|(_, q)| !**q)
            .map(|(i, _)| i)
            .collect();
        (props, children)
    }

    /// Names of the properties and named children never queried through this view (unnamed
    /// children as their description), in document order.
    pub fn unused_names(&self) -> Vec<String> {
        let (props, children) = self.unqueried();
        let mut out: Vec<String> = props.iter().map(|p| p.name.clone()).collect();
        for i in children {
            let c = &self.obj.children[i];
            out.push(c.name.clone().unwrap_or_else(|| self.child_desc(i)));
        }
        out
    }

    /// Warnings for every property and child never queried through this view.
    pub fn unused(&self) -> Vec<Diagnostic> {
        let ty = &self.obj.type_name;
        let (props, children) = self.unqueried();
        let mut out: Vec<Diagnostic> = props
            .iter()
            .map(|p| {
                Diagnostic::warning(
                    format!("unused property '{}' of {ty}", p.name),
                    Some(p.span),
                )
            })
            .collect();
        for i in children {
            let c = &self.obj.children[i];
            let msg = match &c.name {
                Some(n) => format!("unused property '{n}' ({}) of {ty}", self.child_desc(i)),
                None => format!("unused nested {} in {ty}", self.child_desc(i)),
            };
            out.push(Diagnostic::warning(msg, Some(c.span)));
        }
        out
    }
}

/// Colour of a value, if it has one.
fn value_rgb(v: &Value, usage: ColorUse) -> Option<[f64; 3]> {
    match v {
        Value::Rgb(c) => Some(*c),
        Value::Float(f) => Some([*f; 3]),
        Value::Integer(i) => Some([*i as f64; 3]),
        Value::Spectrum(s) => Some(s.to_rgb(usage)),
        _ => None,
    }
}
