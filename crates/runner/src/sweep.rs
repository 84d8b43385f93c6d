//! `tddob sweep` and `tddob merge`: a scene over a grid of overrides, in parallel, one summary
//! row per run; `--shard i/n` runs a deterministic slice so a job array can split a sweep.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::check::flatten;
use crate::error::Error;
use crate::recording::Viewer;
use crate::{run_scene_metrics, RunOptions};

/// Most runs in one sweep grid (the product of its axes' lengths), checked before anything
/// is allocated or run: every run writes a folder.
pub const MAX_RUNS: usize = 100_000;

/// Largest `summary.json` read, bytes.
pub const MAX_SUMMARY_BYTES: u64 = 256 << 20;

/// One axis of the grid: a dotted key and its values (as `--set` reads them).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

/// Splits `v1,v2,...` at the commas outside brackets, braces and quotes, so that a value may
/// be an array or an inline table: `{type="low-pass", order=1, bandwidth=10},{type="identity"}`.
fn split_values(text: &str) -> Result<Vec<String>, String> {
    let mut values = Vec::new();
    let mut current = String::new();
    let mut depth: Vec<char> = Vec::new();
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for c in text.chars() {
        if let Some(q) = quote {
            if escaped {
                escaped = false;
            } else if c == '\\' && q == '"' {
                escaped = true;
            } else if c == q {
                quote = None;
            }
            current.push(c);
            continue;
        }
        match c {
            '"' | '\'' => quote = Some(c),
            '[' => depth.push(']'),
            '{' => depth.push('}'),
            ']' | '}' => {
                let open = depth.pop();
                if open != Some(c) {
                    return Err(format!("an unmatched `{c}`"));
                }
            }
            ',' if depth.is_empty() => {
                values.push(std::mem::take(&mut current));
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    if quote.is_some() {
        return Err("an unclosed quote".into());
    }
    if let Some(c) = depth.last() {
        return Err(format!("a `{c}` is missing"));
    }
    values.push(current);
    Ok(values
        .into_iter()
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect())
}

/// Parses `key=v1,v2,...`; a value may be an inline table or array (its commas do not split).
pub fn parse_axis(text: &str) -> Result<Axis, Error> {
    let (key, values) = text
        .split_once('=')
        .ok_or_else(|| Error::Usage(format!("--grid {text}: expected key=v1,v2,...")))?;
    let values = split_values(values)
        .map_err(|why| Error::Usage(format!("--grid {text}: the values have {why}")))?;
    if key.trim().is_empty() || values.is_empty() {
        return Err(Error::Usage(format!(
            "--grid {text}: needs a key and at least one value"
        )));
    }
    Ok(Axis {
        key: key.trim().to_string(),
        values,
    })
}

/// The number of runs of `grid`, when it is at most [`MAX_RUNS`].
fn runs_of(grid: &[(String, Vec<String>)]) -> Result<usize, String> {
    let mut product: usize = 1;
    for (_, values) in grid {
        product = product
            .checked_mul(values.len())
            .filter(|p| *p <= MAX_RUNS)
            .ok_or_else(|| {
                let sizes: Vec<String> = grid.iter().map(|(_, v)| v.len().to_string()).collect();
                format!(
                    "the grid has {} runs, more than the limit of {MAX_RUNS}",
                    sizes.join(" × ")
                )
            })?;
    }
    Ok(product)
}

/// Checks a grid before anything runs: at least one axis, each key once, and at most
/// [`MAX_RUNS`] runs. Returns the number of runs.
pub fn check_grid(grid: &[Axis]) -> Result<usize, Error> {
    if grid.is_empty() {
        return Err(Error::Usage(
            "--grid: give at least one key=v1,v2,... axis".into(),
        ));
    }
    for (i, axis) in grid.iter().enumerate() {
        if grid[..i].iter().any(|a| a.key == axis.key) {
            return Err(Error::Usage(format!(
                "--grid {}: the key is given twice; put every value in one --grid",
                axis.key
            )));
        }
    }
    let pairs: Vec<(String, Vec<String>)> = grid
        .iter()
        .map(|a| (a.key.clone(), a.values.clone()))
        .collect();
    runs_of(&pairs).map_err(|m| Error::Usage(format!("--grid: {m}")))
}

/// Parses `i/n` with `0 <= i < n <= MAX_RUNS`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), Error> {
    let bad = || {
        Error::Usage(format!(
            "--shard {text}: expected i/n with 0 <= i < n <= {MAX_RUNS}, e.g. 0/4"
        ))
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n || n > MAX_RUNS {
        return Err(bad());
    }
    Ok((i, n))
}

/// The grid values of run `index` (first axis slowest), `None` past the grid.
pub fn point(grid: &[(String, Vec<String>)], index: usize) -> Option<Vec<(String, String)>> {
    let mut rest = index;
    let mut out = Vec::with_capacity(grid.len());
    for (key, values) in grid.iter().rev() {
        if values.is_empty() {
            return None;
        }
        out.push((key.clone(), values[rest % values.len()].clone()));
        rest /= values.len();
    }
    out.reverse();
    (rest == 0).then_some(out)
}

/// Every combination of the axes, first axis slowest: `(run index, [(key, value)])`. The
/// grid must have been checked ([`check_grid`]).
pub fn combinations(grid: &[Axis]) -> Vec<(usize, Vec<(String, String)>)> {
    let pairs: Vec<(String, Vec<String>)> = grid
        .iter()
        .map(|a| (a.key.clone(), a.values.clone()))
        .collect();
    let runs = runs_of(&pairs).unwrap_or(0);
    (0..runs)
        .filter_map(|i| point(&pairs, i).map(|p| (i, p)))
        .collect()
}

/// One run of a sweep, as stored in `summary.json`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepRow {
    /// Index in the full grid (stable across shards).
    pub run: usize,
    /// The grid values of this run.
    pub values: BTreeMap<String, String>,
    pub diverged: bool,
    /// The worst joint's max|e| over the whole run, rad (m); `None` when it diverged.
    pub max_abs_error: Option<f64>,
    /// The worst joint's RMS e over the whole run; `None` when it diverged.
    pub rms_error: Option<f64>,
    /// The metrics, flattened.
    pub metrics: BTreeMap<String, f64>,
}

/// What a summary belongs to: `merge` joins only shards of one sweep.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepHeader {
    /// The scene file.
    pub scene: PathBuf,
    /// SHA-256 of everything the runs read: the scene text and the fixed overrides, and the
    /// content of every input file (the URDF and its meshes); paths left out, so shards made
    /// on machines with other folders still match.
    pub scene_hash: String,
    /// SHA-256 of each input file (the scene, the URDF, each mesh), by path.
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
    /// The version of tddob that ran the sweep.
    #[serde(default)]
    pub tool_version: String,
    /// The fixed overrides of every run.
    pub overrides: Vec<String>,
    /// The grid: `(key, values)` per axis, first axis slowest.
    pub grid: Vec<(String, Vec<String>)>,
    /// `[i, n]` for a shard, `None` for the whole grid.
    pub shard: Option<(usize, usize)>,
    /// True when Ctrl-C stopped the sweep: `runs` holds the runs that finished.
    pub interrupted: bool,
}

/// `summary.json`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    pub sweep: SweepHeader,
    pub runs: Vec<SweepRow>,
}

