//! Reliability, round 3 (issue 21), classes 4, 8 and 10 for the files a command reads: a
//! FIFO never hangs a command, `plot` of nothing is an error, a default name from a file stem
//! is checked like a written one, and a DOB that never switches on is said.

use crate::support::{refused, scratch, tddob, tddob_within, text, PLANT2};
use std::path::Path;
use std::time::Duration;

/// A FIFO at `path` that nobody ever writes to.
fn fifo(path: &Path) {
    let made = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(made.success());
}

#[test]
fn a_fifo_never_hangs_a_command() {
    let dir = scratch("r3_fifo");
    let pipe = dir.join("pipe.toml");
    fifo(&pipe);
    let p = pipe.to_str().unwrap();
    let limit = Duration::from_secs(30);
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    // As the scene of every command that reads one.
    for args in [
        vec!["run", p, "--out", o],
        vec!["analyze", p],
        vec!["compare", p, "--controllers", "pd", "--out", o],
        vec!["sweep", p, "--grid", "controller.kp=1", "--out", o],
        vec!["check", p, "--out", o],
    ] {
        refused(&tddob_within(&args, limit), &["pipe.toml", "FIFO"]);
    }
    // As the URDF of a scene, and of inspect.
    let set = format!("plant.urdf=\"{p}\"");
    refused(
        &tddob_within(
            &[
                "run",
                "scenes/arms/panda-payload.toml",
                "--set",
                &set,
                "--out",
                o,
            ],
            limit,
        ),
        &["plant.urdf", "FIFO"],
    );
    refused(&tddob_within(&["inspect", p], limit), &["FIFO"]);
    // As a shard's summary.json, a run's trajectory.csv, a baseline.
    let shard = dir.join("shard");
    std::fs::create_dir_all(&shard).unwrap();
    fifo(&shard.join("summary.json"));
    refused(
        &tddob_within(&["merge", "--out", o, shard.to_str().unwrap()], limit),
        &["summary.json", "FIFO"],
    );
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    fifo(&run.join("trajectory.csv"));
    let o2 = tddob_within(&["plot", run.to_str().unwrap()], limit);
    assert_eq!(o2.status.code(), Some(2), "{:?}", text(&o2));
    let baselines = dir.join("baselines");
    std::fs::create_dir_all(&baselines).unwrap();
    fifo(&baselines.join("plant2-damped.json"));
    let o3 = tddob_within(
        &[
            "check",
            PLANT2,
            "--baselines",
            baselines.to_str().unwrap(),
            "--out",
            dir.join("check").to_str().unwrap(),
        ],
        limit,
    );
    refused(&o3, &["plant2-damped.json", "FIFO"]);
}

#[test]
fn plot_of_nothing_is_an_error_not_an_empty_figure() {
    let dir = scratch("r3_plot_empty");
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
    // A window with no sample.
    refused(
        &tddob(&["plot", run.to_str().unwrap(), "--window", "5,6"]),
        &["--window 5,6", "no sample"],
    );
    assert!(!run.join("plot.svg").exists());
    // A header-only CSV.
    let csv = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    std::fs::write(run.join("trajectory.csv"), format!("{header}\n")).unwrap();
    refused(
        &tddob(&["plot", run.to_str().unwrap()]),
        &["trajectory.csv", "no rows"],
    );
    assert!(!run.join("plot.svg").exists());
    // A sweep summary without runs.
    let sweep = dir.join("sweep");
    let o = tddob(&[
        "sweep",
        PLANT2,
        "--grid",
        "controller.kp=10,20",
        "--set",
        "duration=1",
        "--out",
        sweep.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sweep.join("summary.json")).unwrap())
            .unwrap();
    s["runs"] = serde_json::json!([]);
    std::fs::write(sweep.join("summary.json"), s.to_string()).unwrap();
    refused(
        &tddob(&["plot", sweep.to_str().unwrap()]),
        &["summary.json", "no runs"],
    );
}

#[test]
fn a_default_name_from_the_file_stem_is_checked_like_a_written_one() {
    let dir = scratch("r3_hidden_name");
    let text_of = std::fs::read_to_string(crate::support::root().join(PLANT2)).unwrap();
    let unnamed: String = text_of
        .lines()
        .filter(|l| !l.starts_with("name = "))
        .map(|l| format!("{l}\n"))
        .collect();
    let scene = dir.join(".hidden.toml");
    std::fs::write(&scene, &unnamed).unwrap();
    refused(
        &tddob(&["run", scene.to_str().unwrap()]),
        &["name", "default name `.hidden`", "dot"],
    );
    assert!(!crate::support::root().join("out/.hidden").exists());
    // A stem that is a name runs under it.
    let plain = dir.join("plain.toml");
    std::fs::write(&plain, &unnamed).unwrap();
    let o = tddob(&[
        "run",
        plain.to_str().unwrap(),
        "--set",
        "duration=1",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
}

#[test]
fn a_dob_that_never_switches_on_is_a_warning() {
    let dir = scratch("r3_switch_on");
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "controller.switch_on_time=20",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    let (_, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("controller.switch_on_time") && stderr.contains("never acts"),
        "{stderr}"
    );
    let metrics = std::fs::read_to_string(dir.join("run/metrics.json")).unwrap();
    assert!(metrics.contains("never acts"));
}
