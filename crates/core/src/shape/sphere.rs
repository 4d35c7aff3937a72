//! `sphere`: `center` (default origin) and `radius` (default 1), both under `to_world`, which
//! must be a similarity (the radius scales with it).

use crate::plugin::{BResult, BuildCtx};
use crate::scene::ShapeGeometry;
use bslc_scene::{Diagnostic, Props};

pub(crate) fn from_props(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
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
            p.property("radius")
                .map(|x| x.value_span)
                .or(Some(p.object().span)),
        ));
    }
    Ok(ShapeGeometry::Sphere {
        center: center.as_vec3(),
        radius: radius as f32,
    })
}
