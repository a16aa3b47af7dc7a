//! `[controller.model]`: the arm a model-based controller believes in.
//!
//! Each key left out takes the plant's value at t = 0, without the
//! uncertainty terms: what the controller does not know is exactly the
//! friction, the disturbances and later events (the payload change).
//! For a chain plant the nominal model is the plant's own model at t = 0
//! (the keys below are the two-link arm's).

use std::sync::Arc;

use crate::error::ConfigError;
use crate::plant::{ChainData, ChainModel, TwoLinkArm};

/// The nominal two-link arm; `None` = the plant's value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct NominalModel {
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub l1: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub l2: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub m1: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub m2: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gravity: Option<f64>,
}

/// A rigid arm's model as a controller holds it: the plant's kind, without
/// the unmodelled terms.
#[derive(Debug, Clone)]
pub enum Nominal {
    TwoLink(TwoLinkArm),
    Chain(Arc<ChainModel>),
}

/// Buffers of [`Nominal`]'s algorithms.
#[derive(Debug, Clone)]
pub enum NominalData {
    TwoLink { m: [f64; 4], bias: [f64; 2] },
    Chain(Box<ChainData>),
}

impl Nominal {
    pub fn nq(&self) -> usize {
        match self {
            Nominal::TwoLink(_) => 2,
            Nominal::Chain(c) => c.nq(),
        }
    }

    pub fn make_data(&self) -> NominalData {
        match self {
            Nominal::TwoLink(_) => NominalData::TwoLink { m: [0.0; 4], bias: [0.0; 2] },
            Nominal::Chain(c) => NominalData::Chain(Box::new(c.make_data())),
        }
    }

    /// M(q) a + c(q, q̇) + g(q) into `out`.
    #[inline(always)]
    pub fn inverse_dynamics(&self, d: &mut NominalData, q: &[f64], qd: &[f64], a: &[f64], out: &mut [f64]) {
        match (self, d) {
            (Nominal::TwoLink(arm), NominalData::TwoLink { m, bias }) => {
                arm.mass_and_bias(q, qd, m, bias);
                out[0] = m[0] * a[0] + m[1] * a[1] + bias[0];
                out[1] = m[2] * a[0] + m[3] * a[1] + bias[1];
            }
            (Nominal::Chain(c), NominalData::Chain(d)) => c.rnea(d, q, qd, Some(a), true, out),
            _ => unreachable!("data made by another model"),
        }
    }

    /// g(q) into `out`.
    #[inline(always)]
    pub fn gravity(&self, d: &mut NominalData, q: &[f64], out: &mut [f64]) {
        match (self, d) {
            (Nominal::TwoLink(arm), _) => arm.gravity_torques(q, out),
            (Nominal::Chain(c), NominalData::Chain(d)) => c.gravity(d, q, out),
            _ => unreachable!("data made by another model"),
        }
    }

    /// Number of parameters of the linear parametrisation (Slotine–Li): the
    /// two-link arm's 5 base parameters, or 10 inertial parameters per body.
    pub fn nparams(&self) -> usize {
        match self {
            Nominal::TwoLink(_) => crate::control::slotine_li::NP,
            Nominal::Chain(c) => 10 * c.nq(),
        }
    }

    /// The parameters p of the model ([`TwoLinkArm::base_params`] or [`ChainModel::params`]).
    pub fn params(&self) -> Vec<f64> {
        match self {
            Nominal::TwoLink(arm) => arm.base_params().to_vec(),
            Nominal::Chain(c) => {
                let mut p = vec![0.0; 10 * c.nq()];
                c.params(&c.make_data(), &mut p);
                p
            }
        }
    }

    /// Y (nq × nparams, row-major) with Y p = M(q) a + C(q, q̇) v + g(q), Ṁ − 2C skew.
    #[inline(always)]
    pub fn regressor(&self, d: &mut NominalData, q: &[f64], qd: &[f64], v: &[f64], a: &[f64], y: &mut [f64]) {
        match (self, d) {
            (Nominal::TwoLink(_), _) => {
                let y: &mut [f64; 10] = y.try_into().expect("2 × 5 regressor");
                TwoLinkArm::regressor(q, qd, v, a, y)
            }
            (Nominal::Chain(c), NominalData::Chain(d)) => c.regressor(d, q, qd, v, a, true, y),
            _ => unreachable!("data made by another model"),
        }
    }
}

impl NominalModel {
    fn is_empty(&self) -> bool {
        *self == NominalModel::default()
    }

    /// The nominal arm, keys left out taken from the plant's arm at t = 0 (unchecked).
    fn filled(&self, plant: &TwoLinkArm) -> TwoLinkArm {
        TwoLinkArm {
            l1: self.l1.unwrap_or(plant.l1),
            l2: self.l2.unwrap_or(plant.l2),
            m1: self.m1.unwrap_or(plant.m1),
            m2: self.m2.unwrap_or(plant.m2),
            gravity: self.gravity.unwrap_or(plant.gravity),
        }
    }

    /// Fills every key left out (what `nnadapt show` prints).
    pub fn resolve(&mut self, plant: &Nominal) {
        if let Nominal::TwoLink(plant) = plant {
            let a = self.filled(plant);
            *self = Self { l1: Some(a.l1), l2: Some(a.l2), m1: Some(a.m1), m2: Some(a.m2), gravity: Some(a.gravity) };
        }
    }

    /// The nominal model, checked as a plant's.
    pub fn build(&self, plant: &Nominal) -> Result<Nominal, ConfigError> {
        match plant {
            Nominal::TwoLink(arm) => {
                let a = self.filled(arm);
                a.validate().map_err(|e| e.within("model"))?;
                Ok(Nominal::TwoLink(a))
            }
            Nominal::Chain(c) if self.is_empty() => Ok(Nominal::Chain(c.clone())),
            Nominal::Chain(_) => Err(ConfigError::new(
                "model",
                "l1, l2, m1, m2 and gravity describe the two-link arm; a chain plant's nominal model is its own model at t = 0",
            )),
        }
    }
}
