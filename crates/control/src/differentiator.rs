//! How a sensor chain turns a sampled signal into its derivative: the backward difference, or
//! the first-order filtered differentiator. Used for q̇ from an encoder and q̈ from q̇, by the
//! simulation and by the analysis alike (one implementation, probed through its plain state).

use crate::ParamError;

/// A discrete differentiator at the control period T.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Differentiator {
    /// `(x_k − x_{k−1})/T`.
    Difference,
    /// The backward difference through a first-order low-pass of bandwidth ω (rad/s),
    /// discretised exactly for a difference held over the period:
    /// `y_k = a·y_{k−1} + (1 − a)(x_k − x_{k−1})/T`, `a = e^{−ωT}`; continuous limit
    /// `ω s/(s + ω)`.
    Filtered { bandwidth: f64 },
}

/// The differentiator's changing part: the last input and the last output.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DifferentiatorState {
    pub previous_input: f64,
    pub output: f64,
}

impl DifferentiatorState {
    /// Number of values in [`DifferentiatorState::to_array`].
    pub const LEN: usize = 2;

    /// A signal at rest at `x` for ever.
    pub fn at_rest(x: f64) -> Self {
        DifferentiatorState {
            previous_input: x,
            output: 0.0,
        }
    }

    pub fn to_array(&self) -> [f64; Self::LEN] {
        [self.previous_input, self.output]
    }

    pub fn from_array(a: [f64; Self::LEN]) -> Self {
        DifferentiatorState {
            previous_input: a[0],
            output: a[1],
        }
    }
}

impl Differentiator {
    /// Checks the bandwidth (finite, > 0, below the Nyquist rate π/T).
    pub fn check(&self, period: f64) -> Result<(), ParamError> {
        if let Differentiator::Filtered { bandwidth } = *self {
            ParamError::check_positive("bandwidth", bandwidth)?;
            if bandwidth * period > std::f64::consts::PI {
                return Err(ParamError::new(
                    "bandwidth",
                    format!(
                        "{bandwidth:e} rad/s is past the Nyquist rate π/T = {:.4e} rad/s",
                        std::f64::consts::PI / period
                    ),
                ));
            }
        }
        Ok(())
    }

    /// One sample: the derivative estimate of `x` at this sample.
    pub fn step(&self, state: &mut DifferentiatorState, x: f64, period: f64) -> f64 {
        let difference = (x - state.previous_input) / period;
        state.previous_input = x;
        state.output = match *self {
            Differentiator::Difference => difference,
            Differentiator::Filtered { bandwidth } => {
                let a = (-bandwidth * period).exp();
                a * state.output + (1.0 - a) * difference
            }
        };
        state.output
    }

    /// The frequency response at `frequency` Hz of the sampled differentiator, `(re, im)`.
    pub fn response(&self, frequency: f64, period: f64) -> (f64, f64) {
        let w = std::f64::consts::TAU * frequency * period;
        // z⁻¹ = e^{−jωT}
        let (c, s) = (w.cos(), -w.sin());
        let diff = ((1.0 - c) / period, -s / period);
        match *self {
            Differentiator::Difference => diff,
            Differentiator::Filtered { bandwidth } => {
                let a = (-bandwidth * period).exp();
                // (1 − a)·diff / (1 − a z⁻¹)
                let num = ((1.0 - a) * diff.0, (1.0 - a) * diff.1);
                let den = (1.0 - a * c, -a * s);
                let d2 = den.0 * den.0 + den.1 * den.1;
                (
                    (num.0 * den.0 + num.1 * den.1) / d2,
                    (num.1 * den.0 - num.0 * den.1) / d2,
                )
            }
        }
    }
}
