//! `urdf-rs`'s parse, made to name what it rejects and to pass over what only draws.
//!
//! urdf-rs fails the whole document on one bad number and re-serialises the XML before
//! deserialising it, so its message names neither the element nor the line. When it fails, each
//! top-level element is parsed alone (urdf-rs checks no reference between them), and inside a
//! failing one the culprit is found by blanking children out (spaces, newlines kept: every
//! offset and line stays that of the file). A culprit in what only draws — a `<visual>`, a
//! `<material>`, a joint's `<calibration>` or `<safety_controller>`, none of which tddob reads
//! for the dynamics — is blanked out with a warning naming it and its line, as urdfdom and
//! Pinocchio load such files; any other culprit is the error, named the same way.

use super::outline::{outline, path_to, Node};

/// At most this many parse passes: each blanks at least one element, and a URDF with more
/// drawing defects than this is refused on the next.
const MAX_PASSES: usize = 64;

/// Element names whose content only draws the robot or configures hardware: ignored when
/// malformed.
const COSMETIC: [&str; 4] = ["visual", "material", "calibration", "safety_controller"];

/// What urdf-rs refused: the element path, its start tag and urdf-rs's message, with its line.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Refusal {
    pub line: Option<usize>,
    pub message: String,
}

/// One element urdf-rs rejects, found by [`culprits`]: its byte range in the text and the
/// message of the smallest failing document around it.
struct Culprit {
    range: std::ops::Range<usize>,
    message: String,
}

fn parse(text: &str) -> Result<urdf_rs::Robot, urdf_rs::UrdfError> {
    urdf_rs::read_from_string(text)
}

/// What urdf-rs says of a rejected document, without its `custom: ` prefix.
fn rejection(e: &urdf_rs::UrdfError) -> String {
    let m = e.to_string();
    m.strip_prefix("custom: ").unwrap_or(&m).to_string()
}

/// `text` with `range` blanked (spaces, newlines kept).
fn blanked(text: &str, ranges: &[std::ops::Range<usize>]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for range in ranges {
        for c in &mut bytes[range.clone()] {
            if *c != b'\n' && *c != b'\r' {
                *c = b' ';
            }
        }
    }
    // Every range starts at `<` and ends after `>`: whole characters were blanked.
    String::from_utf8(bytes).unwrap_or_else(|_| text.to_string())
}

/// The start tag of `node`, on one line and at most 100 characters.
fn start_tag(text: &str, node: &Node) -> String {
    let tag: String = text[node.tag.clone()]
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    if tag.chars().count() > 100 {
        format!("{}…", tag.chars().take(100).collect::<String>())
    } else {
        tag
    }
}

/// Parses `text` with urdf-rs, blanking out malformed drawing elements (each listed in
/// `warnings`); a malformed element that matters is refused with its path and line.
pub(super) fn read(text: &str, warnings: &mut Vec<String>) -> Result<urdf_rs::Robot, Refusal> {
    let mut text = text.to_string();
    for _ in 0..MAX_PASSES {
        let whole = match parse(&text) {
            Ok(urdf) => return Ok(urdf),
            Err(e) => rejection(&e),
        };
        let refuse = |line, message| Err(Refusal { line, message });
        let Some(root) = outline(&text) else {
            return refuse(None, whole);
        };
        let found = culprits(&text, &root);
        let judged: Vec<(&Culprit, String, &Node, Option<std::ops::Range<usize>>)> = found
            .iter()
            .filter_map(|c| {
                let (path, node) = path_to(&root, &c.range)?;
                Some((c, path, node, cosmetic_part(&root, &c.range)))
            })
            .collect();
        if judged.is_empty() {
            return refuse(Some(root.line), whole);
        }
        if let Some((c, path, node, _)) = judged.iter().find(|j| j.3.is_none()) {
            return refuse(
                Some(node.line),
                format!("{path}: {}: {}", start_tag(&text, node), c.message),
            );
        }
        let mut blanks = Vec::new();
        for (c, path, node, part) in &judged {
            let part = part.clone().expect("cosmetic");
            let what = match path_to(&root, &part) {
                Some((_, p)) if p.name == "visual" => "the visual is drawn as nothing",
                Some((_, p)) if p.name == "calibration" || p.name == "safety_controller" => {
                    "tddob does not use it"
                }
                _ => "tddob reads no materials",
            };
            warnings.push(format!(
                "line {}: {path}: {} ignored ({what}; urdfdom and Pinocchio load the file): {}",
                node.line,
                start_tag(&text, node),
                c.message
            ));
            blanks.push(part);
        }
        text = blanked(&text, &blanks);
    }
    parse(&text).map_err(|e| Refusal {
        line: None,
        message: format!(
            "{} (after {MAX_PASSES} passes ignoring malformed drawing elements)",
            rejection(&e)
        ),
    })
}

/// The part to blank for a culprit at `range`, when it only draws: inside a `<material>` the
/// culprit itself, inside a `<visual>` the whole visual (a visual with a bad origin or geometry
/// would be drawn wrong), a `<calibration>` or `<safety_controller>`, or a top-level
/// `<material>`; `None` when the culprit matters.
fn cosmetic_part(root: &Node, range: &std::ops::Range<usize>) -> Option<std::ops::Range<usize>> {
    let mut chain = Vec::new();
    let mut at = root;
    while let Some(child) = at
        .children
        .iter()
        .find(|c| c.range.start <= range.start && range.end <= c.range.end)
    {
        chain.push(child);
        at = child;
    }
    let first = chain
        .iter()
        .position(|n| COSMETIC.contains(&n.name.as_str()))?;
    let top = chain[first];
    let in_material = chain[first..].iter().any(|n| n.name == "material");
    Some(if top.name == "visual" && !in_material {
        top.range.clone()
    } else {
        range.clone()
    })
}

