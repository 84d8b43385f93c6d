//! The analysis half of the paper, as code: what the unified DOB does to a plant, predicted
//! before anything is simulated.
//!
//! - [`single`]: the exact discrete-time closed loop of one joint — the ZOH-sampled linear plant
//!   `1/(m s² + b s + k)` and the very control law that runs ([`tddob_control::JointModel`],
//!   probed through its plain state), actuation delay included: eigenvalues, spectral radius,
//!   frequency responses.
//! - [`intervals`]: the stable intervals of `m̂` (a scale of it) for such a loop, or for any
//!   stability test of the scale.
//! - [`continuous`]: the paper's continuous-time formulas (eqs 6, 9, 16, 21, 24) for comparison.
//! - [`modes`]: a multi-joint arm's TD-DOB as independent single-joint loops, one per eigenvalue
//!   of `M⁻¹M̂`.
//! - [`coupled`]: an arm's joints, each the loop of [`single`], coupled through the linearised
//!   `q̈ = M⁻¹τ`: the torque and tracking-error noise every joint's sensors cause in every joint.
//!
//! No physics engine and no I/O: plants come in as numbers (`m`, `b`, `k`, or `M(q)`).

pub mod continuous;
pub mod coupled;
pub mod intervals;
pub mod modes;
pub mod single;

pub use nalgebra::Complex;

/// The paper's second-order plant `m q̈ + b q̇ + k q = τ + τ_ext`. SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearPlant {
    /// m, kg (kg·m²).
    pub mass: f64,
    /// b, N·s/m.
    pub damping: f64,
    /// k, N/m.
    pub stiffness: f64,
}

/// The three responses of a disturbance experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Response {
    /// External torque τ_ext → tracking error e = r − y.
    DisturbanceToError,
    /// Reference r → output y, the PD acting on the error `r − y` and its derivative with no
    /// acceleration feed-forward: the loop of eq (24).
    ReferenceToOutput,
    /// Position-sensor noise → applied torque.
    NoiseToTorque,
}

impl Response {
    pub const ALL: [Response; 3] = [
        Response::DisturbanceToError,
        Response::ReferenceToOutput,
        Response::NoiseToTorque,
    ];

    /// The key used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Response::DisturbanceToError => "disturbance_to_error",
            Response::ReferenceToOutput => "reference_to_output",
            Response::NoiseToTorque => "noise_to_torque",
        }
    }
}

/// `n` frequencies from `low` to `high` (Hz), equally spaced in log.
pub fn log_grid(low: f64, high: f64, n: usize) -> Vec<f64> {
    let (a, b) = (low.ln(), high.ln());
    (0..n)
        .map(|i| (a + (b - a) * i as f64 / (n.max(2) - 1) as f64).exp())
        .collect()
}
