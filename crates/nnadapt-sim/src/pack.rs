//! Runs of one structure in SIMD lanes, 4 or 8 (docs/performance.md, "Trajectories in lanes").
//!
//! A pack is a [`Plant`] and a [`Controller`] whose vectors hold N runs, element j of
//! run k at Nj + k, so that one closed loop ([`crate::closed_loop`]) runs them: its RK4 is
//! element-wise, and the pack's plant and controller evaluate the generic bodies of the
//! two-link arm or of a chain's articulated-body algorithm, and of `nn_adaptive`, with
//! [`F64s`] values (N lanes: 4 with AVX2, 8 with AVX-512). Lane k gives the bits of run k
//! alone (`tests/packs.rs`). Each run keeps its own arm, unmodelled terms, events, initial
//! state and metrics; they share the reference, the controller and `[sim]`.
//!
//! Packs serve the batch ([`crate::batch`]). A run that fails in a pack (a diverging lane, a
//! controller that cannot act) is found by running the failed period again on the scalar
//! path from each lane's state ([`crate::closed_loop::period_error`]); it gets that error,
//! which is its run's alone (time, signal and reason), and its lane then follows a live one
//! while the others go on. Every run's result is exactly the scalar run's.

use nnadapt_core::control::nn_adaptive::{compute_packed, ControlOutput, Workspace};
use nnadapt_core::control::{Controller, NnAdaptive, Observable, RefSample};
use nnadapt_core::cpu;
use nnadapt_core::error::ConfigError;
use std::sync::Arc;

use nnadapt_core::plant::chain::spatial::RigidInertia;
use nnadapt_core::plant::two_link::ArmLanes;
use nnadapt_core::plant::{cholesky2_solve, ChainData, ChainModel, ChainParam, ChainPlant, Plant, Term, TermLanes, TwoLinkArm, TwoLinkParam, TwoLinkPlant};
use nnadapt_core::lanes::LaneReal;
use nnadapt_core::plant::chain::spatial::SpatialReal;
use nnadapt_core::real::{as_lanes, as_lanes_mut, F64s, Mask, Real};
use nnadapt_core::StepStatus;

use crate::closed_loop::{period_error, run_pack_setup, LaneProbe, RunResult};
use crate::error::SimError;
use crate::event::Event;
use crate::experiment::{Experiment, Setup, SimSettings};
use crate::registry::{AnyController, AnyPlant};

/// The number type of a pack of N runs: `F64s<N>` (4 or 8 lanes) with the elementary functions,
/// lane sums and spatial algebra the pack's plant and controller evaluate.
pub trait Packed: LaneReal + SpatialReal {}
impl<T: LaneReal + SpatialReal> Packed for T {}

/// Runs per pack on this CPU: 8 where the 8-lane loop runs ([`lane_counts`]), else 4 (AVX2's
/// f64 lanes; also what a CPU without AVX2 gets, whose packs still share the reference and the loop).
pub fn lanes() -> usize {
    *lane_counts().last().expect("packs of 4 in every build")
}

/// The lane counts a pack may have here: 4, and 8 in a `lanes8` build on a CPU with every
/// feature of [`cpu::AVX512`] (the one copy of the 8-lane loop is compiled for them).
pub fn lane_counts() -> &'static [usize] {
    static COUNTS: std::sync::OnceLock<&'static [usize]> = std::sync::OnceLock::new();
    COUNTS.get_or_init(|| if cfg!(feature = "lanes8") && cpu::missing_avx512().is_empty() { &[4, 8] } else { &[4] })
}

/// The loop of a pack of N lanes: [`run_pack_setup`] for 4, `run_pack8_setup` (`lanes8`
/// feature; AVX-512 only) for 8.
pub(crate) trait PackLoop {
    fn run<P: Plant, C: Controller>(s: Setup<'_, P, C>, probe: &mut LaneProbe<'_>) -> Result<Vec<Result<RunResult, SimError>>, SimError>;
}

impl PackLoop for [(); 4] {
    fn run<P: Plant, C: Controller>(s: Setup<'_, P, C>, probe: &mut LaneProbe<'_>) -> Result<Vec<Result<RunResult, SimError>>, SimError> {
        run_pack_setup(s, probe)
    }
}

