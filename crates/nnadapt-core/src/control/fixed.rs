//! The controller with fixed-size storage (STYLE §7: two storage paths, as
//! nalgebra has). For controllers whose every joint has an f network of `F`
//! basis functions and a g network of `G` ([`ControllerModel::uniform_sizes`]),
//! weights, rates and activations live in arrays whose sizes are compile-time
//! constants, so every loop has a known trip count and the activations stay in
//! registers. The arithmetic is [`super::compute`]'s, operation for operation,
//! so both paths give bit-identical results (`tests/fixed_path.rs`).

use super::{joint, joint_from_sums, project_rates_with, ControllerModel, LawConsts};
use crate::error::{ConfigError, StepStatus};
use crate::fastmath as fastexp;
use crate::nn::rbf::{normalise_far, RbfWorkspace};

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

/// Scratch of [`compute`]: the model's RBF bank as fixed-size tables where it
/// is a uniform grid ([`Grid`]), else the measured vector and the factor values
/// for the bank's own evaluation.
#[derive(Debug, Clone)]
pub struct Scratch<const NQ: usize> {
    grid: Option<Grid<NQ>>,
    x: Vec<f64>,
    rbf: RbfWorkspace,
}

impl<const NQ: usize> Scratch<NQ> {
    pub fn new(m: &ControllerModel) -> Self {
        Self { grid: Grid::from_model(m), x: vec![0.0; 2 * m.nq()], rbf: m.bank().make_workspace() }
    }

    /// Whether the uniform-grid kernel serves this model.
    pub fn uses_grid(&self) -> bool {
        self.grid.is_some()
    }
}

/// Most centres per input the grid kernel serves.
const MAX_CENTRES: usize = 5;
/// Most inputs per network the grid kernel serves.
const MAX_INPUTS: usize = 3;

/// The RBF bank of a model whose every factor has the same number of centres
/// C, every f network KF inputs and every g network KG (the paper's networks:
/// C = 3, KF = 3, KG = 2), in arrays, so that the factor values and the
/// tensor products are loops with trip counts known at compile time. At most
/// 2·NQ factors: one per measured signal (an input's axis is a function of its signal).
#[derive(Debug, Clone)]
struct Grid<const NQ: usize> {
    c: usize,
    kf: usize,
    kg: usize,
    /// Per factor value, factor k's at k·c..(k+1)·c (room for 2·NQ factors;
    /// unused slots read x_0 with zero width and are never used): the index
    /// into x = [q, q̇], the centre and 1/(2σ²), so that the exponents are one flat loop.
    input: [[usize; 2 * MAX_CENTRES]; NQ],
    centre: [[f64; 2 * MAX_CENTRES]; NQ],
    inv_two_var: [[f64; 2 * MAX_CENTRES]; NQ],
    /// Per joint, the factors of its f and g networks.
    f: [[usize; MAX_INPUTS]; NQ],
    g: [[usize; MAX_INPUTS]; NQ],
    normalized: bool,
    /// The model's law constants per joint, copied: no indirection in the kernel.
    law: [LawConsts; NQ],
}

