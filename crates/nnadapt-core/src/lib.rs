//! # nnadapt-core
//!
//! Neural-network adaptive state feedback for robot manipulators, after
//! Debbache, Bennia and Goléa (2007): a per-joint RBF network estimates f_i
//! and the diagonal g_ii of M⁻¹, the control law divides by ĝ_ii, and
//! Lyapunov-based update laws with projection keep the weights bounded.
//!
//! Models and algorithms only — plants ([`plant::Plant`]), RBF networks, the
//! controllers ([`control::Controller`]: the paper's and four classic
//! baselines), the Lyapunov solver. No I/O, no threads; serde derives only
//! with the optional `serde` feature (which `nnadapt-sim` turns on). The
//! closed loop, scenarios, metrics and batches are in `nnadapt-sim`.
//!
//! ```
//! use nnadapt_core::control::{step, Controller, ComputedTorque, ComputedTorqueConfig, RefSample};
//! use nnadapt_core::plant::{RigidModel, TwoLinkArm};
//! let arm = RigidModel::TwoLink(TwoLinkArm::default());
//! let ctl = ComputedTorque::build(2, &ComputedTorqueConfig::default(), &arm).unwrap();
//! let mut data = ctl.make_data();
//! let (q, qd, zero) = ([0.1, -0.2], [0.0, 0.0], [0.0, 0.0]);
//! let mut tau = [0.0; 2];
//! let r = RefSample { q: &zero, qd: &zero, qdd: &zero };
//! let status = step(&ctl, &mut data, 0.0, &q, &qd, r, &mut [], &mut [], 1e-3, &mut tau);
//! assert!(status.is_ok() && tau.iter().all(|u| u.is_finite()));
//! ```
//!
//! ## Paper ↔ code glossary
//!
//! | paper | code | shape |
//! |---|---|---|
//! | q, q̇, q̈ | `q`, `qd`, `qdd` | (nq) |
//! | q_r, q̇_r, q̈_r | `q_ref`, `qd_ref`, `qdd_ref` | (nq) |
//! | e_i = [q_ri − q_i, q̇_ri − q̇_i] | `e_pos` (first entry), `s` = b_iᵀP_ie_i | (nq) |
//! | Θ_f, Θ_g | `theta_f`, `theta_g` (joints back to back) | (nf), (ng) |
//! | φ_i(q, q̇), ψ_i(q) | `phi`, `psi` | per joint |
//! | γ1, γ2 ; f_M, g_m, g_M | `gamma_f`, `gamma_g` ; `f_max`, `g_min`, `g_max` | scalars |
//! | K_i ; P_i, Q_i | `gains` ; `p_lyap`, `q_lyap` | \[2\], 2 × 2 per joint |
//! | u | `tau` | (nq) |

pub mod control;
pub mod cpu;
pub mod error;
pub mod fastmath;
pub mod lanes;
pub mod lyap;
pub mod nn;
pub mod plant;
pub mod real;
pub mod reference;
#[cfg(feature = "serde")]
pub mod tagged;
#[cfg(test)]
mod test_rng;

pub use error::{ConfigError, StepStatus};
