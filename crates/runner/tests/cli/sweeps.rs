//! `tddob sweep` and `tddob merge`: shards merge into the full sweep, a sweep replaces an
//! older one whole, and merge refuses what is not one sweep.
//!
//! Reliability, round 3 (issue 21), classes 2, 3, 9 and 10 for sweeps and checks: a shard
//! merges only with shards of the same sweep (every input file hashed, the tool version in
//! the header), a merged summary is whole, grids are bounded and checked before the first
//! run, and `check` runs each scene once under one name.

use crate::support::{refused, scratch, tddob, text, PLANT2};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn run(a: &[String]) -> std::process::Output {
    tddob(&a.iter().map(String::as_str).collect::<Vec<_>>())
}

fn shard(scene: &str, extra: &[&str], out: &Path, shard: &str) {
    let mut a = args(&[
        "sweep",
        scene,
        "--grid",
        "controller.kp=10,20,30",
        "--set",
        "duration=1",
        "--shard",
        shard,
        "--out",
        out.to_str().unwrap(),
    ]);
    a.extend(args(extra));
    let o = run(&a);
    assert!(o.status.success(), "{:?}", text(&o));
}

fn merge(out: &Path, parts: &[&Path]) -> std::process::Output {
    let mut a = args(&["merge", "--out", out.to_str().unwrap()]);
    a.extend(parts.iter().map(|p| p.to_str().unwrap().to_string()));
    run(&a)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn write_summary(dir: &Path, value: &serde_json::Value) {
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(value).unwrap(),
    )
    .unwrap();
}

#[test]
fn shards_made_after_the_urdf_was_edited_do_not_merge() {
    let dir = scratch("r3_urdf_edit");
    let robot = dir.join("planar_2link");
    std::fs::create_dir_all(&robot).unwrap();
    let original = crate::support::root().join("robots/planar_2link/planar_2link.urdf");
    let urdf = robot.join("planar_2link.urdf");
    std::fs::copy(&original, &urdf).unwrap();
    let set = format!("plant.urdf=\"{}\"", urdf.display());
    let scene = "scenes/arms/planar-paper.toml";
    let (s0, s1, s1b) = (dir.join("s0"), dir.join("s1"), dir.join("s1b"));
    shard(scene, &["--set", &set], &s0, "0/2");
    shard(scene, &["--set", &set], &s1, "1/2");
    let header = &summary(&s0)["sweep"];
    assert_eq!(header["tool_version"], env!("CARGO_PKG_VERSION"));
    assert!(
        header["inputs"]
            .as_object()
            .unwrap()
            .keys()
            .any(|k| k.ends_with("planar_2link.urdf")),
        "{header}"
    );
    // The same URDF: they merge.
    let o = merge(&dir.join("merged"), &[&s0, &s1]);
    assert!(o.status.success(), "{:?}", text(&o));
    // A damping changed in the URDF between the shards: refused, naming the URDF.
    let edited = std::fs::read_to_string(&urdf).unwrap().replacen(
        "<limit ",
        "<dynamics damping=\"0.5\"/><limit ",
        1,
    );
    std::fs::write(&urdf, edited).unwrap();
    shard(scene, &["--set", &set], &s1b, "1/2");
    refused(
        &merge(&dir.join("merged2"), &[&s0, &s1b]),
        &["another sweep", "planar_2link.urdf", "differs"],
    );
}

#[test]
fn a_merged_summary_is_whole_and_its_runs_are_on_the_grid() {
    let dir = scratch("r3_merge_whole");
    let parts: Vec<PathBuf> = (0..3).map(|i| dir.join(format!("s{i}"))).collect();
    for (i, p) in parts.iter().enumerate() {
        shard(PLANT2, &[], p, &format!("{i}/3"));
    }
    let refs: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();
    let o = merge(&dir.join("merged"), &refs);
    assert!(o.status.success(), "{:?}", text(&o));
    let good = summary(&parts[1]);
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut s = good.clone();
        f(&mut s);
        write_summary(&parts[1], &s);
        merge(&dir.join("merged"), &refs)
    };
    // A run removed: 2 of the grid's 3 runs.
    refused(
        &edit(&|s| s["runs"] = serde_json::json!([])),
        &["runs 1", "no shard's summary"],
    );
    // A grid value that is not on the grid.
    refused(
        &edit(&|s| s["runs"][0]["values"]["controller.kp"] = "999".into()),
        &["run 1", "controller.kp=999", "controller.kp=20"],
    );
    // An extra key, at the top, in the header or in a run.
    refused(&edit(&|s| s["note"] = "x".into()), &["unknown field"]);
    refused(
        &edit(&|s| s["sweep"]["note"] = "x".into()),
        &["unknown field"],
    );
    refused(
        &edit(&|s| s["runs"][0]["note"] = "x".into()),
        &["unknown field"],
    );
    // An edited shard index, a count of 0 or a huge one: errors, never an internal error or an
    // allocation of the count.
    refused(
        &edit(&|s| s["sweep"]["shard"] = serde_json::json!([5, 3])),
        &["sweep.shard", "[5, 3]"],
    );
    refused(
        &edit(&|s| s["sweep"]["shard"] = serde_json::json!([0, 0])),
        &["sweep.shard", "[0, 0]"],
    );
    let mut huge = good.clone();
    huge["sweep"]["shard"] = serde_json::json!([0, 1_000_000_000_000u64]);
    for p in &parts {
        let mut s = summary(p);
        s["sweep"]["shard"][1] = huge["sweep"]["shard"][1].clone();
        write_summary(p, &s);
    }
    write_summary(&parts[1], &huge);
    let start = Instant::now();
    refused(&merge(&dir.join("merged"), &refs), &["sweep.shard"]);
    assert!(start.elapsed() < Duration::from_secs(10));
    // A shard of another build.
    for (i, p) in parts.iter().enumerate() {
        shard(PLANT2, &[], p, &format!("{i}/3"));
    }
    refused(
        &edit(&|s| s["sweep"]["tool_version"] = "0.0.1".into()),
        &["made by tddob 0.0.1"],
    );
    // A run moved into another shard's summary.
    write_summary(&parts[1], &good);
    let mut moved = summary(&parts[0]);
    let extra = good["runs"][0].clone();
    moved["runs"].as_array_mut().unwrap().push(extra);
    write_summary(&parts[0], &moved);
    refused(&merge(&dir.join("merged"), &refs), &["run 1", "shard 1/3"]);
}

