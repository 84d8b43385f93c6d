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
use crate::error::{Error, Kind};
use crate::scene::{DerivativeSource, DerivativeSpec, LoadedScene, PerJoint, PerJointDerivative};

/// Latency bound, control samples: the analysis carries four states per sample of latency
/// (at 10, a linear plant's pre-run analysis takes about 1 s).
pub const MAX_MEASUREMENT_DELAY: usize = 10;

/// Most encoder counts per revolution (per metre): a quantum of 6e-15 rad, far finer than any
/// encoder, and q/Δ stays far from overflow.
pub const MAX_ENCODER_COUNTS: f64 = 1e15;

/// The sensor model of a scene: per joint (index i of each list; a joint past the end of a
/// list has the default: no quantization, no noise, no bias, a velocity sensor and an
/// accelerometer), and one bus and one noise generator for every joint.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sensors {
    /// T, s: the sample period of every differentiator.
    pub period: f64,
    /// Encoder quantum per joint, rad (m): 2π/N for N counts per revolution (1/N per metre on
    /// a prismatic joint); 0: q is not quantized.
    pub quantum: Vec<f64>,
    /// Standard deviation of the noise on q per joint, rad (m).
    pub position_noise: Vec<f64>,
    /// q̇ per joint: `None` from a velocity sensor (with `velocity_noise`, rad/s), else the
    /// encoder differentiated.
    pub velocity: Vec<Option<Differentiator>>,
    pub velocity_noise: Vec<f64>,
    /// q̈ per joint: `None` from an accelerometer (with `acceleration_noise` and
    /// `accelerometer_bias`, rad/s²), else the measured q̇ differentiated.
    pub acceleration: Vec<Option<Differentiator>>,
    pub acceleration_noise: Vec<f64>,
    pub accelerometer_bias: Vec<f64>,
    /// Control samples between a sample and the controller seeing it (every joint).
    pub measurement_delay: usize,
    /// Control samples between a command and its application (every joint).
    pub actuation_delay: usize,
    /// Seed of the noise (one generator, drawn joint by joint).
    pub seed: u64,
}

/// One joint's sensors, as [`Sensors::joint`] reads them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointSensors {
    /// Encoder quantum, rad (m); 0: not quantized.
    pub quantum: f64,
    /// σ of the noise on q, rad (m).
    pub position_noise: f64,
    /// `None`: a velocity sensor with noise σ `velocity_noise`, rad/s (m/s).
    pub velocity: Option<Differentiator>,
    pub velocity_noise: f64,
    /// `None`: an accelerometer with noise σ `acceleration_noise` and a constant
    /// `accelerometer_bias`, rad/s² (m/s²).
    pub acceleration: Option<Differentiator>,
    pub acceleration_noise: f64,
    pub accelerometer_bias: f64,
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
    /// The buffer the next reading is taken into.
    reading: Measurement,
}

