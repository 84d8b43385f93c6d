//! `tddob check`: regression runs. Runs scenes headless and in parallel, compares their metrics
//! with stored baselines under per-metric tolerances, and reports what moved.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Argument, Error, Text};
use crate::metrics::Metrics;
use crate::recording::Viewer;
use crate::{run_scene_metrics, scene, RunOptions};

/// How far a metric may move: `|new − old| ≤ absolute + relative·|old|`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    pub relative: f64,
    pub absolute: f64,
}

/// Same build, same scene: bit-identical. The slack covers only a change of compiler or CPU.
pub const DEFAULT_TOLERANCE: Tolerance = Tolerance {
    relative: 1e-9,
    absolute: 1e-12,
};

/// One stored baseline, `BASELINES/<scene name>.json`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Baseline {
    /// The scene file it was made from.
    pub scene: PathBuf,
    /// SHA-256 of the scene text when it was made.
    pub scene_hash: String,
    pub tool_version: String,
    /// Default tolerance of every metric.
    pub tolerance: Tolerance,
    /// Tolerances of single metrics, by flattened key (e.g. `joints.y.peak_torque`).
    #[serde(default)]
    pub tolerances: BTreeMap<String, Tolerance>,
    /// The metrics, flattened: dotted keys to numbers (booleans as 0/1).
    pub metrics: BTreeMap<String, f64>,
}

/// A metric that left its tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct Moved {
    pub key: String,
    /// `None` when the metric is new or gone.
    pub baseline: Option<f64>,
    pub current: Option<f64>,
}

/// What happened to one scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    Pass,
    /// Metrics moved beyond their tolerances.
    Regressed(Vec<Moved>),
    /// `--bless` wrote the baseline.
    Blessed,
    /// No baseline exists and `--bless` was not given: a regression run must not pass by
    /// accident (a mistyped `--baselines` would otherwise bless everything).
    Missing(PathBuf),
    /// The scene could not run, or its baseline is malformed (bad input): the message.
    Failed(String),
}

/// One scene's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub scene: PathBuf,
    pub name: String,
    pub status: Status,
    /// Wall time of the run, s.
    pub seconds: f64,
    /// The scene changed since its baseline was made.
    pub scene_changed: bool,
}

impl Outcome {
    pub fn is_failure(&self) -> bool {
        matches!(
            self.status,
            Status::Regressed(_) | Status::Failed(_) | Status::Missing(_)
        )
    }

    /// True for bad input (exit code 2) rather than a regression (exit code 1).
    pub fn is_bad_input(&self) -> bool {
        matches!(self.status, Status::Failed(_))
    }
}

/// Options of a check.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckOptions {
    /// Scene files, or folders searched recursively for `*.toml`.
    pub scenes: Vec<PathBuf>,
    pub baselines: PathBuf,
    /// Runs in parallel.
    pub jobs: usize,
    /// Rewrite the baselines (keeping their tolerances).
    pub bless: bool,
    /// Output folder of the runs (one subfolder per scene).
    pub out: PathBuf,
    /// Stops the check: no further scene starts, the running ones stop at their next sample.
    pub stop: crate::StopToken,
}

