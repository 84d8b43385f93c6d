//! The layouts a reviewer opens: an overview tab (the arm in 3D beside every joint's signals)
//! and one tab per joint (q with q_ref, e, τ with its limits, d̂ beside d and τ_ext, the
//! estimation errors, saturation and contact), or, for a comparison, the controllers overlaid
//! per joint.
//!
//! Rerun 0.36's Rust blueprint API has no setter for a view's eye or legend, so the blueprint
//! is rendered to messages first and the two properties are added to the views they belong to
//! (`view/<id>/EyeControls3D`, `view/<id>/PlotLegend`), found by their class and name.

use nalgebra::Vector3;
use rerun::blueprint::components::{Corner2D, PanelState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::components::Visible;
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg, StoreId};
use rerun::external::re_sdk_types::blueprint::archetypes::{EyeControls3D, PlotLegend};
use rerun::log::{Chunk, RowId};
use rerun::{EntityPath, RecordingStream, RecordingStreamBuilder, TimePoint, Timeline};
use tddob_sim::Arm;

use crate::error::Cause;

use super::names::{
    join, joint_group, signal_entity, Eye, Layout, CONTACT_FORCE, EVENTS, TIMELINE, WORLD,
};

/// The application id of every recording (blueprints are matched to recordings by it).
pub const APPLICATION: &str = "tddob";

/// Vertical field of view the eye is placed for, rad: narrower than the viewer's default, so
/// the framing holds for any wider one.
pub const FRAMING_FOV: f64 = 40.0 * std::f64::consts::PI / 180.0;

/// Views whose names start with this show every joint: their legends are hidden (hovering a
/// curve names it), the per-joint tabs carry the legends.
const OVERVIEW: &str = "all joints: ";

/// The bounding box (min, max) of the arm at its current state (link origins and centres of
/// mass, padded by 0.1 m for the links' own size), its obstacles and payloads, m.
pub fn bounds(arm: &Arm) -> (Vector3<f64>, Vector3<f64>) {
    let mut points: Vec<(Vector3<f64>, f64)> = Vec::new();
    let poses = arm.link_poses();
    for (pose, link) in poses.iter().zip(&arm.model.links) {
        points.push((pose.translation.vector, 0.1));
        if let Some(i) = link.inertial {
            points.push(((pose * nalgebra::Point3::from(i.com)).coords, 0.1));
        }
    }
    for (pose, geometry) in arm.obstacle_shapes() {
        let radius = match geometry {
            tddob_model::Geometry::Box { size } => 0.5 * size.norm(),
            tddob_model::Geometry::Sphere { radius } => radius,
            tddob_model::Geometry::Cylinder { radius, length }
            | tddob_model::Geometry::Capsule { radius, length } => radius.hypot(0.5 * length),
            tddob_model::Geometry::Mesh { .. } => 0.1,
        };
        points.push((pose.translation.vector, radius));
    }
    for link in 0..arm.model.links.len() {
        if let Some(p) = arm.payload_position(link) {
            points.push((p, 0.05));
        }
    }
    points.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), (p, r)| {
            (
                lo.inf(&(p - Vector3::repeat(*r))),
                hi.sup(&(p + Vector3::repeat(*r))),
            )
        },
    )
}

/// An eye looking at the centre of the arm's bounding box from the front right and above
/// (+x towards the viewer, z up), far enough that the box's bounding sphere fits a cone of
/// [`FRAMING_FOV`].
pub fn eye_for(arm: &Arm) -> Eye {
    let (lo, hi) = bounds(arm);
    let centre = 0.5 * (lo + hi);
    let radius = 0.5 * (hi - lo).norm();
    let direction = Vector3::new(1.0, -0.9, 0.6).normalize();
    let distance = radius / (0.5 * FRAMING_FOV).sin();
    Eye {
        position: centre + direction * distance,
        look_target: centre,
        up: Vector3::z(),
    }
}

fn series(name: String, contents: Vec<String>) -> ContainerLike {
    TimeSeriesView::new(name)
        .with_origin("/")
        .with_contents(contents)
        .into()
}

