//! The closed loop: one loop, generic over [`Plant`] × [`Controller`] and
//! monomorphised per pair, with one RK4 ([`Rk4`]) for both loop kinds:
//!
//! - **continuous** (the paper's): X = [q, q̇, x_c] integrated together, u
//!   evaluated in every RK4 stage, x_c put back on its constraint set after
//!   each step;
//! - **sampled**: a digital controller at `control_period` — u from the
//!   current x_c, x_c advanced by one Euler step ([`control::advance_state`],
//!   the code behind [`control::step`]) — and the plant integrated in RK4
//!   substeps of `dt` with u held.
//!
//! The controller never integrates the plant and the plant never sees the
//! controller: the loop composes them, as Drake's simulator does.

use nnadapt_core::control::{self, Controller, RefSample};
use nnadapt_core::plant::Plant;
use nnadapt_core::real::{as_lanes, F64s, Ms, Real};
use nnadapt_core::reference::Reference;
use nnadapt_core::StepStatus;

use crate::actuators::Actuators;
use crate::error::SimError;
use crate::sensors::Sensors;
use crate::experiment::{Experiment, LoopKind, Setup};
use crate::metrics::{Accumulator, Metrics};
use crate::rk4::Rk4;
use crate::task_space::TaskRecorder;
use crate::trace::Trace;
use crate::with_setup;

/// What a run returns.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub metrics: Metrics,
    /// Present when asked for.
    pub trace: Option<Trace>,
    /// The controller's adaptive state at the end (what it learned), for `--save-state`.
    pub final_state: Vec<f64>,
}

/// Slack for "at or after" an event time, against rounding in k·dt.
const EVENT_SLACK: f64 = 1e-9;


/// Runs one experiment. Stops with a [`SimError`] naming the time and the
/// signal on a non-finite state, input or torque, or a failed controller step.
pub fn run(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    if exp.sim.external_engine {
        return Err(SimError { time: 0.0, signal: "sim.engine".into(), reason: "is \"mujoco\": MuJoCo runs from the Python package (nnadapt.simulate); the native simulator and the C ABI run engine = \"native\"".into() });
    }
    with_setup!(exp, |s| run_setup(s, record_trace))
}

/// [`run`] for any plant and controller; compiled a second time for
/// AVX2/FMA (multiversion), chosen once per run.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub fn run_setup<P: Plant, C: Controller>(s: Setup<'_, P, C>, record_trace: bool) -> Result<RunResult, SimError> {
    run_inline(s, record_trace, None).and_then(|mut r| r.remove(0))
}

/// Which lane of a pack fails period k from its own loop state x (that trajectory's
/// [q, q̇, x_c]), and with what error: [`period_error`] on that lane's own run.
pub type LaneProbe<'p> = dyn FnMut(usize, usize, &[f64]) -> Option<SimError> + 'p;

/// [`run_setup`] for a pack (`crate::pack`): one result per lane, in lane order. A lane that
/// fails is found by `probe`, gets the probe's error and from then on follows a live lane
/// (its results discarded), so the others go on; `Err` when a failure is no lane's (Ctrl-C,
/// or a probe that finds none).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(crate) fn run_pack_setup<P: Plant, C: Controller>(s: Setup<'_, P, C>, probe: &mut LaneProbe<'_>) -> Result<Vec<Result<RunResult, SimError>>, SimError> {
    run_inline(s, false, Some(probe))
}

/// [`run_pack_setup`] for packs of 8 (`lanes8` feature): compiled for AVX-512 only
/// ([`nnadapt_core::cpu::AVX512`]; `lane_counts` offers 8 only on a CPU with all of it). No AVX2 or
/// baseline copy: there eight lanes are two 256-bit halves, ≈ 5 % faster than packs of 4, for
/// two more copies of the loop per arm kind to optimise (docs/performance.md, "Packs of 8 only
/// where AVX-512 runs"). `Err` where the CPU lacks it: [`crate::pack::run_pack`] asks first.
#[cfg(feature = "lanes8")]
pub(crate) fn run_pack8_setup<P: Plant, C: Controller>(s: Setup<'_, P, C>, probe: &mut LaneProbe<'_>) -> Result<Vec<Result<RunResult, SimError>>, SimError> {
    #[cfg(target_arch = "x86_64")]
    if nnadapt_core::cpu::missing_avx512().is_empty() {
        // SAFETY: the CPU has every feature the function is compiled for (nnadapt_core::cpu::AVX512).
        return unsafe { run_pack8_avx512(s, probe) };
    }
    debug_assert!(false, "run_pack asks lane_counts before a pack of 8");
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (s, probe);
    Err(SimError { time: 0.0, signal: "lanes".into(), reason: format!("packs of 8 need {}, which this CPU lacks", nnadapt_core::cpu::missing_avx512().join(", ")) })
}

/// The one copy of the 8-lane loop. Keep the list equal to [`nnadapt_core::cpu::AVX512`].
#[cfg(all(feature = "lanes8", target_arch = "x86_64"))]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx512cd,avx512ifma,avx512vbmi,avx512vbmi2,avx512vnni,avx512vpopcntdq,avx512bitalg,gfni,vaes,vpclmulqdq,avx2,fma")]
fn run_pack8_avx512<P: Plant, C: Controller>(s: Setup<'_, P, C>, probe: &mut LaneProbe<'_>) -> Result<Vec<Result<RunResult, SimError>>, SimError> {
    run_inline(s, false, Some(probe))
}

