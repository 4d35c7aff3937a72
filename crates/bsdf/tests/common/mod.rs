//! Shared fixtures for the BSDF integration tests: direction helpers and the χ² driver that picks
//! full-sphere and zoomed (tangent-plane) domains for each lobe.
#![allow(dead_code)]

use bslc_bsdf::*;
use bslc_math::{DVec3, Pcg32, Vec3};
use bslc_testkit::chi2::{
    self, Chi2Config, Chi2Report, Domain, Polar, SphereDomain, TangentDomain,
};

pub const MODES: [TransportMode; 2] = [TransportMode::Radiance, TransportMode::Importance];

/// Unit direction at polar angle θ (degrees) and azimuth φ (radians), optionally below (z < 0).
pub fn dir(theta_deg: f32, phi: f32) -> Vec3 {
    let t = (theta_deg as f64).to_radians();
    let p = phi as f64;
    DVec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()).as_vec3()
}

pub fn below(w: Vec3) -> Vec3 {
    Vec3::new(w.x, w.y, -w.z)
}

/// Refracted direction of `wo` through the macro-surface (None under TIR); eta = int/ext.
pub fn refract_macro(wo: Vec3, eta: f32) -> Option<Vec3> {
    let w = wo.as_dvec3();
    let e = if w.z > 0.0 {
        1.0 / eta as f64
    } else {
        eta as f64
    };
    let s2 = e * e * (1.0 - w.z * w.z);
    if s2 >= 1.0 {
        return None;
    }
    let ct = (1.0 - s2).sqrt();
    Some(DVec3::new(-e * w.x, -e * w.y, -ct * w.z.signum()).as_vec3())
}

/// Sampler closure for χ²: non-delta samples only (delta samples count as "outside").
pub fn sampler<'a>(
    b: &'a Bsdf,
    wo: Vec3,
    mode: TransportMode,
) -> impl FnMut([f32; 3]) -> Option<Vec3> + 'a {
    move |u| {
        b.sample(wo, BsdfUniforms::new(u[0], [u[1], u[2]]), mode)
            .filter(|s| !s.is_delta())
            .map(|s| s.wi)
    }
}

/// Zoomed tangent domain around `axis` sized from a pilot run: the tangent frame is rotated to
/// the principal axes of the pilot samples near the axis (anisotropic and grazing lobes are
/// ellipses), and the half-widths are the 99.5 % quantiles of |u| and |v|, times 1.3. None if
/// the lobe is wide or (nearly) empty.
pub fn zoom_domain(
    b: &Bsdf,
    wo: Vec3,
    mode: TransportMode,
    axis: Vec3,
    n: usize,
) -> Option<TangentDomain> {
    let axis = axis.as_dvec3().normalize();
    let hint = DVec3::new(-axis.y, axis.x, 0.0);
    let probe = TangentDomain::new(axis, hint, 1.0, 1.0, 1, 1);
    let mut rng = Pcg32::new(99, 7);
    let mut pts = Vec::new();
    for _ in 0..20_000 {
        let u = [rng.next_f32(), rng.next_f32(), rng.next_f32()];
        if let Some(s) = b.sample(wo, BsdfUniforms::new(u[0], [u[1], u[2]]), mode) {
            if s.is_delta() {
                continue;
            }
            let w = s.wi.as_dvec3().normalize();
            if w.dot(axis) > 0.8 {
                pts.push((w.dot(probe.t1) / w.dot(axis), w.dot(probe.t2) / w.dot(axis)));
            }
        }
    }
    if pts.len() < 2000 {
        return None;
    }
    // Principal axes from the central 90 % of the points (by radius), robust to heavy tails.
    let mut r: Vec<f64> = pts.iter().map(|p| p.0.hypot(p.1)).collect();
    r.sort_by(|a, b| a.total_cmp(b));
    let r90 = r[(r.len() as f64 * 0.9) as usize];
    let (mut suu, mut svv, mut suv) = (0.0, 0.0, 0.0);
    for &(u, v) in pts.iter().filter(|p| p.0.hypot(p.1) <= r90) {
        suu += u * u;
        svv += v * v;
        suv += u * v;
    }
    let ang = 0.5 * (2.0 * suv).atan2(suu - svv);
    let (c, s) = (ang.cos(), ang.sin());
    let t1 = probe.t1 * c + probe.t2 * s;
    let (mut us, mut vs): (Vec<f64>, Vec<f64>) = pts
        .iter()
        .map(|&(u, v)| ((u * c + v * s).abs(), (-u * s + v * c).abs()))
        .unzip();
    let q = |x: &mut Vec<f64>| {
        x.sort_by(|a, b| a.total_cmp(b));
        x[(x.len() as f64 * 0.995) as usize - 1]
    };
    let (hu, hv) = (q(&mut us) * 1.3, q(&mut vs) * 1.3);
    if !(hu > 0.0 && hv > 0.0) || hu.max(hv) > 0.6 {
        return None;
    }
    let dom = TangentDomain::new(axis, t1, hu, hv, n, n);
    // Simpson quadrature cannot integrate the jump of the pdf at the horizon: skip boxes that
    // straddle it (those lobes are covered by the sphere grid, whose rows align with θ = 90°).
    use bslc_testkit::chi2::Domain;
    for (u, v) in [(-hu, -hv), (-hu, hv), (hu, -hv), (hu, hv)] {
        let (w, _) = dom.params_to_dir(u, v)?;
        if w.z * axis.z <= 0.0 {
            return None;
        }
    }
    Some(dom)
}

