//! The articulated-body algorithm (Featherstone 2008, §7.3): q̈ in O(n).

use super::spatial::{Inertia6, Sv};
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
            let s = self.s(i);
            let v = d.x[i].apply_motion(&vp) + s.scale(qd[i]);
            d.v[i] = v;
            d.c[i] = v.cross_motion(&s.scale(qd[i]));
            let inertia = &d.inertia[i];
            d.ia[i] = Inertia6::from_rigid(inertia);
            d.pa[i] = v.cross_force(&inertia.mul(&v));
        }
        let mut ok = true;
        for i in (0..n).rev() {
            let s = self.s(i);
            let u = d.ia[i].mul(&s);
            let di = s.dot(&u);
            ok &= di > 0.0;
            let ui = tau[i] - s.dot(&d.pa[i]);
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
            d.a[i] = a + self.s(i).scale(qdd[i]);
        }
        ok && qdd.iter().all(|x| x.is_finite())
    }
}
