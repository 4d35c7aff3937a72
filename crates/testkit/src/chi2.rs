//! χ² goodness-of-fit test of a direction sampler against its claimed density, in the design of
//! Mitsuba 3's `ChiSquareTest` (itself after Mitsuba 0.5 and pbrt-v3's tests):
//!
//! 1. A [`Domain`] maps a 2-D grid of cells onto (part of) the sphere of directions: the whole
//!    sphere in (cos θ, φ) or (θ, φ) ([`SphereDomain`]), or a *zoomed* gnomonic (tangent-plane)
//!    grid around an axis ([`TangentDomain`]) so that lobes of angular width 1e-6…1e-2 rad (GGX
//!    with α = 1e-4 at grazing incidence) are resolved.
//! 2. The sampler (uniforms → `Option<direction>`) is run `samples` times; samples are binned.
//!    Samples that fail (None) or fall outside the domain go to one extra "outside" cell, whose
//!    expected count is N·(1 − ∫_domain pdf): so the test is a proper multinomial test that also
//!    catches a pdf whose mass disagrees with the sampler's success rate.
//! 3. The expected count of each cell is N·∫_cell pdf dω, integrated by composite 3-point
//!    Gauss–Legendre quadrature with (`quad_n`/2)² panels per cell in the grid parameters (with
//!    the Jacobian of the parametrisation). Densities that jump inside a row (not on a cell edge)
//!    declare the jump through [`Domain::u_breaks`]; the panels are split there.
//! 4. Cells with expected count < `min_expected` (5) are pooled (in increasing order of expected
//!    count, until the pool reaches 5); samples in a cell of expected count exactly 0 are a hard
//!    failure; fewer than 1 degree of freedom is a failure.
//! 5. p = P(χ²_dof ≥ statistic) from the regularised incomplete gamma ([`crate::special`]). A
//!    group of m tests at family-wise significance α uses the Šidák level 1 − (1 − α)^(1/m)
//!    ([`assert_all_pass`]). Failing tables are written to `$CARGO_TARGET_DIR/testkit/`
//!    (default `target/testkit/`).

use crate::special::{chi2_sf, sidak};
use bslc_math::{DVec3, Pcg32, Vec3};
use std::f64::consts::PI;
use std::fmt::Write as _;

/// A 2-D grid of cells over a region of the sphere of directions.
pub trait Domain {
    /// Grid resolution (cells along the first and second parameter).
    fn resolution(&self) -> (usize, usize);
    /// Parameter bounds `([u0, u1], [v0, v1])`.
    fn bounds(&self) -> ([f64; 2], [f64; 2]);
    /// Direction at parameters (u, v) and the Jacobian dω/(du dv); None outside the region.
    fn params_to_dir(&self, u: f64, v: f64) -> Option<(DVec3, f64)>;
    /// Parameters of a unit direction, or None if it is outside the region.
    fn dir_to_params(&self, w: DVec3) -> Option<(f64, f64)>;
    /// Short description for reports.
    fn describe(&self) -> String;
    /// Values of the first parameter (rows) at which the density may jump inside a row, such as
    /// the θ at which a rough dielectric's half vector becomes horizontal (GGX keeps D > 0 there,
    /// so its transmission density drops to 0 across that circle). The cell quadrature splits
    /// each row there: a Gauss panel straddling a jump has an O(panel width) error that does not
    /// shrink fast enough with `quad_n` for million-sample tests. Default: none.
    fn u_breaks(&self) -> Vec<f64> {
        Vec::new()
    }

    /// Index of the cell holding `w` (row-major: `iu * nv + iv`).
    fn locate(&self, w: DVec3) -> Option<usize> {
        let (u, v) = self.dir_to_params(w)?;
        let (nu, nv) = self.resolution();
        let ([u0, u1], [v0, v1]) = self.bounds();
        if !(u >= u0 && u < u1 && v >= v0 && v < v1) {
            return None;
        }
        let iu = (((u - u0) / (u1 - u0) * nu as f64) as usize).min(nu - 1);
        let iv = (((v - v0) / (v1 - v0) * nv as f64) as usize).min(nv - 1);
        Some(iu * nv + iv)
    }
}

