//! A URDF arm simulated by Rapier (f64) in reduced coordinates (one multibody), with the
//! joint-space interface a controller needs.
//!
//! Rapier has no generalized-force API: a joint torque τ is applied as `+τ·axis` on the child
//! body and `−τ·axis` on the parent (a prismatic force as an equal and opposite pair at one
//! point), where the world axis is the DOF's column of `body_jacobian`. The pair cancels on
//! every ancestor DOF, so it is exactly τ on its own DOF. User forces persist in Rapier, so
//! they are reset and re-applied every physics step.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector, Isometry3, Vector3};
use rapier3d_f64::prelude::*;

mod build;
mod contacts;
mod disturbances;
mod dynamics;

pub use build::mass_properties;
pub use dynamics::combine;
use dynamics::scaled;

use crate::profile::{total_torque, TorqueProfile};
use crate::{JointState, Plant, SimError};
use tddob_model::{Inertial, RobotModel};

/// Physics settings of an arm world.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmOptions {
    /// Physics step, s; it divides the control period.
    pub dt: f64,
    /// Rapier solver iterations (substeps) per physics step.
    pub solver_iterations: usize,
    /// Gravity in the world frame, m/s².
    pub gravity: Vector3<f64>,
    /// Ignore the URDF's `<dynamics damping friction>` ("ideal joints").
    pub ideal_joints: bool,
    /// Pose of the root link in the world.
    pub base_pose: Isometry3<f64>,
    /// Build colliders from the URDF's collision geometry.
    pub colliders: bool,
    /// Every link's mass and inertia are multiplied by this (model mismatch: the simulated
    /// arm differs from the URDF a controller's nominal model is taken from).
    pub mass_scale: f64,
    /// Mesh collision hulls keep at most this many vertices (farthest-point sampled); `None`
    /// (the default): the full hull, so contact runs reproduce bit for bit. Contact detection
    /// and every step's bounding boxes scale with it (the Panda's hulls have 102–152).
    pub hull_vertex_cap: Option<usize>,
}

impl Default for ArmOptions {
    fn default() -> Self {
        ArmOptions {
            dt: 1e-3,
            solver_iterations: 1,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            ideal_joints: false,
            base_pose: Isometry3::identity(),
            colliders: true,
            mass_scale: 1.0,
            hull_vertex_cap: None,
        }
    }
}

/// Arm colliders touch obstacles only: self-collision is off (links fixed to each other
/// through empty links, like the Panda's link7 and hand, would otherwise collide).
const ARM_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
const OBSTACLE_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);

/// One degree of freedom as Rapier indexes it.
#[derive(Clone, Debug, PartialEq)]
struct Dof {
    /// Index into the model's joints.
    joint: usize,
    /// Multibody link of the child body.
    link_id: usize,
    /// Index into the multibody's generalized vectors.
    index: usize,
    prismatic: bool,
    child: RigidBodyHandle,
    parent: RigidBodyHandle,
}

/// A URDF arm in a Rapier world: the model plus everything that changes.
pub struct Arm {
    pub model: RobotModel,
    pub options: ArmOptions,
    world: PhysicsWorld,
    /// Rigid body of each link, in model order.
    bodies: Vec<RigidBodyHandle>,
    /// Any multibody joint handle, to reach the multibody.
    handle: MultibodyJointHandle,
    dofs: Vec<Dof>,
    /// Torque held by each DOF, N·m (N).
    torques: Vec<f64>,
    /// External torque profiles per DOF.
    profiles: Vec<Vec<TorqueProfile>>,
    /// Velocity before the last physics step, for the measured acceleration.
    previous_velocity: Vec<f64>,
    time: f64,
    /// Multibody link id of each model link (`None` for a link outside the multibody).
    link_ids: Vec<Option<usize>>,
    /// A payload carried by each link.
    payloads: Vec<Option<Inertial>>,
    /// Payloads to attach and detach at given times.
    payload_schedule: Vec<ScheduledPayload>,
    /// Wrench pulses on links.
    wrenches: Vec<WrenchPulse>,
    /// The static obstacles as added.
    obstacles: Vec<Obstacle>,
    /// Joint-space torque of the contacts of the last physics step, N·m (N), DOF order.
    contact_torque: Vec<f64>,
    /// Sum of contact force magnitudes (normal and friction) of the last physics step, N.
    contact_force: f64,
    /// The contacts of the last physics step, read once from the solver.
    contacts: Vec<Contact>,
    /// The working memory of the joint-space layer, so that a step allocates nothing of its
    /// own (a cell: reading the state, `&self`, fills it too).
    scratch: RefCell<Scratch>,
    /// Wall time spent in Rapier's own step so far, as MuJoCo's `mjData.timer` keeps it: what
    /// the rest of a control step costs is measured against it.
    physics_time: std::time::Duration,
}