fn subtree(path: &EntityPath) -> String {
    format!("{path}/**")
}

fn events(prefix: &str) -> ContainerLike {
    TextLogView::new("events")
        .with_origin(format!("/{}", join(prefix, EVENTS)))
        .into()
}

fn arm_view(name: &str, prefixes: &[&str]) -> ContainerLike {
    Spatial3DView::new(name)
        .with_origin("/")
        .with_contents(prefixes.iter().map(|p| format!("/{}/**", join(p, WORLD))))
        .into()
}

/// The views of one joint: `prefixes` are the runs overlaid (one for a run).
fn joint_views(layout: &Layout, joint: &str, prefixes: &[&str]) -> Vec<ContainerLike> {
    let group = |g: &str| -> Vec<String> {
        prefixes
            .iter()
            .map(|p| subtree(&joint_group(p, g, joint)))
            .collect()
    };
    let only = |g: &str, s: &str| -> Vec<String> {
        prefixes
            .iter()
            .map(|p| signal_entity(p, g, joint, s).to_string())
            .collect()
    };
    let mut views = vec![
        series(format!("q and q_ref — {joint}"), group("tracking")),
        series(format!("e = q_ref − q — {joint}"), group("error")),
        series(format!("τ and ±limit — {joint}"), group("torque")),
        series(
            format!("d̂, d_lumped, τ_ext, τ̂_ext — {joint}"),
            group("disturbance"),
        ),
        series(
            format!("d̂ − d_lumped, τ̂_ext − τ_ext — {joint}"),
            group("estimation_error"),
        ),
        series(
            format!("saturated (0/1) — {joint}"),
            only("saturation", "saturated"),
        ),
    ];
    if layout.contact {
        views.push(series(
            format!("contact force |F| (N) — {joint}"),
            prefixes
                .iter()
                .map(|p| format!("/{}", join(p, CONTACT_FORCE)))
                .collect(),
        ));
    }
    views
}

fn overview_plots(prefixes: &[&str]) -> Vec<ContainerLike> {
    let all = |g: &str| -> Vec<String> {
        prefixes
            .iter()
            .map(|p| format!("/{}/**", join(p, g)))
            .collect()
    };
    vec![
        series(format!("{OVERVIEW}q and q_ref"), all("tracking")),
        series(format!("{OVERVIEW}tracking error e"), all("error")),
        series(format!("{OVERVIEW}torque τ"), all("torque")),
        series(format!("{OVERVIEW}d̂, d, τ_ext, τ̂_ext"), all("disturbance")),
    ]
}

fn panels(blueprint: Blueprint) -> Blueprint {
    // The layout is the point: fold the side panels away, keep the sim_time playback bar.
    let collapsed = || PanelState::Collapsed;
    blueprint
        .with_blueprint_panel(BlueprintPanel::new().with_state(collapsed()))
        .with_selection_panel(SelectionPanel::new().with_state(collapsed()))
        .with_time_panel(
            TimePanel::new()
                .with_timeline(TIMELINE)
                .with_state(collapsed()),
        )
}

fn joint_tab(layout: &Layout, joint: &str, prefixes: &[&str]) -> ContainerLike {
    Vertical::new([
        Grid::new(joint_views(layout, joint, prefixes))
            .with_grid_columns(2)
            .into(),
        events(prefixes[0]),
    ])
    .with_row_shares([5.0, 1.0])
    .with_name(joint)
    .into()
}

/// One run: the overview tab, then a tab per joint.
pub fn run(layout: &Layout, with_arm: bool) -> Blueprint {
    let plots: ContainerLike = Vertical::new([
        Grid::new(overview_plots(&[""])).with_grid_columns(2).into(),
        events(""),
    ])
    .with_row_shares([4.0, 1.0])
    .into();
    let overview: ContainerLike = if with_arm {
        Horizontal::new([arm_view("arm", &[""]), plots])
            .with_column_shares([1.0, 1.4])
            .with_name("overview")
            .into()
    } else {
        plots
    };
    let tabs =
        std::iter::once(overview).chain(layout.joints.iter().map(|j| joint_tab(layout, j, &[""])));
    panels(Blueprint::new(Tabs::new(tabs)))
}

