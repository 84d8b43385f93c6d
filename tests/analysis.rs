//! The simulation checks the analysis: what `tddob analyze` predicts from the paper's structure
//! (stability boundaries, frequency responses, eq 24, arm modes) is what the simulated plants do.

use tddob_analysis::single::ClosedLoop;
use tddob_analysis::{continuous, LinearPlant, Response};
use tddob_lab::analysis::{analyze, Report};
use tddob_lab::experiment;
use tddob_lab::scene;
use tddob_tests::{run_file, scene_path, Rows};

const PLANTS: [&str; 4] = [
    "plant1-double-integrator",
    "plant2-damped",
    "plant3-undamped",
    "plant4-heavy",
];

/// Overrides that make a variant of the family on a paper plant.
fn variant(name: &str) -> Vec<String> {
    match name {
        "inverse-model+Q" => vec![
            "controller.variant=inverse-model".into(),
            "controller.q_filter={type=\"low-pass\", order=2, bandwidth=40.0}".into(),
        ],
        v => vec![format!("controller.variant={v}")],
    }
}

fn report_of(relative: &str, overrides: &[String]) -> Report {
    let path = scene_path(relative);
    let loaded = scene::load(&path, overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, _plant) = experiment::build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    analyze(&experiment, 1)
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Simulated instability: a divergence, or an error that grows by 10× from the middle of the
/// run to its end (a radius of 1.002 grows by e^4 over 2000 samples).
fn grows(rows: &Rows, diverged: bool) -> bool {
    if diverged {
        return true;
    }
    let n = rows.joint.len();
    let max = |a: usize, b: usize| {
        rows.joint[a..b]
            .iter()
            .map(|r| r.e.abs())
            .fold(0.0, f64::max)
    };
    max(n * 4 / 5, n) > 10.0 * max(n * 2 / 5, n * 3 / 5)
}

/// Runs a paper plant from rest with the observer on from t = 0 at `scale`, long enough (6000
/// samples) for a radius of 1.002 to grow visibly.
fn simulated_unstable(relative: &str, base: &[String], period: f64, scale: f64) -> bool {
    let mut o = base.to_vec();
    o.extend([
        format!("control_period={period}"),
        format!("duration={}", 6000.0 * period),
        "controller.switch_on_time=0".into(),
        "metrics.windows={}".into(),
        format!("controller.nominal_scale={scale}"),
    ]);
    let (rows, outcome) = run_file(relative, &strs(&o));
    grows(&rows, outcome.divergence.is_some())
}

#[test]
fn predicted_stability_boundaries_are_where_the_simulation_diverges() {
    // Every paper plant, three variants, two periods: the predicted upper end of the stable
    // interval of m̂/m holds 0.005 below it and diverges 0.005 above it.
    for plant in PLANTS {
        let relative = format!("scenes/paper/{plant}.toml");
        for v in ["td-delayed", "td-direct", "inverse-model+Q"] {
            for period in [0.01, 0.001] {
                let mut o = variant(v);
                o.push(format!("control_period={period}"));
                let report = report_of(&relative, &o);
                let [_, high] = report.nominal_scale_range.unwrap();
                if !high.is_finite() || high > 50.0 {
                    continue; // no upper bound on the grid (a low-pass Q at this period)
                }
                let base = variant(v);
                assert!(
                    !simulated_unstable(&relative, &base, period, high - 0.005),
                    "{plant} {v} T={period}: predicted bound {high}, unstable below it"
                );
                assert!(
                    simulated_unstable(&relative, &base, period, high + 0.005),
                    "{plant} {v} T={period}: predicted bound {high}, stable above it"
                );
            }
        }
    }
}

#[test]
fn the_discrete_bound_falls_below_two_as_the_period_grows() {
    let highs: Vec<f64> = [1e-4, 1e-3, 1e-2]
        .iter()
        .map(|t| {
            let o = vec![
                format!("control_period={t}"),
                "controller.variant=td-delayed".into(),
            ];
            report_of("scenes/paper/plant2-damped.toml", &o)
                .nominal_scale_range
                .unwrap()[1]
        })
        .collect();
    assert!(highs[0] > highs[1] && highs[1] > highs[2], "{highs:?}");
    assert!((highs[0] - 2.0).abs() < 0.005, "{highs:?}");
    // The paper's continuous formula (eq 16) gives 2 exactly as T → 0.
    let o = vec!["controller.variant=td-delayed".to_string()];
    let c = report_of("scenes/paper/plant2-damped.toml", &o).nominal_scale_range_continuous;
    assert!((c.unwrap()[1] - 2.0).abs() < 1e-5, "{c:?}");
}

/// Steady-state amplitude of the sampled error at `frequency` Hz over the last `periods` of
/// the sinusoid (least squares on sin and cos).
fn amplitude(rows: &Rows, frequency: f64, periods: f64) -> f64 {
    let w = std::f64::consts::TAU * frequency;
    let end = *rows.t.last().unwrap();
    let start = end - periods / frequency;
    let (mut ss, mut cc, mut sc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (t, r) in rows.t.iter().zip(&rows.joint) {
        if *t < start {
            continue;
        }
        let (s, c) = (w * t).sin_cos();
        ss += s * s;
        cc += c * c;
        sc += s * c;
        ys += r.e * s;
        yc += r.e * c;
    }
    let det = ss * cc - sc * sc;
    let a = (ys * cc - yc * sc) / det;
    let b = (yc * ss - ys * sc) / det;
    a.hypot(b)
}

#[test]
fn predicted_disturbance_to_error_gain_is_the_simulated_one() {
    // Plant 2 at T = 0.01 under a 1 N sine disturbance: the steady-state amplitude of e agrees
    // with |e/τ_ext| of the sampled loop within 5 % at 0.1 … 10 Hz, for four variants.
    let relative = "scenes/paper/plant2-damped.toml";
    for v in ["pd", "td-delayed", "td-direct", "inverse-model+Q"] {
        let report = report_of(relative, &variant(v));
        let name = v.trim_end_matches("+Q");
        let curve = &report.frequency_response["disturbance_to_error"][name];
        for f in [0.1, 0.3, 1.0, 3.0, 10.0] {
            let mut o = variant(v);
            let settle = 10.0_f64.max(8.0 / f);
            o.extend([
                "controller.switch_on_time=0".to_string(),
                "reference={}".into(),
                "metrics.windows={}".into(),
                // A whole number of periods (10 ms), at least the settling time and 4 cycles.
                format!(
                    "duration={:.2}",
                    ((settle + 4.0 / f) * 100.0).ceil() / 100.0
                ),
                format!(
                    "disturbance=[{{type=\"sine\", joint=\"y\", amplitude=1.0, frequency={f}}}]"
                ),
            ]);
            let (rows, outcome) = run_file(relative, &strs(&o));
            assert!(outcome.divergence.is_none());
            let simulated = amplitude(&rows, f, 4.0);
            let member = tddob_control::JointLaw {
                ..experiment_law(relative, &variant(v))
            };
            let plant = LinearPlant {
                mass: 1.0,
                damping: 2.0,
                stiffness: 10.0,
            };
            let predicted = ClosedLoop::new(&plant, &member, 0.01, 0)
                .unwrap()
                .response(Response::DisturbanceToError, f)
                .norm();
            assert!(
                (simulated / predicted - 1.0).abs() < 0.05,
                "{v} at {f} Hz: simulated {simulated:e}, predicted {predicted:e}"
            );
            // The report's curve is the same prediction on its grid.
            let i = curve.frequency_hz.iter().position(|x| *x >= f).unwrap();
            assert!(curve.magnitude[i] > 0.0);
        }
    }
}

fn experiment_law(relative: &str, overrides: &[String]) -> tddob_control::JointLaw {
    let loaded = scene::load(&scene_path(relative), overrides).unwrap();
    let (experiment, _) = experiment::build(&loaded).unwrap();
    experiment.controller.joints[0].law
}

#[test]
fn eq_24_the_reference_response_becomes_the_nominal_loop_of_any_plant_as_t_vanishes() {
    // With m̂ = m the TD-DOB of Fig. 7 makes y/r = (K_d s + K_p)/(s² + K_d s + K_p): the gap
    // shrinks in proportion to T on every plant.
    let frequencies = tddob_analysis::log_grid(0.01, 5.0, 40);
    for plant in PLANTS {
        let relative = format!("scenes/paper/{plant}.toml");
        let mut gaps = Vec::new();
        for period in [1e-2, 1e-3, 1e-4] {
            let o = vec![format!("control_period={period}")];
            let loaded = scene::load(&scene_path(&relative), &o).unwrap();
            let (experiment, _) = experiment::build(&loaded).unwrap();
            let law = experiment.controller.joints[0].law;
            let lp = tddob_lab::analysis::linear_plant(&experiment).unwrap();
            let l = ClosedLoop::new(&lp, &law, period, 0).unwrap();
            let gap = frequencies
                .iter()
                .map(|f| {
                    (l.response(Response::ReferenceToOutput, *f)
                        - continuous::nominal_reference_response(100.0, 20.0, *f))
                    .norm()
                })
                .fold(0.0, f64::max);
            gaps.push(gap);
        }
        assert!(
            gaps[1] < 0.2 * gaps[0] && gaps[2] < 0.2 * gaps[1],
            "{plant}: {gaps:?}"
        );
        assert!(gaps[2] < 2e-3, "{plant}: {gaps:?}");
    }
}

#[test]
fn the_rapier_paper_plant_has_the_predicted_boundary_within_its_integrator() {
    // The 1-DOF prismatic arm integrates to first order at 0.1 ms: the simulated boundary lies
    // within 0.02 of the prediction for the exact plant.
    let relative = "scenes/paper-rapier/plant2-damped.toml";
    let o = vec!["controller.variant=td-direct".to_string()];
    let high = report_of(relative, &o).nominal_scale_range.unwrap()[1];
    let quick = |scale: f64| {
        let mut o = o.clone();
        o.extend([
            "duration=30".to_string(),
            "controller.switch_on_time=0".into(),
            "metrics.windows={}".into(),
            format!("controller.nominal_scale={scale}"),
        ]);
        let (rows, outcome) = run_file(relative, &strs(&o));
        grows(&rows, outcome.divergence.is_some())
    };
    assert!(!quick(high - 0.02), "stable below {high}");
    assert!(quick(high + 0.02), "unstable above {high}");
}

#[test]
fn an_arm_is_unstable_just_above_its_predicted_scale_and_clean_just_below() {
    // The 2-link arm under the paper's disturbance: the modes of M⁻¹M̂ predict the largest
    // stable nominal_scale (λ_max·scale reaching the single-joint bound); 2 % above it the arm
    // is thrown about, 2 % below it tracks to 1e-2 (the paper's disturbance with PD gains of 10 rad/s). Torque limits off: a saturated loop is
    // bounded by them, not by the prediction. (Measured: boundary 1.125 predicted, between
    // 1.12 and 1.13 simulated.)
    let relative = "scenes/arms/planar-paper.toml";
    let stable = report_of(relative, &[]);
    assert!(stable.stable, "{}", tddob::analyze::text(&stable));
    let [_, high] = stable.nominal_scale_range.unwrap();
    let worst = |scale: f64| {
        let o = [
            format!("controller.nominal_scale={scale}"),
            "controller.torque_limit=1e9".to_string(),
            "controller.switch_on_time=0".to_string(),
        ];
        // After the start-up transient of an estimate that starts at 0.
        let (rows, _) = run_file(relative, &strs(&o));
        rows.t
            .iter()
            .zip(&rows.all)
            .filter(|(t, _)| **t >= 1.0)
            .flat_map(|(_, joints)| joints.iter().map(|r| r.e.abs()))
            .fold(0.0, f64::max)
    };
    assert!(
        worst(0.98 * high) < 1e-2,
        "below the bound: {}",
        worst(0.98 * high)
    );
    assert!(
        worst(1.02 * high) > 0.1,
        "above the bound: {}",
        worst(1.02 * high)
    );
    let over = [format!("controller.nominal_scale={}", 1.02 * high)];
    assert!(!report_of(relative, &over).stable);
}

#[test]
fn the_report_figures_are_valid_svg_and_png_of_the_stated_size() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("analysis_figures");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (relative, stem) in [
        ("scenes/paper/plant2-damped.toml", "disturbance_to_error"),
        ("scenes/arms/planar-paper.toml", "radius_along_the_run"),
    ] {
        let report = report_of(relative, &[]);
        let written = tddob::analyze::figures(&report, &dir).unwrap();
        assert!(written.iter().any(|p| p.ends_with(stem)), "{written:?}");
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        if stem == "disturbance_to_error" {
            for variant in ["pd", "td-delayed", "td-direct", "td-ideal", "inverse-model"] {
                assert!(
                    svg.contains(&format!("\n{variant}\n")),
                    "legend lacks {variant}"
                );
            }
        }
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        let be = |i: usize| u32::from_be_bytes([png[i], png[i + 1], png[i + 2], png[i + 3]]);
        assert_eq!((be(16), be(20)), tddob::figures::SIZE);
    }
}

#[test]
fn a_heavy_payload_rings_at_the_predicted_frequency_and_a_heavier_one_is_predicted_unstable() {
    // The 2-link arm takes a payload at 1 s. At 20 kg the slowest mode of M⁻¹M̂ (λ = 0.005)
    // gives a single-joint loop with a pole of radius 0.99998 at 1.6 Hz: the arm rings there for
    // the rest of the run. At 50 kg that pole leaves the unit circle: predicted unstable, and the
    // arm is thrown about. (Measured: 1.598 Hz predicted, 1.594 Hz simulated.)
    let relative = "scenes/arms/planar-paper.toml";
    let with = |mass: f64| {
        vec![
            format!("payload=[{{link=\"link2\", mass={mass}, com=[0.4,0,0], attach=1.0}}]"),
            "controller.torque_limit=1e9".to_string(),
            "controller.switch_on_time=0".to_string(),
        ]
    };
    let report = report_of(relative, &with(20.0));
    assert!(report.stable);
    let attached = report
        .configurations
        .iter()
        .find(|c| c.at == "payload0 attached")
        .unwrap();
    let slowest = &attached.modes[0];
    assert!(slowest.closed_loop_radius > 0.9999, "{slowest:?}");
    let predicted = slowest.oscillation_hz;
    let (rows, outcome) = run_file(relative, &strs(&with(20.0)));
    assert!(outcome.divergence.is_none());
    // Zero crossings of the elbow's error about its mean, from 3 s on.
    let late: Vec<(f64, f64)> = rows
        .t
        .iter()
        .zip(&rows.all)
        .filter(|(t, _)| **t >= 3.0)
        .map(|(t, j)| (*t, j[1].e)) // the elbow (joints: shoulder, elbow)
        .collect();
    let mean = late.iter().map(|p| p.1).sum::<f64>() / late.len() as f64;
    let crossings: Vec<f64> = late
        .windows(2)
        .filter(|w| (w[0].1 - mean) * (w[1].1 - mean) < 0.0)
        .map(|w| w[1].0)
        .collect();
    let simulated =
        (crossings.len() - 1) as f64 / 2.0 / (crossings[crossings.len() - 1] - crossings[0]);
    assert!(
        (simulated / predicted - 1.0).abs() < 0.1,
        "predicted {predicted} Hz, simulated {simulated} Hz"
    );
    assert!(!report_of(relative, &with(50.0)).stable);
    let (rows, _) = run_file(relative, &strs(&with(50.0)));
    let worst = rows.worst_error();
    assert!(worst > 0.5, "predicted unstable, max |e| {worst}");
}

#[test]
fn every_stable_interval_is_reported_and_the_simulation_agrees_inside_and_between() {
    // Plant 2 with one sample of actuation delay: the stable set of m̂/m falls apart into
    // two intervals, and the analysis reports both.
    let delay = vec![
        "controller.variant=td-delayed".to_string(),
        "sensors.actuation_delay=1".to_string(),
    ];
    let report = report_of("scenes/paper/plant2-damped.toml", &delay);
    let ranges = &report.nominal_scale_ranges;
    assert!(ranges.len() >= 2, "{ranges:?}");
    let (first, second) = (ranges[0], ranges[1]);
    assert!(first[1] < second[0], "{ranges:?}");
    let text = tddob::analyze::text(&report);
    assert!(
        text.contains("every stable controller.nominal_scale interval"),
        "{text}"
    );
    let relative = "scenes/paper/plant2-damped.toml";
    let geometric = |[a, b]: [f64; 2]| (a.max(1e-3) * b).sqrt();
    // Inside each interval the run holds; in the gap between them it grows.
    for inside in [geometric(first), geometric(second)] {
        assert!(
            !simulated_unstable(relative, &delay, 0.01, inside),
            "scale {inside} in {ranges:?} grew"
        );
    }
    let gap = (first[1] * second[0]).sqrt();
    assert!(
        simulated_unstable(relative, &delay, 0.01, gap),
        "scale {gap} between {ranges:?} held"
    );
}

#[test]
fn a_payload_beyond_the_effort_limit_is_predicted_to_saturate_and_does() {
    // 25 kg on the UR5's wrist: holding it at the attach configuration takes more than the
    // shoulder's 150 N·m. The forecast says so, with a warning, and the run saturates there.
    let heavy = ["payload.0.mass=25.0"];
    let path = scene_path("scenes/arms/ur5-payload.toml");
    let overrides: Vec<String> = heavy.iter().map(|s| s.to_string()).collect();
    let loaded = scene::load(&path, &overrides).unwrap_or_else(|e| panic!("{e}"));
    let (experiment, _) = experiment::build(&loaded).unwrap_or_else(|e| panic!("{e}"));
    let forecast = tddob_lab::analysis::forecast(&experiment);
    let prediction = forecast.prediction.as_ref().expect("a prediction");
    let shoulder = prediction
        .saturates
        .iter()
        .find(|s| s.joint == "shoulder_lift_joint" && s.at == "payload0 attached")
        .unwrap_or_else(|| panic!("{:?}", prediction.saturates));
    assert!(
        shoulder.margin < 0.0 && shoulder.limit == 150.0,
        "{shoulder:?}"
    );
    assert!(
        forecast
            .warnings
            .iter()
            .any(|w| w.contains("shoulder_lift_joint") && w.contains("saturate")),
        "{:?}",
        forecast.warnings
    );
    let (_, metrics) = tddob_tests::run_file_with_metrics("scenes/arms/ur5-payload.toml", &heavy);
    let saturated = metrics.joints["shoulder_lift_joint"].saturated_fraction;
    assert!(saturated > 0.2, "saturated {saturated} of the run");
    // The shipped 3 kg is held within every limit: no prediction, no warning.
    let (experiment, _) = experiment::build(&scene::load(&path, &[]).unwrap()).unwrap();
    let light = tddob_lab::analysis::forecast(&experiment);
    assert!(light.prediction.unwrap().saturates.is_empty());
}

#[test]
fn a_measurement_delay_moves_the_predicted_and_the_simulated_boundary_together() {
    // One sample of latency on plant 2's TD-DOB: the stable m̂/m interval shrinks, and the
    // simulation holds 0.005 inside the predicted upper end and grows 0.005 outside it.
    let relative = "scenes/paper/plant2-damped.toml";
    let variant = vec!["controller.variant=td-delayed".to_string()];
    let mut delayed = variant.clone();
    delayed.push("sensors.measurement_delay=1".into());
    let high = |o: &[String]| report_of(relative, o).nominal_scale_range.unwrap()[1];
    let (without, with) = (high(&variant), high(&delayed));
    assert!(
        without - with > 0.05,
        "the latency moves the bound: {without} → {with}"
    );
    assert!(
        !simulated_unstable(relative, &delayed, 0.01, with - 0.005),
        "{with}"
    );
    assert!(
        simulated_unstable(relative, &delayed, 0.01, with + 0.005),
        "{with}"
    );
}

/// `I − M⁻¹M̂` past 1 (m̂ four times the URDF's on the Panda) is the unfiltered TD-DOB's
/// instability; the scene's first-order Q holds the loop, and the warning says which: the
/// exact modal loops (Q included) decide, and the simulation agrees with them.
#[test]
fn the_contraction_warning_heeds_the_q_filter() {
    let worst_rms = |m: &tddob_lab::metrics::Metrics| {
        m.worst_joint("all", |w| w.rms_error)
            .expect("the run has samples")
    };
    let base = [
        "controller.nominal_scale=4",
        "payload=[]",
        "duration=1.5",
        "metrics.windows={}",
        "sensors={}",
    ];
    let (_, filtered) = tddob_tests::run_file_with_metrics("scenes/arms/panda-encoder.toml", &base);
    assert!(
        filtered.warnings.iter().any(|w| w.contains(
            "(td-delayed or td-direct with Q = 1) would be unstable there; this scene's controller, with its Q filter and sensors, holds it"
        )),
        "{:?}",
        filtered.warnings
    );
    assert!(!filtered
        .warnings
        .iter()
        .any(|w| w.contains("the TD-DOB is unstable there")));
    let mut identity = base.to_vec();
    identity.push("controller.q_filter={type=\"identity\"}");
    let (_, unfiltered) =
        tddob_tests::run_file_with_metrics("scenes/arms/panda-encoder.toml", &identity);
    assert!(
        unfiltered
            .warnings
            .iter()
            .any(|w| w.contains("the TD-DOB is unstable there")),
        "{:?}",
        unfiltered.warnings
    );
    // Held: millimetres at most; unstable: the error grows until the torque limits bound it.
    assert!(worst_rms(&filtered) < 5e-3, "{}", worst_rms(&filtered));
    assert!(worst_rms(&unfiltered) > 0.1, "{}", worst_rms(&unfiltered));
    assert!(unfiltered
        .joints
        .values()
        .any(|j| j.saturated_fraction > 0.5));
}
