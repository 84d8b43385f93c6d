//! Arm disturbance experiments end to end: payload, contact, the paper's plants on Rapier, and
//! the recording's layout.

use tddob_tests::{run_file, run_file_with_plant, Rows};

const PANDA_PAYLOAD: &str = "scenes/arms/panda-payload.toml";
const PANDA_PRESS: &str = "scenes/arms/panda-press.toml";

/// Last row of every joint.
fn last(rows: &Rows) -> &[tddob::experiment::JointRow] {
    rows.all.last().expect("rows")
}

#[test]
fn gravity_compensated_pd_sags_by_the_payload_torque_over_its_stiffness() {
    // PD + the URDF's g(q) holds the unloaded arm exactly; the payload's gravity τ_p is then
    // the only unbalanced torque, and at rest m̂·K_p·e = −τ_p on every joint.
    let (rows, outcome, (experiment, _)) = run_file_with_plant(
        PANDA_PAYLOAD,
        &["controller.variant=pd-gravity", "reference={}"],
    );
    assert!(outcome.divergence.is_none());
    let kp = 400.0;
    let mut sag = 0.0_f64;
    let scale = last(&rows)
        .iter()
        .map(|r| r.tau_ext.abs())
        .fold(0.0, f64::max);
    for (i, r) in last(&rows).iter().enumerate() {
        let stiffness = experiment.nominal_inertia[i] * kp;
        let e = r.q_ref - r.q;
        assert!(
            (stiffness * e + r.tau_ext).abs() <= 0.01 * scale,
            "joint {i}: m̂K_p·e = {} vs τ_p = {}",
            stiffness * e,
            r.tau_ext
        );
        sag = sag.max(e.abs());
    }
    assert!(
        sag > 1e-3,
        "the payload should make the arm sag visibly ({sag} rad)"
    );
}

#[test]
fn td_dob_returns_the_loaded_panda_to_its_pose() {
    // A constant disturbance is cancelled exactly once the estimate has caught up (one period
    // T of delay): 3 s after the pick-up the error is at the level of the estimate's
    // round-off, far below what PD + g(q) leaves (the previous test: > 1e-3 rad).
    let (rows, outcome) = run_file(PANDA_PAYLOAD, &["reference={}"]);
    assert!(outcome.divergence.is_none());
    let late: Vec<_> = rows
        .t
        .iter()
        .zip(&rows.all)
        .filter(|(t, _)| **t >= 4.0)
        .collect();
    let worst = late
        .iter()
        .flat_map(|(_, joints)| joints.iter().map(|r| (r.q_ref - r.q).abs()))
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6,
        "steady-state error {worst} rad after the payload"
    );
    // The payload was felt: the estimate moved by the payload torque.
    let before = &rows.all[1999];
    let after = last(&rows);
    let moved = before
        .iter()
        .zip(after)
        .map(|(a, b)| (a.d_hat - b.d_hat).abs())
        .fold(0.0, f64::max);
    assert!(moved > 1.0, "d̂ moved by {moved} N·m");
}

#[test]
fn td_dob_estimate_takes_up_the_contact_torque_and_does_not_wind_up() {
    // Pressing into the table at rest: q̈ = 0, so d̂ = τ(t−T) = g(q) − τ_contact. The effort
    // limits saturate joint 2's push; the observer is fed the applied torque.
    let (rows, outcome, (_, plant)) = run_file_with_plant(PANDA_PRESS, &["duration=3.4"]);
    assert!(outcome.divergence.is_none());
    let arm = plant.arm().expect("a URDF plant");
    assert!(
        arm.contact_force() > 10.0,
        "not pressing: {} N",
        arm.contact_force()
    );
    let g = arm.gravity_torque();
    for (i, r) in last(&rows).iter().enumerate() {
        let expected = g[i] - r.tau_ext;
        assert!(
            (r.d_hat - expected).abs() < 0.02 * r.tau_ext.abs() + 0.05,
            "joint {i}: d̂ = {} vs g − τ_c = {expected} (τ_c = {})",
            r.d_hat,
            r.tau_ext
        );
    }
    assert!(rows
        .all
        .iter()
        .any(|joints| joints.iter().any(|r| r.saturated)));
    // The fingers leave the table at about 4.8 s. From 5.5 s on the arm tracks as if it had
    // never touched: no wound-up integrator.
    let late_error = |rows: &Rows| {
        rows.t
            .iter()
            .zip(&rows.all)
            .filter(|(t, _)| **t >= 5.5)
            .flat_map(|(_, joints)| joints.iter().map(|r| (r.q_ref - r.q).abs()))
            .fold(0.0, f64::max)
    };
    let (pressed, _) = run_file(PANDA_PRESS, &[]);
    let (free, _) = run_file(PANDA_PRESS, &["obstacle=[]"]);
    let (released, untouched) = (late_error(&pressed), late_error(&free));
    assert!(
        released <= 2.0 * untouched + 1e-4,
        "error {released} rad after release vs {untouched} without contact"
    );
}

