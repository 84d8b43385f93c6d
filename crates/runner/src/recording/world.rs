//! The arm in 3D for the Rerun recording: link geometry logged once as static data, link poses,
//! the payload and contact forces at display rate.
//!
//! Entities: `/world/arm/<link>` carries the link's world pose, `/world/arm/<link>/visual_<k>`
//! its geometry (visual shapes; collision shapes only for links without any), `/world/obstacles/<k>`,
//! `/world/payload`, `/world/contacts`.

use nalgebra::{Isometry3, Vector3};
use rerun::{
    components::MediaType, Arrows3D, Asset3D, Boxes3D, Capsules3D, Cylinders3D, Ellipsoids3D,
    Points3D, Quaternion, RecordingStream, Transform3D,
};
use tddob_lab::experiment::{ContactSample, WorldSample};
use tddob_model::{Geometry, Shape};
use tddob_sim::Arm;

use super::names::TIMELINE;
use crate::error::Cause;

/// Newtons per metre of drawn contact arrow.
const FORCE_SCALE: f32 = 0.01;

/// Most bytes of mesh files one recording holds: each visual's mesh is stored whole, once per
/// visual that uses it (the Panda's visual meshes take 10 MB). Checked on the files' sizes
/// before any is read, so 600 visuals of one mesh, or one 3 GiB mesh, are refused at once.
pub const MAX_RECORDING_MESH_BYTES: u64 = 256 << 20;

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

fn link_entity(root: &str, link: &str) -> String {
    format!("{root}/arm/{link}")
}

/// Logs one geometry as static data on `entity`; a mesh the loader did not find is drawn as
/// nothing (the loader's warning says so).
fn log_shape(rec: &RecordingStream, entity: &str, shape: &Shape) -> Result<(), Cause> {
    if let Geometry::Mesh {
        missing: Some(_), ..
    } = &shape.geometry
    {
        return Ok(());
    }
    let scale = match &shape.geometry {
        Geometry::Mesh { scale, .. } if *scale != Vector3::new(1.0, 1.0, 1.0) => Some(scale),
        _ => None,
    };
    rec.log_static(entity, &transform(&shape.origin, scale))?;
    match &shape.geometry {
        Geometry::Mesh { path, .. } => {
            let bytes = tddob_model::read_bytes(path, tddob_model::MAX_MESH_BYTES)
                .map_err(|err| format!("{}: {err}", path.display()))?;
            let asset = Asset3D::from_file_contents(bytes, MediaType::guess_from_path(path));
            Ok(rec.log_static(entity, &asset)?)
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
            .map_err(Cause::from),
        Geometry::Sphere { radius } => rec
            .log_static(entity, &Ellipsoids3D::from_radii([*radius as f32]))
            .map_err(Cause::from),
        Geometry::Cylinder { radius, length } => rec
            .log_static(
                entity,
                &Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32]),
            )
            .map_err(Cause::from),
        Geometry::Capsule { radius, length } => rec
            .log_static(
                entity,
                &Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32]),
            )
            .map_err(Cause::from),
    }
}

/// The shapes drawn for each link: its visuals, or its collision shapes without any.
fn drawn(arm: &Arm) -> impl Iterator<Item = (&str, &[Shape])> {
    arm.model.links.iter().map(|link| {
        let shapes = if link.visuals.is_empty() {
            &link.collisions
        } else {
            &link.visuals
        };
        (link.name.as_str(), shapes.as_slice())
    })
}

/// The bytes of the mesh files `copies` drawings of the arm hold in one recording (a mesh as
/// often as it is drawn; a comparison draws the arm once per controller), refused past
/// [`MAX_RECORDING_MESH_BYTES`] (or a file past the loader's bound) from their sizes, before
/// any is read.
pub fn mesh_bytes(arm: &Arm, copies: usize) -> Result<u64, Cause> {
    let (mut total, mut meshes) = (0u64, 0usize);
    for (_, shapes) in drawn(arm) {
        for shape in shapes {
            let Geometry::Mesh {
                path,
                missing: None,
                ..
            } = &shape.geometry
            else {
                continue;
            };
            let size = std::fs::metadata(path)
                .map_err(|err| format!("{}: {err}", path.display()))?
                .len();
            if size > tddob_model::MAX_MESH_BYTES {
                return Err(format!(
                    "{}: mesh of {} MiB, more than the limit of {} MiB",
                    path.display(),
                    size >> 20,
                    tddob_model::MAX_MESH_BYTES >> 20
                )
                .into());
            }
            total += size;
            meshes += 1;
        }
    }
    let total = total.saturating_mul(copies as u64);
    if total > MAX_RECORDING_MESH_BYTES {
        let times = if copies > 1 {
            format!(" (the arm drawn {copies} times)")
        } else {
            String::new()
        };
        return Err(format!(
            "the arm's {meshes} drawn meshes take {} MiB{times}, more than the limit of {} MiB a recording holds",
            total >> 20,
            MAX_RECORDING_MESH_BYTES >> 20
        )
        .into());
    }
    Ok(total)
}

