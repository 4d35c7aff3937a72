//! Multiple importance sampling weights of bidirectional path tracing as pure functions over small
//! per-vertex pdf records (no scene, no RNG, no film), so they can be property-tested on synthetic
//! paths.
//!
//! Conventions (docs/algorithm.md §a, §c): a full path is x_0 … x_k (x_0 on a light, x_k the camera, k
//! edges). Technique s connects the light subpath x_0..x_{s−1} with the eye subpath x_s..x_k
//! (s = 0: the eye subpath hits the emitter; s = 1: next-event estimation; s = k: light tracing;
//! t = k+1−s eye vertices; t = 0 is never used). Each vertex record holds
//! * `fwd` = p→_i, the area-measure density of x_i sampled from the light side,
//! * `rev` = p←_i, the area-measure density of x_i sampled from the eye side,
//! * `delta`: the vertex cannot be a connection endpoint (delta-only BSDF).
//!
//! The product pdf of technique s is p_s = Π_{i<s} p→_i · Π_{i≥s} p←_i, its effective density
//! c_s·p_s with a per-technique **count factor** c_s (docs/algorithm.md §c "Count factors": hit 1, NEE 1,
//! regular connection n_VC, light tracing N_L, plus the extra culling count n_s^cull). Callers fold
//! two more things into the counts: (1) the NEE technique samples x_0 with a different area density
//! than emission sampling; passing c_1 · p_NEE(x_0)/p_emit(x_0) with `fwd[0]` = p_emit is exact;
//! (2) techniques the integrator does not run get count 0.
//!
//! A technique is valid iff its endpoints are not delta: s = 0 needs a hittable emitter
//! (`light_delta` false), 1 ≤ s ≤ k needs `!delta[s−1] && !delta[s]` (the pinhole camera x_k is
//! never delta for connections). Invalid techniques get weight 0 and are left out of every sum.
//!
//! Two forms compute w_s = (c_s p_s)^β / Σ_j (c_j p_j)^β (β = 1 balance, β = 2 power):
//! * [`weight_explicit`]: the O(k) sum of ratio products (f64), the reference;
//! * the recursive form (SmallVCM-style partial sums generalised to per-technique counts, §c):
//!   light vertices carry Q_m with Q_0 = 0, Q_{m+1} = c_m + r_{m−1}·Q_m ([`light_partial_next`]);
//!   eye vertices carry W_s = c_{s+2} + u_{s+2}·W_{s+1}, W_{k−1} = 0 ([`eye_partial_next`]), with
//!   r_i = p←_i/p→_i, u_i = p→_i/p←_i and every count/ratio already raised to β
//!   ([`Heuristic::apply`]). At a connection, the two newest terms on each side are evaluated on the
//!   spot: light sum = r_{s−1}(c_{s−1} + r_{s−2}Q_{s−1}) ([`light_sum`]), eye sum =
//!   u_s(c_{s+1} + u_{s+1}W_s) ([`eye_sum`]), w_s = c_s/(light + c_s + eye) ([`weight_from_sums`]).
//!   [`weight_recursive`] runs exactly that recursion over a synthetic path (what LVC-BPT does while
//!   rendering) so that the tests can compare it against the explicit form.
//!
//! Vertex merging (`vcm`, `bslcvcm`; Georgiev et al. 2012, docs/vcm.md) needs no second MIS: merging
//! at the interior non-delta vertex x_j has path pdf π r²·p→_j·p_j and count N_L, i.e. relative to
//! connection technique j the count η·p→_j with η_VCM = π r² N_L. It is one more count at index j
//! of every sum above ([`Tech::Merge`], [`VcmPath::weight_explicit`], [`VcmPath::weight_recursive`]); the
//! two techniques at the same index share the denominator through [`weight_among`]. This is
//! SmallVCM's dVCM/dVC/dVM recursion folded into the one partial per vertex.

/// MIS heuristic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Heuristic {
    /// Balance heuristic (β = 1), the default.
    #[default]
    Balance,
    /// Power heuristic with β = 2.
    Power,
}

impl Heuristic {
    /// x^β.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Heuristic::Balance => x,
            Heuristic::Power => x * x,
        }
    }

    #[inline]
    fn apply64(self, x: f64) -> f64 {
        match self {
            Heuristic::Balance => x,
            Heuristic::Power => x * x,
        }
    }
}

/// Per-vertex MIS record of a full path (area-measure densities).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MisVertex {
    /// p→_i: density of x_i sampled from the light side.
    pub fwd: f32,
    /// p←_i: density of x_i sampled from the eye side.
    pub rev: f32,
    /// No connection can end at this vertex (delta-only BSDF).
    pub delta: bool,
}

