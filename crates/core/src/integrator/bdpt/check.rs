//! Test hook (hidden from the docs): MIS partition of unity on *real* paths.
//!
//! `tests/bdpt_mis_real.rs` samples full paths in real scenes with the renderer's own walks
//! ([`sample_paths`]), then, for every (s, t) split of such a path, rebuilds the two subpaths
//! exactly as rendering stores them — [`super::vertex::replay_walk`] runs the walk bookkeeping
//! of [`super::vertex::random_walk`] (densities, NEE ratio, stored extra counts) through the
//! path's points, and the production `light_partials` / `eye_partials` fill Q and W — and
//! evaluates each technique's weight with the production weight functions of `lvc` and
//! `classic` (emitter hit, NEE, cache / subpath connections incl. the culling share, light
//! tracing). The weights of one path must sum to 1; the counts stored along the subpaths must
//! equal the count evaluated at connection time.
//!
//! Only the path points come from the sampled walks: the replay starts every ray where rendering
//! starts it (offset origin, camera origin) and evaluates the non-delta densities instead of
//! sampling them, so the records are those the renderer would store if it had sampled this path
//! by that technique (up to the f32 difference between a sampled and an evaluated density).

use super::classic::{BdptIntegrator, Overrides};
use super::lvc::LvcBptIntegrator;
use super::vertex::{
    eye_partials, light_partials, random_walk, replay_escape, replay_walk, Counts, Vertex,
    VertexKind, WalkSettings, INFINITE_LIGHT, POINT_LIGHT, UNHITTABLE,
};
use super::{
    camera_vertex, connect, emitter_flags, env_endpoint, env_hit_record, hit_emitter,
    nee_from_sample, start_light_path, to_camera, ExtraCount, Hit, NoExtra,
};
use crate::light::LiSample;
use crate::sampler::Sampler;
use crate::scene::{Interaction, Scene};
use bslc_bsdf::TransportMode;
use bslc_math::{Rgb, Vec3};

/// Sampler tag of the path sampling.
const CHECK_TAG: u64 = 0x4d49_5343_4845_434b;

/// Weight of one technique of a path: s light vertices; `weight` = w_s as rendering computes it
/// (for `lvcbpt`/`bslc` connections the combined technique of count n_VC + n_cull), `cull_share`
/// the part of it the culling connections carry (w_s·n_cull/(n_VC + n_cull)).
#[derive(Clone, Copy, Debug)]
pub struct TechniqueWeight {
    pub s: usize,
    pub weight: f32,
    pub cull_share: f32,
    /// Vertex merging at x_s (`vcm`), not connection technique s.
    pub merge: bool,
}

/// The count of culling technique j (eye endpoint x_j, light endpoint x_{j−1}) as evaluated at
/// its own connection (`at_connection`, exact light vertex: the value the roulette used) and as
/// the other techniques see it: raw counts stored on the light subpath (x_j's `extra`, if x_j has
/// a light successor) and on the eye subpath, and the β-applied combined counts c_j recomputed at
/// connection time as the light endpoint's and the eye endpoint's neighbour (with their expected
/// values h(n_VC + at_connection)).
#[derive(Clone, Copy, Debug)]
pub struct CountCheck {
    pub j: usize,
    pub at_connection: f32,
    pub stored_light: Option<f32>,
    pub stored_eye: f32,
    /// (recomputed, expected); None when x_{j+1} is the camera.
    pub light_endpoint: Option<(f32, f32)>,
    pub eye_endpoint: (f32, f32),
}

/// Every technique's weight of one path plus the count comparisons.
#[derive(Clone, Debug, Default)]
pub struct PathCheck {
    pub weights: Vec<TechniqueWeight>,
    /// Techniques that can sample the path (non-delta endpoints) whose evaluation failed.
    pub missing: Vec<usize>,
    pub counts: Vec<CountCheck>,
}

impl PathCheck {
    /// Σ_s w_s.
    pub fn sum(&self) -> f64 {
        self.weights.iter().map(|w| w.weight as f64).sum()
    }
}

