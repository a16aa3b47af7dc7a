//! The partitioned NN adaptive controller of SPEC §3–§4.
//!
//! Per joint i: u_i = (−θ_fiᵀφ_i + q̈_ri + K_i e_i) / (θ_giᵀψ_i)   (8)
//! with θ̇_fi = −γ1 s_i φ_i and θ̇_gi = −γ2 s_i u_i ψ_i, s_i = (b_iᵀ P_i e_i),
//! projected onto the weight bounds (10), (11), (13).
//!
//! [`NnAdaptive`] holds everything fixed for a run; [`NnAdaptiveData`] the
//! buffers; the adaptive state is X_c = [θ_f, θ_g] (all joints back to back).
//! [`compute`] allocates nothing.

use std::ops::Range;

use nalgebra::DMatrix;

use super::{projection, Controller, Observable, RefSample, Summary, Width};
use crate::error::{num, ConfigError, StepStatus};
use crate::lanes::dot_and_norm2;
use crate::lyap::solve_lyapunov;
use crate::nn::rbf::{Axis, RbfBank, RbfWorkspace, Signal};
pub use projection::ProjectionKind;

/// Validated-at-build settings of the controller (units: SI; see docs/scenarios.md).
#[derive(Debug, Clone, PartialEq)]
pub struct NnAdaptiveSettings {
    /// K_i = [k_p, k_d] per joint, eq. (8).
    pub gains: Vec<[f64; 2]>,
    /// Q_i (2 × 2, symmetric positive definite) per joint, eq. (12).
    pub q_lyap: Vec<[[f64; 2]; 2]>,
    /// γ1, γ2: learning rates of (10), (11).
    pub gamma_f: f64,
    pub gamma_g: f64,
    /// f_M, g_m, g_M: weight bounds (Assumption 3, eqs. 10, 11, 13).
    pub f_max: f64,
    pub g_min: f64,
    pub g_max: f64,
    pub projection: ProjectionKind,
    /// Initial weights, every element: θ_f(0), θ_g(0).
    pub theta_f0: f64,
    pub theta_g0: f64,
    /// +1: the laws of SPEC §4; −1: both laws with flipped sign (a sanity check).
    pub law_sign: f64,
    /// Inputs of each f_i and each g_ii network.
    pub f_inputs: Vec<Vec<Signal>>,
    pub g_inputs: Vec<Vec<Signal>>,
    /// RBF axes for position and velocity inputs, and whether networks are normalised.
    pub position_axis: Axis,
    pub velocity_axis: Axis,
    /// Axes for particular inputs, overriding the two above.
    pub input_axes: Vec<(Signal, Axis)>,
    pub normalized: bool,
}

/// The paper's controller: everything fixed for a run. Shared by reference across batch elements.
#[derive(Debug, Clone)]
pub struct NnAdaptive {
    nq: usize,
    /// Per joint, the constants of the law (8) and the adaptation laws ([`LawConsts`]).
    law: Vec<LawConsts>,
    p_lyap: Vec<[[f64; 2]; 2]>,
    f_max: f64,
    g_min: f64,
    g_max: f64,
    projection: ProjectionKind,
    theta_f0: f64,
    theta_g0: f64,
    /// Networks 0..nq are f_1..f_n, nq..2nq are g_11..g_nn.
    bank: RbfBank,
    /// Per joint, where its weights sit in the flat θ_f / θ_g vectors.
    f_ranges: Vec<Range<usize>>,
    g_ranges: Vec<Range<usize>>,
    /// Groups the norm bounds act on (per joint, or one stacked group).
    f_groups: Vec<Range<usize>>,
    g_groups: Vec<Range<usize>>,
    /// (F, G) when every joint has F f-weights and G g-weights.
    uniform: Option<(usize, usize)>,
}

/// Outputs of [`compute`], one entry per joint unless stated.
#[derive(Debug, Clone)]
pub struct ControlOutput {
    /// (nq) torque u of (8).
    pub tau: Vec<f64>,
    /// (nq) f̂_i = θ_fiᵀφ_i.
    pub f_hat: Vec<f64>,
    /// (nq) ĝ_i = θ_giᵀψ_i.
    pub g_hat: Vec<f64>,
    /// (nq) position error e_i1 = q_ri − q_i.
    pub e_pos: Vec<f64>,
    /// (nq) s_i = b_iᵀP_i e_i.
    pub s: Vec<f64>,
}

