//! Run metrics, accumulated online at every control sample.

use std::collections::BTreeMap;

use nnadapt_core::control::{Observable, Summary};
use nnadapt_core::real::{Mask, Real};
use serde::Serialize;

/// Summary of one run; per-joint metrics have one entry per joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// RMS of the position error e = q_r − q over the whole run \[rad\].
    pub rms_e: Vec<f64>,
    /// max |e| over the whole run \[rad\].
    pub max_abs_e: Vec<f64>,
    /// RMS of e over the last `metrics_window` seconds (5 s by default) \[rad\].
    pub rms_e_last5: Vec<f64>,
    /// max |e| over the last `metrics_window` seconds \[rad\].
    pub max_abs_e_last5: Vec<f64>,
    /// max |u| over the run \[N·m\].
    pub max_abs_u: Vec<f64>,
    /// The time from which every |e_i| stays below `metrics.threshold` to the
    /// end of the run; `None` if the last sample is above it \[s\].
    pub settle_time: Option<f64>,
    /// The same, counted from the last event (the payload change); `None`
    /// without events or if the run ends above the threshold \[s\].
    pub recovery_time: Option<f64>,
    /// The controller's own metrics from its observables (`final_<name>`,
    /// `max_<name>`, or a named minimum), one entry per observable value.
    #[serde(flatten)]
    pub controller: BTreeMap<String, Vec<f64>>,
    /// Whether the controller's own bounds (Theorem 1 for `nn_adaptive`) held at every sample.
    pub bounds_held: bool,
    /// Per joint: the fraction of samples whose commanded torque was beyond `actuators.torque_limit`.
    pub saturation_fraction: Vec<f64>,
    /// Per joint: how far q went past its position limits at most (0: never) \[rad or m\].
    pub max_abs_q_over_limit: Vec<f64>,
    /// Per joint: whether |q̇| ever exceeded the joint's velocity limit.
    pub velocity_limit_exceeded: Vec<bool>,
    /// Whether every joint's RMS error over the last window is at most `metrics.threshold`.
    pub tracking: bool,
    /// The run in words: "tracking", or "not tracking: joint 2 last-5-s RMS 1.9 rad > 0.05" (with
    /// the saturation when the torques hit their limits).
    pub verdict: String,
    /// Number of control samples the metrics were taken over.
    pub nsamples: usize,
    /// The end effector's errors, on a chain with a frame (`[metrics] frame`, a cartesian reference).
    #[serde(flatten)]
    pub task: Option<crate::task_space::TaskMetrics>,
}

impl Metrics {
    /// A controller-specific metric by name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.controller.get(name).map(Vec::as_slice)
    }

    /// As a JSON object (the format of `metrics.json`).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("metrics always serialise")
    }
}

#[derive(Debug, Clone, Copy)]
struct JointStats<R> {
    sum_sq: R,
    sum_sq_last: R,
    max_abs_e: R,
    max_abs_e_last: R,
    max_abs_u: R,
}

/// Running sums behind [`Metrics`]: of one run (R = f64), or of a pack's runs in lanes
/// (R = [`F64x4`](nnadapt_core::real::F64x4)), lane k with exactly the values of run k alone.
#[derive(Debug, Clone)]
pub(crate) struct Accumulator<R: Real = f64> {
    window_start: f64,
    window: f64,
    threshold: f64,
    /// Per lane: the time of the last event of its run.
    last_event: Vec<Option<f64>>,
    n: usize,
    n_last: usize,
    joints: Vec<JointStats<R>>,
    bounds_held: R::Mask,
    /// Time of the first sample of the current run of samples below the threshold (NaN: none).
    ok_since: R,
    /// Per observable value: its summary, the last value and the running extreme.
    modes: Vec<Summary>,
    last: Vec<R>,
    extreme: Vec<R>,
    observables: Vec<(Observable, usize)>,
    position_limits: Vec<(f64, f64)>,
    velocity_limit: Vec<f64>,
    /// Per joint, the number of saturated samples (an integer, exact in f64).
    saturated: Vec<R>,
    over: Vec<R>,
    too_fast: Vec<R::Mask>,
}

