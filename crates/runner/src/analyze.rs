//! `tddob analyze`: the paper's analysis of a scene, predicted before it is simulated.
//!
//! Linear plants (and the paper plant on the Rapier arm): the exact sampled closed loop of the
//! law that runs (`tddob-analysis`), its poles and spectral radius, the stable interval of
//! `controller.nominal_scale` for the scene's period and as T → 0 (the paper's formulas), and
//! the frequency responses of every member of the unified structure with the same gains.
//! Arms: `M(q)` at q0, at each payload attach and along the reference; the modes of `M⁻¹M̂`,
//! each a single-joint loop with `m̂/m = λᵢ`, their closed-loop radius, and the interval of
//! `nominal_scale` that keeps every mode stable.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use tddob_analysis::single::{interval_of, stable_interval, ClosedLoop, Integrator};
use tddob_analysis::{continuous, log_grid, modes, LinearPlant, Response};
use tddob_control::{Compensation, JointLaw};
use tddob_sim::robot::Inertial;
use tddob_sim::Plant;

use crate::experiment::{controller::compensation, reference_at, Experiment};
use crate::scene::{PlantSpec, Variant};

/// One curve of a frequency response.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    pub frequency_hz: Vec<f64>,
    /// |H| of the sampled loop.
    pub magnitude: Vec<f64>,
    pub phase_deg: Vec<f64>,
    /// The paper's continuous formula with the delay e^{−sT}.
    pub continuous_magnitude: Vec<f64>,
    pub continuous_phase_deg: Vec<f64>,
}

/// One mode of `M⁻¹M̂` at one configuration.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ModeReport {
    /// Effective m̂/m of the mode.
    pub lambda: f64,
    /// The joint that moves most in it.
    pub dominant_joint: String,
    pub shape: Vec<f64>,
    /// Spectral radius of the mode's sampled loop (PD, Q filter, T of the scene).
    pub closed_loop_radius: f64,
    /// The frequency of that loop's dominant pole, `|arg z|/(2πT)`, Hz: what a lightly damped
    /// mode rings at.
    pub oscillation_hz: f64,
}

/// An arm configuration the analysis linearises at.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Configuration {
    /// `initial`, `payload<i> attached` or `reference`.
    pub at: String,
    /// s.
    pub time: f64,
    /// DOF order, rad (m).
    pub q: Vec<f64>,
    /// Payload links carried there.
    pub payload: Vec<String>,
    /// Spectral radius of `I − M⁻¹M̂`.
    pub contraction_radius: f64,
    pub modes: Vec<ModeReport>,
    /// λ_min/T, rad/s: how fast the slowest mode's estimate converges.
    pub observer_bandwidth: f64,
    /// √K_p of the fastest joint, rad/s.
    pub outer_loop_bandwidth: f64,
    /// The interval of `controller.nominal_scale` that keeps every mode here stable.
    pub nominal_scale_range: Option<[f64; 2]>,
}

/// What `tddob analyze` reports (`--json` prints it).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    pub scene: String,
    pub variant: String,
    /// Every predicted loop (every mode at every configuration for an arm) is stable.
    pub stable: bool,
    /// The largest pole modulus over the predicted loops.
    pub spectral_radius: f64,
    /// The interval of `controller.nominal_scale` (m̂/m for a linear plant with m̂ = m)
    /// over which the prediction stays stable, at the scene's period.
    pub nominal_scale_range: Option<[f64; 2]>,
    /// The same from the paper's continuous formulas as T → 0 (linear plants).
    pub nominal_scale_range_continuous: Option<[f64; 2]>,
    /// Poles of the linear loop, `[re, im]`.
    pub eigenvalues: Vec<[f64; 2]>,
    /// Per response, per variant of the unified structure (linear plants).
    pub frequency_response: BTreeMap<String, BTreeMap<String, Curve>>,
    /// Arms only.
    pub configurations: Vec<Configuration>,
}

/// The linear plant of a scene, if it has one.
pub fn linear_plant(experiment: &Experiment) -> Option<LinearPlant> {
    match &experiment.scene.scene.plant {
        PlantSpec::Linear(l) => Some(LinearPlant {
            mass: l.mass,
            damping: l.damping,
            stiffness: l.stiffness,
        }),
        PlantSpec::Urdf(u) => u.linear.as_ref().map(|l| LinearPlant {
            mass: l.mass,
            damping: l.damping,
            stiffness: l.stiffness,
        }),
    }
}

fn delay(experiment: &Experiment) -> usize {
    experiment.scene.scene.sensors.actuation_delay
}

