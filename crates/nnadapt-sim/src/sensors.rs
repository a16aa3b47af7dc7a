//! `[sensors]`: what the sampled loop's controller measures instead of the
//! plant's exact q and q̇ (docs/scenarios.md, docs/robustness.md). Per sample
//! k, per joint i:
//!
//! - position: q_m = Δ·round((q + n)/Δ), n ~ N(0, σ²) (no quantisation where
//!   Δ = 0, no noise where σ = 0);
//! - velocity: `exact` q̇; `difference` v[k] = (q_m[k] − q_m[k−1]) / T with
//!   q_m[−1] = q_m[0]; `filtered` y[k] = a·y[k−1] + (1 − a)·v[k], y[0] = v[0],
//!   a = exp(−2π f_c T);
//! - delay d: the controller at sample k sees the measurement of sample
//!   max(k − d, 0).
//!
//! The model ([`SensorModel`]) is built once with the experiment; the state
//! ([`Sensors`]) is made per run and shared by the native sampled loop, the
//! replay of an external engine's run and that engine's own loop, so the
//! three see the same measurements bit for bit.

use rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

/// How the controller's q̇ is obtained.
#[derive(Debug, Clone, PartialEq)]
pub enum Velocity {
    /// The plant's q̇.
    Exact,
    /// (q_m[k] − q_m[k−1]) / T.
    Difference,
    /// The difference through y[k] = a_i·y[k−1] + (1 − a_i)·x[k]: a_i per joint.
    Filtered(Vec<f64>),
}

/// The sensors of a run, validated (from `[sensors]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorModel {
    /// Per joint: the quantum Δ \[rad\] (0: none).
    pub quantum: Vec<f64>,
    /// Per joint: σ of the position noise \[rad\] (0: none).
    pub noise: Vec<f64>,
    pub velocity: Velocity,
    /// In control periods.
    pub delay: usize,
    /// The control period T \[s\].
    pub period: f64,
    /// The noise's seed (the scenario's `seed`).
    pub seed: u64,
}

