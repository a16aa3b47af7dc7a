//! `[controller.model]`: the arm a model-based controller believes in.
//!
//! Each key left out takes the plant's value at t = 0, without the
//! uncertainty terms: what the controller does not know is exactly the
//! friction, the disturbances and later events (the payload change).

use crate::error::ConfigError;
use crate::plant::TwoLinkArm;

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
    /// Fills every key left out from the plant's arm at t = 0.
    pub fn resolve(&mut self, plant: &TwoLinkArm) {
        self.l1.get_or_insert(plant.l1);
        self.l2.get_or_insert(plant.l2);
        self.m1.get_or_insert(plant.m1);
        self.m2.get_or_insert(plant.m2);
        self.gravity.get_or_insert(plant.gravity);
    }

    /// The nominal arm (keys left out: the plant's values), checked as a plant's.
    pub fn arm(&self, plant: &TwoLinkArm) -> Result<TwoLinkArm, ConfigError> {
        let m = self;
        let a = TwoLinkArm {
            l1: m.l1.unwrap_or(plant.l1),
            l2: m.l2.unwrap_or(plant.l2),
            m1: m.m1.unwrap_or(plant.m1),
            m2: m.m2.unwrap_or(plant.m2),
            gravity: m.gravity.unwrap_or(plant.gravity),
        };
        a.validate().map_err(|e| e.within("model"))?;
        Ok(a)
    }
}