impl JointSensors {
    /// This joint's sample of its true state `s`, drawing from `rng` in this order: the noise
    /// on q, then on q̇ from a velocity sensor, then on q̈ from an accelerometer (a σ of 0
    /// draws nothing). q̇ and q̈ from differentiators are left for [`Sensors::measure`] (q̇
    /// holds q meanwhile, q̈ 0).
    fn read(&self, rng: &mut ChaCha8Rng, s: &JointState) -> JointSample {
        let q = quantize(s.position, self.quantum) + draw(rng, self.position_noise);
        let velocity = match self.velocity {
            None => s.velocity + draw(rng, self.velocity_noise),
            Some(_) => q,
        };
        let acceleration = match self.acceleration {
            // Without a bias nothing is added: x + 0.0 would turn −0.0 into +0.0.
            None if self.accelerometer_bias != 0.0 => {
                s.acceleration + draw(rng, self.acceleration_noise) + self.accelerometer_bias
            }
            None => s.acceleration + draw(rng, self.acceleration_noise),
            Some(_) => 0.0,
        };
        JointSample {
            position: q,
            velocity,
            acceleration,
            external_torque: s.external_torque,
        }
    }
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
/// about `field` (`base` or an entry of its table) for a source `base` cannot have.
fn derivative(
    scene: &LoadedScene,
    (base, field): (&str, &str),
    spec: DerivativeSpec,
    sensor: DerivativeSource,
) -> Result<Option<Differentiator>, Error> {
    let period = scene.scene.control_period;
    let d = match spec {
        DerivativeSpec::Named(s) if s == sensor => return Ok(None),
        DerivativeSpec::Named(DerivativeSource::Difference) => Differentiator::Difference,
        DerivativeSpec::Named(other) => {
            let name = crate::scene::serde_name(&other);
            let sensor = crate::scene::serde_name(&sensor);
            return Err(scene.error(
                field, Kind::UnknownName,
                format!(
                    "`{name}` is not a source of {base}: must be \"{sensor}\", \"difference\", or {{ type = \"filtered\", bandwidth = ω }}"
                ),
            ));
        }
        DerivativeSpec::Filtered(f) => Differentiator::Filtered {
            bandwidth: f.bandwidth,
        },
    };
    d.check(period).map_err(|e| {
        scene.error(
            format!("{field}.{}", e.parameter),
            Kind::OutOfRange,
            e.message,
        )
    })?;
    Ok(Some(d))
}

/// Per joint, a derivative field's differentiator (`None`: the sensor, also for a joint its
/// table leaves out).
fn derivatives(
    scene: &LoadedScene,
    joints: &[String],
    base: &str,
    spec: &PerJointDerivative,
    sensor: DerivativeSource,
) -> Result<Vec<Option<Differentiator>>, Error> {
    scene
        .joint_values(joints, base, spec.values())?
        .into_iter()
        .map(|value| match value {
            None => Ok(None),
            Some((spec, field)) => derivative(scene, (base, &field), spec, sensor),
        })
        .collect()
}

/// Per joint, a numeric field's value (`default` for a joint its table leaves out); the
/// values themselves are checked with the scene.
fn numbers(
    scene: &LoadedScene,
    joints: &[String],
    field: &str,
    value: &PerJoint,
    default: f64,
) -> Result<Vec<f64>, Error> {
    Ok(scene
        .joint_values(joints, field, value.values())?
        .into_iter()
        .map(|v| v.map_or(default, |(v, _)| v))
        .collect())
}

/// Per joint, the encoder quantum, rad (m) (`prismatic[i]`: counts per metre); 0 without an
/// encoder. A table names the joints that have encoders; a joint left out reads its exact q.
fn quanta(scene: &LoadedScene, joints: &[String], prismatic: &[bool]) -> Result<Vec<f64>, Error> {
    let field = "sensors.encoder_resolution";
    let counts = match &scene.scene.sensors.encoder_resolution {
        None => vec![None; joints.len()],
        Some(resolution) => scene.joint_values(joints, field, resolution.values())?,
    };
    counts
        .iter()
        .zip(prismatic)
        .map(|(count, linear)| match count {
            None => Ok(0.0),
            Some((n, _)) if n.is_finite() && (1.0..=MAX_ENCODER_COUNTS).contains(n) => {
                Ok(if *linear { 1.0 } else { std::f64::consts::TAU } / n)
            }
            Some((n, at)) => Err(scene.error(
                at.clone(),
                Kind::OutOfRange,
                format!("counts must be from 1 to {MAX_ENCODER_COUNTS:e}, got {n}"),
            )),
        })
        .collect()
}

impl Sensors {
    /// The sensors of a scene for `joints` (`prismatic[i]`: encoder counts are per metre).
    pub fn of(scene: &LoadedScene, joints: &[String], prismatic: &[bool]) -> Result<Self, Error> {
        let spec = &scene.scene.sensors;
        if spec.measurement_delay > MAX_MEASUREMENT_DELAY {
            return Err(scene.error(
                "sensors.measurement_delay",
                Kind::TooLarge,
                format!(
                    "{} samples is more than the {MAX_MEASUREMENT_DELAY} this tool holds",
                    spec.measurement_delay
                ),
            ));
        }
        let number = |field: &str, value: &PerJoint| numbers(scene, joints, field, value, 0.0);
        Ok(Sensors {
            period: scene.scene.control_period,
            quantum: quanta(scene, joints, prismatic)?,
            position_noise: number("sensors.position_noise", &spec.position_noise)?,
            velocity: derivatives(
                scene,
                joints,
                "sensors.velocity",
                &spec.velocity,
                DerivativeSource::Measured,
            )?,
            velocity_noise: number("sensors.velocity_noise", &spec.velocity_noise)?,
            acceleration: derivatives(
                scene,
                joints,
                "sensors.acceleration",
                &spec.acceleration,
                DerivativeSource::Accelerometer,
            )?,
            acceleration_noise: number("sensors.acceleration_noise", &spec.acceleration_noise)?,
            accelerometer_bias: number("sensors.accelerometer_bias", &spec.accelerometer_bias)?,
            measurement_delay: spec.measurement_delay,
            actuation_delay: spec.actuation_delay,
            seed: spec.seed,
        })
    }

