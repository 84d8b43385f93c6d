//! The scene's external-torque estimator: the model terms each measurement needs, from the
//! URDF model (or the linear plant's m, b, k), fed to the controller crate's observer.

use tddob_control::{
    inverse_dynamics_residual, momentum_residual, ExternalTorqueObserver, ExternalTorqueState,
    JointSample, MomentumSample,
};
use tddob_sim::Plant;

use super::controller::per_joint;
use crate::error::Error;
use crate::scene::{EstimatorKind, LoadedScene, PlantSpec};

/// What the estimator knows of the plant.
#[derive(Clone, Debug, PartialEq)]
enum Model {
    /// The URDF model (no payload, no mass scale), through the arm.
    Arm,
    /// `m q̈ + b q̇ + k q`, one joint.
    Linear {
        mass: f64,
        damping: f64,
        stiffness: f64,
    },
}

/// The estimator of a scene (immutable once built).
#[derive(Clone, Debug, PartialEq)]
pub struct Estimator {
    pub kind: EstimatorKind,
    observer: ExternalTorqueObserver,
    model: Model,
    period: f64,
    /// Add `−τ̂_ext` to the torque.
    pub compensate: bool,
    /// Link index (URDF model) of the contact wrench estimate, with its name.
    pub contact_link: Option<(usize, String)>,
    /// λ of the damped pseudo-inverse, N·m.
    pub wrench_damping: f64,
}

/// The estimator's changing part: the observer, and the last sample with its model terms.
#[derive(Clone, Debug, Default)]
pub struct EstimatorState {
    pub observer: ExternalTorqueState,
    previous: Option<(Vec<JointSample>, MomentumSample)>,
}

pub(super) fn build_estimator(
    scene: &LoadedScene,
    joints: &[String],
    plant: &dyn Plant,
) -> Result<Estimator, Error> {
    let spec = &scene.scene.estimator;
    let gain = per_joint(scene, joints, "estimator.bandwidth", &spec.bandwidth)?;
    let threshold = spec
        .threshold
        .as_ref()
        .map(|t| per_joint(scene, joints, "estimator.threshold", t))
        .transpose()?;
    let observer = ExternalTorqueObserver::new(&gain, threshold, scene.scene.control_period)
        .map_err(|e| scene.error(format!("estimator.{}", e.parameter), e.message))?;
    let linear = match &scene.scene.plant {
        PlantSpec::Linear(l) => Some((l.mass, l.damping, l.stiffness)),
        PlantSpec::Urdf(u) if joints.len() == 1 => {
            u.linear.as_ref().map(|l| (l.mass, l.damping, l.stiffness))
        }
        PlantSpec::Urdf(_) => None,
    };
    let model = match linear {
        Some((mass, damping, stiffness)) => Model::Linear {
            mass,
            damping,
            stiffness,
        },
        None => Model::Arm,
    };
    let contact_link = match (&spec.contact_link, plant.arm()) {
        (None, _) => None,
        (Some(name), Some(arm)) => match arm.model.link_index(name) {
            Some(i) => Some((i, name.clone())),
            None => {
                return Err(scene.error(
                    "estimator.contact_link",
                    format!("unknown link `{name}` in the URDF"),
                ))
            }
        },
        (Some(_), None) => {
            return Err(scene.error("estimator.contact_link", "needs a URDF plant"));
        }
    };
    Ok(Estimator {
        kind: spec.kind,
        observer,
        model,
        period: scene.scene.control_period,
        compensate: spec.compensate,
        contact_link,
        wrench_damping: spec.wrench_damping,
    })
}

fn positions(samples: &[JointSample]) -> Vec<f64> {
    samples.iter().map(|s| s.position).collect()
}

fn velocities(samples: &[JointSample]) -> Vec<f64> {
    samples.iter().map(|s| s.velocity).collect()
}

impl Estimator {
    /// The name used in scene files.
    pub fn kind_name(&self) -> &'static str {
        match self.kind {
            EstimatorKind::Momentum => "momentum",
            EstimatorKind::TdDob => "td-dob",
        }
    }

    /// Link and λ of the contact force estimate, if the scene asks for one.
    pub fn contact_force_link(&self) -> Option<(usize, f64)> {
        self.contact_link
            .as_ref()
            .map(|(l, _)| (*l, self.wrench_damping))
    }

    /// True when a threshold is set.
    pub fn detects_collisions(&self) -> bool {
        self.observer.detects_collisions()
    }

    pub fn initial_state(&self) -> EstimatorState {
        EstimatorState {
            observer: self.observer.initial_state(),
            previous: None,
        }
    }

    /// `p = M q̇` and `Cᵀq̇ − g` at the measured state.
    fn momentum_sample(&self, plant: &dyn Plant, samples: &[JointSample]) -> MomentumSample {
        let (q, qd) = (positions(samples), velocities(samples));
        match (&self.model, plant.arm()) {
            (
                Model::Linear {
                    mass,
                    damping,
                    stiffness,
                },
                _,
            ) => MomentumSample {
                momentum: vec![mass * qd[0]],
                momentum_rate: vec![-damping * qd[0] - stiffness * q[0]],
            },
            (Model::Arm, Some(arm)) => {
                let terms = arm.nominal_momentum_terms(&q, &qd);
                let rate = terms
                    .coriolis_transpose
                    .iter()
                    .zip(&terms.gravity)
                    .map(|(c, g)| c - g)
                    .collect();
                MomentumSample {
                    momentum: terms.momentum,
                    momentum_rate: rate,
                }
            }
            (Model::Arm, None) => MomentumSample {
                momentum: vec![0.0; q.len()],
                momentum_rate: vec![0.0; q.len()],
            },
        }
    }

    /// `M(q)q̈ + C(q,q̇)q̇ + g(q)` at the state `before` with the mean acceleration to `after`.
    fn inverse_dynamics(
        &self,
        plant: &dyn Plant,
        before: &[JointSample],
        after: &[JointSample],
    ) -> Vec<f64> {
        let (q, qd) = (positions(before), velocities(before));
        let qdd: Vec<f64> = before
            .iter()
            .zip(after)
            .map(|(b, a)| (a.velocity - b.velocity) / self.period)
            .collect();
        match (&self.model, plant.arm()) {
            (
                Model::Linear {
                    mass,
                    damping,
                    stiffness,
                },
                _,
            ) => vec![mass * qdd[0] + damping * qd[0] + stiffness * q[0]],
            (Model::Arm, Some(arm)) => arm.nominal_inverse_dynamics_at(&q, &qd, &qdd),
            (Model::Arm, None) => vec![0.0; q.len()],
        }
    }

    /// Feeds the measured sample at t with the torque held over the last period; returns
    /// true when a collision is detected at t. The estimate is `state.observer.estimate`.
    pub fn update(
        &self,
        state: &mut EstimatorState,
        plant: &dyn Plant,
        samples: &[JointSample],
        torque: &[f64],
    ) -> bool {
        let now = match self.kind {
            EstimatorKind::Momentum => self.momentum_sample(plant, samples),
            EstimatorKind::TdDob => MomentumSample::default(),
        };
        let started = match &state.previous {
            None => false,
            Some((before, model)) => {
                let raw = match self.kind {
                    EstimatorKind::Momentum => momentum_residual(model, &now, torque, self.period),
                    EstimatorKind::TdDob => inverse_dynamics_residual(
                        &self.inverse_dynamics(plant, before, samples),
                        torque,
                    ),
                };
                self.observer.update(&mut state.observer, &raw)
            }
        };
        state.previous = Some((samples.to_vec(), now));
        started
    }
}
