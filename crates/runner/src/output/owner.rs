//! Whether tddob wrote something, decided by the marker of its folder ([`MARKER`]) and never by
//! what a file says of itself: a user's SVG may well contain the words "written by tddob".
//!
//! A marker lists every entry tddob put in its folder; a file tddob wrote on its own into a
//! folder (a figure, a JUnit report) is listed with the SHA-256 of its bytes, so a user's file
//! put in its place later is not tddob's either. A folder holding a marker of its own (a run
//! inside a comparison) is judged by that marker.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use tddob_model::ReadError;

use super::{LEGACY_FIGURES, LEGACY_FILES, MARKER};
use crate::error::{Argument, Problem, Text};

/// The marker's content.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub(super) struct Manifest {
    tool: String,
    version: String,
    /// Every entry below the folder, relative, `/`-separated; folders end with `/`.
    pub(super) files: BTreeSet<String>,
    /// The files written one by one into the folder, by name: the SHA-256 of their bytes.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub(super) digests: BTreeMap<String, String>,
}

/// Most entries listed when a folder is refused.
const NAMED: usize = 3;

/// Largest file whose digest is checked, bytes: a larger one is not taken for tddob's.
const MAX_DIGESTED: u64 = 1 << 30;

/// Every entry below `dir` (not following symbolic links), relative, folders ending in `/`;
/// the top-level marker left out.
pub(super) fn listing(dir: &Path) -> std::io::Result<BTreeSet<String>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeSet<String>) -> std::io::Result<()> {
        for entry in std::fs::read_dir(dir)? {
            let entry = entry?;
            let path = entry.path();
            let relative = relative(base, &path);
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

fn relative(base: &Path, path: &Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .to_string_lossy()
        .replace('\\', "/")
}

/// The marker of `dir`: `Ok(None)` when there is none, `Ok(Some(None))` for an earlier
/// version's empty marker.
pub(super) fn manifest(dir: &Path) -> Result<Option<Option<Manifest>>, ReadError> {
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

/// The SHA-256 of `bytes`, as a marker records it.
pub(super) fn digest(bytes: &[u8]) -> String {
    crate::scene::hash_bytes(bytes)
}

/// True when the regular file `path` holds the bytes whose SHA-256 is `expected`.
fn holds(path: &Path, expected: &str) -> bool {
    tddob_model::files::read_bytes(path, MAX_DIGESTED).is_ok_and(|b| digest(&b) == expected)
}

/// True when the file at `path` (a regular file) is one tddob wrote on its own (a figure, a
/// report) and may replace by another such file: its folder's marker lists it with the digest
/// of what tddob wrote, and it still holds those bytes. A file of an output folder (a run's
/// `trajectory.csv`, a sweep's `summary.json`, listed without a digest) is part of that output:
/// a figure or a report never takes its place.
pub fn owns_file(path: &Path) -> bool {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
        return false;
    };
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let name = name.to_string_lossy();
    let regular = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file());
    regular
        && match manifest(dir) {
            Ok(Some(Some(m))) => {
                m.files.contains(name.as_ref())
                    && m.digests.get(name.as_ref()).is_some_and(|d| holds(path, d))
            }
            Ok(Some(None)) => LEGACY_FIGURES.contains(&name.as_ref()),
            _ => false,
        }
}

/// The entries of `dir` that tddob did not write: empty when `dir` may be replaced. A folder
/// without a marker is tddob's only when it is empty.
pub(super) fn foreign(dir: &Path) -> Result<Vec<String>, ReadError> {
    let top = || -> Result<Vec<String>, ReadError> {
        let mut names: Vec<String> = std::fs::read_dir(dir)?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        Ok(names)
    };
    match manifest(dir)? {
        // A folder of outputs (`out/`) is no output itself: each of its runs is one of its own.
        None => Ok(top()?
            .into_iter()
            .map(|name| match manifest(&dir.join(&name)) {
                Ok(Some(_)) => format!("{name}/ (an output of its own)"),
                _ => name,
            })
            .collect()),
        Some(Some(m)) => {
            let mut out = Vec::new();
            unlisted(dir, dir, &m, &mut out)?;
            Ok(out)
        }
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

/// The entries below `at` (inside the marked folder `base`) that `m` does not vouch for: not
/// listed, or written on their own and changed since.
fn unlisted(base: &Path, at: &Path, m: &Manifest, out: &mut Vec<String>) -> Result<(), ReadError> {
    let mut entries: Vec<_> = std::fs::read_dir(at)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let path = entry.path();
        let rel = relative(base, &path);
        if entry.file_type()?.is_dir() {
            let listed = m.files.contains(&format!("{rel}/"));
            match manifest(&path)? {
                // A folder of earlier outputs (`out/`) is never replaced as one: each of its
                // runs is an output of its own.
                Some(_) if !listed => out.push(format!("{rel}/ (an output of its own)")),
                Some(_) => out.extend(foreign(&path)?.into_iter().map(|f| format!("{rel}/{f}"))),
                None => {
                    if !listed {
                        out.push(format!("{rel}/"));
                    }
                    unlisted(base, &path, m, out)?;
                }
            }
        } else if at == base && rel == MARKER {
            continue;
        } else if !m.files.contains(&rel) || m.digests.get(&rel).is_some_and(|d| !holds(&path, d)) {
            out.push(rel);
        }
    }
    Ok(())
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
pub(super) fn refusal(dir: &Path) -> Option<Problem> {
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
            "holds {}, which tddob did not write; tddob never removes them: move them or choose another ",
            some_of(&names)
        )),
        Ok(names) => another(format!(
            "exists and is not a tddob output folder (it holds {}, and no {MARKER} marker); tddob replaces only its own folders: choose another ",
            some_of(&names)
        )),
    }
}

/// Writes the marker of `dir` whole (staged and renamed), listing `files` and the `digests`
/// of the files written on their own.
pub(super) fn write_marker(
    dir: &Path,
    files: BTreeSet<String>,
    digests: BTreeMap<String, String>,
) -> std::io::Result<()> {
    let manifest = Manifest {
        tool: "tddob".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        files,
        digests,
    };
    let json = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
    super::fresh::replace_whole(&dir.join(MARKER), (json + "\n").as_bytes())
}

/// The digests `dir`'s marker holds (none without a marker).
pub(super) fn digests_of(dir: &Path) -> BTreeMap<String, String> {
    match manifest(dir) {
        Ok(Some(Some(m))) => m.digests,
        _ => BTreeMap::new(),
    }
}

/// Lists the file `name`, written on its own into `dir` with `bytes`, in `dir`'s marker. A
/// folder without a marker gets one that lists only it: what was there is still not tddob's.
pub(super) fn record(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    let (mut files, mut digests) = match manifest(dir) {
        Ok(Some(Some(m))) => (m.files, m.digests),
        // An earlier version's marker lists nothing: list what is there now if all of it is
        // tddob's; otherwise only this file.
        Ok(Some(None)) if foreign(dir).is_ok_and(|f| f.is_empty()) => {
            (listing(dir)?, BTreeMap::new())
        }
        _ => (BTreeSet::new(), BTreeMap::new()),
    };
    files.insert(name.to_string());
    digests.insert(name.to_string(), digest(bytes));
    write_marker(dir, files, digests)
}
