//! What real joints add to the ideal simulation: white Gaussian noise on each reading and an
//! actuation delay, seeded so that a run is reproducible. The plant reports its true state;
//! [`Sensors::measure`] turns it into the [`Measurement`] a controller sees.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tddob_control::JointSample;
use tddob_sim::JointState;

use super::Measurement;
use crate::scene::SensorSpec;

/// The sensor model of a scene (`[sensors]`, checked by the scene's validation).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sensors {
    /// Standard deviation of the noise on q, rad (m).
    pub position_noise: f64,
    /// On q̇, rad/s (m/s).
    pub velocity_noise: f64,
    /// On q̈, rad/s² (m/s²).
    pub acceleration_noise: f64,
    /// Control samples between a command and its application.
    pub actuation_delay: usize,
    /// Seed of the noise.
    pub seed: u64,
}

/// The sensors' changing part: the noise generator and the torques not yet applied.
#[derive(Clone, Debug)]
pub struct SensorState {
    rng: ChaCha8Rng,
    /// Torques commanded but not yet applied, oldest first.
    queue: VecDeque<Vec<f64>>,
}

fn draw(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma == 0.0 {
        return 0.0;
    }
    match Normal::new(0.0, sigma) {
        Ok(normal) => normal.sample(rng),
        // σ is checked finite and ≥ 0 with the scene; nothing else reaches here.
        Err(_) => f64::NAN,
    }
}

impl Sensors {
    pub fn of(spec: &SensorSpec) -> Self {
        Sensors {
            position_noise: spec.position_noise,
            velocity_noise: spec.velocity_noise,
            acceleration_noise: spec.acceleration_noise,
            actuation_delay: spec.actuation_delay,
            seed: spec.seed,
        }
    }

    /// The state before the first sample of a plant with `joints` joints: no torque in flight.
    pub fn initial_state(&self, joints: usize) -> SensorState {
        SensorState {
            rng: ChaCha8Rng::seed_from_u64(self.seed),
            queue: VecDeque::from(vec![vec![0.0; joints]; self.actuation_delay]),
        }
    }

    /// This sample's readings of the true state `truth`: q, q̇ and q̈ each with its noise,
    /// drawn in that order per joint. The external torque is passed as it is, for the ideal
    /// TD-DOB only (a sensor no real joint has).
    pub fn measure(&self, state: &mut SensorState, truth: &[JointState]) -> Measurement {
        let joints = truth
            .iter()
            .map(|s| JointSample {
                position: s.position + draw(&mut state.rng, self.position_noise),
                velocity: s.velocity + draw(&mut state.rng, self.velocity_noise),
                acceleration: s.acceleration + draw(&mut state.rng, self.acceleration_noise),
                external_torque: s.external_torque,
            })
            .collect();
        Measurement { joints }
    }

    /// The torque the actuators apply now, given what the law `commanded` now: the command of
    /// `actuation_delay` samples ago.
    pub fn actuate(&self, state: &mut SensorState, commanded: &[f64]) -> Vec<f64> {
        state.queue.push_back(commanded.to_vec());
        state.queue.pop_front().unwrap_or_default()
    }
}
