//! `tddob inspect`: the model as the simulator sees it, for diffing against MuJoCo, Pinocchio
//! or Drake.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use tddob_model::{self as robot, JointKind, LoadOptions};
use tddob_sim::{Arm, ArmOptions};

use crate::error::{Argument, Error, Text};

/// One joint as loaded.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct JointReport {
    pub name: String,
    /// `revolute`, `continuous`, `prismatic`, `fixed`, or `locked` (held by the options; a
    /// planar, floating or spherical joint loads only so, at its URDF origin).
    #[serde(rename = "type")]
    pub kind: String,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
    /// [lower, upper], rad or m; null for none.
    pub limits: Option<[f64; 2]>,
    pub effort_limit: Option<f64>,
    pub velocity_limit: Option<f64>,
    pub damping: f64,
    pub friction: f64,
}

/// One link's mass properties (principal inertia, kg·m², and COM, m, in the link frame).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LinkReport {
    pub name: String,
    pub mass: f64,
    pub com: [f64; 3],
    pub principal_inertia: [f64; 3],
    pub collision_shapes: usize,
    pub visual_shapes: usize,
}

/// Everything `inspect` reports; `--json` prints this.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    pub robot: String,
    pub urdf: PathBuf,
    /// DOF names, the order of every vector and matrix below.
    pub dofs: Vec<String>,
    pub joints: Vec<JointReport>,
    pub links: Vec<LinkReport>,
    pub total_mass: f64,
    /// The configuration q of the dynamic quantities, rad (m).
    pub q: Vec<f64>,
    /// M(q), row-major.
    pub mass_matrix: Vec<Vec<f64>>,
    /// g(q): the torques that hold the arm still, N·m (N).
    pub gravity_torque: Vec<f64>,
    /// q̈ at q with q̇ = 0 and τ = 0 as Rapier steps it (one substep of 1 ms), rad/s² (m/s²):
    /// `(M + dt·D)⁻¹(−g)`, D the URDF's joint damping, which Rapier treats implicitly. On a
    /// light joint with damping it is not `M⁻¹(−g)`: the Panda's free finger (15 g, damping
    /// 0.3 N·s/m) gets 2 % less.
    pub free_acceleration: Vec<f64>,
    /// `M(q)⁻¹(−g(q))`, the free acceleration of the continuous dynamics (Pinocchio's
    /// `aba(q, 0, 0)`), rad/s² (m/s²).
    pub free_acceleration_continuous: Vec<f64>,
    /// The velocities of `coriolis_torque`, rad/s (m/s).
    pub qd: Vec<f64>,
    /// `C(q,q̇)q̇`, the Coriolis and centrifugal torques at q and `qd` (recursive
    /// Newton–Euler), N·m (N).
    pub coriolis_torque: Vec<f64>,
    /// Every URDF field ignored or changed while loading.
    pub warnings: Vec<String>,
}

fn kind_name(kind: JointKind, locked: bool) -> &'static str {
    match (kind, locked) {
        (JointKind::Fixed, _) => "fixed",
        (_, true) => "locked",
        (kind, false) => kind.urdf_name(),
    }
}

/// Largest |q| and |q̇| `inspect` evaluates at, rad (m) and rad/s (m/s): the speed beyond
/// which a run counts as diverged.
pub const MAX_STATE: f64 = 1e4;

/// `inspect`'s arguments, as a front end takes them; [`InspectOptions::load_options`] checks
/// them.
#[derive(Clone, Debug, PartialEq)]
pub struct InspectOptions {
    pub urdf: PathBuf,
    /// Folders searched for `package://` URIs.
    pub package_paths: Vec<PathBuf>,
    /// Joints held fixed, `JOINT=VALUE` (rad or m).
    pub locks: Vec<String>,
    /// The configuration, DOF order, rad (m); zeros when empty.
    pub q: Vec<f64>,
    /// The velocities of the Coriolis torque, DOF order, rad/s (m/s); zeros when empty.
    pub qd: Vec<f64>,
    /// Which link inertias are repaired: `off`, `degenerate` or `all` (as
    /// `plant.inertia_repair`).
    pub inertia_repair: String,
    /// Relative floor of the principal moments, in (0, 1) (as `plant.inertia_floor`).
    pub inertia_floor: f64,
}

