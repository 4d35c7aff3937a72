//! Benchmark of the backward stochastic light culling query (`CullBvh::cull`).
//!
//! Synthetic light vertices on a few random planar patches (plus a sparse shell), eye vertices at
//! random positions whose lobe is aimed at a random vertex (the lobe hits a populated surface, the
//! common case at a mirror vertex). `C` is calibrated per α at N = 1e4 for ≈ 16 accepted vertices
//! and scaled as `C ∝ 1/N` (docs/algorithm.md §b.7: constant cost per eye vertex when N_L changes).
//!
//! The BVH comes from the shared SAH builder (`CullBvh::build`); `median` as an extra argument uses
//! the median-split test topology instead (the pre-SAH baseline). The per-N-calibrated table also
//! prints `ideal/q`, the number of boxes an *oracle* traversal of the same tree would test (the
//! root plus both children of every inner node on the root-to-leaf paths of the accepted
//! vertices), and the mean `P` of the accepted vertices: together they show how much of the growth
//! is inherent (sparser acceptance at larger N) and how much is the node test's slack.
//!
//! Two tables: `C` calibrated at 1e4 and scaled as `C ∝ 1/N` (Σ P is then constant only where no
//! `P` is capped at 1; at 1e4 most accepted `P` are capped, so the accepted count grows ×2–13 with
//! N there), and `C` calibrated per N for 16 accepted vertices per query (constant expected
//! accepted count, the fair test of the traversal's scaling; the `scaling` mode prints only this).
//!
//! The measured figures, and what they showed, are in docs/culling.md ("Culling cost per glossy
//! eye vertex as the cache grows" and "Traversal: what was measured and tried").
//!
//! Run: `cargo run --release -p bslc-cull --example cullbench -- 4000 scaling [collapse=K]
//! [bins=B]` for the scaling table only (≈ 10 s; `collapse=`/`bins=` override the collapse
//! threshold and the SAH bin count), `-- 4000 [quick] [median]` for everything (queries per
//! configuration, default 4000; `quick` skips the variant/threshold/C sweeps; `median` uses the
//! median-split test topology, the pre-SAH baseline), or `RAYON_NUM_THREADS=1 cargo run --release
//! -p bslc-cull --example cullbench -- build` for the build timings only (CPU time is the
//! process's user+system time, 10 ms granularity; wall time is printed too).

#[path = "../tests/common/mod.rs"]
mod common;

use bslc_accel::BuildConfig;
use bslc_cull::{
    accept_prob, cull_build_config, CullBvh, CullStats, EyeLobe, RandomVariant,
    DEFAULT_COLLAPSE_MAX,
};
use bslc_math::warp::square_to_uniform_sphere;
use bslc_math::{hash_u64, Pcg32};
use bslc_testkit::thread_cpu_ns as cpu_ns;
use common::{lobe_aimed_at, median_topology, surface_points};
use glam::Vec3;
use std::time::Instant;

fn queries(pts: &[Vec3], alpha: f32, count: usize, seed: u64) -> Vec<EyeLobe> {
    let mut rng = Pcg32::new(seed, 11);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let target = pts[rng.next_below(pts.len() as u32) as usize];
        let dir = square_to_uniform_sphere(rng.next_f32(), rng.next_f32());
        let z = target + dir * (1.0 + 7.0 * rng.next_f32());
        let cos_v = 0.1 + 0.9 * rng.next_f64();
        if let Some(l) = lobe_aimed_at(&mut rng, z, target, alpha, cos_v, 1.0) {
            out.push(l);
        }
    }
    out
}

/// Mean Σ_y P(z, y) over the lobes (brute force).
fn mean_sum_p(pts: &[Vec3], lobes: &[EyeLobe], c: f32) -> f64 {
    lobes
        .iter()
        .map(|l| {
            pts.iter()
                .map(|&y| accept_prob(l, y, c) as f64)
                .sum::<f64>()
        })
        .sum::<f64>()
        / lobes.len() as f64
}

/// C with mean Σ P ≈ `target` (bisection in log C).
fn calibrate(pts: &[Vec3], lobes: &[EyeLobe], target: f64) -> f32 {
    let (mut lo, mut hi) = (-20.0f64, 20.0f64);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if mean_sum_p(pts, lobes, 10f64.powf(mid) as f32) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    10f64.powf(0.5 * (lo + hi)) as f32
}