#[test]
fn paper_plants_on_the_rapier_arm_give_the_linear_plants_table() {
    for plant in [
        "plant1-double-integrator",
        "plant2-damped",
        "plant3-undamped",
        "plant4-heavy",
    ] {
        for variant in ["pd", "td-delayed", "td-direct"] {
            let set = format!("controller.variant={variant}");
            let (linear, _) = run_file(&format!("scenes/paper/{plant}.toml"), &[&set]);
            let (rapier, _) = run_file(&format!("scenes/paper-rapier/{plant}.toml"), &[&set]);
            // Rapier integrates at 0.1 ms to first order (~1e-3 relative on the 10 rad/s loop);
            // its direct acceleration is the mean over the last 0.1 ms, not the instantaneous
            // one, which moves the tiny DOB-on residual by a few per cent.
            let close = |a: f64, b: f64, rel: f64| (a - b).abs() <= rel * b.abs();
            let (off, on) = ((3.0, 5.0), (7.0, 10.0));
            assert!(
                close(
                    rapier.max_error(off.0, off.1),
                    linear.max_error(off.0, off.1),
                    2e-3
                ),
                "{plant} {variant} off"
            );
            assert!(
                close(
                    rapier.max_error(on.0, on.1),
                    linear.max_error(on.0, on.1),
                    0.03
                ),
                "{plant} {variant} on: {} vs {}",
                rapier.max_error(on.0, on.1),
                linear.max_error(on.0, on.1)
            );
        }
    }
}

#[test]
fn arm_recording_has_the_documented_entities() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("arm_recording");
    let options = tddob::RunOptions {
        overrides: vec!["duration=0.5".into()],
        out: dir.clone(),
        recording: true,
        viewer: tddob::recording::Viewer::None,
        stop: Default::default(),
    };
    let scene = tddob_tests::scene_path("scenes/arms/planar-paper.toml");
    tddob::run_scene(&scene, &options).expect("run");
    let paths =
        tddob::recording::entity_paths(&dir.join("recording.rrd")).expect("readable recording");
    // One entity per joint and signal (`/<group>/<joint>/<signal>`), the ±torque limits (the
    // URDF's 60 and 30 N·m), the arm's links and shapes.
    let mut expected: Vec<String> = Vec::new();
    for joint in ["shoulder", "elbow"] {
        for signal in [
            "tracking/{j}/q",
            "tracking/{j}/q_ref",
            "error/{j}/e",
            "torque/{j}/tau",
            "torque/{j}/limit_upper",
            "torque/{j}/limit_lower",
            "disturbance/{j}/d_hat",
            "disturbance/{j}/d_lumped",
            "disturbance/{j}/tau_ext",
            "disturbance/{j}/tau_ext_hat",
            "estimation_error/{j}/d_hat_minus_d_lumped",
            "estimation_error/{j}/tau_ext_hat_minus_tau_ext",
            "saturation/{j}/saturated",
        ] {
            expected.push(format!("/{}", signal.replace("{j}", joint)));
        }
    }
    for p in [
        "world/payload",
        "world/contacts",
        "world/arm/base",
        "world/arm/link1",
        "world/arm/link2",
        "world/arm/link1/visual_0",
        "world/arm/link2/visual_0",
    ] {
        expected.push(format!("/{p}"));
    }
    expected.sort();
    let found: Vec<String> = paths
        .into_iter()
        .filter(|p| !p.starts_with("/__"))
        .collect();
    assert_eq!(found, expected);
}

