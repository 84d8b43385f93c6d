//! `tddob.Estimator`: the external-torque estimator of the Rust crates, one sample per call,
//! for any plant driven from Python.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;

use tddob_control::JointSample;
use tddob_lab::experiment::estimator::{Estimator as LabEstimator, EstimatorState};
use tddob_lab::experiment::NominalModel;
use tddob_lab::Measurement;

use crate::control::build_experiment;
use crate::convert::{array, vector};
use crate::guarded;

/// A scene's `[estimator]`: the external-torque observer (`momentum` or `td-dob`) with the
/// nominal URDF model (or the linear plant's m, b, k), one sample per `update()`.
#[pyclass(module = "tddob")]
pub struct Estimator {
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
        scene: PathBuf,
        set: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let e = build_experiment(py, scene, set)?;
        Ok(Estimator {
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
