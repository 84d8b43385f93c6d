//! Helpers for the end-to-end tests: run a scene in memory and collect its rows.

use std::path::Path;

use tddob_lab::experiment::{self, JointRow, Outcome, Row, RowSink};
use tddob_lab::scene;

/// Every row of a run, in memory.
#[derive(Default)]
pub struct Rows {
    pub t: Vec<f64>,
    /// Rows of the first joint.
    pub joint: Vec<JointRow>,
    /// Rows of every joint.
    pub all: Vec<Vec<JointRow>>,
}

impl RowSink<tddob_lab::Error> for Rows {
    fn wants(&self, _time: f64) -> experiment::Outputs {
        experiment::Outputs::ALL
    }

    fn record(&mut self, row: &Row) -> Result<(), tddob_lab::Error> {
        self.t.push(row.time);
        self.joint.push(row.joints[0]);
        self.all.push(row.joints.clone());
        Ok(())
    }
}

impl Rows {
    /// max |e| over `[start, end)`.
    pub fn max_error(&self, start: f64, end: f64) -> f64 {
        self.window(start, end)
            .map(|r| (r.q_ref - r.q).abs())
            .fold(0.0, f64::max)
    }

    /// max |e| over every joint and row (e wrapped on continuous joints).
    pub fn worst_error(&self) -> f64 {
        self.all
            .iter()
            .flatten()
            .map(|r| r.e.abs())
            .fold(0.0, f64::max)
    }

    /// Rows with `start <= t < end`.
    pub fn window(&self, start: f64, end: f64) -> impl Iterator<Item = &JointRow> {
        self.t
            .iter()
            .zip(&self.joint)
            .filter(move |(t, _)| **t >= start && **t < end)
            .map(|(_, r)| r)
    }
}

/// A shipped scene file, from the workspace root.
pub fn scene_path(relative: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(relative)
}

/// Runs a scene file with overrides and returns its rows and outcome.
pub fn run_file(relative: &str, overrides: &[&str]) -> (Rows, Outcome) {
    let (rows, outcome, _) = run_file_with_plant(relative, overrides);
    (rows, outcome)
}

/// Runs a scene file with overrides; returns its rows, outcome, and the experiment and plant
/// as they are at the end.
pub fn run_file_with_plant(relative: &str, overrides: &[&str]) -> (Rows, Outcome, Finished) {
    let path = scene_path(relative);
    let text = std::fs::read_to_string(&path).expect("shipped scene is readable");
    run_scene_text(&path, &text, overrides)
}

/// The experiment and its plant after a run.
pub type Finished = (experiment::Experiment, Box<dyn tddob_sim::Plant>);

/// Runs scene text with overrides and returns its rows and outcome.
pub fn run_text(path: &Path, text: &str, overrides: &[&str]) -> (Rows, Outcome) {
    let (rows, outcome, _) = run_scene_text(path, text, overrides);
    (rows, outcome)
}

fn run_scene_text(path: &Path, text: &str, overrides: &[&str]) -> (Rows, Outcome, Finished) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::parse(path, text, &overrides).expect("scene parses");
    let (experiment, mut plant) = experiment::build(&loaded).expect("scene builds");
    let mut rows = Rows::default();
    let twin = None;
    let outcome = experiment::run(
        &experiment,
        plant.as_mut(),
        twin,
        &mut [&mut rows],
        &Default::default(),
    )
    .expect("run completes");
    (rows, outcome, (experiment, plant))
}

/// Runs a scene file with overrides and returns its rows and its `metrics.json` content.
pub fn run_file_with_metrics(
    relative: &str,
    overrides: &[&str],
) -> (Rows, tddob_lab::metrics::Metrics) {
    let path = scene_path(relative);
    let text = std::fs::read_to_string(&path).expect("shipped scene is readable");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scene::parse(&path, &text, &overrides).expect("scene parses");
    let (experiment, mut plant) = experiment::build(&loaded).expect("scene builds");
    let mut rows = Rows::default();
    let mut twin = experiment::NoiseTwin::of(&loaded).expect("twin builds");
    let mut metrics = tddob_lab::metrics::MetricsSink::new(&experiment, twin.is_some());
    let outcome = experiment::run(
        &experiment,
        plant.as_mut(),
        twin.as_mut(),
        &mut [&mut rows, &mut metrics],
        &Default::default(),
    )
    .expect("run completes");
    let forecast = tddob_lab::analysis::forecast(&experiment);
    let m = metrics.metrics(&experiment, &forecast, &outcome, &[]);
    (rows, m)
}