#[cfg(feature = "lanes8")]
impl PackLoop for [(); 8] {
    fn run<P: Plant, C: Controller>(s: Setup<'_, P, C>, probe: &mut LaneProbe<'_>) -> Result<Vec<Result<RunResult, SimError>>, SimError> {
        crate::closed_loop::run_pack8_setup(s, probe)
    }
}

/// Element j of lane k of a packed vector of N lanes.
#[inline(always)]
pub fn at<const N: usize>(j: usize, k: usize) -> usize {
    N * j + k
}

/// Lane k of a packed vector of N lanes into `out` (its own length).
#[inline(always)]
pub fn gather<const N: usize>(packed: &[f64], k: usize, out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        *o = packed[at::<N>(j, k)];
    }
}

/// N vectors of one length, packed.
pub fn interleave<const N: usize>(lanes: [&[f64]; N]) -> Vec<f64> {
    let n = lanes[0].len();
    (0..n * N).map(|i| lanes[i % N][i / N]).collect()
}

/// 0, 1, …, N − 1: every lane follows itself.
fn own<const N: usize>() -> [usize; N] {
    std::array::from_fn(|k| k)
}

/// A parameter of one lane's arm, for that lane's events.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackParam<P> {
    pub lane: usize,
    pub param: P,
}

/// Term j of every lane (one kind per j), lane k with the terms `of[k]`; `None` unless the
/// members' terms match kind for kind.
fn term_lanes<const N: usize>(members: [&[Term]; N], of: [usize; N]) -> Option<Vec<TermLanes<F64s<N>>>>
where
    F64s<N>: Packed,
{
    let n = members[0].len();
    if members.iter().any(|m| m.len() != n) {
        return None;
    }
    (0..n).map(|j| TermLanes::pack(&of.map(|k| &members[k][j]))).collect()
}

/// The lanes an event of lane `lane` applies to: those that follow it (`of`), itself
/// included; none when it is a failed run's lane (it follows another).
fn event_lanes<const N: usize>(of: &[usize; N], lane: usize) -> impl Iterator<Item = usize> + '_ {
    (0..N).filter(move |&k| of[lane] == lane && of[k] == lane)
}

/// N two-link arms, each with its own unmodelled terms.
#[derive(Debug, Clone)]
pub struct PackPlant<const N: usize> {
    members: [TwoLinkPlant; N],
}

impl<const N: usize> PackPlant<N>
where
    F64s<N>: Packed,
{
    /// `None` unless the members' unmodelled terms match kind for kind.
    fn new(members: [TwoLinkPlant; N]) -> Option<Self> {
        let p = Self { members };
        p.terms(own()).map(|_| p)
    }

    fn terms(&self, of: [usize; N]) -> Option<Vec<TermLanes<F64s<N>>>> {
        term_lanes(self.members.each_ref().map(|m| m.terms.as_slice()), of)
    }
}

/// The N arms' current parameters, also as lanes; lane k follows member `of[k]` (itself
/// but for a failed run's lane).
#[derive(Debug, Clone)]
pub struct PackPlantData<const N: usize> {
    arms: [TwoLinkArm; N],
    lanes: ArmLanes<F64s<N>>,
    terms: Vec<TermLanes<F64s<N>>>,
    of: [usize; N],
}

fn arm_lanes<const N: usize>(arms: &[TwoLinkArm; N]) -> ArmLanes<F64s<N>>
where
    F64s<N>: Packed,
{
    let f = |g: fn(&TwoLinkArm) -> f64| F64s::from_fn(|k| g(&arms[k]));
    ArmLanes { l1: f(|a| a.l1), l2: f(|a| a.l2), m1: f(|a| a.m1), m2: f(|a| a.m2), gravity: f(|a| a.gravity) }
}

/// The packed n × n M: lane k's M(q_k) on its own slots, zero across lanes.
fn packed_mass_matrix<const N: usize>(nq: usize, m: &mut [f64], mut lane: impl FnMut(usize, &[f64], &mut [f64]), q: &[f64]) {
    let n = nq * N;
    m[..n * n].fill(0.0);
    let (mut qk, mut mk) = (vec![0.0; nq], vec![0.0; nq * nq]);
    for k in 0..N {
        gather::<N>(q, k, &mut qk);
        lane(k, &qk, &mut mk);
        for i in 0..nq {
            for j in 0..nq {
                m[at::<N>(i, k) * n + at::<N>(j, k)] = mk[nq * i + j];
            }
        }
    }
}

