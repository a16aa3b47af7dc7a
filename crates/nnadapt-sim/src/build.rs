//! [`Resolved::build`]: every invariant of a scenario checked once, before any work.

use nnadapt_core::plant::RigidModel;
use nnadapt_core::plant::{ChainModel, ChainParam, ChainPlant, Plant, TwoLinkArm, TwoLinkParam, TwoLinkPlant};
use nnadapt_core::error::num;
use nnadapt_core::ConfigError;

use nnadapt_core::control::ScalarOrList;

use crate::actuators::ActuatorModel;
use crate::experiment::{Event, Experiment, LoopKind, SimSettings};
use crate::sensors::{SensorModel, Velocity};
use crate::registry::AnyPlant;
use crate::with_controller;
use nnadapt_core::control::Controller;
use crate::scenario::{EngineConfig, EventConfig, EventParam, LoopConfig, Resolved, SensorsConfig, Step, VelocityConfig};
use crate::step_check::{self, StepVerdict};

fn finite_n(path: &str, v: &[f64], nq: usize) -> Result<(), ConfigError> {
    if v.len() != nq {
        return Err(ConfigError::size(path, nq, v.len()));
    }
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(ConfigError::new(path, format!("expected finite values, got {}", num(*x)))),
        None => Ok(()),
    }
}

fn positive(path: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(path, format!("expected a finite value > 0, got {}", num(v))))
    }
}

impl Resolved {
    /// Checks every setting and builds the experiment.
    pub fn build(&self) -> Result<Experiment, ConfigError> {
        let s = self.scenario();
        check_name(&s.name)?;
        let model = self.rigid_model();
        let nq = model.nq();
        let plant = match model {
            RigidModel::TwoLink(arm) => two_link_plant(s, *arm)?,
            RigidModel::Chain(m) => chain_plant(s, m)?,
        };

        // Initial state.
        let q0 = s.initial.q.clone().unwrap_or_default();
        let qd0 = s.initial.qd.clone().unwrap_or_default();
        finite_n("initial.q", &q0, nq)?;
        finite_n("initial.qd", &qd0, nq)?;

        let sim = sim_settings(self)?;
        let controller = s.controller.build(nq, model).map_err(|e| e.within("controller"))?;
        let obs = with_controller!(&controller, |c| c.observables().iter().map(|o| o.len(nq)).sum::<usize>());
        let task = task_frame(s, model)?;
        let columns = 1 + 5 * nq + obs + if task.is_some() { 6 } else { 0 };
        // Refused before a sampled reference allocates its grid (a horizon of days would take gigabytes).
        check_budgets(&s.sim, &sim, columns)?;

        // Reference (sampled ones on a grid of at most 1 ms).
        let cx = crate::reference::RefContext { model, q0: &q0, horizon: sim.horizon, step: crate::reference::grid_step(sim.control_period) };
        let reference = s.reference.build(&cx).map_err(|e| e.within("reference"))?;

        let mut exp = Experiment { name: s.name.clone(), plant, controller, reference, q0, qd0, sim, task, initial_state: None };
        if s.sim.dt == Step::Auto {
            exp.sim = auto_step(&exp)?;
        } else if s.sim.check_step {
            check_step(&exp)?;
        }
        if s.actuators.check_reference {
            crate::torque_check::check(&exp, model)?;
        }
        check_budgets(&s.sim, &exp.sim, columns)?;
        Ok(exp)
    }
}

/// The frame of the task-space metrics: `[metrics] frame`, else a cartesian reference's.
fn task_frame(s: &crate::Scenario, model: &RigidModel) -> Result<Option<crate::task_space::TaskFrame>, ConfigError> {
    let (name, key) = match (&s.metrics.frame, &s.reference) {
        (Some(f), _) => (f.clone(), "metrics.frame"),
        (None, crate::reference::ReferenceConfig::Cartesian(c)) => (c.frame.clone(), "reference.frame"),
        _ => return Ok(None),
    };
    let frame = model.frame_index(&name).ok_or_else(|| ConfigError::new(key, format!("no frame is named '{name}' (frames: {})", model.frame_names().join(", "))))?;
    Ok(Some(crate::task_space::TaskFrame { model: model.clone(), frame, name }))
}

