//! An experiment: the plant and controller built from a scene, and the one loop that moves them
//! (measure → control → apply → record), one control period at a time.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use tddob_control::{
    AccelerationSource, Compensation, Controller, ControllerState, Discretisation, JointCommand,
    JointLaw, JointSample, PdGains, QFilter, Reference,
};
use tddob_sim::robot::{Inertial, LoadOptions};
use tddob_sim::{
    Arm, ArmOptions, Instrumented, JointState, LinearPlant, LinearPlantModel, LinearPlantState,
    Obstacle, ObstacleShape, Plant, ScheduledPayload, SensorNoise, TorqueProfile, WrenchPulse,
};

use crate::error::Error;
use crate::scene::{
    ControllerSpec, DerivedInertia, DiscretisationSpec, DisturbanceSpec, LoadedScene,
    NominalInertia, ObstacleSpec, PerJoint, PlantSpec, QFilterSpec, ReferenceSpec, UrdfSpec,
    Variant,
};

/// Velocity magnitude past which a run counts as diverged, rad/s (m/s).
pub const DIVERGENCE_VELOCITY: f64 = 1e4;

/// Everything fixed about an experiment once its scene is read.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub scene: LoadedScene,
    pub joints: Vec<String>,
    /// T, s.
    pub period: f64,
    /// Number of control samples.
    pub steps: usize,
    pub variant: Variant,
    pub controller: Controller,
    pub references: Vec<ReferenceSpec>,
    /// m̂ per joint, kg·m² (kg).
    pub nominal_inertia: Vec<f64>,
    pub switch_on_time: f64,
    /// Named metric windows `(name, start, end)`, s.
    pub windows: Vec<(String, f64, f64)>,
    /// |q̇| limits per joint from the URDF, rad/s (m/s).
    pub velocity_limits: Vec<Option<f64>>,
    /// Things worth knowing that do not stop the run (e.g. an m̂ outside the stability bound).
    pub warnings: Vec<String>,
    /// Discrete events known in advance: (time, text).
    pub events: Vec<(f64, String)>,
}

/// One joint at one control sample, as every output sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointRow {
    /// q at t, rad (m).
    pub q: f64,
    /// q̇ at t.
    pub qd: f64,
    /// Mean acceleration over [t, t+T], produced by `tau`.
    pub qdd: f64,
    pub q_ref: f64,
    /// Torque applied over [t, t+T], N·m (N).
    pub tau: f64,
    /// Torque the law asked for before the limit.
    pub tau_commanded: f64,
    pub saturated: bool,
    /// The observer's estimate d̂ at t.
    pub d_hat: f64,
    /// `τ − m̂·q̈`: the disturbance the observer estimates, with the true acceleration.
    pub d_lumped: f64,
    /// The injected external disturbance at t.
    pub tau_ext: f64,
}

/// What a run produced, besides the rows it streamed.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub rows: usize,
    /// Time and reason, if the simulation left its bounds.
    pub divergence: Option<(f64, String)>,
    /// Simulated time at which an interrupt (Ctrl-C) stopped the run.
    pub interrupted: Option<f64>,
}

/// Set by the Ctrl-C handler; the loop stops at the next sample, so outputs stay valid.
pub static INTERRUPT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Receives every row of a run, in order, and the events between them.
pub trait RowSink {
    /// Row at `time`; `plant` is the plant at the start of the period, for sinks that draw it.
    fn record(&mut self, time: f64, joints: &[JointRow], plant: &dyn Plant) -> Result<(), Error>;
    /// A discrete event at `time` (s), e.g. the DOB switching on.
    fn event(&mut self, _time: f64, _text: &str) -> Result<(), Error> {
        Ok(())
    }
}

