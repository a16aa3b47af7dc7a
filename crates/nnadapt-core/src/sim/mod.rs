//! Closed-loop simulation: the paper's continuous-time loop and a
//! sampled-data loop, both with fixed-step RK4 (SPEC §4, "Integration").
//!
//! The controller never integrates the plant: a loop composes
//! [`control::compute`] / [`control::step`] with [`forward_dynamics`].

mod fixed;
pub mod metrics;
pub mod trace;

use crate::control::{self, ControllerData, ControllerModel};
use crate::error::{SimError, StepStatus};
use crate::plant::{forward_dynamics, PlantData, PlantModel};
use crate::reference::Reference;
pub use metrics::Metrics;
use metrics::Accumulator;
pub use trace::Trace;

/// How controller and plant are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopKind {
    /// Plant state and weights integrated together by RK4 at step `dt`; u
    /// evaluated in every RK4 stage (the paper's continuous-time loop).
    Continuous,
    /// A digital controller at `control_period` with zero-order hold; the
    /// plant integrated by RK4 in substeps of `dt`; weights advanced by one
    /// Euler step per control period.
    Sampled,
}

/// Timing of a run. Built (validated) from the scenario's `[sim]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    pub horizon: f64,
    pub dt: f64,
    pub loop_kind: LoopKind,
    /// Control period; equals `dt` for the continuous loop.
    pub control_period: f64,
    /// Record every k-th control sample in the trace (metrics use every sample).
    pub trace_every: usize,
    /// Length of the final window for the `*_last5` metrics \[s\].
    pub metrics_window: f64,
}

impl SimSettings {
    /// Plant substeps per control period.
    pub fn substeps(&self) -> usize {
        (self.control_period / self.dt).round() as usize
    }
    /// Number of control periods in the horizon.
    pub fn nperiods(&self) -> usize {
        (self.horizon / self.control_period - 1e-9).ceil() as usize
    }
}

/// A plant parameter step: `param` becomes `value` at the first step boundary at or after `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t: f64,
    pub param: String,
    pub value: f64,
}

/// Everything a run needs, validated. Shared read-only across batch runs.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub name: String,
    pub plant: PlantModel,
    pub controller: ControllerModel,
    pub reference: Reference,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub sim: SimSettings,
    /// Sorted by time.
    pub events: Vec<Event>,
}

/// What a run returns.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub metrics: Metrics,
    /// Present when asked for.
    pub trace: Option<Trace>,
}

/// Slack for "at or after" an event time, against rounding in k·dt.
const EVENT_SLACK: f64 = 1e-9;

struct Recorder {
    acc: Accumulator,
    trace: Option<Trace>,
    every: usize,
    nf: Vec<f64>,
    ng: Vec<f64>,
    gmin: Vec<f64>,
}

/// What one control sample records (per joint unless stated).
struct Sample<'a> {
    q: &'a [f64],
    qd: &'a [f64],
    q_ref: &'a [f64],
    qd_ref: &'a [f64],
    tau: &'a [f64],
    f_hat: &'a [f64],
    g_hat: &'a [f64],
    e_pos: &'a [f64],
    /// All joints' weights, back to back.
    theta_f: &'a [f64],
    theta_g: &'a [f64],
}

impl Recorder {
    /// Sample number k at time t.
    #[inline(always)]
    fn sample(&mut self, k: usize, t: f64, ctrl: &ControllerModel, s: Sample<'_>) {
        let ok = ctrl.weight_summary(s.theta_f, s.theta_g, 1e-9, &mut self.nf, &mut self.ng, &mut self.gmin);
        self.acc.add(t, s.e_pos, s.tau, s.g_hat, &self.nf, &self.ng, &self.gmin, ok);
        if let Some(tr) = self.trace.as_mut() {
            if k % self.every == 0 {
                tr.data.push(t);
                for v in [s.q, s.qd, s.q_ref, s.qd_ref, s.tau, s.f_hat, s.g_hat, &self.nf, &self.ng, &self.gmin] {
                    tr.data.extend_from_slice(v);
                }
            }
        }
    }
}