/// Parametrisation of the polar angle for [`SphereDomain`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Polar {
    /// Cells uniform in cos θ ∈ [−1, 1] (equal-area rings).
    CosTheta,
    /// Cells uniform in θ ∈ [0, π] (finer near the poles).
    Theta,
}

/// The whole sphere around +z, with `n_theta × n_phi` cells.
#[derive(Clone, Debug)]
pub struct SphereDomain {
    pub polar: Polar,
    pub n_theta: usize,
    pub n_phi: usize,
    /// cos θ of circles on which the density may jump (see [`Domain::u_breaks`]).
    pub z_breaks: Vec<f64>,
}

impl SphereDomain {
    pub fn new(polar: Polar, n_theta: usize, n_phi: usize) -> SphereDomain {
        SphereDomain {
            polar,
            n_theta,
            n_phi,
            z_breaks: Vec::new(),
        }
    }

    /// The same grid, with the quadrature split on the circles z = cos θ ∈ `zs` (values outside
    /// (−1, 1) are ignored).
    pub fn with_z_breaks(mut self, zs: &[f64]) -> SphereDomain {
        self.z_breaks
            .extend(zs.iter().copied().filter(|z| z.abs() < 1.0));
        self
    }
}

impl Domain for SphereDomain {
    fn resolution(&self) -> (usize, usize) {
        (self.n_theta, self.n_phi)
    }
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        match self.polar {
            // u = −cos θ so that row 0 is the north pole in both parametrisations.
            Polar::CosTheta => ([-1.0, 1.0], [0.0, 2.0 * PI]),
            Polar::Theta => ([0.0, PI], [0.0, 2.0 * PI]),
        }
    }
    fn params_to_dir(&self, u: f64, v: f64) -> Option<(DVec3, f64)> {
        let (cos_t, jac) = match self.polar {
            Polar::CosTheta => (-u, 1.0),
            Polar::Theta => (u.cos(), u.sin()),
        };
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        Some((DVec3::new(sin_t * v.cos(), sin_t * v.sin(), cos_t), jac))
    }
    fn dir_to_params(&self, w: DVec3) -> Option<(f64, f64)> {
        let mut phi = w.y.atan2(w.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let u = match self.polar {
            Polar::CosTheta => -w.z.clamp(-1.0, 1.0),
            Polar::Theta => w.z.clamp(-1.0, 1.0).acos(),
        };
        Some((u, phi))
    }
    fn describe(&self) -> String {
        let mut s = format!("sphere {:?} {}x{}", self.polar, self.n_theta, self.n_phi);
        if !self.z_breaks.is_empty() {
            let _ = write!(s, ", quadrature split at z = {:?}", self.z_breaks);
        }
        s
    }
    fn u_breaks(&self) -> Vec<f64> {
        self.z_breaks
            .iter()
            .map(|&z| match self.polar {
                Polar::CosTheta => -z,
                Polar::Theta => z.acos(),
            })
            .collect()
    }
}

/// Zoomed grid on the tangent plane at `axis` (gnomonic projection): a direction w with
/// w·axis > 0 has parameters (u, v) = (w·t1, w·t2)/(w·axis), and dω = du dv / (1 + u² + v²)^{3/2}.
/// The grid covers [−half_u, half_u] × [−half_v, half_v].
#[derive(Clone, Copy, Debug)]
pub struct TangentDomain {
    pub axis: DVec3,
    pub t1: DVec3,
    pub t2: DVec3,
    pub half_u: f64,
    pub half_v: f64,
    pub nu: usize,
    pub nv: usize,
}

