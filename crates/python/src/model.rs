//! `tddob.Model`: a URDF loaded once (the keywords of `inspect`), its dynamic terms at any
//! configuration (Pinocchio's `crba`, `computeGeneralizedGravity`, `computeCoriolisMatrix`,
//! `rnea`), and `inspect` without parsing the file again.

use std::path::PathBuf;

use nalgebra::{DMatrix, Vector3};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use tddob::inspect::MAX_STATE;
use tddob_model::RobotModel;

use crate::convert::locks;
use crate::convert::{array, path, paths, vector};
use crate::{detached, error, warn};

/// Gravity in the root link's frame, m/s²: the simulator's (`ArmOptions::default`, the base
/// at the world origin).
const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// A URDF robot model, loaded once: `mass_matrix(q)`, `gravity(q)`, `coriolis(q, qd)`,
/// `rnea(q, qd, qdd)`, in DOF order (`dofs`), SI units; `tddob.inspect(model, q=...)`.
#[pyclass(frozen, module = "tddob")]
pub struct Model {
    pub(crate) robot: RobotModel,
    pub(crate) urdf: PathBuf,
}

impl Model {
    fn n(&self) -> usize {
        self.robot.dofs().count()
    }

    fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = m.row_iter().map(|r| r.iter().copied().collect()).collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    fn gravity_vector() -> Vector3<f64> {
        Vector3::from(GRAVITY)
    }

    /// `name` (q, qd or qdd) as `n` finite values within `inspect`'s limit
    /// ([`MAX_STATE`], rad, rad/s, rad/s²; m for a prismatic DOF): past it the terms
    /// overflow to NaN, and a run would have counted as diverged.
    fn state(&self, value: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
        let values = vector(value, self.n(), name)?;
        match values.iter().position(|v| v.abs() > MAX_STATE) {
            Some(i) => Err(PyValueError::new_err(format!(
                "{name}[{i}]: {:e} is beyond the limit of {MAX_STATE:e} (where a run counts as diverged)",
                values[i]
            ))),
            None => Ok(values),
        }
    }

    /// `values` (the result of `what`), refused if one is not finite: no silent NaN.
    fn finite<'a>(what: &str, values: impl IntoIterator<Item = &'a f64>) -> PyResult<()> {
        if values.into_iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "{what}: the result is not finite (the model overflows at this state)"
            )))
        }
    }
}

#[pymethods]
impl Model {
    /// Loads `urdf` as `tddob.inspect` does, with the same keywords; warns what the loader
    /// repaired or ignored (`TddobWarning`, also in `warnings`).
    #[new]
    #[pyo3(signature = (urdf, package_paths=None, lock=None, inertia_repair="degenerate", inertia_floor=tddob_model::inertia::DEFAULT_INERTIA_FLOOR), text_signature = "(urdf, package_paths=None, lock=None, inertia_repair='degenerate', inertia_floor=1e-06)")]
    fn new(
        py: Python<'_>,
        urdf: &Bound<'_, PyAny>,
        package_paths: Option<&Bound<'_, PyAny>>,
        lock: Option<&Bound<'_, PyAny>>,
        inertia_repair: &str,
        inertia_floor: f64,
    ) -> PyResult<Self> {
        let options = tddob::inspect::InspectOptions {
            urdf: path(urdf, "urdf")?,
            package_paths: paths(package_paths, "package_paths")?,
            locks: locks(lock)?,
            q: Vec::new(),
            qd: Vec::new(),
            inertia_repair: inertia_repair.to_string(),
            inertia_floor,
        };
        let robot = detached(py, move |_| {
            tddob::inspect::load(&options).map(|r| (r, options.urdf))
        })?
        .map_err(error)?;
        warn(py, &robot.0.warnings, 1)?;
        Ok(Model {
            robot: robot.0,
            urdf: robot.1,
        })
    }

    /// M(q), n×n, kg·m² (kg): the joint-space inertia matrix (column i: the RNEA of a unit
    /// acceleration of DOF i, at rest, without gravity).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.state(q, "q")?;
        let m = self
            .robot
            .mass_matrix_with(&q, |l| self.robot.links[l].inertial);
        Self::finite("mass_matrix", m.iter())?;
        Self::matrix(py, &m)
    }

    /// g(q), N·m (N): the torques that hold the arm still, RNEA(q, 0, 0), gravity
    /// (0, 0, −9.81) m/s² in the root link's frame.
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.state(q, "q")?;
        let zero = vec![0.0; self.n()];
        let g = self
            .robot
            .inverse_dynamics(&q, &zero, &zero, &Self::gravity_vector());
        Self::finite("gravity", g.iter())?;
        Ok(array(py, g))
    }

    /// C(q, q̇), n×n, of the Christoffel symbols: C(q, q̇)q̇ = RNEA(q, q̇, 0) − g(q), and
    /// Ṁ − 2C is skew-symmetric.
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.state(q, "q")?;
        let qd = self.state(qd, "qd")?;
        let c = self.robot.coriolis_matrix(&q, &qd);
        Self::finite("coriolis", c.iter())?;
        Self::matrix(py, &c)
    }

    /// τ = M(q)q̈ + C(q, q̇)q̇ + g(q), N·m (N): the recursive Newton–Euler algorithm.
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, qd, qdd) = (
            self.state(q, "q")?,
            self.state(qd, "qd")?,
            self.state(qdd, "qdd")?,
        );
        let tau = self
            .robot
            .inverse_dynamics(&q, &qd, &qdd, &Self::gravity_vector());
        Self::finite("rnea", tau.iter())?;
        Ok(array(py, tau))
    }

    /// The DOF names, the order of every vector and matrix.
    #[getter]
    fn dofs(&self) -> Vec<String> {
        self.robot.dof_names()
    }

    /// The number of DOFs.
    #[getter]
    fn nv(&self) -> usize {
        self.n()
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.robot.name.clone()
    }

    /// The URDF file loaded.
    #[getter]
    fn urdf(&self) -> PathBuf {
        self.urdf.clone()
    }

    /// The mass of every link, kg.
    #[getter]
    fn total_mass(&self) -> f64 {
        self.robot.total_mass()
    }

    /// What the loader repaired or ignored.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.robot.warnings.clone()
    }

    fn __repr__(&self) -> String {
        format!("Model({:?}, dofs={})", self.robot.name, self.n())
    }
}
