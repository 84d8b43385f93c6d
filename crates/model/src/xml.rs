//! Namespaced XML in a URDF, before `urdf-rs` reads it. Drake, Gazebo and other tools annotate
//! URDFs with prefixed elements and attributes (`drake:declare_convex`, `<drake:joint>`), often
//! without declaring the prefix (`xmlns:drake`). urdfdom (ROS, Pinocchio) ignores every
//! prefixed name; `urdf-rs`'s XML readers reject an unbound prefix, and match elements by their
//! local name, so `<drake:joint>` would be read as a URDF joint. Here every prefixed element and
//! attribute is blanked out with spaces (newlines kept, so the line and column of everything
//! else, and of any later parse error, are those of the file).

use std::borrow::Cow;
use std::collections::BTreeMap;

/// What was removed for one prefix.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(super) struct Removed {
    /// No `xmlns:PREFIX` was in scope at (at least one of) its uses.
    pub undeclared: bool,
    pub elements: usize,
    pub attributes: usize,
}

impl Removed {
    /// The warning for prefix `prefix`.
    pub fn warning(&self, prefix: &str) -> String {
        let mut what = Vec::new();
        let plural = |n: usize, word: &str| format!("{n} {word}{}", if n == 1 { "" } else { "s" });
        if self.elements > 0 {
            what.push(plural(self.elements, "element"));
        }
        if self.attributes > 0 {
            what.push(plural(self.attributes, "attribute"));
        }
        let declared = if self.undeclared {
            format!("undeclared XML namespace prefix `{prefix}:` (no xmlns:{prefix})")
        } else {
            format!("XML namespace prefix `{prefix}:`")
        };
        format!(
            "{declared}: its {} ignored, as urdfdom and Pinocchio do",
            what.join(" and ")
        )
    }
}

/// A tag's name: letters, digits and `_ - . :`.
fn name_end(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && (b[i].is_ascii_alphanumeric() || b"_-.:".contains(&b[i]) || b[i] >= 0x80) {
        i += 1;
    }
    i
}

fn skip_space(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

pub(super) fn find(b: &[u8], from: usize, needle: &[u8]) -> Option<usize> {
    b.get(from..)?
        .windows(needle.len())
        .position(|w| w == needle)
        .map(|p| from + p)
}

/// The prefix of a qualified name, `None` without one (or for the reserved `xml` and `xmlns`).
fn prefix(name: &[u8]) -> Option<&[u8]> {
    let colon = name.iter().position(|&c| c == b':')?;
    let p = &name[..colon];
    (p != b"xml" && p != b"xmlns" && !p.is_empty()).then_some(p)
}

/// One start tag: its name, attributes (name and byte range, value included), and whether it
/// closes itself; `end` is one past its `>`.
pub(super) struct Tag<'t> {
    pub name: &'t [u8],
    pub attributes: Vec<(&'t [u8], std::ops::Range<usize>)>,
    pub empty: bool,
    pub end: usize,
}

pub(super) fn start_tag(b: &[u8], open: usize) -> Option<Tag<'_>> {
    let name_start = open + 1;
    let mut i = name_end(b, name_start);
    if i == name_start {
        return None;
    }
    let name = &b[name_start..i];
    let mut attributes = Vec::new();
    loop {
        i = skip_space(b, i);
        match b.get(i)? {
            b'>' => {
                return Some(Tag {
                    name,
                    attributes,
                    empty: false,
                    end: i + 1,
                })
            }
            b'/' if b.get(i + 1) == Some(&b'>') => {
                return Some(Tag {
                    name,
                    attributes,
                    empty: true,
                    end: i + 2,
                })
            }
            _ => {}
        }
        let start = i;
        i = name_end(b, i);
        if i == start {
            return None;
        }
        let attribute = &b[start..i];
        i = skip_space(b, i);
        if b.get(i) != Some(&b'=') {
            return None;
        }
        i = skip_space(b, i + 1);
        let quote = *b.get(i)?;
        if quote != b'"' && quote != b'\'' {
            return None;
        }
        let close = i + 1 + b.get(i + 1..)?.iter().position(|&c| c == quote)?;
        i = close + 1;
        attributes.push((attribute, start..i));
    }
}