/// The buffers of one control loop.
#[derive(Debug, Clone)]
pub struct NnAdaptiveData {
    /// Written by `compute`.
    pub out: ControlOutput,
    pub ws: Workspace,
}

/// Private scratch buffers, made once.
#[derive(Debug, Clone)]
pub struct Workspace {
    x: Vec<f64>,
    rbf: RbfWorkspace,
    /// Per joint: |θ_fi|², |θ_gi|², θ_fi·θ̇_fi, θ_gi·θ̇_gi (before projection), for (10), (11).
    nf2: Vec<f64>,
    ng2: Vec<f64>,
    tyf: Vec<f64>,
    tyg: Vec<f64>,
}

fn positive(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(path, format!("expected a finite value > 0, got {}", num(v))))
    }
}

impl NnAdaptive {
    /// Validates the settings for `nq` joints, solves (12) per joint, builds the networks.
    pub fn build(nq: usize, s: &NnAdaptiveSettings) -> Result<Self, ConfigError> {
        for (name, len) in [
            ("gains", s.gains.len()),
            ("q_lyap", s.q_lyap.len()),
            ("f_inputs", s.f_inputs.len()),
            ("g_inputs", s.g_inputs.len()),
        ] {
            if len != nq {
                return Err(ConfigError::size(name, nq, len));
            }
        }
        if !(s.gamma_f.is_finite() && s.gamma_f >= 0.0) {
            return Err(ConfigError::new("gamma_f", format!("expected a finite value >= 0, got {}", num(s.gamma_f))));
        }
        if !(s.gamma_g.is_finite() && s.gamma_g >= 0.0) {
            return Err(ConfigError::new("gamma_g", format!("expected a finite value >= 0, got {}", num(s.gamma_g))));
        }
        positive("f_max", s.f_max)?;
        positive("g_min", s.g_min)?;
        positive("g_max", s.g_max)?;
        if s.g_min >= s.g_max {
            return Err(ConfigError::new(
                "g_min",
                format!("expected g_min < g_max, got g_min = {} and g_max = {}", s.g_min, s.g_max),
            ));
        }
        if s.law_sign != 1.0 && s.law_sign != -1.0 {
            return Err(ConfigError::new("law_sign", format!("expected 1 or -1, got {}", s.law_sign)));
        }
        s.position_axis.validate().map_err(|e| e.within("rbf.position"))?;
        s.velocity_axis.validate().map_err(|e| e.within("rbf.velocity"))?;

        let mut p_lyap = Vec::with_capacity(nq);
        let mut law = Vec::with_capacity(nq);
        for i in 0..nq {
            let [kp, kd] = s.gains[i];
            if !(kp.is_finite() && kd.is_finite()) {
                return Err(ConfigError::new(format!("gains[{i}]"), "expected finite gains"));
            }
            // A_c = A − bK with A = [[0,1],[0,0]], b = [0,1]ᵀ.
            let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -kp, -kd]);
            let qm = s.q_lyap[i];
            let q = DMatrix::from_row_slice(2, 2, &[qm[0][0], qm[0][1], qm[1][0], qm[1][1]]);
            let p = solve_lyapunov(&a, &q).map_err(|e| {
                let path = if e.message.contains("Hurwitz") { format!("gains[{i}]") } else { format!("q_lyap[{i}]") };
                ConfigError::new(path, format!("{} (K = [{kp}, {kd}])", e.message))
            })?;
            p_lyap.push([[p[(0, 0)], p[(0, 1)]], [p[(1, 0)], p[(1, 1)]]]);
            // s_i = p21 e1 + p22 e2 (the second row of P_i: b = [0, 1]ᵀ).
            law.push([kp, kd, p[(1, 0)], p[(1, 1)], -s.law_sign * s.gamma_f, -s.law_sign * s.gamma_g]);
        }

        let axis_of = |sig: Signal| match s.input_axes.iter().find(|(k, _)| *k == sig) {
            Some((_, a)) => a.clone(),
            None if matches!(sig, Signal::Q(_)) => s.position_axis.clone(),
            None => s.velocity_axis.clone(),
        };
        let mut nets = Vec::with_capacity(2 * nq);
        for (name, inputs) in [("f_inputs", &s.f_inputs), ("g_inputs", &s.g_inputs)] {
            for (i, list) in inputs.iter().enumerate() {
                if list.is_empty() {
                    return Err(ConfigError::new(format!("{name}[{i}]"), "expected at least one input signal"));
                }
                for sig in list {
                    if sig.index(nq) >= 2 * nq {
                        return Err(ConfigError::new(format!("{name}[{i}]"), format!("signal {} out of range", sig.name())));
                    }
                    if name == "g_inputs" && matches!(sig, Signal::Qd(_)) {
                        return Err(ConfigError::new(
                            format!("{name}[{i}]"),
                            format!("g_ii estimates (M⁻¹)_ii, which depends on q only; got {}", sig.name()),
                        ));
                    }
                }
                nets.push(list.iter().map(|&sig| (sig.index(nq), axis_of(sig))).collect::<Vec<_>>());
            }
        }
        // The bank names a network by its index; the scenario names it by its inputs' key.
        let bank = RbfBank::build(&nets, s.normalized).map_err(|e| {
            let k: Option<usize> = e.path.strip_prefix('[').and_then(|r| r.split(']').next()).and_then(|n| n.parse().ok());
            match k {
                Some(k) if k < nq => ConfigError::new(format!("f_inputs[{k}]"), e.message),
                Some(k) => ConfigError::new(format!("g_inputs[{}]", k - nq), e.message),
                None => e,
            }
        })?;

        let ranges = |first: usize| {
            let mut out = Vec::with_capacity(nq);
            let mut at = 0;
            for i in 0..nq {
                let n = bank.size(first + i);
                out.push(at..at + n);
                at += n;
            }
            out
        };
        let f_ranges = ranges(0);
        let g_ranges = ranges(nq);
        let nf = f_ranges.last().map_or(0, |r| r.end);
        let ng = g_ranges.last().map_or(0, |r| r.end);
        let (f_groups, g_groups) = match s.projection {
            ProjectionKind::Stacked => (vec![0..nf], vec![0..ng]),
            _ => (f_ranges.clone(), g_ranges.clone()),
        };

        // Initial weights must lie in the constraint set, which must have interior.
        if !s.theta_g0.is_finite() || s.theta_g0 < s.g_min {
            return Err(ConfigError::new(
                "theta_g0",
                format!("expected theta_g0 >= g_min = {} (eq. 13 keeps θ_g ≥ g_m), got {}", s.g_min, s.theta_g0),
            ));
        }
        if !s.theta_f0.is_finite() {
            return Err(ConfigError::new("theta_f0", format!("expected a finite value, got {}", num(s.theta_f0))));
        }
        match s.projection {
            ProjectionKind::Box => {
                if s.theta_g0 > s.g_max {
                    return Err(ConfigError::new("theta_g0", format!("expected theta_g0 <= g_max = {}, got {}", s.g_max, s.theta_g0)));
                }
                if s.theta_f0.abs() > s.f_max {
                    return Err(ConfigError::new("theta_f0", format!("expected |theta_f0| <= f_max = {}, got {}", s.f_max, s.theta_f0)));
                }
            }
            _ => {
                for g in &g_groups {
                    let n = (g.len() as f64).sqrt();
                    if s.g_min * n >= s.g_max {
                        return Err(ConfigError::new(
                            "g_max",
                            format!(
                                "the set θ_g ≥ g_min, |θ_g| ≤ g_max is empty or flat for {} weights: need g_max > g_min·√{} = {}, got {}",
                                g.len(), g.len(), s.g_min * n, s.g_max
                            ),
                        ));
                    }
                    if s.theta_g0 * n > s.g_max {
                        return Err(ConfigError::new(
                            "theta_g0",
                            format!("|θ_g(0)| = {} exceeds g_max = {}", s.theta_g0 * n, s.g_max),
                        ));
                    }
                }
                for g in &f_groups {
                    let n0 = s.theta_f0.abs() * (g.len() as f64).sqrt();
                    if n0 > s.f_max {
                        return Err(ConfigError::new("theta_f0", format!("|θ_f(0)| = {n0} exceeds f_max = {}", s.f_max)));
                    }
                }
            }
        }

        Ok(Self {
            nq,
            law,
            p_lyap,
            f_max: s.f_max,
            g_min: s.g_min,
            g_max: s.g_max,
            projection: s.projection,
            theta_f0: s.theta_f0,
            theta_g0: s.theta_g0,
            bank,
            uniform: {
                let (f, g) = (f_ranges[0].len(), g_ranges[0].len());
                (f_ranges.iter().all(|r| r.len() == f) && g_ranges.iter().all(|r| r.len() == g)).then_some((f, g))
            },
            f_ranges,
            g_ranges,
            f_groups,
            g_groups,
        })
    }

    pub fn nq(&self) -> usize {
        self.nq
    }
    /// Total number of θ_f weights (all joints).
    pub fn nf(&self) -> usize {
        self.f_ranges.last().map_or(0, |r| r.end)
    }
    /// Total number of θ_g weights (all joints).
    pub fn ng(&self) -> usize {
        self.g_ranges.last().map_or(0, |r| r.end)
    }
    pub fn f_range(&self, i: usize) -> Range<usize> {
        self.f_ranges[i].clone()
    }
    pub fn g_range(&self, i: usize) -> Range<usize> {
        self.g_ranges[i].clone()
    }
    /// P_i solving A_cᵢᵀP_i + P_iA_cᵢ = −Q_i (12).
    pub fn p_lyap(&self, i: usize) -> [[f64; 2]; 2] {
        self.p_lyap[i]
    }
    pub fn bank(&self) -> &RbfBank {
        &self.bank
    }
    pub fn bounds(&self) -> (f64, f64, f64) {
        (self.f_max, self.g_min, self.g_max)
    }
    pub fn projection(&self) -> ProjectionKind {
        self.projection
    }

    fn data(&self) -> NnAdaptiveData {
        let nq = self.nq;
        NnAdaptiveData {
            out: ControlOutput {
                tau: vec![0.0; nq],
                f_hat: vec![0.0; nq],
                g_hat: vec![0.0; nq],
                e_pos: vec![0.0; nq],
                s: vec![0.0; nq],
            },
            ws: Workspace {
                x: vec![0.0; 2 * nq],
                rbf: self.bank.make_workspace(),
                nf2: vec![0.0; nq],
                ng2: vec![0.0; nq],
                tyf: vec![0.0; nq],
                tyg: vec![0.0; nq],
            },
        }
    }

    /// Puts weights back onto the constraint set after an integration step.
    #[inline(always)]
    pub fn put_back(&self, theta_f: &mut [f64], theta_g: &mut [f64]) {
        use projection::*;
        match self.projection {
            ProjectionKind::Box => {
                box_put_back(theta_f, -self.f_max, self.f_max);
                box_put_back(theta_g, self.g_min, self.g_max);
            }
            _ => {
                for r in &self.f_groups {
                    ball_put_back(&mut theta_f[r.clone()], self.f_max);
                }
                for r in &self.g_groups {
                    ball_lower_put_back(&mut theta_g[r.clone()], self.g_min, self.g_max);
                }
            }
        }
    }

    /// Whether the weights satisfy Theorem 1's bounds for this reading, with
    /// relative slack `tol` for rounding. Allocates; see [`Self::weight_summary`].
    pub fn bounds_hold(&self, theta_f: &[f64], theta_g: &[f64], tol: f64) -> bool {
        let mut buf = vec![0.0; 3 * self.nq];
        let (nf, rest) = buf.split_at_mut(self.nq);
        let (ng, gmin) = rest.split_at_mut(self.nq);
        self.weight_summary(theta_f, theta_g, tol, nf, ng, gmin)
    }

    /// One pass over the weights: writes |θ_fi|, |θ_gi| and min θ_gi per joint,
    /// and returns whether Theorem 1's bounds hold for this reading (relative slack `tol`).
    #[inline(always)]
    pub fn weight_summary(&self, theta_f: &[f64], theta_g: &[f64], tol: f64, nf: &mut [f64], ng: &mut [f64], gmin: &mut [f64]) -> bool {
        let (fmax, gmax) = (self.f_max * (1.0 + tol), self.g_max * (1.0 + tol));
        let mut ok = true;
        let (mut sf, mut sg) = (0.0, 0.0);
        for i in 0..self.nq {
            let f = &theta_f[self.f_ranges[i].clone()];
            let g = &theta_g[self.g_ranges[i].clone()];
            let (f2, g2) = (crate::lanes::norm2(f), crate::lanes::norm2(g));
            nf[i] = f2.sqrt();
            ng[i] = g2.sqrt();
            gmin[i] = f64::INFINITY;
            for &v in g {
                gmin[i] = gmin[i].min(v);
            }
            ok &= gmin[i] >= self.g_min * (1.0 - tol);
            match self.projection {
                ProjectionKind::PerJoint => ok &= nf[i] <= fmax && ng[i] <= gmax,
                ProjectionKind::Box => {
                    ok &= f.iter().all(|t| t.abs() <= fmax) && g.iter().all(|&t| t <= gmax);
                }
                ProjectionKind::Stacked => {
                    sf += f2;
                    sg += g2;
                }
            }
        }
        if self.projection == ProjectionKind::Stacked {
            ok &= sf.sqrt() <= fmax && sg.sqrt() <= gmax;
        }
        ok
    }
}

