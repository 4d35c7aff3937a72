//! Emitter sampling tests, one scene per emitter type (area on a mesh and on a sphere, point, spot,
//! directional, constant, envmap):
//!
//! - `sample_li`'s solid-angle pdf equals `pdf_li` at the sampled point (non-delta emitters);
//! - incident sampling integrates to the closed-form ∫ Le dω over the emitter's visible solid angle
//!   (E[L / pdf] from a fixed point);
//! - emission sampling integrates to the emitted power Φ = E[Le |cos θ| / (pdf_pos · pdf_dir)]
//!   (closed forms: π A Le for a one-sided area light, 4π I for a point, 2π I ∫ falloff sin θ dθ
//!   for a spot, E · π r² for a directional light through its disk of radius r, π r² ∫ L dω for
//!   environments), and `pdf_le` reproduces `sample_le`'s densities;
//! - light selection frequencies match `pmf`;
//! - envmap direction sampling passes a χ² test against `pdf_li`.
//!
//! Monte Carlo tolerances are 5 standard errors (estimated from the samples themselves) plus a
//! stated quadrature/float allowance; seeds are fixed.

use bslc_core::build::build_desc;
use bslc_core::light::Light;
use bslc_core::{BuildOptions, LoadedScene, Scene};
use bslc_math::{Pcg32, Rgb, Vec2, Vec3};
use std::f64::consts::PI;

