//! Run metrics, accumulated online at every control sample.

use std::collections::BTreeMap;

use nnadapt_core::control::{Observable, Summary};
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

#[derive(Debug, Clone, Copy, Default)]
struct JointStats {
    sum_sq: f64,
    sum_sq_last: f64,
    max_abs_e: f64,
    max_abs_e_last: f64,
    max_abs_u: f64,
}

/// Running sums behind [`Metrics`].
#[derive(Debug, Clone)]
pub(crate) struct Accumulator {
    window_start: f64,
    window: f64,
    threshold: f64,
    last_event: Option<f64>,
    n: usize,
    n_last: usize,
    joints: Vec<JointStats>,
    bounds_held: bool,
    /// Time of the first sample of the current run of samples below the threshold.
    ok_since: Option<f64>,
    /// Per observable value: its summary, the last value and the running extreme.
    modes: Vec<Summary>,
    last: Vec<f64>,
    extreme: Vec<f64>,
    observables: Vec<(Observable, usize)>,
    position_limits: Vec<(f64, f64)>,
    velocity_limit: Vec<f64>,
    saturated: Vec<usize>,
    over: Vec<f64>,
    too_fast: Vec<bool>,
}

impl Accumulator {
    /// `observables` with their lengths; `last_event` the time of the last event in the run.
    pub fn new(nq: usize, window_start: f64, window: f64, threshold: f64, last_event: Option<f64>, observables: &[Observable]) -> Self {
        let observables: Vec<(Observable, usize)> = observables.iter().map(|o| (*o, o.len(nq))).collect();
        let modes: Vec<Summary> = observables.iter().flat_map(|(o, n)| std::iter::repeat_n(o.summary, *n)).collect();
        let extreme = modes.iter().map(|m| if matches!(m, Summary::Min(_)) { f64::INFINITY } else { f64::NEG_INFINITY }).collect();
        Self {
            window_start,
            window,
            threshold,
            last_event,
            n: 0,
            n_last: 0,
            joints: vec![JointStats::default(); nq],
            bounds_held: true,
            ok_since: None,
            last: vec![0.0; modes.len()],
            modes,
            extreme,
            observables,
            position_limits: vec![(f64::NEG_INFINITY, f64::INFINITY); nq],
            velocity_limit: vec![f64::INFINITY; nq],
            saturated: vec![0; nq],
            over: vec![0.0; nq],
            too_fast: vec![false; nq],
        }
    }

    /// The joints' position ranges and speed limits, for the limit metrics.
    pub fn with_limits(mut self, position: &[(f64, f64)], velocity: &[f64]) -> Self {
        self.position_limits = position.to_vec();
        self.velocity_limit = velocity.to_vec();
        self
    }

    /// One sample's limit checks: position and speed, and which commands were saturated.
    #[inline(always)]
    pub fn add_limits(&mut self, q: &[f64], qd: &[f64], saturated: &[bool]) {
        for i in 0..q.len() {
            let (lo, hi) = self.position_limits[i];
            self.over[i] = self.over[i].max(q[i] - hi).max(lo - q[i]);
            self.too_fast[i] |= qd[i].abs() > self.velocity_limit[i];
            self.saturated[i] += saturated[i] as usize;
        }
    }

    /// One sample: position errors e_i, torques u_i, the observables and whether the bounds held.
    #[inline(always)]
    pub fn add(&mut self, t: f64, e: &[f64], u: &[f64], obs: &[f64], bounds_ok: bool) {
        self.n += 1;
        let last = t >= self.window_start;
        if last {
            self.n_last += 1;
        }
        let mut settled = true;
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
            settled &= e.abs() < self.threshold;
        }
        self.ok_since = if settled { self.ok_since.or(Some(t)) } else { None };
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
        self.bounds_held &= bounds_ok;
    }

    pub fn finish(self) -> Metrics {
        let n = self.n.max(1) as f64;
        let nl = self.n_last.max(1) as f64;
        let col = |f: &dyn Fn(&JointStats) -> f64| self.joints.iter().map(f).collect::<Vec<f64>>();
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
        let saturation: Vec<f64> = self.saturated.iter().map(|&k| k as f64 / n).collect();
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
            settle_time: self.ok_since,
            recovery_time: match (self.ok_since, self.last_event) {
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
