//! The scene's external-torque estimator: the model terms each measurement needs, from the
//! nominal URDF model (or the linear plant's m, b, k) at the measured state, fed to the
//! controller crate's observer.

use tddob_analysis::LinearPlant;
use tddob_control::{
    inverse_dynamics_residual, momentum_residual, ExternalTorqueObserver, ExternalTorqueState,
    JointSample, MomentumSample, ParamError,
};
use tddob_model::{DynamicsData, MomentumTerms};

use super::{Measurement, NominalModel};
use crate::error::{Error, Kind, Subject};
use crate::scene::{EstimatorKind, LoadedScene};

/// Which nominal model the estimator's measurement uses.
#[derive(Clone, Debug, PartialEq)]
enum Model {
    /// The URDF model (no payload, no mass scale).
    Arm,
    /// `m q̈ + b q̇ + k q` per joint, the joints uncoupled.
    Linear(Vec<LinearPlant>),
}

/// The estimator of a scene (immutable once built).
#[derive(Clone, Debug, PartialEq)]
pub struct Estimator {
    pub kind: EstimatorKind,
    observer: ExternalTorqueObserver,
    model: Model,
    period: f64,
    /// The URDF model's scratch, sized at build (`None` for a linear model).
    data: Option<DynamicsData>,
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

/// The estimator's changing part: the observer, the last measurement with its model terms,
/// and the scratch of one update, all sized at [`Estimator::initial_state`] so that
/// [`Estimator::update`] allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct EstimatorState {
    pub observer: ExternalTorqueState,
    /// A measurement has been fed: `previous` and `before` hold it.
    primed: bool,
    previous: Vec<JointSample>,
    /// The momentum terms at `previous`, and at the measurement being fed.
    before: MomentumSample,
    now: MomentumSample,
    scratch: Scratch,
}

/// Per joint: the raw measurement, q, q̇, q̈ and the inverse dynamics; the URDF model's momentum
/// terms and the scratch of its algorithms.
#[derive(Clone, Debug, Default)]
struct Scratch {
    raw: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    inverse_dynamics: Vec<f64>,
    terms: MomentumTerms,
    data: Option<DynamicsData>,
}

impl EstimatorState {
    /// What carries from one update to the next as plain numbers, for a snapshot (the scratch
    /// is rewritten by every update and is not in it): 1 (0) when primed, per joint the last
    /// measurement's q, q̇, q̈ and τ_ext, the momentum terms before and now (p, then its rate,
    /// per joint each), then the observer's [`ExternalTorqueState::to_values`].
    pub fn to_values(&self) -> Vec<f64> {
        let mut out = vec![if self.primed { 1.0 } else { 0.0 }];
        for s in &self.previous {
            out.extend([s.position, s.velocity, s.acceleration, s.external_torque]);
        }
        for m in [&self.before, &self.now] {
            out.extend(&m.momentum);
            out.extend(&m.momentum_rate);
        }
        out.extend(self.observer.to_values());
        out
    }

    /// Takes back the values of [`EstimatorState::to_values`] of a state of the same
    /// estimator; false, and the state unchanged, for values of another length.
    pub fn restore(&mut self, values: &[f64]) -> bool {
        let n = self.previous.len();
        let head = 1 + 4 * n + 4 * n;
        if values.len() != head + self.observer.to_values().len()
            || [&self.before, &self.now]
                .iter()
                .any(|m| m.momentum.len() != n || m.momentum_rate.len() != n)
        {
            return false;
        }
        self.primed = values[0] != 0.0;
        for (s, v) in self.previous.iter_mut().zip(values[1..].chunks_exact(4)) {
            s.position = v[0];
            s.velocity = v[1];
            s.acceleration = v[2];
            s.external_torque = v[3];
        }
        let mut at = 1 + 4 * n;
        for m in [&mut self.before, &mut self.now] {
            m.momentum.copy_from_slice(&values[at..at + n]);
            m.momentum_rate.copy_from_slice(&values[at + n..at + 2 * n]);
            at += 2 * n;
        }
        self.observer.restore(&values[head..])
    }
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
        Some(plant) if joints.len() == 1 => Model::Linear(vec![plant]),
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
        data: match model {
            Model::Arm => nominal.arm.as_ref().map(|a| a.robot.data()),
            Model::Linear(_) => None,
        },
        model,
        period: scene.scene.control_period,
        compensate: spec.compensate,
        contact_link,
        wrench_damping: spec.wrench_damping,
        identifiability: None,
    })
}

impl Estimator {
    /// An estimator given by parameters rather than a scene, on the uncoupled linear model
    /// `m q̈ + b q̇ + k q = τ` of each joint (`plants`): K per joint (`bandwidth`, rad/s), the
    /// collision threshold per joint (N·m, N), at the control period `period` (s).
    pub fn linear(
        kind: EstimatorKind,
        plants: &[LinearPlant],
        bandwidth: &[f64],
        threshold: Option<Vec<f64>>,
        period: f64,
    ) -> Result<Estimator, ParamError> {
        for p in plants {
            ParamError::check_positive("mass", p.mass)?;
            for (name, v) in [("damping", p.damping), ("stiffness", p.stiffness)] {
                if !v.is_finite() {
                    return Err(ParamError::new(name, format!("must be finite, got {v}")));
                }
            }
        }
        if bandwidth.len() != plants.len()
            || threshold.as_ref().is_some_and(|t| t.len() != plants.len())
        {
            return Err(ParamError::new("bandwidth", "one value per joint"));
        }
        Ok(Estimator {
            kind,
            observer: ExternalTorqueObserver::new(bandwidth, threshold, period)?,
            model: Model::Linear(plants.to_vec()),
            period,
            data: None,
            compensate: false,
            contact_link: None,
            wrench_damping: 0.0,
            identifiability: None,
        })
    }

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

