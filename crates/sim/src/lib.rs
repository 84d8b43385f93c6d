//! Plants for disturbance experiments, in joint space: the paper's linear second-order plants,
//! and (module `arm`) URDF arms simulated by Rapier in f64.
//!
//! Every plant is read as [`JointState`]s, its true state (what sensors make of it is the
//! experiment's business), and driven by joint torques held over a control period
//! (zero-order hold). The crate knows nothing of observers or controllers.

pub mod arm;
pub mod linear;
pub mod profile;

pub use arm::{Arm, ArmOptions, Contact, Obstacle, ObstacleShape, ScheduledPayload, WrenchPulse};
pub use linear::{LinearPlantModel, LinearPlantState};
pub use profile::TorqueProfile;

/// `t` moved onto the grid `k·step` when it lies within 1e-6 steps of a grid point, computed as
/// `k as f64 * step` — the same product that gives a plant's clock after `k` steps — so an event
/// set for 2.0 s happens at the sample 2.0 s, not one later because `2000 × 0.001` summed up is
/// 1.99999999999989. Infinite and off-grid times are returned as they are.
pub fn on_grid(t: f64, step: f64) -> f64 {
    let k = (t / step).round();
    if t.is_finite() && (t / step - k).abs() < 1e-6 {
        k * step
    } else {
        t
    }
}

/// The true state of one joint at a sample. SI units: rad or m, N·m or N.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    /// q.
    pub position: f64,
    /// q̇.
    pub velocity: f64,
    /// q̈ at the sample: the mean over the last physics step (what an ideal accelerometer reads).
    pub acceleration: f64,
    /// The true external disturbance torque τ_ext acting on the joint.
    pub external_torque: f64,
}

/// Errors from building or stepping a plant.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{field}: {message}")]
    Parameter { field: String, message: String },
    #[error(transparent)]
    Robot(#[from] tddob_model::RobotError),
}

/// A joint-space plant: read the sensors, hold torques over a step. Implemented by the linear
/// plant and by Rapier arms, so one experiment loop drives both.
pub trait Plant: Send {
    /// Joint names in joint order.
    fn joint_names(&self) -> Vec<String>;
    /// Writes every joint's true state into `out` (one per joint).
    fn read(&self, out: &mut [JointState]);
    /// Holds `torques` (N·m or N, one per joint) for `duration` s.
    fn step(&mut self, torques: &[f64], duration: f64) -> Result<(), SimError>;
    /// The Rapier arm behind this plant, for model terms, link poses and contacts.
    fn arm(&self) -> Option<&Arm> {
        None
    }
    /// The same, mutable: for harnesses that drive Rapier directly.
    fn arm_mut(&mut self) -> Option<&mut Arm> {
        None
    }
}

/// The linear plant with its state: a [`Plant`] of one joint.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPlant {
    pub model: LinearPlantModel,
    pub state: LinearPlantState,
}

impl Plant for LinearPlant {
    fn joint_names(&self) -> Vec<String> {
        vec![self.model.joint.clone()]
    }

    fn read(&self, out: &mut [JointState]) {
        out[0] = self.model.read(&self.state);
    }

    fn step(&mut self, torques: &[f64], duration: f64) -> Result<(), SimError> {
        self.model.step(&mut self.state, torques[0], duration);
        Ok(())
    }
}

impl<P: Plant + ?Sized> Plant for Box<P> {
    fn joint_names(&self) -> Vec<String> {
        (**self).joint_names()
    }

    fn read(&self, out: &mut [JointState]) {
        (**self).read(out)
    }

    fn step(&mut self, torques: &[f64], duration: f64) -> Result<(), SimError> {
        (**self).step(torques, duration)
    }

    fn arm(&self) -> Option<&Arm> {
        (**self).arm()
    }

    fn arm_mut(&mut self) -> Option<&mut Arm> {
        (**self).arm_mut()
    }
}

#[cfg(test)]
mod tests {
    use super::on_grid;

    #[test]
    fn an_event_on_the_grid_is_the_clock_after_that_many_steps() {
        for step in [1e-3, 1e-4, 0.01, 0.003, 0.1] {
            let mut summed = 0.0;
            for k in 1..=20_000u32 {
                summed += step;
                let clock = on_grid(summed, step);
                assert_eq!(clock, f64::from(k) * step, "step {step}, k {k}");
                // An event set at k·step, as a person writes it, falls on that same sample.
                let written: f64 = format!("{:.6}", f64::from(k) * step).parse().unwrap();
                assert_eq!(on_grid(written, step), clock, "step {step}, k {k}");
            }
        }
        assert_eq!(on_grid(f64::INFINITY, 1e-3), f64::INFINITY);
        assert_eq!(on_grid(0.0005, 1e-3), 0.0005);
    }
}
