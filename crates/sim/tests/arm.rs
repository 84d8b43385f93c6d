//! The Rapier arm against closed-form dynamics, and the URDF loader's handling of real and
//! broken robots.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Rotation3, Vector2, Vector3};
use tddob_model::{self as robot, LoadOptions, RobotError};
use tddob_sim::{Arm, ArmOptions, Plant};

fn robots() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots")
}

fn load(relative: &str) -> tddob_model::RobotModel {
    robot::load(&robots().join(relative), &LoadOptions::default()).expect("robot loads")
}

/// The Panda with its fingers locked half open (the second finger is a `<mimic>` joint).
fn panda() -> tddob_model::RobotModel {
    let locked = BTreeMap::from([
        ("panda_finger_joint1".to_string(), 0.02),
        ("panda_finger_joint2".to_string(), 0.02),
    ]);
    let urdf = robots().join("example-robot-data/robots/panda_description/urdf/panda.urdf");
    robot::load(
        &urdf,
        &LoadOptions {
            locked,
            ..LoadOptions::default()
        },
    )
    .expect("panda loads")
}

/// Options for dynamics checks: one substep (so the free acceleration is that of the state
/// set), ideal joints, no colliders.
fn exact_options() -> ArmOptions {
    ArmOptions {
        solver_iterations: 1,
        ideal_joints: true,
        colliders: false,
        ..ArmOptions::default()
    }
}

// The 2-link planar arm of robots/planar_2link: rods turning about +y, gravity along −z.
const G: f64 = 9.81;
const M1: f64 = 2.0;
const M2: f64 = 1.0;
const L1: f64 = 0.5;
const LC1: f64 = 0.25;
const LC2: f64 = 0.2;
const I1: f64 = 2.0 * 0.25 / 12.0;
const I2: f64 = 1.0 * 0.16 / 12.0;

/// Closed-form joint-space mass matrix of the planar arm.
fn planar_mass(q: &[f64]) -> Matrix2<f64> {
    let c2 = q[1].cos();
    let m11 = M1 * LC1 * LC1 + I1 + M2 * (L1 * L1 + LC2 * LC2 + 2.0 * L1 * LC2 * c2) + I2;
    let m12 = M2 * (LC2 * LC2 + L1 * LC2 * c2) + I2;
    let m22 = M2 * LC2 * LC2 + I2;
    Matrix2::new(m11, m12, m12, m22)
}

/// Closed-form holding torque: a rotation +q about +y lowers the link (x → −z).
fn planar_gravity(q: &[f64]) -> Vector2<f64> {
    let (c1, c12) = (q[0].cos(), (q[0] + q[1]).cos());
    Vector2::new(
        -G * ((M1 * LC1 + M2 * L1) * c1 + M2 * LC2 * c12),
        -G * M2 * LC2 * c12,
    )
}

/// Deterministic configurations spread over the joint range.
fn configurations(n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let x = i as f64 * 0.618_033_988_75;
            [
                3.0 * (2.0 * x.fract() - 1.0),
                3.0 * (2.0 * (1.7 * x).fract() - 1.0),
            ]
        })
        .collect()
}

fn relative(a: &[f64], b: &[f64]) -> f64 {
    let diff: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt();
    let norm: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    diff / norm.max(1e-300)
}

/// Steps once at (q, 0) with `tau` and returns Rapier's free acceleration.
fn free_acceleration(arm: &mut Arm, q: &[f64], tau: &[f64]) -> Vec<f64> {
    arm.set_state(q, &vec![0.0; q.len()]);
    arm.advance(tau, arm.options.dt).unwrap();
    arm.free_acceleration()
}

#[test]
fn planar_arm_mass_matrix_and_gravity_match_the_closed_form() {
    let mut arm = Arm::new(load("planar_2link/planar_2link.urdf"), exact_options()).unwrap();
    for q in configurations(10) {
        arm.set_state(&q, &[0.0, 0.0]);
        let m = arm.mass_matrix();
        let expected = planar_mass(&q);
        for (a, b) in m.iter().zip(expected.iter()) {
            assert!(
                (a - b).abs() < 1e-12 * expected.norm(),
                "M at {q:?}: {m} vs {expected}"
            );
        }
        let g = arm.gravity_torque();
        assert!(
            relative(g.as_slice(), planar_gravity(&q).as_slice()) < 1e-12,
            "g at {q:?}"
        );
    }
}

