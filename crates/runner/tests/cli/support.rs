//! Helpers for the tests that drive the `tddob` binary: spawn it, read what it wrote, signal it.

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

/// Runs `tddob` with `args` from the workspace root; a run that takes longer than `limit` is
/// killed and fails the test (a hang is a failure, never a stuck test).
pub fn tddob_within(args: &[&str], limit: std::time::Duration) -> Output {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args(args)
        .current_dir(root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tddob starts");
    let drain = |mut pipe: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let _ = pipe.read_to_end(&mut bytes);
            bytes
        })
    };
    let stdout = drain(Box::new(child.stdout.take().unwrap()));
    let stderr = drain(Box::new(child.stderr.take().unwrap()));
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("tddob {args:?} still running after {limit:?}: it hangs");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    Output {
        status,
        stdout: stdout.join().unwrap(),
        stderr: stderr.join().unwrap(),
    }
}

/// Starts `tddob` with `args` from the workspace root, stdout discarded, stderr piped.
pub fn spawn_tddob(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_tddob"))
        .args(args)
        .current_dir(root())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("tddob starts")
}

/// Sends `signal` (`INT`, `TERM`) to the process `child`.
pub fn send_signal(child: &std::process::Child, signal: &str) {
    let sent = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success(), "kill -{signal}");
}

/// The hidden entries (staging folders and the like) directly in `dir`.
pub fn hidden_entries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// Every file below `dir`, by relative path, with its bytes, sorted.
pub fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(base, &path, out);
            } else {
                let name = path.strip_prefix(base).unwrap().display().to_string();
                out.push((name, std::fs::read(&path).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// A command refused as bad input: exit 2, one line, with every word of `words`.
pub fn refused(o: &std::process::Output, words: &[&str]) {
    let (_, stderr) = text(o);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    for w in words {
        assert!(stderr.contains(w), "`{w}` missing in {stderr}");
    }
}

/// Waits (at most 60 s) for `child` to end after a signal; its exit code and stderr.
pub fn ended(child: std::process::Child) -> (Option<i32>, String) {
    let start = std::time::Instant::now();
    let mut child = child;
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        assert!(
            start.elapsed() < std::time::Duration::from_secs(60),
            "still running 60 s after the signal"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let o = child.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The scene most CLI tests run: the paper's plant 2, linear and fast.
pub const PLANT2: &str = "scenes/paper/plant2-damped.toml";

/// A run of [`PLANT2`] (1 s) into `out`, which must succeed.
pub fn short_run(out: &Path) {
    let o = tddob(&[
        "run",
        PLANT2,
        "--set",
        "duration=1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
}
