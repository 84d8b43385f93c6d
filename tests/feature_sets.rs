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

/// Parses `cargo tree -f '{p}|{f}'` output. Workspace crates (printed with their path) are
/// skipped: they are rebuilt whatever their features.
fn parse(tree: &str) -> Features {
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
        if words.any(|w| w.starts_with("(/") || w.starts_with("(.")) {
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

fn cargo_tree(args: &[&str]) -> Features {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let output = Command::new(cargo)
        .arg("tree")
        .args(args)
        .args(["-f", "{p}|{f}", "--locked", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo starts");
    assert!(
        output.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let features = parse(&String::from_utf8_lossy(&output.stdout));
    assert!(
        features.len() > 100,
        "cargo tree {args:?} listed only {} packages",
        features.len()
    );
    features
}

#[test]
fn run_test_and_wheel_resolve_every_shared_package_with_the_same_features() {
    let run = cargo_tree(&["-p", "tddob", "-e", "normal,build"]);
    let test = cargo_tree(&["--workspace", "-e", "normal,build,dev"]);
    let wheel = cargo_tree(&["-p", "tddob-python", "-e", "normal,build"]);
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
    let run = parse("tddob v0.1.0 (/w/crates/runner)|default\n├── num-complex v0.4.6|std\n│   └── num-traits v0.2.19|std (*)\n");
    let test =
        parse("├── num-complex v0.4.6|default,std\n└── num-traits v0.2.19|std\n    tddob-lab v0.1.0 (/w/crates/lab)|x\n");
    assert_eq!(run.len(), 2, "{run:?}");
    assert_eq!(
        disagreements(("run", &run), ("test", &test)),
        vec![r#"num-complex v0.4.6: run {"std"} vs test {"default,std"}"#.to_string()]
    );
    assert!(disagreements(("run", &run), ("run", &run)).is_empty());
}
