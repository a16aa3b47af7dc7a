//! Scenario files: a typed TOML schema for everything a run needs.
//!
//! Parsing is strict (unknown keys are errors, with the nearest valid key
//! suggested); defaults that depend on the number of joints are filled in by
//! [`Scenario::resolved`]; [`Scenario::build`] checks every invariant once
//! and returns a ready [`Experiment`]. Every key, its default, unit and
//! source equation is listed in `docs/scenarios.md`.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::control::{ControllerModel, ControllerSettings, ProjectionKind};
use crate::error::ConfigError;
use crate::nn::rbf::{Axis, Signal};
use crate::plant::{Arm, PlantModel, Term, TwoLinkArm};
use crate::reference::{Reference, Sines};
use crate::sim::{Event, Experiment, LoopKind, SimSettings};

/// A complete scenario: plant, uncertainty, events, reference, controller, timing.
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
    /// Unmodelled torques τ_c + τ_d (eq. 1); none by default (nominal plant).
    pub uncertainty: Vec<TermConfig>,
    /// Timed plant parameter changes (the payload change).
    pub events: Vec<EventConfig>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ArmKind {
    #[default]
    TwoLink,
}

/// `[plant]`: the rigid arm (SPEC §1.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    pub model: ArmKind,
    pub l1: f64,
    pub l2: f64,
    pub m1: f64,
    pub m2: f64,
    pub gravity: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        let a = TwoLinkArm::default();
        Self { model: ArmKind::TwoLink, l1: a.l1, l2: a.l2, m1: a.m1, m2: a.m2, gravity: a.gravity }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TermKind {
    Viscous,
    Coulomb,
    PositionSine,
    Disturbance,
}

/// `[[uncertainty]]`: one unmodelled torque term, one coefficient per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermConfig {
    pub kind: TermKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coeff: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frequency: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub constant: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Vec<f64>>,
}

/// `[[events]]`: `param` of the plant becomes `value` at time `t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventConfig {
    pub t: f64,
    pub param: String,
    pub value: f64,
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

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    #[default]
    Constant,
    Sines,
}

/// `[reference]`: q_r(t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceConfig {
    pub kind: ReferenceKind,
    /// constant: q_r (zeros by default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<Vec<f64>>,
    /// sines: q_ri = offset_i + Σ_k amplitude\[i\]\[k\] sin(frequency\[i\]\[k\] t + phase\[i\]\[k\]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase: Option<Vec<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The paper's partitioned RBF adaptive controller.
    #[default]
    NnAdaptive,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ProjectionConfig {
    #[default]
    PerJoint,
    Stacked,
    Box,
}

/// `[controller]`: SPEC §2–§4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    pub kind: ControllerKind,
    pub gamma_f: f64,
    pub gamma_g: f64,
    pub f_max: f64,
    pub g_min: f64,
    pub g_max: f64,
    pub projection: ProjectionConfig,
    pub theta_f0: f64,
    pub theta_g0: f64,
    pub law_sign: f64,
    /// K_i = [k_p, k_d] per joint; [16, 8] each by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gains: Option<Vec<[f64; 2]>>,
    /// Q_i per joint (2 × 2); 100·I each by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_lyap: Option<Vec<[[f64; 2]; 2]>>,
    /// Inputs of f_i per joint; by default all positions and q̇_i.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub f_inputs: Option<Vec<Vec<String>>>,
    /// Inputs of g_ii per joint; by default all positions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g_inputs: Option<Vec<Vec<String>>>,
    pub rbf: RbfConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::NnAdaptive,
            gamma_f: 0.01,
            gamma_g: 0.001,
            f_max: 20.0,
            g_min: 0.5,
            g_max: 2.5,
            projection: ProjectionConfig::PerJoint,
            theta_f0: 0.0,
            theta_g0: 0.5,
            law_sign: 1.0,
            gains: None,
            q_lyap: None,
            f_inputs: None,
            g_inputs: None,
            rbf: RbfConfig::default(),
        }
    }
}

/// `[controller.rbf]`: the Gaussian grids (SPEC §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RbfConfig {
    /// Normalised Gaussians (Σφ = 1), the default reading of SPEC §2.
    pub normalized: bool,
    /// The axis of every position input q_k, unless `inputs` names it.
    pub position: AxisConfig,
    /// The axis of every velocity input q̇_k, unless `inputs` names it.
    pub velocity: AxisConfig,
    /// Per-input axes by signal name (`q1`, `qd2`, ...), overriding `position`/`velocity`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, AxisConfig>,
}

