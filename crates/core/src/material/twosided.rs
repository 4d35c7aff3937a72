//! `twosided`: one nested non-transmissive BSDF used on both sides (Mitsuba refuses transmissive
//! BSDFs inside twosided, and bslc does not support different front and back BSDFs).

use super::{MaterialModel, BSDFS};
use crate::plugin::{BResult, BuildCtx};
use bslc_scene::{Diagnostic, ObjectId, PluginClass, Props};

/// The BSDF object nested in the `twosided` object `id`.
pub(crate) fn inner(ctx: &mut BuildCtx, id: ObjectId) -> BResult<ObjectId> {
    let desc = ctx.desc;
    let o = desc.object(id);
    let tp = Props::new(desc, id);
    let inner = tp.children_of_class(PluginClass::Bsdf);
    ctx.finish(&tp);
    match inner.as_slice() {
        [one] => {
            let io = desc.object(*one);
            if !BSDFS.contains(&io.type_name) || io.type_name == "twosided" {
                return Err(BSDFS.unsupported_without(
                    desc,
                    *one,
                    "bsdf inside twosided",
                    "twosided",
                ));
            }
            Ok(*one)
        }
        [] => Err(Diagnostic::error(
            "twosided needs a nested bsdf",
            Some(o.span),
        )),
        _ => Err(Diagnostic::error(
            "unsupported: twosided with different front and back BSDFs",
            Some(o.span),
        )),
    }
}

/// Checks the nested model of the `twosided` object `id`.
pub(crate) fn check(ctx: &BuildCtx, id: ObjectId, model: &MaterialModel) -> BResult<()> {
    if model.transmissive() {
        return Err(Diagnostic::error(
            "twosided: BSDFs with transmission cannot be nested",
            Some(ctx.desc.object(id).span),
        ));
    }
    Ok(())
}

/// The registry entry: `twosided` is unwrapped by `build_material` before any model is read, so
/// this runs only for a `twosided` where a model is expected.
pub(crate) fn from_props(_ctx: &mut BuildCtx, p: &Props) -> BResult<MaterialModel> {
    Err(p.error("twosided cannot be nested in twosided"))
}