/// Buffers of the joint-space layer, sized for the arm's DOFs.
#[derive(Clone, Debug)]
pub(super) struct Scratch {
    /// Linear and angular Jacobian rows of one link at its DOF columns (3×n each).
    pub(super) jv: DMatrix<f64>,
    pub(super) jw: DMatrix<f64>,
    /// `skew(r)·J_ω` and the point Jacobian `J_v − skew(r)·J_ω` (3×n).
    pub(super) rotated: DMatrix<f64>,
    pub(super) point: DMatrix<f64>,
    /// A transposed Jacobian (n×3).
    pub(super) transposed: DMatrix<f64>,
    /// Joint-space vectors (n).
    pub(super) a: DVector<f64>,
    pub(super) b: DVector<f64>,
    pub(super) tau: DVector<f64>,
    /// The true external torque, DOF order.
    pub(super) external: Vec<f64>,
    /// q, q̇ and the mean q̈ of the last physics step, and the payloads' torque (DOF order).
    pub(super) q: Vec<f64>,
    pub(super) qd: Vec<f64>,
    pub(super) qdd: Vec<f64>,
    pub(super) payload: Vec<f64>,
    /// The model's rigid-body scratch, for the payloads' torque.
    pub(super) dynamics: tddob_model::DynamicsData,
}

impl Scratch {
    pub(super) fn new(model: &RobotModel, n: usize) -> Scratch {
        Scratch {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            payload: vec![0.0; n],
            dynamics: model.data(),
            jv: DMatrix::zeros(3, n),
            jw: DMatrix::zeros(3, n),
            rotated: DMatrix::zeros(3, n),
            point: DMatrix::zeros(3, n),
            transposed: DMatrix::zeros(n, 3),
            a: DVector::zeros(n),
            b: DVector::zeros(n),
            tau: DVector::zeros(n),
            external: vec![0.0; n],
        }
    }
}

/// A payload carried by a link over a time window.
#[derive(Clone, Debug, PartialEq)]
pub struct ScheduledPayload {
    /// Model link index.
    pub link: usize,
    /// Mass properties in the link frame.
    pub inertial: Inertial,
    /// Attach and detach times, s (`f64::INFINITY` to keep it).
    pub attach: f64,
    pub detach: f64,
}

/// A force and torque on a link over a time window (world frame, at the link's COM).
#[derive(Clone, Debug, PartialEq)]
pub struct WrenchPulse {
    /// Model link index.
    pub link: usize,
    /// N.
    pub force: Vector3<f64>,
    /// N·m.
    pub torque: Vector3<f64>,
    /// Window [start, end), s.
    pub start: f64,
    pub end: f64,
}

/// One contact point on the arm.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// Model link index.
    pub link: usize,
    /// World point where the solver applied the force, m.
    pub point: Vector3<f64>,
    /// Contact force on the arm (normal and friction), N.
    pub force: Vector3<f64>,
}

/// A static obstacle's shape.
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleShape {
    /// Half extents, m.
    Box {
        half_extents: Vector3<f64>,
    },
    Sphere {
        radius: f64,
    },
    /// Along the obstacle's z, full length.
    Cylinder {
        radius: f64,
        length: f64,
    },
}

/// A static obstacle in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    pub shape: ObstacleShape,
    pub pose: Isometry3<f64>,
    /// Coulomb friction coefficient; 0 makes the contact force purely normal.
    pub friction: f64,
}

fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.coords;
    Pose::from_parts(
        vector(&iso.translation.vector),
        Rotation::from_xyzw(q.x, q.y, q.z, q.w),
    )
}

/// World axis of a DOF: its column of the child's body Jacobian (angular rows for a revolute
/// DOF, linear rows for a prismatic one).
fn world_axis(mb: &Multibody, d: &Dof) -> Vector {
    let j = mb.body_jacobian(d.link_id);
    let r = if d.prismatic { 0 } else { 3 };
    Vector::new(j[(r, d.index)], j[(r + 1, d.index)], j[(r + 2, d.index)])
}

