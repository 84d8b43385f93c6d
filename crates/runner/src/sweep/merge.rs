//! `tddob merge`: the summaries of the shards of one sweep joined into one, after checking
//! that they are of one sweep and together hold every run of its grid once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::grid::{point, runs_of, MAX_RUNS};
use super::summary::{publish, read_summary, Summary, SweepHeader, SweepRow};
use crate::error::{Argument, Error, Text};
use crate::output::real;

/// Why the header `h` is not of the same sweep as `first` (the first shard's), if it is not.
fn other_sweep(h: &SweepHeader, first: &SweepHeader) -> Option<Text> {
    if h.tool_version != first.tool_version {
        return Some(
            format!(
                "was made by tddob {}, not {}",
                or_unknown(&h.tool_version),
                or_unknown(&first.tool_version)
            )
            .into(),
        );
    }
    if h.scene_hash != first.scene_hash {
        let changed: Vec<&String> = h
            .inputs
            .iter()
            .filter(|(file, digest)| first.inputs.get(*file).is_some_and(|d| d != *digest))
            .map(|(file, _)| file)
            .collect();
        return Some(
            match changed.first() {
                Some(file) => {
                    format!("its input {file} differs (the scene or a file it reads was edited)")
                }
                None => "its inputs differ (the scene, its overrides, its URDF or meshes)".into(),
            }
            .into(),
        );
    }
    if h.overrides != first.overrides {
        return Some(
            Text::from("its ")
                .and(Argument::Set)
                .then(" overrides differ"),
        );
    }
    if h.grid != first.grid {
        return Some("its grid differs".into());
    }
    if h.shard.map(|s| s.1) != first.shard.map(|s| s.1) {
        return Some("its shard count differs".into());
    }
    None
}

fn or_unknown(version: &str) -> &str {
    if version.is_empty() {
        "(unknown: a summary without a tool version)"
    } else {
        version
    }
}

/// The error of a summary that is no shard's.
fn whole(path: &Path) -> Error {
    Error::bad_input(
        path,
        Text::from("is a whole sweep, not a shard (")
            .and(Argument::Shard)
            .then(" i/n)"),
    )
}

/// Joins the `summary.json` of the shards of one sweep into one summary in `out`, ordered by
/// run. Shards of different sweeps (inputs, tool version, overrides, grid or shard count),
/// interrupted shards, a shard given twice, missing shards and summaries that are not whole
/// (a run missing, twice, off the grid or in another shard) are errors; `out` may not be one
/// of the shards.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<Vec<SweepRow>, Error> {
    if shards.is_empty() {
        return Err(Error::usage("merge: name the shard folders"));
    }
    let target = real(out);
    for dir in shards {
        let shard = real(dir);
        if shard.starts_with(&target) || target.starts_with(&shard) {
            return Err(Error::Usage(
                Text::from("merge ")
                    .and(Argument::Out)
                    .then(format!(
                        " {}: is, holds or lies inside the shard {}; merging would replace (part of) it: choose another ",
                        out.display(),
                        dir.display()
                    ))
                    .and(Argument::Out),
            ));
        }
    }
    let mut parts: Vec<(PathBuf, Summary)> = Vec::new();
    for dir in shards {
        let path = dir.join(crate::output::SUMMARY_JSON);
        let part = read_summary(&path)?;
        parts.push((path, part));
    }
    let (first_path, first) = &parts[0];
    let Some((_, count)) = first.sweep.shard else {
        return Err(whole(first_path));
    };
    let grid = &first.sweep.grid;
    if grid.is_empty() || grid.iter().any(|(_, v)| v.is_empty()) {
        return Err(Error::bad_input(
            first_path,
            "sweep.grid: has an axis without values",
        ));
    }
    let total =
        runs_of(grid).map_err(|m| Error::bad_input(first_path, format!("sweep.grid: {m}")))?;
    let mut seen_shard = BTreeMap::new();
    let mut seen_run: Vec<bool> = vec![false; total];
    let mut rows = Vec::new();
    for (path, part) in &parts {
        let h = &part.sweep;
        let Some((i, n)) = h.shard else {
            return Err(whole(path));
        };
        if n == 0 || i >= n || n > MAX_RUNS {
            return Err(Error::bad_input(
                path,
                format!("sweep.shard: [{i}, {n}] is not a shard i/n with 0 <= i < n <= {MAX_RUNS}"),
            ));
        }
        if let Some(why) = other_sweep(h, &first.sweep) {
            return Err(Error::bad_input(
                path,
                Text::from(format!(
                    "belongs to another sweep than {}: ",
                    first_path.display()
                ))
                .then_text(why),
            ));
        }
        if h.interrupted {
            return Err(Error::bad_input(
                path,
                "is an interrupted shard: run it again",
            ));
        }
        if let Some(other) = seen_shard.insert(i, path.clone()) {
            return Err(Error::bad_input(
                path,
                format!(
                    "shard {i}/{count} is given twice (also {})",
                    other.display()
                ),
            ));
        }
        for row in &part.runs {
            let r = row.run;
            let Some(expected) = point(grid, r) else {
                return Err(Error::bad_input(
                    path,
                    format!("run {r}: not a run of the grid's {total}"),
                ));
            };
            if r % n != i {
                return Err(Error::bad_input(
                    path,
                    format!("run {r}: belongs to shard {}/{n}, not {i}/{n}", r % n),
                ));
            }
            let expected: BTreeMap<String, String> = expected.into_iter().collect();
            if row.values != expected {
                let show = |m: &BTreeMap<String, String>| {
                    m.iter()
                        .map(|(k, v)| format!("{k}={v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                return Err(Error::bad_input(
                    path,
                    format!(
                        "run {r}: its grid values ({}) are not the grid's ({})",
                        show(&row.values),
                        show(&expected)
                    ),
                ));
            }
            if std::mem::replace(&mut seen_run[r], true) {
                return Err(Error::bad_input(path, format!("run {r} appears twice")));
            }
            rows.push(row.clone());
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| !seen_shard.contains_key(i))
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::usage(format!(
            "merge: shards {} are missing",
            missing.join(", ")
        )));
    }
    let absent: Vec<String> = (0..total)
        .filter(|&r| !seen_run[r])
        .map(|r| r.to_string())
        .collect();
    if !absent.is_empty() {
        let shown: Vec<&str> = absent.iter().take(5).map(String::as_str).collect();
        return Err(Error::usage(format!(
            "merge: runs {}{} of the grid's {total} are in no shard's summary: a summary is incomplete; run its shard again",
            shown.join(", "),
            if absent.len() > 5 { ", …" } else { "" }
        )));
    }
    rows.sort_by_key(|r| r.run);
    let staged = crate::output::Staged::new(out)?;
    let header = SweepHeader {
        shard: None,
        ..first.sweep.clone()
    };
    publish(staged, header, &rows)?;
    Ok(rows)
}
