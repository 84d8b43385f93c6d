//! One joint's exact discrete-time closed loop.
//!
//! The loop state is `X = [q, q̇, τ_held, law state, delayed commands]`: the plant sampled with
//! a zero-order hold at the control period, the torque it held over the last period (what an
//! accelerometer at the sample sees), the control law's plain state
//! ([`tddob_control::JointLawState::to_array`]) and the actuation delay line. One period maps
//! `X_k ↦ X_{k+1} = Φ X_k + Γ u_k`. Φ and Γ are read off the law that runs by probing its step
//! with unit vectors, so the analysis and the simulation cannot disagree about the controller.

use nalgebra::{Complex, DMatrix, DVector, Matrix2, Vector2};
use tddob_control::{
    Differentiator, DifferentiatorState, JointLaw, JointLawState, JointModel, JointSample,
    ParamError, Reference,
};

use crate::{LinearPlant, Response};

/// Inputs of one period, in this order in Γ's columns.
const INPUTS: usize = 6;
const REFERENCE: usize = 0;
const DISTURBANCE: usize = 1;
pub(crate) const NOISE: usize = 2;
const REFERENCE_VELOCITY: usize = 3;
pub(crate) const VELOCITY_NOISE: usize = 4;
pub(crate) const ACCELERATION_NOISE: usize = 5;

/// Where q, q̇ and τ_held sit in a probed loop's state (before [`live_states`]).
pub(crate) const POSITION: usize = 0;
pub(crate) const VELOCITY: usize = 1;
pub(crate) const HELD: usize = 2;

/// Channels of a sample in the latency line: q, q̇, q̈, τ_ext.
const CHANNELS: usize = 4;

/// How the sensors measure the joint: q̇ and q̈ from sensors (`None`) or differentiated, and
/// the latency between a sample and the law seeing it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorChain {
    /// q̇ from the (noisy) encoder q, or `None` for a velocity sensor.
    pub velocity: Option<Differentiator>,
    /// q̈ from the measured q̇, or `None` for an accelerometer.
    pub acceleration: Option<Differentiator>,
    /// Control samples between a sample and the law seeing it.
    pub measurement_delay: usize,
}

/// White noise on the sensors (standard deviations per sample): q (rad or m; an encoder's
/// quantum Δ adds Δ²/12 to its variance), q̇ (velocity sensor), q̈ (accelerometer).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorNoise {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// The sampled closed loop of one joint after switch-on, without torque limits.
///
/// The loop state is extended by the sensor chain's differentiators and latency line.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    /// T, s.
    pub period: f64,
    /// One period of the loop.
    pub phi: DMatrix<f64>,
    /// Input columns: reference position, τ_ext as the sensors see it (accelerometer, torque
    /// sensor; the plant's own response to it is [`ClosedLoop::disturbance_input`]), position
    /// noise, reference velocity, velocity-sensor noise, accelerometer noise.
    gamma: DMatrix<f64>,
    /// The commanded torque τ_k = `torque_state`·X_k + `torque_input`·u_k.
    torque_state: DVector<f64>,
    torque_input: DVector<f64>,
    /// The continuous plant `ẋ = A x + B (τ + τ_ext)` and its ZOH sampling.
    a: Matrix2<f64>,
    b: Vector2<f64>,
    a_d: Matrix2<f64>,
}

/// How the plant is advanced over one control period.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Exactly (zero-order hold): the linear plants, integrated by RK4 to 1e-11.
    Exact,
    /// `substeps` steps of semi-implicit Euler (`v ← (v + h(u − k q)/m)/(1 + h b/m)`,
    /// `q ← q + h v`), as Rapier advances a multibody: its position update uses the new
    /// velocity, which moves a stability boundary that lies at the Nyquist rate.
    SemiImplicitEuler { substeps: usize },
}

/// One period of semi-implicit Euler as `x ↦ A_d x + B_d u`.
fn semi_implicit(
    plant: &LinearPlant,
    period: f64,
    substeps: usize,
) -> (Matrix2<f64>, Vector2<f64>) {
    let n = substeps.max(1);
    let h = period / n as f64;
    let damp = 1.0 / (1.0 + h * plant.damping / plant.mass);
    // v' = damp·(v − h·k/m·q + h/m·u), q' = q + h·v'
    let step_a = Matrix2::new(
        1.0 - h * h * damp * plant.stiffness / plant.mass,
        h * damp,
        -h * damp * plant.stiffness / plant.mass,
        damp,
    );
    let step_b = Vector2::new(h * h * damp / plant.mass, h * damp / plant.mass);
    let (mut a, mut b) = (Matrix2::identity(), Vector2::zeros());
    for _ in 0..n {
        a = step_a * a;
        b = step_a * b + step_b;
    }
    (a, b)
}

