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
    assert_eq!(one.len(), 14);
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

/// A bad input: what to run, and words the one-line message must contain.
struct Case {
    name: &'static str,
    /// Replaces `FROM` by `TO` in plant2's scene (or, with `None`, the CLI args say it all).
    edit: Option<(&'static str, &'static str)>,
    args: &'static [&'static str],
    expect: &'static [&'static str],
}

/// A bad URDF: `FROM` replaced by `TO` in the 2-link arm, run by the planar-paper scene.
struct UrdfCase {
    name: &'static str,
    edit: (&'static str, &'static str),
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
    Case {
        name: "huge actuation delay",
        edit: None,
        args: &["run", PANDA, "--set", "sensors.actuation_delay=1000000000"],
        expect: &["sensors.actuation_delay", "limit"],
    },
    Case {
        name: "a billion samples",
        edit: None,
        args: &[
            "run",
            PLANT2,
            "--set",
            "duration=1e9",
            "--set",
            "control_period=1e-6",
        ],
        expect: &["duration", "limit"],
    },
    Case {
        name: "a linear plant run for a year in long periods",
        edit: None,
        args: &[
            "run",
            PLANT2,
            "--set",
            "duration=3e7",
            "--set",
            "control_period=100",
            "--set",
            "metrics.windows={}",
        ],
        expect: &["duration", "linear plant", "limit"],
    },
    Case {
        name: "a billion solver iterations",
        edit: None,
        args: &["run", PANDA, "--set", "plant.solver_iterations=1000000000"],
        expect: &["plant.solver_iterations"],
    },
    Case {
        name: "a million physics steps per sample",
        edit: None,
        args: &["run", PANDA, "--set", "plant.physics_dt=1e-9"],
        expect: &["plant.physics_dt", "limit"],
    },
    Case {
        name: "scene is an endless file",
        edit: None,
        args: &["run", "/dev/zero"],
        expect: &["/dev/zero", "limit"],
    },
    Case {
        name: "negative cylinder length",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "obstacle=[{shape=\"cylinder\", radius=0.1, length=-1.0, position=[1,0,0]}]",
        ],
        expect: &["obstacle[0].length", "> 0"],
    },
    Case {
        name: "zero box half extent",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "obstacle=[{shape=\"box\", half_extents=[0.1,0.0,0.1], position=[1,0,0]}]",
        ],
        expect: &["obstacle[0].half_extents[1]"],
    },
    Case {
        name: "huge wrench damping",
        edit: None,
        args: &["run", PANDA, "--set", "estimator.wrench_damping=1e300"],
        expect: &["estimator.wrench_damping", "at most"],
    },
    Case {
        name: "hull of three vertices",
        edit: None,
        args: &["run", PANDA, "--set", "plant.hull_vertices=3"],
        expect: &["plant.hull_vertices", "at least 4"],
    },
    Case {
        name: "unknown estimator",
        edit: None,
        args: &["run", PANDA, "--set", "estimator.type=\"kalman\""],
        expect: &["estimator.type", "momentum", "td-dob"],
    },
    Case {
        name: "zero estimator bandwidth",
        edit: None,
        args: &["run", PANDA, "--set", "estimator.bandwidth=0"],
        expect: &["estimator.bandwidth", "> 0"],
    },
    Case {
        name: "negative collision threshold",
        edit: None,
        args: &["run", PANDA, "--set", "estimator.threshold=-2"],
        expect: &["estimator.threshold", "> 0", "-2"],
    },
    Case {
        name: "estimator threshold for an unknown joint",
        edit: None,
        args: &["run", PANDA, "--set", "estimator.threshold={elbow=1}"],
        expect: &["estimator.threshold.elbow", "unknown joint"],
    },
    Case {
        name: "unknown contact link",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "estimator.contact_link=\"panda_wrist\"",
        ],
        expect: &["estimator.contact_link", "panda_wrist"],
    },
    Case {
        name: "contact link on a linear plant",
        edit: None,
        args: &["run", PLANT2, "--set", "estimator.contact_link=\"link\""],
        expect: &["estimator.contact_link", "URDF"],
    },
    Case {
        name: "negative wrench damping",
        edit: None,
        args: &["run", PANDA, "--set", "estimator.wrench_damping=-1"],
        expect: &["estimator.wrench_damping"],
    },
    Case {
        name: "negative friction",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "obstacle=[{shape=\"sphere\", radius=0.1, position=[1,0,0], friction=-0.5}]",
        ],
        expect: &["obstacle[0].friction"],
    },
    Case {
        name: "nan gravity",
        edit: None,
        args: &["run", PANDA, "--set", "plant.gravity=[0,0,nan]"],
        expect: &["plant.gravity[2]", "NaN"],
    },
    Case {
        name: "infinite payload com",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "payload=[{link=\"panda_hand\", mass=1.0, com=[inf,0,0]}]",
        ],
        expect: &["payload[0].com[0]", "finite"],
    },
    Case {
        name: "nan wrench force",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "wrench=[{link=\"panda_hand\", force=[nan,0,0], start=1.0, end=2.0}]",
        ],
        expect: &["wrench[0].force[0]"],
    },
    Case {
        name: "wrench that ends before it starts",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "wrench=[{link=\"panda_hand\", force=[1,0,0], start=2.0, end=1.0}]",
        ],
        expect: &["wrench[0].end"],
    },
    Case {
        name: "nan reference amplitude",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "reference.panda_joint1.amplitude=nan",
        ],
        expect: &["reference.panda_joint1.amplitude"],
    },
    Case {
        name: "nan step time",
        edit: Some(("time = 0.0", "time = nan")),
        args: &[],
        expect: &["reference.y.time", "NaN"],
    },
    Case {
        name: "nan disturbance value",
        edit: Some(("value = -1.0", "value = nan")),
        args: &[],
        expect: &["disturbance[0].value"],
    },
    Case {
        name: "disturbance that ends before it starts",
        edit: Some(("value = -1.0", "value = -1.0\nstart = 3.0\nend = 2.0")),
        args: &[],
        expect: &["disturbance[0].end"],
    },
    Case {
        name: "disturbance after the run",
        edit: Some(("value = -1.0", "value = -1.0\nstart = 30.0")),
        args: &[],
        expect: &["disturbance[0].start", "never"],
    },
    Case {
        name: "infinite initial position",
        edit: Some((
            "stiffness = 10.0",
            "stiffness = 10.0\ninitial_position = inf",
        )),
        args: &[],
        expect: &["plant.initial_position", "finite"],
    },
    Case {
        name: "negative payload inertia",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "payload=[{link=\"panda_hand\", mass=1.0, inertia=[-0.1,0.1,0.1]}]",
        ],
        expect: &["payload[0].inertia"],
    },
    Case {
        name: "payload inertia breaking the triangle inequality",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "payload=[{link=\"panda_hand\", mass=1.0, inertia=[0.1,0.1,0.5]}]",
        ],
        expect: &["payload[0].inertia", "sum"],
    },
    Case {
        name: "payload attached after the run",
        edit: None,
        args: &["run", PANDA, "--set", "payload.0.attach=99"],
        expect: &["payload[0].attach", "never"],
    },
    Case {
        name: "control period longer than the run",
        edit: Some(("control_period = 0.01", "control_period = 20.0")),
        args: &[],
        expect: &["control_period", "longer than the run"],
    },
    Case {
        name: "nan base position",
        edit: None,
        args: &["run", PANDA, "--set", "plant.base_position=[nan,0,0]"],
        expect: &["plant.base_position[0]"],
    },
    Case {
        name: "nan base rpy",
        edit: None,
        args: &["run", PANDA, "--set", "plant.base_rpy=[0,nan,0]"],
        expect: &["plant.base_rpy[1]"],
    },
    Case {
        name: "nan initial position of a joint",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "plant.initial_position.panda_joint2=nan",
        ],
        expect: &["plant.initial_position.panda_joint2"],
    },
    Case {
        name: "nan locked joint",
        edit: None,
        args: &[
            "run",
            PANDA,
            "--set",
            "plant.locked_joints.panda_finger_joint1=nan",
        ],
        expect: &["plant.locked_joints.panda_finger_joint1"],
    },
    Case {
        name: "gain of the wrong shape",
        edit: Some(("kp = 100.0", "kp = [1, 2]")),
        args: &[],
        expect: &[
            "controller.kp",
            "a number, or a table of numbers by joint name",
        ],
    },
    Case {
        name: "a name that is a path",
        edit: None,
        args: &["run", PLANT2, "--set", "name=\"../../escaped\""],
        expect: &["name", "not a name"],
    },
    Case {
        name: "an absolute name",
        edit: None,
        args: &["run", PLANT2, "--set", "name=\"/tmp/escaped\""],
        expect: &["name", "not a name"],
    },
    Case {
        name: "malformed viewer url",
        edit: None,
        args: &["run", PLANT2, "--connect", "http//nowhere"],
        expect: &["--connect", "viewer URL"],
    },
    Case {
        name: "repeated grid key",
        edit: None,
        args: &[
            "sweep",
            PLANT2,
            "--grid",
            "controller.kp=1,2",
            "--grid",
            "controller.kp=3",
        ],
        expect: &["--grid controller.kp", "twice"],
    },
    Case {
        name: "inertia floor of 1",
        edit: None,
        args: &["run", PANDA, "--set", "plant.inertia_floor=1.0"],
        expect: &["plant.inertia_floor"],
    },
    Case {
        name: "unknown inertia repair",
        edit: None,
        args: &["run", PANDA, "--set", "plant.inertia_repair=\"maybe\""],
        expect: &["plant.inertia_repair", "maybe", "degenerate"],
    },
];

