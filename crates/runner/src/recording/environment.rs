//! Rerun's SDK reads environment variables that would change what tddob records: `RERUN=off`
//! disables every stream (the blueprint would then have no store), `_RERUN_TEST_FORCE_SAVE=FILE`
//! sends every recording to FILE instead of `recording.rrd`, `RERUN_LOG_TICK` adds a timeline,
//! `RERUN_FLUSH_*` and `RERUN_CHUNK_*` re-chunk the file. A recording depends on its run alone:
//! the streams are built enabled whatever `RERUN` says and their timelines are set explicitly,
//! the binary removes the SDK's variables before any thread starts ([`clear`]), and a library
//! caller whose environment redirects every recording is refused ([`redirected`]).

/// The variable with which Rerun's SDK replaces every recording's sinks by one file.
pub const FORCE_SAVE: &str = "_RERUN_TEST_FORCE_SAVE";

/// True for a variable Rerun's SDK may read: `RERUN`, `RERUN_*`, `_RERUN_*`.
pub fn is_rerun_variable(name: &str) -> bool {
    name == "RERUN" || name.starts_with("RERUN_") || name.starts_with("_RERUN_")
}

/// Removes every Rerun variable from this process's environment (a viewer that `--spawn`
/// starts inherits the environment without them). Call it first in `main`, before any thread
/// starts: changing the environment is not safe while other threads read it.
pub fn clear() {
    for (name, _) in std::env::vars_os() {
        if name.to_str().is_some_and(is_rerun_variable) {
            std::env::remove_var(&name);
        }
    }
}

/// The file every recording would be written to instead of its own, when [`FORCE_SAVE`] is set.
pub fn redirected() -> Option<std::ffi::OsString> {
    std::env::var_os(FORCE_SAVE)
}