/// Builds the experiment and its plant from a scene, checking every field.
pub fn build(scene: &LoadedScene) -> Result<(Experiment, Box<dyn Plant>), Error> {
    let s = &scene.scene;
    positive(scene, "duration", s.duration)?;
    positive(scene, "control_period", s.control_period)?;
    let plant = build_plant(scene)?;
    let joints = plant.joint_names();
    for (name, reference) in &s.reference {
        known_joint(scene, &joints, &format!("reference.{name}"), name)?;
        if let ReferenceSpec::MinJerk { waypoints } = reference {
            let increasing = waypoints.windows(2).all(|w| w[0][0] < w[1][0]);
            if waypoints.is_empty()
                || !increasing
                || waypoints.iter().flatten().any(|v| !v.is_finite())
            {
                return Err(scene.error(
                    format!("reference.{name}.waypoints"),
                    "needs finite [time, position] pairs with strictly increasing times",
                ));
            }
        }
    }
    let mut initial = vec![JointState::default(); joints.len()];
    plant.read(&mut initial);
    let references = joints
        .iter()
        .zip(&initial)
        .map(|(j, st)| {
            s.reference
                .get(j)
                .cloned()
                .unwrap_or(ReferenceSpec::Hold { value: st.position })
        })
        .collect();
    // What the URDF loader ignored or changed goes with the run's warnings.
    let mut warnings = plant
        .arm()
        .map_or_else(Vec::new, |a| a.model.warnings.clone());
    positive(
        scene,
        "controller.nominal_scale",
        s.controller.nominal_scale,
    )?;
    let nominal_inertia = nominal_inertia(scene, &joints, plant.as_ref(), &mut warnings)?;
    if s.controller.variant.is_model_based() && plant.arm().is_none() {
        return Err(scene.error(
            "controller.variant",
            format!(
                "`{}` uses the simulator's model and needs a URDF plant",
                s.controller.variant.name()
            ),
        ));
    }
    let limits = torque_limits(scene, &joints, plant.as_ref())?;
    let controller = build_controller(scene, &joints, &s.controller, &nominal_inertia, &limits)?;
    let steps = (s.duration / s.control_period).round() as usize;
    let mut windows = vec![("all".to_string(), 0.0, s.duration)];
    let on = s.controller.switch_on_time;
    if on > 0.0 && on < s.duration {
        windows.push(("before_switch_on".to_string(), 0.0, on));
        windows.push(("after_switch_on".to_string(), on, s.duration));
    }
    let mut events = Vec::new();
    for (i, p) in s.payload.iter().enumerate() {
        let end = p.detach.min(s.duration);
        windows.push((format!("payload{i}_before"), 0.0, p.attach));
        windows.push((format!("payload{i}_during"), p.attach, end));
        if p.detach < s.duration {
            windows.push((format!("payload{i}_after"), p.detach, s.duration));
            events.push((
                p.detach,
                format!("payload {i} ({} kg) detached from {}", p.mass, p.link),
            ));
        }
        events.push((
            p.attach,
            format!("payload {i} ({} kg) attached to {}", p.mass, p.link),
        ));
    }
    for (name, [start, end]) in &s.metrics.windows {
        if !(start.is_finite() && end.is_finite() && start < end) {
            return Err(scene.error(
                format!("metrics.windows.{name}"),
                format!("must be [start, end] with start < end, got [{start}, {end}]"),
            ));
        }
        windows.push((name.clone(), *start, *end));
    }
    let velocity_limits = match plant.arm() {
        Some(arm) => arm.model.dofs().map(|j| j.velocity_limit).collect(),
        None => vec![None; joints.len()],
    };
    let experiment = Experiment {
        scene: scene.clone(),
        joints,
        period: s.control_period,
        steps,
        variant: s.controller.variant,
        controller,
        references,
        nominal_inertia,
        switch_on_time: s.controller.switch_on_time,
        windows,
        velocity_limits,
        warnings,
        events,
    };
    Ok((experiment, plant))
}