/// Whether technique `s` can generate the path (its connection endpoints are not delta).
#[inline]
pub fn technique_valid(v: &[MisVertex], s: usize, light_delta: bool) -> bool {
    if s == 0 {
        !light_delta && !v[0].delta
    } else {
        !v[s - 1].delta && !v[s].delta
    }
}

/// Ratio a/b, 0 when b is 0 (a zero density on the reference side cannot occur for a sampled
/// path; the guard only keeps NaNs out).
#[inline]
pub fn ratio(a: f32, b: f32) -> f32 {
    if b > 0.0 {
        a / b
    } else {
        0.0
    }
}

#[inline]
fn ratio64(a: f32, b: f32) -> f64 {
    if b > 0.0 {
        a as f64 / b as f64
    } else {
        0.0
    }
}

/// A technique of a full path in the sums with merging (`vcm`, docs/vcm.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tech {
    /// Technique s of the module docs (hit, NEE, connection, light tracing).
    Connect(usize),
    /// Vertex merging at x_j (1 ≤ j ≤ k−1, x_j non-delta): the light walk reaches x_j, the eye
    /// walk lands within r of it. Its path pdf is π r² · p→_j · p_j, its count N_L, so relative
    /// to connection technique j it enters with the count η·p→_j (η = π r² N_L).
    Merge(usize),
}

/// Whether merging at x_j can generate the path: an interior non-delta vertex.
#[inline]
pub fn merge_valid(v: &[MisVertex], j: usize) -> bool {
    j >= 1 && j + 1 < v.len() && !v[j].delta
}

/// Explicit O(k) weight of technique `s` for the path `v` = x_0..x_k, with count factors
/// `counts[j]` (j = 0..=k; extras and the NEE ratio already folded in, see the module docs).
pub fn weight_explicit(
    v: &[MisVertex],
    counts: &[f32],
    s: usize,
    light_delta: bool,
    h: Heuristic,
) -> f32 {
    let p = VcmPath {
        v,
        counts,
        eta: 0.0,
        light_delta,
    };
    weight_explicit_vcm(&p, Tech::Connect(s), h)
}

/// A synthetic path for the weights with merging: the records, the connection counts (as for
/// [`weight_explicit`]) and η_VCM = π r² N_L (0: no merging).
#[derive(Clone, Copy, Debug)]
pub struct VcmPath<'a> {
    pub v: &'a [MisVertex],
    pub counts: &'a [f32],
    pub eta: f32,
    pub light_delta: bool,
}

impl Tech {
    /// The path index s whose product pdf p_s the technique's sums are relative to.
    #[inline]
    pub fn index(self) -> usize {
        match self {
            Tech::Connect(s) | Tech::Merge(s) => s,
        }
    }
}

impl VcmPath<'_> {
    /// [`weight_explicit`] over the connection techniques and merging at every interior
    /// non-delta vertex: w = n_u p_u / Σ_v n_v p_v.
    pub fn weight_explicit(&self, tech: Tech, h: Heuristic) -> f32 {
        weight_explicit_vcm(self, tech, h)
    }

    /// [`weight_recursive`] with merging: every stored count c_j becomes c_j + (η·p→_j)^β, and
    /// the technique's own count at s shares its index with the other technique there
    /// ([`weight_among`]), as `vcm` evaluates it.
    pub fn weight_recursive(&self, tech: Tech, h: Heuristic) -> f32 {
        weight_recursive_vcm(self, tech, h)
    }
}

fn weight_explicit_vcm(p: &VcmPath, tech: Tech, h: Heuristic) -> f32 {
    let VcmPath {
        v,
        counts,
        eta,
        light_delta,
    } = *p;
    let k = v.len() - 1;
    let s = tech.index();
    debug_assert!(counts.len() == k + 1 && s <= k);
    let c = |j: usize| -> f64 {
        if technique_valid(v, j, light_delta) {
            h.apply64(counts[j] as f64)
        } else {
            0.0
        }
    };
    let m = |j: usize| -> f64 {
        if eta > 0.0 && merge_valid(v, j) {
            h.apply64(eta as f64 * v[j].fwd as f64)
        } else {
            0.0
        }
    };
    let own = match tech {
        Tech::Connect(_) => c(s),
        Tech::Merge(_) => m(s),
    };
    if !(own > 0.0) {
        return 0.0;
    }
    let mut sum = c(s) + m(s);
    // Techniques with fewer light vertices: p_j/p_s = Π_{i=j}^{s−1} p←_i/p→_i.
    let mut prod = 1.0f64;
    for j in (0..s).rev() {
        prod *= h.apply64(ratio64(v[j].rev, v[j].fwd));
        sum += (c(j) + m(j)) * prod;
    }
    // More light vertices: p_j/p_s = Π_{i=s}^{j−1} p→_i/p←_i.
    let mut prod = 1.0f64;
    for j in s + 1..=k {
        prod *= h.apply64(ratio64(v[j - 1].fwd, v[j - 1].rev));
        sum += (c(j) + m(j)) * prod;
    }
    (own / sum) as f32
}

