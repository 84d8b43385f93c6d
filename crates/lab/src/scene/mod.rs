//! Scene files: the immutable description of one experiment, read from TOML.
//!
//! A scene is parsed once (with `--set key=value` overrides applied to the TOML tree first),
//! checked field by field, and never changes while the experiment runs.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::error::Error;

pub mod check;
mod parse;

pub use parse::{hash, hash_bytes, load, not_a_file, parse, read_file, MAX_SCENE_BYTES};

/// One experiment.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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

/// The plant under control.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    tag = "type",
    rename_all = "kebab-case",
    expecting = "a plant table with type = \"linear\" or \"urdf\""
)]
pub enum PlantSpec {
    /// `1/(m s² + b s + k)`, one joint.
    Linear(LinearPlantSpec),
    /// A URDF arm simulated by Rapier.
    Urdf(Box<UrdfSpec>),
}

/// The paper's linear plant.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinearPlantSpec {
    /// Joint name used in outputs.
    pub joint: String,
    /// m, kg.
    pub mass: f64,
    /// b, N·s/m.
    #[serde(default)]
    pub damping: f64,
    /// k, N/m.
    #[serde(default)]
    pub stiffness: f64,
    /// Initial position, m.
    #[serde(default)]
    pub initial_position: f64,
}

/// A URDF arm and its physics settings.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UrdfSpec {
    /// URDF file, relative to the scene file.
    pub urdf: PathBuf,
    /// Folders searched for `package://` (relative to the scene file).
    #[serde(default)]
    pub package_paths: Vec<PathBuf>,
    /// Movable joints held fixed at a position, rad (m).
    #[serde(default)]
    pub locked_joints: BTreeMap<String, f64>,
    /// Initial q per joint; joints not named start at 0 (or mid-range if 0 is outside the limits).
    #[serde(default)]
    pub initial_position: BTreeMap<String, f64>,
    /// Root link position, m, and roll-pitch-yaw, rad.
    #[serde(default)]
    pub base_position: [f64; 3],
    #[serde(default)]
    pub base_rpy: [f64; 3],
    /// Physics step, s; must divide the control period.
    #[serde(default = "default_physics_dt")]
    pub physics_dt: f64,
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: usize,
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Ignore the URDF's joint damping and friction.
    #[serde(default)]
    pub ideal_joints: bool,
    #[serde(default = "default_true")]
    pub colliders: bool,
    /// Vertices a mesh collision hull keeps (farthest-point sampled); 0 (the default): the full
    /// hull. 64 saves ~8 % of a Panda contact run for at most 5.5 mm of hull.
    #[serde(default)]
    pub hull_vertices: usize,
    /// Multiplies every simulated link mass (the controller keeps the nominal model).
    #[serde(default = "default_one")]
    pub mass_scale: f64,
    /// Turn a prismatic joint into the paper plant `m q̈ + b q̇ + k q = τ`.
    #[serde(default)]
    pub linear: Option<LinearJointSpec>,
    /// Which link inertias the loader repairs (see the README, "Bring your own arm").
    #[serde(default)]
    pub inertia_repair: tddob_sim::robot::InertiaRepair,
    /// Relative floor of the principal moments of inertia.
    #[serde(default = "default_inertia_floor")]
    pub inertia_floor: f64,
}

fn default_inertia_floor() -> f64 {
    tddob_sim::robot::inertia::DEFAULT_INERTIA_FLOOR
}

/// The paper plant on a prismatic joint of a URDF arm.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinearJointSpec {
    pub joint: String,
    /// kg.
    pub mass: f64,
    /// N·s/m.
    #[serde(default)]
    pub damping: f64,
    /// N/m.
    #[serde(default)]
    pub stiffness: f64,
}

fn default_physics_dt() -> f64 {
    1e-3
}
fn default_solver_iterations() -> usize {
    1
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn default_true() -> bool {
    true
}
fn default_one() -> f64 {
    1.0
}

/// A payload on an arm link: a rigid mass attached at `attach` (s), detached at `detach`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    pub link: String,
    /// kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    #[serde(default)]
    pub com: [f64; 3],
    /// Principal inertia about the COM in link axes, kg·m²; a point mass by default.
    #[serde(default)]
    pub inertia: [f64; 3],
    #[serde(default)]
    pub attach: f64,
    #[serde(default = "infinity")]
    pub detach: f64,
}

/// A static obstacle.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    tag = "shape",
    rename_all = "kebab-case",
    deny_unknown_fields,
    expecting = "an obstacle table with shape = \"box\", \"sphere\" or \"cylinder\""
)]
pub enum ObstacleSpec {
    Box {
        /// Half extents, m.
        half_extents: [f64; 3],
        position: [f64; 3],
        #[serde(default)]
        rpy: [f64; 3],
        #[serde(default)]
        friction: f64,
    },
    Sphere {
        radius: f64,
        position: [f64; 3],
        #[serde(default)]
        friction: f64,
    },
    Cylinder {
        radius: f64,
        /// Full length along the obstacle's z, m.
        length: f64,
        position: [f64; 3],
        #[serde(default)]
        rpy: [f64; 3],
        #[serde(default)]
        friction: f64,
    },
}

/// A force (N) and torque (N·m) in world axes on a link's COM over `[start, end)` s.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WrenchSpec {
    pub link: String,
    #[serde(default)]
    pub force: [f64; 3],
    #[serde(default)]
    pub torque: [f64; 3],
    pub start: f64,
    pub end: f64,
}

