//! Ctrl-C ends a run or a sweep at the next sample with its outputs written; each test waits
//! on the run's own progress before it interrupts.

#[path = "binary.rs"]
#[allow(dead_code)] // shared by the CLI test files
mod binary;

use std::process::{Command, Stdio};

use binary::{root, scratch};

#[test]
fn ctrl_c_leaves_a_readable_recording_and_trajectory() {
    // The run stages its folder beside `dir`, so both live in a scratch folder of their own.
    let dir = scratch("interrupt").join("run");
    let child = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args([
            "run",
            "scenes/paper-rapier/plant2-damped.toml",
            "--set",
            "duration=1000",
            "--out",
            dir.to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once rows reach the file (the writer's first block), interrupt as a terminal would.
    binary::wait_for_file(dir.parent().unwrap(), "trajectory.csv", 70_000);
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!(rows > 10, "{rows} rows");
    assert!(
        csv.lines().last().unwrap().split(',').count() == 14,
        "last row is complete"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["interrupted_at"].as_f64().unwrap() > 0.0);
    let entities =
        tddob::recording::entity_paths(&dir.join("recording.rrd")).expect("readable recording");
    assert!(entities.contains("/tracking/y/q"), "{entities:?}");
}

#[test]
fn ctrl_c_in_a_sweep_writes_the_summary_of_the_runs_that_finished() {
    let dir = scratch("sweep_interrupt");
    let child = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args([
            "sweep",
            "scenes/paper-rapier/plant2-damped.toml",
            "--grid",
            "controller.kp=10,20,30,40,50,60,70,80",
            "--set",
            "duration=10",
            "-j",
            "1",
            "--out",
            dir.join("sweep").to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first run has finished (its metrics written), interrupt.
    binary::wait_for_file(&dir, "metrics.json", 1);
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["sweep"]["interrupted"], true);
    let runs = summary["runs"].as_array().unwrap().len();
    assert!(runs < 8, "{runs} runs finished");
    let csv = std::fs::read_to_string(dir.join("sweep/summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), runs + 1);
}
