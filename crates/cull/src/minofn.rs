//! Minimum-of-N random numbers from a single uniform number (§b.4 of `docs/algorithm.md`; Tokuyoshi &
//! Harada 2018 talk, "Distribution of the Minimum Random Number").
//!
//! * 1D-stratified: N values one per stratum of width 1/N ⇒ the minimum is in the lowest stratum,
//!   `m = ξ/N` ([`min_stratified`]).
//! * Non-stratified: the minimum of N iid U[0,1) has density `N(1−x)^{N−1}` (Beta(1, N)); inverse
//!   CDF `m = 1 − (1−ξ)^{1/N}`. In f32 evaluated naively ([`min_iid_f32`]) it loses all precision
//!   for large N (the talk's "noticeable precision error": `1 − ξ` rounds and the power is ≈ 1, so
//!   small minima collapse onto a grid of 6e‑8 and onto 0); we keep that form on purpose to
//!   reproduce the artefact. [`min_iid_f64`] evaluates `−expm1(log1p(−ξ)/N)`, which is accurate to a
//!   few ulps for every ξ and N (no underflow to 0 unless ξ = 0).

/// Stratified minimum `ξ/N` (f32). `n ≥ 1`.
#[inline]
pub fn min_stratified(xi: f32, n: u32) -> f32 {
    xi / n as f32
}

/// Non-stratified minimum `1 − (1−ξ)^{1/N}` evaluated naively in f32 (reproduces the single
/// precision artefact of the talk; do not use for large N unless that is the point).
#[inline]
pub fn min_iid_f32(xi: f32, n: u32) -> f32 {
    1.0 - (1.0 - xi).powf(1.0 / n as f32)
}

/// Non-stratified minimum `1 − (1−ξ)^{1/N} = −expm1(log1p(−ξ)/N)` in f64 (precise).
#[inline]
pub fn min_iid_f64(xi: f64, n: f64) -> f64 {
    -(((-xi).ln_1p()) / n).exp_m1()
}

/// CDF of the minimum of N iid U[0,1): `F(x) = 1 − (1−x)^N = −expm1(N log1p(−x))` (Beta(1, N)).
#[inline]
pub fn min_iid_cdf(x: f64, n: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        -(n * (-x).ln_1p()).exp_m1()
    }
}
