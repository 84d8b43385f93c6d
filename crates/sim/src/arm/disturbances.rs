//! What the scene does to the arm: the paper plant on a prismatic joint, payloads, wrench
//! pulses, torque profiles and static obstacles.

use nalgebra::{Isometry3, Matrix3, Vector3};
use rapier3d_f64::prelude::*;

use super::{
    mass_properties, pose, Arm, Obstacle, ObstacleShape, ScheduledPayload, WrenchPulse,
    OBSTACLE_GROUPS,
};
use crate::profile::TorqueProfile;
use crate::SimError;
use tddob_model::{Geometry, Inertial};

impl Arm {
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
    pub(super) fn refresh_mass_properties(&mut self, link: usize) {
        let props = self
            .simulated_inertial(link)
            .map_or_else(MassProperties::default, |i| mass_properties(&i));
        let body = &mut self.world.bodies[self.bodies[link]];
        body.set_additional_mass_properties(props, true);
        body.recompute_mass_properties_from_colliders(&self.world.colliders);
    }

    /// Schedules a payload; it is attached and detached at the start of the physics step that
    /// begins at or after the given times (a time on the step grid is that step exactly).
    pub fn schedule_payload(&mut self, payload: ScheduledPayload) {
        let dt = self.options.dt;
        self.payload_schedule.push(ScheduledPayload {
            attach: crate::on_grid(payload.attach, dt),
            detach: crate::on_grid(payload.detach, dt),
            ..payload
        });
        self.update_payloads();
    }

    /// Attaches and detaches scheduled payloads whose time has come.
    pub(super) fn update_payloads(&mut self) {
        let t = self.time;
        // By index, not through a collected list: this runs every physics step.
        for i in 0..self.payload_schedule.len() {
            let p = &self.payload_schedule[i];
            let wanted = (t >= p.attach && t < p.detach).then_some(p.inertial);
            if self.payloads[p.link].is_some() != wanted.is_some() {
                self.set_payload(p.link, wanted);
            }
        }
    }

    /// Adds a wrench pulse.
    pub fn add_wrench(&mut self, wrench: WrenchPulse) {
        let dt = self.options.dt;
        self.wrenches.push(WrenchPulse {
            start: crate::on_grid(wrench.start, dt),
            end: crate::on_grid(wrench.end, dt),
            ..wrench
        });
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

    /// World centre of mass of a model link's payload, if it carries one.
    pub fn payload_position(&self, link: usize) -> Option<Vector3<f64>> {
        self.payloads[link]?;
        self.payload_position_at(link, &self.link_poses())
    }

    /// [`Arm::payload_position`] with the world pose of every link, `link_poses` (model order).
    pub fn payload_position_at(
        &self,
        link: usize,
        link_poses: &[Isometry3<f64>],
    ) -> Option<Vector3<f64>> {
        let p = self.payloads[link]?;
        Some((link_poses[link] * nalgebra::Point3::from(p.com)).coords)
    }

    /// Adds an external torque profile on a DOF (see [`Arm::dof_index`]).
    pub fn add_torque_profile(&mut self, dof: usize, profile: TorqueProfile) {
        self.profiles[dof].push(profile.on_grid(self.options.dt));
    }

    pub(super) fn active_wrenches(&self) -> impl Iterator<Item = &WrenchPulse> {
        let t = self.time;
        self.wrenches
            .iter()
            .filter(move |w| t >= w.start && t < w.end)
    }
}
