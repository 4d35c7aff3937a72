//! `vcm` and `bslcvcm` (vertex connection and merging, integrator::bdpt::vcm): `mode = vc` is
//! `lvcbpt` bit for bit (η = 0 leaves every count and weight unchanged, merging draws no random
//! numbers); `bslcvcm` is `vcm` bit for bit on a diffuse-only scene (no culling-eligible vertex); 1
//! vs 2 threads bit-identical; merging only (`mode = vm`, progressive photon mapping) against the
//! Mitsuba 3 reference of the Cornell-box caustic scene; the bias at a fixed radius shrinks ∝ r²
//! (consistency); merging with infinite emitters (constant sky, envmap sun) is unbiased on an
//! unoccluded plane, where the kernel has no bias. The partition of unity with merging is in
//! bdpt_mis.rs (synthetic) and bdpt_mis_real.rs (real paths).

mod common;

use bslc_core::integrator::bdpt::vcm::{MergeOptions, VcmMode};
use bslc_core::integrator::bdpt::{
    BdptSettings, BslcIntegrator, BslcOptions, CullHook, LvcBptIntegrator, NoExtra,
};
use bslc_core::integrator::factory::{create_integrator, IntegratorOverrides};
use bslc_core::integrator::{render, Budget};
use common::{render_on_threads, run, scene};

const SDG: &str = "sdg-mirror-caustic/scene.xml";
const CBOX: &str = "mitsuba3-cbox/cbox.xml";

fn settings(max_depth: i32) -> BdptSettings {
    BdptSettings {
        max_depth,
        ..Default::default()
    }
}

fn vcm(max_depth: i32, merge: MergeOptions) -> LvcBptIntegrator<NoExtra> {
    let mut v = LvcBptIntegrator::new(settings(max_depth), 0, 0, NoExtra);
    v.merge = Some(merge);
    v
}

fn mode(mode: VcmMode) -> MergeOptions {
    MergeOptions {
        mode,
        ..Default::default()
    }
}

fn bit_equal(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// `mode = vc` renders `lvcbpt`'s image bit for bit on the glossy caustic scene (every
/// technique of LVC-BPT active), which is stronger than agreement in expectation.
#[test]
fn vc_mode_equals_lvcbpt() {
    let s = scene(SDG, &[("mirror_alpha", "0.01")], 24, 18);
    let mut l = LvcBptIntegrator::new(settings(8), 0, 0, NoExtra);
    let a = run(&s, &mut l, 8, 3).0;
    let b = run(&s, &mut vcm(8, mode(VcmMode::Vc)), 8, 3).0;
    assert!(a.iter().any(|&v| v > 0.0));
    assert!(bit_equal(&a, &b), "vcm mode=vc differs from lvcbpt");
    // Merging changes the image (the full mode is a different estimator).
    let c = run(&s, &mut vcm(8, mode(VcmMode::Vcm)), 8, 3).0;
    assert!(!bit_equal(&a, &c));
}

/// Diffuse-only scene: `bslcvcm` is `vcm` bit for bit (no culling-eligible vertex: no extra
/// count, no traversal, the eye sampler untouched), with merging active.
#[test]
fn bslcvcm_equals_vcm_on_diffuse_scene() {
    let s = scene(CBOX, &[], 24, 24);
    // 10× the default radius: at 576 light paths per pass merges are then frequent.
    let merge = MergeOptions {
        radius_factor: 0.03,
        ..Default::default()
    };
    let mut v = vcm(6, merge);
    let a = run(&s, &mut v, 8, 7).0;
    let mut inner = LvcBptIntegrator::new(settings(6), 0, 0, CullHook::new(BslcOptions::default()));
    inner.merge = Some(merge);
    let mut b = BslcIntegrator::new(inner);
    let img = run(&s, &mut b, 8, 7).0;
    assert!(a.iter().any(|&x| x > 0.0));
    assert_eq!(b.cull_totals().traversals, 0);
    assert!(bit_equal(&a, &img), "bslcvcm differs from vcm on cbox");
    let merges = v.stats.snapshot().merges;
    assert!(merges > 1000, "merging inactive: {merges} merges");
}

/// Same seed, 1 and 2 threads: identical images (the grid is built sequentially from the cache
/// in path order; merging draws no random numbers).
#[test]
fn vcm_bit_identical_on_one_and_two_threads() {
    let s = scene(SDG, &[("mirror_alpha", "0.001")], 16, 12);
    let a = render_on_threads(&s, &mut vcm(8, MergeOptions::default()), 1);
    let b = render_on_threads(&s, &mut vcm(8, MergeOptions::default()), 2);
    assert!(bit_equal(&a, &b), "vcm differs between 1 and 2 threads");
}

/// Loads the Cornell-box caustic scene (glass sphere and mirror) at the reference's settings
/// (refs/refs.json "cbox_caustic": 32×32, max_depth 6, scene's tent filter) with its reference
/// (image, variance of the mean).
fn cbox_caustic_with_reference() -> (bslc_core::LoadedScene, (Vec<f32>, Vec<f32>)) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let reference = match bslc_imageio::read_exr(root.join("refs/cbox_caustic.exr")) {
        Ok(i) => i,
        Err(e) => panic!("{e}"),
    };
    let mean = reference
        .to_rgb_interleaved()
        .expect("reference has R, G, B");
    let ch = |n: &str| reference.channel(n).expect("variance channel").data.clone();
    let (vr, vg, vb) = (ch("variance.R"), ch("variance.G"), ch("variance.B"));
    let var: Vec<f32> = (0..vr.len()).flat_map(|i| [vr[i], vg[i], vb[i]]).collect();
    let s = common::scene_with_filter(
        "mitsuba3-tutorials-cbox-caustic/cbox.xml",
        &[],
        32,
        32,
        None,
    );
    (s, (mean, var))
}

