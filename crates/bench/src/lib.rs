//! bslc-bench: benchmark programs (see `src/bin/raybench.rs`) and their scene helpers.
//!
//! [`scene`] loads triangle meshes for benchmarks: a generated displaced sphere in a closed box, or
//! the OBJ/PLY shapes of a Mitsuba-style scene XML (with their `to_world` matrices) and its
//! perspective camera. It is benchmark-only code: errors are reported as strings.

pub mod scene;
