//! Rapier integrates joint damping implicitly, so its free acceleration is that of
//! `M + dt·D`, not of `M` (what `tddob inspect` reports as `free_acceleration`).

use std::path::Path;

use nalgebra::{DMatrix, DVector, Vector3};
use tddob_model::{self as robot, LoadOptions};
use tddob_sim::{Arm, ArmOptions};

#[test]
fn the_free_acceleration_carries_the_implicit_joint_damping() {
    let urdf =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/planar_2link/planar_2link.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap();
    // Both joints get D = 5 N·m·s/rad.
    let damped = text.replace("</joint>", "<dynamics damping=\"5.0\"/></joint>");
    let dir = std::env::temp_dir().join(format!("tddob-damping-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("planar_2link.urdf");
    std::fs::write(&path, damped).unwrap();
    let model = robot::load(&path, &LoadOptions::default()).expect("loads");
    let dt = 1e-2;
    let mut arm = Arm::new(
        model.clone(),
        ArmOptions {
            dt,
            colliders: false,
            ..ArmOptions::default()
        },
    )
    .expect("builds");
    let q = [0.4, -0.7];
    arm.set_state(&q, &[0.0, 0.0]);
    arm.advance(&[0.0, 0.0], dt).unwrap();
    let free = DVector::from_vec(arm.free_acceleration());
    // At rest: a = (M + dt·D)⁻¹(−g) with the implicit damping, M⁻¹(−g) without.
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    let g = DVector::from_vec(model.inverse_dynamics(&q, &[0.0; 2], &[0.0; 2], &gravity));
    let m = model.mass_matrix_with(&q, |l| model.links[l].inertial);
    let d = DMatrix::identity(2, 2) * 5.0;
    let implicit = (&m + d * dt).lu().solve(&(-&g)).unwrap();
    let explicit = m.lu().solve(&(-&g)).unwrap();
    let off = |a: &DVector<f64>| (&free - a).norm() / a.norm();
    assert!(off(&implicit) < 1e-6, "{free} vs {implicit}");
    assert!(
        off(&explicit) > 1e-2,
        "the damping term is visible: {free} vs {explicit}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
