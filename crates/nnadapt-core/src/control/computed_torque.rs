//! Computed torque (inverse dynamics) control with the nominal model:
//! u = M̂(q)(q̈_r + K_d ė + K_p e) + ĉ(q, q̇) + ĝ(q), e = q_r − q.
//!
//! With the exact model on the nominal plant the error obeys
//! ë + K_d ė + K_p e = 0 per joint (a linear, decoupled closed loop).

use super::nominal::NominalModel;
use crate::plant::{RigidData, RigidModel};
use super::{check_gains, inputs_finite, torque_status, Controller, RefSample};
use crate::error::{ConfigError, StepStatus};

/// `[controller]` with `kind = "computed_torque"`.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct ComputedTorqueConfig {
    /// K_i = [k_p, k_d] per joint; [16, 8] each on the paper's arm, [ω², 2ζω] on a chain (control/derived.rs).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gains: Option<Vec<[f64; 2]>>,
    pub model: NominalModel,
}

impl ComputedTorqueConfig {
    pub fn resolve(&mut self, nq: usize, plant: &RigidModel, scale: Option<&super::derived::ArmScale>) {
        self.gains.get_or_insert_with(|| scale.map_or_else(|| super::default_gains(nq), |s| s.accel_gains()));
        self.model.resolve(plant);
    }
}

#[derive(Debug, Clone)]
pub struct ComputedTorque {
    gains: Vec<[f64; 2]>,
    model: RigidModel,
}

/// The commanded acceleration of the last `compute` and the nominal model's buffers.
#[derive(Debug, Clone)]
pub struct ComputedTorqueData {
    pub a: Vec<f64>,
    model: RigidData,
}

impl ComputedTorque {
    pub fn build(nq: usize, c: &ComputedTorqueConfig, plant: &RigidModel) -> Result<Self, ConfigError> {
        let mut c = c.clone();
        c.resolve(nq, plant, None);
        let gains = c.gains.unwrap_or_default();
        check_gains("gains", &gains, nq)?;
        Ok(Self { gains, model: c.model.build(plant)? })
    }
}

impl Controller for ComputedTorque {
    type Data = ComputedTorqueData;

    fn nq(&self) -> usize {
        self.gains.len()
    }
    fn state_len(&self) -> usize {
        0
    }
    fn make_data(&self) -> ComputedTorqueData {
        ComputedTorqueData { a: vec![0.0; self.gains.len()], model: self.model.make_data() }
    }
    fn initial_state(&self, _state: &mut [f64]) {}

    #[inline(always)]
    fn compute(&self, d: &mut ComputedTorqueData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, _state: &[f64], u: &mut [f64], _rate: &mut [f64]) -> StepStatus {
        if !inputs_finite(q, qd, r) {
            return StepStatus::NonFiniteInput;
        }
        for (i, [kp, kd]) in self.gains.iter().enumerate() {
            d.a[i] = r.qdd[i] + kd * (r.qd[i] - qd[i]) + kp * (r.q[i] - q[i]);
        }
        self.model.inverse_dynamics(&mut d.model, q, qd, &d.a, u);
        torque_status(u)
    }
}

super::controller_kind!(ComputedTorqueConfig => ComputedTorque);
