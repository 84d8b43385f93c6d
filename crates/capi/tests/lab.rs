//! The C ABI runs the lab's law and estimator bit for bit: a handle built from a scene, fed
//! what the lab's own experiment of that scene measured at each sample, returns the torque
//! and the external-torque estimate of the lab's rows, to the last bit.

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};

use tddob_capi::controller::*;
use tddob_capi::estimator::*;
use tddob_capi::{last_error, Status};
use tddob_lab::{scene, step, Row, RunState};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn ok(status: Status) {
    assert_eq!(status, Status::TddobOk, "{}", last_error());
}

/// The rows of the lab's run of `path` with `set`.
fn lab_rows(path: &Path, set: &[&str]) -> Vec<Row> {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let loaded = scene::load(path, &set).unwrap();
    let (experiment, mut plant) = tddob_lab::build(&loaded).unwrap();
    let mut state = RunState::new(&experiment, plant.as_ref());
    let mut rows = Vec::new();
    while !state.finished(&experiment) {
        rows.push(step(&experiment, &mut state, plant.as_mut()).clone());
    }
    rows
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Steps the C controller and estimator of `scene` with `set` on the lab's measurements and
/// compares every sample; returns the number of samples and of collisions detected.
fn replay(scene_path: &str, set: &[&str]) -> (usize, usize) {
    let path = repo(scene_path);
    let rows = lab_rows(&path, set);
    let c_path = CString::new(path.to_str().unwrap()).unwrap();
    let c_set: Vec<CString> = set.iter().map(|s| CString::new(*s).unwrap()).collect();
    let pointers: Vec<*const std::ffi::c_char> = c_set.iter().map(|s| s.as_ptr()).collect();
    let (mut c, mut e) = (null_mut(), null_mut());
    ok(unsafe {
        tddob_controller_from_scene(c_path.as_ptr(), pointers.as_ptr(), set.len(), &mut c)
    });
    ok(unsafe {
        tddob_estimator_from_scene(c_path.as_ptr(), pointers.as_ptr(), set.len(), &mut e)
    });
    let n = unsafe { tddob_controller_joints(c) };
    let (mut tau, mut tau_ext, mut previous) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut detections = 0;
    for (k, row) in rows.iter().enumerate() {
        let column =
            |f: fn(&tddob_lab::JointRow) -> f64| -> Vec<f64> { row.joints.iter().map(f).collect() };
        let (q, qd, qdd) = (
            column(|j| j.q_meas),
            column(|j| j.qd_meas),
            column(|j| j.qdd_meas),
        );
        ok(unsafe {
            tddob_estimator_update(
                e,
                n,
                q.as_ptr(),
                qd.as_ptr(),
                previous.as_ptr(),
                tau_ext.as_mut_ptr(),
            )
        });
        // NULL q_ref: the scene's reference, as the lab's step samples it.
        ok(unsafe {
            tddob_controller_step(
                c,
                n,
                q.as_ptr(),
                qd.as_ptr(),
                qdd.as_ptr(),
                null(),
                null(),
                null(),
                tau.as_mut_ptr(),
            )
        });
        let t = row.time;
        assert_eq!(
            bits(&tau),
            bits(&column(|j| j.tau)),
            "{scene_path} tau at t = {t}"
        );
        assert_eq!(
            bits(&tau_ext),
            bits(&column(|j| j.tau_ext_hat)),
            "{scene_path} tau_ext^ at t = {t}"
        );
        let detected = unsafe { tddob_estimator_detected(e) };
        let lab_detected = row.events.iter().any(|(_, e)| &**e == "collision detected");
        assert_eq!(
            detected, lab_detected,
            "{scene_path}: detection at sample {k}"
        );
        detections += usize::from(detected);
        previous.copy_from_slice(&tau);
    }
    unsafe {
        tddob_controller_free(c);
        tddob_estimator_free(e);
    }
    (rows.len(), detections)
}

#[test]
fn the_panda_payload_law_and_momentum_observer_are_the_labs() {
    // td-delayed, m̂ from the mass matrix, URDF effort limits, the URDF momentum observer.
    let (samples, _) = replay("scenes/arms/panda-payload.toml", &["duration=2.5"]);
    assert_eq!(samples, 2500);
}

#[test]
fn a_held_start_a_low_pass_q_and_the_td_dob_measurement_are_the_labs() {
    let set = [
        "duration=2.5",
        "controller.initial_estimate=\"hold\"",
        "controller.q_filter={type=\"low-pass\", order=2, bandwidth=150.0}",
        "estimator.type=\"td-dob\"",
    ];
    replay("scenes/arms/panda-payload.toml", &set);
}

#[test]
fn collision_detection_is_the_labs() {
    let (_, detections) = replay("scenes/arms/panda-collision.toml", &[]);
    assert!(detections >= 1, "the scene's contact is detected");
}

#[test]
fn td_direct_on_the_linear_paper_plant_is_the_labs() {
    // The accelerometer's q̈, the DOB switched on at 5 s, the linear nominal model.
    let (samples, _) = replay("scenes/paper/plant2-damped.toml", &["duration=6.0"]);
    assert_eq!(samples, 600);
}

#[test]
fn the_high_gain_and_inverse_model_forms_on_a_quantised_encoder_are_the_labs() {
    let high_gain = [
        "controller.variant=\"td-high-gain\"",
        "controller.q_filter={type=\"identity\"}",
    ];
    replay("scenes/sensors/plant2-encoder.toml", &high_gain);
    replay(
        "scenes/sensors/plant2-encoder.toml",
        &["controller.variant=\"inverse-model\""],
    );
}
