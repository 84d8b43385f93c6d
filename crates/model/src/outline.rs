//! The element tree of a URDF's XML with byte ranges and lines, read before `urdf-rs` parses it:
//! what names an element and its line in a message (urdf-rs re-serialises the document before
//! deserialising it, so its own errors carry no line), and what tells a xacro file from a URDF.

use std::collections::BTreeSet;

use super::xml::{find, start_tag};

/// One element: its name, attributes, where it is in the text, and its children.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct Node {
    pub name: String,
    pub attributes: Vec<(String, String)>,
    /// Byte range of the whole element, start tag to end tag.
    pub range: std::ops::Range<usize>,
    /// Byte range of its start tag.
    pub tag: std::ops::Range<usize>,
    /// 1-based line of its start tag.
    pub line: usize,
    pub children: Vec<Node>,
}

impl Node {
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    /// The children called `name`, in order.
    pub fn children_named<'n>(&'n self, name: &'n str) -> impl Iterator<Item = &'n Node> {
        self.children.iter().filter(move |c| c.name == name)
    }

    /// This element's word in an element path: `link NAME`, `visual 2` (its index among the
    /// parent's visuals), `material NAME`, or its tag name.
    fn label(&self, parent: Option<&Node>) -> String {
        match (self.name.as_str(), self.attribute("name")) {
            ("visual" | "collision", _) => {
                let index = parent.map_or(0, |p| {
                    p.children_named(&self.name)
                        .position(|c| c.range == self.range)
                        .unwrap_or(0)
                });
                format!("{} {index}", self.name)
            }
            ("link" | "joint" | "material", Some(name)) => format!("{} {name}", self.name),
            (tag, _) => tag.to_string(),
        }
    }
}

/// The 1-based line of byte `offset` of `text`.
pub(super) fn line_at(text: &str, offset: usize) -> usize {
    1 + text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&c| c == b'\n')
        .count()
}

/// The root element of `text`, or `None` for text that is not well-formed enough to outline
/// (then urdf-rs reports it).
pub(super) fn outline(text: &str) -> Option<Node> {
    let b = text.as_bytes();
    let mut open: Vec<Node> = Vec::new();
    let mut root = None;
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
            i = find(b, lt + 2, b">")? + 1;
        } else if rest.starts_with(b"</") {
            let end = lt + rest.iter().position(|&c| c == b'>')? + 1;
            let mut node = open.pop()?;
            node.range.end = end;
            match open.last_mut() {
                Some(parent) => parent.children.push(node),
                None => root = Some(node),
            }
            i = end;
        } else {
            let tag = start_tag(b, lt)?;
            let node = Node {
                name: String::from_utf8_lossy(tag.name).into_owned(),
                attributes: tag
                    .attributes
                    .iter()
                    .map(|(name, range)| {
                        let whole = &text[range.clone()];
                        let value = whole
                            .split_once('=')
                            .map_or("", |(_, v)| v.trim())
                            .trim_matches(|c| c == '"' || c == '\'');
                        (
                            String::from_utf8_lossy(name).into_owned(),
                            value.to_string(),
                        )
                    })
                    .collect(),
                range: lt..tag.end,
                tag: lt..tag.end,
                line: line_at(text, lt),
                children: Vec::new(),
            };
            if tag.empty {
                match open.last_mut() {
                    Some(parent) => parent.children.push(node),
                    None => root = Some(node),
                }
            } else {
                open.push(node);
            }
            i = tag.end;
        }
        if root.is_some() {
            break;
        }
    }
    root
}

/// The element path of the element at `range` below `root`, e.g. `link base visual 0
/// material grey color`, and the element itself.
pub(super) fn path_to<'n>(
    root: &'n Node,
    range: &std::ops::Range<usize>,
) -> Option<(String, &'n Node)> {
    let mut words = Vec::new();
    let mut parent: Option<&Node> = None;
    let mut at = root.children.iter().find(|c| contains(c, range))?;
    loop {
        words.push(at.label(parent));
        if at.range == *range {
            return Some((words.join(" "), at));
        }
        parent = Some(at);
        at = at.children.iter().find(|c| contains(c, range))?;
    }
}

fn contains(node: &Node, range: &std::ops::Range<usize>) -> bool {
    node.range.start <= range.start && range.end <= node.range.end
}

/// The line of an element named as the loader names it (`link NAME`, `joint NAME`, `link NAME
/// visual K`, `link NAME collision K`, `link NAME inertial`, `joint NAME <mimic>`): that of the
/// innermost part found.
pub(super) fn line_of(root: &Node, element: &str) -> Option<usize> {
    let mut words = element.split_whitespace();
    let kind = words.next()?;
    let name = words.next()?;
    let top = root
        .children
        .iter()
        .find(|c| c.name == kind && c.attribute("name") == Some(name))?;
    let inner = match (words.next(), words.next()) {
        (Some(part @ ("visual" | "collision")), Some(k)) => k
            .parse::<usize>()
            .ok()
            .and_then(|k| top.children_named(part).nth(k)),
        (Some(part), _) => top
            .children_named(part.trim_matches(|c| c == '<' || c == '>'))
            .next(),
        _ => None,
    };
    Some(inner.unwrap_or(top).line)
}

