//! Will the TD-DOB hold on this arm? Per control period its estimation error contracts by
//! `I − M⁻¹M̂` (the matrix form of the paper's `0 < m̂ < 2m`): each eigenvalue `λᵢ` of `M⁻¹M̂` is
//! an equivalent single joint with `m̂/m = λᵢ`, stable for `0 < λᵢ < 2`, and the slowest one
//! settles in about `T/λ_min`. A payload raises `M` and lowers `λ_min`: an observer tuned for
//! the unloaded arm becomes a slow low-pass, and once `T/λ_min` exceeds the outer loop's `1/ω`
//! the loop oscillates. Evaluated at `q0` and at each payload attach (at the reference
//! configuration of that moment, with the payload), recorded in the metrics.

use serde::{Deserialize, Serialize};

use super::report::Configuration;

/// The multi-joint TD-DOB's contraction at one moment of the run.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct Contraction {
    /// `"initial"` or `"payload<i> attached"`.
    pub at: String,
    /// s.
    pub time: f64,
    /// The configuration it is evaluated at (DOF order), rad (m).
    pub q: Vec<f64>,
    /// Spectral radius of `I − M⁻¹M̂`: < 1 for a stable observer.
    pub spectral_radius: f64,
    /// Smallest and largest eigenvalue of `M⁻¹M̂` (effective m̂/m of the extreme modes).
    pub lambda_min: f64,
    pub lambda_max: f64,
    /// `T/λ_min`, s: the observer's slowest time constant.
    pub slowest_time_constant: f64,
    /// `1/ω` of the fastest outer loop (`ω = √K_p`), s.
    pub outer_loop_time_constant: f64,
}

/// The contraction at the analysis's configurations (q0 and each payload attach, see
/// [`super::analyze`] with no reference samples), and the warnings they call for.
pub fn from_configurations(
    configurations: &[Configuration],
    period: f64,
    warnings: &mut Vec<String>,
) -> Vec<Contraction> {
    let mut out = Vec::new();
    for c in configurations {
        let (Some(first), Some(last)) = (c.modes.first(), c.modes.last()) else {
            continue;
        };
        let omega = c.outer_loop_bandwidth;
        // The modes' exact loops, the scene's Q filter and sensors included (NaN: no loop).
        let loop_radius = c
            .modes
            .iter()
            .map(|m| m.closed_loop_radius)
            .fold(0.0, f64::max);
        let c = Contraction {
            at: c.at.clone(),
            time: c.time,
            q: c.q.clone(),
            spectral_radius: c.contraction_radius,
            lambda_min: first.lambda,
            lambda_max: last.lambda,
            slowest_time_constant: period / first.lambda,
            outer_loop_time_constant: if omega > 0.0 {
                1.0 / omega
            } else {
                f64::INFINITY
            },
        };
        if c.spectral_radius >= 1.0 && loop_radius < 1.0 {
            warnings.push(format!(
                "controller.nominal_inertia: the spectral radius of I − M⁻¹M̂ is {:.3} ≥ 1 at {} (t = {} s): a TD-DOB that contracts by it (td-delayed or td-direct with Q = 1) would be unstable there; this scene's controller, with its Q filter and sensors, holds it (its modes' loops: spectral radius {loop_radius:.4} < 1)",
                c.spectral_radius, c.at, c.time
            ));
        } else if c.spectral_radius >= 1.0 {
            warnings.push(format!(
                "controller.nominal_inertia: the spectral radius of I − M⁻¹M̂ is {:.3} ≥ 1 at {} (t = {} s): the TD-DOB is unstable there (λ_max of M⁻¹M̂ = {:.3} ≥ 2; its modes' loops: spectral radius {loop_radius:.4} ≥ 1)",
                c.spectral_radius, c.at, c.time, c.lambda_max
            ));
        } else if c.slowest_time_constant > c.outer_loop_time_constant {
            warnings.push(format!(
                "controller.nominal_inertia: at {} (t = {} s) the observer's slowest mode settles in T/λ_min = {:.3e} s, slower than the outer loop's 1/ω = {:.3e} s: expect an oscillation (raise m̂ or shorten T)",
                c.at, c.time, c.slowest_time_constant, c.outer_loop_time_constant
            ));
        }
        out.push(c);
    }
    out
}
