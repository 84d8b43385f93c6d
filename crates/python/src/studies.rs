//! Whole runs and studies: `run`, `compare`, `sweep`, `analyze`, `inspect`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use numpy::PyArray2;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyMapping};

use tddob::recording::Viewer;
use tddob::RunOptions;
use tddob_lab::experiment::{NoiseTwin, Outcome};
use tddob_lab::metrics::{Metrics, MetricsSink};
use tddob_lab::{analysis, scene, StopToken};

use crate::convert::{
    array, count, flag, grid_values, key, locks, optional_path, overrides, path, paths, strings,
    to_py, type_name, Trajectory,
};
use crate::model::Model;
use crate::{detached, error, usage, DivergedError, Error, Keywords};

/// A folder of our own under the system's temporary folder, removed on drop.
pub(crate) struct TempDir(PathBuf);

impl TempDir {
    pub fn new(kind: &str) -> Result<Self, Error> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let path = std::env::temp_dir().join(format!(
            "tddob-python-{kind}-{}-{n}-{nanos}",
            std::process::id()
        ));
        std::fs::create_dir_all(&path).map_err(|e| Error::output_io(&path, None, e))?;
        Ok(TempDir(path))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What a finished (or diverged) run hands to Python.
struct Finished {
    trajectory: Trajectory,
    metrics: Metrics,
    outcome: Outcome,
    out: Option<PathBuf>,
}

/// The header of a written `trajectory.csv`: exactly the CLI's column names.
fn written_header(path: &Path) -> Result<Vec<String>, Error> {
    let unread = |e: csv::Error| Error::unread(path, None, std::io::Error::from(e).into());
    let mut reader = csv::Reader::from_path(path).map_err(unread)?;
    let header = reader.headers().map_err(unread)?;
    Ok(header.iter().map(str::to_string).collect())
}

fn run_in_memory(path: &Path, overrides: &[String], stop: &StopToken) -> Result<Finished, Error> {
    let loaded = scene::load(path, overrides)?;
    let (experiment, mut plant) = tddob_lab::build(&loaded)?;
    let forecast = analysis::forecast(&experiment);
    let mut trajectory = Trajectory::new(tddob::trajectory::header(&experiment.joints));
    let mut twin = NoiseTwin::of(&loaded)?;
    let mut metrics = MetricsSink::new(&experiment, twin.is_some());
    let outcome = tddob_lab::run::<Error>(
        &experiment,
        plant.as_mut(),
        twin.as_mut(),
        &mut [&mut trajectory, &mut metrics],
        stop,
    )?;
    let metrics = metrics.metrics(&experiment, &forecast, &outcome, &[]);
    Ok(Finished {
        trajectory,
        metrics,
        outcome,
        out: None,
    })
}

fn run_to_folder(
    path: &Path,
    overrides: Vec<String>,
    out: PathBuf,
    recording: bool,
    stop: &StopToken,
) -> Result<Finished, Error> {
    let options = RunOptions {
        overrides,
        out: out.clone(),
        recording,
        viewer: Viewer::None,
        stop: stop.clone(),
    };
    let mut trajectory = Trajectory::default();
    let (metrics, outcome) = tddob::run_scene_with_sink(path, &options, &mut trajectory)?;
    trajectory.header = written_header(&out.join(tddob::output::TRAJECTORY))?;
    trajectory
        .columns
        .resize_with(trajectory.header.len(), Vec::new);
    Ok(Finished {
        trajectory,
        metrics,
        outcome,
        out: Some(out),
    })
}

/// `DivergedError` with the partial run attached.
pub(crate) fn diverged(
    py: Python<'_>,
    scene: &Path,
    (time, message): (f64, String),
    trajectory: Bound<'_, PyDict>,
    metrics: Option<Bound<'_, PyAny>>,
    warnings: Vec<String>,
) -> PyErr {
    let text = Error::Diverged {
        scene: scene.to_path_buf(),
        time,
        message,
    }
    .render(&Keywords);
    let err = DivergedError::new_err(text);
    let value = err.value(py);
    let attached = (|| -> PyResult<()> {
        value.setattr("trajectory", trajectory)?;
        value.setattr("metrics", metrics)?;
        value.setattr("time", time)?;
        value.setattr("warnings", warnings)?;
        Ok(())
    })();
    match attached {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// Runs a scene: `{"trajectory", "metrics", "warnings", "out"}` (the Python `run` wraps it).
#[pyfunction]
#[pyo3(name = "_run", signature = (scene, set=None, out=None, recording=None), text_signature = "(scene, set=None, out=None, recording=False)")]
pub fn run_scene<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    set: Option<&Bound<'py, PyAny>>,
    out: Option<&Bound<'py, PyAny>>,
    recording: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let recording = recording.map_or(Ok(false), |r| flag(r, "recording"))?;
    let scene = path(scene, "scene")?;
    let out = optional_path(out, "out")?;
    let overrides = overrides(set)?;
    if recording && out.is_none() {
        return Err(PyValueError::new_err(
            "recording=True writes recording.rrd and needs out=FOLDER",
        ));
    }
    let path = scene.clone();
    let finished = detached(py, move |stop| match out {
        None => run_in_memory(&path, &overrides, stop),
        Some(out) => run_to_folder(&path, overrides, out, recording, stop),
    })?
    .map_err(error)?;
    let Finished {
        trajectory,
        metrics,
        outcome,
        out,
    } = finished;
    if let Some(time) = outcome.interrupted {
        return Err(error(Error::Interrupted { scene, time }));
    }
    let trajectory = trajectory.to_dict(py)?;
    let metrics_py = to_py(py, &metrics)?;
    if let Some(divergence) = outcome.divergence {
        return Err(diverged(
            py,
            &scene,
            divergence,
            trajectory,
            Some(metrics_py),
            metrics.warnings.clone(),
        ));
    }
    let result = PyDict::new(py);
    result.set_item("trajectory", trajectory)?;
    result.set_item("metrics", metrics_py)?;
    result.set_item("warnings", metrics.warnings.clone())?;
    result.set_item("out", out)?;
    Ok(result)
}

/// One scene under several controller variants: `{variant: metrics dict, or None if it
/// diverged}`, in the order given. Without `out` the runs go to a temporary folder that is
/// removed afterwards.
#[pyfunction]
#[pyo3(signature = (scene, controllers, set=None, out=None, recording=None), text_signature = "(scene, controllers, set=None, out=None, recording=False)")]
pub fn compare<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    controllers: &Bound<'py, PyAny>,
    set: Option<&Bound<'py, PyAny>>,
    out: Option<&Bound<'py, PyAny>>,
    recording: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let recording = recording.map_or(Ok(false), |r| flag(r, "recording"))?;
    let scene = path(scene, "scene")?;
    let out = optional_path(out, "out")?;
    let overrides = overrides(set)?;
    let controllers = strings(controllers, "controllers")?;
    let entries = detached(py, move |stop| -> Result<_, Error> {
        let temp;
        let folder = match &out {
            Some(o) => o.clone(),
            None => {
                temp = TempDir::new("compare")?;
                temp.path().join("compare")
            }
        };
        tddob::compare::run(&scene, &controllers, &overrides, &folder, recording, stop)
    })?
    .map_err(error)?;
    let result = PyDict::new(py);
    for entry in entries {
        let metrics = entry.metrics.as_ref().map(|m| to_py(py, m)).transpose()?;
        result.set_item(entry.controller, metrics)?;
    }
    Ok(result)
}

/// A scene over a grid of overrides, in parallel on `jobs` threads: `{"rows", "warnings"}`,
/// one row per run as in `summary.json`'s `runs` (`run`, `values`, `diverged`,
/// `max_abs_error`, `rms_error`, `metrics` flattened), and the runs' warnings, each once with
/// the runs it came from (`runs 0, 2: ...`).
#[pyfunction]
#[pyo3(name = "_sweep", signature = (scene, grid, set=None, jobs=None, out=None, shard=None))]
#[allow(clippy::too_many_arguments)]
pub fn sweep<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    grid: &Bound<'py, PyAny>,
    set: Option<&Bound<'py, PyAny>>,
    jobs: Option<&Bound<'py, PyAny>>,
    out: Option<&Bound<'py, PyAny>>,
    shard: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scene = path(scene, "scene")?;
    let out = optional_path(out, "out")?;
    let overrides = overrides(set)?;
    let mut axes = Vec::new();
    let grid = grid.cast::<PyMapping>().map_err(|_| {
        PyTypeError::new_err(format!(
            "grid: give a dict {{key: [values]}}, e.g. {{\"controller.kp\": [50, 100]}}, got {}",
            type_name(grid)
        ))
    })?;
    for item in grid.items()?.iter() {
        let (raw, values): (Bound<'py, PyAny>, Bound<'py, PyAny>) = item.extract()?;
        let key = key(&raw, "grid", "override names such as \"controller.kp\"")?;
        let values = grid_values(&key, &values)?;
        if key.trim().is_empty() || values.is_empty() {
            return Err(usage(format!(
                "grid {}: needs a key and at least one value",
                serde_json::to_string(&key).expect("a string serialises")
            )));
        }
        axes.push(tddob::sweep::Axis {
            key: key.trim().to_string(),
            values,
        });
    }
    if axes.is_empty() {
        return Err(usage(
            "grid: give at least one axis {key: [values]}, e.g. {\"controller.kp\": [50, 100]}"
                .into(),
        ));
    }
    let shard = shard.filter(|s| !s.is_none()).map(shard_of).transpose()?;
    // A negative count is refused as the runner refuses 0, in its words.
    let jobs = match jobs.filter(|j| !j.is_none()) {
        Some(j) => Some(count(j, "jobs", (tddob::MIN_JOBS, usize::MAX), usage)?),
        None => None,
    };
    let jobs = tddob::jobs(jobs).map_err(error)?.run;
    let rows = detached(py, move |stop| -> Result<_, Error> {
        let temp;
        let folder = match &out {
            Some(o) => o.clone(),
            None => {
                temp = TempDir::new("sweep")?;
                temp.path().join("sweep")
            }
        };
        let rows = tddob::sweep::run(&tddob::sweep::SweepOptions {
            scene,
            grid: axes,
            overrides,
            jobs,
            shard,
            out: folder.clone(),
            stop: stop.clone(),
        })?;
        let warnings = sweep_warnings(&folder, &rows);
        Ok((rows, warnings))
    })?
    .map_err(error)?;
    let (rows, warnings) = rows;
    let list = PyList::empty(py);
    for row in &rows {
        list.append(to_py(py, row)?)?;
    }
    let result = PyDict::new(py);
    result.set_item("rows", list)?;
    result.set_item("warnings", warnings)?;
    Ok(result)
}

