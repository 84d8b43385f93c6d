//! What the sensors' noise does: the torque and tracking-error noise of each joint (a linear
//! plant's one loop, an arm's joints coupled through `M(q0)⁻¹`), and the TD-DOB's noise
//! against its disturbance rejection over first-order Q bandwidths (linear plants).

use std::collections::BTreeMap;

use tddob_analysis::coupled::CoupledLoop;
use tddob_analysis::single::{ClosedLoop, SensorChain, SensorNoise};
use tddob_analysis::{log_grid, LinearPlant, Response};
use tddob_control::{Compensation, JointLaw};
use tddob_model::Inertial;
use tddob_sim::TorqueProfile;

use crate::experiment::Experiment;

use super::model::{closed_loop, delay, integrator, sensor_chain, simulated_inertial};
use super::report::{NoisePrediction, TradeOff};

/// The white noise of joint `i`'s sensors: an encoder quantum Δ counts as noise of variance
/// Δ²/12 beside the position noise.
fn sensor_noise(experiment: &Experiment, i: usize) -> SensorNoise {
    let s = experiment.sensors.joint(i);
    SensorNoise {
        position: (s.position_noise.powi(2) + s.quantum * s.quantum / 12.0).sqrt(),
        velocity: s.velocity_noise,
        acceleration: s.acceleration_noise,
    }
}

/// The noise a joint's sensors cause in the sampled loop `l` of joint `i`.
pub(super) fn noise_of(experiment: &Experiment, l: &ClosedLoop, i: usize) -> NoisePrediction {
    let noise = sensor_noise(experiment, i);
    // Noiseless sensors cause no noise, even in a loop that is unstable (whose response to
    // any noise is unbounded).
    if noise == SensorNoise::default() {
        return NoisePrediction {
            torque_rms: 0.0,
            error_rms: 0.0,
        };
    }
    let (torque_rms, error_rms) = l.noise_rms(&noise);
    NoisePrediction {
        torque_rms,
        error_rms,
    }
}

/// The scene's loop with a first-order low-pass Q of each bandwidth (and Q = 1), for the
/// noise-against-rejection trade-off of the TD-DOB (linear plants).
pub(super) fn trade_off(experiment: &Experiment, plant: &LinearPlant) -> Vec<TradeOff> {
    let law = experiment.controller.joints[0].law;
    let Compensation::Observer { acceleration, .. } = law.compensation else {
        return Vec::new();
    };
    let nyquist = std::f64::consts::PI / experiment.period;
    let mut bandwidths: Vec<Option<f64>> = log_grid(1.0, 0.5 * nyquist, 12)
        .into_iter()
        .map(Some)
        .collect();
    bandwidths.push(None);
    bandwidths
        .into_iter()
        .filter_map(|w| {
            let q_filter = w.map_or(tddob_control::QFilter::Identity, |bandwidth| {
                tddob_control::QFilter::LowPass {
                    order: 1,
                    bandwidth,
                    discretisation: tddob_control::Discretisation::Exact,
                }
            });
            let member = JointLaw {
                compensation: Compensation::Observer {
                    q_filter,
                    acceleration,
                },
                ..law
            };
            let l = closed_loop(experiment, plant, &member, 0)?;
            let noise = noise_of(experiment, &l, 0);
            let disturbance: f64 = experiment
                .disturbances
                .iter()
                .filter_map(|(_, p)| match *p {
                    TorqueProfile::Sine {
                        amplitude,
                        frequency,
                        ..
                    } => Some(
                        (l.response(Response::DisturbanceToError, frequency).norm() * amplitude)
                            .powi(2)
                            / 2.0,
                    ),
                    TorqueProfile::Step { .. } => None,
                })
                .sum();
            Some(TradeOff {
                q_bandwidth: w,
                torque_rms: noise.torque_rms,
                error_rms: noise.error_rms,
                disturbance_to_error_1hz: l.response(Response::DisturbanceToError, 1.0).norm(),
                disturbance_error_rms: disturbance.sqrt(),
                total_error_rms: (noise.error_rms.powi(2) + disturbance).sqrt(),
            })
        })
        .collect()
}

