//! The joint-space mass matrix Rapier steps with (assembled by the composite-rigid-body
//! algorithm of the patched rapier3d-f64, `crates/vendor/rapier3d-f64/PATCH.md`) against the
//! model's own recursive Newton–Euler `M(q)`, at random configurations of the Panda and the UR5,
//! with a mass scale and a payload.
//!
//! Rapier's `M` is read through what it does with it: at rest, one solver iteration and ideal
//! joints, its free acceleration is `M⁻¹(τ − g)`, so unit torques on top of `g` give the columns
//! `x_i = M_rapier⁻¹·e_i`. With `M_rapier = M + E`, `M·x_i − e_i = −E·x_i`: its size against
//! `‖M‖·‖x_i‖` is the relative error of Rapier's `M` (a backward error, free of the conditioning
//! of the light wrist links).

use std::path::Path;

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Vector3};
use tddob_model::{self as robot, Inertial, LoadOptions, RobotModel};
use tddob_sim::{Arm, ArmOptions};

/// Relative error of Rapier's `M` allowed: f64 round-off of a sum over ~10 links, with margin.
const TOLERANCE: f64 = 1e-12;

fn model(relative: &str) -> RobotModel {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots/example-robot-data/robots")
        .join(relative);
    // The Panda's fingers are a mimic pair: the loader holds them (7 DOFs).
    robot::load(&urdf, &LoadOptions::default()).expect("robot loads")
}

/// Two bodies rigidly joined, about their common centre of mass (parallel-axis theorem).
fn combine(a: &Inertial, b: &Inertial) -> Inertial {
    let mass = a.mass + b.mass;
    let com = (a.com * a.mass + b.com * b.mass) / mass;
    let about_com = |i: &Inertial| {
        let d = i.com - com;
        i.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
    };
    Inertial {
        mass,
        com,
        inertia: about_com(a) + about_com(b),
    }
}

/// A small deterministic generator (SplitMix64), uniform in [lo, hi).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        lo + (hi - lo) * (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A random configuration inside the joint limits (a margin off them, so no limit acts).
fn configuration(model: &RobotModel, random: &mut Uniform) -> Vec<f64> {
    model
        .dofs()
        .map(|j| match j.limits {
            Some([lo, hi]) if lo.is_finite() && hi.is_finite() => {
                let margin = 0.05 * (hi - lo);
                random.next(lo + margin, hi - margin)
            }
            _ => random.next(-3.0, 3.0),
        })
        .collect()
}

/// Rapier's free acceleration at rest at `q` under `tau`.
fn free_acceleration(arm: &mut Arm, q: &[f64], tau: &DVector<f64>) -> DVector<f64> {
    arm.set_state(q, &vec![0.0; q.len()]);
    arm.advance(tau.as_slice(), arm.options.dt)
        .expect("one physics step");
    DVector::from_vec(arm.free_acceleration())
}

/// `M_rapier⁻¹` at rest at `q`, a column per unit torque on top of the holding torque.
fn rapier_inverse_mass(arm: &mut Arm, q: &[f64]) -> DMatrix<f64> {
    arm.set_state(q, &vec![0.0; q.len()]);
    let hold = arm.gravity_torque();
    let held = free_acceleration(arm, q, &hold);
    let mut inverse = DMatrix::zeros(q.len(), q.len());
    for i in 0..q.len() {
        let mut tau = hold.clone();
        tau[i] += 1.0;
        inverse.set_column(i, &(free_acceleration(arm, q, &tau) - &held));
    }
    inverse
}

/// The largest relative backward error of Rapier's `M` against `m` over the unit torques.
fn backward_error(m: &DMatrix<f64>, inverse: &DMatrix<f64>) -> f64 {
    let residual = m * inverse - DMatrix::identity(m.nrows(), m.ncols());
    (0..m.ncols())
        .map(|i| residual.column(i).norm() / (m.norm() * inverse.column(i).norm()))
        .fold(0.0, f64::max)
}

