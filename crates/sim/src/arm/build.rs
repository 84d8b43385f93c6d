//! Building the Rapier world of an arm: bodies with URDF-faithful mass properties, colliders,
//! multibody joints, joint dynamics.

use nalgebra::{SymmetricEigen, Vector3};
use rapier3d_f64::prelude::*;

use super::{pose, scaled, vector, Arm, ArmOptions, Dof, ARM_GROUPS};
use crate::SimError;
use tddob_model::{Geometry, Inertial, JointKind, RobotError, RobotModel};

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

/// A mesh with at most this many vertices as stored (an STL repeats each vertex about six
/// times) is hulled from them as they are. A bigger one is hulled from its distinct vertices,
/// and when more than this many are distinct, from one vertex per cell of the coarsest grid
/// that keeps at most this many (so the hull is at most a cell diagonal inside the exact one,
/// and a warning gives that distance). Measured on the 2-core machine (parry 0.31, dev profile):
/// a smooth sphere whose every vertex is on the hull, the worst case, takes 4.0 s from 480 000
/// stored (80 000 distinct) vertices, 0.70 s from the distinct ones, and about 0.1 s from
/// 20 000; the shipped Panda and UR5 meshes have at most 900, so their hulls are unchanged.
pub const HULL_INPUT_POINTS: usize = 20_000;

/// A mesh collider as built, shared by every link that uses the same file at the same scale.
#[derive(Clone)]
struct Hull {
    collider: ColliderBuilder,
    /// Set when the hull was computed from a grid's cells: the warning.
    reduced: Option<String>,
}

/// Why a collision shape has no collider.
#[derive(Clone, Debug, thiserror::Error)]
pub(super) enum HullError {
    /// Its mesh was not read (shared: a mesh used by many links fails once).
    #[error(transparent)]
    Mesh(std::sync::Arc<tddob_model::mesh::MeshError>),
    #[error("{}: mesh has no convex hull", .0.display())]
    NoHull(std::path::PathBuf),
    /// Its mesh file was not found: the loader's reason.
    #[error("{0}")]
    Missing(String),
}

/// Mesh hulls computed during one build, by file and scale: a mesh used by many
/// links is read and hulled once.
#[derive(Default)]
pub(super) struct HullCache {
    hulls: std::collections::HashMap<(std::path::PathBuf, [u64; 3]), Result<Hull, HullError>>,
    /// How many hulls were computed (not taken from the cache).
    pub computed: usize,
}

/// The distinct points, in the order they first appear.
fn distinct(points: &[Vector]) -> Vec<Vector> {
    let mut seen = std::collections::HashSet::with_capacity(points.len());
    points
        .iter()
        .filter(|p| seen.insert([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]))
        .copied()
        .collect()
}

