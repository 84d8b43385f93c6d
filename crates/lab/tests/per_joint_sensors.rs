//! Every per-joint `[sensors]` field acts on its own joint: each joint's q̇ comes from its own
//! source, its noise has its own spread, the analysis predicts each joint's noise from its own
//! chain, and a table that gives every joint the same value changes nothing at all.

use std::path::{Path, PathBuf};

use tddob_control::{Differentiator, DifferentiatorState};
use tddob_lab::scene::{DerivativeSpec, PerJointDerivative};
use tddob_lab::{analysis, build, scene, step, Row, RunState};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

/// The 2-link planar arm (joints `shoulder`, `elbow`), both joints moving.
const PLANAR: &str = "scenes/arms/planar-paper.toml";
const PANDA: &str = "scenes/arms/panda-encoder.toml";

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Every row of a scene with `overrides`, stepped by hand.
fn rows(relative: &str, overrides: &[String]) -> Vec<Row> {
    let loaded = scene::load(&scene_file(relative), overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, mut plant) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let mut state = RunState::new(&experiment, plant.as_ref());
    let mut out = Vec::with_capacity(experiment.steps);
    while !state.finished(&experiment) {
        let row = step(&experiment, &mut state, plant.as_mut());
        assert!(
            row.divergence.is_none(),
            "{overrides:?}: {:?}",
            row.divergence
        );
        out.push(row.clone());
    }
    out
}

/// The planar arm's overrides, `extra` replacing a default of the same key (a scene takes
/// each key once).
fn planar(extra: &[&str]) -> Vec<String> {
    let defaults = [
        "duration=2.0",
        "controller.switch_on_time=0.0",
        "reference.elbow={type=\"sine\", offset=-0.5, amplitude=0.2, frequency=1.0}",
    ];
    let key = |o: &str| o.split_once('=').map_or(o, |(k, _)| k).to_string();
    let mut v: Vec<String> = defaults
        .iter()
        .filter(|d| extra.iter().all(|e| key(e) != key(d)))
        .map(|d| d.to_string())
        .collect();
    v.extend(strings(extra));
    v
}

#[test]
fn each_joint_differentiates_its_encoder_with_its_own_differentiator() {
    let (period, bandwidth) = (0.001, 300.0);
    let rows = rows(
        PLANAR,
        &planar(&[
            "sensors.encoder_resolution=65536",
            "sensors.velocity={shoulder=\"difference\", elbow={type=\"filtered\", bandwidth=300.0}}",
        ]),
    );
    let filtered = Differentiator::Filtered { bandwidth };
    let mut oracle = DifferentiatorState::at_rest(rows[0].joints[1].q_meas);
    let mut differs = 0;
    for (k, row) in rows.iter().enumerate() {
        let [a, b] = [row.joints[0], row.joints[1]];
        // The shoulder: the encoder's backward difference, to the bit (0 at the first sample).
        let expected = match k {
            0 => 0.0,
            _ => (a.q_meas - rows[k - 1].joints[0].q_meas) / period,
        };
        assert_eq!(a.qd_meas.to_bits(), expected.to_bits(), "shoulder, row {k}");
        // The elbow: the filtered differentiator's recursion on its own encoder.
        let expected = filtered.step(&mut oracle, b.q_meas, period);
        assert_eq!(b.qd_meas.to_bits(), expected.to_bits(), "elbow, row {k}");
        if k > 0 {
            let difference = (b.q_meas - rows[k - 1].joints[1].q_meas) / period;
            differs += usize::from(b.qd_meas != difference);
        }
    }
    // The elbow's encoder moves: its filter is not the plain difference.
    assert!(differs > rows.len() / 2, "{differs} of {}", rows.len());
}

#[test]
fn a_joint_left_out_of_a_velocity_table_keeps_its_velocity_sensor() {
    let rows = rows(
        PLANAR,
        &planar(&["sensors.velocity={elbow=\"difference\"}"]),
    );
    // No encoder and no noise on the shoulder: its sensor reads the true q̇.
    assert!(rows.iter().all(|r| r.joints[0].qd_meas == r.joints[0].qd));
    assert!(rows
        .iter()
        .skip(1)
        .any(|r| r.joints[1].qd_meas != r.joints[1].qd));
}

