//! Building an experiment from a scene: every field checked, the plant and controller wired.

use tddob_analysis::LinearPlant;
use tddob_sim::{JointState, Plant};

use super::controller::{build_controller, nominal_inertia, torque_limits};
use super::estimator::Identifiability;
use super::plant::build_plant;
use super::{ArmModel, Event, Experiment, NominalModel, PlantFacts, Sensors, Window};
use crate::error::{Error, Kind};
use crate::scene::check::has_sample;
use crate::scene::{InitialEstimate, LoadedScene, PlantSpec, ReferenceSpec, Scene, Variant};
use tddob_sim::on_grid;

/// The nominal model of a scene's plant: the URDF model as loaded (what the arm was built
/// from, before its mass scale and payloads) and the paper plant's m, b, k.
fn nominal_model(s: &Scene, plant: &dyn Plant) -> NominalModel {
    let linear = match &s.plant {
        PlantSpec::Linear(l) => Some((l.mass, l.damping, l.stiffness)),
        PlantSpec::Urdf(u) => u.linear.as_ref().map(|l| (l.mass, l.damping, l.stiffness)),
    };
    NominalModel {
        arm: plant.arm().map(|arm| {
            let base_pose = arm.options.base_pose;
            ArmModel {
                robot: arm.model.clone(),
                gravity: base_pose.rotation.inverse() * arm.options.gravity,
                base_pose,
            }
        }),
        linear: linear.map(|(mass, damping, stiffness)| LinearPlant {
            mass,
            damping,
            stiffness,
        }),
    }
}

