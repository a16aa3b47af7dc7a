//! Controllers behind one trait, so that one closed loop serves them all.
//!
//! A controller is a model (everything fixed for a run, built and checked
//! once) plus a data object (its buffers), and it may carry an *adaptive
//! state* (weights, parameter estimates) that the simulator integrates with
//! the plant — or, for a digital controller, that [`step`] advances by one
//! Euler step per control period. The state lives with the caller, not in the
//! data object, so the continuous loop can hold it inside its RK4 state.
//!
//! | kind | file | source |
//! |---|---|---|
//! | `pd` | [`pd`] | u = K_p e + K_d ė (+ ĝ(q)) |
//! | `computed_torque` | [`computed_torque`] | u = M̂(q̈_r + K_d ė + K_p e) + ĉ + ĝ |
//! | `slotine_li` | [`slotine_li`] | Slotine & Li (1987) |
//! | `lewis_nn` | [`lewis_nn`] | Lewis, Yeşildirek & Liu (1996) |
//! | `nn_adaptive` | [`nn_adaptive`] | Debbache, Bennia & Goléa (2007), the paper |
//! | `operational_space` | [`operational_space`] | Khatib (1987), task space |

pub mod computed_torque;
pub mod derived;
pub mod lewis_nn;
pub mod nn_adaptive;
pub mod nominal;
pub mod operational_space;
pub mod pd;
pub mod projection;
pub mod slotine_li;

use crate::error::StepStatus;
use crate::plant::RigidModel;

pub use computed_torque::{ComputedTorque, ComputedTorqueConfig};
pub use lewis_nn::{LewisNn, LewisNnConfig};
pub use nn_adaptive::{NnAdaptive, NnAdaptiveConfig, ProjectionKind};
pub use nominal::NominalModel;
pub use operational_space::{OperationalSpace, OperationalSpaceConfig};
pub use pd::{Pd, PdConfig};
pub use slotine_li::{ScalarOrList, SlotineLi, SlotineLiConfig};

/// q_r, q̇_r, q̈_r at one instant, each (nq).
#[derive(Debug, Clone, Copy)]
pub struct RefSample<'a> {
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub qdd: &'a [f64],
}

/// How a run summarises an observable into metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Summary {
    /// Trace only.
    None,
    /// `final_<name>`: the value at the end of the run.
    Final,
    /// `final_<name>` and `max_<name>`.
    FinalMax,
    /// The smallest value ever, under the given metric name.
    Min(&'static str),
}

/// How many values an observable has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Width {
    /// One per joint.
    PerJoint,
    /// A fixed number (1: a scalar).
    N(usize),
    /// A fixed number per joint (the ten inertial parameters of each body).
    PerJointTimes(usize),
}

/// A named controller-specific signal: trace columns `name1..name<len>`
/// (just `name` for a scalar).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Observable {
    pub name: &'static str,
    pub width: Width,
    pub summary: Summary,
}

impl Observable {
    /// Number of values for `nq` joints.
    pub fn len(&self, nq: usize) -> usize {
        match self.width {
            Width::PerJoint => nq,
            Width::N(n) => n,
            Width::PerJointTimes(k) => k * nq,
        }
    }
}

/// A control law u = κ(t, q, q̇, q_r, q̇_r, q̈_r; state) with an optional
/// adaptive state ẋ_c = ρ(…). Implementations allocate only in `make_data`;
/// [`Controller::compute`] is real-time safe.
pub trait Controller: Send + Sync {
    /// Buffers written by `compute` (one per control loop).
    type Data: Send;

    /// Number of joints.
    fn nq(&self) -> usize;
    /// Length of the adaptive state (0: none).
    fn state_len(&self) -> usize;
    fn make_data(&self) -> Self::Data;
    /// Writes the initial adaptive state (`state_len` values).
    fn initial_state(&self, state: &mut [f64]);

    /// Writes u (nq) and the adaptive state's rate (`state_len`) at the given
    /// measurement, reference and state, without changing the state.
    #[allow(clippy::too_many_arguments)]
    fn compute(
        &self,
        d: &mut Self::Data,
        t: f64,
        q: &[f64],
        qd: &[f64],
        r: RefSample<'_>,
        state: &[f64],
        u: &mut [f64],
        rate: &mut [f64],
    ) -> StepStatus;

    /// Puts the state back onto its constraint set after an integration step.
    fn put_back(&self, _state: &mut [f64]) {}

