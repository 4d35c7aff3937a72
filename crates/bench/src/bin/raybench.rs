//! Ray-throughput benchmark of the bslc geometry BVH (and, with `--features embree`, of Embree 3 on
//! the very same ray sets, in the same run).
//!
//! Usage (Embree comparison needs `apt-get install -y libembree-dev`, Embree 3):
//! `cargo run --profile bench -p bslc-bench --bin raybench [--features embree] --
//!  [--tris N] [--res N] [--reps N] [--no-synthetic] [--leaf N] [--bins N] [--tcost PERCENT]
//!  [--portable] [SCENE.xml ...]`, e.g. with
//! `scenes/bitterli-veach-ajar/scene_v3.xml` (all its OBJ/PLY shapes, transformed).
//! `--portable` forces the SSE2 box test instead of the runtime-detected AVX one; `--ab-pairs`
//! (`--ab-prefetch`) also times ours with AVX packet pairs (child prefetch) off, interleaved in
//! the same run (A/B under equal load).
//!
//! Ray sets per scene: (i) closest hit of coherent pinhole primary rays (res x res, scan order),
//! (ii) closest hit of cosine-distributed diffuse bounce rays from the primary hits (origins offset
//! with `offset_ray_origin`), (iii) any hit of finite shadow rays from the primary hits to random
//! points of a small square above the scene. Each set is traced with rayon pools of 1 and 2 threads;
//! the best of `reps` runs is reported in Mrays/s (wall clock) and in Mrays per CPU-second of the
//! pool's threads (from `/proc/thread-self/schedstat`, robust against other load on the machine).
//! Ours and Embree are run alternately. Build time is measured on a 1-thread pool.

use bslc_accel::{build_binary, offset_ray_origin, Aabb, BuildConfig, GeometryBvh, Ray};
use bslc_bench::scene::{displaced_sphere_in_box, load_mitsuba_xml, Mesh};
use bslc_math::{warp, Frame, Pcg32};
use glam::Vec3;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

struct Args {
    tris: usize,
    res: u32,
    reps: usize,
    synthetic: bool,
    scenes: Vec<PathBuf>,
    cfg: BuildConfig,
    portable: bool,
    /// Also time a variant B of ours (packet pairs or prefetch off), interleaved in the same run.
    ab_pairs: bool,
    ab_prefetch: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        tris: 1_000_000,
        res: 1024,
        reps: 2,
        synthetic: true,
        scenes: Vec::new(),
        cfg: GeometryBvh::default_config(),
        portable: false,
        ab_pairs: false,
        ab_prefetch: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        let mut num = |name: &str| -> Result<usize, String> {
            it.next()
                .ok_or(format!("{name} needs a value"))?
                .parse::<usize>()
                .map_err(|e| format!("{name}: {e}"))
        };
        match s.as_str() {
            "--tris" => a.tris = num("--tris")?,
            "--res" => a.res = num("--res")? as u32,
            "--reps" => a.reps = num("--reps")?.max(1),
            "--no-synthetic" => a.synthetic = false,
            "--portable" => a.portable = true,
            "--ab-pairs" => a.ab_pairs = true,
            "--ab-prefetch" => a.ab_prefetch = true,
            "--leaf" => a.cfg.max_leaf_size = num("--leaf")?,
            "--bins" => a.cfg.bins = num("--bins")?,
            "--tcost" => a.cfg.traversal_cost = num("--tcost")? as f32 / 100.0,
            "-h" | "--help" => {
                println!(
                    "raybench [--tris N] [--res N] [--reps N] [--no-synthetic] [--leaf N] [--bins N] [--tcost PERCENT] [--portable] [--ab-pairs] [--ab-prefetch] [SCENE.xml ...]"
                );
                std::process::exit(0);
            }
            _ => a.scenes.push(PathBuf::from(s)),
        }
    }
    Ok(a)
}

/// The three ray sets.
struct RaySets {
    primary: Vec<Ray>,
    diffuse: Vec<Ray>,
    shadow: Vec<Ray>,
}

