//! The URDF loader: urdf-rs's document checked element by element into a [`RobotModel`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::inertia;
use super::packages::Packages;
use super::{
    Geometry, Inertial, JointKind, JointModel, LinkModel, LoadOptions, RobotError, RobotModel,
    Shape,
};

pub(super) struct Loader<'a> {
    pub path: &'a Path,
    pub options: &'a LoadOptions,
    pub warnings: Vec<String>,
    /// Joints whose `<safety_controller>` is ignored: one warning, not one per element.
    pub safety: Vec<String>,
    /// The folders `package://` URIs are looked for in.
    pub packages: Packages,
}

/// A pose with every number finite.
fn isometry(pose: &urdf_rs::Pose) -> Result<Isometry3<f64>, String> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    if pose.xyz.0.iter().chain(&pose.rpy.0).any(|v| !v.is_finite()) {
        return Err(format!(
            "<origin xyz=\"{x} {y} {z}\" rpy=\"{r} {p} {yaw}\"> has a non-finite number"
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    ))
}

/// Accepts a finite length > 0.
fn length(name: &str, value: f64) -> Result<f64, String> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(format!("{name} must be finite and > 0, got {value}"))
    }
}

/// True when a relative path climbs above its start with `..` (or is absolute).
fn escapes(relative: &str) -> bool {
    let mut depth = 0i32;
    for c in Path::new(relative).components() {
        match c {
            std::path::Component::ParentDir => depth -= 1,
            std::path::Component::Normal(_) => depth += 1,
            std::path::Component::CurDir => {}
            _ => return true,
        }
        if depth < 0 {
            return true;
        }
    }
    false
}

/// Each URDF link's size, m, for the inertia floor of a point mass (see [`inertia::check`]):
/// the farthest of its centre of mass and the origins of its child joints from its origin. A
/// link with no extent of its own (a last link whose mass sits at its origin) takes the longest
/// link of the arm; an arm with no extent at all, 1 m.
fn link_lengths(urdf: &urdf_rs::Robot) -> Vec<f64> {
    let norm = |xyz: &[f64; 3]| {
        let n = Vector3::from(*xyz).norm();
        if n.is_finite() {
            n
        } else {
            0.0
        }
    };
    let own: Vec<f64> = urdf
        .links
        .iter()
        .map(|l| {
            urdf.joints
                .iter()
                .filter(|j| j.parent.link == l.name)
                .map(|j| norm(&j.origin.xyz.0))
                .fold(norm(&l.inertial.origin.xyz.0), f64::max)
        })
        .collect();
    let longest = own.iter().copied().fold(0.0, f64::max);
    let fallback = if longest > 0.0 { longest } else { 1.0 };
    own.into_iter()
        .map(|l| if l > 0.0 { l } else { fallback })
        .collect()
}

/// A mimic follower and its coupling `q = multiplier·q_leader + offset`.
struct Mimic<'u> {
    leader: &'u str,
    multiplier: f64,
    offset: f64,
}

