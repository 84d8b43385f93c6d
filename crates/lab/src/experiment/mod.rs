//! An experiment in the shape of MuJoCo's `mj_step(m, d)`: the immutable [`Experiment`] (the
//! model, built once from a scene), the plain [`RunState`] (the data), and [`step`], which moves
//! the state and its plant by one control period (measure → estimate → control → apply) and
//! returns the [`Row`] every output reads. [`run`] is a loop over it.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};
pub use tddob_analysis::LinearPlant;
use tddob_control::{Controller, JointSample};
use tddob_model::Inertial;
use tddob_model::{DynamicsData, RobotModel};
use tddob_sim::Contact;

use crate::scene::{ReferenceSpec, Variant};

mod build;
mod checks;
pub(crate) mod controller;
pub mod estimator;
mod plant;
mod reference;
pub mod sensors;
mod step;
mod twin;

pub use build::build;
pub use checks::input_files;
pub use controller::{
    compensation, controller_from_parameters, joint_law, q_filter, LawParameterError, LawParameters,
};
pub use plant::{MAX_COLLISION_MESH_BYTES, MAX_SHAPE_PAIRS};
pub use reference::reference_at;
pub use sensors::{SensorState, Sensors};
pub use step::{model_feedforward, run, step, RunState};
pub use twin::NoiseTwin;

/// The event when an external force first acts on the arm, a contact or a `[[wrench]]` (at
/// the row after it).
pub const FIRST_CONTACT: &str = "first contact";
/// The event when the estimator's collision detection starts.
pub const COLLISION_DETECTED: &str = "collision detected";

/// Velocity magnitude past which a run counts as diverged, rad/s (m/s).
pub const DIVERGENCE_VELOCITY: f64 = 1e4;

/// A metric window `(name, start, end)`, s.
pub type Window = (String, f64, f64);

/// An event `(time, text)`, s. The text is shared, so a row carries it without copying.
pub type Event = (f64, Arc<str>);

/// What a controller and an estimator know of the plant: the URDF model (never the simulated
/// arm, its mass scale or its payloads) and the paper plant's m, b, k.
#[derive(Clone, Debug)]
pub struct NominalModel {
    /// The URDF arm, with gravity in its root frame.
    pub arm: Option<ArmModel>,
    /// The paper's linear plant `m q̈ + b q̇ + k q = τ` (a linear plant, or `plant.linear` on an
    /// arm's prismatic joint).
    pub linear: Option<LinearPlant>,
}

/// The nominal model of an arm.
#[derive(Clone, Debug)]
pub struct ArmModel {
    pub robot: RobotModel,
    /// Gravity in the root link's frame, m/s².
    pub gravity: Vector3<f64>,
    /// Pose of the root link in the world.
    pub base_pose: Isometry3<f64>,
}

impl ArmModel {
    /// `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)` of the URDF model (recursive Newton–Euler), N·m (N).
    pub fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        self.robot.inverse_dynamics(q, qd, qdd, &self.gravity)
    }

    /// The contact force `F̂` (world frame, N) at the origin of `link` (world, m) that explains
    /// the joint torques `tau` at positions `q` (see [`RobotModel::estimate_wrench`]), with the
    /// scratch `data` of the model: no allocation.
    pub fn estimate_force(
        &self,
        data: &mut DynamicsData,
        q: &[f64],
        link: usize,
        tau: &[f64],
        damping: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (force, _, at) = self.robot.estimate_wrench_into(data, q, link, tau, damping);
        let origin = (self.base_pose * nalgebra::Point3::from(at)).coords;
        (self.base_pose.rotation * force, origin)
    }
}

/// The working memory of the terms a step takes from the nominal URDF model (the reference
/// controllers' feed-forward, the contact force estimate), sized once for the model.
#[derive(Clone, Debug)]
pub struct ModelScratch {
    pub(crate) dynamics: DynamicsData,
    q: Vec<f64>,
    qd: Vec<f64>,
    ubar: Vec<f64>,
    zero: Vec<f64>,
    tau: Vec<f64>,
}

impl ModelScratch {
    /// Buffers for `model`'s degrees of freedom.
    pub fn new(model: &ArmModel) -> ModelScratch {
        let n = model.robot.dofs().count();
        ModelScratch {
            dynamics: model.robot.data(),
            q: vec![0.0; n],
            qd: vec![0.0; n],
            ubar: vec![0.0; n],
            zero: vec![0.0; n],
            tau: vec![0.0; n],
        }
    }
}

/// A payload of the scene, on a model link.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    /// Model link index and name.
    pub link: usize,
    pub link_name: String,
    /// Mass properties in the link frame.
    pub inertial: Inertial,
    /// Attach and detach times as the scene gives them, s.
    pub attach: f64,
    pub detach: f64,
}