/// The warnings of a sweep's runs (each run's `metrics.json` in `folder/runNNNNN/`), each
/// text once with the runs that gave it: `run 3: ...`, `runs 0, 1: ...`.
fn sweep_warnings(folder: &Path, rows: &[tddob::sweep::SweepRow]) -> Vec<String> {
    #[derive(serde::Deserialize)]
    struct Warned {
        #[serde(default)]
        warnings: Vec<String>,
    }
    let mut seen: Vec<(String, Vec<usize>)> = Vec::new();
    for row in rows {
        let file = folder
            .join(format!("run{:05}", row.run))
            .join(tddob::output::METRICS);
        let Some(warned) = std::fs::read(&file)
            .ok()
            .and_then(|bytes| serde_json::from_slice::<Warned>(&bytes).ok())
        else {
            continue;
        };
        for w in warned.warnings {
            match seen.iter_mut().find(|(text, _)| *text == w) {
                Some((_, runs)) => runs.push(row.run),
                None => seen.push((w, vec![row.run])),
            }
        }
    }
    seen.into_iter()
        .map(|(text, runs)| {
            let list: Vec<String> = runs.iter().map(usize::to_string).collect();
            let label = if runs.len() == 1 { "run" } else { "runs" };
            format!("{label} {}: {text}", list.join(", "))
        })
        .collect()
}

