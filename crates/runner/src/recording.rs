//! `recording.rrd`: the run as Rerun time series on a `sim_time` timeline, with a blueprint.
//!
//! Each signal is one entity holding every joint (`/tracking/q`, `/disturbance/d_hat`, ...),
//! grouped in subtrees so each blueprint view is one `/group/**` filter. Rows are buffered and
//! sent with `send_columns` in blocks (a `log` call per row costs ~4 µs).

use std::path::{Path, PathBuf};

use rerun::blueprint::{
    Blueprint, BlueprintPanel, Grid, Horizontal, SelectionPanel, Spatial3DView, TextLogView,
    TimePanel, TimeSeriesView, Vertical,
};
use tddob_sim::Plant;

use crate::drawing;
use rerun::external::re_uri::ProxyUri;
use rerun::sink::{FileSink, GrpcSink};
use rerun::{RecordingStream, RecordingStreamBuilder, Scalars, SeriesLines, TextLog, TimeColumn};

use crate::error::Error;
use crate::experiment::{JointRow, RowSink};

/// Rows per `send_columns` block (1 s of a 1 kHz loop).
const BLOCK: usize = 1000;

/// The timeline of every entity, s.
pub const TIMELINE: &str = "sim_time";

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

/// The signals and their entities: (entity path, series name prefix, value of a row).
type Signal = (&'static str, &'static str, fn(&JointRow) -> f64);
pub const SIGNALS: [Signal; 8] = [
    ("tracking/q", "y", |r| r.q),
    ("tracking/q_ref", "r", |r| r.q_ref),
    ("error/e", "e", |r| r.e),
    ("torque/tau", "u", |r| r.tau),
    ("disturbance/d_hat", "d_hat", |r| r.d_hat),
    ("disturbance/d_lumped", "d", |r| r.d_lumped),
    ("disturbance/tau_ext", "tau_ext", |r| r.tau_ext),
    ("disturbance/tau_ext_hat", "tau_ext_hat", |r| r.tau_ext_hat),
];

/// Entity of the event log.
pub const EVENTS: &str = "events";

/// Display rate of the 3D arm, frames per simulated second.
const DISPLAY_RATE: f64 = 60.0;

/// Streams rows into a Rerun recording in blocks.
pub struct RerunSink {
    rec: RecordingStream,
    path: PathBuf,
    joints: usize,
    /// Simulated time of the next 3D frame, s.
    next_frame: f64,
    /// Buffered 3D frames; `None` for a plant that is not an arm.
    frames: Option<drawing::Frames>,
    times: Vec<f64>,
    /// Per signal, row-major `joints` values per row.
    values: Vec<Vec<f64>>,
}

fn blueprint(with_arm: bool) -> Blueprint {
    let series = |name: &str, group: &str| {
        TimeSeriesView::new(name)
            .with_origin(format!("/{group}"))
            .with_contents([format!("/{group}/**")])
            .into()
    };
    let plots = Vertical::new([
        Grid::new([
            series("tracking: r and y", "tracking"),
            series("tracking error e", "error"),
            series("control u (torque)", "torque"),
            series("disturbance: d̂, d, τ_ext and τ̂_ext", "disturbance"),
        ])
        .with_grid_columns(2)
        .into(),
        TextLogView::new("events")
            .with_origin(format!("/{EVENTS}"))
            .into(),
    ])
    .with_row_shares([4.0, 1.0]);
    let blueprint = if with_arm {
        Blueprint::new(
            Horizontal::new([
                Spatial3DView::new("arm")
                    .with_origin(format!("/{}", drawing::WORLD))
                    .with_contents([format!("/{}/**", drawing::WORLD)])
                    .into(),
                plots.into(),
            ])
            .with_column_shares([1.0, 1.4]),
        )
    } else {
        Blueprint::new(plots)
    };
    // The layout is the point: fold the side panels away, keep the sim_time playback bar.
    let collapsed = || rerun::blueprint::components::PanelState::Collapsed;
    blueprint
        .with_blueprint_panel(BlueprintPanel::new().with_state(collapsed()))
        .with_selection_panel(SelectionPanel::new().with_state(collapsed()))
        .with_time_panel(
            TimePanel::new()
                .with_timeline(TIMELINE)
                .with_state(collapsed()),
        )
}

