//! `metrics.json`: tracking and estimation figures per joint over named time windows,
//! accumulated as the rows of a run arrive.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::analysis::contraction::Contraction;
use crate::analysis::{Forecast, Prediction};
use crate::experiment::{
    Experiment, Outcome, Outputs, Row, RowSink, COLLISION_DETECTED, FIRST_CONTACT,
};

/// Tracking error over one window.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct WindowMetrics {
    /// Window start and end, s.
    pub start: f64,
    pub end: f64,
    /// Samples in the window.
    pub samples: usize,
    /// RMS of e = q_ref − q, rad (m); `null` when the window holds no sample (a run that
    /// ended before it), never 0.
    pub rms_error: Option<f64>,
    /// max |e|, rad (m); `null` likewise.
    pub max_abs_error: Option<f64>,
    /// What the sensor noise caused in the window, measured against the noise-free twin
    /// (`metrics.sensor_noise`); absent without a twin, `null` where the twin does not cover
    /// the window (it diverged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_noise: Option<Option<SensorNoiseMetrics>>,
}

/// The RMS differences between a run and its noise-free twin over a window: the measured
/// counterpart of the analysis's `noise` (`tddob analyze`).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
pub struct SensorNoiseMetrics {
    /// RMS of τ − τ_twin, N·m (N).
    pub torque_rms: f64,
    /// RMS of e − e_twin, rad (m).
    pub error_rms: f64,
}

/// The figures of one joint.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct JointMetrics {
    pub windows: BTreeMap<String, WindowMetrics>,
    /// Mean e over the last 10 % of the run, rad (m); `null` for a run that ended before.
    pub steady_state_error: Option<f64>,
    /// max |τ| applied, N·m (N).
    pub peak_torque: f64,
    /// Fraction of samples at the torque limit.
    pub saturated_fraction: f64,
    /// RMS of d̂ − d_lumped after switch-on, N·m (N); `null` when the run ended before.
    pub rms_estimation_error: Option<f64>,
    /// RMS of τ̂_ext − τ_ext over the run, N·m (N): how well `[estimator]` measures the true
    /// external torque.
    #[serde(default)]
    pub rms_external_torque_error: Option<f64>,
    /// max |q̇|, rad/s (m/s).
    pub peak_velocity: f64,
    /// The URDF velocity limit, if any, and the fraction of samples above it.
    pub velocity_limit: Option<f64>,
    pub velocity_limit_exceeded_fraction: f64,
}

/// The whole `metrics.json`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct Metrics {
    pub scene: String,
    /// SHA-256 of the scene text and overrides.
    pub scene_hash: String,
    pub variant: String,
    pub tool_version: String,
    pub control_period: f64,
    /// Simulated time covered by the rows, s.
    pub simulated_time: f64,
    pub diverged: bool,
    /// Why and when the run diverged.
    pub divergence: Option<String>,
    /// Simulated time at which Ctrl-C stopped the run, s.
    pub interrupted_at: Option<f64>,
    /// Largest sum of contact normal forces on the arm, N (0 without contact).
    pub peak_contact_force: f64,
    /// Warnings raised while building the experiment.
    pub warnings: Vec<String>,
    /// The TD-DOB's predicted contraction `I − M⁻¹M̂` at q0 and at each payload attach.
    #[serde(default)]
    pub contraction: Vec<Contraction>,
    /// What `tddob analyze` predicts for the run.
    #[serde(default)]
    pub prediction: Option<Prediction>,
    /// The external-torque estimator, its collision detection and contact wrench.
    #[serde(default)]
    pub estimator: Option<EstimatorMetrics>,
    /// Every event of the run (DOB on, payloads, first contact, detections), in order.
    #[serde(default)]
    pub events: Vec<EventRecord>,
    pub joints: BTreeMap<String, JointMetrics>,
}

/// An event at a time, s.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct EventRecord {
    pub time: f64,
    pub text: String,
}