/// Where the replayed rays start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origins {
    /// As rendering starts them: offset from the surface (self-intersection guard). The records
    /// are the renderer's, including their dependence on the sampling direction's origin.
    Rendering,
    /// At the vertices themselves: the records of the exact path geometry, as every connection
    /// evaluates them (isolates the MIS formulas from the offset inconsistency).
    Exact,
}

/// The path vertex x_0 of an infinite emitter `light` (a direction): a pseudo interaction with
/// no shape, the light index in `prim`, the propagation direction `dir` as normal, placed far
/// behind x_1 along it (outside the scene's bounding sphere).
fn infinite_x0(scene: &Scene, light: u32, dir: Vec3, x1: Vec3) -> Interaction {
    Interaction {
        prim: light,
        ..Vertex::point(x1 - dir * (2.0 * scene.bounds_radius), dir)
    }
}

/// (light index, propagation direction) of an [`infinite_x0`].
fn infinite_light_of(x0: &Interaction) -> Option<(u32, Vec3)> {
    (x0.shape == u32::MAX).then_some((x0.prim, x0.ng))
}

/// Light subpath x_0 … x_{k−1} and eye subpath x_k (camera) … x_0 of the path `x` (x_0 on an
/// area emitter or an [`infinite_x0`], camera implied), with the records rendering stores
/// (partials not yet filled). For an infinite x_0 the eye subpath's last record is the
/// [`env_endpoint`] it escapes to.
fn replay_both<H: ExtraCount>(
    scene: &Scene,
    hook: &H,
    x: &[Interaction],
    origins: Origins,
) -> Option<(Vec<Vertex>, Vec<Vertex>)> {
    let exact = origins == Origins::Exact;
    let infinite = infinite_light_of(x.first()?);
    let e = match infinite {
        Some((li, _)) => li,
        None => scene.shapes.get(x[0].shape as usize)?.emitter?,
    };
    let light = scene.lights.get(e as usize)?;
    let sel = scene.light_selection.pmf(e);
    let n = x[0].frame.n;
    let (pos, pdir) = light.pdf_le(scene, n, n);
    let ws = WalkSettings {
        mode: TransportMode::Importance,
        max_vertices: usize::MAX,
        rr_depth: i32::MAX,
        hook,
    };
    let mut lp;
    if infinite.is_some() {
        // As `start_light_path`: x_0's density in solid angle, the disk's area density for x_1.
        let y0 = Vertex::light_endpoint(x[0].p, n, Rgb::ONE, pdir * sel, e, emitter_flags(light));
        lp = vec![y0];
        replay_walk(scene, &mut lp, |_| pos, &x[1..], &ws, exact)?;
    } else {
        let y0 = Vertex::light_endpoint(x[0].p, n, Rgb::ONE, pos * sel, e, 0);
        lp = vec![y0];
        replay_walk(
            scene,
            &mut lp,
            |d| light.pdf_le(scene, n, d).1,
            &x[1..],
            &ws,
            exact,
        )?;
    }
    let cam = &scene.camera;
    let mut ep = vec![camera_vertex(scene)];
    let eye_points = if infinite.is_some() { &x[1..] } else { x };
    let rev: Vec<Interaction> = eye_points.iter().rev().copied().collect();
    let ws = WalkSettings {
        mode: TransportMode::Radiance,
        ..ws
    };
    replay_walk(
        scene,
        &mut ep,
        |d| cam.pdf_direction(d.dot(cam.forward)),
        &rev,
        &ws,
        exact,
    )?;
    if infinite.is_some() {
        let esc = replay_escape(scene, &mut ep, -n, &ws)?;
        let last = *ep.last()?;
        let index = ep.len();
        ep.push(env_endpoint(scene, &last, &esc, e, index));
    }
    (lp.len() == x.len() && ep.len() == x.len() + 1).then_some((lp, ep))
}

