//! Rerun's SDK reads environment variables that would change what tddob records: `RERUN=off`
//! disables every stream (the blueprint would then have no store), `_RERUN_TEST_FORCE_SAVE=FILE`
//! sends every recording to FILE instead of `recording.rrd`, `RERUN_LOG_TICK` adds a timeline,
//! `RERUN_FLUSH_*` and `RERUN_CHUNK_*` re-chunk the file, `RERUN_STRICT` turns its warnings into
//! panics. A recording depends on its run alone: the streams are built enabled whatever `RERUN`
//! says and their timelines are set explicitly, the binary removes these variables before any
//! thread starts ([`clear`]), and a library caller whose environment redirects or turns off
//! every recording is refused ([`redirected`], [`disabled`]). Variables the SDK does not read (`RERUN_TELEMETRY`, a viewer's
//! own settings) are left for a `--spawn` viewer.

/// The variable with which Rerun's SDK replaces every recording's sinks by one file.
pub const FORCE_SAVE: &str = "_RERUN_TEST_FORCE_SAVE";

/// Prefixes of the variables Rerun's SDK 0.36 reads that change a recording (besides `RERUN`
/// itself and every `_RERUN_*`).
const SDK_PREFIXES: [&str; 7] = [
    "RERUN_CHUNK_",
    "RERUN_FLUSH_",
    "RERUN_MAX_CHUNK_",
    "RERUN_LOG_",
    "RERUN_STRICT",
    "RERUN_VERY_STRICT",
    "RERUN_PANIC_ON_WARN",
];

/// True for a variable Rerun's SDK reads that would change a recording.
pub fn is_rerun_variable(name: &str) -> bool {
    name == "RERUN"
        || name.starts_with("_RERUN_")
        || SDK_PREFIXES.iter().any(|p| name.starts_with(p))
}

/// Removes every such variable from this process's environment (a viewer that `--spawn`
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

/// The value of `RERUN` when it turns Rerun's SDK off (`off`, `0`, `false`, `no`): the layout's
/// own stream would then be disabled and the recording would have no blueprint.
pub fn disabled() -> Option<String> {
    let value = std::env::var("RERUN").ok()?;
    ["off", "0", "false", "no"]
        .iter()
        .any(|off| value.trim().eq_ignore_ascii_case(off))
        .then_some(value)
}

#[cfg(test)]
mod tests {
    use super::is_rerun_variable;

    #[test]
    fn the_sdks_variables_are_cleared_and_the_viewers_kept() {
        for name in [
            "RERUN",
            "_RERUN_TEST_FORCE_SAVE",
            "RERUN_FLUSH_NUM_ROWS",
            "RERUN_CHUNK_MAX_ROWS_IF_UNSORTED",
            "RERUN_LOG_TICK",
            "RERUN_STRICT",
        ] {
            assert!(is_rerun_variable(name), "{name}");
        }
        for name in ["RERUN_TELEMETRY", "RERUNNER", "CI", "rerun"] {
            assert!(!is_rerun_variable(name), "{name}");
        }
    }
}
