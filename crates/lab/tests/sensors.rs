//! The sensor model: white noise of the given spread, reproducible from its seed, and an
//! actuation delay of a whole number of samples.

use tddob_lab::experiment::Sensors;
use tddob_sim::JointState;

#[test]
fn delayed_torque_arrives_the_given_number_of_samples_late() {
    let sensors = Sensors {
        actuation_delay: 2,
        ..Sensors::default()
    };
    let mut state = sensors.initial_state(1);
    let applied: Vec<f64> = (1..=5)
        .map(|k| sensors.actuate(&mut state, &[f64::from(k)])[0])
        .collect();
    assert_eq!(applied, [0.0, 0.0, 1.0, 2.0, 3.0]);
    let now = Sensors::default();
    let mut state = now.initial_state(1);
    assert_eq!(now.actuate(&mut state, &[7.0]), [7.0]);
}

#[test]
fn noise_has_the_given_spread_and_repeats_with_the_seed() {
    let run = |seed| {
        let sensors = Sensors {
            position_noise: 0.01,
            seed,
            ..Sensors::default()
        };
        let mut state = sensors.initial_state(1);
        let truth = [JointState {
            position: 0.3,
            velocity: -0.2,
            acceleration: 1.0,
            external_torque: 4.0,
        }];
        (0..4000)
            .map(|_| sensors.measure(&mut state, &truth).joints[0])
            .collect::<Vec<_>>()
    };
    let a = run(7);
    assert_eq!(a, run(7));
    assert_ne!(a, run(8));
    let sd = (a.iter().map(|s| (s.position - 0.3).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
    // 4000 samples: the estimate of σ is within ±5 % with >99.9 % probability.
    assert!((sd - 0.01).abs() < 0.0005, "σ = {sd}");
    // Only q is noisy; the ideal torque sensor passes the truth through.
    assert!(a
        .iter()
        .all(|s| s.velocity == -0.2 && s.acceleration == 1.0));
    assert!(a.iter().all(|s| s.external_torque == 4.0));
}
