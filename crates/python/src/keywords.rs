//! The lab's and the runner's messages name the CLI's flags (`--set K=V`, `--grid`, `-j`, ...);
//! a Python caller gave keyword arguments (`set=`, `grid=`, `jobs=`). [`message`] is an error's
//! one line with each flag named as the keyword that stands for it. The CLI keeps its own.

use tddob_lab::Error;

/// A flag of the CLI and the keyword argument of the Python calls that stands for it.
const FLAGS: [(&str, &str); 11] = [
    ("--controllers", "controllers"),
    ("--grid", "grid"),
    ("--shard", "shard"),
    ("--samples", "samples"),
    ("--set", "set"),
    ("--lock", "lock"),
    ("--qd", "qd"),
    ("--q", "q"),
    ("--inertia-floor", "inertia_floor"),
    ("--inertia-repair", "inertia_repair"),
    ("-j", "jobs"),
];

/// `e`'s one-line message for a Python caller.
pub fn message(e: &Error) -> String {
    match e {
        // `FILE: --set K=V: what is wrong` (an override that is no `key=value`, or names no
        // table entry): `FILE: set "K=V": ...`.
        Error::Scene {
            file,
            field,
            message,
        } => match field.strip_prefix("--set ") {
            Some(assignment) => format!(
                "{}: {}: {message}",
                file.display(),
                override_field("set", assignment)
            ),
            None => e.to_string(),
        },
        Error::Usage(text) => flags(text),
        // An output folder tddob may not replace.
        Error::Io { path, message } => format!(
            "{}: {}",
            path.display(),
            message
                .replace("another --out", "another out= folder")
                .replace("give --out", "give out=")
        ),
        _ => e.to_string(),
    }
}

/// The field of an override `assignment` given by keyword `keyword` (`set` or `grid`).
pub fn override_field(keyword: &str, assignment: &str) -> String {
    format!(
        "{keyword} {}",
        serde_json::to_string(assignment).expect("a string serialises")
    )
}

/// `text` with every CLI flag of [`FLAGS`] that stands as a word (after the start, a space or
/// `(`; before the end, a space or one of `:)/=,`) replaced by its keyword.
fn flags(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    let mut word_start = true;
    'scan: while let Some(c) = rest.chars().next() {
        if word_start {
            for (flag, keyword) in FLAGS {
                let Some(after) = rest.strip_prefix(flag) else {
                    continue;
                };
                if after
                    .chars()
                    .next()
                    .is_none_or(|c| c.is_whitespace() || ":)/=,".contains(c))
                {
                    out.push_str(keyword);
                    rest = after;
                    word_start = false;
                    continue 'scan;
                }
            }
        }
        out.push(c);
        word_start = c.is_whitespace() || c == '(';
        rest = &rest[c.len_utf8()..];
    }
    out
}