/// A per-joint network size known at compile time ([`Const`]) or at run time
/// ([`Dyn`]): nalgebra's storage idea, so that [`compute`] — one algorithm —
/// is also compiled with fixed trip counts for the paper's networks (27, 9).
pub trait Dim: Copy {
    /// Joint i's weights in the flat vector (`ranges[i]` at run time).
    fn range(self, i: usize, ranges: &[Range<usize>]) -> Range<usize>;
}

/// N weights per joint, back to back.
#[derive(Debug, Clone, Copy)]
pub struct Const<const N: usize>;

/// Sizes from the model.
#[derive(Debug, Clone, Copy)]
pub struct Dyn;

impl<const N: usize> Dim for Const<N> {
    #[inline(always)]
    fn range(self, i: usize, _: &[Range<usize>]) -> Range<usize> {
        i * N..(i + 1) * N
    }
}

impl Dim for Dyn {
    #[inline(always)]
    fn range(self, i: usize, ranges: &[Range<usize>]) -> Range<usize> {
        ranges[i].clone()
    }
}

/// Evaluates the control law (8) and the projected adaptation laws at
/// weights (θ_f, θ_g) and measured state (q, q̇), without changing the
/// weights. Writes `out` and the projected rates (θ̇_f, θ̇_g). Real-time safe:
/// no allocation, no panics on finite or non-finite input, O(nq·(nf+ng)).
/// Networks of 27 and 9 weights on every joint (the paper's) take the
/// compile-time-sized instance.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn compute(
    m: &NnAdaptive,
    ws: &mut Workspace,
    theta_f: &[f64],
    theta_g: &[f64],
    q: &[f64],
    qd: &[f64],
    r: RefSample<'_>,
    out: &mut ControlOutput,
    dtheta_f: &mut [f64],
    dtheta_g: &mut [f64],
) -> StepStatus {
    if m.uniform == Some((27, 9)) {
        compute_with(m, Const::<27>, Const::<9>, ws, theta_f, theta_g, q, qd, r, out, dtheta_f, dtheta_g)
    } else {
        compute_with(m, Dyn, Dyn, ws, theta_f, theta_g, q, qd, r, out, dtheta_f, dtheta_g)
    }
}

