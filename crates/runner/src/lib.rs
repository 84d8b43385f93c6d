//! The `tddob` runner, on top of the lab (`tddob-lab`): the CLI, the outputs of a run, the
//! studies (check, sweep, compare, paper) and the reports (analyze, figures, plot, inspect).
//!
//! Outputs of one run, in its output folder:
//! - `trajectory.csv` (see [`trajectory`] and [`tddob_lab::signals`]),
//! - `metrics.json` ([`metrics::Metrics`]),
//! - `recording.rrd`, a Rerun recording ([`recording`]).

pub mod analyze;
pub mod check;
pub mod cli;
pub mod compare;
pub mod error;
pub mod figures;
pub mod inspect;
pub mod output;
pub mod paper;
pub mod plot;
pub mod recording;
pub mod signal;
pub mod sweep;
pub mod trajectory;

use std::path::{Path, PathBuf};

pub use error::Error;
pub use tddob_lab::{analysis, experiment, metrics, scene, signals, StopToken};

use experiment::RowSink;
use metrics::{Metrics, MetricsSink};
use recording::{RerunSink, Viewer};
use trajectory::CsvSink;

/// How to run one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// `key=value` overrides applied to the scene before it is checked.
    pub overrides: Vec<String>,
    /// Output folder; created if missing.
    pub out: PathBuf,
    /// Write `recording.rrd` (and stream to `viewer`).
    pub recording: bool,
    pub viewer: Viewer,
    /// Stops the run at its next sample, outputs written (Ctrl-C, SIGTERM).
    pub stop: StopToken,
}

/// What a finished run wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RunReport {
    pub metrics: Metrics,
    pub out: PathBuf,
}

/// Runs the scene at `path` and writes its outputs into `options.out`. A diverged run still
/// writes every output up to the divergence and then returns [`Error::Diverged`].
pub fn run_scene(path: &Path, options: &RunOptions) -> Result<RunReport, Error> {
    let (metrics, outcome) = run_and_write(path, options, None, &mut [])?;
    if let Some((time, message)) = outcome.divergence {
        return Err(Error::Diverged {
            scene: path.to_path_buf(),
            time,
            message,
        });
    }
    interrupted(path, &outcome)?;
    Ok(RunReport {
        metrics,
        out: options.out.clone(),
    })
}

/// As [`run_scene`], for batch runs (check, sweep, compare, paper): a divergence is a result,
/// `metrics.diverged`, not an error. An interrupt still is one.
pub fn run_scene_metrics(path: &Path, options: &RunOptions) -> Result<Metrics, Error> {
    let (metrics, outcome) = run_and_write(path, options, None, &mut [])?;
    interrupted(path, &outcome)?;
    Ok(metrics)
}

/// A shared recording a run also writes into, under `prefix` (`compare/<controller>`).
pub struct SharedRecording<'a> {
    pub rec: &'a rerun::RecordingStream,
    /// The file it writes, for error messages.
    pub path: &'a Path,
    pub prefix: String,
}

/// As [`run_scene_metrics`], also writing the run into `shared`.
pub fn run_scene_shared(
    path: &Path,
    options: &RunOptions,
    shared: &SharedRecording,
) -> Result<Metrics, Error> {
    let (metrics, outcome) = run_and_write(path, options, Some(shared), &mut [])?;
    interrupted(path, &outcome)?;
    Ok(metrics)
}

/// As [`run_scene_metrics`], also streaming every row to `sink` (e.g. a Python caller's
/// in-memory trajectory). Returns the metrics and how the run ended.
pub fn run_scene_with_sink(
    path: &Path,
    options: &RunOptions,
    sink: &mut dyn RowSink<Error>,
) -> Result<(Metrics, experiment::Outcome), Error> {
    run_and_write(path, options, None, &mut [sink])
}

fn interrupted(path: &Path, outcome: &experiment::Outcome) -> Result<(), Error> {
    match outcome.interrupted {
        Some(time) => Err(Error::Interrupted {
            scene: path.to_path_buf(),
            time,
        }),
        None => Ok(()),
    }
}

