//! [`RerunSink`]: the rows of a run into a recording stream, one entity per signal per joint,
//! buffered and sent in blocks, with the 3D arm at display rate and the run's events.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rerun::{EntityPath, RecordingStream, Scalars, SeriesLines, TextLog, TimeColumn};
use tddob_lab::signals::recorded_signals;
use tddob_sim::Arm;

use super::names::{
    join, recording_error, run_entity, signal_entity, Layout, CONTACT_FORCE, EVENTS, TIMELINE,
    WORLD,
};
use super::stream::{flush, open, Stream, StreamState};
use super::viewer::Viewer;
use super::{blueprint, world};
use crate::error::Error;
use crate::experiment::{Outputs, Row, RowSink};

/// Rows per `send_columns` block (1 s of a 1 kHz loop).
const BLOCK: usize = 1000;

/// Display rate of the 3D arm, frames per simulated second.
const DISPLAY_RATE: f64 = 60.0;

/// Streams rows into a Rerun recording in blocks.
pub struct RerunSink {
    rec: RecordingStream,
    path: PathBuf,
    /// Entity prefix: empty, or `compare/<controller>`.
    prefix: String,
    /// Per signal, per joint.
    entities: Vec<Vec<EntityPath>>,
    /// Simulated time of the next 3D frame, s.
    next_frame: f64,
    /// Buffered 3D frames; `None` for a plant that is not an arm.
    frames: Option<world::Frames>,
    times: Vec<f64>,
    /// Per signal, per joint, the buffered values.
    values: Vec<Vec<Vec<f64>>>,
    /// Buffered contact force magnitudes, N, when the scene has obstacles.
    contact: Option<Vec<f64>>,
    /// What the stream's sink learnt, for the stream's owner.
    state: Option<Arc<StreamState>>,
}

/// `recording_error` for `map_err`, whatever the error type.
fn failed<E: Into<crate::error::Cause>>(path: &Path) -> impl Fn(E) -> Error + Copy + '_ {
    move |e| recording_error(path, e)
}

impl RerunSink {
    /// Creates `path` (and streams to `viewer`) for a run named `name`, with the run's
    /// blueprint; `arm` (as built, before the run) gives the 3D scene and its framing.
    pub fn create(
        path: &Path,
        name: &str,
        arm: Option<&Arm>,
        viewer: &Viewer,
        layout: &Layout,
    ) -> Result<Self, Error> {
        let Stream { rec, state } = open(path, name, viewer)?;
        let eye = arm.map(blueprint::eye_for);
        blueprint::send(&rec, &blueprint::run(layout, arm.is_some()), eye.as_slice())
            .map_err(|e| recording_error(path, e))?;
        let mut sink = Self::attach(rec, path, "", arm, layout)?;
        sink.state = Some(state);
        Ok(sink)
    }

    /// A sink writing one run under `prefix` into a stream another owns (a comparison).
    pub fn attach(
        rec: RecordingStream,
        path: &Path,
        prefix: &str,
        arm: Option<&Arm>,
        layout: &Layout,
    ) -> Result<Self, Error> {
        let entities: Vec<Vec<EntityPath>> = recorded_signals()
            .map(|(group, signal)| {
                layout
                    .joints
                    .iter()
                    .map(|j| signal_entity(prefix, group, j, signal.name))
                    .collect()
            })
            .collect();
        let fail = failed::<rerun::RecordingStreamError>(path);
        let label = |s: &str, j: &str| {
            if prefix.is_empty() {
                format!("{s} {j}")
            } else {
                format!("{s} {j} ({})", prefix.rsplit('/').next().unwrap_or(prefix))
            }
        };
        for ((_, signal), per_joint) in recorded_signals().zip(&entities) {
            for (joint, entity) in layout.joints.iter().zip(per_joint) {
                rec.log_static(
                    entity.clone(),
                    &SeriesLines::new().with_names([label(signal.name, joint)]),
                )
                .map_err(fail)?;
            }
        }
        log_torque_limits(&rec, prefix, layout).map_err(fail)?;
        if layout.contact {
            rec.log_static(
                run_entity(prefix, CONTACT_FORCE),
                &SeriesLines::new().with_names([label("|F| contact", "")]),
            )
            .map_err(fail)?;
        }
        let root = join(prefix, WORLD);
        if let Some(arm) = arm {
            world::log_static(&rec, &root, arm).map_err(|e| recording_error(path, e))?;
        }
        let joints = layout.joints.len();
        Ok(RerunSink {
            rec,
            path: path.to_path_buf(),
            prefix: prefix.to_string(),
            entities,
            next_frame: 0.0,
            frames: arm.map(|arm| world::Frames::new(arm, &root)),
            times: Vec::with_capacity(BLOCK),
            values: vec![vec![Vec::with_capacity(BLOCK); joints]; recorded_signals().count()],
            contact: layout.contact.then(|| Vec::with_capacity(BLOCK)),
            state: None,
        })
    }