/// Logs the arm's geometry and the obstacles once, as static data.
pub fn log_static(rec: &RecordingStream, root: &str, arm: &Arm) -> Result<(), Cause> {
    mesh_bytes(arm, 1)?;
    for (link, shapes) in drawn(arm) {
        for (k, shape) in shapes.iter().enumerate() {
            log_shape(
                rec,
                &format!("{}/visual_{k}", link_entity(root, link)),
                shape,
            )?;
        }
    }
    for (k, (pose, geometry)) in arm.obstacle_shapes().iter().enumerate() {
        let shape = Shape {
            origin: *pose,
            geometry: geometry.clone(),
        };
        log_shape(rec, &format!("{root}/obstacles/{k}"), &shape)?;
    }
    Ok(())
}

/// Link poses at display rate, buffered and sent with `send_columns` (a `log` call per link and
/// frame would cost ~8 µs each); the payload and contact forces are logged when they change.
pub struct Frames {
    /// Entity of each link.
    entities: Vec<String>,
    times: Vec<f64>,
    /// Per link: translations and rotations of the buffered frames.
    translations: Vec<Vec<[f32; 3]>>,
    rotations: Vec<Vec<Quaternion>>,
    /// Last logged payload positions (`None` before the first frame).
    payloads: Option<Vec<[f32; 3]>>,
    /// Whether the last logged contact set was non-empty (true at first, to log the empty set).
    contacts: bool,
    /// Entity path of the world (`world`, or `compare/<controller>/world` in a comparison).
    root: String,
}

fn point(p: &Vector3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

impl Frames {
    pub fn new(arm: &Arm, root: &str) -> Self {
        let n = arm.model.links.len();
        Frames {
            entities: arm
                .model
                .links
                .iter()
                .map(|l| link_entity(root, &l.name))
                .collect(),
            times: Vec::new(),
            translations: vec![Vec::new(); n],
            rotations: vec![Vec::new(); n],
            payloads: None,
            contacts: true,
            root: root.to_string(),
        }
    }

    /// Adds the arm's state at `time` (s) as a frame, with the contacts of the period that
    /// starts there and their estimate.
    pub fn push(
        &mut self,
        rec: &RecordingStream,
        time: f64,
        world: &WorldSample,
        contact: Option<&ContactSample>,
    ) -> Result<(), Cause> {
        self.times.push(time);
        for (l, pose) in world.link_poses.iter().enumerate() {
            let q = pose.rotation.coords;
            self.translations[l].push(point(&pose.translation.vector));
            self.rotations[l].push(Quaternion::from_xyzw([
                q.x as f32, q.y as f32, q.z as f32, q.w as f32,
            ]));
        }
        let payloads: Vec<[f32; 3]> = world.payloads.iter().map(point).collect();
        let contacts = contact.map_or(&[][..], |c| &c.contacts);
        let payload_changed = self.payloads.as_ref() != Some(&payloads);
        if payload_changed || !contacts.is_empty() || self.contacts {
            rec.set_duration_secs(TIMELINE, time);
        }
        if payload_changed {
            rec.log(
                format!("{}/payload", self.root),
                &Points3D::new(payloads.clone()).with_radii([0.03]),
            )?;
            self.payloads = Some(payloads);
        }
        if !contacts.is_empty() || self.contacts {
            let origins: Vec<[f32; 3]> = contacts.iter().map(|c| point(&c.point)).collect();
            let vectors: Vec<[f32; 3]> = contacts
                .iter()
                .map(|c| point(&(c.force * f64::from(FORCE_SCALE))))
                .collect();
            rec.log(
                format!("{}/contacts", self.root),
                &Arrows3D::from_vectors(vectors).with_origins(origins),
            )?;
            self.contacts = !contacts.is_empty();
        }
        if let Some(w) = contact.and_then(|c| c.wrench.as_ref()) {
            rec.set_duration_secs(TIMELINE, time);
            rec.log(
                format!("{}/contact_estimate", self.root),
                &Arrows3D::from_vectors([point(&(w.force_estimate * f64::from(FORCE_SCALE)))])
                    .with_origins([point(&w.origin)]),
            )?;
        }
        Ok(())
    }

    /// Sends the buffered link poses.
    pub fn send(&mut self, rec: &RecordingStream) -> Result<(), Cause> {
        if self.times.is_empty() {
            return Ok(());
        }
        let time = rerun::TimeColumn::new_duration_secs(TIMELINE, self.times.drain(..));
        for (l, entity) in self.entities.iter().enumerate() {
            let columns = Transform3D::update_fields()
                .with_many_translation(self.translations[l].drain(..))
                .with_many_quaternion(self.rotations[l].drain(..))
                .columns_of_unit_batches()?;
            rec.send_columns(entity.as_str(), [time.clone()], columns)?;
        }
        Ok(())
    }
}
