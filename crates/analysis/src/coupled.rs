//! The sensor noise of a multi-joint arm as one coupled sampled loop.
//!
//! Every joint runs its own law on its own sensors exactly as a [`ClosedLoop`](crate::single::ClosedLoop) of
//! [`crate::single`] builds it (the law probed through its plain state, the sensor chain's
//! differentiators and latency line, the actuation delay), and the joints are coupled through
//! the linearised arm `q̈ = M⁻¹ τ`, advanced by the same [`Integrator`]. `M` is the mass matrix
//! at the configuration the loop is linearised at; gravity, Coriolis and the variation of `M`
//! with q are left out: the noise is a fast motion of micro-radians, near the Nyquist rate.
//!
//! **State.** `X = [X₁, …, Xₙ]`, joint after joint; each block is a single-joint loop's state,
//! `[q (rad or m), q̇ (rad/s or m/s), τ_held (N·m or N), law state, delay line,
//! differentiators, latency line]`, less the states that act on nothing (as in
//! [`ClosedLoop`](crate::single::ClosedLoop)). One period maps `X_{k+1} = Φ X_k + Γ u_k`.
//!
//! **Coupling.** The plant enters a joint's loop in two places: its q, q̇ rows receive the
//! torque applied over the period, and an accelerometer reads the acceleration that torque
//! made. Here joint i's q, q̇ receive `b_d·(M⁻¹ τ_applied)ᵢ` (`b_d` the integrator's input
//! column for a unit inertia) and its accelerometer reads `(M⁻¹ τ_held)ᵢ`: joint j's torque
//! noise accelerates joint i, which joint i's encoder, differentiators and observer then see.
//! With a diagonal `M` the loop falls apart into the [`ClosedLoop`](crate::single::ClosedLoop)s on `mᵢ = Mᵢᵢ`.
//!
//! **Inputs.** White sensor noise, three per joint in this order:
//! `u = [n_q₁, n_q̇₁, n_q̈₁, n_q₂, …]` (rad, rad/s, rad/s²; m, m/s, m/s² for a prismatic joint),
//! independent between joints. References and disturbances are not inputs of this loop.

use nalgebra::{Complex, DMatrix};
use tddob_control::{JointLaw, ParamError};

use crate::single::{
    live_states, poles, radius, stationary_covariance, Integrator, Probed, SensorChain,
    SensorNoise, ACCELERATION_NOISE, HELD, NOISE, POSITION, VELOCITY, VELOCITY_NOISE,
};
use crate::LinearPlant;

/// Most states of a coupled loop: its covariance costs the cube of them (1000: seconds and
/// 8 MB a matrix; the 7-joint Panda at both delay bounds has about 700). A larger arm's caller
/// falls back on per-joint loops.
pub const MAX_STATES: usize = 1000;

/// Noise inputs per joint: position, velocity, acceleration.
const NOISES: [usize; 3] = [NOISE, VELOCITY_NOISE, ACCELERATION_NOISE];

/// The sampled closed loop of an arm's joints coupled through `M⁻¹`, for their sensor noise
/// (see the module documentation for the state and the inputs).
#[derive(Clone, Debug)]
pub struct CoupledLoop {
    /// T, s.
    pub period: f64,
    /// One period of the loop.
    pub phi: DMatrix<f64>,
    /// Noise input columns, three per joint.
    gamma: DMatrix<f64>,
    /// The commanded torques τ_k = `torque_state`·X_k + `torque_input`·u_k, one row per joint.
    torque_state: DMatrix<f64>,
    torque_input: DMatrix<f64>,
    /// Where each joint's q sits in X.
    position: Vec<usize>,
}

