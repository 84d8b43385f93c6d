//! External-torque estimators on the Panda: the momentum observer's first-order response, the
//! contact force from τ̂_ext, collision detection, and the estimate as a compensating DOB.

use tddob_tests::{run_file, run_file_with_metrics};

const PANDA_PAYLOAD: &str = "scenes/arms/panda-payload.toml";

/// τ̂_ext on joint 4 after a 5 N·m step injected there at 1 s, with the arm held by PD +
/// gravity while joint 1 keeps sweeping (so M(q), C(q,q̇) and g(q) all change).
fn step_response(estimator: &str, bandwidth: f64) -> Vec<(f64, f64, f64)> {
    let k = format!("estimator.bandwidth={bandwidth}");
    let kind = format!("estimator.type=\"{estimator}\"");
    let (rows, _) = run_file(
        PANDA_PAYLOAD,
        &[
            "controller.variant=pd-gravity",
            "payload=[]",
            "duration=1.5",
            "disturbance=[{type=\"step\", joint=\"panda_joint4\", start=1.0, value=5.0}]",
            &k,
            &kind,
        ],
    );
    rows.t
        .iter()
        .zip(&rows.all)
        .map(|(t, r)| (*t, r[3].tau_ext, r[3].tau_ext_hat))
        .collect()
}

#[test]
fn momentum_observer_follows_a_torque_step_with_the_time_constant_one_over_k() {
    // ṙ = K(τ_ext − r): r reaches 1 − 1/e of the step at t = 1/K, with no q̈ measured. The
    // estimate at t is that of the period before it, so the response starts at the step.
    for k in [20.0, 100.0] {
        let rows = step_response("momentum", k);
        let start = rows.iter().find(|r| r.1 != 0.0).expect("step").0;
        // The 63 % crossing, interpolated between the two samples around it.
        let level = 5.0 * (1.0 - (-1.0f64).exp());
        let after = rows
            .iter()
            .position(|r| r.0 >= start && r.2 >= level)
            .expect("reaches 63 %");
        let (a, b) = (rows[after - 1], rows[after]);
        let crossing = a.0 + (level - a.2) / (b.2 - a.2) * (b.0 - a.0);
        let tau = crossing - start;
        assert!(
            (tau * k - 1.0).abs() < 0.02,
            "K = {k}: time constant {tau} s vs {} s",
            1.0 / k
        );
        for (t, _, hat) in rows.iter().filter(|r| r.0 >= start) {
            let expected = 5.0 * (1.0 - (-k * (t - start)).exp());
            assert!(
                (hat - expected).abs() < 0.02 * 5.0,
                "K = {k}, t = {t}: {hat} vs {expected}"
            );
        }
    }
}

#[test]
fn td_dob_measurement_follows_the_same_step_half_a_period_later() {
    // The inverse-dynamics measurement uses the mean acceleration of the last period and the
    // model at its start: the same first-order response, within the O(T) it carries.
    let momentum = step_response("momentum", 50.0);
    let td = step_response("td-dob", 50.0);
    let worst = momentum
        .iter()
        .zip(&td)
        .map(|(a, b)| (a.2 - b.2).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.01 * 5.0,
        "the two measurements differ by {worst} N·m"
    );
}

#[test]
fn estimated_contact_force_matches_rapier_when_pressing_with_and_without_friction() {
    // F̂ = (JJᵀ + λ²I)⁻¹J τ̂_ext at the hand against Rapier's normal + friction force, mean
    // over the quasi-static press (≈115 N normal; with friction ≈106 N tangential too).
    for scene in [
        "scenes/arms/panda-press.toml",
        "scenes/arms/panda-press-friction.toml",
    ] {
        let (_, metrics) = run_file_with_metrics(scene, &[]);
        let wrench = metrics
            .estimator
            .and_then(|e| e.contact_wrench)
            .expect("contact wrench metrics");
        let pressing = &wrench.windows["pressing"];
        let normal = pressing.force[2];
        assert!(normal > 50.0, "{scene}: {normal} N");
        let error = pressing.relative_error.expect("contact");
        assert!(
            error < 0.05,
            "{scene}: F̂ {:?} vs F {:?}",
            pressing.force_estimate,
            pressing.force
        );
        if scene.contains("friction") {
            let tangential = pressing.force[0].hypot(pressing.force[1]);
            assert!(
                tangential > 0.3 * normal,
                "{scene}: friction {tangential} N"
            );
        }
        let free = &wrench.windows["free"];
        assert!(
            free.force_estimate.iter().all(|f| f.abs() < 0.01),
            "{free:?}"
        );
    }
}

#[test]
fn collision_is_detected_at_once_and_never_in_the_same_motion_without_the_obstacle() {
    // Sensor noise is on (1e-3 rad/s on q̇): the free motion stays under the 3 N·m threshold.
    for estimator in ["momentum", "td-dob"] {
        let kind = format!("estimator.type=\"{estimator}\"");
        let (_, hit) = run_file_with_metrics("scenes/arms/panda-collision.toml", &[&kind]);
        let c = hit
            .estimator
            .and_then(|e| e.collision)
            .expect("detection on");
        let contact = c.first_contact.expect("the hand hits the sphere");
        assert!((1.0..2.5).contains(&contact), "{contact}");
        let delay = c.detection_delay.expect("detected");
        assert!(
            delay <= 0.002,
            "{estimator}: detected {delay} s after contact"
        );
        assert_eq!(c.false_positives, 0, "{estimator}: {:?}", c.detections);

        let (rows, free) =
            run_file_with_metrics("scenes/arms/panda-collision.toml", &[&kind, "obstacle=[]"]);
        let c = free
            .estimator
            .and_then(|e| e.collision)
            .expect("detection on");
        assert_eq!(c.first_contact, None);
        assert!(c.detections.is_empty(), "{estimator}: {:?}", c.detections);
        // Not by a wide threshold alone: the estimate is well below it but not zero.
        let peak = rows
            .all
            .iter()
            .flatten()
            .map(|r| r.tau_ext_hat.abs())
            .fold(0.0, f64::max);
        assert!(
            peak > 0.01 && peak < 1.0,
            "{estimator}: free-motion peak {peak} N·m"
        );
    }
}