struct RefBuf {
    /// Time of the values below (NaN: none yet).
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

/// The error for a failed controller evaluation at time t.
#[cold]
fn status_error(t: f64, status: StepStatus, q: &[f64], qd: &[f64], g_hat: &[f64], tau: &[f64]) -> SimError {
    let idx = |v: &[f64], pred: &dyn Fn(f64) -> bool| v.iter().position(|&x| pred(x)).unwrap_or(0);
    let (signal, reason) = match status {
        StepStatus::NonFiniteInput => {
            if let Some(i) = q.iter().position(|x| !x.is_finite()) {
                (format!("q{}", i + 1), format!("is not finite ({}): the closed loop diverged", q[i]))
            } else {
                let i = idx(qd, &|x| !x.is_finite());
                (format!("qd{}", i + 1), format!("is not finite ({}): the closed loop diverged", qd[i]))
            }
        }
        StepStatus::GHatNotPositive => {
            let i = idx(g_hat, &|x| !(x > 0.0));
            (format!("g_hat{}", i + 1), format!("= {} is not positive: the control law (8) divides by it", g_hat[i]))
        }
        StepStatus::NonFiniteTorque => {
            let i = idx(tau, &|x| !x.is_finite());
            (format!("u{}", i + 1), format!("is not finite ({})", tau[i]))
        }
        StepStatus::Ok => ("".into(), "ok".into()),
    };
    SimError { time: t, signal, reason }
}

fn check_state(t: f64, q: &[f64], qd: &[f64]) -> Result<(), SimError> {
    for (name, v) in [("q", q), ("qd", qd)] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(SimError {
                time: t,
                signal: format!("{name}{}", i + 1),
                reason: format!("is not finite ({}): the closed loop diverged", v[i]),
            });
        }
    }
    Ok(())
}

fn mass_error(t: f64) -> SimError {
    SimError { time: t, signal: "M(q)".into(), reason: "is not positive definite: the plant model is broken".into() }
}

/// Applies every event due at time t (events sorted; `next` is the first not yet applied).
fn apply_events(events: &[Event], next: &mut usize, t: f64, plant: &mut PlantModel) {
    while *next < events.len() && t >= events[*next].t - EVENT_SLACK {
        let ev = &events[*next];
        // Parameter names and values were checked when the experiment was built.
        plant.arm.set_param(&ev.param, ev.value).expect("event validated at build");
        *next += 1;
    }
}

/// One classic RK4 step of x' = f(t, x) with caller buffers `k` (4 × n) and `tmp` (n).
#[inline(always)]
fn rk4<F>(x: &mut [f64], t: f64, h: f64, k: &mut [Vec<f64>; 4], tmp: &mut [f64], k1_ready: bool, mut f: F) -> Result<(), SimError>
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), SimError>,
{
    let n = x.len();
    if !k1_ready {
        f(t, x, &mut k[0])?;
    }
    for (stage, (c, tc)) in [(0.5, 0.5), (0.5, 0.5), (1.0, 1.0)].into_iter().enumerate() {
        for j in 0..n {
            tmp[j] = x[j] + c * h * k[stage][j];
        }
        let (_, rest) = k.split_at_mut(stage + 1);
        f(t + tc * h, tmp, &mut rest[0])?;
    }
    for j in 0..n {
        x[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
    }
    Ok(())
}

/// Runs one experiment. Stops with a [`SimError`] naming the time and the
/// signal on a non-finite state or torque, or a non-positive ĝ_i.
///
/// The continuous loop of the common shapes (two joints, equal-sized
/// networks on every joint: the paper's 27 + 9 among them) runs on
/// fixed-size storage, compiled for AVX2/FMA where the CPU has them; every
/// other experiment on [`run_dynamic`]. Both give the same numbers to the last bit.
pub fn run(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    match fixed::run_if_supported(exp, record_trace) {
        Some(res) => res,
        None => run_dynamic(exp, record_trace),
    }
}

/// [`run`] on run-time-sized storage ([`ClosedLoop`]), for every experiment;
/// compiled a second time for AVX2/FMA, chosen once per run.
pub fn run_dynamic(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features `run_dynamic_avx2` is compiled for.
            return unsafe { run_dynamic_avx2(exp, record_trace) };
        }
    }
    run_dynamic_inline(exp, record_trace)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_dynamic_avx2(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    run_dynamic_inline(exp, record_trace)
}

#[inline(always)]
fn run_dynamic_inline(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    let mut lp = ClosedLoop::new(exp);
    let n = exp.sim.nperiods();
    let mut rec = new_recorder(exp, record_trace, n + 1);
    for k in 0..=n {
        lp.sample()?;
        let (tf, tg) = lp.weights();
        let (q, qd, r, out) = (lp.q(), lp.qd(), &lp.r, &lp.cdata.out);
        let s = Sample { q, qd, q_ref: &r.q, qd_ref: &r.qd, tau: &out.tau, f_hat: &out.f_hat, g_hat: &out.g_hat, e_pos: &out.e_pos, theta_f: tf, theta_g: tg };
        rec.sample(k, lp.time(), &exp.controller, s);
        if k == n {
            break;
        }
        lp.advance()?;
    }
    Ok(RunResult { metrics: rec.acc.finish(), trace: rec.trace })
}

