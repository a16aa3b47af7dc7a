//! Run-time checks of the CPU's instruction sets, so that one build serves
//! every x86-64 machine and uses AVX2/FMA where they exist.

/// Whether this CPU has AVX2 and FMA (the result is cached by std).
#[inline]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