#[test]
fn compensating_with_the_momentum_observer_removes_most_of_the_payload_error() {
    // Computed torque knows nothing of the 2 kg payload; adding −τ̂_ext (a nonlinear DOB on
    // the full model) takes most of it out.
    let error = |compensate: &str| {
        let (_, m) = run_file_with_metrics(
            PANDA_PAYLOAD,
            &[
                "controller.variant=computed-torque",
                &format!("estimator.compensate={compensate}"),
            ],
        );
        m.joints
            .values()
            .filter_map(|j| j.windows["payload0_during"].rms_error)
            .fold(0.0, f64::max)
    };
    let (without, with) = (error("false"), error("true"));
    assert!(
        with < without / 10.0,
        "RMS e {with} with vs {without} without"
    );
}

#[test]
fn reduced_hulls_press_the_same_table_with_the_same_force() {
    // 64-vertex hulls lie at most 5.5 mm inside the Panda's full ones: the press still closes
    // and the quasi-static contact force (set by the joint PD, not the geometry) barely moves.
    let force = |vertices: &str| {
        let (_, m) = run_file_with_metrics(
            "scenes/arms/panda-press.toml",
            &["duration=3.5", &format!("plant.hull_vertices={vertices}")],
        );
        let wrench = m.estimator.and_then(|e| e.contact_wrench).expect("wrench");
        wrench.windows["pressing"].force[2]
    };
    let (full, reduced) = (force("0"), force("64"));
    assert!(full > 50.0 && reduced > 50.0, "{full} N, {reduced} N");
    assert!(
        (full - reduced).abs() < 0.05 * full,
        "full hulls {full} N, 64 vertices {reduced} N"
    );
}

#[test]
fn a_wrench_on_the_hand_is_scored_as_the_external_force_it_is() {
    // A 20 N push on the hand from 1 s to 3 s, no obstacle: the true external force is the
    // wrench (not [0, 0, 0]), F̂ at the hand matches it, and its detection is a detection of
    // that force, not a false positive.
    let (_, m) = run_file_with_metrics(
        PANDA_PAYLOAD,
        &[
            "payload=[]",
            "duration=3.0",
            "wrench=[{link=\"panda_hand\", force=[0.0, 12.0, -16.0], start=1.0, end=3.0}]",
            "estimator.contact_link=\"panda_hand\"",
            "estimator.threshold=3.0",
            "metrics.windows={pushed=[1.5, 3.0]}",
        ],
    );
    let e = m.estimator.expect("estimator metrics");
    let window = &e.contact_wrench.expect("contact wrench").windows["pushed"];
    let truth = nalgebra::Vector3::from(window.force);
    assert!(
        (truth - nalgebra::Vector3::new(0.0, 12.0, -16.0)).norm() < 1e-9,
        "{:?}",
        window.force
    );
    let error = window
        .relative_error
        .expect("a relative error with a force");
    assert!(error < 0.01, "|F̂ − F|/|F| = {error}");
    let c = e.collision.expect("collision metrics");
    let first = c.first_contact.expect("the wrench is an external force");
    assert!(
        (first - 1.001).abs() < 1e-9,
        "first external force at {first}"
    );
    assert_eq!(c.false_positives, 0, "{c:?}");
    let delay = c.detection_delay.expect("detected");
    assert!(delay <= 0.02, "detection delay {delay} s");
}

#[test]
fn a_contact_link_with_fewer_than_six_joints_behind_it_is_reported_unidentifiable() {
    // panda_link5 has five joints behind it: J is 6×5 at most rank 5, one wrench direction
    // moves no joint torque. The run warns, and the metrics give the rank and that direction.
    let press = "scenes/arms/panda-press.toml";
    let (_, m) = run_file_with_metrics(
        press,
        &["duration=0.2", "estimator.contact_link=\"panda_link5\""],
    );
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("panda_link5") && w.contains("rank 5 < 6")),
        "{:?}",
        m.warnings
    );
    let w = m.estimator.unwrap().contact_wrench.unwrap();
    let facts = w.identifiability.expect("identifiability");
    assert_eq!(facts.rank, 5);
    assert_eq!(facts.condition_number, None);
    assert_eq!(facts.unidentifiable.len(), 1);
    let blind = nalgebra::Vector6::from_column_slice(&facts.unidentifiable[0]);
    assert!((blind.norm() - 1.0).abs() < 1e-9);
    // At the hand, with all seven joints behind it, every wrench is seen.
    let (_, m) = run_file_with_metrics(press, &["duration=0.2"]);
    let facts = m
        .estimator
        .unwrap()
        .contact_wrench
        .unwrap()
        .identifiability
        .unwrap();
    assert_eq!(facts.rank, 6);
    assert!(facts.unidentifiable.is_empty());
    let condition = facts.condition_number.expect("full rank");
    assert!(condition.is_finite() && condition >= 1.0, "{condition}");
}
