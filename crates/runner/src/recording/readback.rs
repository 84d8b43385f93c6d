//! Reading a written `.rrd` back without a viewer: its entities, its scalar series and its
//! blueprint (views, their contents, the 3D eye), for tests and checks.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::Vector3;
use rerun::blueprint::components::{QueryExpression, ViewClass};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::external::re_log_types::{LogMsg, StoreKind};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    EyeControls3D, ViewBlueprint, ViewContents,
};
use rerun::log::Chunk;

use super::names::{recording_error, Eye, TIMELINE};
use crate::error::Error;

/// Every chunk of the file with the kind of store it belongs to.
fn chunks(path: &Path) -> Result<Vec<(StoreKind, Chunk)>, Error> {
    let file = std::fs::File::open(path).map_err(|e| recording_error(path, e))?;
    let mut out = Vec::new();
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let msg = msg.map_err(|e| recording_error(path, e))?;
        if let LogMsg::ArrowMsg(store, arrow) = msg {
            let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| recording_error(path, e))?;
            out.push((store.kind(), chunk));
        }
    }
    Ok(out)
}

/// The entity paths of the recording store in an `.rrd` file (blueprint stores left out),
/// e.g. to check a recording's layout without a viewer.
pub fn entity_paths(path: &Path) -> Result<std::collections::BTreeSet<String>, Error> {
    Ok(chunks(path)?
        .into_iter()
        .filter(|(kind, _)| *kind == StoreKind::Recording)
        .map(|(_, c)| c.entity_path().to_string())
        .collect())
}

/// Every scalar series of the recording: entity → (sim_time in ns, value), in time order.
pub fn scalars(path: &Path) -> Result<BTreeMap<String, Vec<(i64, f64)>>, Error> {
    let mut out: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    let component = rerun::Scalars::descriptor_scalars().component;
    for (kind, chunk) in chunks(path)? {
        if kind != StoreKind::Recording {
            continue;
        }
        let Some(times) = chunk.timelines().get(&TIMELINE.into()) else {
            continue;
        };
        let values: Vec<f64> = chunk
            .iter_slices::<f64>(component)
            .flat_map(|s| s.first().copied())
            .collect();
        if values.is_empty() {
            continue;
        }
        let series = out.entry(chunk.entity_path().to_string()).or_default();
        series.extend(times.times_raw().iter().copied().zip(values));
    }
    for series in out.values_mut() {
        series.sort_by_key(|(t, _)| *t);
    }
    Ok(out)
}

/// A view of the blueprint: class (`3D`, `TimeSeries`, ...), name and entity queries.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewSummary {
    pub class: String,
    pub name: String,
    pub contents: Vec<String>,
    /// The 3D eye, if one was set.
    pub eye: Option<Eye>,
}

/// The views of the blueprint store, by view id.
pub fn views(path: &Path) -> Result<BTreeMap<String, ViewSummary>, Error> {
    let blueprint: Vec<Chunk> = chunks(path)?
        .into_iter()
        .filter(|(kind, _)| *kind == StoreKind::Blueprint)
        .map(|(_, c)| c)
        .collect();
    Ok(view_summaries(&blueprint))
}

/// The views described by blueprint chunks, by view id (`view/<id>/...` entities).
pub(super) fn view_summaries(chunks: &[Chunk]) -> BTreeMap<String, ViewSummary> {
    let mut out: BTreeMap<String, ViewSummary> = BTreeMap::new();
    let class = ViewBlueprint::descriptor_class_identifier().component;
    let name = ViewBlueprint::descriptor_display_name().component;
    let query = ViewContents::descriptor_query().component;
    let position = EyeControls3D::descriptor_position().component;
    let target = EyeControls3D::descriptor_look_target().component;
    let up = EyeControls3D::descriptor_eye_up().component;
    for chunk in chunks {
        let parts: Vec<String> = chunk
            .entity_path()
            .iter()
            .map(|p| p.unescaped_str().to_string())
            .collect();
        if parts.first().map(String::as_str) != Some("view") || parts.len() < 2 {
            continue;
        }
        let view = out.entry(parts[1].clone()).or_default();
        match parts.get(2).map(String::as_str) {
            None => {
                if let Some(c) = chunk.iter_component::<ViewClass>(class).next() {
                    view.class = c.first().map_or(String::new(), |c| c.0.to_string());
                }
                if let Some(n) = chunk.iter_component::<rerun::components::Name>(name).next() {
                    view.name = n.first().map_or(String::new(), |n| n.to_string());
                }
            }
            Some("ViewContents") => {
                if let Some(q) = chunk.iter_component::<QueryExpression>(query).next() {
                    view.contents = q.iter().map(|q| q.0.to_string()).collect();
                }
            }
            Some("EyeControls3D") => {
                let vector = |c| {
                    chunk
                        .iter_component::<rerun::components::Position3D>(c)
                        .next()
                        .and_then(|v| v.first().map(|p| Vector3::new(p.x(), p.y(), p.z())))
                        .map(|v| v.cast::<f64>())
                };
                let eye_up = chunk
                    .iter_component::<rerun::components::Vector3D>(up)
                    .next()
                    .and_then(|v| v.first().map(|v| Vector3::new(v.x(), v.y(), v.z())))
                    .map(|v| v.cast::<f64>());
                if let (Some(p), Some(t), Some(u)) = (vector(position), vector(target), eye_up) {
                    view.eye = Some(Eye {
                        position: p,
                        look_target: t,
                        up: u,
                    });
                }
            }
            _ => {}
        }
    }
    out
}
