//! `tddob.Controller`: the control law of the Rust crates, one sample per call, for any plant
//! driven from Python.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt};

use tddob_control::{
    ControllerState, JointCommand, JointLawState, JointSample, QFilter, Reference,
};
use tddob_lab::experiment::estimator::{Estimator as LabEstimator, EstimatorState};
use tddob_lab::experiment::{
    controller_from_parameters, model_feedforward, reference_at, ArmModel, LawParameterError,
    LawParameters, ModelScratch, NominalModel,
};
use tddob_lab::scene::{self, QFilterSpec, ReferenceSpec, Variant};
use tddob_lab::{Error, Measurement};

use crate::convert::{array, count, flags, limits, named, overrides, path, py_to_json, vector};
use crate::{detached, error, guarded};

/// Joints a controller may have (as a URDF may have links).
const MAX_JOINTS: usize = tddob_model::MAX_LINKS;

type Array<'py> = Bound<'py, PyArray1<f64>>;

/// Where a copy comes from: the scene (its absolute path, so that a pickle loads in another
/// working folder) and its overrides, as given to `from_scene`, and the SHA-256 of the
/// file's bytes then (None if it could not be read: the build fails in the lab's words).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SceneRecipe {
    pub scene: PathBuf,
    pub overrides: Vec<String>,
    pub hash: Option<String>,
}

/// The SHA-256 (hex) of the file `path`'s bytes, or None if it cannot be read.
fn file_hash(path: &std::path::Path) -> Option<String> {
    std::fs::read(path).ok().map(|b| scene::hash_bytes(&b))
}

impl SceneRecipe {
    /// The recipe of `scene` with `set=`.
    pub fn of(scene: &Bound<'_, PyAny>, set: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let scene = path(scene, "scene")?;
        // A path that cannot be made absolute fails at loading, in the lab's words.
        let scene = std::path::absolute(&scene).unwrap_or(scene);
        Ok(SceneRecipe {
            hash: file_hash(&scene),
            scene,
            overrides: overrides(set)?,
        })
    }

    /// A `ValueError` naming the file if its content is no longer what it was when the object
    /// was made: built again from it, a copy would not step on like the original.
    pub fn unchanged(&self) -> PyResult<()> {
        if file_hash(&self.scene) == self.hash {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "{}: changed since the object was made; a copy would not step on like the original",
                self.scene.display()
            )))
        }
    }

    /// `{"scene": str, "set": [str]}`, the arguments of `from_scene`.
    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        // A str (an OsStr: a file name that is no UTF-8 stays surrogate-escaped).
        d.set_item("scene", self.scene.as_os_str())?;
        d.set_item("set", &self.overrides)?;
        // What `pickle` checks the file against before it builds from it again.
        d.set_item("hash", &self.hash)?;
        Ok(d)
    }
}

/// The scene's experiment, built on a worker thread with the GIL released.
pub(crate) fn build_experiment(
    py: Python<'_>,
    recipe: &SceneRecipe,
) -> PyResult<tddob_lab::Experiment> {
    let recipe = recipe.clone();
    detached(py, move |_| -> Result<_, Error> {
        let loaded = scene::load(&recipe.scene, &recipe.overrides)?;
        let (experiment, _plant) = tddob_lab::build(&loaded)?;
        Ok(experiment)
    })?
    .map_err(error)
}

/// The item `name` of a state dict; a `ValueError` naming it when it is missing.
pub(crate) fn state_item<'py>(
    state: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    state
        .get_item(name)
        .map_err(|_| PyValueError::new_err(format!("state: no {name:?}")))
}

/// The int `k` of a state dict: the samples stepped.
pub(crate) fn state_k(state: &Bound<'_, PyAny>) -> PyResult<usize> {
    state_item(state, "k")?
        .extract()
        .map_err(|_| PyTypeError::new_err("state[\"k\"]: expected an int >= 0"))
}

