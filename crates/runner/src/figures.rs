//! Static figures, SVG and PNG, drawn with plotters. Text is set in DejaVu Sans, embedded
//! (`assets/DejaVuSans.ttf`, licence beside it), so a figure looks the same on every machine
//! and needs no system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
pub use plotters::prelude::SeriesLabelPosition;
use plotters::prelude::*;

use crate::error::{Argument, Cause, Error, Problem};

/// One curve; an empty label keeps it out of the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Dashed (e.g. the paper's continuous formula beside the sampled loop).
    pub dashed: bool,
    /// Index into the palette; curves that belong together share it.
    pub colour: usize,
    /// Drawn as points, not a line (e.g. diverged runs of a sweep).
    pub points: bool,
}

impl Series {
    /// A solid line.
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>, colour: usize) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            dashed: false,
            colour,
            points: false,
        }
    }
}

/// A figure with one panel.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
    /// Where the legend sits: a corner the curves leave free.
    pub legend: SeriesLabelPosition,
    /// Vertical dashed lines at these x with their labels (events: DOB on, payload, contact).
    pub markers: Vec<(f64, String)>,
    /// Text beside data points `(x, y, text)`: the parameter of each point of a trade-off curve.
    pub notes: Vec<(f64, f64, String)>,
}

/// A map of a value over two grid axes (a two-axis sweep): one cell per grid point, coloured
/// by `log10(value)`; `None` cells (diverged runs) are hatched grey.
#[derive(Clone, Debug)]
pub struct Map {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The grid values of each axis, as written in the sweep.
    pub x: Vec<String>,
    pub y: Vec<String>,
    /// `values[i][j]` at `x[i]`, `y[j]`.
    pub values: Vec<Vec<Option<f64>>>,
    pub value_label: String,
}

/// Pixels of every figure.
pub const SIZE: (u32, u32) = (960, 600);

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn register_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans.ttf");
        // The font is ours and valid; a failure would only lose the text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

fn figure_error(path: &Path, e: impl Into<Cause>) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        problem: Problem::Failed {
            doing: "cannot draw figure",
            source: e.into(),
        },
    }
}

/// A tick label in four significant digits and `extra` more: `0.001`, `2.5`, `1.2e-5`.
fn tick(v: f64, extra: usize) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs();
    if !(1e-3..1e5).contains(&magnitude) {
        return format!("{v:.*e}", 1 + extra);
    }
    let text = format!(
        "{:.*}",
        (3 + extra as i32 - magnitude.log10().floor() as i32).max(0) as usize,
        v
    );
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// The digits a linear axis over `(lo, hi)` needs beyond four for its ticks to differ (a
/// narrow range far from 0: [0.001478, 0.001482] needs two more).
fn extra_digits((lo, hi): (f64, f64), log: bool) -> usize {
    let ratio = lo.abs().max(hi.abs()) / (hi - lo);
    if log || !(ratio.is_finite() && ratio > 1.0) {
        return 0;
    }
    (ratio.log10().ceil() as usize).saturating_sub(1).min(10)
}

/// Largest magnitude an axis spans, and the widest ratio of a log axis: past them plotters'
/// tick search does not end.
const AXIS_LIMIT: f64 = 1e150;

