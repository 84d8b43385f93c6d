//! The scene's external-torque estimator: the model terms each measurement needs, from the
//! nominal URDF model (or the linear plant's m, b, k) at the measured state, fed to the
//! controller crate's observer.

use tddob_analysis::LinearPlant;
use tddob_control::{
    inverse_dynamics_residual, momentum_residual, ExternalTorqueObserver, ExternalTorqueState,
    MomentumSample,
};

use super::{Measurement, NominalModel};
use crate::error::{Error, Kind, Subject};
use crate::scene::{EstimatorKind, LoadedScene};

/// Which nominal model the estimator's measurement uses.
#[derive(Clone, Debug, PartialEq)]
enum Model {
    /// The URDF model (no payload, no mass scale).
    Arm,
    /// `m q̈ + b q̇ + k q`, one joint.
    Linear(LinearPlant),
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
    /// What the contact link's Jacobian lets `F̂` identify, at q0.
    pub identifiability: Option<Identifiability>,
}

/// What `F̂ = (Jᵀ)⁺τ̂_ext` can identify at a link: the rank and conditioning of its 6×n
/// Jacobian J, and the wrench directions Jᵀ maps to no joint torque (which F̂ cannot see).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Identifiability {
    /// The rank of J (singular values above 1e-9 of the largest); 6 identifies every wrench.
    pub rank: usize,
    /// σ_max/σ_min of J, `null` when the rank is below 6.
    pub condition_number: Option<f64>,
    /// Unit wrenches `[fx, fy, fz, mx, my, mz]` (world frame, moment about the link origin)
    /// in the null space of Jᵀ: a contact wrench along them moves no joint torque.
    pub unidentifiable: Vec<[f64; 6]>,
}

impl Identifiability {
    /// The identifiability of `jacobian` (6×n).
    pub fn of(jacobian: &nalgebra::DMatrix<f64>) -> Self {
        // The left null space of J from the eigen-decomposition of J Jᵀ (6×6, symmetric).
        let eig = nalgebra::SymmetricEigen::new(jacobian * jacobian.transpose());
        let largest = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        let tolerance = largest * 1e-18; // σ² below (1e-9 σ_max)²
        let mut singular: Vec<f64> = eig.eigenvalues.iter().map(|v| v.max(0.0).sqrt()).collect();
        singular.sort_by(f64::total_cmp);
        let rank = eig.eigenvalues.iter().filter(|v| **v > tolerance).count();
        let unidentifiable = (0..6)
            .filter(|&i| eig.eigenvalues[i] <= tolerance)
            .map(|i| {
                let v = eig.eigenvectors.column(i);
                [v[0], v[1], v[2], v[3], v[4], v[5]]
            })
            .collect();
        Identifiability {
            rank,
            condition_number: (rank == 6).then(|| singular[5] / singular[0]),
            unidentifiable,
        }
    }
}

/// The estimator's changing part: the observer, and the last measurement with its model terms.
#[derive(Clone, Debug, Default)]
pub struct EstimatorState {
    pub observer: ExternalTorqueState,
    previous: Option<(Measurement, MomentumSample)>,
}

pub(super) fn build_estimator(
    scene: &LoadedScene,
    joints: &[String],
    nominal: &NominalModel,
) -> Result<Estimator, Error> {
    let spec = &scene.scene.estimator;
    let gain = scene.per_joint(joints, "estimator.bandwidth", &spec.bandwidth)?;
    let threshold = spec
        .threshold
        .as_ref()
        .map(|t| scene.per_joint(joints, "estimator.threshold", t))
        .transpose()?;
    let observer = ExternalTorqueObserver::new(&gain, threshold, scene.scene.control_period)
        .map_err(|e| {
            scene.error(
                format!("estimator.{}", e.parameter),
                Kind::OutOfRange,
                e.message,
            )
        })?;
    let model = match nominal.linear {
        Some(plant) if joints.len() == 1 => Model::Linear(plant),
        _ => Model::Arm,
    };
    let contact_link = match (&spec.contact_link, &nominal.arm) {
        (None, _) => None,
        (Some(name), Some(arm)) => match arm.robot.link_index(name) {
            Some(i) => Some((i, name.clone())),
            None => {
                return Err(scene
                    .error(
                        "estimator.contact_link",
                        Kind::UnknownName,
                        format!("unknown link `{name}` in the URDF"),
                    )
                    .about(Subject::Link(name.clone())))
            }
        },
        (Some(_), None) => {
            return Err(scene.error(
                "estimator.contact_link",
                Kind::Inconsistent,
                "needs a URDF plant",
            ));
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
        identifiability: None,
    })
}

impl Estimator {
    /// The name used in scene files.
    pub fn kind_name(&self) -> String {
        self.kind.name()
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
    fn momentum_sample(&self, nominal: &NominalModel, m: &Measurement) -> MomentumSample {
        let (q, qd) = (m.positions(), m.velocities());
        match (&self.model, &nominal.arm) {
            (Model::Linear(p), _) => MomentumSample {
                momentum: vec![p.mass * qd[0]],
                momentum_rate: vec![-p.damping * qd[0] - p.stiffness * q[0]],
            },
            (Model::Arm, Some(arm)) => {
                let terms = arm.robot.momentum_terms(&q, &qd, &arm.gravity);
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

    /// `M(q)q̈ + C(q,q̇)q̇ + g(q)` at the measurement `before` with the mean acceleration to
    /// `after`.
    fn inverse_dynamics(
        &self,
        nominal: &NominalModel,
        before: &Measurement,
        after: &Measurement,
    ) -> Vec<f64> {
        let (q, qd) = (before.positions(), before.velocities());
        let qdd: Vec<f64> = before
            .joints
            .iter()
            .zip(&after.joints)
            .map(|(b, a)| (a.velocity - b.velocity) / self.period)
            .collect();
        match (&self.model, &nominal.arm) {
            (Model::Linear(p), _) => {
                vec![p.mass * qdd[0] + p.damping * qd[0] + p.stiffness * q[0]]
            }
            (Model::Arm, Some(arm)) => arm.inverse_dynamics(&q, &qd, &qdd),
            (Model::Arm, None) => vec![0.0; q.len()],
        }
    }

    /// Feeds the measurement at t with the torque held over the last period; returns true
    /// when a collision is detected at t. The estimate is `state.observer.estimate`.
    pub fn update(
        &self,
        state: &mut EstimatorState,
        nominal: &NominalModel,
        measurement: &Measurement,
        torque: &[f64],
    ) -> bool {
        let now = match self.kind {
            EstimatorKind::Momentum => self.momentum_sample(nominal, measurement),
            EstimatorKind::TdDob => MomentumSample::default(),
        };
        let started = match &state.previous {
            None => false,
            Some((before, model)) => {
                let raw = match self.kind {
                    EstimatorKind::Momentum => momentum_residual(model, &now, torque, self.period),
                    EstimatorKind::TdDob => inverse_dynamics_residual(
                        &self.inverse_dynamics(nominal, before, measurement),
                        torque,
                    ),
                };
                self.observer.update(&mut state.observer, &raw)
            }
        };
        state.previous = Some((measurement.clone(), now));
        started
    }
}