/// Eigenvalues of `M⁻¹M̂` for a diagonal M̂ > 0, ascending: real and positive, as those of the
/// SPD matrix `M̂^½·M⁻¹·M̂^½`.
fn inertia_ratio_eigenvalues(m_inv: &DMatrix<f64>, m_hat: &[f64]) -> Vec<f64> {
    let root = DMatrix::from_diagonal(&DVector::from_iterator(
        m_hat.len(),
        m_hat.iter().map(|v| v.max(0.0).sqrt()),
    ));
    let mut e: Vec<f64> = nalgebra::SymmetricEigen::new(&root * m_inv * &root)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

/// m̂ per joint: given, or `α·diag(M(q0))` with `α = 2/(λ_min + λ_max)` of `M⁻¹·diag(M)`, the
/// scale that minimises the spectral radius of `I − M⁻¹M̂`, the per-period contraction of the
/// multi-joint TD-DOB (the paper's `0 < m̂ < 2m` in matrix form). Warns when that radius is
/// ≥ 1 at q0; the norm `‖I − M⁻¹M̂‖ < 1` is sufficient but, for a strongly coupled M, too strict
/// to be met by any diagonal M̂.
fn nominal_inertia(
    scene: &LoadedScene,
    joints: &[String],
    plant: &dyn Plant,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, Error> {
    let field = "controller.nominal_inertia";
    // The URDF's M(q0) and its inverse, for an arm.
    let mass = plant.arm().map(|a| a.nominal_dynamics().0);
    let m_inv = mass.clone().and_then(|m| m.try_inverse());
    let m_hat = match (&scene.scene.controller.nominal_inertia, &mass, &m_inv) {
        (NominalInertia::Given(v), _, _) => per_joint(scene, joints, field, v)?,
        (NominalInertia::Derived(DerivedInertia::MassMatrix), Some(m), Some(m_inv)) => {
            let diagonal: Vec<f64> = m.diagonal().iter().copied().collect();
            let e = inertia_ratio_eigenvalues(m_inv, &diagonal);
            let alpha = 2.0 / (e[0] + e[e.len() - 1]);
            diagonal.iter().map(|d| alpha * d).collect()
        }
        (NominalInertia::Derived(_), _, _) => {
            return Err(scene.error(
                field,
                "\"mass-matrix\" needs a URDF plant with an invertible M(q0); give numbers",
            ))
        }
    };
    let scale = scene.scene.controller.nominal_scale;
    let m_hat: Vec<f64> = m_hat.iter().map(|m| m * scale).collect();
    if let Some(m_inv) = &m_inv {
        if m_hat.iter().all(|v| *v > 0.0) {
            let e = inertia_ratio_eigenvalues(m_inv, &m_hat);
            let radius = e.iter().map(|l| (1.0 - l).abs()).fold(0.0, f64::max);
            if radius >= 1.0 {
                warnings.push(format!(
                    "{field}: the spectral radius of I − M⁻¹M̂ is {radius:.3} ≥ 1 at the initial configuration: the TD-DOB is unstable there"
                ));
            }
        }
    }
    Ok(m_hat)
}

/// |τ| limits: the scene's, else the URDF effort limits, else none.
fn torque_limits(
    scene: &LoadedScene,
    joints: &[String],
    plant: &dyn Plant,
) -> Result<Vec<f64>, Error> {
    match (&scene.scene.controller.torque_limit, plant.arm()) {
        (Some(l), _) => per_joint(scene, joints, "controller.torque_limit", l),
        (None, Some(arm)) => Ok(arm
            .model
            .dofs()
            .map(|j| j.effort_limit.unwrap_or(f64::INFINITY))
            .collect()),
        (None, None) => Ok(vec![f64::INFINITY; joints.len()]),
    }
}

fn positive(scene: &LoadedScene, field: &str, value: f64) -> Result<(), Error> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(scene.error(field, format!("must be finite and > 0, got {value}")))
    }
}

fn known_joint(
    scene: &LoadedScene,
    joints: &[String],
    field: &str,
    name: &str,
) -> Result<(), Error> {
    if joints.iter().any(|j| j == name) {
        Ok(())
    } else {
        Err(scene.error(
            field,
            format!(
                "unknown joint `{name}`; the plant's joints are {}",
                joints.join(", ")
            ),
        ))
    }
}