/// C with mean accepted count ≈ `target` measured with the culling query itself (the accepted set
/// is monotone in C for fixed keys, so bisection in log C is well defined).
/// The C giving 16 accepted vertices per query (calibrated on 300 lobes) and `nq` benchmark lobes,
/// for the points `pts` of size index `k`.
fn calibrated_lobes(
    bvh: &CullBvh,
    pts: &[Vec3],
    alpha: f32,
    nq: usize,
    k: u64,
) -> (f32, Vec<EyeLobe>) {
    let cal = queries(pts, alpha, 300, 50 + k);
    let c = calibrate_cull(bvh, &cal, 16.0);
    (c, queries(pts, alpha, nq, 1 + k))
}

fn calibrate_cull(bvh: &CullBvh, lobes: &[EyeLobe], target: f64) -> f32 {
    let (mut lo, mut hi) = (-12.0f64, 12.0f64);
    for _ in 0..26 {
        let mid = 0.5 * (lo + hi);
        let c = 10f64.powf(mid) as f32;
        let mut st = CullStats::default();
        for (k, l) in lobes.iter().enumerate() {
            bvh.cull(
                l,
                c,
                RandomVariant::SemiStratified,
                k as u64,
                true,
                &mut st,
                |_, _| {},
            );
        }
        if (st.accepted as f64 / lobes.len() as f64) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    10f64.powf(0.5 * (lo + hi)) as f32
}

struct Row {
    ns: f64,
    cpu: f64,
    stats: CullStats,
    q: usize,
}

fn bench(bvh: &CullBvh, lobes: &[EyeLobe], c: f32, v: RandomVariant) -> Row {
    let mut stats = CullStats::default();
    let mut sink = 0.0f32;
    // Warm-up pass over a few queries.
    for (k, l) in lobes.iter().take(64).enumerate() {
        bvh.cull(
            l,
            c,
            v,
            k as u64,
            true,
            &mut CullStats::default(),
            |_, p| sink += p,
        );
    }
    let t0 = Instant::now();
    let c0 = cpu_ns();
    for (k, l) in lobes.iter().enumerate() {
        bvh.cull(
            l,
            c,
            v,
            hash_u64(&[7, k as u64]),
            true,
            &mut stats,
            |i, p| sink += p + i as f32 * 0.0,
        );
    }
    let cpu = (cpu_ns() - c0) as f64 / lobes.len() as f64;
    let ns = t0.elapsed().as_nanos() as f64 / lobes.len() as f64;
    std::hint::black_box(sink);
    Row {
        ns,
        cpu,
        stats,
        q: lobes.len(),
    }
}

/// Process CPU time (all threads) in ms from `/proc/self/stat` (0 if unavailable).
fn process_cpu_ms() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let t = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (t(11) + t(12)) * 10.0
}

/// Oracle cost (see the module doc) and the sum of P over accepted vertices, for `count` queries.
fn ideal_boxes(bvh: &CullBvh, lobes: &[EyeLobe], c: f32, count: usize) -> (f64, f64, u64) {
    let mut slot_of = vec![0u32; bvh.len()];
    for (sl, v) in bvh.vertices().iter().enumerate() {
        slot_of[v.index as usize] = sl as u32;
    }
    let (mut ideal, mut sum_p, mut nacc) = (0u64, 0f64, 0u64);
    let count = count.min(lobes.len());
    for (k, l) in lobes.iter().take(count).enumerate() {
        let key = hash_u64(&[7, k as u64]);
        let mut acc: Vec<u32> = Vec::new();
        let mut st = CullStats::default();
        bvh.cull(
            l,
            c,
            RandomVariant::SemiStratified,
            key,
            true,
            &mut st,
            |i, p| {
                acc.push(slot_of[i as usize]);
                sum_p += p as f64;
                nacc += 1;
            },
        );
        acc.sort_unstable();
        // Every node's slot range (nested, pre-order after sorting); a range is a leaf iff the
        // next one is not inside it.
        let mut list: Vec<(u32, u32)> = Vec::new();
        bvh.assign(
            RandomVariant::SemiStratified,
            key,
            |r, _| list.push((r.start, r.end)),
            |_, _| {},
        );
        list.sort_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)));
        let mut inner_on = 0u64;
        for (i, &(a, b)) in list.iter().enumerate() {
            let leaf = !(i + 1 < list.len() && list[i + 1].1 <= b);
            let j = acc.partition_point(|&x| x < a);
            if !leaf && j < acc.len() && acc[j] < b {
                inner_on += 1;
            }
        }
        ideal += 1 + 2 * inner_on;
    }
    (ideal as f64 / count as f64, sum_p, nacc)
}

