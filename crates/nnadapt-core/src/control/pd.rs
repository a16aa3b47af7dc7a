//! PD control with optional gravity compensation:
//! u = K_p e + K_d ė (+ ĝ(q) from the nominal model), e = q_r − q.
//!
//! On a regulation task without compensation the arm settles where
//! K_p (q_r − q*) = g(q*) (the torque balances gravity); with exact
//! compensation at q* = q_r.

use super::nominal::NominalModel;
use crate::plant::{RigidData, RigidModel};
use super::{check_gains, inputs_finite, torque_status, Controller, RefSample};
use crate::error::{ConfigError, StepStatus};

/// `[controller]` with `kind = "pd"`.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct PdConfig {
    /// K_i = [k_p, k_d] per joint; the paper's [16, 8] on its arm, [ω² M_ii, 2ζω M_ii] on a chain (control/derived.rs).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gains: Option<Vec<[f64; 2]>>,
    /// Add ĝ(q) of the nominal model; off on the paper's arm, on for a chain by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gravity_compensation: Option<bool>,
    /// The nominal arm (used only with gravity compensation).
    pub model: NominalModel,
}

impl PdConfig {
    pub fn resolve(&mut self, nq: usize, plant: &RigidModel, scale: Option<&super::derived::ArmScale>) {
        self.gains.get_or_insert_with(|| scale.map_or_else(|| super::default_gains(nq), |s| s.torque_gains()));
        self.gravity_compensation.get_or_insert(scale.is_some());
        self.model.resolve(plant);
    }
}

#[derive(Debug, Clone)]
pub struct Pd {
    gains: Vec<[f64; 2]>,
    /// The nominal arm when gravity is compensated.
    gravity: Option<RigidModel>,
}

/// ĝ(q) of the last `compute` and the nominal model's buffers.
#[derive(Debug, Clone)]
pub struct PdData {
    pub g: Vec<f64>,
    model: Option<RigidData>,
}

impl Pd {
    pub fn build(nq: usize, c: &PdConfig, plant: &RigidModel) -> Result<Self, ConfigError> {
        let mut c = c.clone();
        c.resolve(nq, plant, None);
        let gains = c.gains.unwrap_or_default();
        check_gains("gains", &gains, nq)?;
        let gravity = if c.gravity_compensation == Some(true) { Some(c.model.build(plant)?) } else { None };
        Ok(Self { gains, gravity })
    }
}

impl Controller for Pd {
    type Data = PdData;

    fn nq(&self) -> usize {
        self.gains.len()
    }
    fn state_len(&self) -> usize {
        0
    }
    fn make_data(&self) -> PdData {
        PdData { g: vec![0.0; self.gains.len()], model: self.gravity.as_ref().map(RigidModel::make_data) }
    }
    fn initial_state(&self, _state: &mut [f64]) {}

    #[inline(always)]
    fn compute(&self, d: &mut PdData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, _state: &[f64], u: &mut [f64], _rate: &mut [f64]) -> StepStatus {
        if !inputs_finite(q, qd, r) {
            return StepStatus::NonFiniteInput;
        }
        match (&self.gravity, &mut d.model) {
            (Some(model), Some(md)) => model.gravity(md, q, &mut d.g),
            _ => d.g.fill(0.0),
        }
        for (i, [kp, kd]) in self.gains.iter().enumerate() {
            u[i] = kp * (r.q[i] - q[i]) + kd * (r.qd[i] - qd[i]) + d.g[i];
        }
        torque_status(u)
    }
}

super::controller_kind!(PdConfig => Pd);