/// How the plant is simulated, for the analysis that predicts it.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantFacts {
    /// Physics steps per control period (Rapier's semi-implicit Euler), `None` for the exact
    /// integration of a linear plant.
    pub substeps: Option<usize>,
    /// Every simulated link mass and inertia is the URDF's times this.
    pub mass_scale: f64,
    /// The scene has obstacles the arm may touch.
    pub obstacles: bool,
    /// Each DOF's viscous damping as simulated, N·m·s/rad (N·s/m): the URDF's `<dynamics
    /// damping>`, zero with `plant.ideal_joints` (and for a linear plant, whose own damping is
    /// in its model). Rapier treats it implicitly, `(M + dt·D)q̈ = τ − D q̇`.
    pub joint_damping: Vec<f64>,
    /// Each DOF's Coulomb friction as simulated, N·m (N), the same way.
    pub joint_friction: Vec<f64>,
}

/// Everything fixed about an experiment once its scene is read: the model of `mj_step(m, d)`.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// The scene's name, the file it came from and the SHA-256 of its text and overrides.
    pub name: String,
    pub scene_file: PathBuf,
    pub scene_hash: String,
    pub joints: Vec<String>,
    /// T, s.
    pub period: f64,
    /// Number of control samples.
    pub steps: usize,
    /// The scene's `duration`, s.
    pub duration: f64,
    pub variant: Variant,
    pub controller: Controller,
    pub references: Vec<ReferenceSpec>,
    /// m̂ per joint, kg·m² (kg).
    pub nominal_inertia: Vec<f64>,
    /// The scene's `controller.nominal_scale` (already in `nominal_inertia`).
    pub nominal_scale: f64,
    pub switch_on_time: f64,
    /// Named metric windows.
    pub windows: Vec<Window>,
    /// |q̇| limits per joint from the URDF, rad/s (m/s).
    pub velocity_limits: Vec<Option<f64>>,
    /// Things worth knowing that do not stop the run (what the URDF loader repaired, empty
    /// windows). The analysis adds its own (see [`crate::analysis::Prediction`]).
    pub warnings: Vec<String>,
    /// Discrete events known in advance, in time order (DOB on, payloads).
    pub events: Vec<Event>,
    /// The torque that holds q0 (N·m), where the estimate starts with
    /// `initial_estimate = "hold"`.
    pub hold_torque: Option<Vec<f64>>,
    /// The external-torque estimator of `[estimator]`.
    pub estimator: estimator::Estimator,
    /// What the controller and estimator know of the plant.
    pub nominal: NominalModel,
    pub sensors: Sensors,
    /// The scene's disturbance torques as (joint index, profile).
    pub disturbances: Vec<(usize, tddob_sim::TorqueProfile)>,
    pub payloads: Vec<Payload>,
    pub plant: PlantFacts,
    /// q at t = 0 as the plant starts, rad (m).
    pub initial_position: Vec<f64>,
}

/// What the sensors report at one control sample, per joint: the only thing a controller or
/// an estimator sees of the plant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Measurement {
    pub joints: Vec<JointSample>,
}

impl Measurement {
    /// q, rad (m).
    pub fn positions(&self) -> Vec<f64> {
        self.joints.iter().map(|s| s.position).collect()
    }

    /// q̇, rad/s (m/s).
    pub fn velocities(&self) -> Vec<f64> {
        self.joints.iter().map(|s| s.velocity).collect()
    }
}

/// One joint at one control sample, as every output sees it: the truth, and what the sensors
/// reported to the controller.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointRow {
    /// The true q at t, rad (m).
    pub q: f64,
    /// The true q̇ at t.
    pub qd: f64,
    /// The true mean acceleration over [t, t+T], produced by the torque applied then: `tau`,
    /// or with `sensors.actuation_delay = d` the `tau` of d rows before.
    pub qdd: f64,
    /// q, q̇ and q̈ at t as the controller saw them (encoder, differentiators, noise, latency).
    pub q_meas: f64,
    pub qd_meas: f64,
    pub qdd_meas: f64,
    pub q_ref: f64,
    /// The true tracking error `q_ref − q`, wrapped to (−π, π] on a continuous joint.
    pub e: f64,
    /// Torque the law commanded at t, within its limit, N·m (N): applied over [t, t+T], or
    /// `sensors.actuation_delay` samples later.
    pub tau: f64,
    /// Torque the law asked for before the limit.
    pub tau_commanded: f64,
    pub saturated: bool,
    /// The observer's estimate d̂ at t.
    pub d_hat: f64,
    /// `τ − m̂·q̈`: the disturbance the observer estimates, with the true acceleration.
    pub d_lumped: f64,
    /// The true external torque at t: every force that acts besides the joint torque.
    pub tau_ext: f64,
    /// The estimator's τ̂_ext at t (of the external torque over the last period).
    pub tau_ext_hat: f64,
}

