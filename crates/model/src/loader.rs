//! The URDF loader: urdf-rs's document checked element by element into a [`RobotModel`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::inertia;
use super::outline::{line_of, Node};
use super::packages::{PackageMiss, Packages};
use super::{
    Geometry, InertiaPolicy, Inertial, JointKind, JointModel, LinkModel, LoadOptions, RobotError,
    RobotModel, Shape,
};

pub(super) struct Loader<'a> {
    /// The URDF as the user named it (for messages).
    pub path: &'a Path,
    /// Its folder, absolute: relative mesh paths start here.
    pub base: PathBuf,
    pub options: &'a LoadOptions,
    /// The document's elements, for the line of an element in a message.
    pub outline: Option<Node>,
    pub warnings: Vec<String>,
    /// Joints whose `<safety_controller>` is ignored: one warning, not one per element.
    pub safety: Vec<String>,
    /// The folders `package://` URIs are looked for in.
    pub packages: Packages,
}

/// A number of a URDF element that cannot be, as data (`Display` says what is wrong).
#[derive(Clone, Debug, PartialEq)]
enum Defect {
    /// An `<origin>` with a non-finite number.
    Origin { xyz: [f64; 3], rpy: [f64; 3] },
    /// A length that must be finite and > 0, m.
    Length { name: String, value: f64 },
    /// A mass that must be finite and >= 0, kg.
    Mass(f64),
    /// An inertia tensor with a non-finite entry.
    Inertia,
}

impl std::fmt::Display for Defect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Defect::Origin {
                xyz: [x, y, z],
                rpy: [r, p, yaw],
            } => write!(
                f,
                "<origin xyz=\"{x} {y} {z}\" rpy=\"{r} {p} {yaw}\"> has a non-finite number"
            ),
            Defect::Length { name, value } => {
                write!(f, "{name} must be finite and > 0, got {value}")
            }
            Defect::Mass(mass) => write!(f, "mass must be finite and >= 0, got {mass}"),
            Defect::Inertia => f.write_str("inertia has a non-finite entry"),
        }
    }
}

/// A mesh URI that names no file, and why.
#[derive(Clone, Debug, PartialEq)]
struct MissingMesh {
    uri: String,
    miss: Miss,
}

#[derive(Clone, Debug, PartialEq)]
enum Miss {
    /// `package://`: what the package search found.
    Package(PackageMiss),
    /// A path (relative to the URDF, or `file://`) with no file.
    File(PathBuf),
}

impl std::fmt::Display for MissingMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "mesh `{}` not found: ", self.uri)?;
        match &self.miss {
            Miss::Package(m) => write!(f, "{m}"),
            Miss::File(path) => write!(f, "no file {}", path.display()),
        }
    }
}

/// A pose with every number finite.
fn isometry(pose: &urdf_rs::Pose) -> Result<Isometry3<f64>, Defect> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    if pose.xyz.0.iter().chain(&pose.rpy.0).any(|v| !v.is_finite()) {
        return Err(Defect::Origin {
            xyz: pose.xyz.0,
            rpy: pose.rpy.0,
        });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    ))
}

/// Accepts a finite length > 0.
fn length(name: &str, value: f64) -> Result<f64, Defect> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Defect::Length {
            name: name.to_string(),
            value,
        })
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

/// A moving link's tensor that the policy refused as impossible, repaired until the whole
/// model says whether the repair can matter (see [`Loader::negligible_inertias`]).
pub(super) struct Pending {
    refusal: inertia::TensorError,
    /// The tensor as written (link frame), kg·m².
    written: Matrix3<f64>,
    /// The repaired principal moments, as a message shows them.
    repair: String,
}

/// Mass (kg), centre of mass (m) and inertia tensor in the link frame (kg·m²).
type MassProperties = (f64, Vector3<f64>, Matrix3<f64>);

