//! Four runs of one structure in SIMD lanes (docs/performance.md, "Trajectories in lanes").
//!
//! A pack is a [`Plant`] and a [`Controller`] whose vectors hold four runs, element j of
//! run k at 4j + k, so that one closed loop ([`crate::closed_loop`]) runs them: its RK4 is
//! element-wise, and the pack's plant and controller evaluate the generic bodies of the
//! two-link arm or of a chain's articulated-body algorithm, and of `nn_adaptive`, with
//! [`F64x4`] values. Lane k gives the bits of run k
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
use nnadapt_core::error::ConfigError;
use std::sync::Arc;

use nnadapt_core::plant::chain::spatial::RigidInertia;
use nnadapt_core::plant::two_link::ArmLanes;
use nnadapt_core::plant::{cholesky2_solve, ChainData, ChainModel, ChainParam, ChainPlant, Plant, Term, TermLanes, TwoLinkArm, TwoLinkParam, TwoLinkPlant};
use nnadapt_core::real::{as_x4, as_x4_mut, F64x4, Mask, Real};
use nnadapt_core::StepStatus;

use crate::closed_loop::{period_error, run_pack_setup, RunResult};
use crate::error::SimError;
use crate::event::Event;
use crate::experiment::{Experiment, Setup, SimSettings};
use crate::registry::{AnyController, AnyPlant};

/// Runs per pack: the f64 lanes of AVX2.
pub const LANES: usize = 4;

/// Element j of lane k of a packed vector.
#[inline(always)]
pub fn at(j: usize, k: usize) -> usize {
    LANES * j + k
}

/// Lane k of a packed vector into `out` (its own length).
#[inline(always)]
pub fn gather(packed: &[f64], k: usize, out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        *o = packed[at(j, k)];
    }
}

/// Four vectors of one length, packed.
pub fn interleave(lanes: [&[f64]; LANES]) -> Vec<f64> {
    let n = lanes[0].len();
    (0..n * LANES).map(|i| lanes[i % LANES][i / LANES]).collect()
}

/// A parameter of one lane's arm, for that lane's events.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackParam<P> {
    pub lane: usize,
    pub param: P,
}

/// Term j of every lane (one kind per j), lane k with the terms `of[k]`; `None` unless the
/// members' terms match kind for kind.
fn term_lanes(members: [&[Term]; LANES], of: [usize; LANES]) -> Option<Vec<TermLanes<F64x4>>> {
    let n = members[0].len();
    if members.iter().any(|m| m.len() != n) {
        return None;
    }
    (0..n).map(|j| TermLanes::pack(&of.map(|k| &members[k][j]))).collect()
}

/// The lanes an event of lane `lane` applies to: those that follow it (`of`), itself
/// included; none when it is a failed run's lane (it follows another).
fn event_lanes(of: &[usize; LANES], lane: usize) -> impl Iterator<Item = usize> + '_ {
    (0..LANES).filter(move |&k| of[lane] == lane && of[k] == lane)
}

/// Four two-link arms, each with its own unmodelled terms.
#[derive(Debug, Clone)]
pub struct PackPlant {
    members: [TwoLinkPlant; LANES],
}

impl PackPlant {
    /// `None` unless the members' unmodelled terms match kind for kind.
    fn new(members: [TwoLinkPlant; LANES]) -> Option<Self> {
        let p = Self { members };
        p.terms([0, 1, 2, 3]).map(|_| p)
    }

    fn terms(&self, of: [usize; LANES]) -> Option<Vec<TermLanes<F64x4>>> {
        term_lanes(self.members.each_ref().map(|m| m.terms.as_slice()), of)
    }
}

/// The four arms' current parameters, also as lanes; lane k follows member `of[k]` (itself
/// but for a failed run's lane).
#[derive(Debug, Clone)]
pub struct PackPlantData {
    arms: [TwoLinkArm; LANES],
    lanes: ArmLanes<F64x4>,
    terms: Vec<TermLanes<F64x4>>,
    of: [usize; LANES],
}

fn arm_lanes(arms: &[TwoLinkArm; LANES]) -> ArmLanes<F64x4> {
    let f = |g: fn(&TwoLinkArm) -> f64| F64x4::from_fn(|k| g(&arms[k]));
    ArmLanes { l1: f(|a| a.l1), l2: f(|a| a.l2), m1: f(|a| a.m1), m2: f(|a| a.m2), gravity: f(|a| a.gravity) }
}

/// The packed n × n M: lane k's M(q_k) on its own slots, zero across lanes.
fn packed_mass_matrix(nq: usize, m: &mut [f64], mut lane: impl FnMut(usize, &[f64], &mut [f64]), q: &[f64]) {
    let n = nq * LANES;
    m[..n * n].fill(0.0);
    let (mut qk, mut mk) = (vec![0.0; nq], vec![0.0; nq * nq]);
    for k in 0..LANES {
        gather(q, k, &mut qk);
        lane(k, &qk, &mut mk);
        for i in 0..nq {
            for j in 0..nq {
                m[at(i, k) * n + at(j, k)] = mk[nq * i + j];
            }
        }
    }
}

