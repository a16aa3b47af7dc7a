//! The partitioned NN adaptive controller of Debbache, Bennia & Goléa (2007)
//! (docs/method.md §2–§4).
//!
//! Per joint i: u_i = (−θ_fiᵀφ_i + q̈_ri + K_i e_i) / (θ_giᵀψ_i)   (8)
//! with θ̇_fi = −γ1 s_i φ_i and θ̇_gi = −γ2 s_i u_i ψ_i, s_i = (b_iᵀ P_i e_i),
//! projected onto the weight bounds (10), (11), (13).
//!
//! | file | holds |
//! |---|---|
//! | `mod.rs` | the model [`NnAdaptive`], its data, [`compute`], the `Controller` impl |
//! | `config.rs` | `[controller] kind = "nn_adaptive"`: settings and defaults |
//! | `law.rs` | the control law (8) |
//! | `update.rs` | the adaptation laws (10), (11), (13) and the put-back |
//! | `build.rs` | validation, P_i from (12), the networks |
//!
//! [`NnAdaptive`] holds everything fixed for a run; [`NnAdaptiveData`] the
//! buffers; the adaptive state is X_c = [θ_f, θ_g] (all joints back to back).
//! [`compute`] allocates nothing.

mod build;
mod config;
mod law;
mod update;

use std::ops::Range;

use nalgebra::{Const, Dim, Dyn};

use super::{Controller, Observable, RefSample, Summary, Width};
use crate::error::StepStatus;
use crate::nn::rbf::{RbfBank, RbfWorkspace};
use crate::lanes::LaneReal;
pub use super::projection::ProjectionKind;
pub use config::{AxisConfig, NnAdaptiveConfig, RbfConfig};
use law::LawConsts;

/// The paper's controller: everything fixed for a run. Shared by reference across batch elements.
#[derive(Debug, Clone, PartialEq)]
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
    /// θ_g(0), one value per joint.
    theta_g0: Vec<f64>,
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
/// R: f64, or several trajectories in lanes ([`compute_packed`]).
#[derive(Debug, Clone)]
pub struct ControlOutput<R = f64> {
    /// (nq) torque u of (8).
    pub tau: Vec<R>,
    /// (nq) f̂_i = θ_fiᵀφ_i.
    pub f_hat: Vec<R>,
    /// (nq) ĝ_i = θ_giᵀψ_i.
    pub g_hat: Vec<R>,
    /// (nq) position error e_i1 = q_ri − q_i.
    pub e_pos: Vec<R>,
    /// (nq) s_i = b_iᵀP_i e_i.
    pub s: Vec<R>,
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
pub struct Workspace<R = f64> {
    x: Vec<R>,
    rbf: RbfWorkspace<R>,
    /// Per joint: |θ_fi|², |θ_gi|², θ_fi·θ̇_fi, θ_gi·θ̇_gi (before projection), for (10), (11).
    nf2: Vec<R>,
    ng2: Vec<R>,
    tyf: Vec<R>,
    tyg: Vec<R>,
}

impl NnAdaptive {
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
    /// P_i solving A_cᵢᵀP_i + P_iA_cᵢ = −Q_i (12).
    pub fn p_lyap(&self, i: usize) -> [[f64; 2]; 2] {
        self.p_lyap[i]
    }
    /// The paper's networks on every joint: 27 f-weights and 9 g-weights over inputs of
    /// 3 centres each, the sizes `compute` and the put-back are compiled for.
    fn paper_sizes(&self) -> bool {
        self.uniform == Some((27, 9)) && self.bank.centres_per_input() == Some(3)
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
        let (out, ws) = self.make_buffers();
        NnAdaptiveData { out, ws }
    }

    /// The output and scratch buffers of [`compute_packed`] for values of type R.
    pub fn make_buffers<R: LaneReal>(&self) -> (ControlOutput<R>, Workspace<R>) {
        let nq = self.nq;
        let z = || vec![R::splat(0.0); nq];
        (
            ControlOutput { tau: z(), f_hat: z(), g_hat: z(), e_pos: z(), s: z() },
            Workspace { x: vec![R::splat(0.0); 2 * nq], rbf: self.bank.make_workspace_r(), nf2: z(), ng2: z(), tyf: z(), tyg: z() },
        )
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
        self.weight_summary_r(theta_f, theta_g, tol, nf, ng, gmin)
    }

