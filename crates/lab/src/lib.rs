//! `tddob-lab`: robot-arm disturbance experiments as a library, in the shape of MuJoCo's
//! `mj_step(m, d)` and Pinocchio's `Model`/`Data`.
//!
//! - [`scene`]: the TOML scene format, parsed and checked field by field.
//! - [`experiment`]: the immutable [`Experiment`] built from a scene with its plant, the plain
//!   [`RunState`], and [`step`], one control period (measure → estimate → control → apply)
//!   that returns the [`Row`] every output reads. Controllers and estimators see only the
//!   [`Measurement`] and the nominal model the experiment holds, never the plant.
//! - [`analysis`]: what the paper's analysis predicts for a built experiment.
//! - [`metrics`]: `metrics.json`, a [`RowSink`] over the rows.
//! - [`signals`]: the one table of per-joint signals (names, units, meanings).
//!
//! Stepping an experiment by hand, e.g. to change nothing but read the state between steps:
//!
//! ```
//! use std::path::Path;
//! use tddob_lab::{scene, step, RunState};
//!
//! let text = r#"
//!     duration = 0.5
//!     control_period = 0.001
//!     [plant]
//!     type = "linear"
//!     joint = "x"
//!     mass = 1.0
//!     [reference.x]
//!     type = "step"
//!     to = 0.1
//!     [controller]
//!     variant = "td-delayed"
//!     kp = 400.0
//!     kd = 40.0
//!     nominal_inertia = 1.0
//!     [[disturbance]]
//!     type = "step"
//!     joint = "x"
//!     value = 5.0
//! "#;
//! let loaded = scene::parse(Path::new("step.toml"), text, &[]).unwrap();
//! let (experiment, mut plant) = tddob_lab::build(&loaded).unwrap();
//! let mut state = RunState::new(&experiment, plant.as_ref());
//! let mut rows = Vec::new();
//! while !state.finished(&experiment) {
//!     // `step` reuses the state's row: keep a copy of what you need.
//!     rows.push(step(&experiment, &mut state, plant.as_mut()).clone());
//! }
//! assert_eq!(rows.len(), experiment.steps);
//! // The TD-DOB rejects the 5 N step: the joint settles on its reference.
//! let last = &rows.last().unwrap().joints[0];
//! assert!((last.q_ref - last.q).abs() < 1e-4, "e = {}", last.e);
//! // ... and its estimate is the disturbance it rejects (`m̂·q̈ + d = τ`: d = −τ_ext).
//! assert!((last.d_hat + 5.0).abs() < 1e-3, "d̂ = {}", last.d_hat);
//! ```

pub mod analysis;
pub mod error;
pub mod experiment;
pub mod metrics;
pub mod scene;
pub mod signals;

pub use error::Error;
pub use experiment::{
    build, run, step, Experiment, JointRow, Measurement, Outcome, Outputs, Row, RowSink, RunState,
    StopToken,
};