#[test]
fn planar_arm_accelerations_match_the_closed_form() {
    let mut arm = Arm::new(load("planar_2link/planar_2link.urdf"), exact_options()).unwrap();
    for q in configurations(10) {
        let g = planar_gravity(&q);
        let m_inv = planar_mass(&q).try_inverse().unwrap();
        // Zero torque: M q̈ = −g.
        let expected = -(m_inv * g);
        let a = free_acceleration(&mut arm, &q, &[0.0, 0.0]);
        assert!(
            relative(&a, expected.as_slice()) < 1e-6,
            "free at {q:?}: {a:?} vs {expected}"
        );
        // Gravity compensated: q̈ = 0 to round-off against the free acceleration.
        let a = free_acceleration(&mut arm, &q, g.as_slice());
        let scale = expected.norm();
        assert!(
            a.iter().all(|x| x.abs() < 1e-9 * scale),
            "compensated at {q:?}: {a:?}"
        );
        // One joint torque alone, gravity off in effect: q̈ = M⁻¹(τ − g).
        let tau = Vector2::new(0.0, 3.0);
        let expected = m_inv * (tau - g);
        let a = free_acceleration(&mut arm, &q, tau.as_slice());
        assert!(
            relative(&a, expected.as_slice()) < 1e-6,
            "torque pair at {q:?}"
        );
    }
}

/// Runs the planar arm passively from q0 for `duration` s; returns energies at each step and
/// the velocities.
fn passive_run(options: ArmOptions, q0: [f64; 2], duration: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut arm = Arm::new(load("planar_2link/planar_2link.urdf"), options).unwrap();
    arm.set_state(&q0, &[0.0, 0.0]);
    let steps = (duration / arm.options.dt).round() as usize;
    let mut energy = vec![arm.energy()];
    let mut velocity = vec![arm.velocities()];
    for _ in 0..steps {
        arm.advance(&[0.0, 0.0], arm.options.dt).unwrap();
        energy.push(arm.energy());
        velocity.push(arm.velocities());
    }
    (energy, velocity)
}

#[test]
fn passive_planar_arm_conserves_energy_to_first_order_in_dt() {
    // A small swing (|q| ≤ 0.3 rad about hanging down). Rapier's semi-implicit step loses
    // energy at O(dt): the drift must be small at 1 ms and shrink about tenfold at 0.1 ms.
    let q0 = [std::f64::consts::FRAC_PI_2 - 0.3, 0.2];
    let drift = |dt: f64| {
        let (e, _) = passive_run(
            ArmOptions {
                dt,
                ..exact_options()
            },
            q0,
            2.0,
        );
        let swing = 2.0 * G * 0.3; // ~ the exchanged energy scale, J
        e.iter().map(|v| (v - e[0]).abs()).fold(0.0, f64::max) / swing
    };
    let (coarse, fine) = (drift(1e-3), drift(1e-4));
    assert!(coarse < 1e-2, "relative energy drift {coarse} at dt = 1 ms");
    assert!(
        fine < coarse / 5.0,
        "drift {fine} at 0.1 ms vs {coarse} at 1 ms"
    );
}

/// The planar arm with the given URDF `<dynamics>` on both joints.
fn planar_with_dynamics(damping: f64, friction: f64) -> tddob_model::RobotModel {
    let mut model = load("planar_2link/planar_2link.urdf");
    for j in &mut model.joints {
        j.damping = damping;
        j.friction = friction;
    }
    model
}

#[test]
fn urdf_damping_dissipates_the_energy_b_qdot_squared() {
    // dE/dt = −b·Σq̇²: integrate the right side along the run and compare.
    let b = 0.05;
    let options = ArmOptions {
        dt: 1e-4,
        ideal_joints: false,
        ..exact_options()
    };
    let mut arm = Arm::new(planar_with_dynamics(b, 0.0), options).unwrap();
    arm.set_state(&[0.5, 0.3], &[0.0, 0.0]);
    let e0 = arm.energy();
    let mut dissipated = 0.0;
    for _ in 0..20_000 {
        arm.advance(&[0.0, 0.0], 1e-4).unwrap();
        let v = arm.velocities();
        dissipated += b * v.iter().map(|x| x * x).sum::<f64>() * 1e-4;
    }
    let lost = e0 - arm.energy();
    assert!(lost > 0.0);
    assert!(
        (lost - dissipated).abs() < 0.02 * dissipated,
        "lost {lost} J vs ∫bq̇² = {dissipated} J"
    );
}

