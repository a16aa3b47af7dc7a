//! The paper's two-link arm (docs/method.md §1.1): absolute joint angles measured from
//! the upward vertical, point masses m1, m2 at the ends of massless links.

use super::{Plant, Term};
use crate::error::{num, ConfigError};
use crate::fastmath::Elementary;
use crate::real::Real;

/// Parameters of the two-link arm. Defaults are the paper's Sec. 5 values.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct TwoLinkArm {
    /// Length of link 1 \[m\].
    pub l1: f64,
    /// Length of link 2 \[m\].
    pub l2: f64,
    /// Point mass at the end of link 1 \[kg\].
    pub m1: f64,
    /// Point mass at the end of link 2 (the payload) \[kg\].
    pub m2: f64,
    /// Gravitational acceleration \[m/s²\].
    pub gravity: f64,
}

impl Default for TwoLinkArm {
    fn default() -> Self {
        Self { l1: 1.0, l2: 1.0, m1: 1.0, m2: 1.0, gravity: 9.81 }
    }
}

impl TwoLinkArm {
    /// Number of base parameters of the linear parametrisation (the regressor's columns).
    pub const NPARAMS: usize = 5;

    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [("l1", self.l1), ("l2", self.l2), ("m1", self.m1), ("m2", self.m2)] {
            check_param(name, v)?;
        }
        if !self.gravity.is_finite() || self.gravity < 0.0 {
            return Err(ConfigError::new("gravity", format!("expected a finite value >= 0, got {}", num(self.gravity))));
        }
        Ok(())
    }

    /// A copy with parameter `p` set to `value`, checked.
    pub fn with_param(&self, p: TwoLinkParam, value: f64) -> Result<Self, ConfigError> {
        let mut a = *self;
        *match p {
            TwoLinkParam::L1 => &mut a.l1,
            TwoLinkParam::L2 => &mut a.l2,
            TwoLinkParam::M1 => &mut a.m1,
            TwoLinkParam::M2 => &mut a.m2,
            TwoLinkParam::Gravity => &mut a.gravity,
        } = value;
        a.validate()?;
        Ok(a)
    }

    /// (2 × 2, row-major) inertia M(q).
    #[inline]
    pub fn mass_matrix(&self, q: &[f64], m: &mut [f64]) {
        let c = (q[0] - q[1]).cos();
        let m12 = self.m2 * self.l1 * self.l2 * c;
        m[0] = (self.m1 + self.m2) * self.l1 * self.l1;
        m[1] = m12;
        m[2] = m12;
        m[3] = self.m2 * self.l2 * self.l2;
    }

    /// (2) Coriolis/centrifugal plus gravity, c(q, q̇) + g(q), docs/method.md §1.1.
    #[inline]
    pub fn bias(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        let h = self.m2 * self.l1 * self.l2 * (q[0] - q[1]).sin();
        out[0] = h * qd[1] * qd[1] - (self.m1 + self.m2) * self.gravity * self.l1 * q[0].sin();
        out[1] = -h * qd[0] * qd[0] - self.m2 * self.gravity * self.l2 * q[1].sin();
    }

    /// M(q) and c + g together, sharing sin δ and cos δ (the hot path of forward dynamics).
    #[inline(always)]
    pub fn mass_and_bias(&self, q: &[f64], qd: &[f64], m: &mut [f64], bias: &mut [f64]) {
        let (mm, bb) = self.lanes::<f64>().mass_and_bias([q[0], q[1]], [qd[0], qd[1]]);
        m[..4].copy_from_slice(&mm);
        bias[..2].copy_from_slice(&bb);
    }

    /// The parameters as R values (for lanes, the same arm in every lane; see [`ArmLanes`]).
    #[inline(always)]
    pub fn lanes<R: Real>(&self) -> ArmLanes<R> {
        let c = R::splat;
        ArmLanes { l1: c(self.l1), l2: c(self.l2), m1: c(self.m1), m2: c(self.m2), gravity: c(self.gravity) }
    }

    /// (2) Gravity torques g(q) = ∂V/∂q.
    pub fn gravity_torques(&self, q: &[f64], out: &mut [f64]) {
        out[0] = -(self.m1 + self.m2) * self.gravity * self.l1 * q[0].sin();
        out[1] = -self.m2 * self.gravity * self.l2 * q[1].sin();
    }

    /// Potential energy V(q) = (m1+m2) g l1 cos q1 + m2 g l2 cos q2.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        (self.m1 + self.m2) * self.gravity * self.l1 * q[0].cos() + self.m2 * self.gravity * self.l2 * q[1].cos()
    }
}

/// [`TwoLinkArm`]'s parameters as [`Real`] values: one arm per lane (payloads that differ
/// per trajectory), for the forward dynamics of several trajectories at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmLanes<R> {
    pub l1: R,
    pub l2: R,
    pub m1: R,
    pub m2: R,
    pub gravity: R,
}

impl<R: Elementary> ArmLanes<R> {
    /// (M(q) row-major, c + g) of docs/method.md §1.1, sharing sin δ and cos δ (δ = q1 − q2).
    #[inline(always)]
    pub fn mass_and_bias(&self, q: [R; 2], qd: [R; 2]) -> ([R; 4], [R; 2]) {
        // sin q1, sin q2, sin δ and cos δ in one vectorised call per trajectory.
        let (sn, cs) = R::sin_cos3([q[0], q[1], q[0] - q[1]]);
        let (sd, cd) = (sn[2], cs[2]);
        let Self { l1, l2, m1, m2, gravity } = *self;
        let k = m2 * l1 * l2;
        let m = [(m1 + m2) * l1 * l1, k * cd, k * cd, m2 * l2 * l2];
        let bias = [k * sd * qd[1] * qd[1] - (m1 + m2) * gravity * l1 * sn[0], -k * sd * qd[0] * qd[0] - m2 * gravity * l2 * sn[1]];
        (m, bias)
    }
}

