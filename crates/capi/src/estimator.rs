//! `tddob_estimator`: the lab's external-torque estimator (the generalized-momentum observer or
//! the TD-DOB's measurement through K/(s+K)), one sample per `tddob_estimator_update`.

use std::ffi::c_char;

use tddob_control::JointSample;
use tddob_lab::experiment::estimator::{Estimator as LabEstimator, EstimatorState};
use tddob_lab::experiment::{LinearPlant, NominalModel};
use tddob_lab::scene::EstimatorKind;
use tddob_lab::Measurement;

use crate::error::fail;
use crate::input::{finite, handle, joint_count, pointer, publish, text, values, write};
use crate::{guarded, Status};

/// An estimator: the lab's, its nominal model and its state. Opaque to C.
pub struct Estimator {
    estimator: LabEstimator,
    nominal: NominalModel,
    state: EstimatorState,
    /// The buffer of one update's measurement.
    measurement: Measurement,
    /// The last update started a collision detection.
    detected: bool,
}

/// The parameters of `tddob_estimator_new`: one observer per joint on the uncoupled linear
/// model m*qdd + b*qd + k*q = tau of each joint. (An arm's URDF model comes with a scene:
/// `tddob_estimator_from_scene`.)
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct EstimatorParams {
    /// "momentum" (the generalized-momentum observer) or "td-dob" (the TD-DOB's
    /// measurement with the mean acceleration of the last period).
    pub kind: *const c_char,
    /// The number of joints n, 1 to 256.
    pub joints: usize,
    /// m per joint, kg*m^2 (kg).
    pub mass: *const f64,
    /// b per joint, N*m*s/rad (N*s/m); NULL for 0.
    pub damping: *const f64,
    /// k per joint, N*m/rad (N/m); NULL for 0.
    pub stiffness: *const f64,
    /// The observer bandwidth K per joint, rad/s.
    pub bandwidth: *const f64,
    /// |tau_ext^| per joint above which a collision is detected, N*m (N); NULL for none.
    pub threshold: *const f64,
    /// The control period T, s.
    pub period: f64,
}

impl Estimator {
    fn new(estimator: LabEstimator, nominal: NominalModel) -> Self {
        Estimator {
            state: estimator.initial_state(),
            measurement: Measurement {
                joints: vec![JointSample::default(); estimator.joints()],
            },
            estimator,
            nominal,
            detected: false,
        }
    }

    fn joints(&self) -> usize {
        self.estimator.joints()
    }
}

/// `n` values at `p`, or `n` zeros for NULL.
///
/// # Safety
/// `p` is NULL or points at `n` doubles.
unsafe fn or_zeros(p: *const f64, n: usize, name: &str) -> Result<Vec<f64>, Status> {
    match p.is_null() {
        true => Ok(vec![0.0; n]),
        // SAFETY: the caller's contract.
        false => unsafe { values(p, n, name) }.map(<[f64]>::to_vec),
    }
}

/// An estimator from parameters, into `*out` (untouched on error).
///
/// # Safety
/// `params` points at a `tddob_estimator_params` whose string is NUL-terminated and whose
/// arrays hold `params->joints` values; `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_new(
    params: *const EstimatorParams,
    out: *mut *mut Estimator,
) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract, for this and every read below.
        let p = unsafe { *pointer(params, "params")? };
        pointer(out.cast_const(), "out")?;
        let n = p.joints;
        if n == 0 || n > tddob_model::MAX_LINKS {
            return Err(fail(
                Status::TddobErrorParameter,
                format_args!(
                    "joints: {n}; an estimator has 1 to {}",
                    tddob_model::MAX_LINKS
                ),
            ));
        }
        let kind = match unsafe { text(p.kind, "kind") }? {
            "momentum" => EstimatorKind::Momentum,
            "td-dob" => EstimatorKind::TdDob,
            other => {
                return Err(fail(
                    Status::TddobErrorParameter,
                    format_args!("kind: unknown `{other}`; expected \"momentum\" or \"td-dob\""),
                ))
            }
        };
        let mass = unsafe { values(p.mass, n, "mass") }?;
        let damping = unsafe { or_zeros(p.damping, n, "damping") }?;
        let stiffness = unsafe { or_zeros(p.stiffness, n, "stiffness") }?;
        let plants: Vec<LinearPlant> = (0..n)
            .map(|i| LinearPlant {
                mass: mass[i],
                damping: damping[i],
                stiffness: stiffness[i],
            })
            .collect();
        let bandwidth = unsafe { values(p.bandwidth, n, "bandwidth") }?;
        let threshold = match p.threshold.is_null() {
            true => None,
            false => Some(unsafe { values(p.threshold, n, "threshold") }?.to_vec()),
        };
        let estimator = LabEstimator::linear(kind, &plants, bandwidth, threshold, p.period)
            .map_err(|e| {
                let name = match e.parameter {
                    "control_period" => "period",
                    p => p,
                };
                fail(
                    Status::TddobErrorParameter,
                    format_args!("{name}: {}", e.message),
                )
            })?;
        let nominal = NominalModel {
            arm: None,
            linear: None,
        };
        unsafe { publish(out, Estimator::new(estimator, nominal)) };
        Ok(())
    })
}

