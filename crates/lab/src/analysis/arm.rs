//! Arms: `M(q)` at q0, at each payload attach and along the reference; the modes of `M⁻¹M̂`,
//! each a single-joint loop with `m̂/m = λᵢ`, their closed-loop radius, the interval of
//! `nominal_scale` that keeps every mode stable, and the joints that cannot hold a
//! configuration within their torque limit.

use tddob_analysis::intervals::stable_interval;
use tddob_analysis::{modes, LinearPlant};
use tddob_model::Inertial;

use crate::experiment::{reference_at, Experiment};

use super::model::{closed_loop, open_ends, sensor_chain, simulated_inertial, with_inertia};
use super::report::{Configuration, FrictionHold, ModeReport, Saturation};

/// A mode's plant per unit inertia: `1/(s² + β s)`, β its share of the joints' viscous
/// damping (1/s; Rapier's implicit `dt·β` comes with the integrator).
fn mode_plant(damping: f64) -> LinearPlant {
    LinearPlant {
        mass: 1.0,
        damping,
        stiffness: 0.0,
    }
}

/// The interval of m̂/m over which a mode loop (plant `1/(s² + β s)`, joint `i`'s law) is
/// stable.
fn mode_interval(experiment: &Experiment, i: usize, damping: f64) -> Option<[f64; 2]> {
    let plant = mode_plant(damping);
    let law = experiment.controller.joints[i].law;
    open_ends(stable_interval(
        |s| closed_loop(experiment, &plant, &with_inertia(&law, s), i),
        1.0,
    ))
}

/// The least modal damping (1/s) at which the mode loop of joint `i`'s law with m̂/m = `lambda`
/// is stable, searched up to `dt·β = 1000` from `from`; `None` when none is.
fn critical_damping(experiment: &Experiment, i: usize, lambda: f64, from: f64) -> Option<f64> {
    let law = with_inertia(&experiment.controller.joints[i].law, lambda);
    let stable = |b: f64| {
        closed_loop(experiment, &mode_plant(b), &law, i).is_some_and(|l| l.spectral_radius() < 1.0)
    };
    let cap = 1e3 / experiment.period;
    let (mut lo, mut hi) = (from, from.max(1e-3 / experiment.period));
    while !stable(hi) {
        if hi > cap {
            return None;
        }
        lo = hi;
        hi *= 2.0;
    }
    while hi - lo > 1e-6 * hi {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// What Coulomb friction does to a mode whose linear loop is unstable: the describing function
/// of a friction `F` sliding at velocity amplitude `A` is a viscous damping `4F/(πA)`, so the
/// oscillations it damps past the critical damping are those below `A = 4F/(π(β_c − β))`.
fn friction_hold(
    experiment: &Experiment,
    at: &str,
    time: f64,
    mode: &tddob_analysis::modes::Mode,
    damping: f64,
    radius: f64,
) -> Option<FrictionHold> {
    let friction = mode.friction(&experiment.plant.joint_friction);
    if !(friction > 0.0 && radius >= 1.0) {
        return None;
    }
    let critical = critical_damping(experiment, mode.dominant_joint, mode.lambda, damping)?;
    let modal_amplitude = 4.0 * friction / (std::f64::consts::PI * (critical - damping));
    let j = mode.dominant_joint;
    Some(FrictionHold {
        at: at.to_string(),
        time,
        dominant_joint: experiment.joints[j].clone(),
        lambda: mode.lambda,
        linear_radius: radius,
        damping,
        critical_damping: critical,
        velocity_amplitude: modal_amplitude * mode.vector[j].abs(),
    })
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
/// Also returns the modes whose linear loop is unstable but whose joints' Coulomb friction
/// damps small oscillations (see [`friction_hold`]).
pub(super) fn arm_configurations(
    experiment: &Experiment,
    samples: usize,
) -> (Vec<Configuration>, Vec<FrictionHold>) {
    let mut holds = Vec::new();
    let Some(arm) = &experiment.nominal.arm else {
        return (Vec::new(), holds);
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
            None => mode_interval(experiment, i, 0.0),
        });
    }
    let damping = &experiment.plant.joint_damping;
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
        let mut reports: Vec<ModeReport> = Vec::with_capacity(found.len());
        let mut range = Some([0.0, f64::INFINITY]);
        for m in &found {
            let j = m.dominant_joint;
            let beta = m.damping(damping);
            let law = experiment.controller.joints[j].law;
            let l = closed_loop(
                experiment,
                &mode_plant(beta),
                &with_inertia(&law, m.lambda),
                j,
            );
            let pole = l.as_ref().map(|l| l.dominant_pole());
            let radius = l.map_or(f64::NAN, |l| l.spectral_radius());
            holds.extend(friction_hold(experiment, &at, time, m, beta, radius));
            reports.push(ModeReport {
                lambda: m.lambda,
                dominant_joint: experiment.joints[j].clone(),
                shape: m.shape.clone(),
                damping: beta,
                closed_loop_radius: radius,
                oscillation_hz: pole.map_or(f64::NAN, |z| {
                    z.arg().abs() / (std::f64::consts::TAU * experiment.period)
                }),
            });
            // Undamped modes share their law's interval; a damped one has its own.
            let interval = if beta == 0.0 {
                intervals[j]
            } else {
                mode_interval(experiment, j, beta)
            };
            range = match (range, interval) {
                (Some([lo, hi]), Some([a, b])) => Some([
                    f64::max(lo, scale * a / m.lambda),
                    f64::min(hi, scale * b / m.lambda),
                ]),
                _ => None,
            };
        }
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
    (out, holds)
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
