//! `kind = "cartesian"`: a frame's path in the world made a joint reference
//! by damped-least-squares inverse kinematics with nullspace posture control
//! (docs/method.md §9.3):
//!
//!   q̇_r = J⁺ (ẋ_r + K e_x) + (I − J⁺ J) k_p (q_posture − q_r),  J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹,
//!
//! with e_x the position error and, unless `orientation = "free"`, the
//! orientation error log(R_r Rᵀ). It is integrated before the run by RK4 on
//! the reference grid from the pose that puts the frame on the path's start
//! (Newton steps from `initial.q`); q̈_r is the derivative of q̇_r along that
//! solution (central differences), and the grid is joined by quintic Hermite
//! pieces, so q_r, q̇_r, q̈_r are smooth and consistent. A path that the frame
//! cannot follow (IK residual above `tolerance`) is refused, naming the time.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use nnadapt_core::plant::chain::spatial::log_rotation;
use nnadapt_core::plant::{FrameAxes, RigidData, RigidModel};
use nnadapt_core::reference::{Reference, Spline};
use nnadapt_core::ConfigError;

use super::RefContext;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartesianRef {
    /// The frame that follows the path (a link of the model).
    pub frame: String,
    pub path: PathKind,
    /// Circle: centre \[m\]; by default where the frame starts, minus `radius` along the circle's first axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Circle: the plane's normal (default +z; the two-link arm: +y, its plane x–z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<[f64; 3]>,
    /// Circle: one revolution \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// Circle: the speed rises smoothly from 0 over this time \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ramp: Option<f64>,
    /// Line: start (default where the frame starts) and end \[m\], travelled in `duration` \[s\] (quintic time law).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// Waypoints: positions \[m\] reached at `times` \[s\] (C² cubic spline, from where the frame starts at t = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 3]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub times: Option<Vec<f64>>,
    /// Default `"hold"` on chains, `"free"` on the two-link arm (it moves in a plane).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<Orientation>,
    /// The nullspace target (default `initial.q`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub posture: Option<Vec<f64>>,
    /// K of the task-space correction \[1/s\] (default: 0.1 / grid step, at most 100).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// k_p of the posture task \[1/s\].
    #[serde(default = "one")]
    pub posture_gain: f64,
    /// λ of the damped pseudo-inverse.
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// The largest position residual allowed \[m\] (orientation: this / 0.1 m, in rad).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
}

fn one() -> f64 {
    1.0
}
fn default_damping() -> f64 {
    1e-3
}
fn default_tolerance() -> f64 {
    1e-4
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    Circle,
    Line,
    Waypoints,
}

/// The frame's orientation along the path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Orientation {
    /// `"hold"` (keep the initial orientation) or `"free"` (position only).
    Mode(OrientationMode),
    /// A fixed orientation, a quaternion \[w, x, y, z\].
    Given([f64; 4]),
}

