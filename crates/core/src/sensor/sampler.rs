//! Samplers: `sample_count` (default 4, positive). bslc renders with its own independent
//! sampler whatever the type (a warning names the others); `seed`, `jitter` and `dimension` are
//! read and ignored (the render's seed comes from the command line).

use crate::plugin::{BResult, BuildCtx};
use bslc_scene::{Diagnostic, Props};

pub(crate) fn from_props(ctx: &mut BuildCtx, p: &Props) -> BResult<u32> {
    let o = p.object();
    if o.type_name != "independent" {
        ctx.warnings.push(Diagnostic::warning(
            format!(
                "sampler '{}' is rendered with bslc's independent sampler",
                o.type_name
            ),
            Some(o.type_span),
        ));
    }
    let n = p.int_or("sample_count", 4)?;
    let _ = p.int("seed")?;
    let _ = p.bool("jitter")?;
    let _ = p.int("dimension")?;
    if n <= 0 {
        return Err(Diagnostic::error(
            format!("sample_count must be positive, got {n}"),
            p.property("sample_count").map(|x| x.value_span),
        ));
    }
    Ok(n as u32)
}
