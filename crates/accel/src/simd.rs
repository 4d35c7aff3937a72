//! Minimal 4-wide `f32` vector used by the BVH kernels.
//!
//! On x86_64 it wraps `__m128`: SSE/SSE2 are part of the x86_64 baseline, so the intrinsics are
//! always available; the only `unsafe` is the call of these register-only intrinsics (no pointer
//! loads or stores anywhere). Elsewhere a plain `[f32; 4]` with identical lane semantics is used
//! (`min(a, b) = if a < b { a } else { b }`, like `minps`).

#[cfg(target_arch = "x86_64")]
mod imp {
    use std::arch::x86_64::*;

    /// Four `f32` lanes.
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct F4(pub __m128);
    /// Four lane masks (all-ones / all-zeros).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct M4(__m128);

    impl F4 {
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_set1_ps(x)) }
        }
        #[inline(always)]
        pub fn new(a: [f32; 4]) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_set_ps(a[3], a[2], a[1], a[0])) }
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            let v = self.0;
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe {
                [
                    _mm_cvtss_f32(v),
                    _mm_cvtss_f32(_mm_shuffle_ps::<0b01_01_01_01>(v, v)),
                    _mm_cvtss_f32(_mm_shuffle_ps::<0b10_10_10_10>(v, v)),
                    _mm_cvtss_f32(_mm_shuffle_ps::<0b11_11_11_11>(v, v)),
                ]
            }
        }
        #[inline(always)]
        pub fn add(self, o: F4) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_add_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn sub(self, o: F4) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_sub_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn mul(self, o: F4) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_mul_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn div(self, o: F4) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_div_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn min(self, o: F4) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_min_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn max(self, o: F4) -> F4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { F4(_mm_max_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn lt(self, o: F4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_cmplt_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn le(self, o: F4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_cmple_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn gt(self, o: F4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_cmpgt_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn ge(self, o: F4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_cmpge_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn eq(self, o: F4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_cmpeq_ps(self.0, o.0)) }
        }
    }

    impl M4 {
        #[inline(always)]
        pub fn and(self, o: M4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_and_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn or(self, o: M4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_or_ps(self.0, o.0)) }
        }
        /// `!self & o`.
        #[inline(always)]
        pub fn andnot(self, o: M4) -> M4 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { M4(_mm_andnot_ps(self.0, o.0)) }
        }
        #[inline(always)]
        pub fn bits(self) -> u32 {
            // SAFETY: SSE/SSE2 are part of the x86_64 baseline (statically enabled).
            unsafe { _mm_movemask_ps(self.0) as u32 }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    /// Four `f32` lanes.
    #[derive(Clone, Copy, Debug)]
    #[repr(C, align(16))]
    pub struct F4(pub [f32; 4]);
    /// Four lane masks.
    #[derive(Clone, Copy, Debug)]
    pub struct M4([bool; 4]);

    /// Lane-wise `f` of two vectors (lane i of the result is `f(a[i], b[i])`).
    #[inline(always)]
    fn lanes<T>(a: F4, b: F4, f: impl Fn(f32, f32) -> T) -> [T; 4] {
        std::array::from_fn(|i| f(a.0[i], b.0[i]))
    }
    #[inline(always)]
    fn map(a: F4, b: F4, f: impl Fn(f32, f32) -> f32) -> F4 {
        F4(lanes(a, b, f))
    }
    #[inline(always)]
    fn cmp(a: F4, b: F4, f: impl Fn(f32, f32) -> bool) -> M4 {
        M4(lanes(a, b, f))
    }

    impl F4 {
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4([x; 4])
        }
        #[inline(always)]
        pub fn new(a: [f32; 4]) -> F4 {
            F4(a)
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            self.0
        }
        #[inline(always)]
        pub fn add(self, o: F4) -> F4 {
            map(self, o, |a, b| a + b)
        }
        #[inline(always)]
        pub fn sub(self, o: F4) -> F4 {
            map(self, o, |a, b| a - b)
        }
        #[inline(always)]
        pub fn mul(self, o: F4) -> F4 {
            map(self, o, |a, b| a * b)
        }
        #[inline(always)]
        pub fn div(self, o: F4) -> F4 {
            map(self, o, |a, b| a / b)
        }
        #[inline(always)]
        pub fn min(self, o: F4) -> F4 {
            map(self, o, |a, b| if a < b { a } else { b })
        }
        #[inline(always)]
        pub fn max(self, o: F4) -> F4 {
            map(self, o, |a, b| if a > b { a } else { b })
        }
        #[inline(always)]
        pub fn lt(self, o: F4) -> M4 {
            cmp(self, o, |a, b| a < b)
        }
        #[inline(always)]
        pub fn le(self, o: F4) -> M4 {
            cmp(self, o, |a, b| a <= b)
        }
        #[inline(always)]
        pub fn gt(self, o: F4) -> M4 {
            cmp(self, o, |a, b| a > b)
        }
        #[inline(always)]
        pub fn ge(self, o: F4) -> M4 {
            cmp(self, o, |a, b| a >= b)
        }
        #[inline(always)]
        pub fn eq(self, o: F4) -> M4 {
            cmp(self, o, |a, b| a == b)
        }
    }

    impl M4 {
        #[inline(always)]
        pub fn and(self, o: M4) -> M4 {
            M4([
                self.0[0] & o.0[0],
                self.0[1] & o.0[1],
                self.0[2] & o.0[2],
                self.0[3] & o.0[3],
            ])
        }
        #[inline(always)]
        pub fn or(self, o: M4) -> M4 {
            M4([
                self.0[0] | o.0[0],
                self.0[1] | o.0[1],
                self.0[2] | o.0[2],
                self.0[3] | o.0[3],
            ])
        }
        #[inline(always)]
        pub fn andnot(self, o: M4) -> M4 {
            M4([
                !self.0[0] & o.0[0],
                !self.0[1] & o.0[1],
                !self.0[2] & o.0[2],
                !self.0[3] & o.0[3],
            ])
        }
        #[inline(always)]
        pub fn bits(self) -> u32 {
            (self.0[0] as u32)
                | (self.0[1] as u32) << 1
                | (self.0[2] as u32) << 2
                | (self.0[3] as u32) << 3
        }
    }
}

#[allow(unused_imports)]
pub use imp::{F4, M4};

/// Hints the CPU to fetch the cache lines of `bytes` bytes starting at `r` (no-op off x86_64).
#[inline(always)]
pub fn prefetch<T>(r: &T, bytes: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = r as *const T as *const i8;
        let mut off = 0;
        while off < bytes {
            // SAFETY: prefetching never faults or changes memory; the address stays within (or
            // one line past) the referenced object; SSE is part of the x86_64 baseline.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
            off += 64;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (r, bytes);
}
