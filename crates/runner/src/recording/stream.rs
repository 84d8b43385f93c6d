//! The recording stream and its one sink, which feeds the `.rrd` file and the viewer each on a
//! thread of its own, with every wait bounded: opening a stream and flushing it.

use std::path::Path;
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rerun::log::LogMsg;
use rerun::sink::{FileSink, LogSink, SinkFlushError};
use rerun::{RecordingStream, RecordingStreamBuilder};

use super::blueprint;
use super::names::recording_error;
use super::viewer::{grpc_sink, Viewer};
use crate::error::Error;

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
    Flush(SyncSender<Result<(), SinkFlushError>>),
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
                            let _ = reply.send(sink.flush_blocking(FILE_FLUSH_TIMEOUT));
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

/// What a `Tee` learnt about its file and viewer.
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

    fn flush_file(&self) -> Result<(), SinkFlushError> {
        let failed = || SinkFlushError::failed(self.state.file_error().unwrap_or_default());
        if let Some(e) = self.state.file_error() {
            return Err(SinkFlushError::failed(e));
        }
        let (reply, answer) = sync_channel(1);
        if !self.send_file(Command::Flush(reply)) {
            return Err(failed());
        }
        let result = crate::signal::wait(FILE_FLUSH_TIMEOUT, |step| {
            match answer.recv_timeout(step) {
                Ok(result) => Some(result),
                Err(RecvTimeoutError::Disconnected) => Some(Err(SinkFlushError::failed(
                    "the file writer stopped: a write failed (the disk is full, or the file too large?)",
                ))),
                Err(RecvTimeoutError::Timeout) => None,
            }
        });
        let result = result.unwrap_or_else(|| {
            Err(SinkFlushError::failed("the disk did not take the recording's last writes in time (full or hung?); the recording is incomplete"))
        });
        if let Err(e) = &result {
            // File-writer thread shut down prematurely: it stopped on a failed write.
            let e = e.to_string();
            let e = if e.contains("shut down prematurely") {
                "the file writer stopped: a write failed (the disk is full, or the file too large?)"
                    .to_string()
            } else {
                e
            };
            self.state.fail_file(e);
            return Err(failed());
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
                Err(RecvTimeoutError::Disconnected) => {
                    Some(Err(SinkFlushError::failed("the stream ended")))
                }
                Err(RecvTimeoutError::Timeout) => None,
            }
        });
        match result {
            Some(Ok(())) => {}
            Some(Err(e)) => {
                let e = e.to_string().lines().next().unwrap_or_default().to_string();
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
        file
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
    if let Some(file) = super::environment::redirected() {
        return Err(recording_error(
            path,
            format!(
                "{} is set ({}): Rerun would write every recording there instead; unset it",
                super::environment::FORCE_SAVE,
                file.to_string_lossy()
            ),
        ));
    }
    if let Some(value) = super::environment::disabled() {
        return Err(recording_error(
            path,
            format!(
                "RERUN={value} is set: Rerun's SDK would record no layout; unset it, or record nothing"
            ),
        ));
    }
    // Enabled whatever the `RERUN` variable says.
    let builder = RecordingStreamBuilder::new(blueprint::APPLICATION)
        .recording_name(name)
        .enabled(true);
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
    rec.set_log_tick_enabled(false);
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