fn make_rays(mesh: &Mesh, bvh: &GeometryBvh, res: u32) -> RaySets {
    let b = bvh.bounds();
    let (o, f, up, fov) = mesh.camera.unwrap_or_else(|| {
        let c = b.centroid();
        let e = b.extent().max_element();
        (c - Vec3::Z * 2.0 * e, Vec3::Z, Vec3::Y, 45.0)
    });
    let right = f.cross(up).normalize();
    let up = right.cross(f).normalize();
    let tan = (fov.to_radians() * 0.5).tan();
    let mut primary = Vec::with_capacity((res * res) as usize);
    for y in 0..res {
        for x in 0..res {
            let sx = (2.0 * (x as f32 + 0.5) / res as f32 - 1.0) * tan;
            let sy = (1.0 - 2.0 * (y as f32 + 0.5) / res as f32) * tan;
            primary.push(Ray::new(
                o,
                (f + right * sx + up * sy).normalize(),
                f32::INFINITY,
            ));
        }
    }
    // Light square: 10% of the scene extent, just below the top of the bounds.
    let e = b.extent();
    let lc = Vec3::new(b.centroid().x, b.max.y - 0.02 * e.y, b.centroid().z);
    let (lx, lz) = (0.1 * e.x, 0.1 * e.z);
    let secondary: Vec<(Ray, Ray)> = primary
        .par_iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let h = bvh.intersect(r)?;
            let [p0, p1, p2] = mesh.triangles[h.prim as usize].map(|k| mesh.positions[k as usize]);
            let p = p0 * (1.0 - h.u - h.v) + p1 * h.u + p2 * h.v;
            let mut ng = (p1 - p0).cross(p2 - p0).normalize();
            if ng.dot(r.d) > 0.0 {
                ng = -ng;
            }
            let mut rng = Pcg32::new(i as u64, 17);
            let l = warp::square_to_cosine_hemisphere(rng.next_f32(), rng.next_f32());
            let w = Frame::from_normal(ng).to_world(l);
            let diffuse = Ray::new(offset_ray_origin(p, ng, w), w, f32::INFINITY);
            let q = lc
                + Vec3::new(
                    (rng.next_f32() - 0.5) * lx,
                    0.0,
                    (rng.next_f32() - 0.5) * lz,
                );
            let so = offset_ray_origin(p, ng, q - p);
            let shadow = Ray::new(so, q - so, 1.0 - 1e-4);
            Some((diffuse, shadow))
        })
        .collect();
    let (diffuse, shadow) = secondary.into_iter().unzip();
    RaySets {
        primary,
        diffuse,
        shadow,
    }
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap_or_else(|e| {
            eprintln!("cannot build thread pool: {e}");
            std::process::exit(1)
        })
}

/// CPU time (ns) this thread has run, from `/proc/thread-self/schedstat` (0 where unavailable).
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|x| x.parse().ok()))
        .unwrap_or(0)
}

/// Sum of the CPU time of all threads of `pool`.
fn pool_cpu_ns(pool: &rayon::ThreadPool) -> u64 {
    pool.broadcast(|_| thread_cpu_ns()).iter().sum()
}

/// One timed pass: traces all rays with `f` (returning a per-ray id) on `pool`.
/// Returns (wall seconds, CPU seconds of the pool's threads).
fn run_once<F: Fn(&Ray) -> u32 + Sync>(
    pool: &rayon::ThreadPool,
    rays: &[Ray],
    out: &mut [u32],
    f: &F,
) -> (f64, f64) {
    let c0 = pool_cpu_ns(pool);
    let t0 = Instant::now();
    pool.install(|| {
        out.par_chunks_mut(1024)
            .zip(rays.par_chunks(1024))
            .for_each(|(o, r)| {
                for (o, r) in o.iter_mut().zip(r) {
                    *o = f(r);
                }
            })
    });
    let wall = t0.elapsed().as_secs_f64();
    let cpu = (pool_cpu_ns(pool).saturating_sub(c0)) as f64 * 1e-9;
    (
        wall,
        if cpu > 0.0 {
            cpu
        } else {
            wall * pool.current_num_threads() as f64
        },
    )
}

/// Best throughput over the passes: Mrays/s (wall) and Mrays per CPU-second.
#[derive(Clone, Copy)]
struct Speed {
    wall: f64,
    cpu: f64,
}

impl Speed {
    fn new() -> Speed {
        Speed {
            wall: 0.0,
            cpu: 0.0,
        }
    }
    fn add(&mut self, n: usize, (w, c): (f64, f64)) {
        self.wall = self.wall.max(n as f64 / w / 1e6);
        self.cpu = self.cpu.max(n as f64 / c / 1e6);
    }
}

/// One row of the comparison with Embree: `label`, ray count and threads, then the wall-clock
/// and CPU rates of ours and of Embree with their ratios, then `tail`.
#[cfg(feature = "embree")]
fn print_vs_embree(label: &str, rays: usize, thr: usize, ours: &Speed, emb: &Speed, tail: &str) {
    println!(
        "{:<16} {:>7} {:>3} | {:>7.2} {:>7.2} {:>5.2} | {:>8.2} {:>8.2} {:>5.2} | {tail}",
        label,
        rays,
        thr,
        ours.wall,
        emb.wall,
        ours.wall / emb.wall,
        ours.cpu,
        emb.cpu,
        ours.cpu / emb.cpu,
    );
}

