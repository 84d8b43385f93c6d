//! `tddob plot DIR`: static figures of a run, a comparison or a sweep folder, drawn from the
//! files the runs wrote (`trajectory.csv`, `metrics.json`, `summary.json`).

use std::path::{Path, PathBuf};

use crate::error::{Argument, Error, Text};
use crate::figures::{self, Figure, Series, SeriesLabelPosition};
use crate::metrics::Metrics;

mod sweep;
mod trajectory;

pub use sweep::Relation;
use sweep::{sweep_figure, SweepFigure};
use trajectory::{read_trajectory, Trajectory};

/// What to draw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlotOptions {
    /// Joints to draw; empty: every joint up to three, else the three with the largest RMS e.
    pub joints: Vec<String>,
    /// Time window `[start, end]`, s; `None`: the whole run.
    pub window: Option<(f64, f64)>,
    /// Output file (`.svg` or `.png`); `None`: `DIR/plot.svg` and `DIR/plot.png`.
    pub out: Option<PathBuf>,
    /// A sweep's metric against another instead of its default figure.
    pub relation: Option<Relation>,
}

/// The window `[START, END]` of `values` (none when empty), s: two finite times, the first
/// the earlier.
pub fn window(values: &[f64]) -> Result<Option<(f64, f64)>, Error> {
    match values {
        [] => Ok(None),
        [a, b] if a.is_finite() && b.is_finite() && a < b => Ok(Some((*a, *b))),
        [a, b] => Err(Error::argument(
            Argument::Window,
            None,
            format!("must be START,END with START < END, got {a},{b}"),
        )),
        _ => Err(Error::argument(Argument::Window, None, "give START,END")),
    }
}

/// The run's `metrics.json` (its title and events), or none when the folder holds none; one
/// that cannot be read or parsed (truncated) is an error naming it, never a figure without them.
fn read_metrics(dir: &Path) -> Result<Option<Metrics>, Error> {
    let path = dir.join(crate::output::METRICS);
    if std::fs::symlink_metadata(&path).is_err() {
        return Ok(None);
    }
    let text = tddob_model::files::read_file(&path, 64 << 20)
        .map_err(|e| Error::unread(&path, Some("cannot read a run's metrics"), e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::malformed(&path, "not a run's metrics.json", e))
}

/// The joints asked for (each must exist), or the default choice.
fn chosen_joints(
    trajectory: &Trajectory,
    asked: &[String],
    file: &Path,
) -> Result<Vec<String>, Error> {
    if !asked.is_empty() {
        for j in asked {
            if !trajectory.joints.contains(j) {
                return Err(Error::argument(
                    Argument::Joints,
                    None,
                    format!(
                        "unknown joint `{j}` in {}; its joints are {}",
                        file.display(),
                        trajectory.joints.join(", ")
                    ),
                ));
            }
        }
        return Ok(asked.to_vec());
    }
    let mut joints = trajectory.joints.clone();
    if joints.len() > 3 {
        joints.sort_by(|a, b| trajectory.rms_error(b).total_cmp(&trajectory.rms_error(a)));
        joints.truncate(3);
        joints.sort_by_key(|j| trajectory.joints.iter().position(|x| x == j));
    }
    Ok(joints)
}

/// The unit of a joint's position and torque in axis labels.
const POSITION: &str = "rad (m)";
const TORQUE: &str = "N·m (N)";

fn panel(title: String, y_label: &str, series: Vec<Series>, markers: &[(f64, String)]) -> Figure {
    Figure {
        title,
        x_label: "time (s)".into(),
        y_label: y_label.into(),
        log_x: false,
        log_y: false,
        legend: freest_corner(&series, false, false),
        series,
        markers: markers.to_vec(),
        notes: Vec::new(),
    }
}

/// The corner whose box (the outer 40 % × 40 % of the plot, in log10 on a log axis) holds the
/// fewest curve points: the legend goes there, so it hides as little as it can.
fn freest_corner(series: &[Series], log_x: bool, log_y: bool) -> SeriesLabelPosition {
    let axis = |v: f64, log: bool| if log { v.log10() } else { v };
    let points = || {
        series
            .iter()
            .flat_map(|s| s.x.iter().zip(&s.y))
            .map(|(x, y)| (axis(*x, log_x), axis(*y, log_y)))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
    };
    let (x0, x1, y0, y1) = points().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), (x, y)| (a.min(x), b.max(x), c.min(y), d.max(y)),
    );
    if !(x1 > x0 && y1 > y0) {
        return SeriesLabelPosition::UpperRight;
    }
    let count = |right: bool, upper: bool| {
        points()
            .filter(|(x, y)| {
                let fx = (x - x0) / (x1 - x0);
                let fy = (y - y0) / (y1 - y0);
                (if right { fx > 0.6 } else { fx < 0.4 })
                    && (if upper { fy > 0.6 } else { fy < 0.4 })
            })
            .count()
    };
    [
        (SeriesLabelPosition::UpperRight, count(true, true)),
        (SeriesLabelPosition::UpperLeft, count(false, true)),
        (SeriesLabelPosition::LowerRight, count(true, false)),
        (SeriesLabelPosition::LowerLeft, count(false, false)),
    ]
    .into_iter()
    .min_by_key(|(_, n)| *n)
    .map_or(SeriesLabelPosition::UpperRight, |(corner, _)| corner)
}

