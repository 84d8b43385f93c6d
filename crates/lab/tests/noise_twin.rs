//! `metrics.sensor_noise`: a run measures the torque and tracking error its sensor noise causes
//! against a noise-free twin stepped beside it. Checked against an independent paired run
//! (the same scene without the encoder, differenced by hand), against the analysis's
//! prediction, and for exactly zero where the sensors have no noise.

use std::path::{Path, PathBuf};

use tddob_lab::experiment::NoiseTwin;
use tddob_lab::metrics::{Metrics, MetricsSink, SensorNoiseMetrics};
use tddob_lab::{analysis, build, run, scene, Error, Row, RowSink};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

/// Every row's time and per-joint (τ, e).
#[derive(Default)]
struct Rows(Vec<(f64, Vec<(f64, f64)>)>);

impl RowSink<Error> for Rows {
    fn record(&mut self, row: &Row) -> Result<(), Error> {
        let joints = row.joints.iter().map(|j| (j.tau, j.e)).collect();
        self.0.push((row.time, joints));
        Ok(())
    }
}

/// The metrics of a run of `relative` with `overrides`, and its rows.
fn measured(relative: &str, overrides: &[&str]) -> (Metrics, Rows) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::load(&scene_file(relative), &overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, mut plant) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let mut twin = NoiseTwin::of(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let mut metrics = MetricsSink::new(&experiment, twin.is_some());
    let mut rows = Rows::default();
    let outcome = run(
        &experiment,
        plant.as_mut(),
        twin.as_mut(),
        &mut [&mut metrics, &mut rows],
        &Default::default(),
    )
    .unwrap();
    assert!(outcome.divergence.is_none(), "{outcome:?}");
    let forecast = analysis::forecast(&experiment);
    (metrics.metrics(&experiment, &forecast, &outcome, &[]), rows)
}

fn window_noise(m: &Metrics, joint: &str, window: &str) -> SensorNoiseMetrics {
    let w = &m.joints[joint].windows[window];
    w.sensor_noise
        .unwrap_or_else(|| panic!("{joint}/{window}: no sensor_noise"))
        .unwrap_or_else(|| panic!("{joint}/{window}: sensor_noise null"))
}

/// RMS over `[start, end)` of joint `i`'s (τ, e) differences between two runs' rows.
fn paired_rms(a: &Rows, b: &Rows, i: usize, start: f64, end: f64) -> (f64, f64) {
    let (mut torque, mut error, mut n) = (0.0, 0.0, 0usize);
    for ((t, ja), (tb, jb)) in a.0.iter().zip(&b.0) {
        assert_eq!(t, tb, "the runs' samples line up");
        if *t >= start && *t < end {
            torque += (ja[i].0 - jb[i].0).powi(2);
            error += (ja[i].1 - jb[i].1).powi(2);
            n += 1;
        }
    }
    assert!(n > 0);
    ((torque / n as f64).sqrt(), (error / n as f64).sqrt())
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

/// The twin is the scene without its encoder: what a second run without it, differenced by
/// hand, gives (to round-off of the summation), on the linear plant and on the Panda.
#[test]
fn the_twin_measures_what_a_paired_run_without_the_encoder_differs_by() {
    for (scene, joint, index, window, overrides) in [
        (
            "scenes/sensors/plant2-encoder.toml",
            "y",
            0,
            "settled",
            vec![],
        ),
        (
            "scenes/arms/panda-encoder.toml",
            "panda_joint2",
            1,
            "carrying",
            vec![],
        ),
    ] {
        let (metrics, noisy) = measured(scene, &overrides);
        let mut clean_overrides = overrides.clone();
        clean_overrides.push("sensors={velocity=\"difference\"}");
        clean_overrides.push("metrics.sensor_noise=false");
        let (_, clean) = measured(scene, &clean_overrides);
        let w = &metrics.joints[joint].windows[window];
        let (torque, error) = paired_rms(&noisy, &clean, index, w.start, w.end);
        let got = window_noise(&metrics, joint, window);
        assert!(
            close(got.torque_rms, torque, 1e-12) && close(got.error_rms, error, 1e-12),
            "{scene} {joint}: twin {got:?}, paired ({torque}, {error})"
        );
        assert!(
            got.torque_rms > 0.0,
            "{scene}: the encoder makes torque noise"
        );
    }
}

/// Sensors without noise or quantization (q̇ still the encoder's difference): the twin is the
/// run, bit for bit, Rapier arm included (a rebuilt world steps identically).
#[test]
fn sensors_without_noise_cause_exactly_none() {
    for (scene, window) in [
        ("scenes/sensors/plant2-encoder.toml", "settled"),
        ("scenes/arms/panda-encoder.toml", "carrying"),
    ] {
        let (metrics, _) = measured(scene, &["sensors={velocity=\"difference\"}"]);
        for (joint, m) in &metrics.joints {
            let got = window_noise(&metrics, joint, window);
            assert_eq!(
                (got.torque_rms, got.error_rms),
                (0.0, 0.0),
                "{scene} {joint}"
            );
            assert!(m.windows.values().all(|w| w.sensor_noise.is_some()));
        }
        assert!(
            metrics
                .prediction
                .as_ref()
                .is_some_and(|p| p.noise.is_empty()),
            "{scene}: no noise predicted for noiseless sensors"
        );
    }
}

/// What the run measures is what the analysis predicts for the same sensors (plant 2 within
/// 3 % across the encoder sweep, scenes/sweeps/encoder-tradeoff.md; 10 % asserted).
#[test]
fn the_measured_torque_noise_is_the_predicted_one() {
    for counts in ["4096", "65536", "1048576"] {
        for bandwidth in ["30", "300"] {
            let (metrics, _) = measured(
                "scenes/sensors/plant2-encoder.toml",
                &[
                    &format!("sensors.encoder_resolution={counts}"),
                    &format!("controller.q_filter.bandwidth={bandwidth}"),
                ],
            );
            let got = window_noise(&metrics, "y", "settled").torque_rms;
            let predicted = metrics.prediction.as_ref().unwrap().noise["y"].torque_rms;
            assert!(
                close(got, predicted, 0.10),
                "{counts} counts, ω = {bandwidth}: measured {got}, predicted {predicted}"
            );
        }
    }
}

/// Without `metrics.sensor_noise` no twin runs and `metrics.json` has no such key (the
/// shipped baselines of other scenes are unchanged).
#[test]
fn without_the_flag_there_is_no_twin() {
    let (metrics, _) = measured(
        "scenes/sensors/plant2-encoder.toml",
        &["metrics.sensor_noise=false"],
    );
    let json = serde_json::to_string(&metrics).unwrap();
    assert!(!json.contains("\"sensor_noise\""), "{json}");
    assert!(json.contains("\"noise\""), "the prediction keeps its noise");
}
