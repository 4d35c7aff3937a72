//! Mitsuba 3 XML (scene format version 2.x/3.x) → [`SceneDesc`].
//!
//! Follows Mitsuba 3.9's `parser.cpp` semantics (read, not copied):
//! * every attribute value first gets `$name` substitution (longest matching parameter name wins,
//!   `\$` is a literal dollar); parameters come from the caller (`-D name=value`) and `<default>`
//!   elements; the first definition wins, so command-line values override defaults;
//! * `<include>` merges the children of an included `<scene>` into the including object (an included
//!   non-scene root becomes one child); `<path>` (only at a file's top level) prepends a directory to
//!   that file's search path, which included files inherit;
//! * `<ref id>` may point forward (references are resolved after the whole document is read); duplicate
//!   ids, dangling references and reference cycles are errors;
//! * transform elements compose by left multiplication (see [`crate::transform`]).
//!
//! Errors do not stop parsing of sibling elements, so one run reports as many problems as possible.

use crate::diag::{render_all, Diagnostic};
use crate::ir::{Child, FileSearch, Object, ObjectId, PluginClass, Property, SceneDesc, Value};
use crate::source::{FileId, SourceMap, Span};
use crate::spectrum::Spectrum;
use crate::transform;
use glam::{DMat4, DVec3};
use roxmltree::{Node, NodeType};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A failed load: the diagnostics (errors and any warnings) and the sources needed to render them.
#[derive(Clone, Debug)]
pub struct LoadError {
    pub diagnostics: Vec<Diagnostic>,
    pub sources: SourceMap,
}

impl LoadError {
    /// All diagnostics rendered with source excerpts.
    pub fn render(&self) -> String {
        render_all(&self.diagnostics, &self.sources)
    }

    /// Only the errors.
    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.diagnostics.iter().filter(|d| d.is_error())
    }
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.render())
    }
}

impl std::error::Error for LoadError {}

/// Success: the scene and its warnings.
pub type LoadResult = Result<(SceneDesc, Vec<Diagnostic>), LoadError>;

/// Loads a scene file. `params` are `-D name=value` overrides.
pub fn load_file(path: &Path, params: &[(String, String)]) -> LoadResult {
    match std::fs::read_to_string(path) {
        Ok(text) => load_str(&text, path, params),
        Err(e) => Err(LoadError {
            diagnostics: vec![Diagnostic::error(
                format!("cannot read scene file \"{}\": {e}", path.display()),
                None,
            )],
            sources: SourceMap::new(),
        }),
    }
}

/// Parses scene text as if it were the file `virtual_path` (whose directory is the base for
/// relative includes and resources).
pub fn load_str(text: &str, virtual_path: &Path, params: &[(String, String)]) -> LoadResult {
    let mut p = Parser {
        objects: Vec::new(),
        sources: SourceMap::new(),
        search: Vec::new(),
        params: params
            .iter()
            .map(|(k, v)| Param {
                name: k.clone(),
                value: v.clone(),
                used: false,
                external: true,
            })
            .collect(),
        ids: HashMap::new(),
        pending: Vec::new(),
        diags: Vec::new(),
        include_stack: vec![canonical(virtual_path)],
    };
    let file = p.add_file(virtual_path.to_path_buf(), text.to_string(), &[]);
    let root = p.parse_document(file, None);
    p.finish(root)
}

/// Splits a list value on commas and whitespace, as Mitsuba's `string::tokenize` does.
pub(crate) fn tokenize(s: &str) -> Vec<&str> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .collect()
}

/// Parses one floating-point token (surrounding whitespace allowed).
pub(crate) fn parse_f64(s: &str) -> Option<f64> {
    let t = s.trim();
    if t.is_empty() {
        return None;
    }
    t.parse::<f64>().ok()
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Placeholder object ids for `<ref>` children before resolution: `PENDING_BASE + index`.
const PENDING_BASE: u32 = u32::MAX / 2;
const MAX_INCLUDE_DEPTH: usize = 32;
const MAX_NESTING: usize = 200;

const OBJECT_TAGS: &str =
    "scene, shape, bsdf, emitter, sensor, film, rfilter, sampler, integrator, \
     texture, medium, phase, volume, spectrum (with type)";
const PROPERTY_TAGS: &str =
    "integer, float, boolean, string, point, vector, rgb, spectrum, transform";
const OTHER_TAGS: &str = "ref, include, alias, default, path";

struct Param {
    name: String,
    value: String,
    used: bool,
    external: bool,
}

struct PendingRef {
    id: String,
    id_span: Span,
}

/// An attribute after `$` substitution.
struct Attr<'a> {
    name: &'a str,
    value: String,
    name_span: Span,
    value_span: Span,
}

/// Where an element sits.
#[derive(Clone, Copy)]
struct Ctx {
    file: FileId,
    parent: ObjectId,
    /// Direct child of a file's root element (where `<path>` is allowed).
    top_level: bool,
    /// Direct child of an included `<scene>` root: properties there are ignored (as in Mitsuba,
    /// which only merges the objects of an included scene).
    included_root: bool,
    depth: usize,
}

struct Parser {
    objects: Vec<Object>,
    sources: SourceMap,
    search: Vec<FileSearch>,
    params: Vec<Param>,
    /// id → (object, span of the id attribute value).
    ids: HashMap<String, (ObjectId, Span)>,
    pending: Vec<PendingRef>,
    diags: Vec<Diagnostic>,
    include_stack: Vec<PathBuf>,
}

