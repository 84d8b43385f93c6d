//! µs per physics step of the Panda (dt = 1 ms), with and without colliders, and the cost of
//! the joint-space layer (torque pairs, force reset, reading q, q̇) over the bare Rapier step.
//! Run: `cargo bench -p tddob-sim --bench arm`.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use tddob_model::{self as robot, LoadOptions};
use tddob_sim::{Arm, ArmOptions, JointState, Plant};

fn panda(colliders: bool) -> Arm {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../robots/example-robot-data/robots/panda_description/urdf/panda.urdf");
    let locked = BTreeMap::from([
        ("panda_finger_joint1".to_string(), 0.02),
        ("panda_finger_joint2".to_string(), 0.02),
    ]);
    let model = robot::load(
        &urdf,
        &LoadOptions {
            locked,
            ..LoadOptions::default()
        },
    )
    .expect("panda loads");
    let mut arm = Arm::new(
        model,
        ArmOptions {
            colliders,
            ..ArmOptions::default()
        },
    )
    .expect("panda builds");
    arm.set_state(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], &[0.0; 7]);
    arm
}

fn steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("panda_step");
    for colliders in [false, true] {
        let mut arm = panda(colliders);
        let hold = arm.gravity_torque().as_slice().to_vec();
        let mut states = vec![JointState::default(); 7];
        let name = if colliders {
            "joint_space/colliders"
        } else {
            "joint_space/no_colliders"
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                arm.step(black_box(&hold), 1e-3).expect("step");
                arm.read(&mut states);
                black_box(&states);
            })
        });
        let mut bare = panda(colliders);
        let name = if colliders {
            "bare_rapier/colliders"
        } else {
            "bare_rapier/no_colliders"
        };
        group.bench_function(name, |b| b.iter(|| bare.bare_step()));
    }
    group.finish();
}

criterion_group!(benches, steps);
criterion_main!(benches);