/// How the scene's plant is integrated: exactly (the linear plants' RK4), or by Rapier's
/// semi-implicit Euler at `physics_dt`.
fn integrator(experiment: &Experiment) -> Integrator {
    match &experiment.scene.scene.plant {
        PlantSpec::Linear(_) => Integrator::Exact,
        PlantSpec::Urdf(u) => Integrator::SemiImplicitEuler {
            substeps: (experiment.period / u.physics_dt).round() as usize,
        },
    }
}

/// The sampled loop of `plant` under `law` as the scene simulates it.
fn closed_loop(experiment: &Experiment, plant: &LinearPlant, law: &JointLaw) -> Option<ClosedLoop> {
    ClosedLoop::with_integrator(
        plant,
        law,
        experiment.period,
        delay(experiment),
        integrator(experiment),
    )
    .ok()
}

/// The law of joint `i` with its m̂ replaced.
fn with_inertia(law: &JointLaw, nominal_inertia: f64) -> JointLaw {
    JointLaw {
        nominal_inertia,
        ..*law
    }
}

fn degrees(z: tddob_analysis::Complex<f64>) -> f64 {
    z.arg().to_degrees()
}

/// An interval found on the searched grid, its ends at the grid's edges read as unbounded:
/// 0 below, infinity (`null` in JSON) above.
fn open_ends(interval: Option<[f64; 2]>) -> Option<[f64; 2]> {
    interval.map(|[a, b]| {
        [
            if a <= 1.0001e-3 { 0.0 } else { a },
            if b >= 0.9999e2 { f64::INFINITY } else { b },
        ]
    })
}

/// The linear loop's prediction: poles, radius, and the stable scale intervals.
fn linear(
    experiment: &Experiment,
    plant: &LinearPlant,
) -> (Option<ClosedLoop>, Option<[f64; 2]>, Option<[f64; 2]>) {
    let law = experiment.controller.joints[0].law;
    let scale = experiment.scene.scene.controller.nominal_scale;
    let base = law.nominal_inertia / scale;
    let build = |s: f64| closed_loop(experiment, plant, &with_inertia(&law, base * s));
    let interval = open_ends(stable_interval(build, scale));
    let continuous = open_ends(interval_of(
        |s| continuous::stable_as_period_vanishes(plant, &law, base * s),
        scale,
    ));
    (build(scale), interval, continuous)
}

/// Frequency responses of every variant of the family, with the scene's gains, m̂ and Q.
fn responses(
    experiment: &Experiment,
    plant: &LinearPlant,
) -> BTreeMap<String, BTreeMap<String, Curve>> {
    let law = experiment.controller.joints[0].law;
    let period = experiment.period;
    let q_filter = match law.compensation {
        Compensation::Observer { q_filter, .. } => q_filter,
        _ => tddob_control::QFilter::Identity,
    };
    let grid = log_grid(0.01, 0.5 / period, 200);
    let mut out: BTreeMap<String, BTreeMap<String, Curve>> = BTreeMap::new();
    // The members of the unified structure: every variant but the model-based references.
    for variant in Variant::ALL.into_iter().filter(|v| !v.is_model_based()) {
        if variant == Variant::TdHighGain && q_filter != tddob_control::QFilter::Identity {
            continue;
        }
        let member = JointLaw {
            compensation: compensation(variant, q_filter),
            ..law
        };
        let Some(l) = closed_loop(experiment, plant, &member) else {
            continue;
        };
        for response in Response::ALL {
            let discrete: Vec<_> = grid.iter().map(|f| l.response(response, *f)).collect();
            let paper: Vec<_> = grid
                .iter()
                .map(|f| continuous::response(plant, &member, period, response, *f))
                .collect();
            out.entry(response.name().to_string()).or_default().insert(
                variant.name().to_string(),
                Curve {
                    frequency_hz: grid.clone(),
                    magnitude: discrete.iter().map(|z| z.norm()).collect(),
                    phase_deg: discrete.iter().map(|z| degrees(*z)).collect(),
                    continuous_magnitude: paper.iter().map(|z| z.norm()).collect(),
                    continuous_phase_deg: paper.iter().map(|z| degrees(*z)).collect(),
                },
            );
        }
    }
    out
}

