//! The step size checked against the arm, before a run starts.
//!
//! A light wrist under stiff gains is a fast closed-loop mode; RK4 (or a
//! digital controller's hold) at too large a step makes it grow without
//! bound, and the run dies milliseconds in with torques of 1e13 N·m. The check
//! linearises one control period of the actual loop — this plant, this
//! controller, these gains — at the initial state by central differences,
//! Φ = ∂x(T)/∂x(0) on x = [q, q̇] (the adaptive state held at its start), and
//! compares its spectral radius ρ with that of the same period integrated 64×
//! finer (the continuous closed loop's own growth over T). A loop that the
//! finer integration keeps bounded but this step does not (ρ > max(1, ρ_fine) + 0.01)
//! is refused, naming the joint that grows fastest and a step with a margin of
//! two (half the largest that passes: the fastest mode moves with M(q) along
//! the reference); `sim.dt = "auto"` picks that step itself.

use nalgebra::DMatrix;
use nnadapt_core::control::Controller;
use nnadapt_core::plant::Plant;

use crate::closed_loop::ClosedLoop;
use crate::experiment::{Experiment, LoopKind, Setup, SimSettings};
use crate::with_setup;


/// How much finer the reference integration is.
const REFINE: usize = 64;
/// ρ may exceed max(1, ρ_fine) by this much (rounding, the adaptive state's drift).
const SLACK: f64 = 0.01;

/// The linearised map of one control period and its spectral radius.
struct Probe {
    rho: f64,
    /// The joint (0-based) whose q or q̇ the fastest-growing direction moves most.
    joint: usize,
}

/// What the check found about one setting of the step.
#[derive(Debug, Clone, PartialEq)]
pub enum StepVerdict {
    Stable,
    /// `dt` is too large for RK4 on this loop: the joint that grows fastest (0-based), ρ, and ρ of the finer integration.
    DtTooLarge { joint: usize, rho: f64, rho_fine: f64 },
    /// The sampled loop's control period is too large even with fine substeps: joint, ρ, ρ of the continuous loop.
    PeriodTooLarge { joint: usize, rho: f64, rho_fine: f64 },
}

/// One control period from x0 + δ with the experiment's step settings `sim`, on the ideal loop: sensors and
/// actuators (a differenced velocity's first sample is 0 whatever δ, a quantiser is flat) are the run's
/// effects to study, not the step's.
fn one_period<P: Plant, C: Controller>(s: Setup<'_, P, C>, sim: &SimSettings, q0: &[f64], qd0: &[f64]) -> Option<Vec<f64>> {
    let ideal;
    let sim = if sim.sensors.is_some() || sim.actuators.is_some() {
        ideal = SimSettings { sensors: None, actuators: None, ..sim.clone() };
        &ideal
    } else {
        sim
    };
    let s = Setup { q0, qd0, sim, ..s };
    let mut lp = ClosedLoop::new(s);
    lp.sample().ok()?;
    lp.advance().ok()?;
    let x: Vec<f64> = lp.q().iter().chain(lp.qd()).copied().collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

fn probe<P: Plant, C: Controller>(s: Setup<'_, P, C>, sim: &SimSettings) -> Probe {
    let nq = s.plant.nq();
    let n = 2 * nq;
    let x0: Vec<f64> = s.q0.iter().chain(s.qd0).copied().collect();
    let mut phi = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let h = 1e-6 * x0[j].abs().max(1.0);
        let run = |sign: f64| {
            let mut x = x0.clone();
            x[j] += sign * h;
            one_period(s, sim, &x[..nq], &x[nq..])
        };
        let (Some(a), Some(b)) = (run(1.0), run(-1.0)) else {
            return Probe { rho: f64::INFINITY, joint: j % nq };
        };
        for i in 0..n {
            phi[(i, j)] = (a[i] - b[i]) / (2.0 * h);
        }
    }
    if phi.iter().any(|v| !v.is_finite()) {
        return Probe { rho: f64::INFINITY, joint: 0 };
    }
    let rho = spectral_radius(&phi);
    // The direction of fastest growth: the top right singular vector (power iteration on ΦᵀΦ).
    let ata = phi.transpose() * &phi;
    let mut v = nalgebra::DVector::from_element(n, 1.0);
    for _ in 0..50 {
        let w = &ata * &v;
        let norm = w.norm();
        if !(norm > 0.0) {
            break;
        }
        v = w / norm;
    }
    let joint = (0..nq).max_by(|&a, &b| (v[a].abs().max(v[a + nq].abs())).total_cmp(&v[b].abs().max(v[b + nq].abs()))).unwrap_or(0);
    Probe { rho, joint }
}

/// ρ(Φ) from the Schur form, with an iteration cap: nalgebra's unbounded `complex_eigenvalues` never
/// returned on Gymnasium's pusher arm. Without convergence, Gelfand's formula ρ = lim ‖Φᵏ‖^(1/k) by
/// 20 squarings (k ≈ 10⁶: a constant factor C in ‖Φᵏ‖ ≤ C ρᵏ costs C^(1/k), nothing at the SLACK).
fn spectral_radius(phi: &DMatrix<f64>) -> f64 {
    if let Some(schur) = nalgebra::linalg::Schur::try_new(phi.clone(), f64::EPSILON, 100 * phi.nrows().max(1)) {
        return schur.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    }
    gelfand(phi)
}

