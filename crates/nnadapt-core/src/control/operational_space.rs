//! Operational-space control (Khatib 1987; docs/method.md §9.5) with the
//! nominal model, as a baseline for task-space references:
//!
//!   u = Jᵀ Λ (ẍ_r + K_d ė_x + K_p e_x − J̇q̇) + ĉ + ĝ + (I − Jᵀ J̄ᵀ) τ_posture,
//!   Λ = (J M̂⁻¹ Jᵀ + λ² I)⁻¹,  J̄ = M̂⁻¹ Jᵀ Λ,  τ_posture = M̂ (q̈_r + k_d ė + k_p e),
//!
//! with J the frame's world-aligned Jacobian (task rows: position, then the
//! orientation unless `orientation = false`; the two-link arm's plane x–z),
//! e_x = (p_r − p, log(R_r Rᵀ)), ė_x = ẋ_r − J q̇. The task reference is the
//! frame at the joint reference: x_r = FK(q_r), ẋ_r = J(q_r) q̇_r,
//! ẍ_r = J(q_r) q̈_r + J̇q̇(q_r, q̇_r). With the exact model, λ = 0 and a
//! Jacobian of full row rank, the task error obeys ë_x + K_d ė_x + K_p e_x = 0
//! (the angular rows in ω), and the posture acts in the nullspace only.

use super::nominal::NominalModel;
use super::{inputs_finite, torque_status, Controller, RefSample};
use crate::error::{ConfigError, StepStatus};
use crate::plant::chain::spatial::log_rotation;
use crate::plant::{cholesky_solve_in_place, FrameAxes, RigidData, RigidModel};

/// `[controller]` with `kind = "operational_space"`.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct OperationalSpaceConfig {
    /// The controlled frame: by default a cartesian reference's frame, else the link of the last joint.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub frame: Option<String>,
    /// Task gains [k_p, k_d] (default [ω², 2ζω], control/derived.rs).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gains: Option<[f64; 2]>,
    /// Posture gains [k_p, k_d] in the nullspace (default the task's).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub posture_gains: Option<[f64; 2]>,
    /// Control the orientation too (6 task rows) or the position only (3); default true on chains.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub orientation: Option<bool>,
    /// λ: damping of the task-space inertia near singular poses.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub damping: Option<f64>,
    pub model: NominalModel,
}

impl OperationalSpaceConfig {
    pub fn resolve(&mut self, _nq: usize, plant: &RigidModel, _scale: Option<&super::derived::ArmScale>) {
        let w = super::derived::OMEGA;
        let g = *self.gains.get_or_insert([w * w, 2.0 * super::derived::ZETA * w]);
        self.posture_gains.get_or_insert(g);
        self.damping.get_or_insert(1e-6);
        self.frame.get_or_insert_with(|| plant.end_frame());
        self.orientation.get_or_insert(matches!(plant, RigidModel::Chain(_)));
        self.model.resolve(plant);
    }
}

#[derive(Debug, Clone)]
pub struct OperationalSpace {
    nq: usize,
    frame: usize,
    /// The task rows of the 6-row Jacobian.
    rows: Vec<usize>,
    gains: [f64; 2],
    posture_gains: [f64; 2],
    damping: f64,
    model: RigidModel,
}

/// Buffers of one evaluation, and whether the task-space inertia was singular.
#[derive(Debug, Clone)]
pub struct OperationalSpaceData {
    model: RigidData,
    jac: Vec<f64>,
    jac_r: Vec<f64>,
    m: Vec<f64>,
    mf: Vec<f64>,
    /// M⁻¹ Jᵀ (nq × m, column k contiguous).
    y: Vec<f64>,
    a: Vec<f64>,
    af: Vec<f64>,
    f: Vec<f64>,
    tau0: Vec<f64>,
    z: Vec<f64>,
    bias: Vec<f64>,
    /// The task error e_x of the last evaluation (m).
    pub e: Vec<f64>,
    singular: bool,
}