impl InspectOptions {
    /// The loader's options these arguments ask for, or the argument that is wrong.
    pub fn load_options(&self) -> Result<LoadOptions, Error> {
        let floor = self.inertia_floor;
        if !(floor > 0.0 && floor < 1.0) {
            return Err(Error::argument(
                Argument::InertiaFloor,
                None,
                format!("must be > 0 and < 1, got {floor}"),
            ));
        }
        let repair: robot::InertiaRepair =
            serde::Deserialize::deserialize(serde::de::value::StrDeserializer::<
                serde::de::value::Error,
            >::new(&self.inertia_repair))
            .map_err(|_| {
                Error::argument(
                    Argument::InertiaRepair,
                    None,
                    format!("`{}`: expected off, degenerate or all", self.inertia_repair),
                )
            })?;
        let mut locked = BTreeMap::new();
        for entry in &self.locks {
            let bad =
                |problem: String| Error::argument(Argument::Lock, Some(entry.clone()), problem);
            let (name, value) = entry
                .split_once('=')
                .ok_or_else(|| bad("expected JOINT=VALUE".into()))?;
            let value: f64 = value
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| bad(format!("`{value}` is not a finite number")))?;
            if locked.insert(name.to_string(), value).is_some() {
                return Err(bad(format!(
                    "`{name}` is locked twice: which value was meant cannot be known; give it once"
                )));
            }
        }
        Ok(LoadOptions {
            package_paths: self.package_paths.clone(),
            locked,
            initial: BTreeMap::new(),
            inertia: robot::InertiaPolicy { repair, floor },
        })
    }
}

/// One value per DOF of `argument` (zeros when it is empty), every one finite and at most
/// [`MAX_STATE`] in magnitude.
fn dof_vector(argument: Argument, values: &[f64], names: &[String]) -> Result<Vec<f64>, Error> {
    let n = names.len();
    if values.is_empty() {
        return Ok(vec![0.0; n]);
    }
    let bad = |problem: String| Error::argument(argument, None, problem);
    if values.len() != n {
        return Err(bad(format!(
            "expected {n} values ({}), got {}",
            names.join(", "),
            values.len()
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(bad(format!(
            "the value for {} is {}, not a finite number",
            names[i], values[i]
        )));
    }
    match values.iter().position(|v| v.abs() > MAX_STATE) {
        Some(i) => Err(bad(format!(
            "the value for {} is {:e}, beyond the limit of {MAX_STATE:e} (where a run counts as diverged)",
            names[i], values[i]
        ))),
        None => Ok(values.to_vec()),
    }
}

/// An error naming `what` (and the argument it came from) when one of `values` is not
/// finite: `inspect` never prints `null`.
fn finite(urdf: &Path, what: Text, values: &[f64]) -> Result<(), Error> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::bad_input(
            urdf,
            what.then(
                " is not finite at this q and q̇ (the model overflows): check the URDF's masses and the velocities",
            ),
        ))
    }
}

/// Loads the URDF and evaluates the model at `q` and `qd` (DOF order; zero if empty).
pub fn inspect(options: &InspectOptions) -> Result<Report, Error> {
    report(&options.urdf, load(options)?, &options.q, &options.qd)
}

/// Loads the URDF of `options` with its package paths, locks and inertia policy (its `q` and
/// `qd` are not read).
pub fn load(options: &InspectOptions) -> Result<robot::RobotModel, Error> {
    let urdf = options.urdf.as_path();
    let load = options.load_options()?;
    if let Some(why) = tddob_model::files::not_a_file(urdf) {
        return Err(Error::unread(urdf, Some("cannot read URDF"), why.into()));
    }
    Ok(robot::load(urdf, &load)?)
}

