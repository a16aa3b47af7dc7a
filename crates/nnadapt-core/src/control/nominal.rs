//! `[controller.model]`: the arm a model-based controller believes in.
//!
//! Each key left out takes the plant's value at t = 0, without the
//! uncertainty terms: what the controller does not know is exactly the
//! friction, the disturbances and later events (the payload change).
//! For a chain plant the nominal model is the plant's own model at t = 0
//! (the keys below are the two-link arm's).

use crate::error::ConfigError;
use crate::plant::{RigidModel, TwoLinkArm};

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
    pub fn resolve(&mut self, plant: &RigidModel) {
        if let RigidModel::TwoLink(plant) = plant {
            let a = self.filled(plant);
            *self = Self { l1: Some(a.l1), l2: Some(a.l2), m1: Some(a.m1), m2: Some(a.m2), gravity: Some(a.gravity) };
        }
    }

    /// The nominal model, checked as a plant's.
    pub fn build(&self, plant: &RigidModel) -> Result<RigidModel, ConfigError> {
        match plant {
            RigidModel::TwoLink(arm) => {
                let a = self.filled(arm);
                a.validate().map_err(|e| e.within("model"))?;
                Ok(RigidModel::TwoLink(a))
            }
            RigidModel::Chain(c) if self.is_empty() => Ok(RigidModel::Chain(c.clone())),
            RigidModel::Chain(_) => Err(ConfigError::new(
                "model",
                "l1, l2, m1, m2 and gravity describe the two-link arm; a chain plant's nominal model is its own model at t = 0",
            )),
        }
    }
}
