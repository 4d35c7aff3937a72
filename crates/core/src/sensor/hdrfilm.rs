//! `hdrfilm`: `width` × `height` (default 768 × 576, each in 1..=65536) and an optional nested
//! reconstruction filter (default gaussian, stddev 0.5). Its output-format properties are read
//! and ignored: bslc chooses the format from the output file name.

use super::RFILTERS;
use crate::film::Filter;
use crate::plugin::{BResult, BuildCtx};
use bslc_scene::{Diagnostic, PluginClass, Props};

pub(crate) fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<(u32, u32, Filter)> {
    let w = p.int_or("width", 768)?;
    let h = p.int_or("height", 576)?;
    for (name, v) in [("width", w), ("height", h)] {
        if v <= 0 || v > 1 << 16 {
            return Err(Diagnostic::error(
                format!("film {name} must be in 1..=65536, got {v}"),
                p.property(name)
                    .map(|x| x.value_span)
                    .or(Some(p.object().span)),
            ));
        }
    }
    for s in ["pixel_format", "component_format", "file_format"] {
        let _ = p.string(s)?;
    }
    for b in ["banner", "high_quality_edges", "sample_border"] {
        let _ = p.bool(b)?;
    }
    let mut filter = Filter::Gaussian { stddev: 0.5 };
    for c in p.children_of_class(PluginClass::RFilter) {
        filter = super::read(ctx, &RFILTERS, c, |f, ctx, p| f(ctx, p))?;
    }
    Ok((w as u32, h as u32, filter))
}