type PResult<T> = Result<T, Diagnostic>;

impl Parser {
    fn add_file(&mut self, path: PathBuf, text: String, inherited: &[PathBuf]) -> FileId {
        let mut dirs = Vec::new();
        if let Some(dir) = path.parent() {
            let dir = if dir.as_os_str().is_empty() {
                PathBuf::from(".")
            } else {
                dir.to_path_buf()
            };
            dirs.push(dir);
        }
        for d in inherited {
            if !dirs.contains(d) {
                dirs.push(d.clone());
            }
        }
        let id = self.sources.add(path, text);
        self.search.push(FileSearch { dirs });
        id
    }

    fn text(&self, file: FileId) -> &str {
        self.sources.text(file)
    }

    fn error(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn loc(&self, span: Span) -> String {
        let (p, l, c) = self.sources.line_col(span);
        format!("{}:{l}:{c}", p.display())
    }

    /// Parses the XML of `file` and processes its root element. For the main file
    /// (`include == None`) the root must be `<scene>` and becomes the scene root; for an included file
    /// the root's content is attached to `include.parent`. Returns the root object if one was created.
    fn parse_document(
        &mut self,
        file: FileId,
        include: Option<(Ctx, Option<String>)>,
    ) -> Option<ObjectId> {
        // The text is cloned so that the parse tree does not borrow `self`.
        let text = self.text(file).to_string();
        let opts = roxmltree::ParsingOptions {
            allow_dtd: false,
            ..Default::default()
        };
        let doc = match roxmltree::Document::parse_with_options(&text, opts) {
            Ok(d) => d,
            Err(e) => {
                let span = self.xml_error_span(file, &e);
                let pos = e.pos();
                let msg = e.to_string().replace(&format!(" at {pos}"), "");
                self.error(Diagnostic::error(
                    format!("malformed XML: {msg}"),
                    Some(span),
                ));
                return None;
            }
        };
        let root = doc.root_element();
        let attrs = match self.attrs(root, file) {
            Ok(a) => a,
            Err(d) => {
                self.error(d);
                return None;
            }
        };
        let start_tag = start_tag_span(root, file);
        let tag = root.tag_name().name();
        // Version check (every file must carry one, as in Mitsuba).
        match attrs.iter().find(|a| a.name == "version") {
            None => {
                self.error(Diagnostic::error(
                    format!("missing required attribute \"version\" in root element <{tag}>"),
                    Some(start_tag),
                ));
                return None;
            }
            Some(v) => {
                if let Err(d) = self.check_version(&v.value, v.value_span) {
                    let fatal = d.is_error();
                    self.error(d);
                    if fatal {
                        return None;
                    }
                }
            }
        }
        let check_root = || {
            check_attrs(
                root,
                tag,
                &attrs,
                &["version", "type", "id", "name"],
                &[],
                start_tag,
            )
        };
        match include {
            None => {
                if tag != "scene" {
                    self.error(Diagnostic::error(
                        format!("the root element of a scene file must be <scene>, found <{tag}>"),
                        Some(start_tag),
                    ));
                    return None;
                }
                if let Err(d) = check_root() {
                    self.error(d);
                }
                let id = ObjectId(self.objects.len() as u32);
                let tag_span = tag_name_span(root, file);
                self.objects.push(Object {
                    class: PluginClass::Scene,
                    type_name: "scene".into(),
                    type_span: tag_span,
                    id: None,
                    name: None,
                    props: Vec::new(),
                    children: Vec::new(),
                    span: start_tag,
                });
                if let Some(a) = attrs.iter().find(|a| a.name == "id") {
                    self.register_id(&a.value, id, a.value_span);
                    self.objects[id.0 as usize].id = Some(a.value.clone());
                }
                let ctx = Ctx {
                    file,
                    parent: id,
                    top_level: true,
                    included_root: false,
                    depth: 1,
                };
                self.children(root, ctx);
                Some(id)
            }
            Some((outer, name)) => {
                // An included `<scene>` root merges its children into the includer's parent (they
                // are top-level there, its own properties ignored); any other root element is one
                // object of that parent.
                let whole_scene = tag == "scene";
                let ctx = Ctx {
                    file,
                    parent: outer.parent,
                    top_level: whole_scene,
                    included_root: whole_scene,
                    depth: outer.depth + 1,
                };
                if whole_scene {
                    if let Err(d) = check_root() {
                        self.error(d);
                    }
                    self.children(root, ctx);
                } else {
                    self.element(root, ctx, name, true);
                }
                None
            }
        }
    }

    fn xml_error_span(&self, file: FileId, e: &roxmltree::Error) -> Span {
        let len = self.text(file).len();
        let off = match e {
            roxmltree::Error::UnexpectedEndOfStream | roxmltree::Error::UnclosedRootNode => len,
            _ => {
                let pos = e.pos();
                self.sources
                    .file(file)
                    .map_or(0, |f| f.offset_of(pos.row, pos.col))
            }
        };
        let start = off.min(len);
        let end = (start + 1).min(len);
        // Extend to a whole character.
        let text = self.text(file);
        let mut end = end.max(start);
        while end < len && !text.is_char_boundary(end) {
            end += 1;
        }
        Span::new(file, start..end)
    }

    fn check_version(&self, v: &str, span: Span) -> PResult<()> {
        let parts: Vec<&str> = v.trim().split('.').collect();
        let nums: Option<Vec<u32>> = parts.iter().map(|p| p.parse::<u32>().ok()).collect();
        let Some(nums) = nums.filter(|n| !n.is_empty() && n.len() <= 3) else {
            return Err(Diagnostic::error(
                format!("invalid version number \"{v}\" (expected e.g. \"3.0.0\")"),
                Some(span),
            ));
        };
        match nums[0] {
            0 | 1 => Err(Diagnostic::error(
                format!("unsupported version \"{v}\": only scene format versions 2.x and 3.x are supported"),
                Some(span),
            )
            .with_note("Mitsuba 0.x/1.x files use camelCase parameter names and need Mitsuba's upgrade pass; convert the file to version 3.0.0")),
            2 | 3 => Ok(()),
            _ => Err(Diagnostic::warning(
                format!("scene format version \"{v}\" is newer than 3.x; parsing it as 3.x"),
                Some(span),
            )),
        }
    }

    /// Attributes of an element with `$` substitution applied.
    fn attrs<'a>(&mut self, node: Node<'a, '_>, file: FileId) -> PResult<Vec<Attr<'a>>> {
        let mut out = Vec::new();
        for a in node.attributes() {
            let value_span = Span::new(file, a.range_value());
            let name_span = Span::new(file, a.range_qname());
            let value = self.substitute(a.value(), value_span)?;
            out.push(Attr {
                name: a.name(),
                value,
                name_span,
                value_span,
            });
        }
        Ok(out)
    }

    /// `$name` substitution: at each unescaped `$`, the longest parameter name that follows is
    /// replaced by its value.
    fn substitute(&mut self, s: &str, span: Span) -> PResult<String> {
        if !s.contains('$') {
            return Ok(s.to_string());
        }
        let mut out = String::with_capacity(s.len());
        let mut rest = s;
        while let Some(i) = rest.find('$') {
            let (before, after) = rest.split_at(i);
            if let Some(b) = before.strip_suffix('\\') {
                out.push_str(b);
                out.push('$');
                rest = &after[1..];
                continue;
            }
            out.push_str(before);
            let tail = &after[1..];
            let best = self
                .params
                .iter_mut()
                .filter(|p| !p.name.is_empty() && tail.starts_with(p.name.as_str()))
                .max_by_key(|p| p.name.len());
            match best {
                Some(p) => {
                    p.used = true;
                    out.push_str(&p.value);
                    rest = &tail[p.name.len()..];
                }
                None => {
                    let name: String = tail
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    return Err(Diagnostic::error(
                        format!("undefined parameter ${name}"),
                        Some(span),
                    )
                    .with_note(format!(
                        "define it with <default name=\"{name}\" value=\"...\"/> or on the command line (-D {name}=...)"
                    )));
                }
            }
        }
        out.push_str(rest);
        Ok(out)
    }

    fn children(&mut self, node: Node, ctx: Ctx) {
        for child in node.children() {
            // Text, comments and processing instructions carry no scene data.
            if child.node_type() == NodeType::Element {
                self.element(child, ctx, None, false);
            }
        }
    }

    fn register_id(&mut self, id: &str, obj: ObjectId, span: Span) {
        if let Some((_, prev)) = self.ids.get(id) {
            let note = format!("previous definition at {}", self.loc(*prev));
            self.error(
                Diagnostic::error(format!("duplicate id \"{id}\""), Some(span)).with_note(note),
            );
        } else {
            self.ids.insert(id.to_string(), (obj, span));
        }
    }

    /// Processes one element in `ctx`. `name_override` is the `name` of an `<include>` whose file
    /// root is this element; `file_root` marks such a root (it may carry `version`).
    fn element(&mut self, node: Node, ctx: Ctx, name_override: Option<String>, file_root: bool) {
        if let Err(d) = self.element_inner(node, ctx, name_override, file_root) {
            self.error(d);
        }
    }

    fn element_inner(
        &mut self,
        node: Node,
        ctx: Ctx,
        name_override: Option<String>,
        file_root: bool,
    ) -> PResult<()> {
        let file = ctx.file;
        let start_tag = start_tag_span(node, file);
        if ctx.depth > MAX_NESTING {
            return Err(Diagnostic::error(
                format!("elements nested more than {MAX_NESTING} levels deep"),
                Some(start_tag),
            ));
        }
        let tag = node.tag_name().name();
        let attrs = self.attrs(node, file)?;
        let has_type = attrs.iter().any(|a| a.name == "type");
        let class = match tag {
            "spectrum" if has_type => Some(PluginClass::Spectrum),
            "scene" => None,
            _ => PluginClass::from_tag(tag),
        };
        if let Some(class) = class {
            return self.object(node, ctx, class, &attrs, name_override, file_root);
        }
        match tag {
            "integer" | "float" | "boolean" | "string" | "point" | "vector" | "rgb"
            | "spectrum" | "transform" => {
                let prop = self.property(node, tag, &attrs, file, start_tag)?;
                if tag != "transform" {
                    no_element_children(node, tag, file)?;
                }
                if ctx.included_root {
                    self.error(Diagnostic::warning(
                        format!(
                            "property \"{}\" at the top level of an included scene is ignored",
                            prop.name
                        ),
                        Some(prop.span),
                    ));
                    return Ok(());
                }
                self.add_property(ctx.parent, prop)
            }
            "ref" => {
                check_attrs(node, tag, &attrs, &["id", "name"], &["id"], start_tag)?;
                no_element_children(node, tag, file)?;
                let id_attr = get(&attrs, "id").ok_or_else(|| missing("id", tag, start_tag))?;
                let name = get(&attrs, "name").map(|a| a.value.clone());
                let k = self.pending.len() as u32;
                self.pending.push(PendingRef {
                    id: id_attr.value.clone(),
                    id_span: id_attr.value_span,
                });
                self.add_child(
                    ctx.parent,
                    Child {
                        object: ObjectId(PENDING_BASE + k),
                        name,
                        span: element_span(node, file),
                        is_ref: true,
                    },
                )
            }
            "include" => {
                check_attrs(
                    node,
                    tag,
                    &attrs,
                    &["filename", "name"],
                    &["filename"],
                    start_tag,
                )?;
                no_element_children(node, tag, file)?;
                let fname =
                    get(&attrs, "filename").ok_or_else(|| missing("filename", tag, start_tag))?;
                let name = get(&attrs, "name").map(|a| a.value.clone());
                self.include(&fname.value, fname.value_span, name, ctx)
            }
            "alias" => {
                check_attrs(node, tag, &attrs, &["id", "as"], &["id", "as"], start_tag)?;
                no_element_children(node, tag, file)?;
                let src = get(&attrs, "id").ok_or_else(|| missing("id", tag, start_tag))?;
                let dst = get(&attrs, "as").ok_or_else(|| missing("as", tag, start_tag))?;
                if let Some((_, prev)) = self.ids.get(&dst.value) {
                    let note = format!("previous definition at {}", self.loc(*prev));
                    return Err(Diagnostic::error(
                        format!("alias destination id \"{}\" already exists", dst.value),
                        Some(dst.value_span),
                    )
                    .with_note(note));
                }
                let Some(&(obj, _)) = self.ids.get(&src.value) else {
                    return Err(Diagnostic::error(
                        format!("alias source id \"{}\" not found (it must be declared before the alias)", src.value),
                        Some(src.value_span),
                    ));
                };
                self.ids.insert(dst.value.clone(), (obj, dst.value_span));
                Ok(())
            }
            "default" => {
                check_attrs(
                    node,
                    tag,
                    &attrs,
                    &["name", "value"],
                    &["name", "value"],
                    start_tag,
                )?;
                no_element_children(node, tag, file)?;
                let name = get(&attrs, "name").ok_or_else(|| missing("name", tag, start_tag))?;
                let value = get(&attrs, "value").ok_or_else(|| missing("value", tag, start_tag))?;
                if name.value.is_empty() {
                    return Err(Diagnostic::error(
                        "<default>: name must be non-empty",
                        Some(name.value_span),
                    ));
                }
                if !self.params.iter().any(|p| p.name == name.value) {
                    self.params.push(Param {
                        name: name.value.clone(),
                        value: value.value.clone(),
                        used: false,
                        external: false,
                    });
                }
                Ok(())
            }
            "path" => {
                check_attrs(node, tag, &attrs, &["value"], &["value"], start_tag)?;
                no_element_children(node, tag, file)?;
                if !ctx.top_level {
                    return Err(Diagnostic::error(
                        "<path> can only appear directly inside the root element of a file",
                        Some(start_tag),
                    ));
                }
                let value = get(&attrs, "value").ok_or_else(|| missing("value", tag, start_tag))?;
                self.add_search_path(file, &value.value, value.value_span);
                Ok(())
            }
            "translate" | "rotate" | "scale" | "lookat" | "matrix" => Err(Diagnostic::error(
                format!("<{tag}> can only appear inside a <transform>"),
                Some(start_tag),
            )),
            "blackbody" => Err(Diagnostic::error("unsupported: blackbody", Some(start_tag))),
            _ => Err(Diagnostic::error(
                format!("unknown tag <{tag}>"),
                Some(tag_name_span(node, file)),
            )
            .with_note(format!("objects: {OBJECT_TAGS}"))
            .with_note(format!("properties: {PROPERTY_TAGS}"))
            .with_note(format!("other: {OTHER_TAGS}"))),
        }
    }

    fn object(
        &mut self,
        node: Node,
        ctx: Ctx,
        class: PluginClass,
        attrs: &[Attr],
        name_override: Option<String>,
        file_root: bool,
    ) -> PResult<()> {
        let file = ctx.file;
        let tag = node.tag_name().name();
        let start_tag = start_tag_span(node, file);
        let allowed: &[&str] = if file_root {
            &["type", "id", "name", "version"]
        } else {
            &["type", "id", "name"]
        };
        check_attrs(node, tag, attrs, allowed, &["type"], start_tag)?;
        let ty = get(attrs, "type").ok_or_else(|| missing("type", tag, start_tag))?;
        let name = name_override.or_else(|| get(attrs, "name").map(|a| a.value.clone()));
        let id = ObjectId(self.objects.len() as u32);
        self.objects.push(Object {
            class,
            type_name: ty.value.clone(),
            type_span: ty.value_span,
            id: None,
            name: name.clone(),
            props: Vec::new(),
            children: Vec::new(),
            span: start_tag,
        });
        if let Some(a) = get(attrs, "id") {
            self.register_id(&a.value, id, a.value_span);
            self.objects[id.0 as usize].id = Some(a.value.clone());
        }
        self.add_child(
            ctx.parent,
            Child {
                object: id,
                name,
                span: start_tag,
                is_ref: false,
            },
        )?;
        let inner = Ctx {
            file,
            parent: id,
            top_level: false,
            included_root: false,
            depth: ctx.depth + 1,
        };
        self.children(node, inner);
        Ok(())
    }

    /// Where a parameter name is already used in `parent` (property or named child).
    fn name_taken(&self, parent: ObjectId, name: &str) -> Option<Span> {
        let o = &self.objects[parent.0 as usize];
        o.props
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.span)
            .or_else(|| {
                o.children
                    .iter()
                    .find(|c| c.name.as_deref() == Some(name))
                    .map(|c| c.span)
            })
    }