fn recording_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Recording {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl RerunSink {
    /// Creates `path` (and streams to `viewer`) for a run of `plant`, named `name`.
    pub fn create(
        path: &Path,
        name: &str,
        plant: &dyn Plant,
        viewer: &Viewer,
        contact_estimate: Option<(usize, f64)>,
    ) -> Result<Self, Error> {
        let joints = plant.joint_names();
        let builder = RecordingStreamBuilder::new("tddob")
            .recording_name(name)
            .with_blueprint(blueprint(plant.arm().is_some()));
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
        for (entity, prefix, _) in SIGNALS {
            let names: Vec<String> = joints.iter().map(|j| format!("{prefix} {j}")).collect();
            rec.log_static(entity, &SeriesLines::new().with_names(names))
                .map_err(|e| recording_error(path, e))?;
        }
        if let Some(arm) = plant.arm() {
            drawing::log_static(&rec, arm).map_err(|e| recording_error(path, e))?;
        }
        Ok(RerunSink {
            rec,
            path: path.to_path_buf(),
            joints: joints.len(),
            next_frame: 0.0,
            frames: plant
                .arm()
                .map(|arm| drawing::Frames::new(arm, contact_estimate)),
            times: Vec::with_capacity(BLOCK),
            values: vec![Vec::with_capacity(BLOCK * joints.len()); SIGNALS.len()],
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
        let n = self.times.len();
        let time = TimeColumn::new_duration_secs(TIMELINE, self.times.drain(..));
        for ((entity, _, _), values) in SIGNALS.iter().zip(&mut self.values) {
            let columns = Scalars::new(values.drain(..))
                .columns(std::iter::repeat_n(self.joints, n))
                .map_err(|e| recording_error(&self.path, e))?;
            self.rec
                .send_columns(*entity, [time.clone()], columns)
                .map_err(|e| recording_error(&self.path, e))?;
        }
        Ok(())
    }

    /// Sends what is buffered and waits until the file (and viewer) have it all.
    pub fn finish(mut self) -> Result<(), Error> {
        self.send_block()?;
        self.rec
            .flush_blocking()
            .map_err(|e| recording_error(&self.path, e))
    }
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

impl RowSink for RerunSink {
    fn record(&mut self, time: f64, joints: &[JointRow], plant: &dyn Plant) -> Result<(), Error> {
        if let (Some(arm), Some(frames), true) =
            (plant.arm(), self.frames.as_mut(), time >= self.next_frame)
        {
            frames
                .push(&self.rec, arm, time, joints)
                .map_err(|e| recording_error(&self.path, e))?;
            self.next_frame = (time * DISPLAY_RATE).floor() / DISPLAY_RATE + 1.0 / DISPLAY_RATE;
        }
        self.times.push(time);
        for ((_, _, value), store) in SIGNALS.iter().zip(&mut self.values) {
            store.extend(joints.iter().map(value));
        }
        if self.times.len() >= BLOCK {
            self.send_block()?;
        }
        Ok(())
    }

    fn event(&mut self, time: f64, text: &str) -> Result<(), Error> {
        self.rec.set_duration_secs(TIMELINE, time);
        self.rec
            .log(EVENTS, &TextLog::new(text))
            .map_err(|e| recording_error(&self.path, e))
    }
}

/// The entity paths of the recording store in an `.rrd` file (blueprint stores left out),
/// e.g. to check a recording's layout without a viewer.
pub fn entity_paths(path: &Path) -> Result<std::collections::BTreeSet<String>, Error> {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::external::re_log_types::{LogMsg, StoreKind};
    let file = std::fs::File::open(path).map_err(|e| recording_error(path, e))?;
    let mut paths = std::collections::BTreeSet::new();
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let msg = msg.map_err(|e| recording_error(path, e))?;
        if let LogMsg::ArrowMsg(store, arrow) = msg {
            if store.kind() != StoreKind::Recording {
                continue;
            }
            let chunk =
                rerun::log::Chunk::from_arrow_msg(&arrow).map_err(|e| recording_error(path, e))?;
            paths.insert(chunk.entity_path().to_string());
        }
    }
    Ok(paths)
}