#[test]
fn rapier_paper_plant_has_the_stability_boundary_of_the_linear_one() {
    let run = |ratio: &str| {
        run_file(
            "scenes/paper-rapier/plant2-damped.toml",
            &[
                &format!("controller.nominal_scale={ratio}"),
                "controller.switch_on_time=0",
                "control_period=0.001",
                "duration=1",
            ],
        )
        .1
    };
    assert!(run("1.9").divergence.is_none());
    assert!(run("2.1").divergence.is_some());
}

#[test]
fn paper_plant_mass_from_the_scene_is_the_mass_the_model_reports() {
    // plant 4 has m = 2 kg on a 1 kg URDF slider: M(q) and the derived m̂ must be 2.
    let (_, _, (experiment, plant)) = run_file_with_plant(
        "scenes/paper-rapier/plant4-heavy.toml",
        &["controller.nominal_inertia=\"mass-matrix\"", "duration=0.1"],
    );
    let arm = plant.arm().expect("a URDF plant");
    assert!((arm.mass_matrix()[(0, 0)] - 2.0).abs() < 1e-12);
    assert!((arm.nominal_dynamics().0[(0, 0)] - 2.0).abs() < 1e-12);
    assert!((experiment.nominal_inertia[0] - 2.0).abs() < 1e-12);
}

#[test]
fn payload_and_wrench_act_from_the_sample_they_name_at_1_ms_and_0_1_ms() {
    // 2000 × 0.001 summed is 1.99999999999989 < 2: events are scheduled on step indices, so a
    // payload set for 2.0 s acts from the row t = 2.0 on, and that row's tau_ext carries it.
    for dt in ["0.001", "0.0001"] {
        let (rows, outcome) = run_file(
            PANDA_PAYLOAD,
            &[
                "reference={}",
                "duration=3.5",
                &format!("plant.physics_dt={dt}"),
                "payload.0.detach=3.0",
                "wrench=[{link=\"panda_link4\", force=[0,0,-5], start=1.0, end=1.5}]",
            ],
        );
        assert!(outcome.divergence.is_none());
        let tau_ext = |t: f64| {
            let k = rows.t.iter().position(|s| (s - t).abs() < 1e-9).unwrap();
            rows.all[k]
                .iter()
                .map(|r| r.tau_ext.abs())
                .fold(0.0, f64::max)
        };
        for (before, at, what) in [(0.999, 1.0, "wrench on"), (1.999, 2.0, "payload on")] {
            assert_eq!(
                tau_ext(before),
                0.0,
                "dt {dt}: {what}: row {before} already acted on"
            );
            assert!(
                tau_ext(at) > 0.1,
                "dt {dt}: {what}: row {at} = {}",
                tau_ext(at)
            );
        }
        assert!(
            tau_ext(1.499) > 0.1 && tau_ext(1.5) == 0.0,
            "dt {dt}: wrench off at 1.5"
        );
        assert!(
            tau_ext(2.999) > 0.1 && tau_ext(3.0) == 0.0,
            "dt {dt}: payload off at 3.0"
        );
    }
}

#[test]
fn full_computed_torque_on_the_exact_model_tracks_a_fast_sweep_better_as_the_step_shrinks() {
    // No payload, ideal joints, a 1 Hz sweep of two joints: with M(q)ū + C(q,q̇)q̇ + g(q) from
    // the simulator's own model the only errors are the sampling and Rapier's first-order step,
    // so the tracking error falls with the period.
    let worst = |period: &str| {
        let (rows, outcome) = run_file(
            PANDA_PAYLOAD,
            &[
                "payload=[]",
                "duration=2",
                "metrics.windows={}",
                "plant.ideal_joints=true",
                "controller.variant=computed-torque",
                "controller.torque_limit=1e9",
                &format!("control_period={period}"),
                &format!("plant.physics_dt={period}"),
                "reference.panda_joint1={type=\"sine\", amplitude=0.8, frequency=1.0}",
                "reference.panda_joint2={type=\"sine\", offset=-0.785, amplitude=0.5, frequency=1.0, phase=1.5707963267948966}",
            ],
        );
        assert!(outcome.divergence.is_none());
        rows.t
            .iter()
            .zip(&rows.all)
            .filter(|(t, _)| **t >= 0.5)
            .flat_map(|(_, j)| j.iter().map(|r| r.e.abs()))
            .fold(0.0, f64::max)
    };
    let (coarse, fine) = (worst("0.001"), worst("0.0001"));
    assert!(fine < 0.2 * coarse, "1 ms: {coarse:e}, 0.1 ms: {fine:e}");
    assert!(fine < 1e-3, "{fine:e}");
}

