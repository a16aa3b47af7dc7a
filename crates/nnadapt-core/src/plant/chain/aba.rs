//! The articulated-body algorithm (Featherstone 2008, §7.3): q̈ in O(n).

use super::spatial::{mv, tmv, v3_r, Inertia6, SpatialReal, Sv, V3};
use super::{ChainData, ChainModel, ROOT};
use crate::fastmath::Elementary;

impl ChainModel {
    /// q̈ = M⁻¹(τ − c − g) into `qdd`; false if an articulated inertia
    /// S_iᵀ I^A_i S_i is not positive (a broken model) or the result is not finite.
    pub fn aba(&self, d: &mut ChainData, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> bool {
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
        let (parent, axis, prismatic) = (&self.parent[..n], &self.axis[..n], &self.prismatic[..n]);
        let (qd, tau, qdd) = (&qd[..n], &tau[..n], &mut qdd[..n]);
        let (x, inertia) = (&d.x[..n], &d.inertia[..n]);
        let (v, c, ia, pa) = (&mut d.v[..n], &mut d.c[..n], &mut d.ia[..n], &mut d.pa[..n]);
        let (u6, dd, uu, acc) = (&mut d.u6[..n], &mut d.dd[..n], &mut d.uu[..n], &mut d.a[..n]);
        for i in 0..n {
            let vp = match parent[i] {
                ROOT => Sv::zero(),
                p => v[p],
            };
            // S q̇ has one zero half: v = X v_p + S q̇ and c = v ×ₘ S q̇ written out for it.
            let (xv, sq) = (x[i].apply_motion(&vp), v3_r::<R>(&axis[i]) * qd[i]);
            let (vi, ci) = if prismatic[i] {
                let vi = Sv::new(xv.ang, xv.lin + sq);
                (vi, Sv::new(V3::zeros(), vi.ang.cross(&sq)))
            } else {
                let vi = Sv::new(xv.ang + sq, xv.lin);
                (vi, Sv::new(vi.ang.cross(&sq), vi.lin.cross(&sq)))
            };
            v[i] = vi;
            c[i] = ci;
            ia[i] = Inertia6::from_rigid(&inertia[i]);
            pa[i] = vi.cross_force(&inertia[i].mul(&vi));
        }
        let zero = R::splat(0.0);
        let mut ok = zero.le(zero);
        for i in (0..n).rev() {
            // U = I^A S, D = Sᵀ U, u = τ − Sᵀ p^A: columns and halves of S's one non-zero half.
            let (ax, iai) = (&v3_r::<R>(&axis[i]), &ia[i]);
            let (u, di, ui) = if prismatic[i] {
                let u = Sv::new(mv(&iai.b, ax), mv(&iai.c, ax));
                (u, ax.dot(&u.lin), tau[i] - ax.dot(&pa[i].lin))
            } else {
                let u = Sv::new(mv(&iai.a, ax), tmv(&iai.b, ax));
                (u, ax.dot(&u.ang), tau[i] - ax.dot(&pa[i].ang))
            };
            ok = ok & di.gt(zero);
            u6[i] = u;
            dd[i] = di;
            uu[i] = ui;
            if parent[i] != ROOT {
                // I^A_i is not read again: updated in place (p < i).
                let p = parent[i];
                let (head, tail) = ia.split_at_mut(i);
                let iai = &mut tail[0];
                iai.sub_outer(&u, di);
                let pai = pa[i] + iai.mul(&c[i]) + u.scale(ui / di);
                iai.add_to_parent(&x[i], &mut head[p]);
                pa[p] += x[i].force_to_parent(&pai);
            }
        }
        let a0 = Sv::splat(&self.a0);
        for i in 0..n {
            let ap = match parent[i] {
                ROOT => a0,
                p => acc[p],
            };
            let a = x[i].apply_motion(&ap) + c[i];
            qdd[i] = (uu[i] - u6[i].dot(&a)) / dd[i];
            let sa = v3_r::<R>(&axis[i]) * qdd[i];
            acc[i] = if prismatic[i] { Sv::new(a.ang, a.lin + sa) } else { Sv::new(a.ang + sa, a.lin) };
        }
        qdd.iter().fold(ok, |m, x| m & x.is_finite())
    }
}
