//! The whole scene front end (bslc-core's build_scene): XML with includes and `$` substitution,
//! plugins, referenced meshes (OBJ, PLY) and textures, BVH construction. The parts of an input
//! are split as in `bslc_fuzz::PARTS`.
#![no_main]

use bslc_core::{build_scene, BuildOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (path, params) = bslc_fuzz::write_scene_files(data);
    // A small resolution keeps the camera cheap whatever the scene asks for.
    let opts = BuildOptions {
        strict: false,
        resolution: Some((8, 8)),
    };
    if let Err(e) = build_scene(&path, &params, &opts) {
        assert!(!e.message.is_empty(), "a failed build without a message");
    }
});
