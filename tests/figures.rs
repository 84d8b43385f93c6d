//! `tddob plot` and the paper figure: every mode writes a valid SVG and PNG of the stated size,
//! and the curves drawn are the data (a run's error curve reaches its extremes in the picture).

use std::path::{Path, PathBuf};

use tddob::plot::{plot, PlotOptions};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("figures")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Width and height of an SVG written by plotters.
fn svg_size(text: &str) -> (u32, u32) {
    let attribute = |name: &str| -> u32 {
        let start = text.find(&format!("{name}=\"")).expect("attribute") + name.len() + 2;
        let end = start + text[start..].find('"').unwrap();
        text[start..end].parse().unwrap()
    };
    assert!(text.starts_with("<svg"), "not an SVG");
    assert!(text.trim_end().ends_with("</svg>"), "SVG not closed");
    (attribute("width"), attribute("height"))
}

/// Width and height from a PNG's IHDR, after checking its signature.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

fn check_pair(stem: &Path, size: (u32, u32)) -> String {
    let svg = std::fs::read_to_string(stem.with_extension("svg")).expect("svg written");
    assert_eq!(svg_size(&svg), size);
    let png = std::fs::read(stem.with_extension("png")).expect("png written");
    assert_eq!(png_size(&png), size);
    svg
}