/// [`compute`] with joint i's weights at `f.range(i)`, `g.range(i)`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn compute_with<F: Dim, G: Dim>(
    m: &NnAdaptive,
    f: F,
    g: G,
    ws: &mut Workspace,
    theta_f: &[f64],
    theta_g: &[f64],
    q: &[f64],
    qd: &[f64],
    r: RefSample<'_>,
    out: &mut ControlOutput,
    dtheta_f: &mut [f64],
    dtheta_g: &mut [f64],
) -> StepStatus {
    let nq = m.nq;
    let (q_ref, qd_ref, qdd_ref) = (r.q, r.qd, r.qdd);
    if !super::inputs_finite(q, qd, r) {
        return StepStatus::NonFiniteInput;
    }
    ws.x[..nq].copy_from_slice(&q[..nq]);
    ws.x[nq..].copy_from_slice(&qd[..nq]);
    m.bank.eval_factors(&ws.x, &mut ws.rbf);
    for i in 0..nq {
        let (fr, gr) = (f.range(i, &m.f_ranges), g.range(i, &m.g_ranges));
        let outs = [&mut out.tau[..], &mut out.f_hat, &mut out.g_hat, &mut out.e_pos, &mut out.s];
        let r = [q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i]];
        match joint(m, &ws.rbf, i, &theta_f[fr.clone()], &theta_g[gr.clone()], &mut dtheta_f[fr], &mut dtheta_g[gr], r, outs) {
            Ok([nf2, ng2, tyf, tyg]) => {
                ws.nf2[i] = nf2;
                ws.ng2[i] = ng2;
                ws.tyf[i] = tyf;
                ws.tyg[i] = tyg;
            }
            Err(status) => return status,
        }
    }
    let ranges = |i| (f.range(i, &m.f_ranges), g.range(i, &m.g_ranges));
    project_rates_with(m, ranges, [&ws.nf2, &ws.ng2, &ws.tyf, &ws.tyg], theta_f, theta_g, dtheta_f, dtheta_g);
    StepStatus::Ok
}

