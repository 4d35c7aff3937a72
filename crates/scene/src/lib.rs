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
//!
//! Typical use by the core crate:
//! ```
//! use bslc_scene::{load_str, ColorUse, PluginClass, Props, RgbOrTexture};
//! use std::path::Path;
//!
//! let xml = r#"<scene version="3.0.0">
//!     <default name="spp" value="16"/>
//!     <bsdf type="roughconductor" id="metal">
//!         <float name="alpha" value="0.1"/>
//!         <spectrum name="eta" value="400:0.2, 550:0.5, 700:1.8"/>
//!     </bsdf>
//!     <shape type="sphere">
//!         <ref id="metal"/>
//!         <emitter type="area"><rgb name="radiance" value="$spp"/></emitter>
//!     </shape>
//! </scene>"#;
//! let (scene, warnings) = load_str(xml, Path::new("scene.xml"), &[]).map_err(|e| e.render()).unwrap();
//! assert!(warnings.is_empty());
//! let root = Props::new(&scene, scene.root);
//! for shape in root.children_of_class(PluginClass::Shape) {
//!     let sp = Props::new(&scene, shape);
//!     let bsdf = sp.children_of_class(PluginClass::Bsdf)[0];
//!     let bp = Props::new(&scene, bsdf);
//!     assert_eq!(bp.type_name(), "roughconductor");
//!     assert_eq!(bp.float_required("alpha").unwrap(), 0.1);
//!     let eta = bp.rgb_as("eta", ColorUse::Unbounded).unwrap().unwrap();
//!     assert!((eta[0] - 1.22894).abs() < 1e-4); // Mitsuba 3.9.1: 1.2289421558380127
//!     // Every property never read becomes a warning ("unused property ... of roughconductor").
//!     assert!(bp.unused().is_empty());
//!     let em = sp.children_of_class(PluginClass::Emitter)[0];
//!     let ep = Props::new(&scene, em);
//!     let radiance = ep.rgb_or_texture_as("radiance", ColorUse::Emission).unwrap();
//!     assert_eq!(radiance, Some(RgbOrTexture::Rgb([16.0; 3])));
//!     // Errors point at the source: "scene.xml:4:9: error: roughconductor: missing required ..."
//!     let err = bp.float_required("beta").unwrap_err();
//!     assert!(err.render(&scene.sources).starts_with("scene.xml:3:5: error:"));
//! }
//! ```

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