/// Options of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepOptions {
    pub scene: PathBuf,
    pub grid: Vec<Axis>,
    /// Fixed overrides applied to every run.
    pub overrides: Vec<String>,
    pub jobs: usize,
    pub shard: Option<(usize, usize)>,
    pub out: PathBuf,
}

fn run_one(
    options: &SweepOptions,
    dir: &Path,
    run: usize,
    values: &[(String, String)],
) -> Result<SweepRow, Error> {
    let mut overrides = options.overrides.clone();
    overrides.extend(values.iter().map(|(k, v)| format!("{k}={v}")));
    let run_options = RunOptions {
        overrides,
        out: dir.join(format!("run{run:05}")),
        recording: false,
        viewer: Viewer::None,
    };
    let metrics = run_scene_metrics(&options.scene, &run_options)?;
    Ok(SweepRow {
        run,
        values: values.iter().cloned().collect(),
        diverged: metrics.diverged,
        max_abs_error: (!metrics.diverged)
            .then(|| metrics.worst_joint("all", |w| w.max_abs_error))
            .flatten(),
        rms_error: (!metrics.diverged)
            .then(|| metrics.worst_joint("all", |w| w.rms_error))
            .flatten(),
        metrics: flatten(&metrics),
    })
}

/// Every input file of the sweep with its SHA-256, and every grid point checked before the
/// first run: each combination's scene is read and checked, and the plant is built for the
/// fixed overrides and for each value of each axis (the input files are those builds').
fn check_points(
    options: &SweepOptions,
    text: &str,
    runs: &[(usize, Vec<(String, String)>)],
) -> Result<BTreeMap<String, String>, Error> {
    let with = |values: &[(String, String)]| {
        let mut overrides = options.overrides.clone();
        overrides.extend(values.iter().map(|(k, v)| format!("{k}={v}")));
        overrides
    };
    let first: Vec<(String, String)> = options
        .grid
        .iter()
        .map(|a| (a.key.clone(), a.values[0].clone()))
        .collect();
    // A bad value names the grid point it is in.
    let at = |values: &[(String, String)], e: Error| match e {
        Error::Scene {
            file,
            field,
            message,
        } => {
            let point: Vec<String> = values.iter().map(|(k, v)| format!("{k}={v}")).collect();
            Error::Scene {
                file,
                field,
                message: format!("{message} (in the grid point {})", point.join(", ")),
            }
        }
        e => e,
    };
    let mut files = std::collections::BTreeSet::new();
    let mut build = |values: &[(String, String)]| -> Result<(), Error> {
        let loaded =
            crate::scene::parse(&options.scene, text, &with(values)).map_err(|e| at(values, e))?;
        let (_, plant) = crate::experiment::build(&loaded).map_err(|e| at(values, e))?;
        files.extend(tddob_lab::experiment::input_files(&loaded, plant.as_ref()));
        Ok(())
    };
    build(&first)?;
    for (k, axis) in options.grid.iter().enumerate() {
        for value in axis.values.iter().skip(1) {
            let mut values = first.clone();
            values[k].1 = value.clone();
            build(&values)?;
        }
    }
    for (_, values) in runs {
        if crate::experiment::INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(Error::Interrupted {
                scene: options.scene.clone(),
                time: 0.0,
            });
        }
        crate::scene::parse(&options.scene, text, &with(values)).map_err(|e| at(values, e))?;
    }
    let mut inputs = BTreeMap::new();
    for file in files {
        let bytes = read_input(&file)?;
        inputs.insert(file.display().to_string(), crate::scene::hash_bytes(&bytes));
    }
    Ok(inputs)
}

