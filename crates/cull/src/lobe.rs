//! The eye-side GGX lobe `q`, the shared culling (acceptance) probability `P(z, y)` and the
//! analytic bounding prolate spheroid of the lobe's polar plot.
//!
//! Spec: `docs/algorithm.md` §b.2 (Tokuyoshi & Harada 2018 talk, "Bidirectional Path Tracing Using
//! Backward Stochastic Light Culling"; the choice of q and the spheroid are this project's \[D\]
//! derivation).
//!
//! * `q(ω) = k_s · D(h) / (4 |n·v|)`, `q = 0` when `n·ω ≤ 0`; `D` is the isotropic GGX NDF and
//!   `h = normalize(v + ω)`.
//! * `P(z, y) = min(C q(ω) / d², 1)` with `ω = (y − z)/d`, `d = ‖y − z‖`; `P = 1` when `d = 0`.
//! * The polar plot `ρ(ω) = sqrt(q(ω))` lies inside the prolate spheroid `E₁` with focus `z`, major
//!   axis along the mirror direction `r = 2(n·v)n − v`, semi-axes
//!   `A = sqrt(k_s)(1+α²)/(4 sqrt(π) α sqrt(n·v))`, `B = sqrt(k_s)/(2 sqrt(π) sqrt(n·v))`,
//!   eccentricity `e = (1−α²)/(1+α²)` and radial function `ρ_E(ω) = p / (1 − e ω·r)`, `p = B²/A`.
//! * Out-of-plane slab \[D, this crate\]: the spheroid is exact in the plane of incidence but at
//!   oblique incidence the lobe is ≈ cos θ_v narrower across it. With `b = normalize(n × v)`,
//!   every `ω` satisfies `sqrt(q(ω)) |ω·b| ≤ W := B (cos θ_v/sqrt(1−α²) + α sin θ_v/(1−α²))`, so
//!   the acceptance region of scale `s` also lies in the slab `|b·(x − z)| ≤ s W`. Proof: write
//!   `h = (sin θ_h cos φ, sin θ_h sin φ, cos θ_h)` in the frame (in-plane tangent, b, n) with
//!   `v = (sin θ_v, 0, cos θ_v)`; then `ω = 2(v·h)h − v`, `ω·b = 2(v·h) sin θ_h sin φ` with
//!   `v·h = sin θ_v sin θ_h cos φ + cos θ_v cos θ_h ≥ 0`, and `sqrt(q) = B α/(α² + (1−α²) S²)`,
//!   `S = sin θ_h` (the GGX NDF rewritten). Using `|sin φ cos φ| ≤ 1/2`, `|sin φ| ≤ 1`,
//!   `cos θ_h ≤ 1`: `sqrt(q)|ω·b| ≤ B α (sin θ_v S² + 2 cos θ_v S)/(α² + (1−α²)S²)`, and
//!   `S²/(α²+(1−α²)S²) ≤ 1/(1−α²)`, `S/(α²+(1−α²)S²) ≤ 1/(2α sqrt(1−α²))` give `W`. ∎ It is
//!   used only when `W < B` (i.e. not near normal incidence or for α → 1); `tests/bounds.rs`
//!   checks it numerically and that it is nearly attained for small α.
//! * Anisotropic lobes \[D, docs/algorithm.md §b.8\] ([`EyeLobe::new_anisotropic`]): `D` is the
//!   anisotropic GGX NDF with α_u along the tangent `s`, α_v along `t = n × s`, and `q` keeps the
//!   form `k_s D(h)/(4|n·v|)`. The bounding region is the intersection of three proved bounds,
//!   with three distinct extents: the spheroid of the isotropic lobe of α_M = max(α_u, α_v) with
//!   `k_s` scaled by α_M/α_m (tight along `r`, the peak is reproduced exactly), and two slabs
//!   `|w_k·(x − z)| ≤ s W(w_k)` across `r` — `w₂` along the image of the rough tangent axis
//!   under the reflection's Jacobian, `w₁ = r × w₂` across it — with the general support bound
//!   `W(w)` of [`slab_bound`] (valid for any unit `w`; proof in docs/algorithm.md §b.8).
//!
//! * Transmission lobes \[D, docs/algorithm.md §b.9\] ([`EyeLobe::new_transmission`]): the
//!   rough-dielectric GGX transmission `q_t = k_t D(h)|v·u||ω·u|/(|n·v||u|⁴)`, u = v + η ω (Walter
//!   et al. 2007's half vector and Jacobian, Fresnel and masking replaced by 1), bounded by the
//!   spheroid of α' = Mα/2 about the refracted direction (M a proved Lipschitz bound of the
//!   refraction map on a cap of half vectors) united with a tail ball, inside the far half-space.
//!
//! Precision choice: everything here is evaluated in **f64** from the f32 inputs. For α = 1e‑4 the
//! lobe is 1e‑4 rad wide and `D` varies over 16 orders of magnitude; in f32 the half-vector's
//! tangential components (≈ α) would carry ~1e‑3 relative error from the f32 rounding of `ω`, and
//! `1 − (n·h)²(1−α²)` would cancel catastrophically. We therefore evaluate the NDF denominator as
//! `(h_x² + h_y² + α² h_z²)/|h|²` from the components of the *unnormalised* half vector in an
//! orthonormal frame around `n` (no `1 − cos²` cancellation), so `D` is accurate to a few ulps of
//! f64 for any α > 0. The result `P` is rounded once to f32; the roulette, the `1/P` weight and
//! every MIS evaluation must all use this f32 value, which is why [`accept_prob`] is the single
//! entry point and a pure, deterministic function of its arguments.

