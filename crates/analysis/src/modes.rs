//! A multi-joint arm's TD-DOB as independent single-joint loops.
//!
//! With a diagonal `M̂`, one period contracts the estimation error by `I − M⁻¹M̂`. Its
//! eigenvalues are `1 − λᵢ` with `λᵢ` those of `M⁻¹M̂` — real and positive, as those of the SPD
//! matrix `M̂^½·M⁻¹·M̂^½` — and each mode behaves as one joint of inertia m under an observer
//! of `m̂ = λᵢ·m`. Gravity and Coriolis terms are disturbances to it, so the mode's plant is
//! `1/(m s²)`.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// One mode of `M⁻¹M̂`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    /// λ: the mode's effective m̂/m.
    pub lambda: f64,
    /// Joint-space shape `M̂^{-½}·u`, scaled to unit max norm.
    pub shape: Vec<f64>,
    /// The joint with the largest entry of the shape.
    pub dominant_joint: usize,
    /// The mode's joint-space vector `v` scaled to unit modal inertia, `vᵀMv = 1` (so
    /// `vᵀM̂v = λ`), 1/√(kg·m²): a joint-space damping `D` acts on the mode as `vᵀDv` per unit
    /// inertia (exact when `D` is proportional to `M̂`; the off-diagonal `vᵢᵀDvⱼ` that would
    /// couple modes are left out).
    pub vector: Vec<f64>,
}

impl Mode {
    /// `vᵀ diag(d) v`: what a diagonal joint-space damping `d` (N·m·s/rad) is to the mode, per
    /// unit inertia (1/s).
    pub fn damping(&self, d: &[f64]) -> f64 {
        self.vector.iter().zip(d).map(|(v, d)| d * v * v).sum()
    }

    /// `Σ |vⱼ| Fⱼ`: what Coulomb frictions `f` (N·m) on the joints are to the mode, per unit
    /// inertia: the modal force of the friction torques when every joint slides.
    pub fn friction(&self, f: &[f64]) -> f64 {
        self.vector.iter().zip(f).map(|(v, f)| f * v.abs()).sum()
    }
}

/// The modes of `M⁻¹M̂` (M̂ = diag(`m_hat`) > 0), λ ascending; `None` for a singular `M`.
pub fn modes(mass_matrix: &DMatrix<f64>, m_hat: &[f64]) -> Option<Vec<Mode>> {
    let m_inv = mass_matrix.clone().try_inverse()?;
    let n = m_hat.len();
    let root = DVector::from_iterator(n, m_hat.iter().map(|v| v.max(0.0).sqrt()));
    let r = DMatrix::from_diagonal(&root);
    let eig = SymmetricEigen::new(&r * m_inv * &r);
    let mut out: Vec<Mode> = (0..n)
        .map(|i| {
            let u = eig.eigenvectors.column(i);
            let shape: Vec<f64> = (0..n)
                .map(|j| u[j] / root[j].max(f64::MIN_POSITIVE))
                .collect();
            // |u| = 1 gives wᵀM̂w = 1 for w = M̂^{-½}u, and M̂w = λMw then wᵀMw = 1/λ.
            let unit_inertia = eig.eigenvalues[i].max(0.0).sqrt();
            let vector: Vec<f64> = shape.iter().map(|w| w * unit_inertia).collect();
            let scale = shape.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
            let shape: Vec<f64> = shape.iter().map(|v| v / scale).collect();
            let dominant_joint = (0..n)
                .max_by(|&a, &b| shape[a].abs().total_cmp(&shape[b].abs()))
                .unwrap_or(0);
            Mode {
                lambda: eig.eigenvalues[i],
                shape,
                dominant_joint,
                vector,
            }
        })
        .collect();
    out.sort_by(|a, b| a.lambda.total_cmp(&b.lambda));
    Some(out)
}

/// Spectral radius of `I − M⁻¹M̂` from its modes.
pub fn contraction_radius(modes: &[Mode]) -> f64 {
    modes
        .iter()
        .map(|m| (1.0 - m.lambda).abs())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diagonal_mass_matrix_has_one_mode_per_joint() {
        let m = DMatrix::from_diagonal(&DVector::from_vec(vec![2.0, 0.5]));
        let modes = modes(&m, &[1.0, 1.0]).unwrap();
        assert!((modes[0].lambda - 0.5).abs() < 1e-12);
        assert_eq!(modes[0].dominant_joint, 0);
        assert!((modes[1].lambda - 2.0).abs() < 1e-12);
        assert!((contraction_radius(&modes) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn mode_vectors_have_unit_modal_inertia_and_carry_damping_exactly_when_it_is_proportional() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 0.3, 0.3, 0.5]);
        let m_hat = [2.0, 0.5];
        for mode in modes(&m, &m_hat).unwrap() {
            let v = DVector::from_vec(mode.vector.clone());
            assert!(((v.transpose() * &m * &v)[(0, 0)] - 1.0).abs() < 1e-12);
            let hat = DMatrix::from_diagonal(&DVector::from_vec(m_hat.to_vec()));
            assert!(((v.transpose() * hat * &v)[(0, 0)] - mode.lambda).abs() < 1e-12);
            // D = 3·M̂ is 3λ on each mode, and decouples them.
            assert!((mode.damping(&[6.0, 1.5]) - 3.0 * mode.lambda).abs() < 1e-12);
        }
    }
}