/// The emitter-hit record of the eye subpath `ep[..=k]` whose last record is the light endpoint
/// x_0 (an area emitter's surface or an [`env_endpoint`]); None where x_0 cannot be hit.
fn hit_record(scene: &Scene, ep: &[Vertex], k: usize) -> Option<Hit> {
    let x0 = ep.get(k)?;
    if x0.flags & INFINITE_LIGHT != 0 {
        (x0.flags & UNHITTABLE == 0 && k >= 2).then(|| env_hit_record(scene, &ep[..=k]))
    } else {
        hit_emitter(scene, x0, &ep[k - 1])
    }
}

/// NEE at eye vertex `z` toward the emitter point of `y0` (as `light::sample_li` would return
/// it; the radiance is irrelevant to the weight).
fn nee_toward(scene: &Scene, z: &Vertex, y0: &Vertex) -> Option<super::Nee> {
    let light = scene.lights.get(y0.light as usize)?;
    let sel = scene.light_selection.pmf(y0.light);
    if y0.flags & INFINITE_LIGHT != 0 {
        let dir = y0.its.ng;
        let delta = light.is_delta_direction();
        let ls = LiSample {
            wi: -dir,
            dist: f32::INFINITY,
            radiance: Rgb::ONE,
            pdf: if delta {
                1.0
            } else {
                light.pdf_li(scene, z.p(), z.p() - dir, dir)
            },
            p: y0.p(),
            n: dir,
            delta,
            infinite: true,
        };
        return nee_from_sample(scene, z, y0.light, sel, &ls);
    }
    let v = y0.p() - z.p();
    let dist = v.length();
    let ls = LiSample {
        wi: v / dist,
        dist,
        radiance: Rgb::ONE,
        pdf: light.pdf_li(scene, z.p(), y0.p(), y0.its.ng),
        p: y0.p(),
        n: y0.its.ng,
        delta: false,
        infinite: false,
    };
    nee_from_sample(scene, z, y0.light, sel, &ls)
}

/// Whether technique s can sample the path (its endpoints are non-delta); `lp` the light records.
fn technique_possible(lp: &[Vertex], s: usize) -> bool {
    let k = lp.len();
    match s {
        0 => lp[0].flags & UNHITTABLE == 0,
        _ if s == k => !lp[k - 1].delta() || k == 1,
        _ => !lp[s - 1].delta() && !lp[s].delta(),
    }
}

/// A technique of a replayed path (x_0 … x_{k−1}, camera x_k; `lp`/`ep` as [`replay_both`]
/// returns them) with what rendering evaluates it from.
enum Technique<'a> {
    /// s = 0: the eye subpath hits the emitter.
    Hit(super::Hit),
    /// s = 1: next-event estimation from eye vertex k−1 toward x_0.
    Nee(super::Nee),
    /// 2 ≤ s < k: light vertex `y` = x_{s−1} connected to eye vertex `i` = k − s.
    Connect {
        s: usize,
        y: &'a Vertex,
        i: usize,
        cn: super::Connection,
    },
    /// s = k: light vertex `y` = x_{k−1} seen by the camera.
    Camera(&'a Vertex, super::ToCamera),
}