/// Relative MSE of image `a` against `b` over pixels with b > 0: mean of (a−b)²/(b² + 1e-4).
fn rel_mse(a: &[f32], b: &[f32]) -> f64 {
    let t: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2) / ((y as f64).powi(2) + 1e-4))
        .sum();
    t / a.len() as f64
}

/// Merging only (progressive photon mapping: emitter hits and merges, no connections) against
/// Mitsuba 3's path-traced reference of the Cornell-box caustic scene, whose floor caustic under
/// the glass sphere (L-S-S-D-E) only merging and light tracing sample efficiently. Merging is
/// biased (discs crossing edges and corners lose photons: measured mean −0.8 % at this radius,
/// r_0 = 1 % of the scene radius shrinking as i^(−1/8)), so the mean tolerance is 1 % + 3
/// standard errors as for the other caustic comparisons.
#[test]
#[ignore = "long: merging-only vs the Mitsuba cbox-caustic reference, 32x32 at 256 passes of 4096 light paths, ~10-40 s"]
fn merging_only_matches_mitsuba_cbox_caustic() {
    let (s, reference) = cbox_caustic_with_reference();
    let mut v = LvcBptIntegrator::new(settings(6), 4096, 0, NoExtra);
    v.merge = Some(MergeOptions {
        radius_factor: 0.01,
        mode: VcmMode::Vm,
        ..Default::default()
    });
    let img = run(&s, &mut v, 256, 5);
    eprintln!("relMSE {:.4}", rel_mse(&img.0, &reference.0));
    common::assert_means_agree("vm vs mitsuba cbox_caustic", &img, &reference);
    let merges = v.stats.snapshot().merges;
    eprintln!("{merges} merges");
    assert!(merges > 10_000, "{merges} merges");
}

/// A point light of intensity 1 at height h = 1 above a 40×40 diffuse plane (albedo 0.5), seen by
/// a camera at height 0.5 looking straight down with a 1° field of view (4×4 pixels, ρ < 0.005:
/// the irradiance E(ρ) = (1 + ρ²)^(−3/2) is constant there to 4e-5). With max_depth 2 and
/// `mode = vm` merging is the only technique (point light: no hit; no NEE), weight 1.
fn point_light_plane() -> bslc_core::LoadedScene {
    let sensor = common::sensor_xml(1.0, "0,0,0.5", "0,0,0", 4);
    common::load_xml(&format!(
        r#"<scene version="3.0.0">
  <integrator type="vcm"><integer name="max_depth" value="2"/></integrator>
  {sensor}
  <shape type="rectangle">
    <transform name="to_world"><scale value="20"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
  </shape>
  <emitter type="point">
    <point name="position" x="0" y="0" z="1"/>
    <rgb name="intensity" value="1"/>
  </emitter>
</scene>"#
    ))
}

