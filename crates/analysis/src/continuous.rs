//! The paper's continuous-time formulas, for comparison with the exact sampled loop.
//!
//! Every member of the unified structure applies `U = m̂·C·(R − Y) + D̂` with `C = K_d s + K_p`,
//! and (Q = 1 in the paper's figures) `D̂ = Q·(α·U − m̂·β·s²·Y)`: α, β are `e^{−sT}` where the
//! previous sample is used and 1 where the current one is. With `Y = G·(U + D)` and
//! `G = 1/(m s² + b s + k)`:
//!
//! `Y = [m̂·C·R + (1 − Qα)·D] / [(1 − Qα)/G + m̂·C + Q·m̂·β·s²]`
//!
//! which is eq (16) for α = β = e^{−sT} (Fig. 4), eq (21) for α = e^{−sT}, β = 1 (Fig. 7), eq (6)
//! for α = β = 1 (Figs. 1–2) and, with Q = 1 and T → 0, eq (24): `Y/R = C/(s² + C)` whatever
//! the plant. The ideal TD-DOB (Fig. 3) measures D itself: `D̂ = −Q·D`.

use nalgebra::Complex;
use tddob_control::{AccelerationSource, Compensation, JointLaw, QFilter};

use crate::{LinearPlant, Response};

/// The continuous-time response of `law` on `plant` at `frequency` Hz, with the sample delay
/// `T` as `e^{−sT}`.
pub fn response(
    plant: &LinearPlant,
    law: &JointLaw,
    period: f64,
    response: Response,
    frequency: f64,
) -> Complex<f64> {
    let s = Complex::new(0.0, std::f64::consts::TAU * frequency);
    let one = Complex::new(1.0, 0.0);
    let delay = (-s * period).exp();
    let inv_g = s * s * plant.mass + s * plant.damping + plant.stiffness;
    let m_hat = law.nominal_inertia;
    let c = s * law.gains.kd + law.gains.kp;
    let q = |f: &QFilter| match *f {
        QFilter::Identity => one,
        QFilter::LowPass {
            order, bandwidth, ..
        } => (Complex::new(bandwidth, 0.0) / (s + bandwidth)).powi(i32::from(order)),
    };
    // (Q, α, β), or the ideal TD-DOB.
    let (q_s, alpha, beta, ideal) = match law.compensation {
        Compensation::None => (Complex::new(0.0, 0.0), one, one, false),
        Compensation::HighGain => (one, delay, delay, false),
        Compensation::Observer {
            q_filter,
            acceleration,
        } => match acceleration {
            AccelerationSource::FilteredVelocity => (q(&q_filter), one, one, false),
            AccelerationSource::DelayedAcceleration => (q(&q_filter), delay, delay, false),
            AccelerationSource::MeasuredAcceleration => (q(&q_filter), delay, one, false),
            AccelerationSource::MeasuredDisturbance => (q(&q_filter), one, one, true),
        },
    };
    let (denominator, through) = if ideal {
        (inv_g + c * m_hat, one - q_s)
    } else {
        let through = one - q_s * alpha;
        (
            through * inv_g + c * m_hat + q_s * beta * s * s * m_hat,
            through,
        )
    };
    match response {
        Response::DisturbanceToError => -(through / denominator),
        Response::ReferenceToOutput => c * m_hat / denominator,
        // Position noise enters the K_p term only (q̇ and q̈ have their own sensors).
        Response::NoiseToTorque => -(inv_g * m_hat * law.gains.kp) / denominator,
    }
}

/// eq (24): `(K_d s + K_p)/(s² + K_d s + K_p)`, the nominal closed loop of any plant.
pub fn nominal_reference_response(kp: f64, kd: f64, frequency: f64) -> Complex<f64> {
    let s = Complex::new(0.0, std::f64::consts::TAU * frequency);
    (s * kd + kp) / (s * s + s * kd + kp)
}

/// A polynomial `Σ cᵢ sⁱ` (ascending powers) times another.
fn multiply(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    (0..a.len().max(b.len()))
        .map(|i| a.get(i).unwrap_or(&0.0) + b.get(i).unwrap_or(&0.0))
        .collect()
}

