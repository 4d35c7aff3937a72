//! The `decompose` AOVs (crates/core/src/integrator/bdpt/decompose.rs) on sdg-mirror-caustic at
//! α = 1e-3 (culling active), 40×30: per pixel, the technique channels plus the light-tracing
//! splats are the image and the class channels sum to the technique channels (up to f32
//! rounding); classes that cannot occur are exactly zero (the camera sees only the mirror, so
//! every path starts E G; `lvcbpt` has no culled connections); and each class is a path-space
//! integral, so its image mean agrees between `lvcbpt` and `bslc` (different techniques and
//! weights) within a z-bound from the seed-to-seed spread.

use bslc_core::integrator::bdpt::bslc::{BslcOptions, CullHook};
use bslc_core::integrator::bdpt::decompose::{Code, Decompose};
use bslc_core::integrator::bdpt::{BdptSettings, BslcIntegrator, LvcBptIntegrator, NoExtra};
use bslc_core::integrator::{render, Budget, Integrator};

mod common;
use common::scene;

const SDG: &str = "sdg-mirror-caustic/scene.xml";
const DEPTH: u32 = 5;

fn settings() -> BdptSettings {
    BdptSettings {
        max_depth: 8,
        decompose: Some(Decompose {
            depth: DEPTH,
            prefix: Code::default(),
            alpha_max: 0.15,
            base: 0,
        }),
        ..Default::default()
    }
}

/// Per render: image, splat image, and every decomposition channel (name → interleaved RGB).
struct Channels {
    image: Vec<f32>,
    splats: Vec<f32>,
    ch: Vec<(String, Vec<f32>)>,
}

impl Channels {
    fn get(&self, name: &str) -> &[f32] {
        match self.ch.iter().find(|(n, _)| n == name) {
            Some((_, v)) => v,
            None => panic!("no channel {name}"),
        }
    }
    fn sum(&self, prefix: &str) -> Vec<f32> {
        let mut out = vec![0.0f32; self.image.len()];
        for (_, v) in self.ch.iter().filter(|(n, _)| n.starts_with(prefix)) {
            out.iter_mut().zip(v).for_each(|(o, x)| *o += x);
        }
        out
    }
    fn mean(&self, name: &str) -> f64 {
        let v = self.get(name);
        v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64
    }
}

fn channels<I: Integrator>(
    s: &bslc_core::LoadedScene,
    integ: &mut I,
    spp: u32,
    seed: u64,
) -> Channels {
    let names = integ.aov_names();
    let out = render(&s.scene, integ, Budget::Samples(spp), seed, |_| {});
    let ch = names
        .chunks(3)
        .enumerate()
        .map(|(k, n)| {
            let stem = n[0].trim_end_matches(".R").to_string();
            (stem, out.film.aov(3 * k, 3))
        })
        .collect();
    Channels {
        image: out.film.image(),
        splats: out.film.splat_image(),
        ch,
    }
}

fn sdg() -> bslc_core::LoadedScene {
    scene(SDG, &[("mirror_alpha", "0.001")], 40, 30)
}

fn bslc() -> BslcIntegrator {
    BslcIntegrator::new(LvcBptIntegrator::new(
        settings(),
        0,
        0,
        CullHook::new(BslcOptions::default()),
    ))
}

#[test]
fn channels_sum_to_the_image_and_impossible_classes_are_zero() {
    let s = sdg();
    let c = channels(&s, &mut bslc(), 8, 7);
    let tech = c.sum("dec_");
    let cls = c.sum("cls_");
    let mut max_rel = 0.0f32;
    for p in 0..c.image.len() {
        let scale = c.image[p].abs().max(1e-3);
        // Σ techniques + splats = image; Σ classes = Σ techniques (same values, other groups).
        let e1 = (tech[p] + c.splats[p] - c.image[p]).abs() / scale;
        let e2 = (cls[p] - tech[p]).abs() / scale;
        max_rel = max_rel.max(e1).max(e2);
    }
    assert!(max_rel < 1e-4, "decomposition off the image by {max_rel}");
    // Something was decomposed: culled connections and the direct light of the floor seen in
    // the mirror both carry a real part of the image.
    let img_mean = c.image.iter().map(|&x| x as f64).sum::<f64>() / c.image.len() as f64;
    assert!(
        c.mean("dec_cull") > 0.05 * img_mean,
        "culling share too small"
    );
    assert!(c.mean("cls_EGDL") > 0.05 * img_mean, "EGDL share too small");
    // The camera sees only the mirror: no class starting E D, E S or E L has any value.
    for (n, v) in &c.ch {
        let sig = n.trim_start_matches("cls_");
        if n.starts_with("cls_") && sig != "other" && !sig.starts_with("EG") {
            assert!(v.iter().all(|&x| x == 0.0), "{n} is not zero");
        }
    }
    // lvcbpt has no culling technique.
    let mut l = LvcBptIntegrator::new(settings(), 0, 0, NoExtra);
    let cl = channels(&s, &mut l, 2, 7);
    assert!(cl.get("dec_cull").iter().all(|&x| x == 0.0));
}

/// Class means of `lvcbpt` and `bslc` agree: each class is the same path-space integral.
#[test]
fn class_means_agree_between_lvcbpt_and_bslc() {
    let s = sdg();
    const K: u64 = 4;
    let classes = ["cls_EGDL", "cls_EGDSSL", "cls_EGDGL", "cls_EGSSDL"];
    let mut all = vec![[[0.0f64; K as usize]; 2]; classes.len()];
    for k in 0..K {
        let a = channels(
            &s,
            &mut LvcBptIntegrator::new(settings(), 0, 0, NoExtra),
            8,
            100 + k,
        );
        let b = channels(&s, &mut bslc(), 8, 200 + k);
        for (ci, n) in classes.iter().enumerate() {
            all[ci][0][k as usize] = a.mean(n);
            all[ci][1][k as usize] = b.mean(n);
        }
    }
    for (ci, n) in classes.iter().enumerate() {
        let stats = |x: &[f64; K as usize]| {
            let mu = x.iter().sum::<f64>() / K as f64;
            let var = x.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / (K - 1) as f64;
            (mu, var / K as f64)
        };
        let (ma, va) = stats(&all[ci][0]);
        let (mb, vb) = stats(&all[ci][1]);
        assert!(ma > 0.0 && mb > 0.0, "{n}: empty class ({ma}, {mb})");
        // Student t with 2·(K−1) = 6 degrees of freedom: |t| < 5.96 at two-sided 0.1 %.
        let z = (ma - mb) / (va + vb).sqrt().max(1e-12);
        assert!(z.abs() < 5.96, "{n}: lvcbpt {ma} vs bslc {mb} (t = {z})");
    }
}