/// A float list `name` of a state dict, of `n` values.
pub(crate) fn state_floats(state: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let value = state_item(state, name)?;
    let values: Vec<f64> = value
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("state[{name:?}]: expected a list of floats")))?;
    if values.len() != n {
        return Err(PyValueError::new_err(format!(
            "state[{name:?}]: expected {n} values, got {} (a state of another controller?)",
            values.len()
        )));
    }
    Ok(values)
}

/// The parameters of `Controller(...)` as given (converted), to build it again.
#[derive(Clone, Debug)]
struct ParameterRecipe {
    variant: String,
    kp: Vec<f64>,
    kd: Vec<f64>,
    nominal_inertia: Vec<f64>,
    q_filter: Option<serde_json::Value>,
    period: f64,
    torque_limit: Vec<f64>,
    switch_on: (f64, f64),
    joints: Vec<String>,
    wraps_position: Vec<bool>,
}

/// How a controller was built.
#[derive(Clone, Debug)]
enum Recipe {
    Scene(SceneRecipe),
    Parameters(ParameterRecipe),
}

fn variant_of(name: &str) -> PyResult<Variant> {
    Variant::from_name(name).ok_or_else(|| {
        let names: Vec<String> = Variant::ALL.iter().map(|v| v.name()).collect();
        PyValueError::new_err(format!(
            "variant: unknown `{name}`; expected one of {}",
            names.join(", ")
        ))
    })
}