/// One joint's control law (8) and the factors of its unconstrained rates.
#[derive(Debug, Clone, Copy)]
struct JointLaw {
    u: f64,
    s: f64,
    /// θ̇_f = cf·φ, θ̇_g = cg·ψ before projection.
    cf: f64,
    cg: f64,
}

/// Joint i of [`compute`]: its activations
/// into (`phi`, `psi`), which are its rate buffers, f̂ and ĝ, the law (8)
/// into `outs` = (u, f̂, ĝ, e, s) at index i, and the unconstrained rates
/// scaled in place. `r` = (q_i, q̇_i, q_ri, q̇_ri, q̈_ri). Returns |θ_fi|²,
/// |θ_gi|², θ_fi·θ̇_fi and θ_gi·θ̇_gi for the projection.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn joint(
    m: &NnAdaptive,
    rbf: &RbfWorkspace,
    i: usize,
    theta_f: &[f64],
    theta_g: &[f64],
    phi: &mut [f64],
    psi: &mut [f64],
    r: [f64; 5],
    outs: [&mut [f64]; 5],
) -> Result<[f64; 4], StepStatus> {
    m.bank.eval_net(i, rbf, phi);
    m.bank.eval_net(m.nq + i, rbf, psi);
    let (f_hat, nf2) = dot_and_norm2(theta_f, phi);
    let (g_hat, ng2) = dot_and_norm2(theta_g, psi);
    joint_from_sums(&m.law[i], i, [f_hat, nf2, g_hat, ng2], phi, psi, r, outs)
}

