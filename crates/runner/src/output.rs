//! Output folders that a reader sees whole, and that never cost a user a file: a run writes
//! into a hidden folder beside its target and renames it into place at the end, so a failed
//! start destroys nothing and a finished run never leaves files of an older one behind (no old
//! `recording.rrd` beside a new CSV).
//!
//! Every folder tddob writes holds a marker, [`MARKER`], listing every file and folder tddob
//! put there. A folder is replaced only when it holds the marker and nothing the marker does
//! not list (or nothing at all): a user's `notes.txt` beside a run, or a folder of the user's
//! own that happens to hold a `summary.csv`, is never removed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use tddob_model::ReadError;

use crate::error::{Argument, Error, Problem, Text};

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

/// Marks a folder written by tddob and lists what tddob wrote in it.
pub const MARKER: &str = ".tddob-output";

/// The marker's content.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct Manifest {
    tool: String,
    version: String,
    /// Every entry below the folder, relative, `/`-separated; folders end with `/`.
    files: BTreeSet<String>,
}

/// Most entries listed when a folder is refused.
const NAMED: usize = 3;

static NEXT: AtomicU64 = AtomicU64::new(0);

/// A hidden sibling of `target` that no other process or thread uses. Its name is short
/// whatever the target's (a 250-byte folder name must not be refused because of it).
fn sibling(target: &Path, kind: &str) -> Result<PathBuf, Error> {
    if target.file_name().is_none() {
        return Err(Error::refused(
            target,
            "is not a folder name that can be replaced",
        ));
    }
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let parent = target.parent().filter(|p| !p.as_os_str().is_empty());
    let hidden = format!(".tddob-{}-{n}.{kind}", std::process::id());
    Ok(parent.map_or_else(|| PathBuf::from(&hidden), |p| p.join(&hidden)))
}

/// Every entry below `dir` (not following symbolic links), relative, folders ending in `/`;
/// the top-level marker left out.
fn listing(dir: &Path) -> std::io::Result<BTreeSet<String>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeSet<String>) -> std::io::Result<()> {
        for entry in std::fs::read_dir(dir)? {
            let entry = entry?;
            let path = entry.path();
            let relative = path
                .strip_prefix(base)
                .unwrap_or(&path)
                .to_string_lossy()
                .replace('\\', "/");
            if entry.file_type()?.is_dir() {
                out.insert(format!("{relative}/"));
                walk(base, &path, out)?;
            } else if relative != MARKER {
                out.insert(relative);
            }
        }
        Ok(())
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out)?;
    Ok(out)
}

/// The marker of `dir`: `Ok(None)` when there is none, `Ok(Some(None))` for an earlier
/// version's empty marker.
fn manifest(dir: &Path) -> Result<Option<Option<Manifest>>, ReadError> {
    let path = dir.join(MARKER);
    match std::fs::symlink_metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e.into()),
        Ok(m) if !m.is_file() => return Ok(None),
        Ok(_) => {}
    }
    let text = tddob_model::files::read_file(&path, 64 << 20)?;
    if text.trim().is_empty() {
        return Ok(Some(None));
    }
    Ok(Some(serde_json::from_str(&text).ok()))
}

/// What every figure tddob writes carries (an SVG comment, a PNG text chunk), so that it may
/// overwrite its own figures and never a user's file of the same name.
pub const FIGURE_SIGNATURE: &str = "written by tddob";

/// True when the file at `path` carries [`FIGURE_SIGNATURE`] in its first 64 KiB: a figure
/// tddob wrote, whatever the marker says of its name.
pub fn signed_figure(path: &Path) -> bool {
    use std::io::Read;
    let mut head = Vec::new();
    let read = std::fs::File::open(path).and_then(|f| f.take(64 << 10).read_to_end(&mut head));
    read.is_ok()
        && head
            .windows(FIGURE_SIGNATURE.len())
            .any(|w| w == FIGURE_SIGNATURE.as_bytes())
}

/// A figure's name (`.svg`, `.png`): such a listed file is tddob's only when signed.
fn is_figure_name(name: &str) -> bool {
    name.ends_with(".svg") || name.ends_with(".png")
}

