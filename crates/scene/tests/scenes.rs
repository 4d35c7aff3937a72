//! Loads every bundled copy of the project's shared scene XMLs and checks their structure against
//! what the files say (and, for transforms and spectra, against values computed with Mitsuba 3.9.1).

use bslc_scene::{
    load_file, ColorUse, ObjectId, PluginClass, Props, RgbOrTexture, SceneDesc, Value,
};
use glam::DMat4;
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

fn load(rel: &str, params: &[(&str, &str)]) -> SceneDesc {
    let params: Vec<(String, String)> = params
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    match load_file(&data(rel), &params) {
        Ok((scene, warnings)) => {
            assert!(
                warnings.is_empty(),
                "{rel}: unexpected warnings:\n{}",
                bslc_scene::render_all(&warnings, &scene.sources)
            );
            scene
        }
        Err(e) => panic!("{rel} failed to load:\n{}", e.render()),
    }
}

fn xml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            xml_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "xml") {
            out.push(p);
        }
    }
}

fn root_children(s: &SceneDesc, class: PluginClass) -> Vec<ObjectId> {
    s.object(s.root)
        .child_ids()
        .filter(|&c| s.object(c).class == class)
        .collect()
}

fn assert_mat(m: DMat4, rows: [[f64; 4]; 4], tol: f64) {
    for (i, row) in rows.iter().enumerate() {
        for (j, want) in row.iter().enumerate() {
            let got = m.col(j)[i];
            assert!(
                (got - want).abs() <= tol,
                "m[{i}][{j}] = {got}, want {want}"
            );
        }
    }
}

fn assert_rgb(got: [f64; 3], want: [f64; 3]) {
    for i in 0..3 {
        let tol = 1e-4 * want[i].abs().max(1e-3);
        assert!(
            (got[i] - want[i]).abs() <= tol,
            "got {got:?}, want {want:?}"
        );
    }
}

/// Every scene XML parses without errors or warnings. Files in `fragments/` folders are only
/// meaningful when included (they reference ids defined by the including file) and are covered
/// through their including scenes; the number of files is pinned so a lost copy is noticed.
#[test]
fn all_shared_scenes_parse() {
    let mut files = Vec::new();
    xml_files(&data(""), &mut files);
    let (fragments, scenes): (Vec<_>, Vec<_>) = files
        .iter()
        .partition(|p| p.components().any(|c| c.as_os_str() == "fragments"));
    assert_eq!(scenes.len(), 33, "{scenes:?}");
    assert_eq!(fragments.len(), 7);
    for f in scenes {
        let rel = f
            .strip_prefix(data(""))
            .unwrap()
            .to_string_lossy()
            .to_string();
        let s = load(&rel, &[]);
        assert_eq!(s.object(s.root).class, PluginClass::Scene, "{rel}");
        assert!(
            !root_children(&s, PluginClass::Shape).is_empty()
                || !root_children(&s, PluginClass::Bsdf).is_empty(),
            "{rel}: no shapes or bsdfs"
        );
    }
}