/// True when every root of the polynomial (ascending coefficients) has a negative real part;
/// false for the zero polynomial (every coefficient below 1e-300, as a subnormal m̂ makes it),
/// which vanishes everywhere.
fn hurwitz(p: &[f64]) -> bool {
    let mut p = p.to_vec();
    while p.last().is_some_and(|c| c.abs() < 1e-300) {
        p.pop();
    }
    let Some(n) = p.len().checked_sub(1) else {
        return false;
    };
    if n == 0 {
        return true;
    }
    let lead = p[n];
    let mut companion = nalgebra::DMatrix::zeros(n, n);
    for i in 1..n {
        companion[(i, i - 1)] = 1.0;
    }
    for i in 0..n {
        companion[(i, n - 1)] = -p[i] / lead;
    }
    nalgebra::linalg::Schur::try_new(companion, 1e-15, 10_000)
        .is_some_and(|s| s.complex_eigenvalues().iter().all(|z| z.re < 0.0))
}

/// Stability of the paper's continuous loop as T → 0, for m̂ = `m_hat`: the delay-free
/// characteristic polynomial (e^{−sT} → 1) is Hurwitz, and — where a delayed torque meets a
/// delayed acceleration with Q = 1 (eq 16) — the neutral chain of roots of
/// `m − (m − m̂)e^{−sT} = 0` lies in the left half-plane, i.e. `|1 − m̂/m| < 1`.
pub fn stable_as_period_vanishes(plant: &LinearPlant, law: &JointLaw, m_hat: f64) -> bool {
    let plant_poly = [plant.stiffness, plant.damping, plant.mass];
    let c = [law.gains.kp * m_hat, law.gains.kd * m_hat];
    let (q_num, q_den): (Vec<f64>, Vec<f64>) = match law.compensation {
        Compensation::None => (vec![0.0], vec![1.0]),
        Compensation::HighGain => (vec![1.0], vec![1.0]),
        Compensation::Observer { q_filter, .. } => match q_filter {
            QFilter::Identity => (vec![1.0], vec![1.0]),
            QFilter::LowPass {
                order, bandwidth, ..
            } => {
                let lag = [bandwidth, 1.0];
                let den = (1..order).fold(lag.to_vec(), |acc, _| multiply(&acc, &lag));
                (vec![bandwidth.powi(i32::from(order))], den)
            }
        },
    };
    let ideal = matches!(
        law.compensation,
        Compensation::Observer {
            acceleration: AccelerationSource::MeasuredDisturbance,
            ..
        }
    );
    let polynomial = if ideal || matches!(law.compensation, Compensation::None) {
        add(&plant_poly, &c)
    } else {
        // (D_q − N_q)·(m s² + b s + k) + m̂·C·D_q + N_q·m̂·s²
        let rest = add(&q_den, &q_num.iter().map(|v| -v).collect::<Vec<_>>());
        let a = multiply(&rest, &plant_poly);
        let b = multiply(&c, &q_den);
        let d = multiply(&q_num, &[0.0, 0.0, m_hat]);
        add(&add(&a, &b), &d)
    };
    let neutral = match law.compensation {
        Compensation::HighGain => (1.0 - m_hat / plant.mass).abs() < 1.0,
        Compensation::Observer {
            q_filter: QFilter::Identity,
            acceleration: AccelerationSource::DelayedAcceleration,
        } => (1.0 - m_hat / plant.mass).abs() < 1.0,
        _ => true,
    };
    neutral && hurwitz(&polynomial)
}

#[cfg(test)]
mod tests {
    use super::hurwitz;

    #[test]
    fn hurwitz_judges_roots_and_a_vanishing_polynomial_without_panicking() {
        // (s + 1)(s + 2) is stable, s² − 1 is not.
        assert!(hurwitz(&[2.0, 3.0, 1.0]));
        assert!(!hurwitz(&[-1.0, 0.0, 1.0]));
        // What a subnormal m̂ (5e-324) makes of every coefficient: the zero polynomial, which
        // vanishes everywhere (it used to underflow `len() - 1`).
        assert!(!hurwitz(&[4.9e-322, 9.9e-323, 5e-324]));
        assert!(!hurwitz(&[]));
    }
}
