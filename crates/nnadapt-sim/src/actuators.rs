//! `[actuators]` of the sampled loop beyond the torque limit: what the
//! motors make of the controller's command (docs/scenarios.md,
//! docs/robustness.md). Per control period k, per joint i:
//!
//! - delay d: x[k] = u[k − d], 0 for k < d;
//! - bandwidth f_b: y[k] = b·y[k−1] + (1 − b)·x[k], y[−1] = 0 (the motor at
//!   rest before the run), b = exp(−2π f_b T); y = x without a bandwidth;
//! - torque noise: y[k] + n, n ~ N(0, σ²);
//!
//! then clipped at the torque limit ([`crate::experiment::SimSettings::saturate`]),
//! so the plant never sees more than the limit. The result is held over the
//! period (zero-order hold).
//!
//! As for [`crate::sensors`], the model is built once and the state made per
//! run, and the same state type serves the native loop, the replay and an
//! external engine's loop.

use rand_pcg::Pcg64Mcg;

use crate::sensors::{normal, stream};

/// The actuators of a run, validated (from `[actuators]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorModel {
    /// In control periods.
    pub delay: usize,
    /// Per joint: b = exp(−2π f_b T) (0: no lag).
    pub lag: Vec<f64>,
    /// Per joint: σ of the torque noise \[N·m\] (0: none).
    pub noise: Vec<f64>,
    /// The noise's seed (the scenario's `seed`).
    pub seed: u64,
}

/// The actuators' state during one run. Made once (allocates); [`Actuators::apply`] does not.
pub struct Actuators {
    model: ActuatorModel,
    rng: Pcg64Mcg,
    /// Periods commanded so far.
    k: usize,
    /// The last d + 1 commands, row k mod (d + 1).
    ring: Vec<f64>,
    /// The lag's output y[k − 1].
    y: Vec<f64>,
}

impl Actuators {
    pub fn new(model: &ActuatorModel, nq: usize) -> Self {
        Self { rng: stream(model.seed, 2), k: 0, ring: vec![0.0; (model.delay + 1) * nq], y: vec![0.0; nq], model: model.clone() }
    }

    /// Replaces the command `u` of the next period by the torque the motors give (before the torque limit).
    #[inline]
    pub fn apply(&mut self, u: &mut [f64]) {
        let nq = u.len();
        let m = &self.model;
        let d = m.delay;
        if d > 0 {
            let row = (self.k % (d + 1)) * nq;
            self.ring[row..row + nq].copy_from_slice(u);
            if self.k < d {
                u.fill(0.0);
            } else {
                let old = ((self.k - d) % (d + 1)) * nq;
                u.copy_from_slice(&self.ring[old..old + nq]);
            }
        }
        for i in 0..nq {
            let b = m.lag[i];
            if b > 0.0 {
                self.y[i] = b * self.y[i] + (1.0 - b) * u[i];
                u[i] = self.y[i];
            }
            if m.noise[i] > 0.0 {
                u[i] += m.noise[i] * normal(&mut self.rng);
            }
        }
        self.k += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(m: &ActuatorModel, u: &[f64]) -> Vec<f64> {
        let mut a = Actuators::new(m, 1);
        u.iter().map(|&x| {
            let mut v = [x];
            a.apply(&mut v);
            v[0]
        }).collect()
    }

    #[test]
    fn delay_shifts_the_command_by_d_periods_with_zeros_before() {
        let u = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        for d in 0..5 {
            let m = ActuatorModel { delay: d, lag: vec![0.0], noise: vec![0.0], seed: 0 };
            let got = run(&m, &u);
            let want: Vec<f64> = (0..u.len()).map(|k| if k < d { 0.0 } else { u[k - d] }).collect();
            assert_eq!(got, want, "d = {d}");
        }
    }

    #[test]
    fn bandwidth_is_a_first_order_lag_from_rest() {
        // b = 0.5 on a step of 8: y = 4, 6, 7, 7.5; with d = 1 the lag sees 0, 8, 8, 8: y = 0, 4, 6, 7.
        let m = ActuatorModel { delay: 0, lag: vec![0.5], noise: vec![0.0], seed: 0 };
        assert_eq!(run(&m, &[8.0; 4]), vec![4.0, 6.0, 7.0, 7.5]);
        let m = ActuatorModel { delay: 1, ..m };
        assert_eq!(run(&m, &[8.0; 4]), vec![0.0, 4.0, 6.0, 7.0]);
    }

    #[test]
    fn noise_is_reproducible_per_seed_and_apart_from_the_sensors_stream() {
        let m = ActuatorModel { delay: 0, lag: vec![0.0], noise: vec![2.0], seed: 3 };
        let a = run(&m, &[1.0; 100]);
        assert_eq!(a, run(&m, &[1.0; 100]));
        assert_ne!(a, run(&ActuatorModel { seed: 4, ..m.clone() }, &[1.0; 100]));
        // Not the position noise's draws (stream 1) scaled: another stream.
        let mut s = stream(3, 1);
        let first = 1.0 + 2.0 * normal(&mut s);
        assert_ne!(a[0], first);
    }
}
