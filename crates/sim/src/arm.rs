//! A URDF arm simulated by Rapier (f64) in reduced coordinates (one multibody), with the
//! joint-space interface a controller needs.
//!
//! Rapier has no generalized-force API: a joint torque τ is applied as `+τ·axis` on the child
//! body and `−τ·axis` on the parent (a prismatic force as an equal and opposite pair at one
//! point), where the world axis is the DOF's column of `body_jacobian`. The pair cancels on
//! every ancestor DOF, so it is exactly τ on its own DOF. User forces persist in Rapier, so
//! they are reset and re-applied every physics step.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, SymmetricEigen, Vector3};
use rapier3d_f64::prelude::*;

use crate::profile::{total_torque, TorqueProfile};
use crate::robot::{Geometry, Inertial, JointKind, RobotModel};
use crate::{JointState, Plant, SimError};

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
    /// Sum of contact normal force magnitudes of the last physics step, N.
    contact_force: f64,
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
    /// Normal force on the arm, N.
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

/// Inertial of two bodies rigidly joined, about their common centre of mass.
pub fn combine(a: &Inertial, b: &Inertial) -> Inertial {
    let mass = a.mass + b.mass;
    let com = (a.com * a.mass + b.com * b.mass) / mass;
    let shifted = |i: &Inertial| {
        let d = i.com - com;
        i.inertia + i.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
    };
    Inertial {
        mass,
        com,
        inertia: shifted(a) + shifted(b),
    }
}