fn build_timings(base: &[Vec3]) {
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "default".into());
    println!("# CullBvh::build timings (RAYON_NUM_THREADS = {threads}), best of the repetitions:");
    for &n in &[100_000usize, 1_000_000] {
        let pts = &base[..n];
        let reps = if n > 200_000 { 4 } else { 12 };
        let (mut best_wall, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
        let mut total_cpu = 0.0;
        for _ in 0..reps {
            let c0 = process_cpu_ms();
            let t0 = Instant::now();
            let b = CullBvh::build(pts, None);
            let wall = t0.elapsed().as_secs_f64() * 1e3;
            let cpu = process_cpu_ms() - c0;
            std::hint::black_box(b.map(|b| b.len()).unwrap_or(0));
            best_wall = best_wall.min(wall);
            best_cpu = best_cpu.min(cpu);
            total_cpu += cpu;
        }
        println!(
            "  N = {n:>8}: wall {best_wall:>7.1} ms (best), cpu {best_cpu:>7.1} ms (best), {:>7.1} ms (mean)",
            total_cpu / reps as f64
        );
    }
}

/// The 1e4 → 1e6 scaling table only (per-N calibrated C for 16 accepted vertices), each
/// configuration timed `reps` times (best CPU time kept: the machine is shared, interference only
/// ever adds time). Node, vertex and accepted counts are deterministic.
fn scaling(
    base: &[Vec3],
    sizes: &[usize],
    alphas: &[f32],
    nq: usize,
    reps: usize,
    collapse: u32,
    cfg: &BuildConfig,
) {
    println!(
        "# cullbench scaling: {nq} queries per configuration, best of {reps} timings, collapse ≤ {collapse}, {} SAH bins",
        cfg.bins
    );
    let mut bvhs = Vec::new();
    for &n in sizes {
        let Ok(bvh) = CullBvh::build_with(&base[..n], None, cfg, collapse) else {
            println!("build failed");
            return;
        };
        println!(
            "N = {n:>8}: {} nodes, {:.1} bytes/vertex",
            bvh.node_count(),
            bvh.memory_bytes() as f64 / n as f64
        );
        bvhs.push(bvh);
    }
    println!("alpha      N        C        cpu µs/q  nodes/q   tested/q  accepted/q");
    for &alpha in alphas {
        let mut first = None;
        for (k, &n) in sizes.iter().enumerate() {
            let (c, lobes) = calibrated_lobes(&bvhs[k], &base[..n], alpha, nq, k as u64);
            let mut r = bench(&bvhs[k], &lobes, c, RandomVariant::SemiStratified);
            for _ in 1..reps {
                let r2 = bench(&bvhs[k], &lobes, c, RandomVariant::SemiStratified);
                r.cpu = r.cpu.min(r2.cpu);
            }
            let row = [
                r.cpu,
                per(r.stats.nodes_visited, r.q),
                per(r.stats.vertices_tested, r.q),
            ];
            println!(
                "{alpha:<8.0e} {n:>8} {c:>10.3e} {:>9.2} {:>9.1} {:>9.1} {:>9.2}",
                row[0] * 1e-3,
                row[1],
                row[2],
                per(r.stats.accepted, r.q)
            );
            growth(&mut first, &row, k == sizes.len() - 1, &GROWTH_COLUMNS[..3]);
        }
    }
}

/// The columns α, N, C, wall and CPU ns, nodes, tested and accepted per query of a sweep's row.
fn sweep_row(alpha: f32, n: usize, c: f32, r: &Row) -> String {
    format!(
        "{alpha:<8.0e} {n:>8} {c:>10.3e} {:>10.0} {:>9.0} {:>9.1} {:>9.1} {:>9.2}",
        r.ns,
        r.cpu,
        per(r.stats.nodes_visited, r.q),
        per(r.stats.vertices_tested, r.q),
        per(r.stats.accepted, r.q)
    )
}

/// The columns of a size sweep whose growth is reported.
const GROWTH_COLUMNS: [&str; 4] = ["cpu time", "nodes", "tested", "oracle boxes"];