/// Q_{m+1} = c_m + r_{m−1}·Q_m (all arguments already raised to β; r_{−1}·Q_0 = 0).
#[inline]
pub fn light_partial_next(q_m: f32, c_m: f32, r_prev: f32) -> f32 {
    c_m + r_prev * q_m
}

/// W_s = c_{s+2} + u_{s+2}·W_{s+1} (already raised to β).
#[inline]
pub fn eye_partial_next(w_next: f32, c: f32, u: f32) -> f32 {
    c + u * w_next
}

/// Σ_{j<s} (c_j p_j)/p_s at a connection with light endpoint x_m (m = s−1):
/// r_m·(c_m + r_{m−1}·Q_m).
#[inline]
pub fn light_sum(q_m: f32, c_m: f32, r_m: f32, r_prev: f32) -> f32 {
    r_m * (c_m + r_prev * q_m)
}

/// Σ_{j>s} (c_j p_j)/p_s at a connection with eye endpoint x_s: u_s·(c_{s+1} + u_{s+1}·W_s).
#[inline]
pub fn eye_sum(w_s: f32, c_next: f32, u_s: f32, u_next: f32) -> f32 {
    u_s * (c_next + u_next * w_s)
}

/// w_s = c_s / (light + c_s + eye) (c_s already raised to β; 0 if c_s = 0).
#[inline]
pub fn weight_from_sums(c_s: f32, light: f32, eye: f32) -> f32 {
    weight_among(c_s, 0.0, light, eye)
}

/// Weight of one of several techniques that share path index s (the same product pdf p_s): the
/// connection (or NEE) and merging at x_s (`vcm`, docs/vcm.md). `c_s` is its count, `rival` the
/// sum of the others' counts at s (all raised to β): w = c_s / (light + c_s + rival + eye). With
/// `rival` = 0 this is bit for bit [`weight_from_sums`].
#[inline]
pub fn weight_among(c_s: f32, rival: f32, light: f32, eye: f32) -> f32 {
    if c_s > 0.0 {
        c_s / (light + c_s + rival + eye)
    } else {
        0.0
    }
}

/// The recursive form over a whole synthetic path, organised as the renderer does it: Q stored at
/// light vertices from light-side data only, W stored at eye vertices from eye-side data only, and
/// the connection-dependent newest terms evaluated at the connection.
pub fn weight_recursive(
    v: &[MisVertex],
    counts: &[f32],
    s: usize,
    light_delta: bool,
    h: Heuristic,
) -> f32 {
    let p = VcmPath {
        v,
        counts,
        eta: 0.0,
        light_delta,
    };
    weight_recursive_vcm(&p, Tech::Connect(s), h)
}

fn weight_recursive_vcm(p: &VcmPath, tech: Tech, h: Heuristic) -> f32 {
    let VcmPath {
        v,
        counts,
        eta,
        light_delta,
    } = *p;
    let k = v.len() - 1;
    let s = tech.index();
    let conn = |j: usize| -> f32 {
        if j <= k && technique_valid(v, j, light_delta) {
            h.apply(counts[j])
        } else {
            0.0
        }
    };
    let merge = |j: usize| -> f32 {
        if eta > 0.0 && j <= k && merge_valid(v, j) {
            h.apply(eta * v[j].fwd)
        } else {
            0.0
        }
    };
    let c = |j: usize| conn(j) + merge(j);
    let r = |i: usize| h.apply(ratio(v[i].rev, v[i].fwd));
    let u = |i: usize| h.apply(ratio(v[i].fwd, v[i].rev));
    // Light side: Q_m for m = 0..s−1 (Q_0 = 0).
    let mut q = 0.0f32;
    for m in 0..s.saturating_sub(1) {
        let r_prev = if m == 0 { 0.0 } else { r(m - 1) };
        q = light_partial_next(q, c(m), r_prev);
    }
    let light = if s == 0 {
        0.0
    } else {
        let m = s - 1;
        let r_prev = if m == 0 { 0.0 } else { r(m - 1) };
        light_sum(q, c(m), r(m), r_prev)
    };
    // Eye side: W_{k−1} = 0, W_i = c_{i+2} + u_{i+2}·W_{i+1}, down to W_s.
    let eye = if s == k {
        0.0
    } else {
        let mut w = 0.0f32;
        let mut i = k - 1;
        while i > s {
            i -= 1;
            w = eye_partial_next(w, c(i + 2), u(i + 2));
        }
        let u_next = if s < k { u(s + 1) } else { 0.0 };
        eye_sum(w, c(s + 1), u(s), u_next)
    };
    match tech {
        Tech::Connect(_) => weight_among(conn(s), merge(s), light, eye),
        Tech::Merge(_) => weight_among(merge(s), conn(s), light, eye),
    }
}