impl Default for Orientation {
    fn default() -> Self {
        Orientation::Mode(OrientationMode::Hold)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrientationMode {
    Hold,
    Free,
}

type V3 = Vector3<f64>;

/// x_r(t) and its first two derivatives.
enum Path {
    Circle { c: V3, u: V3, v: V3, r: f64, w: f64, ramp: f64 },
    Line { a: V3, b: V3, d: f64 },
    Spline(Spline),
}

impl Path {
    fn at(&self, t: f64) -> [V3; 3] {
        match self {
            Path::Circle { c, u, v, r, w, ramp } => {
                // Phase θ = w σ(t), σ̇ rising from 0 to 1 by the quintic smoothstep over `ramp`.
                let (s, ds, dds) = if *ramp > 0.0 && t < *ramp {
                    let x = t / ramp;
                    (ramp * x.powi(4) * (2.5 - 3.0 * x + x * x), x.powi(3) * (10.0 - 15.0 * x + 6.0 * x * x), 30.0 * x * x * (1.0 - x).powi(2) / ramp)
                } else {
                    (t - ramp / 2.0, 1.0, 0.0)
                };
                let th = w * s;
                let (sn, cs) = th.sin_cos();
                let dir = u * cs + v * sn;
                let tan = v * cs - u * sn;
                let (dth, ddth) = (w * ds, w * dds);
                [c + dir * *r, tan * (r * dth), tan * (r * ddth) - dir * (r * dth * dth)]
            }
            Path::Line { a, b, d } => {
                let x = (t / d).clamp(0.0, 1.0);
                let inside = (0.0..1.0).contains(&(t / d));
                let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
                let ds = if inside { 30.0 * x * x * (1.0 - x).powi(2) / d } else { 0.0 };
                let dds = if inside { 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (d * d) } else { 0.0 };
                let dir = b - a;
                [a + dir * s, dir * ds, dir * dds]
            }
            Path::Spline(sp) => {
                let (mut p, mut dp, mut ddp) = ([0.0; 3], [0.0; 3], [0.0; 3]);
                sp.eval(t, &mut p, &mut dp, &mut ddp);
                [V3::from(p), V3::from(dp), V3::from(ddp)]
            }
        }
    }
}

/// The IK problem: model, frame, path, targets, gains; buffers for one evaluation.
struct Ik<'a> {
    model: &'a RigidModel,
    data: RigidData,
    frame: usize,
    path: Path,
    rot: Option<Matrix3<f64>>,
    posture: Vec<f64>,
    gain: f64,
    posture_gain: f64,
    damping: f64,
    /// 6 × n, row-major; the orientation rows zero when the orientation is free.
    jac: Vec<f64>,
    w: Vec<f64>,
}

impl Ik<'_> {
    /// The task error e_x at (t, q) (zero orientation rows when free), the path there, and J into `self.jac`.
    fn error(&mut self, t: f64, q: &[f64]) -> (Vector6<f64>, [V3; 3]) {
        let n = q.len();
        let (rot, pos) = self.model.frame_jacobian(&mut self.data, q, self.frame, FrameAxes::WorldAligned, &mut self.jac);
        let x = self.path.at(t);
        let mut e = Vector6::zeros();
        e.fixed_rows_mut::<3>(0).copy_from(&(x[0] - pos));
        match &self.rot {
            Some(rr) => e.fixed_rows_mut::<3>(3).copy_from(&log_rotation(&(rr * rot.transpose()))),
            None => self.jac[3 * n..].fill(0.0),
        }
        (e, x)
    }

    /// out = J⁺ v + (I − J⁺ J) w with J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ (J from the last `error`).
    fn solve(&self, v: &Vector6<f64>, w: &[f64], out: &mut [f64]) {
        let n = w.len();
        let j = &self.jac;
        let mut a = Matrix6::identity() * (self.damping * self.damping);
        for r in 0..6 {
            for c in r..6 {
                let x: f64 = (0..n).map(|i| j[r * n + i] * j[c * n + i]).sum();
                a[(r, c)] += x;
                if c != r {
                    a[(c, r)] += x;
                }
            }
        }
        // Not positive definite only where J or λ is not finite (checked up front) or λ² underflows.
        let Some(ch) = a.cholesky() else {
            out.fill(f64::NAN);
            return;
        };
        let jw = Vector6::from_fn(|r, _| (0..n).map(|i| j[r * n + i] * w[i]).sum());
        let y = ch.solve(&(v - jw));
        for i in 0..n {
            out[i] = w[i] + (0..6).map(|r| j[r * n + i] * y[r]).sum::<f64>();
        }
    }

    /// q̇_r = f(t, q) into `out`.
    fn rate(&mut self, t: f64, q: &[f64], out: &mut [f64]) {
        let (e, x) = self.error(t, q);
        let mut v = e * self.gain;
        for r in 0..3 {
            v[r] += x[1][r];
        }
        let mut w = std::mem::take(&mut self.w);
        for i in 0..q.len() {
            w[i] = self.posture_gain * (self.posture[i] - q[i]);
        }
        self.solve(&v, &w, out);
        self.w = w;
    }
}

