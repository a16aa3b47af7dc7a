//! `kind = "waypoints"`: joint-space points reached one after another
//! (docs/method.md §9.2). With `times`, the C² cubic spline through the
//! points at those times, from rest at the first to rest at the last. Without, time-optimal, jerk-limited,
//! time-synchronised motion from rest at each point to rest at the next,
//! within per-joint `max_velocity`, `max_acceleration`, `max_jerk`, planned
//! by Ruckig (Berscheid & Kröger 2021) through its Rust port `rsruckig`,
//! with a `dwell` at each (its time-optimal plans are state to state, so the
//! arm stops at every point).
//! The plan is sampled exactly (position, velocity, acceleration) at every
//! knot of the grid and joined by quintic Hermite pieces.

use serde::{Deserialize, Serialize};

use nnadapt_core::control::ScalarOrList;
use nnadapt_core::plant::RigidModel;
use nnadapt_core::reference::{Reference, Spline};
use nnadapt_core::ConfigError;

use super::{per_joint, RefContext};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointsRef {
    /// Joint positions, one list per point; the motion starts at the first.
    pub points: Vec<Vec<f64>>,
    /// Arrival time of each point \[s\]: the rest-to-rest cubic spline through them; planned by Ruckig when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times: Option<Vec<f64>>,
    /// \[rad/s\]: by default the model's velocity limits (1 rad/s where it has none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_velocity: Option<ScalarOrList>,
    /// \[rad/s²\]: by default 2 × max_velocity (full speed in 0.5 s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_acceleration: Option<ScalarOrList>,
    /// \[rad/s³\]: by default 10 × max_acceleration (full acceleration in 0.1 s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_jerk: Option<ScalarOrList>,
    /// Rest at each point before leaving it (and at the first) \[s\].
    #[serde(default)]
    pub dwell: f64,
}

impl WaypointsRef {
    /// The limits, given or derived from the model (docs/scenarios.md).
    pub fn limits(&self, model: &RigidModel) -> Result<[Vec<f64>; 3], ConfigError> {
        let n = model.nq();
        let v = match &self.max_velocity {
            Some(v) => per_joint("max_velocity", v, n)?,
            None => match model {
                RigidModel::Chain(c) => c.limits.iter().map(|l| l.velocity.filter(|v| v.is_finite() && *v > 0.0).unwrap_or(1.0)).collect(),
                RigidModel::TwoLink(_) => vec![1.0; n],
            },
        };
        let a = match &self.max_acceleration {
            Some(a) => per_joint("max_acceleration", a, n)?,
            None => v.iter().map(|x| 2.0 * x).collect(),
        };
        let j = match &self.max_jerk {
            Some(j) => per_joint("max_jerk", j, n)?,
            None => a.iter().map(|x| 10.0 * x).collect(),
        };
        Ok([v, a, j])
    }