/// The noise streams of one run: one per use, so that adding torque noise leaves the position noise as it was.
pub(crate) fn stream(seed: u64, which: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed ^ which.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// A draw of N(0, 1).
#[inline(always)]
pub(crate) fn normal(rng: &mut Pcg64Mcg) -> f64 {
    StandardNormal.sample(rng)
}

/// The sensors' state during one run. Made once (allocates); [`Sensors::measure`] does not.
pub struct Sensors {
    model: SensorModel,
    rng: Pcg64Mcg,
    /// Samples measured so far.
    k: usize,
    /// q_m of the previous sample.
    prev: Vec<f64>,
    /// The velocity filter's output y[k − 1].
    filt: Vec<f64>,
    /// The last d + 1 measurements [q_m, v], one row of 2·nq each, row k mod (d + 1).
    ring: Vec<f64>,
    /// The measurement the controller sees now: [q, q̇].
    seen: Vec<f64>,
}

impl Sensors {
    pub fn new(model: &SensorModel, nq: usize) -> Self {
        Self {
            rng: stream(model.seed, 1),
            k: 0,
            prev: vec![0.0; nq],
            filt: vec![0.0; nq],
            ring: vec![0.0; (model.delay + 1) * 2 * nq],
            seen: vec![0.0; 2 * nq],
            model: model.clone(),
        }
    }

    /// Measures the plant's (q, q̇) at the next sample; returns what the controller sees then.
    #[inline]
    pub fn measure(&mut self, q: &[f64], qd: &[f64]) -> (&[f64], &[f64]) {
        let nq = q.len();
        let m = &self.model;
        let d = m.delay;
        let row = (self.k % (d + 1)) * 2 * nq;
        let (qm, v) = self.ring[row..row + 2 * nq].split_at_mut(nq);
        for i in 0..nq {
            let mut x = q[i];
            if m.noise[i] > 0.0 {
                x += m.noise[i] * normal(&mut self.rng);
            }
            let delta = m.quantum[i];
            qm[i] = if delta > 0.0 { delta * (x / delta).round() } else { x };
        }
        match &m.velocity {
            Velocity::Exact => v.copy_from_slice(qd),
            Velocity::Difference | Velocity::Filtered(_) => {
                for i in 0..nq {
                    // q_m[−1] = q_m[0]: the first difference is 0.
                    v[i] = if self.k == 0 { 0.0 } else { (qm[i] - self.prev[i]) / m.period };
                }
                if let Velocity::Filtered(a) = &m.velocity {
                    for i in 0..nq {
                        // y[0] = x[0].
                        v[i] = if self.k == 0 { v[i] } else { a[i] * self.filt[i] + (1.0 - a[i]) * v[i] };
                        self.filt[i] = v[i];
                    }
                }
            }
        }
        self.prev.copy_from_slice(qm);
        let old = (self.k.saturating_sub(d) % (d + 1)) * 2 * nq;
        self.seen.copy_from_slice(&self.ring[old..old + 2 * nq]);
        self.k += 1;
        self.seen.split_at(nq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(velocity: Velocity, delay: usize) -> SensorModel {
        SensorModel { quantum: vec![0.0], noise: vec![0.0], velocity, delay, period: 0.5, seed: 0 }
    }

    fn run(m: &SensorModel, q: &[f64], qd: &[f64]) -> Vec<(f64, f64)> {
        let mut s = Sensors::new(m, 1);
        q.iter().zip(qd).map(|(&q, &qd)| {
            let (a, b) = s.measure(&[q], &[qd]);
            (a[0], b[0])
        }).collect()
    }

    #[test]
    fn quantisation_rounds_to_the_nearest_count() {
        // Δ = 2π / 2^3 = π/4: 0.5 → 1·Δ, 1.0 → 1·Δ, 1.2 → 2·Δ (1.2/Δ = 1.528), −0.3 → 0, −0.5 → −1·Δ.
        let mut m = model(Velocity::Exact, 0);
        let delta = std::f64::consts::TAU / 8.0;
        m.quantum = vec![delta];
        let out = run(&m, &[0.5, 1.0, 1.2, -0.3, -0.5], &[0.0; 5]);
        let want = [delta, delta, 2.0 * delta, 0.0, -delta];
        for (o, w) in out.iter().zip(want) {
            assert_eq!(o.0, w);
        }
    }

    #[test]
    fn difference_and_filter_follow_their_recurrences() {
        // q = 0, 1, 3, 6 at T = 0.5: differences 0 (first), 2, 4, 6.
        let q = [0.0, 1.0, 3.0, 6.0];
        let diff: Vec<f64> = run(&model(Velocity::Difference, 0), &q, &[9.0; 4]).iter().map(|x| x.1).collect();
        assert_eq!(diff, vec![0.0, 2.0, 4.0, 6.0]);
        // a = 0.25: y = 0, 0.25·0 + 0.75·2 = 1.5, 0.25·1.5 + 0.75·4 = 3.375, 0.25·3.375 + 0.75·6 = 5.34375.
        let filt: Vec<f64> = run(&model(Velocity::Filtered(vec![0.25]), 0), &q, &[9.0; 4]).iter().map(|x| x.1).collect();
        assert_eq!(filt, vec![0.0, 1.5, 3.375, 5.34375]);
        let exact: Vec<f64> = run(&model(Velocity::Exact, 0), &q, &[1.0, 2.0, 3.0, 4.0]).iter().map(|x| x.1).collect();
        assert_eq!(exact, vec![1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn delay_shows_the_measurement_d_samples_old() {
        // d = 2: samples 0, 1, 2, 3, 4 see the measurements of 0, 0, 0, 1, 2.
        let out = run(&model(Velocity::Exact, 2), &[10.0, 11.0, 12.0, 13.0, 14.0], &[20.0, 21.0, 22.0, 23.0, 24.0]);
        assert_eq!(out, vec![(10.0, 20.0), (10.0, 20.0), (10.0, 20.0), (11.0, 21.0), (12.0, 22.0)]);
        // The velocity is differenced before it is delayed: d = 1 sees the differences one sample late.
        let out = run(&model(Velocity::Difference, 1), &[0.0, 1.0, 3.0], &[0.0; 3]);
        assert_eq!(out, vec![(0.0, 0.0), (0.0, 0.0), (1.0, 2.0)]);
    }

    #[test]
    fn noise_is_gaussian_reproducible_and_seeded() {
        let mut m = model(Velocity::Exact, 0);
        m.noise = vec![0.01];
        let draws = |seed| {
            let mut m = m.clone();
            m.seed = seed;
            run(&m, &[0.0; 4000], &[0.0; 4000]).iter().map(|x| x.0).collect::<Vec<f64>>()
        };
        let a = draws(7);
        assert_eq!(a, draws(7));
        assert_ne!(a, draws(8));
        // σ within 5 % and the mean within 4 standard errors (σ/√n = 1.6e-4) of a N(0, 0.01²) sample of 4000.
        let n = a.len() as f64;
        let mean = a.iter().sum::<f64>() / n;
        let sd = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!(mean.abs() < 4.0 * 0.01 / n.sqrt(), "mean {mean}");
        assert!((sd / 0.01 - 1.0).abs() < 0.05, "sd {sd}");
    }

    #[test]
    fn an_ideal_model_passes_q_and_qd_unchanged() {
        let q = [0.1, -0.0, 1e-300, -2.5];
        let qd = [3.0, -0.0, 0.0, 7.0];
        let out = run(&model(Velocity::Exact, 0), &q, &qd);
        for (k, o) in out.iter().enumerate() {
            assert_eq!((o.0.to_bits(), o.1.to_bits()), (q[k].to_bits(), qd[k].to_bits()));
        }
    }
}
