//! `tddob compare`: one scene under several controllers, metrics side by side, and (with the
//! recordings) `comparison.rrd`: every controller under `/compare/<controller>`, overlaid per
//! joint.

use std::path::{Path, PathBuf};

use crate::error::Error;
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
) -> Result<rerun::RecordingStream, Error> {
    let mut set = overrides.to_vec();
    set.push(format!("controller.variant={}", controllers[0]));
    let loaded = crate::scene::load(scene, &set)?;
    let (experiment, plant) = crate::experiment::build(&loaded)?;
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let rec = recording::open(
        path,
        &format!("{} comparison", loaded.name()),
        &Viewer::None,
    )?;
    let prefixes: Vec<String> = controllers.iter().map(|c| prefix(c)).collect();
    let layout = recording::Layout::of(&experiment);
    let eye = plant.arm().map(blueprint::eye_for);
    blueprint::send(
        &rec,
        &blueprint::comparison(&layout, &prefixes, plant.arm().is_some()),
        eye.as_slice(),
    )
    .map_err(|e| recording::recording_error(path, e))?;
    Ok(rec)
}

/// One controller's run of the scene (`None` metrics when it diverged).
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub controller: String,
    pub metrics: Option<Metrics>,
}

/// Runs `scene` once per controller variant, outputs under `out/<variant>`.
pub fn run(
    scene: &Path,
    controllers: &[String],
    overrides: &[String],
    out: &Path,
    recording: bool,
) -> Result<Vec<Entry>, Error> {
    if controllers.is_empty() {
        return Err(Error::Usage(
            "--controllers: name at least one variant".into(),
        ));
    }
    let comparison = out.join(COMPARISON);
    let shared = recording
        .then(|| open_comparison(scene, controllers, overrides, &comparison))
        .transpose()?;
    let mut entries = Vec::new();
    for controller in controllers {
        let mut set = overrides.to_vec();
        set.push(format!("controller.variant={controller}"));
        let options = RunOptions {
            overrides: set,
            out: out.join(controller),
            recording,
            viewer: Viewer::None,
        };
        let metrics = match &shared {
            Some(rec) => run_scene_shared(
                scene,
                &options,
                &SharedRecording {
                    rec,
                    path: &comparison,
                    prefix: prefix(controller),
                },
            )?,
            None => run_scene_metrics(scene, &options)?,
        };
        let metrics = (!metrics.diverged).then_some(metrics);
        entries.push(Entry {
            controller: controller.clone(),
            metrics,
        });
    }
    if let Some(rec) = shared {
        rec.flush_blocking()
            .map_err(|e| recording::recording_error(&comparison, e))?;
    }
    Ok(entries)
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
pub fn default_out(scene_name: &str) -> PathBuf {
    PathBuf::from("out").join(format!("{scene_name}-compare"))
}

/// A figure as `1.234e-5`, or `–` for none.
fn number(v: Option<f64>) -> String {
    v.map_or_else(|| "–".to_string(), |v| format!("{v:.3e}"))
}
