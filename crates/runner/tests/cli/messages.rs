//! Reliability, round 4 (issue 27), class 8: messages and exit codes tell the truth (the cases
//! that are data are in the bad-input catalogue): a run of tddob's inside a comparison is
//! tddob's, a closed stdout costs only the text, and a truncated `metrics.json` is said.

use crate::support::{refused, scratch, short_run, tddob, text, PLANT2};
use std::path::Path;
use std::process::{Command, Stdio};

/// `tddob compare` of plant 2 (1 s) under pd and td-delayed into `out`.
fn compare(out: &Path, recording: bool) -> std::process::Output {
    let mut args = vec![
        "compare",
        PLANT2,
        "--set",
        "duration=1",
        "--controllers",
        "pd,td-delayed",
        "--out",
        out.to_str().unwrap(),
    ];
    if !recording {
        args.push("--no-recording");
    }
    tddob(&args)
}

#[test]
fn a_run_put_into_a_comparison_is_tddobs_and_said_to_be() {
    let dir = scratch("r4_compare_run");
    let cmp = dir.join("CMP");
    assert!(compare(&cmp, false).status.success());
    // The run brings a recording.rrd the comparison's marker does not list; its own does.
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=1",
        "--out",
        cmp.join("pd").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = compare(&cmp, true);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(cmp.join("comparison.rrd").is_file());
    // A folder that tddob did not mark, holding a run: refused, and the run named as an
    // output of its own, not as a file tddob did not write.
    let other = dir.join("CMP2");
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=1",
        "--out",
        other.join("pd").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let o = compare(&other, false);
    refused(
        &o,
        &[
            "CMP2",
            "pd/ (an output of its own)",
            "no .tddob-output marker",
        ],
    );
    assert!(!text(&o).1.contains("did not write"), "{:?}", text(&o));
}

/// Runs `tddob args` with its stdout a pipe whose reader has gone (`| true`).
fn with_closed_stdout(args: &[&str]) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args(args)
        .current_dir(crate::support::root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_stdout_costs_the_text_never_the_files_or_the_exit_code() {
    let dir = scratch("r4_epipe");
    let junit = dir.join("r.xml");
    let baselines = dir.join("baselines");
    let out = dir.join("check");
    let check = |extra: &[&str]| {
        let mut args = vec![
            "check",
            PLANT2,
            "--baselines",
            baselines.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--junit",
            junit.to_str().unwrap(),
        ];
        args.extend(extra);
        with_closed_stdout(&args)
    };
    let o = check(&["--bless"]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(text(&o).1.is_empty(), "{:?}", text(&o));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains("failures=\"0\"") && xml.ends_with("</testsuites>\n"),
        "{xml}"
    );
    // A regression still exits 1, its report written.
    let path = baselines.join("plant2-damped.json");
    let mut baseline: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let moved = baseline["metrics"]
        .as_object_mut()
        .unwrap()
        .values_mut()
        .find(|v| v.as_f64().is_some_and(|x| x > 0.0))
        .unwrap();
    *moved = serde_json::json!(moved.as_f64().unwrap() * 2.0);
    std::fs::write(&path, baseline.to_string()).unwrap();
    let o = check(&[]);
    assert_eq!(o.status.code(), Some(1), "{:?}", text(&o));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.contains("failures=\"1\""), "{xml}");
    // Sibling: a sweep's summary, and its exit code 0.
    let sweep = dir.join("sweep");
    let o = with_closed_stdout(&[
        "sweep",
        PLANT2,
        "--grid",
        "controller.kp=10,20",
        "--out",
        sweep.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(sweep.join("summary.csv").is_file());
}

#[test]
fn a_truncated_metrics_file_is_refused_by_plot_naming_it() {
    let dir = scratch("r4_truncated_metrics");
    let run = dir.join("run");
    short_run(&run);
    let metrics = std::fs::read_to_string(run.join("metrics.json")).unwrap();
    std::fs::write(run.join("metrics.json"), &metrics[..metrics.len() / 2]).unwrap();
    let o = tddob(&["plot", run.to_str().unwrap()]);
    refused(&o, &["run/metrics.json", "not a run's metrics.json"]);
    assert!(!run.join("plot.svg").exists());
    // Sibling: a comparison whose first controller's metrics are truncated.
    let cmp = dir.join("cmp");
    assert!(compare(&cmp, false).status.success());
    let file = cmp.join("pd/metrics.json");
    let metrics = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&file, &metrics[..metrics.len() - 2]).unwrap();
    let o = tddob(&["plot", cmp.to_str().unwrap()]);
    refused(&o, &["pd/metrics.json", "not a run's metrics.json"]);
}