#[test]
fn recording_draws_the_estimated_contact_force_when_the_scene_names_a_link() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("press_recording");
    let options = tddob::RunOptions {
        overrides: vec!["duration=0.2".into()],
        out: dir.clone(),
        recording: true,
        viewer: tddob::recording::Viewer::None,
        stop: Default::default(),
    };
    tddob::run_scene(&tddob_tests::scene_path(PANDA_PRESS), &options).expect("run");
    let paths =
        tddob::recording::entity_paths(&dir.join("recording.rrd")).expect("readable recording");
    for entity in [
        "/world/contact_estimate",
        "/world/contacts",
        "/disturbance/panda_joint4/tau_ext_hat",
        "/contact/force",
    ] {
        assert!(paths.contains(entity), "{entity} missing: {paths:?}");
    }
}

#[test]
fn recording_blueprint_has_a_tab_per_joint_and_frames_the_arm() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("press_blueprint");
    let options = tddob::RunOptions {
        overrides: vec!["duration=0.1".into()],
        out: dir.clone(),
        recording: true,
        viewer: tddob::recording::Viewer::None,
        stop: Default::default(),
    };
    let scene = tddob_tests::scene_path(PANDA_PRESS);
    tddob::run_scene(&scene, &options).expect("run");
    let views = tddob::recording::readback::views(&dir.join("recording.rrd")).expect("blueprint");
    // Every joint has its tab's views, each over that joint's entities only.
    for j in 1..=7 {
        let joint = format!("panda_joint{j}");
        let contents: Vec<&String> = views
            .values()
            .filter(|v| v.class == "TimeSeries" && v.name.ends_with(&format!("— {joint}")))
            .flat_map(|v| &v.contents)
            .collect();
        for query in [
            format!("/tracking/{joint}/**"),
            format!("/error/{joint}/**"),
            format!("/torque/{joint}/**"),
            format!("/disturbance/{joint}/**"),
            format!("/estimation_error/{joint}/**"),
            format!("/saturation/{joint}/saturated"),
            "/contact/force".to_string(),
        ] {
            assert!(
                contents.contains(&&query),
                "{joint}: no view of {query}: {contents:?}"
            );
        }
    }
    // The 3D eye looks at the arm from where its whole bounding box (with the table) is in
    // view: every corner within half the framing field of view of the line of sight.
    let arm_views: Vec<_> = views.values().filter(|v| v.class == "3D").collect();
    assert_eq!(arm_views.len(), 1);
    let eye = arm_views[0].eye.expect("eye set");
    let loaded = tddob::scene::load(&scene, &[]).expect("scene");
    let (_, plant) = tddob::experiment::build(&loaded).expect("builds");
    let (lo, hi) = tddob::recording::blueprint::bounds(plant.arm().expect("arm"));
    assert!(hi.z - lo.z > 0.8, "the box holds the arm: {lo:?} … {hi:?}");
    let sight = (eye.look_target - eye.position).normalize();
    for corner in 0..8 {
        let pick = |bit: usize, a: f64, b: f64| if corner >> bit & 1 == 1 { b } else { a };
        let c = nalgebra::Vector3::new(
            pick(0, lo.x, hi.x),
            pick(1, lo.y, hi.y),
            pick(2, lo.z, hi.z),
        );
        let angle = (c - eye.position).normalize().dot(&sight).acos();
        // f32 in the blueprint: a little slack on the exact tangent.
        assert!(
            angle < 0.5 * tddob::recording::blueprint::FRAMING_FOV + 1e-4,
            "corner {c:?} at {angle} rad off the line of sight"
        );
    }
}