    /// [`Self::weight_summary`] of several trajectories' weights in lanes, with the verdict per lane.
    #[inline(always)]
    pub fn weight_summary_r<R: LaneReal>(&self, theta_f: &[R], theta_g: &[R], tol: f64, nf: &mut [R], ng: &mut [R], gmin: &mut [R]) -> R::Mask {
        for i in 0..self.nq {
            let (f, g) = (&theta_f[self.f_ranges[i].clone()], &theta_g[self.g_ranges[i].clone()]);
            (nf[i], ng[i]) = (R::dot_and_norm2(f, f).1, R::dot_and_norm2(g, g).1);
        }
        self.summary_from_norm2(theta_f, theta_g, tol, nf, ng, gmin)
    }

    /// The observables' summary of the weights a [`compute`] was just given: that compute
    /// left |θ_fi|² and |θ_gi|² in its workspace, with the bits [`Self::weight_summary_r`]
    /// would sum (the same `dot_and_norm2`, whose norm does not depend on the activations).
    /// Precondition: `ws` is the workspace of a successful compute on exactly these weights.
    /// Debug builds check it; a release build given another workspace reports wrong norms.
    #[inline(always)]
    pub fn summary_after_compute<R: LaneReal>(&self, ws: &Workspace<R>, theta_f: &[R], theta_g: &[R], tol: f64, nf: &mut [R], ng: &mut [R], gmin: &mut [R]) -> R::Mask {
        nf.copy_from_slice(&ws.nf2);
        ng.copy_from_slice(&ws.ng2);
        // Checked in the debug builds the tests run: the same bits as summing again.
        #[cfg(debug_assertions)]
        for i in 0..self.nq {
            let (f, g) = (&theta_f[self.f_ranges[i].clone()], &theta_g[self.g_ranges[i].clone()]);
            let same = |a: R, b: R| (0..R::LANES).all(|k| a.lane(k).to_bits() == b.lane(k).to_bits());
            debug_assert!(same(R::dot_and_norm2(f, f).1, nf[i]) && same(R::dot_and_norm2(g, g).1, ng[i]), "observed weights are not those the last compute was given");
        }
        self.summary_from_norm2(theta_f, theta_g, tol, nf, ng, gmin)
    }

