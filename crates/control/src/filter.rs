//! Q filters of the disturbance observer, discretised at the control period.
//!
//! A Q filter is the low-pass `Q(s)` of Fig. 2 (eq 5) through which the raw disturbance estimate
//! passes. The binomial low-passes `(ω/(s+ω))ⁿ`, n = 1 or 2, are realised in state space
//! `ẋ = A x + B v`, `y = C x` with the Jordan-form `A` of the repeated pole `−ω`, so the same
//! realisation also gives `s·Q(s)` (`C ẋ = C A x + C B v`) for the inverse-model DOB.

use crate::ParamError;

/// How a continuous filter becomes a difference equation at the control period `T`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Discretisation {
    /// Exact for an input held constant over each period (zero-order-hold equivalent):
    /// the samples of the response equal those of the continuous filter.
    Exact,
    /// Bilinear (trapezoidal) transform `s = (2/T)(z−1)/(z+1)`; treats the input as samples.
    Tustin,
}

/// The filter `Q(s)` of the paper's unified DOB.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QFilter {
    /// `Q(s) = 1`: the raw estimate is used as it is (Figs. 1, 3, 4, 7).
    Identity,
    /// Binomial low-pass `(ω/(s+ω))ⁿ` with unit DC gain.
    LowPass {
        /// Filter order n, 1 or 2.
        order: u8,
        /// ω, rad/s.
        bandwidth: f64,
        discretisation: Discretisation,
    },
}

type Mat2 = [[f64; 2]; 2];
type Vec2 = [f64; 2];

fn mat_vec(m: &Mat2, v: &Vec2) -> Vec2 {
    [
        m[0][0] * v[0] + m[0][1] * v[1],
        m[1][0] * v[0] + m[1][1] * v[1],
    ]
}

fn mat_mul(a: &Mat2, b: &Mat2) -> Mat2 {
    let mut out = [[0.0; 2]; 2];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    out
}

fn inverse(m: &Mat2) -> Mat2 {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    [
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ]
}

/// A Q filter turned into a difference equation at one control period (the model; the
/// changing part is [`FilterState`]).
///
/// `x_k = Φ x_{k−1} + Γ_prev v_{k−1} + Γ_now v_k`, `y_k = C x_k` for the filter, and
/// `(s·Q)_k = C A x_k + C B v_k` for its derivative. An identity filter passes `v` through.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscreteQ {
    low_pass: Option<LowPassRealisation>,
}

#[derive(Clone, Debug, PartialEq)]
struct LowPassRealisation {
    phi: Mat2,
    gamma_prev: Vec2,
    gamma_now: Vec2,
    /// C·A and C·B of the continuous realisation, for `s·Q(s)`.
    c_a: Vec2,
    c_b: f64,
    discretisation: Discretisation,
    order: u8,
}

/// The state of one discrete Q filter.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FilterState {
    x: Vec2,
    previous_input: f64,
}

impl DiscreteQ {
    /// Discretises `q_filter` at the control period `period` (s).
    pub fn new(q_filter: &QFilter, period: f64) -> Result<Self, ParamError> {
        ParamError::check_positive("control_period", period)?;
        let QFilter::LowPass {
            order,
            bandwidth,
            discretisation,
        } = *q_filter
        else {
            return Ok(DiscreteQ { low_pass: None });
        };
        ParamError::check_positive("q_filter.bandwidth", bandwidth)?;
        let w = bandwidth;
        // Jordan realisation of (ω/(s+ω))ⁿ: x₂ is the first lag, x₁ the second (order 2).
        let (a, b): (Mat2, Vec2) = match order {
            1 => ([[-w, 0.0], [0.0, 0.0]], [w, 0.0]),
            2 => ([[-w, w], [0.0, -w]], [0.0, w]),
            _ => {
                return Err(ParamError::new(
                    "q_filter.order",
                    format!("must be 1 or 2, got {order}"),
                ))
            }
        };
        let (phi, gamma_prev, gamma_now) = match discretisation {
            Discretisation::Exact => {
                let (phi, gamma) = zoh_exact(order, w, period);
                (phi, [0.0; 2], gamma)
            }
            Discretisation::Tustin => {
                let h = period / 2.0;
                let m = [
                    [1.0 - a[0][0] * h, -a[0][1] * h],
                    [-a[1][0] * h, 1.0 - a[1][1] * h],
                ];
                let n = [
                    [1.0 + a[0][0] * h, a[0][1] * h],
                    [a[1][0] * h, 1.0 + a[1][1] * h],
                ];
                let m_inv = inverse(&m);
                let gamma = mat_vec(&m_inv, &[b[0] * h, b[1] * h]);
                (mat_mul(&m_inv, &n), gamma, gamma)
            }
        };
        Ok(DiscreteQ {
            low_pass: Some(LowPassRealisation {
                phi,
                gamma_prev,
                gamma_now,
                c_a: a[0],
                c_b: b[0],
                discretisation,
                order,
            }),
        })
    }