/// `shard=(i, n)`: this process runs the grid's runs `i, i + n, i + 2n, ...`.
fn shard_of(value: &Bound<'_, PyAny>) -> PyResult<(usize, usize)> {
    let bad = || {
        usage(format!(
            "shard={}: expected (i, n) with 0 <= i < n <= {}, e.g. (0, 4)",
            value.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
            tddob::sweep::MAX_RUNS
        ))
    };
    let (i, n): (Bound<'_, PyAny>, Bound<'_, PyAny>) = value.extract().map_err(|_| bad())?;
    let whole = (0, tddob::sweep::MAX_RUNS);
    let (i, n) = (
        count(&i, "shard", whole, usage).map_err(|_| bad())?,
        count(&n, "shard", whole, usage).map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The analysis of a scene, as `tddob analyze --json` prints it.
/// `samples`: the configurations analysed, at most 1000 (0 is taken as 1).
/// Returns `{"report", "warnings"}`: the warnings a run of the scene would give (its build's
/// and the analysis's), which the report itself does not hold.
#[pyfunction]
#[pyo3(name = "_analyze", signature = (scene, set=None, samples=None), text_signature = "(scene, set=None, samples=20)")]
pub fn analyze<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    set: Option<&Bound<'py, PyAny>>,
    samples: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scene = path(scene, "scene")?;
    let overrides = overrides(set)?;
    let samples = match samples.filter(|s| !s.is_none()) {
        Some(s) => count(s, "samples", (0, tddob::analyze::MAX_SAMPLES), usage)?,
        None => 20,
    };
    // The analysis runs on a thread of its own, so that Ctrl-C raises at once, as it ends the
    // CLI's.
    let (report, warnings) = detached(py, move |stop| -> Result<_, Error> {
        let options = tddob::analyze::AnalyzeOptions {
            overrides,
            samples,
            stop: stop.clone(),
        };
        let report = tddob::analyze::run(&scene, &options)?;
        let loaded = scene::load(&scene, &options.overrides)?;
        let (experiment, _plant) = tddob_lab::build(&loaded)?;
        let mut warnings = experiment.warnings.clone();
        warnings.extend(analysis::forecast(&experiment).warnings);
        Ok((report, warnings))
    })?
    .map_err(error)?;
    let result = PyDict::new(py);
    result.set_item("report", to_py(py, &report)?)?;
    result.set_item("warnings", warnings)?;
    Ok(result)
}

/// The URDF model as the simulator sees it (`tddob inspect --json`), with the dynamic terms
/// also as numpy arrays: `M` (n×n), `g`, `c` = C(q,q̇)q̇ and `free_acceleration`. `urdf` is a
/// path or a `tddob.Model` (loaded once: not parsed again).
#[pyfunction]
#[pyo3(signature = (urdf, q=None, qd=None, package_paths=None, lock=None, inertia_repair="degenerate", inertia_floor=tddob_model::inertia::DEFAULT_INERTIA_FLOOR), text_signature = "(urdf, q=None, qd=None, package_paths=None, lock=None, inertia_repair='degenerate', inertia_floor=1e-06)")]
#[allow(clippy::too_many_arguments)]
pub fn inspect<'py>(
    py: Python<'py>,
    urdf: &Bound<'py, PyAny>,
    q: Option<&Bound<'py, PyAny>>,
    qd: Option<&Bound<'py, PyAny>>,
    package_paths: Option<&Bound<'py, PyAny>>,
    lock: Option<&Bound<'py, PyAny>>,
    inertia_repair: &str,
    inertia_floor: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let q = q
        .map(|v| crate::convert::vector(v, 0, "q"))
        .transpose()?
        .unwrap_or_default();
    let qd = qd
        .map(|v| crate::convert::vector(v, 0, "qd"))
        .transpose()?
        .unwrap_or_default();
    let report = if let Ok(model) = urdf.cast::<Model>() {
        // Loaded once: the loading keywords are the Model's.
        let given = [
            ("package_paths", package_paths.is_some_and(|p| !p.is_none())),
            ("lock", lock.is_some_and(|l| !l.is_none())),
            ("inertia_repair", inertia_repair != "degenerate"),
            (
                "inertia_floor",
                inertia_floor != tddob_model::inertia::DEFAULT_INERTIA_FLOOR,
            ),
        ];
        if let Some((name, _)) = given.iter().find(|(_, given)| *given) {
            return Err(PyValueError::new_err(format!(
                "{name}: a Model was loaded with its own; give it to tddob.Model(...)"
            )));
        }
        let model = model.get();
        let (urdf, robot) = (model.urdf.clone(), model.robot.clone());
        detached(py, move |_| tddob::inspect::report(&urdf, robot, &q, &qd))?
    } else {
        let options = tddob::inspect::InspectOptions {
            urdf: path(urdf, "urdf")?,
            package_paths: paths(package_paths, "package_paths")?,
            locks: locks(lock)?,
            q,
            qd,
            inertia_repair: inertia_repair.to_string(),
            inertia_floor,
        };
        detached(py, move |_| tddob::inspect::inspect(&options))?
    }
    .map_err(error)?;
    let dict = to_py(py, &report)?.cast_into::<PyDict>()?;
    let m = PyArray2::from_vec2(py, &report.mass_matrix)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    dict.set_item("mass_matrix", &m)?;
    dict.set_item("M", m)?;
    let g = array(py, report.gravity_torque.clone());
    dict.set_item("gravity_torque", &g)?;
    dict.set_item("g", g)?;
    let c = array(py, report.coriolis_torque.clone());
    dict.set_item("coriolis_torque", &c)?;
    dict.set_item("c", c)?;
    dict.set_item(
        "free_acceleration",
        array(py, report.free_acceleration.clone()),
    )?;
    dict.set_item("q", array(py, report.q.clone()))?;
    dict.set_item("qd", array(py, report.qd.clone()))?;
    Ok(dict)
}

/// The column names of `trajectory.csv` for these joints: `t`, then `<signal>.<joint>`.
#[pyfunction]
pub fn csv_header(joints: Vec<String>) -> Vec<String> {
    tddob::trajectory::header(&joints)
}

/// The per-joint signals: `{name: {"unit", "meaning", "csv"}}` in column order.
#[pyfunction]
pub fn signals(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let dict = PyDict::new(py);
    for s in tddob_lab::signals::SIGNALS.iter() {
        let mut entry = BTreeMap::new();
        entry.insert("unit", s.unit.to_string());
        entry.insert("meaning", s.meaning.to_string());
        let d = PyDict::new(py);
        for (k, v) in entry {
            d.set_item(k, v)?;
        }
        d.set_item("csv", s.csv)?;
        dict.set_item(s.name, d)?;
    }
    Ok(dict)
}
