//! Culling cost per glossy eye vertex with the renderer's own light vertices (docs/culling.md,
//! "Culling overhead"; issue #11: growth of the cost from 1e4 to 1e6 cached vertices).
//!
//! `cullbench -- scaling` (crates/cull) measures synthetic points; this benchmark fills the
//! culling BVH from `bslc`'s own light pass on sdg-mirror-caustic: passes of `bslc` with
//! N_L = 2¹⁸ light paths each are traced (`begin_pass`, seed 0, passes 0, 1, …) and the culling
//! set V_B of each (cache vertices with light index ≥ 2 that are not near-specular,
//! [`in_culling_set`], the set `bslc` builds its BVH over) is
//! pooled until 1e6 positions are collected; the BVH over the first N of them (whole light
//! paths, in the renderer's order) is then built for N = 1e4, 1e5, 1e6. The queries are real
//! glossy eye vertices: the first hits of camera rays through 4000 random film positions (fixed
//! seed) whose lobe [`eye_lobe`] is culling-eligible (the near-mirror), with the renderer's
//! default options. Two C: the renderer's default (`c_rel` = [`DEFAULT_C_REL`], C = c_rel·R²,
//! docs/algorithm.md §e.8 — not normalised by N, so the accepted count grows ∝ N outside the lobe
//! core) and C calibrated per N for ≈ 4 accepted vertices per query (a constant output size: the
//! cost of the search itself).
//!
//! Printed per α and N: the number of tree nodes whose box contains the eye vertex (N = 1e4 and 1e5
//! only; see [`nodes_containing_z`]), boxes tested, P evaluations and accepted vertices per query
//! (deterministic), and CPU µs per query (the thread's CPU clock, best of 3, one thread), with the
//! growth 1e4 → 1e6.
//!
//! Run: `cargo run --release -p bslc-core --example cullreal -- [QUERIES]` (default 4000).

use bslc_core::build::build_scene;
use bslc_core::integrator::bdpt::bslc::{eye_lobe, in_culling_set, DEFAULT_C_REL};
use bslc_core::integrator::bdpt::vertex::{Vertex, VertexKind};
use bslc_core::integrator::bdpt::BslcOptions;
use bslc_core::integrator::factory::{create_integrator, AnyIntegrator, IntegratorOverrides};
use bslc_core::integrator::Integrator;
use bslc_core::scene::Scene;
use bslc_core::BuildOptions;
use bslc_cull::{cull_key, CullBvh, CullStats, EyeLobe, RandomVariant};
use bslc_math::{hash_u64, Pcg32, Rgb, Vec3};
use bslc_testkit::thread_cpu_ns;
use std::path::Path;

const SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];
const LIGHT_PATHS: u32 = 1 << 18;

/// The V_B positions of `bslc`'s passes 0, 1, … until `n` are pooled.
fn light_vertices(integ: &mut AnyIntegrator, scene: &Scene, n: usize) -> Result<Vec<Vec3>, String> {
    let AnyIntegrator::Bslc(b) = integ else {
        return Err("not bslc".into());
    };
    let mut out = Vec::with_capacity(n);
    let mut pass = 0;
    while out.len() < n {
        b.begin_pass(scene, 0, pass);
        let before = out.len();
        out.extend(
            b.inner
                .cache()
                .iter()
                .filter(|y| in_culling_set(y))
                .map(|y| y.p()),
        );
        if out.len() == before {
            return Err("a pass produced no culling vertices".into());
        }
        pass += 1;
    }
    out.truncate(n);
    Ok(out)
}

/// Culling-eligible first hits of camera rays through `count` random film positions.
fn eye_lobes(scene: &Scene, opts: &BslcOptions, count: usize) -> Vec<EyeLobe> {
    let cam = &scene.camera;
    let (w, h) = (cam.width as f32, cam.height as f32);
    let mut rng = Pcg32::new(7, 3);
    let mut out = Vec::with_capacity(count);
    let mut tries = 0usize;
    while out.len() < count && tries < 1000 * count {
        tries += 1;
        let ray = cam.generate_ray(rng.next_f32() * w, rng.next_f32() * h);
        let r = bslc_accel::Ray::new(ray.origin, ray.dir, f32::INFINITY);
        let Some(its) = scene.intersect(&r) else {
            continue;
        };
        let z = Vertex {
            its,
            wo: -ray.dir,
            kind: VertexKind::Surface,
            flags: 0,
            ..Vertex::light_endpoint(its.p, its.ng, Rgb::ONE, 1.0, 0, 0)
        };
        if let Some(l) = eye_lobe(scene, &z, z.wo, opts) {
            out.push(l);
        }
    }
    out
}

struct Row {
    cpu_us: f64,
    stats: CullStats,
}

/// All queries against `bvh`, best CPU time of 3.
fn run(bvh: &CullBvh, lobes: &[EyeLobe], c: f32) -> Row {
    let mut best = f64::INFINITY;
    let mut stats = CullStats::default();
    for _ in 0..3 {
        let mut st = CullStats::default();
        let mut sink = 0u64;
        let t0 = thread_cpu_ns();
        for (q, l) in lobes.iter().enumerate() {
            bvh.cull(
                l,
                c,
                RandomVariant::SemiStratified,
                query_key(q),
                true,
                &mut st,
                |k, _| sink = sink.wrapping_add(k as u64),
            );
        }
        let dt = (thread_cpu_ns() - t0) as f64 / 1e3 / lobes.len() as f64;
        std::hint::black_box(sink);
        best = best.min(dt);
        stats = st;
    }
    Row {
        cpu_us: best,
        stats,
    }
}

