//! The CLI's words and exit codes: each [`Argument`] named as its flag, and the process exit
//! code of an [`Error`].

use crate::error::{Argument, Error, Names};

/// The CLI's flags: `--set`, `--lock`, `-j`, ...
pub struct Flags;

impl Names for Flags {
    fn argument(&self, argument: Argument) -> &'static str {
        match argument {
            Argument::Set => "--set",
            Argument::Grid => "--grid",
            Argument::Shard => "--shard",
            Argument::Jobs => "-j",
            Argument::Controllers => "--controllers",
            Argument::Samples => "--samples",
            Argument::Lock => "--lock",
            Argument::Q => "--q",
            Argument::Qd => "--qd",
            Argument::InertiaFloor => "--inertia-floor",
            Argument::InertiaRepair => "--inertia-repair",
            Argument::Out => "--out",
            Argument::Scenes => "--scenes",
            Argument::Bless => "--bless",
            Argument::Junit => "--junit",
            Argument::QBandwidth => "--q-bandwidth",
            Argument::Connect => "--connect",
            Argument::Joints => "--joints",
            Argument::Window => "--window",
            Argument::X => "--x",
            Argument::Y => "--y",
            Argument::Along => "--along",
        }
    }
}

/// An error in the CLI's words.
impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.render(&Flags))
    }
}

/// The exit code of `e`: 3 for a diverged simulation, 130 for Ctrl-C and 143 for SIGTERM
/// ([`crate::signal::exit_code`]), 2 for bad input and I/O.
pub fn exit_code(e: &Error) -> u8 {
    match e {
        Error::Diverged { .. } => 3,
        e if e.is_interrupt() => crate::signal::exit_code(),
        _ => 2,
    }
}

/// The line the CLI prints for `e`: `error: ` and its message on one line, marked
/// `(SIGTERM)` when SIGTERM interrupted the command.
pub fn error_line(e: &Error) -> String {
    let by = match crate::signal::last() {
        Some(crate::signal::SIGTERM) if e.is_interrupt() => " (SIGTERM)",
        _ => "",
    };
    format!("error: {}{by}", crate::one_line(&e.to_string()))
}
