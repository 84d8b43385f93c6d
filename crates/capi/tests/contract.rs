//! The C ABI's contract on bad use: each refusal has its status and a message that names the
//! argument, leaves the handle as it was, and writes no output.

use std::ffi::{CStr, CString};
use std::path::Path;
use std::ptr::{null, null_mut};

use tddob_capi::controller::*;
use tddob_capi::estimator::*;
use tddob_capi::{last_error, tddob_last_error, Controller, Status};

fn repo(path: &str) -> CString {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    CString::new(p.to_str().unwrap()).unwrap()
}

const KP: [f64; 2] = [400.0, 400.0];
const KD: [f64; 2] = [40.0, 40.0];
const M: [f64; 2] = [1.0, 0.5];

fn params(variant: &CStr) -> ControllerParams {
    let mut p = tddob_controller_params_default();
    p.variant = variant.as_ptr();
    p.joints = 2;
    p.kp = KP.as_ptr();
    p.kd = KD.as_ptr();
    p.nominal_inertia = M.as_ptr();
    p
}

fn new(p: &ControllerParams) -> Result<*mut Controller, (Status, String)> {
    let mut c = null_mut();
    match unsafe { tddob_controller_new(p, &mut c) } {
        Status::TddobOk => Ok(c),
        s => {
            assert!(c.is_null(), "no handle on failure");
            Err((s, last_error()))
        }
    }
}

fn step(c: *mut Controller, q: &[f64], qdd: *const f64, tau: &mut [f64]) -> Status {
    let qd = [0.1, -0.2];
    let q_ref = [0.3, 0.1];
    unsafe {
        tddob_controller_step(
            c,
            q.len(),
            q.as_ptr(),
            qd.as_ptr(),
            qdd,
            q_ref.as_ptr(),
            null(),
            null(),
            tau.as_mut_ptr(),
        )
    }
}

#[test]
fn bad_parameters_are_named_in_the_c_words() {
    let err = |p: ControllerParams| new(&p).unwrap_err();
    assert_eq!(
        err(params(c"td-slow")),
        (
            Status::TddobErrorParameter,
            "variant: unknown `td-slow`; expected pd, inverse-model, td-ideal, td-delayed, td-direct or td-high-gain".into()
        )
    );
    let mut p = params(c"td-delayed");
    p.period = -1e-3;
    assert_eq!(
        err(p),
        (
            Status::TddobErrorParameter,
            "period (joint 0): must be finite and > 0, got -0.001".into()
        )
    );
    let mut p = params(c"td-delayed");
    p.q_filter_order = 3;
    p.q_filter_bandwidth = 100.0;
    assert!(err(p)
        .1
        .starts_with("q_filter_order (joint 0): must be 1 or 2"));
    let mut p = params(c"td-delayed");
    p.q_filter_order = 1;
    p.q_filter_bandwidth = 4000.0;
    p.q_filter_discretisation = c"tustin".as_ptr();
    assert!(
        err(p).1.contains("past the Nyquist frequency"),
        "{}",
        err(p).1
    );
    let mut p = params(c"td-high-gain");
    p.q_filter_order = 1;
    assert!(err(p).1.starts_with("q_filter_order: the high-gain form"));
    assert!(err(params(c"pd-gravity")).1.contains("needs a URDF model"));
    let mut p = params(c"td-delayed");
    p.kd = null();
    assert_eq!(err(p), (Status::TddobErrorPointer, "kd: NULL".into()));
    let mut p = params(c"td-delayed");
    p.joints = 0;
    assert_eq!(err(p).0, Status::TddobErrorParameter);
    let mut out = null_mut();
    let s = unsafe { tddob_controller_new(null(), &mut out) };
    assert_eq!(
        (s, last_error()),
        (Status::TddobErrorPointer, "params: NULL".into())
    );
    // The message is the C string tddob_last_error() returns.
    let c_text = unsafe { CStr::from_ptr(tddob_last_error()) };
    assert_eq!(c_text.to_str().unwrap(), "params: NULL");
}