/// `e^{AT}` and `∫₀ᵀ e^{Aτ}dτ·B` from the exponential of the augmented matrix.
fn zoh(a: &Matrix2<f64>, b: &Vector2<f64>, period: f64) -> (Matrix2<f64>, Vector2<f64>) {
    let mut m = nalgebra::Matrix3::zeros();
    m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(a * period));
    m.fixed_view_mut::<2, 1>(0, 2).copy_from(&(b * period));
    let e = m.exp();
    (
        e.fixed_view::<2, 2>(0, 0).into_owned(),
        e.fixed_view::<2, 1>(0, 2).into_owned(),
    )
}

impl ClosedLoop {
    /// The loop of `plant` under `law` at period `period` (s), with the command applied
    /// `actuation_delay` periods late.
    pub fn new(
        plant: &LinearPlant,
        law: &JointLaw,
        period: f64,
        actuation_delay: usize,
    ) -> Result<Self, ParamError> {
        Self::with_integrator(plant, law, period, actuation_delay, Integrator::Exact)
    }

    /// As [`ClosedLoop::new`], the plant advanced by `integrator`.
    pub fn with_integrator(
        plant: &LinearPlant,
        law: &JointLaw,
        period: f64,
        actuation_delay: usize,
        integrator: Integrator,
    ) -> Result<Self, ParamError> {
        Self::with_sensors(
            plant,
            law,
            period,
            actuation_delay,
            integrator,
            &SensorChain::default(),
        )
    }

    /// As [`ClosedLoop::with_integrator`], the law fed through `sensors`.
    pub fn with_sensors(
        plant: &LinearPlant,
        law: &JointLaw,
        period: f64,
        actuation_delay: usize,
        integrator: Integrator,
        sensors: &SensorChain,
    ) -> Result<Self, ParamError> {
        let p = Probed::new(plant, law, period, actuation_delay, integrator, sensors)?;
        let keep = live_states(
            &p.phi,
            &DMatrix::from_row_slice(1, p.torque_state.len(), p.torque_state.as_slice()),
            |i| i <= VELOCITY,
        );
        let pick = |m: &DMatrix<f64>, rows: bool| {
            if rows {
                m.select_rows(keep.iter())
            } else {
                m.select_columns(keep.iter())
            }
        };
        Ok(ClosedLoop {
            period,
            phi: pick(&pick(&p.phi, true), false),
            gamma: pick(&p.gamma, true),
            torque_state: p.torque_state.select_rows(keep.iter()),
            torque_input: p.torque_input,
            a: p.a,
            b: p.b,
            a_d: p.a_d,
        })
    }

    /// Eigenvalues of Φ (the loop's poles in z); NaN when the Schur iteration does not
    /// converge, which the radius then reports as unstable.
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        poles(&self.phi)
    }

    /// The largest |z| of the poles: < 1 for a stable loop.
    pub fn spectral_radius(&self) -> f64 {
        radius(&self.eigenvalues())
    }

    /// The pole of largest modulus (the slowest or the most unstable mode).
    pub fn dominant_pole(&self) -> Complex<f64> {
        self.eigenvalues()
            .into_iter()
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .unwrap_or_default()
    }

    /// How a continuous sinusoid `τ_ext = e^{jωt}` acting between the samples moves the
    /// plant over one period: `(jωI − A)⁻¹(e^{jωT}I − e^{AT})B`, exact.
    fn disturbance_input(&self, omega: f64) -> DVector<Complex<f64>> {
        let c = |v: f64| Complex::new(v, 0.0);
        let jw = Complex::new(0.0, omega);
        let a = self.a.map(c);
        let eye = Matrix2::<Complex<f64>>::identity();
        let ejwt = (jw * self.period).exp();
        let lhs = eye * jw - a;
        let rhs = (eye * ejwt - self.a_d.map(c)) * self.b.map(c);
        let x = lhs.lu().solve(&rhs).unwrap_or_default();
        let n = self.phi.nrows();
        let mut out = self.gamma.column(DISTURBANCE).map(c);
        out[0] += x[0];
        out[1] += x[1];
        debug_assert_eq!(out.len(), n);
        out
    }

    /// The response at `frequency` Hz, sampled at the control instants.
    pub fn response(&self, response: Response, frequency: f64) -> Complex<f64> {
        let c = |v: f64| Complex::new(v, 0.0);
        let omega = std::f64::consts::TAU * frequency;
        let z = Complex::new(0.0, omega * self.period).exp();
        let n = self.phi.nrows();
        let resolvent = DMatrix::<Complex<f64>>::identity(n, n) * z - self.phi.map(c);
        let input = match response {
            Response::DisturbanceToError => self.disturbance_input(omega),
            // r = e^{jωt} with ṙ = jω·r, no acceleration feed-forward: the PD acts on the
            // error as in eq (24).
            Response::ReferenceToOutput => {
                self.gamma.column(REFERENCE).map(c)
                    + self.gamma.column(REFERENCE_VELOCITY).map(c) * Complex::new(0.0, omega)
            }
            Response::NoiseToTorque => self.gamma.column(NOISE).map(c),
        };
        let x = resolvent
            .lu()
            .solve(&input)
            .unwrap_or_else(|| DVector::zeros(n));
        match response {
            // e = −q with no reference.
            Response::DisturbanceToError => -x[0],
            Response::ReferenceToOutput => x[0],
            Response::NoiseToTorque => {
                self.torque_state.map(c).dot(&x) + c(self.torque_input[NOISE])
            }
        }
    }
}

