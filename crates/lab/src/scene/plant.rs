//! The plant under control, a linear plant or a URDF arm, and what acts on it: payloads,
//! obstacles, force/torque pulses on links and disturbance torques on joints.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use super::values::default_one;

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
#[serde(
    deny_unknown_fields,
    expecting = "a linear plant table (joint, mass, damping, stiffness)"
)]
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
#[serde(
    deny_unknown_fields,
    expecting = "a URDF plant table (urdf, locked_joints, initial_position, ...)"
)]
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
    pub inertia_repair: tddob_model::InertiaRepair,
    /// Relative floor of the principal moments of inertia.
    #[serde(default = "default_inertia_floor")]
    pub inertia_floor: f64,
}

fn default_inertia_floor() -> f64 {
    tddob_model::inertia::DEFAULT_INERTIA_FLOOR
}

/// The paper plant on a prismatic joint of a URDF arm.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, expecting = "a table of mass, damping, stiffness")]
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

/// A payload on an arm link: a rigid mass attached at `attach` (s), detached at `detach`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(
    deny_unknown_fields,
    expecting = "a payload table (link, mass, com, inertia, attach, detach)"
)]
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
#[serde(
    deny_unknown_fields,
    expecting = "a wrench table (link, force, torque, start, end)"
)]
pub struct WrenchSpec {
    pub link: String,
    #[serde(default)]
    pub force: [f64; 3],
    #[serde(default)]
    pub torque: [f64; 3],
    pub start: f64,
    pub end: f64,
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