/// The scene files under `paths` (files, or folders searched recursively for `*.toml`),
/// each once: a file reached twice (two arguments, a symbolic link) runs once, and a symbolic
/// link that leads back into a folder being searched (a loop) is an error.
fn collect_scenes(paths: &[PathBuf]) -> Result<Vec<PathBuf>, Error> {
    fn walk(
        dir: &Path,
        ancestors: &mut Vec<PathBuf>,
        seen: &mut std::collections::BTreeSet<PathBuf>,
        out: &mut Vec<PathBuf>,
    ) -> Result<(), Error> {
        let real = dir
            .canonicalize()
            .map_err(|e| Error::unread(dir, None, e.into()))?;
        if ancestors.contains(&real) {
            return Err(Error::bad_input(
                dir,
                format!(
                    "leads back to {} (a symbolic link loop): each scene is checked once",
                    real.display()
                ),
            ));
        }
        if !seen.insert(real.clone()) {
            // A folder reached a second way: its scenes are in already.
            return Ok(());
        }
        ancestors.push(real);
        let unread = |e: std::io::Error| Error::unread(dir, None, e.into());
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(unread)?
            .map(|e| e.map(|e| e.path()).map_err(unread))
            .collect::<Result<_, _>>()?;
        entries.sort();
        for path in entries {
            if path.is_dir() {
                walk(&path, ancestors, seen, out)?;
            } else if path.extension().is_some_and(|x| x == "toml") {
                out.push(path);
            }
        }
        ancestors.pop();
        Ok(())
    }
    let mut files = Vec::new();
    let mut folders = std::collections::BTreeSet::new();
    for p in paths {
        if p.is_dir() {
            walk(p, &mut Vec::new(), &mut folders, &mut files)?;
        } else if p.is_file() {
            files.push(p.clone());
        } else if let Some(why) = tddob_model::files::not_a_file(p) {
            return Err(Error::unread(p, Some("cannot read scene"), why.into()));
        } else {
            return Err(Error::bad_input(p, "no such scene file or folder"));
        }
    }
    // Each file once, however it was reached.
    let mut real = std::collections::BTreeSet::new();
    files.retain(|f| real.insert(f.canonicalize().unwrap_or_else(|_| f.clone())));
    files.sort();
    if files.is_empty() {
        return Err(Error::usage("no scenes to check"));
    }
    Ok(files)
}