/// Relative bias of merging at radius R at the centre of [`point_light_plane`]: the disc average
/// of E over E(0), (2/R²)(1 − (1 + R²)^(−1/2)) − 1 = −(3/4)R² + O(R⁴).
fn disc_bias(r: f64) -> f64 {
    let r2 = r * r;
    (2.0 / r2) * (1.0 - 1.0 / (1.0 + r2).sqrt()) - 1.0
}

/// Renders [`point_light_plane`] merging-only with r_0 = `r0`, schedule exponent `alpha`, for
/// `passes` passes of 30 000 light paths; returns the measured relative bias of the image mean
/// against L = a/π · I/h² and its standard error.
fn measured_bias(s: &bslc_core::LoadedScene, r0: f32, alpha: f32, passes: u32) -> (f64, f64) {
    let mut v = LvcBptIntegrator::new(settings(2), 30_000, 0, NoExtra);
    v.merge = Some(MergeOptions {
        radius: Some(r0),
        alpha,
        mode: VcmMode::Vm,
        ..Default::default()
    });
    let (img, var) = run(s, &mut v, passes, 11);
    let n = img.len() as f64;
    let mean = img.iter().map(|&x| x as f64).sum::<f64>() / n;
    // The pixels of one pass share its photons: the per-pixel variances of the mean are fully
    // correlated at worst, so the image mean's s.e. is at most their mean s.e.
    let se = var.iter().map(|&x| (x as f64).sqrt()).sum::<f64>() / n;
    let l0 = 0.5 / std::f64::consts::PI;
    (mean / l0 - 1.0, se / l0)
}

/// Consistency: at a fixed radius (radius_alpha = 1) the bias of merging is the disc average of
/// the irradiance minus its value, O(r²) for a smooth integrand ([`disc_bias`]): −2.9 % at
/// R = 0.2 and −10.6 % at R = 0.4. The measured bias must match the prediction within 4 standard
/// errors at each radius, and b(0.4)/b(0.2) the predicted 3.65 (r² up to the O(R⁴) term).
#[test]
fn merging_bias_shrinks_as_r_squared() {
    let s = point_light_plane();
    let mut measured = Vec::new();
    for r in [0.2f32, 0.4] {
        let (b, sb) = measured_bias(&s, r, 1.0, 128);
        let predicted = disc_bias(r as f64);
        eprintln!("R = {r}: bias {b:.5} ± {sb:.5}, predicted {predicted:.5}");
        assert!(
            (b - predicted).abs() <= 4.0 * sb,
            "R = {r}: bias {b:.5} ± {sb:.5}, predicted {predicted:.5}"
        );
        measured.push((b, sb));
    }
    let ratio = measured[1].0 / measured[0].0;
    let ratio_se = ratio
        * ((measured[0].1 / measured[0].0).powi(2) + (measured[1].1 / measured[1].0).powi(2))
            .sqrt();
    let predicted = disc_bias(0.4) / disc_bias(0.2);
    eprintln!("b(0.4)/b(0.2) = {ratio:.3} ± {ratio_se:.3} (predicted {predicted:.3}; pure r²: 4)");
    assert!(
        (ratio - predicted).abs() <= 4.0 * ratio_se,
        "{ratio} ± {ratio_se}"
    );
}

/// The radius schedule: with r_i = r_0 · i^((a−1)/2) the bias after N passes is the mean of the
/// passes' biases, (1/N) Σ_i b(r_i), which falls as N^(a−1) (a = 0.5: from −31.5 % of the first
/// pass to −15.9 % after 16 and −7.1 % after 128 passes here, r_0 = 0.8). The measured bias must match that prediction
/// within 4 standard errors at N = 16 and N = 128, and fall between them.
#[test]
#[ignore = "long: progressive radius schedule on the point-light plane, 16 + 128 passes of 30k light paths, ~10 s"]
fn merging_bias_follows_the_radius_schedule() {
    let s = point_light_plane();
    let (r0, a) = (0.8f64, 0.5f64);
    let mut measured = Vec::new();
    for n in [16u32, 128] {
        let (b, sb) = measured_bias(&s, r0 as f32, a as f32, n);
        let predicted = (1..=n)
            .map(|i| disc_bias(r0 * (i as f64).powf((a - 1.0) * 0.5)))
            .sum::<f64>()
            / n as f64;
        eprintln!("N = {n}: bias {b:.5} ± {sb:.5}, predicted {predicted:.5}");
        assert!(
            (b - predicted).abs() <= 4.0 * sb,
            "N = {n}: bias {b:.5} ± {sb:.5}, predicted {predicted:.5}"
        );
        measured.push((b, sb));
    }
    let (early, late) = (measured[0], measured[1]);
    assert!(
        late.0 - early.0 > 4.0 * (early.1.powi(2) + late.1.powi(2)).sqrt(),
        "bias did not fall: {early:?} -> {late:?}"
    );
}

