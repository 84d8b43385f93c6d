//! A scene's experiment, built by the lab as `tddob run` builds it.

use std::ffi::c_char;
use std::path::PathBuf;

use tddob_lab::{scene, Experiment};

use crate::error::fail;
use crate::input::{text, values};
use crate::Status;

/// An override named as the C caller gave it: `set[i] "key=value"`.
struct SetArray;

impl tddob_lab::error::Vocabulary for SetArray {
    fn assignment(&self, index: usize, assignment: &str) -> String {
        format!("set[{index}] {assignment:?}")
    }
}

/// Stack of the thread that builds a scene: deep URDFs recurse (as the Python module's).
const BUILD_STACK: usize = 64 << 20;

/// The experiment of the scene at `path` with the `n_set` overrides at `set` (each
/// `"key=value"`, as `tddob run --set`).
///
/// # Safety
/// `path` is a NUL-terminated string; `set`, when `n_set` > 0, points at `n_set` of them.
pub(crate) unsafe fn experiment(
    path: *const c_char,
    set: *const *const c_char,
    n_set: usize,
) -> Result<Experiment, Status> {
    // SAFETY: the caller's contract.
    let path = PathBuf::from(unsafe { text(path, "path") }?);
    let mut overrides = Vec::with_capacity(n_set);
    if n_set > 0 {
        // SAFETY: the caller's contract.
        for (i, &s) in unsafe { values(set, n_set, "set") }?.iter().enumerate() {
            // SAFETY: the caller's contract.
            overrides.push(unsafe { text(s, &format!("set[{i}]")) }?.to_string());
        }
    }
    let builder = std::thread::Builder::new()
        .name("tddob-scene".into())
        .stack_size(BUILD_STACK)
        .spawn(move || {
            let loaded = scene::load(&path, &overrides)?;
            tddob_lab::build(&loaded).map(|(experiment, _plant)| experiment)
        })
        .map_err(|e| {
            fail(
                Status::TddobErrorScene,
                format_args!("cannot start the thread that builds the scene: {e}"),
            )
        })?;
    // A panic while building is re-raised here, for the caller's guard to report.
    let built = match builder.join() {
        Ok(built) => built,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    built.map_err(|e| {
        fail(
            Status::TddobErrorScene,
            format_args!("{}", e.render(&SetArray)),
        )
    })
}
