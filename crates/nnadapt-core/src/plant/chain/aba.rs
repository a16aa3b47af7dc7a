//! The articulated-body algorithm (Featherstone 2008, §7.3): q̈ in O(n).

use super::spatial::{Inertia6, Sv, V3};
use super::{ChainData, ChainModel, ROOT};

impl ChainModel {
    /// q̈ = M⁻¹(τ − c − g) into `qdd`; false if an articulated inertia
    /// S_iᵀ I^A_i S_i is not positive (a broken model) or the result is not finite.
    pub fn aba(&self, d: &mut ChainData, q: &[f64], qd: &[f64], tau: &[f64], qdd: &mut [f64]) -> bool {
        let n = self.nq();
        self.kinematics(d, q);
        for i in 0..n {
            let vp = match self.parent[i] {
                ROOT => Sv::ZERO,
                p => d.v[p],
            };
            // S q̇ has one zero half: v = X v_p + S q̇ and c = v ×ₘ S q̇ written out for it.
            let (xv, sq) = (d.x[i].apply_motion(&vp), self.axis[i] * qd[i]);
            let (v, c) = if self.prismatic[i] {
                let v = Sv::new(xv.ang, xv.lin + sq);
                (v, Sv::new(V3::zeros(), v.ang.cross(&sq)))
            } else {
                let v = Sv::new(xv.ang + sq, xv.lin);
                (v, Sv::new(v.ang.cross(&sq), v.lin.cross(&sq)))
            };
            d.v[i] = v;
            d.c[i] = c;
            let inertia = &d.inertia[i];
            d.ia[i] = Inertia6::from_rigid(inertia);
            d.pa[i] = v.cross_force(&inertia.mul(&v));
        }
        let mut ok = true;
        for i in (0..n).rev() {
            // U = I^A S, D = Sᵀ U, u = τ − Sᵀ p^A: columns and halves of S's one non-zero half.
            let (axis, ia) = (&self.axis[i], &d.ia[i]);
            let (u, di, ui) = if self.prismatic[i] {
                let u = Sv::new(ia.b * axis, ia.c * axis);
                (u, axis.dot(&u.lin), tau[i] - axis.dot(&d.pa[i].lin))
            } else {
                let u = Sv::new(ia.a * axis, ia.b.tr_mul(axis));
                (u, axis.dot(&u.ang), tau[i] - axis.dot(&d.pa[i].ang))
            };
            ok &= di > 0.0;
            d.u6[i] = u;
            d.dd[i] = di;
            d.uu[i] = ui;
            if self.parent[i] != ROOT {
                let mut ia = d.ia[i];
                ia.sub_outer(&u, di);
                let pa = d.pa[i] + ia.mul(&d.c[i]) + u.scale(ui / di);
                let (x, p) = (d.x[i], self.parent[i]);
                ia.add_to_parent(&x, &mut d.ia[p]);
                let fp = x.force_to_parent(&pa);
                d.pa[p] += fp;
            }
        }
        for i in 0..n {
            let ap = match self.parent[i] {
                ROOT => self.a0,
                p => d.a[p],
            };
            let a = d.x[i].apply_motion(&ap) + d.c[i];
            qdd[i] = (d.uu[i] - d.u6[i].dot(&a)) / d.dd[i];
            let sa = self.axis[i] * qdd[i];
            d.a[i] = if self.prismatic[i] { Sv::new(a.ang, a.lin + sa) } else { Sv::new(a.ang + sa, a.lin) };
        }
        ok && qdd.iter().all(|x| x.is_finite())
    }
}