/// How the `[estimator]` did.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct EstimatorMetrics {
    /// `momentum` or `td-dob`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Collision detection against the true first contact; `null` without a threshold.
    pub collision: Option<CollisionMetrics>,
    /// The contact wrench estimate at `contact_link`; `null` without one.
    pub contact_wrench: Option<WrenchMetrics>,
}

/// Collision detection against the true external forces: Rapier's contacts and the scene's
/// wrench pulses.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct CollisionMetrics {
    /// When an external force (a contact or a wrench) first acted, s; `null` if none did.
    pub first_contact: Option<f64>,
    /// Every time a detection started, s.
    pub detections: Vec<f64>,
    /// First detection at or after the first contact minus the first contact, s.
    pub detection_delay: Option<f64>,
    /// Detections before the first contact (all of them in a run without contact).
    pub false_positives: usize,
}

/// The estimated contact wrench `F̂ = (Jᵀ)⁺τ̂_ext` against Rapier's, per metric window.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct WrenchMetrics {
    pub link: String,
    /// Rank, conditioning and blind directions of the link's Jacobian at q0.
    #[serde(flatten)]
    pub identifiability: Option<crate::experiment::estimator::Identifiability>,
    pub windows: BTreeMap<String, WrenchWindow>,
}

/// Mean contact force over one window, world frame.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct WrenchWindow {
    /// The true external force on the arm (contacts and wrench pulses), N.
    pub force: [f64; 3],
    /// The estimate, N.
    pub force_estimate: [f64; 3],
    /// `|F̂ − F| / |F|` of the means; `null` without contact.
    pub relative_error: Option<f64>,
}

impl Metrics {
    /// The largest `f` of window `window` over the joints that have a value there; `None`
    /// when none has.
    pub fn worst_joint(&self, window: &str, f: fn(&WindowMetrics) -> Option<f64>) -> Option<f64> {
        self.joints
            .values()
            .filter_map(|j| j.windows.get(window).and_then(f))
            .reduce(f64::max)
    }
}

/// Sums over the rows of one window and one joint.
#[derive(Clone, Debug, Default)]
struct WindowSums {
    samples: usize,
    /// Σe², rad² (m²).
    error_squares: f64,
    /// max |e|.
    max_abs_error: Option<f64>,
    /// Rows the noise-free twin matched, and Σ(τ − τ_twin)², Σ(e − e_twin)².
    twin_samples: usize,
    torque_noise_squares: f64,
    error_noise_squares: f64,
}

/// Sums over every row of one joint.
#[derive(Clone, Debug)]
struct JointSums {
    rows: usize,
    peak_torque: f64,
    saturated: usize,
    /// Σe and the count over the last 10 % of the run.
    tail_error_sum: f64,
    tail_samples: usize,
    /// Σ(d̂ − d_lumped)² and the count after switch-on.
    estimation_squares: f64,
    estimation_samples: usize,
    /// Σ(τ̂_ext − τ_ext)².
    external_squares: f64,
    peak_velocity: f64,
    over_velocity_limit: usize,
}

impl Default for JointSums {
    fn default() -> Self {
        JointSums {
            rows: 0,
            peak_torque: 0.0,
            saturated: 0,
            // The sum of no value is −0.0, as `Iterator::sum` has it.
            tail_error_sum: -0.0,
            tail_samples: 0,
            estimation_squares: 0.0,
            estimation_samples: 0,
            external_squares: 0.0,
            peak_velocity: 0.0,
            over_velocity_limit: 0,
        }
    }
}

/// The sums of the contact force and its estimate over one window.
#[derive(Clone, Debug, Default)]
struct WrenchSums {
    force: nalgebra::Vector3<f64>,
    estimate: nalgebra::Vector3<f64>,
    samples: usize,
}