    /// The state of the filter after a constant input `v` forever: its output is `v`.
    pub fn steady_state(&self, v: f64) -> FilterState {
        let x = match &self.low_pass {
            Some(lp) if lp.order == 2 => [v, v],
            Some(_) => [v, 0.0],
            None => [0.0; 2],
        };
        FilterState {
            x,
            previous_input: v,
        }
    }

    /// Advances the filter by one period with input `v` and returns `Q·v` at this sample.
    pub fn filter(&self, state: &mut FilterState, v: f64) -> f64 {
        match &self.low_pass {
            None => v,
            Some(lp) => {
                lp.advance(state, v);
                state.x[0]
            }
        }
    }

    /// Advances the filter by one period with the sample `v` of a continuous signal (a measured
    /// velocity) and returns `s·Q·v` at this sample. The exact discretisation holds the mean of
    /// the last two samples over the period (trapezoidal, second order in `T`). For the identity
    /// filter this is the backward difference `(v_k − v_{k−1})/T`.
    pub fn filter_derivative(&self, state: &mut FilterState, v: f64, period: f64) -> f64 {
        match &self.low_pass {
            None => {
                let d = (v - state.previous_input) / period;
                state.previous_input = v;
                d
            }
            Some(lp) => {
                let held = match lp.discretisation {
                    Discretisation::Exact => 0.5 * (state.previous_input + v),
                    Discretisation::Tustin => v,
                };
                lp.advance(state, held);
                state.previous_input = v;
                lp.c_a[0] * state.x[0] + lp.c_a[1] * state.x[1] + lp.c_b * v
            }
        }
    }
}

impl LowPassRealisation {
    fn advance(&self, state: &mut FilterState, v: f64) {
        let free = mat_vec(&self.phi, &state.x);
        for (i, x) in state.x.iter_mut().enumerate() {
            *x = free[i] + self.gamma_prev[i] * state.previous_input + self.gamma_now[i] * v;
        }
        state.previous_input = v;
    }
}

/// `Φ = e^{AT}`, `Γ = ∫₀ᵀ e^{Aτ} dτ B` in closed form for the Jordan block of `−ω`.
fn zoh_exact(order: u8, w: f64, period: f64) -> (Mat2, Vec2) {
    let e = (-w * period).exp();
    if order == 1 {
        ([[e, 0.0], [0.0, 1.0]], [1.0 - e, 0.0])
    } else {
        let wt = w * period;
        ([[e, wt * e], [0.0, e]], [1.0 - e * (1.0 + wt), 1.0 - e])
    }
}

impl FilterState {
    /// Number of values in [`FilterState::to_array`].
    pub const LEN: usize = 3;

    /// The state as plain numbers: the realisation's two states, then the last input.
    pub fn to_array(&self) -> [f64; 3] {
        [self.x[0], self.x[1], self.previous_input]
    }

    /// The inverse of [`FilterState::to_array`].
    pub fn from_array(a: [f64; 3]) -> Self {
        FilterState {
            x: [a[0], a[1]],
            previous_input: a[2],
        }
    }