/// A per-joint function of (q, q̇) lane by lane into the packed `out`.
fn packed_by_lane<const N: usize>(nq: usize, q: &[f64], qd: &[f64], out: &mut [f64], mut lane: impl FnMut(usize, &[f64], &[f64], &mut [f64])) {
    let (mut qk, mut qdk, mut ok) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    for k in 0..N {
        gather::<N>(q, k, &mut qk);
        gather::<N>(qd, k, &mut qdk);
        lane(k, &qk, &qdk, &mut ok);
        for (j, v) in ok.iter().enumerate() {
            out[at::<N>(j, k)] = *v;
        }
    }
}

impl<const N: usize> Plant for PackPlant<N>
where
    F64s<N>: Packed,
{
    type Data = PackPlantData<N>;
    type Param = PackParam<TwoLinkParam>;

    fn nq(&self) -> usize {
        2 * N
    }
    fn rigid(&self) -> Self {
        Self { members: self.members.clone().map(|p| p.rigid()) }
    }
    fn make_data(&self) -> PackPlantData<N> {
        let of = own();
        let arms = of.map(|k| self.members[k].arm);
        PackPlantData { lanes: arm_lanes(&arms), arms, terms: self.terms(of).expect("checked by PackPlant::new"), of }
    }
    fn set_param(&self, d: &mut PackPlantData<N>, p: PackParam<TwoLinkParam>, value: f64) -> Result<(), ConfigError> {
        if d.of[p.lane] != p.lane {
            return Ok(());
        }
        let arm = d.arms[p.lane].with_param(p.param, value)?;
        for k in event_lanes(&d.of, p.lane) {
            d.arms[k] = arm;
        }
        d.lanes = arm_lanes(&d.arms);
        Ok(())
    }
    fn copy_lane(&self, d: &mut PackPlantData<N>, from: usize, to: usize) {
        d.of[to] = d.of[from];
        d.arms[to] = d.arms[from];
        d.lanes = arm_lanes(&d.arms);
        d.terms = self.terms(d.of).expect("checked by PackPlant::new");
    }
    fn mass_matrix(&self, d: &mut PackPlantData<N>, q: &[f64], m: &mut [f64]) {
        packed_mass_matrix::<N>(2, m, |k, q, mk| d.arms[k].mass_matrix(q, mk), q);
    }
    fn bias(&self, d: &mut PackPlantData<N>, q: &[f64], qd: &[f64], out: &mut [f64]) {
        packed_by_lane::<N>(2, q, qd, out, |k, q, qd, o| d.arms[k].bias(q, qd, o));
    }
    fn gravity(&self, d: &mut PackPlantData<N>, q: &[f64], out: &mut [f64]) {
        packed_by_lane::<N>(2, q, q, out, |k, q, _, o| d.arms[k].gravity_torques(q, o));
    }
    /// The two-link forward dynamics of `TwoLinkPlant` in lanes: M and c + g from the arms'
    /// lanes, the unmodelled terms in the plants' order (each lane its coefficients), the 2 × 2 Cholesky.
    #[inline(always)]
    fn forward_dynamics(&self, d: &mut PackPlantData<N>, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool {
        let (q4, qd4, u4) = (as_lanes::<N>(q), as_lanes::<N>(qd), as_lanes::<N>(u));
        let (m, mut rhs) = d.lanes.mass_and_bias([q4[0], q4[1]], [qd4[0], qd4[1]]);
        for term in &d.terms {
            term.add_into(t, &q4[..2], &qd4[..2], &mut rhs);
        }
        match cholesky2_solve(m, [u4[0] - rhs[0], u4[1] - rhs[1]]) {
            Some(x) => {
                as_lanes_mut::<N>(qdd)[..2].copy_from_slice(&x);
                true
            }
            None => false,
        }
    }
    fn lane_of(&self, p: PackParam<TwoLinkParam>) -> usize {
        p.lane
    }
    fn energy(&self, d: &mut PackPlantData<N>, q: &[f64], qd: &[f64]) -> f64 {
        (0..N)
            .map(|k| {
                let mut dk = self.members[k].make_data();
                dk.arm = d.arms[k];
                self.members[k].energy(&mut dk, &[q[at::<N>(0, k)], q[at::<N>(1, k)]], &[qd[at::<N>(0, k)], qd[at::<N>(1, k)]])
            })
            .sum()
    }
}

/// N chains of one model (URDF, MJCF or built in), each with its own unmodelled terms
/// and payload events.
#[derive(Debug, Clone)]
pub struct PackChain<const N: usize> {
    members: [ChainPlant; N],
}

impl<const N: usize> PackChain<N>
where
    F64s<N>: Packed,
{
    /// `None` unless the members share one model and their terms match kind for kind.
    fn new(members: [ChainPlant; N]) -> Option<Self> {
        if members[1..].iter().any(|m| !same_model(&members[0].model, &m.model)) {
            return None;
        }
        let p = Self { members };
        p.terms(own()).map(|_| p)
    }

    fn terms(&self, of: [usize; N]) -> Option<Vec<TermLanes<F64s<N>>>> {
        term_lanes(self.members.each_ref().map(|m| m.terms.as_slice()), of)
    }

    fn model(&self) -> &ChainModel {
        &self.members[0].model
    }
}

fn same_model(a: &Arc<ChainModel>, b: &Arc<ChainModel>) -> bool {
    Arc::ptr_eq(a, b) || a == b
}

/// The N chains' current inertias (per lane, and as lanes for the ABA), the terms as
/// lanes, and a chain's data for the lane-by-lane algorithms.
#[derive(Debug, Clone)]
pub struct PackChainData<const N: usize> {
    lanes: ChainData<F64s<N>>,
    inertia: [Vec<RigidInertia>; N],
    terms: Vec<TermLanes<F64s<N>>>,
    of: [usize; N],
    tau: Vec<F64s<N>>,
    one: ChainData,
}

impl<const N: usize> PackChainData<N>
where
    F64s<N>: Packed,
{
    /// Body b's inertia as lanes, from each lane's.
    fn set_body(&mut self, b: usize) {
        let inertia = &self.inertia;
        self.lanes.inertia[b] = RigidInertia::from_lanes(|k| inertia[k][b]);
    }
    /// Lane k's chain data (its inertias) for a lane-by-lane algorithm.
    fn lane(&mut self, k: usize) -> &mut ChainData {
        self.one.inertia.copy_from_slice(&self.inertia[k]);
        &mut self.one
    }
}

impl<const N: usize> Plant for PackChain<N>
where
    F64s<N>: Packed,
{
    type Data = PackChainData<N>;
    type Param = PackParam<ChainParam>;

    fn nq(&self) -> usize {
        self.model().nq() * N
    }
    fn rigid(&self) -> Self {
        Self { members: self.members.clone().map(|p| p.rigid()) }
    }
    fn make_data(&self) -> PackChainData<N> {
        let of = own();
        let one = self.members[0].make_data();
        PackChainData {
            lanes: self.model().make_data_r(),
            inertia: of.map(|_| one.inertia.clone()),
            terms: self.terms(of).expect("checked by PackChain::new"),
            of,
            tau: vec![F64s::default(); self.model().nq()],
            one,
        }
    }
    fn set_param(&self, d: &mut PackChainData<N>, p: PackParam<ChainParam>, value: f64) -> Result<(), ConfigError> {
        if d.of[p.lane] != p.lane {
            return Ok(());
        }
        // The member's own check and inertia, on a chain's data.
        self.members[p.lane].set_param(&mut d.one, p.param, value)?;
        let ChainParam::Payload { body, .. } = p.param;
        let new = d.one.inertia[body];
        for k in event_lanes(&d.of, p.lane) {
            d.inertia[k][body] = new;
        }
        d.set_body(body);
        Ok(())
    }
    fn copy_lane(&self, d: &mut PackChainData<N>, from: usize, to: usize) {
        d.of[to] = d.of[from];
        d.inertia[to] = d.inertia[from].clone();
        for b in 0..self.model().nq() {
            d.set_body(b);
        }
        d.terms = self.terms(d.of).expect("checked by PackChain::new");
    }
    fn mass_matrix(&self, d: &mut PackChainData<N>, q: &[f64], m: &mut [f64]) {
        let model = self.model();
        packed_mass_matrix::<N>(model.nq(), m, |k, q, mk| model.crba(d.lane(k), q, mk), q);
    }
    fn bias(&self, d: &mut PackChainData<N>, q: &[f64], qd: &[f64], out: &mut [f64]) {
        let model = self.model();
        packed_by_lane::<N>(model.nq(), q, qd, out, |k, q, qd, o| model.rnea(d.lane(k), q, qd, None, true, o));
    }
    fn gravity(&self, d: &mut PackChainData<N>, q: &[f64], out: &mut [f64]) {
        let model = self.model();
        packed_by_lane::<N>(model.nq(), q, q, out, |k, q, _, o| model.gravity(d.lane(k), q, o));
    }
    /// `ChainPlant`'s forward dynamics in lanes: the unmodelled terms in the plants' order
    /// (each lane its coefficients), then the ABA on each lane's inertias.
    #[inline(always)]
    fn forward_dynamics(&self, d: &mut PackChainData<N>, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool {
        let (q4, qd4, u4) = (as_lanes::<N>(q), as_lanes::<N>(qd), as_lanes::<N>(u));
        let tau = &mut d.tau;
        tau.fill(F64s::default());
        for term in &d.terms {
            term.add_into(t, q4, qd4, tau);
        }
        for (ti, ui) in tau.iter_mut().zip(u4) {
            *ti = *ui - *ti;
        }
        self.model().aba_r(&mut d.lanes, q4, qd4, tau, as_lanes_mut::<N>(qdd)).all()
    }
    fn lane_of(&self, p: PackParam<ChainParam>) -> usize {
        p.lane
    }
    fn energy(&self, d: &mut PackChainData<N>, q: &[f64], qd: &[f64]) -> f64 {
        let (model, nq) = (self.model(), self.model().nq());
        let (mut qk, mut qdk) = (vec![0.0; nq], vec![0.0; nq]);
        (0..N)
            .map(|k| {
                gather::<N>(q, k, &mut qk);
                gather::<N>(qd, k, &mut qdk);
                model.energy(d.lane(k), &qk, &qdk)
            })
            .sum()
    }
}

/// The paper's controller on N runs at once.
#[derive(Debug, Clone)]
pub struct PackController<const N: usize> {
    inner: NnAdaptive,
}

/// `compute_packed`'s buffers.
#[derive(Debug, Clone)]
pub struct PackControllerData<const N: usize> {
    out: ControlOutput<F64s<N>>,
    ws: Workspace<F64s<N>>,
}

impl<const N: usize> Controller for PackController<N>
where
    F64s<N>: Packed,
{
    type Data = PackControllerData<N>;

    fn nq(&self) -> usize {
        N * self.inner.nq()
    }
    fn state_len(&self) -> usize {
        N * self.inner.state_len()
    }
    fn make_data(&self) -> PackControllerData<N> {
        let (out, ws) = self.inner.make_buffers();
        PackControllerData { out, ws }
    }
    fn initial_state(&self, state: &mut [f64]) {
        let mut one = vec![0.0; self.inner.state_len()];
        self.inner.initial_state(&mut one);
        state.copy_from_slice(&interleave::<N>([one.as_slice(); N]));
    }
    #[inline(always)]
    fn compute(&self, d: &mut PackControllerData<N>, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        let nf = self.inner.nf();
        let (tf, tg) = as_lanes::<N>(state).split_at(nf);
        let (dtf, dtg) = as_lanes_mut::<N>(rate).split_at_mut(nf);
        let status = compute_packed(&self.inner, &mut d.ws, tf, tg, as_lanes::<N>(q), as_lanes::<N>(qd), r, &mut d.out, dtf, dtg);
        as_lanes_mut::<N>(u).copy_from_slice(&d.out.tau);
        status
    }
    #[inline(always)]
    fn put_back(&self, state: &mut [f64]) {
        let (f, g) = as_lanes_mut::<N>(state).split_at_mut(self.inner.nf());
        self.inner.put_back_r(f, g);
    }
    fn observables(&self) -> &'static [Observable] {
        self.inner.observables()
    }
    fn lanes(&self) -> usize {
        N
    }
    // Inlined into the loop, so compiled with its instruction set (AVX2 or AVX-512 where the CPU has it).
    #[inline(always)]
    fn observe_lanes(&self, d: &PackControllerData<N>, state: &[f64], out: &mut [f64], ok: &mut [bool]) {
        // The weights' summary of all lanes in one pass, written packed: (f̂, ĝ, |θ_f|, |θ_g|, min θ_g).
        let nq = self.inner.nq();
        let (tf, tg) = as_lanes::<N>(state).split_at(self.inner.nf());
        let out = as_lanes_mut::<N>(out);
        out[..nq].copy_from_slice(&d.out.f_hat);
        out[nq..2 * nq].copy_from_slice(&d.out.g_hat);
        let (nf, rest) = out[2 * nq..5 * nq].split_at_mut(nq);
        let (ng, gmin) = rest.split_at_mut(nq);
        let mask = self.inner.summary_after_compute(&d.ws, tf, tg, 1e-9, nf, ng, gmin);
        for (k, o) in ok.iter_mut().enumerate().take(N) {
            *o = mask.test(k);
        }
    }
}

/// Most joints of a packed arm (a chain of more runs alone).
const MAX_PACK_JOINTS: usize = 12;

/// Whether `e` can share a pack with `first` (checked on the built experiments).
fn same_structure(first: &Experiment, e: &Experiment) -> bool {
    let kinds = |a: &[Term], b: &[Term]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.kind() == y.kind());
    let plants_match = match (&first.plant, &e.plant) {
        (AnyPlant::TwoLink(a, _), AnyPlant::TwoLink(b, _)) => kinds(&a.terms, &b.terms),
        (AnyPlant::Chain(a, _), AnyPlant::Chain(b, _)) => kinds(&a.terms, &b.terms) && same_model(&a.model, &b.model),
        _ => false,
    };
    plants_match
        && matches!((&first.controller, &e.controller), (AnyController::NnAdaptive(a), AnyController::NnAdaptive(b)) if a == b)
        && first.reference == e.reference
        && first.sim == e.sim
        && first.initial_state.is_some() == e.initial_state.is_some()
        && packable(e, false)
        && first.task.is_none()
}