/// The interval of m̂/m over which a mode loop (plant `1/s²`, joint `i`'s law) is stable.
fn mode_interval(experiment: &Experiment, i: usize) -> Option<[f64; 2]> {
    let unit = LinearPlant {
        mass: 1.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    let law = experiment.controller.joints[i].law;
    open_ends(stable_interval(
        |s| closed_loop(experiment, &unit, &with_inertia(&law, s)),
        1.0,
    ))
}

/// The moments an arm is analysed at: `(label, time, payloads active then)`.
fn moments(experiment: &Experiment, samples: usize) -> Vec<(String, f64)> {
    let s = &experiment.scene.scene;
    let mut out = vec![("initial".to_string(), 0.0)];
    for (i, p) in s.payload.iter().enumerate() {
        out.push((format!("payload{i} attached"), p.attach));
    }
    for k in 1..=samples {
        out.push((
            "reference".to_string(),
            s.duration * k as f64 / (samples + 1) as f64,
        ));
    }
    out
}

/// Linearises the arm at each moment; `samples` reference samples besides q0 and the payloads.
fn arm_configurations(
    experiment: &Experiment,
    plant: &mut dyn Plant,
    samples: usize,
) -> Vec<Configuration> {
    let s = &experiment.scene.scene;
    let Some(arm) = plant.arm_mut() else {
        return Vec::new();
    };
    let n = experiment.joints.len();
    let q0 = arm.positions();
    let zero = vec![0.0; n];
    let m_hat = &experiment.nominal_inertia;
    let scale = s.controller.nominal_scale;
    // Joints with the same law (but for m̂) share the interval: compute each once.
    let unit_law = |i: usize| with_inertia(&experiment.controller.joints[i].law, 1.0);
    let mut intervals: Vec<Option<[f64; 2]>> = Vec::with_capacity(n);
    for i in 0..n {
        let known = (0..i).find(|&j| unit_law(j) == unit_law(i));
        intervals.push(match known {
            Some(j) => intervals[j],
            None => mode_interval(experiment, i),
        });
    }
    let unit = LinearPlant {
        mass: 1.0,
        damping: 0.0,
        stiffness: 0.0,
    };
    let omega = experiment
        .controller
        .joints
        .iter()
        .map(|j| j.law.gains.kp)
        .fold(0.0, f64::max)
        .sqrt();
    let mut out = Vec::new();
    for (at, time) in moments(experiment, samples) {
        let q: Vec<f64> = experiment
            .references
            .iter()
            .map(|r| reference_at(r, time, experiment.period).position)
            .collect();
        let q = if at == "initial" { q0.clone() } else { q };
        let carried: Vec<(usize, Inertial, String)> = s
            .payload
            .iter()
            .filter(|p| p.attach <= time && time < p.detach)
            .filter_map(|p| {
                let link = arm.model.link_index(&p.link)?;
                let inertial = Inertial {
                    mass: p.mass,
                    com: Vector3::from(p.com),
                    inertia: Matrix3::from_diagonal(&Vector3::from(p.inertia)),
                };
                Some((link, inertial, p.link.clone()))
            })
            .collect();
        arm.set_state(&q, &zero);
        let extra: Vec<(usize, Inertial)> = carried.iter().map(|(l, i, _)| (*l, *i)).collect();
        let Some(found) = modes::modes(&arm.mass_matrix_with(&extra), m_hat) else {
            continue;
        };
        let reports: Vec<ModeReport> = found
            .iter()
            .map(|m| {
                let law = experiment.controller.joints[m.dominant_joint].law;
                let l = closed_loop(experiment, &unit, &with_inertia(&law, m.lambda));
                let pole = l.as_ref().map(|l| l.dominant_pole());
                ModeReport {
                    lambda: m.lambda,
                    dominant_joint: experiment.joints[m.dominant_joint].clone(),
                    shape: m.shape.clone(),
                    closed_loop_radius: l.map_or(f64::NAN, |l| l.spectral_radius()),
                    oscillation_hz: pole.map_or(f64::NAN, |z| {
                        z.arg().abs() / (std::f64::consts::TAU * experiment.period)
                    }),
                }
            })
            .collect();
        let range = found.iter().try_fold([0.0, f64::INFINITY], |[lo, hi], m| {
            let [a, b] = intervals[m.dominant_joint]?;
            Some([
                f64::max(lo, scale * a / m.lambda),
                f64::min(hi, scale * b / m.lambda),
            ])
        });
        out.push(Configuration {
            at,
            time,
            q,
            payload: carried.into_iter().map(|(_, _, name)| name).collect(),
            contraction_radius: modes::contraction_radius(&found),
            observer_bandwidth: found.first().map_or(0.0, |m| m.lambda) / experiment.period,
            outer_loop_bandwidth: omega,
            nominal_scale_range: range.filter(|[lo, hi]| lo < hi),
            modes: reports,
        });
    }
    arm.set_state(&q0, &zero);
    out
}

/// What a run records of the analysis (`metrics.json` key `prediction`).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Prediction {
    pub stable: bool,
    pub spectral_radius: f64,
    /// `[low, high]`; `null` for an upper end beyond the searched grid (1e2).
    pub nominal_scale_range: Option<[Option<f64>; 2]>,
}

