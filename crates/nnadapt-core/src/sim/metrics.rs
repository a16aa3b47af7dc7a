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

/// Running sums behind [`Metrics`].
#[derive(Debug, Clone)]
pub(crate) struct Accumulator {
    window_start: f64,
    n: usize,
    n_last: usize,
    sum_sq: Vec<f64>,
    sum_sq_last: Vec<f64>,
    m: Metrics,
}

impl Accumulator {
    pub fn new(nq: usize, window_start: f64) -> Self {
        let z = || vec![0.0; nq];
        Self {
            window_start,
            n: 0,
            n_last: 0,
            sum_sq: z(),
            sum_sq_last: z(),
            m: Metrics {
                rms_e: z(),
                max_abs_e: z(),
                rms_e_last5: z(),
                max_abs_e_last5: z(),
                max_abs_u: z(),
                final_theta_f_norm: z(),
                final_theta_g_norm: z(),
                max_theta_f_norm: z(),
                max_theta_g_norm: z(),
                theta_g_min: vec![f64::INFINITY; nq],
                g_hat_min: vec![f64::INFINITY; nq],
                bounds_held: true,
                nsamples: 0,
            },
        }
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
        let m = &mut self.m;
        for i in 0..e.len() {
            let e2 = e[i] * e[i];
            self.sum_sq[i] += e2;
            m.max_abs_e[i] = m.max_abs_e[i].max(e[i].abs());
            if last {
                self.sum_sq_last[i] += e2;
                m.max_abs_e_last5[i] = m.max_abs_e_last5[i].max(e[i].abs());
            }
            m.max_abs_u[i] = m.max_abs_u[i].max(u[i].abs());
            m.final_theta_f_norm[i] = nf[i];
            m.final_theta_g_norm[i] = ng[i];
            m.max_theta_f_norm[i] = m.max_theta_f_norm[i].max(nf[i]);
            m.max_theta_g_norm[i] = m.max_theta_g_norm[i].max(ng[i]);
            m.theta_g_min[i] = m.theta_g_min[i].min(gmin[i]);
            m.g_hat_min[i] = m.g_hat_min[i].min(g_hat[i]);
        }
        m.bounds_held &= bounds_ok;
    }

    pub fn finish(mut self) -> Metrics {
        let n = self.n.max(1) as f64;
        let nl = self.n_last.max(1) as f64;
        for i in 0..self.sum_sq.len() {
            self.m.rms_e[i] = (self.sum_sq[i] / n).sqrt();
            self.m.rms_e_last5[i] = (self.sum_sq_last[i] / nl).sqrt();
        }
        self.m.nsamples = self.n;
        self.m
    }
}
