//! The paper's analysis of a built [`Experiment`], predicted before it is simulated, from the
//! experiment alone (its laws, its nominal model and what it knows of how the plant is
//! simulated): nothing here touches a plant.
//!
//! Linear plants (and the paper plant on the Rapier arm): the exact sampled closed loop of the
//! law that runs (`tddob-analysis`), its poles and spectral radius, the stable interval of
//! `controller.nominal_scale` for the scene's period and as T → 0 (the paper's formulas), and
//! the frequency responses of every member of the unified structure with the same gains.
//! Arms: `M(q)` at q0, at each payload attach and along the reference; the modes of `M⁻¹M̂`,
//! each a single-joint loop with `m̂/m = λᵢ`, their closed-loop radius, and the interval of
//! `nominal_scale` that keeps every mode stable.

use std::collections::BTreeMap;

use serde::Serialize;
use tddob_analysis::single::{
    interval_of, stable_interval, stable_intervals, ClosedLoop, Integrator, SensorChain,
    SensorNoise,
};
use tddob_analysis::{continuous, log_grid, modes, LinearPlant, Response};
use tddob_control::{Compensation, JointLaw};
use tddob_sim::robot::Inertial;
use tddob_sim::TorqueProfile;

use crate::experiment::{controller::compensation, reference_at, ArmModel, Experiment};
use crate::scene::Variant;

pub mod contraction;

use contraction::Contraction;

/// One curve of a frequency response.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    pub frequency_hz: Vec<f64>,
    /// |H| of the sampled loop.
    pub magnitude: Vec<f64>,
    pub phase_deg: Vec<f64>,
    /// The paper's continuous formula with the delay e^{−sT}.
    pub continuous_magnitude: Vec<f64>,
    pub continuous_phase_deg: Vec<f64>,
}

/// One mode of `M⁻¹M̂` at one configuration.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ModeReport {
    /// Effective m̂/m of the mode.
    pub lambda: f64,
    /// The joint that moves most in it.
    pub dominant_joint: String,
    pub shape: Vec<f64>,
    /// Spectral radius of the mode's sampled loop (PD, Q filter, T of the scene).
    pub closed_loop_radius: f64,
    /// The frequency of that loop's dominant pole, `|arg z|/(2πT)`, Hz: what a lightly damped
    /// mode rings at.
    pub oscillation_hz: f64,
}

/// An arm configuration the analysis linearises at.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Configuration {
    /// `initial`, `payload<i> attached` or `reference`.
    pub at: String,
    /// s.
    pub time: f64,
    /// DOF order, rad (m).
    pub q: Vec<f64>,
    /// Payload links carried there.
    pub payload: Vec<String>,
    /// Spectral radius of `I − M⁻¹M̂`.
    pub contraction_radius: f64,
    pub modes: Vec<ModeReport>,
    /// λ_min/T, rad/s: how fast the slowest mode's estimate converges.
    pub observer_bandwidth: f64,
    /// √K_p of the fastest joint, rad/s.
    pub outer_loop_bandwidth: f64,
    /// The interval of `controller.nominal_scale` that keeps every mode here stable.
    pub nominal_scale_range: Option<[f64; 2]>,
    /// `g(q)` of the simulated arm here (mass scale and payloads), DOF order, N·m (N).
    pub holding_torque: Vec<f64>,
}