/// Most event lines a panel draws (a run's first ones): past a few hundred they are a grey
/// band, and each costs the figure memory.
const MAX_MARKERS: usize = 200;

fn markers(metrics: Option<&Metrics>, window: Option<(f64, f64)>) -> Vec<(f64, String)> {
    metrics
        .map(|m| {
            m.events
                .iter()
                .filter(|e| window.is_none_or(|(a, b)| e.time >= a && e.time <= b))
                .take(MAX_MARKERS)
                .map(|e| (e.time, e.text.chars().take(80).collect()))
                .collect()
        })
        .unwrap_or_default()
}

/// A run: per joint, r and y, the error e, and d̂ against d and τ_ext (the paper's figures).
fn run_panels(dir: &Path, options: &PlotOptions) -> Result<Vec<Figure>, Error> {
    let file = dir.join(crate::output::TRAJECTORY);
    let trajectory = read_trajectory(&file, options.window)?;
    let metrics = read_metrics(dir)?;
    let name = metrics
        .as_ref()
        .map_or_else(String::new, |m| format!("{} ({}): ", m.scene, m.variant));
    let marks = markers(metrics.as_ref(), options.window);
    let w = options.window;
    let mut panels = Vec::new();
    for joint in chosen_joints(&trajectory, &options.joints, &file)? {
        let line = |label: &str, column: &str, colour: usize| {
            let (t, v) = trajectory.series(&format!("{column}.{joint}"), w);
            Series::line(label, t, v, colour)
        };
        panels.push(panel(
            format!("{name}{joint}: reference r and output y"),
            POSITION,
            vec![line("r (q_ref)", "q_ref", 7), line("y (q)", "q", 0)],
            &marks,
        ));
        let (t, e) = trajectory.error(&joint, w);
        panels.push(panel(
            format!("{name}{joint}: tracking error e = r − y"),
            POSITION,
            vec![Series::line("e", t, e, 3)],
            &marks,
        ));
        panels.push(panel(
            format!("{name}{joint}: disturbance estimate"),
            TORQUE,
            vec![
                line("d = τ − m̂·q̈ (d_lumped)", "d_lumped", 7),
                line("d_hat (the DOB's estimate)", "d_hat", 1),
                line("τ_ext (true external)", "tau_ext", 2),
                line("τ_ext_hat (estimator)", "tau_ext_hat", 4),
            ],
            &marks,
        ));
    }
    Ok(panels)
}

