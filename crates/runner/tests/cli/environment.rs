//! What a run records does not depend on Rerun's environment variables (issue 27, class 5):
//! `RERUN=off` disabled every stream (and the blueprint had no store), and
//! `_RERUN_TEST_FORCE_SAVE=FILE` wrote every recording into FILE instead, overwriting it.

use std::process::Command;

use crate::support::{root, scratch, text, PLANT2};

/// The entities of a run of plant 2 (2 s) recorded with the environment variable `var`.
fn recorded_with(dir: &std::path::Path, var: Option<(&str, &str)>) -> Vec<String> {
    let out = dir.join(var.map_or("plain", |(k, _)| k));
    let mut command = Command::new(env!("CARGO_BIN_EXE_tddob"));
    command
        .args([
            "run",
            PLANT2,
            "--set",
            "duration=2",
            "--set",
            "metrics.windows={}",
        ])
        .arg("--out")
        .arg(&out)
        .current_dir(root())
        .env_remove("RERUN")
        .env_remove("_RERUN_TEST_FORCE_SAVE");
    if let Some((k, v)) = var {
        command.env(k, v);
    }
    let o = command.output().unwrap();
    assert!(o.status.success(), "{var:?}: {:?}", text(&o));
    tddob::recording::entity_paths(&out.join("recording.rrd"))
        .unwrap_or_else(|e| panic!("{var:?}: {e}"))
        .into_iter()
        .collect()
}

#[test]
fn rerun_variables_change_nothing_a_run_records() {
    let dir = scratch("rerun_env");
    let plain = recorded_with(&dir, None);
    assert!(plain.iter().any(|e| e.contains("/y/")), "{plain:?}");
    assert_eq!(recorded_with(&dir, Some(("RERUN", "off"))), plain);
    // The user's file stays as it was.
    let user = dir.join("user.rrd");
    std::fs::write(&user, "mine").unwrap();
    let forced = recorded_with(
        &dir,
        Some(("_RERUN_TEST_FORCE_SAVE", user.to_str().unwrap())),
    );
    assert_eq!(forced, plain);
    assert_eq!(std::fs::read_to_string(&user).unwrap(), "mine");
    // A variable that re-chunks the file changes no entity either.
    assert_eq!(
        recorded_with(&dir, Some(("RERUN_FLUSH_NUM_ROWS", "1"))),
        plain
    );
}