    fn duplicate(&self, name: &str, span: Span, prev: Span) -> Diagnostic {
        Diagnostic::error(
            format!("parameter \"{name}\" specified more than once"),
            Some(span),
        )
        .with_note(format!("previous definition at {}", self.loc(prev)))
    }

    fn add_property(&mut self, parent: ObjectId, prop: Property) -> PResult<()> {
        if let Some(prev) = self.name_taken(parent, &prop.name) {
            return Err(self.duplicate(&prop.name, prop.span, prev));
        }
        self.objects[parent.0 as usize].props.push(prop);
        Ok(())
    }

    fn add_child(&mut self, parent: ObjectId, child: Child) -> PResult<()> {
        if let Some(n) = &child.name {
            if let Some(prev) = self.name_taken(parent, n) {
                return Err(self.duplicate(n, child.span, prev));
            }
        }
        self.objects[parent.0 as usize].children.push(child);
        Ok(())
    }

    /// Candidate resolution of `rel` against the search path of `file` (first existing path).
    fn resolve_in(&self, file: FileId, rel: &str) -> Option<PathBuf> {
        let p = Path::new(rel);
        if p.is_absolute() {
            return p.exists().then(|| p.to_path_buf());
        }
        self.search
            .get(file.0 as usize)?
            .dirs
            .iter()
            .map(|d| d.join(p))
            .find(|c| c.exists())
    }