/// Whether an experiment can run in a pack at all.
fn packable(e: &Experiment, record_trace: bool) -> bool {
    !record_trace
        && e.task.is_none()
        // Either loop; sensors and actuators (noise, delay, quantisation) run alone.
        && e.sim.sensors.is_none()
        && e.sim.actuators.is_none()
        && !e.sim.external_engine
        && match &e.plant {
            AnyPlant::TwoLink(..) => true,
            AnyPlant::Chain(c, _) => c.model.nq() <= MAX_PACK_JOINTS,
        }
        && matches!(e.controller, AnyController::NnAdaptive(_))
}

/// How a batch is cut: consecutive runs of one structure in packs of `lanes` ([`lane_counts`];
/// with 8, packs of 4 where 8 do not fill), the rest alone (all of them with `lanes` = 1).
pub fn plan(exps: &[Experiment], record_trace: bool, lanes: usize) -> Vec<std::ops::Range<usize>> {
    // The widest pack that fills: with 8, what cannot fill one goes in packs of 4 before runs alone.
    let fits = |i: usize, n: usize| i + n <= exps.len() && packable(&exps[i], record_trace) && exps[i + 1..i + n].iter().all(|e| same_structure(&exps[i], e));
    let mut units = Vec::new();
    let mut i = 0;
    while i < exps.len() {
        let n = lane_counts().iter().rev().copied().filter(|&n| n <= lanes).find(|&n| fits(i, n)).unwrap_or(1);
        units.push(i..i + n);
        i += n;
    }
    units
}

