//! The `[controller]` section: the DOB variant, the outer PD loop, the nominal inertia, the Q
//! filter and the DOB's switch-on.

use serde::{Deserialize, Serialize};

use super::values::{default_one, serde_name, PerJoint};

/// The family member of the unified DOB used on every joint.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// PD alone.
    Pd,
    /// Inverse-model DOB on velocity, `d̂ = Q·τ − m̂·s·Q·q̇` (Figs. 1–2).
    InverseModel,
    /// Ideal TD-DOB: the disturbance is measured (Fig. 3).
    TdIdeal,
    /// TD-DOB with delayed acceleration feedback (Fig. 4).
    TdDelayed,
    /// TD-DOB with direct acceleration measurement (Fig. 7).
    TdDirect,
    /// The simplified TD-DOB as high-gain feedback (eq 15).
    TdHighGain,
    /// Model-based reference: PD plus the simulator's own gravity torque g(q).
    PdGravity,
    /// Model-based reference: the full computed torque `M(q)·ū + C(q,q̇)·q̇ + g(q)` from the
    /// URDF model (recursive Newton–Euler).
    ComputedTorque,
}

impl Variant {
    pub const ALL: [Variant; 8] = [
        Variant::Pd,
        Variant::InverseModel,
        Variant::TdIdeal,
        Variant::TdDelayed,
        Variant::TdDirect,
        Variant::TdHighGain,
        Variant::PdGravity,
        Variant::ComputedTorque,
    ];

    /// The name used in scene files.
    pub fn name(self) -> String {
        serde_name(&self)
    }

    /// True for the variants with a disturbance observer (explicit or, for the high-gain form,
    /// implicit).
    pub fn has_observer(self) -> bool {
        !matches!(
            self,
            Variant::Pd | Variant::PdGravity | Variant::ComputedTorque
        )
    }

    /// True for the references that use the simulator's model.
    pub fn is_model_based(self) -> bool {
        matches!(self, Variant::PdGravity | Variant::ComputedTorque)
    }

    /// The variant a scene calls `name` (e.g. `td-delayed`).
    pub fn from_name(name: &str) -> Option<Variant> {
        Variant::ALL.into_iter().find(|v| v.name() == name)
    }
}

/// The nominal inertia m̂: numbers as [`PerJoint`], or `"mass-matrix"` for the diagonal of the
/// arm's joint-space mass matrix at the initial configuration.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "must be a number, a table of numbers by joint name, or \"mass-matrix\""
)]
pub enum NominalInertia {
    Given(PerJoint),
    Derived(DerivedInertia),
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DerivedInertia {
    MassMatrix,
}

/// The controller: one DOB variant for every joint, with the outer PD loop's gains, m̂ and the
/// torque limit per joint.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "a [controller] table (variant, kp, kd, nominal_inertia, ...)"
)]
pub struct ControllerSpec {
    pub variant: Variant,
    /// K_p, 1/s².
    pub kp: PerJoint,
    /// K_d, 1/s.
    pub kd: PerJoint,
    /// m̂, kg·m² (kg), or `"mass-matrix"`.
    pub nominal_inertia: NominalInertia,
    /// Multiplies m̂ on every joint (m̂/m in a sweep of the stability boundary).
    #[serde(default = "default_one")]
    pub nominal_scale: f64,
    /// |τ| limit, N·m (N); none by default.
    #[serde(default)]
    pub torque_limit: Option<PerJoint>,
    #[serde(default)]
    pub q_filter: QFilterSpec,
    /// Time the DOB switches on, s.
    #[serde(default)]
    pub switch_on_time: f64,
    /// Ramp of the DOB from 0 to full after switch-on, s.
    #[serde(default)]
    pub switch_on_ramp: f64,
    /// Where the estimate starts: 0, or the torque that holds q0 (bumpless).
    #[serde(default)]
    pub initial_estimate: InitialEstimate,
}

/// `controller.initial_estimate`.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InitialEstimate {
    /// d̂ = 0 and τ_{−1} = 0: the joint first sags by what the estimate must learn.
    #[default]
    Zero,
    /// d̂ = τ_{−1} = the torque that holds q0: `g(q0)` of the URDF model for an arm, `k·q0` of
    /// the plant's static equation for a linear plant.
    Hold,
}

/// The Q filter on the estimate.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(
    tag = "type",
    rename_all = "kebab-case",
    deny_unknown_fields,
    expecting = "a Q filter table with type = \"identity\" or \"low-pass\""
)]
pub enum QFilterSpec {
    #[default]
    Identity,
    /// Binomial low-pass `(ω/(s+ω))ⁿ`.
    LowPass {
        /// n, 1 or 2.
        order: u8,
        /// ω, rad/s.
        bandwidth: f64,
        #[serde(default)]
        discretisation: DiscretisationSpec,
    },
}

#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DiscretisationSpec {
    #[default]
    Exact,
    Tustin,
}
