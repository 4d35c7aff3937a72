//! Backward stochastic light culling (Tokuyoshi & Harada, SIGGRAPH 2018 Talks, "Bidirectional Path
//! Tracing Using Backward Stochastic Light Culling"): hierarchical Russian roulette over cached
//! light vertices, accelerated by a BVH over their positions. Spec: `docs/algorithm.md` §b.2, b.4–b.7,
//! §d, §e.
//!
//! At a glossy eye vertex z (an [`EyeLobe`]) every cached light vertex y is accepted with the
//! probability [`accept_prob`] `P(z, y) = min(C q(ω)/‖y − z‖², 1)` — independently per eye
//! vertex, with marginally uniform ξ_y — and the integrator weights an accepted connection by
//! `1/P` (and its MIS count factor by `N_L · P`). [`CullBvh::cull`] finds exactly the accepted set
//! without touching most vertices: a node whose minimum random number is `m` can only hold accepted
//! vertices inside the spheroid `E(sqrt(C/m))`, which is tested conservatively against its box.
//!
//! Conventions: positions and directions are f32 `glam` vectors in world space; directions at z
//! point away from the surface (`v` toward the eye-side predecessor). Geometry of the lobe, `P`
//! and the node test are evaluated in f64 internally (see [`lobe`]); `P` and the random numbers
//! are f32. Every random number is a pure function of `(key, node id)` (see [`traverse`]).
//!
//! Building: [`CullBvh::build`] runs the shared binned-SAH builder of `bslc-accel` over the
//! points (zero-extent boxes, [`cull_build_config`]) and converts its tree
//! ([`topology_from_binary`]); [`CullBvh::from_topology`] accepts any other binary topology.
//! The node test combines conservative tests (all must pass): Arvo's test in the stretched space
//! of the spheroid (§b.6), slabs — for an isotropic lobe one out-of-plane slab that bounds the
//! lobe ≈ cos θ_v tighter than the spheroid at oblique incidence, for an anisotropic lobe two
//! slabs across and along its wide axis (§b.8; both proved in [`lobe`]) — and the world AABB of
//! the spheroid. Measured costs and their growth with the cache size: `examples/cullbench.rs`.

// `!(x > 0.0)`-style tests are deliberate throughout: they treat NaN like the failing side.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bvh;
pub mod lobe;
pub mod minofn;
pub mod traverse;

pub use bvh::{
    cull_build_config, topology_from_binary, CullBuildError, CullBvh, CullVertex, TopoNode,
    BUILD_MAX_LEAF, DEFAULT_COLLAPSE_MAX,
};
pub use lobe::{accept_prob, EyeLobe, Spheroid};
pub use minofn::{min_iid_cdf, min_iid_f32, min_iid_f64, min_stratified};
pub use traverse::{cull_key, CullStats, NodeTest, RandomVariant, NODE_TEST_MARGIN};
