//! `tddob_controller`: the joint law of the lab (PD + TD-DOB + torque limit), one sample per
//! `tddob_controller_step`, built from a scene or from parameters.

use std::ffi::c_char;

use tddob_control::{ControllerState, Discretisation, JointSample, QFilter, Reference};
use tddob_lab::experiment::{
    controller_from_parameters, reference_at, LawParameterError, LawParameters,
};
use tddob_lab::scene::{ReferenceSpec, Variant};

use crate::error::fail;
use crate::input::{finite, handle, joint_count, optional, pointer, publish, text, values, write};
use crate::{guarded, Status};

/// Joints a handle may have (as many as a URDF may have links).
const MAX_JOINTS: usize = tddob_model::MAX_LINKS;

/// A controller: its law (immutable once built) and its state. Opaque to C.
pub struct Controller {
    law: tddob_control::Controller,
    variant: Variant,
    /// T, s.
    period: f64,
    /// The torque that holds q0 (`initial_estimate = "hold"` of a scene), N·m.
    hold_torque: Option<Vec<f64>>,
    /// The scene's reference, used when `q_ref` is NULL.
    references: Option<Vec<ReferenceSpec>>,
    state: ControllerState,
    /// The first sample has set the law's state.
    started: bool,
    /// Samples stepped; the next is at t = k·T.
    k: u64,
    /// Set while the law runs: still set after a panic, which leaves the state unknown.
    busy: bool,
    // Buffers of one step, sized at construction.
    samples: Vec<JointSample>,
    refs: Vec<Reference>,
    feedforward: Vec<f64>,
    last: Vec<tddob_control::JointCommand>,
}

/// The parameters of `tddob_controller_new`: one law on every joint, with per-joint arrays
/// of `joints` values. Start from `tddob_controller_params_default()`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ControllerParams {
    /// A scene's `controller.variant`: "pd", "inverse-model", "td-ideal", "td-delayed",
    /// "td-direct" or "td-high-gain" (NUL-terminated).
    pub variant: *const c_char,
    /// The number of joints n, 1 to 256.
    pub joints: usize,
    /// K_p per joint, 1/s^2 (the outer loop is in acceleration units).
    pub kp: *const f64,
    /// K_d per joint, 1/s.
    pub kd: *const f64,
    /// The nominal inertia m^ per joint, kg*m^2 (kg).
    pub nominal_inertia: *const f64,
    /// |tau| limit per joint, N*m (N); NULL for none.
    pub torque_limit: *const f64,
    /// Per joint, nonzero for a continuous joint (its error wraps to (-pi, pi]); NULL for none.
    pub wraps_position: *const u8,
    /// The Q filter: 0 for Q = 1, else the order (1 or 2) of the low-pass (w/(s+w))^n.
    pub q_filter_order: u8,
    /// w of the low-pass Q, rad/s.
    pub q_filter_bandwidth: f64,
    /// "exact" (NULL) or "tustin".
    pub q_filter_discretisation: *const c_char,
    /// The control period T, s.
    pub period: f64,
    /// Time the compensation switches on, s (moved onto the control grid).
    pub switch_on_time: f64,
    /// Ramp of the compensation from 0 to full after switch-on, s.
    pub switch_on_ramp: f64,
}

/// What the law decided for one joint at the last sample.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointCommand {
    /// The outer loop u = qdd_ref + K_d*(qd_ref - qd) + K_p*(q_ref - q), rad/s^2.
    pub outer_loop: f64,
    /// The observer's estimate d^, N*m (0 for PD).
    pub disturbance_estimate: f64,
    /// The torque the law asked for, before the limit, N*m.
    pub commanded_torque: f64,
    /// The torque to apply until the next sample, N*m.
    pub torque: f64,
    /// The limit cut the torque.
    pub saturated: bool,
}