/// One row of a sweep over the sizes 1e4 … 1e6: remembers the first row in `first` and, at the
/// `last` size, prints how much each column (named by `names`) grew from the first size.
fn growth(first: &mut Option<Vec<f64>>, row: &[f64], last: bool, names: &[&str]) {
    match first {
        None => *first = Some(row.to_vec()),
        Some(f) if last => {
            let factors: Vec<String> = names
                .iter()
                .zip(row.iter().zip(f.iter()))
                .map(|(name, (r, f))| format!("{name} ×{:.2}", r / f))
                .collect();
            println!("  growth 1e4 → 1e6: {}", factors.join(", "));
        }
        _ => {}
    }
}

fn per(x: u64, q: usize) -> f64 {
    x as f64 / q as f64
}

fn main() {
    let nq: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(4000);
    let sizes = [10_000usize, 100_000, 1_000_000];
    let alphas = [1e-2f32, 1e-3, 1e-4];
    let args: Vec<String> = std::env::args().collect();
    let has = |w: &str| args.iter().skip(1).any(|a| a == w);
    let mut rng = Pcg32::new(2024, 1);
    let base = surface_points(sizes[2], 8, &mut rng);
    if has("build") {
        build_timings(&base);
        return;
    }
    if has("scaling") {
        let opt = |k: &str| {
            args.iter()
                .find_map(|a| a.strip_prefix(k).and_then(|v| v.parse::<u32>().ok()))
        };
        let mut cfg = cull_build_config();
        if let Some(b) = opt("bins=") {
            cfg.bins = b as usize;
        }
        let collapse = opt("collapse=").unwrap_or(DEFAULT_COLLAPSE_MAX);
        scaling(&base, &sizes, &alphas, nq, 3, collapse, &cfg);
        return;
    }
    let median = has("median");
    let tree = if median {
        "median-split topology (leaves ≤ 4)"
    } else {
        "CullBvh::build (shared binned SAH)"
    };
    println!("# cullbench: {nq} queries per configuration, {tree}");
    let mut bvhs = Vec::new();
    for &n in &sizes {
        let pts = &base[..n];
        let t0 = Instant::now();
        let bvh = if median {
            let (nodes, idx) = median_topology(pts, 4);
            CullBvh::from_topology(&nodes, &idx, pts, None)
        } else {
            CullBvh::build(pts, None)
        };
        let Ok(bvh) = bvh else {
            println!("build failed");
            return;
        };
        println!(
            "N = {n:>8}: build {:.1} ms (wall), {} nodes, {:.1} bytes/vertex",
            t0.elapsed().as_secs_f64() * 1e3,
            bvh.node_count(),
            bvh.memory_bytes() as f64 / n as f64
        );
        bvhs.push(bvh);
    }
    println!();
    println!("C calibrated at N = 1e4 (16 accepted) and scaled as C ∝ 1/N:");
    println!("alpha      N        C        wall ns/q  cpu ns/q  nodes/q   tested/q  accepted/q");
    for &alpha in &alphas {
        let cal_lobes = queries(&base[..sizes[0]], alpha, 300, 99);
        let c0 = calibrate(&base[..sizes[0]], &cal_lobes, 16.0);
        let mut first = None;
        for (k, &n) in sizes.iter().enumerate() {
            let pts = &base[..n];
            let lobes = queries(pts, alpha, nq, 1 + k as u64);
            let c = c0 * (sizes[0] as f32 / n as f32);
            let r = bench(&bvhs[k], &lobes, c, RandomVariant::SemiStratified);
            println!("{}", sweep_row(alpha, n, c, &r));
            let row = [r.cpu, per(r.stats.nodes_visited, r.q)];
            growth(&mut first, &row, k == sizes.len() - 1, &GROWTH_COLUMNS[..2]);
        }
    }

    println!();
    println!("C calibrated per N for 16 accepted vertices per query:");
    println!(
        "alpha      N        C        wall ns/q  cpu ns/q  nodes/q   tested/q  accepted/q  ideal/q  mean P"
    );
    for &alpha in &alphas {
        let mut first = None;
        for (k, &n) in sizes.iter().enumerate() {
            let (c, lobes) = calibrated_lobes(&bvhs[k], &base[..n], alpha, nq, k as u64);
            let r = bench(&bvhs[k], &lobes, c, RandomVariant::SemiStratified);
            let (ideal, sum_p, nacc) = ideal_boxes(&bvhs[k], &lobes, c, 200);
            println!(
                "{} {ideal:>9.1} {:>7.3}",
                sweep_row(alpha, n, c, &r),
                sum_p / nacc.max(1) as f64
            );
            let row = [
                r.cpu,
                per(r.stats.nodes_visited, r.q),
                per(r.stats.vertices_tested, r.q),
                ideal,
            ];
            growth(&mut first, &row, k == sizes.len() - 1, &GROWTH_COLUMNS);
        }
    }
    if has("quick") {
        return;
    }

    // Variants at N = 1e6, α = 1e-3.
    println!();
    println!("variants at N = 1e6, alpha = 1e-3:");
    let pts = &base[..];
    let lobes = queries(pts, 1e-3, nq, 3);
    let cal_lobes = queries(&base[..sizes[0]], 1e-3, 300, 99);
    let c = calibrate(&base[..sizes[0]], &cal_lobes, 16.0) * (sizes[0] as f32 / pts.len() as f32);
    let mut xr = Pcg32::new(5, 5);
    let xi: Vec<f32> = (0..pts.len()).map(|_| xr.next_f32()).collect();
    let bvh_pre = if median {
        let (nodes, idx) = median_topology(pts, 4);
        CullBvh::from_topology(&nodes, &idx, pts, Some(&xi)).unwrap()
    } else {
        CullBvh::build(pts, Some(&xi)).unwrap()
    };
    for v in [
        RandomVariant::SemiStratified,
        RandomVariant::NonStratifiedF32,
        RandomVariant::NonStratifiedF64,
        RandomVariant::Precomputed,
    ] {
        let r = bench(&bvh_pre, &lobes, c, v);
        println!(
            "  {:<18} {:>8.0} cpu ns/query, {:>7.1} nodes, {:>7.1} tested, {:>6.2} accepted",
            format!("{v:?}"),
            r.cpu,
            per(r.stats.nodes_visited, r.q),
            per(r.stats.vertices_tested, r.q),
            per(r.stats.accepted, r.q)
        );
    }

    // Collapse threshold at N = 1e6, α = 1e-3.
    println!();
    println!("collapse threshold at N = 1e6, alpha = 1e-3 (topology leaves ≤ 1):");
    let (nodes1, idx1) = median_topology(pts, 1);
    for cm in [0u32, 2, 4, 8] {
        let bvh = CullBvh::from_topology_with(&nodes1, &idx1, pts, None, cm).unwrap();
        let r = bench(&bvh, &lobes, c, RandomVariant::SemiStratified);
        println!(
            "  collapse ≤ {cm}: {:>8.0} cpu ns/query, {:>7.1} nodes, {:>7.1} tested, {:.1} bytes/vertex",
            r.cpu,
            per(r.stats.nodes_visited, r.q),
            per(r.stats.vertices_tested, r.q),
            bvh.memory_bytes() as f64 / pts.len() as f64
        );
    }

    // C sweep at N = 1e5, α = 1e-3.
    println!();
    println!("C sweep at N = 1e5, alpha = 1e-3 (semi-stratified):");
    let n = sizes[1];
    let lobes = queries(&base[..n], 1e-3, nq, 4);
    let c_mid = calibrate(&base[..sizes[0]], &cal_lobes, 16.0) * (sizes[0] as f32 / n as f32);
    let sum_p_mid = mean_sum_p(&base[..n], &lobes[..200.min(lobes.len())], c_mid);
    println!("  (mean Σ P at the calibrated C over 200 queries: {sum_p_mid:.2})");
    for e in -4..=4 {
        let c = c_mid * 2f32.powi(e * 2);
        let r = bench(&bvhs[1], &lobes, c, RandomVariant::SemiStratified);
        println!(
            "  C = {c:>10.3e} (×{:>7.4}): {:>8.2} accepted/q, {:>8.0} cpu ns/query, {:>7.1} nodes/q",
            2f32.powi(e * 2),
            per(r.stats.accepted, r.q),
            r.cpu,
            per(r.stats.nodes_visited, r.q)
        );
    }

    // Brute force for scale.
    println!();
    for (k, &n) in sizes.iter().enumerate() {
        let pts = &base[..n];
        let lobes = queries(pts, 1e-3, 50, 5);
        let c0 = cpu_ns();
        let mut s = 0.0f32;
        for l in &lobes {
            bvhs[k].brute_force(l, 1.0, |_| 0.5, |_, p| s += p);
        }
        std::hint::black_box(s);
        println!(
            "brute force N = {n:>8}: {:>12.0} cpu ns/query",
            (cpu_ns() - c0) as f64 / lobes.len() as f64
        );
    }
}
