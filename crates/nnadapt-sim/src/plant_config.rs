//! `[plant]`: the arm, tagged by `model` (the paper's two-link arm, a URDF or
//! MJCF file, or links given inline); what `chain_load` reads.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use nnadapt_core::plant::{LinkDescription, TwoLinkArm};

/// `[plant]`, tagged by `model`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename = "model", rename_all = "snake_case")]
pub enum PlantConfig {
    /// The paper's two-link arm (docs/method.md §1.1).
    TwoLink(TwoLinkArm),
    /// A serial arm from a URDF file, or a bundled model by name (`panda`, `ur5`, `two_link`).
    Urdf(ChainFile),
    /// A serial arm from an MJCF file; the Python front end reads it (with `mujoco`) into `chain`.
    Mjcf(ChainFile),
    /// A serial arm given link by link (what the loaders produce).
    Chain(InlineChain),
}
nnadapt_core::serialize_tagged!(PlantConfig, model, { TwoLink => "two_link", Urdf => "urdf", Mjcf => "mjcf", Chain => "chain" });

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// `[plant]` with `model = "urdf"` or `"mjcf"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainFile {
    /// A path (relative to the scenario file when loaded from one), or a bundled model's name.
    pub file: String,
    /// The actuated joints by name; every revolute and prismatic joint by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
    /// Positions of the moving joints left out of `joints` \[rad or m\]; 0 by default.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub locked_q: BTreeMap<String, f64>,
    /// Gravity in the base link's frame \[m/s²\]; [0, 0, −9.81] if not given. Kept as given (`None`:
    /// not given) so that a scenario's gravity, the default included, overrides an MJCF file's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<[f64; 3]>,
    /// MJCF: read `<include>`d files and assets outside the model's folder too (refused by default).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_outside: bool,
}

impl ChainFile {
    /// The gravity the arm is simulated under: the scenario's, else [0, 0, −9.81].
    pub fn gravity(&self) -> [f64; 3] {
        self.gravity.unwrap_or_else(default_gravity)
    }
}

/// `[plant]` with `model = "chain"`: `[[plant.links]]` tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InlineChain {
    pub links: Vec<LinkDescription>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub locked_q: BTreeMap<String, f64>,
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Where the links came from (`mjcf:<path>`), for messages.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub source: String,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig::TwoLink(TwoLinkArm::default())
    }
}

