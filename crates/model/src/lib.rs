//! The robot model read from a URDF: links, joints and shapes, immutable once loaded.
//!
//! Built on `urdf-rs`, with what the stock Rapier loader gets wrong done right: `package://`
//! URIs are resolved by folder or `package.xml` name (a mesh that is not found is kept as
//! missing, with a warning naming every folder tried: a run that needs it, a collision mesh
//! with colliders on, fails on it), `<inertial><origin rpy>` is honoured, `<dynamics>` and
//! effort/velocity limits are kept, prefixed XML (`drake:…`, declared or not) is ignored as
//! urdfdom ignores it, and every field that is ignored or changed is listed in
//! [`RobotModel::warnings`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

mod dynamics;
pub mod files;
pub mod inertia;
mod loader;
pub mod mesh;
mod outline;
pub mod packages;
mod tolerant;
mod xacro;
mod xml;

pub use dynamics::{DynamicsData, MomentumTerms};
pub use files::{read_bytes, read_text, ReadError};
pub use inertia::{InertiaPolicy, InertiaRepair};
use loader::Loader;

/// Largest URDF file read, bytes: a URDF is text, and a bound keeps `/dev/zero` or a wrong
/// path from exhausting memory.
pub const MAX_URDF_BYTES: u64 = 64 << 20;

/// Links a URDF may have: real arms, hands and humanoids have tens to about a hundred, and a
/// Rapier multibody's step grows as the cube of its links (a 1000-link chain takes minutes).
pub const MAX_LINKS: usize = 256;

/// Bytes a mesh file may have.
pub const MAX_MESH_BYTES: u64 = 256 << 20;

/// Deepest nesting of elements in a URDF, checked in one pass before it is parsed: urdf-rs
/// recurses once per level, and a file nested 100,000 deep would overflow the stack. A URDF
/// needs about 6 levels (`robot link visual geometry mesh`); vendor extensions a few more.
pub const MAX_XML_DEPTH: usize = 64;

/// Why a URDF could not be loaded. Each names the file and the element, with its line where
/// it is known (`FILE:LINE: …`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    #[error("{}: cannot read URDF: {message}", path.display())]
    Io { path: PathBuf, message: String },
    #[error("{}: malformed URDF: {message}", at(path, *line))]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        message: String,
    },
    /// A xacro file (macros, `${…}`, `$(arg …)`) where a URDF was expected: never loaded half.
    #[error("{}: a xacro file, not a URDF: {message}", at(path, *line))]
    Xacro {
        path: PathBuf,
        line: Option<usize>,
        message: String,
    },
    #[error("{}: {element}: {message}", at(path, *line))]
    Invalid {
        path: PathBuf,
        /// The line of the element's start tag, where known.
        line: Option<usize>,
        /// e.g. `joint panda_joint1` or `link panda_link3 collision 0`.
        element: String,
        message: String,
    },
    /// Joints that must be held for the model to load (a multi-coordinate joint, moving links
    /// without mass), with the locks that make it loadable: each front end says how to give
    /// them (`--lock`, `lock=`, `plant.locked_joints`).
    #[error("{}: {}: {}; hold {} locked: {}", at(&.0.path, .0.line), .0.element, .0.message, pronoun(&.0.locks), lock_list(&.0.locks))]
    Unheld(Box<Unheld>),
}

/// The element of [`RobotError::Unheld`] and the locks that make the model load.
#[derive(Debug, Clone, PartialEq)]
pub struct Unheld {
    pub path: PathBuf,
    pub line: Option<usize>,
    pub element: String,
    pub message: String,
    /// (joint, position) to lock at, rad (m).
    pub locks: Vec<(String, f64)>,
}

/// `it` or `them`, for `locks`.
pub fn pronoun(locks: &[(String, f64)]) -> &'static str {
    if locks.len() == 1 {
        "it"
    } else {
        "them"
    }
}

