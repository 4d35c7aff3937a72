//! Triangle-mesh shapes: `obj` (`flip_tex_coords`, default true), `ply`, `serialized`
//! (`shape_index`), all from `filename`, and Mitsuba's built-in `rectangle`, `cube` and `disk`.
//! Every mesh reads `face_normals` and is transformed to world space (normals by the inverse
//! transpose); meshes without vertex normals get smooth ones unless `face_normals` is set.

use crate::plugin::{required_file, BResult, BuildCtx};
use crate::scene::{MeshShape, ShapeGeometry};
use bslc_math::{Vec2, Vec3};
use bslc_scene::{Diagnostic, Props};

/// A mesh loaded from `filename` by `load` (called with the resolved path).
fn from_file(
    p: &Props,
    load: impl FnOnce(&std::path::Path) -> BResult<Result<bslc_meshio::Mesh, bslc_meshio::MeshError>>,
) -> BResult<bslc_meshio::Mesh> {
    let (path, span) = required_file(p, "mesh file")?;
    load(&path)?.map_err(|e| Diagnostic::error(format!("cannot load mesh: {e}"), span))
}

/// World-space geometry of a loaded mesh, after the properties all meshes share.
fn finish(p: &Props, mesh: bslc_meshio::Mesh, to_world: &glam::DMat4) -> BResult<ShapeGeometry> {
    let face_normals = p.bool_or("face_normals", false)?;
    Ok(ShapeGeometry::Mesh(transform_mesh(
        mesh,
        to_world,
        face_normals,
    )))
}

pub(crate) fn obj(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
    let m = from_file(p, |path| {
        Ok(bslc_meshio::load_obj(
            path,
            p.bool_or("flip_tex_coords", true)?,
        ))
    })?;
    finish(p, m, to_world)
}

pub(crate) fn ply(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
    let m = from_file(p, |path| Ok(bslc_meshio::load_ply(path)))?;
    finish(p, m, to_world)
}

pub(crate) fn serialized(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
    let m = from_file(p, |path| {
        let index = p.int_or("shape_index", 0)?;
        if index < 0 {
            return Err(Diagnostic::error(
                "shape_index must be non-negative",
                p.property("shape_index").map(|x| x.value_span),
            ));
        }
        Ok(bslc_meshio::load_serialized(path, index as u32))
    })?;
    finish(p, m, to_world)
}

pub(crate) fn rectangle(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
    finish(p, bslc_meshio::shapes::rectangle(), to_world)
}

pub(crate) fn cube(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
    finish(p, bslc_meshio::shapes::cube(), to_world)
}

pub(crate) fn disk(
    _ctx: &mut BuildCtx,
    p: &Props,
    to_world: &glam::DMat4,
) -> BResult<ShapeGeometry> {
    finish(p, bslc_meshio::shapes::disk(64), to_world)
}

/// Applies `to_world` to a mesh (normals by the inverse transpose) and drops vertex normals when
/// `face_normals` is requested.
fn transform_mesh(
    mut m: bslc_meshio::Mesh,
    to_world: &glam::DMat4,
    face_normals: bool,
) -> MeshShape {
    // Mitsuba computes smooth vertex normals for meshes that have none, unless face_normals.
    if m.normals.is_none() && !face_normals {
        m.compute_vertex_normals();
    }
    let positions = m
        .positions
        .iter()
        .map(|&v| to_world.transform_point3(v.as_dvec3()).as_vec3())
        .collect();
    let normal_matrix = to_world.inverse().transpose();
    let normals = if face_normals {
        None
    } else {
        m.normals.map(|ns| {
            ns.iter()
                .map(|&n| {
                    normal_matrix
                        .transform_vector3(n.as_dvec3())
                        .normalize_or_zero()
                        .as_vec3()
                })
                .collect::<Vec<Vec3>>()
        })
    };
    let uvs: Option<Vec<Vec2>> = m.uvs;
    MeshShape {
        positions,
        normals,
        uvs,
        triangles: m.triangles,
    }
}
