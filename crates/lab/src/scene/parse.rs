//! Reading a scene: TOML text, overrides (`key=value`) on the tree, then the typed scene, with
//! the failing field's path and "did you mean" suggestions in every error.

use std::path::Path;

use super::{check, LoadedScene, Scene};
use crate::error::{Error, Kind, Origin};

/// Reads, overrides and checks a scene file.
pub fn load(path: &Path, overrides: &[String]) -> Result<LoadedScene, Error> {
    let text =
        tddob_model::files::read_file(path, MAX_SCENE_BYTES).map_err(|source| Error::Read {
            file: path.to_path_buf(),
            source,
        })?;
    parse(path, &text, overrides)
}

/// Largest scene file read, bytes.
pub const MAX_SCENE_BYTES: u64 = 1 << 20;

/// Parses scene text (from `path`, named in errors) with `key=value` overrides.
pub fn parse(path: &Path, text: &str, overrides: &[String]) -> Result<LoadedScene, Error> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        Error::scene(path, "(syntax)", Kind::Syntax, syntax_message(&e, text))
    })?;
    for (index, assignment) in overrides.iter().enumerate() {
        apply_override(&mut table, assignment)
            .and_then(
                |()| match earlier_of_same_key(&overrides[..index], assignment) {
                    Some(earlier) => Err(OverrideError::GivenTwice(earlier.to_string())),
                    None => Ok(()),
                },
            )
            .map_err(|message| {
                let field = assignment
                    .split_once('=')
                    .map_or(assignment.as_str(), |(k, _)| k);
                let mut e = Error::scene(path, field.trim(), Kind::Override, message.to_string());
                if let Error::Scene { location, .. } = &mut e {
                    location.origin = Origin::Override {
                        index,
                        assignment: assignment.clone(),
                    };
                }
                e
            })?;
    }
    // Before the typed read, so a NaN is named by the field the user wrote (an untagged enum
    // would otherwise report the last variant it tried).
    check::finite_numbers(&table)
        .map_err(|(field, kind, message)| Error::scene(path, field, kind, message))?;
    let plant = table.get("plant").cloned();
    let scene: Scene =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let (field, message) = match (e.path().to_string().as_str(), plant) {
                // Inside the tagged `plant` table serde loses the path: read the variant again.
                ("plant", Some(plant)) => {
                    plant_error(plant).unwrap_or(("plant".into(), e.inner().to_string()))
                }
                (path, _) => (path.to_string(), e.inner().to_string()),
            };
            let message = first_line(&message);
            let kind = serde_kind(&message);
            Error::scene(path, field, kind, plain_types(&with_suggestion(message)))
        })?;
    let loaded = LoadedScene {
        path: path.to_path_buf(),
        scene,
        hash: hash(text, overrides),
    };
    check::ranges(&loaded)?;
    Ok(loaded)
}

/// The kind of a serde message.
fn serde_kind(message: &str) -> Kind {
    if message.starts_with("unknown field") {
        Kind::UnknownField
    } else if message.starts_with("unknown variant") {
        Kind::UnknownName
    } else if message.starts_with("missing field") {
        Kind::Missing
    } else {
        Kind::WrongType
    }
}

/// serde's Rust integer types in a message, in a scene author's words.
fn plain_types(message: &str) -> String {
    [
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected i64", "expected a whole number"),
        ("expected f64", "expected a number"),
    ]
    .iter()
    .fold(message.to_string(), |m, (rust, plain)| {
        m.replace(rust, plain)
    })
}

/// SHA-256 (hex) of some bytes.
pub fn hash_bytes(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// SHA-256 (hex) of a scene's text and its overrides.
pub fn hash(text: &str, overrides: &[String]) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(text.as_bytes());
    // The separator is the CLI's flag, kept so that the hashes of earlier runs still match.
    for o in overrides {
        h.update(b"\n--set ");
        h.update(o.as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The TOML deserialiser appends "in `table`" lines; the path already says where.
fn first_line(message: &str) -> String {
    message
        .lines()
        .next()
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// The failing field inside a `plant` table, read as the variant its `type` names.
fn plant_error(plant: toml::Value) -> Option<(String, String)> {
    fn inner<T: serde::de::DeserializeOwned>(value: toml::Value) -> Option<(String, String)> {
        serde_path_to_error::deserialize::<_, T>(value)
            .err()
            .map(|e| (format!("plant.{}", e.path()), e.inner().to_string()))
    }
    let mut table = plant.as_table()?.clone();
    let kind = table.remove("type")?;
    match kind.as_str()? {
        "linear" => inner::<super::LinearPlantSpec>(toml::Value::Table(table)),
        "urdf" => inner::<super::UrdfSpec>(toml::Value::Table(table)),
        _ => None,
    }
}

/// A TOML syntax error as `line L, column C: message`.
fn syntax_message(e: &toml::de::Error, text: &str) -> String {
    let message = e.message().to_string();
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {column}: {message}")
        }
        None => message,
    }
}

/// Adds "did you mean `x`?" to serde's "unknown field `y`, expected one of ..." messages.
fn with_suggestion(message: String) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return message;
    };
    let Some((unknown, expected)) = rest.split_once('`') else {
        return message;
    };
    let best = expected
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|candidate| (strsim::jaro_winkler(unknown, candidate), candidate))
        .filter(|(score, _)| *score > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((_, candidate)) => format!("{message}; did you mean `{candidate}`?"),
        None => message,
    }
}

