//! The sensor model: white noise of the given spread, reproducible from its seed, and an
//! actuation delay of a whole number of samples.

use tddob_lab::experiment::{SensorState, Sensors};
use tddob_lab::Measurement;
use tddob_sim::JointState;

/// What `sensors` report of `truth` now.
fn measure(sensors: &Sensors, state: &mut SensorState, truth: &[JointState]) -> Measurement {
    let mut out = Measurement::default();
    sensors.measure(state, truth, &mut out);
    out
}

/// The torque the actuators apply now, given the command `commanded`.
fn actuate(sensors: &Sensors, state: &mut SensorState, commanded: &[f64]) -> Vec<f64> {
    let mut applied = vec![0.0; commanded.len()];
    sensors.actuate(state, commanded, &mut applied);
    applied
}

#[test]
fn delayed_torque_arrives_the_given_number_of_samples_late() {
    let sensors = Sensors {
        actuation_delay: 2,
        ..Sensors::default()
    };
    let mut state = sensors.initial_state(1);
    let applied: Vec<f64> = (1..=5)
        .map(|k| actuate(&sensors, &mut state, &[f64::from(k)])[0])
        .collect();
    assert_eq!(applied, [0.0, 0.0, 1.0, 2.0, 3.0]);
    let now = Sensors::default();
    let mut state = now.initial_state(1);
    assert_eq!(actuate(&now, &mut state, &[7.0]), [7.0]);
}

#[test]
fn noise_has_the_given_spread_and_repeats_with_the_seed() {
    let run = |seed| {
        let sensors = Sensors {
            position_noise: vec![0.01],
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
            .map(|_| measure(&sensors, &mut state, &truth).joints[0])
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

use tddob_control::Differentiator;
use tddob_lab::experiment::sensors::quantize;

fn at(q: f64, v: f64) -> [JointState; 1] {
    [JointState {
        position: q,
        velocity: v,
        acceleration: 0.0,
        external_torque: 0.0,
    }]
}

#[test]
fn quantization_errs_by_at_most_half_a_count_with_the_rms_of_a_uniform_error() {
    // A slow ramp over many counts of a 2¹⁴-count encoder: the error stays in ±Δ/2 and its
    // RMS is Δ/√12 (a uniform error) within 2 %.
    let quantum = std::f64::consts::TAU / 16384.0;
    let errors: Vec<f64> = (0..200_000)
        .map(|k| {
            let q = -1.0 + k as f64 * 1.37e-5;
            quantize(q, quantum) - q
        })
        .collect();
    assert!(errors
        .iter()
        .all(|e| e.abs() <= 0.5 * quantum * (1.0 + 1e-12)));
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let uniform = quantum / 12f64.sqrt();
    assert!((rms / uniform - 1.0).abs() < 0.02, "{rms} vs {uniform}");
    assert_eq!(quantize(0.123, 0.0), 0.123, "no encoder, no quantization");
}

#[test]
fn the_difference_velocity_is_the_encoders_backward_difference_exactly() {
    let period = 1e-3;
    let sensors = Sensors {
        period,
        quantum: vec![std::f64::consts::TAU / 4096.0],
        velocity: vec![Some(Differentiator::Difference)],
        ..Sensors::default()
    };
    let mut state = sensors.initial_state(1);
    let mut previous: Option<f64> = None;
    for k in 0..1000 {
        let t = k as f64 * period;
        let m = measure(&sensors, &mut state, &at((3.0 * t).sin(), 0.0));
        let s = m.joints[0];
        let expected = previous.map_or(0.0, |p| (s.position - p) / period);
        assert_eq!(s.velocity.to_bits(), expected.to_bits(), "sample {k}");
        previous = Some(s.position);
    }
}

#[test]
fn the_filtered_differentiator_follows_its_transfer_function() {
    // A 2 Hz sine through the filtered differentiator (ω = 60 rad/s) at T = 1 ms: after the
    // transient, amplitude and phase are those of its sampled transfer function (to the
    // sampling of one period), and within 1 % of the continuous ω s/(s + ω).
    let (period, w, f) = (1e-3, 60.0, 2.0);
    let d = Differentiator::Filtered { bandwidth: w };
    let sensors = Sensors {
        period,
        quantum: vec![0.0],
        velocity: vec![Some(d)],
        ..Sensors::default()
    };
    let mut state = sensors.initial_state(1);
    let omega = std::f64::consts::TAU * f;
    let out: Vec<(f64, f64)> = (0..5000)
        .map(|k| {
            let t = k as f64 * period;
            let m = measure(&sensors, &mut state, &at((omega * t).sin(), 0.0));
            (t, m.joints[0].velocity)
        })
        .collect();
    // Least squares fit of a·sin + b·cos over the last 3 s.
    let tail = &out[2000..];
    let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (t, y) in tail {
        let (s, c) = ((omega * t).sin(), (omega * t).cos());
        ss += s * s;
        sc += s * c;
        cc += c * c;
        ys += y * s;
        yc += y * c;
    }
    let det = ss * cc - sc * sc;
    let (a, b) = ((ys * cc - yc * sc) / det, (yc * ss - ys * sc) / det);
    let (re, im) = d.response(f, period);
    assert!((a - re).abs() < 1e-9 * re.hypot(im), "{a} vs {re}");
    assert!((b - im).abs() < 1e-9 * re.hypot(im), "{b} vs {im}");
    // ω s/(s + ω) at s = jΩ: (ω Ω² + j ω² Ω)/(Ω² + ω²).
    let d2 = omega * omega + w * w;
    let (cre, cim) = (w * omega * omega / d2, w * w * omega / d2);
    let relative = (a - cre).hypot(b - cim) / cre.hypot(cim);
    assert!(relative < 0.01, "sampled vs continuous: {relative}");
}

#[test]
fn a_measurement_delay_shows_each_sample_that_many_samples_late() {
    let sensors = Sensors {
        period: 1e-3,
        quantum: vec![0.0],
        measurement_delay: 3,
        ..Sensors::default()
    };
    let mut state = sensors.initial_state(1);
    let seen: Vec<f64> = (0..8)
        .map(|k| measure(&sensors, &mut state, &at(f64::from(k), 0.0)).joints[0].position)
        .collect();
    assert_eq!(seen, [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]);
}
