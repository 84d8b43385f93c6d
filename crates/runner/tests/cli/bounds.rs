//! Every size is bounded before work, products of sizes too (issue 27, class 4): a sweep's
//! summary (runs × windows) within the bound its readers accept, a trajectory's line length in
//! `plot`, the arm's collision shapes × obstacles, the meshes a recording holds, a scene's
//! tables. The resource cases run under a 2 GiB address-space limit and must end at once.

use std::io::Write;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::{refused, root, scratch, tddob, text, PLANT2};

const PLANAR: &str = "scenes/arms/planar-paper.toml";

/// `tddob ARGS` under a 2 GiB address-space limit; it must end within 30 s.
fn within_2_gib(args: &[&str]) -> std::process::Output {
    let start = Instant::now();
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2097152; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_tddob"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        start.elapsed() < Duration::from_secs(30),
        "{args:?}: {:?}",
        start.elapsed()
    );
    o
}

/// A sparse file of `len` bytes that starts with `head` (the rest reads as NULs).
fn sparse(path: &std::path::Path, head: &[u8], len: u64) {
    let mut f = std::fs::File::create(path).unwrap();
    f.write_all(head).unwrap();
    f.set_len(len).unwrap();
}

#[test]
fn plot_refuses_a_line_past_its_bound_before_holding_it() {
    let dir = scratch("plot_line_bound");
    // 1 GiB of NULs without a newline (the header), and one field of 1 GiB.
    for (name, head) in [("nuls", &b""[..]), ("field", &b"t,q.j\n0,"[..])] {
        let run = dir.join(name);
        std::fs::create_dir_all(&run).unwrap();
        sparse(&run.join("trajectory.csv"), head, 1 << 30);
        let figure = run.join("plot.svg");
        let o = within_2_gib(&[
            "plot",
            run.to_str().unwrap(),
            "--out",
            figure.to_str().unwrap(),
        ]);
        refused(&o, &["trajectory.csv", "longer than the limit of 1 MiB"]);
        assert!(!figure.exists(), "{name}");
    }
}

/// Plant 2's scene with `windows` metric windows of 1 s each.
fn with_windows(dir: &std::path::Path, windows: usize) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join(PLANT2)).unwrap();
    let table: String = (0..windows)
        .map(|i| format!("w{i} = [0.0, 1.0]\n"))
        .collect();
    let text = text.replace("dob_off = [3.0, 5.0]\ndob_on = [7.0, 10.0]\n", &table);
    assert!(text.contains("w999 = "));
    let scene = dir.join("windows.toml");
    std::fs::write(&scene, text).unwrap();
    scene
}