#[test]
fn a_refused_step_changes_nothing() {
    let reference = new(&params(c"td-delayed")).unwrap();
    let c = new(&params(c"td-delayed")).unwrap();
    let (mut expected, mut tau) = ([0.0; 2], [7.0; 2]);
    // A NaN, a wrong count, a misaligned pointer: refused, τ untouched.
    assert_eq!(
        step(c, &[f64::NAN, 0.0], null(), &mut tau),
        Status::TddobErrorNotFinite
    );
    assert_eq!(last_error(), "q[0]: must be finite, got NaN");
    assert_eq!(step(c, &[0.0], null(), &mut tau), Status::TddobErrorLength);
    assert_eq!(last_error(), "joints: 1 given, the handle has 2");
    let bytes = [0u8; 24];
    let misaligned = unsafe { bytes.as_ptr().add(1) }.cast::<f64>();
    assert_eq!(
        step(c, &[0.0, 0.0], misaligned, &mut tau),
        Status::TddobErrorPointer
    );
    assert_eq!(last_error(), "qdd: not aligned for its type");
    assert_eq!(tau, [7.0; 2]);
    // ... and the handle steps on as one that never saw them.
    for k in 0..50 {
        let q = [0.01 * k as f64, -0.02 * k as f64];
        assert_eq!(step(reference, &q, null(), &mut expected), Status::TddobOk);
        assert_eq!(step(c, &q, null(), &mut tau), Status::TddobOk);
        assert_eq!(tau.map(f64::to_bits), expected.map(f64::to_bits));
    }
    unsafe {
        tddob_controller_free(c);
        tddob_controller_free(reference);
    }
}

#[test]
fn the_sensors_a_variant_reads_are_required() {
    let mut tau = [0.0; 2];
    let c = new(&params(c"td-direct")).unwrap();
    assert_eq!(
        step(c, &[0.0, 0.0], null(), &mut tau),
        Status::TddobErrorPointer
    );
    assert_eq!(
        last_error(),
        "qdd: NULL; `td-direct` reads an accelerometer"
    );
    assert_eq!(
        step(c, &[0.0, 0.0], [0.0, 0.0].as_ptr(), &mut tau),
        Status::TddobOk
    );
    let c2 = new(&params(c"td-ideal")).unwrap();
    assert_eq!(
        step(c2, &[0.0, 0.0], null(), &mut tau),
        Status::TddobErrorPointer
    );
    assert_eq!(
        last_error(),
        "tau_ext: NULL; `td-ideal` reads the external torque"
    );
    // A controller from parameters has no reference of its own.
    let q = [0.0, 0.0];
    let s = unsafe {
        tddob_controller_step(
            c,
            2,
            q.as_ptr(),
            q.as_ptr(),
            q.as_ptr(),
            null(),
            null(),
            null(),
            tau.as_mut_ptr(),
        )
    };
    assert_eq!(s, Status::TddobErrorPointer);
    assert_eq!(
        last_error(),
        "q_ref: NULL, and this controller has no scene reference"
    );
    unsafe {
        tddob_controller_free(c);
        tddob_controller_free(c2);
        tddob_controller_free(null_mut());
    }
}

#[test]
fn the_last_command_and_reset() {
    let c = new(&params(c"td-delayed")).unwrap();
    let mut last = [JointCommand::default(); 2];
    let mut tau = [0.0; 2];
    let q = [0.0, 0.0];
    let first = {
        assert_eq!(step(c, &q, null(), &mut tau), Status::TddobOk);
        tau
    };
    assert_eq!(
        unsafe { tddob_controller_last(c, 2, last.as_mut_ptr()) },
        Status::TddobOk
    );
    assert_eq!(last.map(|l| l.torque), tau);
    // ū = K_p·(q_ref − q) + K_d·(0 − q̇), d̂ = 0 at the first sample: τ = m̂·ū.
    assert_eq!(last[0].outer_loop, 400.0 * 0.3 + 40.0 * -0.1);
    assert_eq!(tau[0], 1.0 * last[0].outer_loop);
    for _ in 0..10 {
        step(c, &[0.05, 0.02], null(), &mut tau);
    }
    assert_eq!(unsafe { tddob_controller_reset(c) }, Status::TddobOk);
    step(c, &q, null(), &mut tau);
    assert_eq!(tau, first, "after reset, as the first sample");
    assert_eq!(unsafe { tddob_controller_joints(c) }, 2);
    assert_eq!(unsafe { tddob_controller_period(c) }, 0.001);
    assert_eq!(unsafe { tddob_controller_joints(null()) }, 0);
    unsafe { tddob_controller_free(c) };
}