/// A link inertial with mass and inertia multiplied by `scale`.
fn scaled(inertial: Option<Inertial>, scale: f64) -> Option<Inertial> {
    inertial.map(|i| Inertial {
        mass: i.mass * scale,
        inertia: i.inertia * scale,
        ..i
    })
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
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

fn isometry(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

/// Mass properties with principal axes computed robustly: the tensor is scaled to O(1) before
/// the eigen-decomposition (glamx's solver has an absolute threshold that gives tiny tensors,
/// like the Panda fingers', a wrong frame), then scaled back.
pub fn mass_properties(inertial: &Inertial) -> MassProperties {
    let scale = inertial.inertia.amax();
    let (principal, frame) = if scale > 0.0 {
        let eig = SymmetricEigen::new(inertial.inertia / scale);
        let mut basis = eig.eigenvectors;
        if basis.determinant() < 0.0 {
            basis.column_mut(2).neg_mut();
        }
        let rotation = nalgebra::UnitQuaternion::from_matrix(&basis);
        (eig.eigenvalues * scale, rotation)
    } else {
        (Vector3::zeros(), nalgebra::UnitQuaternion::identity())
    };
    let q = frame.coords;
    MassProperties::with_principal_inertia_frame(
        vector(&inertial.com),
        inertial.mass,
        vector(&principal),
        Rotation::from_xyzw(q.x, q.y, q.z, q.w),
    )
}

fn collider(geometry: &Geometry) -> Result<ColliderBuilder, String> {
    Ok(match geometry {
        Geometry::Box { size } => ColliderBuilder::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
        Geometry::Sphere { radius } => ColliderBuilder::ball(*radius),
        Geometry::Cylinder { radius, length } => {
            // URDF cylinders lie along z, Rapier's along y.
            ColliderBuilder::cylinder(length / 2.0, *radius).rotation(Vector::new(
                std::f64::consts::FRAC_PI_2,
                0.0,
                0.0,
            ))
        }
        Geometry::Capsule { radius, length } => ColliderBuilder::capsule_z(length / 2.0, *radius),
        Geometry::Mesh { path, scale } => {
            let scene = mesh_loader::Loader::default()
                .load(path)
                .map_err(|e| format!("{}: cannot load mesh: {e}", path.display()))?;
            let points: Vec<Vector> = scene
                .meshes
                .iter()
                .flat_map(|m| m.vertices.iter())
                .map(|v| {
                    Vector::new(
                        f64::from(v[0]) * scale.x,
                        f64::from(v[1]) * scale.y,
                        f64::from(v[2]) * scale.z,
                    )
                })
                .collect();
            ColliderBuilder::convex_hull(&points)
                .ok_or_else(|| format!("{}: mesh has no convex hull", path.display()))?
        }
    })
}

fn joint_frame_rotation(axis: &Vector3<f64>) -> Rotation {
    // Rapier's free axis is local X: rotate X onto the URDF axis.
    Rotation::from_rotation_arc(Vector::X, vector(axis))
}

impl Arm {
    /// Builds the arm at q = 0 (locked joints at their lock position).
    pub fn new(model: RobotModel, options: ArmOptions) -> Result<Self, SimError> {
        let parameter = |field: &str, message: String| SimError::Parameter {
            field: field.to_string(),
            message,
        };
        if !(options.dt.is_finite() && options.dt > 0.0) {
            return Err(parameter(
                "dt",
                format!("must be finite and > 0, got {}", options.dt),
            ));
        }
        if !(options.mass_scale.is_finite() && options.mass_scale > 0.0) {
            return Err(parameter(
                "mass_scale",
                format!("must be finite and > 0, got {}", options.mass_scale),
            ));
        }
        if options.solver_iterations == 0 {
            return Err(parameter("solver_iterations", "must be at least 1".into()));
        }
        let mut world = PhysicsWorld::new();
        world.gravity = vector(&options.gravity);
        world.integration_parameters.dt = options.dt;
        world.integration_parameters.num_solver_iterations = options.solver_iterations;
        let zero = vec![0.0; model.dofs().count()];
        let poses = model.forward_kinematics(&zero);
        let mut bodies = Vec::with_capacity(model.links.len());
        for (i, link) in model.links.iter().enumerate() {
            let builder = if i == model.root {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic().can_sleep(false)
            };
            let mut body = builder.pose(pose(&(options.base_pose * poses[i]))).build();
            if let Some(inertial) = scaled(link.inertial, options.mass_scale) {
                body.set_additional_mass_properties(mass_properties(&inertial), false);
            }
            let handle = world.bodies.insert(body);
            if options.colliders {
                for (k, shape) in link.collisions.iter().enumerate() {
                    let c = collider(&shape.geometry)
                        .map_err(|m| parameter(&format!("link {} collision {k}", link.name), m))?
                        .position(pose(&shape.origin))
                        .density(0.0)
                        .collision_groups(ARM_GROUPS)
                        .build();
                    world
                        .colliders
                        .insert_with_parent(c, handle, &mut world.bodies);
                }
            }
            bodies.push(handle);
        }
        let handles = Self::insert_joints(&model, &mut world, &bodies)?;
        let handle = *handles
            .iter()
            .flatten()
            .next()
            .ok_or_else(|| parameter("robot", "has no joints".into()))?;
        // A new multibody has a 6-DOF free root until the first step collapses it: settle it
        // with a zero-length step before reading DOF indices.
        world.integration_parameters.dt = 0.0;
        world.step();
        world.integration_parameters.dt = options.dt;
        let mut dofs = Vec::new();
        for (j, joint) in model.joints.iter().enumerate() {
            let Some(h) = handles[j] else { continue };
            if !joint.is_dof() {
                continue;
            }
            let (mb, link_id) = world.multibody_joints.get(h).ok_or_else(|| {
                parameter(&format!("joint {}", joint.name), "was not inserted".into())
            })?;
            let link = mb.link(link_id).expect("link of a live handle");
            dofs.push(Dof {
                joint: j,
                link_id,
                index: link.assembly_id(),
                prismatic: joint.kind == JointKind::Prismatic,
                child: bodies[joint.child],
                parent: bodies[joint.parent],
            });
        }
        let n = dofs.len();
        let link_ids = bodies
            .iter()
            .map(|h| world.multibody_joints.rigid_body_link(*h).map(|l| l.id))
            .collect();
        if let Some((mb, _)) = world.multibody_joints.get_mut(handle) {
            mb.set_self_contacts_enabled(false);
        }
        let links = model.links.len();
        let mut arm = Arm {
            model,
            options,
            world,
            bodies,
            handle,
            dofs,
            torques: vec![0.0; n],
            profiles: vec![Vec::new(); n],
            previous_velocity: vec![0.0; n],
            time: 0.0,
            link_ids,
            payloads: vec![None; links],
            payload_schedule: Vec::new(),
            wrenches: Vec::new(),
            obstacles: Vec::new(),
            contact_torque: vec![0.0; n],
            contact_force: 0.0,
        };
        arm.set_joint_dynamics();
        Ok(arm)
    }

    /// Inserts every joint, parents before children; returns the handle per model joint.
    fn insert_joints(
        model: &RobotModel,
        world: &mut PhysicsWorld,
        bodies: &[RigidBodyHandle],
    ) -> Result<Vec<Option<MultibodyJointHandle>>, SimError> {
        let mut handles = vec![None; model.joints.len()];
        let mut placed = vec![false; model.links.len()];
        placed[model.root] = true;
        let mut progress = true;
        while progress {
            progress = false;
            for (j, joint) in model.joints.iter().enumerate() {
                if !placed[joint.parent] || placed[joint.child] {
                    continue;
                }
                let rotation = joint_frame_rotation(&joint.axis);
                let (locked_axes, frame1) = match (joint.kind, joint.locked_at) {
                    (JointKind::Fixed, _) => (JointAxesMask::LOCKED_FIXED_AXES, joint.origin),
                    (_, Some(q)) => (JointAxesMask::LOCKED_FIXED_AXES, joint.transform(q)),
                    (JointKind::Prismatic, None) => {
                        (JointAxesMask::LOCKED_PRISMATIC_AXES, joint.origin)
                    }
                    (_, None) => (JointAxesMask::LOCKED_REVOLUTE_AXES, joint.origin),
                };
                let mut frame1 = pose(&frame1);
                frame1.rotation *= rotation;
                let mut builder = GenericJointBuilder::new(locked_axes)
                    .local_frame1(frame1)
                    .local_frame2(Pose::from_parts(Vector::ZERO, rotation))
                    .contacts_enabled(false);
                if let (Some([lo, hi]), true) = (joint.limits, joint.is_dof()) {
                    let axis = if joint.kind == JointKind::Prismatic {
                        JointAxis::LinX
                    } else {
                        JointAxis::AngX
                    };
                    builder = builder.limits(axis, [lo, hi]);
                }
                let h = world.multibody_joints.insert(
                    bodies[joint.parent],
                    bodies[joint.child],
                    builder.build(),
                    true,
                );
                if h.is_none() {
                    return Err(SimError::Parameter {
                        field: format!("joint {}", joint.name),
                        message: "Rapier refused the joint (does it close a loop?)".into(),
                    });
                }
                handles[j] = h;
                placed[joint.child] = true;
                progress = true;
            }
        }
        Ok(handles)
    }

    /// Clears Rapier's default 0.1 N·m·s/rad damping and applies the URDF's own dynamics
    /// unless the joints are ideal.
    fn set_joint_dynamics(&mut self) {
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.handle)
            .expect("live multibody");
        mb.damping_mut().fill(0.0);
        mb.frictions_mut().fill(0.0);
        if self.options.ideal_joints {
            return;
        }
        for d in &self.dofs {
            let j = &self.model.joints[d.joint];
            mb.damping_mut()[d.index] = j.damping;
            mb.frictions_mut()[d.index] = j.friction;
        }
    }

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

    /// Makes a prismatic DOF the paper's plant `m q̈ + b q̇ + k q = τ`: the child link's mass
    /// becomes `mass` (kg, inertia kept), the DOF gets damping `damping` (N·s/m) and a spring
    /// `stiffness` (N/m) to q = 0, both implicit in Rapier.
    pub fn set_linear_plant(
        &mut self,
        dof: usize,
        mass: f64,
        damping: f64,
        stiffness: f64,
    ) -> Result<(), SimError> {
        let d = self
            .dofs
            .get(dof)
            .cloned()
            .ok_or_else(|| SimError::Parameter {
                field: "plant".into(),
                message: format!("no DOF {dof}"),
            })?;
        if !d.prismatic {
            return Err(SimError::Parameter {
                field: format!("joint {}", self.model.joints[d.joint].name),
                message: "the paper plant needs a prismatic joint".into(),
            });
        }
        // The scene's mass replaces the URDF's in the model itself, so M(q), g(q) and the
        // nominal model all see the plant that is simulated.
        let child = self.model.joints[d.joint].child;
        let link = &mut self.model.links[child];
        let mut inertial = link.inertial.unwrap_or(Inertial {
            mass,
            com: Vector3::zeros(),
            inertia: Matrix3::identity() * 1e-3,
        });
        inertial.mass = mass;
        link.inertial = Some(inertial);
        self.refresh_mass_properties(child);
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.handle)
            .expect("live multibody");
        mb.damping_mut()[d.index] = damping;
        mb.link_mut(d.link_id)
            .expect("live link")
            .joint
            .set_spring(0, stiffness, 0.0);
        Ok(())
    }

    /// Attaches `payload` (an inertial in the link frame) to model link `link`, or detaches
    /// the link's payload with `None`. The link's mass properties become the URDF inertial
    /// plus the payload.
    pub fn set_payload(&mut self, link: usize, payload: Option<Inertial>) {
        self.payloads[link] = payload;
        self.refresh_mass_properties(link);
    }

    /// Gives a link's Rapier body the mass properties of [`Arm::simulated_inertial`].
    fn refresh_mass_properties(&mut self, link: usize) {
        let props = self
            .simulated_inertial(link)
            .map_or_else(MassProperties::default, |i| mass_properties(&i));
        let body = &mut self.world.bodies[self.bodies[link]];
        body.set_additional_mass_properties(props, true);
        body.recompute_mass_properties_from_colliders(&self.world.colliders);
    }

    /// Schedules a payload; it is attached and detached at the start of the physics step that
    /// begins at or after the given times.
    pub fn schedule_payload(&mut self, payload: ScheduledPayload) {
        self.payload_schedule.push(payload);
    }

    /// Attaches and detaches scheduled payloads whose time has come.
    fn update_payloads(&mut self) {
        let t = self.time;
        let changes: Vec<(usize, Option<Inertial>)> = self
            .payload_schedule
            .iter()
            .filter_map(|p| {
                let wanted = (t >= p.attach && t < p.detach).then_some(p.inertial);
                (self.payloads[p.link].is_some() != wanted.is_some()).then_some((p.link, wanted))
            })
            .collect();
        for (link, payload) in changes {
            self.set_payload(link, payload);
        }
    }

    /// Adds a wrench pulse.
    pub fn add_wrench(&mut self, wrench: WrenchPulse) {
        self.wrenches.push(wrench);
    }

    /// Adds a static obstacle.
    pub fn add_obstacle(&mut self, obstacle: &Obstacle) {
        let builder = match &obstacle.shape {
            ObstacleShape::Box { half_extents: h } => ColliderBuilder::cuboid(h.x, h.y, h.z),
            ObstacleShape::Sphere { radius } => ColliderBuilder::ball(*radius),
            ObstacleShape::Cylinder { radius, length } => ColliderBuilder::cylinder(
                length / 2.0,
                *radius,
            )
            .rotation(Vector::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0)),
        };
        let body = self
            .world
            .bodies
            .insert(RigidBodyBuilder::fixed().pose(pose(&obstacle.pose)));
        let collider = builder
            .collision_groups(OBSTACLE_GROUPS)
            .friction(obstacle.friction)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .build();
        self.world
            .colliders
            .insert_with_parent(collider, body, &mut self.world.bodies);
        self.obstacles.push(obstacle.clone());
    }

    /// The obstacles as world poses and URDF-style geometry, for drawing.
    pub fn obstacle_shapes(&self) -> Vec<(Isometry3<f64>, Geometry)> {
        self.obstacles
            .iter()
            .map(|o| {
                let g = match &o.shape {
                    ObstacleShape::Box { half_extents } => Geometry::Box {
                        size: half_extents * 2.0,
                    },
                    ObstacleShape::Sphere { radius } => Geometry::Sphere { radius: *radius },
                    ObstacleShape::Cylinder { radius, length } => Geometry::Cylinder {
                        radius: *radius,
                        length: *length,
                    },
                };
                (o.pose, g)
            })
            .collect()
    }

    /// Linear Jacobian (3×n, DOF columns) of a world point fixed to model link `link`.
    pub fn point_jacobian(&self, link: usize, point: &Vector3<f64>) -> Option<DMatrix<f64>> {
        let id = self.link_ids[link]?;
        let mb = self.multibody();
        let (jv, jw) = self.dof_columns(mb.body_jacobian(id));
        let c = self.world.bodies[self.bodies[link]].center_of_mass();
        let r = point - Vector3::new(c.x, c.y, c.z);
        let rotate = DMatrix::from_column_slice(3, 3, skew(&r).as_slice());
        Some(jv - rotate * jw)
    }

    /// World centre of mass of a model link's payload, if it carries one.
    pub fn payload_position(&self, link: usize) -> Option<Vector3<f64>> {
        let p = self.payloads[link]?;
        Some(self.link_poses()[link] * nalgebra::Point3::from(p.com)).map(|p| p.coords)
    }

    /// The true external joint torque at the current state, DOF order: injected profiles,
    /// the gravity of payloads, wrench pulses and the contacts of the last physics step.
    pub fn external_torque(&self) -> Vec<f64> {
        let mut tau = DVector::from_vec(self.contact_torque.clone());
        for (i, profile) in self.profiles.iter().enumerate() {
            tau[i] += total_torque(profile, self.time);
        }
        for (link, p) in self.payloads.iter().enumerate() {
            let (Some(p), Some(at)) = (p, self.payload_position(link)) else {
                continue;
            };
            if let Some(j) = self.point_jacobian(link, &at) {
                tau += j.transpose() * (self.options.gravity * p.mass);
            }
        }
        for w in self.active_wrenches() {
            let Some(id) = self.link_ids[w.link] else {
                continue;
            };
            let (jv, jw) = self.dof_columns(self.multibody().body_jacobian(id));
            tau += jv.transpose() * w.force + jw.transpose() * w.torque;
        }
        tau.as_slice().to_vec()
    }

    fn active_wrenches(&self) -> impl Iterator<Item = &WrenchPulse> {
        let t = self.time;
        self.wrenches
            .iter()
            .filter(move |w| t >= w.start && t < w.end)
    }

    /// Sum of contact normal force magnitudes of the last physics step, N.
    pub fn contact_force(&self) -> f64 {
        self.contact_force
    }

    /// Contacts of the last physics step on the arm.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::new();
        let dt = self.options.dt;
        for pair in self.world.contact_pairs() {
            for m in pair.manifolds() {
                let n = m.data.normal;
                for pt in &m.points {
                    let impulse = pt.data.impulse;
                    if impulse == 0.0 {
                        continue;
                    }
                    // The manifold normal points from collider 1 to collider 2.
                    let sides = [
                        (m.data.rigid_body1, pt.data.solver_dp1, -1.0),
                        (m.data.rigid_body2, pt.data.solver_dp2, 1.0),
                    ];
                    for (body, dp, sign) in sides {
                        let Some(body) = body else { continue };
                        if let Some(link) = self.bodies.iter().position(|b| *b == body) {
                            let c = self.world.bodies[body].center_of_mass() + dp;
                            let f = n * (impulse / dt * sign);
                            out.push(Contact {
                                link,
                                point: Vector3::new(c.x, c.y, c.z),
                                force: Vector3::new(f.x, f.y, f.z),
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// Maps the last step's contacts to joint space, `Σ J(p)ᵀ F`.
    fn update_contact_torque(&mut self) {
        let mut tau = DVector::zeros(self.dofs.len());
        let mut total = 0.0;
        for c in self.contacts() {
            total += c.force.norm();
            if let Some(j) = self.point_jacobian(c.link, &c.point) {
                tau += j.transpose() * c.force;
            }
        }
        self.contact_torque = tau.as_slice().to_vec();
        self.contact_force = total;
    }

    /// Adds an external torque profile on a DOF (see [`Arm::dof_index`]).
    pub fn add_torque_profile(&mut self, dof: usize, profile: TorqueProfile) {
        self.profiles[dof].push(profile);
    }

    /// World axis of a DOF: its column of the child's body Jacobian (angular rows for a
    /// revolute DOF, linear rows for a prismatic one).
    fn world_axis(&self, mb: &Multibody, d: &Dof) -> Vector {
        let j = mb.body_jacobian(d.link_id);
        let r = if d.prismatic { 0 } else { 3 };
        Vector::new(j[(r, d.index)], j[(r + 1, d.index)], j[(r + 2, d.index)])
    }

    /// Resets user forces and applies every DOF's torque (held plus external profiles).
    fn apply_torques(&mut self) {
        for h in &self.bodies {
            let b = &mut self.world.bodies[*h];
            b.reset_forces(false);
            b.reset_torques(false);
        }
        let mb = self
            .world
            .multibody_joints
            .get(self.handle)
            .expect("live multibody")
            .0;
        let pairs: Vec<(Dof, Vector, f64)> = self
            .dofs
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let tau = self.torques[i] + total_torque(&self.profiles[i], self.time);
                (d.clone(), self.world_axis(mb, d), tau)
            })
            .collect();
        let wrenches: Vec<WrenchPulse> = self.active_wrenches().cloned().collect();
        for w in wrenches {
            let body = &mut self.world.bodies[self.bodies[w.link]];
            body.add_force(vector(&w.force), true);
            body.add_torque(vector(&w.torque), true);
        }
        for (d, axis, tau) in pairs {
            if d.prismatic {
                let point = self.world.bodies[d.child].center_of_mass();
                self.world.bodies[d.child].add_force_at_point(axis * tau, point, true);
                self.world.bodies[d.parent].add_force_at_point(-axis * tau, point, true);
            } else {
                self.world.bodies[d.child].add_torque(axis * tau, true);
                self.world.bodies[d.parent].add_torque(-axis * tau, true);
            }
        }
    }

    /// One bare `PhysicsWorld::step`, without the joint-space layer (for benchmarks).
    pub fn bare_step(&mut self) {
        self.world.step();
    }

    /// One physics step of `options.dt` with the held torques.
    pub fn physics_step(&mut self) {
        self.previous_velocity = self.velocities();
        self.update_payloads();
        self.apply_torques();
        self.world.step();
        self.time += self.options.dt;
        self.update_contact_torque();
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

    /// A link's mass properties as simulated: the URDF inertial times `mass_scale`, plus the
    /// payload it carries.
    fn simulated_inertial(&self, link: usize) -> Option<Inertial> {
        let own = scaled(self.model.links[link].inertial, self.options.mass_scale);
        match (own, self.payloads[link]) {
            (Some(a), Some(b)) => Some(combine(&a, &b)),
            (a, b) => a.or(b),
        }
    }

    /// `M(q) = Σ m·J_vᵀJ_v + J_ωᵀ·I·J_ω` and `g(q) = −Σ m·J_vᵀ·g` at the current state, from
    /// Rapier's body Jacobians and the given link inertials.
    fn dynamics_with(
        &self,
        inertial: impl Fn(usize) -> Option<Inertial>,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.dofs.len();
        let (mut m, mut g) = (DMatrix::zeros(n, n), DVector::zeros(n));
        let poses = self.link_poses();
        let mb = self.multibody();
        for (link, pose) in poses.iter().enumerate() {
            let (Some(i), Some(id)) = (inertial(link), self.link_ids[link]) else {
                continue;
            };
            let com = pose * nalgebra::Point3::from(i.com);
            let Some(jv) = self.point_jacobian(link, &com.coords) else {
                continue;
            };
            let (_, jw) = self.dof_columns(mb.body_jacobian(id));
            let r = pose.rotation.to_rotation_matrix();
            let inertia = r.matrix() * i.inertia * r.matrix().transpose();
            m += i.mass * jv.transpose() * &jv + jw.transpose() * inertia * &jw;
            g -= jv.transpose() * (self.options.gravity * i.mass);
        }
        (m, g)
    }

    /// The joint-space mass matrix `M(q)` of the arm as simulated (mass scale and payloads
    /// included). Rapier's own LU is of its augmented mass (M + dt·damping + armature).
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        self.dynamics_with(|l| self.simulated_inertial(l)).0
    }

    /// The joint torques `g(q)` that hold the simulated arm still against gravity, N·m (N).
    pub fn gravity_torque(&self) -> DVector<f64> {
        self.dynamics_with(|l| self.simulated_inertial(l)).1
    }

    /// `M(q)` and `g(q)` of the URDF model alone, what a model-based controller knows: no
    /// mass scale, no payload.
    pub fn nominal_dynamics(&self) -> (DMatrix<f64>, DVector<f64>) {
        self.dynamics_with(|l| self.model.links[l].inertial)
    }

    /// Linear and angular Jacobian rows restricted to the DOF columns (3×n each).
    fn dof_columns(
        &self,
        jac: &nalgebra::OMatrix<f64, nalgebra::U6, nalgebra::Dyn>,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = self.dofs.len();
        let mut jv = DMatrix::zeros(3, n);
        let mut jw = DMatrix::zeros(3, n);
        for (c, d) in self.dofs.iter().enumerate() {
            for r in 0..3 {
                jv[(r, c)] = jac[(r, d.index)];
                jw[(r, c)] = jac[(r + 3, d.index)];
            }
        }
        (jv, jw)
    }

    /// Rapier's free acceleration of the last substep (before constraints), DOF order.
    pub fn free_acceleration(&self) -> Vec<f64> {
        let a = self.multibody().generalized_acceleration();
        self.dofs.iter().map(|d| a[d.index]).collect()
    }

    /// World pose of every link, model order.
    pub fn link_poses(&self) -> Vec<Isometry3<f64>> {
        self.bodies
            .iter()
            .map(|h| isometry(self.world.bodies[*h].position()))
            .collect()
    }

    /// Kinetic plus gravitational potential energy, J.
    pub fn energy(&self) -> f64 {
        let qd = DVector::from_vec(self.velocities());
        let kinetic = 0.5 * (qd.transpose() * self.mass_matrix() * &qd)[(0, 0)];
        let g = &self.options.gravity;
        let potential: f64 = self
            .bodies
            .iter()
            .map(|h| {
                let b = &self.world.bodies[*h];
                let props = &b.mass_properties().local_mprops;
                if props.inv_mass == 0.0 {
                    return 0.0;
                }
                let c = b.center_of_mass();
                -(c.x * g.x + c.y * g.y + c.z * g.z) / props.inv_mass
            })
            .sum();
        kinetic + potential
    }
}

impl Plant for Arm {
    fn joint_names(&self) -> Vec<String> {
        self.dofs
            .iter()
            .map(|d| self.model.joints[d.joint].name.clone())
            .collect()
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn read(&self, out: &mut [JointState]) {
        let q = self.positions();
        let v = self.velocities();
        let external = self.external_torque();
        for (i, s) in out.iter_mut().enumerate() {
            *s = JointState {
                position: q[i],
                velocity: v[i],
                acceleration: (v[i] - self.previous_velocity[i]) / self.options.dt,
                external_torque: external[i],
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
