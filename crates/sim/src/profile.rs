//! Time profiles of injected joint disturbance torques (the paper's disturbances).

/// One term of an external joint torque τ_ext(t), N·m (N for a prismatic joint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TorqueProfile {
    /// `value` from `start` (s) on, until `end` (s; infinite for none).
    Step { start: f64, end: f64, value: f64 },
    /// `amplitude · sin(2π·frequency·(t − start) + phase)` from `start` (s) on, frequency in Hz,
    /// phase in rad.
    Sine {
        start: f64,
        amplitude: f64,
        frequency: f64,
        phase: f64,
    },
}

impl TorqueProfile {
    /// The profile with its start and end on the grid of `step` (see [`crate::on_grid`]).
    pub fn on_grid(self, step: f64) -> Self {
        let snap = |t| crate::on_grid(t, step);
        match self {
            TorqueProfile::Step { start, end, value } => TorqueProfile::Step {
                start: snap(start),
                end: snap(end),
                value,
            },
            TorqueProfile::Sine {
                start,
                amplitude,
                frequency,
                phase,
            } => TorqueProfile::Sine {
                start: snap(start),
                amplitude,
                frequency,
                phase,
            },
        }
    }

    /// The limit of this term from the left at `t` (s): as [`TorqueProfile::at`], with every
    /// switch at t not yet made.
    pub fn before(&self, t: f64) -> f64 {
        match *self {
            TorqueProfile::Step { start, end, value } => {
                if t > start && t <= end {
                    value
                } else {
                    0.0
                }
            }
            TorqueProfile::Sine { start, .. } => {
                if t > start {
                    self.at(t)
                } else {
                    0.0
                }
            }
        }
    }

    /// τ_ext of this term at time `t` (s).
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            TorqueProfile::Step { start, end, value } => {
                if t >= start && t < end {
                    value
                } else {
                    0.0
                }
            }
            TorqueProfile::Sine {
                start,
                amplitude,
                frequency,
                phase,
            } => {
                if t >= start {
                    amplitude * (std::f64::consts::TAU * frequency * (t - start) + phase).sin()
                } else {
                    0.0
                }
            }
        }
    }
}

/// τ_ext(t) as the sum of all terms.
pub fn total_torque(profile: &[TorqueProfile], t: f64) -> f64 {
    profile.iter().map(|p| p.at(t)).sum()
}

/// The limit of τ_ext from the left at `t` (s): what acts just before t, where [`total_torque`]
/// is what acts from t on. They differ only where a term switches at t; an integration step
/// ending at t reads this one, so a step starting at t does not act in the period before it.
pub fn total_torque_before(profile: &[TorqueProfile], t: f64) -> f64 {
    profile.iter().map(|p| p.before(t)).sum()
}