/// What is wrong with an override.
#[derive(Debug, thiserror::Error)]
enum OverrideError {
    #[error("expected key=value")]
    NoAssignment,
    #[error("{0} is out of the range of a TOML integer (64-bit signed)")]
    IntegerRange(String),
    #[error("`{0}` is not a dotted key")]
    NotADottedKey(String),
    #[error("`{part}` is not an index of a list of {len}")]
    NotAnIndex { part: String, len: usize },
    #[error("`{part}` is not written as an index is (write `{canonical}`): two spellings of one entry would let one value replace the other unseen")]
    NotCanonical { part: String, canonical: usize },
    #[error("`{0}` is not a table or list")]
    NotATable(String),
    #[error("`{0}` does not name a table entry")]
    NoEntry(String),
    #[error("is also set by the earlier `{0}`: with two values for one key, which one was meant cannot be known; give it once")]
    GivenTwice(String),
}

/// True when the dotted key `inner` is `outer` or lies inside it (`a.b.c` inside `a.b`).
pub fn key_within(inner: &str, outer: &str) -> bool {
    inner
        .strip_prefix(outer)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with('.'))
}

/// The dotted key of an override (`controller.kp` of `controller.kp=50`).
fn override_key(assignment: &str) -> &str {
    assignment
        .split_once('=')
        .map_or(assignment, |(k, _)| k)
        .trim()
}

/// An earlier override of the same key, or of a table holding it or held by it (the later
/// one would replace part or all of the earlier one unseen).
fn earlier_of_same_key<'a>(earlier: &'a [String], assignment: &str) -> Option<&'a str> {
    let key = override_key(assignment);
    earlier.iter().map(String::as_str).find(|e| {
        let e = override_key(e);
        key_within(key, e) || key_within(e, key)
    })
}

/// The list index `part` names: `None` when it is no number; an error when it is one written
/// otherwise than `0`, `1`, `12` (`00`, `+1`, `012`), which would name the entry of another key.
fn index(part: &str) -> Result<Option<usize>, OverrideError> {
    let Ok(i) = part.parse::<usize>() else {
        return Ok(None);
    };
    if part != i.to_string() {
        return Err(OverrideError::NotCanonical {
            part: part.to_string(),
            canonical: i,
        });
    }
    Ok(Some(i))
}