#[test]
fn a_sweep_whose_summary_could_pass_its_readers_bound_is_refused_before_it_runs() {
    let dir = scratch("summary_bound");
    let scene = with_windows(&dir, 1000);
    // 400 runs × 1003 windows of one joint: about 290 MB of summary, past the 256 MiB that
    // plot and merge read.
    let values: Vec<String> = (1..=400).map(|k| k.to_string()).collect();
    let grid = format!("controller.kp={}", values.join(","));
    let out = dir.join("sweep");
    let start = Instant::now();
    let o = tddob(&[
        "sweep",
        scene.to_str().unwrap(),
        "--grid",
        &grid,
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(
        &o,
        &[
            "--grid",
            "400 runs",
            "1003 metric windows",
            "limit of 256 MiB that plot and merge read",
        ],
    );
    assert!(
        start.elapsed() < Duration::from_secs(60),
        "{:?}",
        start.elapsed()
    );
    assert!(!out.exists());
    // Two runs are written, and each row stays within the bound the sweep assumed for it.
    let o = tddob(&[
        "sweep",
        scene.to_str().unwrap(),
        "--grid",
        "controller.kp=1,100",
        "--set",
        "duration=1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let summary = tddob::sweep::read_summary(&out.join("summary.json")).unwrap();
    let windows: Vec<String> = summary.runs[0]
        .metrics
        .keys()
        .filter_map(|k| {
            k.strip_prefix("joints.y.windows.")?
                .strip_suffix(".samples")
                .map(str::to_string)
        })
        .collect();
    assert_eq!(
        windows.len(),
        1002,
        "the 1000, `all` and `before_switch_on`"
    );
    for row in &summary.runs {
        let bytes = serde_json::to_string_pretty(row).unwrap().len() as u64;
        let bound = tddob::sweep::row_bytes_bound(
            &["y".to_string()],
            &windows,
            &[("controller.kp".to_string(), "100".to_string())],
        );
        assert!(bytes <= bound, "a row of {bytes} bytes, bound {bound}");
    }
}

#[test]
fn a_scene_table_past_the_entry_bound_is_refused() {
    let dir = scratch("table_bound");
    let scene = with_windows(&dir, 1001);
    let o = tddob(&[
        "run",
        scene.to_str().unwrap(),
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    refused(
        &o,
        &[
            "metrics.windows",
            "1001 entries, more than the limit of 1000",
        ],
    );
}

/// The 2-link arm with `extra` added to link 2 (after its inertial), in `dir`.
fn planar_with(dir: &std::path::Path, extra: &str) -> String {
    let urdf = std::fs::read_to_string(root().join("robots/planar_2link/planar_2link.urdf"))
        .unwrap()
        .replacen(
            "</inertial>\n    <collision>\n      <origin xyz=\"0.2 0 0\"",
            &format!("</inertial>\n{extra}\n    <collision>\n      <origin xyz=\"0.2 0 0\""),
            1,
        );
    assert!(urdf.contains(extra));
    let path = dir.join("arm.urdf");
    std::fs::write(&path, urdf).unwrap();
    format!("plant.urdf=\"{}\"", path.display())
}

#[test]
fn collision_shapes_times_obstacles_and_their_meshes_are_bounded_at_load() {
    let dir = scratch("shape_bound");
    let boxes =
        "<collision><geometry><box size=\"0.01 0.01 0.01\"/></geometry></collision>".repeat(10_000);
    let urdf = planar_with(&dir, &boxes);
    let obstacle =
        "obstacle=[{shape=\"box\", half_extents=[0.1, 0.1, 0.1], position=[2.0, 0.0, 0.0]}]";
    let o = within_2_gib(&[
        "run",
        PLANAR,
        "--set",
        &urdf,
        "--set",
        obstacle,
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    refused(
        &o,
        &[
            "obstacle",
            "10002 collision shapes × 1 obstacles",
            "limit of 10000",
        ],
    );
    // 300 collision shapes of one 1 MiB mesh: 300 MiB to read for their hulls.
    sparse(&dir.join("c.stl"), b"solid c\n", 1 << 20);
    let mesh = "<collision><geometry><mesh filename=\"c.stl\"/></geometry></collision>";
    let urdf = planar_with(&dir, &mesh.repeat(300));
    let o = within_2_gib(&[
        "run",
        PLANAR,
        "--set",
        &urdf,
        "--set",
        obstacle,
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    refused(
        &o,
        &[
            "obstacle",
            "300 collision meshes take 300 MiB",
            "limit of 256 MiB",
        ],
    );
}

#[test]
fn the_meshes_a_recording_holds_are_bounded_before_one_is_read() {
    let dir = scratch("mesh_bound");
    // 300 visuals of one 1 MiB mesh: 300 MiB drawn.
    sparse(&dir.join("m.stl"), b"solid m\n", 1 << 20);
    let visual = "<visual><geometry><mesh filename=\"m.stl\"/></geometry></visual>";
    let urdf = planar_with(&dir, &visual.repeat(300));
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            PLANAR,
            "--set",
            &urdf,
            "--set",
            "duration=0.1",
            "--set",
            "metrics.windows={}",
            "--out",
        ];
        let out = dir.join("run");
        let out = out.to_str().unwrap().to_string();
        args.push(&out);
        args.extend_from_slice(extra);
        within_2_gib(&args)
    };
    refused(
        &run(&[]),
        &[
            "the arm's 300 drawn meshes take 300 MiB",
            "limit of 256 MiB a recording holds",
        ],
    );
    // Without a recording no mesh is read.
    let o = run(&["--no-recording"]);
    assert!(o.status.success(), "{:?}", text(&o));
    // A comparison draws the arm once per controller in one recording: 100 visuals × 3.
    let urdf_100 = planar_with(&dir, &visual.repeat(100));
    let out = dir.join("compare");
    let o = within_2_gib(&[
        "compare",
        PLANAR,
        "--controllers",
        "pd,td-delayed,td-direct",
        "--set",
        &urdf_100,
        "--set",
        "duration=0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(
        &o,
        &["take 300 MiB (the arm drawn 3 times)", "limit of 256 MiB"],
    );
    assert!(!out.exists());
    // One visual mesh of 3 GiB.
    sparse(&dir.join("m.stl"), b"solid m\n", 3 << 30);
    let urdf_one = planar_with(&dir, visual);
    let out = dir.join("run3");
    let o = within_2_gib(&[
        "run",
        PLANAR,
        "--set",
        &urdf_one,
        "--set",
        "duration=0.1",
        "--set",
        "metrics.windows={}",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(
        &o,
        &["m.stl", "mesh of 3072 MiB, more than the limit of 256 MiB"],
    );
}