    /// [`Self::weight_summary_r`] from |θ_fi|², |θ_gi|² in `nf`, `ng` (their roots written there).
    #[inline(always)]
    fn summary_from_norm2<R: LaneReal>(&self, theta_f: &[R], theta_g: &[R], tol: f64, nf: &mut [R], ng: &mut [R], gmin: &mut [R]) -> R::Mask {
        let (fmax, gmax) = (R::splat(self.f_max * (1.0 + tol)), R::splat(self.g_max * (1.0 + tol)));
        let mut ok = R::splat(0.0).le(R::splat(0.0));
        let (mut sf, mut sg) = (R::splat(0.0), R::splat(0.0));
        for i in 0..self.nq {
            let f = &theta_f[self.f_ranges[i].clone()];
            let g = &theta_g[self.g_ranges[i].clone()];
            let (f2, g2) = (nf[i], ng[i]);
            nf[i] = f2.sqrt();
            ng[i] = g2.sqrt();
            gmin[i] = R::splat(f64::INFINITY);
            for &v in g {
                gmin[i] = gmin[i].min(v);
            }
            ok = ok & gmin[i].ge(R::splat(self.g_min * (1.0 - tol)));
            match self.projection {
                ProjectionKind::PerJoint => ok = ok & nf[i].le(fmax) & ng[i].le(gmax),
                ProjectionKind::Box => {
                    for t in f {
                        ok = ok & t.abs().le(fmax);
                    }
                    for t in g {
                        ok = ok & t.le(gmax);
                    }
                }
                ProjectionKind::Stacked => {
                    sf += f2;
                    sg += g2;
                }
            }
        }
        if self.projection == ProjectionKind::Stacked {
            ok = ok & sf.sqrt().le(fmax) & sg.sqrt().le(gmax);
        }
        ok
    }
}

/// Joint i's weights in the flat vector: i·N..(i+1)·N for a size known at
/// compile time (nalgebra's [`Const`]), `ranges[i]` otherwise ([`Dyn`]) — so
/// that [`compute`], one algorithm, is also compiled with fixed trip counts
/// for the paper's networks (27, 9).
#[inline(always)]
fn joint_range<D: Dim>(i: usize, ranges: &[Range<usize>]) -> Range<usize> {
    match D::try_to_usize() {
        Some(n) => i * n..(i + 1) * n,
        None => ranges[i].clone(),
    }
}

/// Evaluates the control law (8) and the projected adaptation laws at
/// weights (θ_f, θ_g) and measured state (q, q̇), without changing the
/// weights. Writes `out` and the projected rates (θ̇_f, θ̇_g). Real-time safe:
/// no allocation, no panics on finite or non-finite input, O(nq·(nf+ng)).
/// Networks of 27 and 9 weights on every joint (the paper's) take the
/// compile-time-sized instance. Compiled twice, as one build serves every x86-64 CPU:
/// for the baseline instruction set and for AVX2 (chosen at run time; the same
/// operations in the same order, so the same bits).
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
    let a = Args { ws, theta_f, theta_g, q, qd, r, out, dtheta_f, dtheta_g };
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features `compute_avx2` is compiled for.
            return unsafe { compute_avx2(m, a) };
        }
    }
    compute_sized(m, a)
}

/// [`compute`] for several trajectories in lanes (R = [`crate::real::F64x4`]: element j
/// of trajectory k in lane k of value j), with one reference for all: lane k gets the
/// bits `compute` gives trajectory k. A failure in any lane is returned as the call's
/// status (the caller reruns the trajectories one by one). Inlined, for a caller
/// compiled for the instruction set it wants (the simulator's multiversioned loop).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn compute_packed<R: LaneReal>(
    m: &NnAdaptive,
    ws: &mut Workspace<R>,
    theta_f: &[R],
    theta_g: &[R],
    q: &[R],
    qd: &[R],
    r: RefSample<'_>,
    out: &mut ControlOutput<R>,
    dtheta_f: &mut [R],
    dtheta_g: &mut [R],
) -> StepStatus {
    compute_sized(m, Args { ws, theta_f, theta_g, q, qd, r, out, dtheta_f, dtheta_g })
}

/// [`compute`]'s arguments after the model, in one value: its instances (instruction
/// sets, sizes, lanes) pass them on without repeating the list.
struct Args<'a, R = f64> {
    ws: &'a mut Workspace<R>,
    theta_f: &'a [R],
    theta_g: &'a [R],
    q: &'a [R],
    qd: &'a [R],
    r: RefSample<'a>,
    out: &'a mut ControlOutput<R>,
    dtheta_f: &'a mut [R],
    dtheta_g: &'a mut [R],
}

/// [`compute_sized`] compiled for AVX2. A function of its own: a closure handed to one
/// generic `#[target_feature]` function was not inlined into it, and the step lost the
/// AVX2 code (3,057 instructions against 2,338).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn compute_avx2(m: &NnAdaptive, a: Args<'_>) -> StepStatus {
    compute_sized(m, a)
}

/// [`compute`] with the paper's network sizes at compile time where they apply.
#[inline(always)]
fn compute_sized<R: LaneReal>(m: &NnAdaptive, a: Args<'_, R>) -> StepStatus {
    if m.paper_sizes() && m.nq == 2 {
        compute_with::<Const<27>, Const<9>, Const<3>, Const<2>, R>(m, a)
    } else if m.paper_sizes() {
        compute_with::<Const<27>, Const<9>, Const<3>, Dyn, R>(m, a)
    } else {
        compute_with::<Dyn, Dyn, Dyn, Dyn, R>(m, a)
    }
}