#[cfg(feature = "embree")]
mod emb {
    //! Embree 3 through the `embree` crate: one triangle mesh, `rtcIntersect1` / `rtcOccluded1`.
    use super::*;
    use cgmath::{Vector3, Vector4};
    use embree::{Device, Geometry, IntersectContext, RayHit, Scene, TriangleMesh};

    pub fn build_scene<'a>(dev: &'a Device, mesh: &Mesh) -> Scene<'a> {
        let mut tm = TriangleMesh::unanimated(dev, mesh.triangles.len(), mesh.positions.len());
        {
            let mut v = tm.vertex_buffer.map();
            for (i, p) in mesh.positions.iter().enumerate() {
                v[i] = Vector4::new(p.x, p.y, p.z, 0.0);
            }
        }
        {
            let mut ib = tm.index_buffer.map();
            for (i, t) in mesh.triangles.iter().enumerate() {
                ib[i] = Vector3::new(t[0], t[1], t[2]);
            }
        }
        let mut g = Geometry::Triangle(tm);
        g.commit();
        let mut scene = Scene::new(dev);
        scene.attach_geometry(g);
        scene
    }

    pub fn closest(scene: &embree::CommittedScene, r: &Ray, coherent: bool) -> u32 {
        let mut ctx = if coherent {
            IntersectContext::coherent()
        } else {
            IntersectContext::incoherent()
        };
        let mut rh = RayHit::new(embree::Ray::segment(
            Vector3::new(r.o.x, r.o.y, r.o.z),
            Vector3::new(r.d.x, r.d.y, r.d.z),
            0.0,
            r.tmax,
        ));
        scene.intersect(&mut ctx, &mut rh);
        if rh.hit.hit() {
            rh.hit.primID
        } else {
            u32::MAX
        }
    }

    pub fn occluded(scene: &embree::CommittedScene, r: &Ray) -> u32 {
        let mut ctx = IntersectContext::incoherent();
        let mut ray = embree::Ray::segment(
            Vector3::new(r.o.x, r.o.y, r.o.z),
            Vector3::new(r.d.x, r.d.y, r.d.z),
            0.0,
            r.tmax,
        );
        scene.occluded(&mut ctx, &mut ray);
        (ray.tfar == f32::NEG_INFINITY) as u32
    }
}

