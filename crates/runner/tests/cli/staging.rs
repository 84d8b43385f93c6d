//! Reliability, round 4 (issue 27), class 2: an output is whole or absent, also after SIGKILL,
//! a full disk or a reused PID. A staging folder is new and never adopted; figures are staged
//! like runs; two commands replacing one output take turns, and one of them says it lost.

use crate::support::{
    ended, hidden_entries, scratch, send_signal, short_run, spawn_tddob, tddob, text,
    wait_for_file, PLANT2,
};
use std::path::Path;
use std::process::Command;

/// The run folders (`run00000/`, ...) of a sweep folder, sorted.
fn run_folders(sweep: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(sweep)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("run"))
        .collect();
    names.sort();
    names
}

#[test]
fn a_sigkilled_runs_staging_folder_is_never_adopted() {
    let dir = scratch("r4_sigkill");
    let out = dir.join("run");
    // A recorded run, SIGKILLed once its recording has reached the disk.
    let child = spawn_tddob(&[
        "run",
        "scenes/paper-rapier/plant2-damped.toml",
        "--set",
        "duration=1000",
        "--out",
        out.to_str().unwrap(),
    ]);
    wait_for_file(&dir, "recording.rrd", 100_000);
    send_signal(&child, "KILL");
    let (code, _) = ended(child);
    assert_eq!(code, None, "killed by the signal");
    let stale = hidden_entries(&dir);
    assert_eq!(stale.len(), 1, "{stale:?}");
    let stale_files = crate::support::snapshot(&dir.join(&stale[0]));
    // The rerun, without a recording, publishes none of the killed run's files.
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=1",
        "--no-recording",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(!out.join("recording.rrd").exists());
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(csv.lines().count(), 101, "1 s at 10 ms, and the header");
    // The killed run's folder is left as it was: tddob did not write it in this run.
    assert_eq!(hidden_entries(&dir), stale);
    assert_eq!(crate::support::snapshot(&dir.join(&stale[0])), stale_files);
}

#[test]
fn a_stale_staging_folder_of_a_reused_pid_is_never_adopted() {
    let dir = scratch("r4_pid_reuse");
    // What a killed sweep that ran as PID 1 (a container) left under the old naming, PID and a
    // counter: a run of a grid of four.
    for pid in [1, 2] {
        let stale = dir.join(format!(".tddob-{pid}-0.tmp"));
        std::fs::create_dir_all(stale.join("run00002")).unwrap();
        std::fs::write(stale.join("run00002/metrics.json"), "{}").unwrap();
        std::fs::write(stale.join(".tddob-output"), "").unwrap();
    }
    let before = hidden_entries(&dir);
    // As PID 1 where the machine allows a PID namespace (root), else with this process's PID.
    let unshare = Command::new("unshare")
        .args(["--pid", "--fork", "true"])
        .status()
        .is_ok_and(|s| s.success());
    let sweep = dir.join("sweep");
    let args = [
        "sweep",
        PLANT2,
        "--set",
        "duration=1",
        "--grid",
        "controller.kp=10,20",
        "--out",
        sweep.to_str().unwrap(),
    ];
    let o = if unshare {
        Command::new("unshare")
            .args(["--pid", "--fork", env!("CARGO_BIN_EXE_tddob")])
            .args(args)
            .current_dir(crate::support::root())
            .output()
            .unwrap()
    } else {
        eprintln!("no PID namespace here: the sweep runs under its own PID");
        tddob(&args)
    };
    assert!(o.status.success(), "{:?}", text(&o));
    assert_eq!(run_folders(&sweep), ["run00000", "run00001"]);
    let mut after = hidden_entries(&dir);
    after.sort();
    let mut before = before;
    before.sort();
    assert_eq!(after, before, "the stale folders are left, and no new one");
}

