//! Every `[sensors]` field refuses values that mean nothing, naming the field (and the joint,
//! in a table by joint name).

use std::path::Path;

use tddob_lab::{build, scene};

#[test]
fn bad_sensor_values_are_errors_that_name_the_field() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/arms/panda-payload.toml");
    let cases = [
        (
            "sensors.encoder_resolution=0",
            "sensors.encoder_resolution: counts",
        ),
        (
            "sensors.encoder_resolution=-4096",
            "sensors.encoder_resolution",
        ),
        (
            "sensors.encoder_resolution=nan",
            "sensors.encoder_resolution",
        ),
        (
            "sensors.encoder_resolution={panda_joint1=0.5}",
            "sensors.encoder_resolution",
        ),
        ("sensors.encoder_resolution={elbow=4096}", "elbow"),
        ("sensors.velocity=\"accelerometer\"", "sensors.velocity"),
        (
            "sensors.velocity=\"sometimes\"",
            "sensors.velocity: `sometimes`",
        ),
        ("sensors.acceleration=\"measured\"", "sensors.acceleration"),
        (
            "sensors.velocity={type=\"filtered\", bandwidth=0}",
            "sensors.velocity.bandwidth",
        ),
        (
            "sensors.velocity={type=\"filtered\", bandwidth=-5}",
            "sensors.velocity.bandwidth",
        ),
        (
            "sensors.acceleration={type=\"filtered\", bandwidth=nan}",
            "sensors.acceleration",
        ),
        (
            "sensors.acceleration={type=\"filtered\", bandwidth=1e9}",
            "Nyquist",
        ),
        ("sensors.velocity={type=\"filtered\"}", "sensors.velocity"),
        (
            "sensors.measurement_delay=1000",
            "sensors.measurement_delay",
        ),
        ("sensors.measurement_delay=-1", "sensors.measurement_delay"),
        (
            "sensors.accelerometer_bias=inf",
            "sensors.accelerometer_bias",
        ),
        (
            "sensors.accelerometer_bias=nan",
            "sensors.accelerometer_bias",
        ),
        // The per-joint tables name the joint.
        (
            "sensors.velocity={panda_joint2={type=\"filtered\", bandwidth=0}}",
            "sensors.velocity.panda_joint2.bandwidth: must be finite and > 0",
        ),
        (
            "sensors.velocity={panda_joint2={type=\"filtered\", bandwidth=-5}}",
            "sensors.velocity.panda_joint2.bandwidth",
        ),
        (
            "sensors.velocity={panda_joint2={type=\"filtered\", bandwidth=nan}}",
            "sensors.velocity.panda_joint2.bandwidth: must be a number, got NaN",
        ),
        (
            "sensors.acceleration={panda_joint3={type=\"filtered\", bandwidth=1e9}}",
            "sensors.acceleration.panda_joint3.bandwidth",
        ),
        (
            "sensors.acceleration={panda_joint3=\"measured\"}",
            "sensors.acceleration.panda_joint3: `measured` is not a source of sensors.acceleration",
        ),
        (
            "sensors.velocity={panda_joint1=\"accelerometer\"}",
            "sensors.velocity.panda_joint1: `accelerometer` is not a source of sensors.velocity",
        ),
        (
            "sensors.velocity={panda_joint1=\"sometimes\"}",
            "sensors.velocity.panda_joint1: must be a sensor",
        ),
        (
            "sensors.velocity={elbow=\"difference\"}",
            "sensors.velocity.elbow: unknown joint `elbow`",
        ),
        (
            "sensors.velocity={type=\"filtered\", panda_joint1=\"difference\"}",
            "sensors.velocity: mixes",
        ),
        (
            "sensors.position_noise={panda_joint2=-1}",
            "sensors.position_noise.panda_joint2: must be finite and >= 0",
        ),
        (
            "sensors.velocity_noise={panda_joint2=nan}",
            "sensors.velocity_noise.panda_joint2: must be a number, got NaN",
        ),
        (
            "sensors.acceleration_noise={elbow=0.1}",
            "sensors.acceleration_noise.elbow: unknown joint `elbow`",
        ),
        (
            "sensors.position_noise={panda_joint2=\"loud\"}",
            "sensors.position_noise",
        ),
        (
            "sensors.accelerometer_bias={panda_joint4=inf}",
            "sensors.accelerometer_bias.panda_joint4: must be finite",
        ),
        (
            "sensors.accelerometer_bias={wrist=0.1}",
            "sensors.accelerometer_bias.wrist: unknown joint `wrist`",
        ),
    ];
    for (set, field) in cases {
        let error = scene::load(&path, &[set.to_string()])
            .and_then(|loaded| build(&loaded).map(|_| ()))
            .expect_err(set)
            .to_string();
        assert!(error.contains(field), "{set}: {error}");
        assert!(error.contains("panda-payload.toml"), "{set}: {error}");
        assert_eq!(error.lines().count(), 1, "{set}: {error}");
        assert!(
            !error.contains("untagged") && !error.contains("DerivativeSpec"),
            "{set}: {error}"
        );
    }
}

