//! A rigid arm's model without the unmodelled terms: the two-link arm or a
//! chain. What the plant is built from at t = 0, and what a model-based
//! controller believes in (`[controller.model]`, control/nominal.rs).

use std::sync::Arc;

use super::chain::spatial::{M3, V3};
use super::{ChainData, ChainModel, FrameAxes, Plant, TwoLinkArm, TwoLinkPlant};

/// A rigid arm's model as a controller holds it: the plant's kind, without
/// the unmodelled terms.
#[derive(Debug, Clone)]
pub enum RigidModel {
    TwoLink(TwoLinkArm),
    Chain(Arc<ChainModel>),
}

/// Buffers of [`RigidModel`]'s algorithms.
#[derive(Debug, Clone)]
pub enum RigidData {
    TwoLink { m: [f64; 4], bias: [f64; 2] },
    Chain(Box<ChainData>),
}

impl RigidModel {
    pub fn nq(&self) -> usize {
        match self {
            RigidModel::TwoLink(_) => 2,
            RigidModel::Chain(c) => c.nq(),
        }
    }

    pub fn make_data(&self) -> RigidData {
        match self {
            RigidModel::TwoLink(_) => RigidData::TwoLink { m: [0.0; 4], bias: [0.0; 2] },
            RigidModel::Chain(c) => RigidData::Chain(Box::new(c.make_data())),
        }
    }

