//! `tddob.Experiment`: a scene stepped one control period at a time from Python, the lab's
//! `step(&experiment, &mut state, plant)` (MuJoCo's `mj_step(m, d)`), with the state readable
//! between steps.

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard, TryLockError};

use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use tddob_lab::analysis::{self, Forecast};
use tddob_lab::experiment::{NoiseTwin, Outcome};
use tddob_lab::metrics::MetricsSink;
use tddob_lab::signals::csv_signals;
use tddob_lab::{scene, Error, Row, RowSink, RunState, StopToken};
use tddob_sim::Plant;

use crate::control::{state_item, state_k, SceneRecipe};
use crate::convert::{array, count, path, to_py, Trajectory};
use crate::studies::diverged;
use crate::{detached, error, guarded, warn};

/// `run(n)` with at most this many periods steps on the calling thread, the GIL held, as
/// `step()` does (a worker thread costs more than a period of a small scene).
const INLINE_STEPS: usize = 16;

struct Inner {
    experiment: tddob_lab::Experiment,
    plant: Box<dyn Plant>,
    state: RunState,
    forecast: Forecast,
    /// Every row stepped so far.
    trajectory: Trajectory,
    metrics: MetricsSink,
    /// The noise-free twin of `metrics.sensor_noise`, stepped beside the run.
    twin: Option<NoiseTwin>,
}

impl Inner {
    fn build(path: &std::path::Path, overrides: &[String]) -> Result<Inner, Error> {
        let loaded = scene::load(path, overrides)?;
        let (experiment, plant) = tddob_lab::build(&loaded)?;
        let forecast = analysis::forecast(&experiment);
        let twin = NoiseTwin::of(&loaded)?;
        let metrics = MetricsSink::new(&experiment, twin.is_some());
        let state = RunState::new(&experiment, plant.as_ref());
        let trajectory = Trajectory::new(tddob::trajectory::header(&experiment.joints));
        Ok(Inner {
            experiment,
            plant,
            state,
            forecast,
            trajectory,
            metrics,
            twin,
        })
    }

    /// The experiment of `recipe` stepped to sample `k` (or to its end, or until `stop`): what
    /// a copy is, bit for bit, as a run is deterministic.
    fn replay(recipe: &SceneRecipe, k: usize, stop: &StopToken) -> Result<Inner, Error> {
        let mut inner = Inner::build(&recipe.scene, &recipe.overrides)?;
        inner.advance(k, stop);
        Ok(inner)
    }

    /// Steps on to sample `k` (or to the end, or until `stop`).
    fn advance(&mut self, k: usize, stop: &StopToken) {
        while self.state.k < k && !self.state.finished(&self.experiment) && !stop.is_stopped() {
            self.step();
        }
    }

    /// One period: the row into the trajectory and the metrics, the twin beside it.
    fn step(&mut self) -> &Row {
        self.state.outputs =
            RowSink::<Error>::wants(&self.metrics, self.state.time(&self.experiment));
        let row = tddob_lab::step(&self.experiment, &mut self.state, self.plant.as_mut());
        // In-memory sinks: they never fail.
        let _: Result<(), Error> = self.trajectory.record(row);
        let _: Result<(), Error> = self.metrics.record(row);
        if let Some(twin_row) = self.twin.as_mut().and_then(NoiseTwin::step) {
            RowSink::<Error>::record_twin(&mut self.metrics, twin_row);
        }
        row
    }
}

/// A scene built once and stepped by hand: `step()` moves it by one control period (measure →
/// estimate → control → apply) and returns that row, `run(n)` steps n times with the GIL
/// released. `state` and `time` read the run between steps.
#[pyclass(frozen, module = "tddob")]
pub struct Experiment {
    inner: Mutex<Inner>,
    /// The scene as given, for messages.
    scene: PathBuf,
    /// The scene (absolute) and overrides: what a copy is built from.
    recipe: SceneRecipe,
    joints: Vec<String>,
}