impl Default for RbfConfig {
    fn default() -> Self {
        Self {
            normalized: true,
            position: AxisConfig::default(),
            velocity: AxisConfig::default(),
            inputs: BTreeMap::new(),
        }
    }
}

/// One input axis: `centres` centres at the midpoints of equal sub-domains of
/// [min, max]. A key left out takes its default when the scenario is resolved:
/// [−π, π] with 3 centres for `position`, [−2π, 2π] with 3 for `velocity`,
/// and for `inputs.<signal>` the (resolved) axis of the signal's kind.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisConfig {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centres: Option<usize>,
    /// Gaussian σ; the centre spacing (max − min)/centres by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
}

impl AxisConfig {
    /// Fills the keys left out from `base` (min, max, centres) and the width
    /// from the centre spacing.
    fn resolve(&mut self, base: (f64, f64, usize)) {
        let min = *self.min.get_or_insert(base.0);
        let max = *self.max.get_or_insert(base.1);
        let centres = *self.centres.get_or_insert(base.2);
        self.width.get_or_insert(Axis::spacing(min, max, centres.max(1)));
    }

    /// (min, max, centres) of a resolved axis.
    fn base(&self) -> (f64, f64, usize) {
        (self.min.unwrap_or(f64::NAN), self.max.unwrap_or(f64::NAN), self.centres.unwrap_or(0))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LoopConfig {
    #[default]
    Continuous,
    Sampled,
}

/// `[sim]`: timing and recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub horizon: f64,
    pub dt: f64,
    #[serde(rename = "loop")]
    pub loop_kind: LoopConfig,
    /// Sampled loop: the control period (a multiple of dt); equals dt by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    pub trace_every: usize,
    pub metrics_window: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self { horizon: 30.0, dt: 1e-3, loop_kind: LoopConfig::Continuous, control_period: None, trace_every: 1, metrics_window: 5.0 }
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
    from_toml_value(toml::Value::Table(table))
}

/// Parses JSON text (the Python front end's dicts) against the same schema.
pub fn from_json_str(text: &str) -> Result<Scenario, ConfigError> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = clean_path(&e.path().to_string());
        let msg = e.inner().to_string();
        let msg = msg.split(" at line ").next().unwrap_or(&msg).to_string();
        schema_error(path, &msg)
    })
}

fn from_toml_value(v: toml::Value) -> Result<Scenario, ConfigError> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = clean_path(&e.path().to_string());
        let msg = e.inner().message().to_string();
        schema_error(path, &msg)
    })
}

fn clean_path(p: &str) -> String {
    if p == "." {
        String::new()
    } else {
        p.to_string()
    }
}

/// Rewrites serde's messages into ours: an unknown key gets the nearest valid name.
fn schema_error(path: String, msg: &str) -> ConfigError {
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        let (name, tail) = rest.split_once('`').unwrap_or((rest, ""));
        let valid: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
        let nearest = valid.iter().min_by_key(|v| edit_distance(name, v)).copied();
        let hint = match nearest {
            Some(n) if edit_distance(name, n) <= (n.len().max(name.len()) / 2).max(2) => format!("; did you mean `{n}`?"),
            _ => String::new(),
        };
        // serde_path_to_error already ends the path with the unknown key.
        return ConfigError::new(path, format!("unknown key `{name}`{hint} (valid keys: {})", valid.join(", ")));
    }
    if let Some(rest) = msg.strip_prefix("unknown variant `") {
        let (name, tail) = rest.split_once('`').unwrap_or((rest, ""));
        let valid: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
        return ConfigError::new(path, format!("unknown value \"{name}\", expected one of: {}", valid.join(", ")));
    }
    if let Some(rest) = msg.strip_prefix("invalid type: ") {
        if let Some((got, want)) = rest.split_once(", expected ") {
            let want = match want {
                "f64" => "a number",
                "usize" => "a whole number >= 0",
                "a boolean" | "a string" => want,
                w if w.starts_with("a sequence") || w.starts_with("an array") => "a list",
                w => w,
            };
            return ConfigError::new(path, format!("expected {want}, got {got}"));
        }
    }
    if msg.starts_with("invalid length") {
        return ConfigError::new(path, format!("wrong number of entries ({msg})"));
    }
    ConfigError::new(path, msg.to_string())
}

/// Levenshtein distance, for "did you mean".
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