    /// M(q) (nq × nq, row-major) into `m`.
    pub fn mass_matrix(&self, d: &mut RigidData, q: &[f64], m: &mut [f64]) {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => arm.mass_matrix(q, m),
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.crba(d, q, m),
            _ => unreachable!("data made by another model"),
        }
    }

    /// c(q, q̇) + g(q) into `out`.
    pub fn bias(&self, d: &mut RigidData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => arm.bias(q, qd, out),
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.rnea(d, q, qd, None, true, out),
            _ => unreachable!("data made by another model"),
        }
    }

    /// q̈ = M⁻¹(τ − c − g) into `qdd` (ABA for chains); false if M is not
    /// positive definite or the result is not finite.
    pub fn forward_dynamics(&self, d: &mut RigidData, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> bool {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => {
                let p = TwoLinkPlant::nominal(*arm);
                p.forward_dynamics(&mut p.make_data(), 0.0, q, qd, tau, qdd)
            }
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.aba(d, q, qd, tau, qdd),
            _ => unreachable!("data made by another model"),
        }
    }

    /// Kinetic plus potential energy.
    pub fn energy(&self, d: &mut RigidData, q: &[f64], qd: &[f64]) -> f64 {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => {
                let p = TwoLinkPlant::nominal(*arm);
                p.energy(&mut p.make_data(), q, qd)
            }
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.energy(d, q, qd),
            _ => unreachable!("data made by another model"),
        }
    }

    /// The joints' names, in the order of q.
    pub fn joint_names(&self) -> Vec<String> {
        match self {
            RigidModel::TwoLink(_) => vec!["q1".into(), "q2".into()],
            RigidModel::Chain(c) => c.joint_names.clone(),
        }
    }

    /// M(q) a + c(q, q̇) + g(q) into `out`.
    #[inline(always)]
    pub fn inverse_dynamics(&self, d: &mut RigidData, q: &[f64], qd: &[f64], a: &[f64], out: &mut [f64]) {
        match (self, d) {
            (RigidModel::TwoLink(arm), RigidData::TwoLink { m, bias }) => {
                arm.mass_and_bias(q, qd, m, bias);
                out[0] = m[0] * a[0] + m[1] * a[1] + bias[0];
                out[1] = m[2] * a[0] + m[3] * a[1] + bias[1];
            }
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.rnea(d, q, qd, Some(a), true, out),
            _ => unreachable!("data made by another model"),
        }
    }

    /// g(q) into `out`.
    #[inline(always)]
    pub fn gravity(&self, d: &mut RigidData, q: &[f64], out: &mut [f64]) {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => arm.gravity_torques(q, out),
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.gravity(d, q, out),
            _ => unreachable!("data made by another model"),
        }
    }

    /// Number of parameters of the linear parametrisation (Slotine–Li): the
    /// two-link arm's 5 base parameters, or 10 inertial parameters per body.
    pub fn nparams(&self) -> usize {
        match self {
            RigidModel::TwoLink(_) => TwoLinkArm::NPARAMS,
            RigidModel::Chain(c) => 10 * c.nq(),
        }
    }

    /// The parameters p of the model ([`TwoLinkArm::base_params`] or [`ChainModel::params`]).
    pub fn params(&self) -> Vec<f64> {
        match self {
            RigidModel::TwoLink(arm) => arm.base_params().to_vec(),
            RigidModel::Chain(c) => {
                let mut p = vec![0.0; 10 * c.nq()];
                c.params(&c.make_data(), &mut p);
                p
            }
        }
    }

    /// Y (nq × nparams, row-major) with Y p = M(q) a + C(q, q̇) v + g(q), Ṁ − 2C skew.
    #[inline(always)]
    pub fn regressor(&self, d: &mut RigidData, q: &[f64], qd: &[f64], v: &[f64], a: &[f64], y: &mut [f64]) {
        match (self, d) {
            (RigidModel::TwoLink(_), _) => {
                let y: &mut [f64; 10] = y.try_into().expect("2 × 5 regressor");
                TwoLinkArm::regressor(q, qd, v, a, y)
            }
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.regressor(d, q, qd, v, a, true, y),
            _ => unreachable!("data made by another model"),
        }
    }

    /// The frames of [`Self::frame_pose`]: a chain's links, or the two-link arm's
    /// `base`, `link1` (the elbow, end of link 1) and `link2` (the end point of link 2).
    pub fn frame_names(&self) -> Vec<String> {
        match self {
            RigidModel::TwoLink(_) => TwoLinkArm::FRAMES.iter().map(|s| s.to_string()).collect(),
            RigidModel::Chain(c) => c.frame_names().map(str::to_string).collect(),
        }
    }

    /// The frame moved by the last joint (a chain's last actuated link; the two-link arm's `link2`):
    /// the default end effector.
    pub fn end_frame(&self) -> String {
        match self {
            RigidModel::TwoLink(_) => "link2".into(),
            RigidModel::Chain(c) => c.link_names.last().cloned().unwrap_or_default(),
        }
    }

    /// Each frame's parent frame, in the order of [`Self::frame_names`] (`None` for the root): the
    /// links' tree, for drawing the arm.
    pub fn frame_parents(&self) -> Vec<Option<usize>> {
        match self {
            RigidModel::TwoLink(_) => vec![None, Some(0), Some(1)],
            RigidModel::Chain(c) => c.sites.iter().map(|s| s.parent).collect(),
        }
    }

    pub fn frame_index(&self, name: &str) -> Option<usize> {
        match self {
            RigidModel::TwoLink(_) => TwoLinkArm::FRAMES.iter().position(|f| *f == name),
            RigidModel::Chain(c) => c.frame_index(name),
        }
    }

    /// World pose (rotation, origin) of frame `f` at q.
    pub fn frame_pose(&self, d: &mut RigidData, q: &[f64], f: usize) -> (M3, V3) {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => arm.frame_pose(q, f),
            (RigidModel::Chain(c), RigidData::Chain(d)) => {
                c.forward_kinematics(d, q);
                c.frame_pose(d, f)
            }
            _ => unreachable!("data made by another model"),
        }
    }

    /// The 6 × nq Jacobian of frame `f` (row-major, linear rows first) into `j`; returns the frame's
    /// world pose (computed on the way).
    pub fn frame_jacobian(&self, d: &mut RigidData, q: &[f64], f: usize, axes: FrameAxes, j: &mut [f64]) -> (M3, V3) {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => arm.frame_jacobian(q, f, axes, j),
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.frame_jacobian(d, q, f, axes, j),
            _ => unreachable!("data made by another model"),
        }
    }

    /// J̇q̇ of frame `f`: its classical acceleration (linear, angular) at q̈ = 0.
    pub fn frame_acceleration_bias(&self, d: &mut RigidData, q: &[f64], qd: &[f64], f: usize, axes: FrameAxes) -> [f64; 6] {
        match (self, d) {
            (RigidModel::TwoLink(arm), _) => arm.frame_acceleration_bias(q, qd, f, axes),
            (RigidModel::Chain(c), RigidData::Chain(d)) => c.frame_acceleration_bias(d, q, qd, f, axes),
            _ => unreachable!("data made by another model"),
        }
    }
}