/// Runs 4 or 8 experiments of one structure ([`plan`]) in lanes, a result or error per run;
/// `None` when the pack cannot run or stops for a reason that is no run's (Ctrl-C, or a
/// failure that no lane's run alone gives, which would be a bug).
pub fn run_pack(exps: &[Experiment]) -> Option<Vec<Result<RunResult, SimError>>> {
    if !lane_counts().contains(&exps.len()) || !packable(&exps[0], false) || !exps[1..].iter().all(|e| same_structure(&exps[0], e)) {
        return None;
    }
    match exps.len() {
        4 => run_pack_n::<4>(exps),
        #[cfg(feature = "lanes8")]
        8 => run_pack_n::<8>(exps),
        _ => None,
    }
}

fn run_pack_n<const N: usize>(exps: &[Experiment]) -> Option<Vec<Result<RunResult, SimError>>>
where
    [(); N]: PackLoop,
    F64s<N>: Packed,
{
    let e: [&Experiment; N] = std::array::from_fn(|k| &exps[k]);
    match &e[0].plant {
        AnyPlant::TwoLink(..) => {
            let plant = PackPlant::new(e.map(|x| match &x.plant {
                AnyPlant::TwoLink(p, _) => p.clone(),
                _ => unreachable!("same_structure: one plant kind"),
            }))?;
            let events = lane_events(e, |p| match p {
                AnyPlant::TwoLink(_, ev) => ev.as_slice(),
                _ => &[],
            });
            run_lanes::<N, _>(e, &plant, &events)
        }
        AnyPlant::Chain(..) => {
            let plant = PackChain::new(e.map(|x| match &x.plant {
                AnyPlant::Chain(p, _) => p.clone(),
                _ => unreachable!("same_structure: one plant kind"),
            }))?;
            let events = lane_events(e, |p| match p {
                AnyPlant::Chain(_, ev) => ev.as_slice(),
                _ => &[],
            });
            run_lanes::<N, _>(e, &plant, &events)
        }
    }
}

