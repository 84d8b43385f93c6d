//! An estimator's state as plain numbers (`EstimatorState::to_values` / `restore`): a state
//! restored from them updates on bit for bit as the one they came from, for both kinds.

use std::path::{Path, PathBuf};

use tddob_lab::scene::{self, EstimatorKind};
use tddob_lab::{build, step, RunState};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

#[test]
fn a_restored_estimator_state_updates_on_bit_for_bit() {
    for (file, kind) in [
        ("scenes/paper/plant2-damped.toml", EstimatorKind::Momentum),
        ("scenes/paper/plant2-damped.toml", EstimatorKind::TdDob),
        ("scenes/arms/panda-collision.toml", EstimatorKind::Momentum),
    ] {
        let set = [
            format!("estimator.type=\"{}\"", kind.name()),
            "duration=0.4".to_string(),
        ];
        let loaded = scene::load(&scene_file(file), &set).unwrap();
        let (experiment, mut plant) = build(&loaded).unwrap();
        let estimator = &experiment.estimator;
        let mut original = estimator.initial_state();
        let mut restored = None;
        let mut run = RunState::new(&experiment, plant.as_ref());
        while !run.finished(&experiment) {
            let (measurement, torque) = (run.measurement.clone(), run.torque.clone());
            step(&experiment, &mut run, plant.as_mut());
            if run.k == experiment.steps / 2 {
                let mut fresh = estimator.initial_state();
                assert!(fresh.restore(&original.to_values()), "{file} {kind:?}");
                assert_eq!(fresh.to_values(), original.to_values());
                restored = Some(fresh);
            }
            estimator.update(&mut original, &experiment.nominal, &measurement, &torque);
            if let Some(r) = restored.as_mut() {
                estimator.update(r, &experiment.nominal, &measurement, &torque);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&r.observer.estimate),
                    bits(&original.observer.estimate),
                    "{file} {kind:?} at k = {}",
                    run.k
                );
            }
        }
        assert!(restored.is_some(), "{file}: the snapshot was taken");
        // Values of another length are refused, the state left as it was.
        let mut other = estimator.initial_state();
        let before = other.to_values();
        assert!(!other.restore(&before[..before.len() - 1]));
        assert_eq!(other.to_values(), before);
    }
}
