//! Static figures, SVG and PNG, drawn with plotters. Text is set in DejaVu Sans, embedded
//! (`assets/DejaVuSans.ttf`, licence beside it), so a figure looks the same on every machine
//! and needs no system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
pub use plotters::prelude::SeriesLabelPosition;
use plotters::prelude::*;

use crate::error::Error;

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

fn figure_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        message: format!("cannot draw figure: {e}"),
    }
}

/// The range of the finite (and, on a log axis, positive) values, padded a little.
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return if log { (1e-3, 1.0) } else { (0.0, 1.0) };
    }
    if log {
        (lo / 1.5, hi * 1.5)
    } else if hi - lo < 1e-300 {
        (lo - 1.0, hi + 1.0)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let x = range(
        figure.series.iter().flat_map(|s| s.x.iter().copied()),
        figure.log_x,
    );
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
            let mut chart = $chart.map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc(&figure.x_label)
                .y_desc(&figure.y_label)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()
                .map_err(|e| e.to_string())?;
            for s in &figure.series {
                let colour = PALETTE[s.colour % PALETTE.len()];
                let points: Vec<(f64, f64)> =
                    s.x.iter()
                        .copied()
                        .zip(s.y.iter().copied())
                        .filter(|(a, b)| a.is_finite() && b.is_finite())
                        .filter(|(a, b)| (!figure.log_x || *a > 0.0) && (!figure.log_y || *b > 0.0))
                        .collect();
                let style = colour.stroke_width(2);
                // A series without a label stays out of the legend.
                let labelled = !s.label.is_empty();
                if s.dashed {
                    let drawn = chart
                        .draw_series(DashedLineSeries::new(points, 6, 4, style))
                        .map_err(|e| e.to_string())?;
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
                    let drawn = chart
                        .draw_series(LineSeries::new(points, style))
                        .map_err(|e| e.to_string())?;
                    if labelled {
                        drawn.label(&s.label).legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3))
                        });
                    }
                }
            }
            chart
                .configure_series_labels()
                .position(figure.legend.clone())
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.3))
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(|e| e.to_string())?;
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
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.svg` and `stem.png`; returns both paths.
pub fn write(figure: &Figure, stem: &Path) -> Result<[PathBuf; 2], Error> {
    register_font();
    let svg = stem.with_extension("svg");
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        draw(&root, figure).map_err(|e| figure_error(&svg, e))?;
    }
    let png = stem.with_extension("png");
    let mut pixels = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, SIZE).into_drawing_area();
        draw(&root, figure).map_err(|e| figure_error(&png, e))?;
    }
    let file = std::fs::File::create(&png).map_err(|e| figure_error(&png, e))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), SIZE.0, SIZE.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder
        .write_header()
        .and_then(|mut w| w.write_image_data(&pixels))
        .map_err(|e| figure_error(&png, e))?;
    Ok([svg, png])
}
