//! Building an experiment from a scene: every field checked, the plant and controller wired.

use tddob_sim::{JointState, Plant};

use super::controller::{build_controller, nominal_inertia, torque_limits};
use super::plant::build_plant;
use super::{Event, Experiment, Window};
use crate::analyze;
use crate::error::Error;
use crate::scene::check::has_sample;
use crate::scene::{InitialEstimate, LoadedScene, PlantSpec, ReferenceSpec, Scene};
use tddob_sim::on_grid;

/// Builds the experiment and its plant from a scene, checking every field.
pub fn build(scene: &LoadedScene) -> Result<(Experiment, Box<dyn Plant>), Error> {
    let s = &scene.scene;
    let mut plant = build_plant(scene)?;
    let joints = plant.joint_names();
    for name in s.reference.keys() {
        known_joint(scene, &joints, &format!("reference.{name}"), name)?;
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
            format!(
                "`{}` uses the simulator's model and needs a URDF plant",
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
    let estimator = super::estimator::build_estimator(scene, &joints, plant.as_ref())?;
    let steps = (s.duration / s.control_period).round() as usize;
    let (windows, events) = windows_and_events(s);
    warnings.extend(empty_window_warnings(s));
    let velocity_limits = match plant.arm() {
        Some(arm) => arm.model.dofs().map(|j| j.velocity_limit).collect(),
        None => vec![None; joints.len()],
    };
    let mut experiment = Experiment {
        scene: scene.clone(),
        joints,
        period: s.control_period,
        steps,
        variant: s.controller.variant,
        controller,
        references,
        nominal_inertia,
        switch_on_time: on_grid(s.controller.switch_on_time, s.control_period),
        windows,
        velocity_limits,
        warnings,
        events,
        contraction: Vec::new(),
        hold_torque: hold_torque(s, plant.as_ref(), &initial),
        prediction: None,
        estimator,
    };
    if experiment.variant.has_observer() || analyze::linear_plant(&experiment).is_some() {
        // One analysis pass (q0 and each payload attach for an arm) gives both the contraction
        // metrics and the prediction.
        let report = analyze::analyze(&experiment, plant.as_mut(), 0);
        let mut warnings = Vec::new();
        experiment.contraction = super::contraction::from_configurations(
            &report.configurations,
            s.control_period,
            &mut warnings,
        );
        let prediction = analyze::Prediction::of(&report);
        if !prediction.stable {
            warnings.push(format!(
                "controller: the analysis predicts an unstable loop (spectral radius {:.4} ≥ 1); see `tddob analyze`",
                prediction.spectral_radius
            ));
        }
        experiment.warnings.extend(warnings);
        experiment.prediction = Some(prediction);
    }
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
            format!("payload {i} ({} kg) attached to {}", p.mass, p.link),
        ));
        if detach < s.duration {
            events.push((
                detach,
                format!("payload {i} ({} kg) detached from {}", p.mass, p.link),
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

pub(super) fn known_joint(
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