/// The error of period k (its events and controller at sample k, then the integration to
/// k + 1) of the loop started there from the loop state `x` = [q, q̇, x_c] (either loop
/// kind; ideal sensors and actuators, which keep no state of their own); `None` when it
/// passes. The run from t = 0 that reaches x at sample k fails there with the same error:
/// the period's values depend on x, k and the events up to k only.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub fn period_error<P: Plant, C: Controller>(s: Setup<'_, P, C>, k: usize, x: &[f64]) -> Option<SimError> {
    let mut lp = ClosedLoop::new(s);
    lp.period = k;
    lp.set_whole_state(x);
    lp.sample().and_then(|()| if k < s.sim.nperiods() { lp.advance() } else { Ok(()) }).err()
}

/// The run: one result per trajectory of the controller's lanes (1 but for a pack). With a
/// `probe` (packs), a failing lane is masked and the others go on.
#[inline(always)]
fn run_inline<P: Plant, C: Controller>(s: Setup<'_, P, C>, record_trace: bool, mut probe: Option<&mut LaneProbe<'_>>) -> Result<Vec<Result<RunResult, SimError>>, SimError> {
    let mut lp = ClosedLoop::new(s);
    let n = s.sim.nperiods();
    let mut rec = Recorder::new(s, record_trace, n + 1);
    let lanes = s.controller.lanes();
    let mut failed: Vec<Option<SimError>> = vec![None; lanes];
    // A pack's state at the current sample, for a period to be run again without its failed lanes.
    let mut saved = if probe.is_some() { vec![0.0; lp.x.len() + lp.state.len()] } else { Vec::new() };
    for k in 0..=n {
        let mut recorded = false;
        loop {
            let mut sampled = None;
            let Err(e) = one_period(&mut lp, &mut rec, k, n, &mut recorded, &mut saved, &mut sampled) else { break };
            let Some(probe) = probe.as_deref_mut() else { return Err(e) };
            if e.signal == crate::cancel::SIGNAL {
                return Err(e);
            }
            lp.set_whole_state(&saved);
            // Events the failed attempt applied in the sampled loop's substeps are undone.
            if let Some(ev) = sampled.filter(|&ev| ev != lp.next_event) {
                lp.events_up_to(ev)?;
            }
            if !lp.mask_failed(k, probe, &mut failed) {
                // The pack failed where no lane's run alone does: lanes and runs alone disagree.
                debug_assert!(false, "a pack's failure that no lane's run gives: {e}");
                return Err(e);
            }
            if failed.iter().all(Option::is_some) {
                return Ok(failed.into_iter().map(|f| Err(f.expect("every lane failed"))).collect());
            }
        }
    }
    let state = lp.state();
    Ok(rec
        .finish()
        .into_iter()
        .zip(failed)
        .enumerate()
        .map(|(k, ((metrics, trace), failed))| match failed {
            Some(e) => Err(e),
            None => {
                let final_state = if lanes == 1 { state.to_vec() } else { (0..state.len() / lanes).map(|j| state[lanes * j + k]).collect() };
                Ok(RunResult { metrics, trace, final_state })
            }
        })
        .collect())
}

/// Sample k (recorded once, however often the period is run) and, before the last, the
/// integration to sample k + 1. A pack saves its state at sample k in `saved` first (a
/// sample does not move it), and `sampled` is then how many events sample k has applied.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn one_period<P: Plant, C: Controller>(lp: &mut ClosedLoop<'_, P, C>, rec: &mut Recorder<'_>, k: usize, n: usize, recorded: &mut bool, saved: &mut [f64], sampled: &mut Option<usize>) -> Result<(), SimError> {
    if !saved.is_empty() {
        lp.whole_state(saved);
    }
    lp.sample()?;
    *sampled = Some(lp.next_event);
    if !*recorded {
        rec.sample(k, lp);
        *recorded = true;
    }
    if k == n {
        return Ok(());
    }
    if crate::cancel::requested() {
        return Err(SimError { time: lp.time(), signal: crate::cancel::SIGNAL.into(), reason: "by a request to stop (Ctrl-C or SIGTERM)".into() });
    }
    lp.advance()
}

/// Metrics and trace, fed once per control sample; for a pack, metrics in lanes.
struct Recorder<'a> {
    /// One run's.
    acc: Accumulator,
    task: Option<TaskRecorder<'a>>,
    trace: Option<Trace>,
    every: usize,
    e: Vec<f64>,
    obs: Vec<f64>,
    /// A pack's runs' metrics, in lanes; `None` for one trajectory.
    lanes: Option<Lanes>,
}

/// A pack's recorder, for its lane count.
enum Lanes {
    X4(LaneRecorder<4>),
    #[cfg(feature = "lanes8")]
    X8(LaneRecorder<8>),
}

/// A pack's metrics: one accumulator over its N lanes, fed the packed vectors as they are.
struct LaneRecorder<const N: usize>
where
    F64s<N>: Real<Mask = Ms<N>>,
{
    acc: Accumulator<F64s<N>>,
    e: Vec<F64s<N>>,
    /// Packed observables (element j of lane k at Nj + k), and each lane's verdict.
    obs: Vec<f64>,
    ok: Vec<bool>,
}

