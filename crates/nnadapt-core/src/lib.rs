//! # nnadapt-core
//!
//! Neural-network adaptive state feedback for robot manipulators, after
//! Debbache, Bennia and Goléa (2007): a per-joint RBF network estimates f_i
//! and the diagonal g_ii of M⁻¹, the control law divides by ĝ_ii, and
//! Lyapunov-based update laws with projection keep the weights bounded.
//!
//! No Python, no I/O: plants, networks, the controller, the Lyapunov solver,
//! integrators, scenarios, metrics and parallel batches.
//!
//! ```
//! use nnadapt_core::scenario::Scenario;
//! let sc = Scenario::from_toml("[sim]\nhorizon = 1.0\n[initial]\nq = [0.5, -0.5]\nqd = [2.0, 1.0]", &[], "demo").unwrap();
//! let exp = sc.build().unwrap();
//! let res = nnadapt_core::sim::run(&exp, false).unwrap();
//! assert!(res.metrics.bounds_held);
//! assert_eq!(res.metrics.rms_e.len(), 2);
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

pub mod batch;
pub mod control;
pub mod cpu;
pub mod error;
pub mod fastmath;
pub mod lanes;
pub mod lyap;
pub mod nn;
pub mod plant;
pub mod reference;
pub mod scenario;
pub mod sim;

pub use error::{ConfigError, Error, SimError, StepStatus};
