//! The continuous-time loop on fixed-size storage (STYLE §7): the augmented
//! state [q, q̇, θ_f, θ_g] and the RK4 stages in arrays whose sizes are
//! compile-time constants, the controller from [`control::fixed`], and the
//! whole run compiled a second time for AVX2/FMA, chosen once per run.
//!
//! The arithmetic is [`super::run_dynamic`]'s, operation for operation (Rust
//! never fuses a multiply and an add on its own, so the wider instruction set
//! changes speed, not values): both give bit-identical results, which
//! `tests/fixed_path.rs` checks on every paper experiment.

use super::{apply_events, check_state, mass_error, new_recorder, status_error, Experiment, LoopKind, RunResult, Sample};
use crate::control::fixed::{self as cf, Output, Scratch, Weights};
use crate::error::{SimError, StepStatus};
use crate::plant::{forward_dynamics, PlantData, PlantModel};

/// The (joints, f size, g size) shapes with a fixed-size instantiation: two
/// joints with 2 to 5 centres per input, f over three inputs (the paper's
/// (q1, q2, q̇_i)) or two, g over two (q1, q2).
macro_rules! dispatch_shapes {
    ($shape:expr, $exp:expr, $trace:expr, $wide:expr; $(($nq:literal, $f:literal, $g:literal)),* $(,)?) => {
        match $shape {
            $( ($nq, $f, $g) => Some(run::<$nq, $f, $g>($exp, $trace, $wide)), )*
            _ => None,
        }
    };
}

/// Runs `exp` on fixed-size storage if its loop and shape have an
/// instantiation; `None` otherwise (the caller falls back to the dynamic path).
pub(super) fn run_if_supported(exp: &Experiment, record_trace: bool) -> Option<Result<RunResult, SimError>> {
    run_with_isa(exp, record_trace, true)
}

/// As [`run_if_supported`]; `wide = false` keeps to baseline x86-64 even where
/// the CPU has AVX2/FMA (for the test that both builds agree).
fn run_with_isa(exp: &Experiment, record_trace: bool, wide: bool) -> Option<Result<RunResult, SimError>> {
    if exp.sim.loop_kind != LoopKind::Continuous || exp.plant.nq() != 2 {
        return None;
    }
    let shape = exp.controller.uniform_sizes()?;
    dispatch_shapes!(shape, exp, record_trace, wide;
        (2, 8, 4), (2, 27, 9), (2, 64, 16), (2, 125, 25),
        (2, 4, 4), (2, 9, 9), (2, 16, 16), (2, 25, 25),
    )
}

fn run<const NQ: usize, const F: usize, const G: usize>(exp: &Experiment, record_trace: bool, wide: bool) -> Result<RunResult, SimError> {
    #[cfg(target_arch = "x86_64")]
    {
        if wide && crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features `run_avx2` is compiled for.
            return unsafe { run_avx2::<NQ, F, G>(exp, record_trace) };
        }
    }
    run_inline::<NQ, F, G>(exp, record_trace)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_avx2<const NQ: usize, const F: usize, const G: usize>(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    run_inline::<NQ, F, G>(exp, record_trace)
}

/// The augmented state X = [q, q̇, θ_f, θ_g] (or its rate).
#[derive(Clone, Copy)]
struct State<const NQ: usize, const F: usize, const G: usize> {
    q: [f64; NQ],
    qd: [f64; NQ],
    w: Weights<NQ, F, G>,
}

impl<const NQ: usize, const F: usize, const G: usize> State<NQ, F, G> {
    fn zero() -> Self {
        Self { q: [0.0; NQ], qd: [0.0; NQ], w: Weights::filled(0.0, 0.0) }
    }

    #[inline(always)]
    fn parts(&self) -> [&[f64]; 4] {
        [&self.q, &self.qd, self.w.f.as_flattened(), self.w.g.as_flattened()]
    }

    #[inline(always)]
    fn parts_mut(&mut self) -> [&mut [f64]; 4] {
        [&mut self.q, &mut self.qd, self.w.f.as_flattened_mut(), self.w.g.as_flattened_mut()]
    }

    /// self = x + c·k (an RK4 stage point).
    #[inline(always)]
    fn set_stage(&mut self, x: &Self, c: f64, k: &Self) {
        for ((o, x), k) in self.parts_mut().into_iter().zip(x.parts()).zip(k.parts()) {
            for j in 0..o.len() {
                o[j] = x[j] + c * k[j];
            }
        }
    }

    /// self += h/6 (k1 + 2 k2 + 2 k3 + k4).
    #[inline(always)]
    fn finish_rk4(&mut self, h: f64, k: &[Self; 4]) {
        let [a, b, c, d] = [k[0].parts(), k[1].parts(), k[2].parts(), k[3].parts()];
        for (p, o) in self.parts_mut().into_iter().enumerate() {
            let (a, b, c, d) = (a[p], b[p], c[p], d[p]);
            for j in 0..o.len() {
                o[j] += h / 6.0 * (a[j] + 2.0 * b[j] + 2.0 * c[j] + d[j]);
            }
        }
    }
}

/// q_r, q̇_r, q̈_r at time `t` (NaN: none yet).
struct Ref<const NQ: usize> {
    t: f64,
    q: [f64; NQ],
    qd: [f64; NQ],
    qdd: [f64; NQ],
}