impl<const N: usize> LaneRecorder<N>
where
    F64s<N>: Real<Mask = Ms<N>>,
{
    fn new(acc: Accumulator<F64s<N>>, nq: usize, nobs: usize) -> Self {
        LaneRecorder { acc, e: vec![F64s::splat(0.0); nq], obs: vec![0.0; N * nobs], ok: vec![false; N] }
    }

    /// Every lane's values at once, as the run alone computes each (e = q_r − q, then the sums).
    #[inline(always)]
    fn sample<P: Plant, C: Controller>(&mut self, lp: &ClosedLoop<'_, P, C>) {
        lp.s.controller.observe_lanes(&lp.cdata, lp.state(), &mut self.obs, &mut self.ok);
        let (q, qd, u) = (as_lanes::<N>(lp.q()), as_lanes::<N>(lp.qd()), as_lanes::<N>(&lp.u));
        for (i, e) in self.e.iter_mut().enumerate() {
            *e = F64s::splat(lp.r.q[i]) - q[i];
        }
        let ok = Ms(std::array::from_fn(|k| (self.ok[k] as u64).wrapping_neg()));
        self.acc.add(lp.time(), &self.e, u, as_lanes::<N>(&self.obs), ok);
        self.acc.add_limits(q, qd, &lp.sat);
    }

    fn finish(self) -> Vec<(Metrics, Option<Trace>)> {
        (0..N).map(|k| (self.acc.lane(k).finish(), None)).collect()
    }
}

impl<'a> Recorder<'a> {
    fn new<P: Plant, C: Controller>(s: Setup<'a, P, C>, record_trace: bool, nsamples: usize) -> Self {
        let lanes = s.controller.lanes();
        let nq = s.plant.nq() / lanes;
        let observables = s.controller.observables();
        let nobs = observables.iter().map(|o| o.len(nq)).sum();
        // Per lane: a pack's runs each have their own events.
        let last_event = |lane: usize| {
            s.events.iter().filter(|e| s.plant.lane_of(e.param) == lane).map(|e| e.t).filter(|&t| t <= s.sim.horizon).fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.max(t))))
        };
        let window_start = s.sim.horizon - s.sim.metrics_window - EVENT_SLACK;
        let extra: &[&str] = if s.task.is_some() { &TaskRecorder::columns() } else { &[] };
        let last_events: Vec<Option<f64>> = (0..lanes).map(last_event).collect();
        fn acc<R: Real>(s: Setup<'_, impl Plant, impl Controller>, nq: usize, window_start: f64, last: Vec<Option<f64>>) -> Accumulator<R> {
            Accumulator::new(nq, window_start, s.sim.metrics_window, s.sim.threshold, last, s.controller.observables()).with_limits(&s.sim.position_limits, &s.sim.velocity_limit)
        }
        let lanes = match lanes {
            1 => None,
            4 => Some(Lanes::X4(LaneRecorder::new(acc(s, nq, window_start, last_events.clone()), nq, nobs))),
            #[cfg(feature = "lanes8")]
            8 => Some(Lanes::X8(LaneRecorder::new(acc(s, nq, window_start, last_events.clone()), nq, nobs))),
            n => unreachable!("a pack's runs are in 4 or 8 lanes, not {n}"),
        };
        Recorder {
            acc: acc(s, nq, window_start, last_events[..1].to_vec()),
            lanes,
            task: s.task.map(|t| TaskRecorder::new(t, window_start)),
            trace: record_trace.then(|| Trace::new(Trace::columns_for(nq, observables, extra), nsamples / s.sim.trace_every + 2)),
            every: s.sim.trace_every,
            e: vec![0.0; nq],
            obs: vec![0.0; nobs],
        }
    }

    /// Sample number k, right after [`ClosedLoop::sample`].
    #[inline(always)]
    fn sample<P: Plant, C: Controller>(&mut self, k: usize, lp: &ClosedLoop<'_, P, C>) {
        // `lanes()` is a constant of each controller type: one arm is left per loop instance.
        match (lp.s.controller.lanes(), self.lanes.as_mut()) {
            (1, _) => {
                let ok = lp.s.controller.observe(&lp.cdata, lp.state(), &mut self.obs);
                self.record(k, lp.time(), lp.q(), lp.qd(), &lp.r.q, &lp.r.qd, &lp.u, &lp.sat, ok)
            }
            (4, Some(Lanes::X4(b))) => b.sample(lp),
            #[cfg(feature = "lanes8")]
            (8, Some(Lanes::X8(b))) => b.sample(lp),
            (n, _) => unreachable!("a pack of {n} lanes has no recorder of that width"),
        }
    }

    /// Sample number k from its values: time, measurement, reference, torque, and the
    /// controller's data and state right after the `compute` that gave u.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn record(&mut self, k: usize, t: f64, q: &[f64], qd: &[f64], rq: &[f64], rqd: &[f64], u: &[f64], sat: &[bool], ok: bool) {
        for i in 0..self.e.len() {
            self.e[i] = rq[i] - q[i];
        }
        self.acc.add(t, &self.e, u, &self.obs, ok);
        self.acc.add_limits(q, qd, sat);
        if let Some(task) = self.task.as_mut() {
            task.add(t, q, rq);
        }
        if let Some(tr) = self.trace.as_mut() {
            if k % self.every == 0 {
                tr.data.push(t);
                for v in [q, qd, rq, rqd, u, &self.obs] {
                    tr.data.extend_from_slice(v);
                }
                if let Some(task) = &self.task {
                    tr.data.extend_from_slice(&task.pos);
                }
            }
        }
    }

    /// Per lane (a pack's have no task frame or trace).
    fn finish(self) -> Vec<(Metrics, Option<Trace>)> {
        match self.lanes {
            Some(Lanes::X4(b)) => return b.finish(),
            #[cfg(feature = "lanes8")]
            Some(Lanes::X8(b)) => return b.finish(),
            None => {}
        }
        let mut m = self.acc.finish();
        m.task = self.task.map(|t| t.finish());
        vec![(m, self.trace)]
    }
}

