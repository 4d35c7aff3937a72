//! Every bundled scene loads, or stops with a clear "unsupported: X"; the loadable ones render
//! with the ambient-occlusion integrator at a small resolution.

use bslc_core::integrator::ao::{AoIntegrator, AoMode};
use bslc_core::integrator::{render, Budget};
use bslc_core::{build_scene, BuildOptions};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

/// (scene file, None = loads, Some(substring of the error) = refused with that message).
const SCENES: &[(&str, Option<&str>)] = &[
    ("bitterli-cornell-box/scene_v3.xml", None),
    ("bitterli-veach-ajar/scene_v3.xml", None),
    ("bitterli-veach-mis/scene_v3.xml", None),
    ("mitsuba3-cbox/cbox-rgb.xml", None),
    ("mitsuba3-cbox/cbox-spectral.xml", None),
    ("mitsuba3-cbox/cbox.xml", None),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_arealight_path.xml", Some("texture file not found: 'textures/wood.jpg'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_bumpmap_path.xml", Some("unsupported: bsdf 'bumpmap'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_constant_path.xml", Some("texture file not found: 'textures/wood.jpg'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_envmap_path.xml", Some("texture file not found: 'textures/wood.jpg'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_normalmap_identity_roughconductor_path.xml", Some("unsupported: bsdf 'normalmap'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_normalmap_path.xml", Some("unsupported: bsdf 'normalmap'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_normalmap_roughconductor_path.xml", Some("unsupported: bsdf 'normalmap'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_pointlight_path.xml", Some("texture file not found: 'textures/wood.jpg'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughdielectric_path.xml", None),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughplastic_linear_path.xml", None),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughplastic_nonlinear_path.xml", None),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_textured_diffuse_path.xml", Some("texture file not found")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_textured_roughconductor_path.xml", None),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_texturedprincipled1_path.xml", Some("unsupported: bsdf 'principled'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_texturedprincipled2_path.xml", Some("unsupported: bsdf 'principled'")),
    ("mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_texturedprincipledthin_path.xml", Some("unsupported: bsdf 'principledthin'")),
    ("mitsuba3-data-tests/tests/scenes/floating_sphere/test_directional_direct.xml", None),
    ("mitsuba3-data-tests/tests/scenes/infinite_mirrors/scene_path.xml", None),
    ("mitsuba3-data-tests/tests/scenes/spot_light/test_spot_direct.xml", Some("unsupported: textured spot lights")),
    ("mitsuba3-data-tests/tests/scenes/various_emitters/test_various_emitters_ptracer.xml", Some("unsupported")),
    ("mitsuba3-matpreview/matpreview.xml", None),
    ("mitsuba3-tutorials-cbox-caustic/cbox.xml", None),
    ("mitsuba3-veach-mis/scene.xml", None),
    ("sdg-mirror-caustic/scene.xml", None),
    ("sdg-mirror-caustic/scene_bunny.xml", None),
    ("sdg-mirror-caustic/scene_pointlight.xml", None),
];

#[test]
fn every_bundled_scene_loads_or_reports_unsupported_features() {
    let mut failures = Vec::new();
    for (file, expect) in SCENES {
        let path = root().join(file);
        let opts = BuildOptions {
            strict: false,
            resolution: Some((24, 16)),
        };
        match (build_scene(&path, &[], &opts), expect) {
            (Ok(loaded), None) => {
                // A short occlusion range, so that closed rooms are not uniformly black.
                let r = 0.1 * loaded.scene.bounds_radius;
                let mut ao = AoIntegrator {
                    mode: AoMode::AmbientOcclusion,
                    shading_samples: 1,
                    max_distance: r,
                };
                let out = render(&loaded.scene, &mut ao, Budget::Samples(1), 0, |_| {});
                let img = out.film.image();
                // Every scene shows some geometry: AO is positive somewhere and never above 1.
                if !img.iter().any(|&v| v > 0.0) || img.iter().any(|&v| !(0.0..=1.0).contains(&v)) {
                    failures.push(format!("{file}: implausible AO image"));
                }
            }
            (Ok(_), Some(msg)) => failures.push(format!(
                "{file}: loaded, expected an error containing '{msg}'"
            )),
            (Err(e), None) => failures.push(format!("{file}: {e}")),
            (Err(e), Some(msg)) => {
                if !e.message.contains(msg) {
                    failures.push(format!("{file}: error does not mention '{msg}':\n{e}"));
                }
                // The error points at a location in a file.
                if !e.message.contains(".xml:") {
                    failures.push(format!("{file}: error has no file:line:col:\n{e}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
