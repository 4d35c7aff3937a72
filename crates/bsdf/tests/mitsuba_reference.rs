//! Cross-check against Mitsuba 3.9.1 itself: `data/mitsuba_reference.txt` holds eval (cosine
//! removed) and pdf values that `tools/mitsuba_reference.py` printed for the same BSDFs and
//! direction pairs (GGX cases; Mitsuba's Beckmann G1 is a rational fit, ours is exact).
//! Tolerance: 1e-3 relative for the analytic models, 2e-3 for roughplastic (numerically
//! integrated tables). Its former ~3–10 % gap was the external transmittance table: Mitsuba 3
//! integrates refraction with masking of the refracted ray (`eval_transmittance`), not 1 − R.

use bslc_bsdf::*;

const DATA: &str = include_str!("../data/mitsuba_reference.txt");

fn bsdf(name: &str) -> Bsdf {
    let (au_eta, au_k) = conductor_preset("Au").unwrap();
    let (cu_eta, cu_k) = conductor_preset("Cu").unwrap();
    let air = lookup_ior("air").unwrap();
    match name {
        "diffuse" => Diffuse::new(Rgb::new(0.2, 0.5, 0.8)).into(),
        "roughconductor_ggx_au" => {
            RoughConductor::new(MicrofacetType::Ggx, 0.3, 0.3, au_eta, au_k, Rgb::ONE, true).into()
        }
        "roughconductor_ggx_aniso" => {
            RoughConductor::new(MicrofacetType::Ggx, 0.1, 0.4, cu_eta, cu_k, Rgb::ONE, true).into()
        }
        "roughdielectric_ggx" => RoughDielectric::new(
            MicrofacetType::Ggx,
            0.3,
            0.3,
            lookup_ior("bk7").unwrap(),
            air,
            Rgb::ONE,
            Rgb::ONE,
            true,
        )
        .into(),
        "plastic" => Plastic::new(
            Rgb::new(0.3, 0.6, 0.1),
            Rgb::ONE,
            lookup_ior("polypropylene").unwrap(),
            air,
            false,
        )
        .into(),
        "roughplastic_ggx" => {
            let lut = RoughPlasticLut::new(
                MicrofacetType::Ggx,
                0.3,
                lookup_ior("polypropylene").unwrap(),
                air,
            );
            RoughPlastic::new(&lut, Rgb::new(0.3, 0.6, 0.1), Rgb::ONE, false, true).into()
        }
        _ => panic!("unknown case {name}"),
    }
}

#[test]
fn eval_and_pdf_match_mitsuba() {
    let mut n = 0;
    for line in DATA.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let v: Vec<f32> = f[1..].iter().map(|s| s.parse().unwrap()).collect();
        let (wo, wi) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
        let (fm, pm) = (Rgb::new(v[6], v[7], v[8]), v[9]);
        let b = bsdf(f[0]);
        // roughplastic: its tables are integrated numerically (Gauss–Legendre, as Mitsuba does).
        let tol = if f[0] == "roughplastic_ggx" {
            2e-3
        } else {
            1e-3
        };
        let fe = b.eval(wo, wi, TransportMode::Radiance);
        let pe = b.pdf(wo, wi, TransportMode::Radiance);
        let scale = fm.max_element().max(1e-12);
        assert!(
            (fe - fm).abs().max_element() <= tol * scale + 1e-7,
            "{}: f {fe:?} vs mitsuba {fm:?} (wo {wo:?} wi {wi:?})",
            f[0]
        );
        assert!(
            (pe - pm).abs() <= tol * pm.max(1e-12) + 1e-7,
            "{}: pdf {pe} vs mitsuba {pm}",
            f[0]
        );
        n += 1;
    }
    assert_eq!(n, 48);
}