/// A plant someone else integrates (MuJoCo, a robot, a recording), seen once per control sample.
pub trait ExternalPlant {
    /// The plant's (q, q̇) at sample k (time t).
    fn measure(&mut self, k: usize, t: f64, q: &mut [f64], qd: &mut [f64]) -> Result<(), SimError>;
    /// The torque the plant gets over period k (after the actuators and the limit). The last
    /// sample (k = nperiods) is also given: a plant that integrates has nothing to do then.
    fn apply(&mut self, k: usize, t: f64, u: &[f64]) -> Result<(), SimError>;
}

/// The sampled-data loop with a plant that someone else integrates: the controller once per
/// period on the sensors' measurement of `plant`, its command through the actuators' model and
/// the torque limit, recorded as the simulator records its own runs.
pub fn run_external(exp: &Experiment, plant: &mut dyn ExternalPlant, record_trace: bool) -> Result<RunResult, SimError> {
    with_setup!(exp, |s| external_setup(s, plant, record_trace))
}

/// The trace and metrics of a sampled-data run whose plant someone else
/// integrated: `q`, `qd` (row-major, one row of nq per
/// control sample, `nperiods() + 1` rows) were measured while this
/// experiment's controller, stepped from its initial state, applied `u`.
/// The controller is replayed on the measurements — the same code, so the
/// same torques, which are checked against `u` — and recorded as the
/// simulator records its own runs.
pub fn replay(exp: &Experiment, q: &[f64], qd: &[f64], u: &[f64], record_trace: bool) -> Result<RunResult, SimError> {
    let (nq, rows) = (exp.plant.nq(), exp.sim.nperiods() + 1);
    for (name, v) in [("q", q), ("qd", qd), ("u", u)] {
        if v.len() != rows * nq {
            return Err(SimError { time: 0.0, signal: name.into(), reason: format!("expected {} values ({rows} samples of {nq}), got {}", rows * nq, v.len()) });
        }
    }
    run_external(exp, &mut Recorded { nq, q, qd, u }, record_trace)
}

/// A recorded run as an [`ExternalPlant`]: its measurements, and the torques it applied to check.
struct Recorded<'a> {
    nq: usize,
    q: &'a [f64],
    qd: &'a [f64],
    u: &'a [f64],
}

impl ExternalPlant for Recorded<'_> {
    fn measure(&mut self, k: usize, _t: f64, q: &mut [f64], qd: &mut [f64]) -> Result<(), SimError> {
        let row = k * self.nq..(k + 1) * self.nq;
        q.copy_from_slice(&self.q[row.clone()]);
        qd.copy_from_slice(&self.qd[row]);
        Ok(())
    }

    fn apply(&mut self, k: usize, t: f64, u: &[f64]) -> Result<(), SimError> {
        let applied = &self.u[k * self.nq..(k + 1) * self.nq];
        match (0..self.nq).find(|&i| u[i].to_bits() != applied[i].to_bits()) {
            Some(i) => Err(SimError { time: t, signal: format!("u{}", i + 1), reason: format!("the replayed torque {} is not the applied {}: the measurements do not belong to this controller", u[i], applied[i]) }),
            None => Ok(()),
        }
    }
}