/// The entries of `dir` that tddob did not write: empty when `dir` may be replaced. A folder
/// without a marker is tddob's only when it is empty; a listed figure only when it is signed
/// (a user's file put in its place is not tddob's).
fn foreign(dir: &Path) -> Result<Vec<String>, ReadError> {
    let top = || -> Result<Vec<String>, ReadError> {
        let mut names: Vec<String> = std::fs::read_dir(dir)?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        Ok(names)
    };
    match manifest(dir)? {
        None => top(),
        Some(Some(m)) => Ok(listing(dir)?
            .into_iter()
            .filter(|f| {
                !m.files.contains(f)
                    || (is_figure_name(f) && dir.join(f).is_file() && !signed_figure(&dir.join(f)))
            })
            .collect()),
        Some(None) => {
            // An earlier version's marker: its known outputs, and marked folders of its own.
            let mut out = Vec::new();
            for name in top()? {
                let path = dir.join(&name);
                let known = name == MARKER
                    || (LEGACY_FILES.contains(&name.as_str()) && path.is_file())
                    || (std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir())
                        && manifest(&path)?.is_some()
                        && foreign(&path)?.is_empty());
                if !known {
                    out.push(name);
                }
            }
            Ok(out)
        }
    }
}

/// `names` as `a, b, c and 4 more`.
fn some_of(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(NAMED).map(String::as_str).collect();
    match names.len().saturating_sub(NAMED) {
        0 => shown.join(", "),
        more => format!("{} and {more} more", shown.join(", ")),
    }
}

/// Why `dir` (which exists) may not be replaced, if it may not.
fn refusal(dir: &Path) -> Option<Problem> {
    let unread = |source: ReadError| Problem::Read {
        doing: Some("cannot read output folder"),
        source,
    };
    let meta = match std::fs::metadata(dir) {
        Ok(m) => m,
        Err(e) => return Some(unread(e.into())),
    };
    let another = |why: String| Some(Problem::Refused(Text::from(why).and(Argument::Out)));
    if !meta.is_dir() {
        return another("exists and is not a folder; choose another ".into());
    }
    let marked = matches!(manifest(dir), Ok(Some(_)));
    match foreign(dir) {
        Err(e) => Some(unread(e)),
        Ok(names) if names.is_empty() => None,
        Ok(names) if marked => another(format!(
            "is a tddob output folder but holds {}, which tddob did not write; tddob never removes them: move them or choose another ",
            some_of(&names)
        )),
        Ok(names) => another(format!(
            "exists and is not a tddob output folder (it holds {}, and no {MARKER} marker); tddob replaces only its own folders: choose another ",
            some_of(&names)
        )),
    }
}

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
    committed: bool,
}

