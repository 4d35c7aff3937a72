//! Mitsuba's serialized mesh format (zlib-compressed shapes and an offset table).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // The first byte picks the shape index (most files have one or a few shapes).
    let (index, bytes) = match data.split_first() {
        Some((i, rest)) => (u32::from(*i % 4), rest),
        None => (0, data),
    };
    if let Ok(mut m) = bslc_meshio::parse_serialized(Path::new("fuzz.serialized"), bytes, index) {
        let _ = m.validate(Path::new("fuzz.serialized"));
        let _ = m.bbox();
    }
});
