//! Peak-memory estimate of a render, made before rendering so that an over-budget render can be
//! refused with a useful message instead of being killed by the OS half-way.
//!
//! What is counted, each as a named term ([`MemoryEstimate::terms`]):
//! * the scene: mesh arrays (exact, from the loaded meshes) and the geometry BVH (exact);
//! * the film: the exact fixed-point totals (16 bytes per value), the pass accumulator, the
//!   splat buffer, and the tile buffers of one pass, which the driver keeps until the pass is
//!   merged (tiles with their filter border);
//! * cache-based BPT (`lvcbpt`, `bslc`): the traced light subpaths of a pass and the light
//!   vertex cache copied from them, which are alive at the same time, plus the pass's light
//!   splats. Their size is N_L × the mean vertices per light path, measured by a pilot of a few
//!   thousand light paths of pass 0 (the same paths the render traces);
//! * `bslc`: the culling BVH and its build arrays, per cached vertex;
//! * output: the image converted for writing, and a checkpoint's copy of the film.
//!
//! Not counted: textures and the transient buffers of scene loading (the caller adds what it
//! measured of those, see the CLI), and the program itself (the caller's baseline).

use crate::film::{Filter, Splat};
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
        t.sort_by(|a, b| b.1.cmp(&a.1));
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
pub fn estimate(
    scene: &Scene,
    integrator: &AnyIntegrator,
    seed: u64,
    checkpoint: bool,
) -> MemoryEstimate {
    use std::mem::size_of;
    let mut e = MemoryEstimate::default();
    e.add("meshes", mesh_bytes(scene));
    e.add("geometry BVH", scene.bvh.heap_bytes() as u64);
    let (w, h) = (scene.camera.width as u64, scene.camera.height as u64);
    let n = w * h;
    let aovs = integrator.aov_names().len() as u64;
    let stride = 4 + aovs;
    let b = border(&scene.filter);
    // Film: totals (stride values), splat totals, two moments (3 each), 16-byte fixed point.
    let film = 16 * (stride + 9) * n;
    e.add("film (exact totals)", film);
    let pass_buf = 8 * stride * (w + 2 * b) * (h + 2 * b);
    let splat_buf = 8 * 3 * n;
    // Tile buffers of one pass: each 16×16 tile with its border, all kept until the merge.
    let (tx, ty) = (w.div_ceil(16), h.div_ceil(16));
    let tiles = 8 * stride * (tx * (16 + 2 * b)) * (ty * (16 + 2 * b));
    e.add(
        "pass buffers (accumulator, splats, tiles)",
        pass_buf + splat_buf + tiles,
    );
    // Writing: the RGB image (and AOVs) as f32, the encoder's copy.
    let out = 2 * 4 * (3 + aovs) * n;
    e.add("output image", out);
    let mut per_pixel = (film + pass_buf + splat_buf + tiles + out) as f64 / n.max(1) as f64;
    if checkpoint {
        e.add("checkpoint copy of the film", film + 4096);
        per_pixel += film as f64 / n.max(1) as f64;
    }
    e.per_pixel = per_pixel;
    e.pixels = n;
    use crate::integrator::Integrator;
    let lvc = match integrator {
        AnyIntegrator::Lvc(i) => Some((
            i.pilot_light_vertices(scene, seed, PILOT_PATHS),
            i.light_paths_per_pass(scene) as u64,
        )),
        AnyIntegrator::Bslc(b) => Some((
            b.inner.pilot_light_vertices(scene, seed, PILOT_PATHS),
            b.inner.light_paths_per_pass(scene) as u64,
        )),
        _ => None,
    };
    if let Some(((all, cached, splats), n_l)) = lvc {
        let v = size_of::<Vertex>() as f64;
        // Per-chunk vectors grow by doubling: on average ~1.5× their length is allocated.
        let traced = 1.5 * all * v;
        let cache = cached * v;
        let splat = 1.5 * splats * size_of::<Splat>() as f64;
        let mut per_path = traced + cache + splat;
        e.add(
            format!("light subpaths of a pass ({all:.2} vertices per path × N_L = {n_l})"),
            (traced * n_l as f64) as u64,
        );
        e.add(
            format!(
                "light vertex cache ({cached:.2} cached vertices per path × {} B)",
                size_of::<Vertex>()
            ),
            (cache * n_l as f64) as u64,
        );
        e.add(
            "light-tracing splats of a pass",
            (splat * n_l as f64) as u64,
        );
        if matches!(integrator, AnyIntegrator::Bslc(_)) {
            // Points, ξ and index map (24 B), build boxes and references (~56 B), stored
            // vertices (16 B) and inner nodes (≤ 56 B per 2 leaves of ≤ 4): ~120 B per vertex.
            let cull = 120.0 * cached;
            per_path += cull;
            e.add(
                "culling BVH (per cached vertex)",
                (cull * n_l as f64) as u64,
            );
        }
        e.per_light_path = per_path;
        e.light_paths = n_l;
    }
    e
}
