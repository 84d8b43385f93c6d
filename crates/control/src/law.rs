//! The joint control law: the PD outer loop of the paper, the DOB compensation, torque limits
//! with anti-windup, and the switch-on of the compensation at a given time.

use crate::filter::QFilter;
use crate::observer::{AccelerationSource, JointSample, Observer, ObserverModel, ObserverState};
use crate::ParamError;

/// PD gains of the outer loop `ū = q̈_ref + K_d·ė + K_p·e`, in acceleration units so that the
/// compensated joint follows eq (24) whatever its inertia.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdGains {
    /// K_p, 1/s².
    pub kp: f64,
    /// K_d, 1/s.
    pub kd: f64,
}

/// What the control law adds to the nominal torque `m̂·ū`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Compensation {
    /// PD alone: `τ = m̂·ū`.
    None,
    /// The unified DOB: `τ = m̂·ū + d̂` with the observer's estimate.
    Observer {
        q_filter: QFilter,
        acceleration: AccelerationSource,
    },
    /// The simplified TD-DOB written as high-gain feedback (eq 15 with `Q = 1`):
    /// `τ_k = τ_{k−1} + m̂·(ū_k − q̈_{k−1})`, the integrator `m̂/(1 − e^{−sT})` on the
    /// acceleration error. It gives the same torque as the delayed-acceleration TD-DOB.
    HighGain,
}

/// One joint's control law in continuous parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLaw {
    pub gains: PdGains,
    /// m̂, kg·m² (kg).
    pub nominal_inertia: f64,
    /// |τ| limit, N·m (N); `f64::INFINITY` for none.
    pub torque_limit: f64,
    pub compensation: Compensation,
    /// Time the compensation switches on, s (the paper: 5 s). Before it the observer runs in
    /// the background, so its estimate has no start-up transient when it is switched on.
    pub switch_on_time: f64,
    /// Time over which the compensation ramps from 0 to full, s; 0 switches it on at once.
    pub switch_on_ramp: f64,
    /// The position is an angle on the circle (a continuous joint): the tracking error wraps
    /// to (−π, π], so 3.1 rad against −3.1 rad is 0.08 rad, not 6.2.
    pub wraps_position: bool,
}

/// The desired motion of one joint at a sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    /// q_ref, rad (m).
    pub position: f64,
    /// q̇_ref, rad/s (m/s).
    pub velocity: f64,
    /// q̈_ref, rad/s² (m/s²).
    pub acceleration: f64,
}

/// What the control law decided for one joint at one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointCommand {
    /// ū, rad/s².
    pub outer_loop: f64,
    /// d̂, N·m: the observer's estimate (the implicit one for the high-gain form, 0 for PD).
    pub disturbance_estimate: f64,
    /// Torque the law asked for, N·m.
    pub commanded_torque: f64,
    /// Torque applied after the limit, N·m: held until the next sample.
    pub torque: f64,
    pub saturated: bool,
}

/// A joint law discretised at the control period (the model).
#[derive(Clone, Debug, PartialEq)]
pub struct JointModel {
    pub law: JointLaw,
    /// T, s.
    pub period: f64,
    observer: Option<ObserverModel>,
}

/// The changing part of one joint's law.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointLawState {
    /// τ_{k−1}, the torque applied over the last period, N·m.
    pub applied_torque: f64,
    observer: ObserverState,
    /// q̇_{k−1}, rad/s, for the high-gain form.
    previous_velocity: f64,
}

impl JointLaw {
    /// Checks the parameters and discretises the law at the control period `period` (s).
    pub fn discretise(&self, period: f64) -> Result<JointModel, ParamError> {
        ParamError::check_positive("control_period", period)?;
        ParamError::check_positive("nominal_inertia", self.nominal_inertia)?;
        ParamError::check_non_negative("kp", self.gains.kp)?;
        ParamError::check_non_negative("kd", self.gains.kd)?;
        if self.torque_limit.is_nan() || self.torque_limit <= 0.0 {
            return Err(ParamError::new(
                "torque_limit",
                format!("must be > 0, got {}", self.torque_limit),
            ));
        }
        ParamError::check_non_negative("switch_on_ramp", self.switch_on_ramp)?;
        if self.switch_on_time.is_nan() {
            return Err(ParamError::new(
                "switch_on_time",
                "must be a time in s, got NaN",
            ));
        }
        let observer = match self.compensation {
            Compensation::Observer {
                q_filter,
                acceleration,
            } => Some(
                Observer {
                    nominal_inertia: self.nominal_inertia,
                    q_filter,
                    acceleration,
                }
                .discretise(period)?,
            ),
            Compensation::HighGain if self.switch_on_ramp > 0.0 => {
                return Err(ParamError::new(
                    "switch_on_ramp",
                    "the high-gain form has no estimate to ramp; use 0",
                ))
            }
            _ => None,
        };
        Ok(JointModel {
            law: *self,
            period,
            observer,
        })
    }

    /// Weight of the compensation at time `t`: 0 before switch-on, then a linear ramp to 1.
    fn compensation_weight(&self, t: f64) -> f64 {
        if t < self.switch_on_time {
            0.0
        } else if self.switch_on_ramp > 0.0 {
            ((t - self.switch_on_time) / self.switch_on_ramp).min(1.0)
        } else {
            1.0
        }
    }
}

impl JointModel {
    /// The state of a joint at rest at the first sample, with no torque applied yet.
    pub fn initial_state(&self, sample: &JointSample) -> JointLawState {
        JointLawState {
            applied_torque: 0.0,
            observer: self
                .observer
                .as_ref()
                .map_or_else(ObserverState::default, |o| o.initial_state(sample)),
            previous_velocity: sample.velocity,
        }
    }