/// `radius_pixels`: r_0 = k pixel footprints at the depth of the scene's centre. On
/// [`point_light_plane`] (centre at the plane, depth 0.5, fov_x 1°, 4 pixels) one footprint is
/// 2·tan(0.5°)·0.5/4 = 2.1817e-3; the XML value reaches the integrator, and `radius` wins.
#[test]
fn radius_in_pixel_footprints() {
    use bslc_core::integrator::factory::{create_integrator, AnyIntegrator, IntegratorOverrides};
    let s = point_light_plane();
    let footprint = 2.0 * (0.5f64.to_radians()).tan() * 0.5 / 4.0;
    let o = MergeOptions {
        radius_pixels: Some(2.0),
        ..Default::default()
    };
    let r = o.base_radius(&s.scene) as f64;
    assert!(
        (r - 2.0 * footprint).abs() < 1e-6 * footprint,
        "{r} vs {}",
        2.0 * footprint
    );
    let o = MergeOptions {
        radius: Some(0.1),
        ..o
    };
    assert_eq!(o.base_radius(&s.scene), 0.1);
    let ov = IntegratorOverrides {
        merge: bslc_core::integrator::factory::MergeOverrides {
            radius_pixels: Some(3.0),
            ..Default::default()
        },
        ..Default::default()
    };
    let (integ, _) = match create_integrator(&s.desc, s.integrator, &ov) {
        Ok(x) => x,
        Err(e) => panic!("{}", e.message),
    };
    let AnyIntegrator::Lvc(v) = integ else {
        panic!("vcm is not an LVC integrator");
    };
    assert_eq!(v.merge.and_then(|m| m.radius_pixels), Some(3.0));
}

/// The memory estimate counts the merge grid with merging on, at the size the grid has after a
/// pass (its term within 10 % of the built grid's heap bytes: the pilot's cached vertices per
/// path against the pass's; fixed seed, so the figure is deterministic), and not with `mode = vc`.
#[test]
fn memory_estimate_counts_the_merge_grid() {
    use bslc_core::integrator::bdpt::vcm::HashGrid;
    use bslc_core::integrator::factory::AnyIntegrator;
    use bslc_core::memory::estimate;
    let s = scene(SDG, &[("mirror_alpha", "0.001")], 64, 48);
    let grid_term = |m: MergeOptions| {
        let any = AnyIntegrator::Lvc(Box::new(vcm(12, m)));
        let e = estimate(&s.scene, &any, 1, false);
        e.terms
            .iter()
            .find(|t| t.0.starts_with("merge grid"))
            .map(|t| t.1)
    };
    assert_eq!(grid_term(mode(VcmMode::Vc)), None);
    let est = grid_term(mode(VcmMode::Vcm)).expect("no merge grid term with merging on");
    let mut v = vcm(12, mode(VcmMode::Vcm));
    run(&s, &mut v, 1, 1);
    let cached = v.cache().len() as u64;
    let built = v.merge_grid_bytes();
    // The built grid holds exactly the layout bytes_for describes.
    assert_eq!(
        built,
        HashGrid::bytes_for(cached).0,
        "{cached} cached vertices"
    );
    // 8–12 B per cached vertex.
    let per_vertex = built as f64 / cached as f64;
    assert!(
        (8.0..=12.0).contains(&per_vertex),
        "{per_vertex} B per vertex"
    );
    let ratio = est as f64 / built as f64;
    eprintln!(
        "merge grid: estimate {est} B, built {built} B ({cached} vertices), ratio {ratio:.3}"
    );
    assert!(
        (0.9..=1.1).contains(&ratio),
        "estimate {est} vs built {built}"
    );
}