impl TangentDomain {
    /// Grid around `axis` (normalised here); `t1` is the projection of `hint` orthogonal to it
    /// (any perpendicular vector if `hint` is parallel to the axis).
    pub fn new(
        axis: DVec3,
        hint: DVec3,
        half_u: f64,
        half_v: f64,
        nu: usize,
        nv: usize,
    ) -> TangentDomain {
        let axis = axis.normalize();
        let mut t1 = hint - axis * axis.dot(hint);
        if t1.length_squared() < 1e-20 {
            t1 = if axis.x.abs() < 0.9 {
                DVec3::X - axis * axis.x
            } else {
                DVec3::Y - axis * axis.y
            };
        }
        let t1 = t1.normalize();
        let t2 = axis.cross(t1);
        TangentDomain {
            axis,
            t1,
            t2,
            half_u,
            half_v,
            nu,
            nv,
        }
    }
}

impl Domain for TangentDomain {
    fn resolution(&self) -> (usize, usize) {
        (self.nu, self.nv)
    }
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        ([-self.half_u, self.half_u], [-self.half_v, self.half_v])
    }
    fn params_to_dir(&self, u: f64, v: f64) -> Option<(DVec3, f64)> {
        let p = self.axis + self.t1 * u + self.t2 * v;
        let r2 = 1.0 + u * u + v * v;
        Some((p / r2.sqrt(), 1.0 / (r2 * r2.sqrt())))
    }
    fn dir_to_params(&self, w: DVec3) -> Option<(f64, f64)> {
        let d = w.dot(self.axis);
        if d <= 0.0 {
            return None;
        }
        Some((w.dot(self.t1) / d, w.dot(self.t2) / d))
    }
    fn describe(&self) -> String {
        format!(
            "tangent grid {}x{} half-width ({:.3e}, {:.3e}) around {:?}",
            self.nu, self.nv, self.half_u, self.half_v, self.axis
        )
    }
}

/// Settings of one χ² run.
#[derive(Clone, Copy, Debug)]
pub struct Chi2Config {
    pub samples: usize,
    pub seed: u64,
    /// Composite-Simpson sub-intervals per cell and parameter (rounded up to even).
    pub quad_n: usize,
    pub min_expected: f64,
}

impl Default for Chi2Config {
    fn default() -> Self {
        Chi2Config {
            samples: 100_000,
            seed: 1,
            quad_n: 4,
            min_expected: 5.0,
        }
    }
}

/// Outcome of one χ² run (tables kept for dumping).
#[derive(Clone, Debug)]
pub struct Chi2Report {
    pub name: String,
    pub domain: String,
    pub resolution: (usize, usize),
    pub samples: usize,
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    /// Observed and expected counts per grid cell (row-major).
    pub observed: Vec<f64>,
    pub expected: Vec<f64>,
    /// Samples that failed or fell outside the grid, and their expected count.
    pub outside_observed: f64,
    pub outside_expected: f64,
    /// A hard failure (samples in zero-probability cells, invalid pdf values, dof < 1).
    pub error: Option<String>,
}

impl Chi2Report {
    /// Did this test pass at per-test significance `alpha`?
    pub fn passed(&self, alpha: f64) -> bool {
        self.error.is_none() && self.p_value >= alpha
    }

    /// One-line summary.
    pub fn summary(&self) -> String {
        format!(
            "{}: chi2 = {:.2}, dof = {}, p = {:.3e}, outside obs/exp = {}/{:.1}{}",
            self.name,
            self.statistic,
            self.dof,
            self.p_value,
            self.outside_observed,
            self.outside_expected,
            self.error
                .as_ref()
                .map(|e| format!(" ERROR: {e}"))
                .unwrap_or_default()
        )
    }