#[test]
fn an_encoder_table_quantizes_the_joints_it_names_and_no_other() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/arms/panda-payload.toml");
    let loaded = scene::load(
        &path,
        &["sensors.encoder_resolution={panda_joint1=4096}".into()],
    )
    .unwrap();
    let (experiment, _) = build(&loaded).unwrap();
    let q = &experiment.sensors.quantum;
    assert!(
        (q[0] - std::f64::consts::TAU / 4096.0).abs() < 1e-18,
        "{q:?}"
    );
    assert!(q[1..].iter().all(|d| *d == 0.0), "{q:?}");
}

#[test]
fn a_per_joint_sensor_table_sets_its_joints_and_leaves_the_others_at_the_default() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/arms/panda-payload.toml");
    let loaded = scene::load(
        &path,
        &[
            "sensors.accelerometer_bias={panda_joint4=-0.3}".into(),
            "sensors.velocity_noise={panda_joint7=0.002}".into(),
            "sensors.acceleration={panda_joint5={type=\"filtered\", bandwidth=200.0}}".into(),
        ],
    )
    .unwrap();
    let (experiment, _) = build(&loaded).unwrap();
    let s = &experiment.sensors;
    // A negative bias is a bias.
    assert_eq!(s.accelerometer_bias, [0.0, 0.0, 0.0, -0.3, 0.0, 0.0, 0.0]);
    assert_eq!(s.velocity_noise, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.002]);
    let filtered = Some(tddob_control::Differentiator::Filtered { bandwidth: 200.0 });
    for (i, d) in s.acceleration.iter().enumerate() {
        assert_eq!(*d, if i == 4 { filtered } else { None }, "joint {i}");
    }
    assert!(s.velocity.iter().all(Option::is_none));
    // Only td-direct reads q̈: a joint's accelerometer setting is reported unused.
    assert!(
        experiment
            .warnings
            .iter()
            .any(|w| w.starts_with("sensors.acceleration: only `td-direct`")),
        "{:?}",
        experiment.warnings
    );
}

#[test]
fn a_sensor_noise_no_sensor_has_is_reported_unused_for_its_joint_only() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/arms/panda-payload.toml");
    let loaded = scene::load(
        &path,
        &[
            "sensors.velocity={panda_joint2=\"difference\"}".into(),
            "sensors.velocity_noise=0.001".into(),
            "sensors.acceleration={panda_joint3=\"difference\"}".into(),
            "sensors.accelerometer_bias={panda_joint3=0.1, panda_joint4=0.1}".into(),
        ],
    )
    .unwrap();
    let (experiment, _) = build(&loaded).unwrap();
    let unused: Vec<&String> = experiment
        .warnings
        .iter()
        .filter(|w| w.contains("unused") && w.contains("differentiated"))
        .collect();
    // Joint 2 differentiates its encoder: its velocity noise has no sensor; the other joints'
    // velocity sensors do. Joint 3 differentiates q̇: its bias has no accelerometer; joint 4's
    // accelerometer has.
    assert_eq!(unused.len(), 2, "{unused:?}");
    assert!(unused[0].starts_with("sensors.velocity_noise: joint `panda_joint2`"));
    assert!(unused[1].starts_with("sensors.acceleration_noise: joint `panda_joint3`"));
}