/// What `tddob analyze` reports (`--json` prints it).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    pub scene: String,
    pub variant: String,
    /// Every predicted loop (every mode at every configuration for an arm) is stable.
    pub stable: bool,
    /// The largest pole modulus over the predicted loops.
    pub spectral_radius: f64,
    /// The interval of `controller.nominal_scale` (m̂/m for a linear plant with m̂ = m)
    /// over which the prediction stays stable, at the scene's period.
    pub nominal_scale_range: Option<[f64; 2]>,
    /// Every interval of `controller.nominal_scale` over which the prediction is stable, at the
    /// scene's period (linear plants; the stable set may have several: a delay adds some).
    pub nominal_scale_ranges: Vec<[f64; 2]>,
    /// The same from the paper's continuous formulas as T → 0 (linear plants).
    pub nominal_scale_range_continuous: Option<[f64; 2]>,
    /// Joints that cannot hold an analysed configuration within their torque limit (arms).
    pub saturates: Vec<Saturation>,
    /// Poles of the linear loop, `[re, im]`.
    pub eigenvalues: Vec<[f64; 2]>,
    /// Per response, per variant of the unified structure (linear plants).
    pub frequency_response: BTreeMap<String, BTreeMap<String, Curve>>,
    /// Per joint, the torque and tracking-error noise the sensors cause (an arm's joints each
    /// as a single-joint loop with the inertia it feels with the other joints free,
    /// `1/(M(q0)⁻¹)ᵢᵢ`; the rest of the coupling left out).
    pub noise: BTreeMap<String, NoisePrediction>,
    /// The TD-DOB's noise against its disturbance rejection over first-order Q bandwidths
    /// (linear plants).
    pub noise_trade_off: Vec<TradeOff>,
    /// The Q bandwidth of the trade-off with the least total error under the scene's sine
    /// disturbances and sensor noise, rad/s (`null` in the list's last entry: Q = 1).
    pub recommended_q_bandwidth: Option<Option<f64>>,
    /// Arms only.
    pub configurations: Vec<Configuration>,
}

/// The linear plant of a scene, if it has one.
pub fn linear_plant(experiment: &Experiment) -> Option<LinearPlant> {
    experiment.nominal.linear
}

fn delay(experiment: &Experiment) -> usize {
    experiment.sensors.actuation_delay
}

/// How the scene's plant is integrated: exactly (the linear plants' RK4), or by Rapier's
/// semi-implicit Euler at `physics_dt`.
fn integrator(experiment: &Experiment) -> Integrator {
    match experiment.plant.substeps {
        None => Integrator::Exact,
        Some(substeps) => Integrator::SemiImplicitEuler { substeps },
    }
}

/// The sampled loop of `plant` under `law` as the scene simulates it.
fn closed_loop(experiment: &Experiment, plant: &LinearPlant, law: &JointLaw) -> Option<ClosedLoop> {
    ClosedLoop::with_sensors(
        plant,
        law,
        experiment.period,
        delay(experiment),
        integrator(experiment),
        &sensor_chain(experiment),
    )
    .ok()
}

/// The scene's sensors as the analysis models them.
fn sensor_chain(experiment: &Experiment) -> SensorChain {
    let s = &experiment.sensors;
    SensorChain {
        velocity: s.velocity,
        acceleration: s.acceleration,
        measurement_delay: s.measurement_delay,
    }
}

/// The white noise of joint `i`'s sensors: an encoder quantum Δ counts as noise of variance
/// Δ²/12 beside the position noise.
fn sensor_noise(experiment: &Experiment, i: usize) -> SensorNoise {
    let s = &experiment.sensors;
    let quantum = s.quantum.get(i).copied().unwrap_or(0.0);
    SensorNoise {
        position: (s.position_noise.powi(2) + quantum * quantum / 12.0).sqrt(),
        velocity: s.velocity_noise,
        acceleration: s.acceleration_noise,
    }
}

/// What sensor noise does to one joint.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct NoisePrediction {
    /// RMS of the torque noise, N·m (N).
    pub torque_rms: f64,
    /// RMS of the tracking error it causes, rad (m).
    pub error_rms: f64,
}

/// One point of the Q-bandwidth trade-off: noise against disturbance rejection.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TradeOff {
    /// ω of a first-order low-pass Q, rad/s (`null`: Q = 1).
    pub q_bandwidth: Option<f64>,
    pub torque_rms: f64,
    pub error_rms: f64,
    /// |e/τ_ext| at 1 Hz, rad/(N·m) (m/N): the disturbance rejection.
    pub disturbance_to_error_1hz: f64,
    /// RMS of the error the scene's sine disturbances leave (`|e/τ_ext|(f)·A/√2` each, in
    /// quadrature), rad (m).
    pub disturbance_error_rms: f64,
    /// `√(error_rms² + disturbance_error_rms²)`: what the TD-DOB trades.
    pub total_error_rms: f64,
}

/// The noise a joint's sensors cause in the sampled loop `l` of joint `i`.
fn noise_of(experiment: &Experiment, l: &ClosedLoop, i: usize) -> NoisePrediction {
    let (torque_rms, error_rms) = l.noise_rms(&sensor_noise(experiment, i));
    NoisePrediction {
        torque_rms,
        error_rms,
    }
}