/// The bytes of an input file (bounded as the loaders bound it).
fn read_input(file: &Path) -> Result<Vec<u8>, Error> {
    use std::io::Read;
    if let Some(why) = crate::scene::not_a_file(file) {
        return Err(Error::io(file, why));
    }
    let limit: u64 = 1 << 30;
    let mut bytes = Vec::new();
    std::fs::File::open(file)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::io(file, format!("cannot read input: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(Error::io(file, "larger than the limit of 1 GiB"));
    }
    Ok(bytes)
}

/// The hash of a sweep: the scene text and overrides, and the contents of its input files
/// (sorted by digest, so paths do not count).
fn sweep_hash(text: &str, overrides: &[String], inputs: &BTreeMap<String, String>) -> String {
    let mut digests: Vec<&str> = inputs.values().map(String::as_str).collect();
    digests.sort_unstable();
    let mut all = crate::scene::hash(text, overrides);
    for d in digests {
        all.push('\n');
        all.push_str(d);
    }
    crate::scene::hash_bytes(all.as_bytes())
}

/// Runs the sweep (or its shard) and writes `summary.json` and `summary.csv` into `out` (a
/// staged folder: an older sweep there is replaced whole, never mixed with this one). Every
/// grid point is checked before the first run. Ctrl-C stops starting runs; the summary of
/// those that finished is written, marked interrupted.
pub fn run(options: &SweepOptions) -> Result<Vec<SweepRow>, Error> {
    check_grid(&options.grid)?;
    if let Some((i, n)) = options.shard {
        if n == 0 || i >= n || n > MAX_RUNS {
            return Err(Error::Usage(format!(
                "--shard {i}/{n}: expected i/n with 0 <= i < n <= {MAX_RUNS}"
            )));
        }
    }
    let text = crate::scene::read_file(&options.scene, crate::scene::MAX_SCENE_BYTES)
        .map_err(|e| Error::io(&options.scene, format!("cannot read scene: {e}")))?;
    let mut runs = combinations(&options.grid);
    if let Some((i, n)) = options.shard {
        runs.retain(|(index, _)| index % n == i);
    }
    let inputs = check_points(options, &text, &runs)?;
    let mut header = SweepHeader {
        scene: options.scene.clone(),
        scene_hash: sweep_hash(&text, &options.overrides, &inputs),
        inputs,
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        overrides: options.overrides.clone(),
        grid: options
            .grid
            .iter()
            .map(|a| (a.key.clone(), a.values.clone()))
            .collect(),
        shard: options.shard,
        interrupted: false,
    };
    let staged = crate::output::Staged::new(&options.out)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.clamp(1, crate::max_jobs()))
        .build()
        .map_err(|e| Error::Usage(format!("-j: {e}")))?;
    // indicatif draws to stderr only when it is a terminal.
    let progress = ProgressBar::new(runs.len() as u64);
    let results: Vec<Result<SweepRow, Error>> = pool.install(|| {
        runs.par_iter()
            .map(|(run, values)| {
                if crate::experiment::INTERRUPT.load(std::sync::atomic::Ordering::Relaxed) {
                    return Err(Error::Interrupted {
                        scene: options.scene.clone(),
                        time: 0.0,
                    });
                }
                let row = run_one(options, staged.path(), *run, values);
                progress.inc(1);
                row
            })
            .collect()
    });
    progress.finish_and_clear();
    let mut rows = Vec::new();
    let mut interrupt = None;
    for result in results {
        match result {
            Ok(row) => rows.push(row),
            Err(e @ Error::Interrupted { .. }) => interrupt = Some(e),
            Err(e) => return Err(staged.unstage(e)),
        }
    }
    header.interrupted = interrupt.is_some();
    publish(staged, header, &rows)?;
    match interrupt {
        Some(e) => Err(e),
        None => Ok(rows),
    }
}

