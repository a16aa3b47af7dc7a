//! Scenario files: a typed TOML schema for everything a run needs.
//!
//! Parsing is strict (unknown keys are errors, with the nearest valid key
//! suggested, see [`crate::de`]); choices among kinds are enums tagged by
//! `kind` (`model` for the plant); defaults that depend on the number of
//! joints are filled in by [`Scenario::resolve`], which returns the
//! [`Resolved`] scenario; [`Resolved::build`] checks every invariant once and
//! returns a ready [`crate::Experiment`]. Every key, its default, unit and
//! source equation is listed in `docs/scenarios.md`.


use serde::{Deserialize, Serialize};

use nnadapt_core::control::derived::ArmScale;
use nnadapt_core::control::ScalarOrList;
use nnadapt_core::plant::RigidModel;
use nnadapt_core::plant::Term;
use nnadapt_core::ConfigError;

use crate::de;

/// A complete scenario: plant, uncertainty, events, reference, controller, timing, metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Name used for output folders; a file's stem when loaded from a file.
    pub name: String,
    pub description: String,
    pub plant: PlantConfig,
    pub initial: InitialConfig,
    pub reference: ReferenceConfig,
    pub controller: ControllerConfig,
    pub sim: SimConfig,
    pub actuators: ActuatorsConfig,
    /// What the controller measures (the sampled loop only); exact q and q̇ when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensors: Option<SensorsConfig>,
    /// The seed of the sensor and actuator noise (0 by default; a study gives each run its own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    pub metrics: MetricsConfig,
    /// Unmodelled torques τ_c + τ_d (eq. 1); none by default (nominal plant).
    pub uncertainty: Vec<Term>,
    /// Timed plant parameter changes (the payload change).
    pub events: Vec<EventConfig>,
}

pub use crate::plant_config::{ChainFile, InlineChain, PlantConfig};

/// `[[events]]`: at the first step boundary at or after `t`, `param` of the
/// plant becomes `value` (two-link arm), or a payload of `mass` at `com` is
/// put on `link` (any chain; `param = "payload"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventConfig {
    pub t: f64,
    pub param: EventParam,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// The payload's centre of mass in the link's frame \[m\]; the link's origin by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub com: Option<[f64; 3]>,
}

/// What an event changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventParam {
    L1,
    L2,
    M1,
    /// The payload at the end of link 2 of the two-link arm (3c: 1 → 3 kg).
    M2,
    Gravity,
    /// A point mass on a chain's link.
    Payload,
}

/// `[initial]`: x(0); zeros by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct InitialConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qd: Option<Vec<f64>>,
}

pub use crate::reference::{ConstantRef, ReferenceConfig, SinesRef};

pub use crate::registry::ControllerConfig;
pub use nnadapt_core::control::nn_adaptive::{AxisConfig, NnAdaptiveConfig, RbfConfig};
pub use nnadapt_core::control::ProjectionKind as ProjectionConfig;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LoopConfig {
    #[default]
    Continuous,
    Sampled,
}

/// Who integrates the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EngineConfig {
    /// nnadapt's own RK4 on its own dynamics.
    #[default]
    Native,
    /// MuJoCo's RK4 at `dt` on its compiled model of the same file (the Python
    /// package runs it; the sampled loop only).
    Mujoco,
}

/// `sim.dt`: a step in seconds, or `"auto"`: the largest 1-2-5 step that the
/// step check passes (crate::step_check), from 1 ms (or the control period) down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    Seconds(f64),
    Auto,
}