impl Experiment {
    fn lock(&self) -> PyResult<MutexGuard<'_, Inner>> {
        match self.inner.try_lock() {
            Ok(g) => Ok(g),
            Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(
                "this Experiment is busy in another thread (run() releases the GIL)",
            )),
            // A panic while stepping left the state half-way: say so rather than go on.
            Err(TryLockError::Poisoned(_)) => Err(PyRuntimeError::new_err(
                "this Experiment was left inconsistent by an internal error; build a new one",
            )),
        }
    }
}

/// One row as a dict: `t`, then per signal an array over the joints (`q`, `qd`, ..., as in
/// `trajectory.csv`), `tau_commanded`, `saturated`, `events` and `divergence`.
fn row_dict<'py>(py: Python<'py>, row: &Row) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", row.time)?;
    for s in csv_signals() {
        d.set_item(s.name, array(py, row.joints.iter().map(s.value).collect()))?;
    }
    d.set_item(
        "tau_commanded",
        array(py, row.joints.iter().map(|j| j.tau_commanded).collect()),
    )?;
    let saturated: Vec<bool> = row.joints.iter().map(|j| j.saturated).collect();
    d.set_item("saturated", PyArray1::from_vec(py, saturated))?;
    let events: Vec<(f64, &str)> = row.events.iter().map(|(t, text)| (*t, &**text)).collect();
    d.set_item("events", events)?;
    d.set_item(
        "divergence",
        row.divergence.as_ref().map(|(_, m)| m.clone()),
    )?;
    Ok(d)
}

#[pymethods]
impl Experiment {
    /// Builds the scene (with `set` overrides, as `--set`) at t = 0.
    #[new]
    #[pyo3(signature = (scene, set=None))]
    fn new(
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        set: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let recipe = SceneRecipe::of(scene, set)?;
        let scene = path(scene, "scene")?;
        let given = recipe.clone();
        let inner =
            detached(py, move |_| Inner::build(&given.scene, &given.overrides))?.map_err(error)?;
        let warnings: Vec<String> = inner
            .experiment
            .warnings
            .iter()
            .chain(&inner.forecast.warnings)
            .cloned()
            .collect();
        warn(py, &warnings, 1)?;
        Ok(Experiment {
            joints: inner.experiment.joints.clone(),
            inner: Mutex::new(inner),
            scene,
            recipe,
        })
    }

