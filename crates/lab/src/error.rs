//! The runner's errors: each names the file, the field and what is wrong.

use std::path::PathBuf;

/// Everything that stops a command. [`Error::exit_code`] maps it to the process exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene file (or an override) is malformed or out of range.
    #[error("{}: {field}: {message}", file.display())]
    Scene {
        file: PathBuf,
        field: String,
        message: String,
    },
    /// A file or folder cannot be read or written.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    /// A command-line argument is wrong.
    #[error("{0}")]
    Usage(String),
    /// The simulation left its bounds; outputs up to `time` were written.
    #[error("{}: simulation diverged at t = {time:.4} s: {message}", scene.display())]
    Diverged {
        scene: PathBuf,
        time: f64,
        message: String,
    },
    /// Ctrl-C stopped the run; outputs up to `time` were written.
    #[error("{}: interrupted at t = {time:.4} s; outputs up to then are written", scene.display())]
    Interrupted { scene: PathBuf, time: f64 },
    /// Ctrl-C stopped a command before it wrote anything (the analysis).
    #[error("{}: interrupted before any output was written", scene.display())]
    InterruptedEarly { scene: PathBuf },
    /// Ctrl-C stopped a sweep; its summary holds the runs that finished.
    #[error("{}: sweep interrupted; its summary holds the {finished} of {runs} runs that finished", scene.display())]
    InterruptedSweep {
        scene: PathBuf,
        finished: usize,
        runs: usize,
    },
    /// A URDF could not be loaded; the message names the file and element.
    #[error(transparent)]
    Robot(#[from] tddob_model::RobotError),
    /// The Rerun recording could not be created or flushed.
    #[error("recording {}: {message}", path.display())]
    Recording { path: PathBuf, message: String },
}

impl Error {
    /// 3 for a diverged simulation, 130 for an interrupt, 2 for bad input and I/O.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Diverged { .. } => 3,
            Error::Interrupted { .. }
            | Error::InterruptedEarly { .. }
            | Error::InterruptedSweep { .. } => 130,
            _ => 2,
        }
    }

    pub fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        Error::Io {
            path: path.into(),
            message: e.to_string(),
        }
    }
}