/// A URDF inertial's mass properties, each finite; `Err((part, defect))` names the part (`""`
/// or `" inertial"`) that is not.
fn read_inertial(i: &urdf_rs::Inertial) -> Result<MassProperties, (&'static str, Defect)> {
    let mass = i.mass.value;
    if !mass.is_finite() || mass < 0.0 {
        return Err(("", Defect::Mass(mass)));
    }
    let t = &i.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    if local.iter().any(|v| !v.is_finite()) {
        return Err(("", Defect::Inertia));
    }
    let origin = isometry(&i.origin).map_err(|m| (" inertial", m))?;
    // The tensor is given in the inertial frame (origin rpy): rotate it into the link frame.
    let r = origin.rotation.to_rotation_matrix();
    Ok((
        mass,
        origin.translation.vector,
        r.matrix() * local * r.matrix().transpose(),
    ))
}

/// For each link, the joints that bolt it to the root (none for the root itself), or `None`
/// when a degree of freedom moves it: the links reached from the root through fixed and held
/// joints only.
fn bolted_links(root: usize, links: usize, joints: &[JointModel]) -> Vec<Option<Vec<String>>> {
    let mut bolted = vec![None; links];
    bolted[root] = Some(Vec::new());
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        for j in joints.iter().filter(|j| j.parent == l && !j.is_dof()) {
            if bolted[j.child].is_none() {
                let mut via = bolted[l].clone().unwrap_or_default();
                via.push(j.name.clone());
                bolted[j.child] = Some(via);
                stack.push(j.child);
            }
        }
    }
    bolted
}

/// A mimic follower and its coupling `q = multiplier·q_leader + offset`.
struct Mimic<'u> {
    leader: &'u str,
    multiplier: f64,
    offset: f64,
}