use glam::{DVec3, Vec3};

/// Smallest `n·v` (after normalisation) for which a lobe is built. Below it the lobe is not
/// culling-eligible ([`EyeLobe::new`] returns `None`): `q ∝ 1/(n·v)` and the spheroid degenerate.
pub const MIN_COS_V: f64 = 1e-6;

/// Orthonormal frame (s, t, n) around a unit f64 normal (Duff et al. 2017 construction, as in
/// `bslc_math::Frame`, but in f64).
#[inline]
fn frame_f64(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let s = DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    let t = DVec3::new(b, sign + n.y * n.y * a, -n.y);
    (s, t)
}

/// The analytic bounding prolate spheroid `E₁` of the lobe's polar plot `sqrt(q)` (§b.2), and the
/// test frame of §b.6. All quantities are f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spheroid {
    /// Focus (the eye vertex z).
    pub focus: DVec3,
    /// Unit major axis: the mirror direction r = 2(n·v)n − v.
    pub axis: DVec3,
    /// First unit minor axis of the test frame (§b.6 choice: from the world axis most
    /// perpendicular to `axis`).
    pub t1: DVec3,
    /// Second unit minor axis, `axis × t1`.
    pub t2: DVec3,
    /// Semi-major axis A.
    pub a: f64,
    /// Semi-minor axis B.
    pub b: f64,
    /// Eccentricity e = (1 − α²)/(1 + α²).
    pub e: f64,
    /// 1 − e = 2α²/(1 + α²), kept separately to avoid cancellation in `ρ_E` near the axis.
    pub one_minus_e: f64,
    /// Semi-latus rectum p = B²/A.
    pub p: f64,
    /// Unit normal of the plane of incidence, `normalize(n × v)` (the spheroid's `t2` when
    /// `v ∥ n`).
    pub slab_normal: DVec3,
    /// Half-width `W` of the out-of-plane slab `|slab_normal · (x − z)| ≤ s W` that also contains
    /// the acceptance region of scale `s` (see [`EyeLobe::new`] for the bound); `∞` when the slab
    /// would not be tighter than the spheroid (`W ≥ B`).
    pub slab_half: f64,
    /// Unit normal of a second slab (anisotropic lobes: `w₂`, along the wide axis of the lobe;
    /// the first slab is then `w₁`, across the narrow one). Unused (`slab2_half = ∞`) for
    /// isotropic lobes.
    pub slab2_normal: DVec3,
    /// Half-width of the second slab at scale 1 (`∞` = no second slab).
    pub slab2_half: f64,
    /// Transmission lobes (§b.9): radius at scale 1 of a ball about z that holds the lobe's
    /// tail (the region is (spheroid ∩ slabs) ∪ ball); 0 = none.
    pub ball: f64,
    /// Transmission lobes: the region lies in the half-space `halfspace · (x − z) ≤ 0` (the far
    /// side of the interface); zero = no half-space.
    pub halfspace: DVec3,
}