const URDF_CASES: &[UrdfCase] = &[
    UrdfCase {
        name: "negative collision radius",
        edit: (
            "<cylinder radius=\"0.02\" length=\"0.5\"/>",
            "<cylinder radius=\"-0.1\" length=\"0.5\"/>",
        ),
        expect: &["link link1 collision 0", "cylinder radius"],
    },
    UrdfCase {
        name: "zero box size",
        edit: (
            "<cylinder radius=\"0.02\" length=\"0.4\"/>",
            "<box size=\"0.1 0 0.1\"/>",
        ),
        expect: &["link link2 collision 0", "box size y"],
    },
    UrdfCase {
        name: "not positive semi-definite inertia",
        edit: ("ixx=\"0.0004\"", "ixx=\"-0.48\""),
        expect: &["link link1", "positive semi-definite"],
    },
    UrdfCase {
        name: "inertia breaking the triangle inequality",
        edit: ("ixx=\"0.0004\"", "ixx=\"0.5\""),
        expect: &["link link1", "triangle"],
    },
    UrdfCase {
        name: "lower limit above the upper",
        edit: (
            "lower=\"-3.2\" upper=\"3.2\" effort=\"60\"",
            "lower=\"1\" upper=\"-1\" effort=\"60\"",
        ),
        expect: &["joint shoulder", "lower <= upper"],
    },
    UrdfCase {
        name: "negative effort",
        edit: ("effort=\"60\"", "effort=\"-60\""),
        expect: &["joint shoulder", "effort"],
    },
    UrdfCase {
        name: "two joints with one name",
        edit: ("<joint name=\"elbow\"", "<joint name=\"shoulder\""),
        expect: &["joint shoulder", "two joints"],
    },
    UrdfCase {
        name: "nan joint origin",
        edit: (
            "<origin xyz=\"0.5 0 0\" rpy=\"0 0 0\"/>",
            "<origin xyz=\"nan 0 0\" rpy=\"0 0 0\"/>",
        ),
        expect: &["joint elbow", "origin"],
    },
    UrdfCase {
        name: "nan inertial origin",
        edit: (
            "<origin xyz=\"0.25 0 0\" rpy=\"0 0 0\"/>",
            "<origin xyz=\"0.25 inf 0\" rpy=\"0 0 0\"/>",
        ),
        expect: &["link link1 inertial", "origin"],
    },
    UrdfCase {
        name: "zero axis on a moving joint",
        edit: (
            "<axis xyz=\"0 1 0\"/>\n    <limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\"",
            "<axis xyz=\"0 0 0\"/>\n    <limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\"",
        ),
        expect: &["joint elbow", "axis"],
    },
    UrdfCase {
        name: "negative joint damping",
        edit: ("<limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\" velocity=\"10\"/>", "<limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\" velocity=\"10\"/><dynamics damping=\"-1\"/>"),
        expect: &["joint elbow", "damping"],
    },
    UrdfCase {
        name: "mimic with a nan multiplier",
        edit: ("<limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\" velocity=\"10\"/>", "<limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\" velocity=\"10\"/><mimic joint=\"shoulder\" multiplier=\"nan\"/>"),
        expect: &["joint elbow <mimic>", "finite"],
    },
    UrdfCase {
        name: "mimic of an unknown joint",
        edit: ("<limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\" velocity=\"10\"/>", "<limit lower=\"-3.2\" upper=\"3.2\" effort=\"30\" velocity=\"10\"/><mimic joint=\"wrist\"/>"),
        expect: &["joint elbow <mimic>", "wrist"],
    },
    UrdfCase {
        name: "mesh scaled to nothing",
        edit: ("<geometry><cylinder radius=\"0.02\" length=\"0.4\"/></geometry>", "<geometry><mesh filename=\"x.stl\" scale=\"0 1 1\"/></geometry>"),
        expect: &["link link2 collision 0", "scale"],
    },
    UrdfCase {
        name: "missing mesh",
        edit: ("<geometry><cylinder radius=\"0.02\" length=\"0.4\"/></geometry>", "<geometry><mesh filename=\"meshes/none.stl\"/></geometry>"),
        expect: &["link link2 collision 0", "meshes/none.stl", "not found"],
    },
    UrdfCase {
        name: "a joint that is its own parent (found by fuzzing: it hung)",
        edit: ("<child link=\"link2\"/>", "<child link=\"link1\"/>"),
        expect: &["link link1", "two joints"],
    },
    UrdfCase {
        name: "a loop beside the tree",
        edit: ("<parent link=\"link1\"/>\n    <child link=\"link2\"/>", "<parent link=\"link2\"/>\n    <child link=\"link2\"/>"),
        expect: &["link link2", "loop"],
    },
    UrdfCase {
        name: "mesh outside its package",
        edit: (
            "<geometry><cylinder radius=\"0.02\" length=\"0.4\"/></geometry>",
            "<geometry><mesh filename=\"package://planar_2link/../../../etc/passwd\"/></geometry>",
        ),
        expect: &["link link2 collision 0", "leaves its package"],
    },
];

