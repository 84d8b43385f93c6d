//! `tddob sweep` and `tddob merge`: shards merge into the full sweep, a sweep replaces an
//! older one whole, and merge refuses what is not one sweep.

#[path = "binary.rs"]
#[allow(dead_code)] // shared by the CLI test files
mod binary;

use std::path::Path;

use binary::{scratch, tddob, text};

const PLANT2: &str = "scenes/paper/plant2-damped.toml";

#[test]
fn sweep_shards_merge_into_the_full_sweep_and_find_the_stability_boundary() {
    let dir = scratch("sweep");
    let base = [
        "sweep",
        "scenes/paper/plant2-damped.toml",
        "--grid",
        "controller.nominal_scale=0.5,1.9,2.1",
        "--grid",
        "control_period=0.001,0.002",
        "--set",
        "controller.switch_on_time=0",
        "--set",
        "duration=2",
    ];
    let run = |out: &Path, shard: Option<&str>| {
        let mut args: Vec<String> = base.iter().map(|s| s.to_string()).collect();
        args.extend(["--out".into(), out.to_str().unwrap().into()]);
        if let Some(s) = shard {
            args.extend(["--shard".into(), s.into()]);
        }
        let o = tddob(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(o.status.success(), "{:?}", text(&o));
    };
    run(&dir.join("full"), None);
    run(&dir.join("s0"), Some("0/2"));
    run(&dir.join("s1"), Some("1/2"));
    let o = tddob(&[
        "merge",
        "--out",
        dir.join("merged").to_str().unwrap(),
        dir.join("s0").to_str().unwrap(),
        dir.join("s1").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let full = std::fs::read_to_string(dir.join("full/summary.csv")).unwrap();
    assert_eq!(
        full,
        std::fs::read_to_string(dir.join("merged/summary.csv")).unwrap()
    );
    // m̂/m = 1.9 is stable and 2.1 diverges, at both periods.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("full/summary.json")).unwrap())
            .unwrap();
    let rows = summary["runs"].as_array().unwrap().clone();
    assert_eq!(rows.len(), 6);
    for r in rows {
        let scale: f64 = r["values"]["controller.nominal_scale"]
            .as_str()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(r["diverged"].as_bool().unwrap(), scale > 2.0, "{r}");
    }
}

#[test]
fn a_smaller_sweep_replaces_an_older_one_whole() {
    let dir = scratch("sweep_replace");
    let out = dir.join("sweep");
    let sweep = |values: &str| {
        let o = tddob(&[
            "sweep",
            PLANT2,
            "--grid",
            values,
            "--set",
            "duration=1",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
    };
    sweep("controller.kp=10,20,30");
    sweep("controller.kp=10");
    let runs: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("run"))
        .collect();
    assert_eq!(runs, ["run00000"]);
}

#[test]
fn merge_refuses_shards_of_other_sweeps_and_names_missing_ones() {
    let dir = scratch("merge_foreign");
    let shard = |name: &str, grid: &str, shard: &str| {
        let out = dir.join(name);
        let o = tddob(&[
            "sweep",
            PLANT2,
            "--grid",
            grid,
            "--set",
            "duration=1",
            "--shard",
            shard,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        out
    };
    let a0 = shard("a0", "controller.kp=10,20,30", "0/3");
    let a1 = shard("a1", "controller.kp=10,20,30", "1/3");
    let a2 = shard("a2", "controller.kp=10,20,30", "2/3");
    let b1 = shard("b1", "controller.kp=10,20,40", "1/3");
    let merge = |parts: &[&Path]| {
        let mut args = vec![
            "merge".to_string(),
            "--out".into(),
            dir.join("merged").to_str().unwrap().into(),
        ];
        args.extend(parts.iter().map(|p| p.to_str().unwrap().to_string()));
        tddob(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let o = merge(&[&a0, &b1, &a2]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("another sweep"), "{:?}", text(&o));
    let o = merge(&[&a0, &a2]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("1/3"), "{:?}", text(&o));
    let o = merge(&[&a0, &a0, &a1]);
    assert_eq!(o.status.code(), Some(2));
    assert!(merge(&[&a2, &a0, &a1]).status.success());
}
