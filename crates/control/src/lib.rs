//! Disturbance observers in the unified form of S. Jung, "On the Unified Approach to the
//! Disturbance Observer": every DOB is a nominal inverse model `1/(m̂ s²)` plus a Q filter, and
//! differs only in how it measures what the nominal model explains.
//!
//! Convention (the paper's eq 12): each joint obeys `m̂·q̈ + d = τ`, where `d` lumps everything
//! the nominal inertia `m̂` does not explain (friction, gravity, coupling, inertia error, external
//! torques). The observer estimates `d̂ ≈ d` from the torque applied over the last control period
//! and the motion it produced; the control law applies `τ = m̂·ū + d̂`, so the joint behaves as the
//! nominal double integrator and the outer loop `ū = q̈_ref + K_d·ė + K_p·e` sees eq (24).
//!
//! The crate knows nothing of physics engines and does no I/O. Units are SI: torques in N·m
//! (forces in N for prismatic joints), angles in rad, inertias in kg·m² (kg).

mod differentiator;
mod estimator;
mod filter;
mod law;
mod observer;

pub use differentiator::{Differentiator, DifferentiatorState};
pub use estimator::{
    inverse_dynamics_residual, momentum_residual, ExternalTorqueObserver, ExternalTorqueState,
    MomentumSample,
};
pub use filter::{DiscreteQ, Discretisation, FilterState, QFilter};
pub use law::{
    Compensation, Controller, ControllerState, JointCommand, JointLaw, JointLawState, JointModel,
    PdGains, Reference,
};
pub use observer::{AccelerationSource, JointSample, Observer, ObserverModel, ObserverState};

/// A controller parameter that is out of range, named as it is in a scene file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{parameter}: {message}")]
pub struct ParamError {
    /// Parameter name, e.g. `nominal_inertia` or `q_filter.bandwidth`.
    pub parameter: &'static str,
    pub message: String,
}

impl ParamError {
    pub fn new(parameter: &'static str, message: impl Into<String>) -> Self {
        ParamError {
            parameter,
            message: message.into(),
        }
    }

    /// Accepts a finite value > 0.
    pub fn check_positive(parameter: &'static str, value: f64) -> Result<(), ParamError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(ParamError::new(
                parameter,
                format!("must be finite and > 0, got {value}"),
            ))
        }
    }

    /// Accepts a finite value ≥ 0.
    pub fn check_non_negative(parameter: &'static str, value: f64) -> Result<(), ParamError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(ParamError::new(
                parameter,
                format!("must be finite and >= 0, got {value}"),
            ))
        }
    }
}
