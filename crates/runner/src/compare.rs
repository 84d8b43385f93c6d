//! `tddob compare`: one scene under several controllers, metrics side by side, and (with the
//! recordings) `comparison.rrd`: every controller under `/compare/<controller>`, overlaid per
//! joint.

use std::path::{Path, PathBuf};

use crate::error::{Argument, Error};
use crate::metrics::Metrics;
use crate::recording::{self, blueprint, Viewer};
use crate::{run_scene_metrics, run_scene_shared, RunOptions, SharedRecording};

/// The comparison recording's file name in the comparison folder.
pub use crate::output::COMPARISON;

/// The entity prefix of one controller in `comparison.rrd`.
pub fn prefix(controller: &str) -> String {
    format!("compare/{controller}")
}

/// Opens `comparison.rrd` and sends its blueprint (the layout of the scene under the first
/// controller; the eye framed on its arm).
fn open_comparison(
    scene: &Path,
    controllers: &[String],
    overrides: &[String],
    path: &Path,
) -> Result<recording::Stream, Error> {
    let mut set = overrides.to_vec();
    set.push(format!("controller.variant={}", controllers[0]));
    let loaded = crate::scene::load(scene, &set)?;
    let (experiment, plant) = crate::experiment::build(&loaded)?;
    if let Some(arm) = plant.arm() {
        // Each controller's arm is drawn in the one comparison.
        recording::world::mesh_bytes(arm, controllers.len())
            .map_err(|e| recording::recording_error(path, e))?;
    }
    let stream = recording::open(
        path,
        &format!("{} comparison", loaded.name()),
        &Viewer::None,
    )?;
    let prefixes: Vec<String> = controllers.iter().map(|c| prefix(c)).collect();
    let layout = recording::Layout::of(&experiment);
    let eye = plant.arm().map(blueprint::eye_for);
    blueprint::send(
        &stream.rec,
        &blueprint::comparison(&layout, &prefixes, plant.arm().is_some()),
        eye.as_slice(),
    )
    .map_err(|e| recording::recording_error(path, e))?;
    Ok(stream)
}

/// One controller's run of the scene (`None` metrics when it diverged).
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub controller: String,
    pub metrics: Option<Metrics>,
}

/// Runs `scene` once per controller variant, outputs under `out/<variant>`. The comparison
/// folder is staged as a run's is: it replaces `out` whole at the end (only a folder tddob
/// wrote), and a failed start leaves `out` as it was. Ctrl-C (or SIGTERM) stops at the next
/// sample: the controllers that ran are written, and the interrupt is returned.
pub fn run(
    scene: &Path,
    controllers: &[String],
    overrides: &[String],
    out: &Path,
    recording: bool,
    stop: &crate::StopToken,
) -> Result<Vec<Entry>, Error> {
    if controllers.is_empty() {
        return Err(Error::argument(
            Argument::Controllers,
            None,
            "name at least one variant",
        ));
    }
    for (i, c) in controllers.iter().enumerate() {
        if controllers[..i].contains(c) {
            return Err(Error::argument(
                Argument::Controllers,
                None,
                format!("`{c}` is given twice; each controller runs once"),
            ));
        }
    }
    // Every controller's scene is checked before anything is written.
    for controller in controllers {
        let mut set = overrides.to_vec();
        set.push(format!("controller.variant={controller}"));
        let loaded = crate::scene::load(scene, &set)?;
        // Every controller's scene builds (and passes the plant checks) before anything runs.
        crate::experiment::build(&loaded)?;
    }
    let staged = crate::output::Staged::new(out)?;
    let result = run_staged(
        scene,
        controllers,
        overrides,
        staged.path(),
        recording,
        stop,
    );
    match result {
        Ok(entries) => {
            staged.commit()?;
            Ok(entries)
        }
        Err(e @ Error::Interrupted { .. }) => {
            staged.commit()?;
            Err(e)
        }
        Err(e) => Err(staged.unstage(e)),
    }
}

fn run_staged(
    scene: &Path,
    controllers: &[String],
    overrides: &[String],
    out: &Path,
    recording: bool,
    stop: &crate::StopToken,
) -> Result<Vec<Entry>, Error> {
    let comparison = out.join(COMPARISON);
    let shared = recording
        .then(|| open_comparison(scene, controllers, overrides, &comparison))
        .transpose()?;
    let mut entries = Vec::new();
    let mut interrupted = None;
    for controller in controllers {
        let mut set = overrides.to_vec();
        set.push(format!("controller.variant={controller}"));
        let options = RunOptions {
            overrides: set,
            out: out.join(controller),
            recording,
            viewer: Viewer::None,
            stop: stop.clone(),
        };
        let metrics = match &shared {
            Some(stream) => run_scene_shared(
                scene,
                &options,
                &SharedRecording {
                    rec: &stream.rec,
                    path: &comparison,
                    prefix: prefix(controller),
                },
            ),
            None => run_scene_metrics(scene, &options),
        };
        let metrics = match metrics {
            Ok(m) => m,
            Err(e @ Error::Interrupted { .. }) => {
                interrupted = Some(e);
                break;
            }
            Err(e) => return Err(e),
        };
        let metrics = (!metrics.diverged).then_some(metrics);
        entries.push(Entry {
            controller: controller.clone(),
            metrics,
        });
    }
    if let Some(stream) = shared {
        if let Some(warning) = recording::flush(stream, &comparison)? {
            crate::warn(&warning);
        }
    }
    match interrupted {
        Some(e) => Err(e),
        None => Ok(entries),
    }
}

/// A Markdown table: per controller and window, the largest max|e| and RMS e over the joints,
/// the peak torque and the peak contact force.
pub fn table(entries: &[Entry]) -> String {
    let mut out = String::from(
        "| controller | window | max\\|e\\| (worst joint) | RMS e (worst joint) | peak \\|τ\\| | peak contact force (N) |\n|---|---|---:|---:|---:|---:|\n",
    );
    for entry in entries {
        let Some(m) = &entry.metrics else {
            out.push_str(&format!(
                "| {} | – | diverged | diverged | – | – |\n",
                entry.controller
            ));
            continue;
        };
        let windows: Vec<&String> = m
            .joints
            .values()
            .next()
            .map_or(Vec::new(), |j| j.windows.keys().collect());
        let peak_torque = m.joints.values().map(|j| j.peak_torque).fold(0.0, f64::max);
        for w in windows {
            out.push_str(&format!(
                "| {} | {w} | {} | {} | {:.3e} | {:.1} |\n",
                entry.controller,
                number(m.worst_joint(w, |x| x.max_abs_error)),
                number(m.worst_joint(w, |x| x.rms_error)),
                peak_torque,
                m.peak_contact_force
            ));
        }
    }
    out
}

/// The default output folder of a comparison.
pub fn default_out(scene: &Path, overrides: &[String]) -> Result<PathBuf, Error> {
    let name = crate::scene::load(scene, overrides)?.name();
    Ok(PathBuf::from("out").join(format!("{name}-compare")))
}

/// A figure as `1.234e-5`, or `–` for none.
fn number(v: Option<f64>) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.3e}"))
}