impl Prediction {
    /// The short form of a report.
    pub fn of(report: &Report) -> Self {
        Prediction {
            stable: report.stable,
            spectral_radius: report.spectral_radius,
            nominal_scale_range: report
                .nominal_scale_range
                .map(|[a, b]| [Some(a), b.is_finite().then_some(b)]),
        }
    }
}

/// The full analysis of a built scene; `samples` reference samples for an arm.
pub fn analyze(experiment: &Experiment, plant: &mut dyn Plant, samples: usize) -> Report {
    let mut report = Report {
        scene: experiment.scene.name(),
        variant: experiment.variant.name().to_string(),
        stable: true,
        spectral_radius: 0.0,
        nominal_scale_range: None,
        nominal_scale_range_continuous: None,
        eigenvalues: Vec::new(),
        frequency_response: BTreeMap::new(),
        configurations: Vec::new(),
    };
    if let Some(lp) = linear_plant(experiment) {
        let (l, interval, continuous) = linear(experiment, &lp);
        if let Some(l) = l {
            report.spectral_radius = l.spectral_radius();
            report.eigenvalues = l.eigenvalues().iter().map(|z| [z.re, z.im]).collect();
        }
        report.nominal_scale_range = interval;
        report.nominal_scale_range_continuous = continuous;
        if samples > 0 {
            report.frequency_response = responses(experiment, &lp);
        }
    } else {
        report.configurations = arm_configurations(experiment, plant, samples);
        report.spectral_radius = report
            .configurations
            .iter()
            .flat_map(|c| c.modes.iter().map(|m| m.closed_loop_radius))
            .fold(0.0, f64::max);
        report.nominal_scale_range = report
            .configurations
            .iter()
            .try_fold([0.0, f64::INFINITY], |[lo, hi], c| {
                let [a, b] = c.nominal_scale_range?;
                Some([f64::max(lo, a), f64::min(hi, b)])
            })
            .filter(|[lo, hi]| lo < hi);
    }
    report.stable = report.spectral_radius < 1.0;
    report
}

fn range(r: Option<[f64; 2]>) -> String {
    let end = |v: f64| {
        if v.is_finite() {
            format!("{v:.4}")
        } else {
            "∞".into()
        }
    };
    r.map_or_else(
        || "none".to_string(),
        |[a, b]| format!("[{}, {})", end(a), end(b)),
    )
}

/// The report as text.
pub fn text(report: &Report) -> String {
    let mut out = format!(
        "{} ({}): predicted {} (spectral radius {:.6})\nstable controller.nominal_scale: {} at the scene's period",
        report.scene,
        report.variant,
        if report.stable { "stable" } else { "UNSTABLE" },
        report.spectral_radius,
        range(report.nominal_scale_range),
    );
    if report.configurations.is_empty() {
        out.push_str(&format!(
            "; {} as T → 0 (the paper's formulas)\n",
            range(report.nominal_scale_range_continuous)
        ));
        let mut poles: Vec<String> = report
            .eigenvalues
            .iter()
            .filter(|z| z[0].hypot(z[1]) > 1e-9)
            .map(|z| format!("{:.4}{:+.4}i", z[0], z[1]))
            .collect();
        poles.dedup();
        out.push_str(&format!("poles (z): {}\n", poles.join(", ")));
        if let Some(curves) = report.frequency_response.get("disturbance_to_error") {
            out.push_str("\n|e/τ_ext| (sampled loop), m/N or rad/(N·m):\n| variant | 0.1 Hz | 1 Hz | 10 Hz |\n|---|---:|---:|---:|\n");
            for (variant, c) in curves {
                let at = |f: f64| {
                    let i = c
                        .frequency_hz
                        .iter()
                        .position(|x| *x >= f)
                        .unwrap_or(c.frequency_hz.len() - 1);
                    c.magnitude[i]
                };
                out.push_str(&format!(
                    "| {variant} | {:.3e} | {:.3e} | {:.3e} |\n",
                    at(0.1),
                    at(1.0),
                    at(10.0)
                ));
            }
        }
    } else {
        out.push('\n');
        for c in &report.configurations {
            let slowest = &c.modes[0];
            let limiting = c
                .modes
                .iter()
                .max_by(|a, b| a.closed_loop_radius.total_cmp(&b.closed_loop_radius))
                .unwrap_or(slowest);
            out.push_str(&format!(
                "{} (t = {:.3} s{}): contraction {:.4}, λ {:.4} … {:.4}, observer λ_min/T = {:.1} rad/s vs outer loop {:.1} rad/s, limiting mode radius {:.6} (mostly {}), nominal_scale {}\n",
                c.at,
                c.time,
                if c.payload.is_empty() { String::new() } else { format!(", payload on {}", c.payload.join(", ")) },
                c.contraction_radius,
                slowest.lambda,
                c.modes.last().map_or(0.0, |m| m.lambda),
                c.observer_bandwidth,
                c.outer_loop_bandwidth,
                limiting.closed_loop_radius,
                limiting.dominant_joint,
                range(c.nominal_scale_range),
            ));
        }
    }
    out
}

