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

use crate::experiment::Experiment;

mod arm;
pub mod contraction;
mod linear;
mod model;
mod noise;
mod report;

pub use model::linear_plant;
pub use report::{
    Configuration, Curve, FrictionHold, ModeReport, NoisePrediction, Prediction, Report,
    Saturation, TradeOff,
};

use arm::{arm_configurations, saturations};
use contraction::Contraction;
use linear::{linear, responses, LinearPrediction};
use model::closed_loop;
use noise::{arm_noise, noise_of, trade_off};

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
        friction_holds: Vec::new(),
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
        if let Some(l) = closed_loop(experiment, &lp, &experiment.controller.joints[0].law, 0) {
            report
                .noise
                .insert(experiment.joints[0].clone(), noise_of(experiment, &l, 0));
        }
    } else {
        (report.configurations, report.friction_holds) = arm_configurations(experiment, samples);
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
        // An unstable loop's unbounded noise is the instability warned of below.
        if noise.torque_rms.is_finite() && noise.torque_rms > 0.2 * law.law.torque_limit {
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
        let limited = experiment
            .controller
            .joints
            .iter()
            .any(|j| j.law.torque_limit.is_finite());
        warnings.push(format!(
            "controller: the analysis predicts an unstable loop (spectral radius {:.4} ≥ 1); see `tddob analyze`{}",
            prediction.spectral_radius,
            if limited {
                " (the torque limits may bound it into a saturated limit cycle, a chatter the run does not count as divergence: see saturated_fraction)"
            } else {
                ""
            }
        ));
    }
    for h in &report.friction_holds {
        warnings.push(format!(
            "plant: the verdict depends on joint friction: at {} the mode of joint `{}` (λ = {:.4}) is unstable as a linear loop (radius {:.4}) and would need a viscous damping of {:.4e}/s (it has {:.4e}); the joints' Coulomb friction damps its oscillations below |q̇| ≈ {:.3e} rad/s (describing function), so a run from rest may hold, and one disturbed past that grows (plant.ideal_joints = true shows the loop without friction)",
            h.at, h.dominant_joint, h.lambda, h.linear_radius, h.critical_damping, h.damping, h.velocity_amplitude
        ));
    }
    Forecast {
        prediction: Some(prediction),
        contraction,
        warnings,
    }
}