    /// x_c ← Π(x_c + dt·ẋ_c): [`advance_state`], which calls this. The new state is
    /// checked finite before any of it is written; then the Euler step and
    /// [`Controller::put_back`]. A controller may override it to write the step inside its
    /// put-back's pass; an override keeps the check before any write and the bits of this one.
    #[inline(always)]
    fn advance(&self, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
        if !finite_step(state, rate, dt) {
            return StepStatus::NonFiniteState;
        }
        euler_then_put_back(self, state, rate, dt);
        StepStatus::Ok
    }

    /// The controller's own observables, in trace order.
    fn observables(&self) -> &'static [Observable] {
        &[]
    }

    /// Writes the observables (Σ len(nq) values, in order) from the last `compute` and the
    /// state that compute was given (a controller may reuse what it computed); returns whether the state satisfies the controller's own bounds
    /// (Theorem 1 for `nn_adaptive`; true where there are none).
    fn observe(&self, _d: &Self::Data, _state: &[f64], _out: &mut [f64]) -> bool {
        true
    }

    /// Number of trajectories this controller runs at once: 1, or the lanes of a pack
    /// (`nnadapt-sim`'s `pack`: element j of lane k at `lanes·j + k` in every vector).
    fn lanes(&self) -> usize {
        1
    }

    /// [`Controller::observe`] for every lane at once, packed as every vector of a pack:
    /// value j of lane k at `out[lanes·j + k]` (j < Σ len(nq) of one trajectory), and lane
    /// k's verdict in `ok[k]`, from the (packed) state.
    fn observe_lanes(&self, d: &Self::Data, state: &[f64], out: &mut [f64], ok: &mut [bool]) {
        ok[0] = self.observe(d, state, out);
    }

    /// The signal and reason behind a failed `compute`, where the controller
    /// knows better than the loop (e.g. which ĝ_i was not positive).
    fn explain(&self, _d: &Self::Data, _status: StepStatus) -> Option<(String, String)> {
        None
    }
}

/// A controller kind's `[controller]` table: the defaults it derives from the
/// joints and the plant, and how it builds its controller. Each kind's config
/// implements it beside its controller; the simulator's registry
/// (`nnadapt-sim/src/registry.rs`) lists the kinds (docs/contributing.md).
pub trait ControllerKind: Clone + Default + PartialEq + core::fmt::Debug {
    type Controller: Controller + Clone + core::fmt::Debug;
    /// Fills every default that depends on the number of joints or on the plant
    /// (what `nnadapt show` prints); `scale` is the arm's inertia for defaults derived
    /// from it (chain plants; `None` for the paper's arm, whose defaults are the paper's).
    fn resolve(&mut self, nq: usize, plant: &RigidModel, scale: Option<&derived::ArmScale>);
    /// Checks every setting and builds the controller for `nq` joints.
    fn build(&self, nq: usize, plant: &RigidModel) -> Result<Self::Controller, crate::ConfigError>;
}

/// `ControllerKind` for a config whose controller has `build(nq, config, plant)` and
/// `resolve(nq, plant)` (or, with `no_plant`, `build(nq, config)` and `resolve(nq)`).
macro_rules! controller_kind {
    ($cfg:ty => $ctl:ty) => {
        impl $crate::control::ControllerKind for $cfg {
            type Controller = $ctl;
            fn resolve(&mut self, nq: usize, plant: &$crate::plant::RigidModel, scale: Option<&$crate::control::derived::ArmScale>) {
                <$cfg>::resolve(self, nq, plant, scale)
            }
            fn build(&self, nq: usize, plant: &$crate::plant::RigidModel) -> Result<$ctl, $crate::ConfigError> {
                <$ctl>::build(nq, self, plant)
            }
        }
    };
    ($cfg:ty => $ctl:ty, no_plant) => {
        impl $crate::control::ControllerKind for $cfg {
            type Controller = $ctl;
            fn resolve(&mut self, nq: usize, _plant: &$crate::plant::RigidModel, scale: Option<&$crate::control::derived::ArmScale>) {
                <$cfg>::resolve(self, nq, scale)
            }
            fn build(&self, nq: usize, _plant: &$crate::plant::RigidModel) -> Result<$ctl, $crate::ConfigError> {
                <$ctl>::build(nq, self)
            }
        }
    };
}
pub(crate) use controller_kind;

/// One control period of a digital controller: u from the current state into
/// `u`, then the state advanced by one explicit Euler step of length `dt` and
/// put back on its constraint set. The simulator's sampled-data loop calls
/// exactly this. Real-time safe: no allocation, no I/O, no panics.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn step<C: Controller>(
    c: &C,
    d: &mut C::Data,
    t: f64,
    q: &[f64],
    qd: &[f64],
    r: RefSample<'_>,
    state: &mut [f64],
    rate: &mut [f64],
    dt: f64,
    u: &mut [f64],
) -> StepStatus {
    match c.compute(d, t, q, qd, r, state, u, rate) {
        StepStatus::Ok => advance_state(c, state, rate, dt),
        failed => failed,
    }
}

