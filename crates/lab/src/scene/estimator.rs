//! The `[estimator]` section: external-torque estimation and collision detection beside the
//! controller.

use serde::{Deserialize, Serialize};

use super::values::{serde_name, PerJoint};

/// What measures the external torque `τ̂_ext` written beside the true one.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// The generalized-momentum observer (De Luca et al.): no acceleration needed.
    Momentum,
    /// The TD-DOB's measurement `τ − m̂·q̈` with the model terms taken out:
    /// `M(q)q̈ + C(q,q̇)q̇ + g(q) − τ`, with the mean acceleration of the last period.
    TdDob,
}

/// The `[estimator]` section: one external-torque observer per joint, `K/(s + K)` on a raw
/// measurement (the paper's unified form), with optional collision detection and a contact
/// wrench estimate.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "an [estimator] table (type, bandwidth, threshold, ...)"
)]
pub struct EstimatorSpec {
    #[serde(rename = "type", default = "default_estimator")]
    pub kind: EstimatorKind,
    /// K (K_O of the momentum observer), rad/s: the estimate's first-order bandwidth.
    #[serde(default = "default_estimator_bandwidth")]
    pub bandwidth: PerJoint,
    /// |τ̂_ext| per joint above which a collision is detected, N·m (N); none: no detection.
    #[serde(default)]
    pub threshold: Option<PerJoint>,
    /// Add `−τ̂_ext` to the torque (a model-based DOB: with `computed-torque`, the nonlinear
    /// DOB of Chen et al. with the gain `K·M(q)⁻¹`).
    #[serde(default)]
    pub compensate: bool,
    /// Link at which the contact wrench `F̂ = (Jᵀ)⁺τ̂_ext` is estimated.
    #[serde(default)]
    pub contact_link: Option<String>,
    /// λ of the damped pseudo-inverse `(JJᵀ + λ²I)⁻¹J`, N·m.
    #[serde(default = "default_wrench_damping")]
    pub wrench_damping: f64,
}

impl EstimatorKind {
    /// The name used in scene files.
    pub fn name(self) -> String {
        serde_name(&self)
    }
}

fn default_estimator() -> EstimatorKind {
    EstimatorKind::Momentum
}

fn default_estimator_bandwidth() -> PerJoint {
    PerJoint::All(DEFAULT_ESTIMATOR_BANDWIDTH)
}

fn default_wrench_damping() -> f64 {
    1e-3
}

/// K of the default estimator, rad/s (a 20 ms time constant).
pub const DEFAULT_ESTIMATOR_BANDWIDTH: f64 = 50.0;

impl Default for EstimatorSpec {
    fn default() -> Self {
        EstimatorSpec {
            kind: default_estimator(),
            bandwidth: default_estimator_bandwidth(),
            threshold: None,
            compensate: false,
            contact_link: None,
            wrench_damping: default_wrench_damping(),
        }
    }
}