/// The sensors: encoders, velocity and acceleration sources, noise (standard deviations),
/// latency and actuation delay.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// rad (m).
    #[serde(default)]
    pub position_noise: f64,
    /// rad/s (m/s).
    #[serde(default)]
    pub velocity_noise: f64,
    /// rad/s² (m/s²).
    #[serde(default)]
    pub acceleration_noise: f64,
    /// Control samples between a command and its application.
    #[serde(default)]
    pub actuation_delay: usize,
    /// Seed of the noise.
    #[serde(default)]
    pub seed: u64,
    /// Encoder counts per revolution (per metre on a prismatic joint) that quantize q; none:
    /// q is not quantized.
    #[serde(default)]
    pub encoder_resolution: Option<PerJoint>,
    /// Where q̇ comes from: a velocity sensor (with `velocity_noise`), the encoder's backward
    /// difference, or a filtered differentiator of it.
    #[serde(default = "default_velocity_sensor")]
    pub velocity: DerivativeSpec,
    /// Where the measured q̈ (`td-direct`'s, and the CSV's `qdd_meas`) comes from: an
    /// accelerometer (with `acceleration_noise` and `accelerometer_bias`), the backward
    /// difference of the measured q̇, or a filtered differentiator of it.
    #[serde(default = "default_acceleration_sensor")]
    pub acceleration: DerivativeSpec,
    /// Constant accelerometer bias, rad/s² (m/s²).
    #[serde(default)]
    pub accelerometer_bias: f64,
    /// Control samples between a sample and the controller seeing it (latency).
    #[serde(default)]
    pub measurement_delay: usize,
}

/// A derivative sensor: `"measured"` (`velocity`) or `"accelerometer"` (`acceleration`),
/// `"difference"`, or `{ type = "filtered", bandwidth = ω }` (rad/s).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "must be a sensor (\"measured\" for sensors.velocity, \"accelerometer\" for sensors.acceleration), \"difference\", or { type = \"filtered\", bandwidth = ω } with ω in rad/s"
)]
pub enum DerivativeSpec {
    Named(DerivativeSource),
    Filtered(FilteredDerivative),
}

/// The named derivative sources.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DerivativeSource {
    /// A velocity sensor (for `velocity` only).
    Measured,
    /// An accelerometer (for `acceleration` only).
    Accelerometer,
    /// The backward difference `(x_k − x_{k−1})/T`.
    Difference,
}

/// `{ type = "filtered", bandwidth = ω }`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FilteredDerivative {
    #[serde(rename = "type")]
    pub kind: FilteredTag,
    /// ω, rad/s.
    pub bandwidth: f64,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum FilteredTag {
    Filtered,
}

fn default_velocity_sensor() -> DerivativeSpec {
    DerivativeSpec::Named(DerivativeSource::Measured)
}

fn default_acceleration_sensor() -> DerivativeSpec {
    DerivativeSpec::Named(DerivativeSource::Accelerometer)
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            position_noise: 0.0,
            velocity_noise: 0.0,
            acceleration_noise: 0.0,
            actuation_delay: 0,
            seed: 0,
            encoder_resolution: None,
            velocity: default_velocity_sensor(),
            acceleration: default_acceleration_sensor(),
            accelerometer_bias: 0.0,
            measurement_delay: 0,
        }
    }
}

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
}

/// A number for every joint, or a table of numbers by joint name.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "must be a number, or a table of numbers by joint name"
)]
pub enum PerJoint {
    All(f64),
    Each(BTreeMap<String, f64>),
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

/// The controller: outer PD loop and the DOB variant, the same on every joint.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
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

/// One external disturbance torque on a joint.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    tag = "type",
    rename_all = "kebab-case",
    deny_unknown_fields,
    expecting = "a disturbance table with type = \"step\" or \"sine\""
)]
pub enum DisturbanceSpec {
    /// `value` N·m from `start` to `end` (s).
    Step {
        joint: String,
        #[serde(default)]
        start: f64,
        #[serde(default = "infinity")]
        end: f64,
        value: f64,
    },
    /// `amplitude·sin(2π·frequency·(t − start) + phase)` from `start` on; Hz, rad.
    Sine {
        joint: String,
        #[serde(default)]
        start: f64,
        amplitude: f64,
        frequency: f64,
        #[serde(default)]
        phase: f64,
    },
}

fn infinity() -> f64 {
    f64::INFINITY
}

/// Named time windows `[start, end)` (s) over which the metrics are computed, besides the
/// automatic `all`, `before_switch_on` and `after_switch_on`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    #[serde(default)]
    pub windows: BTreeMap<String, [f64; 2]>,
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

    /// An error about `field` of this scene.
    pub fn error(&self, field: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Scene {
            file: self.path.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// `name` is one of the plant's `joints`, or an error about `field` that lists them.
    pub fn known_joint(&self, joints: &[String], field: &str, name: &str) -> Result<usize, Error> {
        joints.iter().position(|j| j == name).ok_or_else(|| {
            self.error(
                field,
                format!(
                    "unknown joint `{name}`; the plant's joints are {}",
                    joints.join(", ")
                ),
            )
        })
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
                        table
                            .get(j)
                            .copied()
                            .ok_or_else(|| self.error(field, format!("no value for joint `{j}`")))
                    })
                    .collect()
            }
        }
    }
}

/// The name serde reads and writes for a unit variant (e.g. `"td-delayed"`), so that scene
/// files, outputs and messages spell it one way.
pub fn serde_name<T: serde::Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::new(),
    }
}
