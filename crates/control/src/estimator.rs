//! External-torque estimation and collision detection, in the paper's unified form: a raw
//! measurement, over each control period, of the torque the model does not explain, through
//! a Q filter.
//!
//! Two measurements share the structure; they differ only in what they measure:
//! - **generalized momentum** (De Luca et al.): `ṗ = τ + τ_ext + C(q,q̇)ᵀq̇ − g(q)` with
//!   `p = M(q)q̇`, so over a period with τ held, `w = Δp/T − τ − mean(Cᵀq̇ − g)`: no q̈ needed.
//!   Through the exact first-order `Q = K_O/(s + K_O)` this *is* the momentum observer
//!   `r = K_O(p − ∫(τ + Cᵀq̇ − g + r)dt − p₀)`: both obey `ṙ = K_O(τ_ext − r)`.
//! - **inverse dynamics** (the TD-DOB's): `w = M(q)q̈ + C(q,q̇)q̇ + g(q) − τ` with the mean
//!   acceleration of the last period `q̈ = Δq̇/T` and the model at its start, the TD-DOB's `d̂`
//!   with the model terms taken out. It lags the momentum measurement by the half period the
//!   mean acceleration stands for, and carries an O(T) error from evaluating M, C at the start.
//!
//! The model terms come from the caller (this crate knows no robot model). Units SI: N·m (N).

use crate::{DiscreteQ, Discretisation, FilterState, ParamError, QFilter};

/// The model quantities of the generalized-momentum measurement at one sample, per joint.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MomentumSample {
    /// `p = M(q)q̇`, kg·m²/s (kg·m/s).
    pub momentum: Vec<f64>,
    /// `C(q,q̇)ᵀq̇ − g(q)`, N·m (N): the rate of change of p that τ does not explain.
    pub momentum_rate: Vec<f64>,
}

/// The raw external torque over the period `[t−T, t]` from the momentum balance, with the
/// torque `torque` held over it: `Δp/T − τ − (β(t−T) + β(t))/2` (trapezoidal in β), into `out`
/// (one per joint).
pub fn momentum_residual(
    before: &MomentumSample,
    after: &MomentumSample,
    torque: &[f64],
    period: f64,
    out: &mut [f64],
) {
    for (i, r) in out.iter_mut().enumerate().take(torque.len()) {
        *r = (after.momentum[i] - before.momentum[i]) / period
            - torque[i]
            - 0.5 * (before.momentum_rate[i] + after.momentum_rate[i]);
    }
}

/// The raw external torque from inverse dynamics, `M(q)q̈ + C(q,q̇)q̇ + g(q) − τ`, into `out`.
pub fn inverse_dynamics_residual(inverse_dynamics: &[f64], torque: &[f64], out: &mut [f64]) {
    for (r, (id, t)) in out.iter_mut().zip(inverse_dynamics.iter().zip(torque)) {
        *r = id - t;
    }
}

/// The Q filter of an external-torque estimator and its collision threshold, per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalTorqueObserver {
    /// Exact first-order `K/(s + K)` per joint (K_O of the momentum observer).
    q_filters: Vec<DiscreteQ>,
    /// |τ̂_ext| above which a joint signals a collision, N·m (N); `None`: no detection.
    threshold: Option<Vec<f64>>,
}

/// The changing part of an [`ExternalTorqueObserver`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternalTorqueState {
    filters: Vec<FilterState>,
    /// τ̂_ext at the last sample, N·m (N).
    pub estimate: Vec<f64>,
    /// True while some joint's |τ̂_ext| is above its threshold.
    pub collision: bool,
}

impl ExternalTorqueState {
    /// The state as plain numbers, for a snapshot: per joint its filter
    /// ([`FilterState::to_array`]), then the estimates, then 1 (0) for a collision (none).
    pub fn to_values(&self) -> Vec<f64> {
        let mut out: Vec<f64> = self
            .filters
            .iter()
            .flat_map(FilterState::to_array)
            .collect();
        out.extend(&self.estimate);
        out.push(if self.collision { 1.0 } else { 0.0 });
        out
    }

