//! [`RunState`], the data of a run, and [`step`], the one function that moves it.

use std::sync::{Arc, LazyLock};

use tddob_control::{Controller, ControllerState, JointCommand, JointSample, Reference};
use tddob_sim::{Arm, JointState, Plant};

use super::estimator::EstimatorState;
use super::sensors::SensorState;
use super::twin::NoiseTwin;
use super::{
    reference_at, ArmModel, ContactSample, Experiment, JointRow, Measurement, ModelScratch,
    Outcome, Outputs, Row, RowSink, StopToken, WorldSample, WrenchSample, COLLISION_DETECTED,
    DIVERGENCE_VELOCITY, FIRST_CONTACT,
};
use crate::scene::Variant;

/// The texts of the events a step finds, shared so that a row carries them without
/// allocating.
static COLLISION_DETECTED_TEXT: LazyLock<Arc<str>> = LazyLock::new(|| COLLISION_DETECTED.into());
static FIRST_CONTACT_TEXT: LazyLock<Arc<str>> = LazyLock::new(|| FIRST_CONTACT.into());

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
    /// What [`step`] computes beyond the joints (none unless asked: [`run`] asks its sinks).
    pub outputs: Outputs,
    /// The row of the last [`step`].
    pub row: Row,
    /// The working memory of [`step`], sized by [`RunState::new`].
    scratch: Scratch,
}

/// Buffers [`step`] fills and reuses, so that a step allocates nothing.
#[derive(Clone, Debug, Default)]
struct Scratch {
    references: Vec<Reference>,
    feedforward: Vec<f64>,
    commands: Vec<JointCommand>,
    commanded: Vec<f64>,
    applied: Vec<f64>,
    next: Vec<JointState>,
    next_measurement: Measurement,
    /// q and τ̂_ext as measured, for the contact force estimate.
    measured_q: Vec<f64>,
    tau_ext_hat: Vec<f64>,
    /// The row's world sample while a row does not carry one.
    world: WorldSample,
    /// The nominal URDF model's terms, for an arm.
    model: Option<ModelScratch>,
}

