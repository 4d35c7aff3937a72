//! Deterministic and Monte Carlo checks of every BSDF beyond χ²:
//! sample ↔ eval/pdf agreement, pdf_pair, reciprocity, the adjoint (1/η²) relation for
//! refraction, energy conservation, closed forms, microfacet normalisation identities (also at
//! α = 1e-4 with zoomed quadrature), precision at α = 1e-4 and grazing incidence, flags, presets.

mod common;
use bslc_bsdf::microfacet::Microfacet;
use bslc_bsdf::*;
use bslc_math::{DVec3, Pcg32, Vec3};
use bslc_testkit::chi2::{integrate_cells, TangentDomain};
use common::*;

fn all_bsdfs() -> Vec<(String, Bsdf)> {
    let mut v: Vec<(String, Bsdf)> = vec![
        (
            "diffuse".into(),
            Diffuse::new(Rgb::new(0.2, 0.5, 0.9)).into(),
        ),
        (
            "plastic".into(),
            Plastic::new(Rgb::new(0.3, 0.6, 0.1), Rgb::ONE, 1.49, 1.000277, false).into(),
        ),
        (
            "plastic-nl".into(),
            Plastic::new(Rgb::new(0.9, 0.6, 0.1), Rgb::splat(0.8), 1.6, 1.0, true).into(),
        ),
        (
            "twosided".into(),
            Bsdf::two_sided(Diffuse::new(Rgb::splat(0.7))).unwrap(),
        ),
    ];
    for ty in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
        for a in [1e-4f32, 1e-3, 0.05, 0.3, 1.0] {
            v.push((format!("rc-{ty:?}-{a}"), rough_conductor(ty, a, a, true)));
            v.push((format!("rd-{ty:?}-{a}"), rough_dielectric(ty, a, a, true)));
            let lut = RoughPlasticLut::new(ty, a, 1.49, 1.000277);
            v.push((
                format!("rp-{ty:?}-{a}"),
                RoughPlastic::new(&lut, Rgb::new(0.4, 0.2, 0.7), Rgb::ONE, false, true).into(),
            ));
        }
        v.push((
            format!("rc-{ty:?}-aniso"),
            rough_conductor(ty, 0.02, 0.4, true),
        ));
        v.push((
            format!("rc-{ty:?}-novis"),
            rough_conductor(ty, 0.2, 0.2, false),
        ));
        v.push((
            format!("rd-{ty:?}-novis"),
            rough_dielectric(ty, 0.2, 0.2, false),
        ));
    }
    v
}

fn wos() -> Vec<Vec3> {
    let mut v = Vec::new();
    for t in [0.0f32, 30.0, 60.0, 85.0, 89.0] {
        v.push(dir(t, PHI_O));
        v.push(below(dir(t, 2.0)));
    }
    v
}

fn rel_close(a: Rgb, b: Rgb, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol * a.abs().max_element().max(b.abs().max_element()) + 1e-30
}

