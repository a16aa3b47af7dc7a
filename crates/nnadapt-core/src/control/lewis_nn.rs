//! The two-layer neural-network controller of Lewis, Yeşildirek & Liu
//! ("Multilayer neural-net robot controller with guaranteed tracking
//! performance", IEEE TNN 7(2), 1996), Table I, with e = q_r − q:
//!
//!   r = ė + Λe,  x = [e, ė, q_r, q̇_r, q̈_r, 1] (5n + 1),
//!   u = Ŵᵀσ(V̂ᵀx) + K_v r − v,  v = −K_z (‖Ẑ‖_F + Z_M) r   (robustifying term),
//!   dŴ/dt = F σ̂ rᵀ − F σ̂′V̂ᵀx rᵀ − κ F ‖r‖ Ŵ,
//!   dV̂/dt = G x (σ̂′ᵀŴ r)ᵀ − κ G ‖r‖ V̂          (augmented / e-modification laws),
//!
//! with sigmoid hidden units, σ̂ = [σ(V̂ᵀx); 1] (a threshold unit for the
//! output layer), σ̂′ its Jacobian, Ẑ = diag(Ŵ, V̂), F = f·I, G = g·I.
//! State: Ŵ ((L+1) × n, row-major), then V̂ ((5n+1) × L, row-major).

use super::{check_positive_list, inputs_finite, torque_status, Controller, Observable, RefSample, Summary, Width};
use crate::error::{ConfigError, StepStatus};

/// `[controller]` with `kind = "lewis_nn"`.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct LewisNnConfig {
    /// Number of hidden sigmoid units L.
    pub hidden: usize,
    /// Λ, one value > 0 per joint; 5 each by default \[1/s\].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub lambda: Option<Vec<f64>>,
    /// K_v, one value > 0 per joint; 20 each by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub kv: Option<Vec<f64>>,
    /// F = f·I, the output layer's learning rate.
    pub f: f64,
    /// G = g·I, the hidden layer's learning rate.
    pub g: f64,
    /// κ of the e-modification terms.
    pub kappa: f64,
    /// K_z of the robustifying term.
    pub robust_gain: f64,
    /// Z_M, the assumed bound on the ideal weights' norm.
    pub z_max: f64,
    /// V̂(0) uniform in [−init_scale, init_scale]; Ŵ(0) = 0.
    pub init_scale: f64,
    /// Seed of V̂(0).
    pub seed: u64,
}

impl Default for LewisNnConfig {
    fn default() -> Self {
        Self { hidden: 10, lambda: None, kv: None, f: 10.0, g: 10.0, kappa: 0.1, robust_gain: 0.01, z_max: 10.0, init_scale: 0.1, seed: 0 }
    }
}

impl LewisNnConfig {
    pub fn resolve(&mut self, nq: usize, _scale: Option<&super::derived::ArmScale>) {
        self.lambda.get_or_insert_with(|| vec![5.0; nq]);
        self.kv.get_or_insert_with(|| vec![20.0; nq]);
    }
}

#[derive(Debug, Clone)]
pub struct LewisNn {
    nq: usize,
    hidden: usize,
    lambda: Vec<f64>,
    kv: Vec<f64>,
    f: f64,
    g: f64,
    kappa: f64,
    robust_gain: f64,
    z_max: f64,
    v0: Vec<f64>,
}

/// Buffers of one evaluation.
#[derive(Debug, Clone)]
pub struct LewisNnData {
    /// (5n + 1) network input x.
    pub x: Vec<f64>,
    /// (n) filtered error r.
    pub r: Vec<f64>,
    /// (L + 1) σ̂, and (L) z = V̂ᵀx, σ′ and σ̂′ᵀŴr.
    pub sigma: Vec<f64>,
    pub z: Vec<f64>,
    pub dsigma: Vec<f64>,
    pub back: Vec<f64>,
}

/// splitmix64: a small, well-known generator, so V̂(0) depends on the seed alone.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

impl LewisNn {
    pub fn build(nq: usize, c: &LewisNnConfig) -> Result<Self, ConfigError> {
        let mut c = c.clone();
        c.resolve(nq, None);
        if c.hidden == 0 || c.hidden > 10_000 {
            return Err(ConfigError::new("hidden", format!("expected 1 to 10000 hidden units, got {}", c.hidden)));
        }
        let lambda = c.lambda.unwrap_or_default();
        let kv = c.kv.unwrap_or_default();
        check_positive_list("lambda", &lambda, nq)?;
        check_positive_list("kv", &kv, nq)?;
        for (name, v) in [("f", c.f), ("g", c.g), ("kappa", c.kappa), ("robust_gain", c.robust_gain), ("z_max", c.z_max), ("init_scale", c.init_scale)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new(name, format!("expected a finite value >= 0, got {}", crate::error::num(v))));
            }
        }
        let nx = 5 * nq + 1;
        let mut s = c.seed;
        let v0 = (0..nx * c.hidden).map(|_| c.init_scale * (2.0 * splitmix(&mut s) - 1.0)).collect();
        Ok(Self { nq, hidden: c.hidden, lambda, kv, f: c.f, g: c.g, kappa: c.kappa, robust_gain: c.robust_gain, z_max: c.z_max, v0 })
    }

    fn nw(&self) -> usize {
        (self.hidden + 1) * self.nq
    }
}

