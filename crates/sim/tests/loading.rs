//! Loading what ROS tools load, simulated (issue 19, items 1–6): undeclared XML prefixes,
//! `package://` by package name, inertia without mass, point masses at the link origin, missing
//! meshes that a run does not need, and start-up on big mesh sets; and (issue 28) what the
//! loader now lets through builds and runs in Rapier: bolted links with impossible inertias,
//! held planar bases and massless tips. Each fixture is written here or in
//! `crates/model/tests/urdfs`; the loading that needs no simulator is tested in
//! `crates/model/tests`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{DMatrix, Matrix2, Vector3};
use tddob_model::{self as robot, Geometry, LoadOptions, RobotModel};
use tddob_sim::{Arm, ArmOptions};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/urdfs")
        .join(name)
}

fn load(path: &Path) -> RobotModel {
    robot::load(path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// One substep, ideal joints, no colliders, no gravity: the free acceleration is `M⁻¹τ`.
fn exact_options() -> ArmOptions {
    ArmOptions {
        solver_iterations: 1,
        ideal_joints: true,
        colliders: false,
        gravity: Vector3::zeros(),
        ..ArmOptions::default()
    }
}

/// Rapier's free acceleration at rest at `q` under `tau`.
fn rapier_acceleration(arm: &mut Arm, q: &[f64], tau: &[f64]) -> Vec<f64> {
    arm.set_state(q, &vec![0.0; q.len()]);
    arm.advance(tau, arm.options.dt).unwrap();
    arm.free_acceleration()
}

fn relative(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax()
}

/// The 2-link planar arm of robots/planar_2link, the arm several fixtures are built on.
fn planar() -> RobotModel {
    load(&fixture("../../robots/planar_2link/planar_2link.urdf"))
}

/// `M(q)` and `g(q)` of a model at `q` (the model's own RNEA, gravity along −z).
fn model_dynamics(model: &RobotModel, q: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
    let zero = vec![0.0; q.len()];
    let m = model.mass_matrix_with(q, |l| model.links[l].inertial);
    let g = model.inverse_dynamics(q, &zero, &zero, &Vector3::new(0.0, 0.0, -9.81));
    (m, g)
}

// 1. Undeclared XML namespace prefixes.

#[test]
fn drake_annotations_without_xmlns_are_ignored_with_a_warning() {
    let drake = load(&fixture("drake_annotated.urdf"));
    let warning = drake
        .warnings
        .iter()
        .find(|w| w.contains("`drake:`"))
        .unwrap_or_else(|| panic!("{:?}", drake.warnings));
    assert!(
        warning.contains("undeclared") && warning.contains("xmlns:drake"),
        "{warning}"
    );
    // <drake:joint> is not read as a joint, nor <drake:member> as anything.
    assert_eq!(drake.dof_names(), ["shoulder", "elbow"]);
    assert_eq!(drake.links.len(), 3);
    let plain = planar();
    for q in [[0.0, 0.0], [0.7, -1.1]] {
        assert_eq!(model_dynamics(&drake, &q), model_dynamics(&plain, &q));
    }
    Arm::new(drake, ArmOptions::default()).unwrap();
}

// 2. `package://NAME/…` by the ROS package name.

/// The mesh paths of a model, by link.
fn meshes(model: &RobotModel) -> Vec<(String, PathBuf, Option<String>)> {
    model
        .links
        .iter()
        .flat_map(|l| l.visuals.iter().chain(&l.collisions).map(move |s| (l, s)))
        .filter_map(|(l, s)| match &s.geometry {
            Geometry::Mesh { path, missing, .. } => {
                Some((l.name.clone(), path.clone(), missing.clone()))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn package_uris_resolve_by_the_name_in_package_xml() {
    let ws = fixture("ros_ws");
    let mesh = ws.join("src/arm_meshes_v2/meshes/rod.obj");
    let same = |p: &Path| p.canonicalize().unwrap() == mesh.canonicalize().unwrap();
    // From inside the workspace: the URDF's folders are searched (src holds both packages).
    let inside = load(&ws.join("src/arm_description/urdf/arm.urdf"));
    let found = meshes(&inside);
    assert_eq!(found.len(), 2);
    assert!(
        found.iter().all(|(_, p, m)| m.is_none() && same(p)),
        "{found:?}"
    );
    // A copy elsewhere finds it through a package path (the workspace, 2 levels above it).
    let dir = scratch("package_by_name");
    let copy = dir.join("arm.urdf");
    std::fs::copy(ws.join("src/arm_description/urdf/arm.urdf"), &copy).unwrap();
    let with_path = robot::load(
        &copy,
        &LoadOptions {
            package_paths: vec![ws.clone()],
            ..LoadOptions::default()
        },
    )
    .unwrap();
    assert!(meshes(&with_path).iter().all(|(_, p, _)| same(p)));
    // Without it the mesh is missing, and the message lists every folder tried.
    let lost = load(&copy);
    let (_, _, why) = &meshes(&lost)[0];
    let why = why.as_deref().expect("not found");
    assert!(why.contains("no package `arm_meshes`"), "{why}");
    for folder in dir.ancestors() {
        assert!(
            why.contains(&folder.display().to_string()),
            "{folder:?}: {why}"
        );
    }
    let e = Arm::new(lost, ArmOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("link rod collision 0") && e.contains("arm_meshes"),
        "{e}"
    );
    // A package found whose folder lacks the file: its folders are named.
    let text = std::fs::read_to_string(&copy)
        .unwrap()
        .replace("meshes/rod.obj", "meshes/other.obj");
    std::fs::write(&copy, text).unwrap();
    let model = robot::load(
        &copy,
        &LoadOptions {
            package_paths: vec![ws.clone()],
            ..LoadOptions::default()
        },
    )
    .unwrap();
    let (_, _, why) = &meshes(&model)[0];
    let why = why.as_deref().unwrap();
    assert!(
        why.contains("meshes/other.obj") && why.contains("arm_meshes_v2"),
        "{why}"
    );
}

// 3. Zero mass with a non-zero inertia tensor.

#[test]
fn a_massless_link_keeps_its_rotational_inertia_in_the_model_and_in_rapier() {
    let model = load(&fixture("massless_inertia.urdf"));
    let warning = model
        .warnings
        .iter()
        .find(|w| w.contains("link rotor"))
        .unwrap_or_else(|| panic!("{:?}", model.warnings));
    assert!(
        warning.contains("kept") && warning.contains("1e-2"),
        "{warning}"
    );
    // M = [[m1 lc1² + I1 + J, J], [J, J]] for every q.
    let (i1, j) = (2.0 * 0.25 / 12.0, 0.01);
    let closed = Matrix2::new(2.0 * 0.25 * 0.25 + i1 + j, j, j, j);
    let closed = DMatrix::from_column_slice(2, 2, closed.as_slice());
    let mut arm = Arm::new(model.clone(), exact_options()).unwrap();
    for q in [[0.0, 0.0], [0.4, -1.3], [2.5, 2.0]] {
        let (m, _) = model_dynamics(&model, &q);
        assert!(relative(&m, &closed) < 1e-12, "RNEA M {m} vs {closed}");
        arm.set_state(&q, &[0.0, 0.0]);
        let jacobian = arm.mass_matrix();
        assert!(
            relative(&jacobian, &closed) < 1e-12,
            "Jacobian M {jacobian}"
        );
        // Rapier's body carries it: its free acceleration is M⁻¹τ.
        let tau = [0.3, -0.05];
        let a = rapier_acceleration(&mut arm, &q, &tau);
        let expected = closed
            .clone()
            .lu()
            .solve(&DMatrix::from_column_slice(2, 1, &tau))
            .unwrap();
        for k in 0..2 {
            assert!(
                (a[k] - expected[k]).abs() < 1e-9 * expected.amax(),
                "q {q:?}: Rapier {a:?} vs {expected}"
            );
        }
    }
}

// 4. Point masses at the link origin.

#[test]
fn point_masses_at_their_origins_get_a_floor_and_a_warning() {
    let model = load(&fixture("point_masses.urdf"));
    for link in ["link1", "link2"] {
        assert!(
            model
                .warnings
                .iter()
                .any(|w| w.contains(&format!("link {link}:")) && w.contains("point mass")),
            "{link}: {:?}",
            model.warnings
        );
    }
    // Floors 1e-6·m·L²: L = 0.5 m, link1's distance to the elbow; link2 is last and takes the
    // arm's longest link, 0.5 m too.
    let (f1, f2) = (1e-6 * 2.0 * 0.25, 1e-6 * 1.0 * 0.25);
    let closed = DMatrix::from_row_slice(2, 2, &[0.25 + f1 + f2, f2, f2, f2]);
    for q in [[0.0, 0.0], [1.0, -0.5]] {
        let (m, _) = model_dynamics(&model, &q);
        assert!(relative(&m, &closed) < 1e-12, "{m} vs {closed}");
        let eigen = m.symmetric_eigenvalues();
        assert!(eigen.min() > 1e-7, "M singular: {eigen}");
    }
    // Simulated with gravity and a PD + g(q) hold for 2 s, it stays where it is held.
    let mut arm = Arm::new(
        model,
        ArmOptions {
            colliders: false,
            ..ArmOptions::default()
        },
    )
    .unwrap();
    let target = [0.4, -0.3];
    arm.set_state(&target, &[0.0, 0.0]);
    for _ in 0..2000 {
        let (q, qd) = (arm.positions(), arm.velocities());
        let m = arm.mass_matrix();
        let g = arm.gravity_torque();
        let e = DMatrix::from_fn(2, 1, |k, _| 400.0 * (target[k] - q[k]) - 40.0 * qd[k]);
        let tau = m * e + DMatrix::from_column_slice(2, 1, g.as_slice());
        arm.advance(&[tau[0], tau[1]], 1e-3).unwrap();
    }
    let q = arm.positions();
    assert!(
        (q[0] - target[0]).abs() < 1e-6 && (q[1] - target[1]).abs() < 1e-6,
        "{q:?}"
    );
}

// 5. Only the meshes a run needs are required.

#[test]
fn missing_visual_meshes_are_warnings_and_missing_collision_meshes_need_colliders() {
    let urdf = fixture("missing_meshes.urdf");
    let model = load(&urdf);
    let warned = |what: &str| {
        model
            .warnings
            .iter()
            .find(|w| w.contains(what))
            .unwrap_or_else(|| panic!("{what}: {:?}", model.warnings))
            .clone()
    };
    let visual = warned("link link1 visual 0");
    assert!(visual.contains("meshes/not_shipped.dae") && visual.contains("drawn as nothing"));
    let collision = warned("link link2 collision 0");
    assert!(collision.contains("not_shipped_collision.stl") && collision.contains("not found"));
    // No colliders: the arm builds and is the planar arm.
    let mut arm = Arm::new(model.clone(), exact_options()).unwrap();
    arm.set_state(&[0.3, 0.8], &[0.0, 0.0]);
    let mut plain = Arm::new(planar(), exact_options()).unwrap();
    plain.set_state(&[0.3, 0.8], &[0.0, 0.0]);
    assert_eq!(arm.mass_matrix(), plain.mass_matrix());
    // Colliders: the collision mesh is needed, and its absence is the URDF's error.
    let e = Arm::new(model.clone(), ArmOptions::default())
        .err()
        .unwrap();
    let message = e.to_string();
    assert!(
        message.contains(urdf.to_str().unwrap())
            && message.contains("link link2 collision 0")
            && message.contains("meshes/not_shipped_collision.stl")
            && message.contains("not found"),
        "{message}"
    );
    // With only the visual mesh missing, colliders are fine.
    let dir = scratch("missing_visual");
    let text = std::fs::read_to_string(&urdf).unwrap().replace(
        "<mesh filename=\"meshes/not_shipped_collision.stl\"/>",
        "<cylinder radius=\"0.02\" length=\"0.4\"/>",
    );
    std::fs::write(dir.join("arm.urdf"), text).unwrap();
    let visual_only = load(&dir.join("arm.urdf"));
    assert!(visual_only
        .warnings
        .iter()
        .any(|w| w.contains("drawn as nothing")));
    Arm::new(visual_only, ArmOptions::default()).unwrap();
}

// 6. Start-up on big mesh sets.

#[test]
fn a_mesh_shared_by_many_links_and_a_huge_mesh_build_quickly() {
    let dir = scratch("shared_mesh");
    // 24 000 stored (4 000 distinct) vertices: above the hull input bound, so hulled from
    // the distinct ones, once for all 12 links.
    bumpy_sphere_stl(&dir.join("blob.stl"), 50.0, 40, 100, 0.05);
    std::fs::write(dir.join("chain.urdf"), shared_mesh_chain(12, "blob.stl")).unwrap();
    let model = load(&dir.join("chain.urdf"));
    let arm = Arm::new(model, ArmOptions::default()).unwrap();
    assert_eq!(arm.dof_count(), 12);
    assert!(!arm.model.warnings.iter().any(|w| w.contains("grid cell")));
    // A smooth sphere of 600 000 stored (100 000 distinct) vertices, every one on its hull:
    // hulled from at most 20 000 of them, with a warning giving the distance.
    bumpy_sphere_stl(&dir.join("ball.stl"), 50.0, 200, 500, 0.0);
    std::fs::write(dir.join("ball.urdf"), shared_mesh_chain(2, "ball.stl")).unwrap();
    let start = Instant::now();
    let arm = Arm::new(load(&dir.join("ball.urdf")), ArmOptions::default()).unwrap();
    let took = start.elapsed().as_secs_f64();
    let reduced: Vec<&String> = arm
        .model
        .warnings
        .iter()
        .filter(|w| w.contains("grid cell"))
        .collect();
    assert_eq!(reduced.len(), 1, "one warning per mesh file: {reduced:?}");
    assert!(reduced[0].contains("link l0 collision 0"), "{}", reduced[0]);
    // Unbounded, this hull takes about 5 s on the 2-core machine.
    assert!(took < 3.0, "{took} s");
}

// Issue 28: what the loader now lets through builds in Rapier, is the arm it describes, and
// holds under gravity.

/// A fixture of `crates/model/tests/urdfs`, loaded with `locked` joints held.
fn model_fixture(name: &str, locked: &[(&str, f64)]) -> RobotModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../model/tests/urdfs")
        .join(name);
    let options = LoadOptions {
        locked: locked.iter().map(|(j, v)| (j.to_string(), *v)).collect(),
        ..LoadOptions::default()
    };
    robot::load(&path, &options).unwrap_or_else(|e| panic!("{e}"))
}

/// The arm of `model` in Rapier is the planar arm (its M from Rapier's Jacobians, its free
/// acceleration `M⁻¹τ`), and under gravity a PD + g(q) holds it at a target for 1 s.
fn simulates_as_the_planar_arm(model: RobotModel) {
    let mut arm = Arm::new(model.clone(), exact_options()).unwrap();
    let mut plain = Arm::new(planar(), exact_options()).unwrap();
    for q in [[0.3, 0.8], [-1.0, 2.0]] {
        arm.set_state(&q, &[0.0, 0.0]);
        plain.set_state(&q, &[0.0, 0.0]);
        let m = plain.mass_matrix();
        assert!(relative(&arm.mass_matrix(), &m) < 1e-12, "{q:?}");
        let tau = [0.4, -0.1];
        let a = rapier_acceleration(&mut arm, &q, &tau);
        let expected = m
            .lu()
            .solve(&DMatrix::from_column_slice(2, 1, &tau))
            .unwrap();
        for k in 0..2 {
            assert!(
                (a[k] - expected[k]).abs() < 1e-9 * expected.amax(),
                "{a:?} vs {expected}"
            );
        }
    }
    let mut arm = Arm::new(
        model,
        ArmOptions {
            colliders: false,
            ..ArmOptions::default()
        },
    )
    .unwrap();
    let target = [0.4, -0.3];
    arm.set_state(&target, &[0.0, 0.0]);
    let fixed = arm.link_poses();
    for _ in 0..1000 {
        let (q, qd) = (arm.positions(), arm.velocities());
        let e = DMatrix::from_fn(2, 1, |k, _| 400.0 * (target[k] - q[k]) - 40.0 * qd[k]);
        let tau = arm.mass_matrix() * e
            + DMatrix::from_column_slice(2, 1, arm.gravity_torque().as_slice());
        arm.advance(&[tau[0], tau[1]], 1e-3).unwrap();
    }
    let q = arm.positions();
    assert!(
        (q[0] - target[0]).abs() < 1e-6 && (q[1] - target[1]).abs() < 1e-6,
        "{q:?}"
    );
    // Every link poses as it did: the bolted and held ones never moved.
    for (a, b) in arm.link_poses().iter().zip(&fixed) {
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-6);
    }
}

#[test]
fn bolted_defects_a_held_planar_base_and_a_held_massless_tip_simulate_as_the_arm() {
    simulates_as_the_planar_arm(model_fixture(
        "bolted_defects.urdf",
        &[("camera_tilt", 0.0)],
    ));
    let base = model_fixture("planar_base.urdf", &[("base_joint", 0.0)]);
    let arm = Arm::new(base.clone(), exact_options()).unwrap();
    let link1 = arm.link_poses()[base.link_index("link1").unwrap()];
    assert!((link1.translation.vector - Vector3::new(1.0, 2.0, 0.3)).norm() < 1e-12);
    simulates_as_the_planar_arm(base);
    simulates_as_the_planar_arm(model_fixture(
        "massless_tip.urdf",
        &[("wrist", 0.0), ("roll", 0.8)],
    ));
    // The dummy frames' repaired tensors reach Rapier, which builds the arm.
    let frames = Arm::new(model_fixture("dummy_frames.urdf", &[]), exact_options()).unwrap();
    let plain = Arm::new(planar(), exact_options()).unwrap();
    assert!(relative(&frames.mass_matrix(), &plain.mass_matrix()) < 1e-6);
}

/// A scratch folder of this test binary, emptied first.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("loading")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A binary STL of a sphere of radius ~`radius` with `2·rings·segments` triangles (each vertex
/// stored about six times), its radius modulated by `bump`: with bumps most vertices sit in the
/// dips, inside the hull, as on a CAD surface; without, every vertex is on the hull.
fn bumpy_sphere_stl(path: &Path, radius: f32, rings: usize, segments: usize, bump: f32) {
    let point = |i: usize, j: usize| {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        let phi = 2.0 * std::f32::consts::PI * (j % segments) as f32 / segments as f32;
        let r = radius * (1.0 + bump * (7.0 * theta).sin() * (9.0 * phi).sin());
        [
            r * theta.sin() * phi.cos(),
            r * theta.sin() * phi.sin(),
            r * theta.cos(),
        ]
    };
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let (a, b) = (point(i, j), point(i + 1, j));
            let (c, d) = (point(i + 1, j + 1), point(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    let mut bytes = vec![0u8; 80];
    bytes.extend((triangles.len() as u32).to_le_bytes());
    for t in &triangles {
        bytes.extend([0u8; 12]);
        for v in t {
            for x in v {
                bytes.extend(x.to_le_bytes());
            }
        }
        bytes.extend([0u8; 2]);
    }
    std::fs::write(path, bytes).unwrap();
}

/// A chain of `links` moving links, each drawn and collided by the same mesh file (in mm).
fn shared_mesh_chain(links: usize, mesh: &str) -> String {
    let mut text = String::from("<robot name=\"shared_mesh_chain\">\n<link name=\"base\"/>\n");
    for k in 0..links {
        let parent = if k == 0 {
            "base".to_string()
        } else {
            format!("l{}", k - 1)
        };
        text += &format!(
            r#"<link name="l{k}">
  <inertial><origin xyz="0.05 0 0"/><mass value="1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  <visual><geometry><mesh filename="{mesh}" scale="0.001 0.001 0.001"/></geometry></visual>
  <collision><geometry><mesh filename="{mesh}" scale="0.001 0.001 0.001"/></geometry></collision>
</link>
<joint name="j{k}" type="revolute"><parent link="{parent}"/><child link="l{k}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
"#
        );
    }
    text + "</robot>\n"
}

/// Start-up (load + build with colliders) of a 12-link arm whose links all use one 8 MB STL
/// (480 000 stored, 80 000 distinct vertices). A measurement, not a check: run it with
/// `cargo test -p tddob-sim --test loading -- --ignored --nocapture start_up`.
#[test]
#[ignore]
fn start_up_on_one_mesh_shared_by_many_links() {
    let dir = scratch("start_up");
    bumpy_sphere_stl(&dir.join("blob.stl"), 50.0, 200, 400, 0.05);
    bumpy_sphere_stl(&dir.join("ball.stl"), 50.0, 200, 400, 0.0);
    for mesh in ["blob.stl", "ball.stl"] {
        let urdf = dir.join(format!("{mesh}.urdf"));
        std::fs::write(&urdf, shared_mesh_chain(12, mesh)).unwrap();
        for run in 0..3 {
            let start = Instant::now();
            let model = robot::load(&urdf, &LoadOptions::default()).unwrap();
            let loaded = start.elapsed();
            let arm = Arm::new(model, ArmOptions::default()).unwrap();
            let built = start.elapsed();
            println!(
                "{mesh} run {run}: load {:.3} s, load + build {:.3} s ({} DOFs)",
                loaded.as_secs_f64(),
                built.as_secs_f64(),
                arm.dof_count()
            );
            if run == 0 {
                for w in arm
                    .model
                    .warnings
                    .iter()
                    .filter(|w| w.contains("grid cell"))
                {
                    println!("  {w}");
                }
            }
        }
    }
}

#[test]
fn every_size_is_bounded_before_work_links_and_declared_mesh_counts() {
    // A 300-link chain is refused with the bound, before any multibody is built.
    let mut text = String::from("<robot name=\"chain\"><link name=\"l0\"/>");
    for i in 1..300 {
        text.push_str(&format!(
            "<link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link><joint name=\"j{i}\" type=\"continuous\"><parent link=\"l{}\"/><child link=\"l{i}\"/><axis xyz=\"0 0 1\"/></joint>",
            i - 1
        ));
    }
    text.push_str("</robot>");
    let dir = scratch("bounds");
    let chain = dir.join("chain.urdf");
    std::fs::write(&chain, &text).unwrap();
    let error = robot::load(&chain, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("300 links") && error.contains(&robot::MAX_LINKS.to_string()),
        "{error}"
    );
    // A COLLADA mesh that declares more elements than its file has bytes is refused before
    // the parser allocates for them.
    let dae = dir.join("liar.dae");
    std::fs::write(
        &dae,
        "<COLLADA><library_geometries><geometry><mesh><source><float_array count=\"999999999999\">0 0 0</float_array></source></mesh></geometry></library_geometries></COLLADA>",
    )
    .unwrap();
    let urdf = dir.join("arm.urdf");
    std::fs::write(
        &urdf,
        "<robot name=\"a\"><link name=\"base\"/><link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial><collision><geometry><mesh filename=\"liar.dae\"/></geometry></collision></link><joint name=\"j\" type=\"continuous\"><parent link=\"base\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/></joint></robot>",
    )
    .unwrap();
    let model = robot::load(&urdf, &LoadOptions::default()).expect("loads");
    let error = Arm::new(model, ArmOptions::default())
        .err()
        .expect("refused")
        .to_string();
    assert!(
        error.contains("liar.dae") && error.contains("999999999999"),
        "{error}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_fifo_is_not_a_mesh_or_a_urdf_and_never_blocks_the_load() {
    let dir = scratch("fifo");
    let fifo = dir.join("pipe.stl");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let urdf = dir.join("arm.urdf");
    std::fs::write(
        &urdf,
        "<robot name=\"a\"><link name=\"base\"/><link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial><collision><geometry><mesh filename=\"pipe.stl\"/></geometry></collision></link><joint name=\"j\" type=\"continuous\"><parent link=\"base\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/></joint></robot>",
    )
    .unwrap();
    let model = robot::load(&urdf, &LoadOptions::default()).expect("loads, the mesh missing");
    let error = Arm::new(model, ArmOptions::default())
        .err()
        .expect("refused")
        .to_string();
    assert!(error.contains("pipe.stl"), "{error}");
    let urdf_fifo = dir.join("pipe.urdf");
    assert!(std::process::Command::new("mkfifo")
        .arg(&urdf_fifo)
        .status()
        .unwrap()
        .success());
    let error = robot::load(&urdf_fifo, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(error.contains("not a regular file"), "{error}");
    let _ = std::fs::remove_dir_all(&dir);
}