/// [`joint`] once its activations are in (`phi`, `psi`) and `sums` =
/// (f̂ = θ_fi·φ, |θ_fi|², ĝ = θ_gi·ψ, |θ_gi|²) are known.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn joint_from_sums(
    law: &LawConsts,
    i: usize,
    [f_hat, nf2, g_hat, ng2]: [f64; 4],
    phi: &mut [f64],
    psi: &mut [f64],
    [q, qd, q_ref, qd_ref, qdd_ref]: [f64; 5],
    [tau, fh, gh, e_pos, s]: [&mut [f64]; 5],
) -> Result<[f64; 4], StepStatus> {
    fh[i] = f_hat;
    gh[i] = g_hat;
    let e1 = q_ref - q;
    let law = match joint_law(law, f_hat, g_hat, e1, qd_ref - qd, qdd_ref) {
        Ok(law) => law,
        Err((status, u)) => {
            tau[i] = u;
            return Err(status);
        }
    };
    tau[i] = law.u;
    e_pos[i] = e1;
    s[i] = law.s;
    for p in phi.iter_mut() {
        *p *= law.cf;
    }
    for p in psi.iter_mut() {
        *p *= law.cg;
    }
    // θ·θ̇ without another pass: θ_f·(cf φ) = cf f̂.
    Ok([nf2, ng2, law.cf * f_hat, law.cg * g_hat])
}

/// One joint's constants: [k_p, k_d, p21, p22, −sign·γ1, −sign·γ2] (gains of
/// (8), the second row of P_i, the signed learning rates), in one array so
/// that the law reads them without indirection.
type LawConsts = [f64; 6];

