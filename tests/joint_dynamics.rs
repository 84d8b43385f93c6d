//! The analysis includes the joints' own damping and friction (issue 28, class 7), checked
//! against the simulation on the Panda with URDF `<dynamics damping friction>`: the fixture is
//! the shipped Panda with every arm joint's damping and friction rewritten.

use std::path::{Path, PathBuf};

use tddob_lab::analysis::{analyze, Report};
use tddob_lab::{experiment, scene};
use tddob_tests::{run_text, scene_path, Rows};

/// The shipped Panda with damping `damping` (N·m·s/rad) and friction `friction` (N·m) on its
/// seven arm joints, written to this test's scratch folder.
fn panda(damping: f64, friction: f64) -> PathBuf {
    let shipped = scene_path("robots/example-robot-data/robots/panda_description/urdf/panda.urdf");
    let text = std::fs::read_to_string(shipped).unwrap();
    let arm = "damping=\"0.003\" friction=\"0.0\"";
    assert_eq!(text.matches(arm).count(), 7);
    let text = text.replace(
        arm,
        &format!("damping=\"{damping}\" friction=\"{friction}\""),
    );
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("joint_dynamics");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("panda_d{damping}_f{friction}.urdf"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The Panda holding its ready pose under the TD-DOB (torque limits off: a saturated loop is
/// bounded by them, not by the prediction), kicked by a 0.2 N·m step on joint 7 at 0.05 s.
fn scene_text(urdf: &Path, duration: f64) -> String {
    format!(
        r#"
name = "panda-joint-dynamics"
duration = {duration}
control_period = 0.001
[plant]
type = "urdf"
urdf = "{}"
package_paths = ["{}"]
locked_joints = {{ panda_finger_joint1 = 0.02, panda_finger_joint2 = 0.02 }}
initial_position = {{ panda_joint2 = -0.785, panda_joint4 = -2.356, panda_joint6 = 1.571, panda_joint7 = 0.785 }}
physics_dt = 0.001
[controller]
variant = "td-delayed"
kp = 400.0
kd = 40.0
nominal_inertia = "mass-matrix"
torque_limit = 1e9
switch_on_time = 0.0
initial_estimate = "hold"
[[disturbance]]
type = "step"
joint = "panda_joint7"
start = 0.05
value = 0.2
[metrics]
windows = {{}}
"#,
        urdf.display(),
        scene_path("robots/example-robot-data/robots").display()
    )
}

fn scene_file() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("joint_dynamics/scene.toml")
}

fn report(urdf: &Path, overrides: &[String]) -> Report {
    let loaded = scene::parse(&scene_file(), &scene_text(urdf, 1.0), overrides).unwrap();
    let (experiment, _) = experiment::build(&loaded).unwrap();
    analyze(&experiment, 0)
}

/// The largest |q̇| of any joint over `[start, end)` s.
fn speed(rows: &Rows, start: f64, end: f64) -> f64 {
    rows.t
        .iter()
        .zip(&rows.all)
        .filter(|(t, _)| **t >= start && **t < end)
        .flat_map(|(_, j)| j.iter().map(|r| r.qd.abs()))
        .fold(0.0, f64::max)
}

/// Simulated instability at `scale`: a divergence, or joint speeds that grow by 10× from
/// [0.3, 0.5) s to [0.8, 1.0) s or end above 0.01 rad/s (the kick's transient has died to
/// 1e-5 rad/s there in a stable run).
fn simulated_unstable(urdf: &Path, overrides: &[String], scale: f64) -> bool {
    let mut o: Vec<String> = overrides.to_vec();
    o.push(format!("controller.nominal_scale={scale}"));
    let o: Vec<&str> = o.iter().map(String::as_str).collect();
    let (rows, outcome) = run_text(&scene_file(), &scene_text(urdf, 1.0), &o);
    let late = speed(&rows, 0.8, 1.0);
    outcome.divergence.is_some() || late > 10.0 * speed(&rows, 0.3, 0.5) || late > 1e-2
}

/// The simulated upper stability bound of `nominal_scale` near `predicted`, by bisection
/// between 0.97 and 1.03 of it, to 0.0015 of it.
fn simulated_bound(urdf: &Path, overrides: &[String], predicted: f64) -> f64 {
    let (mut lo, mut hi) = (0.97 * predicted, 1.03 * predicted);
    assert!(!simulated_unstable(urdf, overrides, lo), "unstable at {lo}");
    assert!(simulated_unstable(urdf, overrides, hi), "stable at {hi}");
    while hi - lo > 0.0015 * predicted {
        let mid = 0.5 * (lo + hi);
        if simulated_unstable(urdf, overrides, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn viscous_damping_moves_the_bound_where_the_simulation_moves_it() {
    // Damping 2 N·m·s/rad on every arm joint: joint 6's mode (the limiting one) sees
    // β = vᵀDv ≈ 48/s, and Rapier's implicit step (M + dt·D) lowers its loop gain by ~5 %.
    // Measured (this test's bisection, ±0.0008): damped, predicted 1.1313 and simulated 1.1329;
    // ideal joints, predicted 1.1090 and simulated 1.1116. Without the damping in the model the
    // damped arm's prediction was the ideal one's, 0.024 short.
    let urdf = panda(2.0, 0.0);
    let mut bounds = Vec::new();
    for ideal in [false, true] {
        let o = vec![format!("plant.ideal_joints={ideal}")];
        let r = report(&urdf, &o);
        assert!(r.stable, "ideal {ideal}");
        let [_, predicted] = r.nominal_scale_range.unwrap();
        let simulated = simulated_bound(&urdf, &o, predicted);
        assert!(
            (simulated - predicted).abs() < 0.01,
            "ideal {ideal}: predicted {predicted}, simulated {simulated}"
        );
        bounds.push((predicted, simulated));
    }
    let [(damped, damped_sim), (ideal, ideal_sim)] = bounds[..] else {
        unreachable!()
    };
    // The damping matters, in the prediction and in the simulation alike.
    assert!(damped - ideal > 0.015, "{damped} vs {ideal}");
    assert!(
        damped_sim - ideal_sim > 0.015,
        "{damped_sim} vs {ideal_sim}"
    );
}

#[test]
fn coulomb_friction_holds_what_the_linear_loop_calls_unstable_and_the_analysis_says_so() {
    // Friction 0.2 N·m, no damping, at 1.1 times the linear bound (1.109): the limiting mode's
    // loop has radius 1.2 without friction.
    let urdf = panda(0.0, 0.2);
    let scale = vec!["controller.nominal_scale=1.22".to_string()];
    let r = report(&urdf, &scale);
    assert!(!r.stable);
    let hold = r
        .friction_holds
        .iter()
        .find(|h| h.at == "initial")
        .unwrap_or_else(|| panic!("{:?}", r.friction_holds));
    assert!(hold.linear_radius > 1.1 && hold.critical_damping > 0.0);
    assert!(
        hold.velocity_amplitude > 0.0 && hold.velocity_amplitude < 1.0,
        "{hold:?}"
    );
    let loaded = scene::parse(&scene_file(), &scene_text(&urdf, 1.0), &scale).unwrap();
    let (experiment, _) = experiment::build(&loaded).unwrap();
    let forecast = tddob_lab::analysis::forecast(&experiment);
    assert!(
        forecast
            .warnings
            .iter()
            .any(|w| w.contains("verdict depends on joint friction")
                && w.contains(&hold.dominant_joint)),
        "{:?}",
        forecast.warnings
    );
    // Simulated: held by friction after the small kick, unstable without friction, and
    // unstable with it once a large kick drives the chatter past what friction damps.
    assert!(!simulated_unstable(&urdf, &[], 1.22));
    assert!(simulated_unstable(
        &urdf,
        &["plant.ideal_joints=true".into()],
        1.22
    ));
    assert!(simulated_unstable(
        &urdf,
        &["disturbance.0.value=30.0".into()],
        1.22
    ));
    // With ideal joints the analysis has no friction to speak of.
    let mut ideal = scale.clone();
    ideal.push("plant.ideal_joints=true".into());
    assert!(report(&urdf, &ideal).friction_holds.is_empty());
}

#[test]
fn as_shipped_damped_and_rubbing_joints_get_the_simulated_verdict() {
    // Damping 2 and friction 0.2 together at the scene's own scale: stable, as simulated.
    let urdf = panda(2.0, 0.2);
    let r = report(&urdf, &[]);
    assert!(r.stable && r.friction_holds.is_empty());
    assert!(!simulated_unstable(&urdf, &[], 1.0));
}

/// The mobile arm of `crates/model/tests/urdfs/mobile_arm.urdf` holding a pose (the torso on
/// its lower limit), kicked by 0.2 N·m on the shoulder; torque limits off.
fn mobile_text() -> String {
    format!(
        r#"
name = "mobile-arm"
duration = 1.0
control_period = 0.001
[plant]
type = "urdf"
urdf = "{}"
locked_joints = {{ base_joint = 0.0 }}
initial_position = {{ torso_lift = 0.0, shoulder = 0.5, elbow = -1.0 }}
physics_dt = 0.001
[controller]
variant = "td-delayed"
kp = 400.0
kd = 40.0
nominal_inertia = "mass-matrix"
torque_limit = 1e9
switch_on_time = 0.0
initial_estimate = "hold"
[[disturbance]]
type = "step"
joint = "shoulder"
start = 0.05
value = 0.2
[metrics]
windows = {{}}
"#,
        scene_path("crates/model/tests/urdfs/mobile_arm.urdf").display()
    )
}

/// The mobile arm's analysis (torque limits as the scene has them) and the experiment.
fn mobile_report(text: &str, overrides: &[String]) -> (Report, Vec<String>) {
    let loaded = scene::parse(&scene_file(), text, overrides).unwrap();
    let (experiment, _) = experiment::build(&loaded).unwrap();
    let warnings = tddob_lab::analysis::forecast(&experiment).warnings;
    (analyze(&experiment, 0), warnings)
}

#[test]
fn a_mobile_arm_chatters_just_above_its_predicted_bound_and_its_torque_limits_bound_the_chatter() {
    // Issue 28's mobile arm, predicted stable to 0.998 and "stable" to 1.02–1.03 simulated even
    // with ideal joints: on this fixture (planar base held, torso lift on its lower limit, the
    // planar 2-link arm) the bound is where the linear loop predicts it, and above it the loop
    // chatters; the URDF's effort limits turn that chatter into a bounded, saturated limit
    // cycle (0.35 rad/s from 1 % to 10 % above the bound, measured) that never reaches the
    // divergence speed of 1e4 rad/s. A run judged by divergence alone looks stable there.
    let unlimited = mobile_text();
    let (r, _) = mobile_report(&unlimited, &[]);
    let [_, bound] = r.nominal_scale_range.unwrap();
    let run = |text: &str, scale: f64| {
        let o = [format!("controller.nominal_scale={scale}")];
        let o: Vec<&str> = o.iter().map(String::as_str).collect();
        run_text(&scene_file(), text, &o)
    };
    let (below, _) = run(&unlimited, 0.99 * bound);
    assert!(
        speed(&below, 0.8, 1.0) < 1e-6,
        "{}",
        speed(&below, 0.8, 1.0)
    );
    let (above, _) = run(&unlimited, 1.01 * bound);
    assert!(
        speed(&above, 0.8, 1.0) > 10.0,
        "{}",
        speed(&above, 0.8, 1.0)
    );
    // The URDF's effort limits (torso 500 N, shoulder 60 N·m, elbow 30 N·m) bound it.
    let limited = unlimited.replace("torque_limit = 1e9\n", "");
    let (chatter, outcome) = run(&limited, 1.03 * bound);
    assert!(outcome.divergence.is_none());
    let late = speed(&chatter, 0.8, 1.0);
    assert!(late > 0.1 && late < 1.0, "{late}");
    let saturated = chatter
        .all
        .iter()
        .filter(|j| j.iter().any(|r| r.saturated))
        .count();
    assert!(saturated > chatter.all.len() / 5, "{saturated}");
    // The forecast says so.
    let (r, warnings) = mobile_report(
        &limited,
        &[format!("controller.nominal_scale={}", 1.03 * bound)],
    );
    assert!(!r.stable);
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("predicts an unstable loop") && w.contains("limit cycle")),
        "{warnings:?}"
    );
}