fn syntax_error(text: &str, e: &toml::de::Error) -> ConfigError {
    let msg = e.message().trim().to_string();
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
    let (first, rest) = segs.split_first().expect("non-empty key");
    if rest.is_empty() {
        table.insert(first.to_string(), value);
        return Ok(());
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

// ---------------------------------------------------------------- resolve and build

impl Scenario {
    /// Resolves a string or TOML-file scenario (see [`from_toml_str`]) and names it.
    pub fn from_toml(text: &str, overrides: &[String], default_name: &str) -> Result<Self, ConfigError> {
        let mut s = from_toml_str(text, overrides)?;
        if s.name.is_empty() {
            s.name = default_name.to_string();
        }
        Ok(s)
    }

    /// Applies overrides to an existing scenario.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, ConfigError> {
        let v = toml::Value::try_from(self).map_err(|e| ConfigError::new("", e.to_string()))?;
        let mut table = match v {
            toml::Value::Table(t) => t,
            _ => unreachable!("a scenario serialises to a table"),
        };
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        from_toml_value(toml::Value::Table(table))
    }

    pub fn nq(&self) -> usize {
        match self.plant.model {
            ArmKind::TwoLink => 2,
        }
    }

    /// A copy with every default that depends on the number of joints filled in.
    pub fn resolved(&self) -> Scenario {
        let mut s = self.clone();
        let nq = s.nq();
        let zeros = vec![0.0; nq];
        s.initial.q.get_or_insert_with(|| zeros.clone());
        s.initial.qd.get_or_insert_with(|| zeros.clone());
        match s.reference.kind {
            ReferenceKind::Constant => {
                s.reference.value.get_or_insert_with(|| zeros.clone());
            }
            ReferenceKind::Sines => {
                s.reference.offset.get_or_insert_with(|| zeros.clone());
                if s.reference.phase.is_none() {
                    if let Some(a) = &s.reference.amplitude {
                        s.reference.phase = Some(a.iter().map(|r| vec![0.0; r.len()]).collect());
                    }
                }
            }
        }
        for t in &mut s.uncertainty {
            if t.kind == TermKind::Disturbance {
                for v in [&mut t.constant, &mut t.amplitude, &mut t.frequency, &mut t.phase] {
                    v.get_or_insert_with(|| zeros.clone());
                }
            }
        }
        let c = &mut s.controller;
        c.gains.get_or_insert_with(|| vec![[16.0, 8.0]; nq]);
        c.q_lyap.get_or_insert_with(|| vec![[[100.0, 0.0], [0.0, 100.0]]; nq]);
        let positions: Vec<String> = (1..=nq).map(|i| format!("q{i}")).collect();
        c.f_inputs.get_or_insert_with(|| {
            (1..=nq).map(|i| positions.iter().cloned().chain([format!("qd{i}")]).collect()).collect()
        });
        c.g_inputs.get_or_insert_with(|| vec![positions.clone(); nq]);
        c.rbf.position.resolve((-PI, PI, 3));
        c.rbf.velocity.resolve((-2.0 * PI, 2.0 * PI, 3));
        let (pos, vel) = (c.rbf.position.base(), c.rbf.velocity.base());
        for (name, a) in c.rbf.inputs.iter_mut() {
            a.resolve(if name.starts_with("qd") { vel } else { pos });
        }
        s.sim.control_period.get_or_insert(s.sim.dt);
        s
    }

    /// Checks every setting and builds the experiment.
    pub fn build(&self) -> Result<Experiment, ConfigError> {
        let s = self.resolved();
        let nq = s.nq();
        let vec_n = |path: &str, v: &Vec<f64>| -> Result<(), ConfigError> {
            if v.len() != nq {
                return Err(ConfigError::size(path, nq, v.len()));
            }
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(ConfigError::new(path, format!("expected finite values, got {x}"))),
                None => Ok(()),
            }
        };

        // Plant and its unmodelled terms.
        let arm = match s.plant.model {
            ArmKind::TwoLink => Arm::TwoLink(TwoLinkArm {
                l1: s.plant.l1,
                l2: s.plant.l2,
                m1: s.plant.m1,
                m2: s.plant.m2,
                gravity: s.plant.gravity,
            }),
        };
        arm.validate().map_err(|e| e.within("plant"))?;
        let mut terms = Vec::with_capacity(s.uncertainty.len());
        for (k, t) in s.uncertainty.iter().enumerate() {
            let at = format!("uncertainty[{k}]");
            terms.push(term_from_config(t).map_err(|e| e.within(&at))?);
        }
        let plant = PlantModel::build(arm, terms).map_err(|e| {
            if e.path.starts_with("terms[") {
                ConfigError::new(e.path.replacen("terms[", "uncertainty[", 1), e.message)
            } else {
                e.within("plant")
            }
        })?;

        // Events: validated against a copy of the plant.
        let mut events = Vec::with_capacity(s.events.len());
        for (k, ev) in s.events.iter().enumerate() {
            let at = format!("events[{k}]");
            if !(ev.t.is_finite() && ev.t >= 0.0) {
                return Err(ConfigError::new(format!("{at}.t"), format!("expected a finite time >= 0, got {}", ev.t)));
            }
            let mut probe = plant.arm.clone();
            probe.set_param(&ev.param, ev.value).map_err(|e| {
                let field = if e.path == "param" { "param" } else { "value" };
                ConfigError::new(format!("{at}.{field}"), e.message)
            })?;
            events.push(Event { t: ev.t, param: ev.param.clone(), value: ev.value });
        }
        events.sort_by(|a, b| a.t.total_cmp(&b.t));

        // Initial state.
        let q0 = s.initial.q.clone().unwrap_or_default();
        let qd0 = s.initial.qd.clone().unwrap_or_default();
        vec_n("initial.q", &q0)?;
        vec_n("initial.qd", &qd0)?;

        // Reference.
        let r = &s.reference;
        let reference = match r.kind {
            ReferenceKind::Constant => {
                let sines_keys = [
                    ("offset", r.offset.is_some()),
                    ("amplitude", r.amplitude.is_some()),
                    ("frequency", r.frequency.is_some()),
                    ("phase", r.phase.is_some()),
                ];
                if let Some((key, _)) = sines_keys.iter().find(|(_, set)| *set) {
                    return Err(ConfigError::new(format!("reference.{key}"), "only used with kind = \"sines\""));
                }
                Reference::Constant { value: r.value.clone().unwrap_or_default() }
            }
            ReferenceKind::Sines => {
                if r.value.is_some() {
                    return Err(ConfigError::new("reference.value", "only used with kind = \"constant\""));
                }
                let amplitude = r
                    .amplitude
                    .clone()
                    .ok_or_else(|| ConfigError::new("reference.amplitude", "required for kind = \"sines\""))?;
                let frequency = r
                    .frequency
                    .clone()
                    .ok_or_else(|| ConfigError::new("reference.frequency", "required for kind = \"sines\""))?;
                Reference::Sines(
                    Sines::new(nq, r.offset.clone().unwrap_or_default(), &amplitude, &frequency, &r.phase.clone().unwrap_or_default())
                        .map_err(|e| e.within("reference"))?,
                )
            }
        };
        reference.validate(nq).map_err(|e| e.within("reference"))?;

        // Controller.
        let c = &s.controller;
        let parse_inputs = |name: &str, lists: &Vec<Vec<String>>| -> Result<Vec<Vec<Signal>>, ConfigError> {
            lists
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    l.iter()
                        .map(|sig| Signal::parse(sig, nq).map_err(|m| ConfigError::new(format!("controller.{name}[{i}]"), m)))
                        .collect()
                })
                .collect()
        };
        let axis = |a: &AxisConfig| {
            let (min, max, centres) = a.base();
            Axis { min, max, centres, width: a.width.unwrap_or(f64::NAN) }
        };
        let settings = ControllerSettings {
            gains: c.gains.clone().unwrap_or_default(),
            q_lyap: c.q_lyap.clone().unwrap_or_default(),
            gamma_f: c.gamma_f,
            gamma_g: c.gamma_g,
            f_max: c.f_max,
            g_min: c.g_min,
            g_max: c.g_max,
            projection: match c.projection {
                ProjectionConfig::PerJoint => ProjectionKind::PerJoint,
                ProjectionConfig::Stacked => ProjectionKind::Stacked,
                ProjectionConfig::Box => ProjectionKind::Box,
            },
            theta_f0: c.theta_f0,
            theta_g0: c.theta_g0,
            law_sign: c.law_sign,
            f_inputs: parse_inputs("f_inputs", c.f_inputs.as_ref().expect("resolved"))?,
            g_inputs: parse_inputs("g_inputs", c.g_inputs.as_ref().expect("resolved"))?,
            position_axis: axis(&c.rbf.position),
            velocity_axis: axis(&c.rbf.velocity),
            input_axes: c
                .rbf
                .inputs
                .iter()
                .map(|(name, a)| {
                    let at = format!("controller.rbf.inputs.{name}");
                    let sig = Signal::parse(name, nq).map_err(|m| ConfigError::new(&at, m))?;
                    let ax = axis(a);
                    ax.validate().map_err(|e| e.within(&at))?;
                    Ok((sig, ax))
                })
                .collect::<Result<Vec<_>, ConfigError>>()?,
            normalized: c.rbf.normalized,
        };
        let controller = ControllerModel::build(nq, &settings).map_err(|e| e.within("controller"))?;

        // Timing.
        let t = &s.sim;
        let pos = |path: &str, v: f64| -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::new(path, format!("expected a finite value > 0, got {v}")))
            }
        };
        pos("sim.horizon", t.horizon)?;
        pos("sim.dt", t.dt)?;
        if t.dt > t.horizon {
            return Err(ConfigError::new("sim.dt", format!("expected dt <= horizon = {}, got {}", t.horizon, t.dt)));
        }
        let control_period = t.control_period.unwrap_or(t.dt);
        let loop_kind = match t.loop_kind {
            LoopConfig::Continuous => {
                if (control_period - t.dt).abs() > 1e-12 * t.dt {
                    return Err(ConfigError::new(
                        "sim.control_period",
                        "only used with loop = \"sampled\" (the continuous loop evaluates u in every RK4 stage)",
                    ));
                }
                LoopKind::Continuous
            }
            LoopConfig::Sampled => {
                pos("sim.control_period", control_period)?;
                let ratio = control_period / t.dt;
                if ratio.round() < 1.0 || (ratio - ratio.round()).abs() > 1e-9 * ratio {
                    return Err(ConfigError::new(
                        "sim.control_period",
                        format!("expected a whole multiple of sim.dt = {}, got {control_period}", t.dt),
                    ));
                }
                LoopKind::Sampled
            }
        };
        if t.trace_every == 0 {
            return Err(ConfigError::new("sim.trace_every", "expected an integer >= 1, got 0"));
        }
        if !(t.metrics_window.is_finite() && t.metrics_window > 0.0) {
            return Err(ConfigError::new("sim.metrics_window", format!("expected a finite value > 0, got {}", t.metrics_window)));
        }
        let sim = SimSettings {
            horizon: t.horizon,
            dt: t.dt,
            loop_kind,
            control_period,
            trace_every: t.trace_every,
            // A window longer than the run covers the whole run.
            metrics_window: t.metrics_window.min(t.horizon),
        };
        Ok(Experiment { name: s.name.clone(), plant, controller, reference, q0, qd0, sim, events })
    }

    /// The resolved scenario as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.resolved()).expect("a scenario always serialises")
    }

    /// The scenario as JSON text (exactly as given, defaults not filled in).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scenario always serialises")
    }
}