/// Metrics flattened to dotted keys: numbers, and booleans as 0/1.
pub fn flatten(metrics: &Metrics) -> BTreeMap<String, f64> {
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, f64>) {
        let key = |k: &str| {
            if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            }
        };
        match v {
            serde_json::Value::Object(map) => {
                for (k, v) in map {
                    walk(&key(k), v, out);
                }
            }
            serde_json::Value::Number(n) => {
                out.insert(prefix.to_string(), n.as_f64().unwrap_or(f64::NAN));
            }
            serde_json::Value::Bool(b) => {
                out.insert(prefix.to_string(), f64::from(u8::from(*b)));
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    walk(
        "",
        &serde_json::to_value(metrics).expect("metrics serialise"),
        &mut out,
    );
    out
}

/// The metrics that moved from `baseline` to `current`.
pub fn compare(baseline: &Baseline, current: &BTreeMap<String, f64>) -> Vec<Moved> {
    let mut moved = Vec::new();
    for (key, old) in &baseline.metrics {
        let tol = baseline.tolerances.get(key).unwrap_or(&baseline.tolerance);
        match current.get(key) {
            Some(new) if (new - old).abs() <= tol.absolute + tol.relative * old.abs() => {}
            Some(new) if new.is_nan() && old.is_nan() => {}
            new => moved.push(Moved {
                key: key.clone(),
                baseline: Some(*old),
                current: new.copied(),
            }),
        }
    }
    for (key, new) in current {
        if !baseline.metrics.contains_key(key) {
            moved.push(Moved {
                key: key.clone(),
                baseline: None,
                current: Some(*new),
            });
        }
    }
    moved
}

/// Largest baseline read, bytes.
const MAX_BASELINE_BYTES: u64 = 64 << 20;

fn read_baseline(path: &Path) -> Result<Option<Baseline>, Error> {
    if std::fs::symlink_metadata(path).is_err_and(|e| e.kind() == std::io::ErrorKind::NotFound) {
        return Ok(None);
    }
    let text = tddob_model::files::read_file(path, MAX_BASELINE_BYTES)
        .map_err(|e| Error::unread(path, Some("cannot read baseline"), e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::malformed(path, "malformed baseline", e))
}

/// Runs one scene headless and returns its metrics (also when it diverged).
fn metrics_of(scene: &Path, out: &Path, stop: &crate::StopToken) -> Result<Metrics, Error> {
    let options = RunOptions {
        overrides: Vec::new(),
        out: out.to_path_buf(),
        recording: false,
        viewer: Viewer::None,
        stop: stop.clone(),
    };
    run_scene_metrics(scene, &options)
}

fn check_one(scene_path: &Path, options: &CheckOptions) -> Result<Outcome, Error> {
    let start = Instant::now();
    let failed = |name: String, e: Error| Outcome {
        scene: scene_path.to_path_buf(),
        name,
        status: Status::Failed(e.to_string()),
        seconds: start.elapsed().as_secs_f64(),
        scene_changed: false,
    };
    let loaded = match scene::load(scene_path, &[]) {
        Ok(l) => l,
        Err(e) => return Ok(failed(scene_path.display().to_string(), e.into())),
    };
    let name = loaded.name();
    let result = (|| {
        let metrics = metrics_of(scene_path, &options.out.join(&name), &options.stop)?;
        let current = flatten(&metrics);
        let path = options.baselines.join(format!("{name}.json"));
        let stored = read_baseline(&path)?;
        let changed = stored.as_ref().is_some_and(|b| b.scene_hash != loaded.hash);
        let status = match &stored {
            Some(b) if !options.bless => {
                let moved = compare(b, &current);
                if moved.is_empty() {
                    Status::Pass
                } else {
                    Status::Regressed(moved)
                }
            }
            None if !options.bless => Status::Missing(path.clone()),
            _ => {
                let baseline = Baseline {
                    scene: scene_path.to_path_buf(),
                    scene_hash: loaded.hash.clone(),
                    tool_version: metrics.tool_version.clone(),
                    tolerance: stored.as_ref().map_or(DEFAULT_TOLERANCE, |b| b.tolerance),
                    tolerances: stored.map(|b| b.tolerances).unwrap_or_default(),
                    metrics: current,
                };
                std::fs::create_dir_all(&options.baselines)
                    .map_err(|e| Error::output_io(&options.baselines, None, e))?;
                let json = serde_json::to_string_pretty(&baseline).expect("baseline serialises");
                crate::output::write_file(&path, (json + "\n").as_bytes())?;
                Status::Blessed
            }
        };
        Ok::<_, Error>((status, changed))
    })();
    match result {
        Ok((status, scene_changed)) => Ok(Outcome {
            scene: scene_path.to_path_buf(),
            name,
            status,
            seconds: start.elapsed().as_secs_f64(),
            scene_changed,
        }),
        Err(e @ Error::Interrupted { .. }) => Err(e),
        Err(e) => Ok(failed(name, e)),
    }
}

/// Two scenes with one name would share one baseline and one output folder: an error naming
/// both files, before anything runs.
fn distinct_names(scenes: &[PathBuf]) -> Result<(), Error> {
    let mut names: BTreeMap<String, &PathBuf> = BTreeMap::new();
    for path in scenes {
        // A scene that does not load is reported as failed when it runs.
        let Ok(loaded) = scene::load(path, &[]) else {
            continue;
        };
        if let Some(other) = names.insert(loaded.name(), path) {
            return Err(Error::bad_input(
                path,
                format!(
                    "name: `{}` is also the name of {}; each scene needs its own name (its baseline is {}.json)",
                    loaded.name(),
                    other.display(),
                    loaded.name()
                ),
            ));
        }
    }
    Ok(())
}

/// Checks every scene, `options.jobs` at a time (at most the machine's parallelism); results
/// in scene-file order. Ctrl-C (or SIGTERM) starts no further scene: the outcomes of those
/// that finished come with the interrupt.
pub fn run(options: &CheckOptions) -> Result<(Vec<Outcome>, Option<Error>), Error> {
    let scenes = collect_scenes(&options.scenes)?;
    distinct_names(&scenes)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.clamp(1, crate::max_jobs()))
        .build()
        .map_err(|e| Error::argument(Argument::Jobs, None, e.to_string()))?;
    let results: Vec<Option<Result<Outcome, Error>>> = pool.install(|| {
        scenes
            .par_iter()
            .map(|s| {
                if options.stop.is_stopped() {
                    return None;
                }
                Some(check_one(s, options))
            })
            .collect()
    });
    let mut outcomes = Vec::new();
    let mut interrupted = None;
    for (scene, result) in scenes.iter().zip(results) {
        match result {
            Some(Ok(o)) => outcomes.push(o),
            Some(Err(e)) => interrupted = interrupted.or(Some(e)),
            None => {
                interrupted = interrupted.or(Some(Error::Interrupted {
                    scene: scene.clone(),
                    time: 0.0,
                }))
            }
        }
    }
    Ok((outcomes, interrupted))
}

/// A check's end: every scene's outcome, and the interrupt that stopped it, if one did.
pub struct Checked {
    pub outcomes: Vec<Outcome>,
    pub interrupted: Option<Error>,
}

impl Checked {
    /// The results' table and how many passed and failed.
    pub fn text(&self) -> String {
        let failed = self.outcomes.iter().filter(|o| o.is_failure()).count();
        format!(
            "{}{} passed, {failed} failed\n",
            table(&self.outcomes),
            self.outcomes.len() - failed
        )
    }

    /// The interrupt, else the first scene's bad input, else whether a scene failed
    /// (regressed or has no baseline).
    pub fn verdict(self) -> Result<bool, Error> {
        if let Some(e) = self.interrupted {
            return Err(e);
        }
        for o in &self.outcomes {
            if let Status::Failed(message) = &o.status {
                return Err(Error::usage(message.as_str()));
            }
        }
        Ok(self.outcomes.iter().any(Outcome::is_failure))
    }
}

/// Checks every scene ([`run`]), and writes the JUnit report `junit` of their outcomes, when
/// given (checked writable before anything runs).
pub fn check(options: &CheckOptions, junit: Option<&Path>) -> Result<Checked, Error> {
    if let Some(path) = junit {
        junit_writable(path)?;
        if crate::output::real(path).starts_with(crate::output::real(&options.out)) {
            return Err(Error::refused(
                path,
                Text::from(format!(
                    "is inside the output folder `{}` that this check replaces: choose another ",
                    options.out.display()
                ))
                .and(Argument::Junit),
            ));
        }
    }
    crate::output::check_path(&options.out, Argument::Out)?;
    if std::fs::symlink_metadata(&options.out).is_err() {
        crate::output::can_create(&options.out, Argument::Out)?;
    }
    let (outcomes, interrupted) = run(options)?;
    if let Some(path) = junit {
        write_junit(path, &outcomes)?;
    }
    Ok(Checked {
        outcomes,
        interrupted,
    })
}

fn number(v: Option<f64>) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.6e}"))
}