/// The byte offset of the first start tag nested deeper than `max` elements, if one is: one
/// pass without recursion, made before any parser reads the text (urdf-rs's and the outline's
/// recurse, or drop recursively, once per level). A start tag it cannot read still opens a
/// level, so text too malformed to scan is judged as deep as it looks.
pub(super) fn too_deep(b: &[u8], max: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut i = 0;
    while let Some(lt) = find(b, i, b"<") {
        let rest = &b[lt..];
        let past = |from: usize, close: &[u8]| find(b, from, close).map(|e| e + close.len());
        i = if rest.starts_with(b"<!--") {
            past(lt + 4, b"-->")?
        } else if rest.starts_with(b"<![CDATA[") {
            past(lt + 9, b"]]>")?
        } else if rest.starts_with(b"<?") {
            past(lt + 2, b"?>")?
        } else if rest.starts_with(b"<!") {
            past(lt + 2, b">")?
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            lt + 2
        } else {
            let (empty, end) = start_tag(b, lt).map_or((false, lt + 1), |t| (t.empty, t.end));
            if !empty {
                depth += 1;
                if depth > max {
                    return Some(lt);
                }
            }
            end
        };
    }
    None
}

/// `text` with every prefixed element and attribute blanked out, and what was removed per
/// prefix. Text that is not well-formed enough to scan is returned unchanged, for `urdf-rs` to
/// report.
pub(super) fn strip_prefixed(text: &str) -> (Cow<'_, str>, BTreeMap<String, Removed>) {
    match scan(text.as_bytes()) {
        Some((blanks, removed)) if !blanks.is_empty() => {
            let mut bytes = text.as_bytes().to_vec();
            for range in blanks {
                for c in &mut bytes[range] {
                    if *c != b'\n' && *c != b'\r' {
                        *c = b' ';
                    }
                }
            }
            // Whole characters were blanked (every range starts and ends at an ASCII byte).
            match String::from_utf8(bytes) {
                Ok(s) => (Cow::Owned(s), removed),
                Err(_) => (Cow::Borrowed(text), BTreeMap::new()),
            }
        }
        _ => (Cow::Borrowed(text), BTreeMap::new()),
    }
}

type Scan = (Vec<std::ops::Range<usize>>, BTreeMap<String, Removed>);