    /// The number of joints it observes.
    pub fn joints(&self) -> usize {
        self.observer.joints()
    }

    /// At rest with a zero estimate, before the first measurement, with every buffer an
    /// update needs.
    pub fn initial_state(&self) -> EstimatorState {
        let n = self.joints();
        let sample = || MomentumSample {
            momentum: vec![0.0; n],
            momentum_rate: vec![0.0; n],
        };
        EstimatorState {
            observer: self.observer.initial_state(),
            primed: false,
            previous: vec![JointSample::default(); n],
            before: sample(),
            now: sample(),
            scratch: Scratch {
                raw: vec![0.0; n],
                q: vec![0.0; n],
                qd: vec![0.0; n],
                qdd: vec![0.0; n],
                inverse_dynamics: vec![0.0; n],
                terms: MomentumTerms {
                    momentum: vec![0.0; n],
                    gravity: vec![0.0; n],
                    coriolis_transpose: vec![0.0; n],
                },
                data: self.data.clone(),
            },
        }
    }

    /// `p = M q̇` and `Cᵀq̇ − g` at the measured state `m`, into `out`.
    fn momentum_sample(
        &self,
        nominal: &NominalModel,
        m: &[JointSample],
        scratch: &mut Scratch,
        out: &mut MomentumSample,
    ) {
        match (&self.model, &nominal.arm, &mut scratch.data) {
            (Model::Linear(plants), _, _) => {
                for (i, (p, s)) in plants.iter().zip(m).enumerate() {
                    out.momentum[i] = p.mass * s.velocity;
                    out.momentum_rate[i] = -p.damping * s.velocity - p.stiffness * s.position;
                }
            }
            (Model::Arm, Some(arm), Some(data)) => {
                fill_state(m, &mut scratch.q, &mut scratch.qd);
                let terms = &mut scratch.terms;
                arm.robot
                    .momentum_terms_into(data, &scratch.q, &scratch.qd, &arm.gravity, terms);
                out.momentum.copy_from_slice(&terms.momentum);
                for (r, (c, g)) in out
                    .momentum_rate
                    .iter_mut()
                    .zip(terms.coriolis_transpose.iter().zip(&terms.gravity))
                {
                    *r = c - g;
                }
            }
            (Model::Arm, _, _) => {
                out.momentum.fill(0.0);
                out.momentum_rate.fill(0.0);
            }
        }
    }

    /// `M(q)q̈ + C(q,q̇)q̇ + g(q)` at the measurement `before` with the mean acceleration to
    /// `after`, into `scratch.inverse_dynamics`.
    fn inverse_dynamics(
        &self,
        nominal: &NominalModel,
        before: &[JointSample],
        after: &[JointSample],
        scratch: &mut Scratch,
    ) {
        fill_state(before, &mut scratch.q, &mut scratch.qd);
        for (a, (b, next)) in scratch.qdd.iter_mut().zip(before.iter().zip(after)) {
            *a = (next.velocity - b.velocity) / self.period;
        }
        let (q, qd, qdd) = (&scratch.q, &scratch.qd, &scratch.qdd);
        let out = &mut scratch.inverse_dynamics;
        match (&self.model, &nominal.arm, &mut scratch.data) {
            (Model::Linear(plants), _, _) => {
                for (i, p) in plants.iter().enumerate() {
                    out[i] = p.mass * qdd[i] + p.damping * qd[i] + p.stiffness * q[i];
                }
            }
            (Model::Arm, Some(arm), Some(data)) => {
                arm.robot
                    .inverse_dynamics_into(data, q, qd, qdd, &arm.gravity, out);
            }
            (Model::Arm, _, _) => out.fill(0.0),
        }
    }

    /// Feeds the measurement at t with the torque held over the last period (one per joint,
    /// as the measurement); returns true when a collision is detected at t. The estimate is
    /// `state.observer.estimate`. Allocates nothing.
    pub fn update(
        &self,
        state: &mut EstimatorState,
        nominal: &NominalModel,
        measurement: &Measurement,
        torque: &[f64],
    ) -> bool {
        let now = &measurement.joints;
        if self.kind == EstimatorKind::Momentum {
            self.momentum_sample(nominal, now, &mut state.scratch, &mut state.now);
        }
        let started = state.primed && {
            let raw = &mut state.scratch.raw;
            match self.kind {
                EstimatorKind::Momentum => {
                    momentum_residual(&state.before, &state.now, torque, self.period, raw)
                }
                EstimatorKind::TdDob => {
                    self.inverse_dynamics(nominal, &state.previous, now, &mut state.scratch);
                    let s = &mut state.scratch;
                    inverse_dynamics_residual(&s.inverse_dynamics, torque, &mut s.raw);
                }
            }
            self.observer
                .update(&mut state.observer, &state.scratch.raw)
        };
        state.previous.copy_from_slice(now);
        std::mem::swap(&mut state.before, &mut state.now);
        state.primed = true;
        started
    }
}

/// The positions and velocities of a measurement, into `q` and `qd`.
fn fill_state(m: &[JointSample], q: &mut [f64], qd: &mut [f64]) {
    for (s, (q, qd)) in m.iter().zip(q.iter_mut().zip(qd)) {
        *q = s.position;
        *qd = s.velocity;
    }
}
