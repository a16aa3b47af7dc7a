//! Frame kinematics of a chain (docs/method.md §9.1): forward kinematics of
//! every link of the description (the bodies and the links fixed to them),
//! frame Jacobians and the classical acceleration bias J̇q̇.
//!
//! Everything is computed in world (root-frame) coordinates from the body
//! poses: a revolute joint i with world axis a_i at p_i moves a frame at p
//! by ω = a_i q̇_i, ṗ = a_i × (p − p_i) q̇_i; a prismatic one by ṗ = a_i q̇_i.
//! The 6 × nq Jacobian has the linear rows first, then the angular ones
//! (Pinocchio's convention), at the frame's origin, in world-aligned axes
//! (Pinocchio's `LOCAL_WORLD_ALIGNED`) or the frame's own (`LOCAL`).

use super::spatial::{M3, V3};
use super::{ChainData, ChainModel, ROOT};

/// The axes a Jacobian or an acceleration is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameAxes {
    /// World axes, at the frame's origin (Pinocchio's `LOCAL_WORLD_ALIGNED`).
    WorldAligned,
    /// The frame's own axes, at its origin (Pinocchio's `LOCAL`).
    Local,
}

impl ChainModel {
    /// The frames: every link of the description, in its order.
    pub fn frame_names(&self) -> impl Iterator<Item = &str> {
        self.sites.iter().map(|s| s.link.as_str())
    }

    /// The index of the frame named `name` (a link of the description).
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.sites.iter().position(|s| s.link == name)
    }

    /// World poses (rotation, origin) of every body at q into the data.
    pub fn forward_kinematics(&self, d: &mut ChainData, q: &[f64]) {
        self.kinematics(d, q);
        for i in 0..self.nq() {
            let (rot, pos) = (d.x[i].rot(), d.x[i].r);
            d.pose[i] = match self.parent[i] {
                ROOT => (rot, pos),
                p => {
                    let (rp, pp) = d.pose[p];
                    (rp * rot, pp + rp * pos)
                }
            };
        }
    }

    /// The world pose of frame `f` from the last [`Self::forward_kinematics`].
    pub fn frame_pose(&self, d: &ChainData, f: usize) -> (M3, V3) {
        let s = &self.sites[f];
        match s.body {
            None => (s.x.rot(), s.x.r),
            Some(b) => {
                let (rb, pb) = d.pose[b];
                (rb * s.x.rot(), pb + rb * s.x.r)
            }
        }
    }

    /// The 6 × nq Jacobian of frame `f` at q (row-major into `j`; linear rows first); returns the
    /// frame's world pose, computed on the way.
    pub fn frame_jacobian(&self, d: &mut ChainData, q: &[f64], f: usize, axes: FrameAxes, j: &mut [f64]) -> (M3, V3) {
        let n = self.nq();
        self.forward_kinematics(d, q);
        let (rf, pf) = self.frame_pose(d, f);
        j.fill(0.0);
        let mut b = self.sites[f].body.unwrap_or(ROOT);
        while b != ROOT {
            let (rb, pb) = d.pose[b];
            let a = rb * self.axis[b];
            let (lin, ang) = if self.prismatic[b] { (a, V3::zeros()) } else { (a.cross(&(pf - pb)), a) };
            let (lin, ang) = match axes {
                FrameAxes::WorldAligned => (lin, ang),
                FrameAxes::Local => (rf.tr_mul(&lin), rf.tr_mul(&ang)),
            };
            for r in 0..3 {
                j[r * n + b] = lin[r];
                j[(r + 3) * n + b] = ang[r];
            }
            b = self.parent[b];
        }
        (rf, pf)
    }

    /// J̇(q, q̇) q̇ of frame `f`: its classical acceleration (p̈, ω̇) at q̈ = 0.
    pub fn frame_acceleration_bias(&self, d: &mut ChainData, q: &[f64], qd: &[f64], f: usize, axes: FrameAxes) -> [f64; 6] {
        self.forward_kinematics(d, q);
        // World angular velocity, origin velocity, and their derivatives at q̈ = 0, per body.
        let z = V3::zeros();
        for i in 0..self.nq() {
            let (ri, pi) = d.pose[i];
            let (wp, vp, dwp, dvp, pp) = match self.parent[i] {
                ROOT => (z, z, z, z, z),
                p => (d.vel[p].0, d.vel[p].1, d.acc[p].0, d.acc[p].1, d.pose[p].1),
            };
            let a = ri * self.axis[i];
            let r = pi - pp;
            let mut v = vp + wp.cross(&r);
            let mut dv = dvp + dwp.cross(&r) + wp.cross(&wp.cross(&r));
            let (w, dw) = if self.prismatic[i] {
                v += a * qd[i];
                dv += wp.cross(&a) * (2.0 * qd[i]);
                (wp, dwp)
            } else {
                (wp + a * qd[i], dwp + wp.cross(&a) * qd[i])
            };
            d.vel[i] = (w, v);
            d.acc[i] = (dw, dv);
        }
        let (rf, pf) = self.frame_pose(d, f);
        let (lin, ang) = match self.sites[f].body {
            None => (z, z),
            Some(b) => {
                let ((w, _), (dw, dv), pb) = (d.vel[b], d.acc[b], d.pose[b].1);
                let r = pf - pb;
                (dv + dw.cross(&r) + w.cross(&w.cross(&r)), dw)
            }
        };
        let (lin, ang) = match axes {
            FrameAxes::WorldAligned => (lin, ang),
            FrameAxes::Local => (rf.tr_mul(&lin), rf.tr_mul(&ang)),
        };
        [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]
    }
}
