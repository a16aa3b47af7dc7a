//! The adaptive controller of Slotine & Li ("On the adaptive control of robot
//! manipulators", IJRR 6(3), 1987; *Applied Nonlinear Control*, 1991, §9.2),
//! with e = q_r − q:
//!
//!   s = ė + Λe,  v = q̇_r + Λe,  a = q̈_r + Λė,
//!   u = Y(q, q̇, v, a) p̂ + K_D s,   dp̂/dt = Γ Yᵀ s,
//!
//! optionally projected onto a box p_min ≤ p̂ ≤ p_max. For the two-link arm
//! p = [(m1+m2) l1², m2 l1 l2, m2 l2², (m1+m2) g l1, m2 g l2]
//! ([`TwoLinkArm::regressor`](crate::plant::TwoLinkArm::regressor)); for a
//! chain the ten inertial parameters of every body
//! ([`ChainModel::regressor`](crate::plant::ChainModel::regressor)); p̂(0)
//! from the nominal model. On the nominal plant V = ½ sᵀM s + ½ p̃ᵀΓ⁻¹p̃ has
//! V̇ = −sᵀK_D s ≤ 0.

use super::nominal::NominalModel;
use crate::plant::{RigidData, RigidModel};
use super::{check_positive_list, inputs_finite, torque_status, Controller, Observable, RefSample, Summary, Width};
use crate::error::{ConfigError, StepStatus};

/// Number of base parameters of the two-link arm.
const NP: usize = crate::plant::TwoLinkArm::NPARAMS;

/// A scalar (the same value for every entry) or one value per entry.
#[derive(Debug, Clone, PartialEq)]
pub enum ScalarOrList {
    Scalar(f64),
    List(Vec<f64>),
}

impl ScalarOrList {
    /// `n` values.
    pub fn expand(&self, n: usize) -> Vec<f64> {
        match self {
            ScalarOrList::Scalar(x) => vec![*x; n],
            ScalarOrList::List(v) => v.clone(),
        }
    }
}

#[cfg(feature = "serde")]
mod serde_scalar_or_list {
    use super::ScalarOrList;
    use serde::de::{self, SeqAccess, Visitor};

    impl serde::Serialize for ScalarOrList {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            match self {
                ScalarOrList::Scalar(x) => s.serialize_f64(*x),
                ScalarOrList::List(v) => v.serialize(s),
            }
        }
    }

    struct V;
    impl<'de> Visitor<'de> for V {
        type Value = ScalarOrList;
        fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
            f.write_str("a number or a list of numbers")
        }
        fn visit_f64<E: de::Error>(self, x: f64) -> Result<ScalarOrList, E> {
            Ok(ScalarOrList::Scalar(x))
        }
        fn visit_i64<E: de::Error>(self, x: i64) -> Result<ScalarOrList, E> {
            Ok(ScalarOrList::Scalar(x as f64))
        }
        fn visit_u64<E: de::Error>(self, x: u64) -> Result<ScalarOrList, E> {
            Ok(ScalarOrList::Scalar(x as f64))
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<ScalarOrList, A::Error> {
            let mut v = Vec::new();
            while let Some(x) = seq.next_element::<f64>()? {
                v.push(x);
            }
            Ok(ScalarOrList::List(v))
        }
    }

    impl<'de> serde::Deserialize<'de> for ScalarOrList {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_any(V)
        }
    }
}

/// `[controller]` with `kind = "slotine_li"`.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct SlotineLiConfig {
    /// Λ, one value > 0 per joint; 5 each on the paper's arm, ω on a chain \[1/s\].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub lambda: Option<Vec<f64>>,
    /// K_D, one value > 0 per joint; 20 each on the paper's arm, 2ζω M_ii on a chain \[N·m·s/rad\].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub kd: Option<Vec<f64>>,
    /// Γ (diagonal): a scalar or one value ≥ 0 per parameter; 1 by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gamma: Option<ScalarOrList>,
    /// p̂(0); the nominal model's parameters by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub p_hat0: Option<Vec<f64>>,
    /// Optional box projection p_min ≤ p̂ ≤ p_max (both or neither).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub p_min: Option<Vec<f64>>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub p_max: Option<Vec<f64>>,
    pub model: NominalModel,
}