/// The elements urdf-rs rejects, document order: each top-level element is parsed alone (as
/// the only child of the document's own `<robot>` tag), and a failing one is searched by
/// [`descend`].
fn culprits(text: &str, root: &Node) -> Vec<Culprit> {
    let open = &text[root.tag.clone()];
    if root.children.is_empty() || root.tag == root.range {
        return Vec::new();
    }
    let wrap = |inner: &str| format!("{open}{inner}</{}>", root.name);
    if let Err(e) = parse(&wrap("")) {
        return vec![Culprit {
            range: root.range.clone(),
            message: rejection(&e),
        }];
    }
    let mut out = Vec::new();
    for child in &root.children {
        let alone = wrap(&text[child.range.clone()]);
        if parse(&alone).is_ok() {
            continue;
        }
        // Offsets in `alone` are the text's shifted by this much.
        let shift = open.len() as isize - child.range.start as isize;
        out.extend(descend(&alone, child, shift));
    }
    out
}

/// The culprits inside `node`, which fails in `document` (`node`'s offsets plus `shift` are
/// its offsets in `document`). With its drawing children blanked, if it still fails, the
/// culprit is the one other child whose blanking mends it (searched further), or `node`
/// itself; otherwise each drawing child that fails on its own is searched further.
fn descend(document: &str, node: &Node, shift: isize) -> Vec<Culprit> {
    let at = |r: &std::ops::Range<usize>| {
        (r.start as isize + shift) as usize..(r.end as isize + shift) as usize
    };
    let (drawing, other): (Vec<&Node>, Vec<&Node>) = node
        .children
        .iter()
        .partition(|c| COSMETIC.contains(&c.name.as_str()));
    let drawing_ranges: Vec<_> = drawing.iter().map(|c| at(&c.range)).collect();
    let without_drawing = blanked(document, &drawing_ranges);
    match parse(&without_drawing) {
        Err(e) => {
            for child in &other {
                if parse(&blanked(&without_drawing, &[at(&child.range)])).is_ok() {
                    return descend(&without_drawing, child, shift);
                }
            }
            vec![Culprit {
                range: node.range.clone(),
                message: rejection(&e),
            }]
        }
        Ok(_) => drawing
            .iter()
            .enumerate()
            .filter_map(|(k, child)| {
                let others: Vec<_> = drawing_ranges
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != k)
                    .map(|(_, r)| r.clone())
                    .collect();
                let alone = blanked(document, &others);
                parse(&alone)
                    .is_err()
                    .then(|| descend(&alone, child, shift))
            })
            .flatten()
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: &str = r#"<robot name="r">
  <link name="base">
    <visual>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
      <material name="grey"><color rgba="0.15 0.15 0.15 0 1"/></material>
    </visual>
  </link>
  <link name="l1">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><box size="0.1 0.1"/></geometry></visual>
    <visual><geometry><sphere radius="0.1"/></geometry><material name="m"><color rgba="1 0 0"/></material></visual>
  </link>
  <joint name="j" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
  <material name="top"><color rgba="1 1"/></material>
</robot>"#;

    #[test]
    fn drawing_defects_are_warnings_naming_element_and_line() {
        let mut warnings = Vec::new();
        let urdf = read(ARM, &mut warnings).unwrap();
        assert_eq!(urdf.links.len(), 2);
        // The second visual of l1 keeps its geometry: only its colour was bad.
        assert_eq!(urdf.links[1].visual.len(), 1);
        assert_eq!(warnings.len(), 4, "{warnings:#?}");
        assert!(warnings[0].starts_with("line 5: link base visual 0 material grey color: <color rgba=\"0.15 0.15 0.15 0 1\"/> ignored (tddob reads no materials"), "{}", warnings[0]);
        assert!(
            warnings[0].contains("expected 4 found 5"),
            "{}",
            warnings[0]
        );
        assert!(
            warnings[1].starts_with("line 10: link l1 visual 0:")
                && warnings[1].contains("drawn as nothing"),
            "{}",
            warnings[1]
        );
        assert!(warnings[2].starts_with("line 11: link l1 visual 1 material m color"));
        assert!(warnings[3].starts_with("line 14: material top color"));
    }

    #[test]
    fn a_defect_that_matters_is_refused_with_its_element_and_line() {
        let bad = ARM.replace("<mass value=\"1\"/>", "<mass value=\"one\"/>");
        let e = read(&bad, &mut Vec::new()).unwrap_err();
        assert_eq!(e.line, Some(9), "{e:?}");
        assert!(
            e.message.starts_with("link l1 inertial: <inertial>:"),
            "{e:?}"
        );
        let joint = ARM.replace("<parent link=\"base\"/>", "");
        let e = read(&joint, &mut Vec::new()).unwrap_err();
        assert_eq!(e.line, Some(13), "{e:?}");
        assert!(e.message.starts_with("joint j: <joint name=\"j\""), "{e:?}");
        assert!(e.message.contains("parent"), "{e:?}");
    }
}
