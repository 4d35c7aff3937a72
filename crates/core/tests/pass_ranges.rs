//! Pass ranges, resumed films and interrupts (`render_with`, `Film::merge`, `Film::to_bytes`):
//! a frame rendered as several pass ranges, merged in any order, or continued from a saved film,
//! must be bit-identical to one uninterrupted render with the same seed — for every integrator,
//! including the bidirectional ones whose light passes splat anywhere on the film.

mod common;

use bslc_core::film::Film;
use bslc_core::integrator::factory::{create_integrator, AnyIntegrator, IntegratorOverrides};
use bslc_core::integrator::{Budget, RenderControl};
use bslc_core::LoadedScene;
use std::sync::atomic::AtomicBool;

/// The scene at w×h with its own filter (tent/gaussian included: splats cross tile borders).
fn load(rel: &str, params: &[(&str, &str)], w: u32, h: u32) -> LoadedScene {
    common::scene_with_filter(rel, params, w, h, None)
}

fn integrator(s: &LoadedScene, name: &str) -> AnyIntegrator {
    let ov = IntegratorOverrides {
        type_name: Some(name.to_string()),
        ..Default::default()
    };
    create_integrator(&s.desc, s.integrator, &ov)
        .unwrap_or_else(|e| panic!("{}", e.message))
        .0
}

/// Passes [a, b) of `name` into a new film (a fresh integrator, as a worker would build it).
fn range(s: &LoadedScene, name: &str, a: u32, b: u32, seed: u64) -> Film {
    let mut integ = integrator(s, name);
    let control = RenderControl {
        first_pass: a,
        ..Default::default()
    };
    let out = integ.render_with(&s.scene, Budget::Samples(b - a), seed, control, |_| {});
    assert_eq!(
        (out.passes, out.next_pass, out.interrupted),
        (b - a, b, false)
    );
    out.film
}

