//! Output folders that a reader sees whole, and that never cost a user a file: a run writes
//! into a hidden folder beside its target and renames it into place at the end, so a failed
//! start destroys nothing and a finished run never leaves files of an older one behind (no old
//! `recording.rrd` beside a new CSV).
//!
//! Every folder tddob writes holds a marker, [`MARKER`], listing every file and folder tddob
//! put there. A folder is replaced only when it holds the marker and nothing the marker does
//! not list (or nothing at all): a user's `notes.txt` beside a run, or a folder of the user's
//! own that happens to hold a `summary.csv`, is never removed. Who wrote what is decided in
//! `owner` (by the marker, never by a file's content); where an output goes and how a single
//! file is put there whole, in `place`.

use std::path::{Path, PathBuf};

use crate::error::{Argument, Error, Problem, Text};

mod fresh;
mod owner;
mod place;

pub use owner::owns_file;
pub use place::{can_create, check_path, file_target, real, write_file, write_owned};

/// A run's rows, one per control sample.
pub const TRAJECTORY: &str = "trajectory.csv";
/// A run's figures.
pub const METRICS: &str = "metrics.json";
/// A run's Rerun recording.
pub const RECORDING: &str = "recording.rrd";
/// A sweep's runs, one row each.
pub const SUMMARY_JSON: &str = "summary.json";
pub const SUMMARY_CSV: &str = "summary.csv";
/// A comparison's controllers in one recording.
pub const COMPARISON: &str = "comparison.rrd";
/// `tddob analyze --out`'s report.
pub const REPORT: &str = "report.json";
/// `tddob analyze --out`'s figures (stems; each written as `.svg` and `.png`).
pub const DISTURBANCE_TO_ERROR: &str = "disturbance_to_error";
pub const RADIUS_ALONG_THE_RUN: &str = "radius_along_the_run";
pub const NOISE_TRADE_OFF: &str = "noise_trade_off";

/// Names the folders of earlier tddob versions held (an empty marker, no list): such a folder
/// is replaced only when it holds nothing else.
const LEGACY_FILES: [&str; 15] = [
    REPORT,
    "disturbance_to_error.svg",
    "disturbance_to_error.png",
    "radius_along_the_run.svg",
    "radius_along_the_run.png",
    TRAJECTORY,
    METRICS,
    RECORDING,
    SUMMARY_CSV,
    SUMMARY_JSON,
    COMPARISON,
    "plot.svg",
    "plot.png",
    "figure.svg",
    "figure.png",
];

/// The figures `plot` wrote on their own into such a folder: the only files of it a new figure
/// may replace.
const LEGACY_FIGURES: [&str; 4] = ["plot.svg", "plot.png", "figure.svg", "figure.png"];

/// Marks a folder written by tddob and lists what tddob wrote in it.
pub const MARKER: &str = ".tddob-output";

/// What every figure tddob writes carries (an SVG comment, a PNG text chunk): a note for the
/// reader, never taken as proof that tddob wrote a file (the marker is).
pub const FIGURE_SIGNATURE: &str = "written by tddob";

/// `e` with the staging folder `from` named as the folder `to` it stands for: a message never
/// names a hidden staging folder.
pub fn unstage(e: Error, from: &Path, to: &Path) -> Error {
    let (a, b) = (from.display().to_string(), to.display().to_string());
    e.map_names(
        &|p: PathBuf| match p.strip_prefix(from) {
            Ok(rest) if rest.as_os_str().is_empty() => to.to_path_buf(),
            Ok(rest) => to.join(rest),
            Err(_) => p,
        },
        &|m: String| m.replace(&a, &b),
    )
}

/// An output folder being written. [`Staged::commit`] puts it in place; dropped uncommitted,
/// it is removed and the previous output stays as it was.
pub struct Staged {
    /// The folder replaced (symbolic links resolved).
    target: PathBuf,
    /// The target as the user named it, for messages.
    shown: PathBuf,
    staging: PathBuf,
    /// The target's identity when the run started (`None`: there was none), so that an output
    /// another command put there meanwhile is never replaced.
    found: Option<(u64, u64)>,
    committed: bool,
}

