//! Loading published robot descriptions (issue 28), no physics engine: what cannot affect the
//! dynamics does not block the load (1), a cosmetic defect is a warning (2), a xacro file is
//! recognised (3), joints of several coordinates can be held (5), errors name the element and
//! its line (6); and the loader's earlier cases that need no simulator (issue 19). Each fixture
//! in `tests/urdfs/` is written for one case; the arm several are built on is the 2-link arm of
//! `robots/planar_2link`, whose `M(q)` and `g(q)` they must keep.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, Vector3};
use tddob_model::{self as robot, JointKind, LoadOptions, RobotError, RobotModel};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/urdfs")
        .join(name)
}

/// A fixture of the workspace's `tests/urdfs` (shared with the simulator's tests).
fn shared(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/urdfs")
        .join(name)
}

fn load(path: &Path) -> RobotModel {
    load_with(path, &LoadOptions::default())
}

fn load_with(path: &Path, options: &LoadOptions) -> RobotModel {
    robot::load(path, options).unwrap_or_else(|e| panic!("{e}"))
}

fn locked(joints: &[(&str, f64)]) -> LoadOptions {
    LoadOptions {
        locked: joints.iter().map(|(j, v)| (j.to_string(), *v)).collect(),
        ..LoadOptions::default()
    }
}

fn planar() -> RobotModel {
    load(&shared("../../robots/planar_2link/planar_2link.urdf"))
}

/// `M(q)` and `g(q)` by the model's own RNEA, gravity along −z.
fn dynamics(model: &RobotModel, q: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
    let zero = vec![0.0; q.len()];
    let m = model.mass_matrix_with(q, |l| model.links[l].inertial);
    let g = model.inverse_dynamics(q, &zero, &zero, &Vector3::new(0.0, 0.0, -9.81));
    (m, g)
}

/// The model's dynamics equal the planar arm's at a few configurations, to `tolerance`
/// relative.
fn same_dynamics_as_planar(model: &RobotModel, tolerance: f64) {
    let reference = planar();
    for q in [[0.0, 0.0], [0.7, -1.2], [-2.0, 2.5]] {
        let (m, g) = dynamics(model, &q);
        let (m0, g0) = dynamics(&reference, &q);
        assert!(
            (&m - &m0).amax() <= tolerance * m0.amax(),
            "M at {q:?}: {m} vs {m0}"
        );
        for (a, b) in g.iter().zip(&g0) {
            assert!(
                (a - b).abs() <= tolerance * 20.0,
                "g at {q:?}: {g:?} vs {g0:?}"
            );
        }
    }
}

fn warning<'m>(model: &'m RobotModel, words: &[&str]) -> &'m str {
    model
        .warnings
        .iter()
        .find(|w| words.iter().all(|x| w.contains(x)))
        .unwrap_or_else(|| panic!("no warning with {words:?}: {:#?}", model.warnings))
}

fn refused(path: &Path, options: &LoadOptions) -> String {
    robot::load(path, options)
        .map(|_| ())
        .expect_err("refused")
        .to_string()
}

/// The locks a refusal asks for (the front ends word them: `--lock`, `lock=`).
fn locks_asked(path: &Path, options: &LoadOptions) -> Vec<(String, f64)> {
    match robot::load(path, options) {
        Err(RobotError::Unheld(u)) => u.locks,
        other => panic!("not a refusal asking for locks: {other:?}"),
    }
}

fn pairs(locks: &[(&str, f64)]) -> Vec<(String, f64)> {
    locks.iter().map(|(j, v)| (j.to_string(), *v)).collect()
}

// 1. What cannot affect the dynamics does not block the load.

#[test]
fn impossible_inertias_where_nothing_moves_are_warnings_and_change_nothing() {
    let path = fixture("bolted_defects.urdf");
    // The camera's tilt moves an impossible tensor that matters (0.2 kg, 1e-3 kg·m²): refused,
    // naming it and its line, and the ways out.
    let e = refused(&path, &LoadOptions::default());
    assert!(
        e.contains("bolted_defects.urdf:28: link camera: inertia breaks the triangle inequality")
            && e.contains("plant.inertia_repair"),
        "{e}"
    );
    // Held, the camera is bolted too, and the arm loads.
    let model = load_with(&path, &locked(&[("camera_tilt", 0.0)]));
    assert_eq!(model.dof_names(), ["shoulder", "elbow"]);
    let root = warning(&model, &["link base:", "triangle", "ignored", "root link"]);
    assert!(root.contains("never moves"), "{root}");
    warning(
        &model,
        &["link plate:", "positive semi-definite", "plate_mount"],
    );
    // Through a chain of two fixed joints.
    warning(
        &model,
        &[
            "link antenna:",
            "mass",
            "NaN",
            "plate_mount, mast, antenna_mount",
        ],
    );
    warning(&model, &["link camera:", "triangle", "camera_tilt"]);
    for link in ["base", "plate", "antenna", "camera"] {
        let l = &model.links[model.link_index(link).unwrap()];
        assert!(l.inertial.is_none(), "{link}: {:?}", l.inertial);
    }
    same_dynamics_as_planar(&model, 1e-12);
}

