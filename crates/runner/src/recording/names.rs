//! The leaf of the recording: entity names, the timeline, the per-run layout and the 3D eye.
//! The 3D world, the blueprint and the read-back stand on it.

use std::path::Path;

use nalgebra::Vector3;
use rerun::EntityPath;

use crate::error::Error;
use crate::experiment::Experiment;

/// The timeline of every entity, s.
pub const TIMELINE: &str = "sim_time";

/// Root of the 3D entities.
pub const WORLD: &str = "world";

/// The subtree of one joint's signals of a group, `/<prefix>/<group>/<joint>`, under `prefix`
/// (empty, or `compare/<controller>`); the joint name is one path part, escaped as needed.
pub fn joint_group(prefix: &str, group: &str, joint: &str) -> EntityPath {
    EntityPath::parse_forgiving(&join(prefix, group)).join(&EntityPath::new(vec![joint.into()]))
}

/// The entity of one signal of one joint, under `prefix`.
pub fn signal_entity(prefix: &str, group: &str, joint: &str, signal: &str) -> EntityPath {
    joint_group(prefix, group, joint).join(&EntityPath::new(vec![signal.into()]))
}

/// The run-wide contact force magnitude's entity (below a prefix), N.
pub const CONTACT_FORCE: &str = "contact/force";

/// The entity of a run-wide signal (e.g. [`CONTACT_FORCE`]) under `prefix`.
pub fn run_entity(prefix: &str, path: &str) -> EntityPath {
    EntityPath::parse_forgiving(&join(prefix, path))
}

/// `prefix/path`, or `path` alone for an empty prefix.
pub fn join(prefix: &str, path: &str) -> String {
    if prefix.is_empty() {
        path.to_string()
    } else {
        format!("{prefix}/{path}")
    }
}

/// Entity of the event log.
pub const EVENTS: &str = "events";

/// What a recording shows besides the rows: fixed per run.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    pub joints: Vec<String>,
    /// |τ| limit per joint, N·m (N), drawn as ±lines on the torque plot; infinite: none.
    pub torque_limits: Vec<f64>,
    /// Length of the run, s.
    pub duration: f64,
    /// The scene has obstacles: the contact force magnitude is recorded and plotted.
    pub contact: bool,
    /// Link and λ of the contact force estimate drawn in 3D.
    pub contact_estimate: Option<(usize, f64)>,
}

impl Layout {
    pub fn of(experiment: &Experiment) -> Self {
        Layout {
            joints: experiment.joints.clone(),
            torque_limits: experiment
                .controller
                .joints
                .iter()
                .map(|j| j.law.torque_limit)
                .collect(),
            duration: experiment.steps as f64 * experiment.period,
            contact: experiment.plant.obstacles,
            contact_estimate: experiment.estimator.contact_force_link(),
        }
    }
}

/// A 3D eye: where it is, what it looks at, which way is up (world frame, m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eye {
    pub position: Vector3<f64>,
    pub look_target: Vector3<f64>,
    pub up: Vector3<f64>,
}

/// A recording error about the file `path`.
pub fn recording_error(path: &Path, e: impl Into<crate::error::Cause>) -> Error {
    Error::Recording {
        path: path.to_path_buf(),
        source: e.into(),
    }
}
