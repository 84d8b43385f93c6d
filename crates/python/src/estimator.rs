//! `tddob.Estimator`: the external-torque estimator of the Rust crates, one sample per call,
//! for any plant driven from Python.

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tddob_control::JointSample;
use tddob_lab::experiment::estimator::{Estimator as LabEstimator, EstimatorState};
use tddob_lab::experiment::NominalModel;
use tddob_lab::Measurement;

use crate::control::{build_experiment, state_floats, state_item, SceneRecipe};
use crate::convert::{array, vector};
use crate::guarded;

/// A scene's `[estimator]`: the external-torque observer (`momentum` or `td-dob`) with the
/// nominal URDF model (or the linear plant's m, b, k), one sample per `update()`.
#[pyclass(module = "tddob")]
#[derive(Clone)]
pub struct Estimator {
    recipe: SceneRecipe,
    estimator: LabEstimator,
    nominal: NominalModel,
    state: EstimatorState,
    joints: Vec<String>,
    detected: bool,
}

#[pymethods]
impl Estimator {
    /// The estimator of a scene (with `set` overrides).
    #[staticmethod]
    #[pyo3(signature = (scene, set=None))]
    fn from_scene(
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        set: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let recipe = SceneRecipe::of(scene, set)?;
        let e = build_experiment(py, &recipe)?;
        Ok(Estimator {
            recipe,
            state: e.estimator.initial_state(),
            estimator: e.estimator,
            nominal: e.nominal,
            joints: e.joints,
            detected: false,
        })
    }

    /// Feeds the measurement at t (`q`, `qd`) with the torque `tau` held over the last period
    /// (zeros at the first sample); returns τ̂_ext at t, one per joint.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.joints.len();
        let (q, qd, tau) = (
            vector(q, n, "q")?,
            vector(qd, n, "qd")?,
            vector(tau, n, "tau")?,
        );
        let measurement = Measurement {
            joints: (0..n)
                .map(|i| JointSample {
                    position: q[i],
                    velocity: qd[i],
                    ..JointSample::default()
                })
                .collect(),
        };
        let estimate = guarded(|| {
            self.detected =
                self.estimator
                    .update(&mut self.state, &self.nominal, &measurement, &tau);
            Ok(self.state.observer.estimate.clone())
        })?;
        Ok(array(py, estimate))
    }

    /// True when the last update started a collision detection (needs `threshold`).
    #[getter]
    fn detected(&self) -> bool {
        self.detected
    }

    /// τ̂_ext after the last update.
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.state.observer.estimate.clone())
    }

    /// `momentum` or `td-dob`.
    #[getter]
    fn kind(&self) -> String {
        self.estimator.kind_name()
    }

    #[getter]
    fn joints(&self) -> Vec<String> {
        self.joints.clone()
    }

    /// A copy, its state included: it updates on as this one would.
    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// The estimator as plain Python values (what `pickle` stores): `recipe` (`{"scene", "set",
    /// "hash"}` of `from_scene`), `state` (the observer's changing part as floats) and
    /// `detected`.
    #[pyo3(name = "get_state")]
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("kind", "Estimator")?;
        d.set_item("recipe", self.recipe.to_dict(py)?)?;
        d.set_item("state", self.state.to_values())?;
        d.set_item("detected", self.detected)?;
        Ok(d)
    }

    /// Takes back the changing part of `get_state()` (of this estimator or of one built from
    /// the same scene): it then updates on as the one whose state it was.
    #[pyo3(name = "set_state")]
    fn restore(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.state.to_values().len();
        let values = state_floats(state, "state", n)?;
        let detected: bool = state_item(state, "detected")?
            .extract()
            .map_err(|_| PyTypeError::new_err("state[\"detected\"]: expected a bool"))?;
        let mut restored = self.estimator.initial_state();
        if !restored.restore(&values) {
            return Err(PyValueError::new_err(
                "state[\"state\"]: not the state of this estimator",
            ));
        }
        self.state = restored;
        self.detected = detected;
        Ok(())
    }

    fn reset(&mut self) {
        self.state = self.estimator.initial_state();
        self.detected = false;
    }

    fn __repr__(&self) -> String {
        format!(
            "Estimator(kind={:?}, joints={})",
            self.estimator.kind_name(),
            self.joints.len()
        )
    }
}