fn external_setup<P: Plant, C: Controller>(s: Setup<'_, P, C>, plant: &mut dyn ExternalPlant, record_trace: bool) -> Result<RunResult, SimError> {
    let (nq, n) = (s.plant.nq(), s.sim.nperiods());
    let rows = n + 1;
    let mut rec = Recorder::new(s, record_trace, rows);
    let mut cdata = s.controller.make_data();
    let mut state = initial_adaptive_state(s);
    let mut rate = vec![0.0; state.len()];
    let mut r = RefBuf { t: f64::NAN, q: vec![0.0; nq], qd: vec![0.0; nq], qdd: vec![0.0; nq] };
    let (mut qk, mut qdk) = (vec![0.0; nq], vec![0.0; nq]);
    let mut u = vec![0.0; nq];
    let mut sat = vec![false; nq];
    let mut io = Io::new(s.sim, nq);
    for k in 0..rows {
        let t = k as f64 * s.sim.control_period;
        if crate::cancel::requested() {
            return Err(SimError { time: t, signal: crate::cancel::SIGNAL.into(), reason: "by a request to stop (Ctrl-C or SIGTERM)".into() });
        }
        plant.measure(k, t, &mut qk, &mut qdk)?;
        check_state(t, &qk, &qdk)?;
        let (qm, qdm) = io.measure(&qk, &qdk);
        let rs = r.at(s.reference, t);
        let status = s.controller.compute(&mut cdata, t, qm, qdm, rs, &state, &mut u, &mut rate);
        if status != StepStatus::Ok {
            return Err(status_error(s.controller, &cdata, t, status, qm, qdm, &r, &u));
        }
        io.actuate(s.sim, &mut u, &mut sat);
        plant.apply(k, t, &u)?;
        let ok = s.controller.observe(&cdata, &state, &mut rec.obs);
        rec.record(k, t, &qk, &qdk, &r.q, &r.qd, &u, &sat, ok);
        if k < n && control::advance_state(s.controller, &mut state, &rate, s.sim.control_period) != StepStatus::Ok {
            return Err(SimError { time: t, signal: "state_rate".into(), reason: "is not finite: the controller's adaptive state diverged".into() });
        }
    }
    let (metrics, trace) = rec.finish().remove(0);
    Ok(RunResult { metrics, trace, final_state: state })
}

/// The sensors and actuators of a loop that someone else integrates (an external engine, and its
/// replay): the native sampled loop's models, one sample at a time.
pub struct Io {
    sensors: Option<Sensors>,
    actuators: Option<Actuators>,
}

impl Io {
    /// Fresh state for a run of `sim`, before its first sample.
    pub fn new(sim: &crate::SimSettings, nq: usize) -> Self {
        Self { sensors: sim.sensors.as_ref().map(|m| Sensors::new(m, nq)), actuators: sim.actuators.as_ref().map(|m| Actuators::new(m, nq)) }
    }

    /// What the controller sees of the plant's (q, q̇) at the next sample.
    #[inline(always)]
    pub fn measure<'a>(&'a mut self, q: &'a [f64], qd: &'a [f64]) -> (&'a [f64], &'a [f64]) {
        match &mut self.sensors {
            Some(m) => m.measure(q, qd),
            None => (q, qd),
        }
    }

    /// The controller's command `u` of the next period → the torque the plant gets, clipped at the limits
    /// (`sat`: whether each joint's was beyond its limit).
    #[inline(always)]
    pub fn actuate(&mut self, sim: &crate::SimSettings, u: &mut [f64], sat: &mut [bool]) {
        if let Some(a) = &mut self.actuators {
            a.apply(u);
        }
        sim.saturate(u, sat);
    }
}

/// The adaptive state a run starts from: the set initial state put back on the
/// controller's constraint set, or the controller's own.
fn initial_adaptive_state<P: Plant, C: Controller>(s: Setup<'_, P, C>) -> Vec<f64> {
    let mut xc = vec![0.0; s.controller.state_len()];
    match s.initial_state {
        Some(init) => {
            xc.copy_from_slice(init);
            s.controller.put_back(&mut xc);
        }
        None => s.controller.initial_state(&mut xc),
    }
    xc
}

/// The plant step (control period k, substep j, counted as k · substeps + j) at whose start each
/// event applies, by the rule of the simulator's own loop (`t_step >= t_event − slack`).
pub fn event_steps(exp: &Experiment) -> Vec<usize> {
    let (dt, sub) = (exp.sim.dt, exp.sim.substeps());
    let times: Vec<f64> = crate::with_plant!(&exp.plant, |_p, ev| ev.iter().map(|e| e.t).collect());
    let total = exp.sim.nperiods() * sub;
    times
        .iter()
        .map(|&t| {
            (0..=total)
                .find(|&i| (i / sub) as f64 * exp.sim.control_period + (i % sub) as f64 * dt >= t - EVENT_SLACK)
                .unwrap_or(total + 1)
        })
        .collect()
}

/// q_r, q̇_r, q̈_r at time `t` (NaN: none yet).
struct RefBuf {
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

impl RefBuf {
    /// Evaluates the reference at t unless it already holds t (RK4 stages 2 and 3 share a time).
    #[inline(always)]
    fn at(&mut self, reference: &Reference, t: f64) -> RefSample<'_> {
        if self.t != t {
            reference.eval(t, &mut self.q, &mut self.qd, &mut self.qdd);
            self.t = t;
        }
        RefSample { q: &self.q, qd: &self.qd, qdd: &self.qdd }
    }
}

/// A closed loop in progress: everything a run changes. Made once (it
/// allocates); [`ClosedLoop::sample`] and [`ClosedLoop::advance`] allocate nothing.
///
/// Per control sample: `sample()` applies due events and evaluates the
/// reference and the controller at the current time and state (writing `u`
/// and the controller's data); `advance()` then integrates to the next sample.
pub struct ClosedLoop<'a, P: Plant, C: Controller> {
    s: Setup<'a, P, C>,
    pdata: P::Data,
    cdata: C::Data,
    r: RefBuf,
    /// Continuous: X = [q, q̇, x_c]; sampled: [q, q̇].
    x: Vec<f64>,
    /// Sampled: the adaptive state x_c and its rate.
    state: Vec<f64>,
    rate: Vec<f64>,
    rk: Rk4,
    /// The torque of the last controller evaluation, clipped at the limits (held over a period in the sampled loop).
    u: Vec<f64>,
    /// Per joint: whether that evaluation's command was beyond the torque limit.
    sat: Vec<bool>,
    period: usize,
    next_event: usize,
    /// Sampled: the sensors' and actuators' state (the ideal path where the scenario has none).
    io: Io,
}