#[test]
fn coulomb_friction_above_the_gravity_torque_holds_the_arm() {
    let q = [0.4, -0.3];
    let g = planar_gravity(&q);
    let friction = 1.2 * g.amax();
    // The dry-friction constraints of the two coupled joints are solved iteratively: give
    // the solver the iterations it needs to converge.
    let options = ArmOptions {
        ideal_joints: false,
        solver_iterations: 8,
        ..exact_options()
    };
    let mut arm = Arm::new(planar_with_dynamics(0.0, friction), options).unwrap();
    arm.set_state(&q, &[0.0, 0.0]);
    arm.advance(&[0.0, 0.0], 1.0).unwrap();
    // Rapier's friction constraint is soft: it holds the arm to a slow creep, measured here at
    // about 1e-3 rad/s, a thousandth of the speed the free arm reaches in 0.1 s.
    let creep = arm.velocities().iter().map(|v| v.abs()).fold(0.0, f64::max);
    let mut ideal = Arm::new(planar_with_dynamics(0.0, friction), exact_options()).unwrap();
    ideal.set_state(&q, &[0.0, 0.0]);
    ideal.advance(&[0.0, 0.0], 0.1).unwrap();
    let falling = ideal
        .velocities()
        .iter()
        .map(|v| v.abs())
        .fold(0.0, f64::max);
    assert!(
        creep < 2e-3 && creep < 1e-3 * falling * 2.0,
        "creep {creep} rad/s vs free {falling}"
    );
}

/// A 2-DOF arm with anisotropic inertials, given either plainly or with the tensor expressed in
/// a rotated inertial frame (`rpy`) that describes the same body.
fn anisotropic_urdf(rotated: bool, scale: f64) -> String {
    let rpy = Vector3::new(0.4, -0.7, 1.1);
    let link = |name: &str, mass: f64, diag: [f64; 3]| {
        let d = Matrix3::from_diagonal(&Vector3::from(diag)) * scale;
        let (i, rpy) = if rotated {
            let r = Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z);
            // In the rotated frame the tensor is Rᵀ·D·R, so R·(RᵀDR)·Rᵀ = D in the link frame.
            (r.matrix().transpose() * d * r.matrix(), rpy)
        } else {
            (d, Vector3::zeros())
        };
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0.1 0.02 -0.03" rpy="{} {} {}"/><mass value="{mass}"/>
<inertia ixx="{:e}" ixy="{:e}" ixz="{:e}" iyy="{:e}" iyz="{:e}" izz="{:e}"/></inertial></link>"#,
            rpy.x,
            rpy.y,
            rpy.z,
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)]
        )
    };
    format!(
        r#"<robot name="rpy_test"><link name="base"/>{}{}
<joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.3 0 0" rpy="0.2 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
</robot>"#,
        link("a", 1.3, [0.02, 0.05, 0.065]),
        link("b", 0.7, [0.004, 0.011, 0.007]),
    )
}