impl Serialize for Step {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Step::Seconds(v) => s.serialize_f64(*v),
            Step::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Step {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Step;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a step in seconds or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Step, E> {
                Ok(Step::Seconds(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Step, E> {
                Ok(Step::Seconds(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Step, E> {
                Ok(Step::Seconds(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Step, E> {
                match v {
                    "auto" => Ok(Step::Auto),
                    _ => Err(E::custom(format!("expected a step in seconds or \"auto\", got \"{v}\""))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// `[sim]`: timing and recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub horizon: f64,
    pub dt: Step,
    #[serde(rename = "loop")]
    pub loop_kind: LoopConfig,
    pub engine: EngineConfig,
    /// Sampled loop: the control period (a multiple of dt); equals dt by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// Record every k-th control sample; by default every one on the two-link arm and, on chains,
    /// as many as make a 500-Hz trace (k = round(2 ms / control period), at least 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_every: Option<usize>,
    pub metrics_window: f64,
    /// Budget: the most RK4 steps a run may take (horizon / dt), checked before it starts.
    pub max_steps: u64,
    /// Budget: the most bytes a run's trace may take, checked before it starts.
    pub max_trace_bytes: u64,
    /// Refuse plant parameters outside the plausible ranges (docs/scenarios.md); false widens them to any finite value.
    pub check_plausibility: bool,
    /// Refuse a dt (or control period) too large for the arm's fastest closed-loop mode (crate::step_check).
    pub check_step: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            horizon: 30.0,
            dt: Step::Seconds(1e-3),
            loop_kind: LoopConfig::Continuous,
            engine: EngineConfig::Native,
            control_period: None,
            trace_every: None,
            metrics_window: 5.0,
            // ≈ 2 minutes of the paper's loop on one core; 4 GiB of trace (this machine has 24 GiB, 2 cores).
            max_steps: 100_000_000,
            max_trace_bytes: 4 << 30,
            check_plausibility: true,
            check_step: true,
        }
    }
}

/// `[actuators]`: what the arm's motors can give. The loop clips every
/// controller's u at ±`torque_limit` before the plant sees it (both loop kinds,
/// both engines); the trace and metrics record the applied torque, and
/// `saturation_fraction` how often the command was beyond the limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorsConfig {
    /// |u_i| ≤ torque_limit_i \[N·m or N\]: one value for every joint or one per joint; by default the
    /// model's effort limits (URDF `<limit effort>`, MJCF `actuatorfrcrange`), none on the two-link arm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<ScalarOrList>,
    /// false: no limit at all (the model's are ignored too).
    pub saturate: bool,
    /// Refuse a reference whose inverse dynamics pass a torque limit (crates/nnadapt-sim/src/torque_check.rs);
    /// false runs it saturated.
    pub check_reference: bool,
    /// Sampled loop: u computed at period k is applied from period k + delay (zeros before) \[periods\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay: Option<u64>,
    /// Sampled loop: the applied torque lags the command by a first-order filter of this bandwidth \[Hz\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bandwidth: Option<ScalarOrList>,
    /// Sampled loop: σ of Gaussian noise added to the applied torque \[N·m or N\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_noise: Option<ScalarOrList>,
}

impl Default for ActuatorsConfig {
    fn default() -> Self {
        Self { torque_limit: None, saturate: true, check_reference: true, delay: None, bandwidth: None, torque_noise: None }
    }
}

/// How the controller's q̇ is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum VelocityConfig {
    /// The plant's q̇.
    #[default]
    Exact,
    /// (q_m[k] − q_m[k−1]) / T.
    Difference,
    /// The difference through a first-order low-pass of `velocity_cutoff`.
    Filtered,
}

/// `[sensors]` (the sampled loop only): encoders, noise, differentiated velocity, delay
/// (crate::sensors holds the definitions). Lists are per joint; a number is for every joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SensorsConfig {
    /// Counts per revolution 2^bits: q_m = Δ·round(q/Δ), Δ = 2π / 2^bits (inf: no quantisation).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub encoder_bits: Option<ScalarOrList>,
    /// The quantum Δ itself \[rad\] (0: none); instead of encoder_bits.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution: Option<ScalarOrList>,
    /// σ of Gaussian noise on q \[rad\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_noise: Option<ScalarOrList>,
    pub velocity: VelocityConfig,
    /// The cutoff f_c of velocity = "filtered" \[Hz\].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_cutoff: Option<ScalarOrList>,
    /// The controller sees measurements this many control periods old.
    pub delay: u64,
}

/// The keys a controller table sets (serialised: `None` keys are left out).
fn given_keys(c: &ControllerConfig) -> Vec<String> {
    match toml::Value::try_from(c) {
        Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// The poses the derived defaults look at: the initial pose, then the reference at 50 times of the horizon.
fn poses(s: &Scenario, nq: usize) -> Vec<Vec<f64>> {
    let mut out = vec![s.initial.q.clone().unwrap_or_else(|| vec![0.0; nq])];
    let horizon = s.sim.horizon;
    for k in 0..=50 {
        let t = horizon * k as f64 / 50.0;
        let q: Option<Vec<f64>> = match &s.reference {
            ReferenceConfig::Constant(c) => c.value.clone(),
            ReferenceConfig::Sines(r) => (0..nq)
                .map(|i| {
                    let (a, w) = (r.amplitude.get(i)?, r.frequency.get(i)?);
                    let phase = r.phase.as_ref().and_then(|p| p.get(i).cloned()).unwrap_or_default();
                    let sum: f64 = a.iter().zip(w).enumerate().map(|(k, (a, w))| a * (w * t + phase.get(k).copied().unwrap_or(0.0)).sin()).sum();
                    Some(r.offset.as_ref().and_then(|o| o.get(i).copied()).unwrap_or(0.0) + sum)
                })
                .collect(),
            // The planned and sampled kinds: their points (a waypoint list), else the initial pose alone.
            ReferenceConfig::Waypoints(w) => {
                out.extend(w.points.iter().cloned());
                None
            }
            _ => None,
        };
        match q {
            Some(q) if q.len() == nq && q.iter().all(|x| x.is_finite()) => out.push(q),
            _ => break,
        }
    }
    out.retain(|q| q.len() == nq && q.iter().all(|x| x.is_finite()));
    out
}

/// A 500-Hz trace on chains (their control periods are short and their traces wide: 10,000 rows in 20 s, far past
/// any figure's pixels and an arm's bandwidth), every sample on the two-link arm.
pub fn default_trace_every(model: &RigidModel, control_period: f64) -> usize {
    match model {
        RigidModel::TwoLink(_) => 1,
        RigidModel::Chain(_) => ((2e-3 / control_period).round() as usize).max(1),
    }
}

/// `[metrics]`: settings of the run's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsConfig {
    /// |e_i| below which a joint counts as settled, for `settle_time` and `recovery_time` \[rad\].
    pub threshold: f64,
    /// The frame of the end-effector metrics (default: a cartesian reference's frame; none otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame: Option<String>,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self { threshold: 0.05, frame: None }
    }
}

/// A scenario with every default that depends on the number of joints (or
/// on the plant) filled in: what `nnadapt show` prints and what [`Resolved::build`] checks.
#[derive(Debug, Clone)]
pub struct Resolved(Scenario, RigidModel, Vec<String>);

impl Resolved {
    pub fn scenario(&self) -> &Scenario {
        &self.0
    }
    /// The rigid arm at t = 0, loaded once.
    pub fn rigid_model(&self) -> &RigidModel {
        &self.1
    }

    /// As TOML text, after comment lines that say which values were derived from the arm.
    pub fn to_toml(&self) -> String {
        let notes: String = self.2.iter().map(|n| format!("# {n}\n")).collect();
        notes + &toml::to_string(&self.0).expect("a scenario always serialises")
    }

    /// What the defaults were derived from, one line each (for `nnadapt show`).
    pub fn notes(&self) -> &[String] {
        &self.2
    }

    /// As JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(&self.0).expect("a scenario always serialises")
    }
}

// ---------------------------------------------------------------- parsing

/// Parses TOML text, applies `--set key.path=value` overrides, and checks the schema.
pub fn from_toml_str(text: &str, overrides: &[String]) -> Result<Scenario, ConfigError> {
    if text.trim().is_empty() {
        return Err(ConfigError::new("", "the scenario is empty (expected TOML tables such as [plant], [controller], [sim])"));
    }
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| syntax_error(text, &e))?;
    for o in overrides {
        apply_override(&mut table, o)?;
    }
    de::from_value(toml::Value::Table(table))
}

/// Parses JSON text (the Python front end's dicts) against the same schema.
pub fn from_json_str(text: &str) -> Result<Scenario, ConfigError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| ConfigError::new("", format!("not a valid scenario dict: {e}")))?;
    de::from_value(de::json_to_toml(v, "")?)
}

fn syntax_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let mut msg = e.message().trim().to_string();
    // The one toml message in a Rust type's words: a whole number past 64 bits.
    if msg.contains("too large") || msg.contains("as i128") {
        msg = format!("a whole number too large (at most {}); write a float such as 1e19", i64::MAX);
    }
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            ConfigError::new("", format!("TOML syntax error at line {line}, column {col}: {msg}"))
        }
        None => ConfigError::new("", format!("TOML syntax error: {msg}")),
    }
}

/// The deepest key path an override may have (the schema's deepest is 5).
pub const MAX_KEY_DEPTH: usize = 32;

/// Applies one `key.path=value` override. The value is read as a TOML value
/// (`0.5`, `true`, `[1, 2]`, `"text"`); anything else is taken as a string.
pub fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), ConfigError> {
    let bad = |m: String| ConfigError::new(format!("--set {spec}"), m);
    let (key, raw) = spec.split_once('=').ok_or_else(|| bad("expected key.path=value".into()))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|s| s.trim().is_empty()) {
        return Err(bad("expected a dotted key path such as controller.gamma_f".into()));
    }
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let segs: Vec<&str> = key.split('.').map(str::trim).collect();
    if segs.len() > MAX_KEY_DEPTH {
        return Err(bad(format!("expected a key path of at most {MAX_KEY_DEPTH} parts, got {}", segs.len())));
    }
    let (first, rest) = segs.split_first().expect("non-empty key");
    if rest.is_empty() {
        table.insert(first.to_string(), value);
        return Ok(());
    }
    if !table.contains_key(*first) && rest[0].parse::<usize>().is_ok() {
        return Err(bad(format!("`{first}` is not set, so it has no element {} (set the whole list: {first}=[...])", rest[0])));
    }
    let slot = table.entry(first.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    set_path(slot, rest, first, value).map_err(bad)
}

