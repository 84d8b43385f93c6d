//! `recording.rrd`: the run as Rerun time series on a `sim_time` timeline, with a blueprint.
//!
//! Each signal of each joint is one entity, `/<group>/<joint>/<signal>` (`/tracking/panda_joint4/q`,
//! `/disturbance/panda_joint4/d_hat`, ...): a view over `/<group>/**` overlays the joints, one
//! over `/<group>/<joint>/**` shows one joint (Rerun's entity filters take only a trailing
//! `/**`). Rows are buffered and sent with `send_columns` in blocks (a `log` call per row costs
//! ~4 µs). A comparison (`tddob compare`) writes several runs into one stream, each under
//! `/compare/<controller>`.
//!
//! The files: `names.rs` (entity names, the timeline, the layout), `sink.rs` (the rows into
//! entities), `stream.rs` (the stream and its file and viewer threads), `viewer.rs` (which
//! viewer, if any), `world.rs` (the arm in 3D), `blueprint.rs` (the layouts), `environment.rs` (Rerun's environment
//! variables, kept out) and `readback.rs` (reading a recording back).

pub mod blueprint;
pub mod environment;
pub mod names;
pub mod readback;
mod sink;
mod stream;
mod viewer;
pub mod world;

pub use names::{
    join, joint_group, recording_error, run_entity, signal_entity, Eye, Layout, CONTACT_FORCE,
    EVENTS, TIMELINE, WORLD,
};
pub use readback::entity_paths;
pub use sink::RerunSink;
pub use stream::{flush, open, Stream, StreamState, FILE_FLUSH_TIMEOUT, VIEWER_FLUSH_TIMEOUT};
pub use viewer::{reachable_viewer, Viewer};