fn write_urdf(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("urdf");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn rotated_inertial_frames_give_the_same_accelerations() {
    for (label, scale) in [("ordinary", 1.0), ("tiny like the Panda fingers", 1e-5)] {
        let accelerations = |rotated: bool| {
            let path = write_urdf(
                &format!("rpy_{rotated}_{scale}.urdf"),
                &anisotropic_urdf(rotated, scale),
            );
            let model = robot::load(&path, &LoadOptions::default()).unwrap();
            let mut arm = Arm::new(model, exact_options()).unwrap();
            let q = [0.7, -1.2];
            arm.set_state(&q, &[0.0, 0.0]);
            let tau = [0.3 * scale, -0.2 * scale];
            arm.advance(&tau, 1e-3).unwrap();
            arm.free_acceleration()
        };
        let (plain, rotated) = (accelerations(false), accelerations(true));
        assert!(
            relative(&rotated, &plain) < 1e-9,
            "{label}: {rotated:?} vs {plain:?}"
        );
    }
}

#[test]
fn panda_and_ur5_load_with_all_collision_meshes() {
    let panda = panda();
    let collisions: usize = panda.links.iter().map(|l| l.collisions.len()).sum();
    let in_urdf = std::fs::read_to_string(&panda.source)
        .unwrap()
        .matches("<collision")
        .count();
    assert_eq!(collisions, in_urdf);
    assert_eq!(panda.dof_names().len(), 7);
    let arm = Arm::new(panda, ArmOptions::default()).unwrap();
    assert_eq!(arm.dof_count(), 7);

    let ur5 = load("example-robot-data/robots/ur_description/urdf/ur5_robot.urdf");
    let collisions: usize = ur5.links.iter().map(|l| l.collisions.len()).sum();
    let in_urdf = std::fs::read_to_string(&ur5.source)
        .unwrap()
        .matches("<collision")
        .count();
    assert_eq!(collisions, in_urdf);
    assert_eq!(ur5.dof_names().len(), 6);
    Arm::new(ur5, ArmOptions::default()).unwrap();
}

#[test]
fn panda_mimic_finger_and_its_leader_are_held_without_being_listed() {
    // The default: the follower and its leader are held at the leader's initial position
    // (0 here, the lower limit), and the arm has its 7 joints.
    let panda = robot::load(
        &robots().join("example-robot-data/robots/panda_description/urdf/panda.urdf"),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!(panda.dof_names().len(), 7, "{:?}", panda.dof_names());
    let warning = panda.warnings.iter().find(|w| w.contains("mimic")).unwrap();
    assert!(
        warning.contains("panda_finger_joint2") && warning.contains("panda_finger_joint1"),
        "{warning}"
    );
}

fn load_error(name: &str, text: &str) -> RobotError {
    robot::load(&write_urdf(name, text), &LoadOptions::default()).unwrap_err()
}

const LINK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

#[test]
fn bad_urdfs_give_clear_errors() {
    let missing =
        robot::load(Path::new("no/such/robot.urdf"), &LoadOptions::default()).unwrap_err();
    assert!(
        matches!(missing, RobotError::Io { .. })
            && missing.to_string().contains("no/such/robot.urdf")
    );

    // A missing mesh is an error only when a run needs it: tests/loading.rs.
    let malformed = load_error("malformed.urdf", "<robot name=\"x\"><link name=\"a\">");
    assert!(matches!(malformed, RobotError::Parse { .. }), "{malformed}");

    let cases = [
        (
            "massless.urdf",
            r#"<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#.to_string(),
            "carries no mass (nor any link after it): a torque there would accelerate nothing; hold it locked: j = 0.0",
        ),
        (
            "loop.urdf",
            format!(r#"<robot name="x"><link name="a">{LINK}</link><link name="b">{LINK}</link>
<joint name="ab" type="continuous"><parent link="a"/><child link="b"/></joint>
<joint name="ba" type="continuous"><parent link="b"/><child link="a"/></joint></robot>"#),
            "loop",
        ),
        (
            "floating.urdf",
            format!(r#"<robot name="x"><link name="world"/><link name="a">{LINK}</link>
<joint name="free" type="floating"><parent link="world"/><child link="a"/></joint></robot>"#),
            "floating",
        ),
        (
            "unknown_link.urdf",
            format!(r#"<robot name="x"><link name="a">{LINK}</link>
<joint name="j" type="continuous"><parent link="a"/><child link="ghost"/></joint></robot>"#),
            "unknown link `ghost`",
        ),
    ];
    for (name, text, expected) in cases {
        let e = load_error(name, &text);
        let message = e.to_string();
        assert!(
            message.contains(name) && message.contains(expected),
            "{name}: {message}"
        );
    }
}

#[test]
fn paper_plant_on_rapier_follows_the_linear_plant() {
    // m q̈ + b q̇ + k q = τ with the spring and damper of the scene; Rapier's first-order
    // integrator makes the gap O(dt): compare the free response with the analytic solution.
    let (m, b, k) = (1.0, 2.0, 10.0);
    let exact = |t: f64| (-t).exp() * ((3.0 * t).cos() + (3.0 * t).sin() / 3.0);
    let gap = |dt: f64| {
        let mut arm = Arm::new(
            load("paper_plant/paper_plant.urdf"),
            ArmOptions {
                dt,
                ..exact_options()
            },
        )
        .unwrap();
        arm.set_linear_plant(0, m, b, k).unwrap();
        arm.set_state(&[1.0], &[0.0]);
        let mut worst: f64 = 0.0;
        for i in 1..=(2.0 / dt).round() as usize {
            arm.advance(&[0.0], dt).unwrap();
            worst = worst.max((arm.positions()[0] - exact(i as f64 * dt)).abs());
        }
        worst
    };
    let (coarse, fine) = (gap(1e-3), gap(1e-4));
    assert!(coarse < 5e-3, "gap {coarse} at dt = 1 ms");
    assert!(
        fine < coarse / 5.0,
        "gap {fine} at 0.1 ms vs {coarse} at 1 ms"
    );
}

#[test]
fn reading_and_stepping_through_the_plant_interface_holds_the_torque() {
    // Gravity-compensating torque held through Plant::step keeps the planar arm still.
    let mut arm = Arm::new(load("planar_2link/planar_2link.urdf"), exact_options()).unwrap();
    let q = [0.3, 0.5];
    arm.set_state(&q, &[0.0, 0.0]);
    let g: DVector<f64> = arm.gravity_torque();
    arm.step(g.as_slice(), 0.01).unwrap();
    let mut s = vec![tddob_sim::JointState::default(); 2];
    arm.read(&mut s);
    assert!(s.iter().all(|j| j.velocity.abs() < 1e-9), "{s:?}");
    assert_eq!(arm.joint_names(), ["shoulder", "elbow"]);
    let _: DMatrix<f64> = arm.mass_matrix();
    let err = arm.step(&[0.0, 0.0], 0.0105).unwrap_err();
    assert!(err.to_string().contains("control_period"), "{err}");
}

#[test]
fn payload_adds_its_gravity_torque_and_reports_it_as_external() {
    // A 1.5 kg point mass at the planar arm's tip (0.4 m along link 2):
    // Δg = −g·m_p·[L1·c1 + L2·c12, L2·c12].
    let mut arm = Arm::new(load("planar_2link/planar_2link.urdf"), exact_options()).unwrap();
    let link2 = arm.model.link_index("link2").unwrap();
    let q = [0.4, -0.9];
    arm.set_state(&q, &[0.0, 0.0]);
    let before = arm.gravity_torque();
    let payload = tddob_model::Inertial {
        mass: 1.5,
        com: Vector3::new(0.4, 0.0, 0.0),
        inertia: Matrix3::zeros(),
    };
    arm.set_payload(link2, Some(payload));
    arm.set_state(&q, &[0.0, 0.0]);
    let (c1, c12) = (q[0].cos(), (q[0] + q[1]).cos());
    let expected = Vector2::new(-G * 1.5 * (L1 * c1 + 0.4 * c12), -G * 1.5 * 0.4 * c12);
    let added = arm.gravity_torque() - &before;
    assert!(
        relative(added.as_slice(), expected.as_slice()) < 1e-9,
        "{added} vs {expected}"
    );
    // The payload's gravity is the external torque the arm reports (with the opposite sign:
    // it acts on the joints, g is what holds them).
    let external = arm.external_torque();
    assert!(
        relative(&external, (-expected).as_slice()) < 1e-9,
        "{external:?}"
    );
    // Holding with the new g(q) keeps the loaded arm still.
    let hold = arm.gravity_torque();
    let a = free_acceleration(&mut arm, &q, hold.as_slice());
    assert!(a.iter().all(|x| x.abs() < 1e-9), "{a:?}");
    // Detached, the arm is as before.
    arm.set_payload(link2, None);
    arm.set_state(&q, &[0.0, 0.0]);
    assert!(relative(arm.gravity_torque().as_slice(), before.as_slice()) < 1e-12);
}

#[test]
fn arm_resting_on_an_obstacle_is_held_by_the_contact_torque() {
    // The planar arm with its elbow locked straight, lying on a frictionless box: at rest the
    // contact torque Jᵀ·F equals the gravity torque g(q).
    let model = robot::load(
        &robots().join("planar_2link/planar_2link.urdf"),
        &LoadOptions {
            locked: BTreeMap::from([("elbow".to_string(), 0.0)]),
            ..LoadOptions::default()
        },
    )
    .unwrap();
    let options = ArmOptions {
        solver_iterations: 4,
        colliders: true,
        ..exact_options()
    };
    let mut arm = Arm::new(model, options).unwrap();
    arm.add_obstacle(&tddob_sim::Obstacle {
        shape: tddob_sim::ObstacleShape::Box {
            half_extents: Vector3::new(0.15, 0.2, 0.05),
        },
        pose: nalgebra::Isometry3::translation(0.75, 0.0, -0.2),
        friction: 0.0,
    });
    // Let it fall on the box, with a damping torque to settle.
    for _ in 0..3000 {
        let v = arm.velocities()[0];
        arm.advance(&[-2.0 * v], 1e-3).unwrap();
    }
    let v = arm.velocities()[0];
    assert!(v.abs() < 1e-4, "still moving at {v} rad/s");
    let g = arm.gravity_torque()[0];
    let contact = arm.external_torque()[0];
    assert!(arm.contact_force() > 1.0, "no contact");
    assert!(
        (contact - g).abs() < 0.01 * g.abs(),
        "contact torque {contact} vs g(q) {g}"
    );
}

#[test]
fn mass_scale_scales_the_mass_matrix_and_gravity() {
    let q = [0.2, 1.1];
    let at = |scale: f64| {
        let mut arm = Arm::new(
            load("planar_2link/planar_2link.urdf"),
            ArmOptions {
                mass_scale: scale,
                ..exact_options()
            },
        )
        .unwrap();
        arm.set_state(&q, &[0.0, 0.0]);
        (arm.mass_matrix(), arm.gravity_torque())
    };
    let ((m1, g1), (m2, g2)) = (at(1.0), at(1.3));
    assert!((m2 - m1 * 1.3).norm() < 1e-12 && (g2 - g1 * 1.3).norm() < 1e-12);
}

#[test]
fn panda_held_by_its_gravity_torque_stays_still_with_colliders_on() {
    // Links fixed to each other through empty links (link7 – link8 – hand) must not collide:
    // a self-contact there once kicked the arm with 760 N on the first step.
    let panda = panda();
    let mut arm = Arm::new(
        panda,
        ArmOptions {
            ideal_joints: true,
            ..ArmOptions::default()
        },
    )
    .unwrap();
    arm.set_state(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], &[0.0; 7]);
    for _ in 0..100 {
        let g = arm.gravity_torque();
        arm.advance(g.as_slice(), 1e-3).unwrap();
    }
    assert_eq!(arm.contact_force(), 0.0);
    let v = arm.velocities().iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(v < 1e-9, "held arm moves at {v} rad/s");
}

#[test]
fn wrench_pulse_acts_as_j_transpose_f_while_it_lasts() {
    // An upward 5 N force on link 2's COM: τ = J_vᵀ·F = 5·[−(L1·c1 + LC2·c12), −LC2·c12]
    // (a rotation +q about +y lowers the link), reported as external and felt by the dynamics.
    let mut arm = Arm::new(load("planar_2link/planar_2link.urdf"), exact_options()).unwrap();
    let link2 = arm.model.link_index("link2").unwrap();
    arm.add_wrench(tddob_sim::WrenchPulse {
        link: link2,
        force: Vector3::new(0.0, 0.0, 5.0),
        torque: Vector3::zeros(),
        start: 0.0,
        end: 0.05,
    });
    let q = [0.3, 0.4];
    arm.set_state(&q, &[0.0, 0.0]);
    let (c1, c12) = (q[0].cos(), (q[0] + q[1]).cos());
    let expected = Vector2::new(-5.0 * (L1 * c1 + LC2 * c12), -5.0 * LC2 * c12);
    assert!(relative(&arm.external_torque(), expected.as_slice()) < 1e-9);
    let g = planar_gravity(&q);
    let a = free_acceleration(&mut arm, &q, &[0.0, 0.0]);
    let predicted = planar_mass(&q).try_inverse().unwrap() * (expected - g);
    assert!(
        relative(&a, predicted.as_slice()) < 1e-6,
        "{a:?} vs {predicted}"
    );
    // After the pulse the arm feels gravity alone.
    arm.advance(&[0.0, 0.0], 0.1).unwrap();
    assert!(arm.external_torque().iter().all(|t| *t == 0.0));
}

#[test]
fn inverse_dynamics_is_the_closed_form_of_the_two_link_arm_with_coriolis() {
    // τ = M(q)q̈ + C(q,q̇)q̇ + g(q) with h = m2·l1·lc2·sin q2 and C q̇ = [−h(2q̇1q̇2 + q̇2²), h q̇1²].
    let model = robot::load(
        &robots().join("planar_2link/planar_2link.urdf"),
        &LoadOptions::default(),
    )
    .unwrap();
    let g = Vector3::new(0.0, 0.0, -G);
    for (i, q) in configurations(12).iter().enumerate() {
        let qd = [1.2 - 0.3 * i as f64, -0.4 + 0.2 * i as f64];
        let qdd = [0.5, 2.0 - 0.4 * i as f64];
        let h = M2 * L1 * LC2 * q[1].sin();
        let coriolis = Vector2::new(
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        );
        let expected = planar_mass(q) * Vector2::from(qdd) + coriolis + planar_gravity(q);
        let tau = model.inverse_dynamics(q, &qd, &qdd, &g);
        for k in 0..2 {
            assert!(
                (tau[k] - expected[k]).abs() < 1e-12 * expected.amax().max(1.0),
                "q {q:?}: {tau:?} vs {expected:?}"
            );
        }
    }
}

#[test]
fn inverse_dynamics_agrees_with_the_jacobian_m_and_g_and_conserves_energy_on_the_panda() {
    let mut arm = Arm::new(panda(), exact_options()).unwrap();
    let n = arm.dof_count();
    let q: Vec<f64> = (0..n).map(|i| 0.3 - 0.17 * i as f64).collect();
    let zero = vec![0.0; n];
    arm.set_state(&q, &zero);
    let (m, g) = arm.nominal_dynamics();
    let gravity = arm.nominal_inverse_dynamics(&zero, &zero);
    for k in 0..n {
        assert!(
            (gravity[k] - g[k]).abs() < 1e-12 * g.amax().max(1.0),
            "g {k}"
        );
        let mut unit = zero.clone();
        unit[k] = 1.0;
        let column = arm.nominal_inverse_dynamics(&zero, &unit);
        for r in 0..n {
            assert!(
                (column[r] - gravity[r] - m[(r, k)]).abs() < 1e-12,
                "M[{r},{k}]"
            );
        }
    }
    // q̇ᵀ(Ṁ − 2C)q̇ = 0: the velocity terms do exactly the work ½ q̇ᵀṀq̇.
    let qd: Vec<f64> = (0..n).map(|i| 0.4 + 0.1 * i as f64).collect();
    let with_velocity = arm.nominal_inverse_dynamics(&qd, &zero);
    let work: f64 = qd
        .iter()
        .zip(with_velocity.iter().zip(&gravity))
        .map(|(v, (a, b))| v * (a - b))
        .sum();
    let h = 1e-6;
    let mut mass_at = |sign: f64| {
        let shifted: Vec<f64> = q.iter().zip(&qd).map(|(a, v)| a + sign * h * v).collect();
        arm.set_state(&shifted, &zero);
        arm.nominal_dynamics().0
    };
    let m_dot = (mass_at(1.0) - mass_at(-1.0)) / (2.0 * h);
    let v = DVector::from_vec(qd.clone());
    let half = 0.5 * (v.transpose() * m_dot * &v)[(0, 0)];
    assert!(
        (work - half).abs() < 1e-6 * half.abs().max(1.0),
        "{work} vs {half}"
    );
}

/// The Panda held by a joint PD plus gravity compensation with its fingertips pushed into a
/// table of friction coefficient `friction`, and `twist` N·m on the vertical joint 1. Returns
/// `(τ_ext, g(q) − τ, contact force)` once at rest.
fn panda_pressing_with_a_twist(friction: f64, twist: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let mut arm = Arm::new(
        panda(),
        ArmOptions {
            ideal_joints: true,
            ..ArmOptions::default()
        },
    )
    .unwrap();
    // The table top at z = 0.45 m, 3 cm below the fingertips at the start (as panda-press).
    arm.add_obstacle(&tddob_sim::Obstacle {
        shape: tddob_sim::ObstacleShape::Box {
            half_extents: Vector3::new(0.25, 0.25, 0.05),
        },
        pose: nalgebra::Isometry3::translation(0.45, 0.0, 0.40),
        friction,
    });
    let start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let mut target = start;
    target[1] = -0.585; // "through" the table: the PD pushes the fingertips down
    arm.set_state(&start, &[0.0; 7]);
    let mut tau = vec![0.0; 7];
    for _ in 0..4000 {
        let (q, v, g) = (arm.positions(), arm.velocities(), arm.gravity_torque());
        for i in 0..7 {
            tau[i] = 100.0 * (target[i] - q[i]) - 10.0 * v[i] + g[i];
        }
        // Joint 1 is not held by its PD: only the twist and a damping act on it.
        tau[0] = twist - 10.0 * v[0] + g[0];
        arm.advance(&tau, 1e-3).unwrap();
    }
    let v = arm.velocities().iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(v < 1e-3, "still moving at {v} rad/s");
    let g = arm.gravity_torque();
    let balance = (0..7).map(|i| g[i] - tau[i]).collect();
    (arm.external_torque(), balance, arm.contact_force())
}

#[test]
fn contact_torque_includes_friction_and_balances_the_arm_at_rest() {
    // At rest M q̈ + C q̇ = 0, so the contact holds exactly τ_ext = g(q) − τ. A vertical joint 1
    // feels nothing of a vertical normal force: only friction holds the 1 N·m twist (the
    // contact, ~11 N at ~0.36 m with μ = min(1, 0.5 of the arm's colliders), holds up to ~2 N·m;
    // a 3 N·m twist slides at the speed where 10·q̇ takes up the rest).
    for friction in [0.0, 1.0] {
        let twist = if friction > 0.0 { 1.0 } else { 0.0 };
        let (tau_ext, balance, force) = panda_pressing_with_a_twist(friction, twist);
        assert!(force > 5.0, "no contact ({force} N)");
        let scale = balance.iter().map(|t| t.abs()).fold(0.0, f64::max);
        for (i, (t, b)) in tau_ext.iter().zip(&balance).enumerate() {
            assert!(
                (t - b).abs() < 0.01 * scale,
                "friction {friction}, joint {}: τ_ext {t} vs g − τ {b}",
                i + 1
            );
        }
        if friction > 0.0 {
            assert!((tau_ext[0] + twist).abs() < 0.01 * twist, "{}", tau_ext[0]);
        }
    }
}

#[test]
fn coriolis_matrix_and_momentum_terms_are_consistent_on_the_panda() {
    // Four independent facts: C q̇ is the RNEA's velocity term; Ṁ − 2C is skew-symmetric (Ṁ by
    // central differences along q̇); Cᵀq̇ from the matrix equals the one-pass ∂T/∂q, which is
    // also the central difference of T = ½q̇ᵀMq̇; p = M q̇ and g match M and g(q).
    let mut arm = Arm::new(panda(), exact_options()).unwrap();
    let n = arm.dof_count();
    let q: Vec<f64> = (0..n).map(|i| 0.3 - 0.17 * i as f64).collect();
    let qd: Vec<f64> = (0..n).map(|i| 0.4 + 0.1 * i as f64).collect();
    let zero = vec![0.0; n];
    let model = arm.model.clone();
    let c = model.coriolis_matrix(&q, &qd);
    let v = DVector::from_vec(qd.clone());
    arm.set_state(&q, &zero);
    let (m, g) = arm.nominal_dynamics();
    let rnea = DVector::from_vec(arm.nominal_inverse_dynamics(&qd, &zero)) - &g;
    assert!((&c * &v - &rnea).amax() < 1e-12 * rnea.amax(), "C q̇");
    let h = 1e-6;
    let mut mass_at = |q: &[f64]| {
        arm.set_state(q, &zero);
        arm.nominal_dynamics().0
    };
    let along =
        |sign: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, v)| a + sign * h * v).collect() };
    let m_dot = (mass_at(&along(1.0)) - mass_at(&along(-1.0))) / (2.0 * h);
    let n_skew = &m_dot - 2.0 * &c;
    let asymmetry = (&n_skew + n_skew.transpose()).amax();
    assert!(
        asymmetry < 1e-7 * m_dot.amax(),
        "Ṁ − 2C not skew: {asymmetry}"
    );
    arm.set_state(&q, &zero);
    let terms = arm.nominal_momentum_terms(&q, &qd);
    let transpose = c.transpose() * &v;
    for k in 0..n {
        assert!(
            (terms.coriolis_transpose[k] - transpose[k]).abs() < 1e-12 * transpose.amax(),
            "Cᵀq̇ {k}: {} vs {}",
            terms.coriolis_transpose[k],
            transpose[k]
        );
    }
    let p = &m * &v;
    for k in 0..n {
        assert!((terms.momentum[k] - p[k]).abs() < 1e-12 * p.amax(), "p {k}");
        assert!((terms.gravity[k] - g[k]).abs() < 1e-12 * g.amax(), "g {k}");
    }
    let gradient: Vec<f64> = (0..n)
        .map(|k| {
            let mut kinetic = |sign: f64| {
                let mut shifted = q.clone();
                shifted[k] += sign * h;
                arm.set_state(&shifted, &zero);
                0.5 * (v.transpose() * arm.nominal_dynamics().0 * &v)[(0, 0)]
            };
            (kinetic(1.0) - kinetic(-1.0)) / (2.0 * h)
        })
        .collect();
    for (k, (exact, difference)) in terms.coriolis_transpose.iter().zip(&gradient).enumerate() {
        assert!(
            (exact - difference).abs() < 1e-7 * transpose.amax(),
            "∂T/∂q {k}: {exact} vs {difference}"
        );
    }
}
