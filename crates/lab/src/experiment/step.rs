//! [`RunState`], the data of a run, and [`step`], the one function that moves it.

use tddob_control::{Controller, ControllerState, JointCommand, JointSample, Reference};
use tddob_sim::{Arm, JointState, Plant};

use super::estimator::EstimatorState;
use super::sensors::SensorState;
use super::{
    reference_at, ArmModel, ContactSample, Experiment, JointRow, Measurement, Outcome, Row,
    RowSink, WorldSample, WrenchSample, COLLISION_DETECTED, DIVERGENCE_VELOCITY, FIRST_CONTACT,
    INTERRUPT,
};
use crate::scene::Variant;

/// Everything that changes while an experiment runs, as plain data: the data of
/// `mj_step(m, d)`. The plant's own state lives in the plant.
#[derive(Clone, Debug)]
pub struct RunState {
    /// Index of the next control sample; it is at `t = k·T`.
    pub k: usize,
    /// The plant's true state at t.
    pub truth: Vec<JointState>,
    /// What the sensors report at t.
    pub measurement: Measurement,
    pub control: ControllerState,
    pub estimator: EstimatorState,
    /// The torque the law commanded over the last period, N·m (N): the estimator's input.
    pub torque: Vec<f64>,
    pub sensors: SensorState,
    /// Index of the next of the experiment's events.
    pub next_event: usize,
    /// The arm has touched an obstacle.
    pub touching: bool,
    /// Time and reason, once the plant has left its bounds.
    pub divergence: Option<(f64, String)>,
}

impl RunState {
    /// The state at t = 0 of `experiment` on `plant` (as built, at its initial state).
    pub fn new(experiment: &Experiment, plant: &dyn Plant) -> Self {
        let n = experiment.joints.len();
        let mut truth = vec![JointState::default(); n];
        plant.read(&mut truth);
        let sensors = &experiment.sensors;
        let mut sensor_state = sensors.initial_state(n);
        let measurement = sensors.measure(&mut sensor_state, &truth);
        let controller = &experiment.controller;
        let control = match &experiment.hold_torque {
            Some(torque) => controller.initial_state_holding(&measurement.joints, torque),
            None => controller.initial_state(&measurement.joints),
        };
        RunState {
            k: 0,
            truth,
            measurement,
            control,
            estimator: experiment.estimator.initial_state(),
            torque: vec![0.0; n],
            sensors: sensor_state,
            next_event: 0,
            touching: false,
            divergence: None,
        }
    }

    /// t of the next sample, s.
    pub fn time(&self, experiment: &Experiment) -> f64 {
        self.k as f64 * experiment.period
    }

    /// True once every sample of the experiment has been stepped, or the plant diverged.
    pub fn finished(&self, experiment: &Experiment) -> bool {
        self.k >= experiment.steps || self.divergence.is_some()
    }
}