/// A joint's law from its network outputs and tracking error; on failure the
/// status and the torque value to report.
#[inline(always)]
fn joint_law(&[kp, kd, p21, p22, kf, kg]: &LawConsts, f_hat: f64, g_hat: f64, e1: f64, e2: f64, qdd_ref: f64) -> Result<JointLaw, (StepStatus, f64)> {
    if !(g_hat > 0.0) {
        return Err((StepStatus::GHatNotPositive, f64::NAN));
    }
    let u = (-f_hat + qdd_ref + kp * e1 + kd * e2) / g_hat; // (8)
    if !u.is_finite() {
        return Err((StepStatus::NonFiniteTorque, u));
    }
    let s = p21 * e1 + p22 * e2; // bᵀPe
    // Unconstrained laws (SPEC §4): θ̇_f = −γ1 s φ, θ̇_g = −γ2 s u ψ.
    Ok(JointLaw { u, s, cf: kf * s, cg: kg * s * u })
}

/// Projection (10), (11), (13) of the rates for the chosen reading, with the
/// per-joint |θ_fi|², |θ_gi|², θ_fi·θ̇_fi, θ_gi·θ̇_gi that [`compute`] found
/// on its way; joint i's weights at `ranges(i)` = (f range, g range).
#[inline(always)]
fn project_rates_with(
    m: &NnAdaptive,
    ranges: impl Fn(usize) -> (Range<usize>, Range<usize>),
    [nf2, ng2, tyf, tyg]: [&[f64]; 4],
    theta_f: &[f64],
    theta_g: &[f64],
    yf: &mut [f64],
    yg: &mut [f64],
) {
    use projection::*;
    match m.projection {
        ProjectionKind::Box => {
            box_rate(theta_f, yf, -m.f_max, m.f_max);
            box_rate(theta_g, yg, m.g_min, m.g_max);
        }
        ProjectionKind::PerJoint => {
            for i in 0..m.nq {
                let (fr, gr) = ranges(i);
                ball_rate_with(&theta_f[fr.clone()], &mut yf[fr], nf2[i], tyf[i], m.f_max);
                ball_rate_with(&theta_g[gr.clone()], &mut yg[gr], ng2[i], tyg[i], m.g_max);
            }
            // The lower bound last: it is what keeps ĝ > 0.
            lower_rate(theta_g, yg, m.g_min);
        }
        ProjectionKind::Stacked => {
            let sum = |v: &[f64]| v.iter().sum::<f64>();
            ball_rate_with(theta_f, yf, sum(nf2), sum(tyf), m.f_max);
            ball_rate_with(theta_g, yg, sum(ng2), sum(tyg), m.g_max);
            lower_rate(theta_g, yg, m.g_min);
        }
    }
}


/// Trace order: f̂_i, ĝ_i, |θ_fi|, |θ_gi|, min θ_gi, each per joint.
static OBSERVABLES: [Observable; 5] = [
    Observable { name: "f_hat", width: Width::PerJoint, summary: Summary::None },
    Observable { name: "g_hat", width: Width::PerJoint, summary: Summary::Min("g_hat_min") },
    Observable { name: "theta_f_norm", width: Width::PerJoint, summary: Summary::FinalMax },
    Observable { name: "theta_g_norm", width: Width::PerJoint, summary: Summary::FinalMax },
    Observable { name: "theta_g_min", width: Width::PerJoint, summary: Summary::Min("theta_g_min") },
];

impl Controller for NnAdaptive {
    type Data = NnAdaptiveData;

    fn nq(&self) -> usize {
        self.nq
    }

    fn state_len(&self) -> usize {
        self.nf() + self.ng()
    }

    fn make_data(&self) -> NnAdaptiveData {
        self.data()
    }

    fn initial_state(&self, state: &mut [f64]) {
        let (f, g) = state.split_at_mut(self.nf());
        f.fill(self.theta_f0);
        g.fill(self.theta_g0);
    }

    #[inline(always)]
    fn compute(&self, d: &mut NnAdaptiveData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        let (tf, tg) = state.split_at(self.nf());
        let (dtf, dtg) = rate.split_at_mut(self.nf());
        let status = compute(self, &mut d.ws, tf, tg, q, qd, r, &mut d.out, dtf, dtg);
        u.copy_from_slice(&d.out.tau);
        status
    }

    #[inline(always)]
    fn put_back(&self, state: &mut [f64]) {
        let (f, g) = state.split_at_mut(self.nf());
        NnAdaptive::put_back(self, f, g);
    }

