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

/// The list once, as [`AVX512`] and as the literals `is_x86_feature_detected!` takes.
macro_rules! avx512_features {
    ($($f:tt),*) => {
        /// What the 8-lane loop is compiled for (nnadapt-sim's `closed_loop::run_pack8_avx512`, whose
        /// `target_feature` list must stay this one; `scripts/setup.sh` has it in Linux's
        /// spelling): AVX-512 with Ice Lake's extensions beside F, VL and DQ, as multiversion's
        /// AVX-512 target has them (older AVX-512 CPUs slow their clock under 512-bit code).
        pub const AVX512: &[&str] = &[$($f),*];

        /// The features of [`AVX512`] this CPU lacks (all of them off x86-64).
        pub fn missing_avx512() -> Vec<&'static str> {
            #[cfg(target_arch = "x86_64")]
            {
                [$(($f, std::arch::is_x86_feature_detected!($f))),*].into_iter().filter(|(_, has)| !has).map(|(f, _)| f).collect()
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                AVX512.to_vec()
            }
        }
    };
}
avx512_features!("avx512f", "avx512vl", "avx512dq", "avx512bw", "avx512cd", "avx512ifma", "avx512vbmi", "avx512vbmi2", "avx512vnni", "avx512vpopcntdq", "avx512bitalg", "gfni", "vaes", "vpclmulqdq", "avx2", "fma");
