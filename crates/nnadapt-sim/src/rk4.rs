//! The classic fourth-order Runge–Kutta step: the one integrator of the
//! simulator, for the continuous loop (plant and adaptive state together) and
//! for the plant substeps of the sampled loop.

/// Stage buffers for an n-dimensional state, made once.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    pub fn new(n: usize) -> Self {
        Self { k: std::array::from_fn(|_| vec![0.0; n]), tmp: vec![0.0; n] }
    }

    /// The first stage's slope, for a caller that evaluates f(t, x) itself
    /// before [`Self::step`] (then `k1_ready = true`).
    pub fn k1_mut(&mut self) -> &mut [f64] {
        &mut self.k[0]
    }

    /// x ← x + h/6 (k1 + 2k2 + 2k3 + k4) for x' = f(t, x). Allocates nothing. Fused
    /// multiply-adds where a product meets a sum (one rounding; one instruction in the
    /// loop's AVX2/FMA copies, libm's `fma` with the same bits in its baseline copy).
    #[inline(always)]
    pub fn step<E, F>(&mut self, x: &mut [f64], t: f64, h: f64, k1_ready: bool, mut f: F) -> Result<(), E>
    where
        F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
    {
        let (k, tmp) = (&mut self.k, &mut self.tmp);
        if !k1_ready {
            f(t, x, &mut k[0])?;
        }
        // Zipped slices, not indices: no bounds checks, so the loops vectorise.
        for (stage, c) in [0.5, 0.5, 1.0].into_iter().enumerate() {
            let (done, rest) = k.split_at_mut(stage + 1);
            let ch = c * h;
            for ((y, xj), kj) in tmp.iter_mut().zip(x.iter()).zip(done[stage].iter()) {
                *y = kj.mul_add(ch, *xj);
            }
            f(t + c * h, tmp, &mut rest[0])?;
        }
        let [k0, k1, k2, k3] = &*k;
        let h6 = h / 6.0;
        for ((((xj, a), b), c), d) in x.iter_mut().zip(k0).zip(k1).zip(k2).zip(k3) {
            *xj = (2.0f64.mul_add(*c, 2.0f64.mul_add(*b, *a)) + d).mul_add(h6, *xj);
        }
        Ok(())
    }
}