/// The spheroid of §b.2 for an isotropic GGX polar plot `sqrt(k_s/(4π c)) · α/(α² cos²(γ/2) +
/// sin²(γ/2))` about `axis` (γ the angle to it; `c` = n·v for a reflection lobe), without slabs
/// and without the transmission parts.
fn spheroid_along(z: DVec3, axis: DVec3, cos_v: f64, alpha: f64, ks: f64) -> Spheroid {
    let sqrt_pi = std::f64::consts::PI.sqrt();
    let a = ks.sqrt() * (1.0 + alpha * alpha) / (4.0 * sqrt_pi * alpha * cos_v.sqrt());
    let b = ks.sqrt() / (2.0 * sqrt_pi * cos_v.sqrt());
    let e = (1.0 - alpha * alpha) / (1.0 + alpha * alpha);
    let one_minus_e = 2.0 * alpha * alpha / (1.0 + alpha * alpha);
    // §b.6 frame: t1 from the world axis with the smallest |r_k|, so one family of box edges is
    // as aligned as possible with the sphere frame.
    let ar = axis.abs();
    let ek = if ar.x <= ar.y && ar.x <= ar.z {
        DVec3::X
    } else if ar.y <= ar.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let t1 = (ek - ek.dot(axis) * axis).normalize();
    let t2 = axis.cross(t1);
    Spheroid {
        focus: z,
        axis,
        t1,
        t2,
        a,
        b,
        e,
        one_minus_e,
        p: b * b / a,
        slab_normal: t2,
        slab_half: f64::INFINITY,
        slab2_normal: t1,
        slab2_half: f64::INFINITY,
        ball: 0.0,
        halfspace: DVec3::ZERO,
    }
}

impl Spheroid {
    /// Radial function seen from the focus: `ρ_E(ω) = p / (1 − e ω·r)` for a unit direction ω.
    /// `1 − e cos γ` is evaluated as `(1 − cos γ) + (1 − e) cos γ` with `1 − cos γ = |ω − r|²/2`,
    /// which stays accurate when both terms are ~α².
    #[inline]
    pub fn radial(&self, w: DVec3) -> f64 {
        let cos_g = w.dot(self.axis);
        let one_minus_cos = 0.5 * (w - self.axis).length_squared();
        self.p / (one_minus_cos + self.one_minus_e * cos_g)
    }

    /// Maps a world point into the test space where `E(s)` is the sphere of radius `s` centred at
    /// `(s·e, 0, 0)`: `T(x) = diag(1/A, 1/B, 1/B) · [r t1 t2]ᵀ (x − z)`.
    #[inline]
    pub fn to_test_space(&self, x: DVec3) -> DVec3 {
        let d = x - self.focus;
        DVec3::new(
            d.dot(self.axis) / self.a,
            d.dot(self.t1) / self.b,
            d.dot(self.t2) / self.b,
        )
    }

    /// Exact point-in-slab test: `|slab_normal · (x − z)| ≤ s W` (true when `W = ∞`), and the
    /// same for the second slab. Test oracle.
    #[inline]
    pub fn in_slab(&self, s: f64, x: DVec3) -> bool {
        (self.slab_normal.dot(x - self.focus)).abs() <= s * self.slab_half
            && (self.slab2_normal.dot(x - self.focus)).abs() <= s * self.slab2_half
    }

    /// Exact point-in-region test at scale `s`: ((`E(s)` ∩ slabs) ∪ ball) ∩ half-space. Test
    /// oracle.
    pub fn in_region(&self, s: f64, x: DVec3) -> bool {
        let d = x - self.focus;
        ((self.contains(s, x) && self.in_slab(s, x)) || d.length() <= s * self.ball)
            && self.halfspace.dot(d) <= 0.0
    }

    /// Exact point-in-`E(s)` test (`E(s)` = `E₁` scaled by `s` about the focus). Test oracle.
    #[inline]
    pub fn contains(&self, s: f64, x: DVec3) -> bool {
        let t = self.to_test_space(x);
        (t - DVec3::new(s * self.e, 0.0, 0.0)).length_squared() <= s * s
    }
}

/// The eye-side importance lobe at a glossy eye vertex (§b.2): `q(ω) = k_s D(h)/(4 |n·v|)`.
///
/// Built once per eye vertex; everything is stored in f64 (see the module doc).
#[derive(Clone, Copy, Debug)]
pub struct EyeLobe {
    /// Eye vertex position as given (f32).
    pub z: Vec3,
    z_d: DVec3,
    n: DVec3,
    v: DVec3,
    s: DVec3,
    t: DVec3,
    /// α_m = min(α_u, α_v) (the isotropic α).
    alpha: f64,
    /// α_M = max(α_u, α_v).
    alpha_max: f64,
    /// (α_u, α_v) along (s, t).
    alpha_uv: (f64, f64),
    alpha2: f64,
    /// Weights of `h_x²`, `h_y²` in the NDF denominator: (α_m²/α_u², α_m²/α_v²), exactly (1, 1)
    /// when isotropic.
    wx: f64,
    wy: f64,
    cos_v: f64,
    /// `k_s α_m⁴ / (4 π α_u α_v |n·v|)` (isotropic: `k_s α²/(4π|n·v|)`):
    /// `q = norm · |h|⁴ / (wx h_x² + wy h_y² + α_m² h_z²)²`.
    /// Transmission: `k_t α² / (π |n·v|)`.
    norm: f64,
    /// Transmission lobe (§b.9): `e = η_ω/η_v`, the IOR of the far side over that of v's side;
    /// 0 for a reflection lobe.
    eta_t: f64,
    spheroid: Spheroid,
}

