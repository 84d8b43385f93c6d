//! Sensor noise and actuation delay around any [`Plant`]: what real joints add to the ideal
//! simulation, seeded so that a run is reproducible.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::{JointState, Plant, SimError};

/// Standard deviations of white Gaussian noise added to each reading (0 for none).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorNoise {
    /// On q, rad (m).
    pub position: f64,
    /// On q̇, rad/s (m/s).
    pub velocity: f64,
    /// On q̈, rad/s² (m/s²).
    pub acceleration: f64,
}

/// A plant seen through noisy sensors, driven through an actuator `delay` control samples late.
pub struct Instrumented<P> {
    pub plant: P,
    noise: SensorNoise,
    rng: ChaCha8Rng,
    /// Torques commanded but not yet applied, oldest first.
    queue: VecDeque<Vec<f64>>,
    delay: usize,
    /// Noisy readings of the current sample (drawn once per sample so reads agree).
    readings: Vec<JointState>,
}

impl<P: Plant> Instrumented<P> {
    /// Wraps `plant`; `seed` fixes the noise sequence.
    pub fn new(plant: P, noise: SensorNoise, delay: usize, seed: u64) -> Result<Self, SimError> {
        for (field, v) in [
            ("noise.position", noise.position),
            ("noise.velocity", noise.velocity),
            ("noise.acceleration", noise.acceleration),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::Parameter {
                    field: field.into(),
                    message: format!("must be finite and >= 0, got {v}"),
                });
            }
        }
        let n = plant.joint_names().len();
        let mut instrumented = Instrumented {
            plant,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::from(vec![vec![0.0; n]; delay]),
            delay,
            readings: vec![JointState::default(); n],
        };
        instrumented.sample();
        Ok(instrumented)
    }

    fn draw(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
        if sigma == 0.0 {
            return 0.0;
        }
        Normal::new(0.0, sigma)
            .expect("sigma checked finite and >= 0")
            .sample(rng)
    }

    /// Reads the plant and adds this sample's noise.
    fn sample(&mut self) {
        self.plant.read(&mut self.readings);
        for r in &mut self.readings {
            r.position += Self::draw(&mut self.rng, self.noise.position);
            r.velocity += Self::draw(&mut self.rng, self.noise.velocity);
            r.acceleration += Self::draw(&mut self.rng, self.noise.acceleration);
        }
    }
}

impl<P: Plant> Plant for Instrumented<P> {
    fn joint_names(&self) -> Vec<String> {
        self.plant.joint_names()
    }

    fn time(&self) -> f64 {
        self.plant.time()
    }

    fn read(&self, out: &mut [JointState]) {
        out.copy_from_slice(&self.readings);
    }

    fn step(&mut self, torques: &[f64], duration: f64) -> Result<(), SimError> {
        self.queue.push_back(torques.to_vec());
        let applied = if self.delay == 0 {
            self.queue.pop_back()
        } else {
            self.queue.pop_front()
        }
        .expect("queue holds delay + 1 commands");
        self.plant.step(&applied, duration)?;
        self.sample();
        Ok(())
    }

    fn arm(&self) -> Option<&crate::Arm> {
        self.plant.arm()
    }

    fn arm_mut(&mut self) -> Option<&mut crate::Arm> {
        self.plant.arm_mut()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LinearPlant, LinearPlantModel, LinearPlantState};

    fn mass() -> LinearPlant {
        LinearPlant {
            model: LinearPlantModel {
                joint: "x".into(),
                mass: 1.0,
                damping: 0.0,
                stiffness: 0.0,
                disturbance: vec![],
            },
            state: LinearPlantState::default(),
        }
    }

    #[test]
    fn delayed_torque_arrives_the_given_number_of_samples_late() {
        let mut p = Instrumented::new(mass(), SensorNoise::default(), 2, 0).unwrap();
        let mut s = [JointState::default()];
        for k in 0..3 {
            p.step(&[1.0], 0.1).unwrap();
            p.read(&mut s);
            let expected = if k < 2 { 0.0 } else { 0.1 };
            assert!(
                (s[0].velocity - expected).abs() < 1e-12,
                "sample {k}: {}",
                s[0].velocity
            );
        }
    }

    #[test]
    fn noise_has_the_given_spread_and_repeats_with_the_seed() {
        let noise = SensorNoise {
            position: 0.01,
            velocity: 0.0,
            acceleration: 0.0,
        };
        let run = |seed| {
            let mut p = Instrumented::new(mass(), noise, 0, seed).unwrap();
            let mut s = [JointState::default()];
            (0..4000)
                .map(|_| {
                    p.step(&[0.0], 0.001).unwrap();
                    p.read(&mut s);
                    (s[0].position, s[0].velocity)
                })
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let sd = (a.iter().map(|(q, _)| q * q).sum::<f64>() / a.len() as f64).sqrt();
        // 4000 samples: the estimate of σ is within ±5 % with >99.9 % probability.
        assert!((sd - 0.01).abs() < 0.0005, "σ = {sd}");
        assert!(a.iter().all(|(_, v)| *v == 0.0));
    }
}