impl<R: Real> Accumulator<R> {
    /// `observables` with their lengths; `last_event` per lane, the time of the last event in its run.
    pub fn new(nq: usize, window_start: f64, window: f64, threshold: f64, last_event: Vec<Option<f64>>, observables: &[Observable]) -> Self {
        let observables: Vec<(Observable, usize)> = observables.iter().map(|o| (*o, o.len(nq))).collect();
        let modes: Vec<Summary> = observables.iter().flat_map(|(o, n)| std::iter::repeat_n(o.summary, *n)).collect();
        let extreme = modes.iter().map(|m| R::splat(if matches!(m, Summary::Min(_)) { f64::INFINITY } else { f64::NEG_INFINITY })).collect();
        let (zero, yes) = (R::splat(0.0), R::splat(0.0).le(R::splat(0.0)));
        Self {
            window_start,
            window,
            threshold,
            last_event,
            n: 0,
            n_last: 0,
            joints: vec![JointStats { sum_sq: zero, sum_sq_last: zero, max_abs_e: zero, max_abs_e_last: zero, max_abs_u: zero }; nq],
            bounds_held: yes,
            ok_since: R::splat(f64::NAN),
            last: vec![zero; modes.len()],
            modes,
            extreme,
            observables,
            position_limits: vec![(f64::NEG_INFINITY, f64::INFINITY); nq],
            velocity_limit: vec![f64::INFINITY; nq],
            saturated: vec![zero; nq],
            over: vec![zero; nq],
            too_fast: vec![!yes; nq],
        }
    }

    /// The joints' position ranges and speed limits, for the limit metrics.
    pub fn with_limits(mut self, position: &[(f64, f64)], velocity: &[f64]) -> Self {
        self.position_limits = position.to_vec();
        self.velocity_limit = velocity.to_vec();
        self
    }

    /// One sample's limit checks: position and speed, and which commands were saturated
    /// (`saturated[LANES·i + k]`: joint i of lane k).
    #[inline(always)]
    pub fn add_limits(&mut self, q: &[R], qd: &[R], saturated: &[bool]) {
        for i in 0..q.len() {
            let (lo, hi) = self.position_limits[i];
            self.over[i] = self.over[i].max(q[i] - R::splat(hi)).max(R::splat(lo) - q[i]);
            self.too_fast[i] = self.too_fast[i] | qd[i].abs().gt(R::splat(self.velocity_limit[i]));
            self.saturated[i] += R::from_fn(|k| saturated[R::LANES * i + k] as u8 as f64);
        }
    }

    /// One sample: position errors e_i, torques u_i, the observables and whether the bounds held.
    #[inline(always)]
    pub fn add(&mut self, t: f64, e: &[R], u: &[R], obs: &[R], bounds_ok: R::Mask) {
        self.n += 1;
        let last = t >= self.window_start;
        if last {
            self.n_last += 1;
        }
        let threshold = R::splat(self.threshold);
        let mut settled = R::splat(0.0).le(R::splat(0.0));
        for (i, j) in self.joints.iter_mut().enumerate() {
            let (e, u) = (e[i], u[i]);
            let e2 = e * e;
            j.sum_sq += e2;
            j.max_abs_e = j.max_abs_e.max(e.abs());
            if last {
                j.sum_sq_last += e2;
                j.max_abs_e_last = j.max_abs_e_last.max(e.abs());
            }
            j.max_abs_u = j.max_abs_u.max(u.abs());
            settled = settled & e.abs().lt(threshold);
        }
        // Since the first sample of the current run of settled samples: kept, or t, or none.
        let since = R::select(self.ok_since.is_finite(), self.ok_since, R::splat(t));
        self.ok_since = R::select(settled, since, R::splat(f64::NAN));
        for (k, m) in self.modes.iter().enumerate() {
            match m {
                Summary::None => {}
                Summary::Final => self.last[k] = obs[k],
                Summary::FinalMax => {
                    self.last[k] = obs[k];
                    self.extreme[k] = self.extreme[k].max(obs[k]);
                }
                Summary::Min(_) => self.extreme[k] = self.extreme[k].min(obs[k]),
            }
        }
        self.bounds_held = self.bounds_held & bounds_ok;
    }