    fn searched_note(&self, file: FileId) -> String {
        let dirs: Vec<String> = self
            .search
            .get(file.0 as usize)
            .map(|s| {
                s.dirs
                    .iter()
                    .map(|d| format!("\"{}\"", d.display()))
                    .collect()
            })
            .unwrap_or_default();
        format!("searched: {}", dirs.join(", "))
    }

    fn add_search_path(&mut self, file: FileId, value: &str, span: Span) {
        match self.resolve_in(file, value).filter(|p| p.is_dir()) {
            Some(dir) => {
                if let Some(s) = self.search.get_mut(file.0 as usize) {
                    s.dirs.retain(|d| d != &dir);
                    s.dirs.insert(0, dir);
                }
            }
            None => {
                let note = self.searched_note(file);
                self.error(
                    Diagnostic::warning(
                        format!("<path>: folder \"{value}\" not found; ignored"),
                        Some(span),
                    )
                    .with_note(note),
                );
            }
        }
    }

    fn include(&mut self, fname: &str, span: Span, name: Option<String>, ctx: Ctx) -> PResult<()> {
        let Some(path) = self.resolve_in(ctx.file, fname).filter(|p| p.is_file()) else {
            return Err(Diagnostic::error(
                format!("included file \"{fname}\" not found"),
                Some(span),
            )
            .with_note(self.searched_note(ctx.file)));
        };
        let canon = canonical(&path);
        if let Some(pos) = self.include_stack.iter().position(|p| p == &canon) {
            let chain: Vec<String> = self.include_stack[pos..]
                .iter()
                .chain(std::iter::once(&canon))
                .map(|p| p.display().to_string())
                .collect();
            return Err(Diagnostic::error(
                format!("include cycle: \"{fname}\" is already being included"),
                Some(span),
            )
            .with_note(format!("cycle: {}", chain.join(" -> "))));
        }
        if self.include_stack.len() >= MAX_INCLUDE_DEPTH {
            return Err(Diagnostic::error(
                format!("includes nested more than {MAX_INCLUDE_DEPTH} levels deep"),
                Some(span),
            ));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Diagnostic::error(
                format!("cannot read included file \"{}\": {e}", path.display()),
                Some(span),
            )
        })?;
        let inherited = self
            .search
            .get(ctx.file.0 as usize)
            .map(|s| s.dirs.clone())
            .unwrap_or_default();
        let file = self.add_file(path, text, &inherited);
        let before = self.diags.len();
        self.include_stack.push(canon);
        self.parse_document(file, Some((ctx, name)));
        self.include_stack.pop();
        // Errors inside the included file get a note saying where it was included from.
        let note = format!("in file included from {}", self.loc(span));
        for d in &mut self.diags[before..] {
            if d.span.is_some_and(|s| s.file == file) {
                d.notes.push(note.clone());
            }
        }
        Ok(())
    }

    fn property(
        &mut self,
        node: Node,
        tag: &str,
        attrs: &[Attr],
        file: FileId,
        start_tag: Span,
    ) -> PResult<Property> {
        let span = element_span(node, file);
        let check = |allowed: &[&str], required: &[&str]| {
            check_attrs(node, tag, attrs, allowed, required, start_tag)
        };
        let name_of = |attrs: &[Attr]| -> PResult<String> {
            get(attrs, "name")
                .map(|a| a.value.clone())
                .ok_or_else(|| missing("name", tag, start_tag))
        };
        let (name, value, value_span) = match tag {
            "integer" | "float" | "boolean" | "string" => {
                check(&["name", "value"], &["name", "value"])?;
                let name = name_of(attrs)?;
                let v = get(attrs, "value").ok_or_else(|| missing("value", tag, start_tag))?;
                let s = v.value.as_str();
                let value = match tag {
                    // Like Mitsuba (`std::from_chars`), a leading '+' is rejected.
                    "integer" => Value::Integer(
                        s.trim()
                            .parse::<i64>()
                            .ok()
                            .filter(|_| !s.trim().starts_with('+'))
                            .ok_or_else(|| {
                                Diagnostic::error(
                                    format!("could not parse integer value \"{s}\""),
                                    Some(v.value_span),
                                )
                            })?,
                    ),
                    "float" => Value::Float(parse_f64(s).ok_or_else(|| {
                        Diagnostic::error(
                            format!("could not parse float value \"{s}\""),
                            Some(v.value_span),
                        )
                    })?),
                    "boolean" => {
                        let t = s.trim();
                        if t.eq_ignore_ascii_case("true") {
                            Value::Boolean(true)
                        } else if t.eq_ignore_ascii_case("false") {
                            Value::Boolean(false)
                        } else {
                            return Err(Diagnostic::error(
                                format!("could not parse boolean value \"{s}\": must be \"true\" or \"false\""),
                                Some(v.value_span),
                            ));
                        }
                    }
                    _ => Value::String(s.to_string()),
                };
                (name, value, v.value_span)
            }
            "point" | "vector" => {
                check(&["name", "value", "x", "y", "z"], &["name"])?;
                let name = name_of(attrs)?;
                let (v, vspan) = vec3_attr(tag, attrs, start_tag, None)?;
                let value = if tag == "point" {
                    Value::Point(v)
                } else {
                    Value::Vector(v)
                };
                (name, value, vspan)
            }
            "rgb" => {
                check(&["name", "value"], &["name", "value"])?;
                let name = name_of(attrs)?;
                let v = get(attrs, "value").ok_or_else(|| missing("value", tag, start_tag))?;
                let c = floats(&v.value, v.value_span, "rgb")?;
                let rgb = match c.as_slice() {
                    [g] => [*g; 3],
                    [r, g, b] => [*r, *g, *b],
                    _ => {
                        return Err(Diagnostic::error(
                            format!("<rgb> requires one or three values, found {}", c.len()),
                            Some(v.value_span),
                        ))
                    }
                };
                (name, Value::Rgb(rgb), v.value_span)
            }
            "spectrum" => {
                check(&["name", "value", "filename"], &["name"])?;
                let name = name_of(attrs)?;
                match (get(attrs, "value"), get(attrs, "filename")) {
                    (Some(v), None) => {
                        let s = Spectrum::parse(&v.value)
                            .map_err(|m| Diagnostic::error(m, Some(v.value_span)))?;
                        (name, Value::Spectrum(s), v.value_span)
                    }
                    (None, Some(f)) => {
                        let path = self.resolve_in(file, &f.value).ok_or_else(|| {
                            Diagnostic::error(
                                format!("spectrum file \"{}\" not found", f.value),
                                Some(f.value_span),
                            )
                            .with_note(self.searched_note(file))
                        })?;
                        let text = std::fs::read_to_string(&path).map_err(|e| {
                            Diagnostic::error(
                                format!("cannot read spectrum file \"{}\": {e}", path.display()),
                                Some(f.value_span),
                            )
                        })?;
                        let s = Spectrum::parse_spd(&text).map_err(|m| {
                            Diagnostic::error(
                                format!("invalid spectrum file \"{}\": {m}", path.display()),
                                Some(f.value_span),
                            )
                        })?;
                        (name, Value::Spectrum(s), f.value_span)
                    }
                    _ => {
                        return Err(Diagnostic::error(
                            "<spectrum> requires either a \"value\" or a \"filename\" attribute (but not both)",
                            Some(start_tag),
                        ))
                    }
                }
            }
            _ => {
                // "transform"
                check(&["name"], &["name"])?;
                let name = name_of(attrs)?;
                let m = self.transform_children(node, file)?;
                (name, Value::Transform(m), start_tag)
            }
        };
        Ok(Property {
            name,
            value,
            span,
            value_span,
        })
    }

    fn transform_children(&mut self, node: Node, file: FileId) -> PResult<DMat4> {
        let mut m = DMat4::IDENTITY;
        for child in node.children().filter(|c| c.is_element()) {
            let tag = child.tag_name().name();
            let start_tag = start_tag_span(child, file);
            let attrs = self.attrs(child, file)?;
            no_element_children(child, tag, file)?;
            let check = |allowed: &[&str], required: &[&str]| {
                check_attrs(child, tag, &attrs, allowed, required, start_tag)
            };
            let t = match tag {
                "translate" => {
                    check(&["value", "x", "y", "z"], &[])?;
                    transform::translate(vec3_attr(tag, &attrs, start_tag, Some(0.0))?.0)
                }
                "scale" => {
                    check(&["value", "x", "y", "z"], &[])?;
                    transform::scale(vec3_attr(tag, &attrs, start_tag, Some(1.0))?.0)
                }
                "rotate" => {
                    check(&["value", "x", "y", "z", "angle"], &["angle"])?;
                    let (axis, aspan) = vec3_attr(tag, &attrs, start_tag, Some(0.0))?;
                    if axis == DVec3::ZERO {
                        return Err(Diagnostic::error(
                            "rotation axis cannot be zero",
                            Some(aspan),
                        ));
                    }
                    let a = get(&attrs, "angle").ok_or_else(|| missing("angle", tag, start_tag))?;
                    let angle = parse_f64(&a.value).ok_or_else(|| {
                        Diagnostic::error(
                            format!("could not parse angle value \"{}\"", a.value),
                            Some(a.value_span),
                        )
                    })?;
                    transform::rotate(axis, angle)
                }
                "lookat" => {
                    check(&["origin", "target", "up"], &["origin", "target"])?;
                    let vec = |n: &str| -> PResult<Option<DVec3>> {
                        match get(&attrs, n) {
                            None => Ok(None),
                            Some(a) => {
                                let f = floats(&a.value, a.value_span, tag)?;
                                match f.as_slice() {
                                    [x, y, z] => Ok(Some(DVec3::new(*x, *y, *z))),
                                    _ => Err(Diagnostic::error(
                                        format!(
                                            "\"{n}\" of <lookat> requires three values, found {}",
                                            f.len()
                                        ),
                                        Some(a.value_span),
                                    )),
                                }
                            }
                        }
                    };
                    let origin = vec("origin")?.ok_or_else(|| missing("origin", tag, start_tag))?;
                    let target = vec("target")?.ok_or_else(|| missing("target", tag, start_tag))?;
                    let up = vec("up")?;
                    transform::look_at(origin, target, up).ok_or_else(|| {
                        Diagnostic::error(
                            "invalid lookat transformation (origin equals target, or up is parallel to the view direction)",
                            Some(start_tag),
                        )
                    })?
                }
                "matrix" => {
                    check(&["value"], &["value"])?;
                    let a = get(&attrs, "value").ok_or_else(|| missing("value", tag, start_tag))?;
                    let f = floats(&a.value, a.value_span, tag)?;
                    transform::from_row_major(&f).ok_or_else(|| {
                        Diagnostic::error(
                            format!("<matrix> requires 9 or 16 values, found {}", f.len()),
                            Some(a.value_span),
                        )
                    })?
                }
                _ => {
                    return Err(Diagnostic::error(
                        format!("unexpected <{tag}> inside <transform>"),
                        Some(tag_name_span(child, file)),
                    )
                    .with_note("supported: translate, rotate, scale, lookat, matrix"))
                }
            };
            m = t * m;
        }
        Ok(m)
    }

    /// Resolves references, checks cycles and unused parameters, and packages the result.
    fn finish(mut self, root: Option<ObjectId>) -> LoadResult {
        // Resolve `<ref>` placeholders.
        for oi in 0..self.objects.len() {
            let mut kids = std::mem::take(&mut self.objects[oi].children);
            kids.retain_mut(|c| {
                if c.object.0 < PENDING_BASE {
                    return true;
                }
                let k = (c.object.0 - PENDING_BASE) as usize;
                let Some(pr) = self.pending.get(k) else {
                    return false;
                };
                match self.ids.get(&pr.id) {
                    Some(&(target, _)) => {
                        c.object = target;
                        true
                    }
                    None => {
                        self.diags.push(
                            Diagnostic::error(
                                format!("unresolved reference to id \"{}\"", pr.id),
                                Some(pr.id_span),
                            )
                            .with_note(format!("make sure an object with id=\"{}\" exists", pr.id)),
                        );
                        false
                    }
                }
            });
            self.objects[oi].children = kids;
        }
        self.check_cycles();
        for p in self.params.iter().filter(|p| p.external && !p.used) {
            self.diags.push(Diagnostic::warning(
                format!("unused parameter -D {}={}", p.name, p.value),
                None,
            ));
        }
        let failed = self.diags.iter().any(|d| d.is_error());
        match root {
            Some(root) if !failed => Ok((
                SceneDesc {
                    objects: self.objects,
                    root,
                    sources: self.sources,
                    search: self.search,
                    ids: self.ids.into_iter().map(|(k, (o, _))| (k, o)).collect(),
                },
                self.diags,
            )),
            _ => {
                if !failed {
                    self.diags
                        .push(Diagnostic::error("no scene could be loaded", None));
                }
                Err(LoadError {
                    diagnostics: self.diags,
                    sources: self.sources,
                })
            }
        }
    }

    /// Reports reference cycles (`a` contains a reference to `a`, directly or indirectly), which
    /// would make the object graph infinite.
    fn check_cycles(&mut self) {
        let n = self.objects.len();
        // 0 = unvisited, 1 = on the stack, 2 = done.
        let mut state = vec![0u8; n];
        let mut reported = false;
        for start in 0..n {
            if state[start] != 0 || reported {
                continue;
            }
            // Iterative DFS: (object, next child index).
            let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
            state[start] = 1;
            while let Some(&mut (o, ref mut next)) = stack.last_mut() {
                let kids = &self.objects[o].children;
                if *next < kids.len() {
                    let c = kids[*next].object.0 as usize;
                    let via = kids[*next].span;
                    *next += 1;
                    if c >= n {
                        continue;
                    }
                    if state[c] == 1 {
                        let pos = stack.iter().position(|&(s, _)| s == c).unwrap_or(0);
                        let names: Vec<String> = stack[pos..]
                            .iter()
                            .map(|&(s, _)| self.describe(s))
                            .chain(std::iter::once(self.describe(c)))
                            .collect();
                        self.diags.push(Diagnostic::error(
                            format!("circular reference: {}", names.join(" -> ")),
                            Some(via),
                        ));
                        reported = true;
                        break;
                    }
                    if state[c] == 0 {
                        state[c] = 1;
                        stack.push((c, 0));
                    }
                } else {
                    state[o] = 2;
                    stack.pop();
                }
            }
        }
    }

    fn describe(&self, o: usize) -> String {
        let obj = &self.objects[o];
        match &obj.id {
            Some(id) => format!("\"{id}\""),
            None => format!("<{} type=\"{}\">", obj.class.tag(), obj.type_name),
        }
    }
}