/// A per-joint function of (q, q̇) lane by lane into the packed `out`.
fn packed_by_lane(nq: usize, q: &[f64], qd: &[f64], out: &mut [f64], mut lane: impl FnMut(usize, &[f64], &[f64], &mut [f64])) {
    let (mut qk, mut qdk, mut ok) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    for k in 0..LANES {
        gather(q, k, &mut qk);
        gather(qd, k, &mut qdk);
        lane(k, &qk, &qdk, &mut ok);
        for (j, v) in ok.iter().enumerate() {
            out[at(j, k)] = *v;
        }
    }
}

impl Plant for PackPlant {
    type Data = PackPlantData;
    type Param = PackParam<TwoLinkParam>;

    fn nq(&self) -> usize {
        2 * LANES
    }
    fn rigid(&self) -> Self {
        Self { members: self.members.clone().map(|p| p.rigid()) }
    }
    fn make_data(&self) -> PackPlantData {
        let of = [0, 1, 2, 3];
        let arms = of.map(|k| self.members[k].arm);
        PackPlantData { lanes: arm_lanes(&arms), arms, terms: self.terms(of).expect("checked by PackPlant::new"), of }
    }
    fn set_param(&self, d: &mut PackPlantData, p: PackParam<TwoLinkParam>, value: f64) -> Result<(), ConfigError> {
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
    fn copy_lane(&self, d: &mut PackPlantData, from: usize, to: usize) {
        d.of[to] = d.of[from];
        d.arms[to] = d.arms[from];
        d.lanes = arm_lanes(&d.arms);
        d.terms = self.terms(d.of).expect("checked by PackPlant::new");
    }
    fn mass_matrix(&self, d: &mut PackPlantData, q: &[f64], m: &mut [f64]) {
        packed_mass_matrix(2, m, |k, q, mk| d.arms[k].mass_matrix(q, mk), q);
    }
    fn bias(&self, d: &mut PackPlantData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        packed_by_lane(2, q, qd, out, |k, q, qd, o| d.arms[k].bias(q, qd, o));
    }
    fn gravity(&self, d: &mut PackPlantData, q: &[f64], out: &mut [f64]) {
        packed_by_lane(2, q, q, out, |k, q, _, o| d.arms[k].gravity_torques(q, o));
    }
    /// The two-link forward dynamics of `TwoLinkPlant` in lanes: M and c + g from the arms'
    /// lanes, the unmodelled terms in the plants' order (each lane its coefficients), the 2 × 2 Cholesky.
    #[inline(always)]
    fn forward_dynamics(&self, d: &mut PackPlantData, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool {
        let (q4, qd4, u4) = (as_x4(q), as_x4(qd), as_x4(u));
        let (m, mut rhs) = d.lanes.mass_and_bias([q4[0], q4[1]], [qd4[0], qd4[1]]);
        for term in &d.terms {
            term.add_into(t, &q4[..2], &qd4[..2], &mut rhs);
        }
        match cholesky2_solve(m, [u4[0] - rhs[0], u4[1] - rhs[1]]) {
            Some(x) => {
                as_x4_mut(qdd)[..2].copy_from_slice(&x);
                true
            }
            None => false,
        }
    }
    fn lane_of(&self, p: PackParam<TwoLinkParam>) -> usize {
        p.lane
    }
    fn energy(&self, d: &mut PackPlantData, q: &[f64], qd: &[f64]) -> f64 {
        (0..LANES)
            .map(|k| {
                let mut dk = self.members[k].make_data();
                dk.arm = d.arms[k];
                self.members[k].energy(&mut dk, &[q[at(0, k)], q[at(1, k)]], &[qd[at(0, k)], qd[at(1, k)]])
            })
            .sum()
    }
}

/// Four chains of one model (URDF, MJCF or built in), each with its own unmodelled terms
/// and payload events.
#[derive(Debug, Clone)]
pub struct PackChain {
    members: [ChainPlant; LANES],
}

impl PackChain {
    /// `None` unless the members share one model and their terms match kind for kind.
    fn new(members: [ChainPlant; LANES]) -> Option<Self> {
        if members[1..].iter().any(|m| !same_model(&members[0].model, &m.model)) {
            return None;
        }
        let p = Self { members };
        p.terms([0, 1, 2, 3]).map(|_| p)
    }

    fn terms(&self, of: [usize; LANES]) -> Option<Vec<TermLanes<F64x4>>> {
        term_lanes(self.members.each_ref().map(|m| m.terms.as_slice()), of)
    }

    fn model(&self) -> &ChainModel {
        &self.members[0].model
    }
}

fn same_model(a: &Arc<ChainModel>, b: &Arc<ChainModel>) -> bool {
    Arc::ptr_eq(a, b) || a == b
}

/// The four chains' current inertias (per lane, and as lanes for the ABA), the terms as
/// lanes, and a chain's data for the lane-by-lane algorithms.
#[derive(Debug, Clone)]
pub struct PackChainData {
    lanes: ChainData<F64x4>,
    inertia: [Vec<RigidInertia>; LANES],
    terms: Vec<TermLanes<F64x4>>,
    of: [usize; LANES],
    tau: Vec<F64x4>,
    one: ChainData,
}

impl PackChainData {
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

impl Plant for PackChain {
    type Data = PackChainData;
    type Param = PackParam<ChainParam>;

    fn nq(&self) -> usize {
        self.model().nq() * LANES
    }
    fn rigid(&self) -> Self {
        Self { members: self.members.clone().map(|p| p.rigid()) }
    }
    fn make_data(&self) -> PackChainData {
        let of = [0, 1, 2, 3];
        let one = self.members[0].make_data();
        PackChainData {
            lanes: self.model().make_data_r(),
            inertia: of.map(|_| one.inertia.clone()),
            terms: self.terms(of).expect("checked by PackChain::new"),
            of,
            tau: vec![F64x4::default(); self.model().nq()],
            one,
        }
    }
    fn set_param(&self, d: &mut PackChainData, p: PackParam<ChainParam>, value: f64) -> Result<(), ConfigError> {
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
    fn copy_lane(&self, d: &mut PackChainData, from: usize, to: usize) {
        d.of[to] = d.of[from];
        d.inertia[to] = d.inertia[from].clone();
        for b in 0..self.model().nq() {
            d.set_body(b);
        }
        d.terms = self.terms(d.of).expect("checked by PackChain::new");
    }
    fn mass_matrix(&self, d: &mut PackChainData, q: &[f64], m: &mut [f64]) {
        let model = self.model();
        packed_mass_matrix(model.nq(), m, |k, q, mk| model.crba(d.lane(k), q, mk), q);
    }
    fn bias(&self, d: &mut PackChainData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        let model = self.model();
        packed_by_lane(model.nq(), q, qd, out, |k, q, qd, o| model.rnea(d.lane(k), q, qd, None, true, o));
    }
    fn gravity(&self, d: &mut PackChainData, q: &[f64], out: &mut [f64]) {
        let model = self.model();
        packed_by_lane(model.nq(), q, q, out, |k, q, _, o| model.gravity(d.lane(k), q, o));
    }
    /// `ChainPlant`'s forward dynamics in lanes: the unmodelled terms in the plants' order
    /// (each lane its coefficients), then the ABA on each lane's inertias.
    #[inline(always)]
    fn forward_dynamics(&self, d: &mut PackChainData, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool {
        let (q4, qd4, u4) = (as_x4(q), as_x4(qd), as_x4(u));
        let tau = &mut d.tau;
        tau.fill(F64x4::default());
        for term in &d.terms {
            term.add_into(t, q4, qd4, tau);
        }
        for (ti, ui) in tau.iter_mut().zip(u4) {
            *ti = *ui - *ti;
        }
        self.model().aba_r(&mut d.lanes, q4, qd4, tau, as_x4_mut(qdd)).all()
    }
    fn lane_of(&self, p: PackParam<ChainParam>) -> usize {
        p.lane
    }
    fn energy(&self, d: &mut PackChainData, q: &[f64], qd: &[f64]) -> f64 {
        let (model, nq) = (self.model(), self.model().nq());
        let (mut qk, mut qdk) = (vec![0.0; nq], vec![0.0; nq]);
        (0..LANES)
            .map(|k| {
                gather(q, k, &mut qk);
                gather(qd, k, &mut qdk);
                model.energy(d.lane(k), &qk, &qdk)
            })
            .sum()
    }
}

/// The paper's controller on four runs at once.
#[derive(Debug, Clone)]
pub struct PackController {
    inner: NnAdaptive,
}

/// `compute_packed`'s buffers.
#[derive(Debug, Clone)]
pub struct PackControllerData {
    out: ControlOutput<F64x4>,
    ws: Workspace<F64x4>,
}

impl Controller for PackController {
    type Data = PackControllerData;

    fn nq(&self) -> usize {
        LANES * self.inner.nq()
    }
    fn state_len(&self) -> usize {
        LANES * self.inner.state_len()
    }
    fn make_data(&self) -> PackControllerData {
        let (out, ws) = self.inner.make_buffers();
        PackControllerData { out, ws }
    }
    fn initial_state(&self, state: &mut [f64]) {
        let mut one = vec![0.0; self.inner.state_len()];
        self.inner.initial_state(&mut one);
        state.copy_from_slice(&interleave([&one, &one, &one, &one]));
    }
    #[inline(always)]
    fn compute(&self, d: &mut PackControllerData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        let nf = self.inner.nf();
        let (tf, tg) = as_x4(state).split_at(nf);
        let (dtf, dtg) = as_x4_mut(rate).split_at_mut(nf);
        let status = compute_packed(&self.inner, &mut d.ws, tf, tg, as_x4(q), as_x4(qd), r, &mut d.out, dtf, dtg);
        as_x4_mut(u).copy_from_slice(&d.out.tau);
        status
    }
    #[inline(always)]
    fn put_back(&self, state: &mut [f64]) {
        let (f, g) = as_x4_mut(state).split_at_mut(self.inner.nf());
        self.inner.put_back_r(f, g);
    }
    fn observables(&self) -> &'static [Observable] {
        self.inner.observables()
    }
    fn lanes(&self) -> usize {
        LANES
    }
    // Inlined into the loop, so compiled with its instruction set (AVX2 where the CPU has it).
    #[inline(always)]
    fn observe_lanes(&self, d: &PackControllerData, state: &[f64], out: &mut [f64], ok: &mut [bool]) {
        // The weights' summary of all lanes in one pass, written packed: (f̂, ĝ, |θ_f|, |θ_g|, min θ_g).
        let nq = self.inner.nq();
        let (tf, tg) = as_x4(state).split_at(self.inner.nf());
        let out = as_x4_mut(out);
        out[..nq].copy_from_slice(&d.out.f_hat);
        out[nq..2 * nq].copy_from_slice(&d.out.g_hat);
        let (nf, rest) = out[2 * nq..5 * nq].split_at_mut(nq);
        let (ng, gmin) = rest.split_at_mut(nq);
        let mask = self.inner.weight_summary_r(tf, tg, 1e-9, nf, ng, gmin);
        for (k, o) in ok.iter_mut().enumerate().take(LANES) {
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

/// How a batch is cut: consecutive runs of one structure in packs of [`LANES`], the rest alone.
pub fn plan(exps: &[Experiment], record_trace: bool) -> Vec<std::ops::Range<usize>> {
    let mut units = Vec::new();
    let mut i = 0;
    while i < exps.len() {
        let n = if i + LANES <= exps.len() && packable(&exps[i], record_trace) && exps[i + 1..i + LANES].iter().all(|e| same_structure(&exps[i], e)) { LANES } else { 1 };
        units.push(i..i + n);
        i += n;
    }
    units
}

/// Runs four experiments of one structure ([`plan`]) in lanes, a result or error per run;
/// `None` when the pack cannot run or stops for a reason that is no run's (Ctrl-C, or a
/// failure that no lane's run alone gives, which would be a bug).
pub fn run_pack(exps: &[Experiment]) -> Option<Vec<Result<RunResult, SimError>>> {
    if exps.len() != LANES || !packable(&exps[0], false) || !exps[1..].iter().all(|e| same_structure(&exps[0], e)) {
        return None;
    }
    let e: [&Experiment; LANES] = std::array::from_fn(|k| &exps[k]);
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
            run_lanes(e, &plant, &events)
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
            run_lanes(e, &plant, &events)
        }
    }
}

/// Every lane's events, each marked with its lane, sorted by time (stably: a lane's own
/// events keep their order).
fn lane_events<P: Copy>(e: [&Experiment; LANES], of: impl Fn(&AnyPlant) -> &[Event<P>]) -> Vec<Event<PackParam<P>>> {
    let mut events: Vec<Event<PackParam<P>>> = Vec::new();
    for (lane, x) in e.iter().enumerate() {
        events.extend(of(&x.plant).iter().map(|v| Event { t: v.t, param: PackParam { lane, param: v.param }, value: v.value }));
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    events
}

/// The pack's run on `plant`, with the controller, reference and `[sim]` the runs share.
fn run_lanes<P: Plant>(e: [&Experiment; LANES], plant: &P, events: &[Event<P::Param>]) -> Option<Vec<Result<RunResult, SimError>>> {
    let AnyController::NnAdaptive(inner) = &e[0].controller else { unreachable!("plan packs nn_adaptive only") };
    let controller = PackController { inner: inner.clone() };
    let sim = SimSettings { torque_limit: interleave([&e[0].sim.torque_limit; LANES].map(|v| v.as_slice())), ..e[0].sim.clone() };
    let (q0, qd0) = (interleave(e.map(|x| x.q0.as_slice())), interleave(e.map(|x| x.qd0.as_slice())));
    let init = e[0].initial_state.is_some().then(|| interleave(e.map(|x| x.initial_state.as_deref().unwrap_or(&[]))));
    let s: Setup<'_, P, PackController> = Setup {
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
    run_pack_setup(s, &mut probe).ok()
}