    /// A copy at the same sample that steps on bit for bit as this one: the scene built
    /// again with its overrides and stepped as many samples (Rapier's world is not copied),
    /// with the GIL released. It costs as many steps as this one has taken.
    fn __copy__(&self, py: Python<'_>) -> PyResult<Self> {
        let k = self.lock()?.state.k;
        self.recipe.unchanged()?;
        let recipe = self.recipe.clone();
        let inner = detached(py, move |stop| Inner::replay(&recipe, k, stop))?.map_err(error)?;
        Ok(Experiment {
            joints: self.joints.clone(),
            inner: Mutex::new(inner),
            scene: self.scene.clone(),
            recipe: self.recipe.clone(),
        })
    }

    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.__copy__(py)
    }

    /// `{"kind", "recipe": {"scene", "set", "hash"}, "k"}`: the scene (absolute path), the
    /// overrides, the SHA-256 of the file and the samples stepped. `pickle` stores this, and
    /// loading it builds the scene and steps it again to `k`, bit for bit (a `ValueError` if
    /// the file changed since, as for a copy).
    #[pyo3(name = "get_state")]
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("kind", "Experiment")?;
        d.set_item("recipe", self.recipe.to_dict(py)?)?;
        d.set_item("k", self.lock()?.state.k)?;
        Ok(d)
    }

    /// Back (or on) to the sample `k` of `get_state()`, of this experiment's scene and
    /// overrides: forward it steps on; back, the scene is built again and stepped to `k`.
    #[pyo3(name = "set_state")]
    fn restore(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let k = state_k(state)?;
        let recipe = state_item(state, "recipe")?;
        let scene: PathBuf = recipe
            .get_item("scene")
            .and_then(|s| s.extract())
            .map_err(|_| PyTypeError::new_err("state[\"recipe\"][\"scene\"]: expected a path"))?;
        let overrides: Vec<String> =
            recipe
                .get_item("set")
                .and_then(|s| s.extract())
                .map_err(|_| {
                    PyTypeError::new_err("state[\"recipe\"][\"set\"]: expected a list of str")
                })?;
        if scene != self.recipe.scene || overrides != self.recipe.overrides {
            return Err(PyValueError::new_err(format!(
                "state: of the scene {} with set={overrides:?}, not this experiment's ({} with set={:?})",
                scene.display(),
                self.recipe.scene.display(),
                self.recipe.overrides
            )));
        }
        let mut inner = self.lock()?;
        if k < inner.state.k {
            self.recipe.unchanged()?;
        }
        let inner: &mut Inner = &mut inner;
        let recipe = self.recipe.clone();
        detached(py, move |stop| -> Result<(), Error> {
            if k < inner.state.k {
                *inner = Inner::replay(&recipe, k, stop)?;
            } else {
                inner.advance(k, stop);
            }
            Ok(())
        })?
        .map_err(error)
    }

    /// One control period at t = k·T; returns its row (see the class doc). Raises
    /// `RuntimeError` once the run is finished (every sample stepped, or diverged). Holds the
    /// GIL for the period (with a `sensor_noise` twin, two); `run(n)` steps with it released.
    fn step<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut inner = self.lock()?;
        if inner.state.finished(&inner.experiment) {
            return Err(PyRuntimeError::new_err(finished_text(&inner)));
        }
        let row = guarded(|| Ok(inner.step().clone()))?;
        row_dict(py, &row)
    }

    /// Steps `n` periods (all that are left when `n` is None) with the GIL released; returns
    /// their rows as a trajectory dict (keys as `trajectory.csv`). A divergence raises
    /// `DivergedError` with those rows attached; Ctrl-C stops at the next sample and raises
    /// `KeyboardInterrupt` (the state stays valid: stepping can go on).
    #[pyo3(signature = (n=None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        n: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = n
            .filter(|n| !n.is_none())
            .map(|n| count(n, "n", (0, usize::MAX), PyValueError::new_err))
            .transpose()?;
        let mut inner = self.lock()?;
        let (rows, divergence) = {
            let inner: &mut Inner = &mut inner;
            let mut work = move |stop: &StopToken| {
                // The header is the experiment's: the rows' columns alone are collected.
                let mut rows = Trajectory::default();
                let mut divergence = None;
                let mut count = 0;
                while !inner.state.finished(&inner.experiment)
                    && n.is_none_or(|n| count < n)
                    && !stop.is_stopped()
                {
                    let row = inner.step();
                    let _: Result<(), Error> = rows.record(row);
                    divergence.clone_from(&row.divergence);
                    count += 1;
                }
                (rows, divergence)
            };
            match n {
                // A few periods cost about as many `step()`s: no worker thread, GIL held.
                Some(n) if n <= INLINE_STEPS => guarded(move || Ok(work(&StopToken::new())))?,
                _ => detached(py, work)?,
            }
        };
        let dict = rows.to_dict_with(py, &inner.trajectory.header)?;
        if let Some(d) = divergence {
            let warnings = inner.experiment.warnings.clone();
            drop(inner);
            return Err(diverged(py, &self.scene, d, dict, None, warnings));
        }
        Ok(dict)
    }

    /// Every row stepped so far, as a trajectory dict (keys as `trajectory.csv`).
    #[getter]
    fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.lock()?.trajectory.to_dict(py)
    }

    /// The metrics (the `metrics.json` content) of the rows stepped so far; stepped to the end,
    /// `tddob.run`'s, bit for bit (`sensor_noise` too: the twin steps with every row).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let inner = self.lock()?;
        let outcome = Outcome {
            rows: inner.state.k,
            divergence: inner.state.divergence.clone(),
            interrupted: None,
        };
        let m = guarded(|| {
            Ok(inner
                .metrics
                .metrics(&inner.experiment, &inner.forecast, &outcome, &[]))
        })?;
        to_py(py, &m)
    }

    /// t of the next sample, s.
    #[getter]
    fn time(&self) -> PyResult<f64> {
        let inner = self.lock()?;
        Ok(inner.state.time(&inner.experiment))
    }

    /// Index of the next sample.
    #[getter]
    fn k(&self) -> PyResult<usize> {
        Ok(self.lock()?.state.k)
    }

    /// Every sample stepped, or the plant diverged.
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        let inner = self.lock()?;
        Ok(inner.state.finished(&inner.experiment))
    }

    /// The run's state before the next step: `k`, `time`; what the sensors report (`q`, `qd`,
    /// `qdd` — the accelerometer —, `tau_ext`); the plant's true state `truth` (same keys);
    /// `torque`, the torque commanded over the last period (the estimator's input);
    /// `tau_ext_hat`, the estimator's estimate; `divergence` (message or None).
    #[getter(state)]
    fn current<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let inner = self.lock()?;
        let s = &inner.state;
        let d = PyDict::new(py);
        d.set_item("k", s.k)?;
        d.set_item("time", s.time(&inner.experiment))?;
        let m = &s.measurement.joints;
        d.set_item("q", array(py, m.iter().map(|j| j.position).collect()))?;
        d.set_item("qd", array(py, m.iter().map(|j| j.velocity).collect()))?;
        d.set_item("qdd", array(py, m.iter().map(|j| j.acceleration).collect()))?;
        d.set_item(
            "tau_ext",
            array(py, m.iter().map(|j| j.external_torque).collect()),
        )?;
        let truth = PyDict::new(py);
        truth.set_item("q", array(py, s.truth.iter().map(|j| j.position).collect()))?;
        truth.set_item(
            "qd",
            array(py, s.truth.iter().map(|j| j.velocity).collect()),
        )?;
        truth.set_item(
            "qdd",
            array(py, s.truth.iter().map(|j| j.acceleration).collect()),
        )?;
        truth.set_item(
            "tau_ext",
            array(py, s.truth.iter().map(|j| j.external_torque).collect()),
        )?;
        d.set_item("truth", truth)?;
        d.set_item("torque", array(py, s.torque.clone()))?;
        d.set_item(
            "tau_ext_hat",
            array(py, s.estimator.observer.estimate.clone()),
        )?;
        d.set_item("divergence", s.divergence.as_ref().map(|(_, m)| m.clone()))?;
        Ok(d)
    }

    /// Joint names, the order of every per-joint array.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.joints.clone()
    }

    /// The scene's name.
    #[getter]
    fn name(&self) -> PyResult<String> {
        Ok(self.lock()?.experiment.name.clone())
    }

    /// The control period T, s.
    #[getter]
    fn period(&self) -> PyResult<f64> {
        Ok(self.lock()?.experiment.period)
    }

    /// Number of control samples of the whole run.
    #[getter]
    fn steps(&self) -> PyResult<usize> {
        Ok(self.lock()?.experiment.steps)
    }

    /// The controller variant.
    #[getter]
    fn variant(&self) -> PyResult<String> {
        Ok(self.lock()?.experiment.variant.name())
    }

    /// The build's and the analysis's warnings.
    #[getter]
    fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let inner = self.lock()?;
        PyList::new(
            py,
            inner
                .experiment
                .warnings
                .iter()
                .chain(&inner.forecast.warnings),
        )
    }

    /// m̂ per joint.
    #[getter]
    fn nominal_inertia<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(array(py, self.lock()?.experiment.nominal_inertia.clone()))
    }

    fn __len__(&self) -> PyResult<usize> {
        self.steps()
    }

    fn __repr__(&self) -> PyResult<String> {
        let inner = self.lock()?;
        Ok(format!(
            "Experiment({:?}, variant={:?}, joints={}, t={}, k={}/{})",
            inner.experiment.name,
            inner.experiment.variant.name(),
            inner.experiment.joints.len(),
            inner.state.time(&inner.experiment),
            inner.state.k,
            inner.experiment.steps
        ))
    }
}

fn finished_text(inner: &Inner) -> String {
    match &inner.state.divergence {
        Some((t, m)) => format!("the experiment diverged at t = {t:.4} s ({m}); build a new one"),
        None => format!(
            "the experiment is finished: all {} samples stepped",
            inner.experiment.steps
        ),
    }
}