/// Everything a rate evaluation reads or writes besides the state.
struct Loop<'e, const NQ: usize> {
    exp: &'e Experiment,
    plant: PlantModel,
    pdata: PlantData,
    sc: Scratch<NQ>,
    r: Ref<NQ>,
    out: Output<NQ>,
}

impl<const NQ: usize> Loop<'_, NQ> {
    /// dX/dt at (t, x) into dx, as `super::closed_loop_rate`.
    #[inline(always)]
    fn rate<const F: usize, const G: usize>(&mut self, t: f64, x: &State<NQ, F, G>, dx: &mut State<NQ, F, G>) -> Result<(), SimError> {
        let r = &mut self.r;
        // RK4 stages 2 and 3 share a time: the reference is evaluated once for both.
        if r.t != t {
            self.exp.reference.eval(t, &mut r.q, &mut r.qd, &mut r.qdd);
            r.t = t;
        }
        let status = cf::compute(&self.exp.controller, &mut self.sc, &x.w, &x.q, &x.qd, &r.q, &r.qd, &r.qdd, &mut self.out, &mut dx.w);
        if status != StepStatus::Ok {
            return Err(status_error(t, status, &x.q, &x.qd, &self.out.g_hat, &self.out.tau));
        }
        dx.q = x.qd;
        if !forward_dynamics(&self.plant, &mut self.pdata, t, &x.q, &x.qd, &self.out.tau, &mut dx.qd) {
            return Err(mass_error(t));
        }
        Ok(())
    }
}

#[inline(always)]
fn run_inline<const NQ: usize, const F: usize, const G: usize>(exp: &Experiment, record_trace: bool) -> Result<RunResult, SimError> {
    let ctrl = &exp.controller;
    debug_assert_eq!(ctrl.uniform_sizes(), Some((NQ, F, G)));
    let plant = exp.plant.clone();
    let pdata = plant.make_data();
    let mut lp = Loop::<NQ> {
        exp,
        plant,
        pdata,
        sc: Scratch::new(ctrl),
        r: Ref { t: f64::NAN, q: [0.0; NQ], qd: [0.0; NQ], qdd: [0.0; NQ] },
        out: Output::default(),
    };
    let mut x = State::<NQ, F, G> { q: [0.0; NQ], qd: [0.0; NQ], w: Weights::initial(ctrl) };
    x.q.copy_from_slice(&exp.q0);
    x.qd.copy_from_slice(&exp.qd0);
    let mut k = [State::<NQ, F, G>::zero(); 4];
    let mut tmp = State::<NQ, F, G>::zero();
    let (h, period) = (exp.sim.dt, exp.sim.control_period);
    let n = exp.sim.nperiods();
    let mut rec = new_recorder(exp, record_trace, n + 1);
    let mut next_event = 0;
    for p in 0..=n {
        let t = p as f64 * period;
        apply_events(&exp.events, &mut next_event, t, &mut lp.plant);
        // Stage 1 of the next RK4 step: its u is what the sample records.
        lp.rate(t, &x, &mut k[0])?;
        let (r, out) = (&lp.r, &lp.out);
        let s = Sample {
            q: &x.q,
            qd: &x.qd,
            q_ref: &r.q,
            qd_ref: &r.qd,
            tau: &out.tau,
            f_hat: &out.f_hat,
            g_hat: &out.g_hat,
            e_pos: &out.e_pos,
            theta_f: x.w.f.as_flattened(),
            theta_g: x.w.g.as_flattened(),
        };
        rec.sample(p, t, ctrl, s);
        if p == n {
            break;
        }
        for (stage, c) in [0.5, 0.5, 1.0].into_iter().enumerate() {
            tmp.set_stage(&x, c * h, &k[stage]);
            let (_, rest) = k.split_at_mut(stage + 1);
            lp.rate(t + c * h, &tmp, &mut rest[0])?;
        }
        x.finish_rk4(h, &k);
        ctrl.put_back(x.w.f.as_flattened_mut(), x.w.g.as_flattened_mut());
        check_state(t + h, &x.q, &x.qd)?;
    }
    Ok(RunResult { metrics: rec.acc.finish(), trace: rec.trace })
}

#[cfg(test)]
mod tests {
    use super::run_with_isa;
    use crate::scenario::Scenario;

    /// The AVX2/FMA build and the baseline build give the same bits (Rust
    /// does not contract a·b + c, and vector lanes round like scalars).
    #[test]
    fn both_instruction_sets_give_the_same_bits() {
        if !crate::cpu::has_avx2_fma() {
            return; // only one build can run on this CPU
        }
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3c.toml")).unwrap();
        let exp = Scenario::from_toml(&text, &["sim.horizon=3.0".into()], "3c").unwrap().build().unwrap();
        let wide = run_with_isa(&exp, true, true).unwrap().unwrap();
        let base = run_with_isa(&exp, true, false).unwrap().unwrap();
        let (a, b) = (wide.trace.unwrap().data, base.trace.unwrap().data);
        assert_eq!(a.len(), b.len());
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "the two builds differ");
        assert_eq!(wide.metrics, base.metrics);
    }
}
