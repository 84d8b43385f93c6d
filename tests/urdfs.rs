//! The URDFs people bring: exporter quirks, degenerate and impossible inertias, mimic joints,
//! continuous joints, heavy payloads. Each fixture in `tests/urdfs/` is a small synthetic URDF
//! for one feature.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use tddob_model::{self as robot, InertiaPolicy, InertiaRepair, LoadOptions, RobotModel};
use tddob_sim::{Arm, ArmOptions};
use tddob_tests::{run_text, scene_path};

fn fixture(name: &str) -> PathBuf {
    scene_path(&format!("tests/urdfs/{name}"))
}

fn load(path: &Path, options: &LoadOptions) -> RobotModel {
    robot::load(path, options).unwrap_or_else(|e| panic!("{e}"))
}

/// `M(q)` and `g(q)` of the URDF model at `q`.
fn dynamics(model: RobotModel, q: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
    let mut arm = Arm::new(model, ArmOptions::default()).unwrap();
    arm.set_state(q, &vec![0.0; q.len()]);
    let (m, g) = arm.nominal_dynamics();
    (m, g.as_slice().to_vec())
}

fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax()
}

/// A scene for a fixture arm: hold q0 for `duration` s under `variant` at 1 kHz.
fn scene(urdf: &Path, duration: f64, variant: &str, extra: &str) -> String {
    format!(
        r#"
duration = {duration}
control_period = 0.001
[plant]
type = "urdf"
urdf = "{}"
{extra}
[controller]
variant = "{variant}"
kp = 400.0
kd = 40.0
nominal_inertia = "mass-matrix"
"#,
        urdf.display()
    )
}

