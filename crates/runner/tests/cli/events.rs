//! The truth is exact between samples (issue 27, class 7): an event switches on a control
//! sample (one off the grid is refused, in the bad-input catalogue), so the trajectory's
//! `tau_ext` accounts for the whole impulse the plant received.

use crate::support::{scratch, tddob, text};

/// Σ (τ + τ_ext)·T over the rows of a run's trajectory and the final velocity of its joint `y`.
fn impulse_and_velocity(csv: &str, period: f64) -> (f64, f64) {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (tau, tau_ext, qd) = (column("tau.y"), column("tau_ext.y"), column("qd.y"));
    let mut impulse = 0.0;
    let mut velocity = 0.0;
    for line in lines {
        let row: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        impulse += (row[tau] + row[tau_ext]) * period;
        velocity = row[qd];
    }
    (impulse, velocity)
}

#[test]
fn a_step_on_a_free_mass_is_recorded_as_the_impulse_the_plant_received() {
    // A free 1 kg mass under no control (PD with zero gains holds nothing) and a 7 N step over
    // [1.0, 1.5) s: it gains 3.5 m/s, and the rows' τ_ext·T sum to 3.5 N·s. The linear plant
    // integrates exactly; Rapier's semi-implicit Euler adds F·dt/m per physics step, exact
    // for a constant force, so both agree with the record to rounding.
    for scene in [
        "scenes/paper/plant1-double-integrator.toml",
        "scenes/paper-rapier/plant1-double-integrator.toml",
    ] {
        let dir = scratch(&format!("impulse_{}", scene.len()));
        let o = tddob(&[
            "run",
            scene,
            "--no-recording",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "duration=2",
            "--set",
            "controller.variant=pd",
            "--set",
            "controller.kp=0",
            "--set",
            "controller.kd=0",
            "--set",
            "reference.y={type=\"hold\", value=0.0}",
            "--set",
            "disturbance=[{type=\"step\", joint=\"y\", value=7.0, start=1.0, end=1.5}]",
            "--set",
            "metrics.windows={}",
        ]);
        assert!(o.status.success(), "{scene}: {:?}", text(&o));
        let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        let (impulse, velocity) = impulse_and_velocity(&csv, 0.01);
        assert!(
            (impulse - 3.5).abs() < 1e-12,
            "{scene}: recorded {impulse} N·s"
        );
        assert!(
            (velocity - impulse).abs() < 1e-9,
            "{scene}: the mass gained {velocity} m/s, the record says {impulse} N·s"
        );
    }
}