/// The model-based torque of the reference controllers (zero for every other variant), from
/// the nominal URDF model `model` at the measured state by the recursive Newton–Euler
/// algorithm: `g(q)` for PD + gravity, the full computed torque `M(q)·ū + C(q,q̇)·q̇ + g(q) − m̂·ū`
/// (the law adds m̂·ū). What [`step`] adds to the law's torque, for any caller of the law.
pub fn model_feedforward(
    variant: Variant,
    controller: &Controller,
    model: Option<&ArmModel>,
    references: &[Reference],
    measured: &[JointSample],
) -> Vec<f64> {
    let n = measured.len();
    let Some(arm) = model.filter(|_| variant.is_model_based()) else {
        return vec![0.0; n];
    };
    let q: Vec<f64> = measured.iter().map(|s| s.position).collect();
    let zero = vec![0.0; n];
    if variant != Variant::ComputedTorque {
        return arm.inverse_dynamics(&q, &zero, &zero);
    }
    let ubar: Vec<f64> = controller
        .joints
        .iter()
        .zip(references.iter().zip(measured))
        .map(|(j, (r, s))| j.outer_loop(r, s))
        .collect();
    let qd: Vec<f64> = measured.iter().map(|s| s.velocity).collect();
    let full = arm.inverse_dynamics(&q, &qd, &ubar);
    full.iter()
        .zip(ubar.iter().zip(&controller.joints))
        .map(|(t, (u, j))| t - j.law.nominal_inertia * u)
        .collect()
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

fn world_sample(arm: &Arm) -> WorldSample {
    WorldSample {
        link_poses: arm.link_poses(),
        payloads: (0..arm.model.links.len())
            .filter_map(|l| arm.payload_position(l))
            .collect(),
    }
}

/// The contacts of the period just simulated, and the contact force estimate from the row's
/// measured q and τ̂_ext (what a robot would compute it from).
fn contact_sample(experiment: &Experiment, arm: &Arm, rows: &[JointRow]) -> ContactSample {
    let wrench = experiment
        .estimator
        .contact_force_link()
        .zip(experiment.nominal.arm.as_ref())
        .map(|((link, damping), model)| {
            let q: Vec<f64> = rows.iter().map(|r| r.q_meas).collect();
            let tau: Vec<f64> = rows.iter().map(|r| r.tau_ext_hat).collect();
            let (force_estimate, origin) = model.estimate_force(&q, link, &tau, damping);
            let (force, _) = arm.external_wrench(&origin);
            WrenchSample {
                force,
                force_estimate,
                origin,
            }
        });
    ContactSample {
        external: arm.external_force_acted(),
        force_magnitude: arm.contact_force(),
        contacts: arm.contacts().to_vec(),
        wrench,
    }
}

/// One control period at `t = k·T`: the estimator and the controller read the measurement,
/// the torque is held on `plant` for T, and the next measurement is taken. Returns the row
/// of t. Controllers and estimators see only `state.measurement` and the nominal model.
pub fn step(experiment: &Experiment, state: &mut RunState, plant: &mut dyn Plant) -> Row {
    let e = experiment;
    let n = e.joints.len();
    let t = state.time(e);
    let mut events = Vec::new();
    while let Some((_, text)) = e.events.get(state.next_event).filter(|(at, _)| *at <= t) {
        events.push((t, text.clone()));
        state.next_event += 1;
    }
    let world = plant.arm().map(world_sample);
    let references: Vec<Reference> = e
        .references
        .iter()
        .map(|r| reference_at(r, t, e.period))
        .collect();
    let measured = &state.measurement;
    // `state.torque` still holds what was commanded over the last period.
    let detected = e
        .estimator
        .update(&mut state.estimator, &e.nominal, measured, &state.torque);
    if detected {
        events.push((t, COLLISION_DETECTED.to_string()));
    }
    let tau_ext_hat = state.estimator.observer.estimate.clone();
    let mut feedforward = model_feedforward(
        e.variant,
        &e.controller,
        e.nominal.arm.as_ref(),
        &references,
        &measured.joints,
    );
    if e.estimator.compensate {
        for (f, estimate) in feedforward.iter_mut().zip(&tau_ext_hat) {
            *f -= estimate;
        }
    }
    let mut commands = vec![JointCommand::default(); n];
    e.controller.step(
        &mut state.control,
        t,
        &references,
        &measured.joints,
        &feedforward,
        &mut commands,
    );
    let commanded: Vec<f64> = commands.iter().map(|c| c.torque).collect();
    let applied = e.sensors.actuate(&mut state.sensors, &commanded);
    let stepped = plant.step(&applied, e.period);
    let mut next = vec![JointState::default(); n];
    plant.read(&mut next);
    let next_measured = e.sensors.measure(&mut state.sensors, &next);
    let joints: Vec<JointRow> = (0..n)
        .map(|i| {
            let (seen, truth, c) = (&measured.joints[i], &state.truth[i], &commands[i]);
            let qdd = (next[i].velocity - truth.velocity) / e.period;
            JointRow {
                q: truth.position,
                qd: truth.velocity,
                qdd,
                q_meas: seen.position,
                qd_meas: seen.velocity,
                qdd_meas: seen.acceleration,
                q_ref: references[i].position,
                e: e.controller.joints[i].position_error(references[i].position, truth.position),
                tau: c.torque,
                tau_commanded: c.commanded_torque,
                saturated: c.saturated,
                d_hat: c.disturbance_estimate,
                d_lumped: c.torque - e.nominal_inertia[i] * qdd,
                tau_ext: truth.external_torque,
                tau_ext_hat: tau_ext_hat[i],
            }
        })
        .collect();
    let contact = plant.arm().map(|arm| contact_sample(e, arm, &joints));
    if let Some(c) = &contact {
        if c.external && !state.touching {
            events.push((t + e.period, FIRST_CONTACT.to_string()));
        }
        state.touching |= c.external;
    }
    let failure = match stepped {
        Err(err) => Some(err.to_string()),
        Ok(()) => divergence(&next, &e.joints),
    };
    state.divergence = failure.map(|message| (t + e.period, message));
    state.k += 1;
    state.truth = next;
    state.measurement = next_measured;
    state.torque = commanded;
    Row {
        time: t,
        joints,
        events,
        contact,
        world,
        divergence: state.divergence.clone(),
    }
}

/// Runs `experiment` on `plant` from its initial state, streaming every row to `sinks`. A
/// divergence ends the run early and is reported in the outcome, after the rows before it
/// were streamed; so does [`INTERRUPT`].
pub fn run<E>(
    experiment: &Experiment,
    plant: &mut dyn Plant,
    sinks: &mut [&mut dyn RowSink<E>],
) -> Result<Outcome, E> {
    let mut state = RunState::new(experiment, plant);
    while !state.finished(experiment) {
        if INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
            return Ok(Outcome {
                rows: state.k,
                divergence: None,
                interrupted: Some(state.time(experiment)),
            });
        }
        let row = step(experiment, &mut state, plant);
        for sink in sinks.iter_mut() {
            sink.record(&row)?;
        }
    }
    Ok(Outcome {
        rows: state.k,
        divergence: state.divergence,
        interrupted: None,
    })
}
