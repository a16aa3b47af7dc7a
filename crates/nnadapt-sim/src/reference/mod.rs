//! `[reference]`: the schema of every reference kind and how each becomes a
//! core [`Reference`] (docs/method.md §9.2, docs/scenarios.md). Constants and
//! sines are closed forms; a file (`csv.rs`), a planned motion through
//! waypoints (`waypoints.rs`) and a task-space path through inverse
//! kinematics (`cartesian.rs`) become piecewise polynomials sampled on a grid
//! that holds every control sample.

mod cartesian;
mod csv;
mod waypoints;

use serde::{Deserialize, Serialize};

use nnadapt_core::control::ScalarOrList;
use nnadapt_core::plant::RigidModel;
use nnadapt_core::reference::{Reference, Sequence, Sines};
use nnadapt_core::ConfigError;

pub use cartesian::{CartesianRef, Orientation, PathKind};
pub use csv::{CsvRef, Interpolation};
pub use waypoints::WaypointsRef;

/// `[reference]`: q_r(t), tagged by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename = "kind", rename_all = "snake_case")]
pub enum ReferenceConfig {
    /// q_r = value (regulation).
    Constant(ConstantRef),
    /// q_ri = offset_i + Σ_k amplitude\[i\]\[k\] sin(frequency\[i\]\[k\] t + phase\[i\]\[k\]).
    Sines(SinesRef),
    /// Samples from a CSV file, interpolated.
    Csv(CsvRef),
    /// Time-optimal, jerk-limited motion through joint-space points (Ruckig).
    Waypoints(WaypointsRef),
    /// Segments one after another.
    Sequence(SequenceRef),
    /// A frame's path in the world, through inverse kinematics.
    Cartesian(CartesianRef),
}
nnadapt_core::serialize_tagged!(ReferenceConfig, kind, {
    Constant => "constant", Sines => "sines", Csv => "csv", Waypoints => "waypoints", Sequence => "sequence", Cartesian => "cartesian"
});

impl Default for ReferenceConfig {
    fn default() -> Self {
        ReferenceConfig::Constant(ConstantRef::default())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ConstantRef {
    /// Zeros by default.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinesRef {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f64>>,
    pub amplitude: Vec<Vec<f64>>,
    pub frequency: Vec<Vec<f64>>,
    /// Zeros by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Vec<Vec<f64>>>,
}

/// `kind = "sequence"`: `segments`, each with its `duration` (all but the last), joined by blends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceRef {
    pub segments: Vec<Segment>,
    /// Length of the blend where a segment does not start where the previous ended \[s\].
    #[serde(default = "default_blend")]
    pub blend: f64,
}

fn default_blend() -> f64 {
    0.5
}

/// One segment of a sequence: a constant (holding where the previous ended unless `value` is
/// given) or sines, on the segment's own clock.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename = "kind!", rename_all = "snake_case")]
pub enum Segment {
    Constant(ConstantSegment),
    Sines(SinesSegment),
}
nnadapt_core::serialize_tagged!(Segment, kind, { Constant => "constant", Sines => "sines" });

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ConstantSegment {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<Vec<f64>>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinesSegment {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<Vec<f64>>,
    pub amplitude: Vec<Vec<f64>>,
    pub frequency: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<Vec<Vec<f64>>>,
}

/// What building a reference needs from the rest of the scenario.
pub struct RefContext<'a> {
    pub model: &'a RigidModel,
    pub q0: &'a [f64],
    pub horizon: f64,
    /// The sampled references' grid step \[s\]: the control period divided so that every control sample is a knot.
    pub step: f64,
}

impl RefContext<'_> {
    /// Knot times 0, h, …, covering the horizon.
    pub(crate) fn grid(&self) -> Vec<f64> {
        let n = (self.horizon / self.step).ceil() as usize;
        (0..=n).map(|k| k as f64 * self.step).collect()
    }

