//! The true external torque of a carried payload: its weight and its inertial reaction,
//! checked against an independent recomputation from the payload's own trajectory.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use tddob_model::{self as robot, Inertial, LoadOptions};
use tddob_sim::{Arm, ArmOptions, Plant};

fn planar_arm(dt: f64) -> Arm {
    let urdf =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/planar_2link/planar_2link.urdf");
    let model = robot::load(&urdf, &LoadOptions::default()).expect("robot loads");
    let options = ArmOptions {
        dt,
        ideal_joints: true,
        colliders: false,
        ..ArmOptions::default()
    };
    Arm::new(model, options).expect("arm builds")
}

#[test]
fn a_payload_at_rest_pushes_with_its_weight_alone() {
    let mut arm = planar_arm(1e-3);
    let link = arm.model.link_index("link2").unwrap();
    let payload = Inertial {
        mass: 2.0,
        com: Vector3::new(0.4, 0.0, 0.0),
        inertia: Matrix3::zeros(),
    };
    arm.set_payload(link, Some(payload));
    // set_state recomputes the kinematics (and the Jacobians) with the payload's COM.
    arm.set_state(&[0.3, -0.5], &[0.0, 0.0]);
    let at = arm.payload_position(link).unwrap();
    let j = arm.point_jacobian(link, &at).unwrap();
    let weight = j.transpose() * (arm.options.gravity * payload.mass);
    let tau = arm.payload_torque();
    for (a, b) in tau.iter().zip(weight.iter()) {
        assert!(
            (a - b).abs() < 1e-12 * (1.0 + b.abs()),
            "{tau:?} vs {weight}"
        );
    }
}

#[test]
fn a_swinging_payload_adds_its_inertial_reaction() {
    // A point mass on the swinging 2-link arm: its external torque is Jᵀm(g − a), a from the
    // second difference of its own world position (the simulator's kinematics, not the
    // model's RNEA). dt = 1e-4 s: the mean acceleration of a step and the second difference
    // agree to O(dt · jerk).
    let dt = 1e-4;
    let mut arm = planar_arm(dt);
    let link = arm.model.link_index("link2").unwrap();
    let mass = 2.0;
    arm.set_payload(
        link,
        Some(Inertial {
            mass,
            com: Vector3::new(0.4, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        }),
    );
    let mut positions = Vec::new();
    let mut largest_reaction: f64 = 0.0;
    for k in 0..1000 {
        let t = k as f64 * dt;
        let torque = [40.0 * (12.0 * t).sin(), 15.0 * (17.0 * t).cos()];
        arm.step(&torque, dt).unwrap();
        positions.push(arm.payload_position(link).unwrap());
        if positions.len() < 3 || k % 10 != 0 {
            continue;
        }
        let n = positions.len();
        let (p0, p1, p2) = (positions[n - 3], positions[n - 2], positions[n - 1]);
        let a = (p2 - 2.0 * p1 + p0) / (dt * dt);
        let at = positions[n - 1];
        let j = arm.point_jacobian(link, &at).unwrap();
        let expected = j.transpose() * ((arm.options.gravity - a) * mass);
        let weight = j.transpose() * (arm.options.gravity * mass);
        let tau = arm.payload_torque();
        let reaction = (&expected - &weight).norm();
        largest_reaction = largest_reaction.max(reaction);
        let error = tau
            .iter()
            .zip(expected.iter())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        // The reaction is larger than the weight here (|a| > g); 1 % of it covers the time
        // offset between the backward step mean and the second difference at this jerk
        // (0.1 s of swing, |q̇| < 3 rad/s).
        assert!(
            error < 0.01 * reaction.max(1.0),
            "t = {t}: {tau:?} vs {expected} (reaction {reaction})"
        );
    }
    assert!(
        largest_reaction > 20.0,
        "the motion is brisk: {largest_reaction} N·m"
    );
}