#[test]
fn a_negligible_moving_link_is_repaired_and_one_that_matters_refused() {
    let path = fixture("dummy_frames.urdf");
    let model = load(&path);
    for link in ["tool_frame", "imu_frame"] {
        let w = warning(
            &model,
            &[&format!("link {link}:"), "cannot matter", "shoulder, elbow"],
        );
        assert!(w.contains("raised to"), "{w}");
    }
    // The frames' 1e-8 kg at the tip and their tensors move M by ~1e-9 of it: the bound said.
    same_dynamics_as_planar(&model, 1e-6);
    // The same frame with a tensor that matters (0.05 kg·m² about y, M₂₂ ≈ 0.053) is refused.
    let text = std::fs::read_to_string(&path).unwrap().replacen(
        "iyy=\"1e-12\" iyz=\"0\" izz=\"5e-12\"",
        "iyy=\"0.05\" iyz=\"0\" izz=\"0.2\"",
        1,
    );
    let e = robot::parse(&text, &path, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("link tool_frame") && e.contains("triangle") && e.contains("inertia_repair"),
        "{e}"
    );
    // With repair off the user asked for every defect to stop the load.
    let off = LoadOptions {
        inertia: robot::InertiaPolicy {
            repair: robot::InertiaRepair::Off,
            ..robot::InertiaPolicy::default()
        },
        ..LoadOptions::default()
    };
    assert!(refused(&path, &off).contains("link tool_frame"));
}

// 2. A cosmetic defect is a warning; every parse error names the element and its line.

#[test]
fn drawing_defects_are_warnings_naming_element_and_line() {
    let path = fixture("cosmetic_defects.urdf");
    let model = load(&path);
    let w = warning(
        &model,
        &["line 11: link base visual 0 material dark_grey color"],
    );
    assert!(
        w.contains("<color rgba=\"0.15 0.15 0.15 0 1\"/> ignored")
            && w.contains("expected 4 found 5"),
        "{w}"
    );
    warning(
        &model,
        &["line 20: link link1 visual 0:", "drawn as nothing"],
    );
    warning(
        &model,
        &[
            "line 27: link link1 visual 1 material skin texture",
            "filename",
        ],
    );
    warning(
        &model,
        &["line 42: joint shoulder calibration", "does not use it"],
    );
    warning(
        &model,
        &["line 50: joint elbow safety_controller", "k_velocity"],
    );
    warning(
        &model,
        &["line 52: material orange color", "expected 4 found 3"],
    );
    // The other visual of link1 is kept: only its material was bad.
    let link1 = &model.links[model.link_index("link1").unwrap()];
    assert_eq!(link1.visuals.len(), 1);
    same_dynamics_as_planar(&model, 1e-12);
}

#[test]
fn a_parse_error_that_matters_names_element_and_line() {
    let path = fixture("cosmetic_defects.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let cases = [
        // (edit, line, words)
        (("<mass value=\"2.0\"/>", "<mass value=\"two\"/>"), 15, "link link1 inertial: <inertial>:"),
        (
            ("<axis xyz=\"0 1 0\"/>\n    <limit lower=\"-3.2\" upper=\"3.2\" effort=\"60\"", "<axis xyz=\"0 1\"/>\n    <limit lower=\"-3.2\" upper=\"3.2\" effort=\"60\""),
            40,
            "joint shoulder axis: <axis xyz=\"0 1\"/>: Wrong vector element count, expected 3 found 2",
        ),
        (("<link name=\"link2\">", "<link>"), 30, "<link>: missing field `name`"),
    ];
    for ((from, to), line, words) in cases {
        assert!(text.contains(from), "{from}");
        let e =
            robot::parse(&text.replacen(from, to, 1), &path, &LoadOptions::default()).unwrap_err();
        assert!(
            matches!(&e, RobotError::Parse { line: Some(l), .. } if *l == line),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .contains(&format!("cosmetic_defects.urdf:{line}: malformed URDF: ")),
            "{e}"
        );
        assert!(e.to_string().contains(words), "{e}");
    }
}

