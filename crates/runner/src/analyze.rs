//! `tddob analyze`: the lab's analysis of a scene ([`tddob_lab::analysis`]) as text and figures.

use std::path::{Path, PathBuf};

use tddob_lab::analysis::{Configuration, Report};

use crate::error::{Argument, Error};

/// Most configurations `analyze` samples along an arm's reference (each costs an analysis).
pub const MAX_SAMPLES: usize = 1000;

/// `analyze`'s arguments.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalyzeOptions {
    /// `key=value` overrides of the scene.
    pub overrides: Vec<String>,
    /// Configurations sampled along an arm's reference (besides q0 and the payloads), at most
    /// [`MAX_SAMPLES`]; 0 is taken as 1.
    pub samples: usize,
    /// Stops the analysis (Ctrl-C, SIGTERM).
    pub stop: crate::StopToken,
}

/// The analysis of the scene at `scene`, its arguments checked first; an interrupt ends it
/// ([`interruptible`]).
pub fn run(scene: &Path, options: &AnalyzeOptions) -> Result<Report, Error> {
    if options.samples > MAX_SAMPLES {
        return Err(Error::argument(
            Argument::Samples,
            None,
            format!("must be <= {MAX_SAMPLES}, got {}", options.samples),
        ));
    }
    let loaded = crate::scene::load(scene, &options.overrides)?;
    let (experiment, _plant) = crate::experiment::build(&loaded)?;
    interruptible(&experiment, options.samples.max(1), &options.stop).ok_or(
        Error::InterruptedEarly {
            scene: scene.to_path_buf(),
        },
    )
}

/// Writes `report.json` and the figures into the folder `dir`, which replaces an older one
/// whole (see [`crate::output::Staged`]).
pub fn write(report: &Report, dir: &Path) -> Result<(), Error> {
    let staged = crate::output::Staged::new(dir)?;
    let file = staged.path().join(crate::output::REPORT);
    let json = serde_json::to_string_pretty(report).expect("report serialises");
    std::fs::write(&file, format!("{json}\n"))
        .map_err(|e| Error::output_io(&file, None, e))
        .and_then(|()| figures(report, staged.path()))
        .map_err(|e| staged.unstage(e))?;
    staged.commit().map(|_| ())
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

/// The analysis of `experiment` on a thread of its own, so that Ctrl-C (or SIGTERM), through
/// `stop`, ends it: `None` when interrupted. A panic in the analysis is a panic here.
pub fn interruptible(
    experiment: &tddob_lab::Experiment,
    samples: usize,
    stop: &crate::StopToken,
) -> Option<Report> {
    use std::sync::mpsc::RecvTimeoutError;
    let (sender, answer) = std::sync::mpsc::channel();
    let copy = experiment.clone();
    let spawned = std::thread::Builder::new()
        .name("analysis".into())
        .spawn(move || {
            let _ = sender.send(tddob_lab::analysis::analyze(&copy, samples));
        });
    let Ok(handle) = spawned else {
        return Some(tddob_lab::analysis::analyze(experiment, samples));
    };
    loop {
        match answer.recv_timeout(std::time::Duration::from_millis(20)) {
            Ok(report) => return Some(report),
            Err(RecvTimeoutError::Disconnected) => {
                if let Err(panic) = handle.join() {
                    std::panic::resume_unwind(panic);
                }
                return None;
            }
            Err(RecvTimeoutError::Timeout) => {
                if stop.is_stopped() {
                    return None;
                }
            }
        }
    }
}

/// The per-joint sensor noise as text lines (none when the sensors add no noise).
fn noise_text(report: &Report) -> String {
    report
        .noise
        .iter()
        .filter(|(_, n)| n.torque_rms > 0.0)
        .map(|(joint, n)| {
            format!(
                "sensor noise, {joint}: torque {:.4e} RMS, tracking error {:.4e} RMS\n",
                n.torque_rms, n.error_rms
            )
        })
        .collect()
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
        out.push_str(&noise_text(report));
        if !report.noise_trade_off.is_empty() {
            out.push_str("\nsensor noise against disturbance rejection (first-order Q):\n| Q bandwidth (rad/s) | RMS torque noise | RMS error from noise | abs(e/τ_ext) at 1 Hz | RMS error from the sine disturbances |\n|---:|---:|---:|---:|---:|\n");
            for t in &report.noise_trade_off {
                out.push_str(&format!(
                    "| {} | {:.4e} | {:.4e} | {:.4e} | {:.4e} |\n",
                    t.q_bandwidth
                        .map_or("Q = 1".to_string(), |w| format!("{w:.1}")),
                    t.torque_rms,
                    t.error_rms,
                    t.disturbance_to_error_1hz,
                    t.disturbance_error_rms
                ));
            }
            if let Some(w) = report.recommended_q_bandwidth {
                out.push_str(&format!(
                    "least total tracking error: {}\n",
                    w.map_or("Q = 1".to_string(), |w| format!("Q bandwidth {w:.1} rad/s"))
                ));
            }
        }
        if report.nominal_scale_ranges.len() > 1 {
            let all: Vec<String> = report
                .nominal_scale_ranges
                .iter()
                .map(|r| range(Some(*r)))
                .collect();
            out.push_str(&format!(
                "every stable controller.nominal_scale interval at the scene's period: {}\n",
                all.join(", ")
            ));
        }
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
        out.push_str(&noise_text(report));
        for sat in &report.saturates {
            out.push_str(&format!(
                "SATURATES: {} at {} (t = {:.3} s) holds with {:.4} N·m, limit {:.4} N·m (margin {:.4})\n",
                sat.joint, sat.at, sat.time, sat.holding_torque, sat.limit, sat.margin
            ));
        }
        for c in &report.configurations {
            let slowest = &c.modes[0];
            let limiting = c
                .modes
                .iter()
                .max_by(|a, b| a.closed_loop_radius.total_cmp(&b.closed_loop_radius))
                .unwrap_or(slowest);
            out.push_str(&format!(
                "{} (t = {:.3} s{}): contraction {:.4}, λ {:.4} … {:.4}, observer λ_min/T = {:.1} rad/s vs outer loop {:.1} rad/s, limiting mode radius {:.6} (mostly {}, joint damping {:.4e}/s), nominal_scale {}\n",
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
                limiting.damping,
                range(c.nominal_scale_range),
            ));
        }
        for h in &report.friction_holds {
            out.push_str(&format!(
                "FRICTION: at {} the mode of {} (λ {:.4}) is unstable without friction (radius {:.6}; it needs a damping of {:.4e}/s, has {:.4e}/s): Coulomb friction damps it below |q̇| ≈ {:.3e} rad/s, and the verdict depends on it\n",
                h.at, h.dominant_joint, h.lambda, h.linear_radius, h.critical_damping, h.damping, h.velocity_amplitude
            ));
        }
    }
    out
}