/// Checks, before any work, that the folder `target` may be written: its path leads somewhere
/// ([`check_path`]) and it is new, or a folder tddob wrote that holds nothing else and is no
/// mount point. Returns the folder that will be replaced (symbolic links resolved).
pub fn check_folder(target: &Path) -> Result<PathBuf, Error> {
    check_path(target, Argument::Out)?;
    if std::fs::symlink_metadata(target).is_err() {
        place::can_create(target, Argument::Out)?;
        return Ok(target.to_path_buf());
    }
    let real = target
        .canonicalize()
        .map_err(|e| Error::output_io(target, Some("cannot read output folder"), e))?;
    if let Some(problem) = owner::refusal(&real) {
        return Err(Error::Output {
            path: target.to_path_buf(),
            problem,
        });
    }
    if place::is_mount_point(&real) {
        return Err(Error::refused(
            target,
            Text::from("is a mount point, which tddob cannot replace (an output is renamed into place): give a folder inside it as ")
                .and(Argument::Out),
        ));
    }
    Ok(real)
}

impl Staged {
    /// Checks that `target` can be replaced ([`check_folder`]) and creates its staging folder,
    /// a new one (never one left by a killed run).
    pub fn new(target: &Path) -> Result<Self, Error> {
        let shown = target.to_path_buf();
        // Held while the target is looked at: a commit of another command is not half seen.
        let parent = fresh::folder_of(target);
        let held = match parent.is_dir() {
            true => fresh::lock(parent)
                .map_err(|e| Error::output_io(&shown, Some("cannot hold its folder"), e))?,
            false => None,
        };
        let target = check_folder(target)?;
        let found = fresh::identity(&target);
        drop(held);
        let create_error = |e| Error::output_io(&shown, Some("cannot create output folder"), e);
        std::fs::create_dir_all(fresh::folder_of(&target)).map_err(create_error)?;
        let staging = fresh::fresh_dir(&target, "tmp").map_err(create_error)?;
        let staged = Staged {
            found,
            target,
            shown,
            staging,
            committed: false,
        };
        staged.write_manifest()?;
        Ok(staged)
    }

    /// Where the outputs are written until the commit.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The folder the outputs are for.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// `e` naming the target rather than the staging folder.
    pub fn unstage(&self, e: Error) -> Error {
        unstage(e, &self.staging, &self.shown)
    }

    /// Lists everything in the staging folder in its marker (keeping the digests of the files
    /// written into it on their own, such as figures).
    fn write_manifest(&self) -> Result<(), Error> {
        let files = owner::listing(&self.staging)
            .map_err(|e| Error::output_io(&self.shown, Some("cannot list the output folder"), e))?;
        owner::write_marker(&self.staging, files, owner::digests_of(&self.staging))
            .map_err(|e| Error::output_io(&self.shown, Some("cannot write output folder"), e))
    }

    /// Replaces the target with the staged folder, holding the target's folder meanwhile. The
    /// target is checked again: a file put there during the run is never removed (the new
    /// output then stays beside it), and an output another command put there since this one
    /// started is left as it is (this one is discarded, with an error).
    pub fn commit(mut self) -> Result<PathBuf, Error> {
        self.write_manifest()?;
        let io = |e| Error::output_io(&self.shown, None, e);
        let _held = fresh::lock(fresh::folder_of(&self.target)).map_err(io)?;
        let now = fresh::identity(&self.target);
        if now.is_some() && now != self.found {
            return Err(Error::refused(
                &self.shown,
                Text::from(
                    "was written by another command while this one ran; it is left as that one wrote it, and this output is discarded: run again or choose another ",
                )
                .and(Argument::Out),
            ));
        }
        let had_old = now.is_some();
        if had_old {
            if let Some(problem) = owner::refusal(&self.target) {
                self.committed = true;
                return Err(Error::Output {
                    path: self.shown.clone(),
                    problem: Problem::Changed {
                        problem: Box::new(problem),
                        kept: self.staging.clone(),
                    },
                });
            }
        }
        let old = if had_old {
            // A new empty folder, which the rename replaces: its name is no one else's.
            let old = fresh::fresh_dir(&self.target, "old").map_err(io)?;
            if let Err(e) = std::fs::rename(&self.target, &old) {
                let _ = std::fs::remove_dir(&old);
                return Err(io(e));
            }
            Some(old)
        } else {
            None
        };
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            if let Some(old) = &old {
                let _ = std::fs::rename(old, &self.target);
            }
            return Err(io(e));
        }
        self.committed = true;
        if let Some(old) = old {
            // Removed only when it still holds nothing but tddob's files.
            if owner::refusal(&old).is_none() {
                let _ = std::fs::remove_dir_all(&old);
            } else {
                crate::warn(&format!(
                    "{}: the replaced output held files tddob did not write; kept in {}",
                    self.shown.display(),
                    old.display()
                ));
            }
        }
        Ok(self.target.clone())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}
