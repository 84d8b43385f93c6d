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

/// One axis of the grid: a dotted key and its values (as `--set` reads them).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

/// Parses `key=v1,v2,...`.
pub fn parse_axis(text: &str) -> Result<Axis, Error> {
    let (key, values) = text
        .split_once('=')
        .ok_or_else(|| Error::Usage(format!("--grid {text}: expected key=v1,v2,...")))?;
    let values: Vec<String> = values
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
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

/// Parses `i/n` with `0 <= i < n`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), Error> {
    let bad = || {
        Error::Usage(format!(
            "--shard {text}: expected i/n with 0 <= i < n, e.g. 0/4"
        ))
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Every combination of the axes, first axis slowest: `(run index, [(key, value)])`.
pub fn combinations(grid: &[Axis]) -> Vec<(usize, Vec<(String, String)>)> {
    let mut runs: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for axis in grid {
        runs = runs
            .into_iter()
            .flat_map(|prefix| {
                axis.values.iter().map(move |v| {
                    let mut run = prefix.clone();
                    run.push((axis.key.clone(), v.clone()));
                    run
                })
            })
            .collect();
    }
    runs.into_iter().enumerate().collect()
}

/// One run of a sweep, as stored in `summary.json`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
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
pub struct SweepHeader {
    /// The scene file.
    pub scene: PathBuf,
    /// SHA-256 of the scene text and the fixed overrides.
    pub scene_hash: String,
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

/// Runs the sweep (or its shard) and writes `summary.json` and `summary.csv` into `out` (a
/// staged folder: an older sweep there is replaced whole, never mixed with this one). Ctrl-C
/// stops starting runs; the summary of those that finished is written, marked interrupted.
pub fn run(options: &SweepOptions) -> Result<Vec<SweepRow>, Error> {
    if options.grid.is_empty() {
        return Err(Error::Usage(
            "--grid: give at least one key=v1,v2,... axis".into(),
        ));
    }
    for (i, axis) in options.grid.iter().enumerate() {
        if options.grid[..i].iter().any(|a| a.key == axis.key) {
            return Err(Error::Usage(format!(
                "--grid {}: the key is given twice; put every value in one --grid",
                axis.key
            )));
        }
    }
    let text = tddob_sim::robot::read_text(&options.scene, crate::scene::MAX_SCENE_BYTES)
        .map_err(|e| Error::io(&options.scene, format!("cannot read scene: {e}")))?;
    let mut header = SweepHeader {
        scene: options.scene.clone(),
        scene_hash: crate::scene::hash(&text, &options.overrides),
        overrides: options.overrides.clone(),
        grid: options
            .grid
            .iter()
            .map(|a| (a.key.clone(), a.values.clone()))
            .collect(),
        shard: options.shard,
        interrupted: false,
    };
    let mut runs = combinations(&options.grid);
    if let Some((i, n)) = options.shard {
        runs.retain(|(index, _)| index % n == i);
    }
    let staged = crate::output::Staged::new(&options.out)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.max(1))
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
            Err(e) => return Err(e),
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

/// Joins the `summary.json` of the shards of one sweep into one summary in `out`, ordered by
/// run. Shards of different sweeps (scene, overrides, grid or shard count), interrupted
/// shards, a shard given twice and missing shards are errors.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<Vec<SweepRow>, Error> {
    if shards.is_empty() {
        return Err(Error::Usage("merge: name the shard folders".into()));
    }
    let mut parts: Vec<(PathBuf, Summary)> = Vec::new();
    for dir in shards {
        let path = dir.join(crate::output::SUMMARY_JSON);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
        let part: Summary = serde_json::from_str(&text)
            .map_err(|e| Error::io(&path, format!("not a sweep summary: {e}")))?;
        parts.push((path, part));
    }
    let (first_path, first) = &parts[0];
    let Some((_, count)) = first.sweep.shard else {
        return Err(Error::io(
            first_path,
            "is a whole sweep, not a shard (--shard i/n)",
        ));
    };
    let mut seen = vec![false; count];
    let mut rows = Vec::new();
    for (path, part) in &parts {
        let h = &part.sweep;
        let same = h.scene_hash == first.sweep.scene_hash
            && h.overrides == first.sweep.overrides
            && h.grid == first.sweep.grid
            && h.shard.map(|s| s.1) == Some(count);
        if !same {
            return Err(Error::io(
                path,
                format!(
                    "belongs to another sweep than {} (scene, overrides, grid or shard count differ)",
                    first_path.display()
                ),
            ));
        }
        if h.interrupted {
            return Err(Error::io(path, "is an interrupted shard: run it again"));
        }
        let i = h.shard.map_or(0, |s| s.0);
        if std::mem::replace(&mut seen[i], true) {
            return Err(Error::io(path, format!("shard {i}/{count} is given twice")));
        }
        rows.extend(part.runs.iter().cloned());
    }
    let missing: Vec<String> = (0..count)
        .filter(|&i| !seen[i])
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Usage(format!(
            "merge: shards {} are missing",
            missing.join(", ")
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
    write_summary(staged.path(), &summary)?;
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
        assert!(parse_shard("x").is_err());
        assert!(parse_axis("a=").is_err());
    }
}