/// Writes `summary.json` and `summary.csv` (one row per run, grid values then figures).
pub fn write_summary(out: &Path, summary: &Summary) -> Result<(), Error> {
    let rows = &summary.runs;
    let json_path = out.join(crate::output::SUMMARY_JSON);
    let json = serde_json::to_string_pretty(summary).expect("summary serialises");
    std::fs::write(&json_path, json + "\n").map_err(|e| Error::io(&json_path, e))?;
    let csv_path = out.join(crate::output::SUMMARY_CSV);
    let mut writer = csv::Writer::from_path(&csv_path).map_err(|e| Error::io(&csv_path, e))?;
    let keys: Vec<String> = rows
        .first()
        .map_or(Vec::new(), |r| r.values.keys().cloned().collect());
    let header = ["run".to_string()]
        .into_iter()
        .chain(keys.iter().cloned())
        .chain(["diverged", "max_abs_error", "rms_error"].map(String::from));
    writer
        .write_record(header)
        .map_err(|e| Error::io(&csv_path, e))?;
    for r in rows {
        let record = [r.run.to_string()]
            .into_iter()
            .chain(
                keys.iter()
                    .map(|k| r.values.get(k).cloned().unwrap_or_default()),
            )
            .chain([
                r.diverged.to_string(),
                r.max_abs_error.map_or_else(String::new, |v| v.to_string()),
                r.rms_error.map_or_else(String::new, |v| v.to_string()),
            ]);
        writer
            .write_record(record)
            .map_err(|e| Error::io(&csv_path, e))?;
    }
    writer.flush().map_err(|e| Error::io(&csv_path, e))
}

/// `path` made absolute and free of symbolic links as far as it exists.
fn real(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(parent), Some(name)) if !parent.as_os_str().is_empty() => real(parent).join(name),
        _ => std::env::current_dir().map_or_else(|_| path.to_path_buf(), |d| d.join(path)),
    }
}

/// Reads a `summary.json` (bounded, a regular file).
pub fn read_summary(path: &Path) -> Result<Summary, Error> {
    let text = crate::scene::read_file(path, MAX_SUMMARY_BYTES).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::io(path, format!("not a sweep summary: {e}")))
}