/// The normalised inputs of a lobe: (z, n, v, n·v), or None if not eligible (see
/// [`EyeLobe::new`]).
fn lobe_inputs(z: Vec3, n: Vec3, v: Vec3, alpha: f32, k_s: f32) -> Option<(DVec3, DVec3, f64)> {
    if !(z.is_finite() && n.is_finite() && v.is_finite()) {
        return None;
    }
    if !(alpha > 0.0 && alpha <= 1.0 && k_s > 0.0 && k_s.is_finite()) {
        return None;
    }
    let n_len = n.as_dvec3().length();
    let v_len = v.as_dvec3().length();
    if !(n_len > 0.0 && v_len > 0.0) {
        return None;
    }
    let n_d = n.as_dvec3() / n_len;
    let v_d = v.as_dvec3() / v_len;
    let cos_v = n_d.dot(v_d);
    if !(cos_v >= MIN_COS_V) {
        return None;
    }
    Some((n_d, v_d, cos_v))
}

/// Support bound of an anisotropic GGX lobe in direction `w` (docs/algorithm.md §b.8):
/// `sqrt(q(ω)) |ω·w| ≤ W(w)` for every ω, with (all components in the frame (s, t, n), α_u along
/// s, β = sqrt(k_s/(4π α_u α_v n·v)) = the peak of sqrt(q)):
///
/// `W = 2β(|v_s w_s − c_v w_n| α_u² + |v_s w_t + v_t w_s| α_u α_v/2 + |v_t w_t − c_v w_n| α_v²
///        + |v_s w_n + c_v w_s| α_u/2 + |v_t w_n + c_v w_t| α_v/2) + β |2 c_v w_n − v·w|`.
///
/// Valid for any unit `w` and 0 < α_u, α_v ≤ 1; tight (up to ≈ 2) when `w ⊥ r`, where the last
/// term vanishes.
#[allow(clippy::too_many_arguments)]
pub fn slab_bound(
    w: DVec3,
    s: DVec3,
    t: DVec3,
    n: DVec3,
    v: DVec3,
    alpha_u: f64,
    alpha_v: f64,
    k_s: f64,
) -> f64 {
    let cv = v.dot(n);
    let (vs, vt) = (v.dot(s), v.dot(t));
    let (ws, wt, wn) = (w.dot(s), w.dot(t), w.dot(n));
    let beta = (k_s / (4.0 * std::f64::consts::PI * alpha_u * alpha_v * cv)).sqrt();
    let quad = (vs * ws - cv * wn).abs() * alpha_u * alpha_u
        + (vs * wt + vt * ws).abs() * alpha_u * alpha_v * 0.5
        + (vt * wt - cv * wn).abs() * alpha_v * alpha_v;
    let lin = (vs * wn + cv * ws).abs() * alpha_u * 0.5 + (vt * wn + cv * wt).abs() * alpha_v * 0.5;
    2.0 * beta * (quad + lin) + beta * (2.0 * cv * wn - v.dot(w)).abs()
}

impl EyeLobe {
    /// Lobe at eye vertex `z` with shading normal `n`, view direction `v` (unit, toward the
    /// eye-side predecessor), GGX roughness `alpha` (the NDF parameter) and specular scale `k_s`.
    ///
    /// `n` and `v` are renormalised in f64. Returns `None` — meaning "not culling-eligible", i.e.
    /// `e_s = 0` in the MIS count factor — unless `0 < alpha ≤ 1`, `k_s > 0` is finite, all inputs
    /// are finite, and `n·v ≥ MIN_COS_V` (the view direction must be on the side of `n`; flip `n`
    /// beforehand if the caller's convention differs). The α-range restriction is needed by the
    /// spheroid bound (its proof needs `1 − α² ≥ 0`); the roughness cap α_max of the integrator is
    /// the caller's business. Precision is validated down to α = 1e‑4 (and works for smaller α).
    pub fn new(z: Vec3, n: Vec3, v: Vec3, alpha: f32, k_s: f32) -> Option<EyeLobe> {
        let (n_d, v_d, cos_v) = lobe_inputs(z, n, v, alpha, k_s)?;
        let alpha = alpha as f64;
        let ks = k_s as f64;
        let alpha2 = alpha * alpha;
        let norm = ks * alpha2 / (4.0 * std::f64::consts::PI * cos_v);
        let spheroid = Self::make_spheroid(z.as_dvec3(), n_d, v_d, cos_v, alpha, ks);
        Some(Self::isotropic(
            z, n_d, v_d, cos_v, alpha, norm, 0.0, spheroid,
        ))
    }