#[test]
fn merge_out_onto_a_shard_is_refused_and_the_shard_is_kept() {
    let dir = scratch("r3_merge_onto_shard");
    let (s0, s1) = (dir.join("s0"), dir.join("s1"));
    shard(PLANT2, &[], &s0, "0/2");
    shard(PLANT2, &[], &s1, "1/2");
    let before = std::fs::read(s0.join("summary.json")).unwrap();
    refused(&merge(&s0, &[&s0, &s1]), &["merge --out", "shard"]);
    // A folder that holds a shard is refused too.
    refused(&merge(&dir, &[&s0, &s1]), &["merge --out", "shard"]);
    // ... and a folder inside a shard (its run folder was once replaced).
    let run0 = std::fs::read(s0.join("run00000/trajectory.csv")).unwrap();
    refused(
        &merge(&s0.join("run00000"), &[&s0, &s1]),
        &["merge --out", "inside the shard"],
    );
    assert_eq!(
        std::fs::read(s0.join("run00000/trajectory.csv")).unwrap(),
        run0
    );
    assert_eq!(std::fs::read(s0.join("summary.json")).unwrap(), before);
    assert!(s0.join("run00000").is_dir() && s0.join("run00002").is_dir());
}

#[test]
fn a_grid_of_inline_tables_is_split_at_its_top_level_commas() {
    let dir = scratch("r3_inline_grid");
    let o = run(&args(&[
        "sweep",
        PLANT2,
        "--grid",
        "controller.q_filter={type=\"low-pass\", order=1, bandwidth=10},{type=\"identity\"}",
        "--set",
        "duration=1",
        "--out",
        dir.join("sweep").to_str().unwrap(),
    ]));
    assert!(o.status.success(), "{:?}", text(&o));
    let s = summary(&dir.join("sweep"));
    let values: Vec<&str> = s["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["values"]["controller.q_filter"].as_str().unwrap())
        .collect();
    assert_eq!(
        values,
        [
            "{type=\"low-pass\", order=1, bandwidth=10}",
            "{type=\"identity\"}"
        ]
    );
}

#[test]
fn every_grid_point_is_checked_before_the_first_run() {
    let dir = scratch("r3_grid_first");
    let out = dir.join("sweep");
    // The bad point is the last; the others would run 20 s each.
    let start = Instant::now();
    let o = run(&args(&[
        "sweep",
        "scenes/paper-rapier/plant2-damped.toml",
        "--grid",
        "duration=20,21,0.005",
        "--grid",
        "control_period=0.01,0.02",
        "--set",
        "metrics.windows={}",
        "-j",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]));
    refused(
        &o,
        &["control_period", "duration=0.005, control_period=0.01"],
    );
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );
    assert!(!out.exists(), "nothing was written");
    assert!(crate::support::hidden_entries(&dir).is_empty());
}

#[test]
fn check_jobs_are_capped_at_the_machines_parallelism_with_a_warning() {
    let dir = scratch("r3_check_jobs");
    let o = run(&args(&[
        "check",
        PLANT2,
        "--bless",
        "--baselines",
        dir.join("b").to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
        "-j",
        "1000000",
    ]));
    let (_, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("-j 1000000") && stderr.contains("at a time"),
        "{stderr}"
    );
}

#[test]
fn check_runs_each_scene_once_under_one_name() {
    let dir = scratch("r3_check_names");
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(scenes.join("a")).unwrap();
    std::fs::create_dir_all(scenes.join("b")).unwrap();
    let text_of = std::fs::read_to_string(crate::support::root().join(PLANT2)).unwrap();
    std::fs::write(scenes.join("a/one.toml"), &text_of).unwrap();
    let check = |paths: &[&Path]| {
        let mut a = args(&[
            "check",
            "--bless",
            "--baselines",
            dir.join("baselines").to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        a.extend(paths.iter().map(|p| p.to_str().unwrap().to_string()));
        run(&a)
    };
    // The same file given twice, and through a symbolic link: one run.
    std::os::unix::fs::symlink(scenes.join("a"), scenes.join("b/link")).unwrap();
    let o = check(&[&scenes, &scenes.join("a/one.toml")]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("1 passed, 0 failed"), "{stdout}");
    // A symbolic link loop: an error, at once.
    std::fs::remove_file(scenes.join("b/link")).unwrap();
    std::os::unix::fs::symlink(&scenes, scenes.join("b/loop")).unwrap();
    let start = Instant::now();
    refused(&check(&[&scenes]), &["loop"]);
    assert!(start.elapsed() < Duration::from_secs(10));
    std::fs::remove_file(scenes.join("b/loop")).unwrap();
    // Two files with one `name`: they would share a baseline. An error naming both.
    std::fs::write(scenes.join("b/two.toml"), &text_of).unwrap();
    refused(
        &check(&[&scenes]),
        &["plant2-damped", "one.toml", "two.toml"],
    );
}