impl Loader<'_> {
    fn invalid(&self, element: impl Into<String>, message: impl Into<String>) -> RobotError {
        let element = element.into();
        RobotError::Invalid {
            path: self.path.to_path_buf(),
            line: self.line(&element),
            element,
            message: message.into(),
        }
    }

    /// [`RobotError::Unheld`] for `element`: what is wrong, and the locks that make it load.
    fn unheld(
        &self,
        element: impl Into<String>,
        message: impl Into<String>,
        locks: Vec<(String, f64)>,
    ) -> RobotError {
        let element = element.into();
        RobotError::Unheld(Box::new(crate::Unheld {
            path: self.path.to_path_buf(),
            line: self.line(&element),
            element,
            message: message.into(),
            locks,
        }))
    }

    /// The line of an element named as in messages (`link NAME visual K`, …).
    fn line(&self, element: &str) -> Option<usize> {
        self.outline.as_ref().and_then(|o| line_of(o, element))
    }

    /// The lines of every top-level `<KIND name="NAME">`, in order.
    fn lines_of_all(&self, kind: &str, name: &str) -> Vec<usize> {
        self.outline.as_ref().map_or_else(Vec::new, |o| {
            o.children_named(kind)
                .filter(|c| c.attribute("name") == Some(name))
                .map(|c| c.line)
                .collect()
        })
    }

    /// `two KINDs share this name (lines a, b)`.
    fn shared_name(&self, kind: &str, name: &str) -> RobotError {
        let lines = self.lines_of_all(kind, name);
        let at = if lines.len() > 1 {
            format!(
                " (lines {})",
                lines
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        } else {
            String::new()
        };
        RobotError::Invalid {
            path: self.path.to_path_buf(),
            line: lines.get(1).copied(),
            element: format!("{kind} {name}"),
            message: format!("{} {kind}s share this name{at}", lines.len().max(2)),
        }
    }

    pub fn build(mut self, urdf: &urdf_rs::Robot) -> Result<RobotModel, RobotError> {
        let robot = format!("robot {}", urdf.name);
        if urdf.links.len() > super::MAX_LINKS {
            return Err(self.invalid(
                robot,
                format!(
                    "{} links, more than the {} this tool simulates (a multibody's cost grows as the cube of its links)",
                    urdf.links.len(),
                    super::MAX_LINKS
                ),
            ));
        }
        if urdf.links.is_empty() {
            return Err(self.invalid(robot, "has no <link>"));
        }
        let mut index: BTreeMap<&str, usize> = BTreeMap::new();
        for (i, l) in urdf.links.iter().enumerate() {
            if index.insert(l.name.as_str(), i).is_some() {
                return Err(self.shared_name("link", &l.name));
            }
        }
        let mut names = std::collections::BTreeSet::new();
        if let Some(j) = urdf.joints.iter().find(|j| !names.insert(j.name.as_str())) {
            return Err(self.shared_name("joint", &j.name));
        }
        for name in self.options.locked.keys() {
            if !urdf.joints.iter().any(|j| &j.name == name) {
                return Err(
                    self.invalid(format!("locked joint {name}"), "no such joint in the URDF")
                );
            }
        }
        let mut joints = urdf
            .joints
            .iter()
            .map(|j| self.joint(j, &index))
            .collect::<Result<Vec<_>, _>>()?;
        self.hold_mimic_joints(urdf, &mut joints)?;
        let link_names: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
        let root = self.root(&link_names, &joints)?;
        let bolted = bolted_links(root, urdf.links.len(), &joints);
        let lengths = link_lengths(urdf);
        let mut pending = Vec::new();
        let mut links = Vec::with_capacity(urdf.links.len());
        for (i, l) in urdf.links.iter().enumerate() {
            let (link, unsure) = self.link(l, lengths[i], bolted[i].as_deref())?;
            pending.extend(unsure.map(|p| (i, p)));
            links.push(link);
        }
        let model = RobotModel {
            name: urdf.name.clone(),
            source: self.path.to_path_buf(),
            links,
            joints,
            root,
            warnings: Vec::new(),
        };
        if model.joints.is_empty() {
            return Err(self.invalid(
                robot,
                "has no joints (no <joint> element): there is nothing to simulate",
            ));
        }
        if model.dofs().next().is_none() {
            return Err(self.invalid(
                robot,
                format!(
                    "no joint moves (its {} joints are fixed or held): there is nothing to simulate",
                    model.joints.len()
                ),
            ));
        }
        self.check_moving_masses(&model)?;
        let model = self.negligible_inertias(model, pending)?;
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
    fn root(&self, links: &[&str], joints: &[JointModel]) -> Result<usize, RobotError> {
        let mut parents = vec![0usize; links.len()];
        for j in joints {
            parents[j.child] += 1;
            if parents[j.child] > 1 {
                return Err(self.invalid(
                    format!("link {}", links[j.child]),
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
                        .map(|&i| links[i])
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
        links: &[&str],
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
                format!("link {}", links[i]),
                format!(
                    "is not reached from the root link {}: its joints form a loop",
                    links[root]
                ),
            )),
        }
    }

    /// One link; `length` (m) is its size, the scale of a point mass's inertia floor, and
    /// `bolted` the joints that bolt it to the root (empty for the root), `None` for a link
    /// that moves. Returns the link and, for a moving link whose tensor the policy refuses as
    /// impossible, that refusal with the tensor as written, to be judged once `M(q)` is known
    /// ([`Loader::negligible_inertias`]); the link then holds the repaired tensor.
    fn link(
        &mut self,
        link: &urdf_rs::Link,
        length: f64,
        bolted: Option<&[String]>,
    ) -> Result<(LinkModel, Option<Pending>), RobotError> {
        let element = format!("link {}", link.name);
        let (inertial, pending) = match bolted {
            Some(joints) => (self.bolted_inertial(&link.inertial, &element, joints), None),
            None => self.moving_inertial(&link.inertial, &element, length)?,
        };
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
        Ok((
            LinkModel {
                name: link.name.clone(),
                inertial,
                visuals,
                collisions,
            },
            pending,
        ))
    }

    /// The inertial of a link that moves, checked and repaired by the policy; an impossible
    /// tensor under the default policy is repaired for now and returned as [`Pending`].
    fn moving_inertial(
        &mut self,
        i: &urdf_rs::Inertial,
        element: &str,
        length: f64,
    ) -> Result<(Option<Inertial>, Option<Pending>), RobotError> {
        let (mass, com, mut inertia) = read_inertial(i)
            .map_err(|(part, d)| self.invalid(format!("{element}{part}"), d.to_string()))?;
        let mut pending = None;
        // A zero mass with a tensor is a body that only turns (Pinocchio and MuJoCo keep it).
        let rotational_only = mass == 0.0 && inertia != Matrix3::zeros();
        if mass > 0.0 || rotational_only {
            let policy = &self.options.inertia;
            match inertia::check(mass, &com, &inertia, policy, length) {
                Ok(None) => {}
                Ok(Some(repair)) => {
                    self.warnings.push(format!("{element}: {}", repair.message));
                    inertia = repair.inertia;
                }
                Err(refusal) if policy.repair == inertia::InertiaRepair::Degenerate => {
                    let all = InertiaPolicy {
                        repair: inertia::InertiaRepair::All,
                        ..*policy
                    };
                    let repair = inertia::check(mass, &com, &inertia, &all, length)
                        .ok()
                        .flatten()
                        .ok_or_else(|| self.invalid(element, refusal.to_string()))?;
                    let mut moments: Vec<f64> = repair
                        .inertia
                        .symmetric_eigenvalues()
                        .iter()
                        .copied()
                        .collect();
                    moments.sort_by(f64::total_cmp);
                    pending = Some(Pending {
                        refusal,
                        written: inertia,
                        repair: format!("[{:e}, {:e}, {:e}]", moments[0], moments[1], moments[2]),
                    });
                    inertia = repair.inertia;
                }
                Err(refusal) => return Err(self.invalid(element, refusal.to_string())),
            }
        }
        if rotational_only {
            let largest = inertia.symmetric_eigenvalues().amax();
            self.warnings.push(format!(
                "{element}: mass 0 with a non-zero inertia: its rotational inertia is kept, as Pinocchio and MuJoCo do (it adds at most {largest:e} kg·m² to each diagonal entry of M(q))"
            ));
        }
        let inertial = (mass > 0.0 || rotational_only).then_some(Inertial { mass, com, inertia });
        Ok((inertial, pending))
    }

    /// The inertial of a link that never moves (the root, or a link bolted to it by fixed or
    /// held joints): it acts on no joint, so it is kept as written when it is possible, and
    /// ignored with a warning when it is not (never an error).
    fn bolted_inertial(
        &mut self,
        i: &urdf_rs::Inertial,
        element: &str,
        joints: &[String],
    ) -> Option<Inertial> {
        let how = if joints.is_empty() {
            "it is the root link, bolted to the world".to_string()
        } else {
            format!(
                "it is bolted to the root link by the fixed or held joint{} {}",
                if joints.len() == 1 { "" } else { "s" },
                joints.join(", ")
            )
        };
        let mut ignore = |problem: String| {
            self.warnings.push(format!(
                "{element}: {problem}: ignored: {how}, so it never moves and its inertia acts on no joint"
            ));
            None
        };
        let (mass, com, inertia) = match read_inertial(i) {
            Ok(read) => read,
            Err((part, problem)) => return ignore(format!("{}{problem}", part.trim_start())),
        };
        if mass == 0.0 && inertia == Matrix3::zeros() {
            return None;
        }
        // Only whether the tensor is possible: a floor keeps a moving link stable, and this
        // one does not move.
        let possible = InertiaPolicy {
            repair: inertia::InertiaRepair::Degenerate,
            floor: 0.0,
        };
        match inertia::check(mass.max(f64::MIN_POSITIVE), &com, &inertia, &possible, 1.0) {
            Err(refusal) => ignore(refusal.problem),
            Ok(_) => Some(Inertial { mass, com, inertia }),
        }
    }

    /// Judges the moving links whose tensor the policy refused as impossible: repaired with a
    /// warning when the repair moves `M(q)` (at the default configuration) by at most
    /// [`inertia::NEGLIGIBLE_INERTIA`] of the smallest diagonal entry of the joints that move
    /// the link; the refusal otherwise.
    fn negligible_inertias(
        &mut self,
        model: RobotModel,
        pending: Vec<(usize, Pending)>,
    ) -> Result<RobotModel, RobotError> {
        if pending.is_empty() {
            return Ok(model);
        }
        let q: Vec<f64> = model.dofs().map(|j| j.default_position()).collect();
        let m = model.mass_matrix_with(&q, |l| model.links[l].inertial);
        let dof_of = super::dynamics::dof_indices(&model);
        for (link, p) in pending {
            let element = format!("link {}", model.links[link].name);
            let repaired = model.links[link].inertial.map_or(p.written, |i| i.inertia);
            let change = (repaired - p.written).symmetric_eigenvalues().amax();
            let mut movers = Vec::new();
            let mut at = link;
            while let Some((j, joint)) =
                model.joints.iter().enumerate().find(|(_, j)| j.child == at)
            {
                if let Some(k) = dof_of[j] {
                    movers.push((joint.name.clone(), m[(k, k)]));
                }
                at = joint.parent;
            }
            movers.reverse();
            let smallest = movers.iter().map(|(_, d)| *d).fold(f64::INFINITY, f64::min);
            // NaN (no joint moves it, or a NaN change) refuses too.
            let negligible = change <= inertia::NEGLIGIBLE_INERTIA * smallest;
            if !negligible {
                return Err(self.invalid(element, p.refusal.to_string()));
            }
            let names: Vec<&str> = movers.iter().map(|(n, _)| n.as_str()).collect();
            self.warnings.push(format!(
                "{element}: {}, but it cannot matter: raised to {} kg·m² (as plant.inertia_repair = \"all\" does), which moves M(q) by at most {change:e} kg·m², {:.1e} of the smallest diagonal entry {smallest:e} of the joints that move it ({}) at the default configuration",
                p.refusal.problem,
                p.repair,
                change / smallest,
                names.join(", ")
            ));
        }
        Ok(model)
    }

    fn shape(
        &self,
        element: &str,
        origin: &urdf_rs::Pose,
        geometry: &urdf_rs::Geometry,
    ) -> Result<Shape, RobotError> {
        use urdf_rs::Geometry as G;
        let checked =
            |name: &str, v: f64| length(name, v).map_err(|d| self.invalid(element, d.to_string()));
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
                    Err(missing) => Geometry::Mesh {
                        path: PathBuf::from(filename),
                        scale,
                        missing: Some(missing.to_string()),
                    },
                }
            }
        };
        Ok(Shape {
            origin: isometry(origin).map_err(|d| self.invalid(element, d.to_string()))?,
            geometry,
        })
    }

    /// Resolves a mesh URI to an existing file, or says why none was found (every folder
    /// tried); a `package://` path that leaves its package is an error.
    fn resolve(
        &self,
        element: &str,
        uri: &str,
    ) -> Result<Result<PathBuf, MissingMesh>, RobotError> {
        let base = &self.base;
        let not_found = |miss| MissingMesh {
            uri: uri.to_string(),
            miss,
        };
        if let Some(rest) = uri.strip_prefix("package://") {
            let (package, relative) = rest.split_once('/').unwrap_or((rest, ""));
            if escapes(relative) {
                return Err(self.invalid(
                    element,
                    format!("mesh `{uri}` leaves its package folder: package:// paths stay inside the package"),
                ));
            }
            return Ok(self
                .packages
                .find(package, relative)
                .map_err(|m| not_found(Miss::Package(m))));
        }
        let path = match uri.strip_prefix("file://") {
            Some(absolute) => PathBuf::from(absolute),
            None => base.join(uri),
        };
        Ok(if path.is_file() {
            Ok(path)
        } else {
            Err(not_found(Miss::File(path)))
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
            T::Floating => JointKind::Floating,
            T::Planar => JointKind::Planar,
            T::Spherical => JointKind::Spherical,
        };
        let locked_at = self.options.locked.get(&joint.name).copied();
        if !kind.has_one_coordinate() && kind != JointKind::Fixed {
            self.held_at_origin(&element, &joint.name, kind, locked_at)?;
        }
        // A fixed joint has no axis (exporters write `<axis xyz="0 0 0"/>` and ROS, Pinocchio
        // and MuJoCo accept it), and neither has a joint held at its origin.
        let axis = if !kind.has_one_coordinate() {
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
            if kind.has_one_coordinate() && (value.is_nan() || value < 0.0) {
                return Err(self.invalid(
                    element,
                    format!("limit {name} must be >= 0 (0 for none), got {value}"),
                ));
            }
        }
        let positive = |v: f64| (v.is_finite() && v > 0.0).then_some(v);
        let (effort_limit, velocity_limit) = if !kind.has_one_coordinate() {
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
            origin: isometry(&joint.origin).map_err(|d| self.invalid(&element, d.to_string()))?,
            axis,
            limits,
            effort_limit,
            velocity_limit,
            damping,
            friction,
            locked_at,
        })
    }

    /// A joint of several coordinates loads only held at its URDF origin (locked at 0): the
    /// error says how.
    fn held_at_origin(
        &self,
        element: &str,
        name: &str,
        kind: JointKind,
        locked_at: Option<f64>,
    ) -> Result<(), RobotError> {
        let what = match kind {
            JointKind::Planar => "a planar joint (x, y and yaw in its plane: a mobile base)",
            JointKind::Floating => "a floating joint (a free base: 6 coordinates)",
            _ => "a spherical joint (3 rotations)",
        };
        match locked_at {
            None => Err(self.unheld(
                element,
                format!(
                    "{what} is simulated only held at its URDF origin (this tool moves one coordinate per joint)"
                ),
                vec![(name.to_string(), 0.0)],
            )),
            Some(v) if v != 0.0 => Err(self.invalid(
                element,
                format!(
                    "{what} is held at its URDF origin, so its lock value is 0, not {v} (to hold it elsewhere, move its <origin>)"
                ),
            )),
            Some(_) => Ok(()),
        }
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
    /// A chain (j3 mimics j2, which mimics j1) is followed to its first leader; a joint that
    /// mimics itself, a cycle, an initial position given to a follower and a follower held
    /// outside its limits are errors.
    fn hold_mimic_joints(
        &mut self,
        urdf: &urdf_rs::Robot,
        joints: &mut [JointModel],
    ) -> Result<(), RobotError> {
        let position =
            |joints: &[JointModel], name: &str| joints.iter().position(|j| j.name == name);
        // Every follower the loader holds, by name: its index and coupling.
        let mut followers: BTreeMap<&str, (usize, Mimic)> = BTreeMap::new();
        for (f, joint) in urdf.joints.iter().enumerate() {
            let Some(m) = &joint.mimic else { continue };
            if !joints[f].kind.has_one_coordinate() || self.options.locked.contains_key(&joint.name)
            {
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
            if mimic.leader == joint.name {
                return Err(self.invalid(element, "the joint mimics itself"));
            }
            if position(joints, mimic.leader).is_none() {
                return Err(
                    self.invalid(&element, format!("unknown leader joint `{}`", mimic.leader))
                );
            }
            if let Some(v) = self.options.initial.get(&joint.name) {
                return Err(self.invalid(
                    element,
                    format!(
                        "the joint follows `{}` (q = {}·q_{} + {}), so an initial position of its own ({v}) contradicts its leader's; give the leader's instead",
                        mimic.leader, mimic.multiplier, mimic.leader, mimic.offset
                    ),
                ));
            }
            followers.insert(&joint.name, (f, mimic));
        }
        let mut held = Vec::new();
        for joint in &urdf.joints {
            let Some((name, (f, mimic))) = followers.get_key_value(joint.name.as_str()) else {
                continue;
            };
            // Up the chain to the first leader that follows no one: each step is a new joint,
            // so at most `followers` steps.
            let mut chain = vec![*name];
            let mut leader = mimic.leader;
            while let Some((_, up)) = followers.get(leader) {
                if chain.contains(&leader) {
                    chain.push(leader);
                    return Err(self.invalid(
                        format!("joint {name} <mimic>"),
                        format!("the mimic joints form a cycle: {}", chain.join(" → ")),
                    ));
                }
                chain.push(leader);
                leader = up.leader;
            }
            let l = position(joints, leader).ok_or_else(|| {
                self.invalid(
                    format!("joint {name} <mimic>"),
                    format!("unknown leader joint `{leader}`"),
                )
            })?;
            let (leader_at, from) = match joints[l].locked_at {
                Some(v) => (v, "held"),
                None => match self.options.initial.get(leader) {
                    Some(v) => (*v, "its initial position"),
                    None => (joints[l].default_position(), "its default position"),
                },
            };
            joints[l].locked_at = Some(leader_at);
            // Down the chain from the leader: each follower from the joint it mimics.
            let mut at = leader_at;
            for follower in chain.iter().rev() {
                let (_, m) = &followers[follower];
                at = m.multiplier * at + m.offset;
            }
            if let Some([lo, hi]) = joints[*f].limits {
                let slack = |v: f64| 1e-9 * (1.0 + v.abs());
                if !(at >= lo - slack(lo) && at <= hi + slack(hi)) {
                    let unit = if joints[*f].kind == JointKind::Prismatic {
                        "m"
                    } else {
                        "rad"
                    };
                    return Err(self.invalid(
                        format!("joint {name} <mimic>"),
                        format!(
                            "held at {at} {unit} by its leader `{leader}` at {leader_at} ({from}), outside the joint's limits [{lo}, {hi}] {unit}; move `{leader}`"
                        ),
                    ));
                }
            }
            joints[*f].locked_at = Some(at);
            held.push(format!("{name} at {at} (mimics {} at {leader_at})", leader));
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
    /// may move rotational inertia alone (links of zero mass with a tensor). The error names
    /// every such joint and the locks that hold them.
    fn check_moving_masses(&self, model: &RobotModel) -> Result<(), RobotError> {
        let mut massless = Vec::new();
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
                massless.push(j);
            }
        }
        let Some(first) = massless.first() else {
            return Ok(());
        };
        let list = |f: &dyn Fn(&JointModel) -> String, sep: &str| {
            massless.iter().map(|j| f(j)).collect::<Vec<_>>().join(sep)
        };
        let links = list(&|j| model.links[j.child].name.clone(), ", ");
        let joints = list(&|j| j.name.clone(), ", ");
        let verb = if massless.len() == 1 { "moves" } else { "move" };
        Err(self.unheld(
            format!("link {}", model.links[first.child].name),
            format!(
                "{links} {verb} with joint{} {joints} but carr{} no mass (nor any link after {}): a torque there would accelerate nothing",
                if massless.len() == 1 { "" } else { "s" },
                if massless.len() == 1 { "ies" } else { "y" },
                if massless.len() == 1 { "it" } else { "them" },
            ),
            massless
                .iter()
                .map(|j| (j.name.clone(), j.default_position()))
                .collect(),
        ))
    }
}