impl<const NQ: usize> Grid<NQ> {
    fn from_model(m: &ControllerModel) -> Option<Self> {
        let bank = m.bank();
        if m.nq() != NQ || bank.n_factors() > 2 * NQ || bank.n_factors() == 0 {
            return None;
        }
        let c = bank.factor(0).1.len();
        let (kf, kg) = (bank.net_factors(0).len(), bank.net_factors(NQ).len());
        let mut grid = Grid {
            c,
            kf,
            kg,
            input: [[0; 2 * MAX_CENTRES]; NQ],
            centre: [[0.0; 2 * MAX_CENTRES]; NQ],
            inv_two_var: [[0.0; 2 * MAX_CENTRES]; NQ],
            f: [[0; MAX_INPUTS]; NQ],
            g: [[0; MAX_INPUTS]; NQ],
            normalized: bank.normalized(),
            law: std::array::from_fn(|i| m.law(i)),
        };
        if c > MAX_CENTRES || kf > MAX_INPUTS || kg > MAX_INPUTS {
            return None;
        }
        for k in 0..bank.n_factors() {
            let (input, centres, w) = bank.factor(k);
            if centres.len() != c {
                return None;
            }
            let at = k * c..(k + 1) * c;
            grid.input.as_flattened_mut()[at.clone()].fill(input);
            grid.centre.as_flattened_mut()[at.clone()].copy_from_slice(centres);
            grid.inv_two_var.as_flattened_mut()[at].fill(w);
        }
        for i in 0..NQ {
            let (f, g) = (bank.net_factors(i), bank.net_factors(NQ + i));
            if f.len() != kf || g.len() != kg {
                return None;
            }
            grid.f[i][..kf].copy_from_slice(f);
            grid.g[i][..kg].copy_from_slice(g);
        }
        Some(grid)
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
/// at weights `w`. The model must have the shape (NQ, F, G) ([`check_shape`])
/// and be the one `sc` was made for.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn compute<const NQ: usize, const F: usize, const G: usize>(
    m: &ControllerModel,
    sc: &mut Scratch<NQ>,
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
    let r = [q, qd, q_ref, qd_ref, qdd_ref];
    // A chain of tests whose first half is a constant: for a given (F, G)
    // only the (C, KF, KG) with C^KF = F and C^KG = G remain (usually one).
    macro_rules! grid_kernels {
        ($g:expr; $(($c:literal, $kf:literal, $kg:literal)),*) => {{
            $(
                if const { sizes_match::<F, G>($c, $kf, $kg) } && ($g.c, $g.kf, $g.kg) == ($c, $kf, $kg) {
                    return grid_compute::<NQ, F, G, $c, $kf, $kg>(m, $g, w, r, out, y);
                }
            )*
            unreachable!("Grid::from_model admits C ≤ 5, KF ≤ 3, KG ≤ 3 with C^KF = F, C^KG = G")
        }};
    }
    match &sc.grid {
        Some(g) => grid_kernels!(g;
            (1, 1, 1), (1, 2, 1), (1, 3, 1), (1, 1, 2), (1, 2, 2), (1, 3, 2), (1, 1, 3), (1, 2, 3), (1, 3, 3),
            (2, 1, 1), (2, 2, 1), (2, 3, 1), (2, 1, 2), (2, 2, 2), (2, 3, 2), (2, 1, 3), (2, 2, 3), (2, 3, 3),
            (3, 1, 1), (3, 2, 1), (3, 3, 1), (3, 1, 2), (3, 2, 2), (3, 3, 2), (3, 1, 3), (3, 2, 3), (3, 3, 3),
            (4, 1, 1), (4, 2, 1), (4, 3, 1), (4, 1, 2), (4, 2, 2), (4, 3, 2), (4, 1, 3), (4, 2, 3), (4, 3, 3),
            (5, 1, 1), (5, 2, 1), (5, 3, 1), (5, 1, 2), (5, 2, 2), (5, 3, 2), (5, 1, 3), (5, 2, 3), (5, 3, 3)),
        None => bank_compute(m, sc, w, r, out, y),
    }
}

/// Whether a grid of `c` centres per input, f over `kf` inputs and g over
/// `kg`, has F and G basis functions.
const fn sizes_match<const F: usize, const G: usize>(c: usize, kf: u32, kg: u32) -> bool {
    c.pow(kf) == F && c.pow(kg) == G
}

/// The per-joint sums [`super::project_rates`] needs.
type Sums<const NQ: usize> = [[f64; NQ]; 4];

#[inline(always)]
fn finish<const NQ: usize, const F: usize, const G: usize>(m: &ControllerModel, sums: Sums<NQ>, w: &Weights<NQ, F, G>, y: &mut Weights<NQ, F, G>) -> StepStatus {
    let [nf2, ng2, tyf, tyg] = sums;
    let ranges = |i: usize| (i * F..(i + 1) * F, i * G..(i + 1) * G);
    project_rates_with(m, ranges, [&nf2, &ng2, &tyf, &tyg], w.f.as_flattened(), w.g.as_flattened(), y.f.as_flattened_mut(), y.g.as_flattened_mut());
    StepStatus::Ok
}

/// [`compute`] through the bank's own evaluation (any network structure).
#[inline(always)]
fn bank_compute<const NQ: usize, const F: usize, const G: usize>(
    m: &ControllerModel,
    sc: &mut Scratch<NQ>,
    w: &Weights<NQ, F, G>,
    [q, qd, q_ref, qd_ref, qdd_ref]: [&[f64; NQ]; 5],
    out: &mut Output<NQ>,
    y: &mut Weights<NQ, F, G>,
) -> StepStatus {
    sc.x[..NQ].copy_from_slice(q);
    sc.x[NQ..2 * NQ].copy_from_slice(qd);
    m.bank.eval_factors_inline(&sc.x, &mut sc.rbf);
    let mut sums = [[0.0; NQ]; 4];
    for i in 0..NQ {
        let outs = [&mut out.tau[..], &mut out.f_hat, &mut out.g_hat, &mut out.e_pos, &mut out.s];
        let r = [q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i]];
        match joint(m, &sc.rbf, i, &w.f[i], &w.g[i], &mut y.f[i], &mut y.g[i], r, outs) {
            Ok(v) => (sums[0][i], sums[1][i], sums[2][i], sums[3][i]) = (v[0], v[1], v[2], v[3]),
            Err(status) => return status,
        }
    }
    finish(m, sums, w, y)
}