/// The results as a Markdown table, with every metric that moved.
pub fn table(outcomes: &[Outcome]) -> String {
    let mut out = String::from("| scene | status | time (s) | detail |\n|---|---|---:|---|\n");
    for o in outcomes {
        let (status, detail) = match &o.status {
            Status::Pass => ("pass", String::new()),
            Status::Blessed => ("blessed", String::new()),
            Status::Missing(path) => (
                "NO BASELINE",
                format!(
                    "{} does not exist; run with --bless to create it",
                    path.display()
                ),
            ),
            Status::Failed(m) => ("FAILED", m.clone()),
            Status::Regressed(moved) => (
                "REGRESSED",
                moved
                    .iter()
                    .map(|m| format!("`{}` {} → {}", m.key, number(m.baseline), number(m.current)))
                    .collect::<Vec<_>>()
                    .join("<br>"),
            ),
        };
        let note = if o.scene_changed {
            " (scene changed since its baseline)"
        } else {
            ""
        };
        out.push_str(&format!(
            "| {} | {status} | {:.2} | {detail}{note} |\n",
            o.name, o.seconds
        ));
    }
    out
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes the JUnit XML of `outcomes` to `path`, whole: a new file, or one tddob wrote
/// (its folder's marker lists it with its bytes); never another file.
pub fn write_junit(path: &Path, outcomes: &[Outcome]) -> Result<(), Error> {
    crate::output::write_owned(path, junit(outcomes).as_bytes(), JUNIT, Argument::Junit)
}

/// What `--junit` writes, in messages.
const JUNIT: &str = "JUnit report";

/// Checks, before anything runs, that `--junit` may write `path`: its folder exists and takes
/// a file, and nothing is there or a JUnit report tddob wrote.
pub fn junit_writable(path: &Path) -> Result<(), Error> {
    crate::output::file_target(path, JUNIT, Argument::Junit).map(|_| ())
}

/// The results as JUnit XML.
pub fn junit(outcomes: &[Outcome]) -> String {
    let failures = outcomes.iter().filter(|o| o.is_failure()).count();
    let total: f64 = outcomes.iter().map(|o| o.seconds).sum();
    let mut xml = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n<testsuite name=\"tddob check\" tests=\"{}\" failures=\"{failures}\" time=\"{total:.3}\">\n",
        outcomes.len()
    );
    for o in outcomes {
        xml.push_str(&format!(
            "  <testcase classname=\"tddob.check\" name=\"{}\" time=\"{:.3}\"",
            xml_escape(&o.name),
            o.seconds
        ));
        let message = match &o.status {
            Status::Regressed(moved) => Some(
                moved
                    .iter()
                    .map(|m| format!("{}: {} -> {}", m.key, number(m.baseline), number(m.current)))
                    .collect::<Vec<_>>()
                    .join("\n"),
            ),
            Status::Failed(m) => Some(m.clone()),
            Status::Missing(path) => Some(format!("no baseline {}", path.display())),
            Status::Pass | Status::Blessed => None,
        };
        match message {
            Some(m) => xml.push_str(&format!(
                ">\n    <failure message=\"metrics moved or run failed\">{}</failure>\n  </testcase>\n",
                xml_escape(&m)
            )),
            None => xml.push_str("/>\n"),
        }
    }
    xml.push_str("</testsuite>\n</testsuites>\n");
    xml
}