    /// An isotropic lobe (arbitrary tangent frame) from its parts.
    #[allow(clippy::too_many_arguments)]
    fn isotropic(
        z: Vec3,
        n: DVec3,
        v: DVec3,
        cos_v: f64,
        alpha: f64,
        norm: f64,
        eta_t: f64,
        spheroid: Spheroid,
    ) -> EyeLobe {
        let (s, t) = frame_f64(n);
        EyeLobe {
            z,
            z_d: z.as_dvec3(),
            n,
            v,
            s,
            t,
            alpha,
            alpha_max: alpha,
            alpha_uv: (alpha, alpha),
            alpha2: alpha * alpha,
            wx: 1.0,
            wy: 1.0,
            cos_v,
            norm,
            eta_t,
            spheroid,
        }
    }

    /// Anisotropic lobe (docs/algorithm.md §b.8): as [`EyeLobe::new`], with GGX roughness
    /// `alpha_u` along `tangent` (projected onto the tangent plane of `n`; it is the shading
    /// frame's s axis, the BSDF's α_u direction) and `alpha_v` along `n × s`. Both α must be in
    /// (0, 1]; None also when the tangent is (numerically) parallel to `n` or not finite. With
    /// `alpha_u == alpha_v` this is exactly [`EyeLobe::new`] (same q bit for bit, same bound).
    #[allow(clippy::too_many_arguments)]
    pub fn new_anisotropic(
        z: Vec3,
        n: Vec3,
        tangent: Vec3,
        v: Vec3,
        alpha_u: f32,
        alpha_v: f32,
        k_s: f32,
    ) -> Option<EyeLobe> {
        if alpha_u == alpha_v {
            return Self::new(z, n, v, alpha_u, k_s);
        }
        let (n_d, v_d, cos_v) = lobe_inputs(z, n, v, alpha_u, k_s)?;
        if !(alpha_v > 0.0 && alpha_v <= 1.0 && tangent.is_finite()) {
            return None;
        }
        let tg = tangent.as_dvec3();
        let s_un = tg - tg.dot(n_d) * n_d;
        let s_len = s_un.length();
        if !(s_len > 1e-6 * tg.length()) {
            return None;
        }
        let s = s_un / s_len;
        let t = n_d.cross(s);
        let (au, av) = (alpha_u as f64, alpha_v as f64);
        let (am, a_big) = (au.min(av), au.max(av));
        let ks = k_s as f64;
        let norm = ks * (am * am) * (am * am) / (4.0 * std::f64::consts::PI * au * av * cos_v);
        // D ≤ (α_M/α_m) D_iso(α_M): the isotropic spheroid of α_M with k_s scaled (§b.8).
        let mut sph = Self::make_spheroid(z.as_dvec3(), n_d, v_d, cos_v, a_big, ks * a_big / am);
        // Slabs: w₂ along the image J·ℓ of the rough tangent axis ℓ under the reflection's
        // Jacobian at h = n (dω = 2((v·dh) n + (n·v) dh)), w₁ = r × w₂ across it.
        let l = if au >= av { s } else { t };
        let jl = (v_d.dot(l) * n_d + cos_v * l).normalize();
        let w1 = sph.axis.cross(jl).normalize();
        let bound = |w: DVec3| slab_bound(w, s, t, n_d, v_d, au, av, ks);
        sph.slab_normal = w1;
        sph.slab_half = bound(w1);
        sph.slab2_normal = jl;
        sph.slab2_half = bound(jl);
        Some(EyeLobe {
            z,
            z_d: z.as_dvec3(),
            n: n_d,
            v: v_d,
            s,
            t,
            alpha: am,
            alpha_max: a_big,
            alpha_uv: (au, av),
            alpha2: am * am,
            wx: (am / au) * (am / au),
            wy: (am / av) * (am / av),
            cos_v,
            norm,
            eta_t: 0.0,
            spheroid: sph,
        })
    }