// 3. A xacro file is recognised, never loaded half.

#[test]
fn a_xacro_file_named_urdf_is_refused_with_the_command_that_expands_it() {
    let path = fixture("xacro_arm.urdf");
    let e = robot::load(&path, &LoadOptions::default()).unwrap_err();
    assert!(
        matches!(e, RobotError::Xacro { line: Some(5), .. }),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("a xacro file, not a URDF: `<xacro:arg`"), "{e}");
    let expected = format!(
        "`xacro {} prefix:=VALUE > {}`",
        path.display(),
        path.with_file_name("xacro_arm.expanded.urdf").display()
    );
    assert!(e.contains(&expected), "{e}");
    // One marker is enough: a single ${…} in an otherwise plain URDF.
    let plain = std::fs::read_to_string(shared("../../robots/planar_2link/planar_2link.urdf"))
        .unwrap()
        .replacen("<mass value=\"2.0\"/>", "<mass value=\"${m1}\"/>", 1);
    let e = robot::parse(&plain, Path::new("arm.urdf"), &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("`${m1}`"), "{e}");
    // A URDF that xacro wrote keeps the namespace declaration: it loads.
    let expanded = std::fs::read_to_string(shared("../../robots/planar_2link/planar_2link.urdf"))
        .unwrap()
        .replacen(
            "<robot name=\"planar_2link\">",
            "<robot name=\"planar_2link\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">",
            1,
        );
    robot::parse(&expanded, Path::new("arm.urdf"), &LoadOptions::default()).unwrap();
}

// 5. Every joint type a published arm uses can be held.

#[test]
fn a_planar_floating_or_spherical_joint_is_held_at_its_origin() {
    let path = fixture("planar_base.urdf");
    let e = refused(&path, &LoadOptions::default());
    assert!(
        e.contains("joint base_joint: a planar joint")
            && e.ends_with("hold it locked: base_joint = 0.0"),
        "{e}"
    );
    assert_eq!(
        locks_asked(&path, &LoadOptions::default()),
        pairs(&[("base_joint", 0.0)])
    );
    let held = load_with(&path, &locked(&[("base_joint", 0.0)]));
    assert_eq!(held.dof_names(), ["shoulder", "elbow"]);
    let base_joint = &held.joints[0];
    assert_eq!(
        (base_joint.kind, base_joint.locked_at),
        (JointKind::Planar, Some(0.0))
    );
    // The base sits at the joint's origin, the shoulder 0.3 m above it.
    let poses = held.forward_kinematics(&[0.0, 0.0]);
    let link1 = poses[held.link_index("link1").unwrap()];
    assert!((link1.translation.vector - Vector3::new(1.0, 2.0, 0.3)).norm() < 1e-15);
    // The shoulder axis is turned by the base's yaw 0.5 about z: the arm's M is the planar
    // arm's (its axes are parallel), and so is g (gravity along z, unchanged by a yaw).
    same_dynamics_as_planar(&held, 1e-12);
    // A lock value is a pose of all coordinates at once: only 0, the origin, is one.
    let e = refused(&path, &locked(&[("base_joint", 0.5)]));
    assert!(
        e.contains("lock value is 0, not 0.5") && e.contains("<origin>"),
        "{e}"
    );
    let text = std::fs::read_to_string(&path).unwrap();
    for kind in ["floating", "spherical"] {
        let edited = text.replacen("type=\"planar\"", &format!("type=\"{kind}\""), 1);
        let e = robot::parse(&edited, &path, &LoadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("a {kind} joint")) && e.ends_with("locked: base_joint = 0.0"),
            "{e}"
        );
        let model = robot::parse(&edited, &path, &locked(&[("base_joint", 0.0)])).unwrap();
        same_dynamics_as_planar(&model, 1e-12);
    }
}

#[test]
fn a_massless_tip_names_the_locks_that_hold_it_and_they_work() {
    let path = fixture("massless_tip.urdf");
    let e = refused(&path, &LoadOptions::default());
    // Both moving links without mass, and a lock inside each joint's limits (roll's range
    // [0.1, 1.5] leaves out 0: its middle).
    assert!(
        e.contains("link flange: flange, tool move with joints wrist, roll but carry no mass")
            && e.ends_with("hold them locked: wrist = 0.0, roll = 0.8"),
        "{e}"
    );
    assert_eq!(
        locks_asked(&path, &LoadOptions::default()),
        pairs(&[("wrist", 0.0), ("roll", 0.8)])
    );
    let model = load_with(&path, &locked(&[("wrist", 0.0), ("roll", 0.8)]));
    assert_eq!(model.dof_names(), ["shoulder", "elbow"]);
    same_dynamics_as_planar(&model, 1e-12);
    // Holding the roll alone still leaves the wrist with nothing to move.
    assert_eq!(
        locks_asked(&path, &locked(&[("roll", 0.8)])),
        pairs(&[("wrist", 0.0)])
    );
}

