//! What a URDF or MJCF loader produces: links joined by joints, in the
//! file's names and frames, before locking and merging. `[plant] model =
//! "chain"` reads it directly (tests, the MJCF bridge).

use crate::error::{num, ConfigError};

/// The kind of a joint between a link and its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum JointKind {
    /// Rotation about `axis` (URDF's revolute and continuous).
    #[default]
    Revolute,
    /// Translation along `axis`.
    Prismatic,
    /// Rigidly attached (merged into the parent).
    Fixed,
}

/// A joint's limits (URDF `<limit>`, MJCF `range` and `actuatorfrcrange`); `None` = unbounded.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct JointLimits {
    /// |u| ≤ effort \[N·m or N\].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub effort: Option<f64>,
    /// |q̇| ≤ velocity \[rad/s or m/s\].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub velocity: Option<f64>,
    /// lower ≤ q ≤ upper \[rad or m\].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub lower: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub upper: Option<f64>,
}

/// One link and the joint that attaches it to its parent.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct LinkDescription {
    /// The link's name.
    pub name: String,
    /// The parent link's name; empty for the root (fixed to the world).
    #[cfg_attr(feature = "serde", serde(default))]
    pub parent: String,
    /// The joint's name (used by `joints`, `locked_q`, traces).
    #[cfg_attr(feature = "serde", serde(default))]
    pub joint: String,
    #[cfg_attr(feature = "serde", serde(default, rename = "type"))]
    pub kind: JointKind,
    /// The joint axis in the link's frame (normalised at build).
    #[cfg_attr(feature = "serde", serde(default = "z_axis"))]
    pub axis: [f64; 3],
    /// The link frame's origin and roll–pitch–yaw in the parent's frame at q = 0.
    #[cfg_attr(feature = "serde", serde(default))]
    pub xyz: [f64; 3],
    #[cfg_attr(feature = "serde", serde(default))]
    pub rpy: [f64; 3],
    /// The same rotation as a quaternion [w, x, y, z] (MuJoCo's convention; normalised at build), in
    /// place of `rpy`: exact at any pitch, where roll–pitch–yaw read back from a rotation is not.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub quat: Option<[f64; 4]>,
    /// Mass \[kg\], centre of mass in the link frame \[m\].
    #[cfg_attr(feature = "serde", serde(default))]
    pub mass: f64,
    #[cfg_attr(feature = "serde", serde(default))]
    pub com: [f64; 3],
    /// Inertia about the centre of mass in the link frame: [ixx, ixy, ixz, iyy, iyz, izz] \[kg m²\].
    #[cfg_attr(feature = "serde", serde(default))]
    pub inertia: [f64; 6],
    /// The joint's limits.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "JointLimits::is_none"))]
    pub limits: JointLimits,
}

impl JointLimits {
    pub fn is_none(&self) -> bool {
        *self == JointLimits::default()
    }
}

#[cfg(feature = "serde")]
fn z_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

/// A kinematic tree. Links may come in any order; the root is the one without parent.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChainDescription {
    pub links: Vec<LinkDescription>,
}

impl LinkDescription {
    /// The link frame's axes in the parent's coordinates at q = 0 (from `quat` if given, else `rpy`).
    pub fn rotation(&self) -> super::spatial::M3 {
        match self.quat {
            Some(q) => super::spatial::quat(q),
            None => super::spatial::rpy(self.rpy),
        }
    }

    /// Checks this link's own numbers (finite, mass ≥ 0, a joint axis); the inertia by [`Self::check_inertia`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        let finite = |key: &str, v: &[f64]| -> Result<(), ConfigError> {
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(ConfigError::new(key, format!("expected finite values, got {}", num(*x)))),
                None => Ok(()),
            }
        };
        finite("axis", &self.axis)?;
        finite("xyz", &self.xyz)?;
        finite("rpy", &self.rpy)?;
        if let Some(q) = &self.quat {
            finite("quat", q)?;
            if q.iter().fold(0.0_f64, |m, a| m.max(a.abs())) < 1e-9 {
                return Err(ConfigError::new("quat", "expected a non-zero quaternion [w, x, y, z]"));
            }
            if self.rpy != [0.0; 3] {
                return Err(ConfigError::new("quat", "give the link frame's rotation as rpy or as quat, not both"));
            }
        }
        finite("com", &self.com)?;
        finite("inertia", &self.inertia)?;
        if !(self.mass.is_finite() && self.mass >= 0.0) {
            return Err(ConfigError::new("mass", format!("expected a finite mass >= 0, got {}", num(self.mass))));
        }
        let l = &self.limits;
        for (key, v) in [("limits.effort", l.effort), ("limits.velocity", l.velocity)] {
            if let Some(v) = v {
                if !(v > 0.0) {
                    return Err(ConfigError::new(key, format!("expected a value > 0 (or none), got {}", num(v))));
                }
            }
        }
        if let (Some(lo), Some(hi)) = (l.lower, l.upper) {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(ConfigError::new("limits.lower", format!("expected finite lower <= upper, got {} and {}", num(lo), num(hi))));
            }
        }
        // The largest component, not the length: the length of [1e200, 1e200, 0] overflows (build scales by it).
        if self.kind != JointKind::Fixed && self.axis.iter().fold(0.0_f64, |m, a| m.max(a.abs())) < 1e-9 {
            return Err(ConfigError::new("axis", "expected a non-zero joint axis"));
        }
        Ok(())
    }

    /// The inertia is positive semi-definite (checked only for links that move: a fixed base's
    /// inertia is dropped, and files often leave it broken).
    pub fn check_inertia(&self) -> Result<(), ConfigError> {
        let [ixx, ixy, ixz, iyy, iyz, izz] = self.inertia;
        let m = nalgebra::Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        let ev = m.symmetric_eigenvalues();
        let (lo, hi) = (ev.min(), ev.max());
        // Files round their inertias: a negative eigenvalue within 1e-6 of the largest (or
        // 1e-7 kg m²) is rounding, not a broken body. (The triangle inequality of principal
        // moments is not required: real URDFs break it, and Pinocchio accepts them.)
        if lo < -(1e-6 * hi.abs()).max(1e-7) {
            return Err(ConfigError::new("inertia", format!("expected a positive semi-definite inertia, got eigenvalue {}", num(lo))));
        }
        Ok(())
    }
}
