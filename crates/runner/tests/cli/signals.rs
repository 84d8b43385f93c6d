//! Ctrl-C and SIGTERM end a run or a sweep at the next sample with its outputs written; each
//! test waits on the run's own progress before it signals.
//!
//! Reliability, round 3 (issue 21), class 6: SIGTERM ends a run exactly as Ctrl-C does (exit
//! 143 rather than 130), with its outputs and an interrupted summary; Ctrl-C is not ignored
//! during the analysis; an interrupted `check` exits 130. Each test waits on the command's
//! own progress before it signals.

use crate::support::{ended, hidden_entries, scratch, send_signal, spawn_tddob, wait_for_file};
use std::time::{Duration, Instant};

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

#[test]
fn sigterm_ends_a_run_as_ctrl_c_does_with_exit_code_143() {
    let dir = scratch("r3_sigterm_run");
    let out = dir.join("run");
    let child = spawn_tddob(&[
        "run",
        "scenes/paper-rapier/plant2-damped.toml",
        "--set",
        "duration=1000",
        "--out",
        out.to_str().unwrap(),
    ]);
    wait_for_file(&dir, "trajectory.csv", 70_000);
    send_signal(&child, "TERM");
    let (code, stderr) = ended(child);
    assert_eq!(code, Some(143), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("SIGTERM"),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.lines().count() > 10);
    let width = |line: &str| line.split(',').count();
    assert_eq!(
        width(csv.lines().last().unwrap()),
        width(csv.lines().next().unwrap()),
        "a whole last row"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["interrupted_at"].as_f64().unwrap() > 0.0);
    tddob::recording::entity_paths(&out.join("recording.rrd")).expect("a readable recording");
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
}

#[test]
fn ctrl_c_in_check_exits_130_after_the_table_of_what_finished() {
    let dir = scratch("r3_check_interrupt");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args([
            "check",
            "scenes/paper-rapier",
            "--bless",
            "--baselines",
            dir.join("b").to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
            "-j",
            "1",
        ])
        .current_dir(crate::support::root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first scene's run has written its metrics: the second is running.
    wait_for_file(&dir.join("out"), "metrics.json", 1);
    send_signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(!stderr.contains("FAILED"), "{stderr}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("blessed") && stdout.contains("passed"),
        "{stdout}"
    );
}

#[test]
fn ctrl_c_during_the_analysis_is_not_ignored() {
    // The analysis of 1000 configurations of a Panda with a 50-sample delay takes many
    // seconds; Ctrl-C ends it at once.
    let child = spawn_tddob(&[
        "analyze",
        "scenes/arms/panda-payload.toml",
        "--set",
        "sensors.actuation_delay=50",
        "--samples",
        "1000",
    ]);
    std::thread::sleep(Duration::from_millis(1500));
    let signalled = Instant::now();
    send_signal(&child, "INT");
    let (code, stderr) = ended(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        signalled.elapsed() < Duration::from_secs(3),
        "{:?}",
        signalled.elapsed()
    );
    // It wrote nothing (no --out), and says so rather than "outputs are written".
    assert!(
        stderr.contains("interrupted before any output was written"),
        "{stderr}"
    );
}

#[test]
fn an_interrupt_before_the_first_sample_still_writes_the_outputs() {
    // The pre-run analysis of a 50-sample delay on the Panda takes most of a second: the
    // signal lands in it (or just after), and the run ends at its first sample.
    let dir = scratch("r3_interrupt_early");
    let out = dir.join("run");
    let child = spawn_tddob(&[
        "run",
        "scenes/arms/panda-payload.toml",
        "--set",
        "sensors.actuation_delay=50",
        "--set",
        "duration=100",
        "--set",
        "payload=[]",
        "--out",
        out.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let signalled = Instant::now();
    send_signal(&child, "INT");
    let (code, stderr) = ended(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        signalled.elapsed() < Duration::from_secs(5),
        "{:?}",
        signalled.elapsed()
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["interrupted_at"].is_number(), "{metrics}");
    assert!(out.join("trajectory.csv").is_file() && out.join("recording.rrd").is_file());
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
}