/// The largest relative error of Rapier's `M` of `arm` against `model`'s RNEA with the link
/// inertials `inertial`, over ten random configurations.
fn largest_error(
    model: &RobotModel,
    arm: &mut Arm,
    inertial: impl Fn(usize) -> Option<Inertial>,
    seed: u64,
) -> f64 {
    let mut random = Uniform(seed);
    let mut largest: f64 = 0.0;
    for _ in 0..10 {
        let q = configuration(model, &mut random);
        let m = model.mass_matrix_with(&q, &inertial);
        let inverse = rapier_inverse_mass(arm, &q);
        let error = backward_error(&m, &inverse);
        largest = largest.max(error);
    }
    largest
}

fn options() -> ArmOptions {
    ArmOptions {
        solver_iterations: 1,
        ideal_joints: true,
        colliders: false,
        ..ArmOptions::default()
    }
}

#[test]
fn rapier_mass_matrix_equals_the_rnea_one_on_the_panda_and_the_ur5() {
    for (name, urdf, seed) in [
        ("panda", "panda_description/urdf/panda.urdf", 1),
        ("ur5", "ur_description/urdf/ur5_robot.urdf", 2),
    ] {
        let model = model(urdf);
        let mut arm = Arm::new(model.clone(), options()).expect("arm builds");
        let error = largest_error(&model, &mut arm, |l| model.links[l].inertial, seed);
        assert!(
            error < TOLERANCE,
            "{name}: relative error of Rapier's M {error:e}"
        );
    }
}

#[test]
fn rapier_mass_matrix_carries_the_mass_scale_and_a_payload() {
    for (name, urdf, link, seed) in [
        (
            "panda",
            "panda_description/urdf/panda.urdf",
            "panda_hand",
            3,
        ),
        (
            "ur5",
            "ur_description/urdf/ur5_robot.urdf",
            "wrist_3_link",
            4,
        ),
    ] {
        let model = model(urdf);
        let scale = 1.3;
        let payload = Inertial {
            mass: 2.0,
            com: Vector3::new(0.03, -0.02, 0.1),
            inertia: Matrix3::new(4e-3, 1e-4, 0.0, 1e-4, 3e-3, -2e-4, 0.0, -2e-4, 2e-3),
        };
        let carrier = model.link_index(link).expect("payload link");
        // Off the world origin and turned: Rapier works in world coordinates, the RNEA in the
        // root frame.
        let base_pose = Isometry3::new(Vector3::new(0.4, -1.2, 0.8), Vector3::new(0.3, -0.2, 1.1));
        let mut arm = Arm::new(
            model.clone(),
            ArmOptions {
                mass_scale: scale,
                base_pose,
                ..options()
            },
        )
        .expect("arm builds");
        arm.set_payload(carrier, Some(payload));
        let scaled = |l: usize| {
            model.links[l].inertial.map(|i| Inertial {
                mass: i.mass * scale,
                inertia: i.inertia * scale,
                ..i
            })
        };
        let simulated = |l: usize| match (scaled(l), l == carrier) {
            (Some(own), true) => Some(combine(&own, &payload)),
            (None, true) => Some(payload),
            (own, false) => own,
        };
        let error = largest_error(&model, &mut arm, simulated, seed);
        assert!(
            error < TOLERANCE,
            "{name}: relative error of Rapier's M {error:e}"
        );
        // The check sees both: without the payload, or without the scale, M is far off.
        let without_payload = largest_error(&model, &mut arm, scaled, seed);
        let without_scale = largest_error(
            &model,
            &mut arm,
            |l| match (model.links[l].inertial, l == carrier) {
                (Some(own), true) => Some(combine(&own, &payload)),
                (own, _) => own,
            },
            seed,
        );
        assert!(
            without_payload > 1e-3 && without_scale > 1e-2,
            "{name}: {without_payload:e} {without_scale:e}"
        );
    }
}