fn term_from_config(t: &TermConfig) -> Result<Term, ConfigError> {
    let allowed: &[&str] = match t.kind {
        TermKind::Viscous | TermKind::Coulomb => &["coeff"],
        TermKind::PositionSine => &["amplitude", "frequency"],
        TermKind::Disturbance => &["constant", "amplitude", "frequency", "phase"],
    };
    for (name, set) in [
        ("coeff", t.coeff.is_some()),
        ("amplitude", t.amplitude.is_some()),
        ("frequency", t.frequency.is_some()),
        ("constant", t.constant.is_some()),
        ("phase", t.phase.is_some()),
    ] {
        if set && !allowed.contains(&name) {
            return Err(ConfigError::new(name, format!("not a key of kind {:?} (its keys: {})", t.kind, allowed.join(", "))));
        }
    }
    let need = |name: &str, v: &Option<Vec<f64>>| v.clone().ok_or_else(|| ConfigError::new(name, "required for this kind"));
    Ok(match t.kind {
        TermKind::Viscous => Term::Viscous { coeff: need("coeff", &t.coeff)? },
        TermKind::Coulomb => Term::Coulomb { coeff: need("coeff", &t.coeff)? },
        TermKind::PositionSine => {
            Term::PositionSine { amplitude: need("amplitude", &t.amplitude)?, frequency: need("frequency", &t.frequency)? }
        }
        TermKind::Disturbance => Term::Disturbance {
            constant: t.constant.clone().unwrap_or_default(),
            amplitude: t.amplitude.clone().unwrap_or_default(),
            frequency: t.frequency.clone().unwrap_or_default(),
            phase: t.phase.clone().unwrap_or_default(),
        },
    })
}
