//! A run's output folder: a failed start destroys nothing, a viewer that is not there costs
//! a warning, resource bounds hold, and empty windows are null.

#[path = "binary.rs"]
#[allow(dead_code)] // shared by the CLI test files
mod binary;

use std::process::Command;

use binary::{root, scratch, snapshot, tddob, text};

const PLANT2: &str = "scenes/paper/plant2-damped.toml";
const PANDA: &str = "scenes/arms/panda-payload.toml";

#[test]
fn a_failed_start_leaves_the_previous_run_as_it_was_and_a_new_run_replaces_it_whole() {
    let dir = scratch("atomic");
    let out = dir.join("run");
    let out_arg = out.to_str().unwrap();
    let o = tddob(&["run", PLANT2, "--out", out_arg]);
    assert!(o.status.success(), "{:?}", text(&o));
    let before = snapshot(&out);
    assert!(before.iter().any(|(n, _)| n == "recording.rrd"));
    // A mistyped viewer URL, a bad override, an unwritable sibling: nothing is touched.
    for args in [
        vec![
            "run",
            PLANT2,
            "--out",
            out_arg,
            "--connect",
            "http//nowhere",
        ],
        vec![
            "run",
            PLANT2,
            "--out",
            out_arg,
            "--set",
            "controller.kp=nan",
        ],
        vec!["run", PLANT2, "--out", out_arg, "--set", "duration=1e12"],
    ] {
        let o = tddob(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {:?}", text(&o));
        assert!(
            snapshot(&out) == before,
            "{args:?} changed the previous run"
        );
    }
    // A new run without a recording leaves no old recording beside its CSV.
    let o = tddob(&[
        "run",
        PLANT2,
        "--out",
        out_arg,
        "--no-recording",
        "--set",
        "duration=2",
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let after = snapshot(&out);
    assert!(
        !after.iter().any(|(n, _)| n == "recording.rrd"),
        "{:?}",
        after.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    // No staging folders are left behind, and a folder of other files is never replaced.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let foreign = dir.join("mine");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.tex"), "precious").unwrap();
    let o = tddob(&["run", PLANT2, "--out", foreign.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).1.contains("not a tddob output folder"),
        "{:?}",
        text(&o)
    );
    assert_eq!(
        std::fs::read_to_string(foreign.join("thesis.tex")).unwrap(),
        "precious"
    );
}

#[test]
fn a_viewer_that_is_not_there_costs_a_warning_not_the_run() {
    // A port nobody listens on: bind one, then free it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = scratch("no_viewer");
    let start = std::time::Instant::now();
    let o = tddob(&[
        "run",
        PANDA,
        "--set",
        "duration=2.2",
        "--out",
        dir.to_str().unwrap(),
        "--connect",
        &format!("rerun+http://127.0.0.1:{port}/proxy"),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(start.elapsed().as_secs() < 30, "{:?}", start.elapsed());
    assert!(text(&o).1.contains("no viewer answers"), "{:?}", text(&o));
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["warnings"]
        .to_string()
        .contains("no viewer answers"));
    assert!(dir.join("recording.rrd").exists());
}

#[test]
fn resource_bounds_hold_under_a_memory_limit() {
    // Under a 2 GiB address-space limit, each input that used to allocate or loop without
    // bound ends at once with exit code 2.
    for set in [
        "sensors.actuation_delay=1000000000000",
        "duration=1000000000",
        "plant.solver_iterations=1000000000",
    ] {
        let start = std::time::Instant::now();
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "ulimit -v 2097152; exec \"$0\" run {PANDA} --set {set} --out /tmp/tddob-bounds"
            ))
            .arg(env!("CARGO_BIN_EXE_tddob"))
            .current_dir(root())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{set}: {:?}", text(&o));
        assert!(
            start.elapsed().as_secs() < 10,
            "{set}: {:?}",
            start.elapsed()
        );
    }
}

#[test]
fn a_window_outside_the_run_is_null_with_no_samples_never_perfect() {
    let dir = scratch("empty_window");
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        text(&o).1.contains("metrics.windows.dob_on"),
        "{:?}",
        text(&o)
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    let window = &metrics["joints"]["y"]["windows"]["dob_on"];
    assert_eq!(window["samples"], 0);
    assert!(
        window["rms_error"].is_null() && window["max_abs_error"].is_null(),
        "{window}"
    );
}