    /// The tracking error `e = q_ref − q`, wrapped to (−π, π] on a continuous joint.
    pub fn position_error(&self, reference: f64, position: f64) -> f64 {
        let e = reference - position;
        if self.law.wraps_position {
            let wrapped = e.rem_euclid(std::f64::consts::TAU);
            if wrapped > std::f64::consts::PI {
                wrapped - std::f64::consts::TAU
            } else {
                wrapped
            }
        } else {
            e
        }
    }

    /// A state for a joint at rest at the first sample that has been held by `torque` (N·m)
    /// for ever, e.g. the torque that holds q0 against gravity: the observer's estimate starts
    /// there instead of at 0, so switching on at t = 0 does not drop the joint (a bumpless
    /// start).
    pub fn initial_state_holding(&self, sample: &JointSample, torque: f64) -> JointLawState {
        JointLawState {
            applied_torque: torque,
            observer: self
                .observer
                .as_ref()
                .map_or_else(ObserverState::default, |o| {
                    o.initial_state_holding(sample, torque)
                }),
            previous_velocity: sample.velocity,
        }
    }

    /// The outer loop `ū = q̈_ref + K_d·(q̇_ref − q̇) + K_p·e`, rad/s² (m/s²).
    pub fn outer_loop(&self, reference: &Reference, sample: &JointSample) -> f64 {
        let gains = &self.law.gains;
        reference.acceleration
            + gains.kd * (reference.velocity - sample.velocity)
            + gains.kp * self.position_error(reference.position, sample.position)
    }

    /// One control sample at time `t` (s): measures against the reference, updates the observer
    /// with the torque applied over the last period, and returns the torque to hold until the
    /// next sample. `feedforward` (N·m) is added to the torque, e.g. a model-based gravity term.
    pub fn step(
        &self,
        state: &mut JointLawState,
        t: f64,
        reference: &Reference,
        sample: &JointSample,
        feedforward: f64,
    ) -> JointCommand {
        let law = &self.law;
        let m_hat = law.nominal_inertia;
        let outer_loop = self.outer_loop(reference, sample);
        let nominal = m_hat * outer_loop + feedforward;
        let weight = law.compensation_weight(t);
        let (disturbance_estimate, commanded_torque) = match (&self.observer, law.compensation) {
            (Some(observer), _) => {
                let d_hat = observer.update(&mut state.observer, state.applied_torque, sample);
                (d_hat, nominal + weight * d_hat)
            }
            (None, Compensation::HighGain) => {
                let acceleration = (sample.velocity - state.previous_velocity) / self.period;
                let tau = if weight > 0.0 {
                    state.applied_torque + m_hat * (outer_loop - acceleration) + feedforward
                } else {
                    nominal
                };
                (tau - nominal, tau)
            }
            (None, _) => (0.0, nominal),
        };
        state.previous_velocity = sample.velocity;
        let torque = commanded_torque.clamp(-law.torque_limit, law.torque_limit);
        state.applied_torque = torque;
        JointCommand {
            outer_loop,
            disturbance_estimate,
            commanded_torque,
            torque,
            saturated: torque != commanded_torque,
        }
    }
}

impl JointLawState {
    /// Number of values in [`JointLawState::to_array`].
    pub const LEN: usize = ObserverState::LEN + 2;

    /// The state as plain numbers — τ_{k−1}, the observer's state, q̇_{k−1} — so a linear
    /// analysis can probe the very law that runs (see `tddob-analysis`).
    pub fn to_array(&self) -> [f64; Self::LEN] {
        let mut out = [0.0; Self::LEN];
        out[0] = self.applied_torque;
        out[1..=ObserverState::LEN].copy_from_slice(&self.observer.to_array());
        out[Self::LEN - 1] = self.previous_velocity;
        out
    }

    /// The inverse of [`JointLawState::to_array`].
    pub fn from_array(a: [f64; Self::LEN]) -> Self {
        let mut observer = [0.0; ObserverState::LEN];
        observer.copy_from_slice(&a[1..=ObserverState::LEN]);
        JointLawState {
            applied_torque: a[0],
            observer: ObserverState::from_array(observer),
            previous_velocity: a[Self::LEN - 1],
        }
    }
}

/// The control laws of all joints of a plant, in joint order.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    pub joints: Vec<JointModel>,
}

/// The changing part of a [`Controller`].
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerState {
    pub joints: Vec<JointLawState>,
}

impl Controller {
    pub fn initial_state(&self, samples: &[JointSample]) -> ControllerState {
        ControllerState {
            joints: self
                .joints
                .iter()
                .zip(samples)
                .map(|(j, s)| j.initial_state(s))
                .collect(),
        }
    }

    /// As [`Controller::initial_state`], each joint held by `torques` (N·m) at the start.
    pub fn initial_state_holding(
        &self,
        samples: &[JointSample],
        torques: &[f64],
    ) -> ControllerState {
        ControllerState {
            joints: self
                .joints
                .iter()
                .zip(samples.iter().zip(torques))
                .map(|(j, (s, t))| j.initial_state_holding(s, *t))
                .collect(),
        }
    }

    /// One control sample for every joint; writes the commands into `out`.
    pub fn step(
        &self,
        state: &mut ControllerState,
        t: f64,
        references: &[Reference],
        samples: &[JointSample],
        feedforward: &[f64],
        out: &mut [JointCommand],
    ) {
        for (i, joint) in self.joints.iter().enumerate() {
            out[i] = joint.step(
                &mut state.joints[i],
                t,
                &references[i],
                &samples[i],
                feedforward.get(i).copied().unwrap_or(0.0),
            );
        }
    }
}