/// The report's figures: the Bode magnitude of disturbance → error of every variant (sampled
/// solid, the paper's continuous formula dashed) for a linear plant; for an arm the contraction
/// radius and the limiting mode's closed-loop radius along the run. Written as `stem.svg` and
/// `stem.png` in `dir`; returns the stems.
pub fn figures(
    report: &Report,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, crate::Error> {
    use crate::figures::{write, Figure, Series};
    let mut written = Vec::new();
    if let Some(curves) = report.frequency_response.get("disturbance_to_error") {
        let mut series = Vec::new();
        for (k, (variant, c)) in curves.iter().enumerate() {
            series.push(Series {
                label: variant.clone(),
                x: c.frequency_hz.clone(),
                y: c.magnitude.clone(),
                dashed: false,
                colour: k,
                points: false,
            });
            series.push(Series {
                label: String::new(),
                x: c.frequency_hz.clone(),
                y: c.continuous_magnitude.clone(),
                dashed: true,
                colour: k,
                points: false,
            });
        }
        series.push(Series {
            label: "dashed: the paper's formula with e^(-sT)".into(),
            x: Vec::new(),
            y: Vec::new(),
            dashed: true,
            colour: 7,
            points: false,
        });
        let stem = dir.join("disturbance_to_error");
        write(
            &Figure {
                title: format!(
                    "{}: disturbance → tracking error, every variant",
                    report.scene
                ),
                x_label: "frequency (Hz)".into(),
                y_label: "|e / τ_ext| (m/N or rad/(N·m))".into(),
                log_x: true,
                log_y: true,
                series,
                legend: crate::figures::SeriesLabelPosition::UpperRight,
                markers: Vec::new(),
            },
            &stem,
        )?;
        written.push(stem);
    }
    if !report.configurations.is_empty() {
        let mut along: Vec<&Configuration> = report.configurations.iter().collect();
        along.sort_by(|a, b| a.time.total_cmp(&b.time));
        let t: Vec<f64> = along.iter().map(|c| c.time).collect();
        let limiting: Vec<f64> = along
            .iter()
            .map(|c| {
                c.modes
                    .iter()
                    .map(|m| m.closed_loop_radius)
                    .fold(0.0, f64::max)
            })
            .collect();
        let stem = dir.join("radius_along_the_run");
        write(
            &Figure {
                title: format!("{}: predicted radii along the run", report.scene),
                x_label: "time (s)".into(),
                y_label: "spectral radius".into(),
                log_x: false,
                log_y: false,
                series: vec![
                    Series {
                        label: "contraction I − M⁻¹M̂".into(),
                        x: t.clone(),
                        y: along.iter().map(|c| c.contraction_radius).collect(),
                        dashed: false,
                        colour: 0,
                        points: false,
                    },
                    Series {
                        label: "limiting mode, closed loop".into(),
                        x: t.clone(),
                        y: limiting,
                        dashed: false,
                        colour: 3,
                        points: false,
                    },
                    Series {
                        label: "stability limit".into(),
                        x: vec![t[0], *t.last().unwrap_or(&t[0])],
                        y: vec![1.0, 1.0],
                        dashed: true,
                        colour: 7,
                        points: false,
                    },
                ],
                legend: crate::figures::SeriesLabelPosition::LowerRight,
                markers: Vec::new(),
            },
            &stem,
        )?;
        written.push(stem);
    }
    Ok(written)
}