#[test]
fn sample_agrees_with_eval_and_pdf() {
    let mut rng = Pcg32::new(3, 4);
    let mut checked = 0;
    for (name, b) in all_bsdfs() {
        for wo in wos() {
            for mode in MODES {
                for _ in 0..300 {
                    let Some(s) = b.sample(
                        wo,
                        BsdfUniforms::new(rng.next_f32(), [rng.next_f32(), rng.next_f32()]),
                        mode,
                    ) else {
                        continue;
                    };
                    assert!(s.pdf > 0.0 && s.pdf.is_finite(), "{name}: pdf {}", s.pdf);
                    assert!(
                        s.f.is_finite() && s.f.min_element() >= 0.0,
                        "{name}: f {:?}",
                        s.f
                    );
                    assert!(
                        (s.wi.length() - 1.0).abs() < 1e-4,
                        "{name}: |wi| = {}",
                        s.wi.length()
                    );
                    if s.is_delta() {
                        continue;
                    }
                    let f = b.eval(wo, s.wi, mode);
                    let p = b.pdf(wo, s.wi, mode);
                    assert!(
                        rel_close(s.f, f, 1e-4),
                        "{name} wo {wo:?}: sample f {:?} vs eval {f:?}",
                        s.f
                    );
                    assert!(
                        (s.pdf - p).abs() <= 1e-4 * p,
                        "{name} wo {wo:?}: sample pdf {} vs pdf {p}",
                        s.pdf
                    );
                    let (fw, rv) = b.pdf_pair(wo, s.wi, mode);
                    assert_eq!(fw, p);
                    assert_eq!(rv, b.pdf(s.wi, wo, mode));
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 50_000, "{checked}");
}

#[test]
fn reciprocity_and_adjoint_refraction() {
    let mut rng = Pcg32::new(8, 1);
    for (name, b) in all_bsdfs() {
        for _ in 0..2000 {
            let wo = bslc_math::warp::square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
            let wi = bslc_math::warp::square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
            let (rad, imp) = (TransportMode::Radiance, TransportMode::Importance);
            let f = b.eval(wo, wi, rad);
            if wo.z * wi.z > 0.0 {
                // Reflection is reciprocal and mode-independent.
                assert!(
                    rel_close(f, b.eval(wi, wo, rad), 1e-4),
                    "{name}: reciprocity {wo:?} {wi:?}"
                );
                assert!(rel_close(f, b.eval(wo, wi, imp), 1e-6), "{name}");
            } else if let (BsdfModel::RoughDielectric(rd), true) = (b.model, f.max_element() > 1e-8)
            {
                // (Values below 1e-8 — the far tails of tiny-α lobes — are skipped: there the
                // f32 reverse evaluation was seen to differ by a few % from the f64 value.)
                // Adjoint: f_imp(wo, wi) = f_rad(wi, wo), and f_rad(wo, wi) η_s² = f_rad(wi, wo)
                // with η_s = η(wi side)/η(wo side) (radiance carries 1/η²).
                let eta_s = if wo.z > 0.0 { rd.eta } else { 1.0 / rd.eta };
                let back = b.eval(wi, wo, rad);
                let fi = b.eval(wo, wi, imp);
                assert!(
                    rel_close(fi, back, 1e-3),
                    "{name}: adjoint {wo:?} {wi:?}: {fi:?} vs {back:?}"
                );
                assert!(
                    rel_close(f * (eta_s * eta_s), back, 1e-3),
                    "{name}: 1/eta^2 {f:?} {back:?}"
                );
            }
        }
    }
}

/// Directional albedo ∫ f |cos| dωi by MC over the BSDF's own sampling (delta lobes included).
fn albedo(b: &Bsdf, wo: Vec3, mode: TransportMode, n: usize, seed: u64) -> (DVec3, DVec3) {
    let mut rng = Pcg32::new(seed, 2);
    let (mut s, mut s2) = (DVec3::ZERO, DVec3::ZERO);
    for _ in 0..n {
        if let Some(x) = b.sample(
            wo,
            BsdfUniforms::new(rng.next_f32(), [rng.next_f32(), rng.next_f32()]),
            mode,
        ) {
            let w = x.weight(x.wi.z).as_dvec3();
            s += w;
            s2 += w * w;
        }
    }
    let m = s / n as f64;
    let var = (s2 / n as f64 - m * m).max(DVec3::ZERO);
    (m, (var / n as f64).powf(0.5))
}

#[test]
fn energy_conservation() {
    for (name, b) in all_bsdfs() {
        for wo in wos() {
            // Importance mode has no 1/η² radiance scaling: it is the energy-conserving one.
            let (m, sd) = albedo(&b, wo, TransportMode::Importance, 8_000, 5);
            let bound = DVec3::ONE + 3.0 * sd + DVec3::splat(1e-3);
            assert!(
                m.cmple(bound).all(),
                "{name} wo {wo:?}: albedo {m:?} ± {sd:?}"
            );
        }
    }
}

#[test]
fn closed_forms() {
    // Lambert: every sample's weight is the reflectance.
    let r = Rgb::new(0.2, 0.5, 0.9);
    let d: Bsdf = Diffuse::new(r).into();
    let s = d
        .sample(
            dir(30.0, 0.0),
            BsdfUniforms::new(0.5, [0.3, 0.7]),
            TransportMode::Radiance,
        )
        .unwrap();
    assert!(rel_close(s.weight(s.wi.z), r, 1e-5));
    let (m, _) = albedo(&d, dir(60.0, 1.0), TransportMode::Radiance, 1000, 1);
    assert!((m - r.as_dvec3()).abs().max_element() < 1e-5);
    // Smooth dielectric: R + T = 1 (Importance), lobe probabilities are F and 1 − F, and in
    // Radiance mode the transmitted weight is 1/η².
    let eta = 1.5046f32 / 1.000277;
    let g: Bsdf = Dielectric::new(1.5046, 1.000277, Rgb::ONE, Rgb::ONE).into();
    for wo in [
        dir(0.0, 0.0),
        dir(50.0, 0.3),
        below(dir(30.0, 0.3)),
        below(dir(60.0, 0.3)),
    ] {
        let fr = bslc_bsdf::fresnel::fresnel_dielectric(wo.z, eta).r;
        let rs = g
            .sample(
                wo,
                BsdfUniforms::new(0.0, [0.5, 0.5]),
                TransportMode::Importance,
            )
            .unwrap();
        assert!((rs.pdf - fr).abs() < 1e-6 && rs.lobe == BsdfFlags::DELTA_REFLECTION);
        let rw = rs.weight(rs.wi.z).x * rs.pdf;
        if fr < 1.0 {
            let ts = g
                .sample(
                    wo,
                    BsdfUniforms::new(0.999_999, [0.5, 0.5]),
                    TransportMode::Importance,
                )
                .unwrap();
            assert_eq!(ts.lobe, BsdfFlags::DELTA_TRANSMISSION);
            let tw = ts.weight(ts.wi.z).x * ts.pdf;
            assert!((rw + tw - 1.0).abs() < 1e-5, "R+T = {}", rw + tw);
            let tr = g
                .sample(
                    wo,
                    BsdfUniforms::new(0.999_999, [0.5, 0.5]),
                    TransportMode::Radiance,
                )
                .unwrap();
            assert!((tr.weight(tr.wi.z).x - 1.0 / (ts.eta * ts.eta)).abs() < 1e-5);
            // Snell's law on the sampled direction.
            let (so, si) = ((1.0 - wo.z * wo.z).sqrt(), (1.0 - ts.wi.z * ts.wi.z).sqrt());
            assert!((so - ts.eta * si).abs() < 1e-5);
        } else {
            assert!((rw - 1.0).abs() < 1e-6, "TIR");
        }
    }
    // Smooth conductor: the weight is the conductor Fresnel factor.
    let (eta_au, k_au) = conductor_preset("Au").unwrap();
    let c: Bsdf = Conductor::from_material("Au", Rgb::ONE).unwrap().into();
    for t in [0.0f32, 45.0, 80.0] {
        let wo = dir(t, 0.4);
        let s = c
            .sample(
                wo,
                BsdfUniforms::new(0.5, [0.5, 0.5]),
                TransportMode::Radiance,
            )
            .unwrap();
        let fr = bslc_bsdf::fresnel::fresnel_conductor(wo.z, eta_au, k_au);
        assert!(rel_close(s.weight(s.wi.z), fr, 1e-5));
        assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
    }
    // Thin dielectric: R' + T' = 1, transmission goes straight through with η = 1.
    let th: Bsdf = ThinDielectric::new(1.5, 1.0, Rgb::ONE, Rgb::ONE).into();
    let wo = dir(40.0, 0.1);
    let ts = th
        .sample(
            wo,
            BsdfUniforms::new(0.999, [0.0, 0.0]),
            TransportMode::Radiance,
        )
        .unwrap();
    let rs = th
        .sample(
            wo,
            BsdfUniforms::new(0.0, [0.0, 0.0]),
            TransportMode::Radiance,
        )
        .unwrap();
    assert!((ts.wi + wo).length() < 1e-6 && ts.eta == 1.0);
    assert!((ts.pdf + rs.pdf - 1.0).abs() < 1e-6);
    let f = bslc_bsdf::fresnel::fresnel_dielectric(wo.z, 1.5).r;
    assert!((rs.pdf - (f + (1.0 - f).powi(2) * f / (1.0 - f * f))).abs() < 1e-6);
    // Plastic: Mitsuba's sampling weight and internal reflectance (values Mitsuba 3.9.1 prints:
    // specular_sampling_weight = 0.666667, fdr_int = 0.590479 for the defaults).
    let p = Plastic::new(Rgb::splat(0.5), Rgb::ONE, 1.49, 1.000277, false);
    assert!((p.specular_sampling_weight - 2.0 / 3.0).abs() < 1e-6);
    assert!((p.fdr_int - 0.590_479).abs() < 2e-4, "{}", p.fdr_int);
}

/// ∫ f(h) dω_h over the hemisphere in stretched, zoomed coordinates: h = normalize(α_u t cos φ,
/// α_v t sin φ, 1) with t = tan ψ, ψ ∈ [0, π/2), so dω = α_u α_v t sec²ψ dψ dφ / (1 + x² + y²)^{3/2};
/// composite Simpson in ψ, midpoint (spectrally accurate for periodic functions) in φ. Resolves
/// α = 1e-4, anisotropy and the long GGX tails.
fn hemisphere_integral(au: f64, av: f64, f: impl Fn(Vec3) -> f64) -> f64 {
    let (n_psi, n_phi) = (2000usize, 256usize);
    let hp = (std::f64::consts::FRAC_PI_2 - 1e-9) / n_psi as f64;
    let hf = 2.0 * std::f64::consts::PI / n_phi as f64;
    let mut acc = 0.0;
    for i in 0..=n_psi {
        let psi = i as f64 * hp;
        let wpsi = if i == 0 || i == n_psi {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let t = psi.tan();
        let sec2 = 1.0 / psi.cos().powi(2);
        let mut ring = 0.0;
        for j in 0..n_phi {
            let phi = (j as f64 + 0.5) * hf;
            let (x, y) = (au * t * phi.cos(), av * t * phi.sin());
            let r2 = 1.0 + x * x + y * y;
            let h = DVec3::new(x, y, 1.0) / r2.sqrt();
            ring += f(h.as_vec3()) / (r2 * r2.sqrt());
        }
        acc += wpsi * ring * hf * au * av * t * sec2;
    }
    acc * hp / 3.0
}

#[test]
fn microfacet_identities_down_to_alpha_1e4() {
    for ty in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
        for (au, av) in [
            (1e-4f32, 1e-4f32),
            (1e-3, 1e-3),
            (0.1, 0.1),
            (0.5, 0.5),
            (1.0, 1.0),
            (0.05, 0.3),
            (1e-4, 1e-2),
        ] {
            let m = Microfacet::new(ty, au, av, true);
            // ∫ D(h) cos θh dh = 1.
            let n = hemisphere_integral(au as f64, av as f64, |h| (m.d(h) * h.z) as f64);
            assert!((n - 1.0).abs() < 2e-3, "{ty:?} {au}x{av}: ∫D cos = {n}");
            // ∫ G1(wo, h) max(0, wo·h) D(h) dh = cos θo.
            for t in [0.0f32, 45.0, 85.0, 89.0] {
                let wo = dir(t, PHI_O);
                let p = hemisphere_integral(au as f64, av as f64, |h| {
                    (m.g1(wo, h) * wo.dot(h).max(0.0) * m.d(h)) as f64
                });
                assert!(
                    (p / wo.z as f64 - 1.0).abs() < 3e-3,
                    "{ty:?} {au}x{av} θo {t}: {p} vs {}",
                    wo.z
                );
            }
        }
    }
}

#[test]
fn tiny_alpha_pdf_integrates_to_one_and_is_finite_at_grazing() {
    for ty in [MicrofacetType::Ggx, MicrofacetType::Beckmann] {
        for t in [0.0f32, 45.0, 85.0, 89.0] {
            let wo = dir(t, PHI_O);
            let b = rough_conductor(ty, 1e-4, 1e-4, true);
            let axis = Vec3::new(-wo.x, -wo.y, wo.z).as_dvec3();
            // Zoomed grid around the mirror direction: the lobe is ~2α wide in the plane of
            // incidence (t2) and ~2α cos θo across it (t1), so the box is 80α × 80α cos θo (GGX
            // tails beyond hold < 1e-3 of the mass).
            let hv = 1e-4 * 80.0;
            let hu = hv * (wo.z as f64).max(1e-3);
            let dom = TangentDomain::new(axis, DVec3::new(-axis.y, axis.x, 0.0), hu, hv, 200, 200);
            let mass: f64 = integrate_cells(
                &dom,
                &|w| b.pdf(wo, w.as_vec3(), TransportMode::Radiance) as f64,
                8,
            )
            .unwrap()
            .iter()
            .sum();
            let tol = if ty == MicrofacetType::Ggx {
                3e-3
            } else {
                1e-3
            };
            assert!((mass - 1.0).abs() < tol, "{ty:?} θo {t}: ∫pdf = {mass}");
            // Samples: finite, positive, eval/pdf consistent, and the f·cos/pdf weight ≈ F·G1.
            let mut rng = Pcg32::new(17, t as u64);
            let mut n_ok = 0;
            let mut n_spread = 0;
            for _ in 0..2000 {
                let s = b.sample(
                    wo,
                    BsdfUniforms::new(0.5, [rng.next_f32(), rng.next_f32()]),
                    TransportMode::Radiance,
                );
                let Some(s) = s else { continue };
                n_ok += 1;
                let f = b.eval(wo, s.wi, TransportMode::Radiance);
                let p = b.pdf(wo, s.wi, TransportMode::Radiance);
                assert!(
                    p > 0.0 && p.is_finite() && f.min_element() > 0.0 && f.is_finite(),
                    "{ty:?} θo {t}"
                );
                let w = s.weight(s.wi.z);
                assert!(
                    w.max_element() <= 1.0 + 1e-3 && w.min_element() > 0.0,
                    "weight {w:?}"
                );
                // The lobe is not a mirror: count samples deviating by more than α/2.
                if s.wi.as_dvec3().normalize().cross(axis).length() > 0.5e-4 * wo.z.max(0.02) as f64
                {
                    n_spread += 1;
                }
            }
            assert!(n_ok > 1900, "{n_ok}");
            assert!(
                n_spread > n_ok / 2,
                "{ty:?} θo {t}: only {n_spread} of {n_ok} samples leave the mirror direction"
            );
        }
    }
}

#[test]
fn flags_and_lobes() {
    let g: Bsdf = Dielectric::new(1.5, 1.0, Rgb::ONE, Rgb::ONE).into();
    assert!(g.is_delta() && g.flags().contains(BsdfFlags::DELTA_TRANSMISSION));
    let p: Bsdf = Plastic::new(Rgb::splat(0.5), Rgb::ONE, 1.5, 1.0, false).into();
    assert!(!p.is_delta() && p.flags().intersects(BsdfFlags::DELTA));
    let rc = rough_conductor(MicrofacetType::Ggx, 0.2, 0.2, true);
    assert_eq!(
        rc.ggx_reflection_lobe(),
        Some(GgxLobe {
            alpha_u: 0.2,
            alpha_v: 0.2,
            ks: 1.0
        })
    );
    // Anisotropic GGX is eligible with both roughnesses (docs/algorithm.md §b.8).
    assert_eq!(
        rough_conductor(MicrofacetType::Ggx, 0.2, 0.3, true).ggx_reflection_lobe(),
        Some(GgxLobe {
            alpha_u: 0.2,
            alpha_v: 0.3,
            ks: 1.0
        })
    );
    assert_eq!(
        rough_conductor(MicrofacetType::Beckmann, 0.2, 0.2, true).ggx_reflection_lobe(),
        None
    );
    let lut = RoughPlasticLut::new(MicrofacetType::Ggx, 0.0, 1.5, 1.0);
    let rp: Bsdf =
        RoughPlastic::new(&lut, Rgb::splat(0.5), Rgb::new(0.5, 0.9, 0.1), false, true).into();
    assert_eq!(
        rp.ggx_reflection_lobe(),
        Some(GgxLobe {
            alpha_u: 1e-4,
            alpha_v: 1e-4,
            ks: 0.9
        })
    );
    assert!(Bsdf::two_sided(Dielectric::new(1.5, 1.0, Rgb::ONE, Rgb::ONE)).is_err());
    assert!(
        MicrofacetType::from_name("GGX").is_ok() && MicrofacetType::from_name("phong").is_err()
    );
    // Two-sided: identical values from below (mirrored).
    let two = Bsdf::two_sided(Diffuse::new(Rgb::splat(0.5))).unwrap();
    let (a, b) = (dir(30.0, 0.1), dir(60.0, 2.0));
    assert_eq!(
        two.eval(below(a), below(b), TransportMode::Radiance),
        two.eval(a, b, TransportMode::Radiance)
    );
    assert_eq!(two.eval(below(a), b, TransportMode::Radiance), Rgb::ZERO);
    let s = two
        .sample(
            below(a),
            BsdfUniforms::new(0.5, [0.3, 0.3]),
            TransportMode::Radiance,
        )
        .unwrap();
    assert!(s.wi.z < 0.0);
}

#[test]
fn surface_wrapper_rejects_leaks_and_applies_adjoint_correction() {
    // Shading normal tilted 20° from the geometric normal.
    let ng = Vec3::Z;
    let ns = Vec3::new(20f32.to_radians().sin(), 0.0, 20f32.to_radians().cos());
    let sb = SurfaceBsdf::new(
        Diffuse::new(Rgb::splat(0.5)).into(),
        bslc_math::Frame::from_normal(ns),
        ng,
    );
    // wi above the shading hemisphere but below the geometric one: a leak.
    let wo = Vec3::new(0.0, 0.0, 1.0);
    let leak = Vec3::new(0.99, 0.0, -0.1).normalize();
    assert!(leak.dot(ns) > 0.0 && leak.dot(ng) < 0.0);
    assert_eq!(sb.eval(wo, leak, TransportMode::Radiance), Rgb::ZERO);
    assert_eq!(sb.pdf(wo, leak, TransportMode::Radiance), 0.0);
    // Valid pair: radiance uncorrected, importance corrected by |wo·ns||wi·ng|/(|wo·ng||wi·ns|).
    let wi = Vec3::new(-0.5, 0.2, 0.8).normalize();
    let fr = sb.eval(wo, wi, TransportMode::Radiance);
    assert!(rel_close(fr, Rgb::splat(0.5 / std::f32::consts::PI), 1e-6));
    let fi = sb.eval(wo, wi, TransportMode::Importance);
    let k = wo.dot(ns).abs() * wi.dot(ng).abs() / (wo.dot(ng).abs() * wi.dot(ns).abs());
    assert!(rel_close(fi, fr * k, 1e-5));
    // Samples never leak and carry the same correction.
    let mut rng = Pcg32::new(1, 1);
    let mut n = 0;
    for _ in 0..5000 {
        if let Some(s) = sb.sample(
            wo,
            BsdfUniforms::new(0.5, [rng.next_f32(), rng.next_f32()]),
            TransportMode::Importance,
        ) {
            assert!(s.wi.dot(ng) > 0.0 && s.wi.dot(ns) > 0.0);
            let e = sb.eval(wo, s.wi, TransportMode::Importance);
            assert!(rel_close(s.f, e, 1e-4));
            n += 1;
        }
    }
    assert!(n > 4000);
    // Transmission through a dielectric: same side of ng is a leak.
    let gl = SurfaceBsdf::new(
        rough_dielectric(MicrofacetType::Ggx, 0.3, 0.3, true),
        bslc_math::Frame::from_normal(ns),
        ng,
    );
    let w_same = Vec3::new(-0.95, 0.0, 0.05).normalize(); // above ng, below ns
    assert!(w_same.dot(ns) < 0.0 && w_same.dot(ng) > 0.0);
    assert_eq!(gl.eval(wo, w_same, TransportMode::Radiance), Rgb::ZERO);
    let (f, r) = gl.pdf_pair(wo, -wo, TransportMode::Radiance);
    assert!(f > 0.0 && r > 0.0);
}

#[test]
fn eval_and_pdf_is_eval_and_pdf_bit_for_bit() {
    // Next-event estimation and BPT connections use the one-pass `eval_and_pdf` (and the reverse
    // `pdf` alone) instead of eval + pdf_pair: it must return exactly the same bits for every
    // model, both transport modes, reflection and transmission pairs, directly and through the
    // world-space wrapper (tilted shading normal, so the leak test and adjoint factor take part).
    let ns = Vec3::new(0.3, -0.2, 0.9).normalize();
    let frame = bslc_math::Frame::from_normal(ns);
    let mut rng = Pcg32::new(7, 3);
    let mut pairs = 0;
    for (name, b) in all_bsdfs() {
        let sb = SurfaceBsdf::new(b, frame, Vec3::Z);
        for wo in wos() {
            for _ in 0..64 {
                let wi = bslc_math::warp::square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
                for mode in [TransportMode::Radiance, TransportMode::Importance] {
                    let (f, p) = b.eval_and_pdf(wo, wi, mode);
                    assert_eq!(
                        f.to_array().map(f32::to_bits),
                        b.eval(wo, wi, mode).to_array().map(f32::to_bits),
                        "{name}"
                    );
                    assert_eq!(p.to_bits(), b.pdf(wo, wi, mode).to_bits(), "{name}");
                    let (wo_w, wi_w) = (frame.to_world(wo), frame.to_world(wi));
                    let (f, p) = sb.eval_and_pdf(wo_w, wi_w, mode);
                    assert_eq!(
                        f.to_array().map(f32::to_bits),
                        sb.eval(wo_w, wi_w, mode).to_array().map(f32::to_bits),
                        "{name}"
                    );
                    let (fwd, rev) = sb.pdf_pair(wo_w, wi_w, mode);
                    assert_eq!(p.to_bits(), fwd.to_bits(), "{name}");
                    assert_eq!(sb.pdf(wi_w, wo_w, mode).to_bits(), rev.to_bits(), "{name}");
                    pairs += usize::from(p > 0.0);
                }
            }
        }
    }
    // Most pairs must have a density, or the test would compare zeros only.
    assert!(pairs > 5_000, "{pairs} pairs with a density");
}
