//! `tddob sweep` and `tddob merge`: a scene over a grid of overrides, in parallel, one summary
//! row per run; `--shard i/n` runs a deterministic slice so a job array can split a sweep.
//!
//! The grid and `--shard` are in `grid.rs`, `summary.json` and `summary.csv` in `summary.rs`,
//! the joining of shards in `merge.rs`; running the runs and reporting on them are here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use rayon::prelude::*;

use crate::check::flatten;
use crate::error::{Argument, Error, Text};
use crate::recording::Viewer;
use crate::{run_scene_metrics, RunOptions};

mod grid;
mod merge;
mod summary;

pub use grid::{
    axes, check_grid, combinations, parse_axis, parse_shard, point, Axis, TooManyRuns, Unbalanced,
    MAX_RUNS,
};
pub use merge::merge;
use summary::publish;
pub use summary::{
    read_summary, row_bytes_bound, write_summary, Summary, SweepHeader, SweepRow, MAX_SUMMARY_BYTES,
};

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
    /// Stops the sweep: no further run starts, the running ones stop at their next sample.
    pub stop: crate::StopToken,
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
        stop: options.stop.clone(),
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

/// What the builds of a sweep's grid points found: its input files with their SHA-256, and
/// the most bytes a row of its summary may take, with the largest run's windows and joints.
struct Checked {
    inputs: BTreeMap<String, String>,
    row: summary::SummaryTooLarge,
}

/// Every input file of the sweep with its SHA-256, and every grid point checked before the
/// first run: each combination's scene is read and checked, and the plant is built for the
/// fixed overrides and for each value of each axis (the input files are those builds', the
/// size of a summary row the largest of theirs).
fn check_points(
    options: &SweepOptions,
    text: &str,
    runs: &[(usize, Vec<(String, String)>)],
) -> Result<Checked, Error> {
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
    let at = |values: &[(String, String)], e: tddob_lab::Error| match e {
        e @ tddob_lab::Error::Scene { .. } => Error::GridPoint {
            point: values.to_vec(),
            fixed: options.overrides.len(),
            error: e,
        },
        e => Error::Lab(e),
    };
    let mut files = std::collections::BTreeSet::new();
    // Each axis with its longest value: the widest grid values a row can hold.
    let widest: Vec<(String, String)> = options
        .grid
        .iter()
        .map(|a| {
            let longest = a.values.iter().max_by_key(|v| v.len());
            (a.key.clone(), longest.cloned().unwrap_or_default())
        })
        .collect();
    let mut row = summary::SummaryTooLarge {
        runs: 0,
        row: 0,
        windows: 0,
        joints: 0,
    };
    let mut build = |values: &[(String, String)]| -> Result<(), Error> {
        let loaded =
            crate::scene::parse(&options.scene, text, &with(values)).map_err(|e| at(values, e))?;
        let (experiment, plant) = crate::experiment::build(&loaded).map_err(|e| at(values, e))?;
        files.extend(tddob_lab::experiment::input_files(&loaded, plant.as_ref()));
        let windows: Vec<String> = experiment.windows.iter().map(|w| w.0.clone()).collect();
        let bytes = summary::row_bytes_bound(&experiment.joints, &windows, &widest);
        if bytes > row.row {
            (row.row, row.windows, row.joints) = (bytes, windows.len(), experiment.joints.len());
        }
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
        if options.stop.is_stopped() {
            return Err(Error::InterruptedEarly {
                scene: options.scene.clone(),
            });
        }
        crate::scene::parse(&options.scene, text, &with(values)).map_err(|e| at(values, e))?;
    }
    let mut inputs = BTreeMap::new();
    for file in files {
        let bytes = read_input(&file)?;
        inputs.insert(file.display().to_string(), crate::scene::hash_bytes(&bytes));
    }
    Ok(Checked { inputs, row })
}

/// The bytes of an input file (bounded as the loaders bound it).
fn read_input(file: &Path) -> Result<Vec<u8>, Error> {
    use std::io::Read;
    if let Some(why) = tddob_model::files::not_a_file(file) {
        return Err(Error::unread(file, None, why.into()));
    }
    let limit: u64 = 1 << 30;
    let mut bytes = Vec::new();
    std::fs::File::open(file)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::unread(file, Some("cannot read input"), e.into()))?;
    if bytes.len() as u64 > limit {
        return Err(Error::bad_input(file, "larger than the limit of 1 GiB"));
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
    if let Some((set, key)) = grid::overridden_axis(&options.overrides, &options.grid) {
        return Err(Error::argument(
            Argument::Set,
            Some(set.to_string()),
            Text::from(format!(
                "sets `{key}`, or a table of it or in it, which is also an axis of "
            ))
            .and(Argument::Grid)
            .then("; give it once"),
        ));
    }
    if let Some((i, n)) = options.shard {
        if n == 0 || i >= n || n > MAX_RUNS {
            return Err(Error::argument(
                Argument::Shard,
                Some(format!("{i}/{n}")),
                format!("expected i/n with 0 <= i < n <= {MAX_RUNS}"),
            ));
        }
    }
    let text = tddob_model::files::read_file(&options.scene, crate::scene::MAX_SCENE_BYTES)
        .map_err(|source| tddob_lab::Error::Read {
            file: options.scene.clone(),
            source,
        })?;
    let mut runs = combinations(&options.grid);
    let grid_runs = runs.len() as u64;
    if let Some((i, n)) = options.shard {
        runs.retain(|(index, _)| index % n == i);
    }
    let Checked { inputs, mut row } = check_points(options, &text, &runs)?;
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
    // The whole grid's: the shards' merged summary must be readable too.
    row.runs = grid_runs;
    let header_bytes = serde_json::to_string_pretty(&header).map_or(0, |j| j.len() as u64);
    if header_bytes.saturating_add(row.runs.saturating_mul(row.row)) > MAX_SUMMARY_BYTES {
        return Err(Error::argument(Argument::Grid, None, row.to_string()));
    }
    let staged = crate::output::Staged::new(&options.out)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.clamp(1, crate::max_jobs()))
        .build()
        .map_err(|e| Error::argument(Argument::Jobs, None, e.to_string()))?;
    // indicatif draws to stderr only when it is a terminal.
    let progress = ProgressBar::new(runs.len() as u64);
    let results: Vec<Result<SweepRow, Error>> = pool.install(|| {
        runs.par_iter()
            .map(|(run, values)| {
                if options.stop.is_stopped() {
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
    let total = runs.len();
    publish(staged, header, &rows)?;
    match interrupt {
        Some(Error::Interrupted { scene, .. }) => Err(Error::InterruptedSweep {
            scene,
            finished: rows.len(),
            runs: total,
        }),
        Some(e) => Err(e),
        None => Ok(rows),
    }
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
