//! Checks of a built scene that need its plant (the URDF model), made by [`super::build`]
//! before anything runs: physics nonsense is an error, not a result. The checks that need no
//! plant are the scene's own ([`crate::scene::check`]).

use std::collections::BTreeSet;
use std::path::PathBuf;

use tddob_model::{Geometry, JointKind, RobotModel};
use tddob_sim::Plant;

use super::Experiment;
use crate::error::{Error, Kind, Subject};
use crate::scene::{check::has_sample, LoadedScene, PlantSpec};

/// Slack on a joint limit, relative: a position on the limit as written is inside.
const LIMIT_SLACK: f64 = 1e-9;

fn unit(kind: JointKind) -> &'static str {
    if kind == JointKind::Prismatic {
        "m"
    } else {
        "rad"
    }
}

fn outside(value: f64, [lo, hi]: [f64; 2]) -> bool {
    let slack = |l: f64| LIMIT_SLACK * (1.0 + l.abs());
    value < lo - slack(lo) || value > hi + slack(hi)
}

/// True when `link` moves with some joint: it is not the root and not bolted to it by fixed
/// (or locked) joints only.
fn moves(model: &RobotModel, link: usize) -> bool {
    let mut at = link;
    // A tree has at most one joint per child: at most `joints` steps to the root.
    for _ in 0..=model.joints.len() {
        if at == model.root {
            return false;
        }
        let Some(joint) = model.joints.iter().find(|j| j.child == at) else {
            return false;
        };
        if joint.is_dof() {
            return true;
        }
        at = joint.parent;
    }
    false
}

/// The checks of a built experiment against its plant: initial and locked positions inside
/// the joint limits; payloads, wrenches and the contact link on links that move.
pub(super) fn plant(
    scene: &LoadedScene,
    experiment: &Experiment,
    plant: &dyn Plant,
) -> Result<(), Error> {
    let (Some(arm), PlantSpec::Urdf(spec)) = (plant.arm(), &scene.scene.plant) else {
        return Ok(());
    };
    let model = &arm.model;
    for (dof, joint) in model.dofs().enumerate() {
        let (Some(limits), Some(q)) = (joint.limits, experiment.initial_position.get(dof)) else {
            continue;
        };
        if outside(*q, limits) {
            return Err(scene
                .error(
                    format!("plant.initial_position.{}", joint.name),
                    Kind::OutOfRange,
                    format!(
                        "{q} {u} is outside the joint's limits [{}, {}] {u}",
                        limits[0],
                        limits[1],
                        u = unit(joint.kind)
                    ),
                )
                .about(Subject::Joint(joint.name.clone())));
        }
    }
    for joint in &model.joints {
        let (Some(limits), Some(at)) = (joint.limits, joint.locked_at) else {
            continue;
        };
        let field = if spec.locked_joints.contains_key(&joint.name) {
            "plant.locked_joints"
        } else if spec.initial_position.contains_key(&joint.name) {
            "plant.initial_position"
        } else {
            // Held by the loader (a mimic follower) where its leader puts it, and checked
            // against its limits there.
            continue;
        };
        if outside(at, limits) {
            return Err(scene
                .error(
                    format!("{field}.{}", joint.name),
                    Kind::OutOfRange,
                    format!(
                        "{at} {u} is outside the joint's travel [{}, {}] {u}",
                        limits[0],
                        limits[1],
                        u = unit(joint.kind)
                    ),
                )
                .about(Subject::Joint(joint.name.clone())));
        }
    }
    let fixed = |field: String, name: &str| -> Result<(), Error> {
        match model.link_index(name) {
            Some(link) if !moves(model, link) => Err(scene.error(
                field, Kind::Inconsistent,
                format!(
                    "`{name}` is bolted to the world (the root link, or fixed to it): nothing there loads a joint"
                ),
            )
            .about(Subject::Link(name.to_string()))),
            _ => Ok(()),
        }
    };
    for (i, p) in scene.scene.payload.iter().enumerate() {
        fixed(format!("payload[{i}].link"), &p.link)?;
    }
    for (i, w) in scene.scene.wrench.iter().enumerate() {
        fixed(format!("wrench[{i}].link"), &w.link)?;
    }
    if let Some(link) = &scene.scene.estimator.contact_link {
        fixed("estimator.contact_link".into(), link)?;
    }
    Ok(())
}

/// Warnings of a scene that runs but does less than it says.
pub(super) fn warnings(scene: &LoadedScene) -> Vec<String> {
    let s = &scene.scene;
    let mut out = Vec::new();
    let on = s.controller.switch_on_time;
    if s.controller.variant.has_observer() && !has_sample(s, on, f64::INFINITY) {
        out.push(format!(
            "controller.switch_on_time: {on} s is at or after the run's end ({} s): the DOB never acts",
            s.duration
        ));
    }
    out
}

/// Every file a built scene was read from: the scene, and for an arm its URDF and meshes.
pub fn input_files(scene: &LoadedScene, plant: &dyn Plant) -> Vec<PathBuf> {
    let mut files = BTreeSet::from([scene.path.clone()]);
    if let Some(arm) = plant.arm() {
        files.insert(arm.model.source.clone());
        for link in &arm.model.links {
            for shape in link.visuals.iter().chain(&link.collisions) {
                if let Geometry::Mesh { path, .. } = &shape.geometry {
                    files.insert(path.clone());
                }
            }
        }
    }
    files.into_iter().collect()
}