fn new_recorder(exp: &Experiment, record_trace: bool, nsamples: usize) -> Recorder {
    let nq = exp.plant.nq();
    let s = &exp.sim;
    Recorder {
        acc: Accumulator::new(nq, s.horizon - s.metrics_window - EVENT_SLACK),
        trace: record_trace.then(|| Trace::new(nq, nsamples / s.trace_every + 2)),
        every: s.trace_every,
        nf: vec![0.0; nq],
        ng: vec![0.0; nq],
        gmin: vec![0.0; nq],
    }
}

/// A closed loop in progress: everything a run changes. Made once (it
/// allocates); [`ClosedLoop::sample`] and [`ClosedLoop::advance`] allocate nothing.
///
/// Per control sample: `sample()` applies due events and evaluates the
/// reference and the controller at the current time and state (writing
/// `cdata.out`); `advance()` then integrates to the next sample: one RK4 step
/// of the augmented state (continuous loop) or one control period with the
/// torque held (sampled loop).
pub struct ClosedLoop<'a> {
    exp: &'a Experiment,
    plant: PlantModel,
    pdata: PlantData,
    /// Controller buffers; `cdata.out` holds the last sample's u, f̂, ĝ and rates.
    pub cdata: ControllerData,
    r: RefBuf,
    /// Continuous: X = [q, q̇, θ_f, θ_g]; sampled: [q, q̇] (weights in `cdata`).
    x: Vec<f64>,
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
    u: Vec<f64>,
    period: usize,
    next_event: usize,
}

impl<'a> ClosedLoop<'a> {
    pub fn new(exp: &'a Experiment) -> Self {
        let nq = exp.plant.nq();
        let ctrl = &exp.controller;
        let plant = exp.plant.clone();
        let pdata = plant.make_data();
        let cdata = ctrl.make_data();
        let n = match exp.sim.loop_kind {
            LoopKind::Continuous => 2 * nq + ctrl.nf() + ctrl.ng(),
            LoopKind::Sampled => 2 * nq,
        };
        let mut x = vec![0.0; n];
        x[..nq].copy_from_slice(&exp.q0);
        x[nq..2 * nq].copy_from_slice(&exp.qd0);
        if exp.sim.loop_kind == LoopKind::Continuous {
            x[2 * nq..2 * nq + ctrl.nf()].copy_from_slice(&cdata.theta_f);
            x[2 * nq + ctrl.nf()..].copy_from_slice(&cdata.theta_g);
        }
        Self {
            exp,
            plant,
            pdata,
            cdata,
            r: RefBuf { t: f64::NAN, q: vec![0.0; nq], qd: vec![0.0; nq], qdd: vec![0.0; nq] },
            x,
            k: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
            u: vec![0.0; nq],
            period: 0,
            next_event: 0,
        }
    }

    /// Time of the current sample \[s\].
    pub fn time(&self) -> f64 {
        self.period as f64 * self.exp.sim.control_period
    }

    pub fn q(&self) -> &[f64] {
        &self.x[..self.exp.plant.nq()]
    }

    pub fn qd(&self) -> &[f64] {
        let nq = self.exp.plant.nq();
        &self.x[nq..2 * nq]
    }

    /// Current (θ_f, θ_g).
    pub fn weights(&self) -> (&[f64], &[f64]) {
        match self.exp.sim.loop_kind {
            LoopKind::Continuous => {
                let nq = self.exp.plant.nq();
                self.x[2 * nq..].split_at(self.exp.controller.nf())
            }
            LoopKind::Sampled => (&self.cdata.theta_f, &self.cdata.theta_g),
        }
    }

    /// Applies due events and evaluates the controller at the current sample.
    #[inline(always)]
    pub fn sample(&mut self) -> Result<(), SimError> {
        let t = self.time();
        apply_events(&self.exp.events, &mut self.next_event, t, &mut self.plant);
        match self.exp.sim.loop_kind {
            // Stage 1 of the next RK4 step: its u is what the sample records.
            LoopKind::Continuous => {
                closed_loop_rate(self.exp, &self.plant, &mut self.pdata, &mut self.cdata, &mut self.r, t, &self.x, &mut self.k[0])
            }
            LoopKind::Sampled => {
                let nq = self.exp.plant.nq();
                let (q, qd) = self.x.split_at(nq);
                self.exp.reference.eval(t, &mut self.r.q, &mut self.r.qd, &mut self.r.qdd);
                self.r.t = t;
                let c = &mut self.cdata;
                let status = control::compute(
                    &self.exp.controller, &mut c.ws, &c.theta_f, &c.theta_g, q, qd, &self.r.q, &self.r.qd, &self.r.qdd,
                    &mut c.out, &mut c.dtheta_f, &mut c.dtheta_g,
                );
                if status == StepStatus::Ok {
                    Ok(())
                } else {
                    Err(status_error(t, status, q, qd, &c.out.g_hat, &c.out.tau))
                }
            }
        }
    }

