//! `summary.json` and `summary.csv`: the header that says which sweep a summary belongs to,
//! one row per run, and their writing and reading.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Largest `summary.json` read, bytes.
pub const MAX_SUMMARY_BYTES: u64 = 256 << 20;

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
