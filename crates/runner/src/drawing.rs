//! The arm in 3D for the Rerun recording: link geometry logged once as static data, link poses,
//! the payload and contact forces at display rate.
//!
//! Entities: `/world/arm/<link>` carries the link's world pose, `/world/arm/<link>/visual_<k>`
//! its geometry (visual shapes; collision shapes only for links without any), `/world/obstacles/<k>`,
//! `/world/payload`, `/world/contacts`.

use nalgebra::{Isometry3, Vector3};
use rerun::{
    Arrows3D, Asset3D, Boxes3D, Capsules3D, Cylinders3D, Ellipsoids3D, Points3D, Quaternion,
    RecordingStream, Transform3D,
};
use tddob_sim::robot::{Geometry, Shape};
use tddob_sim::Arm;

/// Root of the 3D entities.
pub const WORLD: &str = "world";

/// Newtons per metre of drawn contact arrow.
const FORCE_SCALE: f32 = 0.01;

fn transform(pose: &Isometry3<f64>, scale: Option<&Vector3<f64>>) -> Transform3D {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    let translation = [t.x as f32, t.y as f32, t.z as f32];
    let rotation = Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]);
    match scale {
        Some(s) => Transform3D::from_translation_rotation_scale(
            translation,
            rotation,
            [s.x as f32, s.y as f32, s.z as f32],
        ),
        None => Transform3D::from_translation_rotation(translation, rotation),
    }
}

fn link_entity(link: &str) -> String {
    format!("{WORLD}/arm/{link}")
}

/// Logs one geometry as static data on `entity`.
fn log_shape(rec: &RecordingStream, entity: &str, shape: &Shape) -> Result<(), String> {
    let scale = match &shape.geometry {
        Geometry::Mesh { scale, .. } if *scale != Vector3::new(1.0, 1.0, 1.0) => Some(scale),
        _ => None,
    };
    let e = |e: rerun::RecordingStreamError| e.to_string();
    rec.log_static(entity, &transform(&shape.origin, scale))
        .map_err(e)?;
    match &shape.geometry {
        Geometry::Mesh { path, .. } => {
            let asset = Asset3D::from_file_path(path)
                .map_err(|err| format!("{}: {err}", path.display()))?;
            rec.log_static(entity, &asset).map_err(e)
        }
        Geometry::Box { size } => rec
            .log_static(
                entity,
                &Boxes3D::from_half_sizes([[
                    size.x as f32 / 2.0,
                    size.y as f32 / 2.0,
                    size.z as f32 / 2.0,
                ]]),
            )
            .map_err(e),
        Geometry::Sphere { radius } => rec
            .log_static(entity, &Ellipsoids3D::from_radii([*radius as f32]))
            .map_err(e),
        Geometry::Cylinder { radius, length } => rec
            .log_static(
                entity,
                &Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32]),
            )
            .map_err(e),
        Geometry::Capsule { radius, length } => rec
            .log_static(
                entity,
                &Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32]),
            )
            .map_err(e),
    }
}

/// Logs the arm's geometry and the obstacles once, as static data.
pub fn log_static(rec: &RecordingStream, arm: &Arm) -> Result<(), String> {
    for link in &arm.model.links {
        let shapes = if link.visuals.is_empty() {
            &link.collisions
        } else {
            &link.visuals
        };
        for (k, shape) in shapes.iter().enumerate() {
            log_shape(
                rec,
                &format!("{}/visual_{k}", link_entity(&link.name)),
                shape,
            )?;
        }
    }
    for (k, (pose, geometry)) in arm.obstacle_shapes().iter().enumerate() {
        let shape = Shape {
            origin: *pose,
            geometry: geometry.clone(),
        };
        log_shape(rec, &format!("{WORLD}/obstacles/{k}"), &shape)?;
    }
    Ok(())
}

/// Logs link poses, the payload and contact forces at the recording's current time.
pub fn log_frame(rec: &RecordingStream, arm: &Arm) -> Result<(), String> {
    let e = |e: rerun::RecordingStreamError| e.to_string();
    for (link, pose) in arm.model.links.iter().zip(arm.link_poses()) {
        rec.log(link_entity(&link.name), &transform(&pose, None))
            .map_err(e)?;
    }
    let payloads: Vec<[f32; 3]> = (0..arm.model.links.len())
        .filter_map(|l| arm.payload_position(l))
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    rec.log(
        format!("{WORLD}/payload"),
        &Points3D::new(payloads).with_radii([0.03]),
    )
    .map_err(e)?;
    let contacts = arm.contacts();
    let origins: Vec<[f32; 3]> = contacts
        .iter()
        .map(|c| [c.point.x as f32, c.point.y as f32, c.point.z as f32])
        .collect();
    let vectors: Vec<[f32; 3]> = contacts
        .iter()
        .map(|c| {
            [
                c.force.x as f32 * FORCE_SCALE,
                c.force.y as f32 * FORCE_SCALE,
                c.force.z as f32 * FORCE_SCALE,
            ]
        })
        .collect();
    rec.log(
        format!("{WORLD}/contacts"),
        &Arrows3D::from_vectors(vectors).with_origins(origins),
    )
    .map_err(e)
}