/// The report's figures: the Bode magnitude of disturbance → error of every variant (sampled
/// solid, the paper's continuous formula dashed) for a linear plant; for an arm the contraction
/// radius and the limiting mode's closed-loop radius along the run. Written as `stem.svg` and
/// `stem.png` in `dir`; returns the stems.
pub fn figures(report: &Report, dir: &Path) -> Result<Vec<PathBuf>, Error> {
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
        let stem = dir.join(crate::output::DISTURBANCE_TO_ERROR);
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
                notes: Vec::new(),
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
        let stem = dir.join(crate::output::RADIUS_ALONG_THE_RUN);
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
                notes: Vec::new(),
            },
            &stem,
        )?;
        written.push(stem);
    }
    if let Some(stem) = trade_off_figure(report, dir)? {
        written.push(stem);
    }
    Ok(written)
}

/// The TD-DOB's trade-off over first-order Q bandwidths: RMS torque noise from the sensors
/// against |e/τ_ext| at 1 Hz (log-log), Q = 1 marked apart.
fn trade_off_figure(
    report: &Report,
    dir: &std::path::Path,
) -> Result<Option<std::path::PathBuf>, crate::Error> {
    use crate::figures::{write, Figure, Series};
    let (q, identity): (Vec<_>, Vec<_>) = report
        .noise_trade_off
        .iter()
        .filter(|t| t.torque_rms > 0.0 && t.torque_rms.is_finite())
        .partition(|t| t.q_bandwidth.is_some());
    if q.is_empty() {
        return Ok(None);
    }
    let mut series = vec![Series::line(
        "first-order Q, bandwidth rising to the right",
        q.iter().map(|t| t.torque_rms).collect(),
        q.iter().map(|t| t.disturbance_to_error_1hz).collect(),
        0,
    )];
    series.push(Series {
        label: "Q = 1".into(),
        x: identity.iter().map(|t| t.torque_rms).collect(),
        y: identity
            .iter()
            .map(|t| t.disturbance_to_error_1hz)
            .collect(),
        dashed: false,
        colour: 3,
        points: true,
    });
    // Every other point's bandwidth: the low end of the log grid bunches up.
    let notes = q
        .iter()
        .step_by(2)
        .filter_map(|t| {
            let w = t.q_bandwidth?;
            let text = if w >= 10.0 {
                format!("{w:.0} rad/s")
            } else {
                format!("{w:.2} rad/s")
            };
            Some((t.torque_rms, t.disturbance_to_error_1hz, text))
        })
        .collect();
    let stem = dir.join(crate::output::NOISE_TRADE_OFF);
    write(
        &Figure {
            title: format!(
                "{}: sensor noise against disturbance rejection",
                report.scene
            ),
            x_label: "RMS torque noise (N·m or N)".into(),
            y_label: "|e / τ_ext| at 1 Hz".into(),
            log_x: true,
            log_y: true,
            series,
            legend: crate::figures::SeriesLabelPosition::UpperRight,
            markers: Vec::new(),
            notes,
        },
        &stem,
    )?;
    Ok(Some(stem))
}
