//! `tddob._tddob`, the native half of the Python package `tddob` (PyO3 + numpy).
//!
//! Everything long (a run, a study, an analysis, building an arm) runs on a worker thread with
//! the GIL released; the calling thread polls Python's signal handlers every
//! `POLL` so Ctrl-C stops the work at the next control sample and raises
//! `KeyboardInterrupt`. No panic crosses into Python: it becomes `tddob.InternalError`.
//!
//! Known edges, documented rather than mended: the interrupt is the lab's one process-wide
//! flag, so Ctrl-C during a call on the main thread also stops the `run`, `compare` and
//! `sweep` calls other Python threads have in progress then (see `detached`); and
//! `Experiment.step` holds the GIL for its one control period (short: `run(n)` releases it
//! past 16 periods).

use std::panic::AssertUnwindSafe;
use std::time::Duration;
use tddob_lab::StopToken;

use pyo3::exceptions::{
    PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyUserWarning, PyValueError,
};
use pyo3::prelude::*;

mod control;
mod convert;
mod estimator;
mod experiment;
mod model;
mod studies;

use tddob::error::{Argument, Names};
pub(crate) use tddob::Error;

pyo3::create_exception!(
    tddob,
    SceneError,
    PyValueError,
    "A scene (or an override, or a file it names) is malformed, out of range or unreadable, \
     or an argument of run, compare, sweep, analyze or inspect is. The message is the CLI's \
     one line, `FILE: FIELD: what is wrong`, with the keyword arguments named where the CLI \
     names its flags (`set \"K=V\"` for `--set K=V`, `samples` for `--samples`)."
);
pyo3::create_exception!(
    tddob,
    DivergedError,
    PyRuntimeError,
    "The simulation left its bounds. Attributes: `trajectory` (the rows up to the \
     divergence, as `Run.trajectory`), `metrics` (dict, or None), `time` (s), `warnings`."
);
pyo3::create_exception!(
    tddob,
    OutputError,
    PyOSError,
    "An output folder or file could not be written."
);
pyo3::create_exception!(
    tddob,
    InternalError,
    PyRuntimeError,
    "A bug: the input reached a case tddob does not check yet (a Rust panic, caught)."
);

pyo3::create_exception!(
    tddob,
    TddobWarning,
    PyUserWarning,
    "What tddob warns about (the CLI's `warning:` lines): an unstable predicted loop, a \
     saturating torque limit, a repaired URDF inertia. Issued through Python's `warnings` \
     module by every call that returns `.warnings`, which still holds them."
);

/// Issues each of `warnings` as a `tddob.TddobWarning`, `stacklevel` frames up (1: the
/// caller of the native call).
pub(crate) fn warn(py: Python<'_>, warnings: &[String], stacklevel: i32) -> PyResult<()> {
    let category = py.get_type::<TddobWarning>();
    for w in warnings {
        // A message has no NUL byte; one would end it early, so it is a space.
        let text = std::ffi::CString::new(w.replace('\0', " ")).unwrap_or_default();
        PyErr::warn(py, &category, &text, stacklevel)?;
    }
    Ok(())
}

/// How often a waiting call looks at Python's signal handlers.
const POLL: Duration = Duration::from_millis(20);

/// Stack of the worker thread (the CLI runs on the 8 MiB main thread).
const WORKER_STACK: usize = 64 << 20;

/// The keyword arguments of the module's calls, where the CLI has its flags: `set "K=V"`
/// for `--set K=V`, `jobs` for `-j`, `out=` for `--out`.
pub(crate) struct Keywords;

impl Names for Keywords {
    fn argument(&self, argument: Argument) -> &'static str {
        match argument {
            Argument::Set => "set",
            Argument::Grid => "grid",
            Argument::Shard => "shard",
            Argument::Jobs => "jobs",
            Argument::Controllers => "controllers",
            Argument::Samples => "samples",
            Argument::Lock => "lock",
            Argument::Q => "q",
            Argument::Qd => "qd",
            Argument::InertiaFloor => "inertia_floor",
            Argument::InertiaRepair => "inertia_repair",
            Argument::Out => "out=",
            Argument::Scenes => "scenes",
            Argument::Bless => "bless",
            Argument::Junit => "junit",
            Argument::QBandwidth => "q_bandwidth",
            Argument::Connect => "connect",
            Argument::Joints => "joints",
            Argument::Window => "window",
            Argument::X => "x",
            Argument::Y => "y",
            Argument::Along => "along",
        }
    }

    /// A `lock` dict: `lock={"J": V}`.
    fn locks(&self, locks: &[(String, f64)]) -> String {
        let each: Vec<String> = locks.iter().map(|(j, v)| format!("{j:?}: {v:?}")).collect();
        format!("lock={{{}}}", each.join(", "))
    }

    /// An override or a grid value quoted as a Python string: `set "K=V"`.
    fn given(&self, argument: Argument, value: &str) -> String {
        match argument {
            Argument::Set | Argument::Grid => format!(
                "{} {}",
                self.argument(argument),
                serde_json::to_string(value).expect("a string serialises")
            ),
            _ => format!("{} {value}", self.argument(argument)),
        }
    }
}

