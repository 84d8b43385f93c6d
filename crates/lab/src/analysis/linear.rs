//! Linear plants (and the paper plant on the Rapier arm): the exact sampled closed loop of the
//! law that runs, its poles and spectral radius, the stable intervals of
//! `controller.nominal_scale` for the scene's period and as T → 0 (the paper's formulas), and
//! the frequency responses of every member of the unified structure with the same gains.

use std::collections::BTreeMap;

use tddob_analysis::intervals::{interval_of, stable_interval, stable_intervals};
use tddob_analysis::single::ClosedLoop;
use tddob_analysis::{continuous, log_grid, LinearPlant, Response};
use tddob_control::{Compensation, JointLaw};

use crate::experiment::{controller::compensation, Experiment};
use crate::scene::Variant;

use super::model::{closed_loop, open_ends, with_inertia};
use super::report::Curve;

fn degrees(z: tddob_analysis::Complex<f64>) -> f64 {
    z.arg().to_degrees()
}

/// The linear loop's prediction.
pub(super) struct LinearPrediction {
    pub(super) closed_loop: Option<ClosedLoop>,
    /// The stable interval of the scale that holds the scene's, and every stable interval.
    pub(super) interval: Option<[f64; 2]>,
    pub(super) intervals: Vec<[f64; 2]>,
    /// As T → 0, from the paper's formulas.
    pub(super) continuous: Option<[f64; 2]>,
}

/// The linear loop's prediction: poles, radius, and the stable scale intervals.
pub(super) fn linear(experiment: &Experiment, plant: &LinearPlant) -> LinearPrediction {
    let law = experiment.controller.joints[0].law;
    let scale = experiment.nominal_scale;
    let base = law.nominal_inertia / scale;
    let build = |s: f64| closed_loop(experiment, plant, &with_inertia(&law, base * s), 0);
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
pub(super) fn responses(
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
        let Some(l) = closed_loop(experiment, plant, &member, 0) else {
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
