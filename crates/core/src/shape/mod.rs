//! Shape plugins: each reads its own properties into world-space geometry ([`ShapeGeometry`]);
//! [`SHAPES`] maps the XML names to them. The properties every shape shares (`to_world`,
//! `flip_normals`, its nested BSDF and area emitter) are read by the scene builder.
//!
//! - [`sphere`]: analytic, `center` and `radius` under a similarity `to_world`.
//! - [`mesh`]: triangle meshes from files (`obj`, `ply`, `serialized`) and Mitsuba's built-in
//!   `rectangle`, `cube` and `disk`, transformed to world space.

pub mod mesh;
pub mod sphere;

use crate::plugin::{BResult, BuildCtx, Registry};
use crate::scene::ShapeGeometry;
use bslc_scene::Props;

/// Reads a shape's own properties into world-space geometry under `to_world`.
pub(crate) type ShapeCtor = fn(&mut BuildCtx, &Props, &glam::DMat4) -> BResult<ShapeGeometry>;

/// The shape plugins, by XML `type=` name.
pub(crate) static SHAPES: Registry<ShapeCtor> = Registry::new(
    "shape",
    &[
        ("obj", mesh::obj),
        ("ply", mesh::ply),
        ("serialized", mesh::serialized),
        ("rectangle", mesh::rectangle),
        ("cube", mesh::cube),
        ("disk", mesh::disk),
        ("sphere", sphere::from_props),
    ],
);
