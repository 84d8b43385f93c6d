//! `recording.rrd`: the run as Rerun time series on a `sim_time` timeline, with a blueprint.
//!
//! Each signal of each joint is one entity, `/<group>/<joint>/<signal>` (`/tracking/panda_joint4/q`,
//! `/disturbance/panda_joint4/d_hat`, ...): a view over `/<group>/**` overlays the joints, one
//! over `/<group>/<joint>/**` shows one joint (Rerun's entity filters take only a trailing
//! `/**`). Rows are buffered and sent with `send_columns` in blocks (a `log` call per row costs
//! ~4 µs). A comparison (`tddob compare`) writes several runs into one stream, each under
//! `/compare/<controller>`.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rerun::external::re_uri::ProxyUri;
use rerun::log::LogMsg;
use rerun::sink::{FileSink, GrpcSink, LogSink, SinkFlushError};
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
    /// What the stream's sink learnt, for the stream's owner.
    state: Option<Arc<StreamState>>,
}

/// `recording_error` for `map_err`, whatever the error type.
fn failed<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> Error + Copy + '_ {
    move |e| recording_error(path, e)
}

/// How long the file of a recording may take to take its last messages at a flush (a healthy
/// disk needs milliseconds); a signal during the wait cuts it to [`crate::signal::GRACE`].
pub const FILE_FLUSH_TIMEOUT: Duration = Duration::from_secs(60);

/// How long a viewer may take to acknowledge the stream at a flush: it is never waited for
/// longer, and a viewer that does not answer costs a warning, never the run.
pub const VIEWER_FLUSH_TIMEOUT: Duration = Duration::from_secs(3);

/// Messages queued for a viewer before it counts as not reading (it then gets no more).
const VIEWER_QUEUE: usize = 4096;

/// Messages queued for the file's thread.
const FILE_QUEUE: usize = 256;

/// What goes down one of a [`Tee`]'s threads.
enum Command {
    Message(LogMsg),
    Flush(SyncSender<Result<(), String>>),
}

/// One sink on a thread of its own, so that a sink that blocks (a stalled disk, a viewer that
/// stopped reading) blocks only that thread.
struct Forward {
    sender: Mutex<Option<SyncSender<Command>>>,
    handle: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl Forward {
    fn spawn<S: LogSink>(name: &str, sink: S, queue: usize) -> std::io::Result<Self> {
        let (sender, commands) = sync_channel::<Command>(queue);
        let handle = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                for command in commands {
                    match command {
                        Command::Message(msg) => sink.send(msg),
                        Command::Flush(reply) => {
                            let result = sink
                                .flush_blocking(FILE_FLUSH_TIMEOUT)
                                .map_err(|e| e.to_string());
                            let _ = reply.send(result);
                        }
                    }
                }
                // Dropping the sink here ends it (a file writes its footer).
                drop(sink);
            })?;
        Ok(Forward {
            sender: Mutex::new(Some(sender)),
            handle: Mutex::new(Some(handle)),
        })
    }

    fn sender(&self) -> Option<SyncSender<Command>> {
        self.sender.lock().ok().and_then(|s| s.clone())
    }

    /// Stops sending: the thread ends once its queue is drained, unless it is stuck.
    fn close(&self) {
        if let Ok(mut s) = self.sender.lock() {
            *s = None;
        }
    }

    /// Waits for the thread to end (a file's footer is written then).
    fn join(&self) {
        self.close();
        let handle = self.handle.lock().ok().and_then(|mut h| h.take());
        if let Some(h) = handle {
            let _ = h.join();
        }
    }
}

/// What a [`Tee`] learnt about its file and viewer.
#[derive(Debug, Default)]
pub struct StreamState {
    /// Why the file is incomplete, if it is: the run fails with it.
    file_error: Mutex<Option<String>>,
    /// Why the viewer stopped getting the stream, if it did: a warning.
    viewer_warning: Mutex<Option<String>>,
}

impl StreamState {
    fn file_failed(&self) -> bool {
        self.file_error.lock().map_or(true, |e| e.is_some())
    }

    fn fail_file(&self, why: String) {
        if let Ok(mut e) = self.file_error.lock() {
            e.get_or_insert(why);
        }
    }

    fn viewer_lost(&self) -> bool {
        self.viewer_warning.lock().map_or(true, |w| w.is_some())
    }

