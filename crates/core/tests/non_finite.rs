//! Non-finite contributions are counted per technique and kept out of the film: a NaN emitter
//! radiance (every technique of `path`, `bdpt`, `lvcbpt` carries it) and a NaN diffuse
//! reflectance seen through the sdg near-mirror (`bslc`'s culled connections carry it), injected
//! into the loaded scene; the unmodified scenes report none.

use bslc_core::integrator::bdpt::bslc::{BslcOptions, CullC, CullHook};
use bslc_core::integrator::bdpt::NoExtra;
use bslc_core::integrator::bdpt::{BdptIntegrator, BdptSettings, BslcIntegrator, LvcBptIntegrator};
use bslc_core::integrator::path::PathIntegrator;
use bslc_core::integrator::{
    render, Budget, Integrator, NonFinite, RenderOutput, Technique, NON_FINITE_KEY,
};
use bslc_core::light::LightKind;
use bslc_core::material::MaterialModel;
use bslc_core::texture::Texture;
use bslc_core::LoadedScene;
use bslc_math::Rgb;

#[allow(dead_code)] // `run` is used by the other test crates
mod common;
use common::scene;

const CBOX: &str = "mitsuba3-cbox/cbox.xml";
const SDG: &str = "sdg-mirror-caustic/scene.xml";

fn settings() -> BdptSettings {
    BdptSettings {
        max_depth: 6,
        ..Default::default()
    }
}

/// Renders and checks that the film and the non-finite statistics line are consistent.
fn render_checked<I: Integrator>(s: &LoadedScene, integ: &mut I, spp: u32) -> NonFinite {
    let out: RenderOutput = render(&s.scene, integ, Budget::Samples(spp), 3, |_| {});
    let name = integ.name();
    assert!(
        out.film.image().iter().all(|v| v.is_finite()),
        "{name}: non-finite pixel in the image"
    );
    assert!(
        out.film.variance_of_mean().iter().all(|v| v.is_finite()),
        "{name}: non-finite variance"
    );
    let nf = out.non_finite;
    match out.statistics.last() {
        Some((k, v)) => {
            assert_eq!(k, NON_FINITE_KEY);
            assert!(
                v.starts_with(&nf.total().to_string()),
                "{name}: '{v}' vs {nf:?}"
            );
        }
        None => panic!("{name}: no statistics"),
    }
    eprintln!("{name}: non-finite {}", nf.summary());
    nf
}

fn integrators_check(s: &LoadedScene, check: impl Fn(&str, &NonFinite)) {
    check(
        "path",
        &render_checked(s, &mut PathIntegrator::default(), 2),
    );
    check(
        "bdpt",
        &render_checked(s, &mut BdptIntegrator::new(settings()), 2),
    );
    let mut lvc = LvcBptIntegrator::new(settings(), 0, 0, NoExtra);
    check("lvcbpt", &render_checked(s, &mut lvc, 2));
}

#[test]
fn nan_emitter_is_counted_per_technique() {
    let mut s = scene(CBOX, &[], 16, 16);
    integrators_check(&s, |name, nf| {
        assert_eq!(nf.total(), 0, "{name}: finite scene reports {nf:?}")
    });
    let mut injected = 0;
    for l in &mut s.scene.lights {
        if let LightKind::Area(area) = &mut l.kind {
            area.radiance = Texture::Constant(Rgb::splat(f32::NAN));
            injected += 1;
        }
    }
    assert_eq!(injected, 1);
    integrators_check(&s, |name, nf| {
        let bidir = name != "path";
        for (t, expected) in [
            (Technique::Hit, true),
            (Technique::Nee, true),
            (Technique::Connection, bidir),
            (Technique::LightTrace, bidir),
        ] {
            assert_eq!(nf.get(t) > 0, expected, "{name}: {t:?} in {nf:?}");
        }
        // Every NaN was caught at its technique: none reached the driver's sample backstop.
        assert_eq!(nf.get(Technique::Sample), 0, "{name}: {nf:?}");
        assert_eq!(nf.get(Technique::Culling), 0, "{name}: {nf:?}");
    });
}

#[test]
fn nan_reflectance_is_counted_in_culled_connections() {
    let mut s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    let bslc = || {
        BslcIntegrator::new(LvcBptIntegrator::new(
            BdptSettings {
                max_depth: 8,
                ..Default::default()
            },
            0,
            0,
            CullHook::new(BslcOptions {
                c: CullC::Absolute(1.0),
                ..Default::default()
            }),
        ))
    };
    assert_eq!(render_checked(&s, &mut bslc(), 4).total(), 0);
    let floor = s.scene.materials.iter_mut().find(|m| m.name == "FloorBSDF");
    match floor.map(|m| &mut m.model) {
        Some(MaterialModel::Diffuse(d)) => d.reflectance = Texture::Constant(Rgb::splat(f32::NAN)),
        _ => panic!("no diffuse FloorBSDF"),
    }
    let mut b = bslc();
    let nf = render_checked(&s, &mut b, 4);
    assert!(b.cull_totals().cull.accepted > 0);
    for t in [Technique::Culling, Technique::Connection, Technique::Nee] {
        assert!(nf.get(t) > 0, "{t:?} in {nf:?}");
    }
    assert_eq!(nf.get(Technique::Sample), 0, "{nf:?}");
}

/// A NaN-producing BSDF value (the white diffuse walls' reflectance) in the Cornell box: every
/// integrator counts it at the techniques whose paths go through a wall, and the image stays
/// finite (`render_checked`).
#[test]
fn nan_bsdf_value_is_counted_by_every_integrator() {
    let mut s = scene(CBOX, &[], 16, 16);
    let white = s.scene.materials.iter_mut().find(|m| m.name == "white");
    match white.map(|m| &mut m.model) {
        Some(MaterialModel::Diffuse(d)) => d.reflectance = Texture::Constant(Rgb::splat(f32::NAN)),
        _ => panic!("no diffuse 'white' BSDF"),
    }
    integrators_check(&s, |name, nf| {
        // The eye path's first wall hit: NEE through the NaN BSDF value.
        assert!(nf.get(Technique::Nee) > 0, "{name}: {nf:?}");
        if name != "path" {
            assert!(nf.get(Technique::Connection) > 0, "{name}: {nf:?}");
        }
        assert_eq!(nf.get(Technique::Sample), 0, "{name}: {nf:?}");
    });
}