/// The defaults of `tddob_controller_params`: no variant or gains (set them), Q = 1, T = 1 ms,
/// no torque limit, no wrap, compensation on from t = 0.
#[no_mangle]
pub extern "C" fn tddob_controller_params_default() -> ControllerParams {
    ControllerParams {
        variant: std::ptr::null(),
        joints: 0,
        kp: std::ptr::null(),
        kd: std::ptr::null(),
        nominal_inertia: std::ptr::null(),
        torque_limit: std::ptr::null(),
        wraps_position: std::ptr::null(),
        q_filter_order: 0,
        q_filter_bandwidth: 0.0,
        q_filter_discretisation: std::ptr::null(),
        period: 0.001,
        switch_on_time: 0.0,
        switch_on_ramp: 0.0,
    }
}

impl Controller {
    fn new(
        law: tddob_control::Controller,
        variant: Variant,
        period: f64,
        hold_torque: Option<Vec<f64>>,
        references: Option<Vec<ReferenceSpec>>,
    ) -> Self {
        let n = law.joints.len();
        let samples = vec![JointSample::default(); n];
        Controller {
            state: law.initial_state(&samples),
            law,
            variant,
            period,
            hold_torque,
            references,
            started: false,
            k: 0,
            busy: false,
            samples,
            refs: vec![Reference::default(); n],
            feedforward: vec![0.0; n],
            last: vec![tddob_control::JointCommand::default(); n],
        }
    }

    fn joints(&self) -> usize {
        self.law.joints.len()
    }

    /// The law of one sample with the buffers filled: the first sets the state from its
    /// measurement (holding the scene's torque), as `tddob.Controller.step` does.
    fn advance(&mut self) {
        if !self.started {
            for (i, joint) in self.law.joints.iter().enumerate() {
                let sample = &self.samples[i];
                self.state.joints[i] = match &self.hold_torque {
                    Some(hold) => joint.initial_state_holding(sample, hold[i]),
                    None => joint.initial_state(sample),
                };
            }
            self.started = true;
        }
        let t = self.k as f64 * self.period;
        self.law.step(
            &mut self.state,
            t,
            &self.refs,
            &self.samples,
            &self.feedforward,
            &mut self.last,
        );
        self.k += 1;
    }
}

/// The C names of a law's parameters (the lab names them as a scene does).
fn c_name(parameter: &str) -> &str {
    match parameter {
        "control_period" => "period",
        "q_filter.order" => "q_filter_order",
        "q_filter.bandwidth" => "q_filter_bandwidth",
        p => p,
    }
}

fn law_error(e: LawParameterError) -> Status {
    let status = Status::TddobErrorParameter;
    match e {
        LawParameterError::Lengths { expected } => fail(
            status,
            format_args!("joints: every array needs {expected} values"),
        ),
        LawParameterError::NeedsModel(v) => fail(
            status,
            format_args!(
                "variant: `{}` needs a URDF model; use \"pd\" and pass your model's torque as feedforward to tddob_controller_step_ext",
                v.name()
            ),
        ),
        LawParameterError::BeyondNyquist(message) => fail(
            status,
            format_args!(
                "q_filter_bandwidth: {message}: a Tustin low-pass there is no low-pass; lower it, or use \"exact\""
            ),
        ),
        LawParameterError::HighGainNeedsIdentity => fail(
            status,
            format_args!(
                "q_filter_order: the high-gain form is the TD-DOB with Q = 1; use 0 (identity)"
            ),
        ),
        LawParameterError::Joint { joint, error } => fail(
            status,
            format_args!(
                "{} (joint {joint}): {}",
                c_name(error.parameter),
                error.message
            ),
        ),
    }
}

/// The law's Q filter of `params`.
///
/// # Safety
/// As `tddob_controller_new`.
unsafe fn q_filter(params: &ControllerParams) -> Result<QFilter, Status> {
    if params.q_filter_order == 0 {
        return Ok(QFilter::Identity);
    }
    let discretisation = match params.q_filter_discretisation.is_null() {
        true => Discretisation::Exact,
        // SAFETY: the caller's contract.
        false => {
            match unsafe { text(params.q_filter_discretisation, "q_filter_discretisation") }? {
                "exact" => Discretisation::Exact,
                "tustin" => Discretisation::Tustin,
                other => {
                    return Err(fail(
                        Status::TddobErrorParameter,
                        format_args!(
                    "q_filter_discretisation: unknown `{other}`; expected \"exact\" or \"tustin\""
                ),
                    ))
                }
            }
        }
    };
    Ok(QFilter::LowPass {
        order: params.q_filter_order,
        bandwidth: params.q_filter_bandwidth,
        discretisation,
    })
}