/// The scene's loop with a first-order low-pass Q of each bandwidth (and Q = 1), for the
/// noise-against-rejection trade-off of the TD-DOB (linear plants).
fn trade_off(experiment: &Experiment, plant: &LinearPlant) -> Vec<TradeOff> {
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
            let l = closed_loop(experiment, plant, &member)?;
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

/// The law of joint `i` with its m̂ replaced.
fn with_inertia(law: &JointLaw, nominal_inertia: f64) -> JointLaw {
    JointLaw {
        nominal_inertia,
        ..*law
    }
}

fn degrees(z: tddob_analysis::Complex<f64>) -> f64 {
    z.arg().to_degrees()
}

/// An interval found on the searched grid, its ends at the grid's edges read as unbounded:
/// 0 below, infinity (`null` in JSON) above.
fn open_ends(interval: Option<[f64; 2]>) -> Option<[f64; 2]> {
    interval.map(|[a, b]| {
        [
            if a <= 1.0001e-3 { 0.0 } else { a },
            if b >= 0.9999e2 { f64::INFINITY } else { b },
        ]
    })
}

/// The linear loop's prediction.
struct LinearPrediction {
    closed_loop: Option<ClosedLoop>,
    /// The stable interval of the scale that holds the scene's, and every stable interval.
    interval: Option<[f64; 2]>,
    intervals: Vec<[f64; 2]>,
    /// As T → 0, from the paper's formulas.
    continuous: Option<[f64; 2]>,
}

/// The linear loop's prediction: poles, radius, and the stable scale intervals.
fn linear(experiment: &Experiment, plant: &LinearPlant) -> LinearPrediction {
    let law = experiment.controller.joints[0].law;
    let scale = experiment.nominal_scale;
    let base = law.nominal_inertia / scale;
    let build = |s: f64| closed_loop(experiment, plant, &with_inertia(&law, base * s));
    let continuous = open_ends(interval_of(
        |s| continuous::stable_as_period_vanishes(plant, &law, base * s),
        scale,
    ));
    LinearPrediction {
        closed_loop: build(scale),
        interval: open_ends(stable_interval(build, scale)),
        intervals: stable_intervals(build)
            .into_iter()
            .filter_map(|i| open_ends(Some(i)))
            .collect(),
        continuous,
    }
}

/// Frequency responses of every variant of the family, with the scene's gains, m̂ and Q.
fn responses(
    experiment: &Experiment,
    plant: &LinearPlant,
) -> BTreeMap<String, BTreeMap<String, Curve>> {
    let law = experiment.controller.joints[0].law;
    let period = experiment.period;
    let q_filter = match law.compensation {
        Compensation::Observer { q_filter, .. } => q_filter,
        _ => tddob_control::QFilter::Identity,
    };
    let grid = log_grid(0.01, 0.5 / period, 200);
    let mut out: BTreeMap<String, BTreeMap<String, Curve>> = BTreeMap::new();
    // The members of the unified structure: every variant but the model-based references.
    for variant in Variant::ALL.into_iter().filter(|v| !v.is_model_based()) {
        if variant == Variant::TdHighGain && q_filter != tddob_control::QFilter::Identity {
            continue;
        }
        let member = JointLaw {
            compensation: compensation(variant, q_filter),
            ..law
        };
        let Some(l) = closed_loop(experiment, plant, &member) else {
            continue;
        };
        for response in Response::ALL {
            let discrete: Vec<_> = grid.iter().map(|f| l.response(response, *f)).collect();
            let paper: Vec<_> = grid
                .iter()
                .map(|f| continuous::response(plant, &member, period, response, *f))
                .collect();
            out.entry(response.name().to_string()).or_default().insert(
                variant.name().to_string(),
                Curve {
                    frequency_hz: grid.clone(),
                    magnitude: discrete.iter().map(|z| z.norm()).collect(),
                    phase_deg: discrete.iter().map(|z| degrees(*z)).collect(),
                    continuous_magnitude: paper.iter().map(|z| z.norm()).collect(),
                    continuous_phase_deg: paper.iter().map(|z| degrees(*z)).collect(),
                },
            );
        }
    }
    out
}

/// The interval of m̂/m over which a mode loop (plant `1/s²`, joint `i`'s law) is stable.
fn mode_interval(experiment: &Experiment, i: usize) -> Option<[f64; 2]> {
    let unit = LinearPlant {
        mass: 1.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    let law = experiment.controller.joints[i].law;
    open_ends(stable_interval(
        |s| closed_loop(experiment, &unit, &with_inertia(&law, s)),
        1.0,
    ))
}

/// The moments an arm is analysed at: `(label, time)`.
fn moments(experiment: &Experiment, samples: usize) -> Vec<(String, f64)> {
    let mut out = vec![("initial".to_string(), 0.0)];
    for (i, p) in experiment.payloads.iter().enumerate() {
        out.push((format!("payload{i} attached"), p.attach));
    }
    for k in 1..=samples {
        out.push((
            "reference".to_string(),
            experiment.duration * k as f64 / (samples + 1) as f64,
        ));
    }
    out
}

/// A link's inertial as simulated: the URDF model's times the mass scale, with the payloads
/// `carried` (link, inertial in the link frame) on top.
fn simulated_inertial(
    arm: &ArmModel,
    mass_scale: f64,
    carried: &[(usize, Inertial)],
    link: usize,
) -> Option<Inertial> {
    let own = arm.robot.links[link].inertial.map(|i| Inertial {
        mass: i.mass * mass_scale,
        inertia: i.inertia * mass_scale,
        ..i
    });
    carried
        .iter()
        .filter(|(l, _)| *l == link)
        .fold(own, |acc, (_, p)| {
            Some(acc.map_or(*p, |a| tddob_sim::arm::combine(&a, p)))
        })
}

/// A joint whose holding torque at an analysed configuration exceeds its torque limit.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Saturation {
    /// The configuration (`initial`, `payload<i> attached`, `reference`) and its time, s.
    pub at: String,
    pub time: f64,
    pub joint: String,
    /// `|g(q)|` of the simulated arm there (mass scale and payloads), N·m (N).
    pub holding_torque: f64,
    /// The joint's |τ| limit, N·m (N).
    pub limit: f64,
    /// `limit − |g(q)|`, negative: the torque the joint lacks just to hold still.
    pub margin: f64,
}

/// Linearises the arm at each moment; `samples` reference samples besides q0 and the payloads.
fn arm_configurations(experiment: &Experiment, samples: usize) -> Vec<Configuration> {
    let Some(arm) = &experiment.nominal.arm else {
        return Vec::new();
    };
    let n = experiment.joints.len();
    let q0 = &experiment.initial_position;
    let m_hat = &experiment.nominal_inertia;
    let scale = experiment.nominal_scale;
    // Joints with the same law (but for m̂) share the interval: compute each once.
    let unit_law = |i: usize| with_inertia(&experiment.controller.joints[i].law, 1.0);
    let mut intervals: Vec<Option<[f64; 2]>> = Vec::with_capacity(n);
    for i in 0..n {
        let known = (0..i).find(|&j| unit_law(j) == unit_law(i));
        intervals.push(match known {
            Some(j) => intervals[j],
            None => mode_interval(experiment, i),
        });
    }
    let unit = LinearPlant {
        mass: 1.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    let omega = experiment
        .controller
        .joints
        .iter()
        .map(|j| j.law.gains.kp)
        .fold(0.0, f64::max)
        .sqrt();
    let mut out = Vec::new();
    for (at, time) in moments(experiment, samples) {
        let q: Vec<f64> = if at == "initial" {
            q0.clone()
        } else {
            experiment
                .references
                .iter()
                .map(|r| reference_at(r, time, experiment.period).position)
                .collect()
        };
        let carried: Vec<&crate::experiment::Payload> = experiment
            .payloads
            .iter()
            .filter(|p| p.attach <= time && time < p.detach)
            .collect();
        let extra: Vec<(usize, Inertial)> = carried.iter().map(|p| (p.link, p.inertial)).collect();
        let mass_scale = experiment.plant.mass_scale;
        let inertial = |l| simulated_inertial(arm, mass_scale, &extra, l);
        let mass = arm.robot.mass_matrix_with(&q, inertial);
        let zero = vec![0.0; n];
        let holding_torque =
            arm.robot
                .inverse_dynamics_with(&q, &zero, &zero, &arm.gravity, inertial);
        let Some(found) = modes::modes(&mass, m_hat) else {
            continue;
        };
        let reports: Vec<ModeReport> = found
            .iter()
            .map(|m| {
                let law = experiment.controller.joints[m.dominant_joint].law;
                let l = closed_loop(experiment, &unit, &with_inertia(&law, m.lambda));
                let pole = l.as_ref().map(|l| l.dominant_pole());
                ModeReport {
                    lambda: m.lambda,
                    dominant_joint: experiment.joints[m.dominant_joint].clone(),
                    shape: m.shape.clone(),
                    closed_loop_radius: l.map_or(f64::NAN, |l| l.spectral_radius()),
                    oscillation_hz: pole.map_or(f64::NAN, |z| {
                        z.arg().abs() / (std::f64::consts::TAU * experiment.period)
                    }),
                }
            })
            .collect();
        let range = found.iter().try_fold([0.0, f64::INFINITY], |[lo, hi], m| {
            let [a, b] = intervals[m.dominant_joint]?;
            Some([
                f64::max(lo, scale * a / m.lambda),
                f64::min(hi, scale * b / m.lambda),
            ])
        });
        out.push(Configuration {
            at,
            time,
            q,
            payload: carried.iter().map(|p| p.link_name.clone()).collect(),
            contraction_radius: modes::contraction_radius(&found),
            observer_bandwidth: found.first().map_or(0.0, |m| m.lambda) / experiment.period,
            outer_loop_bandwidth: omega,
            nominal_scale_range: range.filter(|[lo, hi]| lo < hi),
            modes: reports,
            holding_torque,
        });
    }
    out
}

/// What a run records of the analysis (`metrics.json` key `prediction`).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Prediction {
    pub stable: bool,
    pub spectral_radius: f64,
    /// `[low, high]`; `null` for an upper end beyond the searched grid (1e2).
    pub nominal_scale_range: Option<[Option<f64>; 2]>,
    /// Joints that cannot even hold an analysed configuration within their torque limit.
    #[serde(default)]
    pub saturates: Vec<Saturation>,
}

impl Prediction {
    /// The short form of a report.
    pub fn of(report: &Report) -> Self {
        Prediction {
            stable: report.stable,
            spectral_radius: report.spectral_radius,
            nominal_scale_range: report
                .nominal_scale_range
                .map(|[a, b]| [Some(a), b.is_finite().then_some(b)]),
            saturates: report.saturates.clone(),
        }
    }
}

/// The full analysis of a built scene; `samples` reference samples for an arm.
pub fn analyze(experiment: &Experiment, samples: usize) -> Report {
    let mut report = Report {
        scene: experiment.name.clone(),
        variant: experiment.variant.name().to_string(),
        stable: true,
        spectral_radius: 0.0,
        nominal_scale_range: None,
        nominal_scale_ranges: Vec::new(),
        nominal_scale_range_continuous: None,
        saturates: Vec::new(),
        eigenvalues: Vec::new(),
        frequency_response: BTreeMap::new(),
        noise: BTreeMap::new(),
        noise_trade_off: Vec::new(),
        recommended_q_bandwidth: None,
        configurations: Vec::new(),
    };
    if let Some(lp) = linear_plant(experiment) {
        let LinearPrediction {
            closed_loop: scene_loop,
            interval,
            intervals,
            continuous,
        } = linear(experiment, &lp);
        report.nominal_scale_ranges = intervals;
        if let Some(l) = scene_loop {
            report.spectral_radius = l.spectral_radius();
            report.eigenvalues = l.eigenvalues().iter().map(|z| [z.re, z.im]).collect();
        }
        report.nominal_scale_range = interval;
        report.nominal_scale_range_continuous = continuous;
        if samples > 0 {
            report.frequency_response = responses(experiment, &lp);
            report.noise_trade_off = trade_off(experiment, &lp);
            report.recommended_q_bandwidth = report
                .noise_trade_off
                .iter()
                .min_by(|a, b| a.total_error_rms.total_cmp(&b.total_error_rms))
                .map(|t| t.q_bandwidth);
        }
        if let Some(l) = closed_loop(experiment, &lp, &experiment.controller.joints[0].law) {
            report
                .noise
                .insert(experiment.joints[0].clone(), noise_of(experiment, &l, 0));
        }
    } else {
        report.configurations = arm_configurations(experiment, samples);
        report.spectral_radius = report
            .configurations
            .iter()
            .flat_map(|c| c.modes.iter().map(|m| m.closed_loop_radius))
            .fold(0.0, f64::max);
        report.nominal_scale_range = report
            .configurations
            .iter()
            .try_fold([0.0, f64::INFINITY], |[lo, hi], c| {
                let [a, b] = c.nominal_scale_range?;
                Some([f64::max(lo, a), f64::min(hi, b)])
            })
            .filter(|[lo, hi]| lo < hi);
        report.saturates = saturations(experiment, &report.configurations);
        report.noise = arm_noise(experiment);
    }
    report.stable = report.spectral_radius < 1.0;
    report
}

/// Each joint's sensor noise as a single-joint loop on the inertia the joint feels with the
/// others free, `1/(M(q0)⁻¹)ᵢᵢ` of the simulated arm (payloads carried at t = 0 included):
/// the noise lives near the Nyquist rate, where the other joints' loops do not hold them.
/// Measured on the Panda's joint 1 within 7 % (`M(q0)ᵢᵢ` instead: 28 % low).
fn arm_noise(experiment: &Experiment) -> BTreeMap<String, NoisePrediction> {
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
        if let Some(l) = closed_loop(experiment, &plant, &experiment.controller.joints[i].law) {
            out.insert(joint.clone(), noise_of(experiment, &l, i));
        }
    }
    out
}