static OBSERVABLES: [Observable; 2] = [
    Observable { name: "w_norm", width: Width::N(1), summary: Summary::FinalMax },
    Observable { name: "v_norm", width: Width::N(1), summary: Summary::FinalMax },
];

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

impl Controller for LewisNn {
    type Data = LewisNnData;

    fn nq(&self) -> usize {
        self.nq
    }
    fn state_len(&self) -> usize {
        self.nw() + self.v0.len()
    }
    fn make_data(&self) -> LewisNnData {
        let l = self.hidden;
        LewisNnData {
            x: vec![0.0; 5 * self.nq + 1],
            r: vec![0.0; self.nq],
            sigma: vec![0.0; l + 1],
            z: vec![0.0; l],
            dsigma: vec![0.0; l],
            back: vec![0.0; l],
        }
    }
    fn initial_state(&self, state: &mut [f64]) {
        let (w, v) = state.split_at_mut(self.nw());
        w.fill(0.0);
        v.copy_from_slice(&self.v0);
    }

    fn compute(&self, d: &mut LewisNnData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        if !inputs_finite(q, qd, r) {
            return StepStatus::NonFiniteInput;
        }
        let (n, l) = (self.nq, self.hidden);
        let (w, v) = state.split_at(self.nw());
        let (dw, dv) = rate.split_at_mut(self.nw());
        for i in 0..n {
            let (e, ed) = (r.q[i] - q[i], r.qd[i] - qd[i]);
            d.r[i] = ed + self.lambda[i] * e;
            for (k, val) in [e, ed, r.q[i], r.qd[i], r.qdd[i]].into_iter().enumerate() {
                d.x[k * n + i] = val;
            }
        }
        d.x[5 * n] = 1.0;
        // Hidden layer: z = V̂ᵀx, σ, σ′ = σ(1 − σ).
        d.z.fill(0.0);
        for (k, xk) in d.x.iter().enumerate() {
            for (zj, vkj) in d.z.iter_mut().zip(&v[k * l..(k + 1) * l]) {
                *zj += vkj * xk;
            }
        }
        for j in 0..l {
            let s = 1.0 / (1.0 + (-d.z[j]).exp());
            d.sigma[j] = s;
            d.dsigma[j] = s * (1.0 - s);
        }
        d.sigma[l] = 1.0;
        let rn = norm2(&d.r).sqrt();
        let zn = (norm2(w) + norm2(v)).sqrt();
        let kr = self.robust_gain * (zn + self.z_max);
        // u = Ŵᵀσ̂ + K_v r + K_z(‖Ẑ‖ + Z_M) r.
        for i in 0..n {
            let f_hat: f64 = (0..=l).map(|j| w[j * n + i] * d.sigma[j]).sum();
            u[i] = f_hat + (self.kv[i] + kr) * d.r[i];
        }
        // dŴ = F[(σ̂ − σ̂′z) rᵀ − κ‖r‖Ŵ].
        for j in 0..=l {
            let a = if j < l { d.sigma[j] - d.dsigma[j] * d.z[j] } else { 1.0 };
            for i in 0..n {
                dw[j * n + i] = self.f * (a * d.r[i] - self.kappa * rn * w[j * n + i]);
            }
        }
        // dV̂ = G[x (σ̂′ᵀŴr)ᵀ − κ‖r‖V̂].
        for j in 0..l {
            let wr: f64 = (0..n).map(|i| w[j * n + i] * d.r[i]).sum();
            d.back[j] = d.dsigma[j] * wr;
        }
        for (k, xk) in d.x.iter().enumerate() {
            for j in 0..l {
                dv[k * l + j] = self.g * (xk * d.back[j] - self.kappa * rn * v[k * l + j]);
            }
        }
        torque_status(u)
    }

    fn observables(&self) -> &'static [Observable] {
        &OBSERVABLES
    }

    fn observe(&self, _d: &LewisNnData, state: &[f64], out: &mut [f64]) -> bool {
        let (w, v) = state.split_at(self.nw());
        out[0] = norm2(w).sqrt();
        out[1] = norm2(v).sqrt();
        true
    }
}

super::controller_kind!(LewisNnConfig => LewisNn, no_plant);
