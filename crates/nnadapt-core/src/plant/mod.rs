//! Plants: rigid arms M(q) q̈ + c(q, q̇) + g(q) + τ_c + τ_d = u (eq. 1).
//!
//! A [`PlantModel`] holds everything fixed between events (the arm and its
//! unmodelled terms); a [`PlantData`] holds the buffers that forward dynamics
//! writes. Both are generic over the number of joints `nq`.

pub mod terms;
pub mod two_link;

use crate::error::ConfigError;
pub use terms::Term;
pub use two_link::TwoLinkArm;

/// The rigid-body part of the plant. One variant per arm family.
#[derive(Debug, Clone, PartialEq)]
pub enum Arm {
    /// The paper's two-link arm, SPEC §1.1.
    TwoLink(TwoLinkArm),
}

impl Default for Arm {
    fn default() -> Self {
        Arm::TwoLink(TwoLinkArm::default())
    }
}

impl Arm {
    pub fn nq(&self) -> usize {
        match self {
            Arm::TwoLink(_) => 2,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            Arm::TwoLink(a) => a.validate(),
        }
    }

    /// Sets a named parameter (a timed event). Unknown names are errors.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ConfigError> {
        match self {
            Arm::TwoLink(a) => a.set_param(name, value),
        }
    }

    /// (nq × nq, row-major) inertia M(q).
    #[inline]
    pub fn mass_matrix(&self, q: &[f64], m: &mut [f64]) {
        match self {
            Arm::TwoLink(a) => a.mass_matrix(q, m),
        }
    }

    /// (nq) c(q, q̇) + g(q).
    #[inline]
    pub fn bias(&self, q: &[f64], qd: &[f64], out: &mut [f64]) {
        match self {
            Arm::TwoLink(a) => a.bias(q, qd, out),
        }
    }

    /// M(q) and c(q, q̇) + g(q) in one call.
    #[inline(always)]
    pub fn mass_and_bias(&self, q: &[f64], qd: &[f64], m: &mut [f64], bias: &mut [f64]) {
        match self {
            Arm::TwoLink(a) => a.mass_and_bias(q, qd, m, bias),
        }
    }

    /// (nq) gravity torques g(q).
    pub fn gravity_torques(&self, q: &[f64], out: &mut [f64]) {
        match self {
            Arm::TwoLink(a) => a.gravity_torques(q, out),
        }
    }

    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        match self {
            Arm::TwoLink(a) => a.potential_energy(q),
        }
    }
}

/// Arm plus unmodelled terms: the complete plant of eq. (1).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantModel {
    pub arm: Arm,
    pub terms: Vec<Term>,
}

/// Buffers written by [`forward_dynamics`]; made once per run.
#[derive(Debug, Clone)]
pub struct PlantData {
    /// (nq × nq) inertia M(q), then its Cholesky factor; written by `forward_dynamics`.
    pub m: Vec<f64>,
    /// (nq) right-hand side u − c − g − τ_c − τ_d; written by `forward_dynamics`.
    pub rhs: Vec<f64>,
}

impl PlantModel {
    pub fn build(arm: Arm, mut terms: Vec<Term>) -> Result<Self, ConfigError> {
        arm.validate()?;
        let nq = arm.nq();
        for (k, t) in terms.iter_mut().enumerate() {
            t.validate(nq).map_err(|e| e.within(&format!("terms[{k}]")))?;
        }
        Ok(Self { arm, terms })
    }

    pub fn nq(&self) -> usize {
        self.arm.nq()
    }

    pub fn make_data(&self) -> PlantData {
        let nq = self.nq();
        PlantData { m: vec![0.0; nq * nq], rhs: vec![0.0; nq] }
    }

    /// Kinetic plus potential energy ½q̇ᵀM q̇ + V(q) (ignores the unmodelled terms).
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let nq = self.nq();
        let mut m = vec![0.0; nq * nq];
        self.arm.mass_matrix(q, &mut m);
        let mut t = 0.0;
        for i in 0..nq {
            for j in 0..nq {
                t += 0.5 * qd[i] * m[i * nq + j] * qd[j];
            }
        }
        t + self.arm.potential_energy(q)
    }
}

/// Writes q̈ = M⁻¹(u − c − g − τ_c − τ_d) into `qdd` (nq). Allocates nothing.
/// Returns false if M(q) is not positive definite (a broken model).
#[inline(always)]
pub fn forward_dynamics(
    model: &PlantModel,
    data: &mut PlantData,
    t: f64,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
    qdd: &mut [f64],
) -> bool {
    let nq = q.len();
    model.arm.mass_and_bias(q, qd, &mut data.m, &mut data.rhs);
    for term in &model.terms {
        term.add_into(t, q, qd, &mut data.rhs);
    }
    for i in 0..nq {
        qdd[i] = u[i] - data.rhs[i];
    }
    cholesky_solve_in_place(&mut data.m, nq, qdd)
}

/// Solves A x = b for symmetric positive definite A (n × n, row-major),
/// overwriting b with x (and, for n > 2, A with its Cholesky factor).
/// False if A is not positive definite.
#[inline(always)]
pub fn cholesky_solve_in_place(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    if n == 2 {
        // Closed form: one division instead of a square root and three divisions.
        let det = a[0] * a[3] - a[1] * a[2];
        if !(a[0] > 0.0 && det > 0.0) {
            return false;
        }
        let (b0, b1) = (b[0], b[1]);
        b[0] = (a[3] * b0 - a[1] * b1) / det;
        b[1] = (a[0] * b1 - a[2] * b0) / det;
        return true;
    }
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in (j + 1)..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    true
}