    /// Lane k's sums alone.
    pub fn lane(&self, k: usize) -> Accumulator<f64> {
        let l = |v: &[R]| v.iter().map(|x| x.lane(k)).collect::<Vec<f64>>();
        Accumulator {
            window_start: self.window_start,
            window: self.window,
            threshold: self.threshold,
            last_event: vec![self.last_event[k]],
            n: self.n,
            n_last: self.n_last,
            joints: self
                .joints
                .iter()
                .map(|j| JointStats { sum_sq: j.sum_sq.lane(k), sum_sq_last: j.sum_sq_last.lane(k), max_abs_e: j.max_abs_e.lane(k), max_abs_e_last: j.max_abs_e_last.lane(k), max_abs_u: j.max_abs_u.lane(k) })
                .collect(),
            bounds_held: self.bounds_held.test(k),
            ok_since: self.ok_since.lane(k),
            modes: self.modes.clone(),
            last: l(&self.last),
            extreme: l(&self.extreme),
            observables: self.observables.clone(),
            position_limits: self.position_limits.clone(),
            velocity_limit: self.velocity_limit.clone(),
            saturated: l(&self.saturated),
            over: l(&self.over),
            too_fast: self.too_fast.iter().map(|m| m.test(k)).collect(),
        }
    }
}

impl Accumulator<f64> {
    pub fn finish(self) -> Metrics {
        let n = self.n.max(1) as f64;
        let ok_since = (!self.ok_since.is_nan()).then_some(self.ok_since);
        let nl = self.n_last.max(1) as f64;
        let col = |f: &dyn Fn(&JointStats<f64>) -> f64| self.joints.iter().map(f).collect::<Vec<f64>>();
        let mut controller = BTreeMap::new();
        let mut at = 0;
        for (o, len) in &self.observables {
            let (last, ext) = (self.last[at..at + len].to_vec(), self.extreme[at..at + len].to_vec());
            match o.summary {
                Summary::None => {}
                Summary::Final => {
                    controller.insert(format!("final_{}", o.name), last);
                }
                Summary::FinalMax => {
                    controller.insert(format!("final_{}", o.name), last);
                    controller.insert(format!("max_{}", o.name), ext);
                }
                Summary::Min(name) => {
                    controller.insert(name.to_string(), ext);
                }
            }
            at += len;
        }
        let rms_last = col(&|j| (j.sum_sq_last / nl).sqrt());
        let (worst, worst_rms) = rms_last.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        let tracking = rms_last.iter().all(|e| *e <= self.threshold);
        let mut verdict = if tracking {
            "tracking".to_string()
        } else {
            format!("not tracking: joint {} last-{}-s RMS {worst_rms:.3} rad > {}", worst + 1, self.window, self.threshold)
        };
        let saturation: Vec<f64> = self.saturated.iter().map(|&k| k / n).collect();
        let (js, smax) = saturation.iter().copied().enumerate().fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if smax >= 0.01 {
            verdict += &format!("; saturated {:.0} % of the time (joint {})", 100.0 * smax, js + 1);
        }
        let (jo, omax) = self.over.iter().copied().enumerate().fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if omax > 0.0 {
            verdict += &format!("; joint {} {omax:.3} past its position limit", jo + 1);
        }
        if let Some(j) = self.too_fast.iter().position(|&b| b) {
            verdict += &format!("; joint {} over its velocity limit", j + 1);
        }
        Metrics {
            rms_e: col(&|j| (j.sum_sq / n).sqrt()),
            max_abs_e: col(&|j| j.max_abs_e),
            rms_e_last5: rms_last,
            max_abs_e_last5: col(&|j| j.max_abs_e_last),
            max_abs_u: col(&|j| j.max_abs_u),
            settle_time: ok_since,
            recovery_time: match (ok_since, self.last_event[0]) {
                (Some(ok), Some(ev)) => Some((ok - ev).max(0.0)),
                _ => None,
            },
            controller,
            bounds_held: self.bounds_held,
            saturation_fraction: saturation,
            max_abs_q_over_limit: self.over.clone(),
            velocity_limit_exceeded: self.too_fast.clone(),
            tracking,
            verdict,
            nsamples: self.n,
            task: None,
        }
    }
}
