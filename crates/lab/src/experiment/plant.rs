//! The plant of a scene: a linear plant or a Rapier arm, with its disturbances.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use tddob_model::{InertiaPolicy, LoadOptions};
use tddob_sim::{
    Arm, ArmOptions, LinearPlant, LinearPlantModel, LinearPlantState, Obstacle, ObstacleShape,
    Plant, ScheduledPayload, TorqueProfile, WrenchPulse,
};

use super::Payload;
use crate::error::{Error, Kind, Subject};
use crate::scene::{
    DisturbanceSpec, LinearPlantSpec, LoadedScene, ObstacleSpec, PlantSpec, UrdfSpec,
};

/// Most pairs of an arm's collision shape and an obstacle (shapes × obstacles), checked when the
/// URDF is loaded, before any collider is built: Rapier tests each pair every physics step (a
/// Panda has 11 shapes; 100,000 boxes took 133 s for 10 samples).
pub const MAX_SHAPE_PAIRS: usize = 10_000;

/// Most bytes of collision mesh files read to build an arm's colliders (a mesh as often as a
/// shape uses it), checked on the files' sizes before any is read: each is read whole for its
/// convex hull. The Panda's take 4 MB.
pub const MAX_COLLISION_MESH_BYTES: u64 = 256 << 20;

/// The plant and the payloads it carries (scene order).
pub(super) fn build_plant(scene: &LoadedScene) -> Result<(Box<dyn Plant>, Vec<Payload>), Error> {
    let s = &scene.scene;
    let plant: Box<dyn Plant> = match &s.plant {
        PlantSpec::Linear(LinearPlantSpec {
            joint,
            mass,
            damping,
            stiffness,
            initial_position,
        }) => {
            let disturbance = disturbances(scene, std::slice::from_ref(joint))?
                .into_iter()
                .map(|(_, profile)| profile.on_grid(s.control_period))
                .collect();
            for (section, empty) in [
                ("payload", s.payload.is_empty()),
                ("obstacle", s.obstacle.is_empty()),
                ("wrench", s.wrench.is_empty()),
            ] {
                if !empty {
                    return Err(scene.error(section, Kind::Inconsistent, "needs a URDF plant"));
                }
            }
            let model = LinearPlantModel {
                joint: joint.clone(),
                mass: *mass,
                damping: *damping,
                stiffness: *stiffness,
                disturbance,
            };
            model.validate().map_err(|e| sim_error(scene, e))?;
            Box::new(LinearPlant {
                model,
                state: LinearPlantState {
                    position: *initial_position,
                    ..LinearPlantState::default()
                },
            })
        }
        PlantSpec::Urdf(spec) => {
            let (arm, payloads) = build_arm(scene, spec)?;
            return Ok((Box::new(arm), payloads));
        }
    };
    Ok((plant, Vec::new()))
}

