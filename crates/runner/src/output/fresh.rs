//! Fresh hidden names beside an output, whole writes, and the folder lock.
//!
//! A staging entry's name is unique beyond the process (`.tddob-PID-NANOS-N.tmp`) and is
//! created exclusively: a folder left by a killed run (or by another process that had the same
//! PID, as PID 1 in every container) is never adopted, and never removed either.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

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
pub(super) fn fresh_file(target: &Path) -> std::io::Result<(PathBuf, File)> {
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
}