/// The point lists of the polylines drawn in `colour` (e.g. `#D62728`), pixel coordinates.
fn polylines(svg: &str, colour: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline")
        .skip(1)
        .filter(|p| p.contains(&format!("stroke=\"{colour}\"")))
        .map(|p| {
            let start = p.find("points=\"").unwrap() + 8;
            let end = start + p[start..].find('"').unwrap();
            p[start..end]
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

fn run(scene: &str, overrides: &[&str], out: &Path) {
    let options = tddob::RunOptions {
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        out: out.to_path_buf(),
        recording: false,
        viewer: tddob::recording::Viewer::None,
        stop: Default::default(),
    };
    tddob::run_scene(&tddob_tests::scene_path(scene), &options).expect("run");
}

#[test]
fn run_figure_draws_the_error_curve_with_its_extremes() {
    let dir = scratch("run");
    run("scenes/arms/planar-paper.toml", &["duration=2"], &dir);
    let options = PlotOptions {
        joints: vec!["shoulder".into()],
        ..PlotOptions::default()
    };
    plot(&dir, &options).expect("plot");
    // Three panels (r and y, e, d̂) for one joint: 960 × 900.
    let svg = check_pair(&dir.join("plot"), (960, 900));
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (r, q) = (col("q_ref.shoulder"), col("q.shoulder"));
    let e: Vec<f64> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            v[r] - v[q]
        })
        .collect();
    // The e curve is the longest red polyline (the legend's sample is two points).
    let curve = polylines(&svg, "#D62728")
        .into_iter()
        .max_by_key(Vec::len)
        .expect("the error curve");
    assert_eq!(curve.len(), e.len(), "every sample drawn");
    let (top, bottom) = curve.iter().enumerate().fold((0, 0), |(t, b), (k, p)| {
        (
            if p.1 < curve[t].1 { k } else { t },
            if p.1 > curve[b].1 { k } else { b },
        )
    });
    let (e_max, e_min) = e
        .iter()
        .fold((f64::MIN, f64::MAX), |(a, b), v| (a.max(*v), b.min(*v)));
    // One pixel of the ~200 px panel is ~1.1/200 of the range (5 % padding each side).
    let pixel = 1.1 * (e_max - e_min) / 150.0;
    assert!(
        (e[top] - e_max).abs() <= pixel,
        "top of the curve {} vs max e {e_max}",
        e[top]
    );
    assert!(
        (e[bottom] - e_min).abs() <= pixel,
        "bottom {} vs min e {e_min}",
        e[bottom]
    );
    assert!(
        curve[bottom].1 - curve[top].1 > 100.0,
        "the curve fills its panel"
    );
}

#[test]
fn compare_figure_overlays_every_controller() {
    let dir = scratch("compare");
    let controllers = ["pd".to_string(), "td-delayed".to_string()];
    tddob::compare::run(
        &tddob_tests::scene_path("scenes/arms/planar-paper.toml"),
        &controllers,
        &["duration=2".into()],
        &dir,
        false,
        &Default::default(),
    )
    .expect("compare");
    plot(&dir, &PlotOptions::default()).expect("plot");
    // Two joints × (e, τ, d̂): 960 × 1800; each controller's colour on every panel.
    let svg = check_pair(&dir.join("plot"), (960, 1800));
    for colour in ["#1F77B4", "#FF7F0E"] {
        let long = polylines(&svg, colour)
            .into_iter()
            .filter(|p| p.len() > 100)
            .count();
        assert_eq!(long, 6, "{colour}: one curve per panel");
    }
}

fn sweep(dir: &Path, grid: &[&str]) {
    tddob::sweep::run(&tddob::sweep::SweepOptions {
        scene: tddob_tests::scene_path("scenes/paper/plant2-damped.toml"),
        grid: grid
            .iter()
            .map(|g| tddob::sweep::parse_axis(g).unwrap())
            .collect(),
        overrides: vec!["controller.switch_on_time=0".into(), "duration=1".into()],
        jobs: 2,
        shard: None,
        out: dir.to_path_buf(),
        stop: Default::default(),
    })
    .expect("sweep");
}

/// A two-axis sweep's map (`DIR/map.svg`), its SVG text.
fn map_svg(dir: &Path, grid: &[&str]) -> String {
    sweep(dir, grid);
    let file = dir.join("map.svg");
    plot(
        dir,
        &PlotOptions {
            out: Some(file.clone()),
            ..PlotOptions::default()
        },
    )
    .expect("map");
    std::fs::read_to_string(&file).unwrap()
}

#[test]
fn sweep_figures_mark_the_diverged_runs() {
    // One axis: error against m̂/m; 2.3 is past the paper's 0 < m̂ < 2m and diverges.
    let dir = scratch("sweep1");
    sweep(&dir, &["controller.nominal_scale=0.5,1.0,1.5,2.3"]);
    plot(&dir, &PlotOptions::default()).expect("plot");
    let svg = check_pair(&dir.join("plot"), (960, 600));
    for colour in ["#D62728", "#1F77B4"] {
        let longest = polylines(&svg, colour).into_iter().map(|p| p.len()).max();
        assert_eq!(longest, Some(3), "{colour}: a point per stable run");
    }
    assert!(
        svg.contains("diverged"),
        "the diverged run is in the legend"
    );

    // Two axes: a map, one cell per run; each diverged cell crossed (two strokes).
    let svg = map_svg(
        &scratch("sweep2"),
        &[
            "controller.nominal_scale=0.5,1.0,2.3",
            "control_period=0.005,0.01",
        ],
    );
    assert_eq!(svg_size(&svg), (960, 600));
    let crosses = svg.matches("stroke=\"#AA0000\"").count();
    assert_eq!(
        crosses,
        2 * 2,
        "two diverged cells (m̂/m = 2.3 at both periods)"
    );
}

#[test]
fn paper_figure_has_a_panel_per_plant() {
    let dir = scratch("paper");
    let rows = tddob::paper::run(&tddob::paper::PaperOptions {
        scenes: tddob_tests::scene_path("scenes/paper"),
        out: dir.clone(),
        q_bandwidth: 40.0,
        recording: false,
        stop: Default::default(),
    })
    .expect("paper");
    tddob::plot::paper_figure(&dir, &rows).expect("figure");
    let svg = check_pair(&dir.join("figure"), (960, 1200));
    for plant in [
        "plant1-double-integrator",
        "plant2-damped",
        "plant3-undamped",
        "plant4-heavy",
    ] {
        assert!(svg.contains(plant), "{plant} panel");
    }
}

#[test]
fn plot_refuses_what_it_cannot_draw() {
    let dir = scratch("refuse");
    std::fs::create_dir_all(&dir).unwrap();
    let e = plot(&dir, &PlotOptions::default()).unwrap_err().to_string();
    assert!(e.contains("not a run, comparison or sweep folder"), "{e}");
    run("scenes/arms/planar-paper.toml", &["duration=0.5"], &dir);
    let e = plot(
        &dir,
        &PlotOptions {
            joints: vec!["wrist".into()],
            ..PlotOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("unknown joint `wrist`") && e.contains("shoulder"),
        "{e}"
    );
    let e = plot(
        &dir,
        &PlotOptions {
            window: Some((2.0, 1.0)),
            ..PlotOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--window"), "{e}");
    let e = plot(
        &dir,
        &PlotOptions {
            out: Some(dir.join("figure.pdf")),
            ..PlotOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains(".svg or .png"), "{e}");
}

/// A sweep of plant 2's encoder over resolution × Q bandwidth, each run beside its noise-free
/// twin (the scene's `metrics.sensor_noise`).
fn encoder_sweep(dir: &Path) -> tddob::sweep::Summary {
    tddob::sweep::run(&tddob::sweep::SweepOptions {
        scene: tddob_tests::scene_path("scenes/sensors/plant2-encoder.toml"),
        grid: [
            "sensors.encoder_resolution=4096,65536",
            "controller.q_filter.bandwidth=30,100,300",
        ]
        .iter()
        .map(|g| tddob::sweep::parse_axis(g).unwrap())
        .collect(),
        overrides: vec![
            "duration=8".into(),
            "metrics.windows={settled=[3.0, 8.0]}".into(),
        ],
        jobs: 2,
        shard: None,
        out: dir.to_path_buf(),
        stop: Default::default(),
    })
    .expect("sweep");
    tddob::sweep::read_summary(&dir.join("summary.json")).expect("summary")
}

fn relation(x: &str, y: &str, along: Option<&str>) -> PlotOptions {
    PlotOptions {
        relation: Some(tddob::plot::Relation {
            x: x.into(),
            y: y.into(),
            along: along.map(str::to_string),
        }),
        ..PlotOptions::default()
    }
}

#[test]
fn a_trade_off_figure_is_one_curve_per_resolution_through_the_q_bandwidths() {
    let dir = scratch("trade-off");
    let summary = encoder_sweep(&dir);
    const NOISE: &str = "joints.y.windows.settled.sensor_noise.torque_rms";
    const ERROR: &str = "joints.y.windows.settled.rms_error";
    let at = |counts: &str, bandwidth: &str, key: &str| -> f64 {
        let run = summary
            .runs
            .iter()
            .find(|r| {
                r.values["sensors.encoder_resolution"] == counts
                    && r.values["controller.q_filter.bandwidth"] == bandwidth
            })
            .expect("run");
        run.metrics[key]
    };
    // The physics the figure shows: the noise grows with the Q bandwidth and the error falls;
    // the noise scales with the quantum Δ (16× the counts: 1/16, within 10 %).
    for counts in ["4096", "65536"] {
        let noise: Vec<f64> = ["30", "100", "300"].map(|w| at(counts, w, NOISE)).to_vec();
        let error: Vec<f64> = ["30", "100", "300"].map(|w| at(counts, w, ERROR)).to_vec();
        assert!(noise.windows(2).all(|p| p[0] < p[1]), "{counts}: {noise:?}");
        assert!(error.windows(2).all(|p| p[0] > p[1]), "{counts}: {error:?}");
    }
    for w in ["30", "100", "300"] {
        let ratio = at("4096", w, NOISE) / at("65536", w, NOISE);
        assert!((ratio / 16.0 - 1.0).abs() < 0.10, "ω = {w}: ratio {ratio}");
    }

    // Short keys resolve to the unique metric they end; the curves run along the last axis.
    plot(
        &dir,
        &relation("settled.sensor_noise.torque_rms", "settled.rms_error", None),
    )
    .expect("plot");
    let svg = check_pair(&dir.join("plot"), (960, 600));
    for (colour, counts) in [("#1F77B4", "4096"), ("#FF7F0E", "65536")] {
        let curves = polylines(&svg, colour);
        let curve = curves
            .iter()
            .find(|p| p.len() == 3)
            .expect("a 3-point curve");
        // Left to right in noise, top to bottom in error (pixel y grows downwards).
        assert!(
            curve.windows(2).all(|p| p[0].0 < p[1].0 && p[0].1 < p[1].1),
            "{colour}: {curve:?}"
        );
        assert!(svg.contains(&format!("\nencoder_resolution = {counts}\n")));
    }
    for w in ["30", "100", "300"] {
        assert!(
            svg.contains(&format!("\nbandwidth = {w}\n")),
            "note ω = {w}"
        );
    }

    // Along the other axis instead: one curve per bandwidth, two points each.
    let file = dir.join("along.svg");
    plot(
        &dir,
        &PlotOptions {
            out: Some(file.clone()),
            ..relation(NOISE, ERROR, Some("sensors.encoder_resolution"))
        },
    )
    .expect("along");
    let svg = std::fs::read_to_string(&file).unwrap();
    assert!(
        svg.contains("\nbandwidth = 300\n"),
        "a curve's legend names its bandwidth"
    );
    assert_eq!(
        polylines(&svg, "#2CA02C")
            .iter()
            .filter(|p| p.len() == 2)
            .count(),
        2,
        "the third bandwidth's curve, and its legend swatch (also two points)"
    );
}

#[test]
fn a_trade_off_figure_refuses_keys_it_cannot_resolve() {
    let dir = scratch("trade-off-refused");
    encoder_sweep(&dir);
    let refused = |options: PlotOptions| plot(&dir, &options).unwrap_err().to_string();
    let e = refused(relation("no_such_metric", "settled.rms_error", None));
    assert!(e.starts_with("--x: `no_such_metric` is neither"), "{e}");
    // `rms_error` ends several keys (every window's): ambiguous, named with its matches.
    let e = refused(relation(
        "settled.sensor_noise.torque_rms",
        "rms_error",
        None,
    ));
    assert!(
        e.starts_with("--y: `rms_error` matches") && e.contains("give more"),
        "{e}"
    );
    let e = refused(relation(
        "settled.sensor_noise.torque_rms",
        "settled.rms_error",
        Some("control_period"),
    ));
    assert!(
        e.contains("--along: `control_period` is not an axis"),
        "{e}"
    );
    let run_dir = dir.join("run00000");
    let e = plot(&run_dir, &relation("a", "b", None))
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a sweep folder"), "{e}");
}

#[test]
fn a_map_of_a_sweep_whose_every_run_diverged_is_drawn_all_crossed() {
    // No cell with a positive RMS e: the colour bar has no range (this once never ended).
    let dir = scratch("map-all-diverged");
    let svg = map_svg(
        &dir,
        &[
            "controller.nominal_scale=2.3,2.5",
            "control_period=0.005,0.01",
        ],
    );
    assert_eq!(
        svg.matches("stroke=\"#AA0000\"").count(),
        2 * 4,
        "four crossed cells"
    );
    // --joints and --window choose within a run: on a sweep they are refused, not ignored.
    let e = plot(
        &dir,
        &PlotOptions {
            joints: vec!["y".into()],
            ..PlotOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("--joints/--window:"), "{e}");
}

#[test]
fn a_run_of_huge_values_plots_on_bounded_axes() {
    // A 1e300 N disturbance: every column spans hundreds of decades; the pixel arithmetic once
    // overflowed (a panic).
    let dir = scratch("huge-values");
    run(
        "scenes/paper/plant2-damped.toml",
        &[
            "disturbance.0.value=-1e300",
            "controller.switch_on_time=0",
            "duration=1",
            "metrics.windows={}",
        ],
        &dir,
    );
    plot(&dir, &PlotOptions::default()).expect("plot");
    check_pair(&dir.join("plot"), (960, 900));
}

#[test]
fn a_figure_written_into_a_run_folder_leaves_it_tddobs() {
    // It is listed in the folder's marker: a later run there replaces the folder as before
    // (it once refused, naming the figure as a file tddob did not write).
    let dir = scratch("figure-in-run");
    let overrides = ["duration=0.5", "metrics.windows={}"];
    run("scenes/paper/plant2-damped.toml", &overrides, &dir);
    let figure = dir.join("errors.svg");
    plot(
        &dir,
        &PlotOptions {
            out: Some(figure.clone()),
            ..PlotOptions::default()
        },
    )
    .expect("plot");
    assert!(figure.is_file());
    run("scenes/paper/plant2-damped.toml", &overrides, &dir);
    assert!(dir.join("trajectory.csv").is_file());
    // A user's file put in the listed figure's place is the user's: plot does not overwrite
    // it, and a run does not replace the folder that holds it.
    plot(
        &dir,
        &PlotOptions {
            out: Some(figure.clone()),
            ..PlotOptions::default()
        },
    )
    .expect("plot");
    std::fs::write(&figure, "my own notes\n").unwrap();
    let again = PlotOptions {
        out: Some(figure.clone()),
        ..PlotOptions::default()
    };
    let e = plot(&dir, &again).unwrap_err().to_string();
    assert!(e.contains("not a figure tddob wrote"), "{e}");
    let options = tddob::RunOptions {
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        out: dir.clone(),
        recording: false,
        viewer: tddob::recording::Viewer::None,
        stop: Default::default(),
    };
    let e = tddob::run_scene(
        &tddob_tests::scene_path("scenes/paper/plant2-damped.toml"),
        &options,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("errors.svg"), "{e}");
    assert_eq!(std::fs::read_to_string(&figure).unwrap(), "my own notes\n");
}

#[test]
fn a_comparison_draws_the_controllers_with_samples_in_the_window_and_names_the_others() {
    // m̂ = 2.5 m: both TD-DOBs diverge soon after switch-on at 2 s; PD runs to the end.
    let dir = scratch("compare-diverged");
    let controllers = ["pd".to_string(), "td-delayed".to_string()];
    let _ = tddob::compare::run(
        &tddob_tests::scene_path("scenes/paper/plant2-damped.toml"),
        &controllers,
        &[
            "controller.nominal_scale=2.5".into(),
            "controller.switch_on_time=2".into(),
            "duration=8".into(),
            "metrics.windows={}".into(),
        ],
        &dir,
        false,
        &Default::default(),
    );
    let file = dir.join("late.svg");
    plot(
        &dir,
        &PlotOptions {
            out: Some(file.clone()),
            window: Some((5.0, 8.0)),
            ..PlotOptions::default()
        },
    )
    .expect("plot");
    let svg = std::fs::read_to_string(&file).unwrap();
    assert!(
        svg.contains("(no sample in the window: td-delayed)"),
        "the title names it"
    );
    // A window no controller reached is still an error.
    let e = plot(
        &dir,
        &PlotOptions {
            out: Some(dir.join("never.svg")),
            window: Some((100.0, 200.0)),
            ..PlotOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("--window 100,200: holds no sample"), "{e}");
}

#[test]
fn a_summary_tddob_sweep_would_not_have_written_is_refused() {
    // A grid naming one axis twice (the map's cell lookup once never ended on it), or more runs
    // than the grid holds.
    let dir = scratch("summary-refused");
    let good = encoder_sweep(&dir);
    let mut twice = good.clone();
    twice.sweep.grid.push(twice.sweep.grid[0].clone());
    tddob::sweep::write_summary(&dir, &twice).unwrap();
    let e = plot(&dir, &PlotOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("names the axis sensors.encoder_resolution twice"),
        "{e}"
    );
    let mut more = good;
    let run = more.runs[0].clone();
    more.runs.extend(std::iter::repeat_n(run, 6));
    tddob::sweep::write_summary(&dir, &more).unwrap();
    let e = plot(&dir, &PlotOptions::default()).unwrap_err().to_string();
    assert!(e.contains("holds 12 runs, more than its grid's 6"), "{e}");
}
