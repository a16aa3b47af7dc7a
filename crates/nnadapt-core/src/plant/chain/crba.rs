//! The composite-rigid-body algorithm (Featherstone 2008, §6.2): M(q).

use super::spatial::Inertia6;
use super::{ChainData, ChainModel, ROOT};

impl ChainModel {
    /// The joint-space inertia M(q) (nq × nq, row-major) into `m`.
    pub fn crba(&self, d: &mut ChainData, q: &[f64], m: &mut [f64]) {
        let n = self.nq();
        self.kinematics(d, q);
        for i in 0..n {
            d.ia[i] = Inertia6::from_rigid(&d.inertia[i]);
        }
        for i in (0..n).rev() {
            if self.parent[i] != ROOT {
                let (ic, x) = (d.ia[i], d.x[i]);
                ic.add_to_parent(&x, &mut d.ia[self.parent[i]]);
            }
        }
        m.fill(0.0);
        for i in 0..n {
            // F = I^c_i S_i, carried towards the root: M_ij = S_jᵀ F.
            let mut f = d.ia[i].mul(&self.s(i));
            m[i * n + i] = self.s(i).dot(&f);
            let mut j = i;
            while self.parent[j] != ROOT {
                f = d.x[j].force_to_parent(&f);
                j = self.parent[j];
                let mij = self.s(j).dot(&f);
                m[i * n + j] = mij;
                m[j * n + i] = mij;
            }
        }
    }
}
