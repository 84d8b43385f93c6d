//! One feature set for the README's two commands and the Python wheel: every third-party
//! package that `cargo run -p tddob`, `cargo test --workspace` and maturin's build of
//! `tddob-python` share is resolved with the same features, so the second and the third build
//! reuse the first one's artifacts instead of rebuilding Rapier, nalgebra and Rerun. A package
//! whose features differ is rebuilt with everything above it (issue 25: `num-complex` and
//! `num-integer`, turned on by numpy, rebuilt 77 crates in 32 minutes).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// Package (`name vX.Y.Z`) → the feature lists it is built with (host and target builds may
/// differ, so a package can have more than one).
type Features = BTreeMap<String, BTreeSet<String>>;

/// Parses `cargo tree -f '{p}|{f}'` output, leaving out the workspace's own crates (named in
/// `members`): they are rebuilt whatever their features. A path dependency that is not a
/// member (the vendored Rapier) is kept.
fn parse(tree: &str, members: &BTreeSet<String>) -> Features {
    let mut features = Features::new();
    for line in tree.lines() {
        let entry = line.trim_start_matches(|c: char| !c.is_ascii_alphanumeric());
        let Some((package, list)) = entry.split_once('|') else {
            continue;
        };
        let mut words = package.split_whitespace();
        let (Some(name), Some(version)) = (words.next(), words.next()) else {
            continue;
        };
        if members.contains(name) {
            continue;
        }
        let list = list.trim_end_matches("(*)").trim().to_string();
        features
            .entry(format!("{name} {version}"))
            .or_default()
            .insert(list);
    }
    features
}

/// Every package two trees share whose features differ, one line each.
fn disagreements(a: (&str, &Features), b: (&str, &Features)) -> Vec<String> {
    a.1.iter()
        .filter_map(|(package, fa)| {
            let fb = b.1.get(package)?;
            (fa != fb).then(|| format!("{package}: {} {fa:?} vs {} {fb:?}", a.0, b.0))
        })
        .collect()
}

/// `cargo tree ARGS --locked --offline` in the workspace, its output.
fn tree_output(args: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let output = Command::new(cargo)
        .arg("tree")
        .args(args)
        .args(["--locked", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo starts");
    assert!(
        output.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The names of the workspace's members.
fn members() -> BTreeSet<String> {
    tree_output(&[
        "--workspace",
        "--depth",
        "0",
        "--prefix",
        "none",
        "-f",
        "{p}",
    ])
    .lines()
    .filter_map(|l| l.split_whitespace().next().map(str::to_string))
    .collect()
}

fn cargo_tree(args: &[&str], members: &BTreeSet<String>) -> Features {
    let mut all = args.to_vec();
    all.extend(["-f", "{p}|{f}"]);
    let features = parse(&tree_output(&all), members);
    assert!(
        features.len() > 100,
        "cargo tree {args:?} listed only {} packages",
        features.len()
    );
    features
}

#[test]
fn run_test_and_wheel_resolve_every_shared_package_with_the_same_features() {
    let members = members();
    assert!(members.contains("tddob-lab"), "{members:?}");
    let run = cargo_tree(&["-p", "tddob", "-e", "normal,build"], &members);
    let test = cargo_tree(&["--workspace", "-e", "normal,build,dev"], &members);
    let wheel = cargo_tree(&["-p", "tddob-python", "-e", "normal,build"], &members);
    let mut wrong = disagreements(("run", &run), ("test", &test));
    wrong.extend(disagreements(("run", &run), ("wheel", &wheel)));
    wrong.extend(disagreements(("test", &test), ("wheel", &wheel)));
    assert!(
        wrong.is_empty(),
        "features differ between the builds (name the union in the workspace Cargo.toml):\n{}",
        wrong.join("\n")
    );
}

#[test]
fn a_feature_that_differs_is_found() {
    let members: BTreeSet<String> = ["tddob".to_string(), "tddob-lab".to_string()].into();
    let run = parse("tddob v0.1.0 (/w/crates/runner)|default\n├── num-complex v0.4.6|std\n│   └── num-traits v0.2.19|std (*)\n│   └── rapier3d-f64 v0.36.1 (/w/crates/vendor/rapier3d-f64)|default\n", &members);
    let test =
        parse("├── num-complex v0.4.6|default,std\n└── num-traits v0.2.19|std\n    tddob-lab v0.1.0 (/w/crates/lab)|x\n│   └── rapier3d-f64 v0.36.1 (/w/crates/vendor/rapier3d-f64)|default,std\n", &members);
    assert_eq!(run.len(), 3, "{run:?}");
    assert_eq!(
        disagreements(("run", &run), ("test", &test)),
        vec![
            r#"num-complex v0.4.6: run {"std"} vs test {"default,std"}"#.to_string(),
            r#"rapier3d-f64 v0.36.1: run {"default"} vs test {"default,std"}"#.to_string()
        ]
    );
    assert!(disagreements(("run", &run), ("run", &run)).is_empty());
}
