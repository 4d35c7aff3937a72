//! Peak-memory estimate of a render, made before rendering so that an over-budget render can be
//! refused with a useful message instead of being killed by the OS half-way.
//!
//! What is counted (the total is the sum of the named terms, [`MemoryEstimate::terms`]; the
//! phases of a pass that never overlap count once, the largest; see [`estimate`]):
//! * the scene: mesh arrays (exact, from the loaded meshes) and the geometry BVH (exact);
//! * the film: the exact fixed-point totals (16 bytes per value), the pass accumulator, the
//!   splat buffer, and the tile buffers of one pass, which the driver keeps until the pass is
//!   merged (tiles with their filter border);
//! * cache-based BPT (`lvcbpt`, `bslc`): the traced light subpaths of a pass and the light
//!   vertex cache copied from them, which are alive at the same time, plus the pass's light
//!   splats. Their size is N_L × the mean vertices per light path, measured by a pilot of a few
//!   thousand light paths of pass 0 (the same paths the render traces);
//! * `bslc`: the culling BVH and its build arrays, per cached vertex;
//! * `vcm`, `bslcvcm` (merging on): the range-search hash grid over the cache (docs/vcm.md, per
//!   pass step 3), kept through the eye pass, 8–12 B per cached vertex
//!   ([`HashGrid::bytes_for`]), and its build's fill cursors during the light pass;
//! * output: the image converted for writing, and a checkpoint's copy of the film.
//!
//! Not counted: textures and the transient buffers of scene loading (the caller adds what it
//! measured of those, see the CLI), and the program itself (the caller's baseline).

use crate::film::{Filter, Splat};
use crate::integrator::bdpt::vcm::HashGrid;
use crate::integrator::bdpt::vertex::Vertex;
use crate::integrator::factory::AnyIntegrator;
use crate::scene::{Scene, ShapeGeometry};

/// Light paths traced by the pilot (cost: well under a second on any scene tested).
const PILOT_PATHS: usize = 4096;

/// Named byte counts of a render's peak memory.
#[derive(Clone, Debug, Default)]
pub struct MemoryEstimate {
    /// (what, bytes), largest first after [`MemoryEstimate::sorted`].
    pub terms: Vec<(String, u64)>,
    /// Bytes per light path of the light-cache terms (0 without a cache): how the total changes
    /// with N_L, for suggesting a smaller N_L.
    pub per_light_path: f64,
    /// N_L of the render (0 without a cache).
    pub light_paths: u64,
    /// Bytes per pixel of the film terms: how the total changes with the resolution.
    pub per_pixel: f64,
    pub pixels: u64,
    /// Mean light-path length of the pilot, for the report.
    pub light_pass_detail: String,
}

impl MemoryEstimate {
    pub fn total(&self) -> u64 {
        self.terms.iter().map(|t| t.1).sum()
    }

    pub fn add(&mut self, what: impl Into<String>, bytes: u64) {
        self.terms.push((what.into(), bytes));
    }

    /// The terms, largest first.
    pub fn sorted(&self) -> Vec<(String, u64)> {
        let mut t = self.terms.clone();
        t.sort_by_key(|x| std::cmp::Reverse(x.1));
        t
    }

    /// The largest N_L whose estimate fits in `limit` (None without a cache or if even one light
    /// path per pass does not fit).
    pub fn light_paths_that_fit(&self, limit: u64) -> Option<u64> {
        if self.light_paths == 0 || self.per_light_path <= 0.0 {
            return None;
        }
        let fixed = self.total() as f64 - self.per_light_path * self.light_paths as f64;
        let room = limit as f64 - fixed;
        let n = (room / self.per_light_path).floor();
        (n >= 1.0).then_some(n as u64)
    }

    /// The largest fraction of the current pixel count whose estimate fits (film terms scale
    /// with the pixels; the light cache too when N_L defaults to the pixel count).
    pub fn pixel_fraction_that_fits(&self, limit: u64, cache_scales: bool) -> Option<f64> {
        let per_px = self.per_pixel
            + if cache_scales && self.pixels > 0 {
                self.per_light_path * self.light_paths as f64 / self.pixels as f64
            } else {
                0.0
            };
        if self.pixels == 0 || per_px <= 0.0 {
            return None;
        }
        let fixed = self.total() as f64 - per_px * self.pixels as f64;
        let f = (limit as f64 - fixed) / (per_px * self.pixels as f64);
        (f > 0.0).then_some(f.min(1.0))
    }
}

fn mesh_bytes(scene: &Scene) -> u64 {
    use std::mem::size_of;
    scene
        .shapes
        .iter()
        .map(|s| match &s.geometry {
            ShapeGeometry::Mesh(m) => {
                m.positions.capacity() * size_of::<glam::Vec3>()
                    + m.normals
                        .as_ref()
                        .map_or(0, |n| n.capacity() * size_of::<glam::Vec3>())
                    + m.uvs
                        .as_ref()
                        .map_or(0, |u| u.capacity() * size_of::<glam::Vec2>())
                    + m.triangles.capacity() * size_of::<[u32; 3]>()
            }
            _ => 0,
        } as u64)
        .sum()
}

/// Filter border of the tile buffers (as the render driver computes it).
fn border(filter: &Filter) -> u64 {
    (filter.radius() - 0.5).ceil().max(0.0) as u64
}