impl CoupledLoop {
    /// The loop of an arm of mass matrix `mass_matrix` (kg·m², n × n, symmetric positive
    /// definite) whose joint i runs `laws[i]` on `sensors[i]`, at period `period` (s), every
    /// command applied `actuation_delay` periods late and the plant advanced by `integrator`.
    /// Fails for a singular `M`, lengths that do not match, or a law that cannot be
    /// discretised.
    pub fn new(
        mass_matrix: &DMatrix<f64>,
        laws: &[JointLaw],
        period: f64,
        actuation_delay: usize,
        integrator: Integrator,
        sensors: &[SensorChain],
    ) -> Result<Self, ParamError> {
        let n = laws.len();
        if mass_matrix.shape() != (n, n) || sensors.len() != n || n == 0 {
            return Err(ParamError::new(
                "mass_matrix",
                format!(
                    "needs one law and one sensor chain per joint: M is {}×{}, {} laws, {} \
                     sensor chains",
                    mass_matrix.nrows(),
                    mass_matrix.ncols(),
                    n,
                    sensors.len()
                ),
            ));
        }
        let inverse = mass_matrix
            .clone()
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .ok_or_else(|| ParamError::new("mass_matrix", "must be invertible"))?;
        // Each joint on a unit inertia: its q, q̇ rows then receive b_d·τ_applied and its
        // accelerometer reads τ_held, both rewired below.
        let unit = LinearPlant {
            mass: 1.0,
            damping: 0.0,
            stiffness: 0.0,
        };
        let loops = laws
            .iter()
            .zip(sensors)
            .map(|(law, s)| Probed::new(&unit, law, period, actuation_delay, integrator, s))
            .collect::<Result<Vec<_>, _>>()?;
        let mut offset = Vec::with_capacity(n);
        let mut size = 0;
        for l in &loops {
            offset.push(size);
            size += l.phi.nrows();
        }
        if size > MAX_STATES {
            return Err(ParamError::new(
                "joints",
                format!("the coupled loop would have {size} states, more than the {MAX_STATES} it holds"),
            ));
        }
        let inputs = NOISES.len() * n;
        let mut phi = DMatrix::zeros(size, size);
        let mut gamma = DMatrix::zeros(size, inputs);
        let mut torque_state = DMatrix::zeros(n, size);
        let mut torque_input = DMatrix::zeros(n, inputs);
        for (j, l) in loops.iter().enumerate() {
            let (o, len) = (offset[j], l.phi.nrows());
            phi.view_mut((o, o), (len, len)).copy_from(&l.phi);
            torque_state
                .view_mut((j, o), (1, len))
                .tr_copy_from(&l.torque_state);
            for (c, &input) in NOISES.iter().enumerate() {
                gamma
                    .view_mut((o, NOISES.len() * j + c), (len, 1))
                    .copy_from(&l.gamma.column(input));
                torque_input[(j, NOISES.len() * j + c)] = l.torque_input[input];
            }
        }
        // The accelerometer: joint i's unit-inertia reading τ_held,i becomes (M⁻¹ τ_held)ᵢ.
        let mut reading = DMatrix::identity(size, size);
        for i in 0..n {
            for k in 0..n {
                reading[(offset[i] + HELD, offset[k] + HELD)] = inverse[(i, k)];
            }
        }
        let phi = phi * &reading;
        let torque_state = torque_state * &reading;
        // The plant: joint i's q, q̇ receive b_d·(M⁻¹ τ_applied)ᵢ instead of b_d·τ_applied,i;
        // τ_applied,k is the next τ_held,k, row HELD of joint k.
        let rewire = |m: &DMatrix<f64>| {
            let mut out = m.clone();
            for i in 0..n {
                let mut applied = -m.row(offset[i] + HELD);
                for k in 0..n {
                    applied += m.row(offset[k] + HELD) * inverse[(i, k)];
                }
                let b_d = loops[i].b_d;
                for (r, b) in [(POSITION, b_d[0]), (VELOCITY, b_d[1])] {
                    let mut row = out.row_mut(offset[i] + r);
                    row += &applied * b;
                }
            }
            out
        };
        let phi = rewire(&phi);
        let gamma = rewire(&gamma);
        let plant_state = |s: usize| {
            offset
                .iter()
                .any(|&o| s == o + POSITION || s == o + VELOCITY)
        };
        let keep = live_states(&phi, &torque_state, plant_state);
        let position = offset
            .iter()
            .map(|&o| keep.iter().position(|&s| s == o + POSITION))
            .collect::<Option<Vec<_>>>()
            .expect("q always stays");
        Ok(CoupledLoop {
            period,
            phi: phi.select_rows(keep.iter()).select_columns(keep.iter()),
            gamma: gamma.select_rows(keep.iter()),
            torque_state: torque_state.select_columns(keep.iter()),
            torque_input,
            position,
        })
    }

    /// The number of joints.
    pub fn joints(&self) -> usize {
        self.position.len()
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

    /// Per joint, the stationary RMS of the commanded torque (N·m or N) and of the tracking
    /// error (rad or m) that independent white sensor noise `noise[i]` on every joint i causes,
    /// from the discrete Lyapunov equation `P = Φ P Φᵀ + Γ Σ Γᵀ` (solved by doubling, as
    /// [`ClosedLoop::noise_rms`](crate::single::ClosedLoop::noise_rms)); infinite for an unstable loop. A joint missing from `noise`
    /// has noiseless sensors.
    pub fn noise_rms(&self, noise: &[SensorNoise]) -> Vec<(f64, f64)> {
        let n = self.joints();
        if self.spectral_radius().is_nan() || self.spectral_radius() >= 1.0 {
            return vec![(f64::INFINITY, f64::INFINITY); n];
        }
        let variance: Vec<f64> = (0..n)
            .flat_map(|j| {
                let s = noise.get(j).copied().unwrap_or_default();
                [s.position, s.velocity, s.acceleration].map(|v| v * v)
            })
            .collect();
        let scaled = DMatrix::from_fn(self.gamma.nrows(), self.gamma.ncols(), |r, c| {
            self.gamma[(r, c)] * variance[c]
        });
        let p = stationary_covariance(&self.phi, &scaled * self.gamma.transpose());
        (0..n)
            .map(|j| {
                let c = self.torque_state.row(j);
                let direct: f64 = (0..variance.len())
                    .map(|m| self.torque_input[(j, m)].powi(2) * variance[m])
                    .sum();
                let torque = (c * &p * c.transpose())[(0, 0)] + direct;
                let q = self.position[j];
                (torque.max(0.0).sqrt(), p[(q, q)].max(0.0).sqrt())
            })
            .collect()
    }
}
