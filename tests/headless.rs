//! Headless use of the binary: regression checks, sweeps and shards, the catalogue of bad
//! inputs, and interrupts.

#[path = "binary.rs"]
mod binary;

use std::path::Path;
use std::process::{Command, Output, Stdio};

use binary::{root, scratch, tddob};

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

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
    assert_eq!(one.len(), 12);
    assert!(one == two, "trajectories differ between -j 1 and -j 2");
}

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
    let rows: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("full/summary.json")).unwrap())
            .unwrap();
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

/// A bad input: what to run, and words the one-line message must contain.
struct Case {
    name: &'static str,
    /// Replaces `FROM` by `TO` in plant2's scene (or, with `None`, the CLI args say it all).
    edit: Option<(&'static str, &'static str)>,
    args: &'static [&'static str],
    expect: &'static [&'static str],
}

const PLANT2: &str = "scenes/paper/plant2-damped.toml";
const PANDA: &str = "scenes/arms/panda-payload.toml";

const CASES: &[Case] = &[
    Case {
        name: "malformed toml",
        edit: Some(("duration = 10.0", "duration = = 10")),
        args: &[],
        expect: &["line 14", "column"],
    },
    Case {
        name: "unknown key",
        edit: Some(("kd = 20.0", "kdd = 20.0")),
        args: &[],
        expect: &["controller.kdd", "did you mean `kd`"],
    },
    Case {
        name: "unknown top-level key",
        edit: Some(("duration = 10.0", "duration = 10.0\ndurration = 3")),
        args: &[],
        expect: &["durration", "did you mean `duration`"],
    },
    Case {
        name: "wrong type",
        edit: Some(("kp = 100.0", "kp = \"fast\"")),
        args: &[],
        expect: &["controller.kp"],
    },
    Case {
        name: "nan gain",
        edit: Some(("kp = 100.0", "kp = nan")),
        args: &[],
        expect: &["controller.kp", "NaN"],
    },
    Case {
        name: "negative gain",
        edit: Some(("kd = 20.0", "kd = -1.0")),
        args: &[],
        expect: &["controller.kd", "-1"],
    },
    Case {
        name: "zero nominal inertia",
        edit: Some(("nominal_inertia = 1.0", "nominal_inertia = 0.0")),
        args: &[],
        expect: &["controller.nominal_inertia"],
    },
    Case {
        name: "negative duration",
        edit: Some(("duration = 10.0", "duration = -1.0")),
        args: &[],
        expect: &["duration"],
    },
    Case {
        name: "nan control period",
        edit: Some(("control_period = 0.01", "control_period = nan")),
        args: &[],
        expect: &["control_period"],
    },
    Case {
        name: "unknown variant",
        edit: Some(("variant = \"td-direct\"", "variant = \"td-magic\"")),
        args: &[],
        expect: &["controller.variant", "td-magic"],
    },
    Case {
        name: "unknown plant type",
        edit: Some(("type = \"linear\"", "type = \"quantum\"")),
        args: &[],
        expect: &["plant", "quantum"],
    },
    Case {
        name: "negative mass",
        edit: Some(("mass = 1.0", "mass = -1.0")),
        args: &[],
        expect: &["plant.mass"],
    },
    Case {
        name: "unknown reference joint",
        edit: Some(("[reference.y]", "[reference.z]")),
        args: &[],
        expect: &["reference.z", "unknown joint"],
    },
    Case {
        name: "unknown disturbance joint",
        edit: Some(("joint = \"y\"\nvalue = -1.0", "joint = \"q\"\nvalue = -1.0")),
        args: &[],
        expect: &["disturbance[0].joint", "unknown joint `q`"],
    },
    Case {
        name: "q filter order 3",
        edit: Some((
            "switch_on_time = 5.0",
            "switch_on_time = 5.0\nq_filter = { type = \"low-pass\", order = 3, bandwidth = 10.0 }",
        )),
        args: &[],
        expect: &["q_filter.order"],
    },
    Case {
        name: "q filter zero bandwidth",
        edit: Some((
            "switch_on_time = 5.0",
            "switch_on_time = 5.0\nq_filter = { type = \"low-pass\", order = 1, bandwidth = 0.0 }",
        )),
        args: &[],
        expect: &["q_filter.bandwidth"],
    },
    Case {
        name: "bad metric window",
        edit: Some(("dob_on = [7.0, 10.0]", "dob_on = [10.0, 7.0]")),
        args: &[],
        expect: &["metrics.windows.dob_on"],
    },
    Case {
        name: "payload on a linear plant",
        edit: Some((
            "[metrics.windows]",
            "[[payload]]\nlink = \"x\"\nmass = 1.0\n\n[metrics.windows]",
        )),
        args: &[],
        expect: &["payload", "URDF"],
    },
    Case {
        name: "model-based variant on a linear plant",
        edit: None,
        args: &["run", PLANT2, "--set", "controller.variant=pd-gravity"],
        expect: &["controller.variant", "URDF"],
    },
    Case {
        name: "bad override syntax",
        edit: None,
        args: &["run", PLANT2, "--set", "controller.kp"],
        expect: &["--set controller.kp", "key=value"],
    },
    Case {
        name: "missing scene",
        edit: None,
        args: &["run", "scenes/none.toml"],
        expect: &["scenes/none.toml", "cannot read"],
    },
    Case {
        name: "payload on an unknown link",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "payload=[{link=\"panda_link99\", mass=1.0}]",
        ],
        expect: &["payload[0].link", "panda_link99"],
    },
    Case {
        name: "control period not a multiple of dt",
        edit: None,
        args: &["run", PANDA, "--set", "control_period=0.0015"],
        expect: &["control_period", "multiple"],
    },
    Case {
        name: "urdf missing",
        edit: None,
        args: &["run", PANDA, "--set", "plant.urdf=\"nowhere.urdf\""],
        expect: &["nowhere.urdf", "cannot read URDF"],
    },
    Case {
        name: "mimic joint not locked",
        edit: None,
        args: &["run", PANDA, "--set", "plant.locked_joints={}"],
        expect: &["panda_finger_joint2", "mimic"],
    },
    Case {
        name: "unknown locked joint",
        edit: None,
        args: &["run", PANDA, "--set", "plant.locked_joints={ghost=0.0}"],
        expect: &["ghost"],
    },
    Case {
        name: "negative sensor noise",
        edit: None,
        args: &["run", PANDA, "--set", "sensors.position_noise=-1"],
        expect: &["sensors.position_noise"],
    },
    Case {
        name: "empty grid",
        edit: None,
        args: &["sweep", PLANT2, "--grid", "controller.kp="],
        expect: &["--grid"],
    },
    Case {
        name: "shard 3/2",
        edit: None,
        args: &[
            "sweep",
            PLANT2,
            "--grid",
            "controller.kp=1,2",
            "--shard",
            "3/2",
        ],
        expect: &["--shard 3/2"],
    },
    Case {
        name: "unwritable output folder",
        edit: None,
        args: &["run", PLANT2, "--out", "/proc/tddob-out"],
        expect: &["/proc/tddob-out"],
    },
    Case {
        name: "inspect with a wrong q",
        edit: None,
        args: &[
            "inspect",
            "robots/planar_2link/planar_2link.urdf",
            "--q",
            "1,2,3",
        ],
        expect: &["--q", "2"],
    },
    Case {
        name: "merge of a non-sweep folder",
        edit: None,
        args: &["merge", "--out", "/tmp/tddob-merge", "robots"],
        expect: &["summary.json"],
    },
];