#[test]
fn each_joint_has_its_own_position_noise() {
    let sigma = 1e-4;
    let rows = rows(
        PLANAR,
        &planar(&["duration=5.0", "sensors.position_noise={shoulder=1e-4}"]),
    );
    // The elbow has no noise (σ = 0 draws nothing): it reads its q exactly.
    assert!(rows.iter().all(|r| r.joints[1].q_meas == r.joints[1].q));
    // The shoulder's: 5000 samples estimate σ within ±5 % far beyond 99.9 %.
    let n = rows.len() as f64;
    let rms = (rows
        .iter()
        .map(|r| (r.joints[0].q_meas - r.joints[0].q).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    assert!((rms / sigma - 1.0).abs() < 0.05, "σ = {rms:e}");
}

/// Bit patterns of every measured and commanded value of a run.
fn fingerprint(rows: &[Row]) -> Vec<[u64; 5]> {
    rows.iter()
        .flat_map(|r| {
            r.joints
                .iter()
                .map(|j| [j.q_meas, j.qd_meas, j.qdd_meas, j.tau, j.q].map(f64::to_bits))
        })
        .collect()
}

#[test]
fn a_table_with_one_value_for_every_joint_runs_bit_for_bit_as_the_global_value() {
    // Noise on every channel, so any change in the order of the draws would show.
    let global = planar(&[
        "controller.variant=td-direct",
        "sensors.seed=11",
        "sensors.position_noise=1e-5",
        "sensors.velocity_noise=1e-3",
        "sensors.acceleration_noise=0.05",
        "sensors.accelerometer_bias=0.01",
        "sensors.encoder_resolution=262144",
    ]);
    let tables = planar(&[
        "controller.variant=td-direct",
        "sensors.seed=11",
        "sensors.position_noise={shoulder=1e-5, elbow=1e-5}",
        "sensors.velocity_noise={shoulder=1e-3, elbow=1e-3}",
        "sensors.acceleration_noise={shoulder=0.05, elbow=0.05}",
        "sensors.accelerometer_bias={shoulder=0.01, elbow=0.01}",
        "sensors.encoder_resolution={shoulder=262144, elbow=262144}",
        "sensors.velocity={shoulder=\"measured\", elbow=\"measured\"}",
        "sensors.acceleration={shoulder=\"accelerometer\", elbow=\"accelerometer\"}",
    ]);
    assert_eq!(
        fingerprint(&rows(PLANAR, &global)),
        fingerprint(&rows(PLANAR, &tables))
    );
    // The same with both joints differentiated.
    let filtered = "{type=\"filtered\", bandwidth=200.0}";
    let mut global_d = global.clone();
    global_d.push(format!("sensors.velocity={filtered}"));
    global_d.push("sensors.acceleration=\"difference\"".into());
    let mut tables_d = global.clone();
    tables_d.push(format!(
        "sensors.velocity={{shoulder={filtered}, elbow={filtered}}}"
    ));
    tables_d.push("sensors.acceleration={shoulder=\"difference\", elbow=\"difference\"}".into());
    assert_eq!(
        fingerprint(&rows(PLANAR, &global_d)),
        fingerprint(&rows(PLANAR, &tables_d))
    );
}

const PANDA_JOINTS: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];

/// `{panda_joint1 = value, ...}` with `value` for every joint but those in `except`.
fn panda_table(value: &str, except: &[(&str, &str)]) -> String {
    let entries: Vec<String> = PANDA_JOINTS
        .iter()
        .map(|j| {
            let v = except
                .iter()
                .find(|(name, _)| name == j)
                .map_or(value, |(_, v)| v);
            format!("{j}={v}")
        })
        .collect();
    format!("{{{}}}", entries.join(", "))
}

fn report(overrides: &[String]) -> analysis::Report {
    let loaded = scene::load(&scene_file(PANDA), overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, _) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    analysis::analyze(&experiment, 2)
}

fn json(report: &analysis::Report) -> String {
    serde_json::to_string(report).unwrap()
}

#[test]
fn the_analysis_of_a_table_with_one_value_for_every_joint_is_that_of_the_global_value() {
    let global = strings(&[
        "sensors.velocity={type=\"filtered\", bandwidth=400.0}",
        "sensors.position_noise=1e-6",
        "sensors.velocity_noise=1e-4",
        "sensors.acceleration_noise=1e-2",
    ]);
    let tables = vec![
        format!(
            "sensors.velocity={}",
            panda_table("{type=\"filtered\", bandwidth=400.0}", &[])
        ),
        format!("sensors.position_noise={}", panda_table("1e-6", &[])),
        format!("sensors.velocity_noise={}", panda_table("1e-4", &[])),
        format!("sensors.acceleration_noise={}", panda_table("1e-2", &[])),
    ];
    let a = report(&global);
    assert!(!a.noise.is_empty() && !a.configurations.is_empty());
    assert_eq!(json(&a), json(&report(&tables)));
}

/// Per joint, the predicted torque noise of `changed` over that of `base`.
fn torque_ratios(base: &analysis::Report, changed: &analysis::Report) -> Vec<f64> {
    PANDA_JOINTS
        .iter()
        .map(|j| changed.noise[*j].torque_rms / base.noise[*j].torque_rms)
        .collect()
}

#[test]
fn the_analysis_predicts_each_joints_noise_from_its_own_sensors() {
    // Position noise alone (no encoders), 10× on joint 3: joint 3's predicted torque noise
    // grows by far the most (10× on its own; the others feel it only through the coupling).
    let no_encoders = "sensors.encoder_resolution={}".to_string();
    let global = report(&[no_encoders.clone(), "sensors.position_noise=1e-6".into()]);
    let noisier = report(&[
        no_encoders,
        format!(
            "sensors.position_noise={}",
            panda_table("1e-6", &[("panda_joint3", "1e-5")])
        ),
    ]);
    let ratios = torque_ratios(&global, &noisier);
    assert!(ratios[2] > 5.0, "{ratios:?}");
    for (i, r) in ratios.iter().enumerate().filter(|(i, _)| *i != 2) {
        assert!(
            *r >= 1.0 - 1e-9 && *r < 0.5 * ratios[2],
            "joint {i}: {ratios:?}"
        );
    }
    // Joint 1's q̇ through a 100 rad/s filter instead of the scene's difference: its encoder
    // noise reaches its torque attenuated, and it alone changes much.
    let difference = report(&[]);
    let filtered = report(&[format!(
        "sensors.velocity={}",
        panda_table(
            "\"difference\"",
            &[("panda_joint1", "{type=\"filtered\", bandwidth=100.0}")]
        )
    )]);
    let ratios = torque_ratios(&difference, &filtered);
    assert!(ratios[0] < 0.5, "{ratios:?}");
    for (i, r) in ratios.iter().enumerate().skip(1) {
        assert!(
            (r - 1.0).abs() < 0.5 * (1.0 - ratios[0]),
            "joint {i}: {ratios:?}"
        );
    }
}

fn velocity_spec(overrides: &[&str]) -> Result<PerJointDerivative, String> {
    scene::load(&scene_file(PLANAR), &strings(overrides))
        .map(|s| s.scene.sensors.velocity)
        .map_err(|e| e.to_string())
}

#[test]
fn a_table_with_type_and_bandwidth_is_the_filtered_form_and_any_other_is_by_joint() {
    let all = velocity_spec(&["sensors.velocity={type=\"filtered\", bandwidth=300.0}"]).unwrap();
    assert!(matches!(
        all,
        PerJointDerivative::All(DerivativeSpec::Filtered(f)) if f.bandwidth == 300.0
    ));
    let each =
        velocity_spec(&["sensors.velocity={elbow={type=\"filtered\", bandwidth=30.0}}"]).unwrap();
    let PerJointDerivative::Each(table) = each else {
        panic!("{each:?}")
    };
    assert!(matches!(table["elbow"], DerivativeSpec::Filtered(f) if f.bandwidth == 30.0));
    for (set, words) in [
        (
            "sensors.velocity={type=\"filtered\", elbow=\"difference\"}",
            &["sensors.velocity", "mixes", "`elbow`"][..],
        ),
        (
            "sensors.velocity={bandwidth=300.0, elbow=\"difference\"}",
            &["sensors.velocity", "mixes", "`bandwidth`", "`elbow`"],
        ),
        (
            "sensors.velocity={bandwidth=300.0}",
            &["sensors.velocity", "missing field `type`"],
        ),
        (
            "sensors.velocity={type=\"filtred\", bandwidth=300.0}",
            &["sensors.velocity", "filtred"],
        ),
        (
            "sensors.velocity={elbow=\"sometimes\"}",
            &["sensors.velocity.elbow", "must be a sensor"],
        ),
        (
            "sensors.velocity=\"sometimes\"",
            &["sensors.velocity", "`sometimes`"],
        ),
        ("sensors.velocity=3", &["sensors.velocity", "invalid type"]),
    ] {
        let error = velocity_spec(&[set]).expect_err(set);
        assert_eq!(error.lines().count(), 1, "{set}: {error}");
        for word in words {
            assert!(error.contains(word), "{set}: `{word}` missing in {error}");
        }
    }
}

#[test]
fn the_noise_free_sensors_keep_their_differentiators_and_bias() {
    let loaded = scene::load(
        &scene_file(PLANAR),
        &strings(&[
            "sensors.encoder_resolution={elbow=4096}",
            "sensors.position_noise={shoulder=1e-4}",
            "sensors.velocity={elbow=\"difference\"}",
            "sensors.accelerometer_bias={shoulder=0.5}",
            "sensors.acceleration_noise=0.1",
        ]),
    )
    .unwrap();
    let (experiment, _) = build(&loaded).unwrap();
    let s = &experiment.sensors;
    assert_eq!(s.position_noise, [1e-4, 0.0]);
    assert_eq!(s.velocity, [None, Some(Differentiator::Difference)]);
    assert_eq!(s.accelerometer_bias, [0.5, 0.0]);
    assert_eq!(s.acceleration_noise, [0.1, 0.1]);
    let clean = s.noise_free();
    assert_eq!(clean.quantum, [0.0, 0.0]);
    assert_eq!(clean.position_noise, [0.0, 0.0]);
    assert_eq!(clean.acceleration_noise, [0.0, 0.0]);
    assert_eq!(clean.velocity, s.velocity);
    assert_eq!(clean.accelerometer_bias, s.accelerometer_bias);
}