#[test]
fn comparison_recording_holds_every_controller_bit_for_bit_and_overlays_them_per_joint() {
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("comparison");
    // A fresh folder each time: tddob replaces only folders it marked as its own.
    let _ = std::fs::remove_dir_all(&out);
    let scene = tddob_tests::scene_path("scenes/arms/planar-paper.toml");
    let controllers = ["pd".to_string(), "td-delayed".to_string()];
    tddob::compare::run(
        &scene,
        &controllers,
        &["duration=0.3".into()],
        &out,
        true,
        &Default::default(),
    )
    .expect("compare");
    let rrd = out.join(tddob::compare::COMPARISON);
    let series = tddob::recording::readback::scalars(&rrd).expect("readable");
    for controller in &controllers {
        let csv = std::fs::read_to_string(out.join(controller).join("trajectory.csv")).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        for (group, signal) in [
            ("tracking", "q"),
            ("error", "e"),
            ("torque", "tau"),
            ("disturbance", "d_hat"),
        ] {
            for joint in ["shoulder", "elbow"] {
                let entity = format!("/compare/{controller}/{group}/{joint}/{signal}");
                let recorded = &series[&entity];
                if signal == "e" {
                    // e is not a CSV column: q_ref − q of it.
                    let (r, q) = (
                        header
                            .iter()
                            .position(|h| *h == format!("q_ref.{joint}"))
                            .unwrap(),
                        header
                            .iter()
                            .position(|h| *h == format!("q.{joint}"))
                            .unwrap(),
                    );
                    for (row, (_, v)) in rows.iter().zip(recorded) {
                        assert_eq!(v.to_bits(), (row[r] - row[q]).to_bits(), "{entity}");
                    }
                    continue;
                }
                let column = header
                    .iter()
                    .position(|h| *h == format!("{signal}.{joint}"))
                    .unwrap();
                assert_eq!(recorded.len(), rows.len(), "{entity}");
                for (row, (t, v)) in rows.iter().zip(recorded) {
                    assert_eq!(v.to_bits(), row[column].to_bits(), "{entity} at {t} ns");
                }
            }
        }
    }
    let views = tddob::recording::readback::views(&rrd).expect("blueprint");
    for joint in ["shoulder", "elbow"] {
        let error = views
            .values()
            .find(|v| v.name == format!("e = q_ref − q — {joint}"))
            .expect("error view");
        for controller in &controllers {
            assert!(
                error
                    .contents
                    .contains(&format!("/compare/{controller}/error/{joint}/**")),
                "{:?}",
                error.contents
            );
        }
    }
    let arm = views.values().find(|v| v.class == "3D").expect("3D view");
    assert_eq!(arm.contents.len(), 2, "both arms: {:?}", arm.contents);
    assert!(arm.eye.is_some());
}

#[test]
fn warnings_are_true_hulls_only_with_obstacles_and_td_direct_equal_to_td_delayed_said_once() {
    // Without an obstacle no collider is built, so nothing is a convex hull: no such warning.
    let (_, free) = tddob_tests::run_file_with_metrics(
        "scenes/arms/panda-payload.toml",
        &["duration=0.1", "payload=[]"],
    );
    assert!(
        !free.warnings.iter().any(|w| w.contains("convex hull")),
        "{:?}",
        free.warnings
    );
    let (_, press) =
        tddob_tests::run_file_with_metrics("scenes/arms/panda-press.toml", &["duration=0.1"]);
    assert!(
        press.warnings.iter().any(|w| w.contains("convex hull")),
        "{:?}",
        press.warnings
    );
    // td-direct with one physics step per control period reads the Δv of the whole period:
    // it equals td-delayed bit for bit, and the run says so.
    let direct = ["duration=0.5", "payload=[]", "controller.variant=td-direct"];
    let (rows_direct, m) =
        tddob_tests::run_file_with_metrics("scenes/arms/panda-payload.toml", &direct);
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("td-direct") && w.contains("bit for bit")),
        "{:?}",
        m.warnings
    );
    let (rows_delayed, m) = tddob_tests::run_file_with_metrics(
        "scenes/arms/panda-payload.toml",
        &[
            "duration=0.5",
            "payload=[]",
            "controller.variant=td-delayed",
        ],
    );
    assert!(!m.warnings.iter().any(|w| w.contains("td-direct")));
    assert_eq!(rows_direct.all, rows_delayed.all);
    // An accelerometer with noise is not the delayed difference: no such claim, other torques.
    let noisy = [&direct[..], &["sensors.acceleration_noise=0.5"]].concat();
    let (rows_noisy, m) =
        tddob_tests::run_file_with_metrics("scenes/arms/panda-payload.toml", &noisy);
    assert!(
        !m.warnings.iter().any(|w| w.contains("bit for bit")),
        "{:?}",
        m.warnings
    );
    assert_ne!(rows_noisy.all, rows_delayed.all);
}