/// [`compute`] with joint i's weights at `joint_range::<F>(i)`, `joint_range::<G>(i)`
/// and C centres per network input (`RbfBank::eval_factors_sized`).
#[inline(always)]
fn compute_with<F: Dim, G: Dim, C: Dim, N: Dim, R: LaneReal>(m: &NnAdaptive, a: Args<'_, R>) -> StepStatus {
    let Args { ws, theta_f, theta_g, q, qd, r, out, dtheta_f, dtheta_g } = a;
    let nq = N::try_to_usize().unwrap_or(m.nq);
    // Every length cut once, to a constant where the sizes are: no bounds checks in the loops.
    let (nf, ng) = (F::try_to_usize().map_or(m.nf(), |f| f * nq), G::try_to_usize().map_or(m.ng(), |g| g * nq));
    let (theta_f, theta_g, dtheta_f, dtheta_g) = (&theta_f[..nf], &theta_g[..ng], &mut dtheta_f[..nf], &mut dtheta_g[..ng]);
    let (q, qd) = (&q[..nq], &qd[..nq]);
    let (q_ref, qd_ref, qdd_ref) = (&r.q[..nq], &r.qd[..nq], &r.qdd[..nq]);
    if !super::inputs_finite_r(q, qd, r) {
        return StepStatus::NonFiniteInput;
    }
    ws.x[..nq].copy_from_slice(&q[..nq]);
    ws.x[nq..].copy_from_slice(&qd[..nq]);
    m.bank.eval_factors_sized::<C, _>(&ws.x, &mut ws.rbf);
    // The per-joint outputs cut to nq too (a constant where N is): no bounds check per joint.
    let ControlOutput { tau, f_hat, g_hat, e_pos, s } = out;
    let (tau, f_hat, g_hat, e_pos, s) = (&mut tau[..nq], &mut f_hat[..nq], &mut g_hat[..nq], &mut e_pos[..nq], &mut s[..nq]);
    let (nf2s, ng2s, tyfs, tygs) = (&mut ws.nf2[..nq], &mut ws.ng2[..nq], &mut ws.tyf[..nq], &mut ws.tyg[..nq]);
    for i in 0..nq {
        let (fr, gr) = (joint_range::<F>(i, &m.f_ranges), joint_range::<G>(i, &m.g_ranges));
        let outs = [&mut tau[..], &mut f_hat[..], &mut g_hat[..], &mut e_pos[..], &mut s[..]];
        let r = [q[i], qd[i], R::splat(q_ref[i]), R::splat(qd_ref[i]), R::splat(qdd_ref[i])];
        // The activations cut to the rates' lengths (constants where F, G are).
        let acts = [&m.bank.net_values(i, &ws.rbf)[..fr.len()], &m.bank.net_values(m.nq + i, &ws.rbf)[..gr.len()]];
        match joint(&m.law[i], i, &theta_f[fr.clone()], &theta_g[gr.clone()], acts, &mut dtheta_f[fr], &mut dtheta_g[gr], r, outs) {
            Ok([nf2, ng2, tyf, tyg]) => {
                nf2s[i] = nf2;
                ng2s[i] = ng2;
                tyfs[i] = tyf;
                tygs[i] = tyg;
            }
            Err(status) => return status,
        }
    }
    let ranges = |i| (joint_range::<F>(i, &m.f_ranges), joint_range::<G>(i, &m.g_ranges));
    update::project_rates(m, nq, ranges, [&ws.nf2, &ws.ng2, &ws.tyf, &ws.tyg], theta_f, theta_g, dtheta_f, dtheta_g);
    StepStatus::Ok
}