fn isometry(position: &[f64; 3], rpy: &[f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Builds the Rapier arm of a scene with its disturbances.
fn build_arm(scene: &LoadedScene, spec: &UrdfSpec) -> Result<(Arm, Vec<Payload>), Error> {
    let s = &scene.scene;
    let base = scene.path.parent().unwrap_or(std::path::Path::new("."));
    let model = tddob_model::load(
        &base.join(&spec.urdf),
        &LoadOptions {
            package_paths: spec.package_paths.iter().map(|p| base.join(p)).collect(),
            locked: spec.locked_joints.clone(),
            initial: spec.initial_position.clone(),
            inertia: InertiaPolicy {
                repair: spec.inertia_repair,
                floor: spec.inertia_floor,
            },
        },
    )?;
    let shapes: usize = model.links.iter().map(|l| l.collisions.len()).sum();
    let pairs = shapes.saturating_mul(s.obstacle.len());
    if spec.colliders && pairs > MAX_SHAPE_PAIRS {
        return Err(scene.error(
            "obstacle",
            Kind::TooLarge,
            format!(
                "the arm's {shapes} collision shapes × {} obstacles = {pairs} pairs to test every physics step, more than the limit of {MAX_SHAPE_PAIRS}; simplify the URDF's <collision> elements, use fewer obstacles, or set plant.colliders = false",
                s.obstacle.len()
            ),
        ));
    }
    if spec.colliders && !s.obstacle.is_empty() {
        collision_mesh_bytes(scene, &model)?;
    }
    let ratio = s.control_period / spec.physics_dt;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio {
        return Err(scene.error(
            "control_period",
            Kind::Inconsistent,
            format!(
                "{} s is not a whole multiple of plant.physics_dt = {} s",
                s.control_period, spec.physics_dt
            ),
        ));
    }
    let options = ArmOptions {
        dt: spec.physics_dt,
        solver_iterations: spec.solver_iterations,
        gravity: Vector3::from(spec.gravity),
        ideal_joints: spec.ideal_joints,
        base_pose: isometry(&spec.base_position, &spec.base_rpy),
        // Self-collision is off, so without an obstacle nothing can touch: the arm's colliders
        // would only cost their bounding boxes every step (11 % of a Panda run).
        colliders: spec.colliders && !s.obstacle.is_empty(),
        mass_scale: spec.mass_scale,
        hull_vertex_cap: (spec.hull_vertices > 0).then_some(spec.hull_vertices),
    };
    let mut arm = Arm::new(model, options).map_err(|e| sim_error(scene, e))?;
    let joints = arm.joint_names();
    let mut q0: Vec<f64> = arm.model.dofs().map(|j| j.default_position()).collect();
    for (name, value) in &spec.initial_position {
        // A mimic leader is held where the loader put it: from this very value (a follower
        // given one is the loader's error).
        let held = arm
            .model
            .joints
            .iter()
            .any(|j| &j.name == name && j.locked_at.is_some());
        if held {
            continue;
        }
        let dof = scene.known_joint(&joints, &format!("plant.initial_position.{name}"), name)?;
        q0[dof] = *value;
    }
    arm.set_state(&q0, &vec![0.0; joints.len()]);
    if let Some(linear) = &spec.linear {
        let dof = scene.known_joint(&joints, "plant.linear.joint", &linear.joint)?;
        arm.set_linear_plant(dof, linear.mass, linear.damping, linear.stiffness)
            .map_err(|e| sim_error(scene, e))?;
    }
    for (dof, profile) in disturbances(scene, &joints)? {
        arm.add_torque_profile(dof, profile);
    }
    let link = |field: String, name: &str, arm: &Arm| {
        arm.model.link_index(name).ok_or_else(|| {
            let names: Vec<&str> = arm.model.links.iter().map(|l| l.name.as_str()).collect();
            scene
                .error(
                    field,
                    Kind::UnknownName,
                    format!("unknown link `{name}`; the links are {}", names.join(", ")),
                )
                .about(Subject::Link(name.to_string()))
        })
    };
    let mut payloads = Vec::with_capacity(s.payload.len());
    for (i, p) in s.payload.iter().enumerate() {
        let payload = Payload {
            link: link(format!("payload[{i}].link"), &p.link, &arm)?,
            link_name: p.link.clone(),
            inertial: tddob_model::Inertial {
                mass: p.mass,
                com: Vector3::from(p.com),
                inertia: Matrix3::from_diagonal(&Vector3::from(p.inertia)),
            },
            attach: p.attach,
            detach: p.detach,
        };
        arm.schedule_payload(ScheduledPayload {
            link: payload.link,
            inertial: payload.inertial,
            attach: payload.attach,
            detach: payload.detach,
        });
        payloads.push(payload);
    }
    for o in &s.obstacle {
        arm.add_obstacle(&obstacle(o));
    }
    for (i, w) in s.wrench.iter().enumerate() {
        let l = link(format!("wrench[{i}].link"), &w.link, &arm)?;
        arm.add_wrench(WrenchPulse {
            link: l,
            force: Vector3::from(w.force),
            torque: Vector3::from(w.torque),
            start: w.start,
            end: w.end,
        });
    }
    Ok((arm, payloads))
}

/// The bytes of the collision meshes the colliders are built from, refused past
/// [`MAX_COLLISION_MESH_BYTES`] from the files' sizes.
fn collision_mesh_bytes(
    scene: &LoadedScene,
    model: &tddob_model::RobotModel,
) -> Result<u64, Error> {
    let (mut total, mut meshes) = (0u64, 0usize);
    for link in &model.links {
        for shape in &link.collisions {
            if let tddob_model::Geometry::Mesh {
                path,
                missing: None,
                ..
            } = &shape.geometry
            {
                // A file that cannot be read is the mesh reader's error, named there.
                total += std::fs::metadata(path).map_or(0, |m| m.len());
                meshes += 1;
            }
        }
    }
    if total > MAX_COLLISION_MESH_BYTES {
        return Err(scene.error(
            "obstacle",
            Kind::TooLarge,
            format!(
                "the arm's {meshes} collision meshes take {} MiB, more than the limit of {} MiB read to build colliders; simplify them, or set plant.colliders = false",
                total >> 20,
                MAX_COLLISION_MESH_BYTES >> 20
            ),
        ));
    }
    Ok(total)
}

fn obstacle(spec: &ObstacleSpec) -> Obstacle {
    match spec {
        ObstacleSpec::Box {
            half_extents,
            position,
            rpy,
            friction,
        } => Obstacle {
            shape: ObstacleShape::Box {
                half_extents: Vector3::from(*half_extents),
            },
            pose: isometry(position, rpy),
            friction: *friction,
        },
        ObstacleSpec::Sphere {
            radius,
            position,
            friction,
        } => Obstacle {
            shape: ObstacleShape::Sphere { radius: *radius },
            pose: isometry(position, &[0.0; 3]),
            friction: *friction,
        },
        ObstacleSpec::Cylinder {
            radius,
            length,
            position,
            rpy,
            friction,
        } => Obstacle {
            shape: ObstacleShape::Cylinder {
                radius: *radius,
                length: *length,
            },
            pose: isometry(position, rpy),
            friction: *friction,
        },
    }
}

/// A plant error as a scene error on the `plant` table (or the URDF's own error).
fn sim_error(scene: &LoadedScene, e: tddob_sim::SimError) -> Error {
    match e {
        tddob_sim::SimError::Parameter { field, message } => {
            scene.error(format!("plant.{field}"), Kind::OutOfRange, message)
        }
        tddob_sim::SimError::Robot(e) => Error::Robot(e),
    }
}

/// The scene's disturbance torques as (joint index in `joints`, profile); unknown joints are
/// errors naming the entry.
pub(super) fn disturbances(
    scene: &LoadedScene,
    joints: &[String],
) -> Result<Vec<(usize, TorqueProfile)>, Error> {
    scene
        .scene
        .disturbance
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let (target, profile) = torque_profile(d);
            let index = scene.known_joint(joints, &format!("disturbance[{i}].joint"), target)?;
            Ok((index, profile))
        })
        .collect()
}

/// The joint a disturbance acts on and its time profile.
fn torque_profile(d: &DisturbanceSpec) -> (&str, TorqueProfile) {
    match d {
        DisturbanceSpec::Step {
            joint,
            start,
            end,
            value,
        } => (
            joint,
            TorqueProfile::Step {
                start: *start,
                end: *end,
                value: *value,
            },
        ),
        DisturbanceSpec::Sine {
            joint,
            start,
            amplitude,
            frequency,
            phase,
        } => (
            joint,
            TorqueProfile::Sine {
                start: *start,
                amplitude: *amplitude,
                frequency: *frequency,
                phase: *phase,
            },
        ),
    }
}
