//! Link inertias as the simulator needs them. A physically impossible tensor (not positive
//! semi-definite, or principal moments that break the triangle inequality) is an error unless
//! the scene opts into repairing it; a degenerate but legal one (a zero principal moment, a rod
//! or point mass) is raised to a floor that keeps the Rapier arm stable. MuJoCo's compiler does
//! the same job with `boundinertia` and `balanceinertia`.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The default floor: every principal moment is at least this fraction of the link's inertia
/// scale (its largest principal moment, or `m·L²` for a point mass, see [`check`]). Measured on a wrist that
/// rolls a rod about its zero-moment axis (`tests/urdfs/roll_arm.urdf`, 1 kHz, PD, PD + g(q)
/// and TD-DOB): with the moment at 0 every run diverges within 2 ms; from a floor of 1e-14 up
/// every run holds, and the roll joint's round-off-driven error under PD falls as the floor
/// rises (RMS 2.3e-6 rad at 1e-14, 1.4e-10 at 1e-10, 2.5e-14 at 1e-6). 1e-6 is the largest
/// floor that still moves `M(q)` by less than 1e-6 relative.
pub const DEFAULT_INERTIA_FLOOR: f64 = 1e-6;

/// Which link inertias the loader changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InertiaRepair {
    /// None: a degenerate or impossible tensor is an error naming the link.
    Off,
    /// Degenerate tensors are raised to the floor; impossible ones are errors.
    #[default]
    Degenerate,
    /// Impossible tensors too: negative moments clamped, the triangle inequality restored by
    /// raising the two smaller moments equally, then the floor.
    All,
}

/// How the loader treats link inertias.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InertiaPolicy {
    pub repair: InertiaRepair,
    /// Relative floor of the principal moments (see [`DEFAULT_INERTIA_FLOOR`]).
    pub floor: f64,
}

impl Default for InertiaPolicy {
    fn default() -> Self {
        InertiaPolicy {
            repair: InertiaRepair::default(),
            floor: DEFAULT_INERTIA_FLOOR,
        }
    }
}

/// A moving link's impossible tensor is repaired (as [`InertiaRepair::All`] does, with a
/// warning) instead of refused when the repair changes `M(q)` by at most this fraction of the
/// smallest diagonal entry of the joints that move the link: a 1e-8 kg dummy frame exported
/// with a nonsense tensor cannot matter, and the same bar as [`DEFAULT_INERTIA_FLOOR`] says so.
pub const NEGLIGIBLE_INERTIA: f64 = 1e-6;

/// Why the policy refuses a tensor: what is wrong, and what to do.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorError {
    /// e.g. `breaks the triangle inequality … principal moments [..] kg·m²`.
    pub problem: String,
    pub advice: String,
}

impl std::fmt::Display for TensorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}; {}", self.problem, self.advice)
    }
}

/// A tensor the policy changed: the new tensor and a sentence saying what changed.
#[derive(Clone, Debug, PartialEq)]
pub struct Repair {
    pub inertia: Matrix3<f64>,
    pub message: String,
}

fn moments(v: &Vector3<f64>) -> String {
    format!("[{:e}, {:e}, {:e}]", v[0], v[1], v[2])
}

/// Principal moments (ascending) and axes, computed on a copy scaled to O(1).
fn principal(inertia: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let scale = inertia.amax();
    if scale == 0.0 {
        return (Vector3::zeros(), Matrix3::identity());
    }
    let eig = SymmetricEigen::new(inertia / scale);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let values = Vector3::from_fn(|i, _| eig.eigenvalues[order[i]] * scale);
    let axes = Matrix3::from_fn(|r, c| eig.eigenvectors[(r, order[c])]);
    (values, axes)
}