fn bits(img: &[f32]) -> Vec<u32> {
    img.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn pass_ranges_merge_bit_identically_for_every_integrator() {
    // sdg at a small size: glossy mirror (culling runs), glass ball, light tracing splats.
    let s = load(
        "sdg-mirror-caustic/scene.xml",
        &[("mirror_alpha", "0.01")],
        24,
        18,
    );
    for name in ["path", "bdpt", "lvcbpt", "bslc"] {
        let whole = range(&s, name, 0, 7, 5);
        // Parts merged in another order and grouping than the passes were rendered.
        let mut merged = range(&s, name, 5, 7, 5);
        merged.merge(&range(&s, name, 0, 2, 5)).unwrap();
        merged.merge(&range(&s, name, 2, 5, 5)).unwrap();
        assert_eq!(merged.passes, 7);
        assert_eq!(bits(&whole.image()), bits(&merged.image()), "{name}: image");
        assert_eq!(
            bits(&whole.variance_of_mean()),
            bits(&merged.variance_of_mean()),
            "{name}: variance"
        );
        assert!(whole == merged, "{name}: film state");
        // The test can fail: another split of another seed differs.
        let other = range(&s, name, 0, 7, 6);
        assert_ne!(bits(&whole.image()), bits(&other.image()), "{name}: seed");
        // A range is not the same passes as another range of the same length.
        let shifted = range(&s, name, 1, 8, 5);
        assert_ne!(
            bits(&whole.image()),
            bits(&shifted.image()),
            "{name}: first pass"
        );
    }
}

#[test]
fn a_film_continued_from_its_bytes_equals_the_uninterrupted_render() {
    let s = load(
        "sdg-mirror-caustic/scene.xml",
        &[("mirror_alpha", "0.001")],
        24,
        18,
    );
    for name in ["path", "bslc"] {
        let whole = range(&s, name, 0, 6, 9);
        let first = range(&s, name, 0, 4, 9);
        let bytes = first.to_bytes();
        let restored = Film::from_bytes(&bytes).expect("round trip");
        assert!(restored == first, "{name}: round trip");
        let mut integ = integrator(&s, name);
        let control = RenderControl {
            first_pass: 4,
            film: Some(restored),
            ..Default::default()
        };
        let out = integ.render_with(&s.scene, Budget::Samples(2), 9, control, |_| {});
        assert_eq!((out.passes, out.film.passes, out.next_pass), (2, 6, 6));
        assert!(out.film == whole, "{name}: resumed film");
        assert_eq!(bits(&out.film.image()), bits(&whole.image()));
        // Damaged state is refused, not misread.
        assert!(Film::from_bytes(&bytes[..bytes.len() - 1]).is_err());
        assert!(Film::from_bytes(&bytes[1..]).is_err());
        let mut wrong = bytes.clone();
        wrong[8] ^= 1; // version
        assert!(Film::from_bytes(&wrong).is_err());
    }
}

#[test]
fn films_of_different_renders_do_not_merge() {
    let a = load("sdg-mirror-caustic/scene.xml", &[], 24, 18);
    let b = load("sdg-mirror-caustic/scene.xml", &[], 16, 12);
    let mut fa = range(&a, "path", 0, 1, 1);
    let fb = range(&b, "path", 0, 1, 1);
    let err = fa.merge(&fb).unwrap_err();
    assert!(err.contains("24x18") && err.contains("16x12"), "{err}");
    assert_eq!(fa.passes, 1);
}

#[test]
fn a_set_cancel_flag_stops_before_the_next_pass_and_keeps_whole_passes() {
    let s = load("sdg-mirror-caustic/scene.xml", &[], 24, 18);
    let cancel = AtomicBool::new(false);
    let mut integ = integrator(&s, "bslc");
    let control = RenderControl {
        cancel: Some(&cancel),
        ..Default::default()
    };
    // The progress callback (after each finished pass) raises the flag after pass 3.
    let out = integ.render_with(&s.scene, Budget::Samples(50), 4, control, |p| {
        if p.passes_done == 3 {
            cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    });
    assert!(out.interrupted);
    assert_eq!((out.passes, out.film.passes, out.next_pass), (3, 3, 3));
    let whole = range(&s, "bslc", 0, 3, 4);
    assert!(
        out.film == whole,
        "the interrupted film holds exactly passes 0..3"
    );
}

/// A light pass abandoned half-way (`begin_pass_cancellable` cancelled after a few light-path
/// chunks) returns None and leaves the integrator as it was: continuing the render with the same
/// integrator object gives exactly the passes of a fresh one.
#[test]
fn an_abandoned_light_pass_leaves_the_integrator_unchanged() {
    use bslc_core::integrator::Integrator;
    use std::sync::atomic::{AtomicUsize, Ordering};
    // 64×48 = 3072 light paths per pass: 12 chunks of 256, so the cancel lands mid-pass.
    let s = load("sdg-mirror-caustic/scene.xml", &[], 64, 48);
    for name in ["lvcbpt", "bslc"] {
        let mut integ = integrator(&s, name);
        // Pass 0 rendered first, so that the abandoned pass 1 has a previous cache to keep.
        let first = integ.render_with(
            &s.scene,
            Budget::Samples(1),
            9,
            RenderControl::default(),
            |_| {},
        );
        let calls = AtomicUsize::new(0);
        let cancel = || calls.fetch_add(1, Ordering::Relaxed) >= 3;
        let abandoned = match &mut integ {
            AnyIntegrator::Lvc(i) => i.begin_pass_cancellable(&s.scene, 9, 1, &cancel),
            AnyIntegrator::Bslc(b) => b.begin_pass_cancellable(&s.scene, 9, 1, &cancel),
            _ => unreachable!(),
        };
        assert!(
            abandoned.is_none(),
            "{name}: the cancelled light pass finished"
        );
        assert!(
            calls.load(Ordering::Relaxed) > 3,
            "{name}: cancel not polled per chunk"
        );
        let control = RenderControl {
            first_pass: 1,
            film: Some(first.film),
            ..Default::default()
        };
        let out = integ.render_with(&s.scene, Budget::Samples(2), 9, control, |_| {});
        let whole = range(&s, name, 0, 3, 9);
        assert!(
            bits(&out.film.image()) == bits(&whole.image()) && out.film == whole,
            "{name}: the render after an abandoned light pass differs"
        );
    }
}