fn check_param(name: &str, v: f64) -> Result<(), ConfigError> {
    if !v.is_finite() || v <= 0.0 {
        return Err(ConfigError::new(name, format!("expected a finite value > 0, got {}", num(v))));
    }
    Ok(())
}

/// A parameter of the two-link arm that a timed event may change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum TwoLinkParam {
    L1,
    L2,
    M1,
    /// The payload at the end of link 2 (3c: 1 → 3 kg).
    M2,
    Gravity,
}

/// The complete plant of eq. (1) for the two-link arm: the arm at t = 0 plus
/// the unmodelled terms.
#[derive(Debug, Clone, PartialEq)]
pub struct TwoLinkPlant {
    pub arm: TwoLinkArm,
    pub terms: Vec<Term>,
}

/// What a two-link simulation changes: the current parameters (events) and
/// the buffers of forward dynamics (fixed-size storage).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoLinkData {
    /// The arm's current parameters; written by [`Plant::set_param`].
    pub arm: TwoLinkArm,
    /// (2 × 2) M(q); written by `forward_dynamics`.
    pub m: [f64; 4],
    /// (2) c + g + τ_c + τ_d; written by `forward_dynamics`.
    pub rhs: [f64; 2],
}

impl TwoLinkPlant {
    /// Checks the arm and each term (lengths, finiteness).
    pub fn build(arm: TwoLinkArm, mut terms: Vec<Term>) -> Result<Self, ConfigError> {
        arm.validate()?;
        for (k, t) in terms.iter_mut().enumerate() {
            t.validate(2).map_err(|e| e.within(&format!("terms[{k}]")))?;
        }
        Ok(Self { arm, terms })
    }

    /// The arm without unmodelled terms, unchecked (the caller validated it).
    pub fn nominal(arm: TwoLinkArm) -> Self {
        Self { arm, terms: Vec::new() }
    }
}

impl Plant for TwoLinkPlant {
    type Data = TwoLinkData;
    fn rigid(&self) -> Self {
        Self::nominal(self.arm)
    }
    type Param = TwoLinkParam;

    fn nq(&self) -> usize {
        2
    }

    fn make_data(&self) -> TwoLinkData {
        TwoLinkData { arm: self.arm, m: [0.0; 4], rhs: [0.0; 2] }
    }

    fn set_param(&self, d: &mut TwoLinkData, p: TwoLinkParam, value: f64) -> Result<(), ConfigError> {
        d.arm = d.arm.with_param(p, value)?;
        Ok(())
    }

    fn mass_matrix(&self, d: &mut TwoLinkData, q: &[f64], m: &mut [f64]) {
        d.arm.mass_matrix(q, m);
    }

    fn bias(&self, d: &mut TwoLinkData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        d.arm.bias(q, qd, out);
    }

    fn gravity(&self, d: &mut TwoLinkData, q: &[f64], out: &mut [f64]) {
        d.arm.gravity_torques(q, out);
    }

    #[inline(always)]
    fn forward_dynamics(&self, d: &mut TwoLinkData, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool {
        d.arm.mass_and_bias(q, qd, &mut d.m, &mut d.rhs);
        for term in &self.terms {
            term.add_into(t, q, qd, &mut d.rhs);
        }
        for i in 0..2 {
            qdd[i] = u[i] - d.rhs[i];
        }
        match super::cholesky2_solve(d.m, [qdd[0], qdd[1]]) {
            Some(x) => {
                qdd[..2].copy_from_slice(&x);
                true
            }
            None => false,
        }
    }

    fn energy(&self, d: &mut TwoLinkData, q: &[f64], qd: &[f64]) -> f64 {
        let mut m = [0.0; 4];
        d.arm.mass_matrix(q, &mut m);
        let t = 0.5 * (qd[0] * (m[0] * qd[0] + m[1] * qd[1]) + qd[1] * (m[2] * qd[0] + m[3] * qd[1]));
        t + d.arm.potential_energy(q)
    }
}

impl TwoLinkArm {
    /// The arm's base parameters for a linear parametrisation (Slotine–Li), in this order:
    /// p = [(m1+m2) l1², m2 l1 l2, m2 l2², (m1+m2) g l1, m2 g l2].
    pub fn base_params(&self) -> [f64; 5] {
        let (l1, l2, m1, m2, g) = (self.l1, self.l2, self.m1, self.m2, self.gravity);
        [(m1 + m2) * l1 * l1, m2 * l1 * l2, m2 * l2 * l2, (m1 + m2) * g * l1, m2 * g * l2]
    }

    /// The regressor Y (2 × 5, row-major) with Y(q, q̇, v, a) p = M(q) a + C(q, q̇) v + g(q),
    /// for p = [`Self::base_params`] and the Coriolis matrix
    /// C = m2 l1 l2 sin δ · [[0, q̇2], [−q̇1, 0]] (δ = q1 − q2), for which
    /// C q̇ = c(q, q̇) and Ṁ − 2C is skew-symmetric.
    #[inline]
    pub fn regressor(q: &[f64], qd: &[f64], v: &[f64], a: &[f64], y: &mut [f64; 10]) {
        let (sd, cd) = (q[0] - q[1]).sin_cos();
        let (s1, s2) = (q[0].sin(), q[1].sin());
        *y = [
            a[0], cd * a[1] + sd * qd[1] * v[1], 0.0, -s1, 0.0, //
            0.0, cd * a[0] - sd * qd[0] * v[0], a[1], 0.0, -s2,
        ];
    }
}