    fn lose_viewer(&self, why: String) {
        if let Ok(mut w) = self.viewer_warning.lock() {
            w.get_or_insert(why);
        }
    }

    /// The viewer's warning, if any (taken once).
    pub fn take_warning(&self) -> Option<String> {
        self.viewer_warning.lock().ok().and_then(|mut w| w.take())
    }

    /// The file's error, if any.
    pub fn file_error(&self) -> Option<String> {
        self.file_error.lock().ok().and_then(|e| e.clone())
    }
}

/// The one sink of every stream: the `.rrd` file, and a viewer besides. Each is fed on a
/// thread of its own; the viewer gets what it can take and never holds the file or the run
/// up (a viewer that stops reading, closes the connection or is no viewer at all costs a
/// warning), and every wait on either is bounded.
struct Tee {
    file: Forward,
    viewer: Option<(Forward, String)>,
    state: Arc<StreamState>,
}

impl Tee {
    fn send_file(&self, command: Command) -> bool {
        if self.state.file_failed() {
            return false;
        }
        let Some(sender) = self.file.sender() else {
            return false;
        };
        let mut pending = Some(command);
        let sent = crate::signal::wait(Duration::MAX, |step| {
            match sender.try_send(pending.take().expect("a command to send")) {
                Ok(()) => Some(true),
                Err(TrySendError::Disconnected(_)) => Some(false),
                Err(TrySendError::Full(back)) => {
                    pending = Some(back);
                    std::thread::sleep(step / 10);
                    None
                }
            }
        });
        match sent {
            Some(true) => true,
            Some(false) => {
                self.state.fail_file(
                    "the file writer stopped: a write failed (the disk is full, or the file too large?)"
                        .into(),
                );
                false
            }
            None => {
                self.state.fail_file(
                    "the disk stopped taking writes (full or hung?); the recording is incomplete"
                        .into(),
                );
                false
            }
        }
    }

    fn send_viewer(&self, msg: LogMsg) {
        let Some((viewer, url)) = &self.viewer else {
            return;
        };
        if self.state.viewer_lost() {
            return;
        }
        let Some(sender) = viewer.sender() else {
            return;
        };
        match sender.try_send(Command::Message(msg)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.state.lose_viewer(format!(
                    "viewer {url}: it stopped taking the stream (not reading?); streaming stopped, the files are whole"
                ));
                viewer.close();
            }
            Err(TrySendError::Disconnected(_)) => self.state.lose_viewer(format!(
                "viewer {url}: the stream ended early; the files are whole"
            )),
        }
    }

    fn flush_file(&self) -> Result<(), String> {
        if let Some(e) = self.state.file_error() {
            return Err(e);
        }
        let (reply, answer) = sync_channel(1);
        if !self.send_file(Command::Flush(reply)) {
            return Err(self.state.file_error().unwrap_or_default());
        }
        let result = crate::signal::wait(FILE_FLUSH_TIMEOUT, |step| {
            match answer.recv_timeout(step) {
                Ok(result) => Some(result),
                Err(RecvTimeoutError::Disconnected) => Some(Err(
                    "the file writer stopped: a write failed (the disk is full, or the file too large?)"
                        .into(),
                )),
                Err(RecvTimeoutError::Timeout) => None,
            }
        });
        let result = result.unwrap_or_else(|| {
            Err("the disk did not take the recording's last writes in time (full or hung?); the recording is incomplete".into())
        });
        if let Err(e) = &result {
            // File-writer thread shut down prematurely: it stopped on a failed write.
            let e = if e.contains("shut down prematurely") {
                "the file writer stopped: a write failed (the disk is full, or the file too large?)"
                    .to_string()
            } else {
                e.clone()
            };
            self.state.fail_file(e);
            return Err(self.state.file_error().unwrap_or_default());
        }
        result
    }

    fn flush_viewer(&self) {
        let Some((viewer, url)) = &self.viewer else {
            return;
        };
        if self.state.viewer_lost() {
            return;
        }
        let Some(sender) = viewer.sender() else {
            return;
        };
        let (reply, answer) = sync_channel(1);
        if sender.try_send(Command::Flush(reply)).is_err() {
            self.state.lose_viewer(format!(
                "viewer {url}: it stopped taking the stream (not reading?); the files are whole"
            ));
            return;
        }
        let result = crate::signal::wait(VIEWER_FLUSH_TIMEOUT, |step| {
            match answer.recv_timeout(step) {
                Ok(result) => Some(result),
                Err(RecvTimeoutError::Disconnected) => Some(Err("the stream ended".into())),
                Err(RecvTimeoutError::Timeout) => None,
            }
        });
        match result {
            Some(Ok(())) => {}
            Some(Err(e)) => {
                let e = e.lines().next().unwrap_or_default().to_string();
                self.state
                    .lose_viewer(format!("viewer {url}: {e}; the run's files are whole"));
            }
            None => self.state.lose_viewer(format!(
                "viewer {url}: it did not take the stream within {} s; the run's files are whole",
                VIEWER_FLUSH_TIMEOUT.as_secs()
            )),
        }
    }
}

