//! Shared math for bslc: re-exported `glam` vector types, RGB colour, shading frames, random number
//! generation and the warping functions used for sampling.
//!
//! Conventions (the contract every other crate follows):
//! - Geometry and colour are `f32`; film sums and statistics are `f64`.
//! - Colour is linear RGB with Rec.709/sRGB primaries, stored as [`Rgb`] (= `glam::Vec3`).
//! - Directions are unit vectors pointing *away* from the surface. In local shading frames the normal
//!   is +z (`Frame::to_local(n) == (0, 0, 1)`).
//! - Random numbers are explicit arguments: every sampling routine takes uniform numbers in [0, 1)
//!   instead of an RNG, so tests can drive it and warps can be inverted.

pub mod frame;
pub mod rng;
pub mod special;
pub mod warp;

pub use frame::Frame;
pub use glam::{DMat4, DVec3, Mat3, Mat4, Vec2, Vec3, Vec3A, Vec4};
pub use rng::{hash_u64, Pcg32};

/// Linear RGB radiance / reflectance triple (Rec.709 primaries).
pub type Rgb = Vec3;

/// π as f32.
pub const PI: f32 = std::f32::consts::PI;
/// 1/π as f32.
pub const INV_PI: f32 = std::f32::consts::FRAC_1_PI;

/// Largest channel of an RGB value.
#[inline]
pub fn max_component(c: Rgb) -> f32 {
    c.x.max(c.y).max(c.z)
}

/// Luminance (Rec.709 weights) of a linear RGB value.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z
}

/// `sqrt(max(x, 0))`: guards square roots of quantities that are non-negative in exact arithmetic.
#[inline]
pub fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}