/// The metrics of a run, accumulated as its rows arrive: memory bounded by the number of
/// windows (and of events), whatever the run's length.
pub struct MetricsSink {
    /// Window bounds `[start, end)`, s, in the experiment's order.
    windows: Vec<(f64, f64)>,
    /// Windows by start time, the next one to open, and those open at the last row.
    by_start: Vec<usize>,
    next_window: usize,
    open: Vec<usize>,
    /// Per window, per joint.
    window_sums: Vec<Vec<WindowSums>>,
    /// Per window.
    wrench_sums: Vec<WrenchSums>,
    joints: Vec<JointSums>,
    velocity_limits: Vec<Option<f64>>,
    tail_start: f64,
    switch_on_time: f64,
    rows: usize,
    peak_contact_force: f64,
    /// The run has a noise-free twin (`metrics.sensor_noise`).
    measures_noise: bool,
    /// τ and e of the last row per joint, for the twin's differences.
    last: Vec<(f64, f64)>,
    /// The twin has ended (diverged) while the run went on.
    twin_ended: bool,
    /// When and why the twin diverged.
    twin_divergence: Option<(f64, String)>,
    events: Vec<EventRecord>,
    /// The contact force estimate is scored.
    scores_wrench: bool,
}

impl MetricsSink {
    /// The sink of a run of `experiment`; `sensor_noise` when a noise-free twin is stepped
    /// beside it ([`NoiseTwin::of`] of the scene, `metrics.sensor_noise`).
    pub fn new(experiment: &Experiment, sensor_noise: bool) -> Self {
        let n = experiment.joints.len();
        let windows: Vec<(f64, f64)> = experiment
            .windows
            .iter()
            .map(|(_, start, end)| (*start, *end))
            .collect();
        let mut by_start: Vec<usize> = (0..windows.len()).collect();
        by_start.sort_by(|a, b| windows[*a].0.total_cmp(&windows[*b].0));
        MetricsSink {
            window_sums: vec![vec![WindowSums::default(); n]; windows.len()],
            wrench_sums: vec![WrenchSums::default(); windows.len()],
            open: Vec::with_capacity(windows.len()),
            windows,
            by_start,
            next_window: 0,
            joints: vec![JointSums::default(); n],
            velocity_limits: experiment.velocity_limits.clone(),
            tail_start: 0.9 * experiment.steps as f64 * experiment.period,
            switch_on_time: experiment.switch_on_time,
            rows: 0,
            peak_contact_force: 0.0,
            measures_noise: sensor_noise,
            last: vec![(0.0, 0.0); n],
            twin_ended: false,
            twin_divergence: None,
            events: Vec::new(),
            scores_wrench: experiment.estimator.contact_force_link().is_some(),
        }
    }

    /// Opens the windows that start by `t` and closes those that ended: `open` is then every
    /// window with `start ≤ t < end`.
    fn advance_windows(&mut self, t: f64) {
        while let Some(&w) = self.by_start.get(self.next_window) {
            if self.windows[w].0 > t {
                break;
            }
            self.open.push(w);
            self.next_window += 1;
        }
        let windows = &self.windows;
        self.open.retain(|&w| t < windows[w].1);
    }
}

/// `acc` with `v`, the larger of the two.
fn max_of(acc: Option<f64>, v: f64) -> Option<f64> {
    Some(acc.map_or(v, |m| m.max(v)))
}

impl<E> RowSink<E> for MetricsSink {
    fn wants(&self, _time: f64) -> Outputs {
        Outputs {
            wrench: self.scores_wrench,
            ..Outputs::default()
        }
    }