    fn observables(&self) -> &'static [Observable] {
        &OBSERVABLES
    }

    #[inline(always)]
    fn observe(&self, d: &NnAdaptiveData, state: &[f64], out: &mut [f64]) -> bool {
        let nq = self.nq;
        let (tf, tg) = state.split_at(self.nf());
        let (fg, norms) = out.split_at_mut(2 * nq);
        fg[..nq].copy_from_slice(&d.out.f_hat);
        fg[nq..].copy_from_slice(&d.out.g_hat);
        let (nf, rest) = norms.split_at_mut(nq);
        let (ng, gmin) = rest.split_at_mut(nq);
        self.weight_summary(tf, tg, 1e-9, nf, ng, gmin)
    }

    fn explain(&self, d: &NnAdaptiveData, status: StepStatus) -> Option<(String, String)> {
        if status != StepStatus::GHatNotPositive {
            return None;
        }
        let i = d.out.g_hat.iter().position(|x| !(*x > 0.0)).unwrap_or(0);
        Some((format!("g_hat{}", i + 1), format!("= {} is not positive: the control law (8) divides by it", d.out.g_hat[i])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The paper's controller (SPEC §3–§4 defaults: (27, 9) weights per joint).
    fn paper() -> NnAdaptive {
        let pos = Axis { min: -PI, max: PI, centres: 3, width: 2.0 * PI / 3.0 };
        let vel = Axis { min: -2.0 * PI, max: 2.0 * PI, centres: 3, width: 4.0 * PI / 3.0 };
        let s = NnAdaptiveSettings {
            gains: vec![[16.0, 8.0]; 2],
            q_lyap: vec![[[100.0, 0.0], [0.0, 100.0]]; 2],
            gamma_f: 0.01,
            gamma_g: 0.001,
            f_max: 20.0,
            g_min: 0.5,
            g_max: 2.5,
            projection: ProjectionKind::PerJoint,
            theta_f0: 0.0,
            theta_g0: 0.5,
            law_sign: 1.0,
            f_inputs: vec![vec![Signal::Q(0), Signal::Q(1), Signal::Qd(0)], vec![Signal::Q(0), Signal::Q(1), Signal::Qd(1)]],
            g_inputs: vec![vec![Signal::Q(0), Signal::Q(1)]; 2],
            position_axis: pos,
            velocity_axis: vel,
            input_axes: vec![],
            normalized: true,
        };
        NnAdaptive::build(2, &s).unwrap()
    }

    /// The compile-time-sized instance of `compute` (the paper's sizes) and the
    /// run-time-sized one agree to 1e-12 relative on random states and weights.
    #[test]
    fn fixed_and_dynamic_sizes_agree() {
        let m = paper();
        assert_eq!(m.uniform, Some((27, 9)));
        let (mut d1, mut d2) = (m.data(), m.data());
        let mut rnd = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15);
        for _ in 0..200 {
            let tf: Vec<f64> = (0..m.nf()).map(|_| 0.5 * rnd()).collect();
            let tg: Vec<f64> = (0..m.ng()).map(|_| 0.6 + 0.1 * rnd()).collect();
            let (q, qd) = ([3.0 * rnd(), 3.0 * rnd()], [5.0 * rnd(), 5.0 * rnd()]);
            let (a, b, c) = ([rnd(), rnd()], [rnd(), rnd()], [rnd(), rnd()]);
            let r = RefSample { q: &a, qd: &b, qdd: &c };
            let (mut yf1, mut yg1, mut yf2, mut yg2) = (vec![0.0; m.nf()], vec![0.0; m.ng()], vec![0.0; m.nf()], vec![0.0; m.ng()]);
            let s1 = compute_with(&m, Const::<27>, Const::<9>, &mut d1.ws, &tf, &tg, &q, &qd, r, &mut d1.out, &mut yf1, &mut yg1);
            let s2 = compute_with(&m, Dyn, Dyn, &mut d2.ws, &tf, &tg, &q, &qd, r, &mut d2.out, &mut yf2, &mut yg2);
            assert_eq!(s1, s2);
            let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(a, b)| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0));
            assert!(close(&d1.out.tau, &d2.out.tau) && close(&yf1, &yf2) && close(&yg1, &yg2));
        }
    }
}