/// cos θ of the circles inside a hemisphere on which `b`'s density given `wo` jumps. A rough
/// dielectric's transmission density is p_m(h)·(1 − F)·|dh/dwi| with the generalised half
/// vector h ∝ −(wo + η wi) (η = η_wi side / η_wo side); h is horizontal on the circle
/// wi.z = −wo.z/η, and beyond it the refracting microfacet would face down. GGX keeps
/// D(h) = α²/π > 0 for a horizontal h (Beckmann's D vanishes there), so the density drops from a
/// finite value to 0 across that circle, e.g. from ≈5 to 0 at θ = 93.3° for α = 1, θo = 85°
/// from outside. Reflection's circle wi.z = −wo.z lies in the other hemisphere (no jump).
pub fn density_z_breaks(b: &Bsdf, wo: Vec3) -> Vec<f64> {
    match &b.model {
        BsdfModel::RoughDielectric(d) if wo.z != 0.0 => {
            let eta = if wo.z > 0.0 { d.eta } else { 1.0 / d.eta } as f64;
            vec![-(wo.z as f64) / eta]
        }
        _ => Vec::new(),
    }
}

/// χ² tests of one (BSDF, wo, mode): a full-sphere test when `sphere`, and a zoomed test around
/// each given lobe axis whose pilot finds a compact lobe.
pub fn chi2_case(
    name: &str,
    b: &Bsdf,
    wo: Vec3,
    mode: TransportMode,
    axes: &[Vec3],
    sphere: bool,
    samples: usize,
) -> Vec<Chi2Report> {
    let mut out = Vec::new();
    let pdf = |w: Vec3| b.pdf(wo, w, mode) as f64;
    let mut run = |part: String, dom: &dyn Domain, seed: u64, quad_n: usize| {
        let cfg = Chi2Config {
            samples,
            seed,
            quad_n,
            min_expected: 5.0,
        };
        out.push(chi2::run(
            &format!("{name}-{part}"),
            dom,
            &cfg,
            sampler(b, wo, mode),
            pdf,
        ));
    };
    if sphere {
        // Row-aligned jumps of the density are integrated exactly by splitting the rows there.
        let dom = SphereDomain::new(Polar::Theta, 48, 96).with_z_breaks(&density_z_breaks(b, wo));
        run("sphere".into(), &dom, 11, 16);
    }
    for (i, axis) in axes.iter().enumerate() {
        if let Some(dom) = zoom_domain(b, wo, mode, *axis, 24) {
            run(format!("zoom{i}"), &dom, 12 + i as u64, 12);
        }
    }
    out
}

pub const ALPHAS: [f32; 6] = [1e-4, 1e-3, 0.01, 0.1, 0.5, 1.0];
pub const THETAS: [f32; 3] = [0.0, 45.0, 85.0];
pub const PHI_O: f32 = 0.7;

pub fn rough_conductor(ty: MicrofacetType, au: f32, av: f32, visible: bool) -> Bsdf {
    let (eta, k) = conductor_preset("Cu").unwrap();
    RoughConductor::new(ty, au, av, eta, k, Rgb::ONE, visible).into()
}

pub fn rough_dielectric(ty: MicrofacetType, au: f32, av: f32, visible: bool) -> Bsdf {
    RoughDielectric::new(ty, au, av, 1.5046, 1.000277, Rgb::ONE, Rgb::ONE, visible).into()
}