/// The variant a scene calls `name`.
fn variant_named(name: &str) -> Result<Variant, Status> {
    Variant::from_name(name).ok_or_else(|| {
        fail(
            Status::TddobErrorParameter,
            format_args!(
                "variant: unknown `{name}`; expected pd, inverse-model, td-ideal, td-delayed, td-direct or td-high-gain"
            ),
        )
    })
}

/// A controller from parameters, into `*out` (untouched on error). The law is the lab's
/// `controller_from_parameters`, as `tddob.Controller(...)` builds it.
///
/// # Safety
/// `params` points at a `tddob_controller_params` whose strings are NUL-terminated and whose
/// arrays hold `params->joints` values; `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_new(
    params: *const ControllerParams,
    out: *mut *mut Controller,
) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract, for this and every read below.
        let p = unsafe { *pointer(params, "params")? };
        pointer(out.cast_const(), "out")?;
        let n = p.joints;
        if n == 0 || n > MAX_JOINTS {
            return Err(fail(
                Status::TddobErrorParameter,
                format_args!("joints: {n}; a controller has 1 to {MAX_JOINTS}"),
            ));
        }
        let variant = variant_named(unsafe { text(p.variant, "variant") }?)?;
        let kp = unsafe { values(p.kp, n, "kp") }?;
        let kd = unsafe { values(p.kd, n, "kd") }?;
        let m_hat = unsafe { values(p.nominal_inertia, n, "nominal_inertia") }?;
        let limit = match p.torque_limit.is_null() {
            true => vec![f64::INFINITY; n],
            false => unsafe { values(p.torque_limit, n, "torque_limit") }?.to_vec(),
        };
        let wraps: Vec<bool> = match p.wraps_position.is_null() {
            true => vec![false; n],
            false => unsafe { values(p.wraps_position, n, "wraps_position") }?
                .iter()
                .map(|&w| w != 0)
                .collect(),
        };
        let parameters = LawParameters {
            variant,
            q_filter: unsafe { q_filter(&p) }?,
            kp,
            kd,
            nominal_inertia: m_hat,
            torque_limit: &limit,
            wraps_position: &wraps,
            switch_on: (p.switch_on_time, p.switch_on_ramp),
            period: p.period,
        };
        let law = controller_from_parameters(&parameters).map_err(law_error)?;
        let controller = Controller::new(law, variant, p.period, None, None);
        unsafe { publish(out, controller) };
        Ok(())
    })
}

/// The controller of a scene file's `[controller]` (with `n_set` overrides at `set`, each
/// `"key=value"` as `tddob run --set`), into `*out`: its law, m^ (also "mass-matrix"), torque
/// limits, switch-on, `initial_estimate` and its reference (used when `q_ref` is NULL).
/// Relative paths in the scene are relative to the scene file. `pd-gravity`,
/// `computed-torque` and `[estimator] compensate = true` need the URDF model in the loop and
/// are refused (`TDDOB_ERROR_UNSUPPORTED`): pass the model torque as feedforward instead.
///
/// # Safety
/// `path` is NUL-terminated; `set` points at `n_set` NUL-terminated strings (any when
/// `n_set` is 0); `out` is writable.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_from_scene(
    path: *const c_char,
    set: *const *const c_char,
    n_set: usize,
    out: *mut *mut Controller,
) -> Status {
    guarded(|| {
        pointer(out.cast_const(), "out")?;
        // SAFETY: the caller's contract.
        let e = unsafe { crate::scene::experiment(path, set, n_set) }?;
        if e.variant.is_model_based() || e.estimator.compensate {
            let what = match e.estimator.compensate {
                true => "[estimator] compensate = true".to_string(),
                false => format!("controller.variant `{}`", e.variant.name()),
            };
            return Err(fail(
                Status::TddobErrorUnsupported,
                format_args!(
                    "{}: {what} needs the URDF model in the loop, which the C ABI does not run; use a TD-DOB variant and pass your model's torque (or -tau_ext^ of a tddob_estimator) as feedforward to tddob_controller_step_ext",
                    e.scene_file.display()
                ),
            ));
        }
        let controller = Controller::new(
            e.controller,
            e.variant,
            e.period,
            e.hold_torque,
            Some(e.references),
        );
        // SAFETY: checked above.
        unsafe { publish(out, controller) };
        Ok(())
    })
}

