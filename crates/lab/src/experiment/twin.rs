//! The noise-free twin of an experiment (`metrics.sensor_noise`): the same scene built a second
//! time, whose sensors keep their differentiators, latency and bias but lose their noise and
//! quantization, stepped in lockstep with the run by the driver ([`super::run`]). What the two runs' torques and errors differ
//! by is what the sensor noise causes: the measured counterpart of the analysis's `noise`.

use tddob_sim::Plant;

use super::{build, step, Experiment, Row, RunState};
use crate::error::Error;
use crate::scene::LoadedScene;

/// A twin experiment, its state and its own plant.
pub struct NoiseTwin {
    experiment: Experiment,
    state: RunState,
    plant: Box<dyn Plant>,
}

impl NoiseTwin {
    /// The twin of `scene`'s experiment, when its `metrics.sensor_noise` asks for one.
    pub fn of(scene: &LoadedScene) -> Result<Option<NoiseTwin>, Error> {
        if !scene.scene.metrics.sensor_noise {
            return Ok(None);
        }
        let (mut experiment, plant) = build(scene)?;
        experiment.sensors = experiment.sensors.noise_free();
        let state = RunState::new(&experiment, plant.as_ref());
        Ok(Some(NoiseTwin {
            experiment,
            state,
            plant,
        }))
    }

    /// The twin's next row (the last is the one it diverged in, if it does), `None` once it
    /// has finished or diverged.
    pub fn step(&mut self) -> Option<&Row> {
        if self.state.finished(&self.experiment) {
            return None;
        }
        Some(step(&self.experiment, &mut self.state, self.plant.as_mut()))
    }
}