/// What makes a file xacro rather than URDF: `xacro:` elements and attributes, `${…}`
/// expressions and `$(…)` substitutions outside comments.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(super) struct Xacro {
    /// The first marker: its line and text (e.g. `<xacro:macro` or `${`).
    pub first: Option<(usize, String)>,
    pub elements: usize,
    pub expressions: usize,
    /// The names of `$(arg NAME)`: what the command line must set.
    pub arguments: BTreeSet<String>,
}

/// The xacro markers of `text` (none in a URDF: a `xmlns:xacro` declaration alone, which
/// expanded files keep, is not one).
pub(super) fn xacro_markers(text: &str) -> Xacro {
    let mut found = Xacro::default();
    let note = |found: &mut Xacro, at: usize, what: &str| {
        if found
            .first
            .as_ref()
            .is_none_or(|(l, _)| line_at(text, at) < *l)
        {
            found.first = Some((line_at(text, at), what.to_string()));
        }
    };
    let plain = without_comments(text);
    let mut from = 0;
    while let Some(at) = plain[from..].find("<xacro:").map(|p| from + p) {
        let end = plain[at..]
            .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
            .map_or(plain.len(), |e| at + e);
        note(&mut found, at, &plain[at..end]);
        found.elements += 1;
        from = at + 1;
    }
    for marker in ["${", "$("] {
        let mut from = 0;
        while let Some(at) = plain[from..].find(marker).map(|p| from + p) {
            let end = plain[at..]
                .find([')', '}'])
                .map_or(plain.len(), |e| at + e + 1);
            let expression = &plain[at..end.min(at + 60)];
            note(&mut found, at, expression);
            found.expressions += 1;
            if let Some(name) = expression
                .strip_prefix("$(arg ")
                .and_then(|r| r.split([')', ' ']).next())
            {
                found.arguments.insert(name.trim().to_string());
            }
            from = at + 2;
        }
    }
    // Attributes such as `xacro:if="…"` on URDF elements.
    let mut from = 0;
    while let Some(at) = plain[from..].find(" xacro:").map(|p| from + p) {
        let rest = &plain[at + 1..];
        if rest.find('=').is_some_and(|eq| {
            rest[..eq]
                .chars()
                .all(|c| c.is_alphanumeric() || c == ':' || c == '_')
        }) {
            note(&mut found, at + 1, "xacro: attribute");
            found.elements += 1;
        }
        from = at + 1;
    }
    found
}

/// `text` with every comment blanked (same length, so offsets and lines stay).
fn without_comments(text: &str) -> String {
    let mut out = text.as_bytes().to_vec();
    let mut from = 0;
    while let Some(start) = text[from..].find("<!--").map(|p| from + p) {
        let end = text[start + 4..]
            .find("-->")
            .map_or(text.len(), |e| start + 4 + e + 3);
        for c in &mut out[start..end] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
        from = end;
    }
    // Only ASCII bytes inside comments became spaces; multi-byte characters were blanked whole.
    String::from_utf8(out).unwrap_or_else(|_| text.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_are_outlined_with_their_lines_and_paths() {
        let text = "<robot name=\"r\">\n  <link name=\"a\">\n    <visual><material name=\"g\">\n<color rgba=\"1 1 1 0 1\"/></material></visual>\n    <visual/>\n  </link>\n</robot>";
        let root = outline(text).unwrap();
        assert_eq!(root.name, "robot");
        let link = &root.children[0];
        assert_eq!((link.name.as_str(), link.line), ("link", 2));
        let color = &link.children[0].children[0].children[0];
        assert_eq!(color.line, 4);
        let (path, node) = path_to(&root, &color.range).unwrap();
        assert_eq!(path, "link a visual 0 material g color");
        assert_eq!(node.attribute("rgba"), Some("1 1 1 0 1"));
        let second = &link.children[1];
        assert_eq!(path_to(&root, &second.range).unwrap().0, "link a visual 1");
        assert_eq!(line_of(&root, "link a visual 1"), Some(5));
        assert_eq!(line_of(&root, "link a"), Some(2));
        assert_eq!(line_of(&root, "joint b"), None);
    }

    #[test]
    fn xacro_is_told_by_its_markers_not_by_its_namespace() {
        let expanded = "<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">\n<!-- ${not} $(arg x) <xacro:no/> -->\n<link name=\"a\"/></robot>";
        assert_eq!(xacro_markers(expanded), Xacro::default());
        let source = "<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">\n<xacro:arg name=\"prefix\" default=\"\"/>\n<link name=\"$(arg prefix)base\" xacro:if=\"1\"/>\n<xacro:include filename=\"$(find pkg)/x.xacro\"/>\n<link name=\"${prefix}l\"/></robot>";
        let found = xacro_markers(source);
        assert_eq!(found.first, Some((2, "<xacro:arg".to_string())));
        assert_eq!(found.elements, 3);
        assert_eq!(found.expressions, 3);
        assert_eq!(found.arguments.into_iter().collect::<Vec<_>>(), ["prefix"]);
    }
}