/// One control sample at t = k*T: the measured `q` (rad or m), `qd` (rad/s) and `qdd`
/// (rad/s^2; read by `td-direct` only, may be NULL otherwise), the reference `q_ref`,
/// `qd_ref`, `qdd_ref` (NULL rates are 0; a NULL `q_ref` takes the scene's reference) ->
/// `tau_out`, the torque to apply until the next sample (N*m, after the limit). Each array
/// holds `joints` values, the controller's count. The first call sets the law's state from
/// its measurement. Allocates nothing, takes no lock, makes no system call.
///
/// # Safety
/// `c` is a live controller used by one thread at a time; every non-NULL array holds `joints`
/// doubles; `tau_out` may alias an input.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_step(
    c: *mut Controller,
    joints: usize,
    q: *const f64,
    qd: *const f64,
    qdd: *const f64,
    q_ref: *const f64,
    qd_ref: *const f64,
    qdd_ref: *const f64,
    tau_out: *mut f64,
) -> Status {
    let none = std::ptr::null();
    // SAFETY: the caller's contract.
    unsafe {
        tddob_controller_step_ext(
            c, joints, q, qd, qdd, q_ref, qd_ref, qdd_ref, none, none, tau_out,
        )
    }
}

/// `tddob_controller_step` with a `feedforward` torque added to the law's (N*m, e.g. a model's
/// gravity or -tau_ext^ of an estimator; NULL for none) and the measured external torque
/// `tau_ext` (N*m) that `td-ideal` reads (NULL otherwise).
///
/// # Safety
/// As `tddob_controller_step`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn tddob_controller_step_ext(
    c: *mut Controller,
    joints: usize,
    q: *const f64,
    qd: *const f64,
    qdd: *const f64,
    q_ref: *const f64,
    qd_ref: *const f64,
    qdd_ref: *const f64,
    feedforward: *const f64,
    tau_ext: *const f64,
    tau_out: *mut f64,
) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract, for this and every read below.
        let c = unsafe { handle(c, "controller") }?;
        if c.busy {
            return Err(fail(
                Status::TddobErrorInternal,
                format_args!("controller: an earlier step failed inside the law; free it"),
            ));
        }
        joint_count(joints, c.joints())?;
        let n = joints;
        let q = unsafe { finite(q, n, "q") }?;
        let qd = unsafe { finite(qd, n, "qd") }?;
        let qdd = unsafe { optional(qdd, n, "qdd") }?;
        let tau_ext = unsafe { optional(tau_ext, n, "tau_ext") }?;
        let q_ref = unsafe { optional(q_ref, n, "q_ref") }?;
        let qd_ref = unsafe { optional(qd_ref, n, "qd_ref") }?;
        let qdd_ref = unsafe { optional(qdd_ref, n, "qdd_ref") }?;
        let feedforward = unsafe { optional(feedforward, n, "feedforward") }?;
        pointer(tau_out.cast_const(), "tau_out")?;
        // The messages are literals: a refusal in the loop allocates nothing either.
        match c.variant {
            Variant::TdDirect if qdd.is_none() => {
                return Err(fail(
                    Status::TddobErrorPointer,
                    format_args!("qdd: NULL; `td-direct` reads an accelerometer"),
                ))
            }
            Variant::TdIdeal if tau_ext.is_none() => {
                return Err(fail(
                    Status::TddobErrorPointer,
                    format_args!("tau_ext: NULL; `td-ideal` reads the external torque"),
                ))
            }
            _ => {}
        }
        if q_ref.is_none() && c.references.is_none() {
            return Err(fail(
                Status::TddobErrorPointer,
                format_args!("q_ref: NULL, and this controller has no scene reference"),
            ));
        }
        // Every input is good: only now does the state move.
        let at = |v: Option<&[f64]>, i: usize| v.map_or(0.0, |v| v[i]);
        let t = c.k as f64 * c.period;
        for i in 0..n {
            c.samples[i] = JointSample {
                position: q[i],
                velocity: qd[i],
                acceleration: at(qdd, i),
                external_torque: at(tau_ext, i),
            };
            c.refs[i] = match (q_ref, &c.references) {
                (Some(r), _) => Reference {
                    position: r[i],
                    velocity: at(qd_ref, i),
                    acceleration: at(qdd_ref, i),
                },
                (None, Some(scene)) => reference_at(&scene[i], t, c.period),
                (None, None) => unreachable!("refused above"),
            };
            // As `tddob.Controller.step`: the model torque (0 here), plus the caller's.
            c.feedforward[i] = 0.0;
            if let Some(f) = feedforward {
                c.feedforward[i] += f[i];
            }
        }
        c.busy = true;
        c.advance();
        c.busy = false;
        // SAFETY: checked above; `n` values (the caller's contract).
        unsafe { write(tau_out, c.last.iter().map(|l| l.torque)) };
        Ok(())
    })
}