/// The joints whose holding torque exceeds their limit at each configuration.
fn saturations(experiment: &Experiment, configurations: &[Configuration]) -> Vec<Saturation> {
    let mut out = Vec::new();
    for c in configurations {
        for ((joint, g), law) in experiment
            .joints
            .iter()
            .zip(&c.holding_torque)
            .zip(&experiment.controller.joints)
        {
            let limit = law.law.torque_limit;
            if g.abs() > limit {
                out.push(Saturation {
                    at: c.at.clone(),
                    time: c.time,
                    joint: joint.clone(),
                    holding_torque: g.abs(),
                    limit,
                    margin: limit - g.abs(),
                });
            }
        }
    }
    out
}

/// What the analysis says of a run before it starts, for its metrics and warnings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Forecast {
    /// `None` for a loop the analysis does not cover (PD or a model-based reference on an arm).
    pub prediction: Option<Prediction>,
    /// The TD-DOB's contraction at q0 and at each payload attach (arms).
    pub contraction: Vec<Contraction>,
    /// An unstable prediction, a contraction ≥ 1, an observer slower than the outer loop.
    pub warnings: Vec<String>,
}

/// The forecast of a built experiment: one analysis pass at q0 and each payload attach.
pub fn forecast(experiment: &Experiment) -> Forecast {
    if !(experiment.variant.has_observer() || linear_plant(experiment).is_some()) {
        return Forecast::default();
    }
    let report = analyze(experiment, 0);
    let mut warnings = Vec::new();
    let contraction =
        contraction::from_configurations(&report.configurations, experiment.period, &mut warnings);
    let prediction = Prediction::of(&report);
    for (joint, law) in experiment.joints.iter().zip(&experiment.controller.joints) {
        let Some(noise) = report.noise.get(joint) else {
            continue;
        };
        if noise.torque_rms > 0.2 * law.law.torque_limit {
            warnings.push(format!(
                "sensors: joint `{joint}`'s predicted torque noise is {:.4e} N·m RMS, more than a fifth of its limit {:.4} N·m: the sensors will saturate it (see `tddob analyze`)",
                noise.torque_rms, law.law.torque_limit
            ));
        }
    }
    for sat in &prediction.saturates {
        warnings.push(format!(
            "controller.torque_limit: at {} (t = {} s) joint `{}` needs {:.4} N·m just to hold its configuration, beyond its limit {:.4} N·m (margin {:.4}): it will saturate",
            sat.at, sat.time, sat.joint, sat.holding_torque, sat.limit, sat.margin
        ));
    }
    if !prediction.stable {
        warnings.push(format!(
            "controller: the analysis predicts an unstable loop (spectral radius {:.4} ≥ 1); see `tddob analyze`",
            prediction.spectral_radius
        ));
    }
    Forecast {
        prediction: Some(prediction),
        contraction,
        warnings,
    }
}