fn isometry(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

impl Arm {
    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get(self.handle)
            .expect("live multibody")
            .0
    }

    /// Number of DOFs.
    pub fn dof_count(&self) -> usize {
        self.dofs.len()
    }

    /// Index of the DOF called `name`.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dofs
            .iter()
            .position(|d| self.model.joints[d.joint].name == name)
    }

    /// Joint positions, rad (m), in DOF order.
    pub fn positions(&self) -> Vec<f64> {
        let mb = self.multibody();
        self.dofs
            .iter()
            .map(|d| {
                let coords = mb.link(d.link_id).expect("live link").joint().coords();
                coords[if d.prismatic { 0 } else { 3 }]
            })
            .collect()
    }

    /// Joint velocities, rad/s (m/s), in DOF order.
    pub fn velocities(&self) -> Vec<f64> {
        let v = self.multibody().generalized_velocity();
        self.dofs.iter().map(|d| v[d.index]).collect()
    }

    /// Sets q and q̇ (DOF order) and updates link poses.
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        let current = self.positions();
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.handle)
            .expect("live multibody");
        let mut displacement = vec![0.0; mb.ndofs()];
        for (i, d) in self.dofs.iter().enumerate() {
            displacement[d.index] = q[i] - current[i];
        }
        mb.apply_displacements(&displacement);
        let mut v = mb.generalized_velocity_mut();
        v.fill(0.0);
        for (i, d) in self.dofs.iter().enumerate() {
            v[d.index] = qd[i];
        }
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.previous_velocity = qd.to_vec();
    }

    /// Joint velocities, rad/s (m/s), in DOF order, into `out`.
    fn velocities_into(&self, out: &mut [f64]) {
        let v = self.multibody().generalized_velocity();
        for (o, d) in out.iter_mut().zip(&self.dofs) {
            *o = v[d.index];
        }
    }

    /// Resets user forces and applies the active wrench pulses, then every DOF's torque (held
    /// plus external profiles).
    fn apply_torques(&mut self) {
        let world = &mut self.world;
        for h in &self.bodies {
            let b = &mut world.bodies[*h];
            b.reset_forces(false);
            b.reset_torques(false);
        }
        let t = self.time;
        for w in self.wrenches.iter().filter(|w| t >= w.start && t < w.end) {
            let body = &mut world.bodies[self.bodies[w.link]];
            body.add_force(vector(&w.force), true);
            body.add_torque(vector(&w.torque), true);
        }
        let mb = world
            .multibody_joints
            .get(self.handle)
            .expect("live multibody")
            .0;
        for (i, d) in self.dofs.iter().enumerate() {
            let tau = self.torques[i] + total_torque(&self.profiles[i], t);
            let axis = world_axis(mb, d);
            let bodies = &mut world.bodies;
            if d.prismatic {
                let point = bodies[d.child].center_of_mass();
                bodies[d.child].add_force_at_point(axis * tau, point, true);
                bodies[d.parent].add_force_at_point(-axis * tau, point, true);
            } else {
                bodies[d.child].add_torque(axis * tau, true);
                bodies[d.parent].add_torque(-axis * tau, true);
            }
        }
    }

    /// One bare `PhysicsWorld::step`, without the joint-space layer (for benchmarks).
    pub fn bare_step(&mut self) {
        self.world.step();
    }

    /// Wall time spent in Rapier's own `PhysicsWorld::step` since the arm was built.
    pub fn physics_time(&self) -> std::time::Duration {
        self.physics_time
    }

    /// One physics step of `options.dt` with the held torques.
    pub fn physics_step(&mut self) {
        let mut previous = std::mem::take(&mut self.previous_velocity);
        self.velocities_into(&mut previous);
        self.previous_velocity = previous;
        self.apply_torques();
        let start = std::time::Instant::now();
        self.world.step();
        self.physics_time += start.elapsed();
        self.time = crate::on_grid(self.time + self.options.dt, self.options.dt);
        self.update_contact_torque();
        // Payloads due at the new time are attached now, so the state read at t carries what
        // acts over [t, t + dt) (a row's tau_ext includes a payload from its first sample on).
        self.update_payloads();
    }

    /// Holds `torques` (DOF order) and advances by `duration` s in physics steps.
    pub fn advance(&mut self, torques: &[f64], duration: f64) -> Result<(), SimError> {
        let steps = (duration / self.options.dt).round();
        if steps < 1.0 || (steps * self.options.dt - duration).abs() > 1e-9 * duration {
            return Err(SimError::Parameter {
                field: "control_period".into(),
                message: format!(
                    "{duration} s is not a whole multiple of the physics step {} s",
                    self.options.dt
                ),
            });
        }
        self.torques.copy_from_slice(torques);
        for _ in 0..steps as usize {
            self.physics_step();
        }
        Ok(())
    }

    /// World pose of every link, model order.
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        let mut poses = Vec::with_capacity(self.bodies.len());
        self.link_poses_into(&mut poses);
        poses
    }

    /// [`Arm::link_poses`] into `poses` (its buffer reused).
    pub fn link_poses_into(&self, poses: &mut Vec<Isometry3<f64>>) {
        poses.clear();
        poses.extend(
            self.bodies
                .iter()
                .map(|h| isometry(self.world.bodies[*h].position())),
        );
    }
}

impl Plant for Arm {
    fn joint_names(&self) -> Vec<String> {
        self.dofs
            .iter()
            .map(|d| self.model.joints[d.joint].name.clone())
            .collect()
    }

    fn read(&self, out: &mut [JointState]) {
        let mut scratch = self.scratch.borrow_mut();
        self.external_torque_into(&mut scratch);
        let mb = self.multibody();
        let v = mb.generalized_velocity();
        for (i, (s, d)) in out.iter_mut().zip(&self.dofs).enumerate() {
            let coords = mb.link(d.link_id).expect("live link").joint().coords();
            let v = v[d.index];
            *s = JointState {
                position: coords[if d.prismatic { 0 } else { 3 }],
                velocity: v,
                acceleration: (v - self.previous_velocity[i]) / self.options.dt,
                external_torque: scratch.external[i],
            };
        }
    }

    fn step(&mut self, torques: &[f64], duration: f64) -> Result<(), SimError> {
        self.advance(torques, duration)
    }

    fn arm(&self) -> Option<&Arm> {
        Some(self)
    }

    fn arm_mut(&mut self) -> Option<&mut Arm> {
        Some(self)
    }
}
