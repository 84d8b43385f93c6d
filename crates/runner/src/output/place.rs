//! Where an output goes, checked before any work, and how a file is put there whole.
//!
//! A staging entry's name is unique beyond the process (`.tddob-PID-NANOS-N.tmp`) and is
//! created exclusively: a folder left by a killed run (or by another process that had the same
//! PID, as PID 1 in every container) is never adopted, and never removed either.

use std::fs::File;
use std::io::Write;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::owner;
use crate::error::{Argument, Error, Text};

static NEXT: AtomicU64 = AtomicU64::new(0);

/// Attempts at a fresh name before giving up (each collision needs a folder of that very name).
const ATTEMPTS: usize = 64;

/// The folder of `path` (`.` for a bare name).
pub(super) fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A hidden name beside `target`, short whatever the target's (a 250-byte folder name must
/// not be refused because of it) and unique beyond the PID.
fn candidate(target: &Path, kind: &str) -> PathBuf {
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let name = format!(".tddob-{}-{nanos:x}-{n}.{kind}", std::process::id());
    folder_of(target).join(name)
}

/// Creates a new hidden folder beside `target`, exclusively (never one that exists).
pub(super) fn fresh_dir(target: &Path, kind: &str) -> std::io::Result<PathBuf> {
    for _ in 0..ATTEMPTS {
        let path = candidate(target, kind);
        match std::fs::create_dir(&path) {
            Ok(()) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::ErrorKind::AlreadyExists.into())
}

/// Creates a new hidden file beside `target`, exclusively, open for writing.
fn fresh_file(target: &Path) -> std::io::Result<(PathBuf, File)> {
    for _ in 0..ATTEMPTS {
        let path = candidate(target, "tmp");
        match File::options().write(true).create_new(true).open(&path) {
            Ok(f) => return Ok((path, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::ErrorKind::AlreadyExists.into())
}

/// Holds the folder `dir` for this process while an output in it is put in place (and its
/// marker updated): two commands replacing one output take turns. Released when dropped.
pub(super) fn lock(dir: &Path) -> std::io::Result<Option<File>> {
    #[cfg(unix)]
    {
        let f = File::open(dir)?;
        f.lock()?;
        Ok(Some(f))
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(None)
    }
}

/// What tells one folder from another that took its name: its device and inode.
pub(super) fn identity(path: &Path) -> Option<(u64, u64)> {
    let meta = std::fs::symlink_metadata(path).ok()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        Some((meta.dev(), meta.ino()))
    }
    #[cfg(not(unix))]
    {
        let nanos = meta
            .modified()
            .ok()?
            .duration_since(std::time::UNIX_EPOCH)
            .ok()?
            .as_nanos();
        Some((0, nanos as u64))
    }
}

/// True when the folder `dir` is a mount point (another file system than its parent's): it
/// cannot be renamed away, so it cannot be replaced.
pub(super) fn is_mount_point(dir: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let parent = dir.parent().unwrap_or(Path::new("/"));
        match (std::fs::metadata(dir), std::fs::metadata(parent)) {
            (Ok(a), Ok(b)) => a.is_dir() && (a.dev() != b.dev() || a.ino() == b.ino()),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        false
    }
}

/// Refuses, before any work, an output path that could only fail at the end: one that ends in
/// `.` or `..` (`newdir/.` names no entry tddob can rename into place), or that passes through
/// a folder that does not exist (`missing/../mine`).
pub fn check_path(path: &Path, argument: Argument) -> Result<(), Error> {
    let raw = path.as_os_str().as_encoded_bytes();
    let last = raw.split(|b| *b == b'/').rev().find(|c| !c.is_empty());
    if matches!(last, None | Some(b".") | Some(b"..")) {
        return Err(Error::refused(
            path,
            Text::from("names no entry of its own (it ends in `.` or `..`, or is a root); name the folder or file itself: give another ")
                .and(argument),
        ));
    }
    let mut prefix = PathBuf::new();
    for c in path.components() {
        if c == Component::ParentDir && !prefix.as_os_str().is_empty() && !prefix.is_dir() {
            return Err(Error::refused(
                path,
                Text::from(format!(
                    "{} {}, so the `..` after it leads nowhere: give another ",
                    prefix.display(),
                    match prefix.exists() {
                        true => "is not a folder",
                        false => "does not exist",
                    }
                ))
                .and(argument),
            ));
        }
        prefix.push(c);
    }
    Ok(())
}

/// Checks, before any work, that the folder `path`, which does not exist, can be created: its
/// nearest existing ancestor is a folder that takes a new entry (`/proc/x` is found now, not
/// after the run).
pub fn can_create(path: &Path, argument: Argument) -> Result<(), Error> {
    let mut at = folder_of(path);
    while std::fs::symlink_metadata(at).is_err() {
        at = folder_of(at);
    }
    if !at.is_dir() {
        return Err(Error::refused(
            path,
            Text::from(format!("{} is not a folder: give another ", at.display())).and(argument),
        ));
    }
    let probe = fresh_dir(&at.join("probe"), "probe")
        .map_err(|e| Error::output_io(path, Some("cannot create output folder"), e))?;
    let _ = std::fs::remove_dir(probe);
    Ok(())
}

/// Checks, before any work, that the file `path` may be written as a `what` (`figure`,
/// `JUnit report`): its path leads somewhere, its folder exists and takes a new file, and
/// nothing is there or a file tddob wrote (its folder's marker says so, not the file). A
/// symbolic link is written through: the file it leads to is checked and replaced, the link
/// stays. Returns the file that will be replaced.
pub fn file_target(path: &Path, what: &str, argument: Argument) -> Result<PathBuf, Error> {
    check_path(path, argument)?;
    let real = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => path.canonicalize().map_err(|_| {
            Error::refused(
                path,
                Text::from("is a symbolic link that leads to no file; tddob writes through a link only to a file it wrote: give another ")
                    .and(argument),
            )
        })?,
        _ => path.to_path_buf(),
    };
    let dir = folder_of(&real);
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        found => {
            let why = if found.is_ok() {
                "is not a folder"
            } else {
                "does not exist"
            };
            return Err(Error::refused(
                path,
                Text::from(format!(
                    "its folder {} {why}; tddob creates no folder for a file: give another ",
                    dir.display()
                ))
                .and(argument),
            ));
        }
    }
    if std::fs::symlink_metadata(&real).is_ok() && !owner::owns_file(&real) {
        return Err(not_ours(path, what, argument));
    }
    // The folder takes a new file (a read-only folder is found now, not after the work).
    let (probe, file) = fresh_file(&real)
        .map_err(|e| Error::output_io(path, Some("cannot write into its folder"), e))?;
    drop(file);
    let _ = std::fs::remove_file(probe);
    Ok(real)
}

fn not_ours(path: &Path, what: &str, argument: Argument) -> Error {
    Error::refused(
        path,
        Text::from(format!(
            "exists and is not a {what} tddob wrote (its folder's {} marker does not list it with these bytes); tddob never overwrites it: choose another ",
            super::MARKER
        ))
        .and(argument),
    )
}

/// Writes `bytes` as the `what` at `path` ([`file_target`]), whole or not at all: into a new
/// hidden file beside it, renamed over it, then listed with its digest in its folder's marker.
pub fn write_owned(path: &Path, bytes: &[u8], what: &str, argument: Argument) -> Result<(), Error> {
    let real = file_target(path, what, argument)?;
    let dir = folder_of(&real);
    let name = real
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let _held = lock(dir).map_err(|e| Error::output_io(path, Some("cannot hold its folder"), e))?;
    // Again while held: a file put there since the check is still never overwritten.
    if std::fs::symlink_metadata(&real).is_ok() && !owner::owns_file(&real) {
        return Err(not_ours(path, what, argument));
    }
    replace_whole(&real, bytes).map_err(|e| Error::output_io(path, None, e))?;
    owner::record(dir, &name, bytes)
        .map_err(|e| Error::output_io(path, Some("cannot list it in its folder's marker"), e))
}

/// Replaces the file `path` with `bytes` whole or not at all (a new hidden sibling renamed
/// over it; removed when the write fails, a full disk included).
pub(super) fn replace_whole(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let (staging, mut file) = fresh_file(path)?;
    let written = file
        .write_all(bytes)
        .and_then(|()| file.flush())
        .and_then(|()| {
            drop(file);
            std::fs::rename(&staging, path)
        });
    if written.is_err() {
        let _ = std::fs::remove_file(&staging);
    }
    written
}

/// Writes a file tddob owns by its place (a baseline) whole or not at all; a symbolic link is
/// written through, never replaced by a file.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    check_path(path, Argument::Out)?;
    let real = match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => path
            .canonicalize()
            .map_err(|e| Error::output_io(path, Some("cannot follow the link"), e))?,
        _ => path.to_path_buf(),
    };
    replace_whole(&real, bytes).map_err(|e| Error::output_io(path, None, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staging_name_is_never_one_that_exists() {
        let dir = std::env::temp_dir().join(format!("tddob-fresh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("out");
        let made: Vec<PathBuf> = (0..50)
            .map(|_| fresh_dir(&target, "tmp").unwrap())
            .collect();
        let mut names: Vec<&PathBuf> = made.iter().collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 50);
        // Each is a new, empty folder beside the target, named beyond the PID.
        for path in &made {
            assert_eq!(path.parent(), Some(dir.as_path()));
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            let parts: Vec<&str> = name.trim_end_matches(".tmp").split('-').collect();
            assert_eq!(parts.len(), 4, "{name}");
            assert_eq!(
                parts[..2],
                [".tddob", &std::process::id().to_string()],
                "{name}"
            );
            assert!(u128::from_str_radix(parts[2], 16).is_ok(), "{name}");
            assert_eq!(std::fs::read_dir(path).unwrap().count(), 0);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn paths_that_could_only_fail_at_the_end_are_refused() {
        for bad in [
            "newdir/.",
            "a/..",
            ".",
            "..",
            "/",
            "/nonexistent-tddob-27/../x",
        ] {
            assert!(check_path(Path::new(bad), Argument::Out).is_err(), "{bad}");
        }
        for good in ["out/run", "run", "./run", "/tmp/../tmp/run", "out/"] {
            assert!(check_path(Path::new(good), Argument::Out).is_ok(), "{good}");
        }
    }
}