    /// Transmission lobe of a rough dielectric (docs/algorithm.md §b.9): isotropic GGX `alpha`,
    /// `eta` = η_ω/η_v (the IOR of the far side over that of v's side, ≠ 1), transmission scale
    /// `k_t`. `q(ω) = k_t D(h) |v·u| |ω·u| / (|n·v| |u|⁴)` for ω on the far side (n·ω < 0) with
    /// u = v + η ω and h = ±u/|u| (n·h > 0) a valid refraction microfacet (v·h > 0 > ω·h), else
    /// 0: the radiance-mode GGX transmission `f_t |n·ω|` (Walter et al. 2007, eq. 21 with the
    /// half-vector Jacobian of eq. 17) with Fresnel and masking replaced by 1. None when not
    /// eligible: bad inputs as [`EyeLobe::new`], `eta` ≤ 0, non-finite or within 1e-4 of 1, v
    /// beyond the critical angle (no refracted direction at h = n), or the bound's widened α'
    /// above 1.
    pub fn new_transmission(
        z: Vec3,
        n: Vec3,
        v: Vec3,
        alpha: f32,
        eta: f32,
        k_t: f32,
    ) -> Option<EyeLobe> {
        let (n_d, v_d, cos_v) = lobe_inputs(z, n, v, alpha, k_t)?;
        let e = eta as f64;
        if !(e > 0.0 && e.is_finite() && (e - 1.0).abs() > 1e-4) {
            return None;
        }
        let alpha = alpha as f64;
        let sph = transmission_bound(z.as_dvec3(), n_d, v_d, cos_v, alpha, e, k_t as f64)?;
        let norm = k_t as f64 * alpha * alpha / (std::f64::consts::PI * cos_v);
        Some(Self::isotropic(z, n_d, v_d, cos_v, alpha, norm, e, sph))
    }

    /// True for a transmission lobe ([`EyeLobe::new_transmission`]).
    #[inline]
    pub fn is_transmission(&self) -> bool {
        self.eta_t > 0.0
    }

    /// η_ω/η_v of a transmission lobe (0 for reflection).
    #[inline]
    pub fn eta(&self) -> f64 {
        self.eta_t
    }

    /// Transmission `q` (see [`EyeLobe::new_transmission`]).
    #[inline]
    fn q_transmission(&self, w: DVec3) -> f64 {
        if !(w.dot(self.n) < 0.0) {
            return 0.0;
        }
        let u = self.v + self.eta_t * w;
        let hz = u.dot(self.n);
        // Orient h = ±u/|u| toward n; each direction must see its own side of the microfacet.
        let sgn = if hz < 0.0 { -1.0 } else { 1.0 };
        let (vu, wu) = (sgn * self.v.dot(u), sgn * w.dot(u));
        if !(vu > 0.0 && wu < 0.0) {
            return 0.0;
        }
        let hx = u.dot(self.s);
        let hy = u.dot(self.t);
        let den = hx * hx + hy * hy + self.alpha2 * hz * hz;
        // D = α² |u|⁴/(π den²); q = k_t D |v·u||ω·u| / (|n·v| |u|⁴) = norm |v·u||ω·u| / den².
        self.norm * (vu * -wu) / (den * den)
    }

    fn make_spheroid(z: DVec3, n: DVec3, v: DVec3, cos_v: f64, alpha: f64, ks: f64) -> Spheroid {
        let axis = (2.0 * cos_v * n - v).normalize();
        let mut sph = spheroid_along(z, axis, cos_v, alpha, ks);
        // Out-of-plane slab (see the module doc): W = B (cos θ_v / sqrt(1−α²) + α sin θ_v / (1−α²)).
        let nxv = n.cross(v);
        let sin_v = nxv.length();
        let a2 = alpha * alpha;
        let b = sph.b;
        let w = b * (cos_v / (1.0 - a2).sqrt() + alpha * sin_v / (1.0 - a2));
        if sin_v > 1e-9 && w < b {
            sph.slab_normal = nxv / sin_v;
            sph.slab_half = w;
        }
        sph
    }

    /// The bounding spheroid `E₁` of `sqrt(q)` (§b.2).
    #[inline]
    pub fn spheroid(&self) -> &Spheroid {
        &self.spheroid
    }

    /// GGX roughness α (anisotropic lobes: α_m = min(α_u, α_v)).
    #[inline]
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// max(α_u, α_v) (α when isotropic).
    #[inline]
    pub fn alpha_max(&self) -> f64 {
        self.alpha_max
    }

