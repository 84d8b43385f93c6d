//! Arms: `M(q)` at q0, at each payload attach and along the reference; the modes of `M⁻¹M̂`,
//! each a single-joint loop with `m̂/m = λᵢ`, their closed-loop radius, the interval of
//! `nominal_scale` that keeps every mode stable, and the joints that cannot hold a
//! configuration within their torque limit.

use tddob_analysis::intervals::stable_interval;
use tddob_analysis::{modes, LinearPlant};
use tddob_model::Inertial;

use crate::experiment::{reference_at, Experiment};

use super::model::{closed_loop, open_ends, sensor_chain, simulated_inertial, with_inertia};
use super::report::{Configuration, ModeReport, Saturation};

/// The interval of m̂/m over which a mode loop (plant `1/s²`, joint `i`'s law) is stable.
fn mode_interval(experiment: &Experiment, i: usize) -> Option<[f64; 2]> {
    let unit = LinearPlant {
        mass: 1.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    let law = experiment.controller.joints[i].law;
    open_ends(stable_interval(
        |s| closed_loop(experiment, &unit, &with_inertia(&law, s), i),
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

/// Linearises the arm at each moment; `samples` reference samples besides q0 and the payloads.
pub(super) fn arm_configurations(experiment: &Experiment, samples: usize) -> Vec<Configuration> {
    let Some(arm) = &experiment.nominal.arm else {
        return Vec::new();
    };
    let n = experiment.joints.len();
    let q0 = &experiment.initial_position;
    let m_hat = &experiment.nominal_inertia;
    let scale = experiment.nominal_scale;
    // Joints with the same law (but for m̂) share the interval: compute each once.
    let unit_law = |i: usize| {
        (
            with_inertia(&experiment.controller.joints[i].law, 1.0),
            sensor_chain(experiment, i),
        )
    };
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
                let l = closed_loop(
                    experiment,
                    &unit,
                    &with_inertia(&law, m.lambda),
                    m.dominant_joint,
                );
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

/// The joints whose holding torque exceeds their limit at each configuration.
pub(super) fn saturations(
    experiment: &Experiment,
    configurations: &[Configuration],
) -> Vec<Saturation> {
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
