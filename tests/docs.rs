//! The READMEs are the project's documentation: every relative link in every `README.md` of the
//! repository resolves (the file or folder exists, and an `#anchor` names a heading of the target
//! by GitHub's slug rules), and the front door stays a front door (at most 300 lines).

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// Longest README.md at the top level, lines (issue 26: reference material lives beside what it
/// documents).
const FRONT_DOOR_LINES: usize = 300;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Every `README.md` under `dir`, skipping hidden folders and build output.
fn readmes(dir: &Path, found: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("readable entry").path())
        .collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if !name.starts_with('.') && name != "target" && name != "node_modules" {
                readmes(&path, found);
            }
        } else if name == "README.md" {
            found.push(path);
        }
    }
}

/// The text with fenced code blocks and inline code spans blanked out (a `[x](y)` inside code is
/// not a link), line structure kept.
fn without_code(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut fence: Option<&str> = None;
    for line in text.lines() {
        let trimmed = line.trim_start();
        let marker = ["```", "~~~"].into_iter().find(|m| trimmed.starts_with(m));
        match (fence, marker) {
            (None, Some(m)) => fence = Some(m),
            (Some(open), Some(m)) if open == m => fence = None,
            (None, None) => out.push_str(&without_inline_code(line)),
            _ => {}
        }
        out.push('\n');
    }
    out
}

fn without_inline_code(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut rest = line;
    while let Some(start) = rest.find('`') {
        out.push_str(&rest[..start]);
        let ticks = rest[start..].chars().take_while(|&c| c == '`').count();
        let after = &rest[start + ticks..];
        match after.find(&"`".repeat(ticks)) {
            Some(end) => rest = &after[end + ticks..],
            None => {
                out.push_str(&rest[start..]);
                return out;
            }
        }
    }
    out.push_str(rest);
    out
}

/// The targets of the inline links and images `[text](target)` / `![alt](target)` of a
/// markdown text, with their line numbers; an optional `"title"` is dropped.
fn link_targets(text: &str) -> Vec<(usize, String)> {
    let mut targets = Vec::new();
    for (number, line) in without_code(text).lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            let target = target.trim_start_matches('<').trim_end_matches('>');
            targets.push((number + 1, target.to_string()));
            rest = &after[end..];
        }
    }
    targets
}

/// GitHub's anchor of a heading: lowercased, punctuation other than `-` and `_` dropped, each
/// space a `-`.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a markdown text's ATX headings (`#` … `######`), a repeated heading getting
/// `-1`, `-2`, … as on GitHub. The heading's text is taken without its inline code's backticks.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut fence: Option<&str> = None;
    for line in text.lines() {
        let trimmed = line.trim_start();
        if let Some(m) = ["```", "~~~"].into_iter().find(|m| trimmed.starts_with(m)) {
            fence = match fence {
                None => Some(m),
                Some(open) if open == m => None,
                keep => keep,
            };
            continue;
        }
        if fence.is_some() {
            continue;
        }
        let level = trimmed.chars().take_while(|&c| c == '#').count();
        if !(1..=6).contains(&level) || !trimmed[level..].starts_with(' ') {
            continue;
        }
        let base = slug(trimmed[level..].trim_end_matches('#'));
        let mut anchor = base.clone();
        let mut n = 0;
        while seen.contains(&anchor) {
            n += 1;
            anchor = format!("{base}-{n}");
        }
        seen.insert(anchor);
    }
    seen
}

