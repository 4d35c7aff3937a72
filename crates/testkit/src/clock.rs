//! The calling thread's CPU clock, for benchmark examples (cullbench, cullreal).

/// CPU time of this thread in ns (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, ns resolution; 0 if
/// unavailable). `/proc/thread-self/schedstat`, used before, only advances at scheduler ticks
/// (≈ 4 ms), which quantised the per-query figures to ±2 µs at 2000 queries. The machine is
/// shared, so wall-clock times overstate the cost; we report both.
pub fn thread_cpu_ns() -> u64 {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            sec: i64,
            nsec: i64,
        }
        extern "C" {
            fn clock_gettime(clk: i32, tp: *mut Timespec) -> i32;
        }
        const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
        let mut t = Timespec { sec: 0, nsec: 0 };
        // SAFETY: `clock_gettime` only writes the `timespec` we pass (same layout as the C struct
        // on 64-bit Linux); libc is always linked by std on Linux.
        let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) };
        if rc == 0 {
            return (t.sec as u64) * 1_000_000_000 + t.nsec as u64;
        }
    }
    0
}