/// The Python exception for a lab or runner error, with its one line rendered in the
/// module's keyword arguments ([`Keywords`]).
pub(crate) fn error(e: impl Into<Error>) -> PyErr {
    let e = e.into();
    let message = e.render(&Keywords);
    match e {
        Error::Lab(_)
        | Error::GridPoint { .. }
        | Error::Usage(_)
        | Error::Argument { .. }
        | Error::Input { .. } => SceneError::new_err(message),
        Error::Output { .. } | Error::Recording { .. } => OutputError::new_err(message),
        Error::Diverged { .. } => DivergedError::new_err(message),
        Error::Interrupted { .. }
        | Error::InterruptedEarly { .. }
        | Error::InterruptedSweep { .. } => PyKeyboardInterrupt::new_err(message),
    }
}

/// A bad argument of a study (`run`, `compare`, `sweep`, `analyze`, `inspect`): `SceneError`,
/// as the CLI's usage errors are its input errors (exit status 2).
pub(crate) fn usage(message: String) -> PyErr {
    SceneError::new_err(message)
}

/// The text of a panic payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown cause".into())
}

fn internal(payload: &(dyn std::any::Any + Send)) -> PyErr {
    InternalError::new_err(format!(
        "internal error ({}); the input reached a case tddob does not check yet: please report it with the scene",
        panic_text(payload)
    ))
}

/// Runs `f` with the GIL held, a panic turned into `InternalError` (for the short calls).
pub(crate) fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(internal(payload.as_ref())),
    }
}

/// Runs `work` on a worker thread with the GIL released. `work` gets a stop token of its own,
/// which is stopped when a Python signal handler raises (Ctrl-C: `KeyboardInterrupt`) while
/// this call waits; then that exception is raised, whatever the work returned. A panic in the
/// work is `InternalError`. The token is this call's alone: another thread's run, compare or
/// sweep goes on (Python runs signal handlers in the main thread, so the main thread's call is
/// the one Ctrl-C stops).
pub(crate) fn detached<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&StopToken) -> T + Send,
{
    let stop = StopToken::new();
    let (result, signal) = py.detach(|| {
        std::thread::scope(|scope| {
            let (done, finished) = std::sync::mpsc::channel::<()>();
            let stop = &stop;
            let spawned = std::thread::Builder::new()
                .name("tddob-worker".into())
                .stack_size(WORKER_STACK)
                .spawn_scoped(scope, move || {
                    let r = std::panic::catch_unwind(AssertUnwindSafe(|| work(stop)));
                    let _ = done.send(());
                    r
                });
            let handle = match spawned {
                Ok(h) => h,
                Err(e) => {
                    return (
                        Err(PyRuntimeError::new_err(format!(
                            "cannot start a worker thread: {e}"
                        ))),
                        None,
                    )
                }
            };
            let mut signal: Option<PyErr> = None;
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = finished.recv_timeout(POLL)
            {
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        signal = Some(e);
                        stop.stop();
                    }
                }
            }
            let result = match handle.join() {
                Ok(Ok(value)) => Ok(value),
                Ok(Err(payload)) | Err(payload) => Err(internal(payload.as_ref())),
            };
            (result, signal)
        })
    });
    match signal {
        Some(e) => Err(e),
        None => result,
    }
}

/// Robot-arm disturbance experiments (time-delayed disturbance observers), from Rust.
#[pymodule]
fn _tddob(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("DivergedError", py.get_type::<DivergedError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("TddobWarning", py.get_type::<TddobWarning>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The checkout this module was built from (crates/python in it): `tddob.scene` finds the
    // repository's scenes there, from any working folder.
    m.add("_built_from", env!("CARGO_MANIFEST_DIR"))?;
    m.add_function(wrap_pyfunction!(studies::run_scene, m)?)?;
    m.add_function(wrap_pyfunction!(studies::compare, m)?)?;
    m.add_function(wrap_pyfunction!(studies::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(studies::analyze, m)?)?;
    m.add_function(wrap_pyfunction!(studies::inspect, m)?)?;
    m.add_function(wrap_pyfunction!(studies::csv_header, m)?)?;
    m.add_function(wrap_pyfunction!(studies::signals, m)?)?;
    m.add_class::<experiment::Experiment>()?;
    m.add_class::<control::Controller>()?;
    m.add_class::<estimator::Estimator>()?;
    m.add_class::<model::Model>()?;
    Ok(())
}