    /// Takes back the values of [`ExternalTorqueState::to_values`] of a state of as many
    /// joints; false (and the state unchanged) for another length.
    pub fn restore(&mut self, values: &[f64]) -> bool {
        let n = self.filters.len();
        if values.len() != n * FilterState::LEN + n + 1 || self.estimate.len() != n {
            return false;
        }
        let (filters, rest) = values.split_at(n * FilterState::LEN);
        for (f, a) in self
            .filters
            .iter_mut()
            .zip(filters.chunks_exact(FilterState::LEN))
        {
            *f = FilterState::from_array([a[0], a[1], a[2]]);
        }
        self.estimate.copy_from_slice(&rest[..n]);
        self.collision = rest[n] != 0.0;
        true
    }
}

impl ExternalTorqueObserver {
    /// An observer of bandwidth `gain[j]` (rad/s, K_O) per joint, discretised at `period` s;
    /// `threshold` (N·m) turns on collision detection.
    pub fn new(gain: &[f64], threshold: Option<Vec<f64>>, period: f64) -> Result<Self, ParamError> {
        let q_filters = gain
            .iter()
            .map(|&bandwidth| {
                ParamError::check_positive("bandwidth", bandwidth)?;
                DiscreteQ::new(
                    &QFilter::LowPass {
                        order: 1,
                        bandwidth,
                        discretisation: Discretisation::Exact,
                    },
                    period,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        if let Some(t) = &threshold {
            for &v in t {
                ParamError::check_positive("threshold", v)?;
            }
        }
        Ok(ExternalTorqueObserver {
            q_filters,
            threshold,
        })
    }

    /// The number of joints it observes.
    pub fn joints(&self) -> usize {
        self.q_filters.len()
    }

    /// True when a collision threshold is set.
    pub fn detects_collisions(&self) -> bool {
        self.threshold.is_some()
    }

    /// At rest with a zero estimate (the observer starts knowing no external torque).
    pub fn initial_state(&self) -> ExternalTorqueState {
        ExternalTorqueState {
            filters: self.q_filters.iter().map(|q| q.steady_state(0.0)).collect(),
            estimate: vec![0.0; self.q_filters.len()],
            collision: false,
        }
    }

    /// Feeds the raw measurement of the last period; returns true when a collision starts.
    pub fn update(&self, state: &mut ExternalTorqueState, raw: &[f64]) -> bool {
        for (i, (q, f)) in self.q_filters.iter().zip(&mut state.filters).enumerate() {
            state.estimate[i] = q.filter(f, raw[i]);
        }
        let Some(threshold) = &self.threshold else {
            return false;
        };
        let above = state
            .estimate
            .iter()
            .zip(threshold)
            .any(|(e, t)| e.abs() > *t);
        let started = above && !state.collision;
        state.collision = above;
        started
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_of_external_torque_is_followed_with_the_time_constant_one_over_k() {
        // ṙ = K(τ_ext − r) sampled exactly: r(t_k) = τ(1 − e^{−K t_k}).
        let (k, period, torque) = (40.0, 1e-3, 3.0);
        let observer = ExternalTorqueObserver::new(&[k], Some(vec![1.0]), period).unwrap();
        let mut state = observer.initial_state();
        let mut first = None;
        for step in 1..=200 {
            let started = observer.update(&mut state, &[torque]);
            if started {
                first.get_or_insert(step);
            }
            let t = step as f64 * period;
            let expected = torque * (1.0 - (-k * t).exp());
            assert!((state.estimate[0] - expected).abs() < 1e-12);
        }
        // |r| first exceeds 1 N·m at t = −ln(1 − 1/3)/K = 10.1 ms.
        assert_eq!(first, Some(11));
    }

    #[test]
    fn bad_gains_and_thresholds_are_named() {
        let e = ExternalTorqueObserver::new(&[0.0], None, 1e-3).unwrap_err();
        assert_eq!(e.parameter, "bandwidth");
        let e = ExternalTorqueObserver::new(&[1.0], Some(vec![f64::NAN]), 1e-3).unwrap_err();
        assert_eq!(e.parameter, "threshold");
    }
}