#[test]
fn every_bad_urdf_gets_one_clear_message_and_exit_code_2() {
    let dir = scratch("bad_urdfs");
    let original =
        std::fs::read_to_string(root().join("robots/planar_2link/planar_2link.urdf")).unwrap();
    for (i, case) in URDF_CASES.iter().enumerate() {
        let (from, to) = case.edit;
        assert!(
            original.contains(from),
            "{}: edit does not apply",
            case.name
        );
        let urdf = dir.join("planar_2link").join(format!("case{i}.urdf"));
        std::fs::create_dir_all(urdf.parent().unwrap()).unwrap();
        std::fs::write(&urdf, original.replacen(from, to, 1)).unwrap();
        let o = tddob(&[
            "run",
            "scenes/arms/planar-paper.toml",
            "--set",
            &format!("plant.urdf=\"{}\"", urdf.display()),
            "--out",
            dir.join(format!("out{i}")).to_str().unwrap(),
        ]);
        let (_, stderr) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{}: {stderr}", case.name);
        assert_eq!(stderr.trim().lines().count(), 1, "{}: {stderr}", case.name);
        assert!(!stderr.contains("panicked"), "{}: {stderr}", case.name);
        assert!(
            stderr.contains(urdf.to_str().unwrap()),
            "{}: file not named: {stderr}",
            case.name
        );
        for word in case.expect {
            assert!(
                stderr.contains(word),
                "{}: `{word}` missing in {stderr}",
                case.name
            );
        }
    }
}