/// The range of the finite (and, on a log axis, positive) values, padded a little, within
/// ±[`AXIS_LIMIT`] (a log axis over at most that ratio, down from its top).
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .map(|v| v.clamp(-AXIS_LIMIT, AXIS_LIMIT))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return if log { (1e-3, 1.0) } else { (0.0, 1.0) };
    }
    if log {
        let lo = lo.max(hi / AXIS_LIMIT).max(1.0 / AXIS_LIMIT);
        (lo / 1.5, hi * 1.5)
    } else if hi - lo < 1e-300 {
        (lo - 1.0, hi + 1.0)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &Figure) -> Result<(), Cause>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let mut x = range(
        figure.series.iter().flat_map(|s| s.x.iter().copied()),
        figure.log_x,
    );
    // Room on the right for the notes' text.
    if !figure.notes.is_empty() {
        x.1 = if figure.log_x {
            x.1 * 4.0
        } else {
            x.1 + 0.15 * (x.1 - x.0)
        };
    }
    let y = range(
        figure.series.iter().flat_map(|s| s.y.iter().copied()),
        figure.log_y,
    );
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(&figure.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80);
    macro_rules! plot {
        ($chart:expr) => {{
            let mut chart = $chart?;
            chart
                .configure_mesh()
                .x_desc(&figure.x_label)
                .y_desc(&figure.y_label)
                .x_labels(if figure.log_x { 6 } else { 10 })
                .y_labels(8)
                .x_label_formatter(&|v| tick(*v, extra_digits(x, figure.log_x)))
                .y_label_formatter(&|v| tick(*v, extra_digits(y, figure.log_y)))
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()?;
            for s in &figure.series {
                let colour = PALETTE[s.colour % PALETTE.len()];
                let points: Vec<(f64, f64)> =
                    s.x.iter()
                        .copied()
                        .zip(s.y.iter().copied())
                        .filter(|(a, b)| a.is_finite() && b.is_finite())
                        .filter(|(a, b)| (!figure.log_x || *a > 0.0) && (!figure.log_y || *b > 0.0))
                        // Past the axis (it is bounded, see `range`) a point sits on its edge:
                        // plotters' pixel arithmetic overflows far out.
                        .map(|(a, b)| (a.clamp(x.0, x.1), b.clamp(y.0, y.1)))
                        .collect();
                let style = colour.stroke_width(2);
                // A series without a label stays out of the legend.
                let labelled = !s.label.is_empty();
                if s.points {
                    let drawn = chart.draw_series(
                        points
                            .iter()
                            .map(|p| Cross::new(*p, 6, colour.stroke_width(2))),
                    )?;
                    if labelled {
                        drawn.label(&s.label).legend(move |(x, y)| {
                            Cross::new((x + 10, y), 6, colour.stroke_width(2))
                        });
                    }
                } else if s.dashed {
                    let drawn = chart.draw_series(DashedLineSeries::new(points, 6, 4, style))?;
                    if labelled {
                        drawn.label(&s.label).legend(move |(x, y)| {
                            plotters::element::DashedPathElement::new(
                                [(x, y), (x + 20, y)],
                                4,
                                3,
                                colour.stroke_width(2),
                            )
                        });
                    }
                } else {
                    let drawn = chart.draw_series(LineSeries::new(points, style))?;
                    if labelled {
                        drawn.label(&s.label).legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3))
                        });
                    }
                }
            }
            let shown = |v: f64, (lo, hi): (f64, f64)| (lo..=hi).contains(&v);
            for (k, (at, label)) in figure.markers.iter().enumerate() {
                if !shown(*at, x) {
                    continue;
                }
                let colour = RGBColor(90, 90, 90);
                let drawn = chart.draw_series(DashedLineSeries::new(
                    [(*at, y.0), (*at, y.1)],
                    3,
                    3,
                    colour.stroke_width(1),
                ))?;
                // One legend entry per distinct label.
                if figure.markers[..k].iter().all(|(_, l)| l != label) {
                    drawn.label(label.as_str()).legend(move |(x, y)| {
                        plotters::element::DashedPathElement::new(
                            [(x, y), (x + 20, y)],
                            3,
                            3,
                            colour.stroke_width(1),
                        )
                    });
                }
            }
            for (at_x, at_y, text) in &figure.notes {
                if !(shown(*at_x, x) && shown(*at_y, y)) {
                    continue;
                }
                chart.draw_series(std::iter::once(Text::new(
                    text.clone(),
                    (*at_x, *at_y),
                    ("sans-serif", 12).into_font().color(&BLACK.mix(0.7)),
                )))?;
            }
            // No legend box without an entry.
            if figure.series.iter().any(|s| !s.label.is_empty()) || !figure.markers.is_empty() {
                chart
                    .configure_series_labels()
                    .position(figure.legend.clone())
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.3))
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }};
    }
    match (figure.log_x, figure.log_y) {
        (true, true) => {
            plot!(builder.build_cartesian_2d((x.0..x.1).log_scale(), (y.0..y.1).log_scale()))
        }
        (true, false) => plot!(builder.build_cartesian_2d((x.0..x.1).log_scale(), y.0..y.1)),
        (false, true) => plot!(builder.build_cartesian_2d(x.0..x.1, (y.0..y.1).log_scale())),
        (false, false) => plot!(builder.build_cartesian_2d(x.0..x.1, y.0..y.1)),
    }
    // The caller presents the whole picture once (an SVG is written at its first present).
    Ok(())
}

