//! Wavefront OBJ parsing (bslc-meshio), then the mesh checks the renderer relies on.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let flip = data.first().is_some_and(|b| b & 1 == 1);
    if let Ok(mut m) = bslc_meshio::parse_obj(Path::new("fuzz.obj"), data, flip) {
        let _ = m.validate(Path::new("fuzz.obj"));
        let _ = m.bbox();
    }
});