/// What the law decided at the last sample, one `tddob_joint_command` per joint into `out`
/// (`joints` of them); zeros before the first step.
///
/// # Safety
/// `c` is a live controller; `out` points at `joints` writable commands.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_last(
    c: *const Controller,
    joints: usize,
    out: *mut JointCommand,
) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let c = unsafe { handle(c.cast_mut(), "controller") }?;
        joint_count(joints, c.joints())?;
        pointer(out.cast_const(), "out")?;
        for (i, l) in c.last.iter().enumerate() {
            let command = JointCommand {
                outer_loop: l.outer_loop,
                disturbance_estimate: l.disturbance_estimate,
                commanded_torque: l.commanded_torque,
                torque: l.torque,
                saturated: l.saturated,
            };
            // SAFETY: `joints` writable commands (the caller's contract).
            unsafe { out.add(i).write(command) };
        }
        Ok(())
    })
}

/// Back to before the first sample: the next step starts the law again at t = 0.
///
/// # Safety
/// `c` is a live controller used by one thread at a time.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_reset(c: *mut Controller) -> Status {
    guarded(|| {
        // SAFETY: the caller's contract.
        let c = unsafe { handle(c, "controller") }?;
        c.started = false;
        c.k = 0;
        c.busy = false;
        c.last.fill(tddob_control::JointCommand::default());
        Ok(())
    })
}

/// The controller's joint count (0 for NULL).
///
/// # Safety
/// `c` is a live controller or NULL.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_joints(c: *const Controller) -> usize {
    // SAFETY: the caller's contract.
    unsafe { c.as_ref() }.map_or(0, Controller::joints)
}

/// The controller's period T, s (NaN for NULL).
///
/// # Safety
/// `c` is a live controller or NULL.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_period(c: *const Controller) -> f64 {
    // SAFETY: the caller's contract.
    unsafe { c.as_ref() }.map_or(f64::NAN, |c| c.period)
}

/// Frees a controller (NULL is ignored).
///
/// # Safety
/// `c` is NULL or a controller from `tddob_controller_new`/`_from_scene`, not used after.
#[no_mangle]
pub unsafe extern "C" fn tddob_controller_free(c: *mut Controller) {
    if !c.is_null() {
        // SAFETY: the caller's contract: made by `Box::into_raw`, freed once.
        drop(unsafe { Box::from_raw(c) });
    }
}
