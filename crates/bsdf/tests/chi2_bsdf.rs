//! χ² goodness of fit of every BSDF's sampling routine against its pdf (testkit harness), over
//! α ∈ {1e-4, 1e-3, 0.01, 0.1, 0.5, 1}, θo ∈ {0°, 45°, 85°}, both distributions, anisotropic
//! roughness, VNDF and classic sampling, reflection and transmission from both sides, both
//! transport modes for the transmissive models. Tiny lobes are tested on zoomed tangent-plane
//! grids. Each group is held to a family-wise 1 % level with the Šidák correction.
//! Fast tier: 40k samples per test (and the one configuration whose density jumps inside a grid
//! row, at 1M); `--ignored` tier: 1M samples everywhere.

mod common;
use bslc_bsdf::*;
use bslc_testkit::chi2::{assert_all_pass, integrate_cells, Chi2Report, Polar, SphereDomain};
use common::*;

/// The (θ, φ) sphere grid with Simpson sub-quadrature resolves lobes of α ≥ 0.1, except at
/// θo = 85° where lobes with α < 0.5 are squashed against the horizon into ~1° and the
/// quadrature error (≈0.2 % of the mass, measured by grid refinement) exceeds the statistical
/// resolution; those configurations are covered by the zoomed grids when they do not touch the
/// horizon, and by the consistency/normalisation tests.
fn sphere_ok(alpha: f32, theta: f32) -> bool {
    alpha >= 0.1 && (theta < 80.0 || alpha >= 0.5)
}

fn conductor_reports(samples: usize) -> Vec<Chi2Report> {
    let mut reps = Vec::new();
    for ty in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
        // Isotropic visible-normal sampling, then anisotropic and classic (non-visible) sampling:
        // (alpha_u, alpha_v, sample_visible, name part, whether the sphere check applies).
        let isotropic = ALPHAS.iter().map(|&a| (a, a, true, format!("a{a}"), true));
        let others = [
            (0.05, 0.3, true),
            (1e-3, 1e-2, true),
            (0.3, 0.05, false),
            (0.1, 0.1, false),
            (0.5, 0.5, false),
        ]
        .into_iter()
        .map(|(au, av, vis)| {
            let name = format!("a{au}x{av}-vis{vis}");
            (au, av, vis, name, f32::min(au, av) >= 0.05)
        });
        for (au, av, vis, part, sphere) in isotropic.chain(others) {
            for &t in &THETAS {
                let b = rough_conductor(ty, au, av, vis);
                let wo = dir(t, PHI_O);
                let name = format!("rc-{ty:?}-{part}-t{t}");
                reps.extend(chi2_case(
                    &name,
                    &b,
                    wo,
                    TransportMode::Radiance,
                    &[Vec3::new(-wo.x, -wo.y, wo.z)],
                    sphere_ok(au.min(av), t) && sphere,
                    samples,
                ));
            }
        }
    }
    reps
}

fn dielectric_reports(samples: usize, alphas: &[f32]) -> Vec<Chi2Report> {
    let mut reps = Vec::new();
    for ty in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
        for &a in alphas {
            for &t in &THETAS {
                for inside in [false, true] {
                    let b = rough_dielectric(ty, a, a, true);
                    let mut wo = dir(t, PHI_O);
                    if inside {
                        wo = below(wo);
                    }
                    let mut axes = vec![Vec3::new(-wo.x, -wo.y, wo.z)];
                    if let Some(r) = refract_macro(wo, 1.5046 / 1.000277) {
                        axes.push(r);
                    }
                    let modes: &[TransportMode] = if a == 0.5 { &MODES } else { &MODES[..1] };
                    for &mode in modes {
                        let name = format!("rd-{ty:?}-a{a}-t{t}-in{inside}-{mode:?}");
                        reps.extend(chi2_case(&name, &b, wo, mode, &axes, a >= 0.1, samples));
                    }
                }
            }
        }
    }
    // Anisotropic and classic sampling (Walter's widened lobe).
    for (au, av, vis) in [(0.05, 0.3, true), (0.2, 0.2, false)] {
        for &t in &[30.0f32, 70.0] {
            for inside in [false, true] {
                let b = rough_dielectric(MicrofacetType::Ggx, au, av, vis);
                let mut wo = dir(t, PHI_O);
                if inside {
                    wo = below(wo);
                }
                let name = format!("rd-aniso-{au}x{av}-vis{vis}-t{t}-in{inside}");
                reps.extend(chi2_case(
                    &name,
                    &b,
                    wo,
                    TransportMode::Importance,
                    &[],
                    true,
                    samples,
                ));
            }
        }
    }
    reps
}