/// Joint i of [`compute`]: with its activations (`phi`, `psi`: the bank's, as long as
/// `yf`, `yg`), f̂ and ĝ, the law (8) into `outs` = (u, f̂, ĝ, e, s) at index i, and the
/// unconstrained rates into (`yf`, `yg`). `r` = (q_i, q̇_i, q_ri, q̇_ri, q̈_ri). Returns
/// |θ_fi|², |θ_gi|², θ_fi·θ̇_fi and θ_gi·θ̇_gi for the projection.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn joint<R: LaneReal>(
    law: &LawConsts,
    i: usize,
    theta_f: &[R],
    theta_g: &[R],
    [phi, psi]: [&[R]; 2],
    yf: &mut [R],
    yg: &mut [R],
    r: [R; 5],
    outs: [&mut [R]; 5],
) -> Result<[R; 4], StepStatus> {
    let (f_hat, nf2) = R::dot_and_norm2(theta_f, phi);
    let (g_hat, ng2) = R::dot_and_norm2(theta_g, psi);
    joint_from_sums(law, i, [f_hat, nf2, g_hat, ng2], [phi, psi], yf, yg, r, outs)
}

/// [`joint`] once `sums` = (f̂ = θ_fi·φ, |θ_fi|², ĝ = θ_gi·ψ, |θ_gi|²) are known.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn joint_from_sums<R: LaneReal>(
    law: &LawConsts,
    i: usize,
    [f_hat, nf2, g_hat, ng2]: [R; 4],
    [phi, psi]: [&[R]; 2],
    yf: &mut [R],
    yg: &mut [R],
    [q, qd, q_ref, qd_ref, qdd_ref]: [R; 5],
    [tau, fh, gh, e_pos, s]: [&mut [R]; 5],
) -> Result<[R; 4], StepStatus> {
    fh[i] = f_hat;
    gh[i] = g_hat;
    let e1 = q_ref - q;
    let law = match law::joint_law(law, f_hat, g_hat, e1, qd_ref - qd, qdd_ref) {
        Ok(law) => law,
        Err((status, u)) => {
            tau[i] = u;
            return Err(status);
        }
    };
    tau[i] = law.u;
    e_pos[i] = e1;
    s[i] = law.s;
    scale_into(yf, phi, law.cf);
    scale_into(yg, psi, law.cg);
    // θ·θ̇ without another pass: θ_f·(cf φ) = cf f̂.
    Ok([nf2, ng2, law.cf * f_hat, law.cg * g_hat])
}

