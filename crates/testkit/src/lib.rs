//! Statistical test harness for bslc (dev-dependency only): χ² goodness of fit of sampling routines
//! against their densities, Kolmogorov–Smirnov tests, per-pixel Z-tests against reference images,
//! the special functions they need, a small deterministic byte generator for fuzz-style tests,
//! and the thread CPU clock of the benchmark examples ([`thread_cpu_ns`]).

pub mod chi2;
pub mod clock;
pub mod ks;
pub mod rng;
pub mod special;
pub mod ztest;

pub use clock::thread_cpu_ns;