    fn send_block(&mut self) -> Result<(), Error> {
        if let Some(frames) = self.frames.as_mut() {
            frames
                .send(&self.rec)
                .map_err(|e| recording_error(&self.path, e))?;
        }
        if self.times.is_empty() {
            return Ok(());
        }
        let path = self.path.clone();
        let time = TimeColumn::new_duration_secs(TIMELINE, self.times.drain(..));
        for (per_joint, entities) in self.values.iter_mut().zip(&self.entities) {
            for (values, entity) in per_joint.iter_mut().zip(entities) {
                let columns = Scalars::new(values.drain(..))
                    .columns_of_unit_batches()
                    .map_err(failed(&path))?;
                self.rec
                    .send_columns(entity.clone(), [time.clone()], columns)
                    .map_err(failed(&path))?;
            }
        }
        if let Some(contact) = self.contact.as_mut() {
            let columns = Scalars::new(contact.drain(..))
                .columns_of_unit_batches()
                .map_err(failed(&path))?;
            self.rec
                .send_columns(
                    run_entity(&self.prefix, CONTACT_FORCE),
                    [time.clone()],
                    columns,
                )
                .map_err(failed(&path))?;
        }
        Ok(())
    }

    /// Sends what is buffered and, for the stream's owner, waits (bounded) until the file has
    /// it all. Returns the viewer's warning, if the viewer did not get everything.
    pub fn finish(mut self) -> Result<Option<String>, Error> {
        let sent = self.send_block();
        let RerunSink {
            rec, path, state, ..
        } = self;
        let Some(state) = state else {
            return sent.map(|()| None);
        };
        let flushed = flush(Stream { rec, state }, &path);
        sent?;
        flushed
    }
}

/// ±τ limits as two-point lines over the run on each joint's torque plot.
fn log_torque_limits(
    rec: &RecordingStream,
    prefix: &str,
    layout: &Layout,
) -> Result<(), rerun::RecordingStreamError> {
    for (joint, limit) in layout.joints.iter().zip(&layout.torque_limits) {
        if !limit.is_finite() {
            continue;
        }
        for (name, sign) in [("limit_upper", 1.0), ("limit_lower", -1.0)] {
            let entity = signal_entity(prefix, "torque", joint, name);
            rec.log_static(
                entity.clone(),
                &SeriesLines::new()
                    .with_names([format!("±limit {joint}")])
                    .with_colors([[128, 128, 128]]),
            )?;
            let time = TimeColumn::new_duration_secs(TIMELINE, [0.0, layout.duration]);
            let columns = Scalars::new([sign * limit, sign * limit]).columns_of_unit_batches()?;
            rec.send_columns(entity, [time], columns)?;
        }
    }
    Ok(())
}

impl RerunSink {
    fn event(&mut self, time: f64, text: &str) -> Result<(), Error> {
        self.rec.set_duration_secs(TIMELINE, time);
        self.rec
            .log(join(&self.prefix, EVENTS), &TextLog::new(text))
            .map_err(|e| recording_error(&self.path, e))
    }
}

impl RowSink<Error> for RerunSink {
    /// The arm's poses, contacts and contact estimate at each 3D frame (display rate).
    fn wants(&self, time: f64) -> Outputs {
        if self.frames.is_some() && time >= self.next_frame {
            Outputs::ALL
        } else {
            Outputs::default()
        }
    }

    fn record(&mut self, row: &Row) -> Result<(), Error> {
        let time = row.time;
        // An event after the row (the first contact at t + T) is logged after it.
        for (at, text) in row.events.iter().filter(|(at, _)| *at <= time) {
            self.event(*at, text)?;
        }
        if let (Some(frames), Some(world), true) =
            (self.frames.as_mut(), &row.world, time >= self.next_frame)
        {
            frames
                .push(&self.rec, time, world, row.contact.as_ref())
                .map_err(|e| recording_error(&self.path, e))?;
            self.next_frame = (time * DISPLAY_RATE).floor() / DISPLAY_RATE + 1.0 / DISPLAY_RATE;
        }
        self.times.push(time);
        for ((_, signal), per_joint) in recorded_signals().zip(&mut self.values) {
            for (store, joint) in per_joint.iter_mut().zip(&row.joints) {
                store.push((signal.value)(joint));
            }
        }
        if let (Some(contact), Some(sample)) = (self.contact.as_mut(), &row.contact) {
            contact.push(sample.force_magnitude);
        }
        if self.times.len() >= BLOCK {
            self.send_block()?;
        }
        for (at, text) in row.events.iter().filter(|(at, _)| *at > time) {
            self.event(*at, text)?;
        }
        Ok(())
    }
}