#[test]
fn scenes_that_need_the_model_in_the_loop_are_refused_and_bad_scenes_named() {
    let path = repo("scenes/arms/panda-payload.toml");
    for (set, words) in [
        (
            c"controller.variant=\"pd-gravity\"",
            "controller.variant `pd-gravity`",
        ),
        (
            c"estimator.compensate=true",
            "[estimator] compensate = true",
        ),
    ] {
        let mut c = null_mut();
        let s = unsafe { tddob_controller_from_scene(path.as_ptr(), &set.as_ptr(), 1, &mut c) };
        assert_eq!(s, Status::TddobErrorUnsupported);
        assert!(last_error().contains(words), "{}", last_error());
        assert!(c.is_null());
    }
    let mut c = null_mut();
    let missing = repo("scenes/none.toml");
    let s = unsafe { tddob_controller_from_scene(missing.as_ptr(), null(), 0, &mut c) };
    assert_eq!(s, Status::TddobErrorScene);
    assert!(
        last_error().contains("none.toml: cannot read scene"),
        "{}",
        last_error()
    );
    let bad = c"controller.kp=-1.0";
    let s = unsafe { tddob_controller_from_scene(path.as_ptr(), &bad.as_ptr(), 1, &mut c) };
    assert_eq!(s, Status::TddobErrorScene);
    assert!(last_error().contains("controller.kp"), "{}", last_error());
}

#[test]
fn estimator_parameters_and_inputs_are_checked() {
    let (mass, bandwidth) = ([1.0], [50.0]);
    let mut p = EstimatorParams {
        kind: c"kalman".as_ptr(),
        joints: 1,
        mass: mass.as_ptr(),
        damping: null(),
        stiffness: null(),
        bandwidth: bandwidth.as_ptr(),
        threshold: null(),
        period: 1e-3,
    };
    let mut e = null_mut();
    assert_eq!(
        unsafe { tddob_estimator_new(&p, &mut e) },
        Status::TddobErrorParameter
    );
    assert_eq!(
        last_error(),
        "kind: unknown `kalman`; expected \"momentum\" or \"td-dob\""
    );
    p.kind = c"momentum".as_ptr();
    let zero = [0.0];
    p.mass = zero.as_ptr();
    assert_eq!(
        unsafe { tddob_estimator_new(&p, &mut e) },
        Status::TddobErrorParameter
    );
    assert_eq!(last_error(), "mass: must be finite and > 0, got 0");
    p.mass = mass.as_ptr();
    assert_eq!(unsafe { tddob_estimator_new(&p, &mut e) }, Status::TddobOk);
    let (q, mut out) = ([f64::INFINITY], [5.0]);
    let s = unsafe {
        tddob_estimator_update(
            e,
            1,
            zero.as_ptr(),
            zero.as_ptr(),
            q.as_ptr(),
            out.as_mut_ptr(),
        )
    };
    assert_eq!(
        (s, last_error()),
        (
            Status::TddobErrorNotFinite,
            "tau[0]: must be finite, got inf".into()
        )
    );
    assert_eq!(out, [5.0]);
    // A constant 2 N·m on the mass at rest: τ̂_ext → 2·(1 − e^{−K t}), exactly the filter's.
    let force = [-2.0];
    for k in 0..=100_i32 {
        let s = unsafe {
            tddob_estimator_update(
                e,
                1,
                zero.as_ptr(),
                zero.as_ptr(),
                force.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        assert_eq!(s, Status::TddobOk);
        // The mass does not move, so the external torque is what holds it against τ = −2.
        // The first sample primes the measurement; from it on, t = k·T of filtering.
        let t = f64::from(k) * 1e-3;
        let expected = 2.0 * (1.0 - (-50.0_f64 * t).exp());
        assert!(
            (out[0] - expected).abs() < 1e-12,
            "k {k}: {} vs {expected}",
            out[0]
        );
    }
    unsafe { tddob_estimator_free(e) };
}
