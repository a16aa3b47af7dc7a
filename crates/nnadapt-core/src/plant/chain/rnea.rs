//! Recursive Newton–Euler inverse dynamics (Featherstone 2008, §5.3), in the
//! two-velocity form of Niemeyer and Slotine: τ = M(q) α + C(q, q̇) w + g(q),
//! with C from the body-level factorisation of Echeandia and Wensing (2021),
//! B(v) w = ½ [v ×f (I w) + w ×f (I v) − I (v ×ₘ w)], for which Ṁ − 2C is
//! skew-symmetric. With w = q̇ and α = q̈ this is the usual RNEA.

use super::spatial::Sv;
use super::{ChainData, ChainModel, ROOT};

impl ChainModel {
    /// Inverse dynamics M q̈ + c(q, q̇) + g(q) into `out` (nq); `qdd = None` is q̈ = 0,
    /// `gravity = false` leaves g out. Compiled for AVX2/FMA too, chosen at run time, as the ABA:
    /// the same operations (none fused), so the same bits.
    pub fn rnea(&self, d: &mut ChainData, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, gravity: bool, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features `rnea_avx2` is compiled for.
                return unsafe { rnea_avx2(self, d, q, qd, qdd, gravity, out) };
            }
        }
        self.rnea_in(d, q, qd, qdd, gravity, out)
    }

    #[inline(always)]
    fn rnea_in(&self, d: &mut ChainData, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, gravity: bool, out: &mut [f64]) {
        self.kinematics(d, q);
        let a0 = if gravity { self.a0 } else { Sv::ZERO };
        for i in 0..self.nq() {
            let x = d.x[i];
            let (vp, ap) = match self.parent[i] {
                ROOT => (Sv::ZERO, a0),
                p => (d.v[p], d.a[p]),
            };
            let s = self.s(i);
            let v = x.apply_motion(&vp) + s.scale(qd[i]);
            let acc = qdd.map_or(0.0, |a| a[i]);
            let a = x.apply_motion(&ap) + s.scale(acc) + v.cross_motion(&s.scale(qd[i]));
            let inertia = &d.inertia[i];
            d.v[i] = v;
            d.a[i] = a;
            d.f[i] = inertia.mul(&a) + v.cross_force(&inertia.mul(&v));
        }
        self.backward(d, out);
    }

    /// Gravity torques g(q) (compiled for AVX2/FMA too, as [`Self::rnea`]).
    pub fn gravity(&self, d: &mut ChainData, q: &[f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features `gravity_avx2` is compiled for.
                return unsafe { gravity_avx2(self, d, q, out) };
            }
        }
        self.gravity_in(d, q, out)
    }

    #[inline(always)]
    fn gravity_in(&self, d: &mut ChainData, q: &[f64], out: &mut [f64]) {
        self.kinematics(d, q);
        for i in 0..self.nq() {
            let ap = match self.parent[i] {
                ROOT => self.a0,
                p => d.a[p],
            };
            d.a[i] = d.x[i].apply_motion(&ap);
            d.f[i] = d.inertia[i].mul(&d.a[i]);
        }
        self.backward(d, out);
    }

    /// M(q) α + C(q, q̇) w + g(q) (g only if `gravity`): the two-velocity RNEA.
    #[allow(clippy::too_many_arguments)]
    pub fn rnea_split(&self, d: &mut ChainData, q: &[f64], qd: &[f64], w: &[f64], alpha: &[f64], gravity: bool, out: &mut [f64]) {
        self.two_velocity_pass(d, q, qd, w, alpha, gravity, |d, i, v, wv, al| {
            let inertia = &d.inertia[i];
            let (iw, iv) = (inertia.mul(&wv), inertia.mul(&v));
            d.f[i] = inertia.mul(&al) + (v.cross_force(&iw) + wv.cross_force(&iv) - inertia.mul(&v.cross_motion(&wv))).scale(0.5);
        });
        self.backward(d, out);
    }

    /// The forward pass shared by [`Self::rnea_split`] and the regressor: for each body,
    /// its velocity v (from q̇), the reference velocity w and acceleration α, handed to `body`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn two_velocity_pass(
        &self, d: &mut ChainData, q: &[f64], qd: &[f64], w: &[f64], alpha: &[f64], gravity: bool,
        mut body: impl FnMut(&mut ChainData, usize, Sv, Sv, Sv),
    ) {
        self.kinematics(d, q);
        let a0 = if gravity { self.a0 } else { Sv::ZERO };
        for i in 0..self.nq() {
            let x = d.x[i];
            // d.c holds w per body in this pass.
            let (vp, wp, ap) = match self.parent[i] {
                ROOT => (Sv::ZERO, Sv::ZERO, a0),
                p => (d.v[p], d.c[p], d.a[p]),
            };
            let s = self.s(i);
            let v = x.apply_motion(&vp) + s.scale(qd[i]);
            let wv = x.apply_motion(&wp) + s.scale(w[i]);
            // d/dt (J w) with the axes moving at the body's actual velocity.
            let al = x.apply_motion(&ap) + s.scale(alpha[i]) + v.cross_motion(&s.scale(w[i]));
            d.v[i] = v;
            d.c[i] = wv;
            d.a[i] = al;
            body(d, i, v, wv, al);
        }
    }

    /// τ_i = S_iᵀ f_i, each body's force passed on to its parent.
    #[inline(always)]
    fn backward(&self, d: &mut ChainData, out: &mut [f64]) {
        for i in (0..self.nq()).rev() {
            let f = d.f[i];
            out[i] = self.s(i).dot(&f);
            if self.parent[i] != ROOT {
                let fp = d.x[i].force_to_parent(&f);
                d.f[self.parent[i]] += fp;
            }
        }
    }
}

/// [`ChainModel::rnea`] compiled for AVX2/FMA (a function of its own, as `aba_avx2`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rnea_avx2(m: &ChainModel, d: &mut ChainData, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, gravity: bool, out: &mut [f64]) {
    m.rnea_in(d, q, qd, qdd, gravity, out)
}

/// [`ChainModel::gravity`] compiled for AVX2/FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gravity_avx2(m: &ChainModel, d: &mut ChainData, q: &[f64], out: &mut [f64]) {
    m.gravity_in(d, q, out)
}
