//! Unmodelled torques τ_c + τ_d of eq. (1), as composable terms. Each term
//! holds one coefficient per joint; the plant sums them.

use crate::error::ConfigError;
use crate::fastmath::Elementary;
use crate::real::Real;

/// One unmodelled torque term, added on the left of eq. (1)
/// (it opposes the actuator torque when positive). Scenario: `[[uncertainty]]`, tagged by `kind` (required).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename = "kind!", rename_all = "snake_case"))]
pub enum Term {
    /// τ_i = coeff_i · q̇_i (viscous friction, part of τ_c) \[N·m·s/rad\].
    Viscous(Coeffs),
    /// τ_i = coeff_i · sign(q̇_i), sign(0) = 0 (Coulomb friction, part of τ_d) \[N·m\].
    Coulomb(Coeffs),
    /// τ_i = amplitude_i · sin(frequency_i · q_i) (the paper's sin terms in τ_c).
    PositionSine(PositionSine),
    /// τ_i = constant_i + amplitude_i · sin(frequency_i · t + phase_i), a
    /// bounded external disturbance (part of τ_d). Vectors left out are zero.
    Disturbance(Disturbance),
}

#[cfg(feature = "serde")]
crate::serialize_tagged!(Term, kind, { Viscous => "viscous", Coulomb => "coulomb", PositionSine => "position_sine", Disturbance => "disturbance" });

/// One coefficient per joint.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct Coeffs {
    pub coeff: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct PositionSine {
    pub amplitude: Vec<f64>,
    pub frequency: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct Disturbance {
    pub constant: Vec<f64>,
    pub amplitude: Vec<f64>,
    pub frequency: Vec<f64>,
    pub phase: Vec<f64>,
}

/// sign(x) with sign(0) = 0 (and 0 for NaN), lane by lane.
#[inline(always)]
fn sign0<R: Real>(x: R) -> R {
    let z = R::splat(0.0);
    R::select(x.gt(z), R::splat(1.0), R::select(x.lt(z), R::splat(-1.0), z))
}

/// Calls `f(i, sin(arg(i)))` for i < n, four sines per vectorised call.
#[inline(always)]
fn sines<R: Elementary>(n: usize, arg: impl Fn(usize) -> R, mut f: impl FnMut(usize, R)) {
    for start in (0..n).step_by(4) {
        let m = (n - start).min(4);
        let mut x = [R::splat(0.0); 4];
        for j in 0..m {
            x[j] = arg(start + j);
        }
        let s = R::sin4(x, m);
        for j in 0..m {
            f(start + j, s[j]);
        }
    }
}

/// A term's torques at (t, q, q̇) added into `out`, from its coefficient vectors in the
/// order of its variant's fields: one body for one arm (R = f64, [`Term::add_into`]) and
/// for several arms in lanes, each with its own coefficients ([`TermLanes`]).
#[inline(always)]
fn add_term<R: Elementary>(kind: TermKind, c: [&[R]; 4], t: f64, q: &[R], qd: &[R], out: &mut [R]) {
    match kind {
        TermKind::Viscous => {
            for i in 0..out.len() {
                out[i] += c[0][i] * qd[i];
            }
        }
        TermKind::Coulomb => {
            for i in 0..out.len() {
                out[i] += c[0][i] * sign0(qd[i]);
            }
        }
        TermKind::PositionSine => {
            let [amplitude, frequency, ..] = c;
            sines(out.len(), |i| frequency[i] * q[i], |i, s| out[i] += amplitude[i] * s);
        }
        TermKind::Disturbance => {
            let [constant, amplitude, frequency, phase] = c;
            sines(out.len(), |i| frequency[i] * R::splat(t) + phase[i], |i, s| out[i] += constant[i] + amplitude[i] * s);
        }
    }
}

/// Which of [`Term`]'s variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TermKind {
    Viscous,
    Coulomb,
    PositionSine,
    Disturbance,
}

/// One term of several arms in lanes: the same kind, each lane its own coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct TermLanes<R> {
    kind: TermKind,
    coeffs: [Vec<R>; 4],
}

impl<R: Elementary> TermLanes<R> {
    /// Lane k's coefficients from `terms[k]`; `None` unless all are of one kind and length.
    pub fn pack(terms: &[&Term]) -> Option<Self> {
        let kind = terms.first()?.kind();
        if terms.len() != R::LANES || terms.iter().any(|t| t.kind() != kind) {
            return None;
        }
        let vecs: Vec<[&[f64]; 4]> = terms.iter().map(|t| t.coeffs()).collect();
        let n = vecs[0].map(|v| v.len());
        if vecs.iter().any(|v| v.map(|x| x.len()) != n) {
            return None;
        }
        let coeffs = std::array::from_fn(|f| (0..n[f]).map(|i| R::from_fn(|k| vecs[k][f][i])).collect());
        Some(Self { kind, coeffs })
    }

    /// Adds the lanes' torques into `out`, lane k as `terms[k].add_into` would.
    #[inline(always)]
    pub fn add_into(&self, t: f64, q: &[R], qd: &[R], out: &mut [R]) {
        let c = &self.coeffs;
        add_term(self.kind, [&c[0], &c[1], &c[2], &c[3]], t, q, qd, out);
    }
}

impl Term {
    /// Checks lengths and finiteness; a disturbance's empty vectors are filled with zeros.
    pub fn validate(&mut self, nq: usize) -> Result<(), ConfigError> {
        let check = |name: &str, v: &Vec<f64>| -> Result<(), ConfigError> {
            if v.len() != nq {
                return Err(ConfigError::size(name, nq, v.len()));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(ConfigError::new(name, format!("expected finite values, got {}", crate::error::num(*x))));
            }
            Ok(())
        };
        match self {
            Term::Viscous(c) | Term::Coulomb(c) => check("coeff", &c.coeff),
            Term::PositionSine(p) => {
                check("amplitude", &p.amplitude)?;
                check("frequency", &p.frequency)
            }
            Term::Disturbance(d) => {
                for (name, v) in [("constant", &mut d.constant), ("amplitude", &mut d.amplitude), ("frequency", &mut d.frequency), ("phase", &mut d.phase)] {
                    if v.is_empty() {
                        v.resize(nq, 0.0);
                    }
                    check(name, v)?;
                }
                Ok(())
            }
        }
    }

    /// Adds this term's torques at (t, q, q̇) into `out` (nq).
    #[inline(always)]
    pub fn add_into(&self, t: f64, q: &[f64], qd: &[f64], out: &mut [f64]) {
        add_term(self.kind(), self.coeffs(), t, q, qd, out);
    }

    pub fn kind(&self) -> TermKind {
        match self {
            Term::Viscous(_) => TermKind::Viscous,
            Term::Coulomb(_) => TermKind::Coulomb,
            Term::PositionSine(_) => TermKind::PositionSine,
            Term::Disturbance(_) => TermKind::Disturbance,
        }
    }

    /// The coefficient vectors in the order of the variant's fields (unused ones empty).
    #[inline(always)]
    fn coeffs(&self) -> [&[f64]; 4] {
        match self {
            Term::Viscous(Coeffs { coeff }) | Term::Coulomb(Coeffs { coeff }) => [coeff, &[], &[], &[]],
            Term::PositionSine(PositionSine { amplitude, frequency }) => [amplitude, frequency, &[], &[]],
            Term::Disturbance(Disturbance { constant, amplitude, frequency, phase }) => [constant, amplitude, frequency, phase],
        }
    }
}