fn get<'b, 'a>(attrs: &'b [Attr<'a>], name: &str) -> Option<&'b Attr<'a>> {
    attrs.iter().find(|a| a.name == name)
}

fn missing(attr: &str, tag: &str, span: Span) -> Diagnostic {
    Diagnostic::error(
        format!("missing required attribute \"{attr}\" in <{tag}>"),
        Some(span),
    )
}

/// Checks that all attributes are in `allowed` and all of `required` are present.
fn check_attrs(
    _node: Node,
    tag: &str,
    attrs: &[Attr],
    allowed: &[&str],
    required: &[&str],
    start_tag: Span,
) -> PResult<()> {
    for a in attrs {
        if !allowed.contains(&a.name) {
            return Err(Diagnostic::error(
                format!("unexpected attribute \"{}\" in <{tag}>", a.name),
                Some(a.name_span),
            )
            .with_note(format!("allowed attributes: {}", allowed.join(", "))));
        }
    }
    for r in required {
        if get(attrs, r).is_none() {
            return Err(missing(r, tag, start_tag));
        }
    }
    Ok(())
}

fn no_element_children(node: Node, tag: &str, file: FileId) -> PResult<()> {
    if let Some(c) = node.children().find(|c| c.is_element()) {
        return Err(Diagnostic::error(
            format!("<{}> cannot occur inside <{tag}>", c.tag_name().name()),
            Some(start_tag_span(c, file)),
        ));
    }
    Ok(())
}