/// The most runs (`-j`) tddob runs at once: the machine's parallelism.
pub fn max_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// How many runs a batch (check, sweep) runs at once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Jobs {
    pub run: usize,
    /// The number asked for, when it was more than the machine runs at once ([`max_jobs`]):
    /// `run` is then that.
    pub capped_from: Option<usize>,
}

/// The fewest runs at once a batch may be asked for.
pub const MIN_JOBS: usize = 1;

/// The runs at once that `requested` asks for (`None`: the machine's parallelism): at least
/// [`MIN_JOBS`], and never more than the machine runs at once (a million must not start a
/// million threads).
pub fn jobs(requested: Option<usize>) -> Result<Jobs, Error> {
    let cores = max_jobs();
    match requested {
        Some(n) if n < MIN_JOBS => Err(Error::argument(
            error::Argument::Jobs,
            None,
            format!("must be >= {MIN_JOBS}, got {n}"),
        )),
        Some(n) if n > cores => Ok(Jobs {
            run: cores,
            capped_from: Some(n),
        }),
        Some(n) => Ok(Jobs {
            run: n,
            capped_from: None,
        }),
        None => Ok(Jobs {
            run: cores,
            capped_from: None,
        }),
    }
}

/// A run's output folder when none is given: `out/<scene name>`.
pub fn default_out(scene: &Path, overrides: &[String]) -> Result<PathBuf, Error> {
    Ok(PathBuf::from("out").join(scene::load(scene, overrides)?.name()))
}

impl RunReport {
    /// Each joint's figures on a line (`rms|e|`, steady-state e, peak |τ|), then the folder
    /// written.
    pub fn text(&self) -> String {
        let figure = |v: Option<f64>| v.map_or_else(|| "–".to_string(), |v| format!("{v:.3e}"));
        let mut text = String::new();
        for (joint, m) in &self.metrics.joints {
            text.push_str(&format!(
                "{joint}: rms|e| {}, steady-state e {}, peak |tau| {:.3e}\n",
                figure(m.windows.get("all").and_then(|w| w.rms_error)),
                figure(m.steady_state_error),
                m.peak_torque
            ));
        }
        text.push_str(&format!(
            "wrote {}\n",
            one_line(&self.out.display().to_string())
        ));
        text
    }
}

/// A warning on stderr, on one line; a stderr that cannot be written (a closed pipe) loses it,
/// never the command (`eprintln!` would panic).
pub(crate) fn warn(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "warning: {}", one_line(text));
}

/// A message on one line: newlines and other control characters (which a path may hold)
/// escaped, so that a message is always exactly one line.
pub fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// The pre-run analysis of `experiment`, on a thread of its own so that Ctrl-C (or SIGTERM)
/// during it is not ignored: `stop` skips the forecast (the run then stops at its first
/// sample, with its outputs written). A panic in the analysis is a panic here.
fn interruptible_forecast(
    experiment: &experiment::Experiment,
    stop: &StopToken,
) -> analysis::Forecast {
    use std::sync::mpsc::RecvTimeoutError;
    let (sender, answer) = std::sync::mpsc::channel();
    let copy = experiment.clone();
    let spawned = std::thread::Builder::new()
        .name("forecast".into())
        .spawn(move || {
            let _ = sender.send(analysis::forecast(&copy));
        });
    let Ok(handle) = spawned else {
        return analysis::forecast(experiment);
    };
    loop {
        match answer.recv_timeout(std::time::Duration::from_millis(20)) {
            Ok(forecast) => return forecast,
            Err(RecvTimeoutError::Disconnected) => {
                if let Err(panic) = handle.join() {
                    std::panic::resume_unwind(panic);
                }
                return analysis::Forecast::default();
            }
            Err(RecvTimeoutError::Timeout) => {
                if stop.is_stopped() {
                    // Left to end with the process; its result is not needed.
                    return analysis::Forecast::default();
                }
            }
        }
    }
}