impl Loader<'_> {
    fn invalid(&self, element: impl Into<String>, message: impl Into<String>) -> RobotError {
        RobotError::Invalid {
            path: self.path.to_path_buf(),
            element: element.into(),
            message: message.into(),
        }
    }

    pub fn build(mut self, urdf: &urdf_rs::Robot) -> Result<RobotModel, RobotError> {
        if urdf.links.len() > super::MAX_LINKS {
            return Err(self.invalid(
                "robot",
                format!(
                    "{} links, more than the {} this tool simulates (a multibody's cost grows as the cube of its links)",
                    urdf.links.len(),
                    super::MAX_LINKS
                ),
            ));
        }
        let index: BTreeMap<&str, usize> = urdf
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        if index.len() != urdf.links.len() {
            return Err(self.invalid("robot", "two links share a name"));
        }
        let mut names = std::collections::BTreeSet::new();
        if let Some(j) = urdf.joints.iter().find(|j| !names.insert(j.name.as_str())) {
            return Err(self.invalid(format!("joint {}", j.name), "two joints share this name"));
        }
        for name in self.options.locked.keys() {
            if !urdf.joints.iter().any(|j| &j.name == name) {
                return Err(
                    self.invalid(format!("locked joint {name}"), "no such joint in the URDF")
                );
            }
        }
        let lengths = link_lengths(urdf);
        let links = urdf
            .links
            .iter()
            .zip(&lengths)
            .map(|(l, &length)| self.link(l, length))
            .collect::<Result<Vec<_>, _>>()?;
        let mut joints = urdf
            .joints
            .iter()
            .map(|j| self.joint(j, &index))
            .collect::<Result<Vec<_>, _>>()?;
        self.hold_mimic_joints(urdf, &mut joints)?;
        let root = self.root(&links, &joints)?;
        let model = RobotModel {
            name: urdf.name.clone(),
            source: self.path.to_path_buf(),
            links,
            joints,
            root,
            warnings: Vec::new(),
        };
        self.check_moving_masses(&model)?;
        if !self.safety.is_empty() {
            self.warnings.push(format!(
                "<safety_controller> ignored on {}",
                self.safety.join(", ")
            ));
        }
        Ok(RobotModel {
            warnings: self.warnings,
            ..model
        })
    }

    /// The one link that is no joint's child; every other link has exactly one parent.
    fn root(&self, links: &[LinkModel], joints: &[JointModel]) -> Result<usize, RobotError> {
        let mut parents = vec![0usize; links.len()];
        for j in joints {
            parents[j.child] += 1;
            if parents[j.child] > 1 {
                return Err(self.invalid(
                    format!("link {}", links[j.child].name),
                    "is the child of two joints: the URDF has a loop",
                ));
            }
        }
        let roots: Vec<usize> = (0..links.len()).filter(|&i| parents[i] == 0).collect();
        match roots.as_slice() {
            [root] => self.reaches_every_link(*root, links, joints),
            [] => Err(self.invalid("robot", "no root link: the joints form a loop")),
            many => Err(self.invalid(
                "robot",
                format!(
                    "{} root links ({}): the links do not form one tree",
                    many.len(),
                    many.iter()
                        .map(|&i| links[i].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )),
        }
    }

    /// With one root and one parent per link, a link the root does not reach sits on a loop
    /// (a joint that is its own parent, or a cycle beside the tree).
    fn reaches_every_link(
        &self,
        root: usize,
        links: &[LinkModel],
        joints: &[JointModel],
    ) -> Result<usize, RobotError> {
        let mut reached = vec![false; links.len()];
        reached[root] = true;
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            for j in joints.iter().filter(|j| j.parent == l) {
                if !std::mem::replace(&mut reached[j.child], true) {
                    stack.push(j.child);
                }
            }
        }
        match (0..links.len()).find(|&i| !reached[i]) {
            None => Ok(root),
            Some(i) => Err(self.invalid(
                format!("link {}", links[i].name),
                format!(
                    "is not reached from the root link {}: its joints form a loop",
                    links[root].name
                ),
            )),
        }
    }

    /// One link; `length` (m) is its size, the scale of a point mass's inertia floor.
    fn link(&mut self, link: &urdf_rs::Link, length: f64) -> Result<LinkModel, RobotError> {
        let i = &link.inertial;
        let element = format!("link {}", link.name);
        let mass = i.mass.value;
        if !mass.is_finite() || mass < 0.0 {
            return Err(self.invalid(element, format!("mass must be finite and >= 0, got {mass}")));
        }
        let t = &i.inertia;
        let local = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        if local.iter().any(|v| !v.is_finite()) {
            return Err(self.invalid(element, "inertia has a non-finite entry"));
        }
        let origin =
            isometry(&i.origin).map_err(|m| self.invalid(format!("{element} inertial"), m))?;
        // The tensor is given in the inertial frame (origin rpy): rotate it into the link frame.
        let r = origin.rotation.to_rotation_matrix();
        let com = origin.translation.vector;
        let mut inertia = r.matrix() * local * r.matrix().transpose();
        // A zero mass with a tensor is a body that only turns (Pinocchio and MuJoCo keep it).
        let rotational_only = mass == 0.0 && local != Matrix3::zeros();
        if mass > 0.0 || rotational_only {
            match inertia::check(mass, &com, &inertia, &self.options.inertia, length) {
                Ok(None) => {}
                Ok(Some(repair)) => {
                    self.warnings.push(format!("{element}: {}", repair.message));
                    inertia = repair.inertia;
                }
                Err(message) => return Err(self.invalid(element, message)),
            }
        }
        if rotational_only {
            let largest = inertia.symmetric_eigenvalues().amax();
            self.warnings.push(format!(
                "{element}: mass 0 with a non-zero inertia: its rotational inertia is kept, as Pinocchio and MuJoCo do (it adds at most {largest:e} kg·m² to each diagonal entry of M(q))"
            ));
        }
        let inertial = (mass > 0.0 || rotational_only).then_some(Inertial { mass, com, inertia });
        let visuals = link
            .visual
            .iter()
            .enumerate()
            .map(|(k, v)| self.shape(&format!("{element} visual {k}"), &v.origin, &v.geometry))
            .collect::<Result<Vec<_>, _>>()?;
        let collisions = link
            .collision
            .iter()
            .enumerate()
            .map(|(k, c)| self.shape(&format!("{element} collision {k}"), &c.origin, &c.geometry))
            .collect::<Result<Vec<_>, _>>()?;
        for (k, v) in visuals.iter().enumerate() {
            if let Geometry::Mesh {
                missing: Some(why), ..
            } = &v.geometry
            {
                self.warnings.push(format!(
                    "{element} visual {k}: {why}; it is drawn as nothing"
                ));
            }
        }
        for (k, c) in collisions.iter().enumerate() {
            if let Geometry::Mesh {
                missing: Some(why), ..
            } = &c.geometry
            {
                self.warnings.push(format!(
                    "{element} collision {k}: {why}; without colliders it is not needed (with them it is an error)"
                ));
            }
        }
        Ok(LinkModel {
            name: link.name.clone(),
            inertial,
            visuals,
            collisions,
        })
    }

    fn shape(
        &self,
        element: &str,
        origin: &urdf_rs::Pose,
        geometry: &urdf_rs::Geometry,
    ) -> Result<Shape, RobotError> {
        use urdf_rs::Geometry as G;
        let checked = |name: &str, v: f64| length(name, v).map_err(|m| self.invalid(element, m));
        let geometry = match geometry {
            G::Box { size } => {
                for (axis, v) in ["x", "y", "z"].iter().zip(size.0) {
                    checked(&format!("box size {axis}"), v)?;
                }
                Geometry::Box {
                    size: Vector3::from(size.0),
                }
            }
            G::Sphere { radius } => Geometry::Sphere {
                radius: checked("sphere radius", *radius)?,
            },
            G::Cylinder { radius, length } => Geometry::Cylinder {
                radius: checked("cylinder radius", *radius)?,
                length: checked("cylinder length", *length)?,
            },
            G::Capsule { radius, length } => Geometry::Capsule {
                radius: checked("capsule radius", *radius)?,
                length: checked("capsule length", *length)?,
            },
            G::Mesh { filename, scale } => {
                let scale =
                    scale.map_or_else(|| Vector3::new(1.0, 1.0, 1.0), |s| Vector3::from(s.0));
                if scale.iter().any(|v| !v.is_finite() || *v == 0.0) {
                    return Err(self.invalid(
                        element,
                        format!(
                            "mesh scale must be finite and non-zero, got {scale:?}",
                            scale = scale.as_slice()
                        ),
                    ));
                }
                match self.resolve(element, filename)? {
                    Ok(path) => Geometry::Mesh {
                        path,
                        scale,
                        missing: None,
                    },
                    Err(why) => Geometry::Mesh {
                        path: PathBuf::from(filename),
                        scale,
                        missing: Some(why),
                    },
                }
            }
        };
        Ok(Shape {
            origin: isometry(origin).map_err(|m| self.invalid(element, m))?,
            geometry,
        })
    }

    /// Resolves a mesh URI to an existing file, or says why none was found (every folder
    /// tried); a `package://` path that leaves its package is an error.
    fn resolve(&self, element: &str, uri: &str) -> Result<Result<PathBuf, String>, RobotError> {
        let base = self.path.parent().unwrap_or(Path::new("."));
        let not_found = |detail: String| format!("mesh `{uri}` not found: {detail}");
        if let Some(rest) = uri.strip_prefix("package://") {
            let (package, relative) = rest.split_once('/').unwrap_or((rest, ""));
            if escapes(relative) {
                return Err(self.invalid(
                    element,
                    format!("mesh `{uri}` leaves its package folder: package:// paths stay inside the package"),
                ));
            }
            return Ok(self.packages.find(package, relative).map_err(not_found));
        }
        let path = match uri.strip_prefix("file://") {
            Some(absolute) => PathBuf::from(absolute),
            None => base.join(uri),
        };
        Ok(if path.is_file() {
            Ok(path)
        } else {
            Err(not_found(format!("no file {}", path.display())))
        })
    }

    fn joint(
        &mut self,
        joint: &urdf_rs::Joint,
        index: &BTreeMap<&str, usize>,
    ) -> Result<JointModel, RobotError> {
        use urdf_rs::JointType as T;
        let element = format!("joint {}", joint.name);
        let link = |name: &str| {
            index
                .get(name)
                .copied()
                .ok_or_else(|| self.invalid(&element, format!("unknown link `{name}`")))
        };
        let (parent, child) = (link(&joint.parent.link)?, link(&joint.child.link)?);
        let kind = match joint.joint_type {
            T::Revolute => JointKind::Revolute,
            T::Continuous => JointKind::Continuous,
            T::Prismatic => JointKind::Prismatic,
            T::Fixed => JointKind::Fixed,
            T::Floating => {
                return Err(self.invalid(
                    element,
                    "floating joints are not supported: an arm's root is bolted to the world",
                ))
            }
            T::Planar | T::Spherical => {
                return Err(self.invalid(element, "planar and spherical joints are not supported"))
            }
        };
        let locked_at = self.options.locked.get(&joint.name).copied();
        // A fixed joint has no axis: exporters write `<axis xyz="0 0 0"/>` and ROS, Pinocchio
        // and MuJoCo accept it.
        let axis = if kind == JointKind::Fixed {
            Vector3::x_axis()
        } else {
            let axis = Vector3::from(joint.axis.xyz.0);
            if axis.iter().any(|v| !v.is_finite()) {
                return Err(self.invalid(
                    element,
                    format!("axis {:?} has a non-finite entry", axis.as_slice()),
                ));
            }
            Unit::try_new(axis, 1e-12)
                .ok_or_else(|| self.invalid(&element, "axis has zero length"))?
        };
        let l = &joint.limit;
        let limits = match kind {
            JointKind::Revolute | JointKind::Prismatic => self.limits(&element, l)?,
            _ => None,
        };
        for (name, value) in [("effort", l.effort), ("velocity", l.velocity)] {
            if kind != JointKind::Fixed && (value.is_nan() || value < 0.0) {
                return Err(self.invalid(
                    element,
                    format!("limit {name} must be >= 0 (0 for none), got {value}"),
                ));
            }
        }
        let positive = |v: f64| (v.is_finite() && v > 0.0).then_some(v);
        let (effort_limit, velocity_limit) = if kind == JointKind::Fixed {
            (None, None)
        } else {
            (positive(l.effort), positive(l.velocity))
        };
        let (damping, friction) = joint
            .dynamics
            .as_ref()
            .map_or((0.0, 0.0), |d| (d.damping, d.friction));
        if !(damping.is_finite() && damping >= 0.0 && friction.is_finite() && friction >= 0.0) {
            return Err(self.invalid(
                element,
                "dynamics damping and friction must be finite and >= 0",
            ));
        }
        if joint.safety_controller.is_some() {
            self.safety.push(joint.name.clone());
        }
        if joint.mimic.is_some() && locked_at.is_some() {
            self.warnings
                .push(format!("{element}: <mimic> ignored (joint locked)"));
        }
        Ok(JointModel {
            name: joint.name.clone(),
            kind,
            parent,
            child,
            origin: isometry(&joint.origin).map_err(|m| self.invalid(&element, m))?,
            axis,
            limits,
            effort_limit,
            velocity_limit,
            damping,
            friction,
            locked_at,
        })
    }

    /// A revolute or prismatic joint's `[lower, upper]`: `None` when both are infinite or equal
    /// (read as no limit, with a warning); lower > upper or NaN is an error.
    fn limits(
        &mut self,
        element: &str,
        l: &urdf_rs::JointLimit,
    ) -> Result<Option<[f64; 2]>, RobotError> {
        if l.lower.is_nan() || l.upper.is_nan() || l.lower > l.upper {
            return Err(self.invalid(
                element,
                format!(
                    "limit needs lower <= upper, got lower = {}, upper = {}",
                    l.lower, l.upper
                ),
            ));
        }
        if l.lower == l.upper {
            self.warnings.push(format!(
                "{element}: limit lower == upper ({}) read as no limit",
                l.lower
            ));
            return Ok(None);
        }
        Ok((l.lower.is_finite() || l.upper.is_finite()).then_some([l.lower, l.upper]))
    }

    /// Holds every mimic joint the user did not lock, and its leader, at the leader's initial
    /// position: Rapier 0.36 has no exact joint coupling in reduced coordinates, and a leader
    /// that moved without its follower would not be the URDF's mechanism. `M(q)`, `g(q)` are
    /// then exact for the held configuration (Pinocchio's `buildReducedModel` of the same locks).
    fn hold_mimic_joints(
        &mut self,
        urdf: &urdf_rs::Robot,
        joints: &mut [JointModel],
    ) -> Result<(), RobotError> {
        let position =
            |joints: &[JointModel], name: &str| joints.iter().position(|j| j.name == name);
        let mut held = Vec::new();
        for (f, joint) in urdf.joints.iter().enumerate() {
            let Some(m) = &joint.mimic else { continue };
            if joints[f].kind == JointKind::Fixed || self.options.locked.contains_key(&joint.name) {
                continue;
            }
            let mimic = Mimic {
                leader: &m.joint,
                multiplier: m.multiplier.unwrap_or(1.0),
                offset: m.offset.unwrap_or(0.0),
            };
            let element = format!("joint {} <mimic>", joint.name);
            if !(mimic.multiplier.is_finite() && mimic.offset.is_finite()) {
                return Err(self.invalid(element, "multiplier and offset must be finite"));
            }
            let l = position(joints, mimic.leader).ok_or_else(|| {
                self.invalid(&element, format!("unknown leader joint `{}`", mimic.leader))
            })?;
            let leader_at = joints[l].locked_at.unwrap_or_else(|| {
                self.options
                    .initial
                    .get(mimic.leader)
                    .copied()
                    .unwrap_or_else(|| joints[l].default_position())
            });
            joints[l].locked_at = Some(leader_at);
            let at = mimic.multiplier * leader_at + mimic.offset;
            joints[f].locked_at = Some(at);
            held.push(format!(
                "{} at {at} (mimics {} at {leader_at})",
                joint.name, mimic.leader
            ));
        }
        if !held.is_empty() {
            self.warnings.push(format!(
                "mimic joints held with their leaders at the initial position (Rapier has no exact joint coupling; list them in plant.locked_joints to choose): {}",
                held.join(", ")
            ));
        }
        Ok(())
    }

    /// Every DOF must move some mass: its child and the links fixed to it. A revolute joint
    /// may move rotational inertia alone (links of zero mass with a tensor).
    fn check_moving_masses(&self, model: &RobotModel) -> Result<(), RobotError> {
        for j in model.dofs() {
            let mut stack = vec![j.child];
            let (mut mass, mut turning) = (0.0, false);
            while let Some(l) = stack.pop() {
                if let Some(i) = model.links[l].inertial {
                    mass += i.mass;
                    turning |= i.inertia != Matrix3::zeros();
                }
                stack.extend(
                    model
                        .joints
                        .iter()
                        .filter(|c| c.parent == l)
                        .map(|c| c.child),
                );
            }
            let revolute = j.kind != JointKind::Prismatic;
            if mass <= 0.0 && !(revolute && turning) {
                return Err(self.invalid(
                    format!("link {}", model.links[j.child].name),
                    format!(
                        "moves with joint {} but it and the links after it have zero mass",
                        j.name
                    ),
                ));
            }
        }
        Ok(())
    }
}