/// Checks a link's inertia about its COM (`mass` kg, `com` m from the link origin) and returns
/// the tensor the simulator should use when the policy changes it; `Err` says what is wrong.
///
/// The floor is `policy.floor` times the link's inertia scale: its largest principal moment,
/// or, for a point mass (a zero tensor), `m·L²` with `L` the larger of `|com|` and `length`,
/// the link's size (the loader passes the distance to its farthest child joint, or the arm's
/// longest link for a last link). A body of mass `m` and size `L` has moments of order
/// `m·L²/12 … m·L²/2`, so the floor stays the same small fraction of what a real link of that
/// size would have; with `m·|com|²` alone a point mass at its own origin would get no floor at
/// all and a singular `M(q)`.
pub fn check(
    mass: f64,
    com: &Vector3<f64>,
    inertia: &Matrix3<f64>,
    policy: &InertiaPolicy,
    length: f64,
) -> Result<Option<Repair>, TensorError> {
    let (old, axes) = principal(inertia);
    let largest = old[2].abs();
    // Round-off of the decomposition, relative to the largest moment.
    let tolerance = 1e-9 * largest;
    let negative = old[0] < -tolerance;
    let triangle = old[0] + old[1] < old[2] - tolerance;
    let mut new = old;
    if negative || triangle {
        let why = if negative {
            "is not positive semi-definite"
        } else {
            "breaks the triangle inequality of the principal moments (I1 + I2 >= I3)"
        };
        if policy.repair != InertiaRepair::All {
            return Err(TensorError {
                problem: format!("inertia {why}: principal moments {} kg·m²", moments(&old)),
                advice: "fix the URDF, or set plant.inertia_repair = \"all\"".to_string(),
            });
        }
        new = new.map(|v| v.max(0.0));
        let deficit = new[2] - new[0] - new[1];
        if deficit > 0.0 {
            new[0] += deficit / 2.0;
            new[1] += deficit / 2.0;
        }
    }
    let point = new[2] <= 0.0;
    let size = com.norm().max(length);
    let scale = if point { mass * size * size } else { new[2] };
    let floor = policy.floor * scale;
    if new[0] < floor {
        if policy.repair == InertiaRepair::Off {
            return Err(TensorError {
                problem: format!(
                    "inertia is degenerate: principal moments {} kg·m², the smallest below the floor {floor:e} that keeps the simulation stable",
                    moments(&old)
                ),
                advice: "set plant.inertia_repair = \"degenerate\"".to_string(),
            });
        }
        new = new.map(|v| v.max(floor));
    }
    if new == old {
        return Ok(None);
    }
    let repaired = axes * Matrix3::from_diagonal(&new) * axes.transpose();
    let why = if point {
        format!(
            " (a point mass: the floor is {:e}·m·L², L = {size} m the farthest of its COM and child joints, or the arm's longest link)",
            policy.floor
        )
    } else {
        String::new()
    };
    Ok(Some(Repair {
        inertia: repaired,
        message: format!(
            "inertia principal moments {} kg·m² raised to {}{why}",
            moments(&old),
            moments(&new)
        ),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_legal_tensor_is_kept_as_it_is() {
        let i = Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 2.5));
        assert_eq!(
            check(1.0, &Vector3::zeros(), &i, &InertiaPolicy::default(), 1.0),
            Ok(None)
        );
    }

    #[test]
    fn a_rod_gets_the_floor_on_its_axis_only() {
        let i = Matrix3::from_diagonal(&Vector3::new(0.1, 0.1, 0.0));
        let r = check(1.0, &Vector3::zeros(), &i, &InertiaPolicy::default(), 1.0)
            .unwrap()
            .unwrap();
        assert!((r.inertia[(2, 2)] - 0.1 * DEFAULT_INERTIA_FLOOR).abs() < 1e-18);
        assert!((r.inertia[(0, 0)] - 0.1).abs() < 1e-15);
    }

    #[test]
    fn impossible_tensors_are_errors_unless_repair_is_all() {
        let i = Matrix3::from_diagonal(&Vector3::new(0.1, 0.1, 0.5));
        let com = Vector3::zeros();
        assert!(check(1.0, &com, &i, &InertiaPolicy::default(), 1.0).is_err());
        let all = InertiaPolicy {
            repair: InertiaRepair::All,
            ..InertiaPolicy::default()
        };
        let r = check(1.0, &com, &i, &all, 1.0).unwrap().unwrap();
        let (m, _) = principal(&r.inertia);
        assert!(m[0] + m[1] >= m[2] - 1e-12, "{m}");
        let negative = Matrix3::from_diagonal(&Vector3::new(-0.48, 1.0, 1.0));
        assert!(check(1.0, &com, &negative, &InertiaPolicy::default(), 1.0)
            .unwrap_err()
            .to_string()
            .contains("positive semi-definite"));
    }

    #[test]
    fn a_point_mass_at_its_origin_gets_a_floor_from_its_size() {
        let zero = Matrix3::zeros();
        let r = check(
            2.0,
            &Vector3::zeros(),
            &zero,
            &InertiaPolicy::default(),
            0.3,
        )
        .unwrap()
        .unwrap();
        let floor = DEFAULT_INERTIA_FLOOR * 2.0 * 0.09;
        assert!((r.inertia - Matrix3::identity() * floor).amax() < 1e-12 * floor);
        assert!(r.message.contains("point mass"), "{}", r.message);
        // Off the origin, the larger of |c| and the size.
        let c = Vector3::new(0.5, 0.0, 0.0);
        let r = check(2.0, &c, &zero, &InertiaPolicy::default(), 0.3)
            .unwrap()
            .unwrap();
        assert!((r.inertia[(0, 0)] - DEFAULT_INERTIA_FLOOR * 2.0 * 0.25).abs() < 1e-18);
    }

    #[test]
    fn repair_off_makes_a_degenerate_tensor_an_error() {
        let i = Matrix3::from_diagonal(&Vector3::new(0.1, 0.1, 0.0));
        let off = InertiaPolicy {
            repair: InertiaRepair::Off,
            ..InertiaPolicy::default()
        };
        assert!(check(1.0, &Vector3::zeros(), &i, &off, 1.0).is_err());
    }
}
