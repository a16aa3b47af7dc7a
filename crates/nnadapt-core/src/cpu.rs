//! Run-time checks of the CPU's instruction sets, so that one build serves
//! every x86-64 machine and uses AVX2/FMA where they exist.

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not checked yet, 1: no, 2: yes. Read on hot paths: one load, no call.
static AVX2_FMA: AtomicU8 = AtomicU8::new(0);

/// Whether this CPU has AVX2 and FMA (checked once, then cached).
#[inline(always)]
pub fn has_avx2_fma() -> bool {
    match AVX2_FMA.load(Ordering::Relaxed) {
        0 => detect(),
        v => v == 2,
    }
}

#[cold]
fn detect() -> bool {
    #[cfg(target_arch = "x86_64")]
    let yes = std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    let yes = false;
    AVX2_FMA.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
    yes
}