    /// A filter at rest whose last input was `v` (so an identity derivative starts at zero).
    pub fn at_rest(v: f64) -> Self {
        FilterState {
            x: [0.0; 2],
            previous_input: v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn low_pass(order: u8, bandwidth: f64, discretisation: Discretisation) -> QFilter {
        QFilter::LowPass {
            order,
            bandwidth,
            discretisation,
        }
    }

    /// Continuous unit-step responses: 1 − e^{−ωt} and 1 − (1 + ωt) e^{−ωt}.
    fn analytic_step(order: u8, w: f64, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        match order {
            1 => 1.0 - (-w * t).exp(),
            _ => 1.0 - (1.0 + w * t) * (-w * t).exp(),
        }
    }

    /// Step applied over the first period (held from t = 0): samples y_k at t = kT.
    fn step_samples(q: &DiscreteQ, n: usize) -> Vec<f64> {
        let mut s = FilterState::default();
        (1..=n).map(|_| q.filter(&mut s, 1.0)).collect()
    }

    #[test]
    fn exact_discretisation_matches_the_continuous_step_at_every_sample() {
        let (w, t) = (30.0, 0.01);
        for order in [1, 2] {
            let q = DiscreteQ::new(&low_pass(order, w, Discretisation::Exact), t).unwrap();
            for (k, y) in step_samples(&q, 300).iter().enumerate() {
                let expected = analytic_step(order, w, (k + 1) as f64 * t);
                assert!(
                    (y - expected).abs() < 1e-13,
                    "order {order} k {k}: {y} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn tustin_step_is_the_continuous_step_half_a_sample_late_to_second_order() {
        // The trapezoidal rule sees the step at t = 0 as the mean of 0 and 1 over the first
        // period: its response is the continuous one delayed by T/2, with an O((ωT)²) error.
        for (w, t) in [(30.0, 0.01), (30.0, 0.001)] {
            let bound = (w * t) * (w * t);
            for order in [1, 2] {
                let q = DiscreteQ::new(&low_pass(order, w, Discretisation::Tustin), t).unwrap();
                for (k, y) in step_samples(&q, 300).iter().enumerate() {
                    let expected = analytic_step(order, w, (k as f64 + 0.5) * t);
                    assert!(
                        (y - expected).abs() < bound,
                        "order {order} k {k}: {y} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn low_pass_filters_have_unit_dc_gain() {
        for d in [Discretisation::Exact, Discretisation::Tustin] {
            for order in [1, 2] {
                let q = DiscreteQ::new(&low_pass(order, 50.0, d), 0.01).unwrap();
                let last = *step_samples(&q, 2000).last().unwrap();
                assert!((last - 1.0).abs() < 1e-12, "{d:?} order {order}: {last}");
            }
        }
    }

    #[test]
    fn derivative_output_is_s_q_of_a_ramp() {
        // s·Q(s) on a unit ramp v = t gives Q on a unit step: the velocity path of the
        // inverse-model DOB differentiates through the filter without a raw difference.
        // Both discretisations integrate a ramp with the trapezoidal rule: O((ωT)²).
        let (w, t) = (20.0, 0.002);
        for d in [Discretisation::Exact, Discretisation::Tustin] {
            for order in [1, 2] {
                let q = DiscreteQ::new(&low_pass(order, w, d), t).unwrap();
                let mut s = FilterState::default();
                for k in 1..=1000 {
                    let time = k as f64 * t;
                    let y = q.filter_derivative(&mut s, time, t);
                    let expected = analytic_step(order, w, time);
                    assert!(
                        (y - expected).abs() < (w * t) * (w * t),
                        "{d:?} {order} k {k}: {y} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn identity_passes_through_and_differentiates_backward() {
        let q = DiscreteQ::new(&QFilter::Identity, 0.01).unwrap();
        let mut s = FilterState::at_rest(2.0);
        assert_eq!(q.filter(&mut s, 3.5), 3.5);
        assert!((q.filter_derivative(&mut s, 2.5, 0.01) - 50.0).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = DiscreteQ::new(&low_pass(3, 10.0, Discretisation::Exact), 0.01).unwrap_err();
        assert_eq!(e.parameter, "q_filter.order");
        let e = DiscreteQ::new(&low_pass(1, f64::NAN, Discretisation::Exact), 0.01).unwrap_err();
        assert_eq!(e.parameter, "q_filter.bandwidth");
    }
}
