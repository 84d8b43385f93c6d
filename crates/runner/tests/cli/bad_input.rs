//! The bad-input catalogue (`crates/runner/tests/catalogue/bad-input.toml`): every case ends with exit code
//! 2 and one line that names the file and the field, without a panic or an internal name.

use std::path::Path;

use crate::support::{root, scratch, tddob, text, PLANT2};
use serde::Deserialize;

/// A bad scene or command line.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneCase {
    name: String,
    /// `[FROM, TO]` in plant 2's scene; without it, `args` is the whole command line.
    edit: Option<[String; 2]>,
    #[serde(default)]
    args: Vec<String>,
    expect: Vec<String>,
}

/// A bad URDF: `[FROM, TO]` in the 2-link arm, run by the planar-paper scene.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfCase {
    name: String,
    edit: [String; 2],
    /// Further `--set` overrides of the planar-paper scene.
    #[serde(default)]
    set: Vec<String>,
    expect: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Catalogue {
    scene: Vec<SceneCase>,
    urdf: Vec<UrdfCase>,
}

fn catalogue() -> Catalogue {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/catalogue/bad-input.toml"),
    )
    .unwrap();
    toml::from_str(&text)
        .unwrap_or_else(|e| panic!("crates/runner/tests/catalogue/bad-input.toml: {e}"))
}

/// The message of a case: exit 2, one line, no panic, every expected word.
fn assert_one_clear_line(name: &str, o: &std::process::Output, expect: &[String]) -> String {
    let (_, stderr) = text(o);
    assert_eq!(o.status.code(), Some(2), "{name}: {stderr}");
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    assert_eq!(
        stderr.trim().lines().count(),
        1,
        "{name}: one message expected: {stderr}"
    );
    for word in expect {
        assert!(
            stderr.contains(word),
            "{name}: `{word}` missing in {stderr}"
        );
    }
    stderr
}

#[test]
fn every_bad_input_gets_one_clear_message_and_exit_code_2() {
    let cases = catalogue().scene;
    assert!(cases.len() >= 60, "{} cases", cases.len());
    let dir = scratch("bad_inputs");
    let original = std::fs::read_to_string(root().join(PLANT2)).unwrap();
    for (i, case) in cases.iter().enumerate() {
        let scene = dir.join(format!("case{i}.toml"));
        let args: Vec<String> = match &case.edit {
            Some([from, to]) => {
                assert!(
                    original.contains(from.as_str()),
                    "{}: edit does not apply",
                    case.name
                );
                std::fs::write(&scene, original.replacen(from.as_str(), to, 1)).unwrap();
                [
                    "run",
                    scene.to_str().unwrap(),
                    "--out",
                    dir.join(format!("out{i}")).to_str().unwrap(),
                ]
                .map(String::from)
                .to_vec()
            }
            None => case.args.clone(),
        };
        let o = tddob(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let stderr = assert_one_clear_line(&case.name, &o, &case.expect);
        // No Rust type name: no `...Spec`, no serde's `struct X`.
        assert!(
            !stderr
                .split(|c: char| !c.is_alphanumeric())
                .any(|w| w.len() > 4 && w.ends_with("Spec")),
            "{}: internal name in {stderr}",
            case.name
        );
        for internal in [
            "PerJoint",
            "untagged",
            "NominalInertia",
            "expected struct",
            "expected usize",
            "expected u64",
            "\\\"",
        ] {
            assert!(
                !stderr.contains(internal),
                "{}: internal name in {stderr}",
                case.name
            );
        }
        if case.edit.is_some() {
            assert!(
                stderr.contains(scene.to_str().unwrap()),
                "{}: file not named: {stderr}",
                case.name
            );
        }
    }
}

#[test]
fn every_bad_urdf_gets_one_clear_message_and_exit_code_2() {
    let cases = catalogue().urdf;
    assert!(cases.len() >= 18, "{} cases", cases.len());
    let dir = scratch("bad_urdfs");
    let original =
        std::fs::read_to_string(root().join("robots/planar_2link/planar_2link.urdf")).unwrap();
    for (i, case) in cases.iter().enumerate() {
        let [from, to] = &case.edit;
        assert!(
            original.contains(from.as_str()),
            "{}: edit does not apply",
            case.name
        );
        let urdf = dir.join("planar_2link").join(format!("case{i}.urdf"));
        std::fs::create_dir_all(urdf.parent().unwrap()).unwrap();
        std::fs::write(&urdf, original.replacen(from.as_str(), to, 1)).unwrap();
        let urdf_set = format!("plant.urdf=\"{}\"", urdf.display());
        let out = dir.join(format!("out{i}"));
        let mut args = vec![
            "run",
            "scenes/arms/planar-paper.toml",
            "--set",
            &urdf_set,
            "--out",
            out.to_str().unwrap(),
        ];
        for set in &case.set {
            args.extend(["--set", set]);
        }
        let o = tddob(&args);
        let stderr = assert_one_clear_line(&case.name, &o, &case.expect);
        assert!(
            stderr.contains(urdf.to_str().unwrap()),
            "{}: file not named: {stderr}",
            case.name
        );
    }
}
