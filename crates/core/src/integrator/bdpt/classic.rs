//! `bdpt`: Veach's bidirectional path tracer with all (s,t) techniques. Per camera sample one
//! light subpath and one eye subpath are traced (light first, from the same per-pixel sampler
//! stream), every pair of their vertices is connected, the eye subpath's emitter hits and NEE are
//! added, and every light vertex is splatted to the camera (t = 1). MIS weights use the explicit
//! O(k) form [`super::mis::weight_explicit`] on a path record assembled in scratch memory.

use super::mis::{weight_explicit, MisVertex};
use super::vertex::{delta_within, Vertex, VertexKind, UNHITTABLE};
use super::*;
use crate::camera::CameraRay;
use crate::integrator::{Integrator, SampleContext, Technique};

/// The classic BPT integrator.
#[derive(Debug, Default)]
pub struct BdptIntegrator {
    pub set: BdptSettings,
    pub stats: Stats,
    /// Pixel count seen by `li` (N_L of the light-tracing share).
    pixels: std::sync::atomic::AtomicU64,
}

impl BdptIntegrator {
    pub fn new(set: BdptSettings) -> Self {
        BdptIntegrator {
            set,
            ..Default::default()
        }
    }
}

/// Per-tile scratch: subpaths and the MIS path record (reused, no allocation per sample).
#[derive(Default)]
pub struct BdptScratch {
    pub light: Vec<Vertex>,
    pub eye: Vec<Vertex>,
    mis: Vec<MisVertex>,
    counts: Vec<f32>,
    stats: LocalStats,
}

/// The connection-dependent densities of one technique (see [`Connection`]).
#[derive(Clone, Copy, Default)]
pub(crate) struct Overrides {
    /// p← of x_{s−1}.
    pub rev_s1: f32,
    /// p← of x_{s−2}.
    pub rev_s2: f32,
    /// p→ of x_s.
    pub fwd_s: f32,
    /// p→ of x_{s+1}.
    pub fwd_s1: f32,
}

impl Overrides {
    /// The emitter hit (s = 0): the emitter's densities of the eye endpoint and its predecessor.
    pub(crate) fn hit(hit: &Hit) -> Overrides {
        Overrides {
            fwd_s: hit.fwd0,
            fwd_s1: hit.fwd1,
            ..Default::default()
        }
    }

    /// NEE (s = 1).
    pub(crate) fn nee(n: &Nee) -> Overrides {
        Overrides {
            rev_s1: n.y_rev,
            rev_s2: 0.0,
            fwd_s: n.z_rev,
            fwd_s1: n.z_prev_rev,
        }
    }

    /// A connection of two subpath vertices.
    pub(crate) fn connection(c: &Connection) -> Overrides {
        Overrides {
            rev_s1: c.y_rev,
            rev_s2: c.y_prev_rev,
            fwd_s: c.z_rev,
            fwd_s1: c.z_prev_rev,
        }
    }

    /// Light tracing (t = 1): the camera has no densities of its own.
    pub(crate) fn to_camera(tc: &ToCamera) -> Overrides {
        Overrides {
            rev_s1: tc.y_rev,
            rev_s2: tc.y_prev_rev,
            fwd_s: 0.0,
            fwd_s1: 0.0,
        }
    }
}

impl BdptIntegrator {
    /// Explicit MIS weight of technique s = light.len(), t = eye.len().
    #[allow(clippy::too_many_arguments)]
    pub(super) fn weight(
        &self,
        light: &[Vertex],
        eye: &[Vertex],
        ov: Overrides,
        nee_ratio: f32,
        n_l: f32,
        mis: &mut Vec<MisVertex>,
        counts: &mut Vec<f32>,
    ) -> f32 {
        let (s, t) = (light.len(), eye.len());
        let k = s + t - 1;
        mis.clear();
        mis.extend(light.iter().map(|y| MisVertex {
            fwd: y.fwd,
            rev: y.rev,
            delta: y.delta(),
        }));
        mis.extend(eye.iter().rev().map(|z| MisVertex {
            fwd: z.rev,
            rev: z.fwd,
            delta: z.delta(),
        }));
        // Interior vertices left through a delta lobe of a mixed BSDF are delta for this path
        // (see `delta_within`); the connection endpoints keep their own flag.
        for (i, m) in mis.iter_mut().enumerate().take(s.saturating_sub(1)) {
            m.delta = delta_within(light, i);
        }
        for i in 0..t.saturating_sub(1) {
            mis[s + t - 1 - i].delta = delta_within(eye, i);
        }
        if s >= 1 {
            mis[s - 1].rev = ov.rev_s1;
            // The light endpoint y_0 of NEE / light tracing is always connectable.
            mis[s - 1].delta = mis[s - 1].delta && s > 1;
        }
        if s >= 2 {
            mis[s - 2].rev = ov.rev_s2;
        }
        mis[s].fwd = ov.fwd_s;
        if s < k {
            mis[s + 1].fwd = ov.fwd_s1;
        }
        counts.clear();
        counts.extend((0..=k).map(|j| {
            if j == k {
                n_l
            } else if j == 1 {
                nee_ratio
            } else {
                1.0
            }
        }));
        let light_delta = s >= 1 && light[0].flags & UNHITTABLE != 0;
        weight_explicit(mis, counts, s, light_delta, self.set.heuristic)
    }
}

impl Integrator for BdptIntegrator {
    type Scratch = BdptScratch;