/// Applies one `dotted.key=value` override; the value is read as TOML (a number, boolean,
/// array, inline table or quoted string) and otherwise taken as a bare string. The error is
/// what is wrong with the override (the caller locates it).
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), OverrideError> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or(OverrideError::NoAssignment)?;
    let value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let digits = raw.trim().trim_start_matches(['+', '-']);
    let overflows = digits.len() >= 19 && !digits.starts_with('0');
    if value.is_str() && overflows && digits.bytes().all(|b| b.is_ascii_digit()) {
        // An integer TOML cannot hold would otherwise reach the field as a string.
        return Err(OverrideError::IntegerRange(raw.trim().to_string()));
    }
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(OverrideError::NotADottedKey(key.to_string()));
    }
    let (last, parents) = parts.split_last().expect("split yields at least one part");
    // Walk to the parent: tables by key (created when missing), arrays of tables by index,
    // so `payload.0.attach=2` reaches the first [[payload]].
    let mut node = toml::Value::Table(std::mem::take(table));
    let result = (|| {
        let mut cursor = &mut node;
        for part in parents {
            cursor = match cursor {
                toml::Value::Table(t) => t
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new())),
                toml::Value::Array(a) => {
                    let len = a.len();
                    index(part)?.and_then(|i| a.get_mut(i)).ok_or_else(|| {
                        OverrideError::NotAnIndex {
                            part: part.to_string(),
                            len,
                        }
                    })?
                }
                _ => return Err(OverrideError::NotATable(part.to_string())),
            };
        }
        match cursor {
            toml::Value::Table(t) => {
                t.insert(last.to_string(), value);
                Ok(())
            }
            toml::Value::Array(a) => {
                let len = a.len();
                let slot = index(last)?.and_then(|i| a.get_mut(i)).ok_or_else(|| {
                    OverrideError::NotAnIndex {
                        part: last.to_string(),
                        len,
                    }
                })?;
                *slot = value;
                Ok(())
            }
            _ => Err(OverrideError::NoEntry(key.to_string())),
        }
    })();
    if let toml::Value::Table(t) = node {
        *table = t;
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{PerJoint, QFilterSpec, Variant};

    const MINIMAL: &str = r#"
duration = 1.0
control_period = 0.01
[plant]
type = "linear"
joint = "x"
mass = 1.0
[controller]
variant = "td-delayed"
kp = 100.0
kd = 20.0
nominal_inertia = 1.0
"#;

    fn field_of(e: Error) -> String {
        match e {
            Error::Scene { location, .. } => location.field,
            other => panic!("expected a scene error, got {other}"),
        }
    }

    #[test]
    fn minimal_scene_parses_with_defaults() {
        let s = parse(Path::new("m.toml"), MINIMAL, &[]).unwrap();
        assert_eq!(s.name(), "m");
        assert_eq!(s.scene.controller.q_filter, QFilterSpec::Identity);
        assert_eq!(s.scene.controller.switch_on_time, 0.0);
    }

    #[test]
    fn overrides_replace_and_add_values() {
        let set = [
            "controller.kp=49".to_string(),
            "controller.variant=pd".to_string(),
            "controller.q_filter={type=\"low-pass\", order=2, bandwidth=30.0}".to_string(),
        ];
        let s = parse(Path::new("m.toml"), MINIMAL, &set).unwrap().scene;
        assert_eq!(s.controller.kp, PerJoint::All(49.0));
        assert_eq!(s.controller.variant, Variant::Pd);
        assert!(matches!(
            s.controller.q_filter,
            QFilterSpec::LowPass { order: 2, .. }
        ));
    }

    #[test]
    fn unknown_field_is_named_with_a_suggestion() {
        let e = parse(Path::new("m.toml"), MINIMAL, &["controller.kpp=1".into()]).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("m.toml"), "{text}");
        assert!(text.contains("did you mean `kp`"), "{text}");
    }

    #[test]
    fn a_bad_override_is_located_in_the_override_it_is() {
        let set = [
            "controller.kp=49".to_string(),
            "controller.kp.x=1".to_string(),
        ];
        let e = parse(Path::new("m.toml"), MINIMAL, &set).unwrap_err();
        let Error::Scene { location, kind, .. } = &e else {
            panic!("expected a scene error, got {e}");
        };
        assert_eq!(*kind, Kind::Override);
        assert_eq!(location.field, "controller.kp.x");
        assert_eq!(
            location.origin,
            Origin::Override {
                index: 1,
                assignment: "controller.kp.x=1".into()
            }
        );
        assert_eq!(
            e.to_string(),
            "m.toml: override `controller.kp.x=1`: `controller.kp.x` does not name a table entry"
        );
    }

    #[test]
    fn serde_errors_carry_their_kind() {
        let kind = |set: &str| match parse(Path::new("m.toml"), MINIMAL, &[set.into()]) {
            Err(Error::Scene { kind, .. }) => kind,
            other => panic!("expected a scene error, got {other:?}"),
        };
        assert_eq!(kind("controller.kpp=1"), Kind::UnknownField);
        assert_eq!(kind("controller.variant=\"td-magic\""), Kind::UnknownName);
        assert_eq!(kind("duration=\"long\""), Kind::WrongType);
        assert_eq!(kind("duration=nan"), Kind::NotFinite);
    }

    #[test]
    fn a_list_index_is_written_one_way() {
        const LISTS: &str = "\n[[disturbance]]\ntype = \"step\"\njoint = \"x\"\nvalue = 1.0\n";
        let text = format!("{MINIMAL}{LISTS}");
        let s = parse(
            Path::new("m.toml"),
            &text,
            &["disturbance.0.value=2".into()],
        )
        .unwrap();
        assert!(matches!(
            s.scene.disturbance[0],
            crate::scene::DisturbanceSpec::Step { value, .. } if value == 2.0
        ));
        for spelling in ["00", "+0", "01"] {
            let set = format!("disturbance.{spelling}.value=2");
            let e = parse(Path::new("m.toml"), &text, std::slice::from_ref(&set)).unwrap_err();
            assert!(
                e.to_string()
                    .contains(&format!("`{spelling}` is not written as an index is")),
                "{set}: {e}"
            );
        }
    }

    #[test]
    fn wrong_type_names_the_field() {
        let e = parse(Path::new("m.toml"), MINIMAL, &["duration=\"long\"".into()]).unwrap_err();
        assert_eq!(field_of(e), "duration");
    }

    #[test]
    fn syntax_errors_carry_line_and_column() {
        let e = parse(
            Path::new("m.toml"),
            "duration = 1.0\ncontrol_period = = 2\n",
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("line 2, column"), "{e}");
    }
}
