//! Random numbers: a PCG32 generator (O'Neill 2014, "PCG: A Family of Simple Fast Space-Efficient
//! Statistically Good Algorithms for Random Number Generation", XSH-RR output) and a 64-bit hash for
//! deriving independent streams from keys such as (seed, pixel, sample index).
//!
//! Determinism rule of the renderer: every random stream is a pure function of such a key, never of
//! thread scheduling, so images are bit-identical on any thread count.

/// Mixes a 64-bit value (the finaliser of SplitMix64 / MurmurHash3 style, Stafford's "Mix13").
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hashes a list of 64-bit words into one well-mixed 64-bit value (order-sensitive).
#[inline]
pub fn hash_u64(words: &[u64]) -> u64 {
    let mut h = 0x9e37_79b9_7f4a_7c15u64;
    for &w in words {
        h = mix64(h ^ w.wrapping_add(0x9e37_79b9_7f4a_7c15));
    }
    h
}

/// Converts 32 random bits into a float uniformly in [0, 1) (24 bits of mantissa; never returns 1).
#[inline]
pub fn u32_to_unit_f32(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Converts 64 random bits into a double uniformly in [0, 1) (53 bits).
#[inline]
pub fn u64_to_unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
}

/// PCG32 (64-bit state, 32-bit output, selectable stream).
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

const PCG_MULT: u64 = 6_364_136_223_846_793_005;

impl Pcg32 {
    /// Generator for `seed` on stream `stream` (different streams are independent sequences).
    pub fn new(seed: u64, stream: u64) -> Pcg32 {
        let mut rng = Pcg32 {
            state: 0,
            inc: (stream << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    /// Generator whose seed and stream are derived from a hashed key.
    pub fn from_key(key: &[u64]) -> Pcg32 {
        let h = hash_u64(key);
        Pcg32::new(h, mix64(h ^ 0x5851_f42d_4c95_7f2d))
    }

    /// Next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform float in [0, 1).
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        u32_to_unit_f32(self.next_u32())
    }

    /// Uniform double in [0, 1).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        let hi = self.next_u32() as u64;
        let lo = self.next_u32() as u64;
        u64_to_unit_f64((hi << 32) | lo)
    }

    /// Uniform integer in [0, n) for n > 0 (Lemire's nearly-divisionless method, unbiased).
    #[inline]
    pub fn next_below(&mut self, n: u32) -> u32 {
        debug_assert!(n > 0);
        let mut m = self.next_u32() as u64 * n as u64;
        if (m as u32) < n {
            let t = n.wrapping_neg() % n;
            while (m as u32) < t {
                m = self.next_u32() as u64 * n as u64;
            }
        }
        (m >> 32) as u32
    }

    /// Two uniform floats.
    #[inline]
    pub fn next_2d(&mut self) -> [f32; 2] {
        [self.next_f32(), self.next_f32()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_floats_are_in_range_and_have_uniform_mean() {
        let mut rng = Pcg32::new(42, 54);
        let n = 1_000_000;
        let mut sum = 0.0f64;
        let mut sum2 = 0.0f64;
        for _ in 0..n {
            let x = rng.next_f32();
            assert!((0.0..1.0).contains(&x));
            sum += x as f64;
            sum2 += (x as f64) * (x as f64);
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // mean of U[0,1) has sd sqrt(1/12/n) = 2.9e-4; allow 5 sd.
        assert!((mean - 0.5).abs() < 5.0 * (1.0f64 / 12.0 / n as f64).sqrt());
        assert!((var - 1.0 / 12.0).abs() < 1e-3);
        assert_eq!(u32_to_unit_f32(u32::MAX), 1.0 - 1.0 / 16_777_216.0);
    }

    #[test]
    fn streams_and_keys_differ_and_repeat() {
        let a: Vec<u32> = (0..8)
            .map({
                let mut r = Pcg32::new(1, 1);
                move |_| r.next_u32()
            })
            .collect();
        let b: Vec<u32> = (0..8)
            .map({
                let mut r = Pcg32::new(1, 2);
                move |_| r.next_u32()
            })
            .collect();
        let c: Vec<u32> = (0..8)
            .map({
                let mut r = Pcg32::new(1, 1);
                move |_| r.next_u32()
            })
            .collect();
        assert_ne!(a, b);
        assert_eq!(a, c);
        assert_ne!(hash_u64(&[1, 2]), hash_u64(&[2, 1]));
        assert_ne!(hash_u64(&[0]), hash_u64(&[0, 0]));
    }

    #[test]
    fn next_below_is_uniform() {
        let mut rng = Pcg32::new(3, 9);
        let mut counts = [0u32; 7];
        let n = 700_000;
        for _ in 0..n {
            counts[rng.next_below(7) as usize] += 1;
        }
        // each count ~ Binomial(n, 1/7): sd = sqrt(n p (1-p)) ≈ 293; allow 5 sd.
        for c in counts {
            assert!((c as f64 - 100_000.0).abs() < 5.0 * 293.0, "{counts:?}");
        }
    }
}
