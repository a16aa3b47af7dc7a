//! The unit tests' random numbers: xorshift64, reproducible from a seed.

/// Uniform numbers in [−1, 1) from `seed` (xorshift64; `seed` must not be 0).
pub fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}
