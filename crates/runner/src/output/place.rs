//! Where an output goes, checked before any work, and the files tddob writes on their own
//! (figures, reports, baselines), put there whole.

use std::path::{Component, Path, PathBuf};

use super::fresh::{folder_of, fresh_dir, fresh_file, lock, replace_whole};
use super::owner;
use crate::error::{Argument, Error, Text};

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

/// `path` made absolute and free of symbolic links as far as it exists.
pub fn real(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(parent), Some(name)) if !parent.as_os_str().is_empty() => real(parent).join(name),
        _ => std::env::current_dir().map_or_else(|_| path.to_path_buf(), |d| d.join(path)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