#[test]
fn every_bad_input_gets_one_clear_message_and_exit_code_2() {
    assert!(CASES.len() >= 60);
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
        for internal in [
            "PerJoint",
            "QFilterSpec",
            "untagged",
            "NominalInertia",
            "\\\"",
        ] {
            assert!(
                !stderr.contains(internal),
                "{}: internal name in {stderr}",
                case.name
            );
        }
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
    // The run stages its folder beside `dir`, so both live in a scratch folder of their own.
    let dir = scratch("interrupt").join("run");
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
    // Once rows reach the file (the writer's first block), interrupt as a terminal would.
    binary::wait_for_file(dir.parent().unwrap(), "trajectory.csv", 70_000);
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
        csv.lines().last().unwrap().split(',').count() == 11,
        "last row is complete"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["interrupted_at"].as_f64().unwrap() > 0.0);
    let entities =
        tddob::recording::entity_paths(&dir.join("recording.rrd")).expect("readable recording");
    assert!(entities.contains("/tracking/y/q"), "{entities:?}");
}

/// Every file below `dir`, by relative path, with its bytes.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(base, &path, out);
            } else {
                let name = path.strip_prefix(base).unwrap().display().to_string();
                out.push((name, std::fs::read(&path).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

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
fn ctrl_c_in_a_sweep_writes_the_summary_of_the_runs_that_finished() {
    let dir = scratch("sweep_interrupt");
    let child = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args([
            "sweep",
            "scenes/paper-rapier/plant2-damped.toml",
            "--grid",
            "controller.kp=10,20,30,40,50,60,70,80",
            "--set",
            "duration=10",
            "-j",
            "1",
            "--out",
            dir.join("sweep").to_str().unwrap(),
        ])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the first run has finished (its metrics written), interrupt.
    binary::wait_for_file(&dir, "metrics.json", 1);
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["sweep"]["interrupted"], true);
    let runs = summary["runs"].as_array().unwrap().len();
    assert!(runs < 8, "{runs} runs finished");
    let csv = std::fs::read_to_string(dir.join("sweep/summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), runs + 1);
}
