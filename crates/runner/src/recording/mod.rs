//! `recording.rrd`: the run as Rerun time series on a `sim_time` timeline, with a blueprint.
//!
//! Each signal of each joint is one entity, `/<group>/<joint>/<signal>` (`/tracking/panda_joint4/q`,
//! `/disturbance/panda_joint4/d_hat`, ...): a view over `/<group>/**` overlays the joints, one
//! over `/<group>/<joint>/**` shows one joint (Rerun's entity filters take only a trailing
//! `/**`). Rows are buffered and sent with `send_columns` in blocks (a `log` call per row costs
//! ~4 µs). A comparison (`tddob compare`) writes several runs into one stream, each under
//! `/compare/<controller>`.

use std::path::{Path, PathBuf};

use rerun::external::re_uri::ProxyUri;
use rerun::sink::{FileSink, GrpcSink};
use rerun::{
    EntityPath, RecordingStream, RecordingStreamBuilder, Scalars, SeriesLines, TextLog, TimeColumn,
};
use tddob_lab::signals::recorded_signals;
use tddob_sim::Arm;

use crate::error::Error;
use crate::experiment::{Row, RowSink};

pub mod blueprint;
pub mod names;
pub mod readback;
pub mod world;

pub use names::{
    join, joint_group, recording_error, run_entity, signal_entity, Eye, Layout, CONTACT_FORCE,
    EVENTS, TIMELINE, WORLD,
};
pub use readback::entity_paths;

/// Rows per `send_columns` block (1 s of a 1 kHz loop).
const BLOCK: usize = 1000;

/// Where the recording goes besides the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Viewer {
    /// The `.rrd` file only.
    None,
    /// Start a viewer bound to 127.0.0.1 and stream to it too.
    Spawn,
    /// Stream to a running viewer at this `rerun+http://…/proxy` URL too.
    Connect(String),
}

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
    /// True when this sink owns the stream (and flushes it at the end).
    owner: bool,
}

/// `recording_error` for `map_err`, whatever the error type.
fn failed<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> Error + Copy + '_ {
    move |e| recording_error(path, e)
}

/// Opens the stream of `path` (and of `viewer`), named `name`, without a blueprint yet.
pub fn open(path: &Path, name: &str, viewer: &Viewer) -> Result<RecordingStream, Error> {
    let builder = RecordingStreamBuilder::new(blueprint::APPLICATION).recording_name(name);
    let file = FileSink::new(path).map_err(|e| recording_error(path, e))?;
    let rec = match viewer {
        Viewer::None => builder.set_sinks((file,)),
        Viewer::Spawn => {
            let options = rerun::SpawnOptions {
                extra_args: vec!["--bind".into(), "127.0.0.1".into()],
                ..Default::default()
            };
            let spawned = rerun::spawn(&options).map_err(|e| recording_error(path, e))?;
            let url = format!("rerun+http://127.0.0.1:{}/proxy", spawned.port);
            builder.set_sinks((grpc_sink(path, &url)?, file))
        }
        Viewer::Connect(url) => builder.set_sinks((grpc_sink(path, url)?, file)),
    }
    .map_err(|e| recording_error(path, e))?;
    // Everything lives on sim_time; a wall-clock log_time timeline would only add noise.
    rec.set_log_time_enabled(false);
    Ok(rec)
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
        let rec = open(path, name, viewer)?;
        let eye = arm.map(blueprint::eye_for);
        blueprint::send(&rec, &blueprint::run(layout, arm.is_some()), eye.as_slice())
            .map_err(|e| recording_error(path, e))?;
        let mut sink = Self::attach(rec, path, "", arm, layout)?;
        sink.owner = true;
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
            owner: false,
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

    /// Sends what is buffered and, for the stream's owner, waits until the file (and viewer)
    /// have it all.
    pub fn finish(mut self) -> Result<(), Error> {
        self.send_block()?;
        if self.owner {
            self.rec
                .flush_blocking()
                .map_err(|e| recording_error(&self.path, e))?;
        }
        Ok(())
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

/// How long a live viewer has to accept a connection before the run goes on without it.
const VIEWER_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(1);

/// The viewer a run streams to. A malformed `--connect` URL is an error (before anything is
/// written); a viewer that does not accept a connection within [`VIEWER_TIMEOUT`] is a
/// warning and the run writes its files alone: the file outputs never depend on a viewer, and
/// a stream to nobody would block the run once Rerun's buffer is full.
pub fn reachable_viewer(viewer: &Viewer, warnings: &mut Vec<String>) -> Result<Viewer, Error> {
    let Viewer::Connect(url) = viewer else {
        return Ok(viewer.clone());
    };
    let uri: ProxyUri = url.parse().map_err(|e| {
        Error::Usage(format!(
            "--connect {url}: not a viewer URL ({e}); expected e.g. rerun+http://127.0.0.1:9876/proxy"
        ))
    })?;
    let origin = &uri.origin;
    let address = format!("{}:{}", origin.host, origin.port);
    let reachable = std::net::ToSocketAddrs::to_socket_addrs(&address)
        .map(|mut addresses| {
            addresses.any(|a| std::net::TcpStream::connect_timeout(&a, VIEWER_TIMEOUT).is_ok())
        })
        .unwrap_or(false);
    if reachable {
        Ok(viewer.clone())
    } else {
        warnings.push(format!(
            "--connect {url}: no viewer answers at {address}; the run writes its files without streaming"
        ));
        Ok(Viewer::None)
    }
}

fn grpc_sink(path: &Path, url: &str) -> Result<GrpcSink, Error> {
    let uri: ProxyUri = url
        .parse()
        .map_err(|e| recording_error(path, format!("bad viewer URL `{url}`: {e}")))?;
    Ok(GrpcSink::new(uri))
}

impl RerunSink {
    fn event(&mut self, time: f64, text: &str) -> Result<(), Error> {
        self.rec.set_duration_secs(TIMELINE, time);
        self.rec
            .log(join(&self.prefix, EVENTS), &TextLog::new(text))
            .map_err(|e| recording_error(&self.path, e))
    }
}

impl RowSink for RerunSink {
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