fn gelfand(phi: &DMatrix<f64>) -> f64 {
    let (mut a, mut log) = (phi.clone(), 0.0);
    for k in 0..20 {
        let norm = a.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return if norm == 0.0 { 0.0 } else { f64::INFINITY };
        }
        log += norm.ln() / 2f64.powi(k); // ‖Φ^(2^k)‖ scaled to 1 before squaring; the scale's log kept
        a /= norm;
        a = &a * &a;
    }
    (log + a.norm().ln() / 2f64.powi(20)).exp()
}

/// `sim` with the plant integrated `k` times finer; in the continuous loop one period is one step, so
/// the period is `k` steps of dt/k (ρ of one of them to the power k).
fn rho_fine<P: Plant, C: Controller>(s: Setup<'_, P, C>, sim: &SimSettings, k: usize, continuous: bool) -> f64 {
    let mut f = sim.clone();
    if continuous {
        f.loop_kind = LoopKind::Continuous;
        f.dt = sim.control_period / k as f64;
        f.control_period = f.dt;
        probe(s, &f).rho.powi(k as i32)
    } else {
        f.dt = sim.dt / k as f64;
        probe(s, &f).rho
    }
}

/// Checks the step settings `sim` of the experiment's loop, on the rigid arm (friction's
/// sign(q̇) would make the finite differences meaningless at rest).
pub fn check(exp: &Experiment, sim: &SimSettings) -> StepVerdict {
    with_setup!(exp, |s| {
        let rigid = s.plant.rigid();
        let s = Setup { plant: &rigid, ..s };
        let p = probe(s, sim);
        if p.rho <= 1.0 + SLACK {
            return StepVerdict::Stable;
        }
        let cont = rho_fine(s, sim, REFINE, true);
        match sim.loop_kind {
            LoopKind::Continuous if p.rho <= cont.max(1.0) + SLACK => StepVerdict::Stable,
            LoopKind::Continuous => StepVerdict::DtTooLarge { joint: p.joint, rho: p.rho, rho_fine: cont },
            LoopKind::Sampled => {
                let zoh = rho_fine(s, sim, REFINE, false);
                if p.rho > zoh.max(1.0) + SLACK {
                    StepVerdict::DtTooLarge { joint: p.joint, rho: p.rho, rho_fine: zoh }
                } else if zoh > cont.max(1.0) + SLACK {
                    StepVerdict::PeriodTooLarge { joint: p.joint, rho: zoh, rho_fine: cont }
                } else {
                    StepVerdict::Stable
                }
            }
        }
    })
}

/// Half the largest step settings that pass, halving `dt` (and the control period when it is
/// what fails) from the experiment's; `None` if none down to 1e-7 s does.
pub fn safe_step(exp: &Experiment, mut sim: SimSettings) -> Option<SimSettings> {
    let mut period_failed = false;
    for _ in 0..40 {
        match check(exp, &sim) {
            StepVerdict::Stable => {
                // Half of it: the check sees the initial state, and the fastest mode moves as M(q) does along the
                // reference (TIAGo's wrist under Slotine–Li holds at 2.5e-4 s there, and runs away at 2e-4 later).
                if period_failed {
                    sim.control_period *= 0.5;
                }
                sim.dt *= 0.5;
                if sim.loop_kind == LoopKind::Continuous {
                    sim.control_period = sim.dt;
                }
                return Some(sim);
            }
            StepVerdict::DtTooLarge { .. } => sim.dt *= 0.5,
            StepVerdict::PeriodTooLarge { .. } => {
                period_failed = true;
                sim.dt *= 0.5;
                sim.control_period *= 0.5;
            }
        }
        if sim.loop_kind == LoopKind::Continuous {
            sim.control_period = sim.dt;
        }
        // A probe integrates 2·2n periods at 65 × the substeps: past 1024 substeps a period the search
        // would take minutes, and a loop that needs them is better redesigned (gains, period).
        if sim.dt < 1e-7 || sim.control_period / sim.dt > MAX_SUBSTEPS {
            return None;
        }
    }
    None
}

/// The most plant substeps per control period that the search tries.
const MAX_SUBSTEPS: f64 = 1024.0;

/// A step rounded down to 1, 2 or 5 times a power of ten (1e-4, 2e-4, 5e-4 …); with a
/// period, the next smaller step that divides it into whole substeps.
pub fn round_step(dt: f64, period: Option<f64>) -> f64 {
    let base = 10f64.powf(dt.log10().floor());
    let m = dt / base;
    let r = if m >= 5.0 { 5.0 } else if m >= 2.0 { 2.0 } else { 1.0 } * base;
    match period {
        Some(t) => t / (t / r).ceil(),
        None => r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_ways_to_the_spectral_radius_agree_with_closed_forms() {
        // A rotation by 0.3 rad scaled by 1.05 (ρ = 1.05, complex pair), and a Jordan block of 0.9 (ρ = 0.9,
        // far from normal: ‖Φᵏ‖ grows before it decays).
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let rot = DMatrix::from_row_slice(2, 2, &[1.05 * c, -1.05 * s, 1.05 * s, 1.05 * c]);
        let jordan = DMatrix::from_row_slice(3, 3, &[0.9, 50.0, 0.0, 0.0, 0.9, 50.0, 0.0, 0.0, 0.9]);
        for (m, rho) in [(&rot, 1.05), (&jordan, 0.9)] {
            assert!((spectral_radius(m) - rho).abs() < 1e-9 * rho);
            assert!((gelfand(m) - rho).abs() < 1e-4 * rho, "{} vs {rho}", gelfand(m));
        }
        assert_eq!(gelfand(&DMatrix::zeros(2, 2)), 0.0);
    }
}
