//! Where a recording goes besides its file: nowhere, a viewer spawned for the run, or a
//! running viewer; a viewer that does not answer is a warning, never the run's failure.

use std::path::Path;

use rerun::external::re_uri::ProxyUri;
use rerun::sink::GrpcSink;

use super::names::recording_error;
use crate::error::{Argument, Error};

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

/// How long a live viewer has to accept a connection before the run goes on without it.
const VIEWER_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(1);

/// The viewer a run streams to. A malformed `--connect` URL is an error (before anything is
/// written); a viewer that does not accept a connection within `VIEWER_TIMEOUT` is a
/// warning and the run writes its files alone: the file outputs never depend on a viewer, and
/// a stream to nobody would block the run once Rerun's buffer is full.
pub fn reachable_viewer(viewer: &Viewer, warnings: &mut Vec<String>) -> Result<Viewer, Error> {
    let Viewer::Connect(url) = viewer else {
        return Ok(viewer.clone());
    };
    let uri: ProxyUri = url.parse().map_err(|e| {
        Error::argument(
            Argument::Connect,
            Some(url.clone()),
            format!("not a viewer URL ({e}); expected e.g. rerun+http://127.0.0.1:9876/proxy"),
        )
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
pub(super) fn grpc_sink(path: &Path, url: &str) -> Result<GrpcSink, Error> {
    let uri: ProxyUri = url
        .parse()
        .map_err(|e| recording_error(path, format!("bad viewer URL `{url}`: {e}")))?;
    Ok(GrpcSink::new(uri))
}