/// Runs the scene and writes all its outputs, however the run ended. Everything is checked
/// before the first byte is written; the outputs go into a staging folder that replaces
/// `options.out` at the end (see [`output::Staged`]), so a failed start leaves an earlier run
/// as it was. No message names the staging folder.
fn run_and_write(
    path: &Path,
    options: &RunOptions,
    shared: Option<&SharedRecording>,
    extra: &mut [&mut dyn RowSink<Error>],
) -> Result<(Metrics, experiment::Outcome), Error> {
    let scene = scene::load(path, &options.overrides)?;
    let (experiment, mut plant) = experiment::build(&scene)?;
    let twin = experiment::NoiseTwin::of(&scene)?;
    let metrics = MetricsSink::new(&experiment, twin.is_some());
    let mut warnings = Vec::new();
    let viewer = if options.recording {
        recording::reachable_viewer(&options.viewer, &mut warnings)?
    } else {
        Viewer::None
    };
    let forecast = interruptible_forecast(&experiment, &options.stop);
    let staged = output::Staged::new(&options.out)?;
    write_staged(
        &staged,
        &experiment,
        plant.as_mut(),
        twin,
        &forecast,
        metrics,
        &viewer,
        options,
        shared,
        extra,
        warnings,
    )
    .map_err(|e| staged.unstage(e))
    .and_then(|done| {
        staged.commit()?;
        Ok(done)
    })
}

#[allow(clippy::too_many_arguments)]
fn write_staged(
    staged: &output::Staged,
    experiment: &experiment::Experiment,
    plant: &mut dyn tddob_sim::Plant,
    mut twin: Option<experiment::NoiseTwin>,
    forecast: &analysis::Forecast,
    mut metrics: MetricsSink,
    viewer: &Viewer,
    options: &RunOptions,
    shared: Option<&SharedRecording>,
    extra: &mut [&mut dyn RowSink<Error>],
    mut warnings: Vec<String>,
) -> Result<(Metrics, experiment::Outcome), Error> {
    let dir = staged.path().to_path_buf();
    let mut csv = CsvSink::create(&dir.join(output::TRAJECTORY), &experiment.joints)?;
    let layout = recording::Layout::of(experiment);
    let arm = plant.arm();
    let mut rerun = if options.recording {
        Some(RerunSink::create(
            &dir.join(output::RECORDING),
            &experiment.name,
            arm,
            viewer,
            &layout,
        )?)
    } else {
        None
    };
    let mut shared = shared
        .map(|s| RerunSink::attach(s.rec.clone(), s.path, &s.prefix, arm, &layout))
        .transpose()?;
    let outcome = {
        let mut sinks: Vec<&mut dyn RowSink<Error>> = vec![&mut csv, &mut metrics];
        if let Some(r) = rerun.as_mut() {
            sinks.push(r);
        }
        if let Some(r) = shared.as_mut() {
            sinks.push(r);
        }
        for sink in extra.iter_mut() {
            sinks.push(&mut **sink);
        }
        experiment::run(experiment, plant, twin.as_mut(), &mut sinks, &options.stop)
    };
    // Flush what was recorded even when the run failed part-way.
    let csv_done = csv.finish();
    let rerun_done = rerun.map_or(Ok(None), RerunSink::finish);
    let shared_done = shared.map_or(Ok(None), RerunSink::finish);
    let outcome = outcome?;
    csv_done?;
    warnings.extend(rerun_done?);
    shared_done?;
    let metrics = metrics.metrics(experiment, forecast, &outcome, &warnings);
    let json = serde_json::to_string_pretty(&metrics).expect("metrics serialise to JSON");
    let metrics_path = dir.join(output::METRICS);
    std::fs::write(&metrics_path, json + "\n")
        .map_err(|e| Error::output_io(&metrics_path, None, e))?;
    Ok((metrics, outcome))
}
