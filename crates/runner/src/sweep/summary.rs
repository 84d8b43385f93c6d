//! `summary.json` and `summary.csv`: the header that says which sweep a summary belongs to,
//! one row per run, and their writing and reading.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Largest `summary.json`, bytes: the one bound of the sweep that writes it (refused before
/// the first run when its runs × windows could pass it, and never written past it) and of
/// `plot` and `merge` that read it.
pub const MAX_SUMMARY_BYTES: u64 = 256 << 20;

/// Metrics of one joint in one window of a summary row (`start`, `end`, `samples`,
/// `rms_error`, `max_abs_error`, `sensor_noise.torque_rms`, `sensor_noise.error_rms`).
const WINDOW_KEYS: u64 = 7;
/// Metrics of one joint outside its windows (peaks, fractions, estimation errors, the
/// predicted noise), at most.
const JOINT_KEYS: u64 = 16;
/// Bytes of one pretty-printed metric line beyond its joint's and window's names: indent,
/// quotes, the longest fixed part of a key (`joints..windows..sensor_noise.torque_rms`), the
/// longest f64 (24 characters) and punctuation.
const LINE_BYTES: u64 = 80;
/// Bytes of a row's metrics that name no joint (the run's figures, its prediction and
/// estimator), at most.
const ROW_BYTES: u64 = 4 << 10;

/// The most bytes one row of `summary.json` takes for a run of `joints` with metric `windows`
/// and grid `values` (key, value): every metric line, its names escaped as JSON escapes them.
pub fn row_bytes_bound(joints: &[String], windows: &[String], values: &[(String, String)]) -> u64 {
    let len = |s: &str| serde_json::to_string(s).map_or(6 * s.len() as u64, |j| j.len() as u64);
    let window_names: u64 = windows.iter().map(|w| len(w)).sum();
    let count = windows.len() as u64;
    let per_joint = |j: &str| {
        let j = len(j);
        // Each window's metrics, a contact wrench's error per window, and the joint's own.
        WINDOW_KEYS * (count * (j + LINE_BYTES) + window_names)
            + count * (j + LINE_BYTES)
            + window_names
            + JOINT_KEYS * (j + LINE_BYTES)
    };
    let grid: u64 = values
        .iter()
        .map(|(k, v)| 2 * (len(k) + LINE_BYTES) + len(v))
        .sum();
    ROW_BYTES + grid + joints.iter().map(|j| per_joint(j)).sum::<u64>()
}

/// A summary that could pass [`MAX_SUMMARY_BYTES`]: its runs and the bytes a row may take.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "the summary of {runs} runs × up to {row} bytes a run ({windows} metric windows of {joints} joints) could reach {} MiB, more than the limit of {} MiB that plot and merge read; use fewer runs or metrics.windows",
    .runs.saturating_mul(*.row) >> 20, MAX_SUMMARY_BYTES >> 20
)]
pub struct SummaryTooLarge {
    pub runs: u64,
    pub row: u64,
    pub windows: usize,
    pub joints: usize,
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

/// Writes `summary.json` and `summary.csv` (one row per run, grid values then figures).
pub fn write_summary(out: &Path, summary: &Summary) -> Result<(), Error> {
    let rows = &summary.runs;
    let json_path = out.join(crate::output::SUMMARY_JSON);
    let json = serde_json::to_string_pretty(summary).expect("summary serialises");
    if json.len() as u64 + 1 > MAX_SUMMARY_BYTES {
        // The bound above is checked before the runs; this one keeps it whatever slipped past.
        return Err(Error::bad_input(
            &json_path,
            format!(
                "the summary takes {} MiB, more than the limit of {} MiB that plot and merge read",
                json.len() >> 20,
                MAX_SUMMARY_BYTES >> 20
            ),
        ));
    }
    std::fs::write(&json_path, json + "\n").map_err(|e| Error::output_io(&json_path, None, e))?;
    let csv_path = out.join(crate::output::SUMMARY_CSV);
    let failed = |e: csv::Error| Error::output_io(&csv_path, None, e.into());
    let mut writer = csv::Writer::from_path(&csv_path).map_err(failed)?;
    let keys: Vec<String> = rows
        .first()
        .map_or(Vec::new(), |r| r.values.keys().cloned().collect());
    let header = ["run".to_string()]
        .into_iter()
        .chain(keys.iter().cloned())
        .chain(["diverged", "max_abs_error", "rms_error"].map(String::from));
    writer.write_record(header).map_err(failed)?;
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
        writer.write_record(record).map_err(failed)?;
    }
    writer
        .flush()
        .map_err(|e| Error::output_io(&csv_path, None, e))
}

/// Reads a `summary.json` (bounded, a regular file).
pub fn read_summary(path: &Path) -> Result<Summary, Error> {
    let text = tddob_model::files::read_file(path, MAX_SUMMARY_BYTES)
        .map_err(|e| Error::unread(path, None, e))?;
    let summary: Summary = serde_json::from_str(&text)
        .map_err(|e| Error::malformed(path, "not a sweep summary", e))?;
    // What `tddob sweep` would have refused to run, it does not read either.
    let grid = &summary.sweep.grid;
    if let Some(key) = super::grid::repeated_key(grid.iter().map(|(k, _)| k.as_str())) {
        return Err(Error::bad_input(
            path,
            format!("not a sweep summary: the grid names the axis {key} twice"),
        ));
    }
    let runs =
        super::grid::runs_of(grid).map_err(|m| Error::malformed(path, "not a sweep summary", m))?;
    if summary.runs.len() > runs {
        return Err(Error::bad_input(
            path,
            format!(
                "not a sweep summary: it holds {} runs, more than its grid's {runs}",
                summary.runs.len()
            ),
        ));
    }
    Ok(summary)
}

/// Writes the summary into the staged sweep folder and puts the folder in place.
pub(super) fn publish(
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