/// The uncertainty terms' errors at the scenario's keys.
fn terms_error(e: ConfigError) -> ConfigError {
    if e.path.starts_with("terms[") {
        ConfigError::new(e.path.replacen("terms[", "uncertainty[", 1), e.message)
    } else {
        e.within("plant")
    }
}

/// An event's time, checked.
fn event_time(ev: &EventConfig, at: &str) -> Result<(), ConfigError> {
    if !(ev.t.is_finite() && ev.t >= 0.0) {
        return Err(ConfigError::new(format!("{at}.t"), format!("expected a finite time >= 0, got {}", num(ev.t))));
    }
    Ok(())
}

/// A key an event of this plant does not take.
fn unused(at: &str, key: &str, present: bool, why: &str) -> Result<(), ConfigError> {
    if present {
        Err(ConfigError::new(format!("{at}.{key}"), why.to_string()))
    } else {
        Ok(())
    }
}

fn two_link_plant(s: &crate::Scenario, arm: TwoLinkArm) -> Result<AnyPlant, ConfigError> {
    if s.sim.check_plausibility {
        plausible(&arm, "plant")?;
    }
    let plant = TwoLinkPlant::build(arm, s.uncertainty.clone()).map_err(terms_error)?;
    // Events: each value checked on the plant's data, as the run will apply it.
    let mut events = Vec::with_capacity(s.events.len());
    let mut probe = plant.make_data();
    for (k, ev) in s.events.iter().enumerate() {
        let at = format!("events[{k}]");
        event_time(ev, &at)?;
        let param = match ev.param {
            EventParam::L1 => TwoLinkParam::L1,
            EventParam::L2 => TwoLinkParam::L2,
            EventParam::M1 => TwoLinkParam::M1,
            EventParam::M2 => TwoLinkParam::M2,
            EventParam::Gravity => TwoLinkParam::Gravity,
            EventParam::Payload => {
                return Err(ConfigError::new(format!("{at}.param"), "\"payload\" is for chain plants; the two-link arm's payload is param = \"m2\""))
            }
        };
        let why = "only for param = \"payload\" (a chain plant)";
        unused(&at, "link", ev.link.is_some(), why)?;
        unused(&at, "mass", ev.mass.is_some(), why)?;
        unused(&at, "com", ev.com.is_some(), why)?;
        let value = ev.value.ok_or_else(|| ConfigError::new(format!("{at}.value"), "expected the parameter's new value"))?;
        plant.set_param(&mut probe, param, value).map_err(|e| ConfigError::new(format!("{at}.value"), e.message))?;
        if s.sim.check_plausibility {
            plausible(&probe.arm, &format!("{at} ({param:?})"))?;
        }
        events.push(Event { t: ev.t, param, value });
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(AnyPlant::TwoLink(plant, events))
}

fn chain_plant(s: &crate::Scenario, model: &std::sync::Arc<ChainModel>) -> Result<AnyPlant, ConfigError> {
    let plant = ChainPlant::build(model.clone(), s.uncertainty.clone()).map_err(terms_error)?;
    let mut events = Vec::with_capacity(s.events.len());
    let mut probe = plant.make_data();
    for (k, ev) in s.events.iter().enumerate() {
        let at = format!("events[{k}]");
        event_time(ev, &at)?;
        if ev.param != EventParam::Payload {
            return Err(ConfigError::new(format!("{at}.param"), format!("a chain plant's events are param = \"payload\" (with link, mass, com), got {:?}", ev.param)));
        }
        unused(&at, "value", ev.value.is_some(), "a payload event takes mass (kg), not value")?;
        let link = ev.link.as_deref().ok_or_else(|| ConfigError::new(format!("{at}.link"), "expected the name of the link that carries the payload"))?;
        let mass = ev.mass.ok_or_else(|| ConfigError::new(format!("{at}.mass"), "expected the payload's mass (kg)"))?;
        if s.sim.check_plausibility && !(mass <= PLAUSIBLE[1].2) {
            return Err(ConfigError::new(format!("{at}.mass"), format!("{} is outside the plausible mass range [0, {:e}] (set sim.check_plausibility = false to allow it)", num(mass), PLAUSIBLE[1].2)));
        }
        let com = ev.com.unwrap_or([0.0; 3]);
        if let Some(x) = com.iter().find(|x| !x.is_finite()) {
            return Err(ConfigError::new(format!("{at}.com"), format!("expected finite values, got {}", num(*x))));
        }
        let (body, com) = model.payload_site(link, com).map_err(|m| ConfigError::new(format!("{at}.link"), m))?;
        let param = ChainParam::Payload { body, com };
        plant.set_param(&mut probe, param, mass).map_err(|e| ConfigError::new(format!("{at}.mass"), e.message))?;
        events.push(Event { t: ev.t, param, value: mass });
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(AnyPlant::Chain(plant, events))
}

/// Plausible ranges of an arm's parameters (`sim.check_plausibility = false` widens them to any
/// finite positive value): values outside them are typos that would fail mid-run.
pub const PLAUSIBLE: [(&str, f64, f64); 3] = [("length", 1e-3, 100.0), ("mass", 1e-6, 1e5), ("gravity", 0.0, 100.0)];

fn plausible(a: &TwoLinkArm, at: &str) -> Result<(), ConfigError> {
    for (key, kind, v) in [("l1", 0, a.l1), ("l2", 0, a.l2), ("m1", 1, a.m1), ("m2", 1, a.m2), ("gravity", 2, a.gravity)] {
        let (what, lo, hi) = PLAUSIBLE[kind];
        if !(lo..=hi).contains(&v) {
            return Err(ConfigError::new(
                format!("{at}.{key}"),
                format!("{v:e} is outside the plausible {what} range [{lo:e}, {hi:e}] (set sim.check_plausibility = false to allow it)"),
            ));
        }
    }
    Ok(())
}

/// The run's size, checked before any work (the allocation of the trace
/// would otherwise abort, and a run too long would never end).
fn check_budgets(c: &crate::scenario::SimConfig, s: &SimSettings, ncol: usize) -> Result<(), ConfigError> {
    // The loop's own count: whole control periods of whole substeps.
    let steps = (s.nperiods() as f64) * (s.substeps() as f64);
    if !(steps <= c.max_steps as f64) {
        return Err(ConfigError::new(
            "sim.horizon",
            format!("the run takes {steps:.3e} RK4 steps (horizon / dt), more than sim.max_steps = {}; raise sim.max_steps or sim.dt", c.max_steps),
        ));
    }
    let rows = (s.horizon / s.control_period) / s.trace_every as f64 + 2.0;
    let bytes = rows * ncol as f64 * 8.0;
    if !(bytes <= c.max_trace_bytes as f64) {
        return Err(ConfigError::new(
            "sim.trace_every",
            format!(
                "the trace would take {:.3e} bytes ({rows:.3e} rows of {ncol} columns), more than sim.max_trace_bytes = {}; raise sim.trace_every or sim.max_trace_bytes",
                bytes, c.max_trace_bytes
            ),
        ));
    }
    Ok(())
}

/// Longest scenario name: the output folder's name stays well within file-system limits.
pub const MAX_NAME_LEN: usize = 100;

/// A scenario's name becomes its output folder `DIR/<name>/`: one path
/// component, so that nothing is ever written outside `--out`.
fn check_name(name: &str) -> Result<(), ConfigError> {
    let bad = |why: &str| Err(ConfigError::new("name", format!("{why}, got {name:?} (it names the output folder DIR/<name>/)")));
    if name.is_empty() {
        return bad("expected a non-empty name");
    }
    if name.len() > MAX_NAME_LEN {
        return bad(&format!("expected at most {MAX_NAME_LEN} bytes"));
    }
    if name == "." || name == ".." {
        return bad("expected a folder name, not . or ..");
    }
    if name.contains(['/', '\\']) {
        return bad("expected one path component (no / or \\)");
    }
    if name.chars().any(char::is_control) {
        return bad("expected no control characters");
    }
    if name.trim() != name {
        return bad("expected no leading or trailing spaces");
    }
    Ok(())
}

fn sim_settings(r: &Resolved) -> Result<SimSettings, ConfigError> {
    let t = &r.scenario().sim;
    positive("sim.horizon", t.horizon)?;
    // "auto" starts from 1 ms (or the control period) and is halved by the step check.
    let dt = match t.dt {
        Step::Seconds(dt) => dt,
        Step::Auto => t.control_period.unwrap_or(1e-3).min(1e-3),
    };
    positive("sim.dt", dt)?;
    if dt > t.horizon {
        return Err(ConfigError::new("sim.dt", format!("expected dt <= horizon = {}, got {}", num(t.horizon), num(dt))));
    }
    let control_period = match (t.dt, t.control_period) {
        (_, Some(p)) => p,
        (_, None) => dt,
    };
    let loop_kind = match t.loop_kind {
        LoopConfig::Continuous => {
            if (control_period - dt).abs() > 1e-12 * dt {
                return Err(ConfigError::new(
                    "sim.control_period",
                    "only used with loop = \"sampled\" (the continuous loop evaluates u in every RK4 stage)",
                ));
            }
            LoopKind::Continuous
        }
        LoopConfig::Sampled => {
            positive("sim.control_period", control_period)?;
            if control_period > t.horizon {
                return Err(ConfigError::new(
                    "sim.control_period",
                    format!("expected control_period <= horizon = {}, got {}", num(t.horizon), num(control_period)),
                ));
            }
            let ratio = control_period / dt;
            if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
                return Err(ConfigError::new("sim.control_period", format!("expected a whole multiple of sim.dt = {dt}, got {control_period}")));
            }
            LoopKind::Sampled
        }
    };
    let trace_every = t.trace_every.unwrap_or_else(|| crate::scenario::default_trace_every(r.rigid_model(), control_period));
    if trace_every == 0 {
        return Err(ConfigError::new("sim.trace_every", "expected an integer >= 1, got 0"));
    }
    positive("sim.metrics_window", t.metrics_window)?;
    let external_engine = t.engine == EngineConfig::Mujoco;
    if external_engine && loop_kind != LoopKind::Sampled {
        return Err(ConfigError::new(
            "sim.engine",
            "engine = \"mujoco\" steps the plant between control samples: set sim.loop = \"sampled\" (and sim.control_period)",
        ));
    }
    let threshold = r.scenario().metrics.threshold;
    positive("metrics.threshold", threshold)?;
    let model = r.rigid_model();
    let nq = model.nq();
    let a = &r.scenario().actuators;
    let torque_limit = match (&a.torque_limit, a.saturate) {
        (Some(l), true) => {
            let v = l.expand(nq);
            if v.len() != nq {
                return Err(ConfigError::size("actuators.torque_limit", nq, v.len()));
            }
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !(**x > 0.0)) {
                return Err(ConfigError::new(format!("actuators.torque_limit[{i}]"), format!("expected a value > 0 (inf: no limit), got {}", num(*x))));
            }
            v
        }
        _ => vec![f64::INFINITY; nq],
    };
    let limits: Vec<nnadapt_core::plant::JointLimits> = match model {
        RigidModel::Chain(m) => m.limits.clone(),
        RigidModel::TwoLink(_) => vec![Default::default(); nq],
    };
    let (sensors, actuators) = hardware(r.scenario(), nq, loop_kind, control_period, t.horizon)?;
    let position_limits = limits.iter().map(|l| (l.lower.unwrap_or(f64::NEG_INFINITY), l.upper.unwrap_or(f64::INFINITY))).collect();
    let velocity_limit = limits.iter().map(|l| l.velocity.unwrap_or(f64::INFINITY)).collect();
    Ok(SimSettings {
        horizon: t.horizon,
        dt,
        loop_kind,
        control_period,
        trace_every,
        // A window longer than the run covers the whole run.
        metrics_window: t.metrics_window.min(t.horizon),
        threshold,
        external_engine,
        torque_limit,
        position_limits,
        velocity_limit,
        sensors,
        actuators,
    })
}

