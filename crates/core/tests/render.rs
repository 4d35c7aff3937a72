//! End-to-end estimator tests on analytic scenes: closed-form radiance, furnace, max_depth
//! semantics, thread-count determinism, and loading of every bundled scene.

use bslc_core::integrator::ao::{AoIntegrator, AoMode};
use bslc_core::integrator::path::PathIntegrator;
use bslc_core::integrator::{render, Budget, Integrator};
use bslc_core::LoadedScene;

mod common;
use common::{inside_sphere_xml, load_xml};

/// Mean over all pixels/channels and the standard error of that mean from the film's per-pixel
/// variances (pixels are independent).
fn mean_and_se<I: Integrator>(
    scene: &LoadedScene,
    integ: &mut I,
    spp: u32,
) -> (f64, f64, Vec<f32>) {
    let out = render(&scene.scene, integ, Budget::Samples(spp), 7, |_| {});
    let img = out.film.image();
    let var = out.film.variance_of_mean();
    let n = img.len() as f64;
    let mean = img.iter().map(|&v| v as f64).sum::<f64>() / n;
    // Channels of one pixel are correlated (grey scenes): treat each pixel's mean of 3 channels
    // as one sample, conservatively using the channel variance.
    let var_sum: f64 = var.iter().step_by(3).map(|&v| v as f64).sum();
    let se = (var_sum).sqrt() / (n / 3.0);
    (mean, se, img)
}

/// The camera inside an emitting diffuse sphere (`common::inside_sphere_xml`) with the path
/// tracer at `max_depth`. Checks NEE, BSDF sampling, MIS, RR and max_depth together.
fn inside_sphere_path_xml(rho: f64, le: f64, max_depth: i32) -> String {
    let integrator = format!(
        r#"<integrator type="path"><integer name="max_depth" value="{max_depth}"/></integrator>"#
    );
    inside_sphere_xml(rho, le, &integrator)
}

#[test]
fn inside_emitting_diffuse_sphere_matches_closed_form() {
    let (rho, le) = (0.5, 2.0);
    // The uniform-spectrum emission of Mitsuba's RGB mode is exactly `le` for an <rgb> value.
    for (max_depth, expected) in [
        (1, le),
        (2, le * (1.0 + rho)),
        (3, le * (1.0 + rho + rho * rho)),
        (-1, le / (1.0 - rho)),
    ] {
        let scene = load_xml(&inside_sphere_path_xml(rho, le, max_depth));
        let mut pt = PathIntegrator {
            max_depth,
            ..Default::default()
        };
        let (mean, se, _) = mean_and_se(&scene, &mut pt, 64);
        let tol = 5.0 * se + 1e-5 * expected;
        assert!(
            (mean - expected).abs() <= tol,
            "max_depth {max_depth}: mean {mean} expected {expected} ± {tol}"
        );
    }
}

#[test]
fn furnace_albedo_one_sphere_under_unit_environment_renders_one() {
    let xml = r#"<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="30"/>
    <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film>
  </sensor>
  <emitter type="constant"><rgb name="radiance" value="1"/></emitter>
  <shape type="sphere"><float name="radius" value="1"/><bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf></shape>
</scene>"#;
    let scene = load_xml(xml);
    let mut pt = PathIntegrator::default();
    let (mean, se, img) = mean_and_se(&scene, &mut pt, 32);
    assert!((mean - 1.0).abs() < 5.0 * se + 1e-4, "mean {mean} ± {se}");
    // Every pixel individually: within 6 sd of 1 (max over 768 values).
    let out = render(&scene.scene, &mut pt, Budget::Samples(32), 3, |_| {});
    let var = out.film.variance_of_mean();
    for (i, (&v, &s2)) in out.film.image().iter().zip(&var).enumerate() {
        assert!(
            (v - 1.0).abs() <= 6.0 * s2.sqrt() + 1e-4,
            "pixel value {i}: {v} (sd {})",
            s2.sqrt()
        );
    }
    assert_eq!(img.len(), 16 * 16 * 3);
}

#[test]
fn ambient_occlusion_of_an_open_plane_is_one_and_of_a_closed_box_is_zero() {
    let plane = r#"<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0,0,3" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  <shape type="rectangle"><transform name="to_world"><scale value="10"/></transform></shape>
</scene>"#;
    let scene = load_xml(plane);
    let mut ao = AoIntegrator {
        mode: AoMode::AmbientOcclusion,
        shading_samples: 4,
        max_distance: f32::INFINITY,
    };
    let out = render(&scene.scene, &mut ao, Budget::Samples(2), 1, |_| {});
    assert!(out.film.image().iter().all(|&v| (v - 1.0).abs() < 1e-6));
    let boxed = r#"<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
  <shape type="cube"><transform name="to_world"><scale value="5"/></transform></shape>
</scene>"#;
    let scene = load_xml(boxed);
    let out = render(&scene.scene, &mut ao, Budget::Samples(2), 1, |_| {});
    assert!(
        out.film.image().iter().all(|&v| v == 0.0),
        "rays leaked out of a closed cube"
    );
}

#[test]
fn images_are_bit_identical_on_one_and_two_threads() {
    let scene = load_xml(&inside_sphere_path_xml(0.7, 1.0, -1));
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut pt = PathIntegrator::default();
            render(&scene.scene, &mut pt, Budget::Samples(4), 11, |_| {})
                .film
                .image()
        })
    };
    let a = run(1);
    let b = run(2);
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    // and a different seed gives a different image (the test can fail)
    let mut pt = PathIntegrator::default();
    let c = render(&scene.scene, &mut pt, Budget::Samples(4), 12, |_| {})
        .film
        .image();
    assert!(a.iter().zip(&c).any(|(x, y)| x != y));
}