fn load(body: &str) -> LoadedScene {
    let xml = format!(
        r#"<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="45"/>
    <transform name="to_world"><lookat origin="0,0,6" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
  </sensor>
  <shape type="rectangle">
    <transform name="to_world"><scale value="3"/><translate value="0,0,-2"/></transform>
    <bsdf type="diffuse"/>
  </shape>
  {body}
</scene>"#
    );
    let (desc, diags) = match bslc_scene::load_str(&xml, std::path::Path::new("test.xml"), &[]) {
        Ok(x) => x,
        Err(e) => panic!("{}", e.render()),
    };
    match build_desc(desc, diags, &BuildOptions::default()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

fn museum() -> String {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes/mitsuba3-data-tests/common/textures/museum.exr");
    p.to_string_lossy().into_owned()
}

const AREA_MESH: &str = r#"<shape type="rectangle">
    <transform name="to_world"><scale x="0.5" y="0.25" z="1"/><rotate x="1" angle="20"/><translate value="0.2,0.1,1"/></transform>
    <emitter type="area"><rgb name="radiance" value="2, 3, 4"/></emitter>
  </shape>"#;
const AREA_SPHERE: &str = r#"<shape type="sphere">
    <point name="center" x="0.3" y="-0.2" z="0.5"/><float name="radius" value="0.4"/>
    <emitter type="area"><rgb name="radiance" value="1.5"/></emitter>
  </shape>"#;
const POINT: &str = r#"<emitter type="point"><point name="position" x="0.1" y="0.5" z="1"/><rgb name="intensity" value="5"/></emitter>"#;
const SPOT: &str = r#"<emitter type="spot"><float name="cutoff_angle" value="30"/><float name="beam_width" value="20"/>
    <rgb name="intensity" value="4"/>
    <transform name="to_world"><lookat origin="0,1,2" target="0,0,-2" up="0,1,0"/></transform></emitter>"#;
const DIRECTIONAL: &str = r#"<emitter type="directional"><vector name="direction" x="0.2" y="-0.3" z="-1"/><rgb name="irradiance" value="2"/></emitter>"#;
const CONSTANT: &str = r#"<emitter type="constant"><rgb name="radiance" value="1.5"/></emitter>"#;

fn envmap_xml() -> String {
    format!(
        r#"<emitter type="envmap"><string name="filename" value="{}"/><float name="scale" value="2"/>
    <transform name="to_world"><rotate y="1" angle="30"/><rotate x="1" angle="-10"/></transform></emitter>"#,
        museum()
    )
}

fn lum(c: Rgb) -> f64 {
    (c.x as f64 + c.y as f64 + c.z as f64) / 3.0
}

/// Reference point from which incident sampling is tested (in front of every emitter).
const P_REF: Vec3 = Vec3::new(0.05, -0.1, 2.5);

fn single_light(s: &LoadedScene) -> &Light {
    assert_eq!(s.scene.lights.len(), 1);
    &s.scene.lights[0]
}

/// Mean and standard error of `n` draws of `sample`, which returns a sample's value and, when
/// its two densities (the sampler's and the evaluator's) disagree, a description. A
/// piecewise-constant envmap density jumps at texel edges, and the uv → direction → uv round trip
/// moves samples lying within ~1e-4 texel of an edge across it: 1 in 10⁴ may disagree.
fn estimate(what: &str, n: usize, mut sample: impl FnMut() -> (f64, Option<String>)) -> (f64, f64) {
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    let mut mismatches = 0usize;
    let mut first_mismatch: Option<String> = None;
    for _ in 0..n {
        let (v, mismatch) = sample();
        if let Some(m) = mismatch {
            mismatches += 1;
            first_mismatch.get_or_insert(m);
        }
        s1 += v;
        s2 += v * v;
    }
    assert!(
        mismatches as f64 <= 1e-4 * n as f64,
        "{what} for {mismatches} of {n} samples, first: {}",
        first_mismatch.unwrap_or_default()
    );
    let m = s1 / n as f64;
    let var = (s2 / n as f64 - m * m).max(0.0);
    (m, (var / n as f64).sqrt())
}

/// E[L / pdf] over `n` incident samples: (mean channel average, standard error); also checks
/// pdf_li against each sample's pdf.
fn incident_integral(scene: &Scene, light: &Light, n: usize, seed: u64) -> (f64, f64) {
    let mut rng = Pcg32::new(seed, 3);
    let what = format!("{}: pdf_li != sample_li pdf", light.type_name);
    estimate(&what, n, || {
        let u = Vec2::new(rng.next_f32(), rng.next_f32());
        match light.sample_li(scene, P_REF, u) {
            Some(ls) if ls.pdf > 0.0 => {
                assert!(
                    (ls.wi.length() - 1.0).abs() < 1e-4,
                    "{}: wi not unit",
                    light.type_name
                );
                let mut mismatch = None;
                if !ls.delta {
                    let p = if ls.infinite { P_REF + ls.wi } else { ls.p };
                    let q = light.pdf_li(scene, P_REF, p, ls.n);
                    if (q - ls.pdf).abs() > 2e-3 * ls.pdf {
                        mismatch = Some(format!("u {u:?}: pdf_li {q} vs {}", ls.pdf));
                    }
                }
                (lum(ls.radiance) / ls.pdf as f64, mismatch)
            }
            _ => (0.0, None),
        }
    })
}

/// Φ estimate from emission sampling (channel average) and its standard error; checks pdf_le.
fn emitted_power(scene: &Scene, light: &Light, n: usize, seed: u64) -> (f64, f64) {
    let mut rng = Pcg32::new(seed, 5);
    let what = format!(
        "{}: pdf_le direction density differs from sample_le's",
        light.type_name
    );
    estimate(&what, n, || {
        let up = Vec2::new(rng.next_f32(), rng.next_f32());
        let ud = Vec2::new(rng.next_f32(), rng.next_f32());
        match light.sample_le(scene, up, ud) {
            Some(s) if s.pdf_pos > 0.0 && s.pdf_dir > 0.0 => {
                let (pp, pd) = light.pdf_le(scene, s.n, s.dir);
                assert!(
                    (pp - s.pdf_pos).abs() <= 1e-4 * s.pdf_pos,
                    "{}: pdf_le pos {pp} vs {}",
                    light.type_name,
                    s.pdf_pos
                );
                // Texel-edge round trips of envmaps: counted, see `estimate`.
                let mismatch = ((pd - s.pdf_dir).abs() > 2e-3 * s.pdf_dir)
                    .then(|| format!("pdf_le dir {pd} vs {}", s.pdf_dir));
                // Delta positions: the "cosine" is 1 (intensity is per solid angle).
                let cos = if s.delta_pos {
                    1.0
                } else {
                    s.n.dot(s.dir).abs() as f64
                };
                (
                    lum(s.le) * cos / (s.pdf_pos as f64 * s.pdf_dir as f64),
                    mismatch,
                )
            }
            _ => (0.0, None),
        }
    })
}

fn assert_close(what: &str, (m, se): (f64, f64), exact: f64, rel_allow: f64) {
    let tol = 5.0 * se + rel_allow * exact.abs();
    assert!(
        (m - exact).abs() <= tol,
        "{what}: estimate {m} ± {se} vs exact {exact} (tolerance {tol})"
    );
}

/// Solid angle of a triangle seen from the origin (Van Oosterom & Strackee 1983).
fn triangle_solid_angle(a: glam::DVec3, b: glam::DVec3, c: glam::DVec3) -> f64 {
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c)).abs();
    let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * num.atan2(den)
}