    /// Integrates from the current sample to the next; call after [`Self::sample`].
    #[inline(always)]
    pub fn advance(&mut self) -> Result<(), SimError> {
        let exp = self.exp;
        let nq = exp.plant.nq();
        let t = self.time();
        let dt = exp.sim.dt;
        match exp.sim.loop_kind {
            LoopKind::Continuous => {
                let (plant, pdata, cdata, r) = (&self.plant, &mut self.pdata, &mut self.cdata, &mut self.r);
                // Closures inlined too, so that the AVX2 build of the run covers them.
                rk4(&mut self.x, t, dt, &mut self.k, &mut self.tmp, true, #[inline(always)] |t, x, dx| {
                    closed_loop_rate(exp, plant, pdata, cdata, r, t, x, dx)
                })?;
                let (qq, rest) = self.x.split_at_mut(2 * nq);
                let (tf, tg) = rest.split_at_mut(exp.controller.nf());
                exp.controller.put_back(tf, tg);
                check_state(t + dt, &qq[..nq], &qq[nq..])?;
            }
            LoopKind::Sampled => {
                control::advance_weights(&exp.controller, &mut self.cdata, exp.sim.control_period);
                self.u.copy_from_slice(&self.cdata.out.tau);
                for j in 0..exp.sim.substeps() {
                    let ts = t + j as f64 * dt;
                    if j > 0 {
                        apply_events(&exp.events, &mut self.next_event, ts, &mut self.plant);
                    }
                    let (plant, pdata, u) = (&self.plant, &mut self.pdata, &self.u);
                    rk4(&mut self.x, ts, dt, &mut self.k, &mut self.tmp, false, #[inline(always)] |t, x, dx| {
                        let (q, qd) = x.split_at(nq);
                        let (dq, dqd) = dx.split_at_mut(nq);
                        dq.copy_from_slice(qd);
                        if forward_dynamics(plant, pdata, t, q, qd, u, dqd) {
                            Ok(())
                        } else {
                            Err(mass_error(t))
                        }
                    })?;
                    check_state(ts + dt, &self.x[..nq], &self.x[nq..])?;
                }
            }
        }
        self.period += 1;
        Ok(())
    }
}

/// dX/dt of the continuous loop at (t, X = [q, q̇, θ_f, θ_g]): u from (8)
/// with the stage's weights, q̈ from the plant, θ̇ from the projected laws.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn closed_loop_rate(
    exp: &Experiment,
    plant: &PlantModel,
    pdata: &mut PlantData,
    cdata: &mut ControllerData,
    r: &mut RefBuf,
    t: f64,
    x: &[f64],
    dx: &mut [f64],
) -> Result<(), SimError> {
    let nq = plant.nq();
    let nf = exp.controller.nf();
    let (q, rest) = x.split_at(nq);
    let (qd, rest) = rest.split_at(nq);
    let (tf, tg) = rest.split_at(nf);
    // RK4 stages 2 and 3 share a time: the reference is evaluated once for both.
    if r.t != t {
        exp.reference.eval(t, &mut r.q, &mut r.qd, &mut r.qdd);
        r.t = t;
    }
    let (dq, drest) = dx.split_at_mut(nq);
    let (dqd, drest) = drest.split_at_mut(nq);
    let (dtf, dtg) = drest.split_at_mut(nf);
    let status = control::compute(&exp.controller, &mut cdata.ws, tf, tg, q, qd, &r.q, &r.qd, &r.qdd, &mut cdata.out, dtf, dtg);
    if status != StepStatus::Ok {
        return Err(status_error(t, status, q, qd, &cdata.out.g_hat, &cdata.out.tau));
    }
    dq.copy_from_slice(qd);
    if !forward_dynamics(plant, pdata, t, q, qd, &cdata.out.tau, dqd) {
        return Err(mass_error(t));
    }
    Ok(())
}

/// Metrics as a JSON object (the format of `metrics.json`).
pub fn metrics_json(m: &Metrics) -> String {
    serde_json::to_string(m).expect("metrics always serialise")
}
