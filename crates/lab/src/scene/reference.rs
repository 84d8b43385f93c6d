//! The `[reference]` section: a trajectory per joint.

use serde::Deserialize;

/// A joint's reference trajectory; each gives q_ref, q̇_ref and q̈_ref.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    tag = "type",
    rename_all = "kebab-case",
    deny_unknown_fields,
    expecting = "a reference table with type = \"hold\", \"step\", \"sine\" or \"min-jerk\""
)]
pub enum ReferenceSpec {
    /// Constant `value`.
    Hold { value: f64 },
    /// Jumps from `from` to `to` at `time` (s). Its velocity is the backward difference of the
    /// sampled step, a discrete impulse, so the PD acts on the error as in eq (24).
    Step {
        #[serde(default)]
        time: f64,
        #[serde(default)]
        from: f64,
        to: f64,
    },
    /// Minimum-jerk (quintic) segments through `[time, position]` waypoints, at rest at each;
    /// holds the first before and the last after.
    MinJerk { waypoints: Vec<[f64; 2]> },
    /// `offset + amplitude·sin(2π·frequency·t + phase)`, frequency in Hz.
    Sine {
        #[serde(default)]
        offset: f64,
        amplitude: f64,
        frequency: f64,
        #[serde(default)]
        phase: f64,
    },
}