    /// (α_u, α_v) along ([`EyeLobe::tangent`], `n × tangent`).
    #[inline]
    pub fn alpha_uv(&self) -> (f64, f64) {
        self.alpha_uv
    }

    /// True when α_u ≠ α_v.
    #[inline]
    pub fn is_anisotropic(&self) -> bool {
        self.alpha_uv.0 != self.alpha_uv.1
    }

    /// The lobe's tangent frame (s, t): s is the α_u direction (arbitrary when isotropic).
    #[inline]
    pub fn tangent(&self) -> (DVec3, DVec3) {
        (self.s, self.t)
    }

    /// `n·v` (after normalisation).
    #[inline]
    pub fn cos_v(&self) -> f64 {
        self.cos_v
    }

    /// The normalised shading normal.
    #[inline]
    pub fn normal(&self) -> DVec3 {
        self.n
    }

    /// The normalised view direction.
    #[inline]
    pub fn view(&self) -> DVec3 {
        self.v
    }

    /// The mirror direction `r = 2(n·v)n − v`.
    #[inline]
    pub fn mirror(&self) -> DVec3 {
        self.spheroid.axis
    }

    /// `q(ω)` for a unit direction ω (f64; ω need not be exactly unit but should be close).
    #[inline(always)]
    pub fn q(&self, w: DVec3) -> f64 {
        if self.eta_t > 0.0 {
            return self.q_transmission(w);
        }
        if !(w.dot(self.n) > 0.0) {
            return 0.0;
        }
        let (h2, den) = self.half_vector_terms(w);
        // den > 0 here: den = 0 needs h = 0, i.e. ω = −v, which has n·ω = −n·v < 0.
        self.norm * (h2 * h2) / (den * den)
    }

    /// The GGX NDF `D(h)` for the normalised half vector of `v` and unit ω (test helper).
    pub fn ndf(&self, w: DVec3) -> f64 {
        let (h2, den) = self.half_vector_terms(w);
        let (au, av) = self.alpha_uv;
        self.alpha2 * self.alpha2 * h2 * h2 / (std::f64::consts::PI * au * av * den * den)
    }

    /// For the unnormalised half vector h = v + ω in the lobe's frame:
    /// (|h|², wx h_x² + wy h_y² + α_m² h_z²), so that
    /// D(h) = α_m⁴ |h|⁴ / (π α_u α_v (wx h_x² + wy h_y² + α_m² h_z²)²) without normalising h
    /// (isotropic: wx = wy = 1 and D = α² |h|⁴ / (π (h_x² + h_y² + α² h_z²)²)).
    #[inline(always)]
    fn half_vector_terms(&self, w: DVec3) -> (f64, f64) {
        let h = self.v + w;
        let hx = h.dot(self.s);
        let hy = h.dot(self.t);
        let hz = h.dot(self.n);
        let h2 = hx * hx + hy * hy + hz * hz;
        let den = self.wx * (hx * hx) + self.wy * (hy * hy) + self.alpha2 * hz * hz;
        (h2, den)
    }

    /// `C q(ω)/d²` in f64, uncapped (∞ at d = 0 when q > 0); the core of [`accept_prob`].
    #[inline(always)]
    fn ratio(&self, y: Vec3, c: f32) -> f64 {
        let d = y.as_dvec3() - self.z_d;
        let d2 = d.length_squared();
        if d2 == 0.0 {
            return f64::INFINITY;
        }
        let dist = d2.sqrt();
        let w = d / dist;
        let q = self.q(w);
        if q == 0.0 {
            return 0.0;
        }
        c as f64 * q / d2
    }
}

/// `g(c)² ≥ |dω/dh|²` of the refraction map at `c = v·h` (Snell ratio `r` = η_v/η_ω):
/// `(r c − c_t)² + r²(1 − r c/c_t)²(1 − c²)`, `c_t = sqrt(1 − r²(1 − c²))` (docs/algorithm.md
/// §b.9; decreasing in c).
fn refraction_lipschitz2(c: f64, r: f64) -> f64 {
    let ct = (1.0 - r * r * (1.0 - c * c)).max(0.0).sqrt();
    let a = r * c - ct;
    let b = r * (1.0 - r * c / ct);
    a * a + b * b * (1.0 - c * c).max(0.0)
}

