//! Stanford PLY parsing, ascii and binary (bslc-meshio), then the mesh checks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut m) = bslc_meshio::parse_ply(Path::new("fuzz.ply"), data) {
        let _ = m.validate(Path::new("fuzz.ply"));
        let _ = m.bbox();
    }
});
