//! The controller with fixed-size storage (STYLE §7: two storage paths, as
//! nalgebra has). For controllers whose every joint has an f network of `F`
//! basis functions and a g network of `G` ([`ControllerModel::uniform_sizes`]),
//! weights, rates and activations live in arrays whose sizes are compile-time
//! constants, so every loop has a known trip count and the activations stay in
//! registers. The arithmetic is [`super::compute`]'s, operation for operation,
//! so both paths give bit-identical results (`tests/fixed_path.rs`).

use super::{joint, project_rates, ControllerModel};
use crate::error::{ConfigError, StepStatus};
use crate::nn::rbf::RbfWorkspace;

/// θ_f and θ_g (or their rates) per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights<const NQ: usize, const F: usize, const G: usize> {
    pub f: [[f64; F]; NQ],
    pub g: [[f64; G]; NQ],
}

impl<const NQ: usize, const F: usize, const G: usize> Weights<NQ, F, G> {
    pub fn filled(f: f64, g: f64) -> Self {
        Self { f: [[f; F]; NQ], g: [[g; G]; NQ] }
    }

    /// The model's initial weights θ_f(0), θ_g(0).
    pub fn initial(m: &ControllerModel) -> Self {
        Self::filled(m.theta_f0, m.theta_g0)
    }
}

/// Per-joint outputs of [`compute`] (see [`super::ControlOutput`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output<const NQ: usize> {
    pub tau: [f64; NQ],
    pub f_hat: [f64; NQ],
    pub g_hat: [f64; NQ],
    pub e_pos: [f64; NQ],
    pub s: [f64; NQ],
}

impl<const NQ: usize> Default for Output<NQ> {
    fn default() -> Self {
        Self { tau: [0.0; NQ], f_hat: [0.0; NQ], g_hat: [0.0; NQ], e_pos: [0.0; NQ], s: [0.0; NQ] }
    }
}

/// Scratch of [`compute`]: the measured vector and the RBF factor values.
#[derive(Debug, Clone)]
pub struct Scratch {
    x: Vec<f64>,
    rbf: RbfWorkspace,
}

impl Scratch {
    pub fn new(m: &ControllerModel) -> Self {
        Self { x: vec![0.0; 2 * m.nq()], rbf: m.bank().make_workspace() }
    }
}

/// Checks that `m` has the shape (NQ, F, G).
pub fn check_shape<const NQ: usize, const F: usize, const G: usize>(m: &ControllerModel) -> Result<(), ConfigError> {
    match m.uniform_sizes() {
        Some(s) if s == (NQ, F, G) => Ok(()),
        other => Err(ConfigError::new(
            "controller",
            format!("the fixed-size controller was made for (joints, f size, g size) = ({NQ}, {F}, {G}), the model has {other:?}"),
        )),
    }
}

/// [`super::compute`] on fixed-size storage: u and the projected rates `y`
/// at weights `w`. The model must have the shape (NQ, F, G) ([`check_shape`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn compute<const NQ: usize, const F: usize, const G: usize>(
    m: &ControllerModel,
    sc: &mut Scratch,
    w: &Weights<NQ, F, G>,
    q: &[f64; NQ],
    qd: &[f64; NQ],
    q_ref: &[f64; NQ],
    qd_ref: &[f64; NQ],
    qdd_ref: &[f64; NQ],
    out: &mut Output<NQ>,
    y: &mut Weights<NQ, F, G>,
) -> StepStatus {
    if !super::inputs_finite(q, qd, q_ref, qd_ref, qdd_ref) {
        return StepStatus::NonFiniteInput;
    }
    sc.x[..NQ].copy_from_slice(q);
    sc.x[NQ..2 * NQ].copy_from_slice(qd);
    m.bank.eval_factors_inline(&sc.x, &mut sc.rbf);
    let (mut nf2, mut ng2, mut tyf, mut tyg) = ([0.0; NQ], [0.0; NQ], [0.0; NQ], [0.0; NQ]);
    for i in 0..NQ {
        let outs = [&mut out.tau[..], &mut out.f_hat, &mut out.g_hat, &mut out.e_pos, &mut out.s];
        let r = [q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i]];
        match joint(m, &sc.rbf, i, &w.f[i], &w.g[i], &mut y.f[i], &mut y.g[i], r, outs) {
            Ok([a, b, c, d]) => (nf2[i], ng2[i], tyf[i], tyg[i]) = (a, b, c, d),
            Err(status) => return status,
        }
    }
    project_rates(m, [&nf2, &ng2, &tyf, &tyg], w.f.as_flattened(), w.g.as_flattened(), y.f.as_flattened_mut(), y.g.as_flattened_mut());
    StepStatus::Ok
}

/// The digital controller of [`super::step`] with fixed-size storage: the
/// form to embed in a real-time loop. Allocates only in [`Self::new`].
#[derive(Debug, Clone)]
pub struct FixedController<'m, const NQ: usize, const F: usize, const G: usize> {
    model: &'m ControllerModel,
    scratch: Scratch,
    /// Current weights.
    pub theta: Weights<NQ, F, G>,
    /// Projected rates of the last step.
    pub rates: Weights<NQ, F, G>,
    /// u, f̂, ĝ, e, s of the last step.
    pub out: Output<NQ>,
}

impl<'m, const NQ: usize, const F: usize, const G: usize> FixedController<'m, NQ, F, G> {
    /// A controller at the model's initial weights; errors if the shape differs.
    pub fn new(model: &'m ControllerModel) -> Result<Self, ConfigError> {
        check_shape::<NQ, F, G>(model)?;
        Ok(Self {
            model,
            scratch: Scratch::new(model),
            theta: Weights::initial(model),
            rates: Weights::filled(0.0, 0.0),
            out: Output::default(),
        })
    }

    /// u (in `self.out.tau`) from the current weights, then one Euler step of
    /// the weights and the put-back onto the constraint set, as [`super::step`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step(&mut self, q: &[f64; NQ], qd: &[f64; NQ], q_ref: &[f64; NQ], qd_ref: &[f64; NQ], qdd_ref: &[f64; NQ], dt: f64) -> StepStatus {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features `step_avx2` is compiled for.
                return unsafe { self.step_avx2(q, qd, q_ref, qd_ref, qdd_ref, dt) };
            }
        }
        self.step_inline(q, qd, q_ref, qd_ref, qdd_ref, dt)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn step_avx2(&mut self, q: &[f64; NQ], qd: &[f64; NQ], q_ref: &[f64; NQ], qd_ref: &[f64; NQ], qdd_ref: &[f64; NQ], dt: f64) -> StepStatus {
        self.step_inline(q, qd, q_ref, qd_ref, qdd_ref, dt)
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn step_inline(&mut self, q: &[f64; NQ], qd: &[f64; NQ], q_ref: &[f64; NQ], qd_ref: &[f64; NQ], qdd_ref: &[f64; NQ], dt: f64) -> StepStatus {
        let m = self.model;
        let status = compute(m, &mut self.scratch, &self.theta, q, qd, q_ref, qd_ref, qdd_ref, &mut self.out, &mut self.rates);
        if status == StepStatus::Ok {
            super::euler(self.theta.f.as_flattened_mut(), self.rates.f.as_flattened(), dt);
            super::euler(self.theta.g.as_flattened_mut(), self.rates.g.as_flattened(), dt);
            m.put_back(self.theta.f.as_flattened_mut(), self.theta.g.as_flattened_mut());
        }
        status
    }
}