/// The bounding region of a transmission lobe (docs/algorithm.md §b.9): the spheroid of the
/// isotropic lobe of α' = Mα/2 with amplitude (M/2) sqrt(K_t/π) about the refracted direction
/// (holding every lobe point whose half vector is within θ₁ of n), united with the ball of the
/// tail beyond θ₁, inside the far half-space. None if v is beyond the critical angle or α' > 1.
fn transmission_bound(
    z: DVec3,
    n: DVec3,
    v: DVec3,
    cos_v: f64,
    alpha: f64,
    eta: f64,
    k_t: f64,
) -> Option<Spheroid> {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let r = 1.0 / eta; // Snell ratio η_v/η_ω
    let theta_v = cos_v.min(1.0).acos();
    // Half vectors h with v·h ≥ cos θ_lim refract (no total internal reflection, v·h > 0).
    let theta_lim = if r > 1.0 { (1.0 / r).asin() } else { FRAC_PI_2 };
    if !(theta_v < theta_lim) {
        return None;
    }
    let theta_1 = (0.5 * (theta_lim - theta_v)).min(FRAC_PI_4);
    let c_lo = (theta_v + theta_1).cos();
    let m = (refraction_lipschitz2(c_lo, r).sqrt() * (1.0 + 1e-9)).max(2.0);
    let alpha_w = m * alpha * 0.5;
    if !(alpha_w <= 1.0) {
        return None;
    }
    // sup of |v·u||ω·u|/|u|⁴ over valid pairs: 1/(1 − η)² (at v·h = 1).
    let k_big = k_t / ((1.0 - eta) * (1.0 - eta) * cos_v);
    let ct0 = (1.0 - r * r * (1.0 - cos_v * cos_v)).max(0.0).sqrt();
    let axis = (-r * v + (r * cos_v - ct0) * n).normalize();
    // Amplitude sqrt(k_s/(4π)) = (M/2) sqrt(K_t/π) with c = 1: k_s = M² K_t.
    let mut sph = spheroid_along(z, axis, 1.0, alpha_w, m * m * k_big);
    let (s1, c1) = theta_1.sin_cos();
    let tail = (k_big / PI).sqrt() * alpha / (alpha * alpha * c1 * c1 + s1 * s1);
    sph.ball = tail * (1.0 + 1e-9);
    sph.halfspace = n;
    Some(sph)
}

/// THE culling (acceptance) probability `P(z, y) = min(C q(ω)/d², 1)` (§b.2), shared by the roulette,
/// the `1/P` estimator weight and every MIS evaluation. A pure, deterministic function of its
/// arguments (f64 internally, one final rounding to f32).
///
/// * `d = 0` (y = z) gives 1; `y` on or below the tangent plane of `n` gives 0 (also at d = 0 only if
///   C ≤ 0).
/// * `c ≤ 0` or NaN gives 0; `c = +∞` gives 1 wherever `q > 0`.
#[inline]
pub fn accept_prob(lobe: &EyeLobe, y: Vec3, c: f32) -> f32 {
    if !(c > 0.0) {
        return 0.0;
    }
    let x = lobe.ratio(y, c);
    if x >= 1.0 {
        1.0
    } else if x > 0.0 {
        x as f32
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_at_normal_incidence_matches_closed_form_ndf() {
        let lobe = EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::Z, 0.5, 1.0).unwrap();
        let a2 = 0.25f64;
        for &th in &[0.0f64, 0.1, 0.4, 0.8, 1.2] {
            let w = DVec3::new(th.sin(), 0.0, th.cos());
            // half vector at normal incidence has θ_h = θ/2.
            let c = (th / 2.0).cos();
            let d = a2 / (std::f64::consts::PI * (c * c * (a2 - 1.0) + 1.0).powi(2));
            let q = d / 4.0;
            assert!(
                (lobe.q(w) - q).abs() <= 1e-12 * q,
                "{th}: {} vs {q}",
                lobe.q(w)
            );
        }
    }

    #[test]
    fn rejects_ineligible_inputs() {
        assert!(EyeLobe::new(Vec3::ZERO, Vec3::Z, -Vec3::Z, 0.1, 1.0).is_none());
        assert!(EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::Z, 0.0, 1.0).is_none());
        assert!(EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::Z, 1.5, 1.0).is_none());
        assert!(EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::Z, 0.1, 0.0).is_none());
        assert!(EyeLobe::new(Vec3::NAN, Vec3::Z, Vec3::Z, 0.1, 1.0).is_none());
        assert!(EyeLobe::new(Vec3::ZERO, Vec3::ZERO, Vec3::Z, 0.1, 1.0).is_none());
        assert!(EyeLobe::new(Vec3::ZERO, Vec3::Z, Vec3::Z, 1e-4, 1.0).is_some());
    }
}
