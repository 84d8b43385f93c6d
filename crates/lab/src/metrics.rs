//! `metrics.json`: tracking and estimation figures per joint over named time windows.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::analysis::contraction::Contraction;
use crate::analysis::{Forecast, Prediction};
use crate::error::Error;
use crate::experiment::{
    Experiment, JointRow, NoiseTwin, Outcome, Row, RowSink, COLLISION_DETECTED, FIRST_CONTACT,
};
use crate::scene::LoadedScene;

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

/// Keeps what the metrics need from every row.
#[derive(Default)]
pub struct MetricsSink {
    times: Vec<f64>,
    peak_contact_force: f64,
    /// Per joint.
    rows: Vec<Vec<JointRow>>,
    /// The run has a noise-free twin (`metrics.sensor_noise`).
    measures_noise: bool,
    /// The twin, stepped once per row recorded; `None` once it has finished or diverged.
    twin: Option<NoiseTwin>,
    /// Per joint, (τ − τ_twin, e − e_twin) of each row the twin matched, in row order.
    noise: Vec<Vec<(f64, f64)>>,
    /// When and why the twin diverged while the run went on.
    twin_divergence: Option<(f64, String)>,
    /// Per row with a contact force estimate: (true, estimated) contact force, N.
    forces: Vec<([f64; 3], [f64; 3])>,
    events: Vec<EventRecord>,
}

impl MetricsSink {
    /// A sink without a noise-free twin.
    pub fn new() -> Self {
        MetricsSink::default()
    }

    /// The sink of a run of `scene`: with its noise-free twin when `metrics.sensor_noise`
    /// asks for one (built from the scene, so it needs the scene, not the experiment).
    pub fn for_scene(scene: &LoadedScene) -> Result<Self, Error> {
        let twin = NoiseTwin::of(scene)?;
        Ok(MetricsSink {
            measures_noise: twin.is_some(),
            twin,
            ..MetricsSink::default()
        })
    }

    /// Steps the twin alongside `row` and keeps the differences.
    fn record_twin(&mut self, row: &Row) {
        let Some(twin_row) = self.twin.as_mut().and_then(NoiseTwin::step) else {
            if let Some(twin) = self.twin.take() {
                self.twin_divergence = twin.divergence().cloned();
            }
            return;
        };
        self.noise.resize_with(row.joints.len(), Vec::new);
        for ((store, a), b) in self.noise.iter_mut().zip(&row.joints).zip(&twin_row.joints) {
            store.push((a.tau - b.tau, a.e - b.e));
        }
    }

    /// The sensor noise metrics of joint `i` over the rows `[first, first + count)`.
    fn sensor_noise(&self, i: usize, first: usize, count: usize) -> Option<SensorNoiseMetrics> {
        let d = self.noise.get(i)?.get(first..first + count)?;
        Some(SensorNoiseMetrics {
            torque_rms: rms(d.iter().map(|(t, _)| *t))?,
            error_rms: rms(d.iter().map(|(_, e)| *e))?,
        })
    }
}

impl<E> RowSink<E> for MetricsSink {
    fn record(&mut self, row: &Row) -> Result<(), E> {
        for (time, text) in &row.events {
            self.events.push(EventRecord {
                time: *time,
                text: text.clone(),
            });
        }
        self.times.push(row.time);
        if let Some(contact) = &row.contact {
            self.peak_contact_force = self.peak_contact_force.max(contact.force_magnitude);
            if let Some(w) = &contact.wrench {
                self.forces.push((w.force.into(), w.force_estimate.into()));
            }
        }
        self.rows.resize_with(row.joints.len(), Vec::new);
        for (store, joint) in self.rows.iter_mut().zip(&row.joints) {
            store.push(*joint);
        }
        if self.twin.is_some() {
            self.record_twin(row);
        }
        Ok(())
    }
}

/// RMS of the values; `None` for none.
fn rms(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (n > 0).then(|| (sum / n as f64).sqrt())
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
        let run_end = self.times.len() as f64 * experiment.period;
        let tail_start = 0.9 * experiment.steps as f64 * experiment.period;
        let joints = experiment
            .joints
            .iter()
            .zip(&experiment.velocity_limits)
            .enumerate()
            .map(|(i, (name, velocity_limit))| {
                // Every joint, even of a run interrupted before its first row.
                let rows: &[JointRow] = self.rows.get(i).map_or(&[], Vec::as_slice);
                let error = |r: &JointRow| r.e;
                let in_window = |start: f64, end: f64| {
                    self.times
                        .iter()
                        .zip(rows)
                        .filter(move |(t, _)| **t >= start && **t < end)
                        .map(|(_, r)| r)
                };
                let windows = experiment
                    .windows
                    .iter()
                    .map(|(w, start, end)| {
                        let e: Vec<f64> = in_window(*start, *end).map(error).collect();
                        let first = self.times.partition_point(|t| *t < *start);
                        let m = WindowMetrics {
                            start: *start,
                            end: *end,
                            samples: e.len(),
                            rms_error: rms(e.iter().copied()),
                            max_abs_error: e.iter().map(|v| v.abs()).reduce(f64::max),
                            sensor_noise: self
                                .measures_noise
                                .then(|| self.sensor_noise(i, first, e.len())),
                        };
                        (w.clone(), m)
                    })
                    .collect();
                let tail: Vec<f64> = in_window(tail_start, f64::INFINITY).map(error).collect();
                let metrics = JointMetrics {
                    windows,
                    steady_state_error: (!tail.is_empty())
                        .then(|| tail.iter().sum::<f64>() / tail.len() as f64),
                    peak_torque: rows.iter().fold(0.0, |m, r| m.max(r.tau.abs())),
                    saturated_fraction: rows.iter().filter(|r| r.saturated).count() as f64
                        / rows.len().max(1) as f64,
                    rms_estimation_error: rms(in_window(experiment.switch_on_time, f64::INFINITY)
                        .map(|r| r.d_hat - r.d_lumped)),
                    rms_external_torque_error: rms(rows.iter().map(|r| r.tau_ext_hat - r.tau_ext)),
                    peak_velocity: rows.iter().fold(0.0, |m, r| m.max(r.qd.abs())),
                    velocity_limit: *velocity_limit,
                    velocity_limit_exceeded_fraction: velocity_limit.map_or(0.0, |l| {
                        rows.iter().filter(|r| r.qd.abs() > l).count() as f64
                            / rows.len().max(1) as f64
                    }),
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
                .map(|(w, start, end)| (w.clone(), self.wrench_window(*start, *end)))
                .collect(),
        });
        EstimatorMetrics {
            kind: e.kind_name(),
            collision,
            contact_wrench,
        }
    }

    fn wrench_window(&self, start: f64, end: f64) -> WrenchWindow {
        let mut force = nalgebra::Vector3::zeros();
        let mut estimate = nalgebra::Vector3::zeros();
        let mut n = 0;
        for (t, (f, e)) in self.times.iter().zip(&self.forces) {
            if *t >= start && *t < end {
                force += nalgebra::Vector3::from(*f);
                estimate += nalgebra::Vector3::from(*e);
                n += 1;
            }
        }
        if n > 0 {
            force /= n as f64;
            estimate /= n as f64;
        }
        WrenchWindow {
            force: force.into(),
            force_estimate: estimate.into(),
            relative_error: (force.norm() > 0.0).then(|| (estimate - force).norm() / force.norm()),
        }
    }
}