    /// Joint `i`'s sensors (the defaults past the end of a list).
    pub fn joint(&self, i: usize) -> JointSensors {
        let number = |list: &[f64]| list.get(i).copied().unwrap_or(0.0);
        JointSensors {
            quantum: number(&self.quantum),
            position_noise: number(&self.position_noise),
            velocity: self.velocity.get(i).copied().flatten(),
            velocity_noise: number(&self.velocity_noise),
            acceleration: self.acceleration.get(i).copied().flatten(),
            acceleration_noise: number(&self.acceleration_noise),
            accelerometer_bias: number(&self.accelerometer_bias),
        }
    }

    /// True when some joint differentiates q or q̇.
    fn differentiates(&self) -> bool {
        self.velocity
            .iter()
            .chain(&self.acceleration)
            .any(Option::is_some)
    }

    /// These sensors without their white noise and quantization (differentiators, bias,
    /// latency and actuation delay kept).
    pub fn noise_free(&self) -> Sensors {
        let zeros = |list: &[f64]| vec![0.0; list.len()];
        Sensors {
            quantum: zeros(&self.quantum),
            position_noise: zeros(&self.position_noise),
            velocity_noise: zeros(&self.velocity_noise),
            acceleration_noise: zeros(&self.acceleration_noise),
            ..self.clone()
        }
    }

    /// The state before the first sample of a plant with `joints` joints: no torque in flight.
    pub fn initial_state(&self, joints: usize) -> SensorState {
        SensorState {
            rng: ChaCha8Rng::seed_from_u64(self.seed),
            queue: VecDeque::from(vec![vec![0.0; joints]; self.actuation_delay]),
            differentiators: None,
            latency: VecDeque::with_capacity(self.measurement_delay + 1),
            reading: Measurement {
                joints: Vec::with_capacity(joints),
            },
        }
    }

    /// This sample's readings of the true state `truth`, as the controller sees them
    /// (`measurement_delay` samples late; before that many samples, the first reading), into
    /// `out`. Joint by joint, each with its own settings, in this order: q through the encoder
    /// plus its noise; q̇ from the velocity sensor plus its noise, or differentiated; q̈ from
    /// the accelerometer plus its noise and bias, or differentiated. The external torque is
    /// passed as it is, for the ideal TD-DOB only (a sensor no real joint has). Buffers are
    /// reused: after the first sample nothing is allocated.
    pub fn measure(&self, state: &mut SensorState, truth: &[JointState], out: &mut Measurement) {
        let mut now = std::mem::take(&mut state.reading);
        now.joints.clear();
        for (i, s) in truth.iter().enumerate() {
            now.joints.push(self.joint(i).read(&mut state.rng, s));
        }
        self.differentiate(state, &mut now.joints);
        if self.measurement_delay == 0 {
            std::mem::swap(out, &mut now);
        } else {
            if state.latency.is_empty() {
                state
                    .latency
                    .extend(std::iter::repeat_n(now.clone(), self.measurement_delay));
            }
            // The oldest reading goes out; the new one takes its place in the queue.
            let oldest = state.latency.pop_front().unwrap_or_default();
            state.latency.push_back(now);
            now = std::mem::replace(out, oldest);
        }
        state.reading = now;
    }

    /// Replaces the differentiated channels of `joints` (q̇ from q, q̈ from q̇).
    fn differentiate(&self, state: &mut SensorState, joints: &mut [JointSample]) {
        if !self.differentiates() {
            return;
        }
        let states = state.differentiators.get_or_insert_with(|| {
            joints
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    // At rest at the first sample: both derivatives start at 0.
                    let v = if self.joint(i).velocity.is_some() {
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
        for (i, (s, [position, velocity])) in joints.iter_mut().zip(states.iter_mut()).enumerate() {
            let sensors = self.joint(i);
            if let Some(d) = sensors.velocity {
                s.velocity = d.step(position, s.position, self.period);
            }
            if let Some(d) = sensors.acceleration {
                s.acceleration = d.step(velocity, s.velocity, self.period);
            }
        }
    }

    /// The torque the actuators apply now, given what the law `commanded` now, into `applied`:
    /// the command of `actuation_delay` samples ago.
    pub fn actuate(&self, state: &mut SensorState, commanded: &[f64], applied: &mut [f64]) {
        match state.queue.pop_front() {
            None => applied.copy_from_slice(commanded),
            Some(mut oldest) => {
                applied.copy_from_slice(&oldest);
                oldest.copy_from_slice(commanded);
                state.queue.push_back(oldest);
            }
        }
    }
}
