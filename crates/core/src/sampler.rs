//! Per-sample random streams.
//!
//! Every camera sample draws from a stream that is a pure function of (seed, pixel index, pass
//! index); light paths of cache-based integrators draw from (seed, pass, light-path index, tag).
//! This makes images bit-identical on any thread count. The `independent` sampler is a PCG32
//! stream keyed by those values (Mitsuba's `independent` has the same statistics).

use bslc_math::{Pcg32, Vec2};

/// Domain tags that keep the camera-sample and light-path streams of the same indices apart.
pub mod tag {
    pub const CAMERA: u64 = 0x43414d;
    pub const LIGHT_PATH: u64 = 0x4c4947;
    pub const CONNECT: u64 = 0x434f4e;
}

/// A stream of uniform numbers in [0, 1).
#[derive(Clone, Debug)]
pub struct Sampler {
    rng: Pcg32,
}

impl Sampler {
    /// The stream for a camera sample.
    #[inline]
    pub fn for_pixel(seed: u64, pixel: u64, pass: u64) -> Sampler {
        Sampler {
            rng: Pcg32::from_key(&[seed, tag::CAMERA, pixel, pass]),
        }
    }

    /// A stream for an arbitrary key (light paths, connections).
    #[inline]
    pub fn for_key(key: &[u64]) -> Sampler {
        Sampler {
            rng: Pcg32::from_key(key),
        }
    }

    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        self.rng.next_f32()
    }

    #[inline]
    pub fn next_2d(&mut self) -> Vec2 {
        let a = self.rng.next_f32();
        let b = self.rng.next_f32();
        Vec2::new(a, b)
    }

    /// Uniform integer in [0, n), n > 0.
    #[inline]
    pub fn next_index(&mut self, n: u32) -> u32 {
        self.rng.next_below(n)
    }
}
