//! What real joints add to the ideal simulation: an encoder's quantization, velocity and
//! acceleration from a sensor or from differentiating the encoder, white Gaussian noise,
//! latency, and an actuation delay; seeded so that a run is reproducible. The plant reports its
//! true state; [`Sensors::measure`] turns it into the [`Measurement`] a controller sees.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tddob_control::{Differentiator, DifferentiatorState, JointSample};
use tddob_sim::JointState;

use super::Measurement;
use crate::error::Error;
use crate::scene::{DerivativeSource, DerivativeSpec, LoadedScene, PerJoint};

/// Latency bound, control samples: the analysis carries four states per sample of latency
/// (at 10, a linear plant's pre-run analysis takes about 1 s).
pub const MAX_MEASUREMENT_DELAY: usize = 10;

/// The sensor model of a scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sensors {
    /// T, s: the sample period of every differentiator.
    pub period: f64,
    /// Encoder quantum per joint, rad (m): 2π/N for N counts per revolution (1/N per metre on
    /// a prismatic joint); 0: q is not quantized.
    pub quantum: Vec<f64>,
    /// Standard deviation of the noise on q, rad (m).
    pub position_noise: f64,
    /// q̇: `None` from a velocity sensor (with `velocity_noise`, rad/s), else the encoder
    /// differentiated.
    pub velocity: Option<Differentiator>,
    pub velocity_noise: f64,
    /// q̈: `None` from an accelerometer (with `acceleration_noise` and `accelerometer_bias`,
    /// rad/s²), else the measured q̇ differentiated.
    pub acceleration: Option<Differentiator>,
    pub acceleration_noise: f64,
    pub accelerometer_bias: f64,
    /// Control samples between a sample and the controller seeing it.
    pub measurement_delay: usize,
    /// Control samples between a command and its application.
    pub actuation_delay: usize,
    /// Seed of the noise.
    pub seed: u64,
}

/// The sensors' changing part: the noise generator, the differentiators, the samples not yet
/// seen and the torques not yet applied.
#[derive(Clone, Debug)]
pub struct SensorState {
    rng: ChaCha8Rng,
    /// Torques commanded but not yet applied, oldest first.
    queue: VecDeque<Vec<f64>>,
    /// Per joint: the velocity differentiator (input: the encoder's q) and the acceleration
    /// one (input: the measured q̇); `None` before the first sample.
    differentiators: Option<Vec<[DifferentiatorState; 2]>>,
    /// Measurements taken but not yet seen, oldest first.
    latency: VecDeque<Measurement>,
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

/// `q` on the encoder's grid `k·Δ` (Δ = 0: unchanged).
pub fn quantize(q: f64, quantum: f64) -> f64 {
    if quantum > 0.0 {
        quantum * (q / quantum).round()
    } else {
        q
    }
}

/// A scene's derivative source as a differentiator (`None`: the named sensor), or an error
/// about `field` for a source that field cannot have.
fn derivative(
    scene: &LoadedScene,
    field: &str,
    spec: DerivativeSpec,
    sensor: DerivativeSource,
) -> Result<Option<Differentiator>, Error> {
    let period = scene.scene.control_period;
    let d = match spec {
        DerivativeSpec::Named(s) if s == sensor => return Ok(None),
        DerivativeSpec::Named(DerivativeSource::Difference) => Differentiator::Difference,
        DerivativeSpec::Named(other) => {
            let name = crate::scene::serde_name(&other);
            return Err(scene.error(field, format!("`{name}` is not a source of {field}")));
        }
        DerivativeSpec::Filtered(f) => Differentiator::Filtered {
            bandwidth: f.bandwidth,
        },
    };
    d.check(period)
        .map_err(|e| scene.error(format!("{field}.{}", e.parameter), e.message))?;
    Ok(Some(d))
}

impl Sensors {
    /// The sensors of a scene for `joints` (`prismatic[i]`: encoder counts are per metre).
    pub fn of(scene: &LoadedScene, joints: &[String], prismatic: &[bool]) -> Result<Self, Error> {
        let spec = &scene.scene.sensors;
        // A table names the joints that have encoders; a joint left out reads its exact q.
        let field = "sensors.encoder_resolution";
        let counts: Vec<Option<(f64, String)>> = match &spec.encoder_resolution {
            None => vec![None; joints.len()],
            Some(PerJoint::All(n)) => joints
                .iter()
                .map(|_| Some((*n, field.to_string())))
                .collect(),
            Some(PerJoint::Each(table)) => {
                for name in table.keys() {
                    scene.known_joint(joints, &format!("{field}.{name}"), name)?;
                }
                joints
                    .iter()
                    .map(|j| table.get(j).map(|n| (*n, format!("{field}.{j}"))))
                    .collect()
            }
        };
        let quantum = counts
            .iter()
            .zip(prismatic)
            .map(|(count, linear)| match count {
                None => Ok(0.0),
                Some((n, _)) if n.is_finite() && *n >= 1.0 => {
                    Ok(if *linear { 1.0 } else { std::f64::consts::TAU } / n)
                }
                Some((n, at)) => Err(scene.error(
                    at.clone(),
                    format!("counts must be finite and >= 1, got {n}"),
                )),
            })
            .collect::<Result<Vec<_>, _>>()?;
        if !spec.accelerometer_bias.is_finite() {
            return Err(scene.error(
                "sensors.accelerometer_bias",
                format!("must be finite, got {}", spec.accelerometer_bias),
            ));
        }
        if spec.measurement_delay > MAX_MEASUREMENT_DELAY {
            return Err(scene.error(
                "sensors.measurement_delay",
                format!(
                    "{} samples is more than the {MAX_MEASUREMENT_DELAY} this tool holds",
                    spec.measurement_delay
                ),
            ));
        }
        Ok(Sensors {
            period: scene.scene.control_period,
            quantum,
            position_noise: spec.position_noise,
            velocity: derivative(
                scene,
                "sensors.velocity",
                spec.velocity,
                DerivativeSource::Measured,
            )?,
            velocity_noise: spec.velocity_noise,
            acceleration: derivative(
                scene,
                "sensors.acceleration",
                spec.acceleration,
                DerivativeSource::Accelerometer,
            )?,
            acceleration_noise: spec.acceleration_noise,
            accelerometer_bias: spec.accelerometer_bias,
            measurement_delay: spec.measurement_delay,
            actuation_delay: spec.actuation_delay,
            seed: spec.seed,
        })
    }