/// A comparison: the controllers' arms ghosted in one 3D view beside their errors, then a tab
/// per joint with every controller's e, τ and d̂ overlaid.
pub fn comparison(layout: &Layout, prefixes: &[String], with_arm: bool) -> Blueprint {
    let prefixes: Vec<&str> = prefixes.iter().map(String::as_str).collect();
    let errors = series(
        format!("{OVERVIEW}e per controller"),
        prefixes
            .iter()
            .map(|p| format!("/{}/**", join(p, "error")))
            .collect(),
    );
    let overview: ContainerLike = if with_arm {
        Horizontal::new([arm_view("arms (every controller)", &prefixes), errors])
            .with_name("overview")
            .into()
    } else {
        errors
    };
    let tabs = std::iter::once(overview).chain(
        layout
            .joints
            .iter()
            .map(|j| joint_tab(layout, j, &prefixes)),
    );
    panels(Blueprint::new(Tabs::new(tabs)))
}

fn property(
    store: &StoreId,
    path: String,
    archetype: &dyn rerun::AsComponents,
) -> Result<LogMsg, Cause> {
    let time = TimePoint::from([(Timeline::new_sequence("blueprint"), 0)]);
    let chunk = Chunk::builder(path)
        .with_archetype(RowId::new(), time, archetype)
        .build()?;
    let arrow = chunk.to_arrow_msg()?;
    Ok(LogMsg::ArrowMsg(store.clone(), arrow))
}

fn point(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Sends `blueprint` to `rec` as its active and default layout, with `eyes[0]` set on every
/// 3D view and legends hidden on the overview plots, in the upper right corner elsewhere.
pub fn send(rec: &RecordingStream, blueprint: &Blueprint, eyes: &[Eye]) -> Result<(), Cause> {
    let (memory, storage) = RecordingStreamBuilder::new(APPLICATION)
        .blueprint()
        .enabled(true)
        .memory()?;
    let activation = BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    blueprint.send(&memory, activation)?;
    memory.flush_with_timeout(std::time::Duration::from_secs(10))?;
    let msgs = storage.take();
    let command = msgs
        .iter()
        .find_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => Some(c.clone()),
            _ => None,
        })
        .ok_or("the blueprint was not rendered")?;
    let store = command.blueprint_id.clone();
    let mut out: Vec<LogMsg> = msgs
        .into_iter()
        .filter(|m| !matches!(m, LogMsg::BlueprintActivationCommand(_)))
        .filter(|m| *m.store_id() == store)
        .collect();
    let chunks: Vec<Chunk> = out
        .iter()
        .filter_map(|m| match m {
            LogMsg::ArrowMsg(_, arrow) => Chunk::from_arrow_msg(arrow).ok(),
            _ => None,
        })
        .collect();
    for (id, view) in super::readback::view_summaries(&chunks) {
        let (class, name) = (view.class, view.name);
        let path = |p: &str| format!("view/{id}/{p}");
        match class.as_str() {
            "3D" => {
                if let Some(eye) = eyes.first() {
                    let controls = EyeControls3D::new()
                        .with_position(point(&eye.position))
                        .with_look_target(point(&eye.look_target))
                        .with_eye_up(point(&eye.up));
                    out.push(property(&store, path("EyeControls3D"), &controls)?);
                }
            }
            "TimeSeries" => {
                let legend = if name.starts_with(OVERVIEW) {
                    PlotLegend::new().with_visible(Visible::from(false))
                } else {
                    PlotLegend::new()
                        .with_corner(Corner2D::RightTop)
                        .with_visible(Visible::from(true))
                };
                out.push(property(&store, path("PlotLegend"), &legend)?);
            }
            _ => {}
        }
    }
    rec.send_blueprint(
        out,
        BlueprintActivationCommand {
            blueprint_id: store,
            make_active: command.make_active,
            make_default: command.make_default,
        },
    );
    Ok(())
}