impl<'a, P: Plant, C: Controller> ClosedLoop<'a, P, C> {
    pub fn new(s: Setup<'a, P, C>) -> Self {
        let nq = s.plant.nq();
        let xc = initial_adaptive_state(s);
        let (x, state) = match s.sim.loop_kind {
            LoopKind::Continuous => ([s.q0, s.qd0, &xc].concat(), Vec::new()),
            LoopKind::Sampled => ([s.q0, s.qd0].concat(), xc),
        };
        Self {
            pdata: s.plant.make_data(),
            cdata: s.controller.make_data(),
            // One reference for every lane of a pack.
            r: { let nr = nq / s.controller.lanes(); RefBuf { t: f64::NAN, q: vec![0.0; nr], qd: vec![0.0; nr], qdd: vec![0.0; nr] } },
            rk: Rk4::new(x.len()),
            rate: vec![0.0; state.len()],
            x,
            state,
            u: vec![0.0; nq],
            sat: vec![false; nq],
            period: 0,
            next_event: 0,
            io: Io::new(s.sim, nq),
            s,
        }
    }

    /// Time of the current sample \[s\].
    pub fn time(&self) -> f64 {
        self.period as f64 * self.s.sim.control_period
    }

    pub fn q(&self) -> &[f64] {
        &self.x[..self.s.plant.nq()]
    }

    pub fn qd(&self) -> &[f64] {
        let nq = self.s.plant.nq();
        &self.x[nq..2 * nq]
    }

    /// The controller's adaptive state x_c.
    pub fn state(&self) -> &[f64] {
        match self.s.sim.loop_kind {
            LoopKind::Continuous => &self.x[2 * self.s.plant.nq()..],
            LoopKind::Sampled => &self.state,
        }
    }

    /// The torque of the current sample.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// [q, q̇, x_c] (either loop kind) into `out`.
    fn whole_state(&self, out: &mut [f64]) {
        let (x, xc) = out.split_at_mut(self.x.len());
        x.copy_from_slice(&self.x);
        xc.copy_from_slice(&self.state);
    }

    /// The loop's state from [q, q̇, x_c] (either loop kind).
    fn set_whole_state(&mut self, v: &[f64]) {
        let (x, xc) = v.split_at(self.x.len());
        self.x.copy_from_slice(x);
        self.state.copy_from_slice(xc);
    }

    /// The plant's parameters after the first `n` events only (each event sets its parameter,
    /// so applying them again in order gives what they gave), with the rest still to come.
    #[cold]
    fn events_up_to(&mut self, n: usize) -> Result<(), SimError> {
        self.pdata = self.s.plant.make_data();
        for ev in &self.s.events[..n] {
            self.s.plant.set_param(&mut self.pdata, ev.param, ev.value).map_err(|e| SimError { time: ev.t, signal: format!("event {:?}", ev.param), reason: e.to_string() })?;
        }
        self.next_event = n;
        Ok(())
    }

    /// A pack's lanes that fail period k (its state as at sample k), each with its own run's
    /// error in `failed`; then every failed lane follows the first live one (its state and
    /// arm), so that the pack can run the period again. `false` when the probe finds no new
    /// failure.
    #[cold]
    fn mask_failed(&mut self, k: usize, probe: &mut LaneProbe<'_>, failed: &mut [Option<SimError>]) -> bool {
        let lanes = failed.len();
        let mut whole = vec![0.0; self.x.len() + self.state.len()];
        self.whole_state(&mut whole);
        let mut found = false;
        let mut xl = vec![0.0; whole.len() / lanes];
        for (lane, f) in failed.iter_mut().enumerate().filter(|(_, f)| f.is_none()) {
            xl.iter_mut().enumerate().for_each(|(j, v)| *v = whole[lanes * j + lane]);
            if let Some(e) = probe(lane, k, &xl) {
                *f = Some(e);
                found = true;
            }
        }
        if let Some(live) = failed.iter().position(Option::is_none) {
            for lane in (0..lanes).filter(|&l| failed[l].is_some()) {
                for j in 0..whole.len() / lanes {
                    whole[lanes * j + lane] = whole[lanes * j + live];
                }
                self.s.plant.copy_lane(&mut self.pdata, live, lane);
            }
            self.set_whole_state(&whole);
        }
        found
    }

    /// Applies due events and evaluates the controller at the current sample.
    #[inline(always)]
    pub fn sample(&mut self) -> Result<(), SimError> {
        let t = self.time();
        apply_events(self.s, &mut self.pdata, &mut self.next_event, t)?;
        let nq = self.s.plant.nq();
        match self.s.sim.loop_kind {
            // Stage 1 of the next RK4 step: its u is what the sample records.
            LoopKind::Continuous => {
                let Self { s, pdata, cdata, r, x, rk, u, sat, .. } = self;
                closed_loop_rate(*s, pdata, cdata, r, u, sat, t, x, rk.k1_mut())
            }
            LoopKind::Sampled => {
                let Self { s, cdata, r, x, state, rate, u, sat, io, .. } = self;
                let (q, qd) = x.split_at(nq);
                let (q, qd) = io.measure(q, qd);
                let rs = r.at(s.reference, t);
                let status = s.controller.compute(cdata, t, q, qd, rs, state, u, rate);
                if status == StepStatus::Ok {
                    io.actuate(s.sim, u, sat);
                    Ok(())
                } else {
                    Err(status_error(s.controller, cdata, t, status, q, qd, r, u))
                }
            }
        }
    }

