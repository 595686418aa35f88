//! CPU hints shared by the hot loops of the acceleration structures (BVH traversal,
//! the spatial hash's pair pass). Hints change speed, never results.

/// Hint the CPU to start loading the cache line at `p` (never faults).
#[inline(always)]
pub(crate) fn prefetch(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetch is a hint; it does not dereference `p` and cannot fault, and SSE
    // is part of the x86-64 baseline.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