/// Sets `segs` below `cur` (reached by the key path `here`), creating tables as needed.
fn set_path(cur: &mut toml::Value, segs: &[&str], here: &str, value: toml::Value) -> Result<(), String> {
    let (seg, rest) = segs.split_first().expect("non-empty key");
    let slot = match cur {
        toml::Value::Table(t) => {
            if rest.is_empty() {
                t.insert(seg.to_string(), value);
                return Ok(());
            }
            if !t.contains_key(*seg) && rest[0].parse::<usize>().is_ok() {
                return Err(format!("`{here}.{seg}` is not set, so it has no element {} (set the whole list)", rest[0]));
            }
            t.entry(seg.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
        }
        toml::Value::Array(a) => {
            let i: usize = seg.parse().map_err(|_| format!("`{here}` is a list; expected an index, got `{seg}`"))?;
            let len = a.len();
            let slot = a.get_mut(i).ok_or_else(|| format!("`{here}` has {len} entries, no index {i}"))?;
            if rest.is_empty() {
                *slot = value;
                return Ok(());
            }
            slot
        }
        other => return Err(format!("`{here}` is a {}, not a table", other.type_str())),
    };
    set_path(slot, rest, &format!("{here}.{seg}"), value)
}

// ---------------------------------------------------------------- resolve

impl Scenario {
    /// Parses a string or TOML-file scenario (see [`from_toml_str`]) and names it.
    pub fn from_toml(text: &str, overrides: &[String], default_name: &str) -> Result<Self, ConfigError> {
        let mut s = from_toml_str(text, overrides)?;
        if s.name.is_empty() {
            s.name = default_name.to_string();
        }
        Ok(s)
    }

    /// Applies overrides to an existing scenario. A whole table can be
    /// replaced too: `controller={kind = "pd"}`.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut table = match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t,
            _ => return Err(ConfigError::new("", "the scenario could not be written as TOML")),
        };
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        de::from_value(toml::Value::Table(table))
    }

    /// The number of joints (reads the plant's file).
    pub fn nq(&self) -> Result<usize, ConfigError> {
        Ok(self.rigid_model()?.nq())
    }

    /// The rigid arm at t = 0 (before events): the two-link arm, or the chain
    /// read from its file and cut to its joints.
    pub fn rigid_model(&self) -> Result<RigidModel, ConfigError> {
        crate::chain_load::rigid_model(&self.plant).map_err(|e| e.within("plant"))
    }

    /// A copy with every default that depends on the number of joints or on the plant filled in.
    pub fn resolve(&self) -> Result<Resolved, ConfigError> {
        let mut s = self.clone();
        let model = s.rigid_model()?;
        let nq = model.nq();
        let arm = &model;
        if let RigidModel::Chain(m) = &model {
            // `show` names the actuated joints, in the order of q.
            if let PlantConfig::Urdf(f) | PlantConfig::Mjcf(f) = &mut s.plant {
                f.joints.get_or_insert_with(|| m.joint_names.clone());
            } else if let PlantConfig::Chain(c) = &mut s.plant {
                c.joints.get_or_insert_with(|| m.joint_names.clone());
            }
        }
        if let PlantConfig::Urdf(f) = &mut s.plant {
            // `show` prints the gravity the arm runs under (a URDF has none of its own).
            f.gravity.get_or_insert([0.0, 0.0, -9.81]);
        }
        let zeros = vec![0.0; nq];
        // Where the reference fixes its start (the first waypoint, a cartesian posture), the arm starts there.
        let start = match &s.reference {
            ReferenceConfig::Waypoints(w) => w.points.first().cloned(),
            ReferenceConfig::Cartesian(c) => c.start(),
            _ => None,
        };
        s.initial.q.get_or_insert_with(|| start.unwrap_or_else(|| zeros.clone()));
        s.initial.qd.get_or_insert_with(|| zeros.clone());
        match &mut s.reference {
            ReferenceConfig::Constant(c) => {
                c.value.get_or_insert_with(|| zeros.clone());
            }
            ReferenceConfig::Sines(r) => {
                r.offset.get_or_insert_with(|| zeros.clone());
                let shape: Vec<Vec<f64>> = r.amplitude.iter().map(|row| vec![0.0; row.len()]).collect();
                r.phase.get_or_insert(shape);
            }
            _ => {}
        }
        for t in &mut s.uncertainty {
            if let Term::Disturbance(d) = t {
                for v in [&mut d.constant, &mut d.amplitude, &mut d.frequency, &mut d.phase] {
                    if v.is_empty() {
                        v.resize(nq, 0.0);
                    }
                }
            }
        }
        let scale = match &model {
            RigidModel::Chain(_) => ArmScale::of(&model, &poses(&s, nq)),
            RigidModel::TwoLink(_) => None,
        };
        if let (ControllerConfig::OperationalSpace(c), ReferenceConfig::Cartesian(r)) = (&mut s.controller, &s.reference) {
            // Operational-space control follows the frame the task is given for.
            c.frame.get_or_insert_with(|| r.frame.clone());
        }
        let before = given_keys(&s.controller);
        s.controller.resolve(nq, arm, scale.as_ref());
        let mut notes = Vec::new();
        if scale.is_some() {
            let derived: Vec<String> = given_keys(&s.controller).into_iter().filter(|k| !before.contains(k) && k != "model").map(|k| format!("controller.{k}")).collect();
            if !derived.is_empty() {
                notes.push(format!(
                    "derived from the arm's inertia M(q) at the initial pose and along the reference (omega = {} rad/s, zeta = {}; docs/scenarios.md): {}",
                    nnadapt_core::control::derived::OMEGA, nnadapt_core::control::derived::ZETA, derived.join(", ")
                ));
            }
        }
        if s.actuators.saturate && s.actuators.torque_limit.is_none() {
            if let RigidModel::Chain(m) = &model {
                if m.limits.iter().any(|l| l.effort.is_some()) {
                    s.actuators.torque_limit = Some(ScalarOrList::List(m.limits.iter().map(|l| l.effort.unwrap_or(f64::INFINITY)).collect()));
                    notes.push("actuators.torque_limit: the model's effort limits".to_string());
                }
            }
        }
        if let Step::Seconds(dt) = s.sim.dt {
            let period = *s.sim.control_period.get_or_insert(dt);
            s.sim.trace_every.get_or_insert(default_trace_every(&model, period));
        }
        Ok(Resolved(s, model, notes))
    }

    /// Checks every setting and builds the experiment.
    pub fn build(&self) -> Result<crate::Experiment, ConfigError> {
        self.resolve()?.build()
    }

    /// The resolved scenario as TOML text.
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        Ok(self.resolve()?.to_toml())
    }

    /// The scenario as TOML text, exactly as given (defaults not filled in).
    pub fn given_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// The scenario as JSON text (exactly as given, defaults not filled in).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scenario always serialises")
    }
}