/// `J = V, K = W`.
fn lock_list(locks: &[(String, f64)]) -> String {
    locks
        .iter()
        .map(|(j, v)| format!("{j} = {v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `FILE:LINE`, or `FILE` without a line.
fn at(path: &Path, line: Option<usize>) -> String {
    match line {
        Some(line) => format!("{}:{line}", path.display()),
        None => path.display().to_string(),
    }
}

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    /// A revolute joint without limits.
    Continuous,
    Prismatic,
    Fixed,
    /// A joint of several coordinates (a mobile base's `planar` x, y, yaw; a `floating` base's
    /// six; a `spherical` joint's three). A reduced-coordinate arm moves one coordinate per
    /// joint, so the loader takes one only held (locked): at its URDF origin, all coordinates
    /// zero (see [`LoadOptions::locked`]).
    Planar,
    Floating,
    Spherical,
}

impl JointKind {
    /// True for a joint of one coordinate (revolute, continuous, prismatic).
    pub fn has_one_coordinate(self) -> bool {
        matches!(
            self,
            JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic
        )
    }

    /// The URDF name of the type.
    pub fn urdf_name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
            JointKind::Planar => "planar",
            JointKind::Floating => "floating",
            JointKind::Spherical => "spherical",
        }
    }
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
        self.kind.has_one_coordinate() && self.locked_at.is_none()
    }

    /// True for a joint whose position is an angle on the circle (no limits): its tracking
    /// error wraps to (−π, π].
    pub fn wraps(&self) -> bool {
        self.kind == JointKind::Continuous
    }

    /// Where the joint starts unless told: 0, or mid-range when 0 is outside its limits.
    pub fn default_position(&self) -> f64 {
        match self.limits {
            Some([lo, hi]) if !(lo..=hi).contains(&0.0) => match (lo.is_finite(), hi.is_finite()) {
                (true, true) => 0.5 * (lo + hi),
                (true, false) => lo,
                _ => hi,
            },
            _ => 0.0,
        }
    }

    /// The child frame in the parent frame at joint position `q` (a joint of several
    /// coordinates is held at its origin: `q` is 0 for it).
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
            JointKind::Fixed | JointKind::Planar | JointKind::Floating | JointKind::Spherical => {
                Isometry3::identity()
            }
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
    /// A mesh file and its scale.
    Mesh {
        /// The resolved, existing file; for a missing one, the URI as written.
        path: PathBuf,
        scale: Vector3<f64>,
        /// Why the file was not found (`None`: it was). A missing visual mesh is drawn as
        /// nothing; a missing collision mesh is an error when the arm is built with colliders.
        missing: Option<String>,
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
    /// named `NAME`, or a folder below `DIR` whose `package.xml` has `<name>NAME</name>` (see
    /// [`packages::PACKAGE_XML_DEPTH`]). The URDF's ancestor folders and `ROS_PACKAGE_PATH`
    /// are searched after.
    pub package_paths: Vec<PathBuf>,
    /// Movable joints held fixed at a position (rad or m), e.g. a gripper's fingers. A joint
    /// of several coordinates (planar, floating, spherical) is held at its URDF origin, its
    /// value 0: to hold it elsewhere, move its `<origin>`.
    pub locked: BTreeMap<String, f64>,
    /// Initial positions (rad or m) by joint name: where mimic joints and their leaders are
    /// held unless `locked` says otherwise.
    pub initial: BTreeMap<String, f64>,
    /// What is checked and repaired in link inertias.
    pub inertia: InertiaPolicy,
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
        let mut data = self.data();
        self.place_links(&mut data, q);
        data.into_poses()
    }
}

/// Reads and checks a URDF.
pub fn load(path: &Path, options: &LoadOptions) -> Result<RobotModel, RobotError> {
    let text = read_text(path, MAX_URDF_BYTES).map_err(|e| RobotError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    parse(&text, path, options)
}

/// Parses and checks URDF text; `path` names it in errors, and its folder (made absolute,
/// symbolic links resolved) anchors relative mesh paths and the `package://` search, however
/// the path was typed.
pub fn parse(text: &str, path: &Path, options: &LoadOptions) -> Result<RobotModel, RobotError> {
    if let Some(at) = xml::too_deep(text.as_bytes(), MAX_XML_DEPTH) {
        return Err(RobotError::Parse {
            path: path.to_path_buf(),
            line: Some(outline::line_at(text, at)),
            message: format!(
                "elements nested deeper than {MAX_XML_DEPTH} levels (a URDF needs about 6)"
            ),
        });
    }
    xacro::refuse(text, path)?;
    let (text, removed) = xml::strip_prefixed(text);
    let mut warnings: Vec<String> = removed.iter().map(|(p, r)| r.warning(p)).collect();
    let urdf = tolerant::read(&text, &mut warnings).map_err(|r| RobotError::Parse {
        path: path.to_path_buf(),
        line: r.line,
        message: r.message,
    })?;
    let base = folder_of(path);
    Loader {
        path,
        base: base.clone(),
        options,
        outline: outline::outline(&text),
        warnings,
        safety: Vec::new(),
        packages: packages::Packages::new(&options.package_paths, &base),
    }
    .build(&urdf)
}

/// The folder of the file `path`, absolute and with symbolic links resolved where it exists:
/// `robot.urdf` typed in its folder has that folder, not the empty path, and so the same
/// ancestors to search for packages as `$PWD/robot.urdf`.
fn folder_of(path: &Path) -> PathBuf {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    parent
        .canonicalize()
        .or_else(|_| std::path::absolute(&parent))
        .unwrap_or(parent)
}