#[test]
fn cbox_rgb_structure_includes_and_ref_sharing() {
    let s = load("mitsuba3-cbox/cbox-rgb.xml", &[]);
    assert_eq!(root_children(&s, PluginClass::Integrator).len(), 1);
    assert_eq!(root_children(&s, PluginClass::Sensor).len(), 1);
    assert_eq!(root_children(&s, PluginClass::Bsdf).len(), 5);
    assert_eq!(root_children(&s, PluginClass::Shape).len(), 8);
    assert_eq!(root_children(&s, PluginClass::Emitter).len(), 1);

    // Shared BSDF: the floor, ceiling and back wall reference the same object.
    let white = s.find_id("white").unwrap();
    let shapes = root_children(&s, PluginClass::Shape);
    let users = shapes
        .iter()
        .filter(|&&sh| s.object(sh).child_ids().any(|c| c == white))
        .count();
    assert_eq!(users, 3);
    let lum = s.object(shapes[0]);
    let kids: Vec<_> = lum.child_ids().collect();
    assert_eq!(
        kids,
        vec![
            s.find_id("light").unwrap(),
            s.find_id("area-emitter").unwrap()
        ]
    );
    assert!(lum.children.iter().all(|c| c.is_ref));

    // The luminaire comes from fragments/shapes.xml, line 3 column 5.
    let (path, line, col) = s.sources.line_col(lum.span);
    assert!(path.ends_with("fragments/shapes.xml"), "{path:?}");
    assert_eq!((line, col), (3, 5));

    // Sensor: lookat(origin 278,273,-800 -> +z, up +y) = pure translation (Mitsuba 3.9.1 gives the
    // same matrix via mi.traverse on this sensor).
    let sensor = root_children(&s, PluginClass::Sensor)[0];
    let p = Props::new(&s, sensor);
    assert_mat(
        p.transform_or("to_world", DMat4::IDENTITY).unwrap(),
        [
            [1.0, 0.0, 0.0, 278.0],
            [0.0, 1.0, 0.0, 273.0],
            [0.0, 0.0, 1.0, -800.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        1e-12,
    );
    assert_eq!(p.float("fov").unwrap(), Some(39.3077));
    assert_eq!(p.string("fov_axis").unwrap(), Some("smaller"));
    let film = p.children_of_class(PluginClass::Film);
    assert_eq!(film.len(), 1);
    let fp = Props::new(&s, film[0]);
    assert_eq!(fp.int("width").unwrap(), Some(256));
    assert_eq!(
        s.object(fp.children_of_class(PluginClass::RFilter)[0])
            .type_name,
        "box"
    );

    let red = Props::new(&s, s.find_id("red").unwrap());
    assert_eq!(
        red.rgb("reflectance").unwrap(),
        Some([0.570068, 0.0430135, 0.0443706])
    );
}

#[test]
fn defaults_and_parameter_overrides() {
    let spp = |s: &SceneDesc| {
        let sensor = root_children(s, PluginClass::Sensor)[0];
        let sampler = Props::new(s, sensor).children_of_class(PluginClass::Sampler)[0];
        Props::new(s, sampler).int("sample_count").unwrap()
    };
    let s = load("mitsuba3-cbox/cbox.xml", &[]);
    assert_eq!(spp(&s), Some(128));
    let s = load(
        "mitsuba3-cbox/cbox.xml",
        &[("spp", "16"), ("max_depth", "3")],
    );
    assert_eq!(spp(&s), Some(16));
    let integ = root_children(&s, PluginClass::Integrator)[0];
    assert_eq!(Props::new(&s, integ).int("max_depth").unwrap(), Some(3));

    // `type="$integrator"` in a nested integrator (bsdf_spheres tests use the moment wrapper).
    let rel = "mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_arealight_path.xml";
    let inner = |s: &SceneDesc| {
        let outer = root_children(s, PluginClass::Integrator)[0];
        assert_eq!(s.object(outer).type_name, "moment");
        s.object(s.object(outer).children[0].object).clone()
    };
    assert_eq!(inner(&load(rel, &[])).type_name, "path");
    let s = load(rel, &[("integrator", "direct")]);
    let obj = inner(&s);
    assert_eq!(obj.type_name, "direct");
    // The type span points at the attribute value in the included fragment.
    assert_eq!(s.sources.snippet(obj.type_span), "$integrator");
}

#[test]
fn cbox_spectral_conversion_matches_mitsuba() {
    // Reference: Mitsuba 3.9.1 scalar_rgb, mi.load_file on this scene, mi.traverse values
    // (box.reflectance.value, red..., the area emitter's radiance.value).
    let s = load("mitsuba3-cbox/cbox-spectral.xml", &[]);
    let refl = |id: &str| {
        Props::new(&s, s.find_id(id).unwrap())
            .rgb("reflectance")
            .unwrap()
            .unwrap()
    };
    assert_rgb(
        refl("box"),
        [0.7350130081176758, 0.7356246113777161, 0.7362643480300903],
    );
    assert_rgb(
        refl("red"),
        [
            0.49132004380226135,
            0.04922810569405556,
            0.05092189833521843,
        ],
    );
    assert_rgb(
        refl("green"),
        [0.06828253716230392, 0.39776018261909485, 0.0862908735871315],
    );
    assert_rgb(
        refl("light"),
        [0.7763667702674866, 0.7798100113868713, 0.776029109954834],
    );
    let em = Props::new(&s, s.find_id("area-emitter").unwrap());
    assert_rgb(
        em.rgb_as("radiance", ColorUse::Emission).unwrap().unwrap(),
        [20.71083641052246, 10.854634284973145, 2.7711520195007324],
    );
    assert!(matches!(
        s.object(s.find_id("red").unwrap())
            .prop("reflectance")
            .unwrap()
            .value,
        Value::Spectrum(_)
    ));
}

#[test]
fn textures_rotations_and_path_entries() {
    let s = load("bitterli-veach-ajar/scene_v3.xml", &[]);
    let floor = s.find_id("FloorBSDF").unwrap();
    let inner = Props::new(&s, floor).children_of_class(PluginClass::Bsdf)[0];
    let p = Props::new(&s, inner);
    let Some(RgbOrTexture::Texture(tex)) = p.rgb_or_texture("specular_reflectance").unwrap() else {
        panic!("expected a texture");
    };
    let tp = Props::new(&s, tex);
    assert_eq!(tp.object().type_name, "checkerboard");
    assert_mat(
        tp.transform_required("to_uv").unwrap(),
        [
            [20.0, 0.0, 0.0, 0.0],
            [0.0, 80.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        0.0,
    );
    assert_eq!(
        p.rgb_as("eta", ColorUse::Unbounded).unwrap(),
        Some([1.65746, 0.880369, 0.521229])
    );

    // receiver-plane: <scale value="20, 3, 1"/><rotate y 180/><rotate x 90/>. Reference rows from
    // Mitsuba 3.9.1: (T.rotate([1,0,0],90) @ T.rotate([0,1,0],180) @ T.scale([20,3,1])).matrix with
    // T = mi.ScalarTransform4d (double precision), i.e. later elements left-multiply.
    let s = load(
        "mitsuba3-data-tests/tests/scenes/various_emitters/test_various_emitters_ptracer.xml",
        &[],
    );
    let plane = s.find_id("receiver-plane").unwrap();
    let m = Props::new(&s, plane)
        .transform_required("to_world")
        .unwrap();
    assert_mat(
        m,
        [
            [-20.0, 0.0, 1.2246467991473515e-16, 0.0],
            [2.449293598294703e-15, 1.8369701987210272e-16, 1.0, 0.0],
            [-1.4997597826618534e-31, 3.0, -6.123233995736757e-17, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        1e-14,
    );
    let back = s.find_id("backsplash-plane").unwrap();
    let m = Props::new(&s, back).transform_required("to_world").unwrap();
    // scale(20,3,1), rotate y 180 (x -> -x, z -> -z), translate z=3.
    assert_mat(
        m,
        [
            [-20.0, 0.0, 0.0, 0.0],
            [0.0, 3.0, 0.0, 0.0],
            [0.0, 0.0, -1.0, 3.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        1e-14,
    );
    // The <path> entry is part of the search path of the file.
    let dirs = s.search_path(s.object(plane).span.file);
    assert!(dirs.iter().any(|d| d.ends_with("common")), "{dirs:?}");
}