/// One joint's loop as probed, every state kept: `X = [q, q̇, τ_held, law state, delay line,
/// differentiators, latency line]` ([`POSITION`], [`VELOCITY`], [`HELD`] first), inputs as
/// [`INPUTS`]. The plant enters in two places only: rows q, q̇ receive `b_d·τ_applied` (the
/// held row's next value is τ_applied), and an accelerometer reads `τ_held/m` (column
/// [`HELD`]); [`crate::coupled`] rewires both.
pub(crate) struct Probed {
    pub phi: DMatrix<f64>,
    pub gamma: DMatrix<f64>,
    /// The commanded torque τ_k = `torque_state`·X_k + `torque_input`·u_k.
    pub torque_state: DVector<f64>,
    pub torque_input: DVector<f64>,
    pub a: Matrix2<f64>,
    pub b: Vector2<f64>,
    /// One period of the plant, `x ↦ a_d x + b_d τ`.
    pub a_d: Matrix2<f64>,
    pub b_d: Vector2<f64>,
}

/// Eigenvalues of a loop's Φ (its poles in z); NaN when the Schur iteration does not
/// converge, which [`radius`] then reports as unstable.
pub(crate) fn poles(phi: &DMatrix<f64>) -> Vec<Complex<f64>> {
    match nalgebra::linalg::Schur::try_new(phi.clone(), 1e-15, 10_000) {
        Some(schur) => schur.complex_eigenvalues().iter().copied().collect(),
        None => vec![Complex::new(f64::NAN, 0.0)],
    }
}

/// The largest |z| of `poles`; NaN when any is NaN.
pub(crate) fn radius(poles: &[Complex<f64>]) -> f64 {
    poles.iter().map(|z| z.norm()).fold(0.0, |a: f64, b| {
        if a.is_nan() || b.is_nan() {
            f64::NAN
        } else {
            a.max(b)
        }
    })
}

impl Probed {
    /// The loop of [`ClosedLoop::with_sensors`] before the unused states are removed.
    pub(crate) fn new(
        plant: &LinearPlant,
        law: &JointLaw,
        period: f64,
        actuation_delay: usize,
        integrator: Integrator,
        sensors: &SensorChain,
    ) -> Result<Self, ParamError> {
        let law = JointLaw {
            torque_limit: f64::INFINITY,
            ..*law
        };
        let model = law.discretise(period)?;
        let a = Matrix2::new(
            0.0,
            1.0,
            -plant.stiffness / plant.mass,
            -plant.damping / plant.mass,
        );
        let b = Vector2::new(0.0, 1.0 / plant.mass);
        let (a_d, b_d) = match integrator {
            Integrator::Exact => zoh(&a, &b, period),
            Integrator::SemiImplicitEuler { substeps } => semi_implicit(plant, period, substeps),
        };
        let n = 3
            + JointLawState::LEN
            + actuation_delay
            + 2 * DifferentiatorState::LEN
            + CHANNELS * sensors.measurement_delay;
        let probe = Probe {
            plant,
            model: &model,
            a_d,
            b_d,
            delay: actuation_delay,
            sensors: *sensors,
            period,
            // Long after switch-on: the compensation at full weight.
            time: law.switch_on_time + law.switch_on_ramp + 1.0,
        };
        let zero_x = DVector::zeros(n);
        let zero_u = [0.0; INPUTS];
        let mut phi = DMatrix::zeros(n, n);
        let mut torque_state = DVector::zeros(n);
        for i in 0..n {
            let mut x = zero_x.clone();
            x[i] = 1.0;
            let (next, torque) = probe.step(&x, &zero_u);
            phi.set_column(i, &next);
            torque_state[i] = torque;
        }
        let mut gamma = DMatrix::zeros(n, INPUTS);
        let mut torque_input = DVector::zeros(INPUTS);
        for j in 0..INPUTS {
            let mut u = zero_u;
            u[j] = 1.0;
            let (next, torque) = probe.step(&zero_x, &u);
            gamma.set_column(j, &next);
            torque_input[j] = torque;
        }
        Ok(Probed {
            phi,
            gamma,
            torque_state,
            torque_input,
            a,
            b,
            a_d,
            b_d,
        })
    }
}

