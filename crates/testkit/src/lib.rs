//! Statistical test harness for bslc (dev-dependency only): χ² goodness of fit of sampling routines
//! against their densities, Kolmogorov–Smirnov tests, per-pixel Z-tests against reference images,
//! and the special functions they need.

pub mod chi2;
pub mod ks;
pub mod special;
pub mod ztest;
