//! `[controller]` with `kind = "nn_adaptive"`: the paper's settings and the
//! readings of its ambiguities (docs/method.md §2–§4, §7), with their defaults.
//!
//! What a scenario gives is this config; [`NnAdaptiveConfig::resolve`] fills
//! the per-joint defaults and the RBF axes, and [`super::NnAdaptive::build`]
//! checks it and builds the controller.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use super::super::derived::ArmScale;
use super::super::projection::ProjectionKind;
use super::super::slotine_li::ScalarOrList;
use crate::nn::Axis;

/// The paper's controller's settings (units: SI; every key in docs/scenarios.md).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct NnAdaptiveConfig {
    /// γ1, γ2: learning rates of (10), (11); the paper's 0.01 and 0.001 on its arm, 2·10⁴ and 0.5
    /// on a chain (the tuned preset's γ1; docs/arms.md).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gamma_f: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gamma_g: Option<f64>,
    /// f_M, g_m, g_M: weight bounds (Assumption 3, eqs. 10, 11, 13); the paper's 20, 0.5, 2.5 on
    /// its arm, from the range of M⁻¹ and the drift M⁻¹g on a chain (control/derived.rs).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub f_max: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub g_min: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub g_max: Option<f64>,
    /// Which reading of |Θ| in (10), (11) (docs/method.md §7).
    pub projection: ProjectionKind,
    /// Initial weights, every element: θ_f(0); θ_g(0) one value or one per joint (the paper's 0.5
    /// on its arm, (M⁻¹)_ii at the initial pose on a chain, so that ĝ_ii(0) is the arm's).
    pub theta_f0: f64,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub theta_g0: Option<ScalarOrList>,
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
    /// The paper's Section 5 values (docs/method.md §5), filled in by `resolve`.
    fn default() -> Self {
        Self {
            gamma_f: None,
            gamma_g: None,
            f_max: None,
            g_min: None,
            g_max: None,
            projection: ProjectionKind::PerJoint,
            theta_f0: 0.0,
            theta_g0: None,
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
    /// Fills the per-joint defaults of docs/method.md §3–§4 and the RBF axes; on a chain
    /// (`scale`) the gains, bounds, rates and θ_g(0) derived from the arm instead of the paper's.
    pub fn resolve(&mut self, nq: usize, scale: Option<&ArmScale>) {
        match scale {
            None => {
                self.gains.get_or_insert_with(|| vec![[16.0, 8.0]; nq]);
                self.gamma_f.get_or_insert(0.01);
                self.gamma_g.get_or_insert(0.001);
                self.f_max.get_or_insert(20.0);
                self.g_min.get_or_insert(0.5);
                self.g_max.get_or_insert(2.5);
                self.theta_g0.get_or_insert(ScalarOrList::Scalar(0.5));
            }
            Some(s) => self.derive(s),
        }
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

/// γ1 on a chain where N_f·F ≤ [`DRIFT_REF`] (the tuned preset's order; a Panda's N_f·F ≈ 1.2·10³).
const GAMMA_F: f64 = 2e4;
/// N_f·F \[rad/s²\] beyond which γ1 grows in proportion.
const DRIFT_REF: f64 = 1e3;

impl NnAdaptiveConfig {
    /// The chain defaults (docs/arms.md): K = [ω², 2ζω] (ĝ_ii ≈ (M⁻¹)_ii absorbs M);
    /// θ_g(0)_i = (M⁻¹)_ii(q0); g_m = ½ min (M⁻¹)_ii and g_M = 2√N max (M⁻¹)_ii over the
    /// poses (N = the largest g-network: a network of N weights that all equal g has |θ| = g√N);
    /// f_M = 2√N_f F with F the largest drift at rest ([`ArmScale::drift_max`]; f_M at least 1),
    /// γ1 = 2·10⁴ · max(1, N_f F / 10³), γ2 = 0.5.
    fn derive(&mut self, s: &ArmScale) {
        self.gains.get_or_insert_with(|| s.accel_gains());
        self.gamma_g.get_or_insert(0.5);
        // The network sizes follow from the inputs (resolved just below in `resolve`); 3 centres per input.
        let centres = |lists: &Option<Vec<Vec<String>>>, k: usize| -> f64 {
            let axes = |name: &String| {
                let a = self.rbf.inputs.get(name).map(|a| a.centres).unwrap_or(None);
                a.or(if name.starts_with("qd") { self.rbf.velocity.centres } else { self.rbf.position.centres }).unwrap_or(3)
            };
            lists.as_ref().map_or(3f64.powi(k as i32), |l| l.iter().map(|net| net.iter().map(axes).product::<usize>()).max().unwrap_or(1) as f64)
        };
        let nq = s.m_diag.len();
        let (ng, nf) = (centres(&self.g_inputs, if nq <= 2 { nq } else { 1 }), centres(&self.f_inputs, if nq <= 2 { nq + 1 } else { 2 }));
        let lo = s.minv_min.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = s.minv_max.iter().copied().fold(0.0, f64::max);
        let g_min = *self.g_min.get_or_insert(0.5 * lo);
        self.g_max.get_or_insert((2.0 * hi * ng.sqrt()).max(2.0 * g_min * ng.sqrt()));
        let drift = s.drift_max.iter().copied().fold(0.0, f64::max);
        self.f_max.get_or_insert((2.0 * drift * nf.sqrt()).max(1.0));
        // f̂ = θᵀφ learns at γ1 |φ|² ≈ γ1 / N_f (normalised Gaussians): the rate grows with the network and the drift.
        self.gamma_f.get_or_insert(GAMMA_F * (nf * drift / DRIFT_REF).max(1.0));
        self.theta_g0.get_or_insert_with(|| ScalarOrList::List(s.minv0.iter().map(|g| g.max(g_min)).collect()));
    }
}
