//! The robot model read from a URDF: links, joints and shapes, immutable once loaded.
//!
//! Built on `urdf-rs`, with what the stock Rapier loader gets wrong done right: `package://`
//! URIs are resolved (a mesh that is not found is an error naming it), `<inertial><origin rpy>`
//! is honoured, `<dynamics>` and effort/velocity limits are kept, and every field that is
//! ignored or changed is listed in [`RobotModel::warnings`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

/// Why a URDF could not be loaded. Each names the file and the element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    #[error("{}: cannot read URDF: {message}", path.display())]
    Io { path: PathBuf, message: String },
    #[error("{}: malformed URDF: {message}", path.display())]
    Parse { path: PathBuf, message: String },
    #[error("{}: {element}: {message}", path.display())]
    Invalid {
        path: PathBuf,
        /// e.g. `joint panda_joint1` or `link panda_link3 collision 0`.
        element: String,
        message: String,
    },
}

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    /// A revolute joint without limits.
    Continuous,
    Prismatic,
    Fixed,
}

/// One URDF joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointModel {
    pub name: String,
    pub kind: JointKind,
    /// Parent and child link indices into [`RobotModel::links`].
    pub parent: usize,
    pub child: usize,
    /// Pose of the joint (= child link) frame in the parent link frame at q = 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// [lower, upper], rad or m; `None` for no limit.
    pub limits: Option<[f64; 2]>,
    /// |τ| limit, N·m or N; `None` for none.
    pub effort_limit: Option<f64>,
    /// |q̇| limit, rad/s or m/s; `None` for none.
    pub velocity_limit: Option<f64>,
    /// Viscous damping, N·m·s/rad (N·s/m).
    pub damping: f64,
    /// Coulomb friction, N·m (N).
    pub friction: f64,
    /// A movable joint held at this position by the load options.
    pub locked_at: Option<f64>,
}

impl JointModel {
    /// True for a joint that is a degree of freedom of the simulation.
    pub fn is_dof(&self) -> bool {
        self.kind != JointKind::Fixed && self.locked_at.is_none()
    }

    /// The child frame in the parent frame at joint position `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        let motion = match self.kind {
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed => Isometry3::identity(),
        };
        self.origin * motion
    }
}

/// Mass properties of a link, in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, axes of the link frame, kg·m².
    pub inertia: Matrix3<f64>,
}

/// A collision or visual geometry.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Full edge lengths, m.
    Box {
        size: Vector3<f64>,
    },
    Sphere {
        radius: f64,
    },
    /// Along local z.
    Cylinder {
        radius: f64,
        length: f64,
    },
    Capsule {
        radius: f64,
        length: f64,
    },
    /// A resolved, existing mesh file and its scale.
    Mesh {
        path: PathBuf,
        scale: Vector3<f64>,
    },
}

/// A geometry placed in its link frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    pub origin: Isometry3<f64>,
    pub geometry: Geometry,
}

/// One URDF link.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkModel {
    pub name: String,
    pub inertial: Option<Inertial>,
    pub visuals: Vec<Shape>,
    pub collisions: Vec<Shape>,
}

/// A robot as loaded: links and joints in URDF order.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    pub name: String,
    /// The URDF file.
    pub source: PathBuf,
    pub links: Vec<LinkModel>,
    pub joints: Vec<JointModel>,
    /// Index of the root link (bolted to the world).
    pub root: usize,
    /// Fields that were ignored or changed while loading.
    pub warnings: Vec<String>,
}

/// What the loader needs besides the URDF.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// Folders searched for `package://NAME/...`: `DIR/NAME/...`, or `DIR/...` when `DIR` is
    /// named `NAME`. The URDF's ancestor folders and `ROS_PACKAGE_PATH` are searched after.
    pub package_paths: Vec<PathBuf>,
    /// Movable joints held fixed at a position (rad or m), e.g. a gripper's fingers.
    pub locked: BTreeMap<String, f64>,
}

impl RobotModel {
    /// The degrees of freedom: movable, unlocked joints in URDF order.
    pub fn dofs(&self) -> impl Iterator<Item = &JointModel> {
        self.joints.iter().filter(|j| j.is_dof())
    }

