//! A run's output folder: a failed start destroys nothing, a viewer that is not there costs
//! a warning, resource bounds hold, and empty windows are null.
//!
//! Reliability, round 3 (issue 21), classes 1, 7 and 10: no file tddob did not write is ever
//! removed or overwritten, a viewer never costs a run or holds it up, and a message is one
//! line that never names a hidden staging folder.

use crate::support::{
    hidden_entries, refused, root, scratch, short_run, snapshot, tddob, tddob_within, text, PLANT2,
};
use std::process::Command;
use std::time::Duration;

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

#[test]
fn a_users_file_in_a_run_folder_is_never_removed() {
    let dir = scratch("r3_notes");
    let out = dir.join("run");
    let out_arg = out.to_str().unwrap();
    let quick = ["--set", "duration=1", "--no-recording"];
    let args = |extra: &[&str]| {
        let mut a = vec!["run", PLANT2, "--out", out_arg];
        a.extend_from_slice(&quick);
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        tddob(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    assert!(run(&[]).status.success());
    // A rerun replaces tddob's own folder...
    assert!(run(&[]).status.success());
    // ... but not once it holds a file tddob did not write, nor in a folder below it.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let before = snapshot(&out);
    refused(&run(&[]), &["notes.txt", "did not write"]);
    assert!(snapshot(&out) == before, "the folder changed");
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    std::fs::create_dir(out.join("mine")).unwrap();
    std::fs::write(out.join("mine/data.bin"), "mine").unwrap();
    refused(&run(&[]), &["mine", "did not write"]);
    assert_eq!(std::fs::read(out.join("mine/data.bin")).unwrap(), b"mine");
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );

    // A sweep's run folder with a user's file inside: the sweep is not replaced either.
    let sweep = dir.join("sweep");
    let sweep_args = [
        "sweep",
        PLANT2,
        "--grid",
        "controller.kp=10,20",
        "--set",
        "duration=1",
        "--out",
        sweep.to_str().unwrap(),
    ];
    assert!(tddob(&sweep_args).status.success());
    // A plot of one of its runs is tddob's file too: the sweep is still replaced.
    assert!(tddob(&["plot", sweep.join("run00001").to_str().unwrap()])
        .status
        .success());
    assert!(tddob(&sweep_args).status.success());
    std::fs::write(sweep.join("run00001/notes.txt"), "mine").unwrap();
    refused(&tddob(&sweep_args), &["run00001/notes.txt"]);
    assert_eq!(
        std::fs::read(sweep.join("run00001/notes.txt")).unwrap(),
        b"mine"
    );
}

#[test]
fn a_folder_tddob_never_wrote_is_never_replaced_whatever_its_files_are_called() {
    let dir = scratch("r3_foreign");
    let out = dir.join("results");
    std::fs::create_dir_all(&out).unwrap();
    // Named like tddob's outputs, written by someone else.
    for name in [
        "summary.csv",
        "trajectory.csv",
        "metrics.json",
        "comparison.rrd",
    ] {
        std::fs::write(out.join(name), "mine").unwrap();
    }
    let before = snapshot(&out);
    let o = out.to_str().unwrap();
    for args in [
        vec!["run", PLANT2, "--out", o],
        vec![
            "sweep",
            PLANT2,
            "--grid",
            "controller.kp=10",
            "--set",
            "duration=1",
            "--out",
            o,
        ],
        vec![
            "compare",
            PLANT2,
            "--controllers",
            "pd,td-direct",
            "--set",
            "duration=1",
            "--out",
            o,
        ],
        vec!["analyze", PLANT2, "--out", o],
    ] {
        let output = tddob(&args);
        refused(&output, &["not a tddob output folder"]);
        assert!(snapshot(&out) == before, "{args:?} changed the folder");
    }
    // An empty folder holds nothing to lose: it may be used.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = tddob(&["run", PLANT2, "--out", empty.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
}

#[test]
fn compare_is_staged_like_run() {
    let dir = scratch("r3_compare");
    let out = dir.join("cmp");
    let args = |controllers: &str| {
        vec![
            "compare".to_string(),
            PLANT2.into(),
            "--controllers".into(),
            controllers.into(),
            "--set".into(),
            "duration=1".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let compare = |controllers: &str| {
        let a = args(controllers);
        tddob(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = compare("pd,td-direct");
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(out.join(".tddob-output").is_file());
    let before = snapshot(&out);
    // A bad controller fails before anything is written: the comparison stays byte for byte.
    let o = compare("pd,td-magic");
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(
        snapshot(&out) == before,
        "a failed compare changed the folder"
    );
    // A smaller comparison replaces it whole: no folder of the old controller is left.
    let o = compare("pd");
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(!out.join("td-direct").exists());
    assert!(out.join("pd/trajectory.csv").is_file() && out.join("comparison.rrd").is_file());
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
    // A user's file beside it: refused, kept.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    refused(&compare("pd"), &["notes.txt"]);
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
}

#[test]
fn a_250_byte_folder_name_is_not_refused_for_its_staging_sibling() {
    let dir = scratch("r3_long_name");
    let out = dir.join("n".repeat(250));
    for _ in 0..2 {
        short_run(&out);
    }
    assert!(out.join("trajectory.csv").is_file());
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
}

#[test]
fn figures_and_reports_never_overwrite_a_users_file() {
    let dir = scratch("r3_figures");
    let run = dir.join("run");
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=1",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    // plot's own files: written, and written again.
    for _ in 0..2 {
        let o = tddob(&["plot", run.to_str().unwrap()]);
        assert!(o.status.success(), "{:?}", text(&o));
    }
    // A rerun replaces a folder holding tddob's plots.
    short_run(&run);
    // A user's figure of the same name, or named by --out: never overwritten.
    std::fs::write(run.join("plot.svg"), "mine").unwrap();
    refused(&tddob(&["plot", run.to_str().unwrap()]), &["plot.svg"]);
    assert_eq!(std::fs::read(run.join("plot.svg")).unwrap(), b"mine");
    let thesis = dir.join("thesis.png");
    std::fs::write(&thesis, "mine").unwrap();
    refused(
        &tddob(&[
            "plot",
            run.to_str().unwrap(),
            "--out",
            thesis.to_str().unwrap(),
        ]),
        &["thesis.png", "not a figure tddob wrote"],
    );
    assert_eq!(std::fs::read(&thesis).unwrap(), b"mine");
    let junit = dir.join("notes.xml");
    std::fs::write(&junit, "mine").unwrap();
    let o = tddob(&[
        "check",
        PLANT2,
        "--baselines",
        dir.join("b").to_str().unwrap(),
        "--bless",
        "--out",
        dir.join("check").to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    refused(&o, &["--junit", "notes.xml"]);
    assert_eq!(std::fs::read(&junit).unwrap(), b"mine");
}

/// A TCP server on 127.0.0.1 that plays a broken viewer for 60 s at most, then stops.
fn broken_viewer(mode: &'static str) -> u16 {
    use std::io::{Read, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    listener.set_nonblocking(true).unwrap();
    std::thread::spawn(move || {
        let start = std::time::Instant::now();
        let mut held = Vec::new();
        while start.elapsed() < Duration::from_secs(60) {
            match listener.accept() {
                Ok((mut socket, _)) => match mode {
                    // Accepts and never reads: a stopped viewer.
                    "stalled" => held.push(socket),
                    // Accepts and closes at once.
                    "closing" => drop(socket),
                    // A plain HTTP server, not a viewer.
                    _ => {
                        let _ = socket.set_nonblocking(false);
                        let _ = socket.set_read_timeout(Some(Duration::from_secs(1)));
                        let mut buffer = [0u8; 1024];
                        let _ = socket.read(&mut buffer);
                        let _ = socket
                            .write_all(b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\n\r\n");
                    }
                },
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    });
    port
}

#[test]
fn a_broken_viewer_is_a_warning_and_the_files_are_written() {
    for mode in ["stalled", "closing", "http"] {
        let port = broken_viewer(mode);
        let dir = scratch(&format!("r3_viewer_{mode}"));
        let out = dir.join("run");
        let start = std::time::Instant::now();
        let o = tddob_within(
            &[
                "run",
                PANDA,
                "--set",
                "duration=2.2",
                "--out",
                out.to_str().unwrap(),
                "--connect",
                &format!("rerun+http://127.0.0.1:{port}/proxy"),
            ],
            Duration::from_secs(60),
        );
        let (_, stderr) = text(&o);
        assert!(o.status.success(), "{mode}: {stderr}");
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{mode}: {:?}",
            start.elapsed()
        );
        assert!(stderr.contains("warning: viewer"), "{mode}: {stderr}");
        assert!(
            !stderr.contains(".tddob-"),
            "{mode}: staging named: {stderr}"
        );
        let metrics = std::fs::read_to_string(out.join("metrics.json")).unwrap();
        assert!(
            metrics.contains("viewer"),
            "{mode}: the warning is in the metrics"
        );
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        assert_eq!(csv.lines().count(), 2201, "{mode}: every row");
        let entities = tddob::recording::entity_paths(&out.join("recording.rrd"))
            .unwrap_or_else(|e| panic!("{mode}: the recording is readable: {e}"));
        assert!(
            entities.iter().any(|e| e.starts_with("/tracking/")),
            "{mode}"
        );
    }
}

#[test]
fn a_full_stdout_is_an_io_error_not_an_internal_one() {
    let dir = scratch("r3_dev_full");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg("exec \"$0\" run \"$1\" --set duration=1 --set metrics.windows={} --set controller.switch_on_time=0 --out \"$2\" > /dev/full")
        .arg(env!("CARGO_BIN_EXE_tddob"))
        .arg(PLANT2)
        .arg(dir.join("run"))
        .current_dir(crate::support::root())
        .output()
        .unwrap();
    refused(&o, &["stdout", "No space left"]);
    assert!(!text(&o).1.contains("internal error"), "{:?}", text(&o));
}

#[test]
fn a_full_disk_ends_the_run_with_its_message_naming_the_output_not_the_staging_folder() {
    // RLIMIT_FSIZE makes every write past 64 KiB fail (EFBIG) as a full disk would, at once.
    let dir = scratch("r3_full_disk");
    let out = dir.join("run");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 128; exec \"$0\" run \"$1\" --out \"$2\"")
        .arg(env!("CARGO_BIN_EXE_tddob"))
        .arg(PANDA)
        .arg(&out)
        .current_dir(crate::support::root())
        .output()
        .unwrap();
    let (_, stderr) = text(&o);
    let error: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert_eq!(error.len(), 1, "{stderr}");
    assert!(error[0].contains(out.to_str().unwrap()), "{stderr}");
    assert!(
        error[0].contains("too large") || error[0].contains("disk"),
        "{stderr}"
    );
    assert!(!stderr.contains(".tddob-"), "{stderr}");
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
}