/// [`compute`] with the grid's tables: the bank's arithmetic, operation for
/// operation ([`crate::nn::rbf::RbfBank::eval_factors`], `eval_net`), with
/// compile-time trip counts. Only called with C^KF = F and C^KG = G.
#[inline(always)]
fn grid_compute<const NQ: usize, const F: usize, const G: usize, const C: usize, const KF: usize, const KG: usize>(
    m: &ControllerModel,
    grid: &Grid<NQ>,
    w: &Weights<NQ, F, G>,
    [q, qd, q_ref, qd_ref, qdd_ref]: [&[f64; NQ]; 5],
    out: &mut Output<NQ>,
    y: &mut Weights<NQ, F, G>,
) -> StepStatus {
    if const { !sizes_match::<F, G>(C, KF as u32, KG as u32) } {
        unreachable!("only called for matching sizes");
    }
    // Factor values: exponents, one flat exponential loop, normalisation.
    let mut v = [[[0.0f64; C]; 2]; NQ];
    let vf = v.as_flattened_mut();
    let x = [*q, *qd];
    let x = x.as_flattened();
    let n = 2 * NQ * C;
    let (inputs, centres, widths) = (&grid.input.as_flattened()[..n], &grid.centre.as_flattened()[..n], &grid.inv_two_var.as_flattened()[..n]);
    for k in 0..2 * NQ {
        let (xi, w) = (x[inputs[k * C] % (2 * NQ)], widths[k * C]);
        for j in 0..C {
            let d = xi - centres[k * C + j];
            vf[k][j] = -d * d * w;
        }
    }
    for z in vf.as_flattened_mut() {
        *z = fastexp::exp(*z);
    }
    if grid.normalized {
        for k in 0..2 * NQ {
            let vals = &mut vf[k];
            let s: f64 = vals.iter().sum();
            if !(s > 1e-280) {
                normalise_far(&centres[k * C..(k + 1) * C], widths[k * C], x[inputs[k * C]], vals);
                continue;
            }
            let inv = 1.0 / s;
            for z in vals.iter_mut() {
                *z *= inv;
            }
        }
    }
    let mut sums = [[0.0; NQ]; 4];
    for i in 0..NQ {
        let (f_hat, nf2) = tensor_dot::<C, KF, F>(vf, &grid.f[i], &w.f[i], &mut y.f[i]);
        let (g_hat, ng2) = tensor_dot::<C, KG, G>(vf, &grid.g[i], &w.g[i], &mut y.g[i]);
        let outs = [&mut out.tau[..], &mut out.f_hat, &mut out.g_hat, &mut out.e_pos, &mut out.s];
        let r = [q[i], qd[i], q_ref[i], qd_ref[i], qdd_ref[i]];
        match joint_from_sums(&grid.law[i], i, [f_hat, nf2, g_hat, ng2], &mut y.f[i], &mut y.g[i], r, outs) {
            Ok(v) => (sums[0][i], sums[1][i], sums[2][i], sums[3][i]) = (v[0], v[1], v[2], v[3]),
            Err(status) => return status,
        }
    }
    finish(m, sums, w, y)
}