/// Draws `panels` stacked in one picture.
fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Figure],
) -> Result<(), Cause>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    for (area, figure) in root
        .split_evenly((panels.len().max(1), 1))
        .iter()
        .zip(panels)
    {
        draw(area, figure)?;
    }
    Ok(root.present()?)
}

/// Pixels of a picture of `panels` stacked panels: 960 wide, 300 per panel (600 at least).
pub fn size_of(panels: usize) -> (u32, u32) {
    (SIZE.0, (300 * panels as u32).max(SIZE.1))
}

/// Writes `panels` to `path`, SVG or PNG by its extension.
pub fn render(panels: &[Figure], path: &Path) -> Result<(), Error> {
    render_with(
        path,
        size_of(panels.len()),
        |root| draw_panels(root, panels),
        |root| draw_panels(root, panels),
    )
}

/// Writes a map to `path`, SVG or PNG by its extension.
pub fn render_map(map: &Map, path: &Path) -> Result<(), Error> {
    render_with(
        path,
        SIZE,
        |root| draw_map(root, map),
        |root| draw_map(root, map),
    )
}

use crate::output::FIGURE_SIGNATURE as SIGNATURE;

/// Checks, before any work, that a figure may be written at `path`: nothing is there, or a
/// figure tddob wrote ([`crate::output::file_target`]).
pub fn may_overwrite(path: &Path) -> Result<(), Error> {
    crate::output::file_target(path, "figure", Argument::Out).map(|_| ())
}

fn render_with(
    path: &Path,
    size: (u32, u32),
    svg: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), Cause>,
    bitmap: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), Cause>,
) -> Result<(), Error> {
    may_overwrite(path)?;
    register_font();
    let bytes = match path.extension().and_then(|e| e.to_str()) {
        Some("svg") => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                svg(&root).map_err(|e| figure_error(path, e))?;
            }
            match text.split_once('\n') {
                Some((first, rest)) => format!("{first}\n<!-- {SIGNATURE} -->\n{rest}"),
                None => text,
            }
            .into_bytes()
        }
        Some("png") => {
            let mut pixels = vec![0u8; (size.0 * size.1 * 3) as usize];
            {
                let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
                bitmap(&root).map_err(|e| figure_error(path, e))?;
            }
            let mut png = Vec::new();
            let mut encoder = png::Encoder::new(&mut png, size.0, size.1);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            encoder
                .add_text_chunk("Software".into(), SIGNATURE.into())
                .map_err(|e| figure_error(path, e))?;
            encoder
                .write_header()
                .and_then(|mut w| w.write_image_data(&pixels).and_then(|()| w.finish()))
                .map_err(|e| figure_error(path, e))?;
            png
        }
        _ => return Err(Error::refused(path, "a figure is written as .svg or .png")),
    };
    // Staged beside it and renamed over it: a full disk leaves the old figure whole.
    crate::output::write_owned(path, &bytes, "figure", Argument::Out)
}

/// Writes `stem.svg` and `stem.png`; returns both paths.
pub fn write(figure: &Figure, stem: &Path) -> Result<[PathBuf; 2], Error> {
    let panels = std::slice::from_ref(figure);
    let svg = stem.with_extension("svg");
    render(panels, &svg)?;
    let png = stem.with_extension("png");
    render(panels, &png)?;
    Ok([svg, png])
}

/// Colour of `t` in [0, 1] on a blue → yellow ramp (viridis-like).
fn ramp(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t) as u8;
    RGBColor(lerp(68.0, 253.0), lerp(1.0, 231.0), lerp(84.0, 37.0))
}

