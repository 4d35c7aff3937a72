//! The Mitsuba XML front end alone (bslc-scene): parsing with `<include>`s and `$` substitution,
//! every diagnostic rendered, and the typed property accessors on every object.
#![no_main]

use bslc_scene::{load_file, ColorUse, ObjectId, PluginClass, Props};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (path, params) = bslc_fuzz::write_scene_files(data);
    match load_file(&path, &params) {
        Ok((scene, warnings)) => {
            for w in &warnings {
                let _ = w.render(&scene.sources);
            }
            for i in 0..scene.objects.len() {
                let id = ObjectId(i as u32);
                let p = Props::new(&scene, id);
                let mut names: Vec<String> = scene
                    .object(id)
                    .props
                    .iter()
                    .map(|p| p.name.clone())
                    .collect();
                names.push("absent".into());
                for name in &names {
                    let _ = p.float(name);
                    let _ = p.int(name);
                    let _ = p.bool(name);
                    let _ = p.string(name);
                    let _ = p.rgb_as(name, ColorUse::Emission);
                    let _ = p.rgb_as(name, ColorUse::Unbounded);
                    let _ = p.point(name);
                    let _ = p.vector(name);
                    let _ = p.transform(name);
                    let _ = p.rgb_or_texture(name);
                    let _ = p.float_or_texture(name);
                    let _ = p.float_required(name).map_err(|d| d.render(&scene.sources));
                    if let Some(prop) = scene.object(id).prop(name) {
                        let _ = scene.resolve_path(prop.value_span, "x.obj");
                    }
                }
                for c in PluginClass::ALL {
                    let _ = p.children_of_class(c);
                }
                for d in p.unused() {
                    let _ = d.render(&scene.sources);
                }
            }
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