    /// Integrates from the current sample to the next; call after [`Self::sample`].
    #[inline(always)]
    pub fn advance(&mut self) -> Result<(), SimError> {
        let s = self.s;
        let nq = s.plant.nq();
        let t = self.time();
        let dt = s.sim.dt;
        match s.sim.loop_kind {
            LoopKind::Continuous => {
                let Self { pdata, cdata, r, x, rk, u, sat, .. } = self;
                // Closures inlined too, so that the AVX2 build of the run covers them.
                rk.step(x, t, dt, true, #[inline(always)] |t, x, dx| closed_loop_rate(s, pdata, cdata, r, u, sat, t, x, dx))?;
                s.controller.put_back(&mut x[2 * nq..]);
                check_state(t + dt, &x[..nq], &x[nq..2 * nq])?;
                check_adaptive_state(t + dt, &x[2 * nq..])?;
            }
            LoopKind::Sampled => {
                if control::advance_state(s.controller, &mut self.state, &self.rate, s.sim.control_period) != StepStatus::Ok {
                    let bad = self.rate.iter().position(|y| !y.is_finite()).unwrap_or(0);
                    return Err(SimError { time: t, signal: format!("state_rate{}", bad + 1), reason: "is not finite: the controller's adaptive state diverged".into() });
                }
                for j in 0..s.sim.substeps() {
                    let ts = t + j as f64 * dt;
                    if j > 0 {
                        apply_events(s, &mut self.pdata, &mut self.next_event, ts)?;
                    }
                    let Self { pdata, x, rk, u, .. } = self;
                    let u: &[f64] = u;
                    rk.step(x, ts, dt, false, #[inline(always)] |t, x, dx| {
                        let (q, qd) = x.split_at(nq);
                        let (dq, dqd) = dx.split_at_mut(nq);
                        dq.copy_from_slice(qd);
                        if s.plant.forward_dynamics(pdata, t, q, qd, u, dqd) {
                            Ok(())
                        } else {
                            Err(dynamics_error(s.plant, pdata, t, q, qd, u))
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

/// dX/dt of the continuous loop at (t, X = [q, q̇, x_c]): u from the
/// controller at the stage's state (clipped at the torque limits), q̈ from the
/// plant, ẋ_c from the controller.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn closed_loop_rate<P: Plant, C: Controller>(
    s: Setup<'_, P, C>,
    pdata: &mut P::Data,
    cdata: &mut C::Data,
    r: &mut RefBuf,
    u: &mut [f64],
    sat: &mut [bool],
    t: f64,
    x: &[f64],
    dx: &mut [f64],
) -> Result<(), SimError> {
    let nq = s.plant.nq();
    let (q, rest) = x.split_at(nq);
    let (qd, xc) = rest.split_at(nq);
    let (dq, drest) = dx.split_at_mut(nq);
    let (dqd, dxc) = drest.split_at_mut(nq);
    let rs = r.at(s.reference, t);
    let status = s.controller.compute(cdata, t, q, qd, rs, xc, u, dxc);
    if status != StepStatus::Ok {
        return Err(status_error(s.controller, cdata, t, status, q, qd, r, u));
    }
    s.sim.saturate(u, sat);
    dq.copy_from_slice(qd);
    if !s.plant.forward_dynamics(pdata, t, q, qd, u, dqd) {
        return Err(dynamics_error(s.plant, pdata, t, q, qd, u));
    }
    Ok(())
}

/// Applies every event due at time t (events sorted; `next` is the first not yet applied).
#[inline(always)]
fn apply_events<P: Plant, C: Controller>(s: Setup<'_, P, C>, pdata: &mut P::Data, next: &mut usize, t: f64) -> Result<(), SimError> {
    while *next < s.events.len() && t >= s.events[*next].t - EVENT_SLACK {
        let ev = &s.events[*next];
        // Checked on the same data when the experiment was built; kept as an error, not a panic.
        s.plant
            .set_param(pdata, ev.param, ev.value)
            .map_err(|e| SimError { time: t, signal: format!("event {:?}", ev.param), reason: e.to_string() })?;
        *next += 1;
    }
    Ok(())
}

/// The first non-finite entry of each named signal, in order.
fn first_non_finite(signals: &[(&str, &[f64])]) -> Option<(String, f64)> {
    signals.iter().find_map(|(name, v)| v.iter().position(|x| !x.is_finite()).map(|i| (format!("{name}{}", i + 1), v[i])))
}

/// The error for a failed controller evaluation at time t.
#[cold]
#[allow(clippy::too_many_arguments)]
fn status_error<C: Controller>(c: &C, d: &C::Data, t: f64, status: StepStatus, q: &[f64], qd: &[f64], r: &RefBuf, u: &[f64]) -> SimError {
    if let Some((signal, reason)) = c.explain(d, status) {
        return SimError { time: t, signal, reason };
    }
    let (signal, reason) = match status {
        StepStatus::NonFiniteInput => match first_non_finite(&[("q", q), ("qd", qd)]) {
            Some((sig, v)) => (sig, format!("is not finite ({v}): the closed loop diverged")),
            None => match first_non_finite(&[("q_ref", &r.q), ("qd_ref", &r.qd), ("qdd_ref", &r.qdd)]) {
                Some((sig, v)) => (sig, format!("is not finite ({v}): the reference is not defined here")),
                None => ("input".into(), "is not finite".into()),
            },
        },
        StepStatus::NonFiniteTorque => match first_non_finite(&[("u", u)]) {
            Some((sig, v)) => (sig, format!("is not finite ({v})")),
            None => ("u".into(), "is not finite".into()),
        },
        other => ("controller".into(), format!("step failed ({other:?})")),
    };
    SimError { time: t, signal, reason }
}

fn check_state(t: f64, q: &[f64], qd: &[f64]) -> Result<(), SimError> {
    match first_non_finite(&[("q", q), ("qd", qd)]) {
        Some((signal, v)) => Err(SimError { time: t, signal, reason: format!("is not finite ({v}): the closed loop diverged") }),
        None => Ok(()),
    }
}

/// The continuous loop's adaptive state x_c, after each step (one branch-free sum).
#[inline(always)]
fn check_adaptive_state(t: f64, xc: &[f64]) -> Result<(), SimError> {
    if nnadapt_core::lanes::all_finite(xc) {
        return Ok(());
    }
    let i = xc.iter().position(|x| !x.is_finite()).unwrap_or(0);
    Err(SimError { time: t, signal: format!("state{}", i + 1), reason: format!("is not finite ({}): the controller's adaptive state diverged", xc[i]) })
}

/// Why the plant's forward dynamics failed at (t, q, q̇, u): M(q) not positive definite
/// (checked, so said only when true), or else what grew without bound.
#[cold]
fn dynamics_error<P: Plant>(plant: &P, d: &mut P::Data, t: f64, q: &[f64], qd: &[f64], u: &[f64]) -> SimError {
    let n = plant.nq();
    let mut m = vec![0.0; n * n];
    plant.mass_matrix(d, q, &mut m);
    let pd = m.iter().all(|x| x.is_finite()) && nalgebra::DMatrix::from_row_slice(n, n, &m).cholesky().is_some();
    if !pd {
        return SimError { time: t, signal: "M(q)".into(), reason: "is not positive definite at this q: the plant model is broken".into() };
    }
    diverged(t, q, qd, u)
}

/// The closed loop diverged: names the largest torque or velocity (what grew) and its value.
#[cold]
fn diverged(t: f64, q: &[f64], qd: &[f64], u: &[f64]) -> SimError {
    if let Some((signal, v)) = first_non_finite(&[("u", u), ("qd", qd), ("q", q)]) {
        return SimError { time: t, signal, reason: format!("is not finite ({v}): the closed loop diverged") };
    }
    let (iu, umax) = u.iter().enumerate().map(|(i, x)| (i, x.abs())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let (iv, vmax) = qd.iter().enumerate().map(|(i, x)| (i, x.abs())).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let (signal, what) = if umax >= 1e3 * vmax.max(1.0) { (format!("u{}", iu + 1), format!("reached {umax:.3e} N·m")) } else { (format!("qd{}", iv + 1), format!("reached {vmax:.3e} rad/s")) };
    SimError { time: t, signal, reason: format!("{what}: the closed loop diverged (a dt too large for a light joint does this; sim.dt = \"auto\" picks one)") }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    /// The AVX2/FMA build of the loop and the baseline x86-64 build agree to
    /// ≤ 1e-12 relative (the rule is agreement, not bit-identity; nothing is contracted, and
    /// the explicit `mul_add`s are one IEEE operation on either build).
    #[test]
    fn instruction_sets_agree() {
        // Both builds of every loop in one frame: more stack than a test thread has unoptimised.
        std::thread::Builder::new().stack_size(64 << 20).spawn(instruction_sets_agree_body).unwrap().join().unwrap();
    }

    fn instruction_sets_agree_body() {
        if !nnadapt_core::cpu::has_avx2_fma() {
            eprintln!("instruction_sets_agree: skipped, this CPU has no AVX2/FMA to compare with");
            return;
        }
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3c.toml")).unwrap();
        for kind in ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"] {
            let mut sets = vec!["sim.horizon=25.0".to_string()]; // past the payload change at 20 s
            if kind != "nn_adaptive" {
                sets.push(format!("controller={{kind = \"{kind}\"}}"));
            }
            let exp = Scenario::from_toml(&text, &sets, "3c").unwrap().build().unwrap();
            let (wide, base) = with_setup!(&exp, |s| (run_setup(s, true).unwrap(), run_inline(s, true, None).unwrap().remove(0).unwrap()));
            let (a, b) = (wide.trace.unwrap().data, base.trace.unwrap().data);
            let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1.0)).fold(0.0, f64::max);
            assert!(worst <= 1e-12, "{kind}: AVX2 and baseline builds differ by {worst:e} (relative)");
        }
    }
}