/// The report of `model`, loaded from `urdf` ([`load`]), at `q` and `qd` (DOF order; zero if
/// empty).
pub fn report(
    urdf: &Path,
    model: robot::RobotModel,
    q: &[f64],
    qd: &[f64],
) -> Result<Report, Error> {
    let n = model.dofs().count();
    let names = model.dof_names();
    let q = dof_vector(Argument::Q, q, &names)?;
    let qd = dof_vector(Argument::Qd, qd, &names)?;
    let joints = model
        .joints
        .iter()
        .map(|j| JointReport {
            name: j.name.clone(),
            kind: kind_name(j.kind, j.locked_at.is_some()).into(),
            axis: j.axis.into_inner().into(),
            limits: j.limits,
            effort_limit: j.effort_limit,
            velocity_limit: j.velocity_limit,
            damping: j.damping,
            friction: j.friction,
        })
        .collect();
    let links = model
        .links
        .iter()
        .map(|l| {
            let (mass, com, principal) = l.inertial.map_or((0.0, [0.0; 3], [0.0; 3]), |i| {
                let mut e = nalgebra::SymmetricEigen::new(i.inertia).eigenvalues;
                e.as_mut_slice().sort_by(f64::total_cmp);
                (i.mass, i.com.into(), e.into())
            });
            LinkReport {
                name: l.name.clone(),
                mass,
                com,
                principal_inertia: principal,
                collision_shapes: l.collisions.len(),
                visual_shapes: l.visuals.len(),
            }
        })
        .collect();
    let arm_options = ArmOptions {
        solver_iterations: 1,
        colliders: false,
        ..ArmOptions::default()
    };
    let (total_mass, name, dofs, warnings) = (
        model.total_mass(),
        model.name.clone(),
        model.dof_names(),
        model.warnings.clone(),
    );
    let mut arm =
        Arm::new(model, arm_options).map_err(|e| Error::bad_input(urdf, e.to_string()))?;
    arm.set_state(&q, &vec![0.0; n]);
    let m = arm.mass_matrix();
    let g = arm.gravity_torque();
    let zero = vec![0.0; n];
    let coriolis_torque: Vec<f64> = arm
        .nominal_inverse_dynamics(&qd, &zero)
        .iter()
        .zip(&arm.nominal_inverse_dynamics(&zero, &zero))
        .map(|(a, b)| a - b)
        .collect();
    arm.advance(&vec![0.0; n], arm.options.dt)
        .map_err(|e| Error::bad_input(urdf, e.to_string()))?;
    let free_acceleration = arm.free_acceleration();
    let free_acceleration_continuous: Vec<f64> = m
        .clone()
        .lu()
        .solve(&(-&g))
        .map_or_else(|| vec![f64::NAN; n], |a| a.as_slice().to_vec());
    finite(urdf, "M(q)".into(), m.as_slice())?;
    finite(urdf, "g(q)".into(), g.as_slice())?;
    finite(urdf, "the free acceleration".into(), &free_acceleration)?;
    finite(urdf, "M(q)⁻¹(−g(q))".into(), &free_acceleration_continuous)?;
    finite(
        urdf,
        Text::from("C(q, q̇)q̇ (").and(Argument::Qd).then(")"),
        &coriolis_torque,
    )?;
    Ok(Report {
        robot: name,
        urdf: urdf.to_path_buf(),
        dofs,
        joints,
        links,
        total_mass,
        q,
        mass_matrix: m.row_iter().map(|r| r.iter().copied().collect()).collect(),
        gravity_torque: g.as_slice().to_vec(),
        free_acceleration,
        free_acceleration_continuous,
        qd,
        coriolis_torque,
        warnings,
    })
}

/// The report as text for a terminal.
pub fn text(r: &Report) -> String {
    let mut out = format!("robot {} ({})\n\njoints:\n", r.robot, r.urdf.display());
    for j in &r.joints {
        let limits = j
            .limits
            .map_or("none".to_string(), |[lo, hi]| format!("[{lo}, {hi}]"));
        out.push_str(&format!(
            "  {:<24} {:<10} axis {:?} limits {limits} effort {:?} velocity {:?} damping {} friction {}\n",
            j.name, j.kind, j.axis, j.effort_limit, j.velocity_limit, j.damping, j.friction
        ));
    }
    out.push_str("\nlinks:\n");
    for l in &r.links {
        out.push_str(&format!(
            "  {:<24} mass {:.6} kg  com {:?}  principal inertia {:?}  collision {} visual {}\n",
            l.name, l.mass, l.com, l.principal_inertia, l.collision_shapes, l.visual_shapes
        ));
    }
    out.push_str(&format!(
        "\ntotal mass {:.6} kg\nq = {:?}\n\nM(q):\n",
        r.total_mass, r.q
    ));
    for row in &r.mass_matrix {
        out.push_str(&format!(
            "  {}\n",
            row.iter()
                .map(|v| format!("{v:>12.6}"))
                .collect::<Vec<_>>()
                .join(" ")
        ));
    }
    out.push_str(&format!(
        "\ng(q) = {:?}\nfree acceleration (Rapier, (M + dt·D)⁻¹(−g), dt = 1 ms) = {:?}\nfree acceleration (M⁻¹(−g)) = {:?}\nC(q, q̇)q̇ at q̇ = {:?}: {:?}\n",
        r.gravity_torque, r.free_acceleration, r.free_acceleration_continuous, r.qd, r.coriolis_torque
    ));
    for w in &r.warnings {
        out.push_str(&format!("warning: {w}\n"));
    }
    out
}
