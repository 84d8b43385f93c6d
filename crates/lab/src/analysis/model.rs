//! The scene as the analysis models it, from the experiment alone: its linear plant, its
//! period, delays and integrator, each joint's sensors and law, and the arm's links as simulated
//! (mass scale and payloads); and how a searched interval of `nominal_scale` is reported.

use tddob_analysis::single::{ClosedLoop, Integrator, SensorChain};
use tddob_analysis::LinearPlant;
use tddob_control::JointLaw;
use tddob_model::Inertial;

use crate::experiment::{ArmModel, Experiment};

/// The linear plant of a scene, if it has one.
pub fn linear_plant(experiment: &Experiment) -> Option<LinearPlant> {
    experiment.nominal.linear
}

pub(super) fn delay(experiment: &Experiment) -> usize {
    experiment.sensors.actuation_delay
}

/// How the scene's plant is integrated: exactly (the linear plants' RK4), or by Rapier's
/// semi-implicit Euler at `physics_dt`.
pub(super) fn integrator(experiment: &Experiment) -> Integrator {
    match experiment.plant.substeps {
        None => Integrator::Exact,
        Some(substeps) => Integrator::SemiImplicitEuler { substeps },
    }
}

/// The sampled loop of `plant` under `law`, measured by joint `i`'s sensors, as the scene
/// simulates it.
pub(super) fn closed_loop(
    experiment: &Experiment,
    plant: &LinearPlant,
    law: &JointLaw,
    i: usize,
) -> Option<ClosedLoop> {
    ClosedLoop::with_sensors(
        plant,
        law,
        experiment.period,
        delay(experiment),
        integrator(experiment),
        &sensor_chain(experiment, i),
    )
    .ok()
}

/// Joint `i`'s sensors as the analysis models them.
pub(super) fn sensor_chain(experiment: &Experiment, i: usize) -> SensorChain {
    let s = experiment.sensors.joint(i);
    SensorChain {
        velocity: s.velocity,
        acceleration: s.acceleration,
        measurement_delay: experiment.sensors.measurement_delay,
    }
}

/// The law of joint `i` with its m̂ replaced.
pub(super) fn with_inertia(law: &JointLaw, nominal_inertia: f64) -> JointLaw {
    JointLaw {
        nominal_inertia,
        ..*law
    }
}

/// An interval found on the searched grid, its ends at the grid's edges read as unbounded:
/// 0 below, infinity (`null` in JSON) above.
pub(super) fn open_ends(interval: Option<[f64; 2]>) -> Option<[f64; 2]> {
    interval.map(|[a, b]| {
        [
            if a <= 1.0001e-3 { 0.0 } else { a },
            if b >= 0.9999e2 { f64::INFINITY } else { b },
        ]
    })
}

/// A link's inertial as simulated: the URDF model's times the mass scale, with the payloads
/// `carried` (link, inertial in the link frame) on top.
pub(super) fn simulated_inertial(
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