/// The controller folders of a comparison (subfolders with a `trajectory.csv`), sorted.
fn controllers(dir: &Path) -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join(crate::output::TRAJECTORY).is_file())
        .filter_map(|p| Some((p.file_name()?.to_string_lossy().into_owned(), p)))
        .collect();
    out.sort();
    out
}

/// A comparison: per joint, every controller's e, τ and d̂ overlaid.
fn compare_panels(dir: &Path, options: &PlotOptions) -> Result<Vec<Figure>, Error> {
    let all = controllers(dir);
    let w = options.window;
    let (mut trajectories, mut runs, mut empty) = (Vec::new(), Vec::new(), Vec::new());
    for (name, path) in &all {
        let file = path.join(crate::output::TRAJECTORY);
        match read_trajectory(&file, w) {
            Ok(trajectory) => {
                trajectories.push((name.clone(), trajectory));
                runs.push(path.clone());
            }
            // A controller whose run ended before the window (it diverged) is left out,
            // named in the titles; the window must hold some controller's samples.
            Err(
                e @ Error::Argument {
                    argument: Argument::Window,
                    ..
                },
            ) if w.is_some() => empty.push((name.clone(), e)),
            Err(e) => return Err(e),
        }
    }
    let Some((_, first)) = trajectories.first() else {
        return Err(match empty.into_iter().next() {
            Some((_, e)) => e,
            None => Error::bad_input(dir, "no controller folders"),
        });
    };
    let joints = chosen_joints(
        first,
        &options.joints,
        &runs[0].join(crate::output::TRAJECTORY),
    )?;
    let absent = if empty.is_empty() {
        String::new()
    } else {
        let names: Vec<&str> = empty.iter().map(|(n, _)| n.as_str()).collect();
        format!(" (no sample in the window: {})", names.join(", "))
    };
    // Events of the scene (payloads), not of one controller (DOB on, detections).
    let marks: Vec<(f64, String)> = markers(read_metrics(&runs[0])?.as_ref(), w)
        .into_iter()
        .filter(|(_, text)| text.starts_with("payload"))
        .collect();
    let mut panels = Vec::new();
    for joint in &joints {
        let overlay = |column: Option<&str>| -> Vec<Series> {
            trajectories
                .iter()
                .enumerate()
                .map(|(k, (name, tr))| {
                    let (t, v) = match column {
                        Some(c) => tr.series(&format!("{c}.{joint}"), w),
                        None => tr.error(joint, w),
                    };
                    Series::line(name.as_str(), t, v, k)
                })
                .collect()
        };
        panels.push(panel(
            format!("{joint}: tracking error e, per controller{absent}"),
            POSITION,
            overlay(None),
            &marks,
        ));
        panels.push(panel(
            format!("{joint}: torque τ, per controller{absent}"),
            TORQUE,
            overlay(Some("tau")),
            &marks,
        ));
        panels.push(panel(
            format!("{joint}: disturbance estimate d_hat, per controller{absent}"),
            TORQUE,
            overlay(Some("d_hat")),
            &marks,
        ));
    }
    Ok(panels)
}

