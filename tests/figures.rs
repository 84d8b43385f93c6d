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
    })
    .expect("sweep");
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
    let dir = scratch("sweep2");
    sweep(
        &dir,
        &[
            "controller.nominal_scale=0.5,1.0,2.3",
            "control_period=0.005,0.01",
        ],
    );
    let file = dir.join("map.svg");
    plot(
        &dir,
        &PlotOptions {
            out: Some(file.clone()),
            ..PlotOptions::default()
        },
    )
    .expect("map");
    let svg = std::fs::read_to_string(&file).unwrap();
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
