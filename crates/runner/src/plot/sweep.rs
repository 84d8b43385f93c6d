//! The figures of a sweep folder (`summary.json`): by default the tracking error against one
//! axis, or a map over two; with `--x` and `--y`, one metric against another, a curve per
//! combination of the other axes (a trade-off such as torque noise against tracking error).

use std::path::Path;

use crate::error::{Argument, Error, Text};
use crate::figures::{Figure, Map, Series, SeriesLabelPosition};
use crate::sweep::{Summary, SweepRow};

use super::{freest_corner, POSITION};

/// True when the positive values of an axis grow geometrically (a log axis suits them).
fn geometric(values: &[f64]) -> bool {
    values.len() >= 3
        && values.iter().all(|v| *v > 0.0)
        && values.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            / values.iter().copied().fold(f64::INFINITY, f64::min)
            >= 20.0
}

pub(super) enum SweepFigure {
    Line(Figure),
    Map(Map),
}

/// A sweep: with `relation`, its y against its x; else one axis → the worst joint's max|e| and
/// RMS e against the parameter, diverged runs marked; two axes → a map of RMS e with the
/// diverged cells crossed.
pub(super) fn sweep_figure(dir: &Path, relation: Option<&Relation>) -> Result<SweepFigure, Error> {
    let path = dir.join(crate::output::SUMMARY_JSON);
    let summary: Summary = crate::sweep::read_summary(&path)?;
    if summary.runs.is_empty() {
        return Err(Error::bad_input(
            &path,
            "holds no runs: there is nothing to draw",
        ));
    }
    let scene = summary
        .sweep
        .scene
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    match relation {
        Some(r) => relation_figure(&summary, r, &scene).map(SweepFigure::Line),
        None => default_figure(&summary, &scene, &path),
    }
}

/// One metric (or grid axis) against another: `tddob plot SWEEP --x KEY --y KEY`.
#[derive(Clone, Debug, PartialEq)]
pub struct Relation {
    /// A key of the runs' flattened metrics in `summary.json`
    /// (`joints.y.windows.settled.sensor_noise.torque_rms`), a unique dotted suffix of one
    /// (`settled.sensor_noise.torque_rms`), or a grid axis.
    pub x: String,
    pub y: String,
    /// The grid axis each curve runs along (its points labelled with its values on the first
    /// curve); `None`: the grid's last axis.
    pub along: Option<String>,
}

/// What a `--x`/`--y` key names.
#[derive(Clone, Debug, PartialEq)]
enum Quantity {
    Axis(String),
    Metric(String),
}

impl Quantity {
    fn of(&self, run: &SweepRow) -> Option<f64> {
        match self {
            Quantity::Axis(k) => run.values.get(k)?.parse().ok(),
            Quantity::Metric(k) => run.metrics.get(k).copied(),
        }
        .filter(|v: &f64| v.is_finite())
    }

    fn name(&self) -> &str {
        match self {
            Quantity::Axis(k) | Quantity::Metric(k) => k,
        }
    }
}