    fn record(&mut self, row: &Row) -> Result<(), E> {
        for (time, text) in &row.events {
            self.events.push(EventRecord {
                time: *time,
                text: text.to_string(),
            });
        }
        let t = row.time;
        self.rows += 1;
        self.advance_windows(t);
        let wrench = row.contact.as_ref().and_then(|c| {
            self.peak_contact_force = self.peak_contact_force.max(c.force_magnitude);
            c.wrench.as_ref()
        });
        for &w in &self.open {
            for (sums, r) in self.window_sums[w].iter_mut().zip(&row.joints) {
                sums.samples += 1;
                sums.error_squares += r.e * r.e;
                sums.max_abs_error = max_of(sums.max_abs_error, r.e.abs());
            }
            if let Some(sample) = wrench {
                let sums = &mut self.wrench_sums[w];
                sums.force += sample.force;
                sums.estimate += sample.force_estimate;
                sums.samples += 1;
            }
        }
        for (((sums, r), limit), last) in self
            .joints
            .iter_mut()
            .zip(&row.joints)
            .zip(&self.velocity_limits)
            .zip(&mut self.last)
        {
            sums.rows += 1;
            sums.peak_torque = sums.peak_torque.max(r.tau.abs());
            sums.saturated += usize::from(r.saturated);
            if t >= self.tail_start {
                sums.tail_error_sum += r.e;
                sums.tail_samples += 1;
            }
            if t >= self.switch_on_time {
                let d = r.d_hat - r.d_lumped;
                sums.estimation_squares += d * d;
                sums.estimation_samples += 1;
            }
            let x = r.tau_ext_hat - r.tau_ext;
            sums.external_squares += x * x;
            sums.peak_velocity = sums.peak_velocity.max(r.qd.abs());
            sums.over_velocity_limit += usize::from(limit.is_some_and(|l| r.qd.abs() > l));
            *last = (r.tau, r.e);
        }
        Ok(())
    }

    /// Takes the twin's differences for the windows of the row just recorded; a diverged twin
    /// row ends them (the windows from there have no `sensor_noise`).
    fn record_twin(&mut self, twin: &Row) {
        if self.twin_ended {
            return;
        }
        if let Some(divergence) = &twin.divergence {
            self.twin_ended = true;
            self.twin_divergence = Some(divergence.clone());
            return;
        }
        for &w in &self.open {
            for ((sums, (tau, e)), b) in self.window_sums[w]
                .iter_mut()
                .zip(&self.last)
                .zip(&twin.joints)
            {
                let (dt, de) = (tau - b.tau, e - b.e);
                sums.twin_samples += 1;
                sums.torque_noise_squares += dt * dt;
                sums.error_noise_squares += de * de;
            }
        }
    }
}

/// RMS of a sum of `count` squares; `None` for none.
fn rms(squares: f64, count: usize) -> Option<f64> {
    (count > 0).then(|| (squares / count as f64).sqrt())
}