/// y_k = x_k·c. Four at a time, each four read before any is written: the compiler cannot tell
/// y (the rates) from x (the bank's activations) apart, and element by element it would not
/// vectorise the loop.
#[inline(always)]
fn scale_into<R: LaneReal>(y: &mut [R], x: &[R], c: R) {
    let ((y4, y1), (x4, x1)) = (y.as_chunks_mut::<4>(), x.as_chunks::<4>());
    for (y, x) in y4.iter_mut().zip(x4) {
        *y = [x[0] * c, x[1] * c, x[2] * c, x[3] * c];
        R::element_done();
    }
    for (y, x) in y1.iter_mut().zip(x1) {
        *y = *x * c;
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
        for (r, t) in self.g_ranges.iter().zip(&self.theta_g0) {
            g[r.clone()].fill(*t);
        }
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

    #[inline(always)]
    fn advance(&self, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
        NnAdaptive::advance(self, state, rate, dt)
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
        self.summary_after_compute(&d.ws, tf, tg, 1e-9, nf, ng, gmin)
    }

    fn explain(&self, d: &NnAdaptiveData, status: StepStatus) -> Option<(String, String)> {
        if status != StepStatus::GHatNotPositive {
            return None;
        }
        let i = d.out.g_hat.iter().position(|x| !(*x > 0.0)).unwrap_or(0);
        Some((format!("g_hat{}", i + 1), format!("= {} is not positive: the control law (8) divides by it", d.out.g_hat[i])))
    }
}

super::controller_kind!(NnAdaptiveConfig => NnAdaptive, no_plant);

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's controller (docs/method.md §5 defaults: (27, 9) weights per joint).
    fn paper() -> NnAdaptive {
        NnAdaptive::build(2, &NnAdaptiveConfig::default()).unwrap()
    }

    /// The fused advance (Euler step written in the put-back's pass, fixed sizes, AVX2 where
    /// the CPU has it) gives the same bits as the Euler step followed by the put-back, for
    /// every projection reading, with weights inside and outside their sets (so the
    /// rescale, the lower bound and the bisection all run), and refuses a step that is not
    /// finite without writing.
    #[test]
    fn fused_advance_is_euler_then_put_back_bit_for_bit() {
        let mut rnd = crate::test_rng::uniform(0x51f1_5eed_0dd5_eed5);
        for projection in [ProjectionKind::PerJoint, ProjectionKind::Stacked, ProjectionKind::Box] {
            // The paper's sizes on two joints and on three (the fixed- and run-time joint-count
            // instances), and run-time-sized networks.
            let names = |v: &[&[&str]]| Some(v.iter().map(|n| n.iter().map(|s| s.to_string()).collect()).collect::<Vec<Vec<String>>>());
            let three_joints = names(&[&["q1", "qd1", "q2"], &["q2", "qd2", "q3"], &["q3", "qd3", "q1"]]);
            let three_g = names(&[&["q1", "q2"], &["q2", "q3"], &["q3", "q1"]]);
            for (nq, f_inputs, g_inputs, paper) in [(2, None, None, true), (3, three_joints, three_g, true), (2, names(&[&["q1", "qd1"], &["q2", "qd2"]]), None, false)] {
                // 27 stacked g-weights need a larger g_max than the paper's 2.5 (> g_min·√27).
                let g_max = (nq == 3).then_some(4.0);
                let cfg = NnAdaptiveConfig { projection, f_inputs, g_inputs, g_max, ..NnAdaptiveConfig::default() };
                let m = NnAdaptive::build(nq, &cfg).unwrap();
                assert_eq!(m.paper_sizes(), paper);
                let (fmax, gmin, gmax) = m.bounds();
                let n = m.nf() + m.ng();
                for trial in 0..300 {
                    // Weights up to 1.5× their bounds (norms for the balls, elements for the box);
                    // rates that push some of them out.
                    let spread = if trial % 3 == 0 { 0.2 } else { 1.5 };
                    let per = if projection == ProjectionKind::Box { 1.0 } else { 1.0 / 3.0 };
                    let mut x: Vec<f64> = (0..m.nf()).map(|_| spread * fmax * per * rnd()).collect();
                    x.extend((0..m.ng()).map(|_| gmin + (gmax - gmin) * spread * per * 0.5 * (rnd() + 1.0)));
                    let y: Vec<f64> = (0..n).map(|_| 50.0 * rnd()).collect();
                    let mut fused = x.clone();
                    assert_eq!(Controller::advance(&m, &mut fused, &y, 1e-3), StepStatus::Ok);
                    let mut plain = x.clone();
                    for (a, b) in plain.iter_mut().zip(&y) {
                        *a += 1e-3 * b;
                    }
                    Controller::put_back(&m, &mut plain);
                    for k in 0..n {
                        assert_eq!(fused[k].to_bits(), plain[k].to_bits(), "{projection:?}, trial {trial}, weight {k}");
                    }
                }
                let x = vec![0.5; n];
                let mut y = vec![1.0; n];
                y[n - 1] = f64::NAN;
                let mut z = x.clone();
                assert_eq!(Controller::advance(&m, &mut z, &y, 1e-3), StepStatus::NonFiniteState);
                assert_eq!(z, x, "a refused step writes nothing");
                // A rate shorter than the state (no caller's case) takes the plain path, no panic.
                assert_eq!(Controller::advance(&m, &mut z, &y[..n / 2], 1e-3), StepStatus::Ok);
            }
        }
    }

    /// The AVX2 build of `compute` (taken where the CPU has AVX2 and FMA) and the
    /// baseline build give the same bits (nothing is contracted; the explicit `mul_add`s are
    /// one IEEE operation on either), for the paper's networks and for run-time-sized ones.
    /// The baseline build's leaf kernels (weight sums, exp, sine) still take their own AVX2
    /// instances where the CPU has them. (Without AVX2 both are the baseline.)
    #[test]
    fn instruction_sets_agree_bit_for_bit() {
        let two_input = Some(vec![vec!["q1".to_string(), "qd1".to_string()], vec!["q2".to_string(), "qd2".to_string()]]);
        for m in [paper(), NnAdaptive::build(2, &NnAdaptiveConfig { f_inputs: two_input, ..NnAdaptiveConfig::default() }).unwrap()] {
            instruction_sets_agree_on(&m);
        }
    }

    fn instruction_sets_agree_on(m: &NnAdaptive) {
        // `compute` itself: the AVX2 instance where the CPU has it.
        let dispatched: Instance = |m, a| compute(m, a.ws, a.theta_f, a.theta_g, a.q, a.qd, a.r, a.out, a.dtheta_f, a.dtheta_g);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        on_random_inputs(m, 0x1234_5678_9abc_def1, |x| {
            let (s1, u1, yf1, yg1) = run(m, dispatched, x);
            let (s2, u2, yf2, yg2) = run(m, compute_sized::<f64>, x);
            assert_eq!(s1, s2);
            assert_eq!((bits(&u1), bits(&yf1), bits(&yg1)), (bits(&u2), bits(&yf2), bits(&yg2)));
        });
    }

    /// The compile-time-sized instances of `compute` (the paper's sizes, on a fixed and on a
    /// run-time joint count) and the run-time-sized one agree to 1e-12 relative on random
    /// states and weights.
    #[test]
    fn fixed_and_dynamic_sizes_agree() {
        let m = paper();
        assert!(m.paper_sizes());
        let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(a, b)| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0));
        on_random_inputs(&m, 0x9e37_79b9_7f4a_7c15, |x| {
            let (s1, u1, yf1, yg1) = run(&m, compute_with::<Const<27>, Const<9>, Const<3>, Const<2>, f64>, x);
            for other in [compute_with::<Dyn, Dyn, Dyn, Dyn, f64> as Instance, compute_with::<Const<27>, Const<9>, Const<3>, Dyn, f64>] {
                let (s2, u2, yf2, yg2) = run(&m, other, x);
                assert_eq!(s1, s2);
                assert!(close(&u1, &u2) && close(&yf1, &yf2) && close(&yg1, &yg2));
            }
        });
    }

    /// One instance of `compute`.
    type Instance = fn(&NnAdaptive, Args<'_>) -> StepStatus;

    /// θ_f, θ_g, q, q̇ and the reference (q_r, q̇_r, q̈_r) of a two-joint test.
    type Inputs = (Vec<f64>, Vec<f64>, [[f64; 2]; 5]);

    /// 200 random weights, states and references for `m` (two joints), each handed to `check`.
    fn on_random_inputs(m: &NnAdaptive, seed: u64, mut check: impl FnMut(&Inputs)) {
        let mut rnd = crate::test_rng::uniform(seed);
        for _ in 0..200 {
            let tf: Vec<f64> = (0..m.nf()).map(|_| 0.5 * rnd()).collect();
            let tg: Vec<f64> = (0..m.ng()).map(|_| 0.6 + 0.1 * rnd()).collect();
            let x = [[3.0 * rnd(), 3.0 * rnd()], [5.0 * rnd(), 5.0 * rnd()], [rnd(), rnd()], [rnd(), rnd()], [rnd(), rnd()]];
            check(&(tf, tg, x));
        }
    }

    /// (status, u, θ̇_f, θ̇_g) of instance `f` at the inputs, with buffers of its own.
    fn run(m: &NnAdaptive, f: Instance, (tf, tg, x): &Inputs) -> (StepStatus, Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut d = m.data();
        let (mut yf, mut yg) = (vec![0.0; m.nf()], vec![0.0; m.ng()]);
        let r = RefSample { q: &x[2], qd: &x[3], qdd: &x[4] };
        let a = Args { ws: &mut d.ws, theta_f: tf, theta_g: tg, q: &x[0], qd: &x[1], r, out: &mut d.out, dtheta_f: &mut yf, dtheta_g: &mut yg };
        let s = f(m, a);
        (s, d.out.tau, yf, yg)
    }
}