/// out = ⊗ of the K factors `fac` (first slowest), multiplied left to right
/// as `eval_net` does; returns (θ·out, |θ|²) as `lanes::dot_and_norm2`.
#[inline(always)]
fn tensor_dot<const C: usize, const K: usize, const N: usize>(v: &[[f64; C]], fac: &[usize; MAX_INPUTS], theta: &[f64; N], out: &mut [f64; N]) -> (f64, f64) {
    #[cfg(target_arch = "x86_64")]
    {
        // The paper's three centres per input: whole-register products, summed
        // as they are made (same products, same lanes, same bits).
        if C == 3 && K >= 2 && crate::cpu::has_avx2_fma() {
            let c = if K == 3 { Some(&v[fac[2]][..]) } else { None };
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { avx::tensor3_dot(&v[fac[0]], &v[fac[1]], c, theta, out) };
        }
    }
    tensor::<C, K, N>(v, fac, out);
    crate::lanes::dot_and_norm2(theta, out)
}

/// out = ⊗ of the K factors `fac` (first slowest), multiplied left to right as `eval_net` does.
#[inline(always)]
fn tensor<const C: usize, const K: usize, const N: usize>(v: &[[f64; C]], fac: &[usize; MAX_INPUTS], out: &mut [f64; N]) {
    match K {
        1 => out[..C].copy_from_slice(&v[fac[0]]),
        2 => {
            let (a, b) = (&v[fac[0]], &v[fac[1]]);
            for i in 0..C {
                for j in 0..C {
                    out[C * i + j] = a[i] * b[j];
                }
            }
        }
        _ => {
            let (a, b, c) = (&v[fac[0]], &v[fac[1]], &v[fac[2]]);
            for i in 0..C {
                for j in 0..C {
                    let ab = a[i] * b[j];
                    for k in 0..C {
                        out[C * (C * i + j) + k] = ab * c[k];
                    }
                }
            }
        }
    }
}

