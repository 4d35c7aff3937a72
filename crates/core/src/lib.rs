//! bslc-core: the renderer library (scene building, camera, film, integrators).
//!
//! # Conventions (binding for every module)
//! - **Directions** point away from the surface. `wo` is the *given* direction (toward the previous
//!   vertex of the subpath being traced) and `wi` the sampled one (pbrt's reading; Mitsuba and
//!   Tungsten swap the letters).
//! - **Transport mode**: radiance for camera subpaths, importance for light subpaths, passed
//!   explicitly to every BSDF call.
//! - **Measures**: pdfs are solid angle unless named `*_area`; conversions go through
//!   `pdf_area = pdf_solid_angle · |cos θ| / d²` only.
//! - **Subpath indices**: `s` light vertices, `t` camera vertices, path length `s + t − 1` edges.
//! - **Colour**: linear Rec.709 RGB (`f32`), film sums in `f64`.
//! - **Determinism**: random streams are pure functions of (seed, pixel, pass) or (seed, pass,
//!   light-path index); tiles and splats are merged in a fixed order. Images are bit-identical on
//!   any thread count.

pub mod build;
pub mod camera;
pub mod film;
pub mod integrator;
pub mod light;
pub mod material;
pub mod memory;
pub mod output;
pub(crate) mod plugin;
pub mod sampler;
pub mod scene;
pub mod sensor;
pub mod shape;
pub mod texture;

pub use build::{build_scene, BuildError, BuildOptions, LoadedScene};
pub use scene::Scene;