fn scene_file(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("urdfs");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn an_exporters_urdf_loads_and_is_the_arm_it_describes() {
    // world link, fixed joints with zero and NaN axes, two fixed adapters between the moving
    // joints, links without inertial, textures, a scaled OBJ mesh, <transmission>, <gazebo>,
    // <ros2_control>: the same 2-link arm as robots/planar_2link, so the same dynamics.
    let exported = load(&fixture("exporter_arm.urdf"), &LoadOptions::default());
    assert_eq!(exported.dof_names(), ["shoulder", "elbow"]);
    let reference = load(
        &scene_path("robots/planar_2link/planar_2link.urdf"),
        &LoadOptions::default(),
    );
    for q in [[0.0, 0.0], [0.7, -1.2], [-2.0, 2.5]] {
        let (m1, g1) = dynamics(exported.clone(), &q);
        let (m2, g2) = dynamics(reference.clone(), &q);
        assert!(relative(&m1, &m2) < 1e-12, "M at {q:?}: {m1} vs {m2}");
        for (a, b) in g1.iter().zip(&g2) {
            assert!((a - b).abs() < 1e-12 * 20.0, "g at {q:?}: {g1:?} vs {g2:?}");
        }
    }
    // A file:// mesh path loads the same mesh.
    let text = std::fs::read_to_string(fixture("exporter_arm.urdf")).unwrap();
    let absolute = text.replace(
        "filename=\"cube.obj\"",
        &format!("filename=\"file://{}\"", fixture("cube.obj").display()),
    );
    let model = robot::parse(
        &absolute,
        &scene_file("file_uri.urdf"),
        &LoadOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(model.links[1].collisions.len(), 1);
}

#[test]
fn a_rod_with_a_zero_moment_is_raised_to_the_floor_and_holds() {
    let rod = fixture("roll_arm.urdf");
    let repaired = load(&rod, &LoadOptions::default());
    assert!(
        repaired
            .warnings
            .iter()
            .any(|w| w.contains("link rod") && w.contains("raised to")),
        "{:?}",
        repaired.warnings
    );
    // The repair moves M(q) by < 1e-6 relative and g(q) not at all: compare with the tensor as
    // written (a floor of 1e-300 changes nothing a double can hold).
    let as_written = load(
        &rod,
        &LoadOptions {
            inertia: InertiaPolicy {
                floor: 1e-300,
                ..InertiaPolicy::default()
            },
            ..LoadOptions::default()
        },
    );
    for q in [[0.0, 0.0], [0.5, -0.8], [2.0, 1.4]] {
        let (m1, g1) = dynamics(repaired.clone(), &q);
        let (m2, g2) = dynamics(as_written.clone(), &q);
        assert!(
            relative(&m1, &m2) < 1e-6,
            "M moved by {}",
            relative(&m1, &m2)
        );
        assert!(relative(&m1, &m2) > 0.0, "the repair should change M");
        assert_eq!(g1, g2);
    }
    // Simulated: with the repair, PD + g(q) holds the arm for 5 s; as written (M singular on
    // the roll joint) it diverges within a few steps.
    let path = scene_file("rod.toml");
    let text = scene(&rod, 5.0, "pd-gravity", "initial_position = { roll = 0.3 }");
    let (rows, outcome) = run_text(&path, &text, &[]);
    assert!(outcome.divergence.is_none(), "{:?}", outcome.divergence);
    let worst = rows.worst_error();
    assert!(worst < 1e-3, "max |e| = {worst}");
    // As written, the roll joint moves no inertia: the m̂ derived from M(q0) (2e-302) is
    // refused, and with m̂ given the arm diverges at once.
    let as_written = ["plant.inertia_floor=1e-300".to_string()];
    let loaded = tddob_lab::scene::parse(&path, &text, &as_written).unwrap();
    let e = tddob_lab::build(&loaded)
        .err()
        .expect("m̂ out of range")
        .to_string();
    assert!(
        e.contains("controller.nominal_inertia") && e.contains("`roll`"),
        "{e}"
    );
    let given = [
        "plant.inertia_floor=1e-300",
        "controller.nominal_inertia=1.0",
    ];
    let (_, outcome) = run_text(&path, &text, &given);
    let (time, _) = outcome.divergence.expect("as written the arm diverges");
    assert!(time < 0.05, "diverged at {time} s");
}

#[test]
fn repair_off_turns_degenerate_and_impossible_tensors_into_errors() {
    let off = LoadOptions {
        inertia: InertiaPolicy {
            repair: InertiaRepair::Off,
            ..InertiaPolicy::default()
        },
        ..LoadOptions::default()
    };
    let e = robot::load(&fixture("roll_arm.urdf"), &off)
        .unwrap_err()
        .to_string();
    assert!(e.contains("link rod") && e.contains("degenerate"), "{e}");
    let impossible = fixture("impossible_inertia.urdf");
    let e = robot::load(&impossible, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("link table") && e.contains("triangle"), "{e}");
    let all = LoadOptions {
        inertia: InertiaPolicy {
            repair: InertiaRepair::All,
            ..InertiaPolicy::default()
        },
        ..LoadOptions::default()
    };
    let model = load(&impossible, &all);
    let i = model.links[1].inertial.unwrap().inertia;
    let mut e: Vec<f64> = nalgebra::SymmetricEigen::new(i)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    e.sort_by(f64::total_cmp);
    assert!(e[0] + e[1] >= e[2] * (1.0 - 1e-12), "{e:?}");
    assert!(model.warnings.iter().any(|w| w.contains("link table")));
}

#[test]
fn a_gripper_with_a_mimic_joint_runs_with_its_fingers_held() {
    let gripper = fixture("gripper.urdf");
    let path = scene_file("gripper.toml");
    let text = scene(
        &gripper,
        1.0,
        "td-delayed",
        "initial_position = { wrist = 0.4, finger_left_joint = 0.03 }",
    );
    let (rows, outcome) = run_text(&path, &text, &[]);
    assert!(outcome.divergence.is_none(), "{:?}", outcome.divergence);
    assert_eq!(rows.all[0].len(), 1, "only the wrist moves");
    // The follower is held where its leader's initial position puts it.
    let model = load(
        &gripper,
        &LoadOptions {
            initial: [("finger_left_joint".to_string(), 0.03)].into(),
            ..LoadOptions::default()
        },
    );
    let held = |name: &str| {
        model
            .joints
            .iter()
            .find(|j| j.name == name)
            .unwrap()
            .locked_at
    };
    assert_eq!(held("finger_left_joint"), Some(0.03));
    assert_eq!(held("finger_right_joint"), Some(0.03));
    assert!(model
        .warnings
        .iter()
        .any(|w| w.contains("finger_right_joint") && w.contains("mimics finger_left_joint")));
    // locked_joints still overrides: locking the follower leaves the leader free.
    let locked = load(
        &gripper,
        &LoadOptions {
            locked: [("finger_right_joint".to_string(), 0.02)].into(),
            ..LoadOptions::default()
        },
    );
    assert_eq!(locked.dof_names(), ["wrist", "finger_left_joint"]);
}

#[test]
fn a_continuous_joint_tracks_the_short_way_round() {
    // A reference of 3.1 rad with the joint at −3.1 rad is 0.083 rad away, not 6.2.
    let turntable = fixture("continuous.urdf");
    let path = scene_file("turntable.toml");
    let text = scene(
        &turntable,
        2.0,
        "td-delayed",
        "initial_position = { spin = -3.1 }\n[reference.spin]\ntype = \"hold\"\nvalue = 3.1",
    );
    let (rows, outcome) = run_text(&path, &text, &[]);
    assert!(outcome.divergence.is_none());
    let short = 6.2 - std::f64::consts::TAU;
    assert!(
        (rows.joint[0].e - short).abs() < 1e-12,
        "{}",
        rows.joint[0].e
    );
    let end = rows.joint.last().unwrap();
    assert!(end.e.abs() < 1e-4, "e = {}", end.e);
    // The CSV keeps the unwrapped angle: the table turned through −π.
    assert!((end.q - (-3.1 + short)).abs() < 1e-3, "q = {}", end.q);
    // A reference that crosses +π tracks with a small error.
    let crossing = text.replace(
        "type = \"hold\"\nvalue = 3.1",
        "type = \"sine\"\noffset = 3.0\namplitude = 0.5\nfrequency = 0.5",
    );
    let (rows, outcome) = run_text(&path, &crossing, &["plant.initial_position.spin=3.0"]);
    assert!(outcome.divergence.is_none());
    assert!(
        rows.max_error(0.5, 2.0) < 1e-3,
        "{}",
        rows.max_error(0.5, 2.0)
    );
}

#[test]
fn a_heavy_payload_warns_of_the_slow_observer_mode_and_records_its_contraction() {
    // 20 kg at the 2-link arm's tip: M⁻¹M̂ shrinks, λ_min falls to ~0.02 and the observer's
    // slowest mode T/λ_min exceeds the outer loop's 1/ω = 1/20 s.
    let path = scene_path("scenes/arms/planar-paper.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let overrides = [
        "controller.kp=400",
        "controller.kd=40",
        "payload=[{link=\"link2\", mass=20.0, com=[0.4,0,0], attach=1.0}]",
    ];
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = tddob::scene::parse(&path, &text, &overrides).unwrap();
    let (experiment, _) = tddob::experiment::build(&loaded).unwrap();
    let forecast = tddob_lab::analysis::forecast(&experiment);
    let c = &forecast.contraction;
    assert_eq!(c.len(), 2, "{c:?}");
    assert_eq!(c[1].at, "payload0 attached");
    assert!(c[1].lambda_min < 0.1 * c[0].lambda_min, "{c:?}");
    assert!(c[1].spectral_radius < 1.0 && c[1].spectral_radius > c[0].spectral_radius);
    assert!(c[1].slowest_time_constant > c[1].outer_loop_time_constant);
    assert!(
        forecast
            .warnings
            .iter()
            .any(|w| w.contains("payload0 attached") && w.contains("T/λ_min")),
        "{:?}",
        forecast.warnings
    );
}

#[test]
fn inspects_free_acceleration_is_rapiers_implicit_step_and_names_the_continuous_one() {
    // Issue 28, class 8: on the Panda with a free finger (15 g, URDF damping 0.3 N·s/m),
    // inspect's free acceleration differs from M⁻¹(−g) by 2 % in the finger: it is Rapier's
    // step, which takes the damping implicitly, (M + dt·D)⁻¹(−g) with dt = 1 ms (dt·D/m ≈ 0.02).
    // Both are reported, each exact.
    let panda = scene_path("robots/example-robot-data/robots/panda_description/urdf/panda.urdf");
    let q = [0.1, -0.7, 0.2, -2.3, 0.1, 1.6, 0.7, 0.02];
    let r = tddob::inspect::inspect(&tddob::inspect::InspectOptions {
        urdf: panda,
        package_paths: Vec::new(),
        locks: vec!["panda_finger_joint2=0.02".to_string()],
        q: q.to_vec(),
        qd: Vec::new(),
        inertia_repair: "degenerate".to_string(),
        inertia_floor: InertiaPolicy::default().floor,
    })
    .unwrap();
    let n = q.len();
    let m = DMatrix::from_fn(n, n, |i, j| r.mass_matrix[i][j]);
    let g = nalgebra::DVector::from_column_slice(&r.gravity_torque);
    let damping: Vec<f64> = r
        .dofs
        .iter()
        .map(|d| r.joints.iter().find(|j| &j.name == d).unwrap().damping)
        .collect();
    assert_eq!(damping[7], 0.3);
    let implicit = (&m + DMatrix::from_diagonal(&nalgebra::DVector::from_vec(damping)) * 1e-3)
        .lu()
        .solve(&-&g)
        .unwrap();
    let continuous = m.lu().solve(&-&g).unwrap();
    for k in 0..n {
        let scale = continuous.amax();
        assert!(
            (r.free_acceleration[k] - implicit[k]).abs() < 1e-12 * scale,
            "{k}"
        );
        assert!((r.free_acceleration_continuous[k] - continuous[k]).abs() < 1e-12 * scale);
    }
    let finger = (r.free_acceleration[7] / r.free_acceleration_continuous[7] - 1.0).abs();
    assert!(
        finger > 0.015 && finger < 0.03,
        "finger differs by {finger}"
    );
}
