//! Task-space metrics (docs/method.md §9.4): the pose of one frame of the arm
//! against the pose of the same frame at q_r, at every control sample. For a
//! cartesian reference that is the path itself (to the inverse kinematics'
//! tolerance); for any other reference, where q_r puts the frame.

use nnadapt_core::plant::chain::spatial::log_rotation;
use nnadapt_core::plant::{RigidData, RigidModel};
use serde::Serialize;

/// The frame whose pose the metrics follow.
#[derive(Debug, Clone)]
pub struct TaskFrame {
    pub model: RigidModel,
    pub frame: usize,
    pub name: String,
}

/// End-effector metrics: position errors in metres, orientation errors in radians
/// (the angle of R_ref Rᵀ).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskMetrics {
    pub ee_frame: String,
    pub ee_rms_position_error: f64,
    pub ee_max_position_error: f64,
    pub ee_rms_orientation_error: f64,
    pub ee_rms_position_error_last5: f64,
    pub ee_max_position_error_last5: f64,
    pub ee_rms_orientation_error_last5: f64,
}

/// Running sums behind [`TaskMetrics`], and the poses of the current sample.
pub(crate) struct TaskRecorder<'a> {
    task: &'a TaskFrame,
    data: RigidData,
    window_start: f64,
    n: [usize; 2],
    sum_p: [f64; 2],
    max_p: [f64; 2],
    sum_o: [f64; 2],
    /// The frame's position and its reference's, at the last sample (trace columns).
    pub(crate) pos: [f64; 6],
}

impl<'a> TaskRecorder<'a> {
    pub(crate) fn new(task: &'a TaskFrame, window_start: f64) -> Self {
        Self { data: task.model.make_data(), task, window_start, n: [0; 2], sum_p: [0.0; 2], max_p: [0.0; 2], sum_o: [0.0; 2], pos: [0.0; 6] }
    }

    /// The trace's columns for the frame: its position, then its reference's.
    pub(crate) fn columns() -> [&'static str; 6] {
        ["ee_x", "ee_y", "ee_z", "ee_ref_x", "ee_ref_y", "ee_ref_z"]
    }

    pub(crate) fn add(&mut self, t: f64, q: &[f64], q_ref: &[f64]) {
        let (m, f) = (&self.task.model, self.task.frame);
        let (r, p) = m.frame_pose(&mut self.data, q, f);
        let (rr, pr) = m.frame_pose(&mut self.data, q_ref, f);
        let (ep, eo) = ((pr - p).norm(), log_rotation(&(rr * r.transpose())).norm());
        for (k, on) in [true, t >= self.window_start].into_iter().enumerate() {
            if on {
                self.n[k] += 1;
                self.sum_p[k] += ep * ep;
                self.sum_o[k] += eo * eo;
                self.max_p[k] = self.max_p[k].max(ep);
            }
        }
        self.pos = [p.x, p.y, p.z, pr.x, pr.y, pr.z];
    }

    pub(crate) fn finish(&self) -> TaskMetrics {
        let rms = |s: f64, k: usize| (s / self.n[k].max(1) as f64).sqrt();
        TaskMetrics {
            ee_frame: self.task.name.clone(),
            ee_rms_position_error: rms(self.sum_p[0], 0),
            ee_max_position_error: self.max_p[0],
            ee_rms_orientation_error: rms(self.sum_o[0], 0),
            ee_rms_position_error_last5: rms(self.sum_p[1], 1),
            ee_max_position_error_last5: self.max_p[1],
            ee_rms_orientation_error_last5: rms(self.sum_o[1], 1),
        }
    }
}