    /// Writes the observed / expected tables to `<target>/testkit/<name>.txt`; returns the path.
    pub fn dump(&self) -> Option<std::path::PathBuf> {
        let target = std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| "target".to_string());
        let dir = std::path::Path::new(&target).join("testkit");
        std::fs::create_dir_all(&dir).ok()?;
        let file: String = self
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let path = dir.join(format!("{file}.txt"));
        let mut s = String::new();
        let _ = writeln!(s, "# {}", self.summary());
        let _ = writeln!(s, "# domain: {}", self.domain);
        let (nu, nv) = self.resolution;
        for (title, table) in [("observed", &self.observed), ("expected", &self.expected)] {
            let _ = writeln!(s, "## {title} ({nu} rows x {nv} columns)");
            for iu in 0..nu {
                let row: Vec<String> = (0..nv)
                    .map(|iv| format!("{:.1}", table[iu * nv + iv]))
                    .collect();
                let _ = writeln!(s, "{}", row.join(" "));
            }
        }
        std::fs::write(&path, s).ok()?;
        Some(path)
    }
}

/// Composite Simpson weights for `n` (even) intervals: 1 4 2 4 … 4 1, times h/3.
fn simpson_weights(n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| {
            if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            }
        })
        .collect()
}

/// Nodes and weights (weights include the panel widths) of composite 3-point Gauss–Legendre
/// quadrature over [a, b] with `m` equal panels, each panel that contains a break split in two.
fn gauss_panels(a: f64, b: f64, m: usize, breaks: &[f64]) -> Vec<(f64, f64)> {
    let g = (0.6f64).sqrt();
    let nodes = [0.5 * (1.0 - g), 0.5, 0.5 * (1.0 + g)];
    let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
    let h = (b - a) / m as f64;
    let mut edges: Vec<f64> = (0..=m).map(|k| a + k as f64 * h).collect();
    edges.extend(breaks.iter().copied().filter(|&x| x > a && x < b));
    edges.sort_by(f64::total_cmp);
    edges
        .windows(2)
        .filter(|e| e[1] > e[0])
        .flat_map(|e| {
            let (lo, w) = (e[0], e[1] - e[0]);
            nodes
                .iter()
                .zip(weights)
                .map(move |(x, wt)| (lo + x * w, wt * w))
        })
        .collect()
}

/// Probability mass of each grid cell under `pdf` (per unit solid angle), by composite 3-point
/// Gauss–Legendre quadrature (`quad_n`/2 panels per cell and axis, rounded up; panels are split
/// at the domain's [`Domain::u_breaks`]). It never evaluates the pdf on a cell edge, so a density
/// that jumps exactly at a cell boundary (the horizon of a reflection-only BSDF lies on a row
/// boundary of the θ grid) does not leak into the neighbouring cell.
pub fn integrate_cells(
    domain: &dyn Domain,
    pdf: &dyn Fn(DVec3) -> f64,
    quad_n: usize,
) -> Result<Vec<f64>, String> {
    let m = quad_n.max(2).div_ceil(2);
    let (nu, nv) = domain.resolution();
    let ([u0, u1], [v0, v1]) = domain.bounds();
    let (du, dv) = ((u1 - u0) / nu as f64, (v1 - v0) / nv as f64);
    let breaks = domain.u_breaks();
    let mut out = vec![0.0; nu * nv];
    for iu in 0..nu {
        let ua = u0 + iu as f64 * du;
        let us = gauss_panels(ua, ua + du, m, &breaks);
        for iv in 0..nv {
            let va = v0 + iv as f64 * dv;
            let vs = gauss_panels(va, va + dv, m, &[]);
            let mut acc = 0.0;
            for &(u, wa) in &us {
                for &(v, wb) in &vs {
                    if let Some((dir, jac)) = domain.params_to_dir(u, v) {
                        let p = pdf(dir);
                        if !(p >= 0.0 && p.is_finite()) {
                            return Err(format!("pdf({dir:?}) = {p} is negative or not finite"));
                        }
                        acc += wa * wb * p * jac;
                    }
                }
            }
            out[iu * nv + iv] = acc;
        }
    }
    Ok(out)
}

