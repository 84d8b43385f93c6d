//! `tddob check`: regression runs against stored baselines, bit-identical whatever the
//! parallelism, and what a missing or corrupt baseline does.

use crate::support::{scratch, tddob, text};

const PAPER: &str = "scenes/paper";

#[test]
fn check_passes_on_its_own_baselines_and_fails_when_a_metric_moves() {
    let dir = scratch("check");
    let (baselines, out) = (dir.join("baselines"), dir.join("out"));
    let args = |extra: &[&str]| {
        let mut a = vec![
            "check",
            PAPER,
            "--baselines",
            baselines.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        tddob(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    assert!(run(&["--bless"]).status.success());
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    assert!(text(&o).0.contains("4 passed, 0 failed"));

    // Make one baseline disagree with the physics: the check must fail and say what moved.
    let file = baselines.join("plant2-damped.json");
    let mut b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let key = "joints.y.peak_torque";
    let old = b["metrics"][key].as_f64().unwrap();
    b["metrics"][key] = serde_json::json!(old * 1.01);
    std::fs::write(&file, serde_json::to_string(&b).unwrap()).unwrap();
    let junit = dir.join("junit.xml");
    let o = run(&["--junit", junit.to_str().unwrap(), "-j", "1"]);
    assert_eq!(o.status.code(), Some(1));
    let (stdout, _) = text(&o);
    assert!(
        stdout.contains("REGRESSED") && stdout.contains(key),
        "{stdout}"
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(xml.contains("failures=\"1\"") && xml.contains(key), "{xml}");
}

#[test]
fn runs_are_bit_identical_whatever_the_parallelism() {
    let dir = scratch("jobs");
    let csv = |jobs: &str| {
        let out = dir.join(jobs);
        let o = tddob(&[
            "check",
            "scenes",
            "--bless",
            "--baselines",
            dir.join("b").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "-j",
            jobs,
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .map(|p| {
                (
                    p.file_name().unwrap().to_string_lossy().into_owned(),
                    std::fs::read(p.join("trajectory.csv")).unwrap(),
                )
            })
            .collect();
        files.sort();
        files
    };
    let (one, two) = (csv("1"), csv("2"));
    assert_eq!(one.len(), 16, "every shipped scene");
    assert!(one == two, "trajectories differ between -j 1 and -j 2");
}

#[test]
fn check_fails_without_a_baseline_and_stops_on_a_corrupt_one() {
    let dir = scratch("check_missing");
    let baselines = dir.join("baselines");
    let args = |extra: &[&str]| {
        let mut a = vec![
            "check".to_string(),
            "scenes/paper/plant1-double-integrator.toml".into(),
            "--baselines".into(),
            baselines.to_str().unwrap().into(),
            "--out".into(),
            dir.join("out").to_str().unwrap().into(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        tddob(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(1), "{:?}", text(&o));
    assert!(text(&o).0.contains("NO BASELINE") && text(&o).0.contains("0 passed, 1 failed"));
    assert!(!baselines.join("plant1-double-integrator.json").exists());
    assert!(run(&["--bless"]).status.success());
    assert_eq!(run(&[]).status.code(), Some(0));
    std::fs::write(
        baselines.join("plant1-double-integrator.json"),
        "{ not json",
    )
    .unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    assert!(text(&o).1.contains("malformed baseline"), "{:?}", text(&o));
}