/// Every joint's sensor noise in the arm's coupled sampled loop ([`CoupledLoop`]): each joint's
/// law on its sensors, the joints coupled through the linearised `q̈ = M(q0)⁻¹τ` of the
/// simulated arm (payloads carried at t = 0 included; gravity, Coriolis and the change of M
/// left out: the noise is a motion of micro-radians near the Nyquist rate), so that one
/// joint's noisy torque moves the others, whose encoders and observers then see it. Measured
/// on the Panda (crates/lab/tests/noise.rs) within 2.3 % on all seven joints with 2¹⁸-count
/// encoders and Q at 100 rad/s, within 3.3 % with Q = 1, and one joint's noise on each other
/// joint within 1.5 % (each joint alone on `1/(M(q0)⁻¹)ᵢᵢ`: the simulation up to 16 % above it
/// at 300 rad/s, 5.3× with Q = 1). The quantization is taken as white noise of variance Δ²/12,
/// which holds for a joint crossing many counts per sample; on a joint holding still it does
/// not, and the simulation differs from the prediction there by up to 2× either way. It is the
/// loop at q0: an arm that moves far from it with a mode near the stability edge makes more
/// (the Panda with Q = 1, mode radius 0.984 at q0, every joint sweeping ±0.2 rad: 1.4–12×, and
/// the torque limits reached). Where the coupled loop cannot be built (a law that does not
/// discretise, or more states than [`tddob_analysis::coupled::MAX_STATES`]: a long chain with
/// long delays) each joint is that single-joint loop on `1/(M(q0)⁻¹)ᵢᵢ`, the joints whose law
/// does not discretise left out; a singular `M` gives no prediction.
pub(super) fn arm_noise(experiment: &Experiment) -> BTreeMap<String, NoisePrediction> {
    let Some(arm) = &experiment.nominal.arm else {
        return BTreeMap::new();
    };
    let carried: Vec<(usize, Inertial)> = experiment
        .payloads
        .iter()
        .filter(|p| p.attach <= 0.0 && 0.0 < p.detach)
        .map(|p| (p.link, p.inertial))
        .collect();
    let scale = experiment.plant.mass_scale;
    let mass = arm
        .robot
        .mass_matrix_with(&experiment.initial_position, |l| {
            simulated_inertial(arm, scale, &carried, l)
        });
    let n = experiment.joints.len();
    let laws: Vec<JointLaw> = experiment.controller.joints.iter().map(|j| j.law).collect();
    let chains: Vec<SensorChain> = (0..n).map(|i| sensor_chain(experiment, i)).collect();
    let coupled = CoupledLoop::new(
        &mass,
        &laws,
        experiment.period,
        delay(experiment),
        integrator(experiment),
        &chains,
    );
    if let Ok(l) = coupled {
        let noise: Vec<SensorNoise> = (0..n).map(|i| sensor_noise(experiment, i)).collect();
        return experiment
            .joints
            .iter()
            .zip(l.noise_rms(&noise))
            .map(|(joint, (torque_rms, error_rms))| {
                let p = NoisePrediction {
                    torque_rms,
                    error_rms,
                };
                (joint.clone(), p)
            })
            .collect();
    }
    let Some(inverse) = mass.clone().try_inverse() else {
        return BTreeMap::new();
    };
    let mut out = BTreeMap::new();
    for (i, joint) in experiment.joints.iter().enumerate() {
        let plant = LinearPlant {
            mass: 1.0 / inverse[(i, i)],
            damping: 0.0,
            stiffness: 0.0,
        };
        if let Some(l) = closed_loop(experiment, &plant, &experiment.controller.joints[i].law, i) {
            out.insert(joint.clone(), noise_of(experiment, &l, i));
        }
    }
    out
}
