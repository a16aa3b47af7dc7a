//! The reference checked against the torque limits, before a run starts.
//!
//! Tracking q_r exactly takes τ_r(t) = M(q_r) q̈_r + C(q_r, q̇_r) q̇_r + g(q_r),
//! the inverse dynamics of the reference on the arm's model. Where |τ_r,i|
//! exceeds joint i's torque limit, no controller can track the reference: the
//! run would saturate and miss, whatever its gains. The check samples τ_r
//! every 10 ms (at most 20,000 samples) and refuses the first joint and time
//! where the limit is passed, with the torque needed; `actuators.check_reference
//! = false` runs such a reference anyway (a study of saturation, say, or a
//! controller that does not follow the reference). The need is that of the
//! nominal rigid arm: friction, disturbances and payload events change it
//! (up or down), and are not in it.

use nnadapt_core::plant::RigidModel;

use crate::error::ConfigError;
use crate::experiment::Experiment;

/// The reference's sample spacing for the check \[s\], and the most samples.
const SPACING: f64 = 0.01;
const MAX_SAMPLES: usize = 20_000;

/// The first joint (0-based), time and torque where τ_r passes the limit, if any.
pub fn first_excess(exp: &Experiment, model: &RigidModel) -> Option<(usize, f64, f64)> {
    let lim = &exp.sim.torque_limit;
    if !lim.iter().any(|l| l.is_finite()) {
        return None;
    }
    let n = model.nq();
    let mut d = model.make_data();
    let (mut q, mut qd, mut qdd, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let samples = ((exp.sim.horizon / SPACING).ceil() as usize).clamp(1, MAX_SAMPLES);
    for k in 0..=samples {
        let t = exp.sim.horizon * k as f64 / samples as f64;
        exp.reference.eval(t, &mut q, &mut qd, &mut qdd);
        model.inverse_dynamics(&mut d, &q, &qd, &qdd, &mut tau);
        if let Some(i) = (0..n).find(|&i| tau[i].abs() > lim[i]) {
            return Some((i, t, tau[i]));
        }
    }
    None
}

/// Refuses a reference that needs more torque than a joint's limit.
pub fn check(exp: &Experiment, model: &RigidModel) -> Result<(), ConfigError> {
    let Some((i, t, tau)) = first_excess(exp, model) else { return Ok(()) };
    let names = exp.plant.joint_names();
    let joint = match names.get(i) {
        Some(n) if *n != format!("q{}", i + 1) => format!("joint {} ({n})", i + 1),
        _ => format!("joint {}", i + 1),
    };
    Err(ConfigError::new(
        "reference",
        format!(
            "tracking it takes {:.4} N·m at {joint} at t = {t:.3} s (the reference's inverse dynamics on the arm's model), \
             past that joint's torque limit {:.4} N·m: no controller can track it. Give a slower or smaller reference, \
             raise actuators.torque_limit, or set actuators.check_reference = false to run it saturated",
            tau.abs(),
            exp.sim.torque_limit[i]
        ),
    ))
}
