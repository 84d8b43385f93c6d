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
