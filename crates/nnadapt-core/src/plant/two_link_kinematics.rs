//! Frames of the two-link arm (docs/method.md §9.1): the arm moves in the
//! world x–z plane (z up); joint angles are absolute from the upward
//! vertical, so link k points along (sin q_k, 0, cos q_k) and its frame is
//! the base rotated by q_k about y. Frames: `base`, `link1` (the elbow, end
//! of link 1, rotated by q1) and `link2` (the end point of link 2, rotated by q2).

use super::chain::spatial::{axis_angle, M3, V3};
use super::{FrameAxes, TwoLinkArm};

impl TwoLinkArm {
    pub const FRAMES: [&'static str; 3] = ["base", "link1", "link2"];

    /// Per joint k ≤ f: the link's length and direction (sin q_k, 0, cos q_k).
    fn links_to<'a>(&self, q: &'a [f64], f: usize) -> impl Iterator<Item = (usize, f64, f64, f64)> + 'a {
        let l = [self.l1, self.l2];
        (0..f.min(2)).map(move |k| {
            let (s, c) = q[k].sin_cos();
            (k, l[k], s, c)
        })
    }

    /// World pose (rotation, origin) of frame `f` at q.
    pub fn frame_pose(&self, q: &[f64], f: usize) -> (M3, V3) {
        let p = self.links_to(q, f).fold(V3::zeros(), |p, (_, l, s, c)| p + V3::new(l * s, 0.0, l * c));
        let rot = if f == 0 { M3::identity() } else { axis_angle(&V3::y(), q[f - 1]) };
        (rot, p)
    }

    /// The 6 × 2 Jacobian of frame `f` (row-major, linear rows first); returns the frame's pose.
    pub fn frame_jacobian(&self, q: &[f64], f: usize, axes: FrameAxes, j: &mut [f64]) -> (M3, V3) {
        j.fill(0.0);
        let (rot, pos) = self.frame_pose(q, f);
        for (k, l, s, c) in self.links_to(q, f) {
            let lin = V3::new(l * c, 0.0, -l * s);
            // Absolute angles: the frame turns with the last joint's angle alone.
            let ang = if k + 1 == f { V3::y() } else { V3::zeros() };
            let (lin, ang) = match axes {
                FrameAxes::WorldAligned => (lin, ang),
                FrameAxes::Local => (rot.tr_mul(&lin), rot.tr_mul(&ang)),
            };
            for r in 0..3 {
                j[r * 2 + k] = lin[r];
                j[(r + 3) * 2 + k] = ang[r];
            }
        }
        (rot, pos)
    }

    /// J̇q̇ of frame `f`: Σ_k −l_k q̇_k² (sin q_k, 0, cos q_k), no angular part.
    pub fn frame_acceleration_bias(&self, q: &[f64], qd: &[f64], f: usize, axes: FrameAxes) -> [f64; 6] {
        let lin = self.links_to(q, f).fold(V3::zeros(), |a, (k, l, s, c)| a - V3::new(s, 0.0, c) * (l * qd[k] * qd[k]));
        let lin = match axes {
            FrameAxes::WorldAligned => lin,
            FrameAxes::Local => self.frame_pose(q, f).0.tr_mul(&lin),
        };
        [lin.x, lin.y, lin.z, 0.0, 0.0, 0.0]
    }
}
