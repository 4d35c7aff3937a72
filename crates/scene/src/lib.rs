//! `bslc-scene`: the Mitsuba 3 XML front end of bslc.
//!
//! Parses Mitsuba 3 scene files (format versions 2.x and 3.x) into a plain, renderer-independent
//! description ([`SceneDesc`]): an arena of plugin [`Object`]s with typed [`Property`] values, every
//! item carrying a source [`Span`] so that the core crate can report errors at the right
//! `file:line:col`. Handles `$param` substitution and `<default>`, `<include>`, `<path>`, `<ref>`,
//! `<alias>`, transforms (exactly as Mitsuba composes them) and spectra (converted to linear sRGB
//! exactly as Mitsuba 3's RGB variants do, see [`spectrum`]). [`Props`] gives typed, query-tracked
//! access to one object, mirroring Mitsuba's "unqueried property" warnings.
//!
//! This crate has no rendering dependencies so that it can be fuzzed in isolation.

mod cie_data;
pub mod diag;
pub mod ir;
pub mod parser;
pub mod props;
pub mod source;
pub mod spectrum;
pub mod transform;

pub use diag::{render_all, Diagnostic, Severity};
pub use ir::{Child, Object, ObjectId, PluginClass, Property, SceneDesc, Value};
pub use parser::{load_file, load_str, LoadError, LoadResult};
pub use props::{FloatOrTexture, Props, RgbOrTexture};
pub use source::{FileId, SourceMap, Span};
pub use spectrum::{ColorUse, Spectrum};