#[test]
fn every_bad_input_gets_one_clear_message_and_exit_code_2() {
    assert!(CASES.len() >= 25);
    let dir = scratch("bad_inputs");
    let original = std::fs::read_to_string(root().join(PLANT2)).unwrap();
    for (i, case) in CASES.iter().enumerate() {
        let scene = dir.join(format!("case{i}.toml"));
        let args: Vec<String> = match case.edit {
            Some((from, to)) => {
                assert!(
                    original.contains(from),
                    "{}: edit does not apply",
                    case.name
                );
                std::fs::write(&scene, original.replacen(from, to, 1)).unwrap();
                [
                    "run",
                    scene.to_str().unwrap(),
                    "--out",
                    dir.join(format!("out{i}")).to_str().unwrap(),
                ]
                .map(String::from)
                .to_vec()
            }
            None => case.args.iter().map(|s| s.to_string()).collect(),
        };
        let o = tddob(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let (_, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{}: {stderr}", case.name);
        assert!(!stderr.contains("panicked"), "{}: {stderr}", case.name);
        assert_eq!(
            stderr.trim().lines().count(),
            1,
            "{}: one message expected: {stderr}",
            case.name
        );
        for word in case.expect {
            assert!(
                stderr.contains(word),
                "{}: `{word}` missing in {stderr}",
                case.name
            );
        }
        if case.edit.is_some() {
            assert!(
                stderr.contains(scene.to_str().unwrap()),
                "{}: file not named: {stderr}",
                case.name
            );
        }
    }
}

#[test]
fn ctrl_c_leaves_a_readable_recording_and_trajectory() {
    let dir = scratch("interrupt");
    let child = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args([
            "run",
            "scenes/paper-rapier/plant2-damped.toml",
            "--set",
            "duration=1000",
            "--out",
            dir.to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let it run, then interrupt as a terminal would.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert!(rows > 10, "{rows} rows");
    assert!(
        csv.lines().last().unwrap().split(',').count() == 9,
        "last row is complete"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["interrupted_at"].as_f64().unwrap() > 0.0);
    let entities =
        tddob::recording::entity_paths(&dir.join("recording.rrd")).expect("readable recording");
    assert!(entities.contains("/tracking/q"), "{entities:?}");
}