fn draw_map<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, map: &Map) -> Result<(), Cause>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (nx, ny) = (map.x.len().max(1), map.y.len().max(1));
    let logs: Vec<f64> = map
        .values
        .iter()
        .flatten()
        .flatten()
        .filter(|v| v.is_finite() && **v > 0.0)
        .map(|v| v.log10())
        .collect();
    let (lo, hi) = logs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    // No positive value (every run diverged, or erred by exactly 0): a bar over [0, 1].
    let lo = if lo.is_finite() { lo } else { 0.0 };
    let span = if hi > lo { hi - lo } else { 1.0 };
    let (plot, bar) = root.split_horizontally(SIZE.0 - 140);
    let mut chart = ChartBuilder::on(&plot)
        .caption(&map.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
    let (xs, ys) = (map.x.clone(), map.y.clone());
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(&map.x_label)
        .y_desc(&map.y_label)
        .x_labels(nx * 2 + 1)
        .y_labels(ny * 2 + 1)
        .x_label_formatter(&|v| label_at(&xs, *v))
        .y_label_formatter(&|v| label_at(&ys, *v))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    for (i, column) in map.values.iter().enumerate() {
        for (j, v) in column.iter().enumerate() {
            let cell = [(i as f64, j as f64), (i as f64 + 1.0, j as f64 + 1.0)];
            let colour = match v {
                Some(v) if v.is_finite() && *v > 0.0 => ramp((v.log10() - lo) / span).filled(),
                _ => RGBColor(200, 200, 200).filled(),
            };
            chart.draw_series([Rectangle::new(cell, colour)])?;
            if v.is_none() {
                let centre = (i as f64 + 0.5, j as f64 + 0.5);
                chart.draw_series([Cross::new(centre, 8, RGBColor(170, 0, 0).stroke_width(2))])?;
            }
        }
    }
    // Colour bar: log10 of the value; the crossed grey cells diverged.
    let mut scale = ChartBuilder::on(&bar)
        .margin(16)
        .margin_top(60)
        .y_label_area_size(50)
        .caption(&map.value_label, ("sans-serif", 13))
        .build_cartesian_2d(0.0..1.0, lo..lo + span)?;
    scale
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_label_formatter(&|v| format!("{:.2e}", 10f64.powf(*v)))
        .label_style(("sans-serif", 12))
        .draw()?;
    let steps = 50;
    for k in 0..steps {
        let a = lo + span * k as f64 / steps as f64;
        let b = lo + span * (k + 1) as f64 / steps as f64;
        scale.draw_series([Rectangle::new(
            [(0.0, a), (1.0, b)],
            ramp(k as f64 / steps as f64).filled(),
        )])?;
    }
    Ok(root.present()?)
}

/// The grid value whose cell centre is at `v` (cells are `[i, i+1)`), or nothing between them.
fn label_at(values: &[String], v: f64) -> String {
    let i = v - 0.5;
    if (i - i.round()).abs() < 1e-6 && i >= -1e-6 {
        values.get(i.round() as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::{extra_digits, range, tick};

    #[test]
    fn ticks_of_a_narrow_axis_differ() {
        let axis = range([0.001478, 0.001482].into_iter(), false);
        let extra = extra_digits(axis, false);
        let step = (axis.1 - axis.0) / 8.0;
        let labels: Vec<String> = (0..=8)
            .map(|k| tick(axis.0 + k as f64 * step, extra))
            .collect();
        let mut unique = labels.clone();
        unique.dedup();
        assert_eq!(unique, labels, "{labels:?}");
        // A wide axis keeps four digits.
        assert_eq!(
            tick(0.0012345678, extra_digits((0.0, 1.0), false)),
            "0.001235"
        );
    }

    #[test]
    fn an_axis_over_any_values_is_finite_and_bounded() {
        for values in [
            vec![1e-200, 1e200],
            vec![f64::MAX, f64::MIN_POSITIVE],
            vec![],
        ] {
            let (lo, hi) = range(values.into_iter(), true);
            assert!(lo > 0.0 && hi.is_finite() && hi / lo <= 1e151, "{lo} {hi}");
        }
    }
}