impl CartesianRef {
    fn path(&self, start: V3, normal: [f64; 3]) -> Result<Path, ConfigError> {
        let need = |v: Option<f64>, key: &str| -> Result<f64, ConfigError> {
            match v {
                Some(x) if x.is_finite() && x > 0.0 => Ok(x),
                Some(x) => Err(ConfigError::new(key, format!("expected a finite value > 0, got {x}"))),
                None => Err(ConfigError::new(key, format!("path = \"{}\" needs {key}", self.path_name()))),
            }
        };
        Ok(match self.path {
            PathKind::Circle => {
                let r = need(self.radius, "radius")?;
                let period = need(self.period, "period")?;
                let n = V3::from(self.normal.unwrap_or(normal));
                if !(n.norm() > 0.0 && n.iter().all(|x| x.is_finite())) {
                    return Err(ConfigError::new("normal", "expected a finite, non-zero vector"));
                }
                let n = n.normalize();
                let seed = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
                let u = (seed - n * n.dot(&seed)).normalize();
                let v = n.cross(&u);
                let c = self.center.map(V3::from).unwrap_or(start - u * r);
                let ramp = self.ramp.unwrap_or(0.5);
                if !(ramp.is_finite() && ramp >= 0.0) {
                    return Err(ConfigError::new("ramp", format!("expected a finite time >= 0, got {ramp}")));
                }
                Path::Circle { c, u, v, r, w: 2.0 * std::f64::consts::PI / period, ramp }
            }
            PathKind::Line => {
                let b = self.end.ok_or_else(|| ConfigError::new("end", "path = \"line\" needs end"))?;
                Path::Line { a: self.start.map(V3::from).unwrap_or(start), b: V3::from(b), d: need(self.duration, "duration")? }
            }
            PathKind::Waypoints => {
                let points = self.points.as_ref().ok_or_else(|| ConfigError::new("points", "path = \"waypoints\" needs points"))?;
                let times = self.times.as_ref().ok_or_else(|| ConfigError::new("times", "path = \"waypoints\" needs times (one per point, > 0)"))?;
                if times.len() != points.len() {
                    return Err(ConfigError::size("times", points.len(), times.len()));
                }
                let mut prev = 0.0;
                for (k, &t) in times.iter().enumerate() {
                    if !(t.is_finite() && t > prev) {
                        return Err(ConfigError::new(format!("times[{k}]"), format!("expected finite times that increase from 0 (the path starts at t = 0), got {t} after {prev}")));
                    }
                    prev = t;
                }
                let t: Vec<f64> = std::iter::once(0.0).chain(times.iter().copied()).collect();
                let p: Vec<Vec<f64>> = std::iter::once(start).chain(points.iter().map(|p| V3::from(*p))).map(|v| v.iter().copied().collect()).collect();
                // From rest at the start to rest at the last point (holding there is then C¹).
                Path::Spline(Spline::cubic_rest_to_rest(&t, &p)?)
            }
        })
    }

