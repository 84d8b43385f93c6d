//! Output folders that a reader sees whole: a run writes into a hidden folder beside its target
//! and renames it into place at the end, so a failed start destroys nothing and a finished run
//! never leaves files of an older one behind (no old `recording.rrd` beside a new CSV).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::Error;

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

/// Names a tddob output folder may hold; a folder with anything else is not replaced.
const OUTPUT_FILES: [&str; 11] = [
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
];

/// Marks a folder written by tddob, so a rerun may replace it.
const MARKER: &str = ".tddob-output";

static NEXT: AtomicU64 = AtomicU64::new(0);

/// A hidden sibling of `target` that no other process or thread uses.
fn sibling(target: &Path, kind: &str) -> Result<PathBuf, Error> {
    let name = target
        .file_name()
        .ok_or_else(|| Error::io(target, "is not a folder name that can be replaced"))?;
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let parent = target.parent().filter(|p| !p.as_os_str().is_empty());
    let hidden = format!(
        ".{}.{kind}-{}-{n}",
        name.to_string_lossy(),
        std::process::id()
    );
    Ok(parent.map_or_else(|| PathBuf::from(&hidden), |p| p.join(&hidden)))
}

/// True when `dir` may be replaced by a new output: it holds nothing, the marker every staged
/// folder gets, or only output files. A folder of run folders (such as `out/` itself) is not
/// replaced: `--out out` by mistake must not remove every earlier run.
fn is_output_folder(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    let names: Vec<_> = entries.flatten().map(|e| e.file_name()).collect();
    names.iter().any(|n| n == MARKER) || names.iter().all(|n| OUTPUT_FILES.iter().any(|f| n == *f))
}

/// An output folder being written. [`Staged::commit`] puts it in place; dropped uncommitted,
/// it is removed and the previous output stays as it was.
pub struct Staged {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl Staged {
    /// Checks that `target` can be replaced and creates its staging folder.
    pub fn new(target: &Path) -> Result<Self, Error> {
        let target = if target.exists() {
            target
                .canonicalize()
                .map_err(|e| Error::io(target, format!("cannot read output folder: {e}")))?
        } else {
            target.to_path_buf()
        };
        if target.exists() && (!target.is_dir() || !is_output_folder(&target)) {
            return Err(Error::io(
                &target,
                "exists and is not a tddob output folder (it holds other files); choose another --out",
            ));
        }
        let staging = sibling(&target, "tmp")?;
        let create = |dir: &Path| {
            std::fs::create_dir_all(dir)
                .map_err(|e| Error::io(&target, format!("cannot create output folder: {e}")))
        };
        if let Some(parent) = staging.parent() {
            create(parent)?;
        }
        create(&staging)?;
        std::fs::write(staging.join(MARKER), "")
            .map_err(|e| Error::io(&target, format!("cannot write output folder: {e}")))?;
        Ok(Staged {
            target,
            staging,
            committed: false,
        })
    }

    /// Where the outputs are written until the commit.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Replaces the target with the staged folder.
    pub fn commit(mut self) -> Result<PathBuf, Error> {
        let old = sibling(&self.target, "old")?;
        let had_old = self.target.exists();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
        }
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(Error::io(&self.target, e));
        }
        self.committed = true;
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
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

/// Writes a file whole or not at all: into a hidden sibling, then renamed over it.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let staging = sibling(path, "tmp")?;
    std::fs::write(&staging, bytes).map_err(|e| Error::io(path, e))?;
    std::fs::rename(&staging, path).map_err(|e| {
        let _ = std::fs::remove_file(&staging);
        Error::io(path, e)
    })
}
