//! The articulated-body algorithm (Featherstone 2008, §7.3): q̈ in O(n), in
//! world coordinates (the convention Pinocchio 3 uses by default).
//!
//! Every spatial quantity is in the root frame's axes, at the first joint's
//! origin (a point fixed to the base; the positions p below are from it):
//! body i's inertia once per call (its world pose from the parent's), its motion
//! subspace S_i = (a_i, p_i × a_i) for a revolute joint with world axis a_i
//! through p_i, (0, a_i) for a prismatic one. Velocities and accelerations then
//! add along the chain without a transform (v_i = v_p + S_i q̇_i), and an
//! articulated inertia is added to its parent's as it is: the 6 × 6 congruence
//! Xᵀ I X per body of the body-frame form is gone, for one rigid inertia moved
//! to the world per body (docs/performance.md, "ABA in world coordinates").

use super::spatial::{mmt, mv, Inertia6, SpatialReal, Sv, V3};
use super::{ChainData, ChainModel, ROOT};
use crate::fastmath::Elementary;

impl ChainModel {
    /// q̈ = M⁻¹(τ − c − g) into `qdd`; false if an articulated inertia
    /// S_iᵀ I^A_i S_i is not positive (a broken model) or the result is not finite.
    /// Compiled for AVX2/FMA too, chosen at run time: the same operations (none fused), so the same bits.
    pub fn aba(&self, d: &mut ChainData, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features `aba_avx2` is compiled for.
                return unsafe { aba_avx2(self, d, q, qd, tau, qdd) };
            }
        }
        self.aba_r(d, q, qd, tau, qdd)
    }

    /// [`Self::aba`] for R values: several trajectories in lanes, each with its own inertias
    /// in `d`, lane k with the bits of the f64 call on trajectory k; the mask of the lanes
    /// whose articulated inertias are positive and whose q̈ is finite.
    #[inline(always)]
    pub fn aba_r<R: SpatialReal + Elementary>(&self, d: &mut ChainData<R>, q: &[R], qd: &[R], tau: &[R], qdd: &mut [R]) -> R::Mask {
        let n = self.nq();
        self.kinematics(d, q);
        // Every per-body slice cut to n once, so indexing by i < n needs no bounds check.
        let (parent, axis, unit, prismatic) = (&self.parent[..n], &self.axis[..n], &self.unit_axis[..n], &self.prismatic[..n]);
        let (qd, tau, qdd) = (&qd[..n], &tau[..n], &mut qdd[..n]);
        let (x, inertia, pose) = (&d.x[..n], &d.inertia[..n], &mut d.world[..n]);
        let (s, v, c, ia, pa) = (&mut d.s[..n], &mut d.v[..n], &mut d.c[..n], &mut d.ia[..n], &mut d.pa[..n]);
        let (u6, d_inv, uu, acc) = (&mut d.u6[..n], &mut d.d_inv[..n], &mut d.uu[..n], &mut d.a[..n]);
        // Positions from the first joint's origin at q = 0, a point fixed to the base: from the root's
        // origin, the rounding would grow with the arm's distance from it (as m |p|² to the inertias).
        let o = self.tree.first().map_or(V3::zeros(), |t| t.r.map(R::splat));
        for i in 0..n {
            // World pose: R_i = R_p Eᵀ, p_i = p_p + R_p r (x holds the parent → body transform).
            let (rot, pos) = match parent[i] {
                ROOT => (x[i].e.transpose(), x[i].r - o),
                p => {
                    let (rp, pp) = pose[p];
                    (mmt(&rp, &x[i].e), pp + mv(&rp, &x[i].r))
                }
            };
            pose[i] = (rot, pos);
            // The joint's world axis R_i a (a column of R_i for a = e_k: `spatial::unit_axis`).
            let a = match unit[i] {
                Some(0) => rot.column(0).into_owned(),
                Some(1) => rot.column(1).into_owned(),
                Some(2) => rot.column(2).into_owned(),
                _ => mv(&rot, &axis[i].map(R::splat)),
            };
            let si = if prismatic[i] { Sv::new(V3::zeros(), a) } else { Sv::new(a, pos.cross(&a)) };
            let sq = si.scale(qd[i]);
            let vi = match parent[i] {
                ROOT => sq,
                p => v[p] + sq,
            };
            let body = inertia[i].in_world(&rot, &pos);
            s[i] = si;
            v[i] = vi;
            c[i] = vi.cross_motion(&sq);
            ia[i] = Inertia6::from_rigid(&body);
            pa[i] = vi.cross_force(&body.mul(&vi));
            // U_i = I^A_i S_i and D_i = S_iᵀ U_i start as the body's own I_i S_i and S_iᵀ I_i S_i;
            // each child adds its part in the backward pass (D_i is held in `d_inv` until then).
            let u = body.mul(&si);
            u6[i] = u;
            d_inv[i] = si.dot(&u);
        }
        let zero = R::splat(0.0);
        let mut ok = zero.le(zero);
        for i in (0..n).rev() {
            // U = I^A S (complete: every child added its part), D = Sᵀ U, u = τ − Sᵀ p^A.
            // I^A_i as a local value: it is not read again after this body, and a local cannot alias
            // the parent's, so its update and its addition to the parent's vectorise.
            let (si, u, di, mut iai) = (&s[i], u6[i], d_inv[i], ia[i]);
            let ui = tau[i] - si.dot(&pa[i]);
            ok = ok & di.gt(zero);
            // 1/D once: three divisions per body were on the chain's critical path.
            let inv = R::splat(1.0) / di;
            d_inv[i] = inv;
            uu[i] = ui;
            if parent[i] != ROOT {
                // I^a_i = I^A_i − U Uᵀ / D, added to the parent's as it is (world coordinates).
                let p = parent[i];
                // The parent's U gets I^a_i S_p as I^A_i S_p − U (Uᵀ S_p)/D: the product by I^A_i
                // needs no D, so only two products and a difference follow the division (formed
                // from I^a_i, the whole 6 × 6 update and a product would wait for it).
                // So is the parent's D: S_pᵀ I^a_i S_p = S_pᵀ I^A_i S_p − (Uᵀ S_p)² / D.
                let sp = &s[p];
                let ias = if prismatic[p] { iai.mul_linear(&sp.lin) } else { iai.mul(sp) };
                let (w, sps) = (u.dot(sp), sp.dot(&ias));
                let k = w * inv;
                u6[p] += ias - u.scale(k);
                d_inv[p] += sps - w * k;
                iai.sub_outer(&u, inv);
                let pai = pa[i] + iai.mul(&c[i]) + u.scale(ui * inv);
                ia[p].add(&iai);
                pa[p] += pai;
            }
        }
        // a_i = a_p + S_p q̈_p + c_i (the root's a₀ + c_i), kept in `acc`. Uᵀ a_i is taken as
        // Uᵀ b + (Uᵀ S_p) q̈_p with b = a_p + c_i: neither product waits for q̈_p, so only a product
        // and a difference follow it from one joint to the next.
        let a0 = Sv::splat(&self.a0);
        for i in 0..n {
            let qi = match parent[i] {
                ROOT => {
                    let a = a0 + c[i];
                    acc[i] = a;
                    uu[i] - u6[i].dot(&a)
                }
                p => {
                    let (b, sp) = (acc[p] + c[i], &s[p]);
                    let q = uu[i] - u6[i].dot(&b) - u6[i].dot(sp) * qdd[p];
                    acc[i] = b + sp.scale(qdd[p]);
                    q
                }
            };
            qdd[i] = qi * d_inv[i];
        }
        qdd.iter().fold(ok, |m, x| m & x.is_finite())
    }
}

/// [`ChainModel::aba`] compiled for AVX2/FMA: a function of its own, so that the loop calls it and does
/// not inline the whole algorithm into each of its instances (in a debug build, the loop's frame then
/// overflowed a test thread's 2-MiB stack).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn aba_avx2(m: &ChainModel, d: &mut ChainData, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> bool {
    m.aba_r(d, q, qd, tau, qdd)
}