/// `q_filter=` as JSON: None, `"identity"`, or `{"type": "low-pass", "order": 1|2,
/// "bandwidth": ω, "discretisation": "exact"|"tustin"}` as in a scene's
/// `[controller.q_filter]`.
fn q_filter_json(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<serde_json::Value>> {
    value
        .filter(|v| !v.is_none())
        .map(|v| py_to_json(v).map_err(|e| named(v.py(), e, "q_filter")))
        .transpose()
}

/// The Q filter of [`q_filter_json`]'s value.
fn q_filter_of(value: &Option<serde_json::Value>) -> PyResult<QFilter> {
    let spec: QFilterSpec = match value {
        None => QFilterSpec::Identity,
        Some(json) => {
            let json = match json {
                serde_json::Value::String(s) => serde_json::json!({ "type": s }),
                other => other.clone(),
            };
            serde_json::from_value(json)
                .map_err(|e| PyValueError::new_err(format!("q_filter: {e}")))?
        }
    };
    Ok(tddob_lab::experiment::q_filter(&spec))
}

/// A refused law in the words of the keyword arguments.
fn law_error(e: LawParameterError, joints: &[String]) -> PyErr {
    PyValueError::new_err(match e {
        LawParameterError::Lengths { expected } => {
            format!("kp, kd, nominal_inertia: expected {expected} values each")
        }
        LawParameterError::NeedsModel(variant) => format!(
            "variant: `{}` needs the URDF model: use tddob.Controller.from_scene",
            variant.name()
        ),
        LawParameterError::BeyondNyquist(message) => format!(
            "q_filter: bandwidth {message}: a Tustin low-pass there is no low-pass (its estimate vanishes); lower it, or use \"discretisation\": \"exact\""
        ),
        LawParameterError::HighGainNeedsIdentity => {
            "q_filter: the high-gain form is the TD-DOB with Q = 1; use \"identity\"".to_string()
        }
        LawParameterError::Joint { joint, error } => {
            // The law names its parameters as a scene does; here `period` is the keyword.
            let parameter = match error.parameter {
                "control_period" => "period",
                p => p,
            };
            format!("{parameter} (joint `{}`): {}", joints[joint], error.message)
        }
    })
}

/// What `from_scene` takes besides the law: the model terms and the scene's reference.
#[derive(Clone)]
struct SceneParts {
    /// The URDF model, for `pd-gravity` and `computed-torque`, with its working memory.
    model: Option<(ArmModel, ModelScratch)>,
    /// `[estimator]` with `compensate = true`: τ̂_ext is taken off the torque.
    compensation: Option<(LabEstimator, NominalModel)>,
    references: Vec<ReferenceSpec>,
    initial_position: Vec<f64>,
    scene: String,
}

/// The control law of one scene's controller (or given by parameters), one sample per
/// `step()`: `tddob_control::Controller::step`, bit for bit.
#[pyclass(module = "tddob")]
#[derive(Clone)]
pub struct Controller {
    recipe: Recipe,
    law: tddob_control::Controller,
    variant: Variant,
    period: f64,
    joints: Vec<String>,
    nominal_inertia: Vec<f64>,
    hold_torque: Option<Vec<f64>>,
    scene: Option<SceneParts>,
    state: Option<ControllerState>,
    estimator: Option<EstimatorState>,
    /// The torque applied over the last period (the estimator's input), N·m.
    torque: Vec<f64>,
    k: usize,
    last: Vec<JointCommand>,
}

impl Controller {
    fn optional(&self, value: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<Vec<f64>>> {
        value
            .filter(|v| !v.is_none())
            .map(|v| vector(v, self.joints.len(), name))
            .transpose()
    }

    fn references_at(&self, t: f64) -> Option<Vec<Reference>> {
        self.scene.as_ref().map(|s| {
            s.references
                .iter()
                .map(|r| reference_at(r, t, self.period))
                .collect()
        })
    }
}

#[pymethods]
impl Controller {
    /// A law given by its parameters, the same on every joint unless a parameter is an array
    /// (one value per joint). `variant` is a scene's `controller.variant` (`pd`,
    /// `inverse-model`, `td-ideal`, `td-delayed`, `td-direct`, `td-high-gain`; `pd-gravity`
    /// and `computed-torque` are PD here: pass their model torque as `feedforward=`).
    /// `q_filter` as `[controller.q_filter]`: None, "identity" or a dict. `joints`: names or a
    /// count (default: the length of the array parameters, else 1).
    #[new]
    #[pyo3(signature = (variant, kp, kd, nominal_inertia, q_filter=None, period=0.001, torque_limit=None, switch_on_time=0.0, switch_on_ramp=0.0, joints=None, wraps_position=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        variant: &str,
        kp: &Bound<'_, PyAny>,
        kd: &Bound<'_, PyAny>,
        nominal_inertia: &Bound<'_, PyAny>,
        q_filter: Option<&Bound<'_, PyAny>>,
        period: f64,
        torque_limit: Option<&Bound<'_, PyAny>>,
        switch_on_time: f64,
        switch_on_ramp: f64,
        joints: Option<&Bound<'_, PyAny>>,
        wraps_position: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let variant = variant_of(variant)?;
        let joints: Vec<String> = match joints.filter(|j| !j.is_none()) {
            // A count (an int, a numpy int, a bool by mistake), 1 to as many as a URDF may have.
            Some(j) if j.is_instance_of::<PyInt>() || j.hasattr("__index__")? => {
                let n = count(j, "joints", (1, MAX_JOINTS), PyValueError::new_err)?;
                (0..n).map(|i| format!("j{i}")).collect()
            }
            Some(j) => j.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "joints: expected a count or a list of names, got {}",
                    j.get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?,
            None => {
                let n = [kp, kd, nominal_inertia]
                    .iter()
                    .filter_map(|v| v.len().ok())
                    .max()
                    .unwrap_or(1)
                    .max(1);
                (0..n).map(|i| format!("j{i}")).collect()
            }
        };
        let n = joints.len();
        if n == 0 || n > MAX_JOINTS {
            return Err(PyValueError::new_err(format!(
                "joints: {n} joints; a controller has 1 to {MAX_JOINTS}"
            )));
        }
        let distinct: std::collections::BTreeSet<&String> = joints.iter().collect();
        if distinct.len() != n {
            return Err(PyValueError::new_err("joints: two joints share a name"));
        }
        let kp = vector(kp, n, "kp")?;
        let kd = vector(kd, n, "kd")?;
        let m_hat = vector(nominal_inertia, n, "nominal_inertia")?;
        let limit = match torque_limit.filter(|v| !v.is_none()) {
            Some(v) => limits(v, n, "torque_limit")?,
            None => vec![f64::INFINITY; n],
        };
        let wraps: Vec<bool> = match wraps_position.filter(|v| !v.is_none()) {
            Some(v) => flags(v, n, "wraps_position")?,
            None => vec![false; n],
        };
        let q_filter = q_filter_json(q_filter)?;
        let parameters = LawParameters {
            variant,
            q_filter: q_filter_of(&q_filter)?,
            kp: &kp,
            kd: &kd,
            nominal_inertia: &m_hat,
            torque_limit: &limit,
            wraps_position: &wraps,
            switch_on: (switch_on_time, switch_on_ramp),
            period,
        };
        let law = controller_from_parameters(&parameters).map_err(|e| law_error(e, &joints))?;
        let recipe = Recipe::Parameters(ParameterRecipe {
            variant: variant.name(),
            kp: kp.clone(),
            kd: kd.clone(),
            nominal_inertia: m_hat.clone(),
            q_filter,
            period,
            torque_limit: limit.clone(),
            switch_on: (switch_on_time, switch_on_ramp),
            joints: joints.clone(),
            wraps_position: wraps.clone(),
        });
        Ok(Controller {
            recipe,
            law,
            variant,
            period,
            torque: vec![0.0; n],
            last: vec![JointCommand::default(); n],
            joints,
            nominal_inertia: m_hat,
            hold_torque: None,
            scene: None,
            state: None,
            estimator: None,
            k: 0,
        })
    }

    /// The controller of a scene's `[controller]` (with `set` overrides): its law, m̂ (also
    /// `"mass-matrix"`), torque limits, switch-on, `initial_estimate`, the model torque of
    /// `pd-gravity`/`computed-torque` from the URDF model, `[estimator] compensate`, and the
    /// scene's reference (used when `step()` is given no `q_ref`).
    #[staticmethod]
    #[pyo3(signature = (scene, set=None))]
    fn from_scene(
        py: Python<'_>,
        scene: &Bound<'_, PyAny>,
        set: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let recipe = SceneRecipe::of(scene, set)?;
        let e = build_experiment(py, &recipe)?;
        let n = e.joints.len();
        Ok(Controller {
            recipe: Recipe::Scene(recipe),
            variant: e.variant,
            period: e.period,
            torque: vec![0.0; n],
            last: vec![JointCommand::default(); n],
            nominal_inertia: e.nominal_inertia.clone(),
            hold_torque: e.hold_torque.clone(),
            scene: Some(SceneParts {
                model: e
                    .nominal
                    .arm
                    .clone()
                    .filter(|_| e.variant.is_model_based())
                    .map(|arm| {
                        let scratch = ModelScratch::new(&arm);
                        (arm, scratch)
                    }),
                compensation: e
                    .estimator
                    .compensate
                    .then(|| (e.estimator.clone(), e.nominal.clone())),
                references: e.references.clone(),
                initial_position: e.initial_position.clone(),
                scene: e.name.clone(),
            }),
            joints: e.joints.clone(),
            law: e.controller,
            state: None,
            estimator: None,
            k: 0,
        })
    }

    /// One control sample at t = k·T (or `t`): the measured `q`, `qd` (and `qdd`, read by
    /// `td-direct` only; `tau_ext` by `td-ideal` only), the reference (`q_ref`, `qd_ref`,
    /// `qdd_ref`; the scene's when `q_ref` is None) → the torque to hold until the next
    /// sample (after the torque limit), one per joint. `feedforward` is added to the law's
    /// torque. The first call sets the law's state from its measurement.
    #[pyo3(signature = (q, qd, qdd=None, q_ref=None, qd_ref=None, qdd_ref=None, *, t=None, feedforward=None, tau_ext=None))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: Option<&Bound<'py, PyAny>>,
        q_ref: Option<&Bound<'py, PyAny>>,
        qd_ref: Option<&Bound<'py, PyAny>>,
        qdd_ref: Option<&Bound<'py, PyAny>>,
        t: Option<f64>,
        feedforward: Option<&Bound<'py, PyAny>>,
        tau_ext: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.joints.len();
        let q = vector(q, n, "q")?;
        let qd = vector(qd, n, "qd")?;
        let qdd = self.optional(qdd, "qdd")?;
        let tau_ext = self.optional(tau_ext, "tau_ext")?;
        let extra = self.optional(feedforward, "feedforward")?;
        let needs = |name: &str, given: bool, sensor: &str| {
            if given {
                Ok(())
            } else {
                Err(PyValueError::new_err(format!(
                    "{name}: `{}` reads {sensor}: pass {name}=",
                    self.variant.name()
                )))
            }
        };
        match self.variant {
            Variant::TdDirect => needs("qdd", qdd.is_some(), "an accelerometer")?,
            Variant::TdIdeal => needs("tau_ext", tau_ext.is_some(), "the external torque")?,
            _ => {}
        }
        if let Some(t) = t.filter(|t| !t.is_finite()) {
            return Err(PyValueError::new_err(format!("t: must be finite, got {t}")));
        }
        let t = t.unwrap_or(self.k as f64 * self.period);
        let references: Vec<Reference> = match q_ref.filter(|v| !v.is_none()) {
            Some(v) => {
                let position = vector(v, n, "q_ref")?;
                let velocity = self.optional(qd_ref, "qd_ref")?;
                let acceleration = self.optional(qdd_ref, "qdd_ref")?;
                (0..n)
                    .map(|i| Reference {
                        position: position[i],
                        velocity: velocity.as_ref().map_or(0.0, |v| v[i]),
                        acceleration: acceleration.as_ref().map_or(0.0, |v| v[i]),
                    })
                    .collect()
            }
            None => self.references_at(t).ok_or_else(|| {
                PyValueError::new_err("q_ref: needed (this controller has no scene reference)")
            })?,
        };
        let samples: Vec<JointSample> = (0..n)
            .map(|i| JointSample {
                position: q[i],
                velocity: qd[i],
                acceleration: qdd.as_ref().map_or(0.0, |v| v[i]),
                external_torque: tau_ext.as_ref().map_or(0.0, |v| v[i]),
            })
            .collect();
        let torque = guarded(|| {
            if self.state.is_none() {
                self.state = Some(match &self.hold_torque {
                    Some(hold) => self.law.initial_state_holding(&samples, hold),
                    None => self.law.initial_state(&samples),
                });
            }
            let model = self
                .scene
                .as_mut()
                .and_then(|s| s.model.as_mut())
                .map(|(arm, scratch)| (&*arm, scratch));
            let mut feedforward = vec![0.0; n];
            model_feedforward(
                self.variant,
                &self.law,
                model,
                &references,
                &samples,
                &mut feedforward,
            );
            if let Some(extra) = &extra {
                for (f, x) in feedforward.iter_mut().zip(extra) {
                    *f += x;
                }
            }
            if let Some((estimator, nominal)) =
                self.scene.as_ref().and_then(|s| s.compensation.as_ref())
            {
                let state = self
                    .estimator
                    .get_or_insert_with(|| estimator.initial_state());
                let measurement = Measurement {
                    joints: samples.clone(),
                };
                estimator.update(state, nominal, &measurement, &self.torque);
                for (f, e) in feedforward.iter_mut().zip(&state.observer.estimate) {
                    *f -= e;
                }
            }
            let state = self.state.as_mut().expect("set above");
            self.law.step(
                state,
                t,
                &references,
                &samples,
                &feedforward,
                &mut self.last,
            );
            self.torque = self.last.iter().map(|c| c.torque).collect();
            self.k += 1;
            Ok(self.torque.clone())
        })?;
        Ok(array(py, torque))
    }

    /// The scene's reference at t (default: the next sample's): `(q_ref, qd_ref, qdd_ref)`.
    #[pyo3(signature = (t=None))]
    fn reference<'py>(
        &self,
        py: Python<'py>,
        t: Option<f64>,
    ) -> PyResult<(Array<'py>, Array<'py>, Array<'py>)> {
        let t = t.unwrap_or(self.k as f64 * self.period);
        let r = self
            .references_at(t)
            .ok_or_else(|| PyValueError::new_err("this controller has no scene reference"))?;
        Ok((
            array(py, r.iter().map(|r| r.position).collect()),
            array(py, r.iter().map(|r| r.velocity).collect()),
            array(py, r.iter().map(|r| r.acceleration).collect()),
        ))
    }

    /// A copy of the law, its state included: it steps on as this one would.
    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// The controller as plain Python values (what `pickle` stores): `recipe` (the
    /// arguments it was built with: `{"scene", "set", "hash"}` of `from_scene`, or `{"parameters":
    /// {...}}` of `Controller(...)`), and its changing part: `k`, `torque` (the last, N·m),
    /// `last` (per joint ū, d̂, τ commanded, τ, saturated), `law` (per joint the law's state,
    /// None before the first sample) and `estimator` (the compensation's, or None).
    #[pyo3(name = "get_state")]
    fn snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("kind", "Controller")?;
        let recipe = match &self.recipe {
            Recipe::Scene(r) => r.to_dict(py)?,
            Recipe::Parameters(p) => {
                let kwargs = PyDict::new(py);
                kwargs.set_item("variant", &p.variant)?;
                kwargs.set_item("kp", &p.kp)?;
                kwargs.set_item("kd", &p.kd)?;
                kwargs.set_item("nominal_inertia", &p.nominal_inertia)?;
                kwargs.set_item(
                    "q_filter",
                    p.q_filter
                        .as_ref()
                        .map(|q| crate::convert::json_to_py(py, q))
                        .transpose()?,
                )?;
                kwargs.set_item("period", p.period)?;
                kwargs.set_item("torque_limit", &p.torque_limit)?;
                kwargs.set_item("switch_on_time", p.switch_on.0)?;
                kwargs.set_item("switch_on_ramp", p.switch_on.1)?;
                kwargs.set_item("joints", &p.joints)?;
                kwargs.set_item("wraps_position", &p.wraps_position)?;
                let r = PyDict::new(py);
                r.set_item("parameters", kwargs)?;
                r
            }
        };
        d.set_item("recipe", recipe)?;
        d.set_item("k", self.k)?;
        d.set_item("torque", &self.torque)?;
        let last: Vec<Vec<f64>> = self
            .last
            .iter()
            .map(|c| {
                vec![
                    c.outer_loop,
                    c.disturbance_estimate,
                    c.commanded_torque,
                    c.torque,
                    if c.saturated { 1.0 } else { 0.0 },
                ]
            })
            .collect();
        d.set_item("last", last)?;
        let law: Option<Vec<Vec<f64>>> = self
            .state
            .as_ref()
            .map(|s| s.joints.iter().map(|j| j.to_array().to_vec()).collect());
        d.set_item("law", law)?;
        d.set_item(
            "estimator",
            self.estimator.as_ref().map(EstimatorState::to_values),
        )?;
        Ok(d)
    }

    /// Takes back the changing part of `get_state()` (of this controller or of one built
    /// with the same recipe; the recipe itself is not read): it then steps on as the one
    /// whose state it was.
    #[pyo3(name = "set_state")]
    fn restore(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.joints.len();
        let k = state_k(state)?;
        let torque = state_floats(state, "torque", n)?;
        let rows = |name: &str, width: usize| -> PyResult<Option<Vec<Vec<f64>>>> {
            let value = state_item(state, name)?;
            if value.is_none() {
                return Ok(None);
            }
            let rows: Vec<Vec<f64>> = value.extract().map_err(|_| {
                PyTypeError::new_err(format!("state[{name:?}]: expected lists of floats"))
            })?;
            if rows.len() != n || rows.iter().any(|r| r.len() != width) {
                return Err(PyValueError::new_err(format!(
                    "state[{name:?}]: expected {n} lists of {width} values (a state of another controller?)"
                )));
            }
            Ok(Some(rows))
        };
        let last = rows("last", 5)?.unwrap_or_default();
        let law = rows("law", JointLawState::LEN)?;
        let estimator = state
            .get_item("estimator")
            .ok()
            .filter(|v| !v.is_none())
            .map(|v| {
                v.extract::<Vec<f64>>().map_err(|_| {
                    PyTypeError::new_err("state[\"estimator\"]: expected a list of floats")
                })
            })
            .transpose()?;
        let estimator = match (
            estimator,
            self.scene.as_ref().and_then(|s| s.compensation.as_ref()),
        ) {
            (None, _) => None,
            (Some(values), Some((lab, _))) => {
                let mut restored = lab.initial_state();
                if !restored.restore(&values) {
                    return Err(PyValueError::new_err(
                        "state[\"estimator\"]: not the state of this controller's estimator",
                    ));
                }
                Some(restored)
            }
            (Some(_), None) => {
                return Err(PyValueError::new_err(
                    "state[\"estimator\"]: this controller has no estimator compensation",
                ))
            }
        };
        self.k = k;
        self.torque = torque;
        self.last = last
            .iter()
            .map(|r| JointCommand {
                outer_loop: r[0],
                disturbance_estimate: r[1],
                commanded_torque: r[2],
                torque: r[3],
                saturated: r[4] != 0.0,
            })
            .collect();
        if self.last.is_empty() {
            self.last = vec![JointCommand::default(); n];
        }
        self.state = law.map(|rows| ControllerState {
            joints: rows
                .iter()
                .map(|r| {
                    let mut a = [0.0; JointLawState::LEN];
                    a.copy_from_slice(r);
                    JointLawState::from_array(a)
                })
                .collect(),
        });
        self.estimator = estimator;
        Ok(())
    }

    /// Back to before the first sample (the next `step()` starts the law again at t = 0).
    fn reset(&mut self) {
        self.state = None;
        self.estimator = None;
        self.k = 0;
        self.torque = vec![0.0; self.joints.len()];
        self.last = vec![JointCommand::default(); self.joints.len()];
    }

    /// What the law decided at the last sample: `outer_loop` (ū), `d_hat`, `tau_commanded`
    /// (before the limit), `tau` and `saturated`, one per joint.
    #[getter]
    fn last<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let c = &self.last;
        d.set_item(
            "outer_loop",
            array(py, c.iter().map(|c| c.outer_loop).collect()),
        )?;
        d.set_item(
            "d_hat",
            array(py, c.iter().map(|c| c.disturbance_estimate).collect()),
        )?;
        d.set_item(
            "tau_commanded",
            array(py, c.iter().map(|c| c.commanded_torque).collect()),
        )?;
        d.set_item("tau", array(py, c.iter().map(|c| c.torque).collect()))?;
        d.set_item(
            "saturated",
            PyArray1::from_vec(py, c.iter().map(|c| c.saturated).collect()),
        )?;
        Ok(d)
    }

    /// d̂ at the last sample, one per joint.
    #[getter]
    fn d_hat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(
            py,
            self.last.iter().map(|c| c.disturbance_estimate).collect(),
        )
    }

    #[getter]
    fn joints(&self) -> Vec<String> {
        self.joints.clone()
    }

    /// T, s.
    #[getter]
    fn period(&self) -> f64 {
        self.period
    }

    #[getter]
    fn variant(&self) -> String {
        self.variant.name()
    }

    /// m̂ per joint.
    #[getter]
    fn nominal_inertia<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.nominal_inertia.clone())
    }

    /// Samples stepped so far.
    #[getter]
    fn k(&self) -> usize {
        self.k
    }

    /// t of the next sample, s.
    #[getter]
    fn time(&self) -> f64 {
        self.k as f64 * self.period
    }

    /// The scene's q at t = 0 (from_scene only), rad (m).
    #[getter]
    fn initial_position<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.scene
            .as_ref()
            .map(|s| array(py, s.initial_position.clone()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(variant={:?}, joints={}, period={}{})",
            self.variant.name(),
            self.joints.len(),
            self.period,
            self.scene
                .as_ref()
                .map_or(String::new(), |s| format!(", scene={:?}", s.scene))
        )
    }
}