/// The `[estimator]` of a scene file (with `n_set` overrides at `set`, each `"key=value"`),
/// into `*out`: its kind, bandwidth, threshold and the nominal model (the URDF's, or the
/// linear plant's m, b, k).
///
/// # Safety
/// As `tddob_controller_from_scene`.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_from_scene(
    path: *const c_char,
    set: *const *const c_char,
    n_set: usize,
    out: *mut *mut Estimator,
) -> Status {
    guarded(|| {
        pointer(out.cast_const(), "out")?;
        // SAFETY: the caller's contract.
        let e = unsafe { crate::scene::experiment(path, set, n_set) }?;
        // SAFETY: checked above.
        unsafe { publish(out, Estimator::new(e.estimator, e.nominal)) };
        Ok(())
    })
}

/// Feeds the measurement at t (`q`, rad or m; `qd`, rad/s) with the torque `tau` held over
/// the last period (N*m; zeros at the first sample) -> `tau_ext_out`, the estimated external
/// torque tau_ext^ at t (N*m). Each array holds `joints` values. Allocates nothing, takes no
/// lock, makes no system call.
///
/// # Safety
/// `e` is a live estimator used by one thread at a time; every array holds `joints` doubles;
/// `tau_ext_out` may alias an input.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_update(
    e: *mut Estimator,
    joints: usize,
    q: *const f64,
    qd: *const f64,
    tau: *const f64,
    tau_ext_out: *mut f64,
) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract, for this and every read below.
        let e = unsafe { handle(e, "estimator") }?;
        joint_count(joints, e.joints())?;
        let n = joints;
        let q = unsafe { finite(q, n, "q") }?;
        let qd = unsafe { finite(qd, n, "qd") }?;
        let tau = unsafe { finite(tau, n, "tau") }?;
        pointer(tau_ext_out.cast_const(), "tau_ext_out")?;
        for (i, s) in e.measurement.joints.iter_mut().enumerate() {
            *s = JointSample {
                position: q[i],
                velocity: qd[i],
                ..JointSample::default()
            };
        }
        e.detected = e
            .estimator
            .update(&mut e.state, &e.nominal, &e.measurement, tau);
        let estimate = e.state.observer.estimate.iter().copied();
        // SAFETY: checked above; `n` values (the caller's contract).
        unsafe { write(tau_ext_out, estimate) };
        Ok(())
    })
}

/// 1 when the last update started a collision detection (|tau_ext^| of some joint rose past
/// its threshold), 0 otherwise or for NULL.
///
/// # Safety
/// `e` is a live estimator or NULL.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_detected(e: *const Estimator) -> bool {
    // SAFETY: the caller's contract.
    unsafe { e.as_ref() }.is_some_and(|e| e.detected)
}

/// Back to before the first measurement, with a zero estimate.
///
/// # Safety
/// `e` is a live estimator used by one thread at a time.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_reset(e: *mut Estimator) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let e = unsafe { handle(e, "estimator") }?;
        e.state = e.estimator.initial_state();
        e.detected = false;
        Ok(())
    })
}

/// The estimator's joint count (0 for NULL).
///
/// # Safety
/// `e` is a live estimator or NULL.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_joints(e: *const Estimator) -> usize {
    // SAFETY: the caller's contract.
    unsafe { e.as_ref() }.map_or(0, Estimator::joints)
}

/// Frees an estimator (NULL is ignored).
///
/// # Safety
/// `e` is NULL or an estimator from `tddob_estimator_new`/`_from_scene`, not used after.
#[no_mangle]
pub unsafe extern "C" fn tddob_estimator_free(e: *mut Estimator) {
    if !e.is_null() {
        // SAFETY: the caller's contract: made by `Box::into_raw`, freed once.
        drop(unsafe { Box::from_raw(e) });
    }
}
