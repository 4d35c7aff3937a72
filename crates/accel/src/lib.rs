//! bslc-accel: ray/primitive intersection and bounding volume hierarchies.
//!
//! - [`geom`]: `Ray`, `Aabb`, `Hit`.
//! - [`prim`]: watertight triangle test (Woop et al. 2013), robust sphere test (Ray Tracing Gems
//!   ch. 7), ray-origin offset (Ray Tracing Gems ch. 6).
//! - [`build`]: generic parallel binned-SAH binary BVH builder (also for points).
//! - [`bvh`]: the 8-wide geometry BVH over triangles and spheres with SIMD traversal (AVX when
//!   detected at run time, SSE2 / portable otherwise).

// `!(x > 0.0)` is used on purpose throughout: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod build;
pub mod bvh;
pub mod geom;
pub mod prim;
mod simd;

pub use build::{build_binary, BinaryBvh, BinaryNode, BuildConfig};
pub use bvh::GeometryBvh;
pub use geom::{Aabb, Hit, Ray};
pub use prim::{intersect_sphere, intersect_triangle, offset_ray_origin, Sphere, TriRay};
/// The cache hint both BVH traversals (geometry here, light vertices in `bslc-cull`) use.
pub use simd::prefetch;