/// Probability mass of each grid cell by Simpson quadrature. It evaluates the pdf on cell edges,
/// so a cell whose support only touches its edge still gets a (tiny) mass: used only to decide
/// whether a cell is possible at all, never for expected counts (a density that jumps at a cell
/// boundary, such as the horizon of a reflection-only BSDF on the θ grid, leaks mass across it).
fn integrate_cells_simpson(
    domain: &dyn Domain,
    pdf: &dyn Fn(DVec3) -> f64,
    quad_n: usize,
) -> Result<Vec<f64>, String> {
    let n = quad_n.max(2).div_ceil(2) * 2;
    let w = simpson_weights(n);
    let (nu, nv) = domain.resolution();
    let ([u0, u1], [v0, v1]) = domain.bounds();
    let (du, dv) = ((u1 - u0) / nu as f64, (v1 - v0) / nv as f64);
    let (hu, hv) = (du / n as f64, dv / n as f64);
    let mut out = vec![0.0; nu * nv];
    for iu in 0..nu {
        for iv in 0..nv {
            let mut acc = 0.0;
            for (a, wa) in w.iter().enumerate() {
                let u = u0 + iu as f64 * du + a as f64 * hu;
                for (b, wb) in w.iter().enumerate() {
                    let v = v0 + iv as f64 * dv + b as f64 * hv;
                    if let Some((dir, jac)) = domain.params_to_dir(u, v) {
                        let p = pdf(dir);
                        if !(p >= 0.0 && p.is_finite()) {
                            return Err(format!("pdf({dir:?}) = {p} is negative or not finite"));
                        }
                        acc += wa * wb * p * jac;
                    }
                }
            }
            out[iu * nv + iv] = acc * hu * hv / 9.0;
        }
    }
    Ok(out)
}

