//! Mimic joints (issue 27, class 6): a chain is followed to its first leader, and a joint that
//! mimics itself, a cycle, an initial position given to a follower and a follower held outside
//! its limits are refused with the joint named. The arm: base → l1 (j1) → l2 (j2) → l3 (j3) →
//! l4 (j4), j4 a free joint so that something moves; j3 is written before j2, so a loader that
//! took the joints in file order would read j2 before it was placed.

use std::collections::BTreeMap;
use std::path::Path;

use tddob_model::{self as robot, LoadOptions, RobotModel};

const INERTIAL: &str = r#"<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>"#;

/// The arm with `j2` and `j3` carrying `mimic2` and `mimic3` (elements or nothing) and j2's
/// limits `limits2`.
fn arm(mimic2: &str, mimic3: &str, limits2: &str) -> String {
    let link = |name: &str| format!("<link name=\"{name}\">{INERTIAL}</link>");
    let joint = |name: &str, parent: &str, child: &str, limits: &str, extra: &str| {
        format!(
            r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="{limits}" effort="10" velocity="1"/>{extra}</joint>"#
        )
    };
    format!(
        "<robot name=\"chain\"><link name=\"base\"/>{}{}{}{}{}{}{}{}</robot>",
        link("l1"),
        link("l2"),
        link("l3"),
        link("l4"),
        joint("j1", "base", "l1", "-3\" upper=\"3", ""),
        joint("j3", "l2", "l3", "-3\" upper=\"3", mimic3),
        joint("j2", "l1", "l2", limits2, mimic2),
        joint("j4", "l3", "l4", "-3\" upper=\"3", ""),
    )
}

const J2_FOLLOWS_J1: &str = r#"<mimic joint="j1" multiplier="2" offset="0.1"/>"#;
const J3_FOLLOWS_J2: &str = r#"<mimic joint="j2" multiplier="-1" offset="0.05"/>"#;
const WIDE: &str = "-3\" upper=\"3";

fn starting(joints: &[(&str, f64)]) -> LoadOptions {
    LoadOptions {
        initial: joints.iter().map(|(j, v)| (j.to_string(), *v)).collect(),
        ..LoadOptions::default()
    }
}

fn load(text: &str, options: &LoadOptions) -> Result<RobotModel, String> {
    robot::parse(text, Path::new("chain.urdf"), options).map_err(|e| e.to_string())
}

fn held(model: &RobotModel) -> BTreeMap<&str, Option<f64>> {
    model
        .joints
        .iter()
        .map(|j| (j.name.as_str(), j.locked_at))
        .collect()
}

#[test]
fn a_mimic_chain_is_followed_to_its_first_leader() {
    let model = load(
        &arm(J2_FOLLOWS_J1, J3_FOLLOWS_J2, WIDE),
        &starting(&[("j1", 0.3)]),
    )
    .unwrap();
    let at = held(&model);
    // j2 = 2·0.3 + 0.1 = 0.7; j3 = −1·0.7 + 0.05 = −0.65, through j2 (not from j2's default 0).
    assert_eq!(at["j1"], Some(0.3));
    assert!((at["j2"].unwrap() - 0.7).abs() < 1e-15, "{at:?}");
    assert!((at["j3"].unwrap() + 0.65).abs() < 1e-15, "{at:?}");
    assert_eq!(at["j4"], None);
    assert_eq!(model.dof_names(), ["j4"]);
}

#[test]
fn a_joint_mimicking_itself_or_a_cycle_is_refused() {
    let e = load(
        &arm(r#"<mimic joint="j2"/>"#, "", WIDE),
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(
        e.contains("joint j2 <mimic>") && e.contains("mimics itself"),
        "{e}"
    );
    let e = load(
        &arm(r#"<mimic joint="j3"/>"#, J3_FOLLOWS_J2, WIDE),
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(e.contains("cycle") && e.contains("j3 → j2 → j3"), "{e}");
}

#[test]
fn an_initial_position_of_a_follower_is_refused_naming_its_leader() {
    let e = load(
        &arm(J2_FOLLOWS_J1, J3_FOLLOWS_J2, WIDE),
        &starting(&[("j1", 0.3), ("j3", 0.2)]),
    )
    .unwrap_err();
    assert!(
        e.contains("joint j3 <mimic>") && e.contains("follows `j2`") && e.contains("(0.2)"),
        "{e}"
    );
}

#[test]
fn a_follower_held_outside_its_limits_is_refused() {
    // j2 = 2·0.3 + 0.1 = 0.7, past its upper limit of 0.5.
    let e = load(
        &arm(J2_FOLLOWS_J1, "", "-0.5\" upper=\"0.5"),
        &starting(&[("j1", 0.3)]),
    )
    .unwrap_err();
    assert!(
        e.contains("joint j2 <mimic>")
            && e.contains("held at 0.7")
            && e.contains("[-0.5, 0.5]")
            && e.contains("`j1`"),
        "{e}"
    );
    // Inside them it loads.
    load(
        &arm(J2_FOLLOWS_J1, "", "-0.5\" upper=\"0.5"),
        &starting(&[("j1", 0.1)]),
    )
    .unwrap();
}

#[test]
fn a_urdf_nested_100000_deep_is_refused_before_it_is_parsed() {
    // On a thread of 256 KiB: the check itself must not recurse.
    let text = format!(
        "<robot name=\"deep\"><link name=\"a\">{}{}</link></robot>",
        "<x>".repeat(100_000),
        "</x>".repeat(100_000)
    );
    let e = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || load(&text, &LoadOptions::default()).unwrap_err())
        .unwrap()
        .join()
        .unwrap();
    assert!(
        e.contains("nested deeper than 64") && e.contains("chain.urdf:1"),
        "{e}"
    );
    // 60 levels of an unknown element load (the planar arm's 6 and vendor extensions fit).
    let shallow = arm(J2_FOLLOWS_J1, "", WIDE).replace(
        "<link name=\"base\"/>",
        &format!(
            "<link name=\"base\"/><x>{}{}</x>",
            "<x>".repeat(60),
            "</x>".repeat(60)
        ),
    );
    load(&shallow, &starting(&[("j1", 0.1)])).unwrap();
}