/// The stationary covariance `P = Φ P Φᵀ + W` of `X_{k+1} = Φ X_k + w_k` (w white of
/// covariance W) by doubling, for a stable Φ.
pub(crate) fn stationary_covariance(phi: &DMatrix<f64>, w: DMatrix<f64>) -> DMatrix<f64> {
    let mut p = w;
    let mut a = phi.clone();
    for _ in 0..60 {
        let next = &p + &a * &p * a.transpose();
        let done = (&next - &p).amax() <= 1e-15 * next.amax();
        p = next;
        if done {
            break;
        }
        a = &a * &a;
    }
    p
}

impl ClosedLoop {
    /// The stationary RMS of the commanded torque (N·m or N) and of the tracking error (rad or
    /// m) that white sensor noise `noise` causes, from the discrete Lyapunov equation
    /// `P = Φ P Φᵀ + Σⱼ σⱼ² γⱼ γⱼᵀ` (solved by doubling); infinite for an unstable loop.
    pub fn noise_rms(&self, noise: &SensorNoise) -> (f64, f64) {
        if self.spectral_radius() >= 1.0 {
            return (f64::INFINITY, f64::INFINITY);
        }
        let inputs = [
            (NOISE, noise.position),
            (VELOCITY_NOISE, noise.velocity),
            (ACCELERATION_NOISE, noise.acceleration),
        ];
        let n = self.phi.nrows();
        let mut w = DMatrix::zeros(n, n);
        for (j, sigma) in inputs {
            let g = self.gamma.column(j);
            w += g * g.transpose() * (sigma * sigma);
        }
        let p = stationary_covariance(&self.phi, w);
        let c = &self.torque_state;
        let direct: f64 = inputs
            .iter()
            .map(|(j, sigma)| (self.torque_input[*j] * sigma).powi(2))
            .sum();
        let torque = (c.transpose() * &p * c)[(0, 0)] + direct;
        (torque.max(0.0).sqrt(), p[(0, 0)].max(0.0).sqrt())
    }
}

/// The states that act on the loop. A variant leaves parts of the law's state unused (the PD
/// has no observer, the TD-DOB no velocity filter); such a state keeps its value for ever
/// (a pole at z = 1) or is written and never read, and acts on nothing. It is removed, and so
/// is anything that then acts on nothing. `outputs` (one row per output, e.g. the torque) read
/// the states; the states where `fixed` holds (q and q̇) always stay.
pub(crate) fn live_states(
    phi: &DMatrix<f64>,
    outputs: &DMatrix<f64>,
    fixed: impl Fn(usize) -> bool,
) -> Vec<usize> {
    let mut keep: Vec<usize> = (0..phi.nrows()).collect();
    loop {
        let dead = keep.iter().copied().find(|&i| {
            !fixed(i)
                && outputs.column(i).iter().all(|&c| c == 0.0)
                && keep.iter().all(|&r| r == i || phi[(r, i)] == 0.0)
        });
        match dead {
            Some(i) => keep.retain(|&k| k != i),
            None => return keep,
        }
    }
}

/// One period of the loop as real inputs and a real state, through the law that runs.
struct Probe<'a> {
    plant: &'a LinearPlant,
    model: &'a JointModel,
    a_d: Matrix2<f64>,
    b_d: Vector2<f64>,
    delay: usize,
    sensors: SensorChain,
    period: f64,
    time: f64,
}