/// `key`'s per-joint values (a number: every joint), each checked by `ok` (which says what was expected).
fn per_joint(key: &str, v: &ScalarOrList, nq: usize, ok: impl Fn(f64) -> bool, expected: &str) -> Result<Vec<f64>, ConfigError> {
    let scalar = matches!(v, ScalarOrList::Scalar(_));
    let v = v.expand(nq);
    if v.len() != nq {
        return Err(ConfigError::size(key, nq, v.len()));
    }
    match v.iter().enumerate().find(|(_, x)| !ok(**x)) {
        Some((i, x)) => Err(ConfigError::new(if scalar { key.to_string() } else { format!("{key}[{i}]") }, format!("expected {expected}, got {}", num(*x)))),
        None => Ok(v),
    }
}

/// The sampled loop's sensor and actuator models (`[sensors]`, `[actuators]` beyond the torque limit),
/// refused by name in the continuous loop.
fn hardware(s: &crate::Scenario, nq: usize, loop_kind: LoopKind, period: f64, horizon: f64) -> Result<(Option<SensorModel>, Option<ActuatorModel>), ConfigError> {
    let a = &s.actuators;
    let sampled_only = |key: &str| {
        ConfigError::new(key, "needs the sampled loop: set sim.loop = \"sampled\" (and sim.control_period); the continuous loop measures q, q̇ and applies u exactly")
    };
    let seed = s.seed.unwrap_or(0);
    let periods = (horizon / period - 1e-9).ceil() as u64;
    let delay = |key: &str, d: u64| {
        if d > periods {
            Err(ConfigError::new(key, format!("expected at most the run's {periods} control periods, got {d}")))
        } else {
            Ok(d as usize)
        }
    };
    let sensors = match &s.sensors {
        None => None,
        Some(c) => {
            if loop_kind == LoopKind::Continuous {
                // The first key set to other than its default (an empty table names the table).
                let table = |c: &SensorsConfig| toml::Value::try_from(c).ok().and_then(|v| v.as_table().cloned()).unwrap_or_default();
                let (given, default) = (table(c), table(&SensorsConfig::default()));
                let first = given.iter().find(|(k, v)| default.get(*k) != Some(v)).map(|(k, _)| k.clone());
                return Err(sampled_only(&first.map_or("sensors".to_string(), |k| format!("sensors.{k}"))));
            }
            let quantum = match (&c.encoder_bits, &c.resolution) {
                (Some(_), Some(_)) => return Err(ConfigError::new("sensors.resolution", "give encoder_bits or resolution, not both")),
                (Some(b), None) => per_joint("sensors.encoder_bits", b, nq, |x| x == f64::INFINITY || (x >= 1.0 && x <= 1023.0 && x.fract() == 0.0), "a whole number of bits in 1 ... 1023 (inf: no quantisation)")?
                    .iter()
                    .map(|&bits| if bits.is_infinite() { 0.0 } else { std::f64::consts::TAU / bits.exp2() })
                    .collect(),
                (None, Some(r)) => per_joint("sensors.resolution", r, nq, |x| x.is_finite() && x >= 0.0, "a finite resolution >= 0 in rad (0: none)")?,
                (None, None) => vec![0.0; nq],
            };
            let noise = match &c.position_noise {
                Some(v) => per_joint("sensors.position_noise", v, nq, |x| x.is_finite() && x >= 0.0, "a finite standard deviation >= 0 in rad")?,
                None => vec![0.0; nq],
            };
            let velocity = match (c.velocity, &c.velocity_cutoff) {
                (VelocityConfig::Filtered, None) => return Err(ConfigError::new("sensors.velocity_cutoff", "expected the filter's cutoff in Hz (velocity = \"filtered\" needs it)")),
                (VelocityConfig::Filtered, Some(f)) => Velocity::Filtered(
                    per_joint("sensors.velocity_cutoff", f, nq, |x| x.is_finite() && x > 0.0, "a finite cutoff > 0 in Hz")?
                        .iter()
                        .map(|fc| (-std::f64::consts::TAU * fc * period).exp())
                        .collect(),
                ),
                (_, Some(_)) => return Err(ConfigError::new("sensors.velocity_cutoff", "only used with velocity = \"filtered\"")),
                (VelocityConfig::Exact, None) => Velocity::Exact,
                (VelocityConfig::Difference, None) => Velocity::Difference,
            };
            Some(SensorModel { quantum, noise, velocity, delay: delay("sensors.delay", c.delay)?, period, seed })
        }
    };
    let given = [("actuators.delay", a.delay.is_some()), ("actuators.bandwidth", a.bandwidth.is_some()), ("actuators.torque_noise", a.torque_noise.is_some())];
    let actuators = match given.iter().find(|g| g.1) {
        None => None,
        Some((key, _)) if loop_kind == LoopKind::Continuous => return Err(sampled_only(key)),
        Some(_) => {
            let lag = match &a.bandwidth {
                Some(f) => per_joint("actuators.bandwidth", f, nq, |x| x.is_finite() && x > 0.0, "a finite bandwidth > 0 in Hz")?
                    .iter()
                    .map(|fb| (-std::f64::consts::TAU * fb * period).exp())
                    .collect(),
                None => vec![0.0; nq],
            };
            let noise = match &a.torque_noise {
                Some(v) => per_joint("actuators.torque_noise", v, nq, |x| x.is_finite() && x >= 0.0, "a finite standard deviation >= 0 in N·m")?,
                None => vec![0.0; nq],
            };
            Some(ActuatorModel { delay: delay("actuators.delay", a.delay.unwrap_or(0))?, lag, noise, seed })
        }
    };
    Ok((sensors, actuators))
}

