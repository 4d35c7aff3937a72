//! The Mitsuba XML front end alone (bslc-scene): parsing with `<include>`s and `$` substitution,
//! every diagnostic rendered, and the typed property accessors on every object.
#![no_main]

use bslc_scene::load_file;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (path, params) = bslc_fuzz::write_scene_files(data);
    match load_file(&path, &params) {
        Ok((scene, warnings)) => {
            for w in &warnings {
                let _ = w.render(&scene.sources);
            }
            bslc_fuzz::accessors::exercise(&scene);
        }
        Err(e) => {
            assert!(
                e.errors().next().is_some(),
                "a failed load without an error"
            );
            let _ = e.render();
        }
    }
});