impl LogSink for Tee {
    fn send(&self, msg: LogMsg) {
        if self.viewer.is_some() {
            self.send_viewer(msg.clone());
        }
        self.send_file(Command::Message(msg));
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        let file = self.flush_file();
        self.flush_viewer();
        file.map_err(SinkFlushError::failed)
    }
}

impl Drop for Tee {
    fn drop(&mut self) {
        // The viewer's thread may be stuck in a send to a viewer that stopped reading: it is
        // left to end with the process.
        if let Some((viewer, _)) = &self.viewer {
            viewer.close();
        }
        // The file's thread is joined (the footer is written then) unless the disk stalled.
        if self.state.file_failed() {
            self.file.close();
        } else {
            self.file.join();
        }
    }
}

/// A recording stream and what its sink learns.
pub struct Stream {
    pub rec: RecordingStream,
    pub state: Arc<StreamState>,
}

/// Opens the stream of `path` (and of `viewer`), named `name`, without a blueprint yet.
pub fn open(path: &Path, name: &str, viewer: &Viewer) -> Result<Stream, Error> {
    let builder = RecordingStreamBuilder::new(blueprint::APPLICATION).recording_name(name);
    let file = FileSink::new(path).map_err(|e| recording_error(path, e))?;
    let viewer = match viewer {
        Viewer::None => None,
        Viewer::Spawn => {
            let options = rerun::SpawnOptions {
                extra_args: vec!["--bind".into(), "127.0.0.1".into()],
                ..Default::default()
            };
            let spawned = rerun::spawn(&options).map_err(|e| recording_error(path, e))?;
            let url = format!("rerun+http://127.0.0.1:{}/proxy", spawned.port);
            Some((grpc_sink(path, &url)?, url))
        }
        Viewer::Connect(url) => Some((grpc_sink(path, url)?, url.clone())),
    };
    let thread = |e: std::io::Error| recording_error(path, format!("cannot start a thread: {e}"));
    let state = Arc::new(StreamState::default());
    let tee = Tee {
        file: Forward::spawn("rrd-file", file, FILE_QUEUE).map_err(thread)?,
        viewer: viewer
            .map(|(sink, url)| Forward::spawn("rrd-viewer", sink, VIEWER_QUEUE).map(|f| (f, url)))
            .transpose()
            .map_err(thread)?,
        state: state.clone(),
    };
    let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(tee)];
    let rec = builder
        .set_sinks(sinks)
        .map_err(|e| recording_error(path, e))?;
    // Everything lives on sim_time; a wall-clock log_time timeline would only add noise.
    rec.set_log_time_enabled(false);
    Ok(Stream { rec, state })
}

/// Flushes `stream` to its file (and viewer), bounded: the file's error if it did not get
/// everything, the viewer's warning (if any) otherwise. A stream whose disk stalled is left
/// to end with the process rather than waited for.
pub fn flush(stream: Stream, path: &Path) -> Result<Option<String>, Error> {
    let limit = FILE_FLUSH_TIMEOUT + VIEWER_FLUSH_TIMEOUT + Duration::from_secs(5);
    let result = stream.rec.flush_with_timeout(limit);
    let warning = stream.state.take_warning();
    let error = stream.state.file_error().or_else(|| match &result {
        Ok(()) => None,
        Err(e) => Some(e.to_string()),
    });
    match error {
        None => {
            // Dropping the last handle joins the file's thread: the footer is written.
            drop(stream.rec);
            Ok(warning)
        }
        Some(e) => {
            if matches!(result, Err(SinkFlushError::Timeout)) || stream.state.file_failed() {
                // Its threads may be stuck on the disk: never wait for them.
                std::mem::forget(stream.rec);
            }
            Err(recording_error(path, e))
        }
    }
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
