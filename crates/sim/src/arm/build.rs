//! Building the Rapier world of an arm: bodies with URDF-faithful mass properties, colliders,
//! multibody joints, joint dynamics.

use nalgebra::{SymmetricEigen, Vector3};
use rapier3d_f64::prelude::*;

use super::{pose, scaled, vector, Arm, ArmOptions, Dof, ARM_GROUPS};
use crate::robot::{Geometry, Inertial, JointKind, RobotModel};
use crate::SimError;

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

/// `cap` of `points` chosen by farthest-point sampling (deterministic: it starts at the point
/// farthest from their centroid, then always adds the point farthest from those chosen). Their
/// hull lies inside the original one and keeps its extremes.
fn farthest_points(points: &[Vector], cap: usize) -> Vec<Vector> {
    let centroid = points.iter().fold(Vector::ZERO, |a, p| a + *p) / points.len() as f64;
    let farthest = |distance: &[f64]| {
        distance
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(i, _)| i)
    };
    let mut distance: Vec<f64> = points.iter().map(|p| (*p - centroid).length()).collect();
    let mut chosen = Vec::with_capacity(cap);
    while chosen.len() < cap.min(points.len()) {
        let next = points[farthest(&distance)];
        chosen.push(next);
        for (d, p) in distance.iter_mut().zip(points) {
            *d = d.min((*p - next).length());
        }
    }
    chosen
}

/// A collider for `geometry`; a mesh becomes its convex hull, reduced to at most
/// `hull_vertex_cap` vertices when one is set.
fn collider(
    geometry: &Geometry,
    hull_vertex_cap: Option<usize>,
) -> Result<ColliderBuilder, String> {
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
            let hull = ColliderBuilder::convex_hull(&points)
                .ok_or_else(|| format!("{}: mesh has no convex hull", path.display()))?;
            let vertices: Vec<Vector> = hull
                .shape
                .as_convex_polyhedron()
                .map_or_else(Vec::new, |p| p.points().to_vec());
            match hull_vertex_cap {
                Some(cap) if vertices.len() > cap => {
                    ColliderBuilder::convex_hull(&farthest_points(&vertices, cap))
                        .ok_or_else(|| format!("{}: mesh has no convex hull", path.display()))?
                }
                _ => hull,
            }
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
                    let c = collider(&shape.geometry, options.hull_vertex_cap)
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
            contacts: Vec::new(),
        };
        arm.set_joint_dynamics();
        Ok(arm)
    }

    /// Inserts every joint, parents before children; returns the handle per model joint.
    pub(super) fn insert_joints(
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
    pub(super) fn set_joint_dynamics(&mut self) {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the unit sphere, spread evenly (Fibonacci lattice).
    fn sphere(n: usize) -> Vec<Vector> {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let a = golden * i as f64;
                Vector::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    }

    #[test]
    fn farthest_points_keep_the_cap_cover_the_shape_and_repeat() {
        let points = sphere(600);
        let chosen = farthest_points(&points, 64);
        assert_eq!(chosen.len(), 64);
        assert_eq!(chosen, farthest_points(&points, 64), "deterministic");
        // 64 caps of the sphere's area 4π each span ~0.44 rad: every input point lies within
        // that of a chosen one (greedy farthest-point sampling covers within twice the optimum).
        let cover = points
            .iter()
            .map(|p| {
                chosen
                    .iter()
                    .map(|c| (*p - *c).length())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        assert!(cover < 0.45, "covering radius {cover}");
        // Fewer points than the cap: all of them.
        assert_eq!(farthest_points(&points[..10], 64).len(), 10);
    }
}