impl SlotineLiConfig {
    pub fn resolve(&mut self, nq: usize, plant: &RigidModel, scale: Option<&super::derived::ArmScale>) {
        use super::derived::{OMEGA, ZETA};
        // On a chain: e decays at Λ = ω and s at K_D / M_ii = 2ζω.
        self.lambda.get_or_insert_with(|| if scale.is_some() { vec![OMEGA; nq] } else { vec![5.0; nq] });
        self.kd.get_or_insert_with(|| scale.map_or_else(|| vec![20.0; nq], |s| s.m_diag.iter().map(|m| 2.0 * ZETA * OMEGA * m).collect()));
        self.gamma.get_or_insert(ScalarOrList::Scalar(1.0));
        self.model.resolve(plant);
        if self.p_hat0.is_none() {
            if let Ok(model) = self.model.build(plant) {
                self.p_hat0 = Some(model.params());
            }
        }
    }
}

#[derive(Debug, Clone)]
pub struct SlotineLi {
    lambda: Vec<f64>,
    kd: Vec<f64>,
    gamma: Vec<f64>,
    p_hat0: Vec<f64>,
    /// (p_min, p_max) when projected.
    bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// The structure of the regressor (its parameters are the adaptive state's).
    model: RigidModel,
}

/// Buffers of the last `compute`.
#[derive(Debug, Clone)]
pub struct SlotineLiData {
    /// (nq × np) Y(q, q̇, v, a).
    pub y: Vec<f64>,
    /// (nq) s = ė + Λe, v, a.
    pub s: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    model: RigidData,
}

fn array(path: &str, v: &[f64], n: usize) -> Result<Vec<f64>, ConfigError> {
    if v.len() == n {
        Ok(v.to_vec())
    } else {
        Err(ConfigError::size(path, n, v.len()))
    }
}

impl SlotineLi {
    pub fn build(nq: usize, c: &SlotineLiConfig, plant: &RigidModel) -> Result<Self, ConfigError> {
        let mut c = c.clone();
        let model = c.model.build(plant)?;
        let np = model.nparams();
        c.resolve(nq, plant, None);
        let lambda = c.lambda.unwrap_or_default();
        let kd = c.kd.unwrap_or_default();
        check_positive_list("lambda", &lambda, nq)?;
        check_positive_list("kd", &kd, nq)?;
        let gamma = c.gamma.as_ref().map_or_else(Vec::new, |g| g.expand(np)); // resolved above
        let gamma = array("gamma", &gamma, np)?;
        if let Some((k, g)) = gamma.iter().enumerate().find(|(_, g)| !(g.is_finite() && **g >= 0.0)) {
            return Err(ConfigError::new(format!("gamma[{k}]"), format!("expected a finite value >= 0, got {}", crate::error::num(*g))));
        }
        let p_hat0 = array("p_hat0", &c.p_hat0.unwrap_or_default(), np)?;
        if let Some(x) = p_hat0.iter().find(|x| !x.is_finite()) {
            return Err(ConfigError::new("p_hat0", format!("expected finite values, got {}", crate::error::num(*x))));
        }
        let bounds = match (&c.p_min, &c.p_max) {
            (None, None) => None,
            (Some(lo), Some(hi)) => {
                let (lo, hi) = (array("p_min", lo, np)?, array("p_max", hi, np)?);
                for k in 0..np {
                    if !(lo[k].is_finite() && hi[k].is_finite() && lo[k] <= p_hat0[k] && p_hat0[k] <= hi[k]) {
                        return Err(ConfigError::new(
                            format!("p_min[{k}]"),
                            format!("expected finite p_min <= p_hat0 <= p_max, got {} <= {} <= {}", lo[k], p_hat0[k], hi[k]),
                        ));
                    }
                }
                Some((lo, hi))
            }
            (Some(_), None) => return Err(ConfigError::new("p_max", "required with p_min (the box needs both)")),
            (None, Some(_)) => return Err(ConfigError::new("p_min", "required with p_max (the box needs both)")),
        };
        Ok(Self { lambda, kd, gamma, p_hat0, bounds, model })
    }