impl RunState {
    /// The state at t = 0 of `experiment` on `plant` (as built, at its initial state).
    pub fn new(experiment: &Experiment, plant: &dyn Plant) -> Self {
        let n = experiment.joints.len();
        let mut truth = vec![JointState::default(); n];
        plant.read(&mut truth);
        let sensors = &experiment.sensors;
        let mut sensor_state = sensors.initial_state(n);
        let mut measurement = Measurement::default();
        sensors.measure(&mut sensor_state, &truth, &mut measurement);
        let controller = &experiment.controller;
        let control = match &experiment.hold_torque {
            Some(torque) => controller.initial_state_holding(&measurement.joints, torque),
            None => controller.initial_state(&measurement.joints),
        };
        let links = plant.arm().map_or(0, |arm| arm.model.links.len());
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
            outputs: Outputs::default(),
            row: Row {
                joints: vec![JointRow::default(); n],
                events: Vec::with_capacity(experiment.events.len() + 2),
                ..Row::default()
            },
            scratch: Scratch {
                references: Vec::with_capacity(n),
                feedforward: vec![0.0; n],
                commands: vec![JointCommand::default(); n],
                commanded: vec![0.0; n],
                applied: vec![0.0; n],
                next: vec![JointState::default(); n],
                next_measurement: Measurement {
                    joints: Vec::with_capacity(n),
                },
                measured_q: vec![0.0; n],
                tau_ext_hat: vec![0.0; n],
                world: WorldSample {
                    link_poses: Vec::with_capacity(links),
                    payloads: Vec::with_capacity(links),
                },
                model: experiment.nominal.arm.as_ref().map(ModelScratch::new),
            },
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
/// (the law adds m̂·ū), into `out` (one per joint). What [`step`] adds to the law's torque, for
/// any caller of the law; `scratch` is the model's ([`ModelScratch::new`]), and with it nothing
/// is allocated.
pub fn model_feedforward(
    variant: Variant,
    controller: &Controller,
    model: Option<(&ArmModel, &mut ModelScratch)>,
    references: &[Reference],
    measured: &[JointSample],
    out: &mut [f64],
) {
    let Some((arm, s)) = model.filter(|_| variant.is_model_based()) else {
        out.fill(0.0);
        return;
    };
    for (q, m) in s.q.iter_mut().zip(measured) {
        *q = m.position;
    }
    let (robot, gravity) = (&arm.robot, &arm.gravity);
    if variant != Variant::ComputedTorque {
        let inertial = |l: usize| robot.links[l].inertial;
        robot.rnea(
            &mut s.dynamics,
            &s.q,
            &s.zero,
            &s.zero,
            gravity,
            inertial,
            out,
        );
        return;
    }
    for ((u, j), (r, m)) in s
        .ubar
        .iter_mut()
        .zip(&controller.joints)
        .zip(references.iter().zip(measured))
    {
        *u = j.outer_loop(r, m);
    }
    for (qd, m) in s.qd.iter_mut().zip(measured) {
        *qd = m.velocity;
    }
    robot.inverse_dynamics_into(&mut s.dynamics, &s.q, &s.qd, &s.ubar, gravity, &mut s.tau);
    for ((o, t), (u, j)) in out
        .iter_mut()
        .zip(&s.tau)
        .zip(s.ubar.iter().zip(&controller.joints))
    {
        *o = t - j.law.nominal_inertia * u;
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

/// The link poses and payload positions of `arm` into `world`.
fn world_sample(arm: &Arm, world: &mut WorldSample) {
    arm.link_poses_into(&mut world.link_poses);
    world.payloads.clear();
    world.payloads.extend(
        (0..arm.model.links.len()).filter_map(|l| arm.payload_position_at(l, &world.link_poses)),
    );
}

/// The contacts of the period just simulated into `sample` (the contact points only with
/// [`Outputs::contacts`]), and with [`Outputs::wrench`] the contact force estimate from the
/// row's measured q and τ̂_ext (what a robot would compute it from).
fn contact_sample(
    experiment: &Experiment,
    arm: &Arm,
    outputs: Outputs,
    scratch: &mut Scratch,
    rows: &[JointRow],
    sample: &mut ContactSample,
) {
    sample.external = arm.external_force_acted();
    sample.force_magnitude = arm.contact_force();
    sample.contacts.clear();
    if outputs.contacts {
        sample.contacts.extend_from_slice(arm.contacts());
    }
    let link = experiment
        .estimator
        .contact_force_link()
        .zip(experiment.nominal.arm.as_ref())
        .filter(|_| outputs.wrench);
    sample.wrench = link.map(|((link, damping), model)| {
        for ((q, tau), r) in scratch
            .measured_q
            .iter_mut()
            .zip(scratch.tau_ext_hat.iter_mut())
            .zip(rows)
        {
            (*q, *tau) = (r.q_meas, r.tau_ext_hat);
        }
        let data = &mut scratch.model.as_mut().expect("an arm's scratch").dynamics;
        let (force_estimate, origin) = model.estimate_force(
            data,
            &scratch.measured_q,
            link,
            &scratch.tau_ext_hat,
            damping,
        );
        let (force, _) = arm.external_wrench(&origin);
        WrenchSample {
            force,
            force_estimate,
            origin,
        }
    });
}

/// One control period at `t = k·T`: the estimator and the controller read the measurement,
/// the torque is held on `plant` for T, and the next measurement is taken. Returns the row
/// of t (`state.row`). Controllers and estimators see only `state.measurement` and the
/// nominal model. After the first few samples it allocates nothing of its own (its buffers
/// live in the state).
pub fn step<'s>(
    experiment: &Experiment,
    state: &'s mut RunState,
    plant: &mut dyn Plant,
) -> &'s Row {
    let e = experiment;
    let t = state.time(e);
    let RunState {
        row, scratch: s, ..
    } = state;
    row.time = t;
    row.events.clear();
    while let Some((_, text)) = e.events.get(state.next_event).filter(|(at, _)| *at <= t) {
        row.events.push((t, text.clone()));
        state.next_event += 1;
    }
    if let Some(world) = row.world.take() {
        s.world = world;
    }
    if let Some(arm) = plant.arm().filter(|_| state.outputs.world) {
        world_sample(arm, &mut s.world);
        row.world = Some(std::mem::take(&mut s.world));
    }
    s.references.clear();
    s.references
        .extend(e.references.iter().map(|r| reference_at(r, t, e.period)));
    let measured = &state.measurement;
    // `state.torque` still holds what was commanded over the last period.
    let detected = e
        .estimator
        .update(&mut state.estimator, &e.nominal, measured, &state.torque);
    if detected {
        row.events.push((t, COLLISION_DETECTED_TEXT.clone()));
    }
    let tau_ext_hat = &state.estimator.observer.estimate;
    model_feedforward(
        e.variant,
        &e.controller,
        e.nominal.arm.as_ref().zip(s.model.as_mut()),
        &s.references,
        &measured.joints,
        &mut s.feedforward,
    );
    if e.estimator.compensate {
        for (f, estimate) in s.feedforward.iter_mut().zip(tau_ext_hat) {
            *f -= estimate;
        }
    }
    e.controller.step(
        &mut state.control,
        t,
        &s.references,
        &measured.joints,
        &s.feedforward,
        &mut s.commands,
    );
    for (c, command) in s.commanded.iter_mut().zip(&s.commands) {
        *c = command.torque;
    }
    e.sensors
        .actuate(&mut state.sensors, &s.commanded, &mut s.applied);
    let stepped = plant.step(&s.applied, e.period);
    plant.read(&mut s.next);
    e.sensors
        .measure(&mut state.sensors, &s.next, &mut s.next_measurement);
    for (i, joint) in row.joints.iter_mut().enumerate() {
        let (seen, truth, c) = (&measured.joints[i], &state.truth[i], &s.commands[i]);
        let qdd = (s.next[i].velocity - truth.velocity) / e.period;
        *joint = JointRow {
            q: truth.position,
            qd: truth.velocity,
            qdd,
            q_meas: seen.position,
            qd_meas: seen.velocity,
            qdd_meas: seen.acceleration,
            q_ref: s.references[i].position,
            e: e.controller.joints[i].position_error(s.references[i].position, truth.position),
            tau: c.torque,
            tau_commanded: c.commanded_torque,
            saturated: c.saturated,
            d_hat: c.disturbance_estimate,
            d_lumped: c.torque - e.nominal_inertia[i] * qdd,
            tau_ext: truth.external_torque,
            tau_ext_hat: tau_ext_hat[i],
        };
    }
    match plant.arm() {
        Some(arm) => {
            let contact = row.contact.get_or_insert_with(ContactSample::default);
            contact_sample(e, arm, state.outputs, s, &row.joints, contact);
            if contact.external && !state.touching {
                row.events.push((t + e.period, FIRST_CONTACT_TEXT.clone()));
            }
            state.touching |= contact.external;
        }
        None => row.contact = None,
    }
    let failure = match stepped {
        Err(err) => Some(err.to_string()),
        Ok(()) => divergence(&s.next, &e.joints),
    };
    state.divergence = failure.map(|message| (t + e.period, message));
    state.k += 1;
    std::mem::swap(&mut state.truth, &mut s.next);
    std::mem::swap(&mut state.measurement, &mut s.next_measurement);
    state.torque.copy_from_slice(&s.commanded);
    row.divergence.clone_from(&state.divergence);
    row
}

/// Runs `experiment` on `plant` from its initial state, streaming every row to `sinks`, and
/// with `twin` (`metrics.sensor_noise`) its noise-free twin in lockstep, each twin row to the
/// sinks after the run's own. Each row computes what its sinks want ([`RowSink::wants`]). A
/// divergence ends the run early and is reported in the outcome, after the rows before it
/// were streamed; so does `stop`.
pub fn run<E>(
    experiment: &Experiment,
    plant: &mut dyn Plant,
    mut twin: Option<&mut NoiseTwin>,
    sinks: &mut [&mut dyn RowSink<E>],
    stop: &StopToken,
) -> Result<Outcome, E> {
    let mut state = RunState::new(experiment, plant);
    while !state.finished(experiment) {
        if stop.is_stopped() {
            return Ok(Outcome {
                rows: state.k,
                divergence: None,
                interrupted: Some(state.time(experiment)),
            });
        }
        let t = state.time(experiment);
        state.outputs = sinks
            .iter()
            .fold(Outputs::default(), |o, sink| o | sink.wants(t));
        let row = step(experiment, &mut state, plant);
        for sink in sinks.iter_mut() {
            sink.record(row)?;
        }
        if let Some(twin_row) = twin.as_deref_mut().and_then(NoiseTwin::step) {
            for sink in sinks.iter_mut() {
                sink.record_twin(twin_row);
            }
        }
    }
    Ok(Outcome {
        rows: state.k,
        divergence: state.divergence,
        interrupted: None,
    })
}
