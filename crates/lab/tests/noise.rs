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

impl RowSink<Error> for Torques {
    fn record(&mut self, row: &Row) -> Result<(), Error> {
        self.0.push(row.joints.iter().map(|j| j.tau).collect());
        Ok(())
    }
}

fn torques(relative: &str, overrides: &[String]) -> Vec<Vec<f64>> {
    let loaded = scene::load(&scene_file(relative), overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, mut plant) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let mut sink = Torques(Vec::new());
    let outcome = run(
        &experiment,
        plant.as_mut(),
        None,
        &mut [&mut sink],
        &Default::default(),
    )
    .unwrap();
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
    simulated_joints(relative, base, sensors, from)[joint]
}

/// [`simulated`] for every joint.
fn simulated_joints(relative: &str, base: &[String], sensors: &[String], from: f64) -> Vec<f64> {
    let clean = torques(relative, base);
    let all = combined(base, sensors);
    let noisy = torques(relative, &all);
    let start = (from * clean.len() as f64) as usize;
    (0..clean[0].len())
        .map(|joint| {
            let d: Vec<f64> = clean[start..]
                .iter()
                .zip(&noisy[start..])
                .map(|(a, b)| b[joint] - a[joint])
                .collect();
            (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt()
        })
        .collect()
}

/// Every joint's predicted torque noise, in joint order.
fn predicted_joints(relative: &str, overrides: &[String]) -> Vec<f64> {
    let loaded = scene::load(&scene_file(relative), overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, _) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let noise = analysis::analyze(&experiment, 0).noise;
    experiment
        .joints
        .iter()
        .map(|j| noise[j].torque_rms)
        .collect()
}

/// Predicted against simulated torque noise of every joint, within `tolerance` (relative).
fn assert_every_joint(relative: &str, base: &[String], sensors: &[String], tolerance: f64) {
    let all = combined(base, sensors);
    let expected = predicted_joints(relative, &all);
    let got = simulated_joints(relative, base, sensors, 0.1);
    let table: Vec<String> = (0..got.len())
        .map(|j| {
            format!(
                "joint {}: simulated {:.4e} N·m, predicted {:.4e} N·m ({:+.1} %)",
                j + 1,
                got[j],
                expected[j],
                100.0 * (got[j] / expected[j] - 1.0)
            )
        })
        .collect();
    for j in 0..got.len() {
        assert!(
            expected[j] > 0.0 && (got[j] / expected[j] - 1.0).abs() < tolerance,
            "{sensors:?}:\n{}",
            table.join("\n")
        );
    }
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
            let all = combined(&base, &sensors);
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
    // difference, 2¹⁶ and 2¹⁸ counts per revolution, payload left out, the other joints'
    // encoders exact, Q = 1. The analysis couples the joints through M(q0)⁻¹: it predicts 3 % over
    // the simulation at both resolutions (joint 1 alone on 1/(M⁻¹)₁₁: 7 % below).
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
        let all = combined(&base, &sensors);
        let expected = predicted(panda, &all, "panda_joint1");
        let got = simulated(panda, &base, &sensors, 0, 0.1);
        assert!(
            (got / expected - 1.0).abs() < 0.10,
            "{counts} counts/rev: simulated {got:.4e} N·m vs predicted {expected:.4e} N·m"
        );
    }
}

/// The Panda encoder scene without its payload, on exact sensors: what the noisy runs are
/// paired with.
const PANDA: &str = "scenes/arms/panda-encoder.toml";

/// The scene's overrides, `extra` replacing a default of the same key (a scene takes each key
/// once).
fn panda(extra: &[&str]) -> Vec<String> {
    combined(
        &strings(&["payload=[]", "sensors.encoder_resolution={}"]),
        &strings(extra),
    )
}

/// `base` then `extra`, an entry of `extra` replacing the entry of `base` with its key (a
/// scene takes each key once).
fn combined(base: &[String], extra: &[String]) -> Vec<String> {
    let key = |o: &str| o.split_once('=').map_or(o, |(k, _)| k).to_string();
    base.iter()
        .filter(|b| extra.iter().all(|e| key(e) != key(b)))
        .chain(extra)
        .cloned()
        .collect()
}

/// Each of joints 2–7 sweeping ±0.2 rad about q0, at frequencies apart from joint 1's.
fn sweeping() -> Vec<String> {
    [
        (2, -0.785, 0.23),
        (3, 0.0, 0.29),
        (4, -2.356, 0.31),
        (5, 0.0, 0.37),
        (6, 1.571, 0.41),
        (7, 0.785, 0.43),
    ]
    .iter()
    .map(|(j, offset, f)| {
        format!(
            "reference.panda_joint{j}={{type=\"sine\", offset={offset}, amplitude=0.2, \
             frequency={f}}}"
        )
    })
    .collect()
}

#[test]
fn every_panda_joint_torque_noise_from_encoders_is_as_predicted() {
    // The Panda encoder scene (2¹⁸ counts on every joint, q̇ and the TD-DOB's q̈ differences,
    // Q at 100 rad/s), every joint sweeping so that each encoder crosses many counts per
    // sample: its quantization is then the white noise of variance Δ²/12 the analysis takes.
    // Measured within 2.3 % on all seven joints (the isolated single-joint loops: within 4 %;
    // at Q = 100 rad/s the coupling is small, the next two tests are where it shows). Left as
    // the scene has them, joints 2–7 hold still and their encoders dwell on a count or two: the
    // quantization error then is no white noise and the simulated noise is 2.0, 1.6, 1.1, 1.4,
    // 1.3 and 1.5 times the prediction on joints 2–7 (joint 1, sweeping, within 1 %); white
    // noise of the same variance on the held arm matches within 2.3 % (the next test).
    let mut base = panda(&[]);
    base.extend(sweeping());
    let sensors = strings(&["sensors.encoder_resolution=262144"]);
    // 4 500 samples leave a sample RMS a standard error of about 1 %.
    assert_every_joint(PANDA, &base, &sensors, 0.05);
}

#[test]
fn the_panda_joints_torque_noise_with_q_1_is_their_coupled_loop() {
    // The held arm (joint 1 sweeps, which leaves M unchanged), white position noise of an
    // 18-bit encoder's quantization (σ = Δ/√12) on every joint, and Q = 1: the TD-DOB passes
    // every joint's whole noise band, and a joint's torque noise accelerates the others, whose
    // encoders and observers see it. Measured within 3.3 % on all seven joints; each joint
    // alone on 1/(M⁻¹)ᵢᵢ comes out 18 % (joint 3) to 5.3× (joint 6) low.
    let base = panda(&["controller.q_filter={type=\"identity\"}"]);
    let sensors = strings(&["sensors.position_noise=6.9192e-6"]);
    assert_every_joint(PANDA, &base, &sensors, 0.05);
}

#[test]
fn one_panda_joint_sensor_noise_reaches_every_other_joint_as_predicted() {
    // Noise on one joint's encoder only (the held arm, Q at 100 rad/s): the others' torque
    // noise is that joint's torque reaching them through M⁻¹ and their loops' response to it,
    // from 1/15 down to 1/20 000 of the noisy joint's own. Measured within 1.5 % on every joint;
    // the isolated single-joint loops predict nothing there.
    let base = panda(&[]);
    for joint in [2, 4] {
        let sensors = strings(&[&format!(
            "sensors.position_noise={{panda_joint{joint}=2.8e-5}}"
        )]);
        assert_every_joint(PANDA, &base, &sensors, 0.05);
    }
}