impl Staged {
    /// Checks that `target` can be replaced and creates its staging folder.
    pub fn new(target: &Path) -> Result<Self, Error> {
        let shown = target.to_path_buf();
        let target = if std::fs::symlink_metadata(target).is_ok() {
            let real = target
                .canonicalize()
                .map_err(|e| Error::output_io(target, Some("cannot read output folder"), e))?;
            if let Some(problem) = refusal(&real) {
                return Err(Error::Output {
                    path: target.to_path_buf(),
                    problem,
                });
            }
            real
        } else {
            target.to_path_buf()
        };
        let staging = sibling(&target, "tmp")?;
        let create = |dir: &Path| {
            std::fs::create_dir_all(dir)
                .map_err(|e| Error::output_io(&target, Some("cannot create output folder"), e))
        };
        if let Some(parent) = staging.parent() {
            create(parent)?;
        }
        create(&staging)?;
        let staged = Staged {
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

    /// Lists everything in the staging folder in its marker.
    fn write_manifest(&self) -> Result<(), Error> {
        let files = listing(&self.staging)
            .map_err(|e| Error::output_io(&self.shown, Some("cannot list the output folder"), e))?;
        write_marker(&self.staging, files)
            .map_err(|e| Error::output_io(&self.shown, Some("cannot write output folder"), e))
    }

    /// Replaces the target with the staged folder. The target is checked again: a file put
    /// there during the run is never removed (the new output then stays beside it).
    pub fn commit(mut self) -> Result<PathBuf, Error> {
        self.write_manifest()?;
        let had_old = std::fs::symlink_metadata(&self.target).is_ok();
        if had_old {
            if let Some(problem) = refusal(&self.target) {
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
        let old = sibling(&self.target, "old")?;
        if had_old {
            std::fs::rename(&self.target, &old)
                .map_err(|e| Error::output_io(&self.shown, None, e))?;
        }
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(Error::output_io(&self.shown, None, e));
        }
        self.committed = true;
        if had_old {
            // Removed only when it still holds nothing but tddob's files.
            if refusal(&old).is_none() {
                let _ = std::fs::remove_dir_all(&old);
            } else {
                eprintln!(
                    "warning: {}: the replaced output held files tddob did not write; kept in {}",
                    crate::one_line(&self.shown.display().to_string()),
                    crate::one_line(&old.display().to_string())
                );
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

fn write_marker(dir: &Path, files: BTreeSet<String>) -> std::io::Result<()> {
    let manifest = Manifest {
        tool: "tddob".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        files,
    };
    let json = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
    std::fs::write(dir.join(MARKER), json + "\n")
}

/// Checks that tddob may write the file `name` into the existing folder `dir`: it is new, or
/// tddob wrote it (the folder's marker lists it).
pub fn may_write(dir: &Path, name: &str) -> Result<(), Error> {
    let path = dir.join(name);
    if std::fs::symlink_metadata(&path).is_err() {
        return Ok(());
    }
    let listed = matches!(manifest(dir), Ok(Some(Some(m))) if m.files.contains(name))
        || matches!(manifest(dir), Ok(Some(None)) if LEGACY_FILES.contains(&name));
    if listed && path.is_file() {
        Ok(())
    } else {
        Err(Error::refused(
            &path,
            Text::from("exists and was not written by tddob; tddob never overwrites it: give ")
                .and(Argument::Out),
        ))
    }
}

/// Adds `names` (files tddob wrote into `dir` after its commit, e.g. `plot.svg`) to the
/// folder's marker, and to the markers of the tddob folders it lies in (a run of a sweep), so
/// that a later run may replace them with the folder. A folder without a marker is left
/// without one.
pub fn register(dir: &Path, names: &[&str]) -> Result<(), Error> {
    let add = |folder: &Path, entries: Vec<String>| -> Result<bool, Error> {
        let files = match manifest(folder) {
            Ok(Some(Some(m))) => m.files,
            // An earlier version's marker lists nothing: list what is there now if all of it
            // is tddob's.
            Ok(Some(None)) if foreign(folder).is_ok_and(|f| f.is_empty()) => {
                listing(folder).map_err(|e| Error::output_io(folder, None, e))?
            }
            _ => return Ok(false),
        };
        let files = files.into_iter().chain(entries).collect();
        write_marker(folder, files).map_err(|e| Error::output_io(folder, None, e))?;
        Ok(true)
    };
    if !add(dir, names.iter().map(|n| n.to_string()).collect())? {
        return Ok(());
    }
    let Ok(real) = dir.canonicalize() else {
        return Ok(());
    };
    let mut relative = PathBuf::new();
    let mut at = real.as_path();
    while let (Some(parent), Some(name)) = (at.parent(), at.file_name()) {
        relative = Path::new(name).join(&relative);
        let prefix = relative.to_string_lossy().replace('\\', "/");
        let prefix = prefix.trim_end_matches('/');
        let listed = matches!(manifest(parent), Ok(Some(Some(m))) if m.files.contains(&format!("{prefix}/")));
        if !listed {
            break;
        }
        add(
            parent,
            names.iter().map(|n| format!("{prefix}/{n}")).collect(),
        )?;
        at = parent;
    }
    Ok(())
}

/// Writes a file whole or not at all: into a hidden sibling, then renamed over it.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let staging = sibling(path, "tmp")?;
    std::fs::write(&staging, bytes).map_err(|e| {
        let _ = std::fs::remove_file(&staging);
        Error::output_io(path, None, e)
    })?;
    std::fs::rename(&staging, path).map_err(|e| {
        let _ = std::fs::remove_file(&staging);
        Error::output_io(path, None, e)
    })
}