/// Resolves the key `key` given to `argument` against the sweep's axes and its runs'
/// metrics.
fn quantity(summary: &Summary, argument: Argument, key: &str) -> Result<Quantity, Error> {
    let bad = |problem: Text| Error::argument(argument, None, problem);
    if let Some((_, values)) = summary.sweep.grid.iter().find(|(k, _)| k == key) {
        if let Some(v) = values.iter().find(|v| v.parse::<f64>().is_err()) {
            return Err(bad(Text::from(format!(
                "the axis {key} is not numeric (it has the value {v}); use it as "
            ))
            .and(Argument::Along)));
        }
        return Ok(Quantity::Axis(key.to_string()));
    }
    let keys: std::collections::BTreeSet<&String> =
        summary.runs.iter().flat_map(|r| r.metrics.keys()).collect();

    if keys.contains(&key.to_string()) {
        return Ok(Quantity::Metric(key.to_string()));
    }
    let suffix = format!(".{key}");
    let matches: Vec<&&String> = keys.iter().filter(|k| k.ends_with(&suffix)).collect();
    match matches.as_slice() {
        [one] => Ok(Quantity::Metric((**one).clone())),
        [] => {
            let diverged = summary.runs.iter().filter(|r| r.diverged).count();
            Err(bad(format!(
                "`{key}` is neither a grid axis nor a metric of the sweep's runs (keys as in summary.json's runs, e.g. `{}`){}",
                keys.iter().next().map_or("", |k| k.as_str()),
                if diverged > 0 {
                    format!("; {diverged} of its {} runs diverged, and a diverged run's figures are null", summary.runs.len())
                } else {
                    String::new()
                }
            ).into()))
        }
        many => Err(bad(format!(
            "`{key}` matches {} metrics ({}{}): give more of the key",
            many.len(),
            many.iter()
                .take(3)
                .map(|k| k.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            if many.len() > 3 { ", …" } else { "" }
        )
        .into())),
    }
}

/// The last segment of a dotted key, for legends: `sensors.encoder_resolution` →
/// `encoder_resolution`.
fn short(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// `--x` against `--y` over the runs that did not diverge: one curve per combination of the
/// other axes' values, through the `along` axis' values in grid order.
fn relation_figure(summary: &Summary, relation: &Relation, scene: &str) -> Result<Figure, Error> {
    let x = quantity(summary, Argument::X, &relation.x)?;
    let y = quantity(summary, Argument::Y, &relation.y)?;
    let grid = &summary.sweep.grid;
    let along = match &relation.along {
        Some(a) => grid.iter().position(|(k, _)| k == a).ok_or_else(|| {
            Error::argument(
                Argument::Along,
                None,
                format!(
                    "`{a}` is not an axis of the sweep (its axes: {})",
                    grid.iter()
                        .map(|(k, _)| k.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })?,
        None => grid.len().saturating_sub(1),
    };
    // Each run's index on every axis; the curves are the combinations of the other axes.
    let index = |run: &SweepRow| -> Option<Vec<usize>> {
        grid.iter()
            .map(|(k, values)| values.iter().position(|v| run.values.get(k) == Some(v)))
            .collect()
    };
    let mut curves: std::collections::BTreeMap<Vec<usize>, Vec<(usize, f64, f64)>> =
        Default::default();
    let mut left_out = 0;
    for run in &summary.runs {
        let (Some(at), false) = (index(run), run.diverged) else {
            left_out += 1;
            continue;
        };
        let (Some(xv), Some(yv)) = (x.of(run), y.of(run)) else {
            left_out += 1;
            continue;
        };
        let mut others = at.clone();
        let position = others.get(along).copied().unwrap_or(0);
        if !others.is_empty() {
            others.remove(along);
        }
        curves.entry(others).or_default().push((position, xv, yv));
    }
    if curves.is_empty() {
        return Err(Error::usage(format!(
            "no run of the sweep has both {} and {} (diverged runs are left out)",
            x.name(),
            y.name()
        )));
    }
    let other_axes: Vec<usize> = (0..grid.len()).filter(|a| *a != along).collect();
    let label = |others: &[usize]| -> String {
        other_axes
            .iter()
            .zip(others)
            .map(|(a, v)| format!("{} = {}", short(&grid[*a].0), grid[*a].1[*v]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut series = Vec::new();
    let mut notes = Vec::new();
    for (k, (others, mut points)) in curves.into_iter().enumerate() {
        points.sort_by_key(|p| p.0);
        if k == 0 {
            if let Some((axis, values)) = grid.get(along) {
                notes.extend(
                    points
                        .iter()
                        .map(|(i, px, py)| (*px, *py, format!("{} = {}", short(axis), values[*i]))),
                );
            }
        }
        series.push(Series {
            label: label(&others),
            x: points.iter().map(|p| p.1).collect(),
            y: points.iter().map(|p| p.2).collect(),
            // Colour by the first other axis, dashes by the second.
            colour: others.first().copied().unwrap_or(k),
            dashed: others.get(1).is_some_and(|v| v % 2 == 1),
            points: points.len() == 1,
        });
    }
    let xs: Vec<f64> = series.iter().flat_map(|s| s.x.iter().copied()).collect();
    let ys: Vec<f64> = series.iter().flat_map(|s| s.y.iter().copied()).collect();
    let along_name = grid.get(along).map_or("", |(k, _)| k.as_str());
    let (log_x, log_y) = (geometric(&xs), geometric(&ys));
    Ok(Figure {
        title: format!(
            "{scene}: {} against {}, along {along_name}{}",
            short(y.name()),
            short(x.name()),
            if left_out > 0 {
                format!(" ({left_out} runs left out)")
            } else {
                String::new()
            }
        ),
        x_label: x.name().to_string(),
        y_label: y.name().to_string(),
        log_x,
        log_y,
        legend: freest_corner(&with_notes(&series, &notes), log_x, log_y),
        series,
        markers: Vec::new(),
        notes,
    })
}

/// `series` with the notes' points as a curve of their own, three times over: the legend is
/// to hide text even less than it hides curves.
fn with_notes(series: &[Series], notes: &[(f64, f64, String)]) -> Vec<Series> {
    let (x, y): (Vec<f64>, Vec<f64>) = notes.iter().map(|(x, y, _)| (*x, *y)).unzip();
    let mut all = series.to_vec();
    all.extend(std::iter::repeat_n(Series::line("", x, y, 0), 3));
    all
}

/// The figure of a sweep without `--x`/`--y`.
fn default_figure(summary: &Summary, scene: &str, path: &Path) -> Result<SweepFigure, Error> {
    let grid = &summary.sweep.grid;
    let number = |s: &str| s.parse::<f64>().ok();
    match grid.as_slice() {
        [(key, values)] => {
            let xs: Vec<f64> = values.iter().filter_map(|v| number(v)).collect();
            if xs.len() != values.len() {
                return Err(Error::bad_input(
                    path,
                    format!("the axis {key} is not numeric; plot draws numeric axes"),
                ));
            }
            let mut runs: Vec<_> = summary.runs.iter().collect();
            runs.sort_by(|a, b| {
                let x = |r: &&SweepRow| r.values.get(key).and_then(|v| number(v)).unwrap_or(0.0);
                x(a).total_cmp(&x(b))
            });
            let x_of = |r: &SweepRow| r.values.get(key).and_then(|v| number(v));
            let stable: Vec<_> = runs.iter().filter(|r| !r.diverged).collect();
            let line = |label: &str, f: fn(&SweepRow) -> Option<f64>, colour| {
                let (x, y): (Vec<f64>, Vec<f64>) = stable
                    .iter()
                    .filter_map(|r| Some((x_of(r)?, f(r)?)))
                    .unzip();
                Series::line(label, x, y, colour)
            };
            let top = stable
                .iter()
                .filter_map(|r| r.max_abs_error)
                .fold(f64::MIN_POSITIVE, f64::max);
            let diverged: Vec<f64> = runs
                .iter()
                .filter(|r| r.diverged)
                .filter_map(|r| x_of(r))
                .collect();
            let mut series = vec![
                line("max |e| (worst joint)", |r| r.max_abs_error, 3),
                line("RMS e (worst joint)", |r| r.rms_error, 0),
            ];
            if !diverged.is_empty() {
                series.push(Series {
                    label: "diverged".into(),
                    y: vec![top; diverged.len()],
                    x: diverged,
                    dashed: false,
                    colour: 7,
                    points: true,
                });
            }
            Ok(SweepFigure::Line(Figure {
                title: format!("{scene}: tracking error against {key}"),
                x_label: key.clone(),
                y_label: format!("error, {POSITION}"),
                log_x: geometric(&xs),
                log_y: true,
                series,
                legend: SeriesLabelPosition::UpperLeft,
                markers: Vec::new(),
                notes: Vec::new(),
            }))
        }
        [(kx, vx), (ky, vy)] => {
            // Each run by its cell, the first of a cell kept: one lookup per cell.
            let mut cells: std::collections::HashMap<(&str, &str), &SweepRow> = Default::default();
            for r in &summary.runs {
                if let (Some(x), Some(y)) = (r.values.get(kx), r.values.get(ky)) {
                    cells.entry((x.as_str(), y.as_str())).or_insert(r);
                }
            }
            let cell = |x: &str, y: &str| {
                cells
                    .get(&(x, y))
                    .and_then(|r| (!r.diverged).then_some(r.rms_error).flatten())
            };
            Ok(SweepFigure::Map(Map {
                title: format!("{scene}: RMS e (× diverged)"),
                x_label: kx.clone(),
                y_label: ky.clone(),
                x: vx.clone(),
                y: vy.clone(),
                values: vx
                    .iter()
                    .map(|x| vy.iter().map(|y| cell(x, y)).collect())
                    .collect(),
                value_label: "RMS e (worst joint)".into(),
            }))
        }
        _ => Err(Error::bad_input(
            path,
            Text::from(format!(
                "plot draws sweeps over one or two axes, this one has {} (or give ",
                grid.len()
            ))
            .and(Argument::X)
            .then(" and ")
            .and(Argument::Y)
            .then(")"),
        )),
    }
}
