//! An experiment: the plant and controller built from a scene, and the one loop that moves them
//! (measure → control → apply → record), one control period at a time.

use tddob_control::{Controller, ControllerState, JointCommand, JointSample, Reference};
use tddob_sim::{JointState, Plant};

use crate::error::Error;
use crate::scene::{LoadedScene, ReferenceSpec, Variant};

mod build;
pub mod contraction;
pub(crate) mod controller;
pub mod estimator;
mod plant;
mod reference;

pub use build::build;
pub use reference::reference_at;
/// The event when the arm first touches an obstacle (at the row after the contact).
pub const FIRST_CONTACT: &str = "first contact";
/// The event when the estimator's collision detection starts.
pub const COLLISION_DETECTED: &str = "collision detected";

/// Velocity magnitude past which a run counts as diverged, rad/s (m/s).
pub const DIVERGENCE_VELOCITY: f64 = 1e4;

/// A metric window `(name, start, end)`, s.
pub type Window = (String, f64, f64);

/// An event known in advance `(time, text)`, s.
pub type Event = (f64, String);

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
    /// Named metric windows.
    pub windows: Vec<Window>,
    /// |q̇| limits per joint from the URDF, rad/s (m/s).
    pub velocity_limits: Vec<Option<f64>>,
    /// Things worth knowing that do not stop the run (e.g. an m̂ outside the stability bound).
    pub warnings: Vec<String>,
    /// Discrete events known in advance.
    pub events: Vec<Event>,
    /// The TD-DOB's predicted contraction at q0 and at each payload attach (arms).
    pub contraction: Vec<contraction::Contraction>,
    /// What the analysis predicts for this run (see [`crate::analyze::predict`]).
    pub prediction: Option<crate::analyze::Prediction>,
    /// The torque that holds q0 (N·m), where the estimate starts with
    /// `initial_estimate = "hold"`.
    pub hold_torque: Option<Vec<f64>>,
    /// The external-torque estimator of `[estimator]`.
    pub estimator: estimator::Estimator,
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
    /// Tracking error `q_ref − q`, wrapped to (−π, π] on a continuous joint.
    pub e: f64,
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
    /// The estimator's τ̂_ext at t (of the external torque over the last period).
    pub tau_ext_hat: f64,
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
    /// The model-based torque of the reference controllers (zero for every other variant),
    /// from the URDF model by the recursive Newton–Euler algorithm: `g(q)` for PD + gravity, the
    /// full computed torque `M(q)·ū + C(q,q̇)·q̇ + g(q) − m̂·ū` (the law adds m̂·ū), with the
    /// measured q̇.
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
        let n = out.len();
        let torque = if self.variant == Variant::ComputedTorque {
            let ubar: Vec<f64> = self
                .controller
                .joints
                .iter()
                .zip(refs.iter().zip(samples))
                .map(|(j, (r, s))| j.outer_loop(r, s))
                .collect();
            let qd: Vec<f64> = samples.iter().map(|s| s.velocity).collect();
            let full = arm.nominal_inverse_dynamics(&qd, &ubar);
            full.iter()
                .zip(ubar.iter().zip(&self.nominal_inertia))
                .map(|(t, (u, m))| t - m * u)
                .collect()
        } else {
            let zero = vec![0.0; n];
            arm.nominal_inverse_dynamics(&zero, &zero)
        };
        out.copy_from_slice(&torque);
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
        let mut control: ControllerState = match &self.hold_torque {
            Some(torque) => self.controller.initial_state_holding(&samples, torque),
            None => self.controller.initial_state(&samples),
        };
        let mut refs = vec![Reference::default(); n];
        let mut commands = vec![JointCommand::default(); n];
        let mut samples = samples;
        let mut torques = vec![0.0; n];
        let mut rows = vec![JointRow::default(); n];
        let mut feedforward = vec![0.0; n];
        let mut events = self.events.clone();
        if self.variant.has_observer() {
            events.push((
                self.switch_on_time,
                format!("DOB on ({})", self.variant.name()),
            ));
        }
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut events = events.into_iter().peekable();
        let mut touching = false;
        let mut estimate = self.estimator.initial_state();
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
            // `torques` still holds what was applied over the last period.
            if self
                .estimator
                .update(&mut estimate, plant, &samples, &torques)
            {
                for sink in sinks.iter_mut() {
                    sink.event(t, COLLISION_DETECTED)?;
                }
            }
            let tau_ext_hat = &estimate.observer.estimate;
            feedforward.fill(0.0);
            self.model_feedforward(plant, &refs, &samples, &mut feedforward);
            if self.estimator.compensate {
                for (f, e) in feedforward.iter_mut().zip(tau_ext_hat) {
                    *f -= e;
                }
            }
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
                    e: self.controller.joints[i]
                        .position_error(refs[i].position, states[i].position),
                    tau: commands[i].torque,
                    tau_commanded: commands[i].commanded_torque,
                    saturated: commands[i].saturated,
                    d_hat: commands[i].disturbance_estimate,
                    d_lumped: commands[i].torque - self.nominal_inertia[i] * qdd,
                    tau_ext: states[i].external_torque,
                    tau_ext_hat: tau_ext_hat[i],
                };
            }
            for sink in sinks.iter_mut() {
                sink.record(t, &rows, plant)?;
            }
            let contact = plant.arm().is_some_and(|a| a.contact_force() > 0.0);
            if contact && !touching {
                for sink in sinks.iter_mut() {
                    sink.event(t + self.period, FIRST_CONTACT)?;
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
