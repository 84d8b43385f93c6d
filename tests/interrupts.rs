//! Ctrl-C and SIGTERM end a run or a sweep at the next sample with its outputs written; each
//! test waits on the run's own progress before it signals.

#[path = "binary.rs"]
#[allow(dead_code)] // shared by the CLI test files
mod binary;

use binary::{ended, hidden_entries, scratch, send_signal, spawn_tddob, wait_for_file};

#[test]
fn ctrl_c_leaves_a_readable_recording_and_trajectory() {
    // The run stages its folder beside `dir`, so both live in a scratch folder of their own.
    let dir = scratch("interrupt").join("run");
    let child = spawn_tddob(&[
        "run",
        "scenes/paper-rapier/plant2-damped.toml",
        "--set",
        "duration=1000",
        "--out",
        dir.to_str().unwrap(),
    ]);
    // Once rows reach the file (the writer's first block), interrupt as a terminal would.
    wait_for_file(dir.parent().unwrap(), "trajectory.csv", 70_000);
    send_signal(&child, "INT");
    let (code, stderr) = ended(child);
    assert_eq!(code, Some(130), "{stderr}");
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

/// A sweep signalled (`INT`, `TERM`) once its first run has finished: it exits `code` with
/// the summary (JSON and CSV) of the runs that finished, marked interrupted, and no staging
/// folder left behind.
fn signal_in_a_sweep(signal: &str, code: i32) {
    let dir = scratch(&format!("sweep_interrupt_{signal}"));
    let child = spawn_tddob(&[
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
    ]);
    wait_for_file(&dir, "metrics.json", 1);
    send_signal(&child, signal);
    let (status, stderr) = ended(child);
    assert_eq!(status, Some(code), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["sweep"]["interrupted"], true);
    let runs = summary["runs"].as_array().unwrap().len();
    assert!((1..8).contains(&runs), "{runs} runs finished");
    // The message counts them (not a time: the sweep's runs stopped at several).
    assert!(
        stderr.contains(&format!("holds the {runs} of 8 runs that finished")),
        "{stderr}"
    );
    let csv = std::fs::read_to_string(dir.join("sweep/summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), runs + 1);
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
}

#[test]
fn ctrl_c_in_a_sweep_writes_the_summary_of_the_runs_that_finished() {
    signal_in_a_sweep("INT", 130);
}

#[test]
fn sigterm_in_a_sweep_writes_the_interrupted_summary_with_exit_code_143() {
    signal_in_a_sweep("TERM", 143);
}
