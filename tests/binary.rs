//! Shared by the tests that drive the `tddob` binary (`cli.rs`, `headless.rs`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root, where the binary runs.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `tddob` with `args` from the workspace root.
pub fn tddob(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("tddob starts")
}

/// A fresh scratch folder under the target folder.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Waits until a file called `name` of at least `min_bytes` exists anywhere below `dir`
/// (staging folders included): a run's own progress, not a guess of how long it takes.
pub fn wait_for_file(dir: &Path, name: &str, min_bytes: u64) {
    fn found(dir: &Path, name: &str, min_bytes: u64) -> bool {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return false;
        };
        entries.flatten().any(|e| {
            let path = e.path();
            if path.is_dir() {
                found(&path, name, min_bytes)
            } else {
                e.file_name() == name && e.metadata().is_ok_and(|m| m.len() >= min_bytes)
            }
        })
    }
    let start = std::time::Instant::now();
    while !found(dir, name, min_bytes) {
        assert!(
            start.elapsed() < std::time::Duration::from_secs(120),
            "no {name} of {min_bytes} bytes below {} after 120 s",
            dir.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// A finished command's stdout and stderr as text.
pub fn text(o: &std::process::Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}