fn layered_reports(samples: usize) -> Vec<Chi2Report> {
    let mut reps = Vec::new();
    for &t in &THETAS {
        let wo = dir(t, PHI_O);
        let d: Bsdf = Diffuse::new(Rgb::new(0.2, 0.5, 0.8)).into();
        reps.extend(chi2_case(
            &format!("diffuse-t{t}"),
            &d,
            wo,
            TransportMode::Radiance,
            &[],
            true,
            samples,
        ));
        let two = Bsdf::two_sided(Diffuse::new(Rgb::splat(0.5))).unwrap();
        reps.extend(chi2_case(
            &format!("twosided-below-t{t}"),
            &two,
            below(wo),
            TransportMode::Radiance,
            &[],
            true,
            samples,
        ));
        let p: Bsdf = Plastic::new(Rgb::splat(0.5), Rgb::ONE, 1.49, 1.000277, false).into();
        reps.extend(chi2_case(
            &format!("plastic-t{t}"),
            &p,
            wo,
            TransportMode::Radiance,
            &[],
            true,
            samples,
        ));
        for ty in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
            for a in [1e-3f32, 0.1, 0.5] {
                let lut = RoughPlasticLut::new(ty, a, 1.49, 1.000277);
                let rp: Bsdf =
                    RoughPlastic::new(&lut, Rgb::new(0.3, 0.5, 0.1), Rgb::ONE, false, true).into();
                let name = format!("roughplastic-{ty:?}-a{a}-t{t}");
                reps.extend(chi2_case(
                    &name,
                    &rp,
                    wo,
                    TransportMode::Radiance,
                    &[Vec3::new(-wo.x, -wo.y, wo.z)],
                    a >= 0.1,
                    samples,
                ));
            }
        }
    }
    reps
}

#[test]
fn chi2_roughconductor() {
    let r = conductor_reports(40_000);
    assert!(r.len() >= 45, "only {} tests ran", r.len());
    assert_all_pass(&r, 0.01);
}

#[test]
fn chi2_roughdielectric() {
    let r = dielectric_reports(40_000, &[1e-4, 1e-2, 0.5]);
    assert!(r.len() >= 40, "only {} tests ran", r.len());
    assert_all_pass(&r, 0.01);
}

#[test]
fn chi2_diffuse_plastic_roughplastic_twosided() {
    let r = layered_reports(40_000);
    assert_all_pass(&r, 0.01);
}

// Long tier: 1M samples per test, one test per family so that each stays within a few minutes
// (each family is held to 1 % family-wise with its own Šidák correction).
#[test]
#[ignore = "long: 1M-sample chi2 of roughconductor, all alphas and angles (~1 min)"]
fn chi2_heavy_roughconductor() {
    assert_all_pass(&conductor_reports(1_000_000), 0.01);
}

#[test]
#[ignore = "long: 1M-sample chi2 of roughdielectric, all alphas, angles, sides, modes (~1-2 min)"]
fn chi2_heavy_roughdielectric() {
    assert_all_pass(&dielectric_reports(1_000_000, &ALPHAS), 0.01);
}

#[test]
#[ignore = "long: 1M-sample chi2 of diffuse, twosided, plastic, roughplastic (< 30 s)"]
fn chi2_heavy_diffuse_plastic_roughplastic_twosided() {
    assert_all_pass(&layered_reports(1_000_000), 0.01);
}

/// GGX rough dielectric, α = 1, θo = 85° from outside: the transmission density jumps from ≈5 to
/// 0 on the circle where the refracting microfacet is horizontal (θ = 93.3°, inside a row of the
/// 48-row θ grid). Unsplit Gauss quadrature of that row oscillated with refinement (total mass
/// 0.9802 / 0.9905 / 0.9873 / 0.9889 for quad_n 8 / 16 / 32 / 64) and rejected the sampler at
/// p = 2e-13 with 1M samples; split at the circle the mass converges (0.98846954 ± 2e-9) and
/// matches the sampler's rejection rate. This keeps the split, and the 1M-sample test, honest.
#[test]
fn chi2_roughdielectric_horizontal_microfacet_jump() {
    let b = rough_dielectric(MicrofacetType::Ggx, 1.0, 1.0, true);
    let wo = dir(85.0, PHI_O);
    let mode = TransportMode::Radiance;
    let breaks = density_z_breaks(&b, wo);
    assert_eq!(breaks.len(), 1);
    let zc = breaks[0];
    // The jump is real: just above the circle (towards the horizon) nothing refracts there, just
    // below it the density is large.
    let phi = PHI_O + std::f32::consts::PI;
    let theta_c = zc.acos().to_degrees() as f32;
    assert!(b.pdf(wo, dir(theta_c - 0.05, phi), mode) == 0.0);
    assert!(b.pdf(wo, dir(theta_c + 0.05, phi), mode) > 4.0);
    // Split quadrature converges under refinement.
    let pdf = |w: bslc_math::DVec3| b.pdf(wo, w.as_vec3(), mode) as f64;
    let dom = SphereDomain::new(Polar::Theta, 48, 96).with_z_breaks(&breaks);
    let total = |q| -> f64 { integrate_cells(&dom, &pdf, q).unwrap().iter().sum() };
    let (m8, m32) = (total(8), total(32));
    assert!(
        (m8 - m32).abs() < 1e-7,
        "split mass {m8} (quad 8) vs {m32} (quad 32)"
    );
    let r = chi2_case(
        "rd-Ggx-a1-t85-infalse-Radiance",
        &b,
        wo,
        mode,
        &[],
        true,
        1_000_000,
    );
    assert_eq!(r.len(), 1);
    assert_all_pass(&r, 0.01);
}
