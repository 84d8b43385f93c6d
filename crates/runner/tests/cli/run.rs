//! The `tddob` binary end to end: outputs of a run, and clear errors on bad input.

use crate::support::{root, scratch, tddob, PLANT2};

#[test]
fn run_writes_trajectory_metrics_and_recording() {
    let out = scratch("run_outputs");
    let o = tddob(&["run", PLANT2, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,q.y,qd.y,qdd.y,q_meas.y,qd_meas.y,qdd_meas.y,q_ref.y,e.y,tau.y,d_hat.y,d_lumped.y,tau_ext.y,tau_ext_hat.y"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(
        rows.len(),
        1000,
        "one row per control sample over 10 s at T = 0.01"
    );
    // e is the true tracking error q_ref − q (no wrapping on a linear joint), and with ideal
    // sensors the controller saw the true q.
    assert!(rows.iter().all(|r| r[8] == r[7] - r[1]));
    assert!(rows.iter().all(|r| r[4] == r[1] && r[5] == r[2]));

    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["diverged"], false);
    let y = &metrics["joints"]["y"];
    let off = y["windows"]["dob_off"]["max_abs_error"].as_f64().unwrap();
    let on = y["windows"]["dob_on"]["max_abs_error"].as_f64().unwrap();
    assert!(off > 50.0 * on, "{off} vs {on}");

    let rrd = std::fs::read(out.join("recording.rrd")).unwrap();
    assert!(rrd.len() > 10_000, "recording is {} bytes", rrd.len());
    assert_eq!(&rrd[..4], b"RRF2", "Rerun file magic");
}

#[test]
fn same_scene_gives_bit_identical_trajectories() {
    let (a, b) = (scratch("det_a"), scratch("det_b"));
    for out in [&a, &b] {
        let o = tddob(&[
            "run",
            PLANT2,
            "--out",
            out.to_str().unwrap(),
            "--no-recording",
        ]);
        assert!(o.status.success());
    }
    assert_eq!(
        std::fs::read(a.join("trajectory.csv")).unwrap(),
        std::fs::read(b.join("trajectory.csv")).unwrap()
    );
}

/// Runs `tddob run` on a scene written to a scratch file; returns (exit code, stderr).
fn run_bad_scene(name: &str, text: &str, extra: &[&str]) -> (i32, String) {
    let dir = scratch(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let mut args = vec![
        "run",
        scene.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = tddob(&args);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    (o.status.code().unwrap_or(-1), stderr)
}

fn plant2_text() -> String {
    std::fs::read_to_string(root().join(PLANT2)).unwrap()
}

#[test]
fn unknown_field_is_an_error_that_names_file_and_field() {
    let text = plant2_text().replace("kp = 100.0", "kpp = 100.0");
    let (code, err) = run_bad_scene("unknown_field", &text, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scene.toml") && err.contains("controller") && err.contains("kpp"),
        "{err}"
    );
    assert!(err.contains("did you mean `kp`"), "{err}");
    assert_eq!(err.lines().count(), 1, "one message: {err}");
}

#[test]
fn nan_gain_is_an_error_that_names_the_field() {
    let text = plant2_text().replace("kd = 20.0", "kd = nan");
    let (code, err) = run_bad_scene("nan_gain", &text, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scene.toml") && err.contains("controller.kd"),
        "{err}"
    );
    assert!(err.contains("NaN"), "{err}");
}

#[test]
fn missing_scene_file_is_an_error_that_names_it() {
    let o = tddob(&["run", "no/such/scene.toml"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no/such/scene.toml") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn bad_override_and_unknown_joint_are_named() {
    let (code, err) = run_bad_scene(
        "bad_set",
        &plant2_text(),
        &["--set", "controller.nominal_inertia=-1"],
    );
    assert_eq!(code, 2);
    assert!(err.contains("controller.nominal_inertia"), "{err}");
    let text = plant2_text().replace("[reference.y]", "[reference.z]");
    let (code, err) = run_bad_scene("unknown_joint", &text, &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("reference.z") && err.contains("unknown joint"),
        "{err}"
    );
}

#[test]
fn diverging_run_exits_3_and_keeps_what_it_recorded() {
    let dir = scratch("diverge");
    let o = tddob(&[
        "run",
        PLANT2,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "controller.nominal_inertia=2.5",
        "--set",
        "controller.switch_on_time=0",
    ]);
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("diverged"), "{err}");
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["diverged"], true);
    let rows = std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(rows > 10 && rows < 1001, "{rows} lines");
    assert!(std::fs::metadata(dir.join("recording.rrd")).unwrap().len() > 1000);
}

#[test]
fn paper_prints_the_table_for_every_plant_and_variant() {
    let out = scratch("paper");
    let o = tddob(&["paper", "--out", out.to_str().unwrap(), "--no-recording"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        table
            .lines()
            .filter(|l| l.starts_with("| plant") && !l.starts_with("| plant |"))
            .count(),
        4 * 8,
        "{table}"
    );
}

#[test]
fn inspect_json_reports_the_model_as_the_simulator_sees_it() {
    let o = tddob(&[
        "inspect",
        "robots/planar_2link/planar_2link.urdf",
        "--q",
        "0.3,-0.2",
        "--qd",
        "1.2,-0.4",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "joints",
        "links",
        "mass_matrix",
        "gravity_torque",
        "free_acceleration",
        "coriolis_torque",
    ] {
        assert!(r.get(key).is_some(), "missing {key}");
    }
    // C(q,q̇)q̇ = [−h(2q̇1q̇2 + q̇2²), h q̇1²] with h = m2·l1·lc2·sin q2.
    let h = 1.0 * 0.5 * 0.2 * (-0.2_f64).sin();
    let expected = [-h * (2.0 * 1.2 * -0.4 + 0.16), h * 1.44];
    for (k, e) in expected.iter().enumerate() {
        let c = r["coriolis_torque"][k].as_f64().unwrap();
        assert!((c - e).abs() < 1e-12, "coriolis {k}: {c} vs {e}");
    }
    // M22 of the planar arm: m2·lc2² + I2 = 1·0.04 + 0.16/12.
    let m22 = r["mass_matrix"][1][1].as_f64().unwrap();
    assert!((m22 - (0.04 + 0.16 / 12.0)).abs() < 1e-12, "{m22}");
    assert_eq!(r["joints"][0]["name"], "shoulder");
    assert!((r["total_mass"].as_f64().unwrap() - 3.0).abs() < 1e-12);
}

#[test]
fn inspect_of_a_broken_urdf_names_the_file_and_exits_2() {
    let dir = scratch("inspect_broken");
    let urdf = dir.join("broken.urdf");
    let mesh =
        "<collision><geometry><mesh filename=\"package://gone/x.stl\"/></geometry></collision>";
    std::fs::write(
        &urdf,
        format!("<robot name=\"x\"><link name=\"a\">{mesh}</link></robot>"),
    )
    .unwrap();
    let o = tddob(&["inspect", urdf.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("broken.urdf") && err.contains("has no joints") && !err.contains("panicked"),
        "{err}"
    );
    // With a joint it inspects: the collision mesh nobody needs here is a warning that names it.
    let arm = format!(
        "<robot name=\"x\"><link name=\"a\"/><link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"0.1\" iyy=\"0.1\" izz=\"0.1\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>{mesh}</link><joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/></joint></robot>"
    );
    std::fs::write(&urdf, arm).unwrap();
    let o = tddob(&["inspect", urdf.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        r["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("package://gone/x.stl")),
        "{r}"
    );
}