impl Probe<'_> {
    /// `(X_{k+1}, τ_k)` from `X_k` and `u_k = [r, τ_ext, n_q, ṙ, n_q̇, n_q̈]`; the plant's own
    /// response to τ_ext is left out (see [`ClosedLoop::disturbance_input`]).
    fn step(&self, x: &DVector<f64>, u: &[f64; INPUTS]) -> (DVector<f64>, f64) {
        let p = self.plant;
        let (q, v, held) = (x[0], x[1], x[2]);
        let law_at = 3;
        let line_at = law_at + JointLawState::LEN;
        let sensors_at = line_at + self.delay;
        let latency_at = sensors_at + 2 * DifferentiatorState::LEN;
        let mut law = [0.0; JointLawState::LEN];
        law.copy_from_slice(&x.as_slice()[law_at..line_at]);
        let mut state = JointLawState::from_array(law);
        let disturbance = u[DISTURBANCE];
        let read = |at: usize| {
            let mut a = [0.0; DifferentiatorState::LEN];
            a.copy_from_slice(&x.as_slice()[at..at + DifferentiatorState::LEN]);
            DifferentiatorState::from_array(a)
        };
        let (mut dv, mut da) = (read(sensors_at), read(sensors_at + 2));
        // What the sensors read now.
        let position = q + u[NOISE];
        let velocity = match self.sensors.velocity {
            None => v + u[VELOCITY_NOISE],
            Some(d) => d.step(&mut dv, position, self.period),
        };
        let acceleration = match self.sensors.acceleration {
            None => {
                (held + disturbance - p.damping * v - p.stiffness * q) / p.mass
                    + u[ACCELERATION_NOISE]
            }
            Some(d) => d.step(&mut da, velocity, self.period),
        };
        let now = [position, velocity, acceleration, disturbance];
        // ... and what the law sees: the sample `measurement_delay` periods old.
        let latency = &x.as_slice()[latency_at..];
        let d = self.sensors.measurement_delay;
        let seen = if d == 0 {
            now
        } else {
            let at = CHANNELS * (d - 1);
            [
                latency[at],
                latency[at + 1],
                latency[at + 2],
                latency[at + 3],
            ]
        };
        let sample = JointSample {
            position: seen[0],
            velocity: seen[1],
            acceleration: seen[2],
            external_torque: seen[3],
        };
        let reference = Reference {
            position: u[REFERENCE],
            velocity: u[REFERENCE_VELOCITY],
            acceleration: 0.0,
        };
        let command = self
            .model
            .step(&mut state, self.time, &reference, &sample, 0.0)
            .torque;
        let line = &x.as_slice()[line_at..sensors_at];
        let applied = if self.delay == 0 {
            command
        } else {
            line[self.delay - 1]
        };
        let plant = self.a_d * Vector2::new(q, v) + self.b_d * applied;
        let mut next = DVector::zeros(x.len());
        next[0] = plant[0];
        next[1] = plant[1];
        next[2] = applied;
        let out = next.as_mut_slice();
        out[law_at..line_at].copy_from_slice(&state.to_array());
        if self.delay > 0 {
            out[line_at] = command;
            out[line_at + 1..sensors_at].copy_from_slice(&line[..self.delay - 1]);
        }
        out[sensors_at..sensors_at + 2].copy_from_slice(&dv.to_array());
        out[sensors_at + 2..latency_at].copy_from_slice(&da.to_array());
        if d > 0 {
            out[latency_at..latency_at + CHANNELS].copy_from_slice(&now);
            out[latency_at + CHANNELS..].copy_from_slice(&latency[..CHANNELS * (d - 1)]);
        }
        (next, command)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use tddob_control::{Compensation, PdGains};

    /// A PD (kp 100, kd 20) law with `compensation` and m̂, for the crate's unit tests.
    pub(crate) fn law(compensation: Compensation, m_hat: f64) -> JointLaw {
        JointLaw {
            gains: PdGains {
                kp: 100.0,
                kd: 20.0,
            },
            nominal_inertia: m_hat,
            torque_limit: f64::INFINITY,
            compensation,
            switch_on_time: 0.0,
            switch_on_ramp: 0.0,
            wraps_position: false,
        }
    }

    #[test]
    fn pd_on_a_double_integrator_has_the_poles_of_its_exact_discretisation() {
        // m q̈ = m̂ (−K_p q − K_d q̇) sampled: the characteristic polynomial of the 2×2 map.
        let plant = LinearPlant {
            mass: 1.0,
            damping: 0.0,
            stiffness: 0.0,
        };
        let l = ClosedLoop::new(&plant, &law(Compensation::None, 1.0), 0.01, 0).unwrap();
        let (t, kp, kd) = (0.01, 100.0, 20.0);
        let a = nalgebra::Matrix2::new(
            1.0 - kp * t * t / 2.0,
            t - kd * t * t / 2.0,
            -kp * t,
            1.0 - kd * t,
        );
        let expected = a.complex_eigenvalues();
        let radius = expected.iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!(
            (l.spectral_radius() - radius).abs() < 1e-12,
            "{} vs {radius}",
            l.spectral_radius()
        );
    }
}