/// Why the headers `h` (of `path`) and `first` (of `first_path`) are not of one sweep.
fn other_sweep(h: &SweepHeader, first: &SweepHeader) -> Option<String> {
    if h.tool_version != first.tool_version {
        return Some(format!(
            "was made by tddob {}, not {}",
            or_unknown(&h.tool_version),
            or_unknown(&first.tool_version)
        ));
    }
    if h.scene_hash != first.scene_hash {
        let changed: Vec<&String> = h
            .inputs
            .iter()
            .filter(|(file, digest)| first.inputs.get(*file).is_some_and(|d| d != *digest))
            .map(|(file, _)| file)
            .collect();
        return Some(match changed.first() {
            Some(file) => {
                format!("its input {file} differs (the scene or a file it reads was edited)")
            }
            None => "its inputs differ (the scene, its overrides, its URDF or meshes)".into(),
        });
    }
    if h.overrides != first.overrides {
        return Some("its --set overrides differ".into());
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

/// Joins the `summary.json` of the shards of one sweep into one summary in `out`, ordered by
/// run. Shards of different sweeps (inputs, tool version, overrides, grid or shard count),
/// interrupted shards, a shard given twice, missing shards and summaries that are not whole
/// (a run missing, twice, off the grid or in another shard) are errors; `out` may not be one
/// of the shards.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<Vec<SweepRow>, Error> {
    if shards.is_empty() {
        return Err(Error::Usage("merge: name the shard folders".into()));
    }
    let target = real(out);
    for dir in shards {
        let shard = real(dir);
        if shard == target || shard.starts_with(&target) {
            return Err(Error::Usage(format!(
                "merge --out {}: is (or holds) the shard {}; merging would replace it: choose another --out",
                out.display(),
                dir.display()
            )));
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
        return Err(Error::io(
            first_path,
            "is a whole sweep, not a shard (--shard i/n)",
        ));
    };
    let grid = &first.sweep.grid;
    if grid.is_empty() || grid.iter().any(|(_, v)| v.is_empty()) {
        return Err(Error::io(
            first_path,
            "sweep.grid: has an axis without values",
        ));
    }
    let total = runs_of(grid).map_err(|m| Error::io(first_path, format!("sweep.grid: {m}")))?;
    let mut seen_shard = BTreeMap::new();
    let mut seen_run: Vec<bool> = vec![false; total];
    let mut rows = Vec::new();
    for (path, part) in &parts {
        let h = &part.sweep;
        let Some((i, n)) = h.shard else {
            return Err(Error::io(
                path,
                "is a whole sweep, not a shard (--shard i/n)",
            ));
        };
        if n == 0 || i >= n || n > MAX_RUNS {
            return Err(Error::io(
                path,
                format!("sweep.shard: [{i}, {n}] is not a shard i/n with 0 <= i < n <= {MAX_RUNS}"),
            ));
        }
        if let Some(why) = other_sweep(h, &first.sweep) {
            return Err(Error::io(
                path,
                format!(
                    "belongs to another sweep than {}: {why}",
                    first_path.display()
                ),
            ));
        }
        if h.interrupted {
            return Err(Error::io(path, "is an interrupted shard: run it again"));
        }
        if let Some(other) = seen_shard.insert(i, path.clone()) {
            return Err(Error::io(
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
                return Err(Error::io(
                    path,
                    format!("run {r}: not a run of the grid's {total}"),
                ));
            };
            if r % n != i {
                return Err(Error::io(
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
                return Err(Error::io(
                    path,
                    format!(
                        "run {r}: its grid values ({}) are not the grid's ({})",
                        show(&row.values),
                        show(&expected)
                    ),
                ));
            }
            if std::mem::replace(&mut seen_run[r], true) {
                return Err(Error::io(path, format!("run {r} appears twice")));
            }
            rows.push(row.clone());
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| !seen_shard.contains_key(i))
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Usage(format!(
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
        return Err(Error::Usage(format!(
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

/// Writes the summary into the staged sweep folder and puts the folder in place.
fn publish(
    staged: crate::output::Staged,
    sweep: SweepHeader,
    rows: &[SweepRow],
) -> Result<(), Error> {
    let summary = Summary {
        sweep,
        runs: rows.to_vec(),
    };
    write_summary(staged.path(), &summary).map_err(|e| staged.unstage(e))?;
    staged.commit().map(|_| ())
}

/// The best and worst runs by the worst joint's max|e| (diverged runs are worst).
pub fn report(rows: &[SweepRow]) -> String {
    let describe = |r: &SweepRow| {
        let values: Vec<String> = r.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
        match (r.max_abs_error, r.rms_error) {
            (Some(max), Some(rms)) => format!(
                "run {} ({}): max|e| {max:.3e}, RMS e {rms:.3e}",
                r.run,
                values.join(", ")
            ),
            _ => format!("run {} ({}): diverged", r.run, values.join(", ")),
        }
    };
    let key = |r: &SweepRow| r.max_abs_error.unwrap_or(f64::INFINITY);
    let best = rows.iter().min_by(|a, b| key(a).total_cmp(&key(b)));
    let worst = rows.iter().max_by(|a, b| key(a).total_cmp(&key(b)));
    let diverged = rows.iter().filter(|r| r.diverged).count();
    match (best, worst) {
        (Some(b), Some(w)) => format!(
            "{} runs, {diverged} diverged\nbest:  {}\nworst: {}\n",
            rows.len(),
            describe(b),
            describe(w)
        ),
        _ => "no runs\n".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_the_cartesian_product_first_axis_slowest() {
        let grid = [parse_axis("a=1,2").unwrap(), parse_axis("b=x,y,z").unwrap()];
        let runs = combinations(&grid);
        assert_eq!(runs.len(), 6);
        assert_eq!(
            runs[4].1,
            vec![
                ("a".to_string(), "2".to_string()),
                ("b".to_string(), "y".to_string())
            ]
        );
    }

    #[test]
    fn shards_are_checked() {
        assert_eq!(parse_shard("1/4").unwrap(), (1, 4));
        assert!(parse_shard("3/2").is_err());
        assert!(parse_shard("0/0").is_err());
        assert!(parse_shard("0/18446744073709551615").is_err());
        assert!(parse_shard("x").is_err());
        assert!(parse_axis("a=").is_err());
    }

    #[test]
    fn grid_values_split_only_at_top_level_commas() {
        let axis = parse_axis(
            "controller.q_filter={type=\"low-pass\", order=1, bandwidth=10},{type=\"identity\"}",
        )
        .unwrap();
        assert_eq!(
            axis.values,
            [
                "{type=\"low-pass\", order=1, bandwidth=10}",
                "{type=\"identity\"}"
            ]
        );
        assert_eq!(
            parse_axis("plant.gravity=[0,0,-9.81],[0,0,-1.62]")
                .unwrap()
                .values,
            ["[0,0,-9.81]", "[0,0,-1.62]"]
        );
        assert_eq!(
            parse_axis("name=\"a,b\",c").unwrap().values,
            ["\"a,b\"", "c"]
        );
        assert!(parse_axis("a={x=1").is_err());
        assert!(parse_axis("a=\"open").is_err());
    }

    #[test]
    fn a_huge_grid_is_refused_before_it_is_allocated() {
        let axis = |k: &str| Axis {
            key: k.into(),
            values: (0..1000).map(|v| v.to_string()).collect(),
        };
        let e = check_grid(&[axis("a"), axis("b"), axis("c")]).unwrap_err();
        assert!(e.to_string().contains("limit of 100000"), "{e}");
        assert_eq!(check_grid(&[axis("a"), axis("b")]).ok(), None);
        assert_eq!(check_grid(&[axis("a")]).ok(), Some(1000));
    }

    #[test]
    fn a_point_is_decoded_first_axis_slowest() {
        let grid = vec![
            ("a".to_string(), vec!["1".to_string(), "2".to_string()]),
            ("b".to_string(), vec!["x".into(), "y".into(), "z".into()]),
        ];
        assert_eq!(
            point(&grid, 4).unwrap(),
            [
                ("a".to_string(), "2".to_string()),
                ("b".to_string(), "y".to_string())
            ]
        );
        assert!(point(&grid, 6).is_none());
    }
}
