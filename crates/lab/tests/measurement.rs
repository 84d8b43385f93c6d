//! Controllers and estimators see only what the sensors report: the plant's true state can
//! move while the measurement stays the same, and the torque does not move with it.

use std::path::{Path, PathBuf};

use tddob_lab::{build, scene, step, RunState};

fn scene_file(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(relative)
}

/// Steps two identical builds of the Panda payload scene for 50 samples under position noise,
/// then moves plant B's true q by 0.05 rad on every joint (velocities kept) while both runs
/// keep the same measurement, and steps both once more. Returns the two last rows and the two
/// next measurements.
fn perturbed(variant: &str) -> [(tddob_lab::Row, Vec<f64>); 2] {
    let overrides = [
        format!("controller.variant={variant}"),
        "sensors.position_noise=1e-4".to_string(),
        "sensors.velocity_noise=1e-3".to_string(),
    ];
    let loaded = scene::load(&scene_file("scenes/arms/panda-payload.toml"), &overrides)
        .unwrap_or_else(|e| panic!("{e}"));
    let runs = [(); 2].map(|_| {
        let (experiment, mut plant) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
        let mut state = RunState::new(&experiment, plant.as_ref());
        for _ in 0..50 {
            step(&experiment, &mut state, plant.as_mut());
        }
        (experiment, plant, state)
    });
    let [(ea, mut pa, mut sa), (eb, mut pb, mut sb)] = runs;
    assert_eq!(
        sa.measurement, sb.measurement,
        "two builds of one scene agree"
    );
    let arm = pb.arm_mut().expect("an arm");
    let q: Vec<f64> = arm.positions().iter().map(|q| q + 0.05).collect();
    let qd = arm.velocities();
    arm.set_state(&q, &qd);
    let ra = step(&ea, &mut sa, pa.as_mut()).clone();
    let rb = step(&eb, &mut sb, pb.as_mut()).clone();
    [
        (ra, sa.measurement.positions()),
        (rb, sb.measurement.positions()),
    ]
}

#[test]
fn model_based_controllers_under_position_noise_see_only_the_measured_q() {
    for variant in ["pd-gravity", "computed-torque", "td-delayed"] {
        let [(a, next_a), (b, next_b)] = perturbed(variant);
        for (ja, jb) in a.joints.iter().zip(&b.joints) {
            // Same measurement in, same torque and estimates out, bit for bit.
            assert_eq!(
                ja.tau_commanded.to_bits(),
                jb.tau_commanded.to_bits(),
                "{variant}"
            );
            assert_eq!(ja.d_hat.to_bits(), jb.d_hat.to_bits(), "{variant}");
            assert_eq!(
                ja.tau_ext_hat.to_bits(),
                jb.tau_ext_hat.to_bits(),
                "{variant}"
            );
        }
        // The perturbation is real: the next measurement shows the moved plant.
        let moved = next_a
            .iter()
            .zip(&next_b)
            .all(|(qa, qb)| (qb - qa - 0.05).abs() < 0.01);
        assert!(moved, "{variant}: {next_a:?} vs {next_b:?}");
    }
}

#[test]
fn a_model_based_torque_moves_with_the_measured_q() {
    // The check above can fail: g(q) at a q 0.05 rad away is a different torque.
    let loaded = scene::load(
        &scene_file("scenes/arms/panda-payload.toml"),
        &["controller.variant=pd-gravity".to_string()],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let (experiment, mut plant) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let state = RunState::new(&experiment, plant.as_ref());
    let mut shifted = state.clone();
    for s in &mut shifted.measurement.joints {
        s.position += 0.05;
    }
    let (mut a, mut b) = (state, shifted);
    let ra = step(&experiment, &mut a, plant.as_mut());
    let (_, mut plant_b) = build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let rb = step(&experiment, &mut b, plant_b.as_mut());
    let moved = ra
        .joints
        .iter()
        .zip(&rb.joints)
        .map(|(x, y)| (x.tau - y.tau).abs())
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "max |Δτ| = {moved} N·m");
}
