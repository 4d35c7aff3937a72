//! Every typed `Props` accessor of bslc-scene on every object of a loaded scene: the shared body
//! of the mutation test (tests/fuzz.rs) and of the `scene_xml` fuzz target (fuzz/src/lib.rs
//! includes this file by path), so both exercise the same calls. Results are dropped: only
//! panics matter.

use bslc_scene::{ColorUse, ObjectId, PluginClass, Props, SceneDesc};

/// Calls every accessor on every object with the names of its properties and children plus an
/// absent one, and renders every diagnostic; returns how many float lookups succeeded.
pub fn exercise(scene: &SceneDesc) -> usize {
    let mut n = 0;
    for i in 0..scene.objects.len() {
        let id = ObjectId(i as u32);
        let p = Props::new(scene, id);
        let mut names: Vec<String> = scene
            .object(id)
            .props
            .iter()
            .map(|p| p.name.clone())
            .collect();
        names.extend(
            scene
                .object(id)
                .children
                .iter()
                .filter_map(|c| c.name.clone()),
        );
        names.push("absent".into());
        for name in &names {
            let _ = p.float(name).map(|_| n += 1);
            let _ = p.int(name);
            let _ = p.bool(name);
            let _ = p.string(name);
            let _ = p.rgb(name);
            let _ = p.rgb_as(name, ColorUse::Emission);
            let _ = p.rgb_as(name, ColorUse::Unbounded);
            let _ = p.point(name);
            let _ = p.vector(name);
            let _ = p.transform(name);
            let _ = p.rgb_or_texture(name);
            let _ = p.float_or_texture(name);
            let _ = p.float_required(name).map_err(|d| d.render(&scene.sources));
            let _ = p.child(name);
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
    n
}
