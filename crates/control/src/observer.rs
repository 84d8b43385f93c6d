//! The one disturbance-observer structure of the paper: nominal inertia, Q filter and the
//! measurement of what the nominal model explains.

use crate::filter::{DiscreteQ, FilterState, QFilter};
use crate::ParamError;

/// How the observer measures the torque the nominal model explains, `m̂·q̈`, so that the
/// disturbance is what the applied torque did not explain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelerationSource {
    /// Inverse-model DOB (Figs. 1 and 2, eqs 2–7) on a velocity measurement:
    /// `d̂ = Q·τ − m̂·s·Q·q̇`. With `Q = 1` the derivative is the backward difference and the
    /// observer coincides with [`AccelerationSource::DelayedAcceleration`].
    FilteredVelocity,
    /// Ideal TD-DOB (Fig. 3, eqs 8–11): the external disturbance is measured,
    /// `d̂ = −Q·τ_ext`. A reference only: no real joint has this sensor.
    MeasuredDisturbance,
    /// TD-DOB with delayed acceleration feedback (Fig. 4, eqs 13–15):
    /// `d̂(t) = τ(t−T) − m̂·q̈(t−T)`, where `q̈(t−T)` is the mean acceleration the torque
    /// `τ(t−T)` produced over the last period, `(q̇_k − q̇_{k−1})/T`.
    DelayedAcceleration,
    /// TD-DOB with direct acceleration measurement (Fig. 7, eqs 19–20):
    /// `d̂(t) = τ(t−T) − m̂·q̈(t)` with `q̈(t)` from an accelerometer at the sample.
    MeasuredAcceleration,
}

/// A disturbance observer for one joint, in continuous parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observer {
    /// m̂, kg·m² (kg for a prismatic joint): the nominal model is `1/(m̂ s²)`.
    pub nominal_inertia: f64,
    pub q_filter: QFilter,
    pub acceleration: AccelerationSource,
}

/// What one joint's sensors report at a control sample `t_k`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointSample {
    /// q, rad (m).
    pub position: f64,
    /// q̇, rad/s (m/s).
    pub velocity: f64,
    /// q̈ from an acceleration sensor, rad/s² (m/s²); used by
    /// [`AccelerationSource::MeasuredAcceleration`] only.
    pub acceleration: f64,
    /// External disturbance torque τ_ext, N·m (N); used by
    /// [`AccelerationSource::MeasuredDisturbance`] only.
    pub external_torque: f64,
}

/// An observer discretised at the control period (the model; the state is [`ObserverState`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ObserverModel {
    pub observer: Observer,
    /// T, s.
    pub period: f64,
    q: DiscreteQ,
}

/// The changing part of one joint's observer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObserverState {
    /// Q filter on the raw estimate (or on τ for the inverse-model DOB).
    estimate_filter: FilterState,
    /// `s·Q` on q̇ (inverse-model DOB).
    velocity_filter: FilterState,
    /// q̇_{k−1}, rad/s, for the delayed acceleration.
    previous_velocity: f64,
    /// The last estimate d̂_k, N·m.
    pub disturbance_estimate: f64,
}

impl ObserverState {
    /// Number of values in [`ObserverState::to_array`].
    pub const LEN: usize = 2 * FilterState::LEN + 2;

    /// The state as plain numbers, for linear analysis of the loop it closes: the estimate
    /// filter, the velocity filter, q̇_{k−1} and d̂_k.
    pub fn to_array(&self) -> [f64; Self::LEN] {
        let (e, v) = (
            self.estimate_filter.to_array(),
            self.velocity_filter.to_array(),
        );
        [
            e[0],
            e[1],
            e[2],
            v[0],
            v[1],
            v[2],
            self.previous_velocity,
            self.disturbance_estimate,
        ]
    }

    /// The inverse of [`ObserverState::to_array`].
    pub fn from_array(a: [f64; Self::LEN]) -> Self {
        ObserverState {
            estimate_filter: FilterState::from_array([a[0], a[1], a[2]]),
            velocity_filter: FilterState::from_array([a[3], a[4], a[5]]),
            previous_velocity: a[6],
            disturbance_estimate: a[7],
        }
    }
}

impl Observer {
    /// Discretises the observer at the control period `period` (s).
    pub fn discretise(&self, period: f64) -> Result<ObserverModel, ParamError> {
        ParamError::check_positive("nominal_inertia", self.nominal_inertia)?;
        let q = DiscreteQ::new(&self.q_filter, period)?;
        Ok(ObserverModel {
            observer: *self,
            period,
            q,
        })
    }
}

impl ObserverModel {
    /// A state for a joint at rest at the first sample (velocity `sample.velocity`).
    pub fn initial_state(&self, sample: &JointSample) -> ObserverState {
        ObserverState {
            velocity_filter: FilterState::at_rest(sample.velocity),
            previous_velocity: sample.velocity,
            ..ObserverState::default()
        }
    }

    /// A state for a joint at rest at the first sample that has held `estimate` (N·m) for
    /// ever: the estimate starts at it (a bumpless start when it is the torque that holds q0).
    pub fn initial_state_holding(&self, sample: &JointSample, estimate: f64) -> ObserverState {
        ObserverState {
            estimate_filter: self.q.steady_state(estimate),
            disturbance_estimate: estimate,
            ..self.initial_state(sample)
        }
    }

    /// One observer update at sample `k`: `applied_torque` is τ_{k−1}, the torque actually
    /// applied (after saturation) over the period that ends now, and `sample` what the
    /// sensors read at `t_k`. Returns d̂_k, N·m.
    pub fn update(
        &self,
        state: &mut ObserverState,
        applied_torque: f64,
        sample: &JointSample,
    ) -> f64 {
        let m_hat = self.observer.nominal_inertia;
        let d_hat = match self.observer.acceleration {
            AccelerationSource::FilteredVelocity => {
                let q_tau = self.q.filter(&mut state.estimate_filter, applied_torque);
                let sq_velocity = self.q.filter_derivative(
                    &mut state.velocity_filter,
                    sample.velocity,
                    self.period,
                );
                q_tau - m_hat * sq_velocity
            }
            source => {
                let explained = match source {
                    AccelerationSource::MeasuredDisturbance => {
                        applied_torque + sample.external_torque
                    }
                    AccelerationSource::MeasuredAcceleration => m_hat * sample.acceleration,
                    _ => m_hat * self.delayed_acceleration(state, sample.velocity),
                };
                self.q
                    .filter(&mut state.estimate_filter, applied_torque - explained)
            }
        };
        state.disturbance_estimate = d_hat;
        d_hat
    }

    /// The mean acceleration over the last period, `(q̇_k − q̇_{k−1})/T`: the acceleration that
    /// the torque held over that period produced. Pairing τ_{k−1} with the acceleration of the
    /// period before instead is a two-sample mismatch that destabilises the loop.
    fn delayed_acceleration(&self, state: &mut ObserverState, velocity: f64) -> f64 {
        let a = (velocity - state.previous_velocity) / self.period;
        state.previous_velocity = velocity;
        a
    }
}