/// Every technique s = 0 … k of a replayed path that rendering evaluates (non-delta endpoints,
/// unoccluded), weighed by `weigh` as (w_s, culling share), in the order of s; a possible
/// technique that could not be evaluated is reported in `missing`. The shared part of both
/// integrators' `check_path_with`.
fn weigh_techniques<'a>(
    scene: &Scene,
    lp: &'a [Vertex],
    ep: &'a [Vertex],
    mut weigh: impl FnMut(Technique<'a>) -> (f32, f32),
) -> PathCheck {
    let k = lp.len();
    let mut out = PathCheck::default();
    let mut push = |s: usize, t: Option<Technique<'a>>| match t {
        Some(t) => {
            let (weight, cull_share) = weigh(t);
            out.weights.push(TechniqueWeight {
                s,
                weight,
                cull_share,
                merge: false,
            });
        }
        None if technique_possible(lp, s) => out.missing.push(s),
        None => {}
    };
    push(0, hit_record(scene, ep, k).map(Technique::Hit));
    if k >= 2 {
        let t = (!ep[k - 1].delta())
            .then(|| nee_toward(scene, &ep[k - 1], &lp[0]))
            .flatten()
            .map(Technique::Nee);
        push(1, t);
    }
    for s in 2..k {
        let (y, i) = (&lp[s - 1], k - s);
        let t = (!y.delta() && !ep[i].delta())
            .then(|| connect(scene, y, &ep[i]))
            .flatten()
            .map(|cn| Technique::Connect { s, y, i, cn });
        push(s, t);
    }
    let y = &lp[k - 1];
    let t = (!(y.kind == VertexKind::Surface && y.delta()))
        .then(|| to_camera(scene, y))
        .flatten()
        .map(|tc| Technique::Camera(y, tc));
    push(k, t);
    out
}

impl<H: ExtraCount> LvcBptIntegrator<H> {
    /// Every technique's weight of the real path `x` (x_0 on an area emitter or an infinite
    /// emitter's direction … x_{k−1}; the camera is x_k) with the counts of the current pass (call after `begin_pass`), the replayed
    /// rays starting at `origins`. None if the path cannot be replayed.
    #[doc(hidden)]
    pub fn check_path_with(
        &self,
        scene: &Scene,
        x: &[Interaction],
        origins: Origins,
    ) -> Option<PathCheck> {
        let c = self.counts();
        let (mut lp, mut ep) = replay_both(scene, &self.hook, x, origins)?;
        let mut ed = Vec::new();
        self.eye_data_into(scene, &ep, &mut ed);
        super::vertex::eye_extras(&self.hook, &mut ep, &ed);
        light_partials(&mut lp, &c);
        eye_partials(&mut ep, &c);
        let k = x.len();
        let mut out = weigh_techniques(scene, &lp, &ep, |t| match t {
            Technique::Hit(hit) => (self.hit_weight(&ep, &ed, k, &hit, &c), 0.0),
            Technique::Nee(n) => (self.nee_weight(&ep, &ed, k - 1, &n, &c), 0.0),
            Technique::Connect { y, i, cn, .. } => {
                let (w, extra) = self.conn_weight(scene, y, &ep, &ed, i, &cn, &c);
                let share = if extra > 0.0 {
                    w * (extra / (c.n_vc + extra))
                } else {
                    0.0
                };
                (w, share)
            }
            Technique::Camera(y, tc) => (self.lt_weight(scene, y, &tc, &c), 0.0),
        });
        // Merging at every interior x_j that no delta lobe scatters (`vcm`): the light vertex and
        // the eye vertex coincide, as in the limit r → 0.
        if c.eta > 0.0 {
            for j in 1..k {
                let i = k - j;
                if super::vertex::delta_within(&lp, j) || super::vertex::delta_within(&ep, i) {
                    continue;
                }
                let Some(mg) = super::vcm::merge(&ep[i].bsdf(scene), &lp[j], &ep[i]) else {
                    out.missing.push(j);
                    continue;
                };
                out.weights.push(TechniqueWeight {
                    s: j,
                    weight: self.merge_weight(scene, &lp[j], &ep, &ed, i, &mg, &c),
                    cull_share: 0.0,
                    merge: true,
                });
            }
        }
        out.counts = self.count_checks(scene, &lp, &ep, &ed, &c);
        Some(out)
    }

