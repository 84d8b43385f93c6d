//! Every new `[sensors]` field refuses values that mean nothing, naming the field.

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
        ("sensors.velocity=\"sometimes\"", "sensors.velocity"),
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