/// Builds the experiment and its plant from a scene, checking every field.
pub fn build(scene: &LoadedScene) -> Result<(Experiment, Box<dyn Plant>), Error> {
    let s = &scene.scene;
    let (plant, payloads) = build_plant(scene)?;
    let joints = plant.joint_names();
    for name in s.reference.keys() {
        scene.known_joint(&joints, &format!("reference.{name}"), name)?;
    }
    let mut initial = vec![JointState::default(); joints.len()];
    plant.read(&mut initial);
    let references: Vec<ReferenceSpec> = joints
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
    let nominal_inertia = nominal_inertia(scene, &joints, plant.as_ref())?;
    if s.controller.variant.is_model_based() && plant.arm().is_none() {
        return Err(scene.error(
            "controller.variant",
            Kind::Inconsistent,
            format!(
                "`{}` uses the URDF model and needs a URDF plant",
                s.controller.variant.name()
            ),
        ));
    }
    let limits = torque_limits(scene, &joints, plant.as_ref())?;
    let wraps: Vec<bool> = match plant.arm() {
        Some(arm) => arm.model.dofs().map(|j| j.wraps()).collect(),
        None => vec![false; joints.len()],
    };
    let controller = build_controller(
        scene,
        &joints,
        &s.controller,
        &nominal_inertia,
        &limits,
        &wraps,
    )?;
    let nominal = nominal_model(s, plant.as_ref());
    let mut estimator = super::estimator::build_estimator(scene, &joints, &nominal)?;
    if let (Some((link, name)), Some(arm)) = (&estimator.contact_link, plant.arm()) {
        let facts = arm.link_jacobian(*link).map(|j| Identifiability::of(&j));
        if let Some(f) = facts.as_ref().filter(|f| f.rank < 6) {
            warnings.push(format!(
                "estimator.contact_link: the Jacobian of `{name}` has rank {} < 6 at q0, so F̂ = (Jᵀ)⁺τ̂_ext cannot see {} wrench direction(s) there (listed in metrics.estimator.contact_wrench.unidentifiable) and its force can be far off",
                f.rank,
                6 - f.rank
            ));
        }
        estimator.identifiability = facts;
    }
    let steps = (s.duration / s.control_period).round() as usize;
    let (windows, mut events) = windows_and_events(s);
    let switch_on_time = on_grid(s.controller.switch_on_time, s.control_period);
    if s.controller.variant.has_observer() {
        events.push((
            switch_on_time,
            format!("DOB on ({})", s.controller.variant.name()).into(),
        ));
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    warnings.extend(empty_window_warnings(s));
    let velocity_limits = match plant.arm() {
        Some(arm) => arm.model.dofs().map(|j| j.velocity_limit).collect(),
        None => vec![None; joints.len()],
    };
    let prismatic: Vec<bool> = match plant.arm() {
        Some(arm) => arm
            .model
            .dofs()
            .map(|j| j.kind == tddob_model::JointKind::Prismatic)
            .collect(),
        None => vec![true; joints.len()],
    };
    let sensors = Sensors::of(scene, &joints, &prismatic)?;
    let accelerometer_set = (0..joints.len()).any(|i| {
        let joint = sensors.joint(i);
        joint.acceleration.is_some()
            || joint.accelerometer_bias != 0.0
            || joint.acceleration_noise != 0.0
    });
    if accelerometer_set && s.controller.variant != Variant::TdDirect {
        warnings.push(format!(
            "sensors.acceleration: only `td-direct` reads the measured q̈ (the CSV's qdd_meas); `{}` does not",
            s.controller.variant.name()
        ));
    }
    warnings.extend(unused_sensor_noise(&sensors, &joints));
    if let (Variant::TdDirect, PlantSpec::Urdf(u)) = (s.controller.variant, &s.plant) {
        // With exact q̇ and q̈ sensors the accelerometer reads the Δv/T td-delayed computes.
        let exact = (0..joints.len()).all(|i| {
            let j = sensors.joint(i);
            j.velocity.is_none()
                && j.velocity_noise == 0.0
                && j.acceleration.is_none()
                && j.acceleration_noise == 0.0
                && j.accelerometer_bias == 0.0
        });
        if exact && u.physics_dt == s.control_period {
            warnings.push(
                "controller.variant: `td-direct` with plant.physics_dt = control_period and exact velocity and acceleration sensors reads the Δv of the whole period, so it equals `td-delayed` bit for bit".to_string(),
            );
        }
    }
    let disturbances = super::plant::disturbances(scene, &joints)?;
    let facts = match &s.plant {
        PlantSpec::Linear(_) => PlantFacts {
            substeps: None,
            mass_scale: 1.0,
            obstacles: false,
            joint_damping: vec![0.0; joints.len()],
            joint_friction: vec![0.0; joints.len()],
        },
        PlantSpec::Urdf(u) => {
            let dynamics = |f: fn(&tddob_model::JointModel) -> f64| -> Vec<f64> {
                match plant.arm() {
                    Some(arm) if !u.ideal_joints => arm.model.dofs().map(f).collect(),
                    _ => vec![0.0; joints.len()],
                }
            };
            PlantFacts {
                substeps: Some((s.control_period / u.physics_dt).round() as usize),
                mass_scale: u.mass_scale,
                obstacles: !s.obstacle.is_empty(),
                joint_damping: dynamics(|j| j.damping),
                joint_friction: dynamics(|j| j.friction),
            }
        }
    };
    warnings.extend(super::checks::warnings(scene));
    let experiment = Experiment {
        name: scene.name(),
        scene_file: scene.path.clone(),
        scene_hash: scene.hash.clone(),
        joints,
        period: s.control_period,
        steps,
        duration: s.duration,
        variant: s.controller.variant,
        controller,
        references,
        nominal_inertia,
        nominal_scale: s.controller.nominal_scale,
        switch_on_time,
        windows,
        velocity_limits,
        warnings,
        events,
        hold_torque: hold_torque(s, plant.as_ref(), &initial),
        estimator,
        nominal,
        sensors,
        disturbances,
        payloads,
        plant: facts,
        initial_position: initial.iter().map(|st| st.position).collect(),
    };
    super::checks::plant(scene, &experiment, plant.as_ref())?;
    Ok((experiment, plant))
}

/// The torque that holds the initial state, when the scene asks the estimate to start there.
fn hold_torque(s: &Scene, plant: &dyn Plant, initial: &[JointState]) -> Option<Vec<f64>> {
    if s.controller.initial_estimate != InitialEstimate::Hold {
        return None;
    }
    let stiffness = match &s.plant {
        PlantSpec::Linear(l) => Some(l.stiffness),
        PlantSpec::Urdf(u) => u.linear.as_ref().map(|l| l.stiffness),
    };
    match (stiffness, plant.arm()) {
        (Some(k), _) => Some(initial.iter().map(|st| k * st.position).collect()),
        (None, Some(arm)) => Some(arm.nominal_dynamics().1.as_slice().to_vec()),
        (None, None) => None,
    }
}

/// Metric windows `(name, start, end)` and the events known in advance `(time, text)`, every
/// time on the control grid (see [`tddob_sim::on_grid`]). An automatic window that holds no
/// sample (e.g. before a payload attached at 0 s) is left out rather than reported as perfect.
fn windows_and_events(s: &Scene) -> (Vec<Window>, Vec<Event>) {
    let grid = |t: f64| on_grid(t, s.control_period);
    let mut windows = vec![("all".to_string(), 0.0, s.duration)];
    let on = grid(s.controller.switch_on_time);
    if on > 0.0 {
        windows.push(("before_switch_on".to_string(), 0.0, on));
        windows.push(("after_switch_on".to_string(), on, s.duration));
    }
    let mut events = Vec::new();
    for (i, p) in s.payload.iter().enumerate() {
        let (attach, detach) = (grid(p.attach), grid(p.detach));
        windows.push((format!("payload{i}_before"), 0.0, attach));
        windows.push((format!("payload{i}_during"), attach, detach.min(s.duration)));
        windows.push((format!("payload{i}_after"), detach, s.duration));
        events.push((
            attach,
            format!("payload {i} ({} kg) attached to {}", p.mass, p.link).into(),
        ));
        if detach < s.duration {
            events.push((
                detach,
                format!("payload {i} ({} kg) detached from {}", p.mass, p.link).into(),
            ));
        }
    }
    windows
        .retain(|(name, start, end)| name == "all" || (start < end && has_sample(s, *start, *end)));
    for (name, [start, end]) in &s.metrics.windows {
        windows.push((name.clone(), grid(*start), grid(*end)));
    }
    (windows, events)
}

/// A warning for each joint whose velocity (acceleration) sensor noise or bias is set while its
/// q̇ (q̈) is differentiated: no sensor is there to have it.
fn unused_sensor_noise(sensors: &Sensors, joints: &[String]) -> Vec<String> {
    let mut warnings = Vec::new();
    for (i, name) in joints.iter().enumerate() {
        let joint = sensors.joint(i);
        if joint.velocity.is_some() && joint.velocity_noise != 0.0 {
            warnings.push(format!(
                "sensors.velocity_noise: joint `{name}`'s q̇ is differentiated from its encoder (sensors.velocity), so its velocity noise is unused"
            ));
        }
        if joint.acceleration.is_some()
            && (joint.acceleration_noise != 0.0 || joint.accelerometer_bias != 0.0)
        {
            warnings.push(format!(
                "sensors.acceleration_noise: joint `{name}`'s q̈ is differentiated from its q̇ (sensors.acceleration), so its accelerometer noise and bias are unused"
            ));
        }
    }
    warnings
}

/// A warning for each scene window that holds no sample of the run (e.g. after a shortened
/// `duration`): its figures are `null` with 0 samples, never a perfect 0.
fn empty_window_warnings(s: &Scene) -> Vec<String> {
    s.metrics
        .windows
        .iter()
        .filter(|(_, [start, end])| !has_sample(s, *start, *end))
        .map(|(name, [start, end])| {
            format!(
                "metrics.windows.{name}: [{start}, {end}) holds no control sample of the run (0 … {} s); its figures are null",
                s.duration
            )
        })
        .collect()
}