/// At most `cap` of `points` (`cap >= 8`): on the coarsest cubic grid over their bounding box
/// that has at most `cap` occupied cells (tried from 1024 cells along the longest side,
/// shrinking), the point of each cell farthest from the box's centre, in the order the cells
/// are first met. Returns them and the cell diagonal.
fn grid_reduced(points: &[Vector], cap: usize) -> (Vec<Vector>, f64) {
    let (lo, hi) = points.iter().fold(
        (
            Vector::splat(f64::INFINITY),
            Vector::splat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let centre = (lo + hi) * 0.5;
    let side = (hi - lo).max_element().max(f64::MIN_POSITIVE);
    let mut cells_per_side = 1024.0_f64;
    loop {
        let cell = side / cells_per_side;
        let mut index = std::collections::HashMap::new();
        let mut chosen: Vec<Vector> = Vec::new();
        for p in points {
            let key = ((*p - lo) / cell).floor();
            let key = [key.x as i64, key.y as i64, key.z as i64];
            match index.entry(key) {
                std::collections::hash_map::Entry::Vacant(e) => {
                    e.insert(chosen.len());
                    chosen.push(*p);
                }
                std::collections::hash_map::Entry::Occupied(e) => {
                    let kept = &mut chosen[*e.get()];
                    if (*p - centre).length() > (*kept - centre).length() {
                        *kept = *p;
                    }
                }
            }
        }
        if chosen.len() <= cap || cells_per_side <= 1.0 {
            return (chosen, cell * 3f64.sqrt());
        }
        // Occupied cells of a surface grow as the square of the resolution.
        let shrink = (cap as f64 / chosen.len() as f64).sqrt() * 0.95;
        cells_per_side = (cells_per_side * shrink).floor().max(1.0);
    }
}

/// The convex hull collider of a mesh file, bounded in cost by [`HULL_INPUT_POINTS`], reduced
/// to at most `hull_vertex_cap` vertices when one is set.
fn mesh_hull(
    path: &std::path::Path,
    scale: &Vector3<f64>,
    hull_vertex_cap: Option<usize>,
) -> Result<Hull, HullError> {
    let mut points: Vec<Vector> = tddob_model::mesh::vertices(path, scale)
        .map_err(|e| HullError::Mesh(e.into()))?
        .iter()
        .map(|v| Vector::new(v.x, v.y, v.z))
        .collect();
    let mut reduced = None;
    if points.len() > HULL_INPUT_POINTS {
        points = distinct(&points);
        if points.len() > HULL_INPUT_POINTS {
            let (kept, diagonal) = grid_reduced(&points, HULL_INPUT_POINTS);
            reduced = Some(format!(
                "{}: {} distinct vertices, hulled from {} of them (one per grid cell): the hull lies within {diagonal:.3e} m inside the exact one",
                path.display(),
                points.len(),
                kept.len()
            ));
            points = kept;
        }
    }
    let no_hull = || HullError::NoHull(path.to_path_buf());
    let hull = ColliderBuilder::convex_hull(&points).ok_or_else(no_hull)?;
    let vertices: Vec<Vector> = hull
        .shape
        .as_convex_polyhedron()
        .map_or_else(Vec::new, |p| p.points().to_vec());
    let collider = match hull_vertex_cap {
        Some(cap) if vertices.len() > cap => {
            ColliderBuilder::convex_hull(&farthest_points(&vertices, cap)).ok_or_else(no_hull)?
        }
        _ => hull,
    };
    Ok(Hull { collider, reduced })
}

impl HullCache {
    /// The hull of a mesh, computed on first use.
    fn get(
        &mut self,
        path: &std::path::Path,
        scale: &Vector3<f64>,
        hull_vertex_cap: Option<usize>,
    ) -> Result<Hull, HullError> {
        let key = (
            path.to_path_buf(),
            [scale.x.to_bits(), scale.y.to_bits(), scale.z.to_bits()],
        );
        if let Some(hull) = self.hulls.get(&key) {
            return hull.clone();
        }
        self.computed += 1;
        let hull = mesh_hull(path, scale, hull_vertex_cap);
        self.hulls.insert(key, hull.clone());
        hull
    }
}

/// A collider for `geometry`; a mesh becomes its convex hull (see [`mesh_hull`]), from `cache`.
/// `Ok` also carries a hull's reduction warning the first time it is computed.
fn collider(
    geometry: &Geometry,
    hull_vertex_cap: Option<usize>,
    cache: &mut HullCache,
) -> Result<(ColliderBuilder, Option<String>), HullError> {
    Ok(match geometry {
        Geometry::Box { size } => (
            ColliderBuilder::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
            None,
        ),
        Geometry::Sphere { radius } => (ColliderBuilder::ball(*radius), None),
        Geometry::Cylinder { radius, length } => {
            // URDF cylinders lie along z, Rapier's along y.
            (
                ColliderBuilder::cylinder(length / 2.0, *radius).rotation(Vector::new(
                    std::f64::consts::FRAC_PI_2,
                    0.0,
                    0.0,
                )),
                None,
            )
        }
        Geometry::Capsule { radius, length } => {
            (ColliderBuilder::capsule_z(length / 2.0, *radius), None)
        }
        Geometry::Mesh {
            missing: Some(why), ..
        } => return Err(HullError::Missing(why.clone())),
        Geometry::Mesh { path, scale, .. } => {
            let computed = cache.computed;
            let hull = cache.get(path, scale, hull_vertex_cap)?;
            let fresh = cache.computed > computed;
            (hull.collider, hull.reduced.filter(|_| fresh))
        }
    })
}

fn joint_frame_rotation(axis: &Vector3<f64>) -> Rotation {
    // Rapier's free axis is local X: rotate X onto the URDF axis.
    Rotation::from_rotation_arc(Vector::X, vector(axis))
}

impl Arm {
    /// Builds the arm at q = 0 (locked joints at their lock position).
    pub fn new(mut model: RobotModel, options: ArmOptions) -> Result<Self, SimError> {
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
        if options.colliders {
            let hulled: Vec<String> = model
                .links
                .iter()
                .filter_map(|l| {
                    let files: Vec<String> = l
                        .collisions
                        .iter()
                        .filter_map(|c| match &c.geometry {
                            Geometry::Mesh { path, .. } => Some(
                                path.file_name()
                                    .unwrap_or_default()
                                    .to_string_lossy()
                                    .into_owned(),
                            ),
                            _ => None,
                        })
                        .collect();
                    (!files.is_empty()).then(|| format!("{} ({})", l.name, files.join(", ")))
                })
                .collect();
            if !hulled.is_empty() {
                model.warnings.push(format!(
                    "collision meshes are simulated by their convex hulls: {}",
                    hulled.join(", ")
                ));
            }
        }
        let mut bodies = Vec::with_capacity(model.links.len());
        let mut hulls = HullCache::default();
        let mut reduced = Vec::new();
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
                    let element = format!("link {} collision {k}", link.name);
                    let (c, warning) = collider(
                        &shape.geometry,
                        options.hull_vertex_cap,
                        &mut hulls,
                    )
                    .map_err(|e| match e {
                        // A file the loader did not find: the URDF's error.
                        HullError::Missing(message) => SimError::Robot(RobotError::Invalid {
                            path: model.source.clone(),
                            line: None,
                            element: element.clone(),
                            message,
                        }),
                        e => parameter(&element, e.to_string()),
                    })?;
                    reduced.extend(warning.map(|w| format!("{element}: {w}")));
                    let c = c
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
        model.warnings.extend(reduced);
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
        let scratch = std::cell::RefCell::new(super::Scratch::new(&model, n));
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
            scratch,
            physics_time: std::time::Duration::ZERO,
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
    fn a_mesh_is_hulled_once_per_file_and_scale() {
        let cube =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/urdfs/cube.obj");
        let mut cache = HullCache::default();
        let one = Vector3::new(1.0, 1.0, 1.0);
        for _ in 0..5 {
            cache.get(&cube, &one, None).unwrap();
        }
        assert_eq!(cache.computed, 1);
        let half = cache.get(&cube, &(one * 0.5), None).unwrap();
        assert_eq!(cache.computed, 2);
        let points = half
            .collider
            .shape
            .as_convex_polyhedron()
            .unwrap()
            .points()
            .len();
        assert_eq!(points, 8);
        let missing = cube.with_file_name("no_such_mesh.obj");
        assert!(cache.get(&missing, &one, None).is_err());
        assert!(cache.get(&missing, &one, None).is_err());
        assert_eq!(cache.computed, 3, "a failure is remembered too");
    }

    #[test]
    fn a_grid_keeps_at_most_the_cap_and_the_extremes_within_a_cell() {
        let points: Vec<Vector> = sphere(50_000);
        let (kept, diagonal) = grid_reduced(&points, 2_000);
        assert!(kept.len() <= 2_000 && kept.len() > 500, "{}", kept.len());
        assert!(kept.iter().all(|k| points.contains(k)));
        assert!(diagonal < 0.25, "{diagonal}");
        // Every point has a kept one within a cell diagonal (they share a cell).
        let worst = points
            .iter()
            .step_by(97)
            .map(|p| {
                kept.iter()
                    .map(|k| (*p - *k).length())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        assert!(worst <= diagonal, "{worst} > {diagonal}");
        assert_eq!(grid_reduced(&points, 2_000).0, kept, "deterministic");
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
