//! Reliability, round 4 (issue 27), class 1: whether tddob wrote a file is decided by the marker
//! of its folder, never by what the file says; a symbolic link at an output is written through.

use crate::support::{refused, scratch, short_run, tddob, text, PLANT2};
use std::path::Path;

/// `tddob check PLANT2 --bless` into `dir`, with `--junit junit`.
fn check_with_junit(dir: &Path, junit: &Path) -> std::process::Output {
    tddob(&[
        "check",
        PLANT2,
        "--baselines",
        dir.join("baselines").to_str().unwrap(),
        "--bless",
        "--out",
        dir.join("check").to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ])
}

#[test]
fn a_signature_inside_a_file_is_not_ownership() {
    let dir = scratch("r4_signature");
    // A note that quotes a report of tddob check is not one.
    let notes = dir.join("notes.md");
    let quote = "# CI\nThe report starts `<testsuite name=\"tddob check\" tests=\"1\"`.\n";
    std::fs::write(&notes, quote).unwrap();
    refused(&check_with_junit(&dir, &notes), &["notes.md", "--junit"]);
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), quote);
    // Refused before anything ran: no baseline was blessed.
    assert!(!dir.join("baselines").exists());
    // An SVG of the user's that says "written by tddob" is not one of tddob's figures.
    let out = dir.join("run");
    short_run(&out);
    let mine = dir.join("mine.svg");
    let svg = "<svg><!-- written by tddob --></svg>\n";
    std::fs::write(&mine, svg).unwrap();
    let o = tddob(&[
        "plot",
        out.to_str().unwrap(),
        "--out",
        mine.to_str().unwrap(),
    ]);
    refused(&o, &["mine.svg", "not a figure tddob wrote"]);
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), svg);
    // Sibling: a user's file copied over a figure tddob listed (its name is tddob's, its bytes
    // are not): neither plot nor a rerun replaces it.
    let o = tddob(&["plot", out.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
    std::fs::write(out.join("plot.svg"), svg).unwrap();
    refused(&tddob(&["plot", out.to_str().unwrap()]), &["plot.svg"]);
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=1",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(&o, &["plot.svg", "which tddob did not write"]);
    assert_eq!(std::fs::read_to_string(out.join("plot.svg")).unwrap(), svg);
}

#[test]
fn tddob_rewrites_its_own_reports_and_figures_known_by_their_folders_marker() {
    let dir = scratch("r4_own_files");
    // A report in a folder of the user's: the folder gets a marker that lists only it.
    let reports = dir.join("reports");
    std::fs::create_dir(&reports).unwrap();
    std::fs::write(reports.join("mine.txt"), "mine").unwrap();
    let report = reports.join("r.xml");
    for _ in 0..2 {
        let o = check_with_junit(&dir, &report);
        assert!(o.status.success(), "{:?}", text(&o));
    }
    let xml = std::fs::read_to_string(&report).unwrap();
    assert!(xml.ends_with("</testsuites>\n"), "{xml}");
    let marker: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(reports.join(".tddob-output")).unwrap())
            .unwrap();
    assert_eq!(marker["files"], serde_json::json!(["r.xml"]));
    assert_eq!(
        marker["digests"]["r.xml"].as_str().unwrap().len(),
        64,
        "{marker}"
    );
    // The user's file stays theirs: the folder is still not one tddob may replace.
    let o = tddob(&["run", PLANT2, "--out", reports.to_str().unwrap()]);
    refused(&o, &["mine.txt"]);
    assert_eq!(std::fs::read(reports.join("mine.txt")).unwrap(), b"mine");
    // A report edited by hand is the user's now.
    std::fs::write(&report, xml.replace("tddob.check", "edited")).unwrap();
    refused(&check_with_junit(&dir, &report), &["r.xml", "--junit"]);
}

#[test]
fn a_symbolic_link_at_an_output_is_written_through_never_replaced() {
    let dir = scratch("r4_symlinks");
    let earlier = dir.join("r1.xml");
    let o = check_with_junit(&dir, &earlier);
    assert!(o.status.success(), "{:?}", text(&o));
    let latest = dir.join("latest.xml");
    std::os::unix::fs::symlink("r1.xml", &latest).unwrap();
    let before = std::fs::read_to_string(&earlier).unwrap();
    // Through the link, with two scenes: the report it leads to now counts two tests.
    let o = tddob(&[
        "check",
        PLANT2,
        "scenes/paper/plant3-undamped.toml",
        "--baselines",
        dir.join("baselines").to_str().unwrap(),
        "--bless",
        "--out",
        dir.join("check").to_str().unwrap(),
        "--junit",
        latest.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(std::fs::symlink_metadata(&latest)
        .unwrap()
        .file_type()
        .is_symlink());
    let after = std::fs::read_to_string(&earlier).unwrap();
    assert!(before.contains("tests=\"1\""), "{before}");
    assert!(after.contains("tests=\"2\""), "{after}");
    // A link to a user's file: refused, the file left as it was; a link to nothing: refused.
    let thesis = dir.join("thesis.svg");
    std::fs::write(&thesis, "mine").unwrap();
    let link = dir.join("figure.svg");
    std::os::unix::fs::symlink(&thesis, &link).unwrap();
    let out = dir.join("run");
    short_run(&out);
    let o = tddob(&[
        "plot",
        out.to_str().unwrap(),
        "--out",
        link.to_str().unwrap(),
    ]);
    refused(&o, &["figure.svg", "not a figure tddob wrote"]);
    assert_eq!(std::fs::read(&thesis).unwrap(), b"mine");
    let dangling = dir.join("nothing.svg");
    std::os::unix::fs::symlink(dir.join("absent.svg"), &dangling).unwrap();
    let o = tddob(&[
        "plot",
        out.to_str().unwrap(),
        "--out",
        dangling.to_str().unwrap(),
    ]);
    refused(&o, &["nothing.svg", "symbolic link"]);
    assert!(!dir.join("absent.svg").exists());
}

/// A run's, a sweep's or an analysis's own files are parts of those outputs: a JUnit report or
/// a figure never takes their place, though their folder's marker lists them.
#[test]
fn a_report_or_figure_never_takes_the_place_of_a_file_of_an_output() {
    let dir = scratch("r4_report_over_output");
    let run = dir.join("run");
    short_run(&run);
    for file in ["trajectory.csv", "metrics.json"] {
        let target = run.join(file);
        let before = std::fs::read(&target).unwrap();
        let o = check_with_junit(&dir, &target);
        refused(&o, &[file, "is not a JUnit report tddob wrote"]);
        let o = tddob(&[
            "plot",
            run.to_str().unwrap(),
            "--out",
            target.to_str().unwrap(),
        ]);
        refused(&o, &[file, "is not a figure tddob wrote"]);
        assert_eq!(std::fs::read(&target).unwrap(), before, "{file} unchanged");
    }
    // The run is still whole: it plots.
    let o = tddob(&["plot", run.to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", text(&o));
}