    /// The inverse kinematics' grid step: 1 ms, or the control period's grid where that is coarser
    /// (its quintic pieces keep the frame within 1e-6 m of the path: tests/test_references.py).
    pub(crate) fn ik_step(&self) -> f64 {
        self.step.max(1e-3_f64.min(self.horizon))
    }

    pub(crate) fn ik_grid(&self) -> Vec<f64> {
        let h = self.ik_step();
        let n = (self.horizon / h).ceil() as usize;
        (0..=n).map(|k| k as f64 * h).collect()
    }
}

/// The grid step for a control period: at most 1 ms, a whole fraction of the period.
pub fn grid_step(control_period: f64) -> f64 {
    control_period / (control_period / 1e-3).ceil().max(1.0)
}

impl ReferenceConfig {
    /// The core reference; errors name the key under `reference`.
    pub fn build(&self, cx: &RefContext<'_>) -> Result<Reference, ConfigError> {
        let nq = cx.model.nq();
        let r = match self {
            ReferenceConfig::Constant(c) => Reference::Constant { value: c.value.clone().unwrap_or_else(|| vec![0.0; nq]) },
            ReferenceConfig::Sines(r) => sines(nq, &r.offset, &r.amplitude, &r.frequency, &r.phase)?,
            ReferenceConfig::Csv(c) => c.build(nq, cx)?,
            ReferenceConfig::Waypoints(w) => w.build(cx)?,
            ReferenceConfig::Cartesian(c) => c.build(cx)?,
            ReferenceConfig::Sequence(s) => {
                let mut parts = Vec::with_capacity(s.segments.len());
                let mut end = cx.q0.to_vec();
                for (k, seg) in s.segments.iter().enumerate() {
                    let at = format!("segments[{k}]");
                    let (d, r) = match seg {
                        Segment::Constant(c) => (c.duration, Reference::Constant { value: c.value.clone().unwrap_or_else(|| end.clone()) }),
                        Segment::Sines(r) => (r.duration, sines(nq, &r.offset, &r.amplitude, &r.frequency, &r.phase).map_err(|e| e.within(&at))?),
                    };
                    r.validate(nq).map_err(|e| e.within(&at))?;
                    let d = match d {
                        Some(d) => d,
                        None if k + 1 == s.segments.len() => f64::INFINITY,
                        None => return Err(ConfigError::new(format!("{at}.duration"), "expected a duration in seconds (every segment but the last needs one)")),
                    };
                    if d.is_finite() {
                        let (mut qd, mut qdd) = (vec![0.0; nq], vec![0.0; nq]);
                        r.eval(d, &mut end, &mut qd, &mut qdd);
                    }
                    parts.push((d, r));
                }
                Reference::Sequence(Sequence::new(nq, parts, s.blend)?)
            }
        };
        r.validate(nq)?;
        Ok(r)
    }
}

fn sines(nq: usize, offset: &Option<Vec<f64>>, a: &[Vec<f64>], w: &[Vec<f64>], phase: &Option<Vec<Vec<f64>>>) -> Result<Reference, ConfigError> {
    let phase = phase.clone().unwrap_or_else(|| a.iter().map(|row| vec![0.0; row.len()]).collect());
    Ok(Reference::Sines(Sines::new(nq, offset.clone().unwrap_or_else(|| vec![0.0; nq]), a, w, &phase)?))
}

/// A per-joint setting: `n` values, each finite and > 0.
pub(crate) fn per_joint(key: &str, v: &ScalarOrList, n: usize) -> Result<Vec<f64>, ConfigError> {
    let v = v.expand(n);
    if v.len() != n {
        return Err(ConfigError::size(key, n, v.len()));
    }
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x > 0.0)) {
        return Err(ConfigError::new(format!("{key}[{i}]"), format!("expected a finite value > 0, got {}", nnadapt_core::error::num(*x))));
    }
    Ok(v)
}
