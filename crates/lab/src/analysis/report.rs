//! What the analysis reports: `tddob analyze`'s [`Report`] (and `--json`), its parts, and the
//! short [`Prediction`] a run records in its metrics.

use std::collections::BTreeMap;

use serde::Serialize;

/// One curve of a frequency response.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    pub frequency_hz: Vec<f64>,
    /// |H| of the sampled loop.
    pub magnitude: Vec<f64>,
    pub phase_deg: Vec<f64>,
    /// The paper's continuous formula with the delay e^{−sT}.
    pub continuous_magnitude: Vec<f64>,
    pub continuous_phase_deg: Vec<f64>,
}

/// One mode of `M⁻¹M̂` at one configuration.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ModeReport {
    /// Effective m̂/m of the mode.
    pub lambda: f64,
    /// The joint that moves most in it.
    pub dominant_joint: String,
    pub shape: Vec<f64>,
    /// The joints' viscous damping as the mode sees it, per unit inertia, `vᵀDv` (1/s, `v` the
    /// mode with `vᵀMv = 1`): its plant is `1/(s² + β s)`, advanced as Rapier does (implicit
    /// damping). Zero with `plant.ideal_joints`.
    pub damping: f64,
    /// Spectral radius of the mode's sampled loop (PD, Q filter, T of the scene).
    pub closed_loop_radius: f64,
    /// The frequency of that loop's dominant pole, `|arg z|/(2πT)`, Hz: what a lightly damped
    /// mode rings at.
    pub oscillation_hz: f64,
}

/// An arm configuration the analysis linearises at.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Configuration {
    /// `initial`, `payload<i> attached` or `reference`.
    pub at: String,
    /// s.
    pub time: f64,
    /// DOF order, rad (m).
    pub q: Vec<f64>,
    /// Payload links carried there.
    pub payload: Vec<String>,
    /// Spectral radius of `I − M⁻¹M̂`.
    pub contraction_radius: f64,
    pub modes: Vec<ModeReport>,
    /// λ_min/T, rad/s: how fast the slowest mode's estimate converges.
    pub observer_bandwidth: f64,
    /// √K_p of the fastest joint, rad/s.
    pub outer_loop_bandwidth: f64,
    /// The interval of `controller.nominal_scale` that keeps every mode here stable.
    pub nominal_scale_range: Option<[f64; 2]>,
    /// `g(q)` of the simulated arm here (mass scale and payloads), DOF order, N·m (N).
    pub holding_torque: Vec<f64>,
}

/// A mode whose linear loop is unstable, but whose joints' Coulomb friction damps its small
/// oscillations: the run's verdict depends on the friction. By the describing function, a
/// friction `F` sliding at velocity amplitude `A` acts as a viscous damping `4F/(πA)`: below
/// `velocity_amplitude` it is more than the loop needs, and an oscillation dies (a run from
/// rest may hold); above it, it grows.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct FrictionHold {
    /// The configuration and its time, s.
    pub at: String,
    pub time: f64,
    pub dominant_joint: String,
    pub lambda: f64,
    /// The spectral radius without friction (≥ 1).
    pub linear_radius: f64,
    /// The mode's viscous damping and the least that would make it stable, 1/s.
    pub damping: f64,
    pub critical_damping: f64,
    /// The dominant joint's velocity amplitude below which friction holds the mode, rad/s
    /// (m/s).
    pub velocity_amplitude: f64,
}

