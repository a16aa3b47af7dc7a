//! Run metrics, accumulated online at every control sample.

use serde::Serialize;

/// Summary of one run; every vector has one entry per joint.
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
    /// |θ_fi| and |θ_gi| at the end of the run.
    pub final_theta_f_norm: Vec<f64>,
    pub final_theta_g_norm: Vec<f64>,
    /// max over the run of |θ_fi| and |θ_gi|.
    pub max_theta_f_norm: Vec<f64>,
    pub max_theta_g_norm: Vec<f64>,
    /// The smallest element of θ_gi ever.
    pub theta_g_min: Vec<f64>,
    /// The smallest ĝ_i = θ_giᵀψ_i ever.
    pub g_hat_min: Vec<f64>,
    /// Whether every Theorem-1 weight bound held at every sample.
    pub bounds_held: bool,
    /// Number of control samples the metrics were taken over.
    pub nsamples: usize,
}

/// Running sums behind [`Metrics`], per joint in one record (one bounds
/// check per joint and sample, not one per statistic).
#[derive(Debug, Clone)]
pub(crate) struct Accumulator {
    window_start: f64,
    n: usize,
    n_last: usize,
    joints: Vec<JointStats>,
    bounds_held: bool,
}

#[derive(Debug, Clone, Copy)]
struct JointStats {
    sum_sq: f64,
    sum_sq_last: f64,
    max_abs_e: f64,
    max_abs_e_last: f64,
    max_abs_u: f64,
    final_nf: f64,
    final_ng: f64,
    max_nf: f64,
    max_ng: f64,
    theta_g_min: f64,
    g_hat_min: f64,
}

impl Accumulator {
    pub fn new(nq: usize, window_start: f64) -> Self {
        let z = JointStats {
            sum_sq: 0.0,
            sum_sq_last: 0.0,
            max_abs_e: 0.0,
            max_abs_e_last: 0.0,
            max_abs_u: 0.0,
            final_nf: 0.0,
            final_ng: 0.0,
            max_nf: 0.0,
            max_ng: 0.0,
            theta_g_min: f64::INFINITY,
            g_hat_min: f64::INFINITY,
        };
        Self { window_start, n: 0, n_last: 0, joints: vec![z; nq], bounds_held: true }
    }

    /// One sample, per joint i: e_i, u_i, ĝ_i, |θ_fi|, |θ_gi|, min θ_gi.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn add(&mut self, t: f64, e: &[f64], u: &[f64], g_hat: &[f64], nf: &[f64], ng: &[f64], gmin: &[f64], bounds_ok: bool) {
        self.n += 1;
        let last = t >= self.window_start;
        if last {
            self.n_last += 1;
        }
        for (i, j) in self.joints.iter_mut().enumerate() {
            let (e, u, g_hat, nf, ng, gmin) = (e[i], u[i], g_hat[i], nf[i], ng[i], gmin[i]);
            let e2 = e * e;
            j.sum_sq += e2;
            j.max_abs_e = j.max_abs_e.max(e.abs());
            if last {
                j.sum_sq_last += e2;
                j.max_abs_e_last = j.max_abs_e_last.max(e.abs());
            }
            j.max_abs_u = j.max_abs_u.max(u.abs());
            j.final_nf = nf;
            j.final_ng = ng;
            j.max_nf = j.max_nf.max(nf);
            j.max_ng = j.max_ng.max(ng);
            j.theta_g_min = j.theta_g_min.min(gmin);
            j.g_hat_min = j.g_hat_min.min(g_hat);
        }
        self.bounds_held &= bounds_ok;
    }

    pub fn finish(self) -> Metrics {
        let n = self.n.max(1) as f64;
        let nl = self.n_last.max(1) as f64;
        let col = |f: &dyn Fn(&JointStats) -> f64| self.joints.iter().map(f).collect::<Vec<f64>>();
        Metrics {
            rms_e: col(&|j| (j.sum_sq / n).sqrt()),
            max_abs_e: col(&|j| j.max_abs_e),
            rms_e_last5: col(&|j| (j.sum_sq_last / nl).sqrt()),
            max_abs_e_last5: col(&|j| j.max_abs_e_last),
            max_abs_u: col(&|j| j.max_abs_u),
            final_theta_f_norm: col(&|j| j.final_nf),
            final_theta_g_norm: col(&|j| j.final_ng),
            max_theta_f_norm: col(&|j| j.max_nf),
            max_theta_g_norm: col(&|j| j.max_ng),
            theta_g_min: col(&|j| j.theta_g_min),
            g_hat_min: col(&|j| j.g_hat_min),
            bounds_held: self.bounds_held,
            nsamples: self.n,
        }
    }
}