/// The corners of the AREA_MESH rectangle (same transform as the XML, applied here in f64).
fn area_mesh_corners() -> [glam::DVec3; 4] {
    let m = glam::DMat4::from_translation(glam::dvec3(0.2, 0.1, 1.0))
        * glam::DMat4::from_rotation_x(20f64.to_radians())
        * glam::DMat4::from_scale(glam::dvec3(0.5, 0.25, 1.0));
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(x, y)| m.transform_point3(glam::dvec3(x, y, 0.0)))
}

const N: usize = 200_000;

#[test]
fn area_mesh_incident_and_emission() {
    let s = load(AREA_MESH);
    let l = single_light(&s);
    let p = P_REF.as_dvec3();
    let c = area_mesh_corners().map(|x| x - p);
    let omega = triangle_solid_angle(c[0], c[1], c[2]) + triangle_solid_angle(c[0], c[2], c[3]);
    // The rectangle's normal is +z rotated by 20° about x: P_REF is on its emitting side.
    assert_close(
        "area mesh ∫Le dω",
        incident_integral(&s.scene, l, N, 1),
        3.0 * omega,
        1e-4,
    );
    let area = 4.0 * 0.5 * 0.25;
    assert_close(
        "area mesh power",
        emitted_power(&s.scene, l, N, 2),
        PI * area * 3.0,
        1e-4,
    );
}

#[test]
fn area_mesh_is_one_sided() {
    let s = load(AREA_MESH);
    let l = single_light(&s);
    // Behind the emitter (its normal points to +z, tilted): no incident sample has radiance.
    let behind = Vec3::new(0.2, 0.1, 0.0);
    let mut rng = Pcg32::new(9, 9);
    for _ in 0..1000 {
        let u = Vec2::new(rng.next_f32(), rng.next_f32());
        if let Some(ls) = l.sample_li(&s.scene, behind, u) {
            assert!(
                ls.radiance == Rgb::ZERO || ls.pdf == 0.0,
                "emission from behind: {ls:?}"
            );
        }
    }
}

#[test]
fn area_sphere_incident_and_emission() {
    let s = load(AREA_SPHERE);
    let l = single_light(&s);
    let d = (P_REF.as_dvec3() - glam::dvec3(0.3, -0.2, 0.5)).length();
    let cos_max = (1.0 - (0.4 / d) * (0.4 / d)).sqrt();
    assert_close(
        "sphere ∫Le dω",
        incident_integral(&s.scene, l, N, 3),
        1.5 * 2.0 * PI * (1.0 - cos_max),
        1e-4,
    );
    assert_close(
        "sphere power",
        emitted_power(&s.scene, l, N, 4),
        PI * 4.0 * PI * 0.16 * 1.5,
        1e-4,
    );
}

#[test]
fn point_incident_and_emission() {
    let s = load(POINT);
    let l = single_light(&s);
    let ls = l
        .sample_li(&s.scene, P_REF, Vec2::new(0.3, 0.7))
        .expect("point sample");
    let d2 = (Vec3::new(0.1, 0.5, 1.0) - P_REF).length_squared();
    assert!(ls.delta && (ls.radiance.x - 5.0 / d2).abs() < 1e-5 * (5.0 / d2));
    assert_close(
        "point power",
        emitted_power(&s.scene, l, N, 5),
        4.0 * PI * 5.0,
        1e-4,
    );
}

#[test]
fn spot_emission_matches_falloff_integral() {
    let s = load(SPOT);
    let l = single_light(&s);
    // Mitsuba's spot: 1 inside beam_width, linear in angle down to 0 at cutoff_angle.
    let (cut, beam) = (30f64.to_radians(), 20f64.to_radians());
    let m = 200_000;
    let mut integral = 0.0;
    for i in 0..m {
        let t = (i as f64 + 0.5) / m as f64 * cut;
        let f = if t <= beam {
            1.0
        } else {
            (cut - t) / (cut - beam)
        };
        integral += f * t.sin() * cut / m as f64;
    }
    assert_close(
        "spot power",
        emitted_power(&s.scene, l, N, 6),
        2.0 * PI * 4.0 * integral,
        1e-4,
    );
    // On the axis, at distance d: intensity / d².
    let p = Vec3::new(0.0, 1.0, 2.0) + Vec3::new(0.0, -1.0, -4.0).normalize() * 2.0;
    let ls = l
        .sample_li(&s.scene, p, Vec2::new(0.5, 0.5))
        .expect("spot sample on axis");
    assert!((ls.radiance.x - 1.0).abs() < 1e-4, "{:?}", ls.radiance);
    // Outside the cone: nothing.
    let off = Vec3::new(3.0, 1.0, 1.5);
    assert!(l
        .sample_li(&s.scene, off, Vec2::new(0.5, 0.5))
        .is_none_or(|x| x.radiance == Rgb::ZERO));
}

