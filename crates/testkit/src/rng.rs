//! A tiny deterministic generator for tests that need arbitrary bytes rather than well-distributed
//! samples (the fuzz-style corruption of encoded files in bslc-imageio's and bslc-meshio's tests):
//! Marsaglia's xorshift64 (shifts 13, 7, 17). The statistical tests draw from bslc-math's
//! samplers instead.

/// xorshift64 state; the seed must be non-zero (zero is a fixed point).
pub struct XorShift(pub u64);

impl XorShift {
    /// The next 64 pseudo-random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}