/// Draws the figure of `dir` (a run, comparison or sweep folder); returns the files written.
pub fn plot(dir: &Path, options: &PlotOptions) -> Result<Vec<PathBuf>, Error> {
    if let Some((a, b)) = options.window {
        window(&[a, b])?;
    }
    let defaults = ["plot.svg", "plot.png"];
    let targets = match &options.out {
        Some(path) => vec![path.clone()],
        // A file there that tddob did not write is never overwritten; each figure is listed
        // in its folder's marker (figures::render).
        None => defaults.iter().map(|n| dir.join(n)).collect(),
    };
    for t in &targets {
        figures::may_overwrite(t)?;
    }
    let draw = |panels: &[Figure]| -> Result<(), Error> {
        for t in &targets {
            figures::render(panels, t)?;
        }
        Ok(())
    };
    let sweep = dir.join(crate::output::SUMMARY_JSON).exists();
    if sweep && (!options.joints.is_empty() || options.window.is_some()) {
        return Err(Error::usage(
            Text::default()
                .and(Argument::Joints)
                .then("/")
                .and(Argument::Window)
                .then(format!(
                    ": {} is a sweep folder; they choose what to draw of a run or a comparison",
                    dir.display()
                )),
        ));
    }
    if sweep {
        match sweep_figure(dir, options.relation.as_ref())? {
            SweepFigure::Line(f) => draw(std::slice::from_ref(&f))?,
            SweepFigure::Map(m) => {
                for t in &targets {
                    figures::render_map(&m, t)?;
                }
            }
        }
    } else if options.relation.is_some() {
        return Err(Error::usage(
            Text::default()
                .and(Argument::X)
                .then("/")
                .and(Argument::Y)
                .then(format!(
                    ": {} is not a sweep folder (no summary.json); they plot a sweep's metrics",
                    dir.display()
                )),
        ));
    } else if dir.join(crate::output::TRAJECTORY).is_file() {
        draw(&run_panels(dir, options)?)?;
    } else if !controllers(dir).is_empty() {
        draw(&compare_panels(dir, options)?)?;
    } else {
        return Err(Error::bad_input(
            dir,
            "not a run, comparison or sweep folder (no trajectory.csv, controller folders or summary.json)",
        ));
    }
    Ok(targets)
}

/// The paper's four-plant figure from a `tddob paper` folder: per plant, the tracking error of
/// every variant from [`crate::paper::PAPER_FROM`] on (the step response has settled; DOB off, then on at the
/// switch-on), one panel each; diverged runs left out and named in the title. Writes
/// `out/figure.svg` and `out/figure.png`.
pub fn paper_figure(out: &Path, rows: &[crate::paper::PaperRow]) -> Result<Vec<PathBuf>, Error> {
    let mut plants: Vec<&str> = rows.iter().map(|r| r.plant.as_str()).collect();
    plants.dedup();
    let mut panels = Vec::new();
    for plant in plants {
        let mut series = Vec::new();
        let mut diverged = Vec::new();
        let mut marks = Vec::new();
        for (k, row) in rows.iter().filter(|r| r.plant == plant).enumerate() {
            let dir = out.join(plant).join(row.variant.label);
            if row.diverged {
                diverged.push(row.variant.label);
                continue;
            }
            let trajectory = read_trajectory(
                &dir.join(crate::output::TRAJECTORY),
                Some((crate::paper::PAPER_FROM, f64::INFINITY)),
            )?;
            let joint = trajectory.joints.first().cloned().unwrap_or_default();
            let (t, e) = trajectory.error(&joint, Some((crate::paper::PAPER_FROM, f64::INFINITY)));
            series.push(Series::line(
                format!("{} ({})", row.variant.label, row.variant.figure),
                t,
                e,
                k,
            ));
            if marks.is_empty() {
                marks = markers(read_metrics(&dir)?.as_ref(), None)
                    .into_iter()
                    .filter(|(_, text)| text.starts_with("DOB on"))
                    .map(|(t, _)| (t, "DOB on".to_string()))
                    .collect();
            }
        }
        let note = if diverged.is_empty() {
            String::new()
        } else {
            format!(" (diverged: {})", diverged.join(", "))
        };
        panels.push(panel(
            format!("{plant}: tracking error e, every variant{note}"),
            "e (m)",
            series,
            &marks,
        ));
    }
    let names = ["figure.svg", "figure.png"];
    let targets: Vec<PathBuf> = names.iter().map(|n| out.join(n)).collect();
    for t in &targets {
        figures::may_overwrite(t)?;
    }
    for t in &targets {
        figures::render(&panels, t)?;
    }
    Ok(targets)
}
