//! A law given by parameters (what `tddob.Controller(...)` and the C ABI build) is the law a
//! scene with the same parameters builds, and an estimator on a linear model given by
//! parameters is the scene's estimator on that plant.

use std::path::{Path, PathBuf};

use tddob_control::{Discretisation, QFilter};
use tddob_lab::experiment::estimator::Estimator;
use tddob_lab::experiment::{
    controller_from_parameters, LawParameterError, LawParameters, LinearPlant,
};
use tddob_lab::scene::{self, EstimatorKind, Variant};
use tddob_lab::{build, step, RunState};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

fn parameters(variant: Variant, q_filter: QFilter) -> LawParameters<'static> {
    LawParameters {
        variant,
        q_filter,
        kp: &[100.0],
        kd: &[20.0],
        nominal_inertia: &[1.0],
        torque_limit: &[f64::INFINITY],
        wraps_position: &[false],
        switch_on: (5.0, 0.0),
        period: 0.01,
    }
}

#[test]
fn a_law_from_parameters_is_the_scenes_law() {
    // plant2-damped: td-direct, kp 100, kd 20, m̂ 1, switch-on at 5 s, T = 10 ms.
    let low_pass = QFilter::LowPass {
        order: 2,
        bandwidth: 40.0,
        discretisation: Discretisation::Tustin,
    };
    for (variant, q, set) in [
        (Variant::TdDirect, QFilter::Identity, vec![]),
        (
            Variant::InverseModel,
            low_pass,
            vec![
                "controller.variant=\"inverse-model\"".to_string(),
                "controller.q_filter={type=\"low-pass\", order=2, bandwidth=40.0, discretisation=\"tustin\"}".to_string(),
            ],
        ),
    ] {
        let loaded = scene::load(&scene_file("scenes/paper/plant2-damped.toml"), &set).unwrap();
        let (experiment, _) = build(&loaded).unwrap();
        let law = controller_from_parameters(&parameters(variant, q)).unwrap();
        assert_eq!(law, experiment.controller, "{variant:?}");
    }
}

#[test]
fn refused_parameters_say_why() {
    let p = parameters(Variant::PdGravity, QFilter::Identity);
    assert_eq!(
        controller_from_parameters(&p),
        Err(LawParameterError::NeedsModel(Variant::PdGravity))
    );
    let mut p = parameters(Variant::TdDelayed, QFilter::Identity);
    p.kd = &[20.0, 20.0];
    assert_eq!(
        controller_from_parameters(&p),
        Err(LawParameterError::Lengths { expected: 1 })
    );
    let p = parameters(
        Variant::TdHighGain,
        QFilter::LowPass {
            order: 1,
            bandwidth: 10.0,
            discretisation: Discretisation::Exact,
        },
    );
    assert_eq!(
        controller_from_parameters(&p),
        Err(LawParameterError::HighGainNeedsIdentity)
    );
    let mut p = parameters(Variant::TdDelayed, QFilter::Identity);
    p.nominal_inertia = &[-1.0];
    match controller_from_parameters(&p) {
        Err(LawParameterError::Joint { joint: 0, error }) => {
            assert_eq!(error.parameter, "nominal_inertia")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_estimator_on_a_linear_model_from_parameters_is_the_scenes() {
    // The scene's estimator on plant 2 (m 1, b 2, k 10), fed the run's measurements, against
    // one built from those parameters: every estimate, bit for bit, for both kinds.
    for kind in [EstimatorKind::Momentum, EstimatorKind::TdDob] {
        let set = [format!("estimator.type=\"{}\"", kind.name())];
        let loaded = scene::load(&scene_file("scenes/paper/plant2-damped.toml"), &set).unwrap();
        let (experiment, mut plant) = build(&loaded).unwrap();
        let plant2 = LinearPlant {
            mass: 1.0,
            damping: 2.0,
            stiffness: 10.0,
        };
        let mine = Estimator::linear(kind, &[plant2], &[50.0], None, 0.01).unwrap();
        let mut state = mine.initial_state();
        let mut run = RunState::new(&experiment, plant.as_ref());
        while !run.finished(&experiment) {
            let (measurement, torque) = (run.measurement.clone(), run.torque.clone());
            let row = step(&experiment, &mut run, plant.as_mut());
            mine.update(&mut state, &experiment.nominal, &measurement, &torque);
            assert_eq!(
                state.observer.estimate[0].to_bits(),
                row.joints[0].tau_ext_hat.to_bits(),
                "{kind:?} at t = {}",
                row.time
            );
        }
    }
}