/// A diffuse plane (albedo 0.5, 40×40, facing +y) under an environment emitter only, seen
/// straight down by a 1° camera from height 0.5 (4×4 pixels), max_depth 2 (E-D-environment
/// paths only). The environment is at infinity and nothing occludes the plane, so the
/// irradiance is the same at every point of it: merging has no kernel bias here at any radius,
/// and an exact comparison of the image mean is a test of the merge's densities for infinite
/// emitters (photons from the disk of the bounding sphere, p_pos = 1/(πR²), solid-angle x_0).
fn plane_under(emitter: &str) -> bslc_core::LoadedScene {
    common::load_xml(&format!(
        r#"<scene version="3.0.0">
  <sensor type="perspective">
    <float name="fov" value="1"/>
    <transform name="to_world"><lookat origin="0,0.5,0" target="0,0,0" up="0,0,1"/></transform>
    <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="box"/></film>
  </sensor>
  <shape type="rectangle">
    <transform name="to_world"><rotate x="1" angle="-90"/><scale value="20"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
  </shape>
  {emitter}
</scene>"#
    ))
}

/// Image mean of `img` and a conservative standard error (the pixels of one pass share its
/// photons, so their errors may be fully correlated: the mean of the per-pixel s.e.).
fn mean_and_se(img: &(Vec<f32>, Vec<f32>)) -> (f64, f64) {
    let n = img.0.len() as f64;
    let mean = img.0.iter().map(|&x| x as f64).sum::<f64>() / n;
    let se = img.1.iter().map(|&x| (x as f64).sqrt()).sum::<f64>() / n;
    (mean, se)
}

/// Merging with infinite emitters: `mode = vm` (merges and emitter hits only) and `mode = vcm`
/// on [`plane_under`] a constant sky (exact value ρ·L = 0.5·2) and the importance-sampled
/// sun-and-sky envmap of scenes/test/sun_mirror (against `path` at 4096 spp). With r_0 = 8 and
/// 5 000 light paths a pass, ≈ 100 photons fall within r of each eye vertex per pass and merging
/// carries 99 % of the image in both modes: a wrong photon density or count moves the mean by
/// more than the tolerance (4 conservative standard errors, ≈ 3.5 % here, at most 4 %).
#[test]
fn merging_with_infinite_emitters_is_unbiased() {
    let envmap = r#"<emitter type="envmap"><string name="filename" value="../../scenes/test/sun_mirror/sun_sky.exr"/></emitter>"#;
    let constant = r#"<emitter type="constant"><rgb name="radiance" value="2"/></emitter>"#;
    for (name, emitter) in [("constant", constant), ("envmap", envmap)] {
        let s = plane_under(emitter);
        let (expected, expected_se) = if name == "constant" {
            (0.5 * 2.0, 0.0)
        } else {
            // `path` (NEE + BSDF sampling, MIS): its pixels are independent, so the image
            // mean's s.e. is sqrt(Σ var)/n.
            let overrides = IntegratorOverrides {
                type_name: Some("path".into()),
                max_depth: Some(2),
                ..Default::default()
            };
            let mut p = match create_integrator(&s.desc, None, &overrides) {
                Ok((p, _)) => p,
                Err(e) => panic!("path: {}", e.message),
            };
            let out = p.render(&s.scene, Budget::Samples(4096), 5, |_| {});
            let (img, var) = (out.film.image(), out.film.variance_of_mean());
            let n = img.len() as f64;
            let mean = img.iter().map(|&x| x as f64).sum::<f64>() / n;
            (mean, var.iter().map(|&x| x as f64).sum::<f64>().sqrt() / n)
        };
        for m in [VcmMode::Vm, VcmMode::Vcm] {
            let mut v = LvcBptIntegrator::new(settings(2), 5_000, 0, NoExtra);
            v.merge = Some(MergeOptions {
                radius: Some(8.0),
                alpha: 1.0,
                mode: m,
                ..Default::default()
            });
            let out = render(&s.scene, &mut v, Budget::Samples(128), 7, |_| {});
            let (mean, se) = mean_and_se(&(out.film.image(), out.film.variance_of_mean()));
            let tol = 4.0 * (se * se + expected_se * expected_se).sqrt();
            eprintln!(
                "{name} {m:?}: mean {mean:.5} ± {se:.5}, expected {expected:.5} ± {expected_se:.5}; {:?}",
                out.statistics
            );
            assert!(
                (mean - expected).abs() <= tol && tol <= 0.04 * expected,
                "{name} {m:?}: mean {mean} ± {se}, expected {expected} ± {expected_se}"
            );
        }
    }
}
