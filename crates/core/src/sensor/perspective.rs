//! `perspective`: a pinhole camera with Mitsuba's field of view: `fov` along `fov_axis` (x, y,
//! diagonal, smaller, larger; default x), or else a 35 mm-equivalent `focal_length` (default
//! 50mm) over the diagonal; `near_clip`, `far_clip` and `to_world`. Thin-lens properties are
//! read and ignored. The nested film and sampler are read after the sensor's own properties.

use super::{SensorParts, FILMS, SAMPLERS};
use crate::camera::{Camera, FovAxis};
use crate::film::Filter;
use crate::plugin::{BResult, BuildCtx};
use bslc_scene::{Diagnostic, PluginClass, Props};

pub(crate) fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<SensorParts> {
    let to_world = p.transform_or("to_world", glam::DMat4::IDENTITY)?;
    // Mitsuba's default is `focal_length` = 50mm (not a fixed fov), spanning the diagonal.
    let fov = match p.float("fov")? {
        Some(f) => f,
        None => {
            let fl = p.string("focal_length")?.unwrap_or("50mm");
            // Mitsuba: a 35 mm-equivalent focal length over the diagonal of a 36×24 mm frame.
            let mm: f64 = fl.trim_end_matches("mm").trim().parse().map_err(|_| {
                Diagnostic::error(
                    format!("invalid focal_length '{fl}'"),
                    p.property("focal_length").map(|x| x.value_span),
                )
            })?;
            let diag = (36.0f64 * 36.0 + 24.0 * 24.0).sqrt();
            (2.0 * (diag / (2.0 * mm)).atan()).to_degrees()
        }
    };
    let axis_name = if p.float("fov").ok().flatten().is_some() || p.string("fov_axis")?.is_some() {
        p.string_or("fov_axis", "x")?.to_string()
    } else {
        "diagonal".to_string()
    };
    let Some(fov_axis) = FovAxis::parse(&axis_name) else {
        return Err(Diagnostic::error(
            format!("invalid fov_axis '{axis_name}' (expected x, y, diagonal, smaller or larger)"),
            p.property("fov_axis").map(|x| x.value_span),
        ));
    };
    if !(fov > 0.0 && fov < 180.0) {
        return Err(Diagnostic::error(
            format!("fov must be in (0, 180), got {fov}"),
            p.property("fov").map(|x| x.value_span),
        ));
    }
    let near_clip = p.float_or("near_clip", 1e-2)? as f32;
    let far_clip = p.float_or("far_clip", 1e4)? as f32;
    // Properties of thin-lens cameras that a pinhole ignores (Mitsuba accepts them too).
    let _ = p.float("focus_distance")?;
    let _ = p.float("principal_point_offset_x")?;
    let _ = p.float("principal_point_offset_y")?;
    let film = p.children_of_class(PluginClass::Film).first().copied();
    let sampler = p.children_of_class(PluginClass::Sampler).first().copied();
    // The sensor's own unused properties are reported before those of its children.
    ctx.finish(p);
    let (width, height, filter) = match film {
        Some(f) => super::read(ctx, &FILMS, f, |c, ctx, p| c(ctx, p))?,
        None => (768, 576, Filter::Gaussian { stddev: 0.5 }),
    };
    let spp = match sampler {
        Some(s) => super::read(ctx, &SAMPLERS, s, |c, ctx, p| c(ctx, p))?,
        None => 4,
    };
    let m = to_world.as_mat4();
    Ok(SensorParts {
        camera: Camera::new(m, fov as f32, fov_axis, width, height, near_clip, far_clip),
        filter,
        spp,
    })
}