#[cfg(test)]
mod tests {
    use super::*;

    fn baseline(metrics: &[(&str, f64)]) -> Baseline {
        Baseline {
            scene: "s.toml".into(),
            scene_hash: String::new(),
            tool_version: String::new(),
            tolerance: Tolerance {
                relative: 1e-3,
                absolute: 1e-9,
            },
            tolerances: BTreeMap::from([(
                "loose".to_string(),
                Tolerance {
                    relative: 0.5,
                    absolute: 0.0,
                },
            )]),
            metrics: metrics.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
        }
    }

    #[test]
    fn metrics_within_tolerance_pass_and_others_are_listed() {
        let b = baseline(&[("a", 1.0), ("b", 2.0), ("loose", 10.0), ("gone", 1.0)]);
        let current = BTreeMap::from([
            ("a".to_string(), 1.0005),
            ("b".to_string(), 2.01),
            ("loose".to_string(), 14.0),
            ("new".to_string(), 3.0),
        ]);
        let moved: Vec<String> = compare(&b, &current).into_iter().map(|m| m.key).collect();
        assert_eq!(moved, ["b", "gone", "new"]);
    }

    #[test]
    fn junit_marks_regressions_as_failures() {
        let outcomes = [
            Outcome {
                scene: "a".into(),
                name: "a".into(),
                status: Status::Pass,
                seconds: 0.1,
                scene_changed: false,
            },
            Outcome {
                scene: "b".into(),
                name: "b<1>".into(),
                status: Status::Regressed(vec![Moved {
                    key: "k".into(),
                    baseline: Some(1.0),
                    current: Some(2.0),
                }]),
                seconds: 0.2,
                scene_changed: false,
            },
        ];
        let xml = junit(&outcomes);
        assert!(xml.contains("tests=\"2\" failures=\"1\""));
        assert!(xml.contains("name=\"b&lt;1&gt;\"") && xml.contains("<failure"));
    }
}