    /// The state before the first sample of a plant with `joints` joints: no torque in flight.
    pub fn initial_state(&self, joints: usize) -> SensorState {
        SensorState {
            rng: ChaCha8Rng::seed_from_u64(self.seed),
            queue: VecDeque::from(vec![vec![0.0; joints]; self.actuation_delay]),
            differentiators: None,
            latency: VecDeque::with_capacity(self.measurement_delay + 1),
        }
    }

    /// This sample's readings of the true state `truth`, as the controller sees them
    /// (`measurement_delay` samples late; before that many samples, the first reading). Per
    /// joint, in this order: q through the encoder plus its noise; q̇ from the velocity sensor
    /// plus its noise, or differentiated; q̈ from the accelerometer plus its noise and bias, or
    /// differentiated. The external torque is passed as it is, for the ideal TD-DOB only (a
    /// sensor no real joint has).
    pub fn measure(&self, state: &mut SensorState, truth: &[JointState]) -> Measurement {
        let mut joints = Vec::with_capacity(truth.len());
        for (i, s) in truth.iter().enumerate() {
            let q = quantize(s.position, self.quantum.get(i).copied().unwrap_or(0.0))
                + draw(&mut state.rng, self.position_noise);
            let velocity = match self.velocity {
                None => s.velocity + draw(&mut state.rng, self.velocity_noise),
                Some(_) => q, // differentiated below, once every joint's q is drawn in order
            };
            let acceleration = match self.acceleration {
                None if self.accelerometer_bias != 0.0 => {
                    s.acceleration
                        + draw(&mut state.rng, self.acceleration_noise)
                        + self.accelerometer_bias
                }
                None => s.acceleration + draw(&mut state.rng, self.acceleration_noise),
                Some(_) => 0.0,
            };
            joints.push(JointSample {
                position: q,
                velocity,
                acceleration,
                external_torque: s.external_torque,
            });
        }
        self.differentiate(state, &mut joints);
        let now = Measurement { joints };
        if state.latency.is_empty() {
            state
                .latency
                .extend(std::iter::repeat_n(now.clone(), self.measurement_delay));
        }
        state.latency.push_back(now);
        state.latency.pop_front().unwrap_or_default()
    }

    /// Replaces the differentiated channels of `joints` (q̇ from q, q̈ from q̇).
    fn differentiate(&self, state: &mut SensorState, joints: &mut [JointSample]) {
        if self.velocity.is_none() && self.acceleration.is_none() {
            return;
        }
        let states = state.differentiators.get_or_insert_with(|| {
            joints
                .iter()
                .map(|s| {
                    // At rest at the first sample: both derivatives start at 0.
                    let v = if self.velocity.is_some() {
                        0.0
                    } else {
                        s.velocity
                    };
                    [
                        DifferentiatorState::at_rest(s.position),
                        DifferentiatorState::at_rest(v),
                    ]
                })
                .collect()
        });
        for (s, [position, velocity]) in joints.iter_mut().zip(states.iter_mut()) {
            if let Some(d) = self.velocity {
                s.velocity = d.step(position, s.position, self.period);
            }
            if let Some(d) = self.acceleration {
                s.acceleration = d.step(velocity, s.velocity, self.period);
            }
        }
    }

    /// The torque the actuators apply now, given what the law `commanded` now: the command of
    /// `actuation_delay` samples ago.
    pub fn actuate(&self, state: &mut SensorState, commanded: &[f64]) -> Vec<f64> {
        state.queue.push_back(commanded.to_vec());
        state.queue.pop_front().unwrap_or_default()
    }
}