    /// [`CountCheck`]s of the culling techniques j = 3 … k−1 of a replayed path whose count is
    /// non-zero somewhere.
    fn count_checks(
        &self,
        scene: &Scene,
        lp: &[Vertex],
        ep: &[Vertex],
        ed: &[H::EyeData],
        c: &Counts,
    ) -> Vec<CountCheck> {
        let k = lp.len();
        let mut out = Vec::new();
        for j in 3..k {
            if lp[j].delta() || lp[j - 1].delta() {
                continue;
            }
            let at_connection = self.conn_extra_count(&lp[j - 1], &ed[k - j]);
            let stored_light = (j + 1 < k).then_some(lp[j].extra);
            let stored_eye = ep[k - j].extra;
            // With merging (`vcm`), c_j also holds the merge count at x_j, from p→_j as each
            // side stores it.
            let expected = c.connection(at_connection);
            let light_endpoint = (j + 1 < k).then(|| {
                // The connection direction x_j → x_{j+1} as `connect` computes it.
                let v = lp[j + 1].p() - lp[j].p();
                let dir: Vec3 = v / v.length();
                (
                    self.light_endpoint_count(scene, &lp[j], dir, c),
                    expected + c.merge(lp[j].fwd),
                )
            });
            let fwd_light = ep[k - j].rev;
            let eye_endpoint = (
                self.eye_endpoint_count(
                    ep,
                    ed,
                    k - j,
                    ep[k - j + 1].delta(),
                    (j - 1) as u32,
                    fwd_light,
                    c,
                ),
                expected + c.merge(fwd_light),
            );
            let any =
                at_connection != 0.0 || stored_light.is_some_and(|v| v != 0.0) || stored_eye != 0.0;
            if any {
                out.push(CountCheck {
                    j,
                    at_connection,
                    stored_light,
                    stored_eye,
                    light_endpoint,
                    eye_endpoint,
                });
            }
        }
        out
    }
}

impl BdptIntegrator {
    /// Every technique's weight of the real path `x` (as [`LvcBptIntegrator::check_path_with`];
    /// no count checks: `bdpt` has no extra technique).
    #[doc(hidden)]
    pub fn check_path_with(
        &self,
        scene: &Scene,
        x: &[Interaction],
        origins: Origins,
    ) -> Option<PathCheck> {
        let (lp, ep) = replay_both(scene, &NoExtra, x, origins)?;
        let k = x.len();
        let n_l = scene.camera.pixel_count() as f32;
        let (mut mis, mut counts) = (Vec::new(), Vec::new());
        let mut w_of = |light: &[Vertex], eye: &[Vertex], ov: Overrides, nr: f32| {
            self.weight(light, eye, ov, nr, n_l, &mut mis, &mut counts)
        };
        let out = weigh_techniques(scene, &lp, &ep, |t| {
            let w = match t {
                Technique::Hit(hit) => w_of(&[], &ep[..=k], Overrides::hit(&hit), hit.nee_ratio),
                Technique::Nee(n) => w_of(&[n.y0], &ep[..k], Overrides::nee(&n), n.nee_ratio),
                Technique::Connect { s, i, cn, .. } => {
                    let ov = Overrides::connection(&cn);
                    w_of(&lp[..s], &ep[..=i], ov, lp[1].nee_ratio)
                }
                Technique::Camera(_, tc) => {
                    let nr = if k >= 2 { lp[1].nee_ratio } else { 1.0 };
                    w_of(&lp[..k], &ep[..1], Overrides::to_camera(&tc), nr)
                }
            };
            (w, 0.0)
        });
        Some(out)
    }
}

/// The emitter interaction under light endpoint `path[0]`, found by a ray from `path[1]` (the
/// light walk's y_0 is a pseudo vertex without shape).
fn emitter_interaction(scene: &Scene, path: &[Vertex]) -> Option<Interaction> {
    let (y0, y1) = (path.first()?, path.get(1)?);
    let v = y0.p() - y1.p();
    let o = y1.its.spawn_point(v);
    let ray = bslc_accel::Ray::new(o, (y0.p() - o).normalize(), f32::INFINITY);
    let its = scene.intersect(&ray)?;
    let tol = 1e-3 * (1.0 + y0.p().length());
    let ok = scene.shapes.get(its.shape as usize)?.emitter == Some(y0.light)
        && (its.p - y0.p()).length() < tol;
    ok.then_some(its)
}