    fn path_name(&self) -> &'static str {
        match self.path {
            PathKind::Circle => "circle",
            PathKind::Line => "line",
            PathKind::Waypoints => "waypoints",
        }
    }

    pub fn build(&self, cx: &RefContext<'_>) -> Result<Reference, ConfigError> {
        let (model, n, h) = (cx.model, cx.model.nq(), cx.ik_step());
        let frame = model.frame_index(&self.frame).ok_or_else(|| ConfigError::new("frame", format!("no frame is named '{}' (frames: {})", self.frame, model.frame_names().join(", "))))?;
        for (key, v) in [("posture_gain", self.posture_gain), ("damping", self.damping), ("tolerance", self.tolerance)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(key, format!("expected a finite value > 0, got {v}")));
            }
        }
        if self.damping < 1e-100 {
            return Err(ConfigError::new("damping", format!("expected a value >= 1e-100 (λ² must not underflow), got {}", self.damping)));
        }
        for (key, v) in [("center", self.center), ("start", self.start), ("end", self.end), ("normal", self.normal)] {
            if let Some(v) = v {
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(ConfigError::new(key, format!("expected finite coordinates, got {v:?}")));
                }
            }
        }
        for (k, p) in self.points.iter().flatten().enumerate() {
            if p.iter().any(|x| !x.is_finite()) {
                return Err(ConfigError::new(format!("points[{k}]"), format!("expected finite coordinates, got {p:?}")));
            }
        }
        if let Some(p) = &self.posture {
            if let Some(x) = p.iter().find(|x| !x.is_finite()) {
                return Err(ConfigError::new("posture", format!("expected finite positions, got {x}")));
            }
        }
        let posture = self.posture.clone().unwrap_or_else(|| cx.q0.to_vec());
        if posture.len() != n {
            return Err(ConfigError::size("posture", n, posture.len()));
        }
        let mut data = model.make_data();
        let (rot0, pos0) = model.frame_pose(&mut data, cx.q0, frame);
        let two_link = matches!(model, RigidModel::TwoLink(_));
        let orientation = self.orientation.clone().unwrap_or(Orientation::Mode(if two_link { OrientationMode::Free } else { OrientationMode::Hold }));
        let rot = match &orientation {
            Orientation::Mode(OrientationMode::Hold) => Some(rot0),
            Orientation::Mode(OrientationMode::Free) => None,
            Orientation::Given(qt) => {
                if !(qt.iter().all(|x| x.is_finite()) && qt.iter().any(|x| *x != 0.0)) {
                    return Err(ConfigError::new("orientation", "expected \"hold\", \"free\" or a finite non-zero quaternion [w, x, y, z]"));
                }
                Some(nnadapt_core::plant::chain::spatial::quat(*qt))
            }
        };
        let gain = self.gain.unwrap_or((0.1 / h).min(100.0));
        if !(gain.is_finite() && gain > 0.0 && gain * h <= 1.0) {
            return Err(ConfigError::new("gain", format!("expected a value > 0 and at most 1 / grid step = {:.4} (RK4 on the {h} s grid), got {gain}", 1.0 / h)));
        }
        let path = self.path(pos0, if two_link { [0.0, 1.0, 0.0] } else { [0.0, 0.0, 1.0] })?;
        let mut ik = Ik { model, data, frame, path, rot, posture, gain, posture_gain: self.posture_gain, damping: self.damping, jac: vec![0.0; 6 * n], w: vec![0.0; n] };
        let tol = [self.tolerance, self.tolerance / 0.1];
        let unreachable = |t: f64, e: &Vector6<f64>| -> Option<ConfigError> {
            let (ep, eo) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if !(ep <= tol[0] && eo <= tol[1]) {
                let (what, d, unit, lim) = if !(ep <= tol[0]) { ("position", ep, "m", tol[0]) } else { ("orientation", eo, "rad", tol[1]) };
                Some(ConfigError::new("path", format!("unreachable: at t = {t:.3} s the frame '{}' stays {d:.3e} {unit} from the path's {what} (inverse kinematics' residual; tolerance {lim:e} {unit}): a path within the arm's reach and away from singular poses, a slower one, or a larger tolerance", self.frame)))
            } else {
                None
            }
        };
        // The start: Newton steps with the damped pseudo-inverse from initial.q onto x_r(0).
        let mut q = cx.q0.to_vec();
        let (zero, mut dq) = (vec![0.0; n], vec![0.0; n]);
        for _ in 0..200 {
            let (e, _) = ik.error(0.0, &q);
            if e.norm() < 1e-12 {
                break;
            }
            ik.solve(&e, &zero, &mut dq);
            for i in 0..n {
                q[i] += dq[i];
            }
        }
        let grid = cx.ik_grid();
        let (mut qs, mut qds, mut qdds) = (Vec::with_capacity(grid.len()), Vec::with_capacity(grid.len()), Vec::with_capacity(grid.len()));
        let eps = 1e-5;
        let axpy = |x: &[f64], a: f64, y: &[f64]| -> Vec<f64> { x.iter().zip(y).map(|(x, y)| x + a * y).collect() };
        let (mut qd, mut ka, mut kb, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for (k, &t) in grid.iter().enumerate() {
            let (e, _) = ik.error(t, &q);
            if let Some(err) = unreachable(t, &e) {
                return Err(err);
            }
            ik.rate(t, &q, &mut qd);
            // q̈_r = d/dt f(t, q_r(t)) along the solution.
            ik.rate(t + eps, &axpy(&q, eps, &qd), &mut ka);
            ik.rate(t - eps, &axpy(&q, -eps, &qd), &mut kb);
            qs.push(q.clone());
            qds.push(qd.clone());
            qdds.push(ka.iter().zip(&kb).map(|(a, b)| (a - b) / (2.0 * eps)).collect());
            if k + 1 < grid.len() {
                let h = grid[k + 1] - t;
                ik.rate(t + h / 2.0, &axpy(&q, h / 2.0, &qd), &mut k2);
                ik.rate(t + h / 2.0, &axpy(&q, h / 2.0, &k2), &mut k3);
                ik.rate(t + h, &axpy(&q, h, &k3), &mut k4);
                for i in 0..n {
                    q[i] += h / 6.0 * (qd[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
        Ok(Reference::Spline(Spline::quintic(&grid, &qs, &qds, &qdds)?))
    }

    /// The start pose's default: the posture, where given.
    pub fn start(&self) -> Option<Vec<f64>> {
        self.posture.clone()
    }
}