/// Runs one χ² test. `sample` receives three uniforms in [0, 1) (lobe choice + 2-D) and returns a
/// direction (need not be exactly unit length; it is normalised in f64) or None; `pdf` is the
/// claimed solid-angle density of the returned directions.
pub fn run(
    name: &str,
    domain: &dyn Domain,
    cfg: &Chi2Config,
    mut sample: impl FnMut([f32; 3]) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> Chi2Report {
    let (nu, nv) = domain.resolution();
    let mut observed = vec![0.0f64; nu * nv];
    let mut outside = 0.0f64;
    let mut error: Option<String> = None;
    let mut rng = Pcg32::new(cfg.seed, 0x5eed_c412);
    for _ in 0..cfg.samples {
        let u = [rng.next_f32(), rng.next_f32(), rng.next_f32()];
        match sample(u) {
            Some(w) => {
                let w = w.as_dvec3();
                let len = w.length();
                if !(len.is_finite() && len > 0.0) {
                    error.get_or_insert_with(|| format!("invalid sample {w:?} for u = {u:?}"));
                    outside += 1.0;
                    continue;
                }
                match domain.locate(w / len) {
                    Some(c) => observed[c] += 1.0,
                    None => outside += 1.0,
                }
            }
            None => outside += 1.0,
        }
    }
    let pdf64 = |d: DVec3| pdf(d.as_vec3());
    let mass = match integrate_cells(domain, &pdf64, cfg.quad_n) {
        Ok(m) => m,
        Err(e) => {
            return Chi2Report {
                name: name.to_string(),
                domain: domain.describe(),
                resolution: (nu, nv),
                samples: cfg.samples,
                statistic: f64::INFINITY,
                dof: 0,
                p_value: 0.0,
                observed,
                expected: vec![0.0; nu * nv],
                outside_observed: outside,
                outside_expected: 0.0,
                error: Some(e),
            }
        }
    };
    // Cells whose support only touches their edge get no Gauss nodes inside the support; Simpson's
    // edge evaluations tell whether such a cell is possible at all (then its samples are not an
    // error; the cell is left out of the statistic).
    let possible: Vec<bool> = match integrate_cells_simpson(domain, &pdf64, cfg.quad_n) {
        Ok(sm) => sm
            .iter()
            .zip(&mass)
            .map(|(&a, &b)| a > 0.0 || b > 0.0)
            .collect(),
        Err(_) => mass.iter().map(|&b| b > 0.0).collect(),
    };
    let n = cfg.samples as f64;
    let expected: Vec<f64> = mass.iter().map(|m| m * n).collect();
    let total_mass: f64 = mass.iter().sum();
    let outside_expected = (n * (1.0 - total_mass)).max(0.0);

    // Cells in increasing order of expected count, the outside cell included.
    let mut cells: Vec<(f64, f64)> = expected
        .iter()
        .zip(&observed)
        .zip(&possible)
        .filter(|((&e, _), &ok)| e > 0.0 || !ok)
        .map(|((&e, &o), _)| (e, o))
        .chain(std::iter::once((outside_expected, outside)))
        .collect();
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut stat = 0.0;
    let mut dof = 0usize;
    let (mut pool_e, mut pool_o) = (0.0, 0.0);
    for &(e, o) in &cells {
        if e == 0.0 {
            if o > 0.0 && error.is_none() {
                error = Some(format!(
                    "{o} samples fell in a cell of expected count 0 (sampler produces directions the pdf says are impossible)"
                ));
            }
            continue;
        }
        if e < cfg.min_expected || (pool_e > 0.0 && pool_e < cfg.min_expected) {
            pool_e += e;
            pool_o += o;
            continue;
        }
        stat += (o - e) * (o - e) / e;
        dof += 1;
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    }
    // One constraint: the counts sum to N.
    let dof = dof.saturating_sub(1);
    if dof < 1 && error.is_none() {
        error =
            Some("fewer than 1 degree of freedom: the grid does not resolve the density".into());
    }
    let p_value = if dof >= 1 {
        chi2_sf(stat, dof as f64)
    } else {
        0.0
    };
    Chi2Report {
        name: name.to_string(),
        domain: domain.describe(),
        resolution: (nu, nv),
        samples: cfg.samples,
        statistic: stat,
        dof,
        p_value,
        observed,
        expected,
        outside_observed: outside,
        outside_expected,
        error,
    }
}

/// Asserts that every report of a group passes at family-wise significance `alpha` with the
/// Šidák correction over the group's size; dumps the tables of failing tests and panics with a
/// summary listing them.
pub fn assert_all_pass(reports: &[Chi2Report], alpha: f64) {
    let level = sidak(alpha, reports.len());
    let mut failures = Vec::new();
    for r in reports {
        if !r.passed(level) {
            let path = r.dump();
            failures.push(format!("{} (tables: {:?})", r.summary(), path));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} chi2 tests failed at per-test level {level:.3e}:\n{}",
        failures.len(),
        reports.len(),
        failures.join("\n")
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use bslc_math::warp::{cosine_hemisphere_pdf, square_to_cosine_hemisphere};

    #[test]
    fn cosine_sampler_passes_and_wrong_pdf_fails() {
        let dom = SphereDomain::new(Polar::CosTheta, 10, 20);
        let cfg = Chi2Config::default();
        let ok = run(
            "cosine-ok",
            &dom,
            &cfg,
            |u| Some(square_to_cosine_hemisphere(u[1], u[2])),
            |w| cosine_hemisphere_pdf(w) as f64,
        );
        assert!(ok.passed(0.01), "{}", ok.summary());
        // Uniform hemisphere density claimed for cosine samples: must be rejected.
        let bad = run(
            "cosine-bad",
            &dom,
            &cfg,
            |u| Some(square_to_cosine_hemisphere(u[1], u[2])),
            |w| if w.z > 0.0 { 0.5 / PI } else { 0.0 },
        );
        assert!(bad.p_value < 1e-6, "{}", bad.summary());
    }

    #[test]
    fn zoomed_domain_resolves_a_tiny_cone() {
        // Uniform cone of half-angle 1e-5 rad around a tilted axis: tiny, but resolved by the
        // tangent grid; a pdf 10 % too large is caught through the outside cell.
        let axis = DVec3::new(0.3, -0.2, 0.9).normalize();
        let frame = bslc_math::Frame::from_normal(axis.as_vec3());
        let cos_max = (1e-5f64).cos();
        let sample = |u: [f32; 3]| {
            // sample in f64 for the tiny cone, then rotate
            let cos_t = 1.0 - u[1] as f64 * (1.0 - cos_max);
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            let phi = 2.0 * PI * u[2] as f64;
            let l = DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t);
            let w = frame.s.as_dvec3() * l.x + frame.t.as_dvec3() * l.y + frame.n.as_dvec3() * l.z;
            Some(w.as_vec3())
        };
        let dom = TangentDomain::new(axis, DVec3::X, 1.2e-5, 1.2e-5, 16, 16);
        let cfg = Chi2Config {
            quad_n: 16,
            ..Default::default()
        };
        let a = axis;
        let pdf = move |w: Vec3, scale: f64| {
            let c = w.as_dvec3().normalize().dot(a);
            if c >= cos_max {
                scale / (2.0 * PI * (1.0 - cos_max))
            } else {
                0.0
            }
        };
        let ok = run("cone-ok", &dom, &cfg, sample, |w| pdf(w, 1.0));
        // The cone boundary cuts cells, so quadrature is only approximately exact: a larger
        // tolerance than 1 % is not needed because Simpson with 16 sub-intervals is accurate.
        assert!(ok.passed(1e-3), "{}", ok.summary());
        let bad = run("cone-bad", &dom, &cfg, sample, |w| pdf(w, 0.9));
        assert!(bad.p_value < 1e-6, "{}", bad.summary());
    }

    #[test]
    fn density_jump_inside_a_row_needs_a_break() {
        // Uniform density on the cap θ < 37°, whose rim lies inside the third row (36°–54°) of a
        // 10-row θ grid. Without the break the quadrature smears the jump over a panel and the
        // test rejects a correct sampler; with it the cell masses are exact (to quadrature
        // precision on smooth integrands) and the test passes.
        let z0 = 37f64.to_radians().cos();
        let sample = |u: [f32; 3]| {
            let z = 1.0 - u[1] as f64 * (1.0 - z0);
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * PI * u[2] as f64;
            Some(DVec3::new(r * phi.cos(), r * phi.sin(), z).as_vec3())
        };
        let pdf = |w: Vec3| {
            if (w.as_dvec3().normalize().z) > z0 {
                1.0 / (2.0 * PI * (1.0 - z0))
            } else {
                0.0
            }
        };
        let plain = SphereDomain::new(Polar::Theta, 10, 8);
        let split = plain.clone().with_z_breaks(&[z0]);
        let pdf64 = |d: DVec3| pdf(d.as_vec3());
        let mass =
            |dom: &SphereDomain| integrate_cells(dom, &pdf64, 4).unwrap().iter().sum::<f64>();
        let (m_plain, m_split) = (mass(&plain), mass(&split));
        assert!((m_split - 1.0).abs() < 1e-9, "split mass {m_split}");
        assert!((m_plain - 1.0).abs() > 1e-3, "plain mass {m_plain}");
        let cfg = Chi2Config {
            samples: 200_000,
            quad_n: 4,
            ..Default::default()
        };
        let ok = run("cap-split", &split, &cfg, sample, pdf);
        assert!(ok.passed(0.01), "{}", ok.summary());
        let bad = run("cap-plain", &plain, &cfg, sample, pdf);
        assert!(bad.p_value < 1e-6, "{}", bad.summary());
    }

    #[test]
    fn samples_in_zero_cells_are_an_error() {
        let dom = SphereDomain::new(Polar::Theta, 8, 16);
        let r = run(
            "zero-cell",
            &dom,
            &Chi2Config::default(),
            |u| Some(bslc_math::warp::square_to_uniform_sphere(u[1], u[2])),
            |w| if w.z > 0.0 { 0.5 / PI } else { 0.0 },
        );
        assert!(r.error.is_some() && !r.passed(0.0));
    }
}