/// What `tddob analyze` reports (`--json` prints it).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    pub scene: String,
    pub variant: String,
    /// Every predicted loop (every mode at every configuration for an arm) is stable.
    pub stable: bool,
    /// The largest pole modulus over the predicted loops.
    pub spectral_radius: f64,
    /// The interval of `controller.nominal_scale` (m̂/m for a linear plant with m̂ = m)
    /// over which the prediction stays stable, at the scene's period.
    pub nominal_scale_range: Option<[f64; 2]>,
    /// Every interval of `controller.nominal_scale` over which the prediction is stable, at the
    /// scene's period (linear plants; the stable set may have several: a delay adds some).
    pub nominal_scale_ranges: Vec<[f64; 2]>,
    /// The same from the paper's continuous formulas as T → 0 (linear plants).
    pub nominal_scale_range_continuous: Option<[f64; 2]>,
    /// Joints that cannot hold an analysed configuration within their torque limit (arms).
    pub saturates: Vec<Saturation>,
    /// Poles of the linear loop, `[re, im]`.
    pub eigenvalues: Vec<[f64; 2]>,
    /// Per response, per variant of the unified structure (linear plants).
    pub frequency_response: BTreeMap<String, BTreeMap<String, Curve>>,
    /// Per joint, the torque and tracking-error noise the sensors cause (an arm's joints in
    /// one loop coupled through `M(q0)⁻¹`, see `arm_noise`).
    pub noise: BTreeMap<String, NoisePrediction>,
    /// The TD-DOB's noise against its disturbance rejection over first-order Q bandwidths
    /// (linear plants).
    pub noise_trade_off: Vec<TradeOff>,
    /// The Q bandwidth of the trade-off with the least total error under the scene's sine
    /// disturbances and sensor noise, rad/s (`null` in the list's last entry: Q = 1).
    pub recommended_q_bandwidth: Option<Option<f64>>,
    /// Arms only.
    pub configurations: Vec<Configuration>,
    /// Arms: the unstable modes that the joints' Coulomb friction holds for small oscillations.
    pub friction_holds: Vec<FrictionHold>,
}

/// What sensor noise does to one joint.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct NoisePrediction {
    /// RMS of the torque noise, N·m (N).
    pub torque_rms: f64,
    /// RMS of the tracking error it causes, rad (m).
    pub error_rms: f64,
}

/// One point of the Q-bandwidth trade-off: noise against disturbance rejection.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TradeOff {
    /// ω of a first-order low-pass Q, rad/s (`null`: Q = 1).
    pub q_bandwidth: Option<f64>,
    pub torque_rms: f64,
    pub error_rms: f64,
    /// |e/τ_ext| at 1 Hz, rad/(N·m) (m/N): the disturbance rejection.
    pub disturbance_to_error_1hz: f64,
    /// RMS of the error the scene's sine disturbances leave (`|e/τ_ext|(f)·A/√2` each, in
    /// quadrature), rad (m).
    pub disturbance_error_rms: f64,
    /// `√(error_rms² + disturbance_error_rms²)`: what the TD-DOB trades.
    pub total_error_rms: f64,
}

/// A joint whose holding torque at an analysed configuration exceeds its torque limit.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Saturation {
    /// The configuration (`initial`, `payload<i> attached`, `reference`) and its time, s.
    pub at: String,
    pub time: f64,
    pub joint: String,
    /// `|g(q)|` of the simulated arm there (mass scale and payloads), N·m (N).
    pub holding_torque: f64,
    /// The joint's |τ| limit, N·m (N).
    pub limit: f64,
    /// `limit − |g(q)|`, negative: the torque the joint lacks just to hold still.
    pub margin: f64,
}

/// What a run records of the analysis (`metrics.json` key `prediction`).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Prediction {
    pub stable: bool,
    pub spectral_radius: f64,
    /// `[low, high]`; `null` for an upper end beyond the searched grid (1e2).
    pub nominal_scale_range: Option<[Option<f64>; 2]>,
    /// Joints that cannot even hold an analysed configuration within their torque limit.
    #[serde(default)]
    pub saturates: Vec<Saturation>,
    /// Per joint, the torque and tracking-error noise the sensors cause (as `tddob analyze`
    /// reports it); absent without noisy sensors.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub noise: BTreeMap<String, NoisePrediction>,
}

impl Prediction {
    /// The short form of a report.
    pub fn of(report: &Report) -> Self {
        Prediction {
            stable: report.stable,
            spectral_radius: report.spectral_radius,
            nominal_scale_range: report
                .nominal_scale_range
                .map(|[a, b]| [Some(a), b.is_finite().then_some(b)]),
            saturates: report.saturates.clone(),
            noise: report
                .noise
                .iter()
                .filter(|(_, n)| n.torque_rms > 0.0 || n.error_rms > 0.0)
                .map(|(j, n)| (j.clone(), n.clone()))
                .collect(),
        }
    }
}
