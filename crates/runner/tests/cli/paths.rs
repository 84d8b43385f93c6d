//! Reliability, round 4 (issue 27), class 3: every output path is checked before any work (the
//! messages themselves are in the bad-input catalogue): nothing runs, nothing is blessed or
//! created, and a mount point is refused at the start, not after the run.

use crate::support::{hidden_entries, refused, scratch, tddob, text, PLANT2};
use std::process::Command;

#[test]
fn an_output_path_that_cannot_end_as_asked_is_refused_before_any_work() {
    let dir = scratch("r4_paths");
    let baselines = dir.join("baselines");
    let check = dir.join("check");
    let o = tddob(&[
        "check",
        PLANT2,
        "--bless",
        "--baselines",
        baselines.to_str().unwrap(),
        "--out",
        check.to_str().unwrap(),
        "--junit",
        dir.join("nodir/r.xml").to_str().unwrap(),
    ]);
    refused(&o, &["nodir/r.xml", "does not exist", "--junit"]);
    assert!(!baselines.exists() && !check.exists(), "the check ran");
    // `newdir/.` and `missing/../mine` create nothing, not even the folders they name.
    for out in ["newdir/.", "missing/../mine"] {
        let o = tddob(&["run", PLANT2, "--out", dir.join(out).to_str().unwrap()]);
        refused(&o, &[out, "--out"]);
        assert!(!text(&o).1.contains(".tddob-"), "{:?}", text(&o));
    }
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert!(left.is_empty(), "{left:?}");
    // `analyze --out` is checked before the analysis, `plot --out` before anything is read.
    let o = tddob(&[
        "analyze",
        PLANT2,
        "--out",
        dir.join("missing/../report").to_str().unwrap(),
    ]);
    refused(&o, &["missing/../report", "does not exist"]);
    assert!(text(&o).0.is_empty(), "analysed: {:?}", text(&o));
}

#[test]
fn an_empty_mount_point_is_refused_before_the_run() {
    let dir = scratch("r4_mount");
    let mount = dir.join("mnt");
    std::fs::create_dir(&mount).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&mount)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("no tmpfs mount here (not root): the mount point case is not exercised");
        return;
    }
    let o = tddob(&["run", PLANT2, "--out", mount.to_str().unwrap()]);
    let _ = Command::new("umount").arg(&mount).status();
    refused(&o, &["mnt", "mount point", "--out"]);
    assert!(text(&o).0.is_empty(), "it ran: {:?}", text(&o));
    assert!(
        hidden_entries(&dir).is_empty(),
        "{:?}",
        hidden_entries(&dir)
    );
}
