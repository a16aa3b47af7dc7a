//! The paper's two-link arm (SPEC §1.1): absolute joint angles measured from
//! the upward vertical, point masses m1, m2 at the ends of massless links.

use crate::error::ConfigError;

/// Parameters of the two-link arm. Defaults are the paper's Sec. 5 values.
#[derive(Debug, Clone, PartialEq)]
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
    /// The parameters a timed event may change.
    pub const PARAMS: [&'static str; 5] = ["l1", "l2", "m1", "m2", "gravity"];

    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [("l1", self.l1), ("l2", self.l2), ("m1", self.m1), ("m2", self.m2)] {
            check_param(name, v)?;
        }
        if !self.gravity.is_finite() || self.gravity < 0.0 {
            return Err(ConfigError::new("gravity", format!("expected a finite value >= 0, got {}", self.gravity)));
        }
        Ok(())
    }

    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ConfigError> {
        let slot = match name {
            "l1" => &mut self.l1,
            "l2" => &mut self.l2,
            "m1" => &mut self.m1,
            "m2" => &mut self.m2,
            "gravity" => &mut self.gravity,
            _ => {
                return Err(ConfigError::new(
                    "param",
                    format!("unknown two_link parameter {name:?}, expected one of {:?}", Self::PARAMS),
                ))
            }
        };
        *slot = value;
        self.validate()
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

    /// (2) Coriolis/centrifugal plus gravity, c(q, q̇) + g(q), SPEC §1.1.
    #[inline]
    pub fn bias(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        let h = self.m2 * self.l1 * self.l2 * (q[0] - q[1]).sin();
        out[0] = h * qd[1] * qd[1] - (self.m1 + self.m2) * self.gravity * self.l1 * q[0].sin();
        out[1] = -h * qd[0] * qd[0] - self.m2 * self.gravity * self.l2 * q[1].sin();
    }

    /// M(q) and c + g together, sharing sin δ and cos δ (the hot path of forward dynamics).
    #[inline(always)]
    pub fn mass_and_bias(&self, q: &[f64], qd: &[f64], m: &mut [f64], bias: &mut [f64]) {
        // sin q1, sin q2, sin δ and cos δ (δ = q1 − q2) in one vectorised call.
        let (sn, cs) = crate::fastmath::sin_cos4([q[0], q[1], q[0] - q[1], 0.0]);
        let (sd, cd) = (sn[2], cs[2]);
        let k = self.m2 * self.l1 * self.l2;
        m[0] = (self.m1 + self.m2) * self.l1 * self.l1;
        m[1] = k * cd;
        m[2] = k * cd;
        m[3] = self.m2 * self.l2 * self.l2;
        bias[0] = k * sd * qd[1] * qd[1] - (self.m1 + self.m2) * self.gravity * self.l1 * sn[0];
        bias[1] = -k * sd * qd[0] * qd[0] - self.m2 * self.gravity * self.l2 * sn[1];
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

fn check_param(name: &str, v: f64) -> Result<(), ConfigError> {
    if !v.is_finite() || v <= 0.0 {
        return Err(ConfigError::new(name, format!("expected a finite value > 0, got {v}")));
    }
    Ok(())
}