    /// Λ, K_D and Γ, for tests of the Lyapunov function.
    pub fn gains(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.lambda, &self.kd, &self.gamma)
    }
}

static OBSERVABLES: [Observable; 1] = [Observable { name: "p_hat", width: Width::N(NP), summary: Summary::Final }];
static OBSERVABLES_CHAIN: [Observable; 1] = [Observable { name: "p_hat", width: Width::PerJointTimes(10), summary: Summary::Final }];

impl Controller for SlotineLi {
    type Data = SlotineLiData;

    fn nq(&self) -> usize {
        self.lambda.len()
    }
    fn state_len(&self) -> usize {
        self.p_hat0.len()
    }
    fn make_data(&self) -> SlotineLiData {
        let (nq, np) = (self.lambda.len(), self.p_hat0.len());
        SlotineLiData { y: vec![0.0; nq * np], s: vec![0.0; nq], v: vec![0.0; nq], a: vec![0.0; nq], model: self.model.make_data() }
    }
    fn initial_state(&self, state: &mut [f64]) {
        state.copy_from_slice(&self.p_hat0);
    }

    #[inline(always)]
    fn compute(&self, d: &mut SlotineLiData, _t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, p: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        if !inputs_finite(q, qd, r) {
            return StepStatus::NonFiniteInput;
        }
        let (nq, np) = (self.lambda.len(), self.p_hat0.len());
        for i in 0..nq {
            let (e, ed) = (r.q[i] - q[i], r.qd[i] - qd[i]);
            d.s[i] = ed + self.lambda[i] * e;
            d.v[i] = r.qd[i] + self.lambda[i] * e;
            d.a[i] = r.qdd[i] + self.lambda[i] * ed;
        }
        self.model.regressor(&mut d.model, q, qd, &d.v, &d.a, &mut d.y);
        for i in 0..nq {
            let row = &d.y[np * i..np * (i + 1)];
            u[i] = row.iter().zip(p).map(|(y, p)| y * p).sum::<f64>() + self.kd[i] * d.s[i];
        }
        for k in 0..np {
            // (Yᵀ s)_k, summed in joint order.
            let mut ys = d.y[k] * d.s[0];
            for i in 1..nq {
                ys += d.y[np * i + k] * d.s[i];
            }
            rate[k] = self.gamma[k] * ys;
        }
        if let Some((lo, hi)) = &self.bounds {
            // Projection onto the box: no motion outward through a face.
            for k in 0..np {
                if (p[k] >= hi[k] && rate[k] > 0.0) || (p[k] <= lo[k] && rate[k] < 0.0) {
                    rate[k] = 0.0;
                }
            }
        }
        torque_status(u)
    }

    fn put_back(&self, p: &mut [f64]) {
        if let Some((lo, hi)) = &self.bounds {
            for k in 0..p.len() {
                p[k] = p[k].clamp(lo[k], hi[k]);
            }
        }
    }

    fn observables(&self) -> &'static [Observable] {
        match self.model {
            RigidModel::TwoLink(_) => &OBSERVABLES,
            RigidModel::Chain(_) => &OBSERVABLES_CHAIN,
        }
    }

    fn observe(&self, _d: &SlotineLiData, p: &[f64], out: &mut [f64]) -> bool {
        out.copy_from_slice(p);
        match &self.bounds {
            Some((lo, hi)) => (0..p.len()).all(|k| lo[k] <= p[k] && p[k] <= hi[k]),
            None => true,
        }
    }
}

super::controller_kind!(SlotineLiConfig => SlotineLi);