/// Every lane's events, each marked with its lane, sorted by time (stably: a lane's own
/// events keep their order).
fn lane_events<P: Copy, const N: usize>(e: [&Experiment; N], of: impl Fn(&AnyPlant) -> &[Event<P>]) -> Vec<Event<PackParam<P>>> {
    let mut events: Vec<Event<PackParam<P>>> = Vec::new();
    for (lane, x) in e.iter().enumerate() {
        events.extend(of(&x.plant).iter().map(|v| Event { t: v.t, param: PackParam { lane, param: v.param }, value: v.value }));
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    events
}

/// The pack's run on `plant`, with the controller, reference and `[sim]` the runs share.
fn run_lanes<const N: usize, P: Plant>(e: [&Experiment; N], plant: &P, events: &[Event<P::Param>]) -> Option<Vec<Result<RunResult, SimError>>>
where
    [(); N]: PackLoop,
    F64s<N>: Packed,
{
    let AnyController::NnAdaptive(inner) = &e[0].controller else { unreachable!("plan packs nn_adaptive only") };
    let controller = PackController::<N> { inner: inner.clone() };
    let sim = SimSettings { torque_limit: interleave::<N>([e[0].sim.torque_limit.as_slice(); N]), ..e[0].sim.clone() };
    let (q0, qd0) = (interleave(e.map(|x| x.q0.as_slice())), interleave(e.map(|x| x.qd0.as_slice())));
    let init = e[0].initial_state.is_some().then(|| interleave(e.map(|x| x.initial_state.as_deref().unwrap_or(&[]))));
    let s: Setup<'_, P, PackController<N>> = Setup {
        plant,
        events,
        controller: &controller,
        reference: &e[0].reference,
        q0: &q0,
        qd0: &qd0,
        sim: &sim,
        task: None,
        initial_state: init.as_deref(),
    };
    // A failed period's lane, run again alone from that lane's state. Its controller is nn_adaptive,
    // as every lane's: not `with_setup!`, which would compile the period for every controller kind.
    let mut probe = |lane: usize, k: usize, x: &[f64]| {
        let AnyController::NnAdaptive(c) = &e[lane].controller else { unreachable!("plan packs nn_adaptive only") };
        crate::with_plant!(&e[lane].plant, |p, ev| period_error(e[lane].setup(p, ev, c), k, x))
    };
    <[(); N]>::run(s, &mut probe).ok()
}