/// Parses a comma/whitespace separated list of floats.
fn floats(s: &str, span: Span, tag: &str) -> PResult<Vec<f64>> {
    tokenize(s)
        .into_iter()
        .map(|t| {
            parse_f64(t).ok_or_else(|| {
                Diagnostic::error(
                    format!("could not parse float value \"{t}\" in <{tag}>"),
                    Some(span),
                )
            })
        })
        .collect()
}

/// A 3-vector from `value="x, y, z"` (or one value for all three) or from `x=`, `y=`, `z=`.
/// With `default == None` (point, vector) all of x, y, z are required; otherwise missing components
/// take the default (translate: 0, scale: 1, rotate axis: 0).
fn vec3_attr(
    tag: &str,
    attrs: &[Attr],
    start_tag: Span,
    default: Option<f64>,
) -> PResult<(DVec3, Span)> {
    let comps = [get(attrs, "x"), get(attrs, "y"), get(attrs, "z")];
    if let Some(v) = get(attrs, "value") {
        if let Some(c) = comps.iter().flatten().next() {
            return Err(Diagnostic::error(
                format!("<{tag}> cannot mix \"value\" with \"x\"/\"y\"/\"z\""),
                Some(c.name_span),
            ));
        }
        let f = floats(&v.value, v.value_span, tag)?;
        return match f.as_slice() {
            [a] => Ok((DVec3::splat(*a), v.value_span)),
            [x, y, z] => Ok((DVec3::new(*x, *y, *z), v.value_span)),
            _ => Err(Diagnostic::error(
                format!(
                    "\"value\" of <{tag}> must have 1 or 3 components, found {}",
                    f.len()
                ),
                Some(v.value_span),
            )),
        };
    }
    let mut out = [0.0; 3];
    let mut first_span = None;
    for (i, (c, n)) in comps.iter().zip(["x", "y", "z"]).enumerate() {
        match (c, default) {
            (Some(a), _) => {
                first_span.get_or_insert(a.value_span);
                out[i] = parse_f64(&a.value).ok_or_else(|| {
                    Diagnostic::error(
                        format!("could not parse float value \"{}\" in <{tag}>", a.value),
                        Some(a.value_span),
                    )
                })?;
            }
            (None, Some(d)) => out[i] = d,
            (None, None) => return Err(missing(n, tag, start_tag)),
        }
    }
    Ok((DVec3::from_array(out), first_span.unwrap_or(start_tag)))
}

/// The whole element (start tag to end tag).
fn element_span(node: Node, file: FileId) -> Span {
    Span::new(file, node.range())
}

/// Span of the element's tag name (after `<`).
fn tag_name_span(node: Node, file: FileId) -> Span {
    let r = node.range();
    let text = node.document().input_text();
    let start = (r.start + 1).min(text.len());
    let end = text
        .get(start..)
        .and_then(|s| s.find(|c: char| c.is_whitespace() || c == '/' || c == '>'))
        .map_or(start, |i| start + i);
    Span::new(file, start..end)
}

/// Span of the start tag `<tag attr="...">` (or the whole empty-element tag).
fn start_tag_span(node: Node, file: FileId) -> Span {
    let r = node.range();
    let text = node.document().input_text();
    let after_attrs = node
        .attributes()
        .map(|a| a.range().end)
        .max()
        .unwrap_or_else(|| tag_name_span(node, file).end as usize)
        .max(r.start);
    let end = text
        .get(after_attrs..r.end.min(text.len()))
        .and_then(|s| s.find('>'))
        .map_or(r.end, |i| after_attrs + i + 1);
    Span::new(file, r.start..end)
}