/// Full paths (x_0 on an area emitter or an infinite one's direction … x_{k−1}, camera implied,
/// k ≤ `max_k`) generated by the renderer's walks from `samples` pairs of one light and one eye
/// subpath (seeded by `seed`): every emitter hit of the eye subpath (its escape to the
/// environment included, after at least one surface vertex), every unoccluded light-vertex to
/// eye-vertex connection and every light vertex seen by the camera. Delta vertices are kept (their techniques are
/// invalid, the others must still sum to 1).
// Indices are the subpath vertex indices a, b of the path notation.
#[allow(clippy::needless_range_loop)]
#[doc(hidden)]
pub fn sample_paths(scene: &Scene, seed: u64, samples: u64, max_k: usize) -> Vec<Vec<Interaction>> {
    let cam = &scene.camera;
    let mut out = Vec::new();
    let (mut lp, mut ep) = (Vec::new(), Vec::new());
    for i in 0..samples {
        let mut sampler = Sampler::for_key(&[seed, CHECK_TAG, i]);
        lp.clear();
        if let Some((y0, ray, beta, pdf, delta)) = start_light_path(scene, &mut sampler) {
            lp.push(y0);
            let ws = WalkSettings {
                mode: TransportMode::Importance,
                max_vertices: max_k,
                rr_depth: 5,
                hook: &NoExtra,
            };
            random_walk(scene, &mut sampler, ray, beta, pdf, delta, &mut lp, 0, &ws);
        }
        ep.clear();
        ep.push(camera_vertex(scene));
        let px = sampler.next_index(cam.pixel_count() as u32);
        let u = sampler.next_2d();
        let cr = cam.generate_ray((px % cam.width) as f32 + u.x, (px / cam.width) as f32 + u.y);
        let ray = bslc_accel::Ray::new(cr.origin, cr.dir, f32::INFINITY);
        let ws = WalkSettings {
            mode: TransportMode::Radiance,
            max_vertices: max_k + 1,
            rr_depth: 5,
            hook: &NoExtra,
        };
        let pdf0 = cam.pdf_direction(cr.cos_theta);
        let escape = random_walk(
            scene,
            &mut sampler,
            ray,
            Rgb::ONE,
            pdf0,
            false,
            &mut ep,
            0,
            &ws,
        );
        let eye_points = |b: usize| ep[1..=b].iter().rev().map(|v: &Vertex| v.its);
        for b in 1..ep.len() {
            if scene.shapes[ep[b].its.shape as usize].emitter.is_some() {
                out.push(eye_points(b).collect());
            }
        }
        // The eye subpath escaping to the environment after at least one surface vertex.
        if let (Some(esc), Some(env)) = (escape, scene.environment) {
            let b = ep.len() - 1;
            if b >= 1 {
                let x0 = infinite_x0(scene, env, -esc.dir, ep[b].p());
                out.push(std::iter::once(x0).chain(eye_points(b)).collect());
            }
        }
        if lp.len() < 2 || lp[0].flags & POINT_LIGHT != 0 {
            continue;
        }
        let x0 = if lp[0].flags & INFINITE_LIGHT != 0 {
            infinite_x0(scene, lp[0].light, lp[0].its.ng, lp[1].p())
        } else {
            let Some(x0) = emitter_interaction(scene, &lp) else {
                continue;
            };
            x0
        };
        let light_points =
            |a: usize| std::iter::once(x0).chain(lp[1..=a].iter().map(|v: &Vertex| v.its));
        for a in 1..lp.len() {
            if lp[a].delta() {
                continue;
            }
            if a < max_k && to_camera(scene, &lp[a]).is_some() {
                out.push(light_points(a).collect());
            }
            for b in 1..ep.len() {
                if a + b + 1 > max_k || ep[b].delta() {
                    continue;
                }
                if connect(scene, &lp[a], &ep[b]).is_some() {
                    out.push(light_points(a).chain(eye_points(b)).collect());
                }
            }
        }
    }
    out
}