impl OperationalSpace {
    pub fn build(nq: usize, c: &OperationalSpaceConfig, plant: &RigidModel) -> Result<Self, ConfigError> {
        let mut c = c.clone();
        c.resolve(nq, plant, None);
        let model = c.model.build(plant)?;
        let name = c.frame.unwrap_or_default();
        let frame = model.frame_index(&name).ok_or_else(|| ConfigError::new("frame", format!("no frame is named '{name}' (frames: {})", model.frame_names().join(", "))))?;
        // A frame no joint moves has J = 0 at every q (a revolute joint always turns what it moves).
        let mut jac = vec![0.0; 6 * nq];
        let _ = model.frame_jacobian(&mut model.make_data(), &vec![0.0; nq], frame, FrameAxes::WorldAligned, &mut jac);
        if jac.iter().all(|x| *x == 0.0) {
            return Err(ConfigError::new("frame", format!("'{name}' is fixed to the base: no joint moves it (frames: {})", model.frame_names().join(", "))));
        }
        for (key, [kp, kd]) in [("gains", c.gains.unwrap_or_default()), ("posture_gains", c.posture_gains.unwrap_or_default())] {
            if !(kp.is_finite() && kd.is_finite() && kp >= 0.0 && kd >= 0.0) {
                return Err(ConfigError::new(key, format!("expected finite gains >= 0, got [{kp}, {kd}]")));
            }
        }
        let damping = c.damping.unwrap_or_default();
        if !(damping.is_finite() && damping >= 0.0) {
            return Err(ConfigError::new("damping", format!("expected a finite value >= 0, got {damping}")));
        }
        let rows = match (&model, c.orientation.unwrap_or(true)) {
            (RigidModel::TwoLink(_), true) => return Err(ConfigError::new("orientation", "the two-link arm moves in the x–z plane: its task is the position there (orientation = false)")),
            (RigidModel::TwoLink(_), false) => vec![0, 2],
            (RigidModel::Chain(_), true) => (0..6).collect(),
            (RigidModel::Chain(_), false) => vec![0, 1, 2],
        };
        if rows.len() > nq {
            return Err(ConfigError::new("orientation", format!("{} task rows need at least as many joints, the arm has {nq} (orientation = false controls the position only)", rows.len())));
        }
        Ok(Self { nq, frame, rows, gains: c.gains.unwrap_or_default(), posture_gains: c.posture_gains.unwrap_or_default(), damping, model })
    }

    /// The frame's pose error and twist at (q, q̇) against (q_r, q̇_r): writes the commanded
    /// task acceleration ẍ_r + K_d ė_x + K_p e_x − J̇q̇ (6 rows) into `acc`, the Jacobian at q into d.jac.
    fn task_acceleration(&self, d: &mut OperationalSpaceData, q: &[f64], qd: &[f64], r: RefSample<'_>, acc: &mut [f64; 6]) {
        let (n, f, m) = (self.nq, self.frame, &self.model);
        let (rot_r, p_r) = m.frame_pose(&mut d.model, r.q, f);
        m.frame_jacobian(&mut d.model, r.q, f, FrameAxes::WorldAligned, &mut d.jac_r);
        let bias_r = m.frame_acceleration_bias(&mut d.model, r.q, r.qd, f, FrameAxes::WorldAligned);
        let (rot, p) = m.frame_pose(&mut d.model, q, f);
        m.frame_jacobian(&mut d.model, q, f, FrameAxes::WorldAligned, &mut d.jac);
        let bias = m.frame_acceleration_bias(&mut d.model, q, qd, f, FrameAxes::WorldAligned);
        let ep = p_r - p;
        let eo = log_rotation(&(rot_r * rot.transpose()));
        let e: [f64; 6] = [ep.x, ep.y, ep.z, eo.x, eo.y, eo.z];
        let [kp, kd] = self.gains;
        for k in 0..6 {
            let row = |j: &[f64], v: &[f64]| (0..n).map(|i| j[k * n + i] * v[i]).sum::<f64>();
            let (xd_r, xdd_r, xd) = (row(&d.jac_r, r.qd), row(&d.jac_r, r.qdd) + bias_r[k], row(&d.jac, qd));
            acc[k] = xdd_r + kd * (xd_r - xd) + kp * e[k] - bias[k];
        }
        for (j, &k) in self.rows.iter().enumerate() {
            d.e[j] = e[k];
        }
    }
}

impl Controller for OperationalSpace {
    type Data = OperationalSpaceData;