    /// Names of the degrees of freedom.
    pub fn dof_names(&self) -> Vec<String> {
        self.dofs().map(|j| j.name.clone()).collect()
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Sum of link masses, kg.
    pub fn total_mass(&self) -> f64 {
        self.links
            .iter()
            .filter_map(|l| l.inertial)
            .map(|i| i.mass)
            .sum()
    }

    /// Link frames in the root frame at the DOF positions `q` (DOF order); locked joints at
    /// their lock position.
    pub fn forward_kinematics(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        let mut done = vec![false; self.links.len()];
        done[self.root] = true;
        let positions: BTreeMap<&str, f64> = self
            .dofs()
            .map(|j| j.name.as_str())
            .zip(q.iter().copied())
            .collect();
        // Joints may come in any order: sweep until every reachable link is placed.
        let mut progress = true;
        while progress {
            progress = false;
            for j in &self.joints {
                if done[j.parent] && !done[j.child] {
                    let q = j
                        .locked_at
                        .or_else(|| positions.get(j.name.as_str()).copied())
                        .unwrap_or(0.0);
                    poses[j.child] = poses[j.parent] * j.transform(q);
                    done[j.child] = true;
                    progress = true;
                }
            }
        }
        poses
    }
}

/// Reads and checks a URDF.
pub fn load(path: &Path, options: &LoadOptions) -> Result<RobotModel, RobotError> {
    let text = std::fs::read_to_string(path).map_err(|e| RobotError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    parse(&text, path, options)
}

/// Parses and checks URDF text; `path` names it in errors and anchors relative mesh paths.
pub fn parse(text: &str, path: &Path, options: &LoadOptions) -> Result<RobotModel, RobotError> {
    let urdf = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Loader {
        path,
        options,
        warnings: Vec::new(),
    }
    .build(&urdf)
}

struct Loader<'a> {
    path: &'a Path,
    options: &'a LoadOptions,
    warnings: Vec<String>,
}

fn isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

impl Loader<'_> {
    fn invalid(&self, element: impl Into<String>, message: impl Into<String>) -> RobotError {
        RobotError::Invalid {
            path: self.path.to_path_buf(),
            element: element.into(),
            message: message.into(),
        }
    }

