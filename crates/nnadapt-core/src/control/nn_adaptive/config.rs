//! `[controller]` with `kind = "nn_adaptive"`: the paper's settings and the
//! readings of its ambiguities (docs/method.md §2–§4, §7), with their defaults.
//!
//! What a scenario gives is this config; [`NnAdaptiveConfig::resolve`] fills
//! the per-joint defaults and the RBF axes, and [`super::NnAdaptive::build`]
//! checks it and builds the controller.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use super::super::projection::ProjectionKind;
use crate::nn::Axis;

/// The paper's controller's settings (units: SI; every key in docs/scenarios.md).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct NnAdaptiveConfig {
    /// γ1, γ2: learning rates of (10), (11).
    pub gamma_f: f64,
    pub gamma_g: f64,
    /// f_M, g_m, g_M: weight bounds (Assumption 3, eqs. 10, 11, 13).
    pub f_max: f64,
    pub g_min: f64,
    pub g_max: f64,
    /// Which reading of |Θ| in (10), (11) (docs/method.md §7).
    pub projection: ProjectionKind,
    /// Initial weights, every element: θ_f(0), θ_g(0).
    pub theta_f0: f64,
    pub theta_g0: f64,
    /// +1: the laws of docs/method.md §4; −1: both laws with flipped sign (a sanity check).
    pub law_sign: f64,
    /// K_i = [k_p, k_d] per joint, eq. (8); [16, 8] each by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gains: Option<Vec<[f64; 2]>>,
    /// Q_i per joint (2 × 2, symmetric positive definite), eq. (12); 100·I each by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub q_lyap: Option<Vec<[[f64; 2]; 2]>>,
    /// Inputs of f_i per joint; by default all positions and q̇_i (two joints), q_i and q̇_i beyond.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub f_inputs: Option<Vec<Vec<String>>>,
    /// Inputs of g_ii per joint; by default all positions (two joints), q_i beyond.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub g_inputs: Option<Vec<Vec<String>>>,
    pub rbf: RbfConfig,
}

impl Default for NnAdaptiveConfig {
    /// The paper's Section 5 values (docs/method.md §5).
    fn default() -> Self {
        Self {
            gamma_f: 0.01,
            gamma_g: 0.001,
            f_max: 20.0,
            g_min: 0.5,
            g_max: 2.5,
            projection: ProjectionKind::PerJoint,
            theta_f0: 0.0,
            theta_g0: 0.5,
            law_sign: 1.0,
            gains: None,
            q_lyap: None,
            f_inputs: None,
            g_inputs: None,
            rbf: RbfConfig::default(),
        }
    }
}

/// `[controller.rbf]`: the Gaussian grids (docs/method.md §2).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct RbfConfig {
    /// Normalised Gaussians (Σφ = 1), the default reading of docs/method.md §2.
    pub normalized: bool,
    /// The axis of every position input q_k, unless `inputs` names it.
    pub position: AxisConfig,
    /// The axis of every velocity input q̇_k, unless `inputs` names it.
    pub velocity: AxisConfig,
    /// Per-input axes by signal name (`q1`, `qd2`, ...), overriding `position`/`velocity`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "BTreeMap::is_empty"))]
    pub inputs: BTreeMap<String, AxisConfig>,
}

impl Default for RbfConfig {
    fn default() -> Self {
        Self { normalized: true, position: AxisConfig::default(), velocity: AxisConfig::default(), inputs: BTreeMap::new() }
    }
}

/// One input axis: `centres` centres at the midpoints of equal sub-domains of
/// [min, max]. A key left out takes its default when the scenario is resolved:
/// [−π, π] with 3 centres for `position`, [−2π, 2π] with 3 for `velocity`,
/// and for `inputs.<signal>` the (resolved) axis of the signal's kind.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct AxisConfig {
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub min: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub max: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub centres: Option<usize>,
    /// Gaussian σ; the centre spacing (max − min)/centres by default.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub width: Option<f64>,
}

impl AxisConfig {
    /// Fills the keys left out from `base` (min, max, centres) and the width
    /// from the centre spacing.
    fn resolve(&mut self, base: (f64, f64, usize)) {
        let min = *self.min.get_or_insert(base.0);
        let max = *self.max.get_or_insert(base.1);
        let centres = *self.centres.get_or_insert(base.2);
        self.width.get_or_insert(Axis::spacing(min, max, centres.max(1)));
    }

    /// (min, max, centres) of a resolved axis.
    fn base(&self) -> (f64, f64, usize) {
        (self.min.unwrap_or(f64::NAN), self.max.unwrap_or(f64::NAN), self.centres.unwrap_or(0))
    }

    /// The axis of a resolved config (NaN or 0 where a key is missing, so that validation names it).
    pub fn axis(&self) -> Axis {
        let (min, max, centres) = self.base();
        Axis { min, max, centres, width: self.width.unwrap_or(f64::NAN) }
    }
}

impl NnAdaptiveConfig {
    /// Fills the per-joint defaults of docs/method.md §3–§4 and the RBF axes.
    pub fn resolve(&mut self, nq: usize) {
        self.gains.get_or_insert_with(|| vec![[16.0, 8.0]; nq]);
        self.q_lyap.get_or_insert_with(|| vec![[[100.0, 0.0], [0.0, 100.0]]; nq]);
        let positions: Vec<String> = (1..=nq).map(|i| format!("q{i}")).collect();
        if nq <= 2 {
            // The paper's coupled grid: f_i(q, q̇_i), g_ii(q) (3^(nq+1) and 3^nq basis functions).
            self.f_inputs.get_or_insert_with(|| (1..=nq).map(|i| positions.iter().cloned().chain([format!("qd{i}")]).collect()).collect());
            self.g_inputs.get_or_insert_with(|| vec![positions.clone(); nq]);
        } else {
            // Beyond two joints, each network sees its own joint: f_i(q_i, q̇_i), g_ii(q_i),
            // so the cost grows linearly in nq (the coupled grid grows as 3^nq).
            self.f_inputs.get_or_insert_with(|| (1..=nq).map(|i| vec![format!("q{i}"), format!("qd{i}")]).collect());
            self.g_inputs.get_or_insert_with(|| (1..=nq).map(|i| vec![format!("q{i}")]).collect());
        }
        self.rbf.position.resolve((-PI, PI, 3));
        self.rbf.velocity.resolve((-2.0 * PI, 2.0 * PI, 3));
        let (pos, vel) = (self.rbf.position.base(), self.rbf.velocity.base());
        for (name, a) in self.rbf.inputs.iter_mut() {
            a.resolve(if name.starts_with("qd") { vel } else { pos });
        }
    }
}