/// The step settings with half the largest dt (and, if it must shrink, control period) that the step check passes, rounded down to 1-2-5.
fn auto_step(exp: &Experiment) -> Result<SimSettings, ConfigError> {
    let found = step_check::safe_step(exp, exp.sim.clone()).ok_or_else(|| {
        ConfigError::new("sim.dt", "\"auto\" found no step (down to 1e-7 s, at most 1024 substeps a control period) that keeps the closed loop bounded at the initial state: check the gains")
    })?;
    let mut sim = found;
    let period = (sim.loop_kind == LoopKind::Sampled).then_some(sim.control_period);
    sim.dt = step_check::round_step(sim.dt, period);
    if sim.loop_kind == LoopKind::Continuous {
        sim.control_period = sim.dt;
    }
    Ok(sim)
}

/// Refuses a dt or control period that the arm's fastest closed-loop mode does not survive,
/// naming the joint and half the largest value that passes.
fn check_step(exp: &Experiment) -> Result<(), ConfigError> {
    let verdict = step_check::check(exp, &exp.sim);
    if verdict == StepVerdict::Stable {
        return Ok(());
    }
    let names = exp.plant.joint_names();
    let name = |j: usize| match names.get(j) {
        Some(n) if *n != format!("q{}", j + 1) => format!("joint {} ({n})", j + 1),
        _ => format!("joint {}", j + 1),
    };
    let better = step_check::safe_step(exp, exp.sim.clone());
    let (key, value, what, joint, rho, fine, proposal) = match verdict {
        StepVerdict::DtTooLarge { joint, rho, rho_fine } => {
            let period = (exp.sim.loop_kind == LoopKind::Sampled).then_some(exp.sim.control_period);
            let p = better.map(|b| step_check::round_step(b.dt, period));
            ("sim.dt", exp.sim.dt, "RK4 at this step", joint, rho, rho_fine, p)
        }
        StepVerdict::PeriodTooLarge { joint, rho, rho_fine } => {
            let p = better.map(|b| step_check::round_step(b.control_period, None));
            ("sim.control_period", exp.sim.control_period, "the digital controller at this period", joint, rho, rho_fine, p)
        }
        StepVerdict::Stable => unreachable!(),
    };
    let advice = match proposal {
        Some(v) => format!("use {key} = {v:e} or less (or sim.dt = \"auto\")"),
        None => "no smaller step (down to 1e-7 s, at most 1024 substeps a control period) holds it: check the gains".to_string(),
    };
    Err(ConfigError::new(
        key,
        format!(
            "{} s is too large for this arm: {what} makes {} grow by {}× per control period at the initial state, where the closed loop itself changes by {:.3}×; {advice} (sim.check_step = false skips this check)",
            num(value), name(joint), if rho < 1e3 { format!("{rho:.3}") } else { format!("{rho:.2e}") }, fine
        ),
    ))
}