    pub fn build(&self, cx: &RefContext<'_>) -> Result<Reference, ConfigError> {
        let n = cx.model.nq();
        if self.points.is_empty() {
            return Err(ConfigError::new("points", "expected at least one point"));
        }
        for (k, p) in self.points.iter().enumerate() {
            if p.len() != n {
                return Err(ConfigError::size(format!("points[{k}]"), n, p.len()));
            }
            if let Some(x) = p.iter().find(|x| !x.is_finite()) {
                return Err(ConfigError::new(format!("points[{k}]"), format!("expected finite positions, got {x}")));
            }
        }
        if !(self.dwell.is_finite() && self.dwell >= 0.0) {
            return Err(ConfigError::new("dwell", format!("expected a finite time >= 0, got {}", self.dwell)));
        }
        if let Some(times) = &self.times {
            if times.len() != self.points.len() {
                return Err(ConfigError::size("times", self.points.len(), times.len()));
            }
            for (key, given) in [("max_velocity", self.max_velocity.is_some()), ("max_acceleration", self.max_acceleration.is_some()), ("max_jerk", self.max_jerk.is_some()), ("dwell", self.dwell != 0.0)] {
                if given {
                    return Err(ConfigError::new(key, "is not used with times: the spline passes the points at the given times (leave times out to plan within limits)"));
                }
            }
            return Ok(Reference::Spline(Spline::cubic_rest_to_rest(times, &self.points).map_err(|e| rename(e, "t", "times"))?));
        }
        let [vmax, amax, jmax] = self.limits(cx.model)?;
        // Each leg planned from rest to rest; its start time after the previous leg and the dwell.
        let mut legs = Vec::new();
        let mut t0 = self.dwell;
        for k in 1..self.points.len() {
            let leg = plan(&self.points[k - 1], &self.points[k], &vmax, &amax, &jmax).map_err(|why| ConfigError::new(format!("points[{k}]"), why))?;
            let d = leg.get_duration();
            legs.push((t0, leg));
            t0 += d + self.dwell;
        }
        let grid = cx.grid();
        let (mut q, mut qd, mut qdd) = (Vec::with_capacity(grid.len()), Vec::with_capacity(grid.len()), Vec::with_capacity(grid.len()));
        for &t in &grid {
            // The leg under way at t, or rest at the point last reached.
            let (p, v, a) = match legs.iter().rev().find(|(s, _)| t >= *s) {
                Some((s, leg)) if t - s <= leg.get_duration() => at_time(leg, t - s, n),
                Some(_) | None => {
                    let reached = legs.iter().filter(|(s, leg)| t - s > leg.get_duration()).count();
                    (self.points[reached].clone(), vec![0.0; n], vec![0.0; n])
                }
            };
            q.push(p);
            qd.push(v);
            qdd.push(a);
        }
        Ok(Reference::Spline(Spline::quintic(&grid, &q, &qd, &qdd)?))
    }
}

fn rename(e: ConfigError, from: &str, to: &str) -> ConfigError {
    ConfigError::new(e.path.replacen(from, to, 1), e.message)
}

type Leg = rsruckig::prelude::Trajectory<0>;

/// Ruckig's time-optimal, time-synchronised plan from rest at `a` to rest at `b`.
fn plan(a: &[f64], b: &[f64], vmax: &[f64], amax: &[f64], jmax: &[f64]) -> Result<Leg, String> {
    use rsruckig::prelude::*;
    let n = a.len();
    let mut input = InputParameter::<0>::new(Some(n));
    for i in 0..n {
        input.current_position[i] = a[i];
        input.target_position[i] = b[i];
        input.max_velocity[i] = vmax[i];
        input.max_acceleration[i] = amax[i];
        input.max_jerk[i] = jmax[i];
    }
    let mut planner = Ruckig::<0, ThrowErrorHandler>::new(Some(n), 1e-3);
    let mut leg = Trajectory::<0>::new(Some(n));
    match planner.calculate(&input, &mut leg) {
        Ok(RuckigResult::Working | RuckigResult::Finished) => Ok(leg),
        Ok(other) => Err(format!("Ruckig could not plan the motion to this point from the previous one ({other:?})")),
        Err(e) => Err(format!("Ruckig could not plan the motion to this point from the previous one ({e})")),
    }
}

/// The leg's position, velocity and acceleration at time t of the leg.
fn at_time(leg: &Leg, t: f64, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    use rsruckig::prelude::DataArrayOrVec;
    let (mut p, mut v, mut a) = (DataArrayOrVec::<f64, 0>::new(Some(n), 0.0), DataArrayOrVec::<f64, 0>::new(Some(n), 0.0), DataArrayOrVec::<f64, 0>::new(Some(n), 0.0));
    leg.at_time(t, &mut Some(&mut p), &mut Some(&mut v), &mut Some(&mut a), &mut None, &mut None);
    ((0..n).map(|i| p[i]).collect(), (0..n).map(|i| v[i]).collect(), (0..n).map(|i| a[i]).collect())
}