/// The digital controller of [`super::step`] with fixed-size storage: the
/// form to embed in a real-time loop. Allocates only in [`Self::new`].
#[derive(Debug, Clone)]
pub struct FixedController<'m, const NQ: usize, const F: usize, const G: usize> {
    model: &'m ControllerModel,
    scratch: Scratch<NQ>,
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

    /// u and the projected weight rates at the current weights, into
    /// `self.out` and `self.rates`, without moving the weights (for a loop
    /// that integrates them itself). The first half of [`Self::step`].
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn compute(&mut self, q: &[f64; NQ], qd: &[f64; NQ], q_ref: &[f64; NQ], qd_ref: &[f64; NQ], qdd_ref: &[f64; NQ]) -> StepStatus {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features `compute_avx2` is compiled for.
                return unsafe { self.compute_avx2(q, qd, q_ref, qd_ref, qdd_ref) };
            }
        }
        compute(self.model, &mut self.scratch, &self.theta, q, qd, q_ref, qd_ref, qdd_ref, &mut self.out, &mut self.rates)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn compute_avx2(&mut self, q: &[f64; NQ], qd: &[f64; NQ], q_ref: &[f64; NQ], qd_ref: &[f64; NQ], qdd_ref: &[f64; NQ]) -> StepStatus {
        compute(self.model, &mut self.scratch, &self.theta, q, qd, q_ref, qd_ref, qdd_ref, &mut self.out, &mut self.rates)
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

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    /// Lane selections for `_mm256_permute4x64_pd`: lane l takes element s_l, imm = Σ s_l·4^l.
    const fn sel(s: [i32; 4]) -> i32 {
        s[0] | s[1] << 2 | s[2] << 4 | s[3] << 6
    }

    /// Running (θ·φ, |θ|²) over four-lane chunks, as `lanes::dot_and_norm2`.
    struct Sums {
        d: __m256d,
        q: __m256d,
    }

    impl Sums {
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        fn new() -> Self {
            Sums { d: _mm256_setzero_pd(), q: _mm256_setzero_pd() }
        }

        /// Stores chunk `phi` at out[at..at + 4] and adds it in against θ[at..at + 4].
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        unsafe fn chunk(&mut self, phi: __m256d, theta: &[f64], out: &mut [f64], at: usize) {
            assert!(at + 4 <= theta.len() && at + 4 <= out.len());
            // SAFETY: in bounds (asserted).
            let t = unsafe {
                _mm256_storeu_pd(out.as_mut_ptr().add(at), phi);
                _mm256_loadu_pd(theta.as_ptr().add(at))
            };
            self.d = _mm256_add_pd(self.d, _mm256_mul_pd(t, phi));
            self.q = _mm256_add_pd(self.q, _mm256_mul_pd(t, t));
        }

        /// The last `n` < 4 elements at out[at..], the unused lanes +0 (as `lanes`' masked tail).
        #[target_feature(enable = "avx2,fma")]
        #[inline]
        unsafe fn tail(mut self, phi: [f64; 4], n: usize, theta: &[f64], out: &mut [f64], at: usize) -> (f64, f64) {
            let (mut p, mut t) = ([0.0; 4], [0.0; 4]);
            p[..n].copy_from_slice(&phi[..n]);
            t[..n].copy_from_slice(&theta[at..at + n]);
            out[at..at + n].copy_from_slice(&phi[..n]);
            // SAFETY: four elements each.
            let (p, t) = unsafe { (_mm256_loadu_pd(p.as_ptr()), _mm256_loadu_pd(t.as_ptr())) };
            self.d = _mm256_add_pd(self.d, _mm256_mul_pd(t, p));
            self.q = _mm256_add_pd(self.q, _mm256_mul_pd(t, t));
            let h = _mm256_hadd_pd(self.d, self.q);
            let s = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd::<1>(h));
            (_mm_cvtsd_f64(s), _mm_cvtsd_f64(_mm_unpackhi_pd(s, s)))
        }
    }

    /// out = a ⊗ b (9 values) or (a ⊗ b) ⊗ c (27 values) for three-element
    /// factors, each product a[i]·b[j] and (a[i]·b[j])·c[k] as in the scalar
    /// loops, four lanes at a time (a run of 4 outputs is a lane pattern of
    /// one factor times a lane pattern of the other, period 3 in the last),
    /// and (θ·out, |θ|²) summed chunk by chunk as they are made.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) unsafe fn tensor3_dot(a: &[f64], b: &[f64], c: Option<&[f64]>, theta: &[f64], out: &mut [f64]) -> (f64, f64) {
        assert!(a.len() == 3 && b.len() == 3 && c.is_none_or(|c| c.len() == 3));
        let n = if c.is_some() { 27 } else { 9 };
        assert!(out.len() == n && theta.len() == n);
        // SAFETY: three elements each (asserted), read through a three-lane mask.
        let (va, vb) = unsafe {
            let m = _mm256_setr_epi64x(-1, -1, -1, 0);
            (_mm256_maskload_pd(a.as_ptr(), m), _mm256_maskload_pd(b.as_ptr(), m))
        };
        let ab0 = _mm256_mul_pd(_mm256_permute4x64_pd::<{ sel([0, 0, 0, 1]) }>(va), _mm256_permute4x64_pd::<{ sel([0, 1, 2, 0]) }>(vb));
        let ab1 = _mm256_mul_pd(_mm256_permute4x64_pd::<{ sel([1, 1, 2, 2]) }>(va), _mm256_permute4x64_pd::<{ sel([1, 2, 0, 1]) }>(vb));
        let ab8 = a[2] * b[2];
        let mut sums = Sums::new();
        let Some(c) = c else {
            // SAFETY: out and theta have 9 elements (asserted).
            unsafe {
                sums.chunk(ab0, theta, out, 0);
                sums.chunk(ab1, theta, out, 4);
                return sums.tail([ab8, 0.0, 0.0, 0.0], 1, theta, out, 8);
            }
        };
        // SAFETY: c has three elements (asserted).
        let vc = unsafe { _mm256_maskload_pd(c.as_ptr(), _mm256_setr_epi64x(-1, -1, -1, 0)) };
        let c0 = _mm256_permute4x64_pd::<{ sel([0, 1, 2, 0]) }>(vc);
        let c1 = _mm256_permute4x64_pd::<{ sel([1, 2, 0, 1]) }>(vc);
        let c2 = _mm256_permute4x64_pd::<{ sel([2, 0, 1, 2]) }>(vc);
        for (blk, g) in [ab0, ab1].into_iter().enumerate() {
            // SAFETY: out and theta have 27 elements (asserted), blk < 2.
            unsafe {
                sums.chunk(_mm256_mul_pd(_mm256_permute4x64_pd::<{ sel([0, 0, 0, 1]) }>(g), c0), theta, out, 12 * blk);
                sums.chunk(_mm256_mul_pd(_mm256_permute4x64_pd::<{ sel([1, 1, 2, 2]) }>(g), c1), theta, out, 12 * blk + 4);
                sums.chunk(_mm256_mul_pd(_mm256_permute4x64_pd::<{ sel([2, 3, 3, 3]) }>(g), c2), theta, out, 12 * blk + 8);
            }
        }
        // SAFETY: 27 elements (asserted).
        unsafe { sums.tail([ab8 * c[0], ab8 * c[1], ab8 * c[2], 0.0], 3, theta, out, 24) }
    }

    #[cfg(test)]
    mod tests {
        #[test]
        fn whole_register_tensor_products_give_the_scalar_bits() {
            if !crate::cpu::has_avx2_fma() {
                return;
            }
            let (a, b, c) = ([0.31, 1.7e-3, 0.998], [0.123456789, 0.5, 2.0 / 3.0], [1.0 / 7.0, 0.25, 0.9]);
            let t27: Vec<f64> = (0..27).map(|k| (k as f64 * 0.37).sin()).collect();
            let (mut o9, mut o27) = ([0.0; 9], [0.0; 27]);
            // SAFETY: checked above.
            let (s9, s27) = unsafe { (super::tensor3_dot(&a, &b, None, &t27[..9], &mut o9), super::tensor3_dot(&a, &b, Some(&c), &t27, &mut o27)) };
            for i in 0..3 {
                for j in 0..3 {
                    assert_eq!(o9[3 * i + j].to_bits(), (a[i] * b[j]).to_bits());
                    for k in 0..3 {
                        assert_eq!(o27[9 * i + 3 * j + k].to_bits(), ((a[i] * b[j]) * c[k]).to_bits());
                    }
                }
            }
            let l9 = crate::lanes::dot_and_norm2(&t27[..9], &o9);
            let l27 = crate::lanes::dot_and_norm2(&t27, &o27);
            assert_eq!((s9.0.to_bits(), s9.1.to_bits()), (l9.0.to_bits(), l9.1.to_bits()));
            assert_eq!((s27.0.to_bits(), s27.1.to_bits()), (l27.0.to_bits(), l27.1.to_bits()));
        }
    }
}
