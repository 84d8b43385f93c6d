//! Will the TD-DOB hold on this arm? Per control period its estimation error contracts by
//! `I − M⁻¹M̂` (the matrix form of the paper's `0 < m̂ < 2m`): each eigenvalue `λᵢ` of `M⁻¹M̂` is
//! an equivalent single joint with `m̂/m = λᵢ`, stable for `0 < λᵢ < 2`, and the slowest one
//! settles in about `T/λ_min`. A payload raises `M` and lowers `λ_min`: an observer tuned for
//! the unloaded arm becomes a slow low-pass, and once `T/λ_min` exceeds the outer loop's `1/ω`
//! the loop oscillates. Evaluated at `q0` and at each payload attach (at the reference
//! configuration of that moment, with the payload), recorded in the metrics.

use nalgebra::{DMatrix, Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use tddob_sim::robot::Inertial;
use tddob_sim::Plant;

use super::reference_at;
use crate::scene::{LoadedScene, ReferenceSpec};

/// Eigenvalues of `M⁻¹M̂` for a diagonal M̂ > 0, ascending (see [`tddob_analysis::modes`]);
/// empty for a singular `M`.
pub fn inertia_ratio_eigenvalues(mass_matrix: &DMatrix<f64>, m_hat: &[f64]) -> Vec<f64> {
    tddob_analysis::modes::modes(mass_matrix, m_hat)
        .map_or_else(Vec::new, |modes| modes.iter().map(|m| m.lambda).collect())
}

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

/// The contraction at q0 and at every payload attach, and the warnings they call for. Arms
/// only, TD-DOB and inverse-model variants only (the others have no observer).
pub fn evaluate(
    scene: &LoadedScene,
    plant: &mut dyn Plant,
    m_hat: &[f64],
    kp: &[f64],
    references: &[ReferenceSpec],
    warnings: &mut Vec<String>,
) -> Vec<Contraction> {
    let s = &scene.scene;
    let Some(arm) = plant
        .arm_mut()
        .filter(|_| s.controller.variant.has_observer())
    else {
        return Vec::new();
    };
    let period = s.control_period;
    let omega = kp.iter().copied().fold(0.0, f64::max).sqrt();
    let q0 = arm.positions();
    let zero = vec![0.0; q0.len()];
    let mut moments = vec![("initial".to_string(), 0.0, q0.clone(), Vec::new())];
    for (i, p) in s.payload.iter().enumerate() {
        let Some(link) = arm.model.link_index(&p.link) else {
            continue;
        };
        let inertial = Inertial {
            mass: p.mass,
            com: Vector3::from(p.com),
            inertia: Matrix3::from_diagonal(&Vector3::from(p.inertia)),
        };
        let q: Vec<f64> = references
            .iter()
            .map(|r| reference_at(r, p.attach, period).position)
            .collect();
        moments.push((
            format!("payload{i} attached"),
            p.attach,
            q,
            vec![(link, inertial)],
        ));
    }
    let mut out = Vec::new();
    for (at, time, q, extra) in moments {
        arm.set_state(&q, &zero);
        let e = inertia_ratio_eigenvalues(&arm.mass_matrix_with(&extra), m_hat);
        if e.is_empty() {
            continue;
        }
        let (lambda_min, lambda_max) = (e[0], e[e.len() - 1]);
        let c = Contraction {
            at,
            time,
            q,
            spectral_radius: e.iter().map(|l| (1.0 - l).abs()).fold(0.0, f64::max),
            lambda_min,
            lambda_max,
            slowest_time_constant: period / lambda_min,
            outer_loop_time_constant: if omega > 0.0 {
                1.0 / omega
            } else {
                f64::INFINITY
            },
        };
        if c.spectral_radius >= 1.0 {
            warnings.push(format!(
                "controller.nominal_inertia: the spectral radius of I − M⁻¹M̂ is {:.3} ≥ 1 at {} (t = {} s): the TD-DOB is unstable there (λ_max of M⁻¹M̂ = {:.3} ≥ 2)",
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
    arm.set_state(&q0, &zero);
    out
}