/// Estimates the peak memory of rendering `scene` with `integrator` (see the module docs).
/// `checkpoint`: a checkpoint is written (it copies the film state once more).
///
/// The peak is the memory alive throughout (scene, film, light cache, culling BVH) plus the
/// largest of three phases that never overlap: a pass's light pass (traced subpaths and their
/// splats, alive together with the cache built from them), its eye pass (pass accumulator,
/// splat buffer, tile buffers, and the light splats kept until the merge) and the output
/// (image conversion, checkpoint copy).
pub fn estimate(
    scene: &Scene,
    integrator: &AnyIntegrator,
    seed: u64,
    checkpoint: bool,
) -> MemoryEstimate {
    use crate::integrator::Integrator;
    use std::mem::size_of;
    let mut e = MemoryEstimate::default();
    e.add("meshes", mesh_bytes(scene));
    e.add("geometry BVH", scene.bvh.heap_bytes() as u64);
    let (w, h) = (scene.camera.width as u64, scene.camera.height as u64);
    let n = w * h;
    let aovs = integrator.aov_names().len() as u64;
    let stride = 4 + aovs;
    let b = border(&scene.filter);
    let splats = !matches!(integrator, AnyIntegrator::Ao(_) | AnyIntegrator::Path(_));
    // Film: totals (stride values), two moments (3 each), splat totals (3; never touched, so
    // never resident, without splats), 16-byte fixed point.
    let film = 16 * (stride + 6 + if splats { 3 } else { 0 }) * n;
    e.add("film (exact totals)", film);
    let mut per_pixel = film as f64;
    // Eye pass: the pass accumulator, the splat buffer and every tile buffer of the pass (16×16
    // tiles with their filter border, all kept until the merge).
    let pass_buf = 8 * stride * (w + 2 * b) * (h + 2 * b);
    let splat_buf = 8 * 3 * n;
    let (tx, ty) = (w.div_ceil(16), h.div_ceil(16));
    let tiles = 8 * stride * (tx * (16 + 2 * b)) * (ty * (16 + 2 * b));
    let eye_pass = pass_buf + splat_buf + tiles;
    // Output: the image as f32 and the encoder's copy; a checkpoint's serialized film.
    let output = 2 * 4 * (3 + aovs) * n + if checkpoint { film } else { 0 };
    e.pixels = n;
    let lvc = match integrator {
        AnyIntegrator::Lvc(i) => Some((
            i.pilot_light_vertices(scene, seed, PILOT_PATHS),
            i.light_paths_per_pass(scene) as u64,
            i.merges(),
        )),
        AnyIntegrator::Bslc(b) => Some((
            b.inner.pilot_light_vertices(scene, seed, PILOT_PATHS),
            b.inner.light_paths_per_pass(scene) as u64,
            b.inner.merges(),
        )),
        _ => None,
    };
    let mut light_pass = 0u64;
    let mut light_splats = 0u64;
    if let Some(((all, cached, splat), n_l, merges)) = lvc {
        let v = size_of::<Vertex>() as f64;
        let nl = n_l as f64;
        let traced = all * v;
        let cache = cached * v;
        let sp = splat * size_of::<Splat>() as f64;
        e.add(
            format!(
                "light vertex cache ({cached:.2} cached vertices per path × {} B × N_L = {n_l})",
                size_of::<Vertex>()
            ),
            (cache * nl) as u64,
        );
        let mut per_path = cache;
        if matches!(integrator, AnyIntegrator::Bslc(_)) {
            // Kept between passes: points, ξ and index map (20 B), stored vertices (16 B),
            // inner nodes (56 B per ~2 leaves of ≤ 4 vertices: ~14 B) per cached vertex.
            let cull = 50.0 * cached;
            // The build's own arrays, ~190 B per vertex: boxes (24 B), build references
            // (40 B), binary nodes and indices (~30 B), topology and build nodes (~30 B), the
            // new stored vertices and nodes (~30 B) while the previous pass's BVH (~36 B) is
            // still alive. They come after the light pass's buffers are freed and partly reuse
            // that memory: measured over runs, the peak grows by 70-165 B per vertex (it depends
            // on which threads' malloc arenas held the freed buffers); 120 B is counted.
            let build = 120.0 * cached;
            per_path += cull + build;
            e.add("culling BVH", (cull * nl) as u64);
            e.add("culling BVH build (per pass)", (build * nl) as u64);
        }
        // The merge grid: built after the cache (while the traced subpaths are still alive, so
        // its fill cursors belong to the light-pass phase), kept through the eye pass.
        let mut grid_build = 0u64;
        if merges {
            let (kept, build) = HashGrid::bytes_for((cached * nl).round() as u64);
            e.add("merge grid (4 B per cached vertex + buckets)", kept);
            grid_build = build;
            per_path += (kept + build) as f64 / nl.max(1.0);
        }
        light_pass = ((traced + sp) * nl) as u64 + grid_build;
        light_splats = (sp * nl) as u64;
        // The phase terms scale with N_L as well (the larger phase is taken below).
        per_path += traced + sp;
        e.per_light_path = per_path;
        e.light_paths = n_l;
        e.light_pass_detail = format!("{all:.2} vertices per light path");
    }
    let eye_pass = eye_pass + light_splats;
    let phases = [
        (
            format!(
                "light pass: traced light subpaths ({}) and splats",
                e.light_pass_detail
            ),
            light_pass,
        ),
        (
            "eye pass: accumulator, splat and tile buffers".to_string(),
            eye_pass,
        ),
        (
            format!(
                "output: image{}",
                if checkpoint { " and checkpoint" } else { "" }
            ),
            output,
        ),
    ];
    let (name, bytes) = phases.into_iter().max_by_key(|p| p.1).unwrap_or_default();
    // The phase's per-pixel part (the light pass scales with N_L instead).
    per_pixel += if light_pass >= eye_pass.max(output) {
        0.0
    } else if eye_pass >= output {
        (pass_buf + splat_buf + tiles) as f64
    } else {
        output as f64
    };
    e.add(format!("largest phase, {name}"), bytes);
    e.per_pixel = per_pixel / n.max(1) as f64;
    e
}
