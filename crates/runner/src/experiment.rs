//! An experiment: the plant and controller built from a scene, and the one loop that moves them
//! (measure → control → apply → record), one control period at a time.

use tddob_control::{
    AccelerationSource, Compensation, Controller, ControllerState, Discretisation, JointCommand,
    JointLaw, JointSample, PdGains, QFilter, Reference,
};
use tddob_sim::{
    JointState, LinearPlant, LinearPlantModel, LinearPlantState, Plant, TorqueProfile,
};

use crate::error::Error;
use crate::scene::{
    ControllerSpec, DiscretisationSpec, DisturbanceSpec, LoadedScene, PerJoint, PlantSpec,
    QFilterSpec, ReferenceSpec, Variant,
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
}

/// Receives every row of a run, in order, and the events between them.
pub trait RowSink {
    fn record(&mut self, time: f64, joints: &[JointRow]) -> Result<(), Error>;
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
    for name in s.reference.keys() {
        known_joint(scene, &joints, &format!("reference.{name}"), name)?;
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
    let (controller, nominal_inertia) = build_controller(scene, &joints, &s.controller)?;
    let steps = (s.duration / s.control_period).round() as usize;
    let mut windows = vec![
        ("all".to_string(), 0.0, s.duration),
        (
            "before_switch_on".to_string(),
            0.0,
            s.controller.switch_on_time,
        ),
        (
            "after_switch_on".to_string(),
            s.controller.switch_on_time,
            s.duration,
        ),
    ];
    for (name, [start, end]) in &s.metrics.windows {
        if !(start.is_finite() && end.is_finite() && start < end) {
            return Err(scene.error(
                format!("metrics.windows.{name}"),
                format!("must be [start, end] with start < end, got [{start}, {end}]"),
            ));
        }
        windows.push((name.clone(), *start, *end));
    }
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
    };
    Ok((experiment, plant))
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
    match &s.plant {
        PlantSpec::Linear {
            joint,
            mass,
            damping,
            stiffness,
            initial_position,
        } => {
            let mut disturbance = Vec::new();
            for (i, d) in s.disturbance.iter().enumerate() {
                let field = format!("disturbance[{i}]");
                let (target, profile) = torque_profile(d);
                known_joint(
                    scene,
                    std::slice::from_ref(joint),
                    &format!("{field}.joint"),
                    target,
                )?;
                disturbance.push(profile);
            }
            let model = LinearPlantModel {
                joint: joint.clone(),
                mass: *mass,
                damping: *damping,
                stiffness: *stiffness,
                disturbance,
            };
            model.validate().map_err(|e| sim_error(scene, e))?;
            Ok(Box::new(LinearPlant {
                model,
                state: LinearPlantState {
                    position: *initial_position,
                    ..LinearPlantState::default()
                },
            }))
        }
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
) -> Result<(Controller, Vec<f64>), Error> {
    let kp = per_joint(scene, joints, "controller.kp", &spec.kp)?;
    let kd = per_joint(scene, joints, "controller.kd", &spec.kd)?;
    let m_hat = per_joint(
        scene,
        joints,
        "controller.nominal_inertia",
        &spec.nominal_inertia,
    )?;
    let limit = match &spec.torque_limit {
        Some(l) => per_joint(scene, joints, "controller.torque_limit", l)?,
        None => vec![f64::INFINITY; joints.len()],
    };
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
    Ok((Controller { joints: models }, m_hat))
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
        let mut switched_on = self.variant == Variant::Pd;
        for k in 0..self.steps {
            let t = k as f64 * self.period;
            if !switched_on && t >= self.switch_on_time {
                switched_on = true;
                for sink in sinks.iter_mut() {
                    sink.event(t, &format!("DOB on ({})", self.variant.name()))?;
                }
            }
            for i in 0..n {
                refs[i] = reference_at(&self.references[i], t, self.period);
                samples[i] = sample(&states[i]);
            }
            self.controller
                .step(&mut control, t, &refs, &samples, &[], &mut commands);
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
                sink.record(t, &rows)?;
            }
            let failure = match stepped {
                Err(e) => Some(e.to_string()),
                Ok(()) => divergence(&next, &self.joints),
            };
            if let Some(message) = failure {
                return Ok(Outcome {
                    rows: k + 1,
                    divergence: Some((t + self.period, message)),
                });
            }
            std::mem::swap(&mut states, &mut next);
        }
        Ok(Outcome {
            rows: self.steps,
            divergence: None,
        })
    }
}
