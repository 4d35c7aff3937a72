//! Reconstruction filters: `box`, `tent` (`radius`, default 1) and `gaussian` (`stddev`,
//! default 0.5, Mitsuba's default filter).

use crate::film::Filter;
use crate::plugin::{BResult, BuildCtx};
use bslc_scene::Props;

pub(crate) fn box_filter(_ctx: &mut BuildCtx, _p: &Props) -> BResult<Filter> {
    Ok(Filter::Box)
}

pub(crate) fn tent(_ctx: &mut BuildCtx, p: &Props) -> BResult<Filter> {
    Ok(Filter::Tent {
        radius: p.float_or("radius", 1.0)? as f32,
    })
}

pub(crate) fn gaussian(_ctx: &mut BuildCtx, p: &Props) -> BResult<Filter> {
    Ok(Filter::Gaussian {
        stddev: p.float_or("stddev", 0.5)? as f32,
    })
}