fn build_plant(scene: &LoadedScene) -> Result<Box<dyn Plant>, Error> {
    let s = &scene.scene;
    let plant: Box<dyn Plant> = match &s.plant {
        PlantSpec::Linear {
            joint,
            mass,
            damping,
            stiffness,
            initial_position,
        } => {
            let disturbance = disturbances(scene, std::slice::from_ref(joint))?
                .into_iter()
                .map(|(_, profile)| profile)
                .collect();
            for (section, empty) in [
                ("payload", s.payload.is_empty()),
                ("obstacle", s.obstacle.is_empty()),
                ("wrench", s.wrench.is_empty()),
            ] {
                if !empty {
                    return Err(scene.error(section, "needs a URDF plant"));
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
        PlantSpec::Urdf(spec) => Box::new(build_arm(scene, spec)?),
    };
    let sensors = &s.sensors;
    let noise = SensorNoise {
        position: sensors.position_noise,
        velocity: sensors.velocity_noise,
        acceleration: sensors.acceleration_noise,
    };
    let instrumented = Instrumented::new(plant, noise, sensors.actuation_delay, sensors.seed)
        .map_err(|e| match e {
            tddob_sim::SimError::Parameter { field, message } => {
                let field = field.replace("noise.", "").to_string() + "_noise";
                scene.error(format!("sensors.{field}"), message)
            }
            other => sim_error(scene, other),
        })?;
    Ok(Box::new(instrumented))
}

fn isometry(position: &[f64; 3], rpy: &[f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Builds the Rapier arm of a scene with its disturbances.
fn build_arm(scene: &LoadedScene, spec: &UrdfSpec) -> Result<Arm, Error> {
    let s = &scene.scene;
    let base = scene.path.parent().unwrap_or(std::path::Path::new("."));
    let model = tddob_sim::robot::load(
        &base.join(&spec.urdf),
        &LoadOptions {
            package_paths: spec.package_paths.iter().map(|p| base.join(p)).collect(),
            locked: spec.locked_joints.clone(),
        },
    )?;
    positive(scene, "plant.physics_dt", spec.physics_dt)?;
    let ratio = s.control_period / spec.physics_dt;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio {
        return Err(scene.error(
            "control_period",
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
        colliders: spec.colliders,
        mass_scale: spec.mass_scale,
    };
    let mut arm = Arm::new(model, options).map_err(|e| sim_error(scene, e))?;
    let joints = arm.joint_names();
    let mut q0 = vec![0.0; joints.len()];
    for (name, value) in &spec.initial_position {
        known_joint(
            scene,
            &joints,
            &format!("plant.initial_position.{name}"),
            name,
        )?;
        q0[arm.dof_index(name).expect("known joint")] = *value;
    }
    arm.set_state(&q0, &vec![0.0; joints.len()]);
    if let Some(linear) = &spec.linear {
        known_joint(scene, &joints, "plant.linear.joint", &linear.joint)?;
        let dof = arm.dof_index(&linear.joint).expect("known joint");
        arm.set_linear_plant(dof, linear.mass, linear.damping, linear.stiffness)
            .map_err(|e| sim_error(scene, e))?;
    }
    for (dof, profile) in disturbances(scene, &joints)? {
        arm.add_torque_profile(dof, profile);
    }
    let link = |field: String, name: &str, arm: &Arm| {
        arm.model.link_index(name).ok_or_else(|| {
            let names: Vec<&str> = arm.model.links.iter().map(|l| l.name.as_str()).collect();
            scene.error(
                field,
                format!("unknown link `{name}`; the links are {}", names.join(", ")),
            )
        })
    };
    for (i, p) in s.payload.iter().enumerate() {
        let field = format!("payload[{i}]");
        let l = link(format!("{field}.link"), &p.link, &arm)?;
        positive(scene, &format!("{field}.mass"), p.mass)?;
        if !(p.attach.is_finite() && p.attach >= 0.0 && p.detach > p.attach) {
            return Err(scene.error(format!("{field}.attach"), "needs 0 <= attach < detach"));
        }
        arm.schedule_payload(ScheduledPayload {
            link: l,
            inertial: Inertial {
                mass: p.mass,
                com: Vector3::from(p.com),
                inertia: Matrix3::from_diagonal(&Vector3::from(p.inertia)),
            },
            attach: p.attach,
            detach: p.detach,
        });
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
    Ok(arm)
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
            scene.error(format!("plant.{field}"), message)
        }
        tddob_sim::SimError::Robot(e) => Error::Robot(e),
    }
}

/// The scene's disturbance torques as (joint index in `joints`, profile); unknown joints are
/// errors naming the entry.
fn disturbances(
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
            known_joint(scene, joints, &format!("disturbance[{i}].joint"), target)?;
            let index = joints
                .iter()
                .position(|j| j == target)
                .expect("known joint");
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

/// One value per joint from a number or a table by joint name.
fn per_joint(
    scene: &LoadedScene,
    joints: &[String],
    field: &str,
    value: &PerJoint,
) -> Result<Vec<f64>, Error> {
    match value {
        PerJoint::All(v) => Ok(vec![*v; joints.len()]),
        PerJoint::Each(table) => {
            for name in table.keys() {
                known_joint(scene, joints, &format!("{field}.{name}"), name)?;
            }
            joints
                .iter()
                .map(|j| {
                    table
                        .get(j)
                        .copied()
                        .ok_or_else(|| scene.error(field, format!("no value for joint `{j}`")))
                })
                .collect()
        }
    }
}

fn compensation(variant: Variant, q_filter: QFilter) -> Compensation {
    let observer = |acceleration| Compensation::Observer {
        q_filter,
        acceleration,
    };
    match variant {
        Variant::Pd => Compensation::None,
        Variant::InverseModel => observer(AccelerationSource::FilteredVelocity),
        Variant::TdIdeal => observer(AccelerationSource::MeasuredDisturbance),
        Variant::TdDelayed => observer(AccelerationSource::DelayedAcceleration),
        Variant::TdDirect => observer(AccelerationSource::MeasuredAcceleration),
        Variant::TdHighGain => Compensation::HighGain,
        Variant::PdGravity | Variant::ComputedTorque => Compensation::None,
    }
}

fn q_filter(spec: &QFilterSpec) -> QFilter {
    match *spec {
        QFilterSpec::Identity => QFilter::Identity,
        QFilterSpec::LowPass {
            order,
            bandwidth,
            discretisation,
        } => QFilter::LowPass {
            order,
            bandwidth,
            discretisation: match discretisation {
                DiscretisationSpec::Exact => Discretisation::Exact,
                DiscretisationSpec::Tustin => Discretisation::Tustin,
            },
        },
    }
}

fn build_controller(
    scene: &LoadedScene,
    joints: &[String],
    spec: &ControllerSpec,
    m_hat: &[f64],
    limit: &[f64],
) -> Result<Controller, Error> {
    let kp = per_joint(scene, joints, "controller.kp", &spec.kp)?;
    let kd = per_joint(scene, joints, "controller.kd", &spec.kd)?;
    if spec.variant == Variant::TdHighGain && spec.q_filter != QFilterSpec::Identity {
        return Err(scene.error(
            "controller.q_filter",
            "the high-gain form is the TD-DOB with Q = 1; use type = \"identity\"",
        ));
    }
    let q = q_filter(&spec.q_filter);
    let mut models = Vec::with_capacity(joints.len());
    for (i, joint) in joints.iter().enumerate() {
        let law = JointLaw {
            gains: PdGains {
                kp: kp[i],
                kd: kd[i],
            },
            nominal_inertia: m_hat[i],
            torque_limit: limit[i],
            compensation: compensation(spec.variant, q),
            switch_on_time: spec.switch_on_time,
            switch_on_ramp: spec.switch_on_ramp,
        };
        let model = law.discretise(scene.scene.control_period).map_err(|e| {
            let field = if e.parameter == "control_period" {
                e.parameter.to_string()
            } else {
                format!("controller.{} (joint `{joint}`)", e.parameter)
            };
            scene.error(field, e.message)
        })?;
        models.push(model);
    }
    Ok(Controller { joints: models })
}

/// The reference of one joint at time `t` (s), sampled at period `period`.
pub fn reference_at(spec: &ReferenceSpec, t: f64, period: f64) -> Reference {
    match *spec {
        ReferenceSpec::Hold { value } => Reference {
            position: value,
            ..Reference::default()
        },
        ReferenceSpec::Step { time, from, to } => {
            let at = |t: f64| if t >= time { to } else { from };
            let position = at(t);
            Reference {
                position,
                velocity: (position - at(t - period)) / period,
                acceleration: 0.0,
            }
        }
        ReferenceSpec::MinJerk { ref waypoints } => min_jerk(waypoints, t),
        ReferenceSpec::Sine {
            offset,
            amplitude,
            frequency,
            phase,
        } => {
            let w = std::f64::consts::TAU * frequency;
            let angle = w * t + phase;
            Reference {
                position: offset + amplitude * angle.sin(),
                velocity: amplitude * w * angle.cos(),
                acceleration: -amplitude * w * w * angle.sin(),
            }
        }
    }
}

/// The minimum-jerk reference through rest-to-rest waypoints `[time, position]`:
/// `q = q0 + Δ·(10s³ − 15s⁴ + 6s⁵)` with `s = (t − t0)/(t1 − t0)`.
fn min_jerk(waypoints: &[[f64; 2]], t: f64) -> Reference {
    let hold = |q: f64| Reference {
        position: q,
        ..Reference::default()
    };
    let (Some(first), Some(last)) = (waypoints.first(), waypoints.last()) else {
        return Reference::default();
    };
    if t <= first[0] {
        return hold(first[1]);
    }
    let Some(pair) = waypoints.windows(2).find(|w| t < w[1][0]) else {
        return hold(last[1]);
    };
    let ([t0, q0], [t1, q1]) = (pair[0], pair[1]);
    let (h, delta) = (t1 - t0, q1 - q0);
    let s = (t - t0) / h;
    Reference {
        position: q0 + delta * s.powi(3) * (10.0 - 15.0 * s + 6.0 * s * s),
        velocity: delta / h * 30.0 * s * s * (1.0 - s).powi(2),
        acceleration: delta / (h * h) * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    }
}

fn sample(state: &JointState) -> JointSample {
    JointSample {
        position: state.position,
        velocity: state.velocity,
        acceleration: state.acceleration,
        external_torque: state.external_torque,
    }
}

/// Why a state is out of bounds, if it is.
fn divergence(states: &[JointState], joints: &[String]) -> Option<String> {
    states.iter().zip(joints).find_map(|(s, j)| {
        if !(s.position.is_finite() && s.velocity.is_finite()) {
            Some(format!(
                "joint `{j}`: non-finite state (q = {}, q̇ = {})",
                s.position, s.velocity
            ))
        } else if s.velocity.abs() > DIVERGENCE_VELOCITY {
            Some(format!(
                "joint `{j}`: |q̇| = {:.3e} exceeds {DIVERGENCE_VELOCITY:e}",
                s.velocity.abs()
            ))
        } else {
            None
        }
    })
}

impl Experiment {
    /// The model-based torque of the reference controllers (zero for every other variant):
    /// `g(q)` for PD + gravity, `M(q)·ū + g(q) − m̂·ū` for computed torque (the law adds m̂·ū).
    fn model_feedforward(
        &self,
        plant: &dyn Plant,
        refs: &[Reference],
        samples: &[JointSample],
        out: &mut [f64],
    ) {
        let Some(arm) = plant.arm().filter(|_| self.variant.is_model_based()) else {
            return;
        };
        let (m, g) = arm.nominal_dynamics();
        out.copy_from_slice(g.as_slice());
        if self.variant == Variant::ComputedTorque {
            let ubar = DVector::from_iterator(
                out.len(),
                self.controller
                    .joints
                    .iter()
                    .zip(refs.iter().zip(samples))
                    .map(|(j, (r, s))| j.outer_loop(r, s)),
            );
            let torque = m * &ubar;
            for (i, o) in out.iter_mut().enumerate() {
                *o += torque[i] - self.nominal_inertia[i] * ubar[i];
            }
        }
    }

    /// Runs the experiment on `plant`, streaming every row to `sinks`. A divergence ends the
    /// run early and is reported in the outcome, after the rows before it were streamed.
    pub fn run(
        &self,
        plant: &mut dyn Plant,
        sinks: &mut [&mut dyn RowSink],
    ) -> Result<Outcome, Error> {
        let n = self.joints.len();
        let mut states = vec![JointState::default(); n];
        let mut next = states.clone();
        plant.read(&mut states);
        let samples: Vec<JointSample> = states.iter().map(sample).collect();
        let mut control: ControllerState = self.controller.initial_state(&samples);
        let mut refs = vec![Reference::default(); n];
        let mut commands = vec![JointCommand::default(); n];
        let mut samples = samples;
        let mut torques = vec![0.0; n];
        let mut rows = vec![JointRow::default(); n];
        let mut feedforward = vec![0.0; n];
        let mut events = self.events.clone();
        if !matches!(
            self.variant,
            Variant::Pd | Variant::PdGravity | Variant::ComputedTorque
        ) {
            events.push((
                self.switch_on_time,
                format!("DOB on ({})", self.variant.name()),
            ));
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut events = events.into_iter().peekable();
        let mut touching = false;
        for k in 0..self.steps {
            let t = k as f64 * self.period;
            if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
                return Ok(Outcome {
                    rows: k,
                    divergence: None,
                    interrupted: Some(t),
                });
            }
            while let Some((_, text)) = events.next_if(|(at, _)| *at <= t) {
                for sink in sinks.iter_mut() {
                    sink.event(t, &text)?;
                }
            }
            for i in 0..n {
                refs[i] = reference_at(&self.references[i], t, self.period);
                samples[i] = sample(&states[i]);
            }
            self.model_feedforward(plant, &refs, &samples, &mut feedforward);
            self.controller.step(
                &mut control,
                t,
                &refs,
                &samples,
                &feedforward,
                &mut commands,
            );
            for (tau, c) in torques.iter_mut().zip(&commands) {
                *tau = c.torque;
            }
            let stepped = plant.step(&torques, self.period);
            plant.read(&mut next);
            for i in 0..n {
                let qdd = (next[i].velocity - states[i].velocity) / self.period;
                rows[i] = JointRow {
                    q: states[i].position,
                    qd: states[i].velocity,
                    qdd,
                    q_ref: refs[i].position,
                    tau: commands[i].torque,
                    tau_commanded: commands[i].commanded_torque,
                    saturated: commands[i].saturated,
                    d_hat: commands[i].disturbance_estimate,
                    d_lumped: commands[i].torque - self.nominal_inertia[i] * qdd,
                    tau_ext: states[i].external_torque,
                };
            }
            for sink in sinks.iter_mut() {
                sink.record(t, &rows, plant)?;
            }
            let contact = plant.arm().is_some_and(|a| a.contact_force() > 0.0);
            if contact && !touching {
                for sink in sinks.iter_mut() {
                    sink.event(t + self.period, "first contact")?;
                }
            }
            touching |= contact;
            let failure = match stepped {
                Err(e) => Some(e.to_string()),
                Ok(()) => divergence(&next, &self.joints),
            };
            if let Some(message) = failure {
                return Ok(Outcome {
                    rows: k + 1,
                    divergence: Some((t + self.period, message)),
                    interrupted: None,
                });
            }
            std::mem::swap(&mut states, &mut next);
        }
        Ok(Outcome {
            rows: self.steps,
            divergence: None,
            interrupted: None,
        })
    }
}