impl MetricsSink {
    /// The metrics of the rows recorded so far, with what the analysis forecast and the
    /// warnings of the run's outputs (`extra_warnings`, e.g. an unreachable viewer).
    pub fn metrics(
        &self,
        experiment: &Experiment,
        forecast: &Forecast,
        outcome: &Outcome,
        extra_warnings: &[String],
    ) -> Metrics {
        // k·T, as the rows' t and `interrupted_at` are.
        let run_end = self.rows as f64 * experiment.period;
        let joints = experiment
            .joints
            .iter()
            .zip(&self.joints)
            .zip(&experiment.velocity_limits)
            .enumerate()
            .map(|(i, ((name, sums), velocity_limit))| {
                let windows = experiment
                    .windows
                    .iter()
                    .zip(&self.window_sums)
                    .map(|((w, start, end), per_joint)| {
                        let s = &per_joint[i];
                        let noise = (s.twin_samples == s.samples).then_some(()).and_then(|()| {
                            Some(SensorNoiseMetrics {
                                torque_rms: rms(s.torque_noise_squares, s.twin_samples)?,
                                error_rms: rms(s.error_noise_squares, s.twin_samples)?,
                            })
                        });
                        let m = WindowMetrics {
                            start: *start,
                            end: *end,
                            samples: s.samples,
                            rms_error: rms(s.error_squares, s.samples),
                            max_abs_error: s.max_abs_error,
                            sensor_noise: self.measures_noise.then_some(noise),
                        };
                        (w.clone(), m)
                    })
                    .collect();
                let rows = sums.rows.max(1) as f64;
                let metrics = JointMetrics {
                    windows,
                    steady_state_error: (sums.tail_samples > 0)
                        .then(|| sums.tail_error_sum / sums.tail_samples as f64),
                    peak_torque: sums.peak_torque,
                    saturated_fraction: sums.saturated as f64 / rows,
                    rms_estimation_error: rms(sums.estimation_squares, sums.estimation_samples),
                    rms_external_torque_error: rms(sums.external_squares, sums.rows),
                    peak_velocity: sums.peak_velocity,
                    velocity_limit: *velocity_limit,
                    velocity_limit_exceeded_fraction: velocity_limit
                        .map_or(0.0, |_| sums.over_velocity_limit as f64 / rows),
                };
                (name.clone(), metrics)
            })
            .collect();
        let mut warnings: Vec<String> = [&experiment.warnings, &forecast.warnings, extra_warnings]
            .into_iter()
            .flatten()
            .cloned()
            .collect();
        if let Some((t, why)) = &self.twin_divergence {
            warnings.push(format!(
                "metrics.sensor_noise: the noise-free twin diverged at t = {t:.4} s ({why}) while the run went on: a window's sensor_noise is null from there"
            ));
        }
        Metrics {
            scene: experiment.name.clone(),
            scene_hash: experiment.scene_hash.clone(),
            variant: experiment.variant.name(),
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            control_period: experiment.period,
            simulated_time: run_end,
            diverged: outcome.divergence.is_some(),
            divergence: outcome
                .divergence
                .as_ref()
                .map(|(t, m)| format!("t = {t:.4} s: {m}")),
            interrupted_at: outcome.interrupted,
            peak_contact_force: self.peak_contact_force,
            warnings,
            contraction: forecast.contraction.clone(),
            prediction: forecast.prediction.clone(),
            estimator: Some(self.estimator_metrics(experiment)),
            events: self.events.clone(),
            joints,
        }
    }

    fn estimator_metrics(&self, experiment: &Experiment) -> EstimatorMetrics {
        let e = &experiment.estimator;
        let collision = e.detects_collisions().then(|| {
            let times = |text: &str| -> Vec<f64> {
                self.events
                    .iter()
                    .filter(|ev| ev.text == text)
                    .map(|ev| ev.time)
                    .collect()
            };
            let first_contact = times(FIRST_CONTACT).first().copied();
            let detections = times(COLLISION_DETECTED);
            let before = |t: &&f64| first_contact.is_none_or(|c| **t < c);
            CollisionMetrics {
                first_contact,
                detection_delay: first_contact
                    .and_then(|c| detections.iter().find(|t| **t >= c).map(|t| t - c)),
                false_positives: detections.iter().filter(before).count(),
                detections,
            }
        });
        let contact_wrench = e.contact_link.as_ref().map(|(_, name)| WrenchMetrics {
            link: name.clone(),
            identifiability: e.identifiability.clone(),
            windows: experiment
                .windows
                .iter()
                .enumerate()
                .map(|(i, (w, _, _))| (w.clone(), self.wrench_window(i)))
                .collect(),
        });
        EstimatorMetrics {
            kind: e.kind_name(),
            collision,
            contact_wrench,
        }
    }

    fn wrench_window(&self, window: usize) -> WrenchWindow {
        let sums = &self.wrench_sums[window];
        let (mut force, mut estimate) = (sums.force, sums.estimate);
        if sums.samples > 0 {
            force /= sums.samples as f64;
            estimate /= sums.samples as f64;
        }
        WrenchWindow {
            force: force.into(),
            force_estimate: estimate.into(),
            relative_error: (force.norm() > 0.0).then(|| (estimate - force).norm() / force.norm()),
        }
    }
}