fn scan(b: &[u8]) -> Option<Scan> {
    let mut blanks = Vec::new();
    let mut removed: BTreeMap<String, Removed> = BTreeMap::new();
    // Open elements: the prefixes each declares, and where a removed one starts.
    let mut open: Vec<(Vec<&[u8]>, Option<usize>)> = Vec::new();
    let mut seen_root = false;
    let mut i = 0;
    while let Some(lt) = find(b, i, b"<") {
        let rest = &b[lt..];
        if rest.starts_with(b"<!--") {
            i = find(b, lt + 4, b"-->")? + 3;
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(b, lt + 9, b"]]>")? + 3;
        } else if rest.starts_with(b"<?") {
            i = find(b, lt + 2, b"?>")? + 2;
        } else if rest.starts_with(b"<!") {
            // A DOCTYPE, possibly with an internal subset in brackets.
            let mut depth = 0i32;
            let mut j = lt + 2;
            loop {
                match *b.get(j)? {
                    b'[' => depth += 1,
                    b']' => depth -= 1,
                    b'>' if depth <= 0 => break,
                    _ => {}
                }
                j += 1;
            }
            i = j + 1;
        } else if rest.starts_with(b"</") {
            // `end` is the end tag's `>`.
            let end = lt + rest.iter().position(|&c| c == b'>')?;
            let (_, removed_from) = open.pop()?;
            // Only the outermost removed element is blanked (it covers the inner ones).
            if let Some(start) = removed_from {
                if !open.iter().any(|(_, r)| r.is_some()) {
                    blanks.push(start..end + 1);
                }
            }
            i = end + 1;
        } else {
            let tag = start_tag(b, lt)?;
            let inside_removed = open.iter().any(|(_, r)| r.is_some());
            let declared: Vec<&[u8]> = tag
                .attributes
                .iter()
                .filter_map(|(name, _)| name.strip_prefix(b"xmlns:"))
                .collect();
            let bound =
                |p: &[u8]| declared.contains(&p) || open.iter().any(|(d, _)| d.contains(&p));
            let mut note = |p: &[u8], element: bool| {
                let entry = removed
                    .entry(String::from_utf8_lossy(p).into_owned())
                    .or_default();
                entry.undeclared |= !bound(p);
                if element {
                    entry.elements += 1;
                } else {
                    entry.attributes += 1;
                }
            };
            let mut removed_from = None;
            if !inside_removed {
                match prefix(tag.name) {
                    // The root element stays, for urdf-rs to judge.
                    Some(p) if seen_root => {
                        note(p, true);
                        removed_from = Some(lt);
                    }
                    _ => {
                        for (name, range) in &tag.attributes {
                            if let Some(p) = prefix(name) {
                                note(p, false);
                                blanks.push(range.clone());
                            }
                        }
                    }
                }
            }
            seen_root = true;
            if tag.empty {
                if let Some(start) = removed_from {
                    blanks.push(start..tag.end);
                }
            } else {
                open.push((declared, removed_from));
            }
            i = tag.end;
        }
    }
    Some((blanks, removed))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixed_names_are_blanked_and_lines_kept() {
        let text = "<robot name=\"r\">\n<link name=\"a\" drake:x=\"1\">\n<drake:thing>\n<inner/>\n</drake:thing>\n</link>\n<gz:y/>\n</robot>";
        let (out, removed) = strip_prefixed(text);
        assert_eq!(out.len(), text.len());
        assert_eq!(out.matches('\n').count(), text.matches('\n').count());
        assert!(!out.contains("drake") && !out.contains("gz") && !out.contains("inner"));
        assert!(out.contains("<link name=\"a\"") && out.contains("</link>"));
        let drake = &removed["drake"];
        assert_eq!(
            (drake.undeclared, drake.elements, drake.attributes),
            (true, 1, 1)
        );
        assert_eq!(removed["gz"].elements, 1);
    }

    #[test]
    fn a_removed_element_right_before_an_end_tag_leaves_that_tag_whole() {
        // The end tag's `>` ends the blank: the next tag's `<` was once blanked with it.
        let (out, _) = strip_prefixed("<robot name=\"r\"><a:b></a:b></robot>");
        assert_eq!(out, "<robot name=\"r\">           </robot>");
    }

    #[test]
    fn declared_prefixes_are_removed_but_not_called_undeclared() {
        let text =
            "<robot name=\"r\" xmlns:xacro=\"http://x\"><link name=\"a\" xacro:z='2'/></robot>";
        let (out, removed) = strip_prefixed(text);
        assert!(!out.contains("xacro:z") && out.contains("xmlns:xacro"));
        assert!(!removed["xacro"].undeclared);
    }

    #[test]
    fn mangled_text_never_panics_and_keeps_its_length_and_lines() {
        let text = "<?xml version=\"1.0\"?>\n<!-- a:b -->\n<robot name=\"r\" xmlns:gz=\"g\">\n<link name=\"a\" drake:x=\"1\">\n<inertial><mass value=\"1\"/></inertial>\n<drake:p><drake:q v='2'/></drake:p>\n</link>\n<gz:plugin name=\"p\"><![CDATA[ <x:y> ]]></gz:plugin>\n<joint name=\"j\" type=\"fixed\" drake:y=\"2\"><parent link=\"a\"/></joint>\n</robot>\n";
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let alphabet = b"<>/=:\"' \nabdx!?-[]";
        for _ in 0..2000 {
            let mut bytes = text.as_bytes().to_vec();
            for _ in 0..1 + next() % 4 {
                let at = (next() % bytes.len() as u64) as usize;
                bytes[at] = alphabet[(next() % alphabet.len() as u64) as usize];
            }
            let mangled = String::from_utf8(bytes).unwrap();
            let (out, _) = strip_prefixed(&mangled);
            assert_eq!(out.len(), mangled.len());
            assert_eq!(out.matches('\n').count(), mangled.matches('\n').count());
        }
    }

    #[test]
    fn nesting_is_measured_without_recursion() {
        let deep = |n: usize| format!("{}{}", "<a>".repeat(n), "</a>".repeat(n));
        assert_eq!(too_deep(deep(3).as_bytes(), 3), None);
        assert_eq!(too_deep(deep(4).as_bytes(), 3), Some(9));
        // Siblings, empty tags, comments and end tags do not add up.
        let flat = "<r><!-- <a><a><a> --><a/><a/><b x=\"<\"></b><b></b></r>";
        assert_eq!(too_deep(flat.as_bytes(), 2), None);
        // A million levels, unclosed or malformed, in one pass.
        assert_eq!(
            too_deep("<a>".repeat(1_000_000).as_bytes(), 64),
            Some(64 * 3)
        );
        assert_eq!(too_deep("<".repeat(1_000_000).as_bytes(), 64), Some(64));
    }

    #[test]
    fn plain_and_malformed_text_is_returned_as_it_is() {
        for text in [
            "<?xml version=\"1.0\"?><!-- a:b --><robot name=\"r\"><link name=\"a\"/></robot>",
            "<robot name=\"r\"><link name=\"a\" d:x=\"1></robot>",
            "<robot",
            "",
        ] {
            let (out, removed) = strip_prefixed(text);
            assert_eq!(out, text);
            assert!(removed.is_empty());
        }
    }
}
