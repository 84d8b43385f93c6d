//! The paper's plants: `G(s) = 1/(m s² + b s + k)` driven by a torque held over each control
//! period plus an external disturbance torque.

use crate::profile::{total_torque, TorqueProfile};
use crate::{JointState, SimError};

/// The physical parameters of `m q̈ + b q̇ + k q = τ + τ_ext`.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPlantModel {
    /// Joint name used in outputs.
    pub joint: String,
    /// m, kg (kg·m²).
    pub mass: f64,
    /// b, N·s/m (N·m·s/rad).
    pub damping: f64,
    /// k, N/m (N·m/rad).
    pub stiffness: f64,
    /// τ_ext(t), the sum of these terms.
    pub disturbance: Vec<TorqueProfile>,
}

/// The changing part: time, position, velocity and the torque being held.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinearPlantState {
    /// t, s.
    pub time: f64,
    /// q, m (rad).
    pub position: f64,
    /// q̇, m/s (rad/s).
    pub velocity: f64,
    /// τ held since the last step, N (N·m).
    pub torque: f64,
}

/// Largest RK4 step, s: at this step the integrator error (~(ω h)⁴) is below 1e-12 for the
/// bandwidths used here (ω ≤ 100 rad/s), so the integrator is never the error source.
pub const MAX_SUBSTEP: f64 = 2.5e-4;

impl LinearPlantModel {
    /// Checks the parameters (each named as in a scene file).
    pub fn validate(&self) -> Result<(), SimError> {
        let checks = [
            ("mass", self.mass, self.mass > 0.0),
            ("damping", self.damping, self.damping >= 0.0),
            ("stiffness", self.stiffness, self.stiffness >= 0.0),
        ];
        for (field, value, ok) in checks {
            if !value.is_finite() || !ok {
                return Err(SimError::Parameter {
                    field: field.to_string(),
                    message: format!(
                        "must be finite and {}, got {value}",
                        if field == "mass" { "> 0" } else { ">= 0" }
                    ),
                });
            }
        }
        Ok(())
    }

    /// q̈ at time `t`, state (q, q̇) under held torque `torque`.
    fn acceleration(&self, t: f64, q: f64, v: f64, torque: f64) -> f64 {
        (torque + total_torque(&self.disturbance, t) - self.damping * v - self.stiffness * q)
            / self.mass
    }

    /// Advances the plant by `duration` (s) with `torque` held (zero-order hold).
    pub fn step(&self, state: &mut LinearPlantState, torque: f64, duration: f64) {
        let n = (duration / MAX_SUBSTEP).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        let t0 = state.time;
        let (mut q, mut v) = (state.position, state.velocity);
        for i in 0..n {
            let t = t0 + i as f64 * h;
            let f = |t: f64, q: f64, v: f64| (v, self.acceleration(t, q, v, torque));
            let k1 = f(t, q, v);
            let k2 = f(t + h / 2.0, q + h / 2.0 * k1.0, v + h / 2.0 * k1.1);
            let k3 = f(t + h / 2.0, q + h / 2.0 * k2.0, v + h / 2.0 * k2.1);
            let k4 = f(t + h, q + h * k3.0, v + h * k3.1);
            q += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            v += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        *state = LinearPlantState {
            time: crate::on_grid(t0 + duration, duration),
            position: q,
            velocity: v,
            torque,
        };
    }

    /// What the sensors read: q, q̇, the instantaneous q̈ under the held torque (an ideal
    /// accelerometer) and the true τ_ext.
    pub fn read(&self, state: &LinearPlantState) -> JointState {
        JointState {
            position: state.position,
            velocity: state.velocity,
            acceleration: self.acceleration(
                state.time,
                state.position,
                state.velocity,
                state.torque,
            ),
            external_torque: total_torque(&self.disturbance, state.time),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_oscillation_matches_the_analytic_solution() {
        // m=1, b=2, k=10: q(t) = e^{−t}(cos 3t + sin(3t)/3) from q0 = 1, v0 = 0.
        let plant = LinearPlantModel {
            joint: "x".into(),
            mass: 1.0,
            damping: 2.0,
            stiffness: 10.0,
            disturbance: vec![],
        };
        let mut s = LinearPlantState {
            position: 1.0,
            ..Default::default()
        };
        for _ in 0..500 {
            plant.step(&mut s, 0.0, 0.01);
            let t = s.time;
            let exact = (-t).exp() * ((3.0 * t).cos() + (3.0 * t).sin() / 3.0);
            assert!(
                (s.position - exact).abs() < 1e-11,
                "t={t}: {} vs {exact}",
                s.position
            );
        }
    }

    #[test]
    fn held_torque_on_a_double_integrator_is_exact() {
        // 1/s² with τ = 2 N held: q = t², exact for RK4 (a polynomial of degree 2).
        let plant = LinearPlantModel {
            joint: "x".into(),
            mass: 1.0,
            damping: 0.0,
            stiffness: 0.0,
            disturbance: vec![],
        };
        let mut s = LinearPlantState::default();
        plant.step(&mut s, 2.0, 0.37);
        assert!((s.position - 0.37 * 0.37).abs() < 1e-14);
        assert_eq!(plant.read(&s).acceleration, 2.0);
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let plant = LinearPlantModel {
            joint: "x".into(),
            mass: f64::NAN,
            damping: 0.0,
            stiffness: 0.0,
            disturbance: vec![],
        };
        match plant.validate() {
            Err(SimError::Parameter { field, .. }) => assert_eq!(field, "mass"),
            other => panic!("expected a parameter error, got {other:?}"),
        }
    }
}
