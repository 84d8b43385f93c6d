//! The paper's plants: `G(s) = 1/(m s² + b s + k)` driven by a torque held over each control
//! period plus an external disturbance torque.

use crate::profile::{total_torque, total_torque_before, TorqueProfile};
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

    /// q̈ under held torque `torque` and external torque `external`, state (q, q̇).
    fn acceleration(&self, external: f64, q: f64, v: f64, torque: f64) -> f64 {
        (torque + external - self.damping * v - self.stiffness * q) / self.mass
    }

    /// Advances the plant by `duration` (s) with `torque` held (zero-order hold).
    pub fn step(&self, state: &mut LinearPlantState, torque: f64, duration: f64) {
        let n = (duration / MAX_SUBSTEP).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        let t0 = state.time;
        let (mut q, mut v) = (state.position, state.velocity);
        for i in 0..n {
            let t = t0 + i as f64 * h;
            // The stages inside [t, t+h] read τ_ext from t on, the last one just before t+h:
            // a switch at a step's ends acts from that instant, not in the step before it.
            let from = |t: f64| total_torque(&self.disturbance, t);
            let before = total_torque_before(&self.disturbance, t + h);
            let f = |external: f64, q: f64, v: f64| (v, self.acceleration(external, q, v, torque));
            let k1 = f(from(t), q, v);
            let middle = from(t + h / 2.0);
            let k2 = f(middle, q + h / 2.0 * k1.0, v + h / 2.0 * k1.1);
            let k3 = f(middle, q + h / 2.0 * k2.0, v + h / 2.0 * k2.1);
            let k4 = f(before, q + h * k3.0, v + h * k3.1);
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
                total_torque(&self.disturbance, state.time),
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
    fn a_step_force_acts_from_its_start_and_to_its_end_and_not_a_moment_before() {
        // 7 N on a free 1 kg mass over [1, 2) s, periods of 10 ms: at rest until 1 s exactly,
        // then v = 7(t − 1) and q = 3.5(t − 1)² (RK4 is exact on a constant force), and after
        // 2 s v = 7, q = 3.5 + 7(t − 2). The truth the sensors read switches at the same sample.
        let for_step = |start: f64, end: f64| TorqueProfile::Step {
            start,
            end,
            value: 7.0,
        };
        for period in [0.01, 0.001] {
            let plant = LinearPlantModel {
                joint: "x".into(),
                mass: 1.0,
                damping: 0.0,
                stiffness: 0.0,
                disturbance: vec![for_step(1.0, 2.0)],
            };
            let mut s = LinearPlantState::default();
            let steps = (3.0 / period) as usize;
            for k in 0..steps {
                let t = k as f64 * period;
                let read = plant.read(&s);
                let expected_force = if (1.0..2.0).contains(&t) { 7.0 } else { 0.0 };
                assert_eq!(read.external_torque, expected_force, "t = {t}");
                let (q, v) = if t <= 1.0 {
                    (0.0, 0.0)
                } else if t <= 2.0 {
                    (3.5 * (t - 1.0).powi(2), 7.0 * (t - 1.0))
                } else {
                    (3.5 + 7.0 * (t - 2.0), 7.0)
                };
                assert!(
                    (s.position - q).abs() < 1e-9 && (s.velocity - v).abs() < 1e-9,
                    "T = {period}, t = {t}: q {} v {} against {q} {v}",
                    s.position,
                    s.velocity
                );
                plant.step(&mut s, 0.0, period);
            }
        }
    }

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