// 6. Errors name the element.

#[test]
fn errors_name_the_element_and_its_line() {
    let path = shared("../../robots/planar_2link/planar_2link.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let parse = |edited: &str| {
        robot::parse(edited, &path, &LoadOptions::default())
            .unwrap_err()
            .to_string()
    };
    let e = parse(&text.replacen("<link name=\"link2\">", "<link name=\"link1\">", 1));
    assert!(
        e.contains("planar_2link.urdf:21: link link1: 2 links share this name (lines 10, 21)"),
        "{e}"
    );
    let e = parse(&text.replacen("<joint name=\"elbow\"", "<joint name=\"shoulder\"", 1));
    assert!(
        e.contains(":39: joint shoulder: 2 joints share this name (lines 32, 39)"),
        "{e}"
    );
    let e = parse(&text.replacen("<parent link=\"link1\"/>", "<parent link=\"link9\"/>", 1));
    assert!(e.contains(":39: joint elbow: unknown link `link9`"), "{e}");
    let e = parse(&text.replacen("<child link=\"link2\"/>", "<child link=\"link1\"/>", 1));
    assert!(
        e.contains(":10: link link1: is the child of two joints"),
        "{e}"
    );
    let e = parse("<robot name=\"empty\"/>");
    assert!(e.contains("robot empty: has no <link>"), "{e}");
    let e = parse("<robot name=\"brick\"><link name=\"a\"/></robot>");
    assert!(e.contains("robot brick: has no joints"), "{e}");
    let e = robot::parse(&text, &path, &locked(&[("shoulder", 0.0), ("elbow", 0.0)]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("robot planar_2link: no joint moves"), "{e}");
    // A semantic error deeper in a link names that part's line.
    let e = parse(&text.replacen(
        "<cylinder radius=\"0.02\" length=\"0.4\"/>",
        "<cylinder radius=\"-1\" length=\"0.4\"/>",
        1,
    ));
    assert!(
        e.contains(":27: link link2 collision 0: cylinder radius"),
        "{e}"
    );
}

// Issue 19, items 1 and 2, the parts that need no simulator.

#[test]
fn errors_after_removed_annotations_still_name_their_element() {
    // The annotations are blanked in place (lines and columns kept, see xml.rs), so what is
    // wrong after them is still reported where it is.
    let text = std::fs::read_to_string(shared("drake_annotated.urdf")).unwrap();
    let broken = text.replacen("<mass value=\"1.0\"/>", "<mass value=\"-1.0\"/>", 1);
    let e = robot::parse(&broken, Path::new("broken.urdf"), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("broken.urdf:24: link link2") && e.contains("mass"),
        "{e}"
    );
    // A declared prefix is ignored too, and not called undeclared.
    let declared = text.replacen(
        "<robot name=\"drake_annotated\">",
        "<robot name=\"drake_annotated\" xmlns:drake=\"http://drake.mit.edu\">",
        1,
    );
    let model = robot::parse(
        &declared,
        Path::new("declared.urdf"),
        &LoadOptions::default(),
    )
    .unwrap();
    let warning = warning(&model, &["`drake:`"]);
    assert!(!warning.contains("undeclared"), "{warning}");
    assert_eq!(model.dof_names(), ["shoulder", "elbow"]);
}

#[test]
fn a_package_path_still_may_not_leave_its_package() {
    let dir = scratch("package_escape");
    let text = std::fs::read_to_string(shared("ros_ws/src/arm_description/urdf/arm.urdf"))
        .unwrap()
        .replace(
            "package://arm_meshes/meshes/rod.obj",
            "package://arm_meshes/../arm_description/package.xml",
        );
    let urdf = dir.join("arm.urdf");
    std::fs::write(&urdf, text).unwrap();
    let e = robot::load(
        &urdf,
        &LoadOptions {
            package_paths: vec![shared("ros_ws")],
            ..LoadOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(&e, RobotError::Invalid { element, .. } if element == "link rod visual 0")
            && e.to_string().contains("leaves its package"),
        "{e}"
    );
}

/// A scratch folder of this test binary, emptied first.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("model-loading")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
