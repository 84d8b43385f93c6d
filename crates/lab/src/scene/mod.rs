//! Scene files: the immutable description of one experiment, read from TOML.
//!
//! A scene is parsed once (with `--set key=value` overrides applied to the TOML tree first),
//! checked field by field, and never changes while the experiment runs.
//!
//! The sections' types live by concern in `plant`, `sensors`, `reference`, `controller` and
//! `estimator`, the value forms they share (per-joint fields) in `values`, all re-exported
//! here; this file holds the [`Scene`] itself, the `[metrics]` section and [`LoadedScene`].

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use crate::error::{Error, Kind, Subject};

pub mod check;
pub mod contradictions;
mod controller;
mod estimator;
mod parse;
mod plant;
mod reference;
mod sensors;
mod values;

pub use controller::{
    ControllerSpec, DerivedInertia, DiscretisationSpec, InitialEstimate, NominalInertia,
    QFilterSpec, Variant,
};
pub use estimator::{EstimatorKind, EstimatorSpec, DEFAULT_ESTIMATOR_BANDWIDTH};
pub use parse::{hash, hash_bytes, key_within, load, parse, MAX_SCENE_BYTES};
pub use plant::{
    DisturbanceSpec, LinearJointSpec, LinearPlantSpec, ObstacleSpec, PayloadSpec, PlantSpec,
    UrdfSpec, WrenchSpec,
};
pub use reference::ReferenceSpec;
pub use sensors::{
    DerivativeSource, DerivativeSpec, FilteredDerivative, FilteredTag, PerJointDerivative,
    SensorSpec,
};
pub use values::{serde_name, JointValues, PerJoint};

/// One experiment.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "a scene table (name, duration, control_period, [plant], [controller], ...)"
)]
pub struct Scene {
    /// Short name used in tables; defaults to the file stem.
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
    /// Length of the run, s.
    pub duration: f64,
    /// Control period T, s: the observer's delay.
    pub control_period: f64,
    pub plant: PlantSpec,
    /// Reference per joint name; a joint without one holds its initial position.
    #[serde(default)]
    pub reference: BTreeMap<String, ReferenceSpec>,
    pub controller: ControllerSpec,
    /// External disturbance torques, summed per joint.
    #[serde(default)]
    pub disturbance: Vec<DisturbanceSpec>,
    /// Payloads attached to (and detached from) arm links.
    #[serde(default)]
    pub payload: Vec<PayloadSpec>,
    /// Static obstacles the arm may touch.
    #[serde(default)]
    pub obstacle: Vec<ObstacleSpec>,
    /// Force/torque pulses on arm links.
    #[serde(default)]
    pub wrench: Vec<WrenchSpec>,
    #[serde(default)]
    pub sensors: SensorSpec,
    #[serde(default)]
    pub metrics: MetricsSpec,
    /// External-torque estimation and collision detection beside the controller.
    #[serde(default)]
    pub estimator: EstimatorSpec,
}

/// What `metrics.json` measures.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "a [metrics] table (windows, sensor_noise)"
)]
pub struct MetricsSpec {
    /// Named time windows `[start, end)` (s) over which the metrics are computed, besides the
    /// automatic `all`, `before_switch_on` and `after_switch_on`.
    #[serde(default)]
    pub windows: BTreeMap<String, [f64; 2]>,
    /// Also run a twin of the experiment whose sensors have no noise and no quantization (the
    /// same differentiators, latency and bias), and report per window the RMS torque and
    /// tracking error the sensor noise causes: the difference of the two runs. Doubles the
    /// run time.
    #[serde(default)]
    pub sensor_noise: bool,
}

/// A scene read from a file, with the file it came from for error messages.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedScene {
    pub path: PathBuf,
    pub scene: Scene,
    /// SHA-256 (hex) of the scene text and its overrides: what produced a run.
    pub hash: String,
}

impl LoadedScene {
    /// The scene's name: its `name` field or the file stem.
    pub fn name(&self) -> String {
        self.scene.name.clone().unwrap_or_else(|| {
            self.path
                .file_stem()
                .map_or_else(|| "scene".to_string(), |s| s.to_string_lossy().into_owned())
        })
    }

    /// An error of `kind` about `field` of this scene.
    pub fn error(&self, field: impl Into<String>, kind: Kind, message: impl Into<String>) -> Error {
        Error::scene(&self.path, field, kind, message)
    }

    /// `name` is one of the plant's `joints`, or an error about `field` that lists them.
    pub fn known_joint(&self, joints: &[String], field: &str, name: &str) -> Result<usize, Error> {
        joints.iter().position(|j| j == name).ok_or_else(|| {
            self.error(
                field,
                Kind::UnknownName,
                format!(
                    "unknown joint `{name}`; the plant's joints are {}",
                    joints.join(", ")
                ),
            )
            .about(Subject::Joint(name.to_string()))
        })
    }

    /// Per joint, the value a per-joint field gives it and the field that names that value in
    /// errors (`field` for a value for every joint, `field.joint` for a table entry); `None`
    /// for a joint a table leaves out. An entry naming no joint of the plant is an error.
    pub fn joint_values<T: Clone>(
        &self,
        joints: &[String],
        field: &str,
        values: JointValues<'_, T>,
    ) -> Result<Vec<Option<(T, String)>>, Error> {
        match values {
            JointValues::All(v) => Ok(vec![Some((v.clone(), field.to_string())); joints.len()]),
            JointValues::Each(table) => {
                for name in table.keys() {
                    self.known_joint(joints, &format!("{field}.{name}"), name)?;
                }
                Ok(joints
                    .iter()
                    .map(|j| table.get(j).map(|v| (v.clone(), format!("{field}.{j}"))))
                    .collect())
            }
        }
    }

    /// One value per joint from a number or a table by joint name.
    pub fn per_joint(
        &self,
        joints: &[String],
        field: &str,
        value: &PerJoint,
    ) -> Result<Vec<f64>, Error> {
        match value {
            PerJoint::All(v) => Ok(vec![*v; joints.len()]),
            PerJoint::Each(table) => {
                for name in table.keys() {
                    self.known_joint(joints, &format!("{field}.{name}"), name)?;
                }
                joints
                    .iter()
                    .map(|j| {
                        table.get(j).copied().ok_or_else(|| {
                            self.error(field, Kind::Missing, format!("no value for joint `{j}`"))
                                .about(Subject::Joint(j.clone()))
                        })
                    })
                    .collect()
            }
        }
    }
}