    fn nq(&self) -> usize {
        self.nq
    }
    fn state_len(&self) -> usize {
        0
    }
    fn make_data(&self) -> OperationalSpaceData {
        let (n, m) = (self.nq, self.rows.len());
        OperationalSpaceData {
            model: self.model.make_data(),
            jac: vec![0.0; 6 * n],
            jac_r: vec![0.0; 6 * n],
            m: vec![0.0; n * n],
            mf: vec![0.0; n * n],
            y: vec![0.0; n * m],
            a: vec![0.0; m * m],
            af: vec![0.0; m * m],
            f: vec![0.0; m],
            tau0: vec![0.0; n],
            z: vec![0.0; n],
            bias: vec![0.0; n],
            e: vec![0.0; m],
            singular: false,
        }
    }
    fn initial_state(&self, _state: &mut [f64]) {}

    fn compute(&self, d: &mut OperationalSpaceData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, _state: &[f64], u: &mut [f64], _rate: &mut [f64]) -> StepStatus {
        if !inputs_finite(q, qd, r) {
            return StepStatus::NonFiniteInput;
        }
        let (n, m) = (self.nq, self.rows.len());
        let mut acc = [0.0; 6];
        self.task_acceleration(d, q, qd, r, &mut acc);
        self.model.mass_matrix(&mut d.model, q, &mut d.m);
        // Y = M⁻¹ Jᵀ, column by column.
        d.singular = false;
        for (j, &k) in self.rows.iter().enumerate() {
            d.mf.copy_from_slice(&d.m);
            let col = &mut d.y[j * n..(j + 1) * n];
            col.copy_from_slice(&d.jac[k * n..(k + 1) * n]);
            d.singular |= !cholesky_solve_in_place(&mut d.mf, n, col);
        }
        // A = J M⁻¹ Jᵀ + λ² I.
        for (a, &ka) in self.rows.iter().enumerate() {
            for b in 0..m {
                let jrow = &d.jac[ka * n..(ka + 1) * n];
                d.a[a * m + b] = (0..n).map(|i| jrow[i] * d.y[b * n + i]).sum::<f64>() + if a == b { self.damping * self.damping } else { 0.0 };
            }
        }
        // The posture torque τ0 = M (q̈_r + k_d ė + k_p e), then its task part J̄ᵀ τ0 = Λ Yᵀ τ0.
        let [kp, kd] = self.posture_gains;
        for i in 0..n {
            d.z[i] = r.qdd[i] + kd * (r.qd[i] - qd[i]) + kp * (r.q[i] - q[i]);
        }
        for i in 0..n {
            d.tau0[i] = (0..n).map(|j| d.m[i * n + j] * d.z[j]).sum();
        }
        // F = Λ (a_x − Yᵀ τ0): the task force, with the posture's task part taken out.
        for (j, &k) in self.rows.iter().enumerate() {
            d.f[j] = acc[k] - (0..n).map(|i| d.y[j * n + i] * d.tau0[i]).sum::<f64>();
        }
        d.af.copy_from_slice(&d.a);
        d.singular |= !cholesky_solve_in_place(&mut d.af, m, &mut d.f);
        if d.singular {
            return StepStatus::NonFiniteTorque;
        }
        // u = Jᵀ F + τ0 + ĉ + ĝ  (= Jᵀ Λ a_x + ĉ + ĝ + (I − Jᵀ J̄ᵀ) τ0).
        d.z.fill(0.0);
        self.model.inverse_dynamics(&mut d.model, q, qd, &d.z, &mut d.bias);
        for i in 0..n {
            u[i] = d.tau0[i] + d.bias[i] + self.rows.iter().enumerate().map(|(j, &k)| d.jac[k * n + i] * d.f[j]).sum::<f64>();
        }
        torque_status(u)
    }

    fn explain(&self, d: &OperationalSpaceData, status: StepStatus) -> Option<(String, String)> {
        (status == StepStatus::NonFiniteTorque && d.singular).then(|| {
            ("Lambda".to_string(), "the task-space inertia J M⁻¹ Jᵀ + λ² I is not positive definite: the arm is at a singular pose for this task (a larger damping, or orientation = false)".to_string())
        })
    }
}

super::controller_kind!(OperationalSpaceConfig => OperationalSpace);