/// The contact forces on an arm over one control period (its last physics step).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactSample {
    /// An external force acted: a contact or a `[[wrench]]` pulse (what collision detection
    /// is scored against).
    pub external: bool,
    /// Sum of the contact force magnitudes (normal and friction), N.
    pub force_magnitude: f64,
    /// Every contact: point and force, world frame (empty unless [`Outputs::contacts`]).
    pub contacts: Vec<Contact>,
    /// The estimate at `estimator.contact_link`, beside the true total force (only with
    /// [`Outputs::wrench`]).
    pub wrench: Option<WrenchSample>,
}

/// The contact force estimate `F̂ = (Jᵀ)⁺τ̂_ext` at a link, and the truth, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WrenchSample {
    /// The total external force on the arm: Rapier's contacts and the wrench pulses, N.
    pub force: Vector3<f64>,
    /// F̂, N.
    pub force_estimate: Vector3<f64>,
    /// The link origin F̂ acts at, m.
    pub origin: Vector3<f64>,
}

/// The arm as a 3D view draws it at t.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WorldSample {
    /// World pose of every model link.
    pub link_poses: Vec<Isometry3<f64>>,
    /// World position of every payload carried, m.
    pub payloads: Vec<Vector3<f64>>,
}

/// One control period: what [`step`] returns and every output reads.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Row {
    /// t, s.
    pub time: f64,
    pub joints: Vec<JointRow>,
    /// Events of this row in order: those due at or before t, a collision detected at t, and
    /// the first contact at t + T.
    pub events: Vec<Event>,
    /// Contacts over [t, t + T) (arms only).
    pub contact: Option<ContactSample>,
    /// Link poses and payloads at t (arms only, with [`Outputs::world`]).
    pub world: Option<WorldSample>,
    /// Time and reason, when the plant left its bounds during this period.
    pub divergence: Option<(f64, String)>,
}

/// What a run produced, besides the rows it streamed.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub rows: usize,
    /// Time and reason, if the simulation left its bounds.
    pub divergence: Option<(f64, String)>,
    /// Simulated time at which an interrupt (Ctrl-C, SIGTERM) stopped the run.
    pub interrupted: Option<f64>,
}

/// What [`step`] computes beyond the joints, the events and the contact force: the outputs
/// only some sinks read. Each is computed at a row only when asked for (a run asks its
/// sinks, [`RowSink::wants`]); by default none is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Outputs {
    /// Link poses and payload positions ([`Row::world`]).
    pub world: bool,
    /// Every contact point and its force ([`ContactSample::contacts`]).
    pub contacts: bool,
    /// The contact force estimate at `estimator.contact_link` beside the true force
    /// ([`ContactSample::wrench`]).
    pub wrench: bool,
}

impl Outputs {
    /// Everything.
    pub const ALL: Outputs = Outputs {
        world: true,
        contacts: true,
        wrench: true,
    };
}

impl std::ops::BitOr for Outputs {
    type Output = Outputs;
    fn bitor(self, other: Outputs) -> Outputs {
        Outputs {
            world: self.world || other.world,
            contacts: self.contacts || other.contacts,
            wrench: self.wrench || other.wrench,
        }
    }
}

/// How the caller asks a run to stop (Ctrl-C, SIGTERM, a Python call's own interrupt): [`run`]
/// stops at the next sample, so its outputs stay valid. Clones share the request; a token
/// reaches only the runs it is passed to. Two tokens are equal when they share it.
#[derive(Clone, Debug, Default)]
pub struct StopToken(Arc<AtomicBool>);

impl PartialEq for StopToken {
    fn eq(&self, other: &StopToken) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl StopToken {
    /// A token no one has asked to stop yet.
    pub fn new() -> StopToken {
        StopToken::default()
    }

    /// Asks every run holding this token (or a clone) to stop.
    pub fn stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// True once [`StopToken::stop`] was called.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Receives every row of a run, in order; a failed record (`E`, the sink's own error: a full
/// disk, a closed stream) ends the run with it.
pub trait RowSink<E> {
    /// What this sink reads of the row at `time` (s) beyond its joints, events and contact
    /// force; nothing by default.
    fn wants(&self, _time: f64) -> Outputs {
        Outputs::default()
    }

    fn record(&mut self, row: &Row) -> Result<(), E>;

    /// The noise-free twin's row of the same sample (`metrics.sensor_noise`), after
    /// [`RowSink::record`] of the run's own, for as long as the twin runs (its last row is
    /// the one it diverged in, if it does). Ignored by default.
    fn record_twin(&mut self, _twin: &Row) {}
}