/// x_c ← Π(x_c + dt·ẋ_c) with the rate of the last `compute`: the second half
/// of [`step`] ([`Controller::advance`]). The new state is checked finite before any of
/// it is written, so a non-finite rate, `dt`, or an overflow (dt = 1e308) leaves the state as it was.
#[inline(always)]
pub fn advance_state<C: Controller>(c: &C, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
    c.advance(state, rate, dt)
}

/// x_c ← x_c + dt·ẋ_c over the shorter of the two, then the put-back: [`Controller::advance`]'s
/// default, after its finiteness check.
#[inline(always)]
pub(crate) fn euler_then_put_back<C: Controller + ?Sized>(c: &C, state: &mut [f64], rate: &[f64], dt: f64) {
    for (x, y) in state.iter_mut().zip(rate.iter()) {
        *x += dt * y;
    }
    c.put_back(state);
}

/// Whether x + dt·y is finite for every element (and dt itself).
#[inline(always)]
pub(crate) fn finite_step(state: &[f64], rate: &[f64], dt: f64) -> bool {
    dt.is_finite() && crate::lanes::all_finite_with(state, rate, |x, y| x + dt * y)
}

/// Whether every input is finite: x − x is 0 for finite x and NaN otherwise,
/// so one branch-free sum decides.
#[inline(always)]
pub(crate) fn inputs_finite(q: &[f64], qd: &[f64], r: RefSample<'_>) -> bool {
    inputs_finite_r(q, qd, r)
}

/// [`inputs_finite`] for trajectories in lanes sharing one reference: true when every lane's are.
#[inline(always)]
pub(crate) fn inputs_finite_r<R: crate::real::Real>(q: &[R], qd: &[R], r: RefSample<'_>) -> bool {
    use crate::real::Mask;
    let n = q.len();
    // Cut to one length first: no bounds check inside the loop.
    let (qd, rq, rqd, rqdd) = (&qd[..n], &r.q[..n], &r.qd[..n], &r.qdd[..n]);
    let mut z = R::splat(0.0);
    for i in 0..n {
        z += ((q[i] - q[i]) + (qd[i] - qd[i])) + R::splat((rq[i] - rq[i]) + (rqd[i] - rqd[i])) + R::splat(rqdd[i] - rqdd[i]);
    }
    // z == 0 in every lane (x − x is 0 or NaN, so z is 0 or NaN).
    (z.le(R::splat(0.0)) & z.ge(R::splat(0.0))).all()
}

/// Whether every torque is finite.
#[inline(always)]
pub(crate) fn torque_status(u: &[f64]) -> StepStatus {
    let z: f64 = u.iter().map(|x| x - x).sum();
    if z == 0.0 {
        StepStatus::Ok
    } else {
        StepStatus::NonFiniteTorque
    }
}

/// K_i = [16, 8] per joint: the paper's gains, the default of every PD-type law.
pub(crate) fn default_gains(nq: usize) -> Vec<[f64; 2]> {
    vec![[16.0, 8.0]; nq]
}

/// K = [k_p, k_d] per joint, checked finite and ≥ 0.
pub(crate) fn check_gains(path: &str, gains: &[[f64; 2]], nq: usize) -> Result<(), crate::ConfigError> {
    if gains.len() != nq {
        return Err(crate::ConfigError::size(path, nq, gains.len()));
    }
    for (i, [kp, kd]) in gains.iter().enumerate() {
        if !(kp.is_finite() && kd.is_finite() && *kp >= 0.0 && *kd >= 0.0) {
            return Err(crate::ConfigError::new(format!("{path}[{i}]"), format!("expected finite gains >= 0, got [{kp}, {kd}]")));
        }
    }
    Ok(())
}

/// A list with one finite value > 0 per entry.
pub(crate) fn check_positive_list(path: &str, v: &[f64], n: usize) -> Result<(), crate::ConfigError> {
    if v.len() != n {
        return Err(crate::ConfigError::size(path, n, v.len()));
    }
    for (i, x) in v.iter().enumerate() {
        if !(x.is_finite() && *x > 0.0) {
            return Err(crate::ConfigError::new(format!("{path}[{i}]"), format!("expected a finite value > 0, got {}", crate::error::num(*x))));
        }
    }
    Ok(())
}