/// What is wrong with the relative links of `text`, the markdown file at `file`: one line per
/// broken link.
fn broken_links(file: &Path, text: &str) -> Vec<String> {
    let dir = file.parent().expect("a file has a folder");
    let mut broken = Vec::new();
    for (line, target) in link_targets(text) {
        if target.is_empty() {
            broken.push(format!("{}:{line}: empty link", file.display()));
            continue;
        }
        if target.contains("://") || target.starts_with("mailto:") {
            continue;
        }
        let (path, anchor) = match target.split_once('#') {
            Some((path, anchor)) => (path, Some(anchor)),
            None => (target.as_str(), None),
        };
        let resolved = if path.is_empty() {
            file.to_path_buf()
        } else if path.starts_with('/') {
            broken.push(format!("{}:{line}: `{target}` is absolute", file.display()));
            continue;
        } else {
            dir.join(path)
        };
        if !path.is_empty() && !resolved.exists() {
            broken.push(format!(
                "{}:{line}: `{target}`: no such file",
                file.display()
            ));
            continue;
        }
        let Some(anchor) = anchor else { continue };
        let heading_text = if resolved == file {
            text.to_string()
        } else if resolved.extension().is_some_and(|e| e == "md") {
            fs::read_to_string(&resolved).unwrap_or_default()
        } else {
            broken.push(format!(
                "{}:{line}: `{target}`: an anchor into a file that is not markdown",
                file.display()
            ));
            continue;
        };
        if !anchors(&heading_text).contains(anchor) {
            broken.push(format!(
                "{}:{line}: `{target}`: no heading `#{anchor}` in {}",
                file.display(),
                resolved.display()
            ));
        }
    }
    broken
}

#[test]
fn every_relative_link_of_every_readme_resolves() {
    let root = repo_root();
    let mut files = Vec::new();
    readmes(&root, &mut files);
    for expected in [
        "README.md",
        "scenes/README.md",
        "crates/lab/README.md",
        "crates/runner/README.md",
    ] {
        assert!(
            files.contains(&root.join(expected)),
            "{expected} not found among {files:?}"
        );
    }
    let mut broken = Vec::new();
    let mut links = 0;
    for file in &files {
        let text = fs::read_to_string(file).expect("readable README");
        links += link_targets(&text).len();
        broken.extend(broken_links(file, &text));
    }
    // The READMEs link to one another: a parser that found none would check nothing.
    assert!(
        links > 50,
        "only {links} links found in {} READMEs",
        files.len()
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_front_door_is_short() {
    let text = fs::read_to_string(repo_root().join("README.md")).expect("README.md");
    let lines = text.lines().count();
    assert!(
        lines <= FRONT_DOOR_LINES,
        "README.md has {lines} lines, more than {FRONT_DOOR_LINES}"
    );
}

#[test]
fn a_broken_link_is_found() {
    let dir = repo_root().join("tests");
    let file = dir.join("SYNTHETIC.md");
    let text = "# Top heading\n\n## Regression runs: `tddob check`\n\n\
        [fine](docs.rs) and [anchored](#regression-runs-tddob-check), ![img](../scenes/figures/paper-four-plants.png),\n\
        [gone](no-such-file.md), [bad anchor](#no-such-heading), [elsewhere](../README.md#no-such-heading-there)\n\
        `[in code](no-such-file.md)` and a [web link](https://example.com/x)\n\
        ```\n[in a fence](missing.md)\n```\n";
    let broken = broken_links(&file, text);
    assert_eq!(broken.len(), 3, "{broken:#?}");
    assert!(
        broken[0].contains("no-such-file.md") && broken[0].contains(":6:"),
        "{}",
        broken[0]
    );
    assert!(broken[1].contains("#no-such-heading"), "{}", broken[1]);
    assert!(broken[2].contains("no-such-heading-there"), "{}", broken[2]);
}

#[test]
fn slugs_follow_github() {
    assert_eq!(
        slug("Regression runs: `tddob check`"),
        "regression-runs-tddob-check"
    );
    assert_eq!(
        slug("Sweeps: `tddob sweep`, `tddob merge`"),
        "sweeps-tddob-sweep-tddob-merge"
    );
    assert_eq!(
        slug("External torque (`[estimator]`)"),
        "external-torque-estimator"
    );
    assert_eq!(slug("The paper's Section 3"), "the-papers-section-3");
    assert_eq!(slug("snake_case and-dash"), "snake_case-and-dash");
    let repeated = anchors("# Speed\n## Speed\n```\n# not a heading\n```\n#nospace\n");
    let expected: BTreeSet<String> = ["speed", "speed-1"].map(String::from).into();
    assert_eq!(repeated, expected);
}