fn bench_scene(name: &str, mesh: &Mesh, args: &Args) {
    let nt = mesh.triangles.len();
    println!(
        "\n== {name}: {nt} triangles, {} vertices",
        mesh.positions.len()
    );
    let p1 = pool(1);
    // Build times on one thread: the generic binary builder alone, and the full geometry BVH.
    let cfg = args.cfg;
    let (bounds, cents): (Vec<Aabb>, Vec<Vec3>) = mesh
        .triangles
        .iter()
        .map(|t| {
            let b = t
                .iter()
                .fold(Aabb::EMPTY, |b, &i| b.grow(mesh.positions[i as usize]));
            (b, b.centroid())
        })
        .unzip();
    let c0 = pool_cpu_ns(&p1);
    let t0 = Instant::now();
    let bin = p1.install(|| build_binary(&bounds, &cents, &cfg));
    let t_bin = t0.elapsed().as_secs_f64();
    let c_bin = (pool_cpu_ns(&p1) - c0) as f64 * 1e-9;
    let c0 = pool_cpu_ns(&p1);
    let t0 = Instant::now();
    let mut bvh =
        p1.install(|| GeometryBvh::build_with(&mesh.positions, &mesh.triangles, &[], &cfg));
    if args.portable {
        bvh.force_portable();
    }
    println!(
        "traversal: {}",
        if bvh.uses_avx() {
            "AVX 8-wide box test"
        } else {
            "portable (SSE2) box test"
        }
    );
    let t_geo = t0.elapsed().as_secs_f64();
    let c_geo = (pool_cpu_ns(&p1) - c0) as f64 * 1e-9;
    let p2 = pool(2);
    let t0 = Instant::now();
    let bvh2 = p2.install(|| GeometryBvh::build_with(&mesh.positions, &mesh.triangles, &[], &cfg));
    let t_geo2 = t0.elapsed().as_secs_f64();
    drop(bvh2);
    let mt = nt as f64 / 1e6;
    println!(
        "build, 1 thread (wall / CPU): binary SAH {:.3} / {:.3} s = {:.3} / {:.3} s per Mtri ({} nodes, depth {})",
        t_bin, c_bin, t_bin / mt, c_bin / mt, bin.nodes.len(), bin.depth()
    );
    println!(
        "build, 1 thread (wall / CPU): geometry BVH8 {:.3} / {:.3} s = {:.3} / {:.3} s per Mtri ({} nodes); 2 threads: {:.3} s wall",
        t_geo, c_geo, t_geo / mt, c_geo / mt, bvh.num_nodes(), t_geo2
    );
    drop(bin);

    let sets = make_rays(mesh, &bvh, args.res);
    let bvh_b = (args.ab_pairs || args.ab_prefetch).then(|| {
        let mut b = bvh.clone();
        b.set_packet_pairs(!args.ab_pairs);
        b.set_prefetch(!args.ab_prefetch);
        b
    });
    #[cfg(feature = "embree")]
    let dev = embree::Device::new();
    #[cfg(feature = "embree")]
    let escene = {
        let t0 = Instant::now();
        let s = emb::build_scene(&dev, mesh);
        (s, t0)
    };
    #[cfg(feature = "embree")]
    let (escene, et0) = escene;
    #[cfg(feature = "embree")]
    let committed = escene.commit();
    #[cfg(feature = "embree")]
    println!(
        "embree build (its own threads): {:.3} s",
        et0.elapsed().as_secs_f64()
    );

    println!(
        "{:<16} {:>7} {:>3} | {:>7} {:>7} {:>5} | {:>8} {:>8} {:>5} | {:>8}",
        "rays", "count", "thr", "ours", "embree", "ratio", "ours/cpu", "emb/cpu", "ratio", "agree"
    );
    let cases: [(&str, &Vec<Ray>, u8); 3] = [
        ("primary closest", &sets.primary, 0),
        ("diffuse closest", &sets.diffuse, 1),
        ("shadow any-hit", &sets.shadow, 2),
    ];
    for (label, rays, kind) in cases {
        for (thr, pl) in [(1usize, &p1), (2, &p2)] {
            let ours = |r: &Ray| -> u32 {
                if kind == 2 {
                    bvh.occluded(r) as u32
                } else {
                    bvh.intersect(r).map_or(u32::MAX, |h| h.prim)
                }
            };
            let mut ids_ours = vec![0u32; rays.len()];
            let mut s_ours = Speed::new();
            let mut s_b = Speed::new();
            let ours_b = |r: &Ray| -> u32 {
                let b = bvh_b.as_ref().unwrap_or(&bvh);
                if kind == 2 {
                    b.occluded(r) as u32
                } else {
                    b.intersect(r).map_or(u32::MAX, |h| h.prim)
                }
            };
            #[cfg(feature = "embree")]
            let emb_f = |r: &Ray| -> u32 {
                if kind == 2 {
                    emb::occluded(&committed, r)
                } else {
                    emb::closest(&committed, r, kind == 0)
                }
            };
            #[cfg(feature = "embree")]
            let mut ids_emb = vec![0u32; rays.len()];
            #[cfg(feature = "embree")]
            let mut s_emb = Speed::new();
            // Alternate the two engines so that load changes on the shared machine hit both.
            for _ in 0..args.reps {
                s_ours.add(rays.len(), run_once(pl, rays, &mut ids_ours, &ours));
                if bvh_b.is_some() {
                    let mut ids_b = vec![0u32; rays.len()];
                    s_b.add(rays.len(), run_once(pl, rays, &mut ids_b, &ours_b));
                }
                #[cfg(feature = "embree")]
                s_emb.add(rays.len(), run_once(pl, rays, &mut ids_emb, &emb_f));
            }
            #[cfg(feature = "embree")]
            {
                let agree = ids_ours
                    .iter()
                    .zip(&ids_emb)
                    .filter(|(a, b)| a == b)
                    .count() as f64
                    / rays.len().max(1) as f64;
                let agree = format!("{:>7.3}%", 100.0 * agree);
                print_vs_embree(label, rays.len(), thr, &s_ours, &s_emb, &agree);
                if bvh_b.is_some() {
                    print_vs_embree("  variant B", rays.len(), thr, &s_b, &s_emb, "(variant)");
                }
            }
            #[cfg(not(feature = "embree"))]
            {
                let hits = ids_ours
                    .iter()
                    .filter(|&&x| if kind == 2 { x == 1 } else { x != u32::MAX })
                    .count();
                println!(
                    "{:<16} {:>7} {:>3} | {:>7.2} {:>7} {:>5} | {:>8.2} {:>8} {:>5} | hits {}",
                    label,
                    rays.len(),
                    thr,
                    s_ours.wall,
                    "-",
                    "-",
                    s_ours.cpu,
                    "-",
                    "-",
                    hits
                );
            }
        }
    }
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    println!(
        "raybench: res {}x{}, best of {} runs, Mrays/s",
        args.res, args.res, args.reps
    );
    if args.synthetic {
        let m = displaced_sphere_in_box(args.tris);
        bench_scene("displaced sphere in box", &m, &args);
    }
    for p in &args.scenes {
        match load_mitsuba_xml(p) {
            Ok(m) => bench_scene(&p.display().to_string(), &m, &args),
            Err(e) => eprintln!("skipping {}: {e}", p.display()),
        }
    }
}