#[test]
fn a_full_disk_leaves_the_old_figure_whole() {
    let dir = scratch("r4_full_disk_plot");
    let out = dir.join("run");
    short_run(&out);
    let o = tddob(&["plot", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    let svg = std::fs::read(out.join("plot.svg")).unwrap();
    assert!(svg.len() > 16 << 10, "{} bytes", svg.len());
    let marker = std::fs::read(out.join(".tddob-output")).unwrap();
    // RLIMIT_FSIZE makes every write past 8 KiB fail (EFBIG) as a full disk would, at once. A
    // window changes the figure, so an old one left in place is found.
    let o = Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 16; exec \"$0\" plot \"$1\" --window 0.2,0.8")
        .arg(env!("CARGO_BIN_EXE_tddob"))
        .arg(&out)
        .current_dir(crate::support::root())
        .output()
        .unwrap();
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("plot.svg"), "{stderr}");
    assert!(!stderr.contains(".tddob-"), "{stderr}");
    assert_eq!(std::fs::read(out.join("plot.svg")).unwrap(), svg);
    assert_eq!(std::fs::read(out.join(".tddob-output")).unwrap(), marker);
    assert!(
        hidden_entries(&out) == [".tddob-output"],
        "{:?}",
        hidden_entries(&out)
    );
    // And the figure tddob wrote is still its own: a plot with room replaces it.
    let o = tddob(&["plot", out.to_str().unwrap(), "--window", "0.2,0.8"]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert_ne!(std::fs::read(out.join("plot.svg")).unwrap(), svg);
}

#[test]
fn two_merges_into_one_folder_take_turns_and_leave_no_old_folder() {
    let dir = scratch("r4_merge_race");
    let mut shards = Vec::new();
    for i in 0..2 {
        let shard = dir.join(format!("shard{i}"));
        let o = tddob(&[
            "sweep",
            PLANT2,
            "--set",
            "duration=1",
            "--grid",
            "controller.kp=10,20,30,40",
            "--shard",
            &format!("{i}/2"),
            "--out",
            shard.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        shards.push(shard);
    }
    let merged = dir.join("merged");
    let (mut lost, mut won) = (0, 0);
    // The race is intermittent: many rounds, half of them onto an earlier merge.
    const ROUNDS: usize = 60;
    for round in 0..ROUNDS {
        if round % 2 == 0 {
            let _ = std::fs::remove_dir_all(&merged);
        }
        let spawn = || {
            Command::new(env!("CARGO_BIN_EXE_tddob"))
                .arg("merge")
                .arg("--out")
                .arg(&merged)
                .args(&shards)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn(), spawn());
        for child in [a, b] {
            let o = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
            if o.status.success() {
                won += 1;
            } else {
                lost += 1;
                assert_eq!(o.status.code(), Some(2), "{stderr}");
                assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
                assert!(
                    stderr.contains("was written by another command while this one ran"),
                    "{stderr}"
                );
            }
        }
        // Whole: every run of the grid, once; and nothing left beside it.
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(merged.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["runs"].as_array().unwrap().len(), 4);
        assert!(
            hidden_entries(&dir).is_empty(),
            "{:?}",
            hidden_entries(&dir)
        );
    }
    assert!(won >= ROUNDS, "{won} won, {lost} lost");
}

/// Fills the file system of `dir` until a write fails (ENOSPC), with the file `dir/filler`.
fn fill(dir: &Path) {
    use std::io::Write;
    let mut filler = std::fs::File::create(dir.join("filler")).unwrap();
    let block = vec![0u8; 4096];
    while filler
        .write_all(&block)
        .and_then(|()| filler.flush())
        .is_ok()
    {}
    let _ = filler.write_all(&[0u8; 1]);
}

#[test]
fn a_real_full_disk_leaves_the_old_report_and_figure_whole() {
    let dir = scratch("r4_tmpfs");
    let disk = dir.join("disk");
    std::fs::create_dir(&disk).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=256k", "tmpfs"])
        .arg(&disk)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("no tmpfs mount here (not root): the RLIMIT_FSIZE test stands in for it");
        return;
    }
    let result = std::panic::catch_unwind(|| {
        let junit = disk.join("r.xml");
        let check = |out: &str| {
            tddob(&[
                "check",
                PLANT2,
                "scenes/paper/plant3-undamped.toml",
                "--bless",
                "--baselines",
                dir.join("baselines").to_str().unwrap(),
                "--out",
                dir.join(out).to_str().unwrap(),
                "--junit",
                junit.to_str().unwrap(),
            ])
        };
        assert!(check("check1").status.success());
        let report = std::fs::read(&junit).unwrap();
        let run = disk.join("run");
        let o = tddob(&[
            "run",
            PLANT2,
            "--set",
            "duration=0.5",
            "--no-recording",
            "--out",
            run.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        let o = tddob(&[
            "plot",
            run.to_str().unwrap(),
            "--out",
            disk.join("f.svg").to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        let figure = std::fs::read(disk.join("f.svg")).unwrap();
        fill(&disk);
        // Neither the report nor the figure fits now: each command fails with the disk's
        // words, and what was there stays whole, with no staging file beside it.
        let o = check("check2");
        let (_, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("r.xml") && stderr.contains("No space left"),
            "{stderr}"
        );
        assert_eq!(std::fs::read(&junit).unwrap(), report);
        let o = tddob(&[
            "plot",
            run.to_str().unwrap(),
            "--window",
            "0.1,0.4",
            "--out",
            disk.join("f.svg").to_str().unwrap(),
        ]);
        let (_, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("f.svg") && stderr.contains("No space left"),
            "{stderr}"
        );
        assert_eq!(std::fs::read(disk.join("f.svg")).unwrap(), figure);
        assert_eq!(hidden_entries(&disk), [".tddob-output"]);
    });
    let _ = Command::new("umount").arg(&disk).status();
    if let Err(panic) = result {
        std::panic::resume_unwind(panic);
    }
}