/// C for ≈ `target` accepted vertices per query over the first 500 lobes, by bisection in log C
/// on the traversal's own accepted count: with the keys fixed, each ξ_y is fixed and P grows with
/// C, so the count is a monotone function of C.
fn calibrate(bvh: &CullBvh, lobes: &[EyeLobe], target: f64) -> f32 {
    let sample = &lobes[..lobes.len().min(500)];
    let mean = |c: f32| {
        let mut st = CullStats::default();
        for (q, l) in sample.iter().enumerate() {
            bvh.cull(
                l,
                c,
                RandomVariant::SemiStratified,
                query_key(q),
                true,
                &mut st,
                |_, _| {},
            );
        }
        st.accepted as f64 / sample.len() as f64
    };
    let (mut lo, mut hi) = (-24.0f64, 12.0f64);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if mean(10f64.powf(mid) as f32) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    10f64.powf(0.5 * (lo + hi)) as f32
}

/// Mean number of tree nodes (inner nodes and leaves) whose box — the AABB of the node's
/// vertices — contains the query's eye vertex z. Such a box passes every node test (z lies in
/// every E(s)), so each of these nodes is entered whatever its random numbers: a lower bound of
/// the traversal's work that no conservative test can remove.
fn nodes_containing_z(bvh: &CullBvh, lobes: &[EyeLobe]) -> f64 {
    let verts = bvh.vertices();
    let mut boxes = Vec::new();
    bvh.assign(
        RandomVariant::SemiStratified,
        0,
        |r, _| {
            let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for v in &verts[r.start as usize..r.end as usize] {
                lo = lo.min(Vec3::from_array(v.pos));
                hi = hi.max(Vec3::from_array(v.pos));
            }
            boxes.push((lo, hi));
        },
        |_, _| {},
    );
    let inside = |z: Vec3| {
        boxes
            .iter()
            .filter(|(lo, hi)| z.cmpge(*lo).all() && z.cmple(*hi).all())
            .count()
    };
    lobes.iter().map(|l| inside(l.z) as f64).sum::<f64>() / lobes.len() as f64
}

/// The traversal key of query `q` (the same in every run).
fn query_key(q: usize) -> u64 {
    cull_key(hash_u64(&[0x5eed, 11]), q as u64)
}

fn main() -> Result<(), String> {
    let nq: usize = match std::env::args().nth(1) {
        Some(a) => a.parse().map_err(|_| format!("bad query count {a:?}"))?,
        None => 4000,
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scene_file = root.join("scenes/sdg-mirror-caustic/scene.xml");
    let ov = IntegratorOverrides {
        type_name: Some("bslc".into()),
        ..Default::default()
    };
    let opts = BslcOptions::default();
    println!(
        "sdg-mirror-caustic, V_B from bslc's light passes (N_L = {LIGHT_PATHS}), {nq} glossy first-hit eye vertices, 1 thread"
    );
    println!(
        "| α | C | boxes / query | P evaluations / query | accepted / query | CPU µs / query |"
    );
    println!("|---|---|---|---|---|---|");
    for alpha in ["0.01", "0.001", "0.0001"] {
        let params = vec![("mirror_alpha".to_string(), alpha.to_string())];
        let loaded = build_scene(
            &scene_file,
            &params,
            &BuildOptions {
                strict: false,
                resolution: Some((400, 300)),
            },
        )
        .map_err(|e| e.message)?;
        let scene = &loaded.scene;
        let (mut integ, _) =
            create_integrator(&loaded.desc, loaded.integrator, &ov).map_err(|e| e.message)?;
        integ.set_light_paths(LIGHT_PATHS);
        let pts = light_vertices(&mut integ, scene, SIZES[2])?;
        let lobes = eye_lobes(scene, &opts, nq);
        if lobes.is_empty() {
            return Err("no culling-eligible eye vertex".into());
        }
        let c_default = DEFAULT_C_REL * scene.bounds_radius * scene.bounds_radius;
        let bvhs: Vec<CullBvh> = SIZES
            .iter()
            .map(|&n| CullBvh::build(&pts[..n], None).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?;
        // (1e6 would take minutes: every node against every query.)
        let chain: Vec<String> = bvhs[..2]
            .iter()
            .map(|b| format!("{:.1}", nodes_containing_z(b, &lobes)))
            .collect();
        println!(
            "| {alpha} | nodes whose box contains z, per query (N = 1e4, 1e5) | {} | | | |",
            chain.join(" → ")
        );
        for calibrated in [false, true] {
            let rows: Vec<(f32, Row)> = SIZES
                .iter()
                .zip(&bvhs)
                .map(|(_, bvh)| {
                    let c = if calibrated {
                        calibrate(bvh, &lobes, 4.0)
                    } else {
                        c_default
                    };
                    (c, run(bvh, &lobes, c))
                })
                .collect();
            let per_q = |v: u64| v as f64 / lobes.len() as f64;
            let cell = |f: &dyn Fn(&Row) -> f64, prec: usize| {
                let v: Vec<f64> = rows.iter().map(|(_, r)| f(r)).collect();
                format!(
                    "{:.p$} → {:.p$} → {:.p$} (×{:.2})",
                    v[0],
                    v[1],
                    v[2],
                    v[2] / v[0],
                    p = prec
                )
            };
            let c_label = if calibrated {
                format!(
                    "calibrated for 4 accepted ({:.2e} → {:.2e} → {:.2e})",
                    rows[0].0, rows[1].0, rows[2].0
                )
            } else {
                format!("default, {c_default:.3e}")
            };
            println!(
                "| {alpha} | {c_label} | {} | {} | {} | {} |",
                cell(&|r| per_q(r.stats.nodes_visited), 1),
                cell(&|r| per_q(r.stats.vertices_tested), 2),
                cell(&|r| per_q(r.stats.accepted), 3),
                cell(&|r| r.cpu_us, 2),
            );
        }
    }
    Ok(())
}