#[test]
fn directional_emission_and_incident() {
    let s = load(DIRECTIONAL);
    let l = single_light(&s);
    let r = s.scene.bounds_radius as f64;
    assert_close(
        "directional power",
        emitted_power(&s.scene, l, 10_000, 7),
        2.0 * PI * r * r,
        1e-4,
    );
    let ls = l
        .sample_li(&s.scene, P_REF, Vec2::new(0.1, 0.2))
        .expect("directional");
    let d = Vec3::new(0.2, -0.3, -1.0).normalize();
    assert!(ls.delta && ls.infinite && (ls.wi + d).length() < 1e-5);
    assert_eq!(ls.radiance, Rgb::splat(2.0));
}

#[test]
fn constant_incident_and_emission() {
    let s = load(CONSTANT);
    let l = single_light(&s);
    assert_close(
        "constant ∫L dω",
        incident_integral(&s.scene, l, N, 8),
        1.5 * 4.0 * PI,
        1e-5,
    );
    let r = s.scene.bounds_radius as f64;
    assert_close(
        "constant power",
        emitted_power(&s.scene, l, N, 9),
        1.5 * 4.0 * PI * PI * r * r,
        1e-4,
    );
}

/// ∫ L dω of the environment by midpoint quadrature over world directions in (θ, φ).
fn env_integral(l: &Light) -> f64 {
    let (nt, np) = (1024, 2048);
    let mut acc = 0.0;
    for i in 0..nt {
        let t = (i as f64 + 0.5) / nt as f64 * PI;
        let st = t.sin();
        for j in 0..np {
            let ph = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
            let w = glam::dvec3(st * ph.cos(), st * ph.sin(), t.cos()).as_vec3();
            acc += lum(l.environment_radiance(w)) * st;
        }
    }
    acc * (PI / nt as f64) * (2.0 * PI / np as f64)
}

#[test]
fn envmap_incident_and_emission() {
    let s = load(&envmap_xml());
    let l = single_light(&s);
    let exact = env_integral(l);
    // The quadrature resolves the map's texels (it is at most 1024 wide) to about 0.2 %.
    assert_close(
        "envmap ∫L dω",
        incident_integral(&s.scene, l, N, 10),
        exact,
        3e-3,
    );
    let r = s.scene.bounds_radius as f64;
    assert_close(
        "envmap power",
        emitted_power(&s.scene, l, N, 11),
        PI * r * r * exact,
        3e-3,
    );
}

#[test]
fn envmap_sampling_chi2() {
    use bslc_testkit::chi2::{self, Chi2Config, Polar, SphereDomain};
    let s = load(&envmap_xml());
    let l = single_light(&s);
    let domain = SphereDomain::new(Polar::CosTheta, 32, 64);
    let cfg = Chi2Config {
        samples: 400_000,
        // The density is piecewise constant over 512×256 texels: fine quadrature per cell.
        quad_n: 24,
        ..Default::default()
    };
    let report = chi2::run(
        "envmap sample_li",
        &domain,
        &cfg,
        |u| {
            l.sample_li(&s.scene, P_REF, Vec2::new(u[1], u[2]))
                .map(|x| x.wi)
        },
        |w| l.pdf_li(&s.scene, P_REF, P_REF + w, -w) as f64,
    );
    chi2::assert_all_pass(&[report], 0.01);
}

#[test]
fn light_selection_matches_pmf() {
    let body = format!("{AREA_MESH}{AREA_SPHERE}{POINT}{SPOT}{DIRECTIONAL}");
    let s = load(&body);
    let sel = &s.scene.light_selection;
    let nl = s.scene.lights.len();
    assert_eq!(nl, 5);
    let total: f64 = (0..nl as u32).map(|i| sel.pmf(i) as f64).sum();
    assert!((total - 1.0).abs() < 1e-5, "pmf sums to {total}");
    let n = 400_000;
    let mut counts = vec![0usize; nl];
    let mut rng = Pcg32::new(12, 1);
    for _ in 0..n {
        let u = rng.next_f32();
        let (i, pmf, ur) = sel.sample(u).expect("lights exist");
        assert_eq!(pmf, sel.pmf(i));
        assert!((0.0..1.0).contains(&ur), "rescaled u {ur}");
        counts[i as usize] += 1;
    }
    for (i, &c) in counts.iter().enumerate() {
        let p = sel.pmf(i as u32) as f64;
        let f = c as f64 / n as f64;
        let se = (p * (1.0 - p) / n as f64).sqrt();
        assert!(
            (f - p).abs() <= 5.0 * se + 1e-6,
            "light {i}: frequency {f} vs pmf {p}"
        );
    }
}
