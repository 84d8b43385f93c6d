//! The analysis sees the sensors: the RMS torque noise it predicts for an encoder (its
//! quantization as white noise of variance Δ²/12) through the encoder's differentiators and
//! the TD-DOB equals what the simulation makes of the same sensors.

use std::path::{Path, PathBuf};

use tddob_lab::{analysis, build, run, scene, Error, Row, RowSink};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

struct Torques(Vec<Vec<f64>>);

impl RowSink for Torques {
    fn record(&mut self, row: &Row) -> Result<(), Error> {
        self.0.push(row.joints.iter().map(|j| j.tau).collect());
        Ok(())
    }
}

fn torques(relative: &str, overrides: &[String]) -> Vec<Vec<f64>> {
    let loaded = scene::load(&scene_file(relative), overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, mut plant) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let mut sink = Torques(Vec::new());
    let outcome = run(&experiment, plant.as_mut(), &mut [&mut sink]).unwrap();
    assert!(outcome.divergence.is_none(), "{overrides:?}: {outcome:?}");
    sink.0
}

fn predicted(relative: &str, overrides: &[String], joint: &str) -> f64 {
    let loaded = scene::load(&scene_file(relative), overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, _) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    analysis::analyze(&experiment, 0).noise[joint].torque_rms
}

/// RMS over `from..` of the torque difference between the run with the sensors and the run
/// without them: the torque noise the sensors cause.
fn simulated(relative: &str, base: &[String], sensors: &[String], joint: usize, from: f64) -> f64 {
    let clean = torques(relative, base);
    let all: Vec<String> = base.iter().chain(sensors).cloned().collect();
    let noisy = torques(relative, &all);
    let start = (from * clean.len() as f64) as usize;
    let d: Vec<f64> = clean[start..]
        .iter()
        .zip(&noisy[start..])
        .map(|(a, b)| b[joint] - a[joint])
        .collect();
    (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt()
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn plant2_torque_noise_from_an_encoder_is_as_predicted() {
    // The paper's plant 2 under the delayed TD-DOB, q̇ the encoder's backward difference, a
    // sine reference so the joint crosses many quanta per sample (the white-noise model of
    // quantization), 60 s at T = 10 ms.
    let plant2 = "scenes/paper/plant2-damped.toml";
    for q_filter in [
        "{type=\"identity\"}",
        "{type=\"low-pass\", order=1, bandwidth=30.0}",
    ] {
        let base = strings(&[
            "controller.variant=td-delayed",
            "controller.switch_on_time=0",
            &format!("controller.q_filter={q_filter}"),
            "reference.y={type=\"sine\", amplitude=0.5, frequency=0.37}",
            "duration=60",
            "metrics.windows={}",
            "sensors.velocity=\"difference\"",
        ]);
        for counts in [4096.0, 16384.0, 65536.0] {
            let sensors = strings(&[&format!("sensors.encoder_resolution={counts}")]);
            let all: Vec<String> = base.iter().chain(&sensors).cloned().collect();
            let expected = predicted(plant2, &all, "y");
            let got = simulated(plant2, &base, &sensors, 0, 0.2);
            let ratio = got / expected;
            assert!(
                (ratio - 1.0).abs() < 0.10,
                "Q {q_filter}, {counts} counts/m: simulated {got:.4e} N vs predicted {expected:.4e} N"
            );
        }
    }
}

#[test]
fn a_panda_joint_torque_noise_from_an_encoder_is_as_predicted() {
    // Joint 1 of the Panda payload scene (it sweeps, the others hold), q̇ from its encoder's
    // difference, 2¹⁶ and 2¹⁸ counts per revolution, payload left out. The analysis takes the
    // joint as a single loop on the inertia it feels with the other joints free, 1/(M⁻¹)₁₁;
    // the rest of the coupling it leaves out (measured within 7 %).
    let panda = "scenes/arms/panda-payload.toml";
    let base = strings(&[
        "payload=[]",
        "duration=5",
        "sensors.velocity=\"difference\"",
    ]);
    for counts in [65536.0, 262144.0] {
        let sensors = strings(&[&format!(
            "sensors.encoder_resolution={{panda_joint1={counts}, panda_joint2=1e12, panda_joint3=1e12, panda_joint4=1e12, panda_joint5=1e12, panda_joint6=1e12, panda_joint7=1e12}}"
        )]);
        let all: Vec<String> = base.iter().chain(&sensors).cloned().collect();
        let expected = predicted(panda, &all, "panda_joint1");
        let got = simulated(panda, &base, &sensors, 0, 0.1);
        assert!(
            (got / expected - 1.0).abs() < 0.10,
            "{counts} counts/rev: simulated {got:.4e} N·m vs predicted {expected:.4e} N·m"
        );
    }
}