    fn build(mut self, urdf: &urdf_rs::Robot) -> Result<RobotModel, RobotError> {
        let index: BTreeMap<&str, usize> = urdf
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        if index.len() != urdf.links.len() {
            return Err(self.invalid("robot", "two links share a name"));
        }
        for name in self.options.locked.keys() {
            if !urdf.joints.iter().any(|j| &j.name == name) {
                return Err(
                    self.invalid(format!("locked joint {name}"), "no such joint in the URDF")
                );
            }
        }
        let links = urdf
            .links
            .iter()
            .map(|l| self.link(l))
            .collect::<Result<Vec<_>, _>>()?;
        let joints = urdf
            .joints
            .iter()
            .map(|j| self.joint(j, &index))
            .collect::<Result<Vec<_>, _>>()?;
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
            [root] => Ok(*root),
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

    fn link(&mut self, link: &urdf_rs::Link) -> Result<LinkModel, RobotError> {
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
        let origin = isometry(&i.origin);
        // The tensor is given in the inertial frame (origin rpy): rotate it into the link frame.
        let r = origin.rotation.to_rotation_matrix();
        let inertial = (mass > 0.0).then(|| Inertial {
            mass,
            com: origin.translation.vector,
            inertia: r.matrix() * local * r.matrix().transpose(),
        });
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
        for (k, c) in collisions.iter().enumerate() {
            if let Geometry::Mesh { path, .. } = &c.geometry {
                self.warnings.push(format!(
                    "{element} collision {k}: mesh {} is simulated by its convex hull",
                    path.display()
                ));
            }
        }
        if mass == 0.0 && (t.ixx, t.iyy, t.izz) != (0.0, 0.0, 0.0) {
            self.warnings
                .push(format!("{element}: inertia without mass ignored"));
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
        let geometry = match geometry {
            G::Box { size } => Geometry::Box {
                size: Vector3::from(size.0),
            },
            G::Sphere { radius } => Geometry::Sphere { radius: *radius },
            G::Cylinder { radius, length } => Geometry::Cylinder {
                radius: *radius,
                length: *length,
            },
            G::Capsule { radius, length } => Geometry::Capsule {
                radius: *radius,
                length: *length,
            },
            G::Mesh { filename, scale } => Geometry::Mesh {
                path: self.resolve(element, filename)?,
                scale: scale.map_or_else(|| Vector3::new(1.0, 1.0, 1.0), |s| Vector3::from(s.0)),
            },
        };
        Ok(Shape {
            origin: isometry(origin),
            geometry,
        })
    }

    /// Resolves a mesh URI to an existing file.
    fn resolve(&self, element: &str, uri: &str) -> Result<PathBuf, RobotError> {
        let base = self.path.parent().unwrap_or(Path::new("."));
        let candidates: Vec<PathBuf> = if let Some(rest) = uri.strip_prefix("package://") {
            let (package, relative) = rest.split_once('/').unwrap_or((rest, ""));
            let ros: Vec<PathBuf> = std::env::var_os("ROS_PACKAGE_PATH")
                .map(|p| std::env::split_paths(&p).collect())
                .unwrap_or_default();
            let roots = self
                .options
                .package_paths
                .iter()
                .cloned()
                .chain(base.ancestors().map(Path::to_path_buf))
                .chain(ros);
            roots
                .flat_map(|root| {
                    let named = root.file_name().is_some_and(|n| n == package);
                    let inside = root.join(package).join(relative);
                    named
                        .then(|| root.join(relative))
                        .into_iter()
                        .chain([inside])
                })
                .collect()
        } else if let Some(absolute) = uri.strip_prefix("file://") {
            vec![PathBuf::from(absolute)]
        } else {
            vec![base.join(uri)]
        };
        candidates.into_iter().find(|p| p.is_file()).ok_or_else(|| {
            self.invalid(
                element,
                format!("mesh `{uri}` not found (searched the package paths, the URDF's folders and ROS_PACKAGE_PATH)"),
            )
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
        if let Some(mimic) = &joint.mimic {
            if locked_at.is_none() && kind != JointKind::Fixed {
                return Err(self.invalid(
                    element,
                    format!(
                        "<mimic joint=\"{}\"> is not supported; lock the joint (scene: robot.locked_joints, inspect: --lock)",
                        mimic.joint
                    ),
                ));
            }
        }
        let axis = Vector3::from(joint.axis.xyz.0);
        let axis = Unit::try_new(axis, 1e-12)
            .ok_or_else(|| self.invalid(&element, "axis has zero length"))?;
        let l = &joint.limit;
        let limits = match kind {
            JointKind::Revolute | JointKind::Prismatic if l.lower == l.upper => {
                self.warnings.push(format!(
                    "{element}: limit lower == upper ({}) read as no limit",
                    l.lower
                ));
                None
            }
            JointKind::Revolute | JointKind::Prismatic
                if l.lower.is_finite() || l.upper.is_finite() =>
            {
                Some([l.lower, l.upper])
            }
            _ => None,
        };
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
            self.warnings
                .push(format!("{element}: <safety_controller> ignored"));
        }
        if joint.mimic.is_some() {
            self.warnings
                .push(format!("{element}: <mimic> ignored (joint locked)"));
        }
        Ok(JointModel {
            name: joint.name.clone(),
            kind,
            parent,
            child,
            origin: isometry(&joint.origin),
            axis,
            limits,
            effort_limit,
            velocity_limit,
            damping,
            friction,
            locked_at,
        })
    }

    /// Every DOF must move some mass: its child and the links fixed to it.
    fn check_moving_masses(&self, model: &RobotModel) -> Result<(), RobotError> {
        for j in model.dofs() {
            let mut stack = vec![j.child];
            let mut mass = 0.0;
            while let Some(l) = stack.pop() {
                mass += model.links[l].inertial.map_or(0.0, |i| i.mass);
                stack.extend(
                    model
                        .joints
                        .iter()
                        .filter(|c| c.parent == l)
                        .map(|c| c.child),
                );
            }
            if mass <= 0.0 {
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