    fn name(&self) -> &'static str {
        "bdpt"
    }

    fn aov_names(&self) -> Vec<String> {
        self.set.aov_names()
    }

    fn li(
        &self,
        scene: &Scene,
        cam_ray: &CameraRay,
        ctx: &mut SampleContext,
        sc: &mut BdptScratch,
    ) -> Rgb {
        let set = &self.set;
        let cam = &scene.camera;
        let n_l = cam.pixel_count() as f32;
        let BdptScratch {
            light,
            eye,
            mis,
            counts,
            stats,
        } = sc;
        let sampler = &mut ctx.sampler;
        let nf = &mut *ctx.non_finite;
        // Light subpath.
        light.clear();
        if set.light_vertices() > 0 && !scene.lights.is_empty() {
            trace_light_subpath(scene, sampler, set, &NoExtra, light);
        }
        // Eye subpath.
        let escape = trace_eye_subpath(scene, sampler, set, &NoExtra, cam_ray, eye);
        stats.samples += 1;
        let mut l = Rgb::ZERO;
        for i in 1..eye.len() {
            let z = eye[i];
            let t = i + 1;
            stats.eye_vertices += 1;
            // s = 0: emitter hit.
            add_emitter_hit(scene, set, eye, i, &mut l, stats, nf, ctx.aovs, |hit| {
                let ov = Overrides::hit(hit);
                self.weight(&[], &eye[..=i], ov, hit.nee_ratio, n_l, mis, counts)
            });
            if z.delta() {
                continue;
            }
            // s = 1: next-event estimation.
            if set.depth_ok(i + 1) && !scene.lights.is_empty() {
                if let Some(pol) = set.policy(1, t) {
                    if let Some(n) = nee(scene, &z, sampler) {
                        let w = if !pol {
                            1.0
                        } else {
                            let ov = Overrides::nee(&n);
                            let y0 = [n.y0];
                            self.weight(&y0, &eye[..=i], ov, n.nee_ratio, n_l, mis, counts)
                        };
                        if accumulate(&mut l, stats, nf, Technique::Nee, n.contrib * w) {
                            record_aov(set, ctx.aovs, 1, t, n.contrib, w);
                        }
                    }
                }
            }
            // s ≥ 2: connections with the light subpath.
            for m in 1..light.len() {
                let s = m + 1;
                if !set.depth_ok(m + i + 1) {
                    break;
                }
                let y = light[m];
                if y.delta() {
                    continue;
                }
                let Some(pol) = set.policy(s, t) else {
                    continue;
                };
                stats.connections += 1;
                let Some(c) = connect(scene, &y, &z) else {
                    continue;
                };
                let w = if pol {
                    let ov = Overrides::connection(&c);
                    self.weight(
                        &light[..s],
                        &eye[..=i],
                        ov,
                        light[1].nee_ratio,
                        n_l,
                        mis,
                        counts,
                    )
                } else {
                    1.0
                };
                if accumulate(&mut l, stats, nf, Technique::Connection, c.contrib * w) {
                    record_aov(set, ctx.aovs, s, t, c.contrib, w);
                }
            }
        }
        // t = 1: light tracing.
        for m in 0..light.len() {
            let y = light[m];
            if y.kind == VertexKind::Surface && y.delta() {
                continue;
            }
            let Some(pol) = set.policy(m + 1, 1) else {
                continue;
            };
            let Some(tc) = to_camera(scene, &y) else {
                continue;
            };
            let w = if pol {
                let ov = Overrides::to_camera(&tc);
                let nr = if m >= 1 { light[1].nee_ratio } else { 1.0 };
                self.weight(&light[..=m], &eye[..1], ov, nr, n_l, mis, counts)
            } else {
                1.0
            };
            let v = tc.contrib * w;
            if v != Rgb::ZERO {
                // Non-finite splats are counted and discarded by the driver.
                ctx.splats.push(splat(tc.splat_raster, v));
                if v.is_finite() {
                    stats.add(Class::LightTrace, v);
                }
            }
        }
        // Environment seen by the eye subpath (s = 0).
        if let (Some(esc), Some(env)) = (escape, scene.environment) {
            add_env_hit(scene, set, eye, &esc, env, &mut l, stats, nf, |eye, hit| {
                let ov = Overrides::hit(hit);
                self.weight(&[], eye, ov, hit.nee_ratio, n_l, mis, counts)
            });
        }
        if last_in_tile(scene, ctx.pixel) {
            self.pixels.store(
                cam.pixel_count() as u64,
                std::sync::atomic::Ordering::Relaxed,
            );
            self.stats.flush(stats);
        }
        l
    }

    fn statistics(&self) -> Vec<(String, String)> {
        let st = self.stats.snapshot();
        let mut out = Vec::new();
        let n_l = self
            .pixels
            .load(std::sync::atomic::Ordering::Relaxed)
            .max(1) as f64;
        class_share_lines(&st, n_l, &mut out);
        out.push((
            "connections per eye vertex".into(),
            format!(
                "{:.3}",
                st.connections as f64 / (st.eye_vertices.max(1)) as f64
            ),
        ));
        out.push((
            "eye vertices per sample".into(),
            format!("{:.3}", st.eye_vertices as f64 / (st.samples.max(1)) as f64),
        ));
        out
    }
}

/// Reads `bdpt`: the settings of [`super::bdpt_settings`].
pub(crate) fn from_props(
    a: &mut crate::integrator::factory::IntegratorArgs,
) -> Result<crate::integrator::factory::AnyIntegrator, bslc_scene::Diagnostic> {
    let set = super::bdpt_settings(a.props, a.overrides)?;
    super::reject_decompose(&set, a.props, "bdpt")?;
    Ok(crate::integrator::factory::AnyIntegrator::Bdpt(
        BdptIntegrator::new(set),
    ))
}